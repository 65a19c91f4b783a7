"""Pinch targets (thumb-to-finger opposition) from the single-digit lattices of a simulation.

For a pair (thumb, finger), both free: every reachable configuration of the thumb and every
reachable configuration of the finger (their own flood fills, the other fingers frozen in the
grasp pose) meet **pad to pad** (docs/hand.md "Pads", issue 25) when

- the two fingertip capsules' surfaces are within ``tolerance`` (1 mm by default),
- the two fingertip pulps press into each other by at most the compression of both pulps
  (:data:`PULP_COMPRESSION_MM` each, 0.5 mm together) and every other pair of segments (bone
  under thin skin) by at most the simulation's contact tolerance (0.5 mm), and
- the contact lies on both pads: the contact direction (between the closest points of the two
  fingertip capsule axes) is within :data:`PAD_FACING_MAX_DEG` of each pad's normal.

A *pinch target* is the contact point (midpoint of the two surface points); its cost is the sum
of both digits' costs; per 1 mm voxel of targets only the cheapest pair is kept. See
``docs/comovement.md`` ("Pads that touch").
"""

from __future__ import annotations

import math
import time
from typing import Any, Iterable

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.names import FINGERS
from grav_design.simulate.cost import finger_costs
from grav_design.simulate.padgeometry import PAD_FACING_MAX_DEG, closest_points
from solvers.geometry import capsule_set_clearance

#: Fingertip surfaces within this distance of each other meet (issue 25: 1 mm), mm.
DEFAULT_OPPOSITION_TOLERANCE_MM = 1.0
#: Candidate pairs: thumb and finger pad points closer than this (plus the tolerance) are
#: measured, metres (pads facing within 45° can be further apart; 5 mm keeps the search to
#: about 2 s per pair on the free hand at 5°).
OPPOSITION_SEARCH_RADIUS_M = 0.005
#: Pinch targets are thinned to the cheapest pair per voxel of this size, metres.
TARGET_VOXEL_M = 0.001
#: How far one fingertip pulp may be compressed at a light pinch, mm: the two tip capsules may
#: overlap by both pulps' compression, 0.5 mm together (issue 25's pad-to-pad overlap). About an
#: eighth of the thinnest measured fingertip soft tissue (little 3.73 mm, index 3.84 mm, thumb
#: 5.67 mm beyond the distal phalanx, Buryanov & Kotiuk 2010 [R3], hand-reference.md §1.3).
PULP_COMPRESSION_MM = 0.25


def parse_pairs(pairs: Iterable[str] | str | None) -> list[tuple[str, str]]:
    """``["thumb:index", ...]`` -> [("thumb", "index"), ...] (thumb first), checked; one sentence on error."""
    if pairs is None:
        return []
    if isinstance(pairs, str):
        pairs = [p for p in pairs.split(",") if p.strip()]
    out: list[tuple[str, str]] = []
    for raw in pairs:
        text = str(raw).strip()
        a, sep, b = text.replace("+", ":").partition(":")
        a, b = a.strip(), b.strip()
        if not sep or not a or not b:
            raise GravError(f"an opposition pair is two digits joined by ':', e.g. thumb:index (got '{text[:60]}').")
        for d in (a, b):
            if d not in FINGERS:
                raise GravError(
                    f"unknown digit '{d[:40]}' in the opposition pair '{text[:60]}'; digits are {', '.join(FINGERS)}."
                )
        if a == b:
            raise GravError(f"the opposition pair '{text[:60]}' names the {a} twice; a pinch needs two digits.")
        if "thumb" not in (a, b):
            raise GravError(
                f"the opposition pair '{text[:60]}' has no thumb; pinch targets are thumb-to-finger "
                "(thumb:index, thumb:middle, thumb:ring, thumb:little)."
            )
        pair = ("thumb", b if a == "thumb" else a)
        if pair not in out:
            out.append(pair)
    return out


def check_pairs_free(pairs: list[tuple[str, str]], roles: dict[str, str] | None, simulated: Iterable[str]) -> None:
    """Refuse a pair with a grasping digit or a digit that is not simulated (one sentence)."""
    sim = set(simulated)
    for t, f in pairs:
        for d in (t, f):
            if roles and roles.get(d) == "grasping":
                raise GravError(
                    f"the opposition pair {t}:{f} includes the {d}, which holds the object in this grasp; "
                    "only free digits can pinch."
                )
            if d not in sim:
                raise GravError(
                    f"the opposition pair {t}:{f} needs the {d} simulated; add it to the fingers to move (--fingers)."
                )


