"""Automatic grasps: a Feix template placed at a grasp frame, backed off, fingers closed.

Procedure (docs/grasps.md, "Automatic grasp"):

1. **Placement.** The template's pre-shape is put at a grasp frame of the object (a built-in
   frame, the one named by ``frame=``, or frames proposed by ``auto_frames`` for a mesh with
   none), or at the wrist pose the user gives.
   *Wraps* put the part's centre line under the distal palm (75 % of the way from the wrist
   to the MCP row, one clearance plus half the part's width below the palmar face), the
   hand's +X along the frame axis (tilted by the template's ``axis_tilt_deg``) and its +Y
   along the frame approach. *Hooks* put it under the proximal phalanges just proximal of the
   PIP joints. *Pinches* find the thin direction of the part at the frame origin (local
   thickness along the frame's approach and normal, measured by inside tests along a line),
   put the template's pinch point (where the thumb pad meets the opposing pads, solved on
   this hand) at the middle of the material and try the palm on each free side in turn.
2. **Back off.** While any capsule or the palm penetrates, the hand is translated away from
   the part (2 mm steps, then bisection to 0.05 mm).
3. **Seat** (wraps only). The hand is advanced towards the part by conservative advancement
   until something is within the clearance.
4. **Close.** Each digit moves along its path (grasping digits to ``closed``, free digits to
   ``rest``) by conservative advancement on exact distances: the step in the path parameter
   is (distance - clearance/2) / V, where V bounds the speed of every capsule axis point
   (sum over moving DOFs of |dq| x the length of the chain beyond that joint), so no step can
   jump into or through the object. When a proximal segment comes within the clearance its
   joints stop and the distal joints continue (wrapping); the digit stops when its distal
   segment is within the clearance or its path (RoM) ends.
5. **Check.** A grasping digit that ends farther than the clearance from the surface cannot
   reach it within its range of motion: the placement is rejected and the next candidate
   tried; when none works a :class:`GravError` names the digits and their distances (pass
   ``require_all=False`` to keep the grasp and get the digits listed in ``notes``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.cached import cached_template_grasp, template_key
from grav_design.grasp.closing import (  # noqa: F401 (re-exported: the names were defined here)
    PALM_SLIDE_M,
    PALM_TILT_RAD,
    PALM_TRIALS,
    THUMB_APPROACH_DEG,
    FingerClose,
    _back_off,
    _finger_caps,
    _free_start,
    _full_flexion,
    _hand_capsules,
    _hand_clear,
    _hand_distance,
    _joint_of,
    _palm_seat,
    _rho,
    _rx,
    _seat,
    _shifted,
    _unit,
    close_finger,
    palm_approach,
)
from grav_design.grasp.contact import collider_for
from grav_design.grasp.core import (
    Grasp,
    check_pose,
    check_roles,
    compute_contacts,
    deepest_penetration_m,
    penetration_error,
)
from grav_design.grasp.templates import DIP_PIP_RATIO, GraspTemplate, get_template
from grav_design.grasp.validity import check_grasp, validate
from grav_design.hand import get_hand
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS, JOINTS
from grav_design.objects import auto_frames, get_object
from grav_design.objects.types import GraspFrame

#: Largest pinch aperture tried, metres (thicker parts are not pinched).
MAX_PINCH_M = 0.10
#: Thickest part a wrap is tried on, metres.
MAX_WRAP_M = 0.16
#: A palm-opposition grasp whose palm ends farther than this (mm) from the object is kept only
#: when no other placement brings the palm closer (with a note).
PALM_TOUCH_MM = 5.0


def template_paths(hand, template: GraspTemplate, roles: dict[str, str], thumb_closed: np.ndarray | None = None):
    """Pre-shape (21,) and per-digit path ends (21,) for a template on this hand, radians."""
    q_open = template.angles("open")
    q_end = q_open.copy()
    closed = template.angles("closed")
    rest = template.angles("rest")
    for f in FINGERS:
        sl = FINGER_DOFS[f]
        if roles[f] == "grasping":
            if (
                template.kind in ("wrap", "hook")
                and f != "thumb"
                and not any(k.startswith(f + "_") for k in template.closed_deg)
            ):
                i0 = sl.start
                pip_hi = hand.rom_max[i0 + 2]
                q_end[i0] = min(template.mcp_pip_ratio * pip_hi, hand.rom_max[i0])
                q_end[i0 + 1] = q_open[i0 + 1]
                q_end[i0 + 2] = pip_hi
                q_end[i0 + 3] = min(DIP_PIP_RATIO * pip_hi, hand.rom_max[i0 + 3])
            elif f == "thumb" and thumb_closed is not None:
                q_end[sl] = thumb_closed
            else:
                q_end[sl] = closed[sl]
        else:
            q_end[sl] = rest[sl]
    return hand.clip_to_rom(q_open), hand.clip_to_rom(q_end)


def _palm_centre(hand) -> np.ndarray:
    v = hand.palm.vertices
    return v.mean(axis=0)


def _z_mcp(hand) -> float:
    mcps = hand.joint_zero[[JOINTS.index(f"{f}_MCP") for f in FINGERS[1:]]]
    return float(mcps[:, 2].mean())


def _wrap_point(
    hand, template: GraspTemplate, width: float, clearance: float, along_m: float | None = None
) -> np.ndarray:
    """Hand-frame point where the part's centre line goes for a wrap or hook.

    ``width`` is the part's thickness along the approach (palm to far side), ``along_m`` its
    extent along the fingers (the hand's +Z) through the centre line, when known.
    """
    mcps = hand.joint_zero[[JOINTS.index(f"{f}_MCP") for f in FINGERS[1:]]]
    x_c = float(mcps[:, 0].mean())
    z_mcp = float(mcps[:, 2].mean())
    if template.kind == "hook":
        # the handle in the finger crease: just distal of the MCP row, under the proximal phalanges
        r = max(hand.segment_radius[(f, "proximal")] for f in FINGERS[1:])
        y_palm = float(hand.palm.vertices[:, 1].min())
        return np.array([x_c, min(y_palm, -r) - 0.5 * width - clearance, z_mcp + 0.25 * width])
    y_palm = float(hand.palm.vertices[:, 1].min())
    back = 0.25 * z_mcp if along_m is None or not math.isfinite(along_m) else max(0.5 * along_m, 0.25 * z_mcp)
    z_c = float(np.clip(z_mcp - back, 0.3 * z_mcp, 0.8 * z_mcp))
    y_c = y_palm - 0.5 * width - clearance
    # keep a round part distal of the thenar (the thumb metacarpal capsule around the CMC
    # bulges below the palm): centre-line circle and thenar sphere must not overlap
    cmc = hand.joint_zero[JOINTS.index("thumb_CMC")]
    r_th = hand.segment_radius[("thumb", "metacarpal")]
    reach = 0.5 * width + r_th + clearance
    dy = y_c - float(cmc[1])
    if reach > abs(dy):
        z_c = max(z_c, min(float(cmc[2]) + math.sqrt(reach * reach - dy * dy), 0.95 * z_mcp))
    return np.array([x_c, y_c, z_c])


def _pose_from_vectors(hand_pt, hand_u, hand_v, obj_pt, obj_u, obj_v) -> np.ndarray:
    """Rigid pose taking hand (point, u, v) onto object (point, u, v); u ⟂ v unit in both."""
    H = np.column_stack([hand_u, hand_v, np.cross(hand_u, hand_v)])
    F = np.column_stack([obj_u, obj_v, np.cross(obj_u, obj_v)])
    R = F @ H.T
    m = np.eye(4)
    m[:3, :3] = R
    m[:3, 3] = obj_pt - R @ hand_pt
    return m


# --- pinch geometry ---------------------------------------------------------------------------
def _thumb_target(hand, template: GraspTemplate, angles: np.ndarray) -> np.ndarray:
    """Hand-frame point the thumb pad closes onto, at the template's closed pose."""
    el = hand.elements(angles, ("centre", "pad"))
    pos, rot = hand.fk_frames(angles)
    fi = {f: i for i, f in enumerate(FINGERS)}
    key = template.thumb_target
    letters = dict(zip("IMRL", FINGERS[1:]))
    if key.startswith("pads:"):  # centroid of the pads of the named fingers
        return np.mean([el["pad"][fi[letters[c]]] for c in key[5:]], axis=0)
    if key.startswith("side:"):  # radial sides of the named fingers' middle phalanges
        pts = []
        for c in key[5:]:
            f = letters[c]
            j = JOINTS.index(f"{f}_PIP")
            mid = 0.5 * (pos[j] + pos[j + 1])
            pts.append(mid + hand.segment_radius[(f, "middle")] * rot[j][:, 0])
        return np.mean(pts, axis=0)
    if key == "index_centre":
        return el["centre"][fi["index"]]
    if key == "index_pad":
        return el["pad"][fi["index"]]
    if key == "index_middle_pads":
        return 0.5 * (el["pad"][fi["index"]] + el["pad"][fi["middle"]])
    if key == "index_pad_middle_side":
        j = JOINTS.index("middle_DIP")
        side = el["centre"][fi["middle"]] + hand.segment_radius[("middle", "distal")] * rot[j][:, 0]
        return 0.5 * (el["pad"][fi["index"]] + side)
    if key == "index_radial_middle":
        j = JOINTS.index("index_PIP")
        mid = 0.5 * (pos[j] + pos[j + 1])
        return mid + hand.segment_radius[("index", "middle")] * rot[j][:, 0]
    if key == "index_radial_proximal":
        j = JOINTS.index("index_MCP")
        mid = 0.5 * (pos[j] + pos[j + 1])
        return mid + hand.segment_radius[("index", "proximal")] * rot[j][:, 0]
    if key == "index_middle_palmar":  # palmar side of the curled index's middle phalanx
        j = JOINTS.index("index_PIP")
        mid = 0.5 * (pos[j] + pos[j + 1])
        return mid - hand.segment_radius[("index", "middle")] * rot[j][:, 1]
    raise GravError(f"template '{template.name}' has an unknown thumb target '{key}'.")


def solve_thumb(hand, target: np.ndarray, q_start: np.ndarray, element: str = "pad") -> np.ndarray:
    """Thumb DOFs (5,) within the RoM bringing the thumb ``element`` to ``target`` (hand frame)."""
    from scipy.optimize import least_squares

    sl = FINGER_DOFS["thumb"]
    lo, hi = hand.rom_min[sl], hand.rom_max[sl]
    if np.all(hi - lo <= 0):
        return np.clip(q_start, lo, hi)
    free = hi - lo > 1e-12

    def res(x):
        q = np.clip(q_start, lo, hi).copy()
        q[free] = x
        p = hand.finger_elements("thumb", q, (element,))[element]
        return np.r_[(p - target) * 1000.0, 0.01 * (x - np.clip(q_start, lo, hi)[free])]

    x0 = np.clip(q_start, lo, hi)[free]
    sol = least_squares(res, x0, bounds=(lo[free], hi[free]), x_scale=1.0)
    q = np.clip(q_start, lo, hi).copy()
    q[free] = sol.x
    return q


def local_thickness(
    col, origin: np.ndarray, direction: np.ndarray, reach_m: float = 0.08, step_m: float = 0.0005, span: bool = False
):
    """Thickness of the material along a line through ``origin`` and the middle of that run.

    One ray with all its surface crossings (inside runs between crossings; the two ends are
    tested with the inside test); lines that graze an edge fall back to inside tests every
    ``step_m``.

    Returns (thickness_m, centre (3,)) of the inside run containing or nearest to ``origin``,
    or (inf, origin) when the line misses the object within ``reach_m``. With ``span=True`` and
    ``origin`` in no run (the cavity of a vessel, the hole of a ring), the span from the
    first to the last run is returned instead: what a hand wrapping the outside closes over.
    """
    d = _unit(direction)
    o = np.asarray(origin, float)
    start = o - reach_m * d
    runs: list[tuple[float, float]] = []
    try:
        locs, _, _ = col.mesh.ray.intersects_location(start[None], d[None], multiple_hits=True)
        t = np.sort(((np.asarray(locs) - start) @ d)) if len(locs) else np.zeros(0)
        t = t[(t >= 0) & (t <= 2 * reach_m)]
        if len(t):
            t = t[np.r_[True, np.diff(t) > 1e-7]]
        ends = col.contains(np.array([start, o + reach_m * d]))
        if ends[0]:
            t = np.r_[0.0, t]
        if ends[1]:
            t = np.r_[t, 2 * reach_m]
        if len(t) % 2 == 0:
            runs = [(float(t[i]) - reach_m, float(t[i + 1]) - reach_m) for i in range(0, len(t), 2)]
        else:
            raise ValueError("odd number of crossings")
    except ValueError:
        ss = np.arange(-reach_m, reach_m + step_m / 2, step_m)
        inside = col.contains(o[None] + ss[:, None] * d[None])
        idx = np.flatnonzero(inside)
        if len(idx):
            for r in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1):
                runs.append((ss[r[0]] - 0.5 * step_m, ss[r[-1]] + 0.5 * step_m))
    runs = [r for r in runs if r[1] - r[0] > 1e-6]
    if not runs:
        return math.inf, o
    if span and not any(r[0] <= 0 <= r[1] for r in runs) and runs[0][0] < 0 < runs[-1][1]:
        best = (runs[0][0], runs[-1][1])
    else:
        best = min(runs, key=lambda r: -1.0 if r[0] <= 0 <= r[1] else min(abs(r[0]), abs(r[1])))
    return float(best[1] - best[0]), o + 0.5 * (best[0] + best[1]) * d


