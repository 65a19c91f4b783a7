"""MANO-style joint rotations applied to our anthropometric hand (no MANO model needed).

A MANO pose is 16 axis-angle rotations (radians): the global rotation, then 15 joints in
MANO order (index 1-3, middle 1-3, pinky 1-3, ring 1-3, thumb 1-3). They act SMPL-style on
the rest joints ``J`` (metres) of a hand lying in MANO's world-aligned rest frame::

    G_0 = [R(θ_0) | J_0]        G_k = G_parent(k) · [R(θ_k) | J_k − J_parent(k)]

so every rotation is expressed in the world-aligned rest frame, not in a bone-local frame,
and the posed joint k sits at the translation of ``G_k`` (plus ``mano_trans``).

MANO's own rest joints come from the licensed model, which we neither have nor use. Instead
we put OUR zero-pose (flat) hand into MANO's rest frame with a calibrated rotation
``R_cal`` and offset, use our joints as ``J``, apply the rotations along our kinematic tree
(MANO joint k <-> our MCP/PIP/DIP and thumb CMC/MCP/IP; a fingertip follows its last joint)
and read off our 21 joint positions. :func:`fit_hand_angles` then finds our 21 joint angles
(within the range of motion) that reproduce them; :func:`hand_to_mano` is the exact inverse
for poses of our own hand (the round trip the tests check).

Frames: "hand frame" is ours (docs/architecture.md); the MANO rest frame is the frame the
rotations are written in; the object frame is where ``mano_trans`` lives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.names import FINGER_DOFS, FINGERS, JOINTS, finger_joint_indices
from grav_design.grasp.orders import MANO_ORDER

#: The 16 MANO joints in the order of the pose vector (the first 16 of the 21-joint MANO order).
MANO_JOINTS: tuple[str, ...] = MANO_ORDER[:16]

#: Parent of each MANO joint (-1 for the root).
MANO_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14)

_MANO_FINGER = {"index": "index", "middle": "middle", "pinky": "little", "ring": "ring", "thumb": "thumb"}

#: For each MANO joint, our joint (JOINTS name) it drives.
MANO_TO_JOINT: tuple[str, ...] = ("wrist",) + tuple(
    f"{_MANO_FINGER[m]}_{j}"
    for m in ("index", "middle", "pinky", "ring", "thumb")
    for j in (("CMC", "MCP", "IP") if m == "thumb" else ("MCP", "PIP", "DIP"))
)

#: Rest-pose wrist joint of the MANO right hand with zero shape, metres (the data README's J0;
#: the global rotation acts about it, so the wrist sits at mano_trans + J0).
MANO_J0 = np.array([0.09566994, 0.00638343, 0.0061863])


def _mano_index_of_joint() -> np.ndarray:
    """For each of our 21 joints, the MANO joint whose transform carries it (tips: the last one)."""
    out = np.zeros(len(JOINTS), dtype=int)
    for i, name in enumerate(JOINTS):
        if name.endswith("_tip"):
            finger = name[: -len("_tip")]
            last = "IP" if finger == "thumb" else "DIP"
            out[i] = MANO_TO_JOINT.index(f"{finger}_{last}")
        else:
            out[i] = MANO_TO_JOINT.index(name)
    return out


#: (21,) for each of our joints the MANO joint it moves with.
JOINT_CARRIER = _mano_index_of_joint()
#: (21,) our parent joint of each joint (the wrist for the base joints).
JOINT_PARENT = np.array([-1] + [0 if JOINTS[i - 1] == "wrist" or JOINTS[i - 1].endswith("_tip") else i - 1
                                for i in range(1, len(JOINTS))])
#: (21,) the MANO joint whose rotation turns the bone ending at each of our joints (the
#: carrier of its parent joint: the wrist for the base joints).
JOINT_PARENT_CARRIER = np.array([-1] + [int(JOINT_CARRIER[JOINT_PARENT[i]]) for i in range(1, len(JOINTS))])


@dataclass(frozen=True)
class ManoCalibration:
    """How our zero-pose hand sits in MANO's rest frame.

    Attributes
    ----------
    rest_rotvec : (3,) float, radians
        Axis-angle of ``R_cal``: hand-frame directions -> MANO rest-frame directions.
    offset_m : (3,) float, metres, hand frame
        Our wrist relative to MANO's J0 (in our hand frame, before ``R_cal``).
    scale : float
        Size of the data's hand relative to ours: the rest joints are ``scale`` x ours. The
        fit still uses our hand, so 1 means "our hand as it is".
    """

    rest_rotvec: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: float = 1.0

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) ``R_cal`` (columns = our hand's X, Y, Z axes in MANO's rest frame)."""
        return rotvec_to_matrix(np.asarray(self.rest_rotvec, dtype=float))

    def to_dict(self) -> dict:
        return {"rest_rotvec": [float(v) for v in self.rest_rotvec], "offset_mm": [float(v) * 1000 for v in self.offset_m],
                "scale": float(self.scale)}


