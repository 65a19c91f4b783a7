"""Grasp search: candidates over the whole object, closed, refined, checked, ranked.

:func:`grasp_search` is what ``grav-design grasp`` runs when it places a template (or, with
no template, every type whose size range fits). Procedure (docs/grasps.md, "Grasp search"):

1. **Candidates** (:func:`candidate_frames`). Grasp frames over the whole object, not one:
   the object's own frames (built-in parts, or :func:`~grav_design.objects.auto_frames`),
   then frames on the object's principal axes (every axis as the part's axis, every other
   principal direction, both signs, as the approach: the side the palm comes from; slides
   along the long axis), then frames on the surface (the normals of the largest faces
   clusters as approaches). Each frame gives a palm roll (the hand's +X along the axis, or
   turned 90 degrees about the approach). A template is tried only where the part's thickness
   along the opposition is in the template's ``size_mm``. Initial postures: the template's
   pre-shape, and (with a YCB-Affordance folder) the fitted postures of the annotated grasps
   of the same Feix type on any scan (:func:`annotated_postures`), whose closed joint angles
   replace the template's path ends.
2. **Close** every candidate with the closing machinery of :mod:`grav_design.grasp.auto`
   (palm approach, conservative advancement of each digit).
3. **Refine** wrist pose and joints on the grasp energy (:mod:`grav_design.grasp.refine`).
4. **Check** with :func:`grav_design.grasp.validity.check_grasp` (exact distances,
   equilibrium with soft contacts) and **rank** the valid ones by score: grip quality (the
   load factor, capped at :data:`LOAD_CAP`) and closeness to the type's posture
   (:func:`candidate_score`).

Designer controls (:class:`Controls`): ``near`` + ``near_part`` (the named part, a digit's pad
or the palm proper's centre, within :data:`NEAR_TOL_MM` of the point), ``approach`` (the
hand's dorsal +Y within :data:`APPROACH_TOL_DEG`), ``roll_deg`` (the hand's +X turned about
the approach from the object's longest principal axis, within :data:`ROLL_TOL_DEG`) and
``slide_mm`` (the grip centre's offset along that axis from the object's centre, within
:data:`SLIDE_TOL_MM`). Candidates are generated to meet them and a result that does not is
not returned.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from grav_design import cache
from grav_design.errors import GravError
from grav_design.grasp.auto import (
    MAX_PINCH_M,
    MAX_WRAP_M,
    _axis_run,
    _back_off,
    _finish,
    _frames_for,
    _pinch_candidates,
    _pose_from_vectors,
    _wrap_point,
    _z_mcp,
    local_thickness,
    palm_approach,
    template_paths,
    wrap_span_m,
)
from grav_design.grasp.auto import grasp_from_template as place_template
from grav_design.grasp.cached import cached_template_grasp, template_key
from grav_design.grasp.contact import collider_for
from grav_design.grasp.core import Grasp, check_roles, compute_contacts
from grav_design.grasp.fit import fit_positions
from grav_design.grasp.mano import mano_points
from grav_design.grasp.natural import preference as natural_preference
from grav_design.grasp.refine import into_band, refine
from grav_design.grasp.search_candidates import (  # noqa: F401 (re-exported: the names were defined here)
    NEAR_PARTS,
    CandidateFrame,
    Controls,
    _interleave,
    _perp,
    _rot_about,
    _surface_directions,
    candidate_frames,
    make_controls,
    principal_frame,
    reference_axis,
)
from grav_design.grasp.templates import TEMPLATES, GraspTemplate, get_template
from grav_design.grasp.validity import HANGING_TYPES, check_grasp, validate
from grav_design.grasp.ycb_affordance import data_paths, mano_hand, read_records, read_rest
from grav_design.hand import get_hand
from grav_design.hand.names import FINGER_DOFS, FINGERS
from grav_design.objects import get_object

#: A result honours ``near`` when the named part ends within this distance of it, mm.
NEAR_TOL_MM = 15.0
#: ... ``approach`` when the hand's dorsal +Y is within this angle of it, degrees.
APPROACH_TOL_DEG = 25.0
#: ... ``roll_deg`` when the hand's +X (projected across the approach) is within this angle.
ROLL_TOL_DEG = 20.0
#: ... ``slide_mm`` when the grip centre is within this distance along the axis, mm.
SLIDE_TOL_MM = 10.0
#: Load factors above this count as equally good grip.
LOAD_CAP = 3.0
#: Score weights: grip quality and closeness to the type's posture.
W_SCORE_GRIP = 0.7
W_SCORE_POSTURE = 0.3
#: Posture deviation (RMS over the grasping digits' DOFs) at which that part of the score is 1/e, degrees.
POSTURE_SCALE_DEG = 30.0
#: At most this many candidates are closed per template (named), and per type (default search).
MAX_CANDIDATES = 6
#: ... with designer controls (fewer candidates meet them; more are tried).
MAX_CANDIDATES_STEERED = 10
DEFAULT_CANDIDATES_PER_TYPE = 3
#: At most this many candidates are closed in a default search (all types; the time bound).
DEFAULT_MAX_CLOSINGS = 30
#: A named template's search closes at most this many more candidates after its first valid one
#: (looking for a better second); the work is bounded by candidate counts, never by the clock.
NAMED_EXTRA_CLOSINGS = 1


# --- closing one candidate ----------------------------------------------------------------------
@dataclass
class Candidate:
    """One closed (and refined) candidate and its check."""

    template: str
    source: str
    label: str
    grasp: Grasp | None
    validity: Any = None
    score: float = -math.inf
    reason: str = ""
    seconds: float = 0.0
    honoured: bool = True
    control_detail: dict[str, Any] = field(default_factory=dict)
    #: the default search's preference (:mod:`grav_design.grasp.natural`): rank (0: none) and
    #: whether it is complete (a preferred type on the handle, or no preference to meet)
    natural: int = 0
    complete: bool = True

    @property
    def ok(self) -> bool:
        return self.grasp is not None and self.validity is not None and bool(self.validity.ok) and self.honoured

    def summary(self) -> dict[str, Any]:
        return {
            "template": self.template,
            "score": None if not math.isfinite(self.score) else round(self.score, 4),
            "valid": self.ok,
            "validity": None if self.validity is None else self.validity.to_dict(),
            "candidate": self.label,
            "source": self.source,
            "seconds": round(self.seconds, 3),
            "reason": self.reason or None,
            "controls": self.control_detail or None,
            "natural_rank": self.natural,
        }


def _close_wrap(hand, obj, tpl, rl, fr, clearance_m, q_ends=None):
    col = collider_for(obj)
    width, centre = local_thickness(col, fr.origin, fr.approach, reach_m=0.15, span=True)
    if not math.isfinite(width):
        return None, "the approach line misses the object"
    if width > MAX_WRAP_M or not (tpl.size_mm[0] <= width * 1000 <= tpl.size_mm[1]):
        return (
            None,
            f"the part is {width * 1000:.0f} mm thick there, and '{tpl.name}' holds {tpl.size_mm[0]:g}-{tpl.size_mm[1]:g} mm",
        )
    along, c2 = local_thickness(col, centre, fr.normal, reach_m=0.15)
    if math.isfinite(along):
        centre = c2
    span = wrap_span_m(hand, tpl)
    if span > 0:
        run, _, _ = _axis_run(col, centre, fr.axis, width)
        if run < span:
            return (
                None,
                f"the part runs {run * 1000:.0f} mm along the axis, shorter than the {span * 1000:.0f} mm the fingers need",
            )
    p_h = _wrap_point(hand, tpl, width, clearance_m, along)
    tilt = math.radians(tpl.axis_tilt_deg)
    axis_h = np.array([math.cos(tilt), 0.0, math.sin(tilt)])
    pose = _pose_from_vectors(p_h, axis_h, np.array([0.0, 1.0, 0.0]), centre, fr.axis, fr.approach)
    q_open, q_end = template_paths(hand, tpl, rl, None)
    if q_ends is not None:
        q_end = _with_closed(q_end, q_ends, rl)
    z_mcp = _z_mcp(hand)
    z_range = (0.25 * z_mcp, 1.0 * z_mcp) if tpl.kind == "wrap" else (0.75 * z_mcp, 1.15 * z_mcp)
    pose_b, q_open2, info = palm_approach(
        hand, obj, pose, q_open, fr.approach, p_h, width, clearance_m, z_range,
        "abducted" if tpl.thumb == "abducted" else "extended",
    )  # fmt: skip
    if pose_b is None:
        return None, "no clear approach"
    placement = {
        "frame": fr.name,
        "candidate": fr.description,
        "width_mm": round(width * 1000, 3),
        "seat_mm": info["travel_mm"],
    }
    att = _finish(hand, obj, tpl, rl, pose_b, q_open2, q_end, clearance_m, placement, False)
    if att.grasp is None or "penetrates" in att.reason:
        return None, att.reason or "no grasp"
    return att.grasp, ""


def _with_closed(q_end: np.ndarray, q_closed: np.ndarray, rl: dict[str, str]) -> np.ndarray:
    """Path ends with the grasping digits' ends taken from an annotated posture."""
    q = np.array(q_end, float)
    for f in FINGERS:
        if rl[f] == "grasping":
            q[FINGER_DOFS[f]] = q_closed[FINGER_DOFS[f]]
    return q