# --- candidates -------------------------------------------------------------------------------
@dataclass
class _Attempt:
    ok: bool
    grasp: Grasp | None
    reason: str
    score: float


def _finish(hand, obj, template, roles, pose, q_open, q_end, clearance_m, placement, require_all) -> _Attempt:
    angles = q_open.copy()
    results: dict[str, FingerClose] = {}
    col = collider_for(obj)
    for f in FINGERS:
        sl = FINGER_DOFS[f]
        start = q_open[sl]
        if roles[f] == "free":
            start = _free_start(hand, col, pose, f, q_open[sl])
            if start is None:
                return _Attempt(False, None, f"the free {f} penetrates the object in every start pose", math.inf)
        try:
            more = _full_flexion(hand, f, q_end[sl]) if roles[f] == "grasping" else None
            res = close_finger(hand, obj, pose, f, start, q_end[sl], clearance_m, q_more=more)
        except GravError as exc:
            return _Attempt(False, None, str(exc), math.inf)
        angles[sl] = res.q
        results[f] = res
    missing = [f for f in FINGERS if roles[f] == "grasping" and not results[f].reached]
    contacts, palm = compute_contacts(hand, obj, pose, angles)
    for f in FINGERS:
        contacts[f]["reached"] = bool(results[f].reached)
    worst_pen = deepest_penetration_m(contacts, palm) * 1000.0
    notes = []
    if missing:
        txt = ", ".join(f"{f} ({results[f].distance * 1000:.1f} mm)" for f in missing)
        notes.append(f"cannot reach the surface within the range of motion: {txt}")
    g = Grasp(
        hand, obj, pose, angles, roles, template.name, contacts, placement=placement, notes=notes, palm_contact=palm
    )
    if worst_pen > 0:
        return _Attempt(False, g, f"the closed hand penetrates by {worst_pen:.2f} mm", math.inf)
    if missing and require_all:
        return _Attempt(
            False,
            g,
            f"with template '{template.name}' at {placement.get('frame') or 'the given pose'} "
            f"these grasping digits cannot reach the surface within their range of motion: {txt}",
            sum(results[f].distance for f in missing),
        )
    return _Attempt(True, g, "", 0.0)