def rotvec_to_matrix(rv: np.ndarray) -> np.ndarray:
    """Rodrigues: (..., 3) axis-angle (radians) -> (..., 3, 3) rotation matrices."""
    rv = np.asarray(rv, dtype=float)
    th = np.linalg.norm(rv, axis=-1, keepdims=True)
    safe = np.where(th > 1e-12, th, 1.0)
    k = rv / safe
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    zero = np.zeros_like(kx)
    K = np.stack([np.stack([zero, -kz, ky], -1), np.stack([kz, zero, -kx], -1), np.stack([-ky, kx, zero], -1)], -2)
    s = np.sin(th)[..., None]
    c = np.cos(th)[..., None]
    eye = np.broadcast_to(np.eye(3), K.shape)
    R = eye + s * K + (1 - c) * (K @ K)
    small = (th[..., 0] <= 1e-12)
    if np.any(small):
        R = np.where(small[..., None, None], eye, R)
    return R


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 3) axis-angle, radians (angle in [0, π])."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(R.shape[:-2] + (3,))


def mano_rest_joints(hand, calibration: ManoCalibration) -> np.ndarray:
    """(21, 3) our zero-pose joints in MANO's rest frame (metres): ``J0 + R_cal (offset + scale·p)``."""
    Rc = calibration.rotation
    p = calibration.scale * np.asarray(hand.joint_zero, dtype=float) + np.asarray(calibration.offset_m, dtype=float)
    return MANO_J0 + p @ Rc.T


def _check_pose(mano_pose, mano_trans) -> tuple[np.ndarray, np.ndarray, bool]:
    pose = np.asarray(mano_pose, dtype=float)
    single = pose.ndim == 1
    pose = pose.reshape(-1, 48) if pose.size % 48 == 0 and pose.ndim <= 2 else None
    if pose is None:
        raise GravError(f"a MANO pose has 48 axis-angle values (16 joints x 3), got shape {np.shape(mano_pose)}.")
    trans = np.asarray(mano_trans, dtype=float).reshape(-1, 3)
    if len(trans) != len(pose):
        raise GravError(f"{len(pose)} MANO poses but {len(trans)} translations.")
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(trans))):
        raise GravError("the MANO pose or translation contains NaN or infinite values.")
    return pose, trans, single


def mano_world_rotations(mano_pose) -> np.ndarray:
    """(N, 16, 3, 3) accumulated rotations A_k = A_parent · R(θ_k) of the 16 MANO joints."""
    pose = np.asarray(mano_pose, dtype=float).reshape(-1, 16, 3)
    local = rotvec_to_matrix(pose)
    A = np.empty_like(local)
    for k, par in enumerate(MANO_PARENTS):
        A[:, k] = local[:, k] if par < 0 else A[:, par] @ local[:, k]
    return A


def mano_joint_positions(hand, mano_pose, mano_trans, calibration: ManoCalibration):
    """Posed positions of our 21 joints under MANO rotations, object frame.

    Parameters
    ----------
    hand : Hand
    mano_pose : (48,) or (N, 48) float, radians (axis-angle, MANO joint order)
    mano_trans : (3,) or (N, 3) float, metres
    calibration : ManoCalibration

    Returns
    -------
    positions : (N, 21, 3) or (21, 3) float, metres, object frame (JOINTS order)
    wrist_pose : (N, 4, 4) or (4, 4) float, hand frame -> object frame (the rigid palm)
    """
    pose, trans, single = _check_pose(mano_pose, mano_trans)
    J = mano_rest_joints(hand, calibration)
    A = mano_world_rotations(pose)
    n = len(pose)
    P = np.empty((n, len(JOINTS), 3))
    P[:, 0] = MANO_J0 + A[:, 0] @ (J[0] - MANO_J0)  # the root rotation acts about J0
    for i in range(1, len(JOINTS)):
        par = JOINT_PARENT[i]
        rot = A[:, JOINT_PARENT_CARRIER[i]]
        P[:, i] = P[:, par] + rot @ (J[i] - J[par])
    P += trans[:, None, :]
    Rc = calibration.rotation
    wrist = np.zeros((n, 4, 4))
    wrist[:, :3, :3] = A[:, 0] @ Rc
    wrist[:, :3, 3] = MANO_J0 + trans + (A[:, 0] @ (Rc @ np.asarray(calibration.offset_m, dtype=float)))
    wrist[:, 3, 3] = 1.0
    if single:
        return P[0], wrist[0]
    return P, wrist