def _close_pinch(hand, obj, tpl, rl, fr, clearance_m, q_ends=None, options: int = 2):
    col = collider_for(obj)
    cands = _pinch_candidates(hand, obj, tpl, fr)
    last = "no part thin enough to pinch there"
    tried = 0
    for pose, direction, label, thumb_closed, width in cands:
        if width > MAX_PINCH_M or not (tpl.size_mm[0] <= width * 1000 <= tpl.size_mm[1]):
            last = f"the part is {width * 1000:.0f} mm thick there, and '{tpl.name}' holds {tpl.size_mm[0]:g}-{tpl.size_mm[1]:g} mm"
            continue
        if tried >= options:
            break
        tried += 1
        q_open, q_end = template_paths(hand, tpl, rl, thumb_closed)
        if q_ends is not None:
            q_end = _with_closed(q_end, q_ends, rl)
        holding = [f for f in FINGERS if rl[f] == "grasping"]
        pose_b, s = _back_off(hand, col, pose, q_open, direction, fingers=holding)
        if pose_b is None:
            last = "no clear placement"
            continue
        placement = {
            "frame": fr.name,
            "candidate": f"{fr.description}; {label}",
            "width_mm": round(width * 1000, 3),
            "back_off_mm": round(s * 1000, 3),
        }
        att = _finish(hand, obj, tpl, rl, pose_b, q_open, q_end, clearance_m, placement, False)
        if att.grasp is not None and "penetrates" not in att.reason:
            return att.grasp, ""
        last = att.reason
    return None, last


