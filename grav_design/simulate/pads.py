"""Pad-to-pad opposition and the Kapandji score of a free hand (docs/hand.md "Pads", issue 25).

A digit's pad is the palmar half of its tip sphere (``Hand.finger_pads``: point and normal).
Two digits oppose pad to pad when

- their fingertip capsules' surfaces are within :data:`PAD_GAP_MAX_MM` (1 mm) of each other,
- no pair of their segments overlaps by more than :data:`PAD_OVERLAP_MAX_MM` (0.5 mm, a light
  pulp compression), and
- the contact lies on both pads: the contact direction (between the closest points of the
  two fingertip capsules' axes) is within :data:`PAD_FACING_MAX_DEG` (45°) of each pad's normal.

``best_oppositions`` searches the reachable configurations of a free-hand GraV (every thumb
configuration against every configuration of the finger, through their pad points) for the
best such contact per finger; ``kapandji_score`` scores the thumb tip's reach over the ten
Kapandji positions. Arrays are metres/radians inside; the reported numbers mm/degrees.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from grav_design.grasp.orders import MEDIAPIPE_ORDER
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGER_JOINTS, FINGERS, JOINTS
from grav_design.simulate.padgeometry import (  # the rule's limits and geometry (re-exported here)
    PAD_FACING_MAX_DEG,
    PAD_GAP_MAX_MM,
    PAD_OVERLAP_MAX_MM,
    closest_points,
)
from grav_design.simulate.problem import FingerProblem, Scene
from solvers.geometry import capsule_set_clearance
from solvers.pinch import close_pairs

#: Candidate pairs: pad points closer than this are examined, metres.
PAD_SEARCH_RADIUS_M = 0.008


def _angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", u, v), -1.0, 1.0)))


class DigitGeometry:
    """Capsules and pad normals of many configurations of one digit (computed once, indexed)."""

    def __init__(self, hand, finger: str, q: np.ndarray):
        k = FINGER_DOFS[finger].stop - FINGER_DOFS[finger].start
        self.finger = finger
        self.q = np.asarray(q, dtype=np.float64).reshape(-1, k)
        caps = hand.finger_capsules(finger, self.q)
        self.a, self.b, self.radius = caps.a, caps.b, np.asarray(caps.radius, dtype=np.float64)
        self.pad, self.normal, _, _ = hand.finger_pads(finger, self.q)


def contacts_between(
    t: DigitGeometry, f: DigitGeometry, i: np.ndarray, j: np.ndarray, prefilter: bool = False
) -> dict[str, np.ndarray]:
    """Pad-to-pad contact measures of thumb configurations ``t.q[i]`` against ``f.q[j]``.

    With ``prefilter`` only the pairs that can still be reached (tip gap, tip overlap and
    facing within the criteria), or else the 2000 with the best tip measures, are kept (the
    segment-pair overlap is the expensive part); ``index`` gives the kept rows.

    Returns
    -------
    dict of (N,) arrays: ``gap_mm`` (surface distance of the two fingertip capsules, < 0 when
    they overlap), ``overlap_mm`` (the deepest overlap of any segment pair of the two digits,
    >= 0), ``facing_thumb_deg`` / ``facing_finger_deg`` (each pad normal against the contact
    direction), ``facing_deg`` (the larger), ``contact`` (N, 3) metres (the midpoint of the two
    surface points), ``index`` (N,) rows of ``i`` / ``j``.
    """
    i, j = np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64)
    pt, pf = closest_points(t.a[i, -1], t.b[i, -1], f.a[j, -1], f.b[j, -1])
    v = pf - pt
    d = np.linalg.norm(v, axis=1)
    u = v / np.maximum(d, 1e-12)[:, None]
    rt, rf = float(t.radius[-1]), float(f.radius[-1])
    gap = (d - rt - rf) * 1000.0
    ft = _angle_deg(t.normal[i], u)
    ff = _angle_deg(f.normal[j], -u)
    idx = np.arange(len(i))
    if prefilter and len(i):
        ok = (gap <= PAD_GAP_MAX_MM) & (gap >= -PAD_OVERLAP_MAX_MM) & (np.maximum(ft, ff) <= PAD_FACING_MAX_DEG)
        idx = np.flatnonzero(ok)
        if len(idx) == 0:
            tip = _score({"gap_mm": gap, "overlap_mm": np.maximum(-gap, 0.0), "facing_deg": np.maximum(ft, ff)})
            idx = np.argsort(tip)[:2000]
    ii, jj = i[idx], j[idx]
    clear = capsule_set_clearance(t.a[ii], t.b[ii], t.radius, f.a[jj], f.b[jj], f.radius)
    contact = 0.5 * ((pt[idx] + rt * u[idx]) + (pf[idx] - rf * u[idx]))
    return {
        "gap_mm": gap[idx],
        "overlap_mm": np.maximum(-clear, 0.0) * 1000.0,
        "facing_thumb_deg": ft[idx],
        "facing_finger_deg": ff[idx],
        "facing_deg": np.maximum(ft[idx], ff[idx]),
        "contact": contact,
        "index": idx,
    }


def pad_contacts(hand, finger: str, qt: np.ndarray, qf: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`contacts_between` of thumb configurations ``qt`` (N, 5) and ``qf`` (N, k), row by row."""
    t, f = DigitGeometry(hand, "thumb", qt), DigitGeometry(hand, finger, qf)
    n = np.arange(len(t.q))
    return contacts_between(t, f, n, n)


