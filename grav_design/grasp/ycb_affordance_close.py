"""Closing an imported hand onto the scan's surface (part of
:mod:`grav_design.grasp.ycb_affordance`, whose names these are; docs/ycb-affordance.md).

:func:`close_digits` brings the required digits onto the surface with the smallest joint
changes (the wrist moved only when needed); :func:`_close_until_valid` repeats it towards a
grasp that passes the validity check (issue 24).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from grav_design.grasp.contact import collider_for, transform_points
from grav_design.grasp.core import Grasp, compute_contacts, deepest_penetration_m, digit_gaps_m
from grav_design.grasp.mano import matrix_to_rotvec, moved_wrist_poses, projected_levenberg_marquardt
from grav_design.grasp.taxonomy import TAXONOMY_NAMES
from grav_design.grasp.templates import TEMPLATES
from grav_design.grasp.validity import (
    check_grasp,
    digit_pair_gaps,
    into_joint_band,
    joint_band_excess,
    named_part,
)
from grav_design.grasp.ycb_affordance_data import HandSamples, hand_samples
from grav_design.hand.names import FINGERS
from grav_design.objects.meshlock import MESH_QUERY_LOCK

#: A digit whose phalanges come within this distance of the object (exact) touches it, metres.
TOUCH_M = 0.005
#: Gap the closing aims at for the required digits (surface to surface), metres.
TARGET_GAP_M = 0.0005
#: Clearance the closing keeps for every sampled point of the hand, metres.
MARGIN_M = 0.0002
#: Exact penetration above which the closing runs again with a wider margin, metres.
PENETRATION_TOL_M = 0.001
#: After closing with the wrist fixed, the wrist moves too when a required digit is still
#: farther than this from the surface (or the hand is deeper than PENETRATION_TOL_M inside), metres.
WRIST_NEEDED_M = 0.002


# --- closing the required digits onto the surface --------------------------------------------------------
#: Weights of the closing's residuals (all residuals are in metres): required-digit gap,
#: penetration of a sample below the margin, and the moves away from the fitted pose (per
#: radian of joint angle, per metre of wrist translation, per radian of wrist rotation).
W_GAP = 1.0
W_PENETRATION = 4.0
#: Weight of a joint's excess beyond the joint model's bands (per radian) in the repair closings.
W_BAND = 0.2
#: The repair closings aim this far inside the joint bands, radians (0.5 degree).
BAND_MARGIN_RAD = math.radians(0.5)
#: Overlap between two digits the repair closings allow (the check's limit is 2 mm), metres.
OVERLAP_ALLOWED_M = 0.001
W_ANGLE = 0.003
W_TRANSLATION = 0.1
W_ROTATION = 0.02
#: With the wrist free: weight of every joint's displacement from the start (per metre), so that
#: the hand pivots about its contacts rather than sliding off the annotated pose.
W_JOINT = 0.05
#: Bounds of the wrist adjustment: rotation (radians) and translation (metres) per axis.
MAX_ROTATION_RAD = 0.35
MAX_TRANSLATION_M = 0.04
#: The closing's least squares stop once an accepted step lowers the cost by less than this
#: fraction of it (the millimetre-scale residuals settle long before; a tighter stop costs
#: evaluations without changing the check's outcome).
LM_TOL = 1e-4


@dataclass
class Closing:
    """Result of :func:`close_digits` (SI units; ``summary()`` gives mm / degrees)."""

    angles: np.ndarray
    wrist_pose: np.ndarray
    required: tuple[str, ...]
    wrist_used: bool
    moved_m: float
    rotated_rad: float
    max_angle_change_rad: float
    gap_grid: dict[str, float]
    min_clearance_grid: float
    evaluations: int
    #: (translation m, rotation rad) of a wrist move that was tried and not kept (it would not
    #: have brought the required digits onto the object), else None
    wrist_tried: tuple[float, float] | None = None

    def summary(self) -> dict[str, Any]:
        return {
            "wrist_moved": self.wrist_used,
            "wrist_moved_mm": round(self.moved_m * 1000.0, 3),
            "wrist_rotated_deg": round(math.degrees(self.rotated_rad), 3),
            "max_angle_change_deg": round(math.degrees(self.max_angle_change_rad), 3),
            "evaluations": self.evaluations,
            "wrist_move_tried_mm": None if self.wrist_tried is None else round(self.wrist_tried[0] * 1000.0, 3),
        }


def _anchors(S: "HandSamples", obj, angles, pose, fingers, parts=None) -> dict[str, tuple[int, np.ndarray]]:
    """Per finger (or part, ``parts``: name -> sample indices), its sample nearest to the surface
    and the surface point nearest to it (exact)."""
    import trimesh

    pts = S.points(angles[None], pose[None])[0]
    rad = np.r_[S.radius, np.zeros(len(S.palm))]
    out = {}
    for f in fingers:
        idx = np.asarray((parts or {}).get(f, S.phalanges.get(f)), dtype=int)
        with MESH_QUERY_LOCK:  # the mesh's rtree is not safe to query from two threads
            closest, dist, _ = trimesh.proximity.closest_point(obj.mesh, pts[idx])
        k = int(np.argmin(np.asarray(dist) - rad[idx]))
        out[f] = (int(idx[k]), np.asarray(closest[k], dtype=float))
    return out


class _Problem:
    """The least-squares problem of :func:`close_digits` over x = (wrist rotation vector,
    wrist translation, 21 joint angles): its residuals (:meth:`batch`) and state (:meth:`state`)."""

    def __init__(self, hand, grid, obj, angles, wrist_pose, required, margin_m, parts, within, band, points=None):
        S = self.S = hand_samples(hand)
        self.hand, self.grid, self.obj, self.margin_m, self.band = hand, grid, obj, margin_m, band
        part_map = dict(parts or {})
        within = dict(within or {})
        names = FINGERS + tuple(k for k in part_map if k not in FINGERS)
        req = self.req = tuple(f for f in names if f in set(required) and (f in part_map or f in S.phalanges))
        idx_of = self.idx_of = {f: np.asarray(part_map.get(f, S.phalanges.get(f)), dtype=int) for f in req}
        self.rad_all = np.r_[S.radius, np.zeros(len(S.palm))]
        self.target = np.array([TARGET_GAP_M if f not in within else within[f] for f in req])
        self.one_sided = np.array([f in within for f in req], dtype=bool)
        q0 = self.q0 = np.clip(np.asarray(angles, dtype=float), hand.rom_min, hand.rom_max)
        pose0 = self.pose0 = np.asarray(wrist_pose, dtype=float)
        anchors: dict[str, tuple[int, np.ndarray]] = {}
        self.c_start = None
        if req:  # exact nearest surface points, needed only where the grid is clamped
            c0 = self.c_start = S.clearance(grid, q0[None], pose0[None])[0]
            far = [f for f in req if c0[idx_of[f]].min() > 0.5 * grid.band]
            anchors = _anchors(S, obj, q0, pose0, far, idx_of)
            pts0 = S.points(q0[None], pose0[None])[0]
            for f in req:
                if f not in anchors:
                    k = int(idx_of[f][np.argmin(c0[idx_of[f]])])
                    anchors[f] = (k, pts0[k])  # unused: the grid value is exact there
        points = dict(points or {})
        for f in req:
            if f in points:  # a point target: the gap is the distance of the part's sample nearest to it
                pts0 = S.points(q0[None], pose0[None])[0]
                d = np.linalg.norm(pts0[idx_of[f]] - points[f], axis=1) - self.rad_all[idx_of[f]]
                anchors[f] = (int(idx_of[f][np.argmin(d)]), np.asarray(points[f], dtype=float))
        self.forced = np.array([f in points for f in req], dtype=bool)
        self.anchors = anchors
        self.anchor_idx = np.array([anchors[f][0] for f in req], dtype=int)
        self.anchor_pts = np.array([anchors[f][1] for f in req], dtype=float).reshape(-1, 3)
        self.anchor_rad = self.rad_all[self.anchor_idx] if len(self.anchor_idx) else np.zeros(0)
        self.phal = [idx_of[f] for f in req]
        #: the required names' samples in one index and where each name's start (one min-reduction)
        self.phal_cat = np.concatenate(self.phal) if self.phal else np.zeros(0, dtype=int)
        self.phal_off = np.cumsum([0] + [len(i) for i in self.phal[:-1]])
        self.phal_flat = all(len(i) for i in self.phal)
        self.count = 0
        self.joints0 = hand.fk(q0) @ pose0[:3, :3].T + pose0[:3, 3]
        #: with the wrist free, the joints themselves should move least (W_JOINT)
        self.wrist_stage = False

    def gaps_of(self, clear, pts):
        if self.phal_flat:
            g = np.minimum.reduceat(clear[:, self.phal_cat], self.phal_off, axis=1)
        else:
            g = np.stack([clear[:, i].min(axis=1) for i in self.phal], axis=1)
        far = np.linalg.norm(pts[:, self.anchor_idx] - self.anchor_pts[None], axis=2) - self.anchor_rad[None]
        g = np.where(g > 0.8 * self.grid.band, np.maximum(far, g), g)
        return np.where(self.forced[None], np.maximum(far, g), g)

    def batch(self, X):
        """(N, R) residuals of N states."""
        S, hand = self.S, self.hand
        self.count += len(X)
        poses = moved_wrist_poses(self.pose0, X)
        # one kinematics pass for the samples, the digit overlaps and (wrist stage) the joints
        if self.wrist_stage:
            caps, fk_pos, _ = hand.capsules_and_frames(X[:, 6:])
        else:
            caps = hand.capsules(X[:, 6:])
        pts = S.points(X[:, 6:], poses, caps=caps)
        n, m = pts.shape[:2]
        clear = self.grid.sample(pts.reshape(-1, 3)).reshape(n, m)
        clear[:, : len(S.radius)] -= S.radius
        res = []
        if self.req:
            dg = self.gaps_of(clear, pts) - self.target[None]
            res.append(W_GAP * np.where(self.one_sided[None], np.maximum(dg, 0.0), dg))
        res.append(W_PENETRATION * np.minimum(clear - self.margin_m, 0.0))
        res.append(W_ROTATION * X[:, :3])
        res.append(W_TRANSLATION * X[:, 3:6])
        res.append(W_ANGLE * (X[:, 6:] - self.q0))
        if self.band:  # the validity check's joint bands and digit overlaps (issue 24)
            res.append(W_BAND * joint_band_excess(hand, X[:, 6:], margin_rad=BAND_MARGIN_RAD))
            res.append(
                W_PENETRATION * np.minimum(digit_pair_gaps(hand, X[:, 6:], caps=caps)[0] + OVERLAP_ALLOWED_M, 0.0)
            )
        if self.wrist_stage:  # with the wrist free, the joints themselves should move least
            J = np.einsum("nij,nkj->nki", poses[:, :3, :3], fk_pos) + poses[:, None, :3, 3]
            res.append(W_JOINT * (J - self.joints0[None]).reshape(len(X), -1))
        return np.concatenate(res, axis=1)

    def state(self, x):
        """(required-digit gaps, smallest clearance of any sample) of one state, metres."""
        S = self.S
        poses = moved_wrist_poses(self.pose0, x[None])
        pts = S.points(x[None, 6:], poses)
        clear = self.grid.sample(pts.reshape(-1, 3)).reshape(1, -1)
        clear[:, : len(S.radius)] -= S.radius
        g = self.gaps_of(clear, pts)[0] if self.req else np.zeros(0)
        return g, float(clear.min())

    def shifted_start(self, x, lo, hi):
        """The wrist shifted so that the farthest required digit's nearest sample lands on the
        surface point nearest to it (the others follow rigidly), or None when every required
        digit is within WRIST_NEEDED_M."""
        S, req = self.S, self.req
        g, _ = self.state(x)
        if not (len(g) and g.max() > WRIST_NEEDED_M):
            return None
        k = int(np.argmax(g))
        assert self.c_start is not None  # g is non-empty, so req is too and c_start was set
        pts = S.points(x[None, 6:], moved_wrist_poses(self.pose0, x[None]))[0]
        anchors, idx_of = self.anchors, self.idx_of
        if req[k] not in anchors or float(np.min(self.c_start[idx_of[req[k]]])) <= 0.5 * self.grid.band:
            anchors[req[k]] = _anchors(S, self.obj, x[6:], moved_wrist_poses(self.pose0, x[None])[0], [req[k]], idx_of)[
                req[k]
            ]
        i, a_pt = anchors[req[k]]
        v = a_pt - pts[i]
        dist = float(np.linalg.norm(v))
        if dist <= 1e-9:
            return None
        shift = v * max(dist - self.rad_all[i] - self.target[k], 0.0) / dist
        x3 = x.copy()
        x3[3:6] = np.clip(x[3:6] + shift, lo[3:6], hi[3:6])
        return x3


def close_digits(
    hand,
    grid,
    obj,
    angles,
    wrist_pose,
    required: Iterable[str],
    margin_m: float = MARGIN_M,
    allow_wrist: bool | None = None,
    max_iter: int = 40,
    parts: dict[str, np.ndarray] | None = None,
    within: dict[str, float] | None = None,
    band: bool = False,
    points: dict[str, np.ndarray] | None = None,
) -> Closing:
    """Bring the required digits onto the surface with the smallest joint changes, nothing inside.

    A bounded least-squares problem (:func:`~grav_design.grasp.mano.projected_levenberg_marquardt`)
    over the 21 joint angles (within the RoM) and, in a second stage, the wrist pose. Residuals
    (metres): each required digit's gap (its phalanges' closest sample clearance) minus
    :data:`TARGET_GAP_M`; every capsule and palm sample below ``margin_m`` clearance; the moves
    away from the start (:data:`W_ANGLE` per radian, :data:`W_TRANSLATION` per metre,
    :data:`W_ROTATION` per radian). Distances come from the scan's signed distance grid; where
    it is clamped (farther than 80 % of its band) a digit's gap is measured to the surface point
    nearest to it at the start.

    Stage 1 keeps the wrist fixed. Stage 2 (only when ``allow_wrist`` is None and a required
    digit is still farther than :data:`WRIST_NEEDED_M` or the hand is deeper than
    :data:`PENETRATION_TOL_M` inside, or ``allow_wrist`` is True) frees the wrist (rotation about
    the wrist up to :data:`MAX_ROTATION_RAD` per axis, translation up to :data:`MAX_TRANSLATION_M`),
    with every joint's displacement from the start penalised too (:data:`W_JOINT`), from up to
    three starts (the stage-1 result, the fitted pose, and the wrist shifted so that the farthest
    required digit lands on its nearest surface point); the lowest cost wins.

    Parameters
    ----------
    hand : Hand
    grid : SDFGrid of the object (object frame, metres)
    obj : GraspObject (for the exact nearest surface points)
    angles : (21,) float, radians — start
    wrist_pose : (4, 4) float — start, hand -> object frame
    required : fingers to close onto the surface
    margin_m : float — clearance every sample keeps
    allow_wrist : bool or None — None: only if needed (see above)
    parts : dict name -> sample indices, optional
        Which samples a required name closes (default its phalanges): e.g. a digit's distal
        segment only (its pad), or ``"palm"`` with the palm slab's palmar-face samples (issue 24:
        the validity check's named parts).
    within : dict name -> metres, optional
        One-sided targets: the name's gap is pulled only while above this (default: two-sided,
        to :data:`TARGET_GAP_M`).
    points : dict name -> (3,) float, optional
        Point targets (object frame, metres): the name's gap is the distance from its part's
        sample nearest to the point at the start to that point (e.g. the thumb pad onto the point
        opposite the fingers' pads).
    band : bool
        Also keep the joints inside the anatomical joint model's bands
        (:func:`grav_design.grasp.validity.joint_band_excess`, weighted like a penetration).

    Returns
    -------
    Closing
    """
    P = _Problem(hand, grid, obj, angles, wrist_pose, required, margin_m, parts, within, band, points)
    req, q0 = P.req, P.q0
    x = np.concatenate([np.zeros(6), q0])
    lo = np.concatenate([np.zeros(6), hand.rom_min])
    hi = np.concatenate([np.zeros(6), hand.rom_max])
    wrist = bool(allow_wrist)
    tried = None
    if allow_wrist is not True:
        x = projected_levenberg_marquardt(P.batch, x, lo, hi, max_iter=max_iter, tol=LM_TOL)
        g, mc = P.state(x)
        wrist = allow_wrist is None and (bool(len(g) and g.max() > WRIST_NEEDED_M) or mc < -PENETRATION_TOL_M)
    if wrist:
        P.wrist_stage = True
        lo[:3], hi[:3] = -MAX_ROTATION_RAD, MAX_ROTATION_RAD
        lo[3:6], hi[3:6] = -MAX_TRANSLATION_M, MAX_TRANSLATION_M
        # up to three starts: the stage-1 result, the fitted pose (stage 1 may have curled a
        # finger past a thin object) and a shifted wrist (see _Problem.shifted_start); the
        # lowest cost wins
        starts = [x, np.concatenate([np.zeros(6), q0])]
        x3 = P.shifted_start(x, lo, hi)
        if x3 is not None:
            starts.append(x3)
        best: tuple[np.ndarray, float] | None = None
        for i, start in enumerate(starts):
            if any(np.array_equal(start, s) for s in starts[:i]):
                continue  # the same start (allow_wrist=True: stage 1 did not run), the same result
            xs = projected_levenberg_marquardt(P.batch, start, lo, hi, max_iter=2 * max_iter, tol=LM_TOL)
            r = P.batch(xs[None])[0]
            c = float(r @ r)
            if best is None or c < best[1]:
                best = (xs, c)
        assert best is not None  # starts is never empty
        x_wrist = best[0]
        if allow_wrist is None and not _wrist_move_pays(P.state(x), P.state(x_wrist)):
            # moving the hand would not bring the digits onto the object either (an annotated
            # digit past the end of the part): keep the fingers-only result, the smallest change
            tried = (float(np.linalg.norm(x_wrist[3:6])), float(np.linalg.norm(x_wrist[:3])))
            wrist = False
        else:
            x = x_wrist
    q = np.clip(x[6:], hand.rom_min, hand.rom_max)
    x[6:] = q
    g, mc = P.state(x)
    pose = moved_wrist_poses(P.pose0, x[None])[0]
    return Closing(
        q,
        pose,
        req,
        wrist,
        float(np.linalg.norm(x[3:6])),
        float(np.linalg.norm(x[:3])),
        float(np.abs(q - q0).max()) if len(q0) else 0.0,
        dict(zip(req, (float(v) for v in g))),
        mc,
        P.count,
        wrist_tried=tried,
    )


def _wrist_move_pays(stage1: tuple[np.ndarray, float], stage2: tuple[np.ndarray, float]) -> bool:
    """Whether the wrist move of stage 2 buys what it was made for (grid gaps and clearances).

    It pays when it resolves a penetration that stage 1 left, or when every required digit
    then touches (within :data:`TOUCH_M`). Otherwise (a digit stays off the object however far
    the hand moved, e.g. an annotated little finger curled in the air past the end of a handle)
    the move would shift every joint away from the annotation without making the grasp the
    Feix type's, so the fingers-only result of stage 1 is kept and the digit reported.
    """
    g1, mc1 = stage1
    g2, mc2 = stage2
    if mc1 < -PENETRATION_TOL_M and mc2 > mc1 + 1e-4:
        return True
    return bool(np.all(g2 <= TOUCH_M))


# --- the template and the exact contacts ------------------------------------------------------------
def template_name(taxonomy: int) -> str:
    """Our template name of a Feix grasp type (``1`` -> ``"large_diameter"``)."""
    for name, t in TEMPLATES.items():
        if t.feix_number == taxonomy:
            return name
    return TAXONOMY_NAMES.get(taxonomy, f"type {taxonomy}").lower().replace(" ", "_")


def _exact_contacts(hand, obj, wrist_pose, angles):
    """Exact contacts and palm contact (:func:`grav_design.grasp.core.compute_contacts`, the one
    place they are computed), the deepest penetration and per digit its phalanges' gap, metres."""
    contacts, palm_c = compute_contacts(hand, obj, wrist_pose, angles)
    return contacts, palm_c, deepest_penetration_m(contacts, palm_c), digit_gaps_m(contacts)


def _measure_from_fit(cl2: Closing, prev: Closing, W_fit, q_fit) -> None:
    """Measure a later closing's moves from the fitted pose (not from the closing it started
    from), in place; the wrist counts as moved when either moved it."""
    cl2.moved_m = float(np.linalg.norm(cl2.wrist_pose[:3, 3] - W_fit[:3, 3]))
    cl2.rotated_rad = float(np.linalg.norm(matrix_to_rotvec(cl2.wrist_pose[:3, :3] @ W_fit[:3, :3].T)))
    cl2.max_angle_change_rad = float(np.abs(cl2.angles - q_fit).max())
    cl2.wrist_used = cl2.wrist_used or prev.wrist_used


def _close_without_penetration(hand, grid, obj, q_fit, W_fit, required):
    """The first closing from the fitted pose (:func:`close_digits`); while the exact check
    finds a part deeper than :data:`PENETRATION_TOL_M`, again with the margin widened by that
    depth (at most twice), the better pose kept. Returns (closing, exact contacts, passes)."""
    margin = MARGIN_M
    # the joint model's bands from the start (the validity check tests them): the fitted angles
    # moved the least into them, and the closing keeps them there
    cl = close_digits(hand, grid, obj, into_joint_band(hand, q_fit), W_fit, required, margin_m=margin, band=True)
    _measure_from_fit(cl, cl, W_fit, q_fit)  # the moves from the fitted pose, not the banded start
    contacts, palm_c, worst, touch = _exact_contacts(hand, obj, cl.wrist_pose, cl.angles)
    passes = 1
    while worst > PENETRATION_TOL_M and passes < 3:
        margin += worst
        cl2 = close_digits(
            hand,
            grid,
            obj,
            cl.angles,
            cl.wrist_pose,
            required,
            margin_m=margin,
            allow_wrist=True if cl.wrist_used else None,
            band=True,
        )
        c2 = _exact_contacts(hand, obj, cl2.wrist_pose, cl2.angles)
        passes += 1
        if c2[2] < worst:
            _measure_from_fit(cl2, cl, W_fit, q_fit)
            cl, (contacts, palm_c, worst, touch) = cl2, c2
    return cl, (contacts, palm_c, worst, touch), passes


#: Repair passes of the closing towards a valid grasp (issue 24), and the palm targets of each
#: pass (one-sided: the palm proper pulled until this close, metres).
REPAIR_PALM_WITHIN_M = (0.003, 0.001)
#: In the last repair pass, free digits this close to the object (metres) close onto it too.
NEAR_DIGIT_M = 0.015
#: The palm-first repair slides the palm until this close to the object (metres), at most
#: PALM_FIRST_MAX_M along its palmar normal.
PALM_FIRST_GAP_M = 0.001
PALM_FIRST_MAX_M = 0.05


def _repair_targets(hand, S: HandSamples, tpl, required, best, within_palm: float):
    """(start angles, names, parts, within) of a repair closing from ``best`` (closing, exact
    contacts, validity): see :func:`_close_until_valid`."""
    failed = {c.name for c in best[2].failed()}
    q = best[0].angles
    if "joint_band" in failed:
        q = into_joint_band(hand, q)
    names = list(required)
    parts: dict[str, np.ndarray] = {}
    within: dict[str, float] = {}
    for f in required:
        if named_part(tpl, f) == "pad" and f in S.distal:
            parts[f] = S.distal[f]
    if tpl is not None and tpl.opposition == "palm" and failed & {"palm", "holds"}:
        names.append("palm")
        parts["palm"] = _palmar_samples(S, hand)
        within["palm"] = within_palm
    if "holds" in failed and within_palm == REPAIR_PALM_WITHIN_M[-1]:
        # the last pass: digits the type leaves free but that lie within NEAR_DIGIT_M of the
        # object close onto it too (one-sided), adding contacts that may hold it
        touch = best[1][3]
        if tpl is not None and tpl.opposition == "palm":  # wrap: the tips close round the part too
            for f in required:
                if f != "thumb" and f in S.distal:
                    names.append(f"{f}_tip")
                    parts[f"{f}_tip"] = S.distal[f]
                    within[f"{f}_tip"] = TARGET_GAP_M
        for f in FINGERS:
            if f not in names and f in S.phalanges and touch.get(f, math.inf) <= NEAR_DIGIT_M:
                names.append(f)
                within[f] = TARGET_GAP_M
    return q, names, parts, within


#: The squeeze (a grip that does not hold): segments of digits within this of the object
#: (exact, their digit's phalanges) close onto it one by one, metres.
SQUEEZE_NEAR_M = 0.02


def _squeeze_targets(hand, S: HandSamples, tpl, required, best):
    """(start angles, names, parts, within) of the squeeze: every phalanx of every digit within
    :data:`SQUEEZE_NEAR_M` of the object (the required ones always) closes onto it, one target
    per segment (the check counts one contact per segment), and for palm types the palm proper
    (a grip that does not hold needs more contacts, spread along the digits)."""
    q, names, parts, within = _repair_targets(hand, S, tpl, required, best, REPAIR_PALM_WITHIN_M[-1])
    touch = best[1][3]
    for f in FINGERS:
        if f not in S.phalanges or (f not in required and touch.get(f, math.inf) > SQUEEZE_NEAR_M):
            continue
        for seg in np.unique(S.capsule_of[S.phalanges[f]]):
            key = f"{f}_{S.segment_of[S.capsule_of == seg][0]}_segment"
            names.append(key)
            parts[key] = np.flatnonzero(S.capsule_of == seg)
            within[key] = TARGET_GAP_M
    return q, names, parts, within


def palm_onto_surface(hand, obj, wrist_pose, target_m: float = PALM_FIRST_GAP_M):
    """The wrist pose slid along the palm's palmar normal (the hand's -Y) until the palm slab is
    within ``target_m`` of the object (exact distances, python-fcl), or None when it is already
    that close or the slide would not bring it there within :data:`PALM_FIRST_MAX_M`.

    Sphere tracing: each step moves by the slab's gap minus half ``target_m`` (a rigid slide
    lowers the gap by at most its own length), so the slab never enters the object on the way.
    """
    col = collider_for(obj)
    verts = hand.palm.vertices
    pose = np.array(wrist_pose, dtype=float)
    n = -pose[:3, 1]
    gap = col.palm_distance(verts, pose, check_inside=True, depth=False)
    if gap <= target_m:
        return None
    moved = 0.0
    for _ in range(40):
        step = max(gap - 0.5 * target_m, 2e-4)
        if moved + step > PALM_FIRST_MAX_M:
            return None
        pose[:3, 3] += step * n
        moved += step
        gap = col.palm_distance(verts, pose, check_inside=True, depth=False)
        if gap <= target_m:
            return pose if gap > 0 else None
    return None


def _palmar_samples(S: "HandSamples", hand) -> np.ndarray:
    """Indices (into the sample points) of the palm slab's palmar-face samples."""
    y = float(hand.palm.vertices[0, 1])
    return len(S.radius) + np.flatnonzero(np.abs(S.palm[:, 1] - y) < 1e-6)


def _rank(v) -> tuple:
    """Order of validities, best first: valid, then fewer failed checks, then a larger load factor."""
    return (0 if v.ok else 1, len(v.failed()), -min(v.load_factor, 1.0))


def _opposite_point(obj, validity, required) -> np.ndarray | None:
    """The surface point across the object from the required fingers' contacts (their mean point
    along their mean inward normal, the first exit of that ray), or None."""
    fingers = [c for c in validity.contacts if c["part"].split()[0] in required and c["part"].split()[0] != "thumb"]
    if not fingers:
        return None
    c = np.mean([f["point_mm"] for f in fingers], axis=0) / 1000.0
    n = np.mean([f["normal"] for f in fingers], axis=0)
    ln = float(np.linalg.norm(n))
    if ln < 1e-6:
        return None
    n = n / ln
    with MESH_QUERY_LOCK:  # the mesh's ray and rtree queries are not thread safe
        hits, _, _ = obj.mesh.ray.intersects_location([c + 1e-3 * n], [n])
    if not len(hits):
        return None
    t = (np.asarray(hits) - c) @ n
    ok = t > 2e-3
    if not np.any(ok):
        return None
    return np.asarray(hits)[ok][np.argmin(t[ok])]


def _attempt(hand, grid, obj, check, best, W_fit, q_fit, targets, pose=None, allow_wrist=None, points=None):
    """One repair closing from ``best`` (closing, exact contacts, validity) towards ``targets``
    (start angles, names, parts, within): (closing, exact contacts, validity)."""
    q, names, parts, within = targets
    pose = best[0].wrist_pose if pose is None else pose
    cl = close_digits(
        hand, grid, obj, q, pose, names, parts=parts, within=within, band=True, allow_wrist=allow_wrist, points=points
    )
    _measure_from_fit(cl, best[0], W_fit, q_fit)
    ex = _exact_contacts(hand, obj, cl.wrist_pose, cl.angles)
    return cl, ex, check(cl, ex)


def _geometry_failed(failed: set[str]) -> bool:
    """Whether the palm or a required digit is off the object (what a wrist move can mend)."""
    return "palm" in failed or any(n.startswith("touch_") for n in failed)


def _close_until_valid(hand, grid, obj, taxonomy, required, cl, exact, roles_of, W_fit, q_fit, mass_g):
    """Close onto the surface until the record passes the validity check (issue 24).

    The imported grasp is checked (:func:`grav_design.grasp.validity.check_grasp`); when it fails,
    repair closings start from it, each aimed at the failed checks, with the smallest joint
    change and the wrist moved only when needed (as in :func:`close_digits`):

    1. up to two passes: each required digit closes the part its Feix type names (the pad of
       pad types), the palm proper joins for palm types whose palm or hold fails, joints into
       the joint model's bands; kept when the validity ranks better (:func:`_rank`);
    2. a grip that does not hold: the squeeze (:func:`_squeeze_targets`, every segment near the
       object onto it);
    3. palm types whose palm or hold fails: palm first (:func:`palm_onto_surface`, then the
       digits re-close);
    4. a grip that still does not hold: the thumb pad onto the point across the object from
       the fingers' pads;
    5. the palm or a required digit still off the object: the same targets with the wrist free
       (a move of the hand, penalised and reported).

    Steps 2-5 are larger changes: each is kept only when it makes the grasp valid, and the
    repair stops at the first valid grasp. Returns (closing, exact contacts, validity, repair
    record for ``placement["import"]``).
    """
    tname = template_name(taxonomy)
    tpl = TEMPLATES.get(tname)

    def check(c, ex):
        g = Grasp(hand, obj, c.wrist_pose, c.angles, roles_of(ex[3]), tname, ex[0], palm_contact=ex[1])
        return check_grasp(g, mass_g=mass_g)

    v = check(cl, exact)
    rec: dict[str, Any] = {"valid_before": v.ok, "failed_before": [c.name for c in v.failed()], "passes": 0}
    if v.ok:
        rec.update(valid_after=True, failed_after=[])
        return cl, exact, v, rec
    S = hand_samples(hand)
    best = (cl, exact, v)
    run = (hand, grid, obj, check)
    holds_only = None  # the best pass that fails only its hold (the squeeze's start when one exists)
    for within_palm in REPAIR_PALM_WITHIN_M:
        new = _attempt(*run, best, W_fit, q_fit, _repair_targets(hand, S, tpl, required, best, within_palm))
        rec["passes"] += 1
        if [c.name for c in new[2].failed()] == ["holds"] and (
            holds_only is None or _rank(new[2]) < _rank(holds_only[2])
        ):
            holds_only = new
        if _rank(new[2]) < _rank(best[2]):
            best = new
        if best[2].ok:
            break

    def targets(b):  # the squeeze when the grip does not hold, else the last repair pass's targets
        if "holds" in {c.name for c in b[2].failed()}:
            return _squeeze_targets(hand, S, tpl, required, b)
        return _repair_targets(hand, S, tpl, required, b, REPAIR_PALM_WITHIN_M[-1])

    def failed():
        return set() if best[2].ok else {c.name for c in best[2].failed()}

    if "holds" in failed() or (holds_only is not None and not best[2].ok):
        start = best if "holds" in failed() or holds_only is None else holds_only
        new = _attempt(*run, start, W_fit, q_fit, _squeeze_targets(hand, S, tpl, required, start))
        rec["passes"] += 1
        rec["squeeze_kept"] = new[2].ok
        if new[2].ok:
            best = new
    if tpl is not None and tpl.opposition == "palm" and failed() & {"palm", "holds"}:
        pose_p = palm_onto_surface(hand, obj, best[0].wrist_pose)
        if pose_p is not None:
            new = _attempt(*run, best, W_fit, q_fit, targets(best), pose=pose_p)
            new[0].wrist_used = True
            rec["passes"] += 1
            rec["palm_first_mm"] = round(float(np.linalg.norm(pose_p[:3, 3] - best[0].wrist_pose[:3, 3])) * 1000, 3)
            rec["palm_first_kept"] = new[2].ok
            if new[2].ok:
                best = new
    if tpl is not None and "holds" in failed() and "thumb" in S.phalanges:
        pt = _opposite_point(obj, best[2], required)
        if pt is not None:
            q, names, parts, within = _repair_targets(hand, S, tpl, required, best, REPAIR_PALM_WITHIN_M[-1])
            names = names if "thumb" in names else names + ["thumb"]  # a palm type's free thumb too
            new = _attempt(*run, best, W_fit, q_fit, (q, names, parts, within), points={"thumb": pt})
            rec["passes"] += 1
            rec["thumb_opposed_kept"] = new[2].ok
            rec["thumb_moved_mm"] = _thumb_pad_move_mm(hand, best[0], new[0])
            if new[2].ok:
                best = new
    if _geometry_failed(failed()):
        new = _attempt(*run, best, W_fit, q_fit, targets(best), allow_wrist=True)
        rec["passes"] += 1
        rec["wrist_repair_kept"] = new[2].ok
        rec["wrist_repair_mm"] = round(new[0].moved_m * 1000.0, 3)
        if new[2].ok:
            best = new
    rec.update(valid_after=best[2].ok, failed_after=[c.name for c in best[2].failed()])
    return best[0], best[1], best[2], rec


def _thumb_pad_move_mm(hand, before: Closing, after: Closing) -> float:
    """How far the thumb pad moved (object frame) between two closings, mm."""
    k = FINGERS.index("thumb")
    pad = hand.elements(after.angles[None], ("pad",))["pad"][0, k]
    pad0 = hand.elements(before.angles[None], ("pad",))["pad"][0, k]
    w = transform_points(after.wrist_pose, pad[None])[0] - transform_points(before.wrist_pose, pad0[None])[0]
    return round(float(np.linalg.norm(w)) * 1000.0, 3)