def part_point(grasp: Grasp, part: str) -> np.ndarray:
    """Object-frame point of a named hand part: a digit's pad, or the palm proper's centre
    (the middle of the palmar face of the palm slab)."""
    hand = grasp.hand
    W = grasp.wrist_pose
    if part == "palm":
        v = hand.palm.vertices
        p = v[v[:, 1] <= v[:, 1].min() + 1e-6].mean(axis=0)
    else:
        p = hand.elements(np.asarray(grasp.angles)[None], ("pad",))["pad"][0, FINGERS.index(part)]
    return W[:3, :3] @ p + W[:3, 3]


def grip_centre(grasp: Grasp) -> np.ndarray:
    """Object-frame centre of the grip: the mean of the grasping digits' pads and, for palm
    opposition, the palm proper's centre."""
    pts = [part_point(grasp, f) for f in grasp.grasping_fingers]
    if grasp.template and get_template(grasp.template).opposition == "palm":
        pts.append(part_point(grasp, "palm"))
    return np.mean(pts, axis=0)


def controls_met(grasp: Grasp, controls: Controls) -> tuple[bool, dict[str, Any]]:
    """Whether a grasp honours the designer's controls, with the measured numbers."""
    detail: dict[str, Any] = {}
    ok = True
    R = grasp.wrist_pose[:3, :3]
    obj = grasp.object
    if controls.near_m is not None:
        d = float(np.linalg.norm(part_point(grasp, controls.near_part) - controls.near_m)) * 1000
        detail["near_mm"] = round(d, 2)
        ok &= d <= NEAR_TOL_MM
    app = controls.approach
    if app is not None:
        ang = math.degrees(math.acos(float(np.clip(R[:, 1] @ app, -1, 1))))
        detail["approach_deg"] = round(ang, 2)
        ok &= ang <= APPROACH_TOL_DEG
    if controls.roll_deg is not None or controls.slide_mm is not None:
        a = app if app is not None else R[:, 1]
        ref = reference_axis(obj, a)
        x = _perp(R[:, 0], a)
        if controls.roll_deg is not None:
            want = _rot_about(ref, a, controls.roll_deg)
            ang = 180.0 if x is None else math.degrees(math.acos(float(np.clip(x @ want, -1, 1))))
            detail["roll_error_deg"] = round(ang, 2)
            ok &= ang <= ROLL_TOL_DEG
        if controls.slide_mm is not None:
            centre, _, _ = principal_frame(obj)
            s = float((grip_centre(grasp) - centre) @ ref) * 1000
            detail["slide_mm"] = round(s, 2)
            ok &= abs(s - controls.slide_mm) <= SLIDE_TOL_MM
    return bool(ok), detail


def posture_deviation_deg(grasp: Grasp, template: GraspTemplate) -> float:
    """RMS difference (degrees) of the grasping digits' joints from the type's closed posture."""
    q = np.asarray(grasp.angles)
    ref = grasp.hand.clip_to_rom(template.angles("closed"))
    idx = np.concatenate([np.arange(21)[FINGER_DOFS[f]] for f in grasp.grasping_fingers] or [np.arange(21)])
    return float(math.degrees(np.sqrt(np.mean((q[idx] - ref[idx]) ** 2))))


#: Score bonus of a candidate on a part the object names (a built-in's handle or body, a scene
#: node): that is where the object is meant to be held.
NAMED_PART_BONUS = 0.1


def candidate_score(load_factor: float | None, posture_deg: float, palm_on: bool, named_part: bool = False) -> float:
    """Score in [0, 2.1]: 1 when the palm proper is on the object (within the check's 5 mm;
    the default grasp holds the object with the palm towards it), plus grip quality (load
    factor / :data:`LOAD_CAP`, capped) and posture closeness (``exp(-deviation /
    POSTURE_SCALE_DEG)``) weighted :data:`W_SCORE_GRIP` : :data:`W_SCORE_POSTURE`, plus
    :data:`NAMED_PART_BONUS` on a part the object names."""
    lf = 0.0 if load_factor is None or not math.isfinite(load_factor) else float(load_factor)
    return (
        (1.0 if palm_on else 0.0)
        + (NAMED_PART_BONUS if named_part else 0.0)
        + W_SCORE_GRIP * min(max(lf, 0.0), LOAD_CAP) / LOAD_CAP
        + W_SCORE_POSTURE * math.exp(-posture_deg / POSTURE_SCALE_DEG)
    )


