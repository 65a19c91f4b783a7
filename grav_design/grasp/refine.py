"""Local refinement of a closed grasp: wrist pose and joints on a grasp energy.

After a candidate is placed and its digits closed (:mod:`grav_design.grasp.auto`), this
module moves the wrist (a rotation about the wrist and a translation) and all 21 joint angles
(within the range of motion) to minimise an energy with one term per concern
(:mod:`solvers.grasp_energy`), by the bounded Gauss-Newton method the YCB-Affordance import
uses (:func:`grav_design.grasp.mano.projected_levenberg_marquardt`):

=================  ==========================================================================
term               residual (metres unless said)
=================  ==========================================================================
contact            each digit the type opposes: its closest clearance (pad for pad types,
                   any phalanx otherwise) minus :data:`TARGET_GAP_M`; for palm-opposition
                   types the palm proper too (the palmar face of the slab over metacarpals
                   2-5, never the thenar) minus :data:`PALM_TARGET_M`
penetration        every capsule-axis and palm sample below :data:`MARGIN_M` clearance (the
                   thumb metacarpal, i.e. the thenar, included)
finger-finger      overlap of capsules of different digits beyond 1 mm, measured as the
                   check does (:func:`~grav_design.grasp.validity.digit_pair_gaps`: the
                   knuckle region, where the skin joins them, left out)
joint band         the DIP-PIP coupling band and the MCP abduction narrowing of docs/hand.md
posture            joint change from the closed pose of the type (:data:`W_POSTURE` per rad)
grip               net wrench of unit pushes at near-contact samples (force closure)
wrist              the wrist's move (small weights: it may move, but not for nothing)
designer           the named part onto ``near`` and the hand's +Y along ``approach``
=================  ==========================================================================

Distances come from a signed distance grid of the object (:func:`object_grid`); the result is
re-measured exactly by the caller. The refinement starts from a pose outside the object (the
closed candidate) and is deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grav_design.grasp.mano import moved_wrist_poses, projected_levenberg_marquardt
from grav_design.grasp.templates import GraspTemplate
from grav_design.grasp.validity import BACK_ANGLE_DEG, digit_pair_gaps, into_joint_band
from grav_design.grasp.ycb_affordance_data import hand_samples
from grav_design.hand import anthropometry as A
from grav_design.hand.names import FINGER_DOFS, FINGERS, JOINTS
from solvers.grasp_energy import (
    band_violations,
    contact_gaps,
    grip_wrench,
    penetration,
)

#: Gap the opposing digits aim at (surface to surface), metres.
TARGET_GAP_M = 0.0005
#: Gap the palm proper aims at, metres.
PALM_TARGET_M = 0.001
#: Clearance every sample keeps, metres (the grid's interpolation error is covered by the
#: exact re-measurement of the caller).
MARGIN_M = 0.0004
#: Digits keep at least this much overlap margin: overlaps up to -margin count (metres; the check
#: allows 2 mm).
OVERLAP_MARGIN_M = -0.001
#: A contact direction within 60 degrees of a segment's dorsal axis is its back (the check's rule).
BACK_COS = math.cos(math.radians(BACK_ANGLE_DEG))
_BASE_JOINT = {"proximal": "MCP", "middle": "PIP", "distal": "DIP"}
_THUMB_BASE = {"metacarpal": "CMC", "proximal": "MCP", "distal": "IP"}
#: Node spacing and band of the object's distance grid, metres.
GRID_SPACING_M = 0.002
GRID_BAND_M = 0.03
#: Weights (residual units: metres; per radian for angles).
W_CONTACT = 1.0
W_PALM = 1.0
#: ... of the free thumb of a palm grasp resting on the object.
W_REST = 0.3
W_PENETRATION = 4.0
W_OVERLAP = 3.0
W_BAND = 0.05
W_POSTURE = 0.004
W_GRIP = 0.002
W_TRANSLATION = 0.05
W_ROTATION = 0.01
W_NEAR = 2.0
W_APPROACH = 0.02
#: Largest wrist rotation (per axis, rad) and translation (per axis, m) of a refinement.
MAX_ROTATION_RAD = 0.4
MAX_TRANSLATION_M = 0.03
#: DIP-PIP band (docs/hand.md "Joint models") used when the hand has no parameters.
GRIP_SCALE_M = 0.0015

_GRIDS: dict[str, object] = {}


def object_grid(obj):
    """Signed distance grid of the object (cached in memory per content hash)."""
    key = f"{obj.content_hash}:{GRID_SPACING_M}:{GRID_BAND_M}"
    g = _GRIDS.get(key)
    if g is None:
        from solvers.sdf import mesh_sdf  # lazy: numba kernels; keeps grav_design.grasp numba-free

        g = mesh_sdf(
            np.asarray(obj.mesh.vertices, dtype=np.float64),
            np.asarray(obj.mesh.faces, dtype=np.int64),
            spacing=GRID_SPACING_M,
            band=GRID_BAND_M,
        )
        if len(_GRIDS) > 16:
            _GRIDS.clear()
        _GRIDS[key] = g
    return g


@dataclass
class Refined:
    """Result of :func:`refine`: the new pose and angles and what the energy said."""

    wrist_pose: np.ndarray
    angles: np.ndarray
    energy_before: float
    energy_after: float
    terms_before: dict[str, float]
    terms_after: dict[str, float]
    moved_mm: float
    rotated_deg: float
    evaluations: int
    pushed_out_mm: float = 0.0


def _band_columns(hand):
    cols = []
    for f in FINGERS[1:]:
        sl = FINGER_DOFS[f]
        i = sl.start
        cols.append((i, i + 1, i + 2, i + 3, float(hand.rom_min[i + 1]), float(hand.rom_max[i + 1])))
    return cols


def _thenar_samples(hand) -> tuple[np.ndarray, float]:
    """The thenar eminence (a capsule fixed in the hand frame), sampled like a finger capsule:
    (axis points (k, 3) every 2 mm, hand frame; radius)."""
    palm_obj = hand.palm
    if palm_obj.thenar_a is not None and palm_obj.thenar_radius_m > 0:
        ta, tb = np.asarray(palm_obj.thenar_a, float), np.asarray(palm_obj.thenar_b, float)
        k = max(2, int(math.ceil(np.linalg.norm(tb - ta) / 0.002)) + 1)
        return ta[None] + np.linspace(0.0, 1.0, k)[:, None] * (tb - ta)[None], float(palm_obj.thenar_radius_m)
    return np.zeros((0, 3)), 0.0


def _contact_groups(hand, S, template: GraspTemplate, roles: dict[str, str]):
    """(palmar sample indices, groups of samples that must touch, their target gaps, weights)."""
    n_caps = len(S.radius)
    palm_y = float(hand.palm.vertices[:, 1].min())
    palmar = n_caps + np.flatnonzero(S.palm[:, 1] <= palm_y + 1e-4)
    groups: list[np.ndarray] = []
    weights: list[float] = []
    pad_types = template.opposition == "pad"
    tlist: list[float] = []
    for f in FINGERS:
        if roles.get(f) != "grasping" or f not in S.phalanges:
            continue
        groups.append(S.distal[f] if pad_types and f in S.distal else S.phalanges[f])
        weights.append(W_CONTACT)
        tlist.append(TARGET_GAP_M)
    if template.opposition == "palm" and len(palmar):
        groups.append(palmar)
        weights.append(W_PALM)
        tlist.append(PALM_TARGET_M)
        # the free thumb of a palm grasp rests on the object (docs/grasps.md): weakly pulled on,
        # so that it closes the grip from the other side where it can
        if roles.get("thumb") == "free" and "thumb" in S.phalanges:
            groups.append(S.phalanges["thumb"])
            weights.append(W_REST)
            tlist.append(TARGET_GAP_M)
    return palmar, groups, np.array(tlist), np.array(weights)


def _push_out(sample, grid, q0, pose0, eps) -> tuple[np.ndarray, float]:
    """Start outside the object: while a sample is inside, the wrist steps out along the surface
    normal at the deepest sample. (the pose, how far it moved, m)."""
    pose0 = pose0.copy()
    pushed = 0.0
    for _ in range(30):
        pts1, _, c1 = sample(q0[None], pose0[None])
        k = int(np.argmin(c1[0]))
        if c1[0, k] >= MARGIN_M:
            break
        p = pts1[0, k]
        d0 = grid.sample(p[None])[0]
        grad = np.array([grid.sample((p + eps * e)[None])[0] - d0 for e in np.eye(3)])
        nrm = float(np.linalg.norm(grad))
        if nrm < 1e-12:
            break
        step = (MARGIN_M - float(c1[0, k]) + 0.0005) * grad / nrm
        pose0[:3, 3] += step
        pushed += float(np.linalg.norm(step))
    return pose0, pushed


def refine(
    hand,
    obj,
    template: GraspTemplate,
    roles: dict[str, str],
    wrist_pose: np.ndarray,
    angles: np.ndarray,
    near_m: np.ndarray | None = None,
    near_part: str = "thumb",
    approach: np.ndarray | None = None,
    max_iter: int = 15,
) -> Refined:
    """Minimise the grasp energy from a closed candidate (see the module docstring).

    Parameters
    ----------
    hand, obj : Hand, GraspObject
    template : the grasp type (its opposition says which parts must touch)
    roles : finger -> "grasping" | "free"
    wrist_pose : (4, 4) hand -> object, angles : (21,) rad — the closed candidate
    near_m : (3,) object-frame point the ``near_part`` ("thumb" ... "little": its pad; "palm":
        the palm proper's centre) is pulled onto, optional
    approach : (3,) unit, optional — the hand's +Y (dorsal: from the object towards the palm's
        back) is pulled along it

    Returns
    -------
    Refined
    """
    grid = object_grid(obj)
    S = hand_samples(hand)
    q0 = np.clip(np.asarray(angles, float), hand.rom_min, hand.rom_max)
    pose0 = np.asarray(wrist_pose, float)
    n_caps = len(S.radius)
    thenar, thenar_r = _thenar_samples(hand)
    palmar, groups, targets, wvec = _contact_groups(hand, S, template, roles)
    cols = _band_columns(hand)
    anatomical = hand.joint_model == "anatomical"
    ratio = float(hand.dip_pip_ratio)
    tol = float(hand.dip_pip_tolerance)
    centre = np.asarray(obj.mesh.centroid, float)
    fi = FINGERS.index(near_part) if near_part in FINGERS else None
    palm_centre = S.palm[palmar - n_caps].mean(axis=0) if len(palmar) else hand.palm.vertices.mean(axis=0)
    count = [0]
    # per capsule, the joint whose frame is its segment's (the dorsal axis is its +Y)
    caps0 = hand.capsules(np.zeros(len(hand.rom_min)))
    seg_joint = np.array(
        [
            JOINTS.index(f"{f}_{(_THUMB_BASE if f == 'thumb' else _BASE_JOINT)[str(sg)]}")
            for f, sg in zip(caps0.finger, caps0.segment)
        ]
    )

    eps = 0.5 * grid.spacing

    def sample(q, poses, caps=None):
        """(points (N, M, 3), grid distance (N, M), clearance (N, M)) of every hand sample."""
        n = len(q)
        pts = S.points(q, poses, caps)
        if len(thenar):
            th = np.einsum("nij,kj->nki", poses[:, :3, :3], thenar) + poses[:, None, :3, 3]
            pts = np.concatenate([pts, th], axis=1)
        m = pts.shape[1]
        sd = grid.sample(pts.reshape(-1, 3)).reshape(n, m)
        clear = sd.copy()
        clear[:, :n_caps] -= S.radius
        if len(thenar):
            clear[:, m - len(thenar) :] -= thenar_r
        return pts, sd, clear

    # start outside the object: while a sample is inside, the wrist steps out along the
    # surface normal at the deepest sample (a candidate closed with another hand model, or a
    # thenar that the closing did not see)
    pose0, pushed = _push_out(sample, grid, q0, pose0, eps)

    def parts(X):
        count[0] += len(X)
        poses = moved_wrist_poses(pose0, X)
        q = X[:, 6:]
        caps, _, jrot = hand.capsules_and_frames(q)  # one forward kinematics for the three uses
        pts, sd, clear = sample(q, poses, caps)
        n, m = clear.shape
        flat = pts.reshape(-1, 3)
        out = {}
        # surface normals (forward differences of the grid) at the samples near the surface
        near = clear < 4 * GRIP_SCALE_M
        normals = np.zeros((n, m, 3))
        if near.any():
            p = flat[near.reshape(-1)]
            d0 = sd[near]
            grad = np.stack([grid.sample(p + eps * e) - d0 for e in np.eye(3)], axis=1)
            normals[near] = grad / (np.linalg.norm(grad, axis=1, keepdims=True) + 1e-12)
        # a phalanx that meets the surface with its back (the surface within 60 deg of its
        # dorsal axis: nail or knuckle) counts one radius farther, as in the check
        dorsal = np.einsum("nij,nsj->nsi", poses[:, :3, :3], jrot[:, seg_joint][..., 1])  # (n, caps, 3)
        to_surface = -normals[:, :n_caps]
        is_back = np.einsum("nki,nki->nk", to_surface, dorsal[:, S.capsule_of]) > BACK_COS
        contact_clear = clear.copy()
        contact_clear[:, :n_caps] += np.where(is_back & near[:, :n_caps], S.radius[None], 0.0)
        g = contact_gaps(contact_clear, groups, 0.0) - targets[None]
        out["contact"] = wvec[None] * g
        out["penetration"] = W_PENETRATION * penetration(clear, MARGIN_M)
        # digit against digit as the check measures it (hand frame; the knuckle region left out)
        out["finger_finger"] = W_OVERLAP * np.maximum(OVERLAP_MARGIN_M - digit_pair_gaps(hand, q, caps=caps)[0], 0.0)
        if anatomical:
            out["band"] = W_BAND * band_violations(q, cols, ratio, tol, 1.0 - A.MCP_ABDUCTION_FRACTION_AT_FULL_FLEXION)
        out["posture"] = W_POSTURE * (q - q0[None])
        # grip: unit pushes at the samples near the surface, normals by forward differences
        out["grip"] = W_GRIP * grip_wrench(pts, normals, np.where(near, clear, np.inf), centre, GRIP_SCALE_M)
        out["wrist"] = np.concatenate([W_ROTATION * X[:, :3], W_TRANSLATION * X[:, 3:6]], axis=1)
        if near_m is not None:
            if fi is not None:
                el = hand.elements(q, ("pad",))["pad"][:, fi]
            else:
                el = np.broadcast_to(palm_centre, (n, 3))
            w = np.einsum("nij,nj->ni", poses[:, :3, :3], el) + poses[:, :3, 3]
            out["near"] = W_NEAR * (w - np.asarray(near_m, float)[None])
        if approach is not None:
            out["approach"] = W_APPROACH * (poses[:, :3, 1] - np.asarray(approach, float)[None])
        return out

    def batch(X):
        return np.concatenate(list(parts(X).values()), axis=1)

    def terms(x):
        return {k: float(np.sum(v[0] ** 2)) for k, v in parts(x[None]).items()}

    x0 = np.concatenate([np.zeros(6), q0])
    lo = np.concatenate([[-MAX_ROTATION_RAD] * 3, [-MAX_TRANSLATION_M] * 3, hand.rom_min])
    hi = np.concatenate([[MAX_ROTATION_RAD] * 3, [MAX_TRANSLATION_M] * 3, hand.rom_max])
    t0 = terms(x0)
    x = projected_levenberg_marquardt(batch, x0, lo, hi, max_iter=max_iter)
    t1 = terms(x)
    pose = moved_wrist_poses(pose0, x[None])[0]
    return Refined(
        pose,
        into_band(hand, x[6:]),
        sum(t0.values()),
        sum(t1.values()),
        t0,
        t1,
        float(np.linalg.norm(x[3:6]) * 1000),
        float(math.degrees(np.linalg.norm(x[:3]))),
        count[0],
        pushed * 1000.0,
    )


def into_band(hand, q: np.ndarray) -> np.ndarray:
    """The angles moved the least way into the range of motion and the joint model's bands:
    the validity check's own projection (:func:`grav_design.grasp.validity.into_joint_band`)."""
    return into_joint_band(hand, q)