def reached_mask(m: dict[str, np.ndarray]) -> np.ndarray:
    """(N,) bool: the pad-to-pad criteria of the module docstring."""
    return (
        (m["gap_mm"] <= PAD_GAP_MAX_MM)
        & (m["overlap_mm"] <= PAD_OVERLAP_MAX_MM)
        & (m["facing_deg"] <= PAD_FACING_MAX_DEG)
    )


def _score(m: dict[str, np.ndarray]) -> np.ndarray:
    """Lower is better: 0 penalties for a reached pair, then facing; else the misses in mm / 10°."""
    miss = (
        np.maximum(m["gap_mm"] - PAD_GAP_MAX_MM, 0.0)
        + np.maximum(m["overlap_mm"] - PAD_OVERLAP_MAX_MM, 0.0)
        + np.maximum(m["facing_deg"] - PAD_FACING_MAX_DEG, 0.0) / 10.0
    )
    return np.where(miss > 0, 1000.0 + miss, m["facing_deg"] / 100.0 + np.abs(m["gap_mm"]) / 10.0)


def digit_configurations(grav, finger: str) -> np.ndarray:
    """Distinct reachable configurations (n, k) radians of ``finger`` in a GraV (its own points)."""
    sel = np.asarray(grav.finger_mask(finger))
    q = np.asarray(grav.joint_angles, dtype=np.float64)[sel][:, FINGER_DOFS[finger]]
    if len(q) == 0:
        return q
    return np.unique(q, axis=0)


def _pose_rows(hand, base: np.ndarray, qt: np.ndarray, finger: str, qf: np.ndarray) -> tuple[dict, dict]:
    q = np.array(base, dtype=np.float64)
    q[FINGER_DOFS["thumb"]] = qt
    q[FINGER_DOFS[finger]] = qf
    angles = {d: round(math.degrees(float(q[i])), 4) for i, d in enumerate(DOFS)}
    pos = hand.fk(q)
    joints = {name: [round(float(v) * 1000.0, 3) for v in p] for name, p in zip(MEDIAPIPE_ORDER, pos)}
    return angles, joints


#: Local refinement of the lattice's best configurations (the lattice step, 5° by default,
#: moves a fingertip several mm): rounds of random perturbations within these half-widths, deg.
REFINE_RADII_DEG: tuple[float, ...] = (2.5, 1.25, 0.6, 0.3)
#: Perturbations per kept configuration and round; configurations kept per round.
REFINE_SAMPLES = 48
REFINE_KEEP = 24