def hand_to_mano(hand, angles, wrist_pose, calibration: ManoCalibration) -> tuple[np.ndarray, np.ndarray]:
    """MANO-style pose of our own hand: the 48 axis-angles and translation that reproduce it.

    With ``calibration.scale == 1`` :func:`mano_joint_positions` of the result gives exactly
    ``wrist_pose`` applied to ``hand.fk(angles)``. Twist about a bone, which our joints lack,
    is zero.

    Parameters
    ----------
    hand : Hand
    angles : (21,) float, radians
    wrist_pose : (4, 4) float, hand -> object frame, metres
    calibration : ManoCalibration

    Returns
    -------
    mano_pose : (48,) float, radians
    mano_trans : (3,) float, metres
    """
    a = np.asarray(angles, dtype=float).reshape(-1)
    W = np.asarray(wrist_pose, dtype=float)
    Rc = calibration.rotation
    A0 = W[:3, :3] @ Rc.T
    trans = W[:3, 3] - MANO_J0 - A0 @ (Rc @ np.asarray(calibration.offset_m, dtype=float))
    _, rots = hand.fk_frames(a)
    rots = rots[0] if rots.ndim == 4 else rots
    theta = np.zeros((16, 3))
    theta[0] = matrix_to_rotvec(A0)
    for finger in FINGERS:
        B = np.asarray(hand.rest_rotation[finger], dtype=float)
        idx = finger_joint_indices(finger)[:3]
        prev = np.eye(3)
        for j, ji in enumerate(idx):
            Ah = rots[ji] @ B.T  # accumulated rotation of this joint in the hand frame
            k = MANO_TO_JOINT.index(JOINTS[ji])
            theta[k] = matrix_to_rotvec(Rc @ (prev.T @ Ah) @ Rc.T)
            prev = Ah
    return theta.reshape(48), trans


def _finger_guess(hand, finger: str, pts: np.ndarray) -> np.ndarray:
    """Initial joint angles of one finger from its bone directions (hand frame, 4 points)."""
    B = np.asarray(hand.rest_rotation[finger], dtype=float)
    s = float(hand.abduction_sign[finger])
    d = np.diff(pts, axis=0) @ B  # bone directions in the finger's rest frame
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    beta = float(np.arctan2(d[0, 0], d[0, 2]))  # Ry(beta) with beta = s·abd
    u = np.array([np.sin(beta), 0.0, np.cos(beta)])
    phi = np.arctan2(-d[:, 1], d @ u)
    flex = np.r_[phi[0], np.diff(phi)]
    if finger == "thumb":
        q = np.array([flex[0], beta / s, flex[1], 0.0, flex[2]])
    else:
        q = np.array([flex[0], beta / s, flex[1], flex[2]])
    sl = FINGER_DOFS[finger]
    return np.clip(q, hand.rom_min[sl], hand.rom_max[sl])


