"""Closing the hand on an object: digits closed along their paths by conservative advancement,
the hand backed off and seated, the palm brought to the part. Part of
:mod:`grav_design.grasp.auto` (which re-exports every name here; docs/grasps.md "Automatic
grasp", steps 2-4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.contact import collider_for, transform_points
from grav_design.hand.names import DOFS, FINGER_DOFS, SEGMENTS


# --- per-finger kinematic helpers ------------------------------------------------------------
def _joint_of(finger: str) -> np.ndarray:
    """For each DOF column of ``finger``, the index (0, 1, 2) of the joint it rotates."""
    return np.array([0, 0, 1, 1, 2]) if finger == "thumb" else np.array([0, 0, 1, 2])


def _rho(hand, finger: str) -> np.ndarray:
    """(3,) metres: length of the chain beyond each joint (bounds |point - joint|)."""
    L = [hand.segment_length[(finger, s)] for s in SEGMENTS[finger]]
    return np.array([sum(L[j:]) for j in range(3)])


def _finger_caps(
    hand, finger: str, q: np.ndarray, pose: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    caps = hand.finger_capsules(finger, q)
    a = transform_points(pose, caps.a[0])
    b = transform_points(pose, caps.b[0])
    seg_idx = np.array([SEGMENTS[finger].index(s) for s in caps.segment], dtype=int)
    return a, b, caps.radius, seg_idx


@dataclass
class FingerClose:
    """Result of closing one digit."""

    finger: str
    q: np.ndarray  # final finger DOFs, radians
    distance: float  # closest signed distance of the digit to the object, metres
    segment: str | None
    reached: bool  # within the clearance
    iterations: int


def close_finger(
    hand, obj, pose, finger, q_open, q_end, clearance_m=0.001, staged=True, max_iter=4000, q_more=None
) -> FingerClose:
    """Move one digit from ``q_open`` towards ``q_end`` until it is within the clearance.

    Parameters
    ----------
    hand : Hand
    obj : GraspObject or trimesh.Trimesh
    pose : (4, 4) wrist pose, hand -> object, metres
    finger : str
    q_open, q_end : (k,) float, radians — that digit's DOFs (clipped into the RoM)
    clearance_m : float
        Stop when the moving segments come this close to the surface.
    staged : bool
        Freeze the joints proximal to a segment that touched and keep closing the distal ones.
    max_iter : int
    q_more : (k,) float, optional
        A further waypoint (typically every flexion at its RoM maximum) followed when the
        digit reaches ``q_end`` without touching: the path then really ends at the RoM.

    Returns
    -------
    FingerClose
        ``reached`` is False when the path ended (RoM limit) outside the clearance.

    Raises
    ------
    GravError
        When the digit already penetrates at ``q_open``.
    """
    col = collider_for(obj)
    sl = FINGER_DOFS[finger]
    lo, hi = hand.rom_min[sl], hand.rom_max[sl]
    waypoints = [np.clip(np.asarray(q_open, float), lo, hi), np.clip(np.asarray(q_end, float), lo, hi)]
    if q_more is not None:
        waypoints.append(np.clip(np.asarray(q_more, float), lo, hi))
    jof = _joint_of(finger)
    rho = _rho(hand, finger)
    q = waypoints[0].copy()
    a, b, r, seg_idx = _finger_caps(hand, finger, q, pose)
    if len(seg_idx) == 0:  # nothing left of this digit
        return FingerClose(finger, q, math.inf, None, False, 0)
    d = col.capsule_distances(a, b, r, check_inside=True, depth=False)
    if d.min() <= 0.0:
        d = col.capsule_distances(a, b, r, check_inside=True)
        i = int(np.argmin(d))
        raise GravError(
            f"the {finger} {SEGMENTS[finger][seg_idx[i]]} segment penetrates the object by "
            f"{-d[i] * 1000:.2f} mm before closing."
        )
    active = np.ones(len(q), dtype=bool)
    moving = np.ones(len(seg_idx), dtype=bool)
    last = int(seg_idx.max())
    # anatomical joint model: a finger's DIP follows its PIP within the band |DIP − k·PIP| <= tol
    # (absolute angles), also after a touching middle phalanx froze the PIP (staged closing)
    band = None
    if finger != "thumb" and hand.joint_model == "anatomical" and not (hand.locked[sl][2] or hand.locked[sl][3]):
        band = (float(hand.dip_pip_ratio), float(hand.dip_pip_tolerance))
    it = 0
    target = 0.5 * clearance_m
    done = False
    for leg in range(1, len(waypoints)):
        q0 = q.copy()
        dq = np.where(active, waypoints[leg] - q0, 0.0)
        t = 0.0
        while it < max_iter:
            it += 1
            dm = float(d[moving].min()) if moving.any() else math.inf
            if dm <= clearance_m:
                k_hit = int(seg_idx[moving][np.argmin(d[moving])])
                if staged and k_hit < last:
                    active &= jof > k_hit
                    moving &= seg_idx > k_hit
                    dq = np.where(active, dq, 0.0)
                    if active.any() and moving.any():
                        continue
                done = True
                break
            mov = active & (np.abs(dq) > 0)
            if t >= 1.0 or not mov.any():
                break
            v = float(np.sum(np.abs(dq[mov]) * rho[jof[mov]]))
            t = min(1.0, t + (dm - target) / v)
            q[mov] = q0[mov] + t * dq[mov]
            if band is not None:  # the DIP stays in the DIP-PIP band (docs/hand.md "Joint models")
                q[3] = min(max(q[3], band[0] * q[2] - band[1]), band[0] * q[2] + band[1])
            a, b, r, seg_idx = _finger_caps(hand, finger, q, pose)
            d_new = col.capsule_distances(a, b, r, check_inside=False)
            d = np.where(moving, d_new, d)
        if done or it >= max_iter:
            break
    i = int(np.argmin(d))
    dmin = float(d[i])
    return FingerClose(finger, q, dmin, SEGMENTS[finger][seg_idx[i]], dmin <= clearance_m + 1e-9, it)


def _free_start(hand, col, pose, finger, q_open):
    """First clear start pose of a free digit: the pre-shape, the zero pose, or straight and
    extended (flexions at their RoM minimum); None if all penetrate."""
    sl = FINGER_DOFS[finger]
    ext = np.array(q_open, float)
    for j, dof in enumerate(DOFS[sl]):
        ext[j] = hand.rom_min[sl.start + j] if dof.endswith(":flexion") else 0.0
    for q in (np.asarray(q_open, float), np.zeros(len(ext)), ext):
        q = np.clip(q, hand.rom_min[sl], hand.rom_max[sl])
        a, b, r, seg = _finger_caps(hand, finger, q, pose)
        if len(seg) == 0 or col.capsule_distances(a, b, r, depth=False).min() > 0:
            return q
    return None


def _full_flexion(hand, finger: str, q_end: np.ndarray) -> np.ndarray:
    """``q_end`` with every flexion DOF of the digit at its RoM maximum (abductions kept)."""
    sl = FINGER_DOFS[finger]
    q = np.array(q_end, float)
    for j, dof in enumerate(DOFS[sl]):
        if dof.endswith(":flexion"):
            q[j] = hand.rom_max[sl.start + j]
    return q


def _hand_capsules(hand, pose, angles, fingers=None, caps=None):
    """Axis ends (object frame) and radii of the capsules of ``fingers`` (default all);
    ``caps``: ``hand.capsules(angles)`` when the caller has it (a loop moving one posture)."""
    caps = hand.capsules(angles) if caps is None else caps
    sel = np.ones(len(caps.radius), bool) if fingers is None else np.isin(caps.finger, list(fingers))
    return transform_points(pose, caps.a[0][sel]), transform_points(pose, caps.b[0][sel]), caps.radius[sel]


def _hand_distance(hand, col, pose, angles, check_inside=True, fingers=None, caps=None) -> float:
    """Smallest signed distance of the hand (capsules of ``fingers`` (default all), palm);
    penetration gives -1e-9."""
    a, b, r = _hand_capsules(hand, pose, angles, fingers, caps)
    d = col.capsule_distances(a, b, r, check_inside=check_inside, depth=False)
    palm = col.palm_distance(hand.palm.vertices, pose, check_inside=check_inside, depth=False)
    return float(min(d.min() if len(d) else math.inf, palm))


def _hand_clear(hand, col, pose, angles, fingers=None, caps=None) -> bool:
    """``_hand_distance(...) > 0`` (no capsule of ``fingers`` (default all) and not the palm
    touches or lies inside the object), answered with early exits: the capsules first, the
    palm only when they are clear (tests/test_grasp_auto.py checks the two agree)."""
    return col.capsules_clear(*_hand_capsules(hand, pose, angles, fingers, caps)) and col.palm_clear(
        hand.palm.vertices, pose
    )


def _back_off(hand, col, pose, angles, direction, max_m=0.35, tol_m=5e-5, fingers=None):
    """Translate along ``direction`` until the hand (palm + ``fingers``) is clear; returns (pose, distance)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)

    def moved(s):
        p = pose.copy()
        p[:3, 3] += s * d
        return p

    caps = hand.capsules(angles)  # one posture moved: its capsules once (hand frame)
    if _hand_clear(hand, col, pose, angles, fingers=fingers, caps=caps):
        return pose, 0.0
    lo, s = 0.0, 0.002
    while s <= max_m and not _hand_clear(hand, col, moved(s), angles, fingers=fingers, caps=caps):
        lo, s = s, (s + 0.002 if s < 0.02 else s * 1.4)
    if s > max_m:
        return None, math.inf
    hi = s
    while hi - lo > tol_m:
        mid = 0.5 * (lo + hi)
        if _hand_clear(hand, col, moved(mid), angles, fingers=fingers, caps=caps):
            hi = mid
        else:
            lo = mid
    return moved(hi), hi