class _Validity:
    """Validity of any configuration of one digit in the free hand: the simulator's own tests
    (RoM, joint model, palm, thenar and the other digits at the grasp pose, contact tolerance)."""

    def __init__(self, grasp, finger: str):
        scene = Scene(grasp, [], 0.002, 0.0005)
        self.problem = FingerProblem(scene, finger, math.radians(5.0), joint_model=grasp.hand.joint_model)
        sl = FINGER_DOFS[finger]
        self.lo, self.hi = grasp.hand.rom_min[sl], grasp.hand.rom_max[sl]

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        ok = np.all((q >= self.lo - 1e-12) & (q <= self.hi + 1e-12), axis=1)
        ok &= self.problem.joint_limits.mask(q)
        if ok.any():
            sub = np.flatnonzero(ok)
            ok[sub] = self.problem.fast_valid_q(q[sub])
        return ok


def _perturb(rng, q: np.ndarray, radius: float, n: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = rng.uniform(-radius, radius, size=(len(q), n, q.shape[1]))
    return np.clip(q[:, None, :] + d, lo, hi).reshape(-1, q.shape[1])


def best_oppositions(
    hand, grav, base_angles: np.ndarray | None = None, grasp=None, seed: int = 0
) -> list[dict[str, Any]]:
    """Per finger the best pad-to-pad thumb opposition over a free-hand GraV's configurations.

    Every thumb configuration of the GraV is paired with every configuration of the finger
    whose pad point lies within :data:`PAD_SEARCH_RADIUS_M`; each pair is measured by
    :func:`pad_contacts`. The best pair is the reached one (see :func:`reached_mask`) with
    the smallest facing angle (ties: the smallest |gap|), or, when none is reached, the one
    that misses by least. With ``grasp`` (the free-hand grasp the GraV was simulated from) the
    best pairs are then refined off the lattice: rounds of random perturbations of both
    digits (:data:`REFINE_RADII_DEG`, seeded), each configuration kept only when the
    simulator's own validity tests pass.

    Returns
    -------
    list of dicts ``finger, reached, gap_mm, overlap_mm, facing_deg, angles_deg, joints_mm``
    (``angles_deg`` by DOF name, ``joints_mm`` the 21 joints by MediaPipe name, the other
    digits at ``base_angles``, default the hand's relaxed pose) and ``pairs_checked``.
    """
    base = hand.relaxed_pose() if base_angles is None else np.asarray(base_angles, dtype=np.float64)
    qt_all = digit_configurations(grav, "thumb")
    out: list[dict[str, Any]] = []
    if len(qt_all) == 0:
        return out
    tg = DigitGeometry(hand, "thumb", qt_all)
    for finger in FINGERS[1:]:
        qf_all = digit_configurations(grav, finger)
        if len(qf_all) == 0:
            continue
        fg = DigitGeometry(hand, finger, qf_all)
        radius = PAD_SEARCH_RADIUS_M
        i = j = np.zeros(0, np.int64)
        for _ in range(4):  # widen the search until some pairs exist
            try:
                i, j = close_pairs(tg.pad, fg.pad, radius, max_pairs=5_000_000)
            except ValueError:
                radius *= 0.5
                continue
            if len(i):
                break
            radius *= 2.0
        if len(i) == 0:  # far apart: the nearest pad pair
            dd, jj = cKDTree(fg.pad).query(tg.pad, k=1)
            k0 = int(np.argmin(dd))
            i, j = np.array([k0]), np.array([int(jj[k0])])
        best_k, best_s, best_m = -1, math.inf, None
        for s0 in range(0, len(i), 500_000):  # bounded memory
            ii, jj = i[s0 : s0 + 500_000], j[s0 : s0 + 500_000]
            m = contacts_between(tg, fg, ii, jj, prefilter=True)
            sc = _score(m)
            k = int(np.argmin(sc))
            if sc[k] < best_s:
                best_s, best_k = float(sc[k]), s0 + int(m["index"][k])
                best_m = {key: v[k] for key, v in m.items()}
        assert best_m is not None
        qt, qf = qt_all[i[best_k]], qf_all[j[best_k]]
        if grasp is not None:
            qt, qf, best_m = _refine_pair(hand, grasp, finger, tg, fg, i, j, best_m, seed)
        angles, joints = _pose_rows(hand, base, qt, finger, qf)
        reached = bool(
            best_m["gap_mm"] <= PAD_GAP_MAX_MM
            and best_m["overlap_mm"] <= PAD_OVERLAP_MAX_MM
            and best_m["facing_deg"] <= PAD_FACING_MAX_DEG
        )
        out.append(
            {
                "finger": finger,
                "reached": reached,
                "gap_mm": round(max(float(best_m["gap_mm"]), 0.0), 3),
                "overlap_mm": round(float(best_m["overlap_mm"]), 3),
                "facing_deg": round(float(best_m["facing_deg"]), 2),
                "angles_deg": angles,
                "joints_mm": joints,
                "pairs_checked": int(len(i)),
            }
        )
    return out


#: The ten Kapandji positions (Kapandji 1986; AAOS opposition scoring [R14] §3.5), in order.
#: Kapandji numbers the phalanges from the base (1 "the lateral side of the second phalanx of
#: the index finger", 2 "of the third phalanx", his 1986 abstract): the middle and distal
#: phalanges. Some secondary summaries read them as the proximal and middle phalanges.
KAPANDJI_POSITIONS: tuple[str, ...] = (
    "index middle phalanx, radial side",
    "index distal phalanx, radial side",
    "index tip",
    "middle tip",
    "ring tip",
    "little tip",
    "little DIP crease",
    "little PIP crease",
    "little MCP crease",
    "distal palmar crease, ulnar end",
)
#: The thumb tip touches a position when its tip sphere's surface is within this of it, mm.
KAPANDJI_TOUCH_MM = 1.0
#: Distal palmar crease (ulnar end): on the palm's palmar face, this fraction of the way from
#: the wrist to the little MCP (our placement; the crease runs about 1-2 cm proximal of the
#: MCP heads).
KAPANDJI_PALMAR_CREASE_FRACTION = 0.75
#: A flexion crease (positions 7, 8) is the palmar skin across the joint: the arc of the
#: capsule's surface at the joint within this angle either side of palmar (our reading: the
#: crease runs across the palmar face and fades before the mid-lateral line), degrees.
KAPANDJI_CREASE_HALF_ARC_DEG = 60.0
#: Samples along each line position (the radial side of a phalanx, a crease arc).
KAPANDJI_LINE_SAMPLES = 25


def kapandji_target_sets(hand, angles: np.ndarray | None = None) -> list[np.ndarray]:
    """The ten Kapandji positions on the hand at ``angles`` (default the relaxed pose), each as
    an (n, 3) array of skin points in metres, hand frame, any of which the thumb tip may touch.

    Kapandji's positions are regions, not points ("the lateral side of the second phalanx",
    "the DIP crease", Kapandji 1986): 1 / 2 are the radial side line of the index middle /
    distal phalanx (joint to joint, on the capsule surface), 7 / 8 the little DIP / PIP
    flexion crease (the palmar arc of the capsule surface at the joint,
    :data:`KAPANDJI_CREASE_HALF_ARC_DEG` either side of palmar); 3-6 are the pad points of
    index to little, 9 the little MCP crease (the palm's palmar face under the little MCP) and
    10 the distal palmar crease at its ulnar end (single points)."""
    q = hand.relaxed_pose() if angles is None else np.asarray(angles, dtype=np.float64)
    pos, rot = hand.fk_frames(q)
    radial = 1.0 if hand.side == "right" else -1.0  # a finger frame's +x is radial on a right hand
    u = np.linspace(0.0, 1.0, KAPANDJI_LINE_SAMPLES)[:, None]
    t = np.radians(np.linspace(-KAPANDJI_CREASE_HALF_ARC_DEG, KAPANDJI_CREASE_HALF_ARC_DEG, KAPANDJI_LINE_SAMPLES))

    def j(name: str) -> int:
        return JOINTS.index(name)

    def side_line(finger: str, k: int, seg: str) -> np.ndarray:
        ja = j(f"{finger}_{FINGER_JOINTS[finger][k]}")
        a, b = pos[ja], pos[j(f"{finger}_{FINGER_JOINTS[finger][k + 1]}")]
        x = rot[ja][:, 0]
        return a[None] + u * (b - a)[None] + radial * hand.segment_radius[(finger, seg)] * x[None]

    def crease(finger: str, k: int, seg: str) -> np.ndarray:
        jn = j(f"{finger}_{FINGER_JOINTS[finger][k]}")
        x, y = rot[jn][:, 0], rot[jn][:, 1]
        d = -np.cos(t)[:, None] * y[None] + radial * np.sin(t)[:, None] * x[None]
        return pos[jn][None] + hand.segment_radius[(finger, seg)] * d

    out = [side_line("index", 1, "middle"), side_line("index", 2, "distal")]
    for f in ("index", "middle", "ring", "little"):
        point, _, _, _ = hand.finger_pads(f, q[FINGER_DOFS[f]])
        out.append(np.asarray(point)[None])
    out.append(crease("little", 2, "distal"))
    out.append(crease("little", 1, "middle"))
    half = 0.5 * hand.palm.thickness_m
    mcp = pos[j("little_MCP")]
    out.append(np.array([[mcp[0], -half, mcp[2]]]))
    c = KAPANDJI_PALMAR_CREASE_FRACTION * mcp
    out.append(np.array([[c[0], -half, c[2]]]))
    return out


def kapandji_targets(hand, angles: np.ndarray | None = None) -> np.ndarray:
    """(10, 3) metres, hand frame: one representative point per Kapandji position (the middle
    sample of each of :func:`kapandji_target_sets`)."""
    return np.asarray([s[len(s) // 2] for s in kapandji_target_sets(hand, angles)])


def _tip_touch_mm(centre: np.ndarray, normal: np.ndarray, r: float, targets: np.ndarray) -> np.ndarray:
    """(N,) mm: per thumb configuration the smallest distance from its tip sphere's surface to
    any of ``targets`` (n, 3) that lies on the sphere's non-dorsal side (the tip or the pad, not
    the nail: (target - centre) . pad normal >= 0); inf where none does."""
    out = np.full(len(centre), np.inf)
    for s0 in range(0, len(centre), 20_000):
        c, n = centre[s0 : s0 + 20_000], normal[s0 : s0 + 20_000]
        d = targets[None, :, :] - c[:, None, :]
        dist = np.linalg.norm(d, axis=2)
        front = np.einsum("nkd,nd->nk", d, n) >= 0.0
        dist = np.where(front, dist, np.inf)
        out[s0 : s0 + 20_000] = (dist.min(axis=1) - r) * 1000.0
    return out


def _refine_pair(hand, grasp, finger, tg, fg, i, j, best_m, seed):
    """Refine the best pad pairs of ``(tg.q[i], fg.q[j])`` by valid random perturbations."""
    rng = np.random.default_rng(seed)
    sc = np.full(len(i), np.inf)
    for s0 in range(0, len(i), 500_000):
        m = contacts_between(tg, fg, i[s0 : s0 + 500_000], j[s0 : s0 + 500_000], prefilter=True)
        sc[s0 + m["index"]] = _score(m)
    top = np.argsort(sc)[:REFINE_KEEP]
    top = top[np.isfinite(sc[top])]
    qt, qf = tg.q[i[top]], fg.q[j[top]]
    scores = sc[top]
    vt, vf = _Validity(grasp, "thumb"), _Validity(grasp, finger)
    for radius in np.radians(REFINE_RADII_DEG):
        ct = _perturb(rng, qt, radius, REFINE_SAMPLES, vt.lo, vt.hi)
        cf = _perturb(rng, qf, radius, REFINE_SAMPLES, vf.lo, vf.hi)
        ok = vt(ct) & vf(cf)
        if not ok.any():
            continue
        ct, cf = ct[ok], cf[ok]
        t2, f2 = DigitGeometry(hand, "thumb", ct), DigitGeometry(hand, finger, cf)
        n = np.arange(len(ct))
        m = contacts_between(t2, f2, n, n)
        s2 = _score(m)
        allq_t = np.vstack([qt, ct])
        allq_f = np.vstack([qf, cf])
        alls = np.concatenate([scores, s2])
        keep = np.argsort(alls, kind="stable")[:REFINE_KEEP]
        qt, qf, scores = allq_t[keep], allq_f[keep], alls[keep]
    m = pad_contacts(hand, finger, qt[:1], qf[:1])
    return qt[0], qf[0], {k: v[0] for k, v in m.items()}


def kapandji_score(
    hand,
    grav,
    angles: np.ndarray | None = None,
    oppositions: list[dict[str, Any]] | None = None,
    grasp=None,
    seed: int = 0,
) -> dict[str, Any]:
    """The Kapandji opposition score (1-10) of the thumb tip over a free-hand GraV.

    Positions 1-2 and 7-10 lie on the other digits held at ``angles`` (default the relaxed
    pose, as in the GraV; the test keeps the fingers extended) and on the palm: the thumb
    touches one when some reachable thumb configuration brings its tip sphere's surface within
    :data:`KAPANDJI_TOUCH_MM` of it. Positions 3-6 are tip-to-tip oppositions, where the finger
    meets the thumb: they count when the pad-to-pad opposition with that finger is reached
    (``oppositions``, as :func:`best_oppositions` returns; computed when not given). The
    score is the highest position touched (0 if none). With ``grasp`` (the free-hand grasp of
    the GraV) the nearest thumb configurations are refined off the lattice as in
    :func:`best_oppositions`.

    Returns
    -------
    dict ``score``, ``positions`` [{``position``, ``name``, ``reached``, ``distance_mm``,
    ``thumb_angles_deg``}] (``distance_mm``: the smallest distance from the tip sphere's tip/pad
    side to the position; for 3-6 the pad gap; ``thumb_angles_deg``, positions 1-2 and 7-10
    only: the thumb configuration of that distance, degrees by DOF name).
    """
    qt = digit_configurations(grav, "thumb")
    sets = kapandji_target_sets(hand, angles)
    surf = np.full(len(sets), np.inf)
    best_q: dict[int, np.ndarray] = {}
    if len(qt):
        _, normal, centre, r = hand.finger_pads("thumb", qt)
        valid = _Validity(grasp, "thumb") if grasp is not None else None
        rng = np.random.default_rng(seed)
        for t in (0, 1, 6, 7, 8, 9):
            d = _tip_touch_mm(centre, normal, r, sets[t])
            surf[t] = float(d.min())
            if np.isfinite(surf[t]):
                best_q[t] = qt[int(np.argmin(d))]
            if valid is None or surf[t] <= KAPANDJI_TOUCH_MM:
                continue
            # off the lattice: valid perturbations of the nearest configurations
            near = np.argsort(d, kind="stable")[: min(REFINE_KEEP, len(qt))]
            near = near[np.isfinite(d[near])]
            q, best = qt[near], d[near]
            for radius in np.radians(REFINE_RADII_DEG):
                c = _perturb(rng, q, radius, REFINE_SAMPLES, valid.lo, valid.hi)
                c = c[valid(c)]
                if len(c) == 0:
                    continue
                _, nc, cc, _ = hand.finger_pads("thumb", c)
                dist = _tip_touch_mm(cc, nc, r, sets[t])
                allq, alld = np.vstack([q, c]), np.concatenate([best, dist])
                keep = np.argsort(alld, kind="stable")[:REFINE_KEEP]
                q, best = allq[keep], alld[keep]
            if len(best) and float(best[0]) < surf[t]:
                surf[t], best_q[t] = float(best[0]), q[0]
    if oppositions is None:
        oppositions = best_oppositions(hand, grav, angles, grasp=grasp, seed=seed)
    opp = {o["finger"]: o for o in oppositions}
    rows = []
    score = 0
    for k, (name, d_k) in enumerate(zip(KAPANDJI_POSITIONS, surf), start=1):
        dist_k = float(d_k)
        if 3 <= k <= 6:
            o = opp.get(FINGERS[k - 2])
            hit = bool(o is not None and o["reached"])
            dist_k = float(o["gap_mm"]) if o is not None else math.inf
        else:
            hit = bool(dist_k <= KAPANDJI_TOUCH_MM)
        if hit:
            score = k
        row: dict[str, Any] = {"position": k, "name": name, "reached": hit, "distance_mm": round(float(dist_k), 3)}
        if k - 1 in best_q:  # the thumb configuration of that distance (degrees by DOF name)
            row["thumb_angles_deg"] = {
                d: round(math.degrees(float(a)), 4) for d, a in zip(DOFS[FINGER_DOFS["thumb"]], best_q[k - 1])
            }
        rows.append(row)
    return {"score": score, "positions": rows}