def _wrap_candidates(hand, obj, template, frame, clearance_m):
    """(pose, back-off direction, label, width, run) for a wrap/hook at ``frame``.

    First the frame as given, then its axis reversed, then the palm turned about the frame
    axis (90, 270, 180 degrees, then the diagonals). The part's thickness
    along the approach and its extent along the fingers are measured on the mesh through the
    frame origin (inside tests along a line), and the centre line is re-centred in that
    material. ``run`` is the part's length along the frame axis through that centre line
    (measured only when :func:`wrap_span_m` needs it, else inf).
    """
    col = collider_for(obj)
    span = wrap_span_m(hand, template)
    need_run = span > 0
    offsets = _grasp_offsets(hand, template) if need_run else (0.0, 0.0)
    tilt = math.radians(template.axis_tilt_deg)
    axis_h = np.array([math.cos(tilt), 0.0, math.sin(tilt)])
    app_h = np.array([0.0, 1.0, 0.0])
    out = []
    options = [(frame.approach, 1.0, "as given"), (frame.approach, -1.0, "axis reversed")]
    for deg in (90, 270, 180, 45, 315, 135, 225):
        a = math.radians(deg)
        rotated = math.cos(a) * frame.approach + math.sin(a) * frame.normal
        options.append((rotated, 1.0, f"palm turned {deg} deg about the frame axis"))
    for approach, sign, label in options:
        axis = sign * frame.axis
        normal = np.cross(axis, approach)
        width, centre = local_thickness(col, frame.origin, approach, reach_m=0.15, span=True)
        if not math.isfinite(width):
            width, centre = frame.width_m, frame.origin
        along, centre2 = local_thickness(col, centre, normal, reach_m=0.15)
        if math.isfinite(along):
            centre = centre2
        if width > MAX_WRAP_M:
            continue
        p_h = _wrap_point(hand, template, width, clearance_m, along)
        run = math.inf
        if need_run:
            run, t0, t1 = _axis_run(col, centre, axis, width)
            if run >= span:
                # slide the hand along the part so that every wrapping finger's centre line
                # crosses it (a frame near one end would leave the little past that end)
                o0, o1 = offsets
                centre = centre + float(np.clip(0.0, t0 - o0, t1 - o1)) * axis
        pose = _pose_from_vectors(p_h, axis_h, app_h, centre, axis, approach)
        out.append((pose, approach.copy(), label, width, run))
    return out