def palm_on_object(grasp: Grasp, limit_mm: float = 5.0) -> bool:
    """Whether the palm proper (the slab, not the thenar) is within ``limit_mm`` of the object."""
    pc = grasp.palm_contact or {}
    slab = pc.get("slab_mm")
    return slab is not None and float(slab) <= limit_mm


def _evaluate(
    hand, obj, tpl, rl, cf: CandidateFrame, clearance_m, controls, mass_g, q_ends=None, posture_label="template"
) -> Candidate:
    t0 = time.perf_counter()
    fr = cf.frame
    if tpl.kind in ("wrap", "hook"):
        g, why = _close_wrap(hand, obj, tpl, rl, fr, clearance_m, q_ends)
    else:
        g, why = _close_pinch(hand, obj, tpl, rl, fr, clearance_m, q_ends)
    label = f"{fr.description}, posture: {posture_label}"
    if g is None:
        return Candidate(tpl.name, cf.source, label, None, reason=why, seconds=time.perf_counter() - t0)
    r = refine(
        hand, obj, tpl, rl, g.wrist_pose, g.angles,
        near_m=controls.near_m, near_part=controls.near_part, approach=controls.approach,
    )  # fmt: skip
    if r.energy_after > RESTART_ENERGY:
        # a local minimum (typically the thenar against a broad convex part keeping the palm
        # off): restart with the hand turned about its long axis through the palm's centre,
        # either way, and keep the lowest energy
        pc = hand.palm.vertices.mean(axis=0)
        for deg in (RESTART_ROLL_DEG, -RESTART_ROLL_DEG):
            r2 = refine(
                hand, obj, tpl, rl, _turned(g.wrist_pose, deg, pc), g.angles,
                near_m=controls.near_m, near_part=controls.near_part, approach=controls.approach,
            )  # fmt: skip
            if r2.energy_after < r.energy_after:
                r = r2
    best = None
    # the refined pose first; when it fails its check (the grid misses a part thinner than its
    # spacing, such as a blade), the closed candidate as it was
    options = [(r.wrist_pose, r.angles, True), (g.wrist_pose, into_band(hand, g.angles), False)]
    for pose, q, refined in options:
        contacts, palm = compute_contacts(hand, obj, pose, q)
        placement = dict(g.placement)
        placement.update(
            source="search",
            search_source=cf.source,
            posture=posture_label,
            refined=refined,
            refine={
                "energy_before": round(r.energy_before * 1e6, 4),
                "energy_after": round(r.energy_after * 1e6, 4),
                "wrist_moved_mm": round(r.moved_mm, 3),
                "wrist_rotated_deg": round(r.rotated_deg, 3),
                "terms_after": {k: round(v * 1e6, 4) for k, v in r.terms_after.items()},
            },
        )
        for f in FINGERS:
            if contacts[f]["contact_mm"] is not None:
                contacts[f]["reached"] = bool(
                    rl[f] != "grasping" or contacts[f]["contact_mm"] <= max(clearance_m * 1000, 2.0)
                )
        cand_g = Grasp(hand, obj, pose, q, rl, tpl.name, contacts, placement=placement, notes=[], palm_contact=palm)
        v = check_grasp(cand_g, mass_g=mass_g)
        cand_g.validity = v
        honoured, detail = controls_met(cand_g, controls) if controls.any else (True, {})
        named = cf.source in ("object frame", "named frame") and not fr.description.startswith("automatic")
        score = candidate_score(v.load_factor, posture_deviation_deg(cand_g, tpl), palm_on_object(cand_g), named)
        c = Candidate(tpl.name, cf.source, label, cand_g, v, score, "" if v.ok else v.sentence(), 0.0, honoured, detail)
        if best is None or _rank_key(c) > _rank_key(best):
            best = c
        if c.ok:
            break
    assert best is not None
    best.seconds = time.perf_counter() - t0
    return best


#: A refinement ending above this energy (m², the sum of squared residuals) is restarted turned
#: by :data:`RESTART_ROLL_DEG` about the hand's long axis.
RESTART_ENERGY = 2e-5
RESTART_ROLL_DEG = 15.0


def _turned(pose: np.ndarray, deg: float, about: np.ndarray) -> np.ndarray:
    """``pose`` turned by ``deg`` about the hand's +Z line through the hand-frame point ``about``."""
    a = math.radians(deg)
    m = np.eye(4)
    m[:3, :3] = [[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]]
    m[:3, 3] = about - m[:3, :3] @ about
    return pose @ m


def _rank_key(c: Candidate) -> tuple:
    """Valid and honoured first, then grips that leave a digit free (a GraV is the free digits'
    reach: a grip that needs all five leaves nothing to simulate), then by score; invalid ones by
    how few checks fail. In a default search the types people make on such an object come
    before the score (:mod:`grav_design.grasp.natural`)."""
    nfail = len(c.validity.failed()) if c.validity is not None else 99
    free = c.grasp is not None and bool(c.grasp.free_fingers)
    return (c.ok, c.honoured, free, c.natural, -nfail, c.score)