def opposition_points(
    thumb,
    finger,
    thumb_valid: np.ndarray,
    finger_valid: np.ndarray,
    hand,
    angles: np.ndarray,
    transform: tuple[np.ndarray, np.ndarray],
    tolerance_mm: float = DEFAULT_OPPOSITION_TOLERANCE_MM,
    contact_tolerance_m: float = 0.0005,
    forbid=(),
    scene=None,
    pulp_compression_mm: float | None = None,
) -> dict[str, Any]:
    """Pinch targets of one pair.

    Parameters
    ----------
    thumb, finger : FingerProblem of the two digits
    thumb_valid, finger_valid : (n, k) int lattice nodes of their reachable configurations
    hand : Hand
    angles : (21,) grasp angles, radians
    transform : (R (3, 3), t (3,)) hand -> object frame
    tolerance_mm : fingertip surfaces closer than this meet, mm
    contact_tolerance_m : segments other than the two fingertips may press into each other
        this deep, metres (the simulation's contact tolerance)
    pulp_compression_mm : each fingertip pulp may be compressed this much, mm (default
        :data:`PULP_COMPRESSION_MM`, read at call time): the two tip
        capsules may overlap by the sum (a digit whose last segment is not its distal
        phalanx, an amputation stump, gets the contact tolerance instead)
    forbid : forbid blockers (targets inside are dropped)
    scene : Scene, for the blockers' containment test

    Returns
    -------
    dict with ``points`` (m, 3) object frame, ``cost`` / ``weighted`` / ``max_joint`` (m,) deg,
    ``joints`` (m, 21) float32, ``thumb_index`` / ``finger_index`` (m,) rows into the valid
    arrays, ``seconds`` / ``cpu_seconds`` (wall / CPU), ``pairs_checked``, ``pairs_touching``
    (candidate pad pairs, and those that meet pad to pad),
    ``tip_overlap_mm`` (m,) how far the two rigid tip spheres of each target's pair overlap
    (> 0: the pulps are compressed) and ``pulp_overlap_mm`` the allowed tip overlap.
    """
    from solvers.pinch import close_pairs  # lazy: scipy.spatial; grav_design.simulate loads this module (issue 18)
    from solvers.placement import voxel_min_cost  # lazy: scipy.spatial, as the line above

    t0, c0 = time.perf_counter(), time.process_time()
    tol = float(tolerance_mm) / 1000.0
    if not (math.isfinite(tol) and tol > 0):
        raise GravError(f"the opposition tolerance must be a positive number of mm, got {tolerance_mm}.")
    if pulp_compression_mm is None:
        pulp_compression_mm = PULP_COMPRESSION_MM
    pulp = float(pulp_compression_mm) / 1000.0
    if not (math.isfinite(pulp) and pulp >= 0):
        raise GravError(f"the pulp compression must be a number >= 0 mm, got {pulp_compression_mm}.")
    tip_allow = sum(pulp if p.seg_names[-1] == "distal" else float(contact_tolerance_m) for p in (thumb, finger))
    rest_allow = float(contact_tolerance_m)
    qt, qf = thumb.angles(thumb_valid), finger.angles(finger_valid)
    el_t = thumb.elements(qt, ("pad", "centre"))
    el_f = finger.elements(qf, ("pad", "centre"))
    pad_t, pad_f = el_t["pad"], el_f["pad"]
    rt_tip, rf_tip = float(thumb.radius[-1]), float(finger.radius[-1])
    n_t = (pad_t - el_t["centre"]) / max(rt_tip, 1e-12)  # the pads' outward normals
    n_f = (pad_f - el_f["centre"]) / max(rf_tip, 1e-12)
    try:
        i, j = close_pairs(pad_t, pad_f, OPPOSITION_SEARCH_RADIUS_M + tol)
    except ValueError:
        raise GravError(
            f"the {finger.finger}-thumb pinch search found too many pad pairs; use a coarser step."
        ) from None
    checked = len(i)
    at_all, bt_all = thumb.capsule_axes(qt) if len(qt) else (np.zeros((0, thumb.S, 3)),) * 2
    af_all, bf_all = finger.capsule_axes(qf) if len(qf) else (np.zeros((0, finger.S, 3)),) * 2
    keep_i, keep_j, keep_c, keep_gap = [], [], [], []
    cos_max = math.cos(math.radians(PAD_FACING_MAX_DEG))
    for s0 in range(0, len(i), 500_000):  # bounded memory
        ii, jj = i[s0 : s0 + 500_000], j[s0 : s0 + 500_000]
        pt, pf = closest_points(at_all[ii, -1], bt_all[ii, -1], af_all[jj, -1], bf_all[jj, -1])
        v = pf - pt
        d = np.linalg.norm(v, axis=1)
        u = v / np.maximum(d, 1e-12)[:, None]
        gap = d - rt_tip - rf_tip
        ok = (gap <= tol) & (gap >= -tip_allow)
        ok &= np.einsum("ij,ij->i", n_t[ii], u) >= cos_max
        ok &= np.einsum("ij,ij->i", n_f[jj], -u) >= cos_max
        if not ok.any():
            continue
        ii, jj, pt, pf, u, gap = ii[ok], jj[ok], pt[ok], pf[ok], u[ok], gap[ok]
        at, bt, af, bf = at_all[ii], bt_all[ii], af_all[jj], bf_all[jj]
        rt, rf = thumb.radius, finger.radius
        rest = np.minimum(
            capsule_set_clearance(at[:, :-1], bt[:, :-1], rt[:-1], af, bf, rf),
            capsule_set_clearance(at[:, -1:], bt[:, -1:], rt[-1:], af[:, :-1], bf[:, :-1], rf[:-1]),
        )
        ok = rest >= -rest_allow
        keep_i.append(ii[ok])
        keep_j.append(jj[ok])
        keep_c.append((0.5 * ((pt + rt_tip * u) + (pf - rf_tip * u)))[ok])
        keep_gap.append(gap[ok])
    if keep_i:
        i, j = np.concatenate(keep_i), np.concatenate(keep_j)
        contact, tip_clear = np.concatenate(keep_c), np.concatenate(keep_gap)
    else:
        i = j = np.zeros(0, np.int64)
        contact, tip_clear = np.zeros((0, 3)), np.zeros(0)
    touching = len(i)
    R, t = transform
    mid = contact @ R.T + t if len(i) else np.zeros((0, 3))
    ct = finger_costs(thumb.finger, qt[i], thumb.q0, hand.stiffness)
    cf = finger_costs(finger.finger, qf[j], finger.q0, hand.stiffness)
    cost = ct["total_rotation_deg"] + cf["total_rotation_deg"]
    if len(i) and forbid:
        keep = np.ones(len(i), dtype=bool)
        for b in forbid:
            keep &= ~b.contains(
                mid, scene.object if scene is not None else None, spacing=scene.spacing if scene is not None else 0.002
            )
        i, j, mid, cost, tip_clear = i[keep], j[keep], mid[keep], cost[keep], tip_clear[keep]
        ct = {k: v[keep] for k, v in ct.items()}
        cf = {k: v[keep] for k, v in cf.items()}
    sel = voxel_min_cost(mid, cost, TARGET_VOXEL_M) if len(i) else np.zeros(0, np.int64)
    sel = np.sort(sel)
    joints = np.repeat(np.asarray(angles, dtype=np.float32)[None], len(sel), axis=0)
    joints[:, thumb.dof_slice] = qt[i[sel]]
    joints[:, finger.dof_slice] = qf[j[sel]]
    return {
        "points": mid[sel],
        "cost": cost[sel],
        "weighted": ct["weighted_deg"][sel] + cf["weighted_deg"][sel],
        "max_joint": np.maximum(ct["max_joint_deg"][sel], cf["max_joint_deg"][sel]),
        "joints": joints,
        "thumb_index": i[sel],
        "finger_index": j[sel],
        "pairs_checked": int(checked),
        "pairs_touching": int(touching),
        "tip_overlap_mm": np.maximum(-tip_clear[sel], 0.0) * 1000.0,
        "pulp_overlap_mm": tip_allow * 1000.0,
        "seconds": time.perf_counter() - t0,
        "cpu_seconds": time.process_time() - c0,
    }