def _axis_run(col, centre, axis, width) -> tuple[float, float, float]:
    """(length, start, end) of the part along ``axis`` where a wrap holds it, metres from
    ``centre``: the longest of the extent along the axis of the scan's vertices within the
    wrap's reach of the centre line (half the part's width + 5 mm; a hollow part such as a mug
    counts by its outside) and the material run of the centre line itself (a coarse mesh, such
    as a box of 8 corners, has no vertices near that line)."""
    c = np.asarray(centre, float)
    a = _unit(axis)
    v = np.asarray(col.mesh.vertices, dtype=float) - c
    t = v @ a
    radial = np.linalg.norm(v - t[:, None] * a[None], axis=1)
    reach = (0.5 * width if math.isfinite(width) else 0.0) + 0.005
    t = t[radial <= reach]
    best = (float(t.max() - t.min()), float(t.min()), float(t.max())) if len(t) else (0.0, 0.0, 0.0)
    run, mid = local_thickness(col, c, a, reach_m=0.15)
    if math.isfinite(run) and run > best[0]:
        m = float((mid - c) @ a)
        best = (run, m - 0.5 * run, m + 0.5 * run)
    return best


#: Wraps whose fingers spread round a disk or a ball instead of lying side by side along the
#: part's axis: they need no length along an axis.
ROUND_WRAPS = ("power_disk", "power_sphere")


def _grasp_offsets(hand, template: GraspTemplate) -> tuple[float, float]:
    """Where the outermost wrapping fingers' centre lines cross a wrap's part, metres along its
    axis from the point under the palm (:func:`_wrap_point`'s X, the mean of the MCPs)."""
    mcps = hand.joint_zero[[JOINTS.index(f"{f}_MCP") for f in FINGERS[1:]]]
    x_c = float(mcps[:, 0].mean())
    x = [float(hand.joint_zero[JOINTS.index(f"{f}_MCP")][0]) for f in template.wrapping_fingers]
    c = max(math.cos(math.radians(template.axis_tilt_deg)), 0.2)
    return (min(x) - x_c) / c, (max(x) - x_c) / c


def wrap_span_m(hand, template: GraspTemplate) -> float:
    """Length (metres) a part needs along its axis for a wrap's wrapping fingers to lie on it.

    Every wrapping finger's centre line must cross the part: the distance between the outermost
    wrapping fingers' MCP centre lines (hand X; ``GraspTemplate.wrapping_fingers``), divided by
    the cosine of the template's axis tilt (a handle crossing the palm obliquely). 0 for the round wraps (:data:`ROUND_WRAPS`),
    the hook, the pads and sides, and wraps with fewer than two wrapping fingers.
    """
    fingers = template.wrapping_fingers
    if template.kind != "wrap" or template.name in ROUND_WRAPS or len(fingers) < 2:
        return 0.0
    x = [float(hand.joint_zero[JOINTS.index(f"{f}_MCP")][0]) for f in fingers]
    return (max(x) - min(x)) / max(math.cos(math.radians(template.axis_tilt_deg)), 0.2)


def _pinch_candidates(hand, obj, template, frame):
    """(pose, back-off direction, label, thumb_closed, thickness) for a pinch at ``frame``."""
    col = collider_for(obj)
    closed = template.angles("closed")
    q_open = template.angles("open")
    if template.kind == "adduction":
        # the part between the index and middle fingers' middle phalanges, closed by adduction
        pos = hand.fk(hand.clip_to_rom(q_open))
        mid = {f: 0.5 * (pos[JOINTS.index(f"{f}_PIP")] + pos[JOINTS.index(f"{f}_DIP")]) for f in ("index", "middle")}
        p_h = 0.5 * (mid["index"] + mid["middle"])
        o_h = _unit(mid["index"] - mid["middle"])
        tq = None
    else:
        # thumb closed pose onto the target at the closed pose
        guess = closed.copy()
        target = _thumb_target(hand, template, hand.clip_to_rom(closed))
        tq = solve_thumb(hand, target, hand.clip_to_rom(q_open)[FINGER_DOFS["thumb"]])
        guess[FINGER_DOFS["thumb"]] = tq
        thumb_pad_closed = hand.finger_elements("thumb", tq, ("pad",))["pad"]
        p_h = 0.5 * (target + thumb_pad_closed)
        half = hand.clip_to_rom(0.5 * (hand.clip_to_rom(q_open) + guess))
        t_half = _thumb_target(hand, template, half)
        thumb_half = hand.finger_elements("thumb", half[FINGER_DOFS["thumb"]], ("pad",))["pad"]
        o_h = _unit(t_half - thumb_half)
    a_h = _palm_centre(hand) - p_h
    a_h = _unit(a_h - o_h * (a_h @ o_h))
    # thin direction at the frame origin
    dirs = []
    for name, d in (("approach", frame.approach), ("normal", frame.normal), ("axis", frame.axis)):
        th, centre = local_thickness(col, frame.origin, d)
        dirs.append((th, name, d, centre))
    dirs.sort(key=lambda x: x[0])
    samples = np.asarray(obj.mesh.vertices)
    out = []
    for th, name, d, centre in dirs[:2]:
        if not math.isfinite(th) or th > MAX_PINCH_M:
            continue
        perp = [v for v in (frame.approach, frame.normal, frame.axis) if abs(float(v @ d)) < 0.5]
        cands = []
        for v in perp:
            for s in (1.0, -1.0):
                p_dir = s * v
                mass = float(np.mean((samples - centre) @ p_dir > 0.0))  # object on the palm side
                cands.append((mass, p_dir))
        cands.sort(key=lambda x: x[0])
        for _mass, p_dir in cands:
            for osign in (1.0, -1.0):
                pose = _pose_from_vectors(p_h, o_h, a_h, centre, osign * d, p_dir)
                out.append(
                    (
                        pose,
                        p_dir,
                        f"opposition along the frame {name} ({th * 1000:.1f} mm thick), palm side {np.round(p_dir, 3).tolist()}",
                        tq,
                        th,
                    )
                )
    return out