# --- annotated postures -----------------------------------------------------------------------
_POSTURES: dict[tuple[str, int, str], list[np.ndarray]] = {}


def annotated_postures(data_dir, feix_number: int, hand, limit: int = 2) -> list[np.ndarray]:
    """Joint angles (21,) of up to ``limit`` annotated YCB-Affordance grasps of that Feix type,
    fitted on ``hand`` (their wrist poses are dropped: the posture is carried to the new object
    by the search's placement). Read in place from ``data_dir``; [] without records."""
    if data_dir is None:
        return []
    key = (str(Path(data_dir).resolve()), int(feix_number), hand.name + str(hash(hand)))
    if key in _POSTURES:
        return _POSTURES[key]
    recs = [r for r in read_records(data_dir) if r.taxonomy == int(feix_number)]
    rest = read_rest(data_dir)
    fit_hand = mano_hand(data_dir)
    out = []
    for r in recs[:limit]:
        pts = mano_points(rest, r.mano_pose, r.mano_trans)
        fit = fit_positions(fit_hand, pts, "mano")
        out.append(np.clip(fit["angles"], hand.rom_min, hand.rom_max))
    _POSTURES[key] = out
    return out


# --- the search -------------------------------------------------------------------------------
@dataclass
class SearchResult:
    """All candidates tried (best first) and the winner."""

    candidates: list[Candidate]
    seconds: float
    templates_tried: list[str]
    preference: dict[str, Any] | None = None

    @property
    def valid(self) -> list[Candidate]:
        return [c for c in self.candidates if c.ok]

    @property
    def best(self) -> Candidate | None:
        v = self.valid
        return v[0] if v else None


def _thicknesses_mm(obj) -> tuple[list[float], list[tuple[str, float]]]:
    """The object's principal thicknesses and its frames' widths (name, mm), as sized by
    :func:`types_that_fit`."""
    _, _, ext = principal_frame(obj)
    own, _ = _frames_for(obj, None)
    return [float(e) * 1000 for e in ext], [(f.name, float(f.width_m) * 1000) for f in own if f.width_m > 0]


def types_that_fit(hand, obj) -> list[str]:
    """Templates whose size range contains one of the object's principal thicknesses (or a
    built-in frame's width), in taxonomy order."""
    principal, frames = _thicknesses_mm(obj)
    widths = principal + [w for _, w in frames]
    out = []
    for name, t in TEMPLATES.items():
        if any(t.size_mm[0] <= w <= t.size_mm[1] for w in widths):
            out.append(name)
    return out


def no_type_fits(hand, obj) -> str | None:
    """The refusal of a default grasp when no type's size range fits (its numbers: the object's
    thicknesses and the widest range), or None when some type fits."""
    if types_that_fit(hand, obj):
        return None
    principal, frames = _thicknesses_mm(obj)
    sizes = [f"{w:.0f}" for w in sorted(principal)]
    own = "".join(f"; frame '{n}': {w:.0f} mm" for n, w in frames)
    small = min(TEMPLATES.values(), key=lambda t: t.size_mm[0])
    big = max(TEMPLATES.values(), key=lambda t: t.size_mm[1])
    return (
        f"no grasp type's size range fits '{obj.name}': it is {', '.join(sizes[:-1])} and {sizes[-1]} mm thick "
        f"along its principal axes{own}, and the {len(TEMPLATES)} types hold parts "
        f"{small.size_mm[0]:g}-{big.size_mm[1]:g} mm thick ({small.name} to {big.name})."
    )