def projected_levenberg_marquardt(batch, x0, lo, hi, max_iter: int = 40, eps: float = 1e-6, tol: float = 1e-12):
    """Minimise ``0.5·|r(x)|²`` within the box ``[lo, hi]`` (damped Gauss-Newton, steps clipped to the box).

    ``batch(X)`` maps (N, n) parameter rows to (N, m) residual rows; the Jacobian comes from
    one batched forward difference per iteration. Normal equations are formed with
    ``einsum`` (no multi-threaded BLAS: small dense problems on a shared machine).

    Returns
    -------
    (n,) float — the best parameters found.
    """
    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    n = len(x)
    r = batch(x[None])[0]
    cost = float(np.dot(r, r))
    lam = 1e-3
    free = hi - lo > 1e-12
    for _ in range(max_iter):
        step = np.where(x + eps <= hi, eps, -eps)
        X = np.repeat(x[None], n, axis=0)
        X[np.arange(n), np.arange(n)] += step
        J = (batch(X) - r[None]) / step[:, None]  # (n, m): row i = d r / d x_i
        J[~free] = 0.0
        A = np.einsum("im,jm->ij", J, J)
        g = np.einsum("im,m->i", J, r)
        # variables at a bound with the gradient pushing outwards stay put
        blocked = ((x <= lo + 1e-12) & (g > 0)) | ((x >= hi - 1e-12) & (g < 0)) | ~free
        improved = False
        for _try in range(8):
            M = A + lam * (np.diag(np.diag(A)) + 1e-12 * np.eye(n))
            M[blocked] = 0.0
            M[:, blocked] = 0.0
            M[blocked, blocked] = 1.0
            rhs = np.where(blocked, 0.0, -g)
            dx = np.linalg.solve(M, rhs)
            xn = np.clip(x + dx, lo, hi)
            rn = batch(xn[None])[0]
            cn = float(np.dot(rn, rn))
            if cn < cost:
                improved = cost - cn > tol * max(cost, 1e-30)
                x, r, cost = xn, rn, cn
                lam = max(lam / 3.0, 1e-9)
                break
            lam *= 4.0
        if not improved:
            break
    return x



def fit_hand_angles(hand, positions_hand, weights=None, max_iter: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles of our hand (within its RoM) whose joints best match given positions.

    A bounded least-squares fit (:func:`projected_levenberg_marquardt`) of all 21 DOFs to the
    three distal points of every digit (joint 1, joint 2, tip; joint 0 is fixed on the palm),
    started from the bone directions (the digits are independent, so this is five small fits
    solved together).

    Parameters
    ----------
    hand : Hand
    positions_hand : (21, 3) float, metres, hand frame, JOINTS order
    weights : (21,) float, optional
        Weight of each joint's residual (default: 1; the tips count double).

    Returns
    -------
    angles : (21,) float, radians
    residual : (21,) float, metres — distance of each fitted joint to its target
    """
    P = np.asarray(positions_hand, dtype=float)
    if P.shape != (len(JOINTS), 3):
        raise GravError(f"expected 21 joint positions, got shape {P.shape}.")
    w = np.ones(len(JOINTS)) if weights is None else np.asarray(weights, dtype=float)
    if weights is None:
        w[[JOINTS.index(f"{f}_tip") for f in FINGERS]] = 2.0
    lo, hi = np.asarray(hand.rom_min, dtype=float), np.asarray(hand.rom_max, dtype=float)
    x0 = np.zeros(len(lo))
    for finger in FINGERS:
        x0[FINGER_DOFS[finger]] = _finger_guess(hand, finger, P[finger_joint_indices(finger)])
    sel = np.array([i for f in FINGERS for i in finger_joint_indices(f)[1:]])
    target = P[sel]
    ww = w[sel][:, None]

    def batch(X):
        pos = hand.fk(X)
        return ((pos[:, sel] - target) * ww).reshape(len(X), -1)

    best = None
    for start in (x0, np.clip(np.zeros_like(x0), lo, hi)):
        x = projected_levenberg_marquardt(batch, start, lo, hi, max_iter=max_iter, tol=1e-14)
        r = batch(x[None])[0]
        c = float(r @ r)
        if best is None or c < best[1]:
            best = (x, c)
        if c < 1e-16:
            break
    angles = np.clip(best[0], lo, hi)
    fitted = hand.fk(angles)
    return angles, np.linalg.norm(fitted - P, axis=1)


def mano_to_hand(hand, mano_pose, mano_trans, calibration: ManoCalibration):
    """Our joint angles and wrist pose for one MANO pose.

    Returns
    -------
    angles : (21,) float, radians (within the RoM)
    wrist_pose : (4, 4) float, hand -> object frame, metres
    residual : (21,) float, metres — fitted joint vs MANO-posed joint
    positions : (21, 3) float, metres, object frame — the MANO-posed joints
    """
    P, W = mano_joint_positions(hand, mano_pose, mano_trans, calibration)
    inv_r = W[:3, :3].T
    local = (P - W[:3, 3]) @ inv_r.T
    angles, res = fit_hand_angles(hand, local)
    return angles, W, res, P