def _frames_for(obj, frame):
    if isinstance(frame, GraspFrame):
        return [frame], False
    if frame is not None:
        return [obj.frame(frame)], False
    if obj.frames:
        return list(obj.frames.values()), False
    return list(auto_frames(obj.mesh)), True


def _frame_suits(frame, template, named: bool) -> bool:
    """Palm-opposition templates hold handles, stems and bodies, not the pinch points of tips
    and rims (unless the user names that frame)."""
    return named or template.opposition != "palm" or frame.kind not in ("tip", "rim")


def template_applies(hand, obj, template, frame=None, clearance_m=0.001) -> tuple[bool, str]:
    """Whether the object offers a part the template is made for (``template.size_mm``).

    Looks at the same frames and candidate placements as :func:`grasp_from_template` (the
    part's thickness along each candidate's opposition) without closing any finger.

    Returns
    -------
    (applies, reason) — ``reason`` is the sentence a refusal would give when it does not apply.
    """
    hand = get_hand(hand)
    obj = get_object(obj)
    tpl = get_template(template)
    frames, _ = _frames_for(obj, frame)
    lo, hi = tpl.size_mm
    span = wrap_span_m(hand, tpl)
    seen, short = [], []
    for fr in frames:
        if not _frame_suits(fr, tpl, frame is not None):
            continue
        if tpl.kind in ("wrap", "hook"):
            rows = [(w, run) for *_, w, run in _wrap_candidates(hand, obj, tpl, fr, clearance_m)]
        else:
            rows = [(c[-1], math.inf) for c in _pinch_candidates(hand, obj, tpl, fr)]
        sized = [(w, run) for w, run in rows if lo <= w * 1000 <= hi]
        if any(run >= span for _, run in sized):
            return True, ""
        short += [run for _, run in sized]
        seen += [w for w, _ in rows]
    if short:
        return False, (
            f"'{obj.name}' has no part long enough for '{tpl.name}': its wrapping fingers need "
            f"{span * 1000:.0f} mm along the part, and the parts of the right thickness run at most "
            f"{max(short) * 1000:.0f} mm."
        )
    if not seen:
        return False, f"'{obj.name}' has no part that '{tpl.name}' could be placed on."
    return False, (
        f"'{obj.name}' has no part {lo:g}-{hi:g} mm thick for '{tpl.name}' (its parts measure "
        f"{min(seen) * 1000:.0f}-{max(seen) * 1000:.0f} mm at its grasp frames)."
    )


def grasp_from_template(
    hand,
    obj,
    template=None,
    frame=None,
    wrist_pose=None,
    clearance_m=0.001,
    roles=None,
    back_off=False,
    require_all=True,
    allow_invalid=False,
    mass_g=None,
) -> Grasp:
    """The template's own placement: place a Feix template, back off, seat, close the digits, check.

    The public :func:`grav_design.grasp_from_template` calls this first and, when the check
    refuses the placement, runs the grasp search (:mod:`grav_design.grasp.search`).

    Parameters
    ----------
    hand : Hand (or a preset name / path, resolved with ``get_hand``)
    obj : GraspObject (or a name / path, resolved with ``get_object``)
    template : str or GraspTemplate, optional
        Template name (``TEMPLATES``, aliases such as ``fixed_hook``, or a Feix number). None:
        the frames' suggested templates are tried in order and the first that works is used.
    frame : str or GraspFrame, optional
        The grasp frame to use; default: every frame of the object in order (frames from
        ``auto_frames`` when the object has none).
    wrist_pose : (4, 4) float, optional
        Hand -> object frame (metres). Skips the automatic placement; the pre-shape must not
        penetrate unless ``back_off=True`` (then the hand backs off along its dorsal +Y).
        With a wrist pose and no template, ``medium_wrap`` is used.
    clearance_m : float
        Distance (metres, default 1 mm) at which a closing digit stops.
    roles : dict finger -> role, optional
        Override the template's roles (e.g. ``{"thumb": "grasping"}``).
    back_off : bool
        With ``wrist_pose``: resolve a penetrating pre-shape by backing off instead of refusing.
    require_all : bool
        Refuse (GravError) when a grasping digit cannot reach the surface; with False such
        digits are kept and listed in ``grasp.notes`` and ``contacts[f]["reached"]``.
    allow_invalid : bool
        Return a grasp that fails its validity check (:mod:`grav_design.grasp.validity`)
        instead of refusing it with the sentence of its worst check; it then says so in ``notes``.
    mass_g : float, optional
        The object's mass for the validity check's equilibrium (default: the published mass of
        a YCB scan, else volume x density).

    Returns
    -------
    Grasp
        ``validity`` holds the check (:class:`grav_design.grasp.validity.Validity`).
        ``placement`` records the frame, the candidate, the back-off and seat distances (mm).
        A repeated call (same object content and frames, hand spec, template and options, same
        code) is answered from the disk cache (``grasps/``, :mod:`grav_design.grasp.cached`)
        with the identical grasp, without trimesh or fcl.

    Examples
    --------
    >>> from grav_design.grasp.auto import grasp_from_template
    >>> grasp = grasp_from_template("adult-male-50", "knife", "index_finger_extension")
    >>> grasp
    Grasp(hand='adult-male-50', object='knife', template='index_finger_extension', free=('thumb', 'index'))
    >>> grasp.placement["frame"], grasp.grasping_fingers, grasp.validity.ok
    ('handle', ('middle', 'ring', 'little'), True)
    >>> all(0 < grasp.contacts[f]["contact_mm"] <= 1.0 for f in grasp.grasping_fingers)  # 1 mm clearance
    True
    >>> grasp_from_template("adult-male-50", "knife", "medium_wrap")  # the thenar runs into the handle
    Traceback (most recent call last):
        ...
    grav_design.errors.GravError: the 'medium_wrap' grasp of 'knife' is not valid: the thenar eminence penetrates...
    >>> grasp_from_template("adult-male-50", "knife", "large_diameter")
    Traceback (most recent call last):
        ...
    grav_design.errors.GravError: no placement of the grasp works on 'knife': ... mm thick...
    """
    if template is not None:
        get_template(template)  # an unknown name is said before the object is built or loaded
    hand = get_hand(hand)
    obj = get_object(obj)
    clearance_m = float(clearance_m)
    if not (math.isfinite(clearance_m) and 0 < clearance_m < 0.05):
        raise GravError(f"the clearance must be between 0 and 50 mm (got {clearance_m * 1000:g} mm).")
    # a per-(object, hand) precomputation: the disk cache's grasps/ folder (grav_design/grasp/cached.py)
    key = template_key(hand, obj, template, frame, wrist_pose, clearance_m, roles, back_off, require_all)
    g = cached_template_grasp(
        key,
        hand,
        obj,
        lambda: _checked(
            _grasp_from_template(hand, obj, template, frame, wrist_pose, clearance_m, roles, back_off, require_all)
        ),
    )
    return validate(g, allow_invalid=allow_invalid, mass_g=mass_g)