def search(
    hand,
    obj,
    templates: Iterable[str] | None = None,
    frame=None,
    clearance_m: float = 0.001,
    roles=None,
    controls: Controls = Controls(),  # noqa: B008 (frozen dataclass, immutable)
    data_dir=None,
    mass_g: float | None = None,
    per_type: int | None = None,
    want: int = 1,
    max_closings: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    stop_valid: int | None = None,
) -> SearchResult:
    """Run the search (module docstring) and return every candidate tried, best first.

    ``templates`` None: the types whose size range fits (:func:`types_that_fit`); first, one
    at a time, the types people make on an object of this shape
    (:func:`grav_design.grasp.natural.preference`), then the palm-opposition ones; the pad
    and side types are tried only when no palm type gave
    a valid grasp, or to fill ``want`` valid candidates (``grasp --list``). A type stops at its
    first valid candidate unless ``want`` > 1. The work is bounded by candidate counts
    (``per_type``, ``max_closings``, :data:`NAMED_EXTRA_CLOSINGS`), never by the clock, so the
    result does not depend on the machine's load. ``stop_valid``: the whole search stops once
    that many valid candidates (of any type) are found.
    """
    t0 = time.perf_counter()
    hand = get_hand(hand)
    obj = get_object(obj)
    named = templates is not None
    names = [get_template(t).name for t in templates] if templates is not None else types_that_fit(hand, obj)
    if max_closings is None:
        max_closings = 10**9 if named else DEFAULT_MAX_CLOSINGS + 6 * (want - 1)
    if per_type is None:
        per_type = (
            (MAX_CANDIDATES_STEERED if controls.any else MAX_CANDIDATES)
            if named and len(names) == 1
            else DEFAULT_CANDIDATES_PER_TYPE
        )
    pref = None if named else natural_preference(obj)
    first = [n for n in pref.types if n in names] if pref is not None else []
    if named:
        phases = [names]
    else:
        # types that hold in every direction with the palm on the object first; a hanging type
        # (the hook, checked only in its hanging direction) goes with the pad and side types
        palm = [
            n
            for n in names
            if get_template(n).opposition == "palm" and get_template(n).feix_number not in HANGING_TYPES
        ]
        # the types people make on such an object first, one at a time, best first
        phases = [[n] for n in first] + [[n for n in palm if n not in first]]
        phases.append([n for n in names if n not in palm and n not in first])
    # a type stops at its first valid candidate (a named one at its second, or after
    # :data:`NAMED_EXTRA_CLOSINGS` more closings without one: the better wins), or when ``want``
    # are asked for, at that many
    enough = max(want, 2 if named else 1)
    extra = NAMED_EXTRA_CLOSINGS if named and want <= 1 else 10**9
    cands: list[Candidate] = []
    done = 0
    for phase in phases:
        queues = []
        for name in phase:
            tpl = get_template(name)
            rl = check_roles(roles, dict(tpl.roles))
            frames = _interleave(candidate_frames(hand, obj, tpl, controls, frame), own_first=bool(obj.frames))
            postures: list[tuple[np.ndarray | None, str]] = [(None, "template")]
            for i, q in enumerate(annotated_postures(data_dir, tpl.feix_number, hand)):
                postures.append((q, f"annotated Feix {tpl.feix_number} #{i}"))
            # the template's posture on the first frames, then the annotated ones, in turn
            work = [(cf, q, lab) for cf in frames for q, lab in postures]
            queues.append((tpl, rl, work))
        total = sum(min(len(w), per_type) for _, _, w in queues)
        closed = {t.name: 0 for t, _, _ in queues}
        pos = {t.name: 0 for t, _, _ in queues}
        found = {t.name: 0 for t, _, _ in queues}
        first_at: dict[str, int] = {}  # closings of a type when its first valid candidate came
        active = True
        while active:
            active = False
            for tpl, rl, work in queues:
                n = tpl.name
                if closed[n] >= per_type or pos[n] >= len(work) or found[n] >= enough:
                    continue
                if n in first_at and closed[n] - first_at[n] >= extra:
                    continue
                if done >= max_closings:
                    active = False
                    break
                active = True
                cf, q_start, lab = work[pos[n]]
                pos[n] += 1
                c = _evaluate(hand, obj, tpl, rl, cf, clearance_m, controls, mass_g, q_start, lab)
                cands.append(c)
                if pref is not None and c.grasp is not None:
                    c.natural, c.complete = pref.rank(n, grip_centre(c.grasp))
                if c.grasp is not None:
                    closed[n] += 1
                    done += 1
                    if progress is not None:
                        progress(done, total)
                if c.ok and c.complete:
                    found[n] += 1
                    first_at.setdefault(n, closed[n])
                    if stop_valid is not None and sum(x.ok for x in cands) >= stop_valid:
                        active = False
                        break
        if sum(c.ok and c.complete for c in cands) >= want or done >= max_closings:
            break
    cands.sort(key=_rank_key, reverse=True)
    return SearchResult(cands, time.perf_counter() - t0, names, None if pref is None else pref.to_dict())


def refusal(result: SearchResult, obj_name: str, named: bool, others: Iterable[str] = ()) -> str:
    """One sentence when nothing valid was found: the best candidate's failed check with its
    number, and the templates that did produce valid grasps (those of a default search, or
    ``others``: found by :func:`valid_alternatives` for a named template)."""
    tried = [c for c in result.candidates if c.grasp is not None]
    ok_types = sorted({c.template for c in result.candidates if c.ok} | set(others))
    what = (
        f"'{result.templates_tried[0]}'" if named and len(result.templates_tried) == 1 else "any type whose size fits"
    )
    if not tried:
        reasons = [c.reason for c in result.candidates if c.reason]
        why = reasons[0] if reasons else "no candidate placement"
        if not result.candidates:
            if not result.templates_tried:
                return f"no grasp type's size range fits '{obj_name}' (none holds a part of its thicknesses)."
            why = "no candidate placement fits the types' size ranges"
        tail = f"; valid grasps came from {', '.join(ok_types)}" if ok_types else ""
        return f"no valid grasp of {what} on '{obj_name}': {why.rstrip('.')}{tail}."
    best = tried[0]
    if best.validity is not None and best.validity.failed():
        f = best.validity.failed()[0]
        msg = f"in the best candidate ({best.template}) {f.phrase()}"
    elif not best.honoured:
        msg = f"the best candidate ({best.template}) does not honour the designer controls ({best.control_detail})"
    else:
        msg = best.reason
    tail = f"; valid grasps came from {', '.join(ok_types)}" if ok_types else ""
    return f"no valid grasp of {what} on '{obj_name}': {msg}{tail}."