def _seat(hand, col, pose, angles, direction, clearance_m, max_m, fingers=None):
    """Advance along ``direction`` by conservative advancement until within the clearance."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    s = 0.0
    p = pose.copy()
    caps = hand.capsules(angles)  # one posture moved: its capsules once (hand frame)
    dist = _hand_distance(hand, col, p, angles, check_inside=False, fingers=fingers, caps=caps)
    for _ in range(400):
        if dist <= clearance_m or s >= max_m:
            break
        step = min(dist - 0.5 * clearance_m, max_m - s)
        s += step
        p = pose.copy()
        p[:3, 3] += s * d
        dist = _hand_distance(hand, col, p, angles, check_inside=False, fingers=fingers, caps=caps)
    return p, s, dist


def _rx(theta: float) -> np.ndarray:
    c, s_ = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]])


def _shifted(pose: np.ndarray, p_h: np.ndarray, dz_m: float, tilt_rad: float) -> np.ndarray:
    """``pose`` with the part moved ``dz_m`` distally along the palm (hand +Z) and the hand
    tilted by ``tilt_rad`` about the hand-X line through ``p_h`` (distal palm towards the part)."""
    m = np.eye(4)
    m[:3, :3] = _rx(tilt_rad)
    m[:3, 3] = p_h - m[:3, :3] @ p_h + np.array([0.0, 0.0, -dz_m])
    return pose @ m


def _palm_seat(hand, col, pose, angles, direction, clearance_m, start_m):
    """Approach along ``-direction`` from ``start_m`` back until any hand part is within the
    clearance (every capsule and the palm count). Returns (pose, travel_m, palm_gap_m) or None."""
    d = _unit(direction)
    p0 = pose.copy()
    p0[:3, 3] += start_m * d
    if not _hand_clear(hand, col, p0, angles):
        p0, extra = _back_off(hand, col, p0, angles, d)
        if p0 is None:
            return None
        start_m += extra
    p, s, _ = _seat(hand, col, p0, angles, -d, clearance_m, max_m=start_m + 0.05)
    gap = col.palm_distance(hand.palm.vertices, p, check_inside=False, depth=False)
    return p, s, float(gap)


#: Palm-opposition placements: the part slides along the palm in these steps (metres) and the
#: hand tilts in these steps (radians) until the palm touches it.
PALM_SLIDE_M = 0.008
PALM_TILT_RAD = math.radians(12.0)
#: At most this many (slide, tilt) trials per placement.
PALM_TRIALS = 8


#: Thumb pre-shapes tried while the palm approaches (CMC flexion, CMC abduction, MCP flexion,
#: MCP abduction, IP flexion; degrees, within the anatomical thumb's range: CMC abduction
#: 0-55): palmar-abducted to the limit, out of the way of a part lying across the palm, and
#: extended radially, adducted (for broad flat faces), and, when neither lets the palm touch,
#: extended at all three joints and abducted 40 deg: held out beside a part narrower than
#: the palm (the anatomical thumb lies palmar of the palm plane even adducted, so on such a
#: part the adducted thumb lands on the part before the palm does).
THUMB_APPROACH_DEG = {
    "abducted": (0.0, 55.0, 0.0, 0.0, 0.0),
    "extended": (-20.0, 0.0, 0.0, 0.0, 0.0),
    "radial": (-25.0, 40.0, -10.0, 0.0, -10.0),
}


def palm_approach(hand, obj, pose, angles, direction, p_h, width, clearance_m, z_range, thumb_first="abducted"):
    """Approach until the palm touches.

    The hand (pre-shape ``angles``, fingers straight) is moved back along ``direction`` and
    advanced towards the part by conservative advancement until a hand part is within the
    clearance. When that part is not the palm (the thenar, i.e. the thumb metacarpal bulging
    below the palm, or the thumb lying along the part), the thumb pre-shape is changed
    (``THUMB_APPROACH_DEG``, the template's kind first), the part is slid along the palm in
    ``PALM_SLIDE_M`` steps (its hand-frame Z kept within ``z_range``) and the hand tilted
    (distal palm towards the part) in ``PALM_TILT_RAD`` steps, nearest first, until the palm is
    within the clearance (+ 0.5 mm); otherwise the closest placement is kept.

    Returns
    -------
    (pose, angles, info) or (None, None, reason). ``angles`` is the pre-shape with the thumb
    used; ``info`` has ``palm_gap_mm``, ``slide_mm``, ``tilt_deg``, ``travel_mm`` (how far the
    hand advanced from its clear start) and ``thumb`` (the thumb pre-shape's name).
    """
    col = collider_for(obj)
    z0 = float(p_h[2])
    trials = []
    for k in range(-6, 7):
        dz = k * PALM_SLIDE_M
        if not (z_range[0] <= z0 + dz <= z_range[1]) and k != 0:
            continue
        for j in range(0, 3):
            trials.append((abs(k) + 1.5 * j, dz, j * PALM_TILT_RAD))
    trials.sort(key=lambda x: x[0])
    sl = FINGER_DOFS["thumb"]
    names = [thumb_first] + [n for n in THUMB_APPROACH_DEG if n != thumb_first]
    best = None
    start = 0.5 * width + 0.02
    for name in names:
        q = np.array(angles, float)
        q[sl] = np.radians(THUMB_APPROACH_DEG[name])
        q = hand.clip_to_rom(q)
        for _, dz, tilt in trials[:PALM_TRIALS]:
            res = _palm_seat(hand, col, _shifted(pose, p_h, dz, tilt), q, direction, clearance_m, start)
            if res is None:
                continue
            p, travel, gap = res
            if best is None or gap < best[3] - 1e-6:
                best = (p, q, (dz, tilt, travel, name), gap)
            if gap <= clearance_m + 0.0005:
                break
        if best is not None and best[3] <= clearance_m + 0.0005:
            break
    if best is None:
        return None, None, "no clear approach"
    p, q, (dz, tilt, travel, name), gap = best
    return (
        p,
        q,
        {
            "palm_gap_mm": round(gap * 1000, 3),
            "slide_mm": round(dz * 1000, 3),
            "tilt_deg": round(math.degrees(tilt), 3),
            "travel_mm": round(travel * 1000, 3),
            "thumb": name,
        },
    )


# --- template paths ---------------------------------------------------------------------------


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)