def _checked(g: Grasp) -> Grasp:
    """The grasp with its validity (default parameters) recorded, so the disk cache keeps it."""
    g.validity = check_grasp(g)
    return g


def _at_wrist_pose(hand, obj, col, template, wrist_pose, clearance_m, roles, back_off, require_all) -> Grasp:
    """The template's placement at the wrist pose the user gives (backed off only with ``back_off``)."""
    tpl = get_template(template or "medium_wrap")
    rl = check_roles(roles, dict(tpl.roles))
    pose = check_pose(wrist_pose)
    thumb_closed = None
    if tpl.kind in ("pinch", "lateral"):
        closed = hand.clip_to_rom(tpl.angles("closed"))
        target = _thumb_target(hand, tpl, closed)
        thumb_closed = solve_thumb(hand, target, hand.clip_to_rom(tpl.angles("open"))[FINGER_DOFS["thumb"]])
    q_open, q_end = template_paths(hand, tpl, rl, thumb_closed)
    placement = {"frame": None, "source": "wrist pose given", "back_off_mm": 0.0}
    if _hand_distance(hand, col, pose, q_open) <= 0:
        if not back_off:
            msg = penetration_error(hand, obj, pose, q_open)
            assert msg is not None  # _hand_distance <= 0 above: the pre-shape penetrates
            raise GravError(msg.replace("in this grasp pose", "in the template's pre-shape at the given wrist pose"))
        pose2, s = _back_off(hand, col, pose, q_open, pose[:3, 1])
        if pose2 is None:
            raise GravError("the hand still penetrates the object after backing off 350 mm along its dorsal axis.")
        pose, placement["back_off_mm"] = pose2, round(s * 1000, 3)
    att = _finish(hand, obj, tpl, rl, pose, q_open, q_end, clearance_m, placement, require_all)
    if not att.ok:
        raise GravError(att.reason + ".")
    assert att.grasp is not None  # _finish returns a grasp whenever ok
    return att.grasp