#: Closings spent looking for another valid type when a named template has none (the search
#: stops at the first valid one: the refusal names a type that works, not every one).
ALTERNATIVE_CLOSINGS = 4


def valid_alternatives(
    hand, obj, skip: str, frame=None, clearance_m: float = 0.001, roles=None, mass_g=None
) -> list[str]:
    """A type that does give a valid grasp on ``obj`` (a short default search: one candidate per
    type, at most :data:`ALTERNATIVE_CLOSINGS` closings, stopping at the first valid one), for a
    refusal of ``skip``."""
    res = search(
        hand, obj, None, frame, clearance_m, roles, Controls(), None, mass_g,
        per_type=1, max_closings=ALTERNATIVE_CLOSINGS, stop_valid=1,
    )  # fmt: skip
    return sorted({c.template for c in res.valid if c.template != skip})


def grasp_search(
    hand,
    obj,
    template=None,
    *,
    frame=None,
    clearance_m: float = 0.001,
    roles=None,
    near_mm=None,
    near_part=None,
    approach=None,
    roll_deg=None,
    slide_mm=None,
    data_dir=None,
    mass_g: float | None = None,
    allow_invalid: bool = False,
) -> Grasp:
    """The best valid grasp found by the search.

    Parameters
    ----------
    hand, obj : Hand / preset, GraspObject / name / path
    template : str, optional — one Feix template; None: every type whose size range fits,
        ranked by score (grip quality and closeness to the type's posture)
    frame : a grasp frame name to search at only
    near_mm, near_part, approach, roll_deg, slide_mm : designer controls (:class:`Controls`)
    data_dir : folder holding ``ycb_affordance/`` (annotated postures of the same type), optional
    mass_g : the object's mass for the holding check, grams (default: the check's own)
    allow_invalid : return the best candidate even if it fails its check (said in ``notes``)

    Returns
    -------
    Grasp — ``placement["search"]`` records the candidates tried, the score and the time;
    ``grasp.validity`` the check.

    Raises
    ------
    GravError — one sentence when no valid candidate exists (:func:`refusal`).
    """
    controls = make_controls(near_mm, near_part, approach, roll_deg, slide_mm)
    if template is not None:
        get_template(template)  # an unknown name is said before the object is built or loaded
    hand = get_hand(hand)
    obj = get_object(obj)
    key = search_key(hand, obj, template, frame, clearance_m, roles, controls, data_dir, mass_g, allow_invalid)
    # a repeated call is answered from the disk cache (grasps/, grav_design.grasp.cached)
    return cached_template_grasp(
        key,
        hand,
        obj,
        lambda: _grasp_search(
            hand, obj, template, frame, clearance_m, roles, controls, data_dir, mass_g, allow_invalid
        ),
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
    data_dir=None,
) -> Grasp:
    """A grasp of a Feix template that passes the validity check.

    First the template's own placement at the object's grasp frames
    (:func:`grav_design.grasp.auto.grasp_from_template`: place, back off, seat, close the digits);
    when the validity check (:mod:`grav_design.grasp.validity`) refuses it, or no frame takes it,
    the grasp search (:func:`grasp_search`) looks for the best valid grasp of the same template
    (with no ``template``: of every type whose size range fits), and its note says why. A
    placement that passes stays exactly the grasp it was before the search existed.

    This is the grasp of ``grav-design grasp --template T``, ``simulate --grasp T``, the demo,
    batch template jobs and the server's template requests.

    Parameters
    ----------
    hand, obj, template, frame, clearance_m, roles, mass_g
        As for :func:`grav_design.grasp.auto.grasp_from_template`.
    wrist_pose, back_off, require_all
        A given wrist pose is the template's placement only (no search): the pose is yours.
    allow_invalid : bool
        Return the template's own placement even when it fails its check (no search; it says so
        in ``notes``), e.g. to study the placement itself.
    data_dir : folder holding ``ycb_affordance/``, optional
        Annotated postures of the same Feix type for the search's candidates.

    Returns
    -------
    Grasp with ``validity``; ``placement["search"]`` when the search found it.

    Raises
    ------
    GravError
        One sentence: the search's refusal (the best candidate's failed check and its number).

    Examples
    --------
    >>> import grav_design as gd
    >>> grasp = gd.grasp_from_template("adult-male-50", "knife", "index_finger_extension")
    >>> grasp
    Grasp(hand='adult-male-50', object='knife', template='index_finger_extension', free=('thumb', 'index'))
    >>> grasp.validity.ok, grasp.placement["frame"]
    (True, 'handle')
    >>> wrap = gd.grasp_from_template("adult-male-50", "knife", "medium_wrap")  # its placement: thenar in the handle
    >>> wrap.validity.ok, wrap.placement["source"]
    (True, 'search')
    """
    if wrist_pose is not None or allow_invalid:
        try:
            return place_template(
                hand, obj, template, frame=frame, wrist_pose=wrist_pose, clearance_m=clearance_m, roles=roles,
                back_off=back_off, require_all=require_all, allow_invalid=allow_invalid, mass_g=mass_g,
            )  # fmt: skip
        except GravError:
            # the default placement tries only its frames' suggested types: say why none fits
            if template is None and wrist_pose is None and frame is None:
                msg = no_type_fits(get_hand(hand), get_object(obj))
                if msg is not None:
                    raise GravError(msg) from None
            raise
    try:
        return place_template(
            hand, obj, template, frame=frame, clearance_m=clearance_m, roles=roles, require_all=require_all,
            mass_g=mass_g,
        )  # fmt: skip
    except GravError as exc:
        first = str(exc).split("; pass allow_invalid")[0].rstrip(".")
    g = grasp_search(
        hand, obj, template, frame=frame, clearance_m=clearance_m, roles=roles, data_dir=data_dir, mass_g=mass_g,
    )  # fmt: skip
    g.notes = [*g.notes, f"found by the grasp search: the template's own placement was refused ({first})"]
    return g