def _grasp_from_template(hand, obj, template, frame, wrist_pose, clearance_m, roles, back_off, require_all) -> Grasp:
    """:func:`grasp_from_template` after its arguments are resolved, without the disk cache."""
    col = collider_for(obj)

    if wrist_pose is not None:
        return _at_wrist_pose(hand, obj, col, template, wrist_pose, clearance_m, roles, back_off, require_all)

    frames, automatic = _frames_for(obj, frame)
    pairs: list[tuple[Any, GraspTemplate]] = []
    if template is not None:
        tpl = get_template(template)
        # frames that suggest this template first (best suggestion first), then the others
        rank = {id(f): (f.templates.index(tpl.name) if tpl.name in f.templates else 99) for f in frames}
        pairs = [(f, tpl) for f in sorted(frames, key=lambda f: rank[id(f)])]
    else:
        for f in frames:
            for name in f.templates or ("medium_wrap",):
                pairs.append((f, get_template(name)))
    failures: list[tuple[float, str]] = []
    palm_best: Grasp | None = None
    for fr, tpl in pairs:
        if not _frame_suits(fr, tpl, frame is not None):
            failures.append(
                (3e6, f"frame '{fr.name}' is a {fr.kind} (a point to pinch), not a part to hold in the palm")
            )
            continue
        rl = check_roles(roles, dict(tpl.roles))
        if tpl.kind in ("wrap", "hook"):
            span = wrap_span_m(hand, tpl)
            cands, wraps = [], _wrap_candidates(hand, obj, tpl, fr, clearance_m)
            for p, d, lab, w, run in wraps:
                if run < span and tpl.size_mm[0] <= w * 1000 <= tpl.size_mm[1]:
                    failures.append(
                        (
                            2e6,
                            f"the part at frame '{fr.name}' runs {run * 1000:.0f} mm along its axis ({lab}), "
                            f"shorter than the {span * 1000:.0f} mm the wrapping fingers of '{tpl.name}' need",
                        )
                    )
                    continue
                cands.append((p, d, lab, None, w))
            if not wraps:
                failures.append(
                    (
                        math.inf,
                        f"the part at frame '{fr.name}' is too thick to wrap (over {MAX_WRAP_M * 1000:.0f} mm on every side)",
                    )
                )
        else:
            cands = _pinch_candidates(hand, obj, tpl, fr)
            if not cands:
                failures.append((math.inf, f"frame '{fr.name}' has no part thin enough to pinch with '{tpl.name}'"))
        lo_mm, hi_mm = tpl.size_mm
        for pose, direction, label, thumb_closed, width in cands:
            if not (lo_mm <= width * 1000 <= hi_mm):
                failures.append(
                    (
                        2e6,
                        f"the part at frame '{fr.name}' is {width * 1000:.0f} mm thick ({label}), "
                        f"and '{tpl.name}' holds parts {lo_mm:g}-{hi_mm:g} mm thick",
                    )
                )
                continue
            q_open, q_end = template_paths(hand, tpl, rl, thumb_closed)
            holding = [f for f in FINGERS if rl[f] == "grasping"]
            if tpl.opposition == "palm":
                pose_b, s = pose, 0.0
            else:
                pose_b, s = _back_off(hand, col, pose, q_open, direction, fingers=holding)
            if pose_b is None:
                failures.append((math.inf, f"no clear placement at frame '{fr.name}' ({label})"))
                continue
            placement = {
                "frame": fr.name,
                "frame_kind": fr.kind,
                "frame_automatic": bool(automatic or fr.description.startswith("automatic")),
                "frame_description": fr.description,
                "candidate": label,
                "width_mm": round(width * 1000, 3),
                "back_off_mm": round(s * 1000, 3),
                "seat_mm": 0.0,
            }
            if tpl.opposition == "palm":
                # approach until the palm touches, then close the fingers
                z_mcp = _z_mcp(hand)
                z_range = (0.25 * z_mcp, 1.0 * z_mcp) if tpl.kind == "wrap" else (0.75 * z_mcp, 1.15 * z_mcp)
                p_h = _wrap_point(hand, tpl, width, clearance_m)
                pose_b, q_open, info = palm_approach(
                    hand,
                    obj,
                    pose,
                    q_open,
                    direction,
                    p_h,
                    width,
                    clearance_m,
                    z_range,
                    "abducted" if tpl.thumb == "abducted" else "extended",
                )
                if pose_b is None:
                    failures.append((math.inf, f"no clear placement at frame '{fr.name}' ({label})"))
                    continue
                placement.update(
                    back_off_mm=0.0,
                    seat_mm=info["travel_mm"],
                    palm_slide_mm=info["slide_mm"],
                    palm_tilt_deg=info["tilt_deg"],
                    palm_gap_before_closing_mm=info["palm_gap_mm"],
                    thumb_approach=info["thumb"],
                )
                att = _finish(hand, obj, tpl, rl, pose_b, q_open, q_end, clearance_m, placement, require_all)
                if att.ok:
                    assert att.grasp is not None  # _finish returns a grasp whenever ok
                    gap = att.grasp.palm_contact["contact_mm"]
                    if gap <= PALM_TOUCH_MM:
                        return att.grasp
                    if palm_best is None or gap < palm_best.palm_contact["contact_mm"]:
                        palm_best = att.grasp
                    failures.append(
                        (1e6 + gap, f"the palm stays {gap:.1f} mm off the part at frame '{fr.name}' ({label})")
                    )
                    continue
                failures.append((att.score, att.reason))
                continue
            att = _finish(hand, obj, tpl, rl, pose_b, q_open, q_end, clearance_m, placement, require_all)
            if att.ok:
                assert att.grasp is not None  # _finish returns a grasp whenever ok
                return att.grasp
            failures.append((att.score, att.reason))
    if palm_best is not None:
        gap = palm_best.palm_contact["contact_mm"]
        palm_best.notes.append(
            f"the palm could not be brought within {PALM_TOUCH_MM:g} mm of the object "
            f"(it stays {gap:.1f} mm off); the closest placement is kept"
        )
        return palm_best
    if not failures:
        raise GravError(f"object '{obj.name}' offers no grasp frame for this request.")
    failures.sort(key=lambda x: x[0])
    raise GravError(f"no placement of the grasp works on '{obj.name}': {failures[0][1]}.")


# --- same pose, other hand --------------------------------------------------------------------
#: A grasping digit counts as having lost contact when it ends this much (metres) farther from
#: the object than it was with the original hand (and beyond the clearance).
LIKE_LOST_M = 0.0005


def _open_until_clear(hand, col, pose, finger, q):
    """Straighten a penetrating digit (flexions towards 0, abductions kept) by bisection until it
    is clear; returns (q, fraction opened) or (None, 1.0)."""
    sl = FINGER_DOFS[finger]
    target = np.array(q, float)
    for j, dof in enumerate(DOFS[sl]):
        if dof.endswith(":flexion"):
            target[j] = float(np.clip(0.0, hand.rom_min[sl.start + j], hand.rom_max[sl.start + j]))

    def clear(t):
        a, b, r, seg = _finger_caps(hand, finger, q + t * (target - q), pose)
        return len(seg) == 0 or col.capsule_distances(a, b, r, depth=False).min() > 0

    if not clear(1.0):
        return None, 1.0
    lo, hi = 0.0, 1.0
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        if clear(mid):
            hi = mid
        else:
            lo = mid
    return q + hi * (target - q), hi