def search_key(hand, obj, template, frame, clearance_m, roles, controls, data_dir, mass_g, allow_invalid) -> str | None:
    """Disk-cache key of a search (None when an argument has no exact record)."""
    base = template_key(hand, obj, template, frame, None, clearance_m, roles, False, True)
    if base is None:
        return None
    data = None
    if data_dir is not None:
        try:
            g, _ = data_paths(data_dir)
            st = g.stat()
            data = [str(g.resolve()), st.st_size, st.st_mtime_ns]
        except (GravError, OSError):
            return None

    def vec(v):
        return None if v is None else cache.exact_floats(np.asarray(v, float))

    return cache.key_of(
        {
            "kind": "grasp search",
            "base": base,
            "near_m": vec(controls.near_m),
            "near_part": controls.near_part,
            "approach": vec(controls.approach),
            "roll_deg": None if controls.roll_deg is None else cache.exact_floats([controls.roll_deg]),
            "slide_mm": None if controls.slide_mm is None else cache.exact_floats([controls.slide_mm]),
            "data": data,
            "mass_g": None if mass_g is None else cache.exact_floats([float(mass_g)]),
            "allow_invalid": bool(allow_invalid),
        }
    )


def _grasp_search(hand, obj, template, frame, clearance_m, roles, controls, data_dir, mass_g, allow_invalid) -> Grasp:
    """:func:`grasp_search` after its arguments are resolved, without the disk cache."""
    res = search(
        hand,
        obj,
        None if template is None else [template],
        frame,
        clearance_m,
        roles,
        controls,
        data_dir,
        mass_g,
    )
    best = res.best
    if best is None:
        if allow_invalid:
            tried = [c for c in res.candidates if c.grasp is not None]
            if tried:
                c = tried[0]
                assert c.grasp is not None
                _annotate(c, res)
                return validate(c.grasp, allow_invalid=True, mass_g=mass_g)
        if template is None and not res.templates_tried:
            msg = no_type_fits(hand, obj)
            if msg is not None:
                raise GravError(msg)
        others: list[str] = []
        if template is not None and not controls.any:
            others = valid_alternatives(hand, obj, get_template(template).name, frame, clearance_m, roles, mass_g)
        raise GravError(refusal(res, obj.name, template is not None, others))
    assert best.grasp is not None
    _annotate(best, res)
    return best.grasp


def _annotate(c: Candidate, res: SearchResult) -> None:
    g = c.grasp
    assert g is not None
    g.placement["search"] = {
        "score": None if not math.isfinite(c.score) else round(c.score, 4),
        "candidates_tried": len(res.candidates),
        "valid_candidates": len(res.valid),
        "templates_tried": res.templates_tried,
        "seconds": round(res.seconds, 3),
        "controls": c.control_detail or None,
        "preference": res.preference,
    }


def list_candidates(
    hand,
    obj,
    template=None,
    *,
    n: int = 5,
    frame=None,
    clearance_m: float = 0.001,
    roles=None,
    near_mm=None,
    near_part=None,
    approach=None,
    roll_deg=None,
    slide_mm=None,
    data_dir=None,
    mass_g: float | None = None,
) -> tuple[list[dict[str, Any]], Grasp | None]:
    """The ``n`` best valid candidates of the search, best first (``grasp --list N``).

    Returns
    -------
    (rows, best) — per candidate ``rank``, ``template``, ``score``, ``validity``
    (``{"ok", "checks"}``), ``candidate``, ``source``, ``seconds``, ``controls``; and the best
    candidate's Grasp. Raises GravError (:func:`refusal`) when none is valid.
    """
    controls = make_controls(near_mm, near_part, approach, roll_deg, slide_mm)
    hand = get_hand(hand)
    obj = get_object(obj)
    res = search(
        hand,
        obj,
        None if template is None else [template],
        frame,
        clearance_m,
        roles,
        controls,
        data_dir,
        mass_g,
        want=n,
    )
    valid = res.valid[:n]
    if not valid:
        raise GravError(refusal(res, obj.name, template is not None))
    rows = []
    for i, c in enumerate(valid):
        d = c.summary()
        d["rank"] = i + 1
        rows.append(d)
    best = valid[0].grasp
    assert best is not None
    _annotate(valid[0], res)
    return rows, best