def grasp_like(
    grasp: Grasp, hand, clearance_m: float = 0.001, allow_invalid: bool = False, mass_g: float | None = None
) -> Grasp:
    """The same grasp held by another hand: same wrist pose and joint angles, and only what lost
    contact is re-closed.

    Steps (each one reported in ``grasp.placement["changes"]`` and ``notes``, in words):

    1. Angles outside the new hand's range of motion are clipped to it.
    2. A digit that now penetrates the object is straightened (flexions towards 0) just enough
       to clear it; if the palm penetrates, the wrist backs off along the hand's dorsal axis.
    3. A grasping digit that now ends farther from the surface than with the original hand (by
       more than 0.5 mm and beyond the clearance) is closed again from its current angles
       towards full flexion by conservative advancement, stopping at the clearance.
    4. Everything else is kept as it was: roles, template, free digits.

    Parameters
    ----------
    grasp : Grasp (with an object)
    hand : Hand (or a preset name / path)
    clearance_m : float — closing stops this close to the surface (default 1 mm)

    allow_invalid, mass_g : as for :func:`grasp_from_template` (the result is checked)

    Returns
    -------
    Grasp — ``placement`` = {"source": "like", "like_hand", "changes": [...], "moved_deg": {finger: deg}, ...}
    """
    hand = get_hand(hand)
    obj = grasp.object
    if obj is None:
        raise GravError("the grasp has no object, so there is nothing to hold with the other hand.")
    col = collider_for(obj)
    pose = grasp.wrist_pose.copy()
    q0 = np.array(grasp.angles, float)
    q = hand.clip_to_rom(q0)
    changes: list[str] = []
    clipped = [
        f"{DOFS[i]} {math.degrees(q0[i]):.1f} -> {math.degrees(q[i]):.1f} deg"
        for i in np.flatnonzero(np.abs(q - q0) > 1e-9)
    ]
    if clipped:
        changes.append("clipped to the new hand's range of motion: " + ", ".join(clipped))
    # the palm first: back off along the dorsal axis when it penetrates
    palm = col.palm_distance(hand.palm.vertices, pose, depth=False)
    backed = 0.0
    if palm <= 0:
        p2, backed = _back_off(hand, col, pose, q, pose[:3, 1], fingers=[])
        if p2 is None:
            raise GravError("the new hand's palm penetrates the object and does not clear within 350 mm.")
        pose = p2
        changes.append(f"the wrist backed off {backed * 1000:.1f} mm along the back of the hand (the palm penetrated)")
    before = grasp.contacts or {}
    moved: dict[str, float] = {}
    for f in FINGERS:
        sl = FINGER_DOFS[f]
        a, b, r, seg = _finger_caps(hand, f, q[sl], pose)
        if len(seg) == 0:
            continue
        d = col.capsule_distances(a, b, r, check_inside=True, depth=True)
        start = q[sl].copy()
        if d.min() <= 0:
            qn, frac = _open_until_clear(hand, col, pose, f, q[sl])
            if qn is None:
                raise GravError(
                    f"the {f} of the new hand penetrates the object by {-d.min() * 1000:.2f} mm "
                    "even straightened; this pose cannot be kept."
                )
            q[sl] = qn
            changes.append(
                f"{f}: penetrated by {-d.min() * 1000:.2f} mm, straightened by "
                f"{math.degrees(float(np.abs(qn - start).sum())):.1f} deg in total to clear it"
            )
            d = col.capsule_distances(*_finger_caps(hand, f, q[sl], pose)[:3], check_inside=False)
        if grasp.roles[f] != "grasping":
            if np.abs(q[sl] - start).sum() > 1e-9:  # straightened to clear the object: a free digit moved too
                moved[f] = round(math.degrees(float(np.abs(q[sl] - q0[sl]).sum())), 3)
            continue
        was = before.get(f, {}).get("distance_mm")
        was_m = clearance_m if was is None else max(float(was) / 1000.0, clearance_m)
        now = float(d.min())
        if now > was_m + LIKE_LOST_M:
            res = close_finger(hand, obj, pose, f, q[sl], _full_flexion(hand, f, q[sl]), clearance_m)
            q[sl] = res.q
            txt = (
                f"{f}: {now * 1000:.1f} mm off the surface with this hand (was {was_m * 1000:.1f} mm), "
                f"re-closed by {math.degrees(float(np.abs(res.q - start).sum())):.1f} deg in total"
            )
            txt += f", now {res.distance * 1000:.1f} mm" + ("" if res.reached else " (end of its range of motion)")
            changes.append(txt)
        if np.abs(q[sl] - start).sum() > 1e-9 or np.abs(start - q0[sl]).sum() > 1e-9:
            moved[f] = round(math.degrees(float(np.abs(q[sl] - q0[sl]).sum())), 3)
    contacts, palm_c = compute_contacts(hand, obj, pose, q)
    for f in FINGERS:
        if grasp.roles[f] == "grasping" and contacts[f]["contact_mm"] is not None:
            contacts[f]["reached"] = bool(contacts[f]["contact_mm"] <= clearance_m * 1000 + 1e-6)
    if not changes:
        changes.append("nothing changed: the new hand keeps every contact at the same pose")
    placement = {
        "source": "like",
        "like_hand": grasp.hand.name,
        "like_template": grasp.template,
        "back_off_mm": round(backed * 1000, 3),
        "moved_deg": moved,
        "changes": changes,
        "original_placement": grasp.placement,
    }
    out = Grasp(
        hand,
        obj,
        pose,
        q,
        grasp.roles,
        grasp.template,
        contacts,
        placement=placement,
        notes=list(changes),
        palm_contact=palm_c,
    )
    return validate(
        out, allow_invalid=allow_invalid, mass_g=mass_g, what=f"the grasp held by '{hand.name}' like the original"
    )
