"""MANO joint positions without the MANO model: posing, fingertips, a MANO-sized hand.

A MANO pose is 16 axis-angle rotations (radians): the global rotation, then 15 joints in
MANO order (index 1-3, middle 1-3, pinky 1-3, ring 1-3, thumb 1-3). With the 16 rest-pose
joint centres ``J`` of the MANO hand (read at run time from the data folder's
``mano_rest_joints.json``: they derive from the licensed MANO model and are never stored in
this package) its joints are posed SMPL-style (YCB-Affordance README, "Posed MANO joints")::

    G_0 = (R_0, J_0)        G_k = G_parent(k) · (R_k, J_k − J_parent(k))
    posed joint k = translation of G_k + mano_trans

MANO has no joints at the fingertips; a tip is estimated along the posed distal bone: the
rest direction of the middle phalanx (``J3 − J2`` for the index) turned by the rotation of
``G`` of the distal joint, :data:`TIP_FACTOR` × that phalanx's length from the distal joint
(the README's estimate; in its check these tips lie a median 4.4 mm from the surface).

:func:`mano_hand` makes our hand the MANO hand's size: its base joints (finger MCPs, thumb
CMC) at MANO's rest joints, its segment lengths MANO's bone lengths (the distal segment ends
at the estimated tip), the rest (thickness, palm outline, RoM) from a base hand scaled to
MANO's size. :func:`positions_to_mano` is the inverse of the posing for such a hand (the
rotations that reproduce given joint positions; used for synthetic records in the tests).

Frames: the MANO rest frame is the frame ``J`` is written in; the object frame is where
``mano_trans`` lives; "hand frame" is ours (docs/architecture.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.orders import MANO_ORDER
from grav_design.hand import Hand, get_hand
from grav_design.hand import scale as scale_hand
from grav_design.hand.names import SEGMENTS

#: The 16 MANO joints in the order of the pose vector (the first 16 of the 21-joint MANO order).
MANO_JOINTS: tuple[str, ...] = MANO_ORDER[:16]

#: Parent of each MANO joint (-1 for the root).
MANO_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14)

#: Rest-pose wrist joint of the MANO right hand with zero shape, metres (the data README's J0;
#: the global rotation acts about it, so the wrist sits at mano_trans + J0).
MANO_J0 = np.array([0.09566994, 0.00638343, 0.0061863])

#: A fingertip lies this many middle-phalanx lengths beyond the distal joint, along the posed
#: distal bone (YCB-Affordance README, "Posed MANO joints").
TIP_FACTOR = 0.9

#: Per MANO tip (thumb, index, middle, ring, pinky: the tip order of MANO_ORDER), the distal
#: joint and its parent (whose bone gives the rest direction and length).
TIP_CHAIN: tuple[tuple[int, int], ...] = ((15, 14), (3, 2), (6, 5), (12, 11), (9, 8))

#: Our finger -> its three MANO joints (base, middle, distal) and its MANO tip index (0-4).
FINGER_MANO: dict[str, tuple[tuple[int, int, int], int]] = {
    "thumb": ((13, 14, 15), 0),
    "index": ((1, 2, 3), 1),
    "middle": ((4, 5, 6), 2),
    "ring": ((10, 11, 12), 3),
    "little": ((7, 8, 9), 4),
}

#: Name of the rest-joint file inside the data folder's ycb_affordance/.
REST_FILE = "mano_rest_joints.json"


@dataclass(frozen=True)
class ManoRest:
    """The 16 rest-pose joint centres of a MANO hand (metres, MANO rest frame) and its tree."""

    joints: np.ndarray
    parents: tuple[int, ...] = MANO_PARENTS
    source: str = ""

    def __post_init__(self):
        j = np.asarray(self.joints, dtype=float)
        if j.shape != (16, 3) or not np.all(np.isfinite(j)):
            raise GravError(f"MANO rest joints must be 16 finite (x, y, z) values in metres, got shape {j.shape}.")
        if tuple(self.parents) != MANO_PARENTS:
            raise GravError(
                f"the MANO kinematic tree of {self.source or 'the rest joints'} is not MANO's "
                f"(parents {list(self.parents)} instead of {list(MANO_PARENTS)})."
            )
        j.setflags(write=False)
        object.__setattr__(self, "joints", j)

    def key(self) -> tuple:
        return tuple(np.round(self.joints, 9).ravel().tolist())


def read_mano_rest(path) -> ManoRest:
    """Read ``mano_rest_joints.json`` (keys ``order``, ``parents``, ``joints_m``)."""
    p = Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
        joints = np.asarray(d["joints_m"], dtype=float)
        parents = tuple(int(v) for v in d["parents"])
        order = tuple(str(v) for v in d.get("order", ()))
    except FileNotFoundError:
        raise GravError(f"{p} is absent: the import by joint positions needs MANO's rest joints there.") from None
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise GravError(f"{p} is not a MANO rest-joint file ({type(exc).__name__}: {exc}).") from None
    expected = (
        "wrist",
        "index1",
        "index2",
        "index3",
        "middle1",
        "middle2",
        "middle3",
        "little1",
        "little2",
        "little3",
        "ring1",
        "ring2",
        "ring3",
        "thumb1",
        "thumb2",
        "thumb3",
    )
    if order and tuple(o.replace("pinky", "little") for o in order) != expected:
        raise GravError(f"{p} lists its joints in the order {list(order)}, not MANO's {list(expected)}.")
    return ManoRest(joints, parents, str(p))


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
    small = th[..., 0] <= 1e-12
    if np.any(small):
        R = np.where(small[..., None, None], eye, R)
    return R


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 3) axis-angle, radians (angle in [0, π])."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=float)
    return Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(R.shape[:-2] + (3,))


def _check_pose(mano_pose, mano_trans) -> tuple[np.ndarray, np.ndarray, bool]:
    raw = np.asarray(mano_pose, dtype=float)
    single = raw.ndim == 1
    if not (raw.size % 48 == 0 and raw.ndim <= 2 and raw.size):
        raise GravError(f"a MANO pose has 48 axis-angle values (16 joints x 3), got shape {np.shape(mano_pose)}.")
    pose = raw.reshape(-1, 48)
    trans = np.asarray(mano_trans, dtype=float).reshape(-1, 3)
    if len(trans) != len(pose):
        raise GravError(f"{len(pose)} MANO poses but {len(trans)} translations.")
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(trans))):
        raise GravError("the MANO pose or translation contains NaN or infinite values.")
    return pose, trans, single


def pose_mano(rest: ManoRest, mano_pose, mano_trans):
    """Posed MANO joints and their accumulated rotations.

    Parameters
    ----------
    rest : ManoRest
    mano_pose : (48,) or (N, 48) float, radians (axis-angle, MANO joint order)
    mano_trans : (3,) or (N, 3) float, metres

    Returns
    -------
    joints : (N, 16, 3) or (16, 3) float, metres, object frame
    rotations : (N, 16, 3, 3) or (16, 3, 3) float — the rotation part of ``G_k``
    """
    pose, trans, single = _check_pose(mano_pose, mano_trans)
    J = rest.joints
    local = rotvec_to_matrix(pose.reshape(-1, 16, 3))
    A = np.empty_like(local)
    t = np.empty((len(pose), 16, 3))
    for k, par in enumerate(MANO_PARENTS):
        if par < 0:
            A[:, k] = local[:, k]
            t[:, k] = J[k]
        else:
            A[:, k] = A[:, par] @ local[:, k]
            t[:, k] = t[:, par] + A[:, par] @ (J[k] - J[par])
    t += trans[:, None, :]
    if single:
        return t[0], A[0]
    return t, A


def mano_tips(rest: ManoRest, joints, rotations) -> np.ndarray:
    """(…, 5, 3) estimated fingertips (thumb, index, middle, ring, pinky) of posed joints."""
    J = rest.joints
    out = []
    for d, m in TIP_CHAIN:
        out.append(joints[..., d, :] + TIP_FACTOR * np.einsum("...ij,j->...i", rotations[..., d, :, :], J[d] - J[m]))
    return np.stack(out, axis=-2)


def mano_points(rest: ManoRest, mano_pose, mano_trans) -> np.ndarray:
    """(21, 3) (or (N, 21, 3)) posed MANO joints and estimated tips in MANO order (metres)."""
    P, A = pose_mano(rest, mano_pose, mano_trans)
    return np.concatenate([P, mano_tips(rest, P, A)], axis=-2)


# --- our hand at MANO's size ----------------------------------------------------------------------------
def rest_frame(rest: ManoRest) -> np.ndarray:
    """(3, 3) our hand-frame axes in MANO's rest frame (columns X radial, Y dorsal, Z distal).

    Z runs from the wrist to the middle MCP (our +Z is distal along the third metacarpal), X
    is the little-to-index MCP direction made perpendicular to Z, Y = Z × X.
    """
    J = rest.joints
    z = J[4] - J[0]
    z = z / np.linalg.norm(z)
    x = J[1] - J[7]
    x = x - x.dot(z) * z
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def mano_lengths(rest: ManoRest) -> dict[str, float]:
    """Our segment lengths ("finger:segment" -> m) from MANO's bone lengths; the distal
    segment ends at the estimated tip (:data:`TIP_FACTOR` × the middle phalanx)."""
    J = rest.joints
    out = {}
    for f, ((a, b, c), _) in FINGER_MANO.items():
        l0 = float(np.linalg.norm(J[b] - J[a]))
        l1 = float(np.linalg.norm(J[c] - J[b]))
        for seg, v in zip(SEGMENTS[f], (l0, l1, TIP_FACTOR * l1)):
            out[f"{f}:{seg}"] = v
    return out


_MANO_HANDS: dict[tuple, object] = {}


def mano_hand(rest: ManoRest, base=None):
    """Our hand with MANO's size: base joints at MANO's rest joints, MANO's bone lengths.

    The base hand (default: the default preset; it must be a right hand, as MANO's is) is first
    scaled to MANO's hand length (wrist to middle fingertip), which sets thickness, palm outline
    and the thumb's palmar offset in proportion; then the five base joints (finger MCPs, thumb
    CMC) are put at MANO's rest joints (in our hand frame, :func:`rest_frame`) and the 15
    segment lengths set to MANO's (:func:`mano_lengths`). Angles, RoM and the rest of the
    model are the base hand's.
    """
    base = get_hand(base)
    if base.side != "right":
        raise GravError(f"the MANO hand is a right hand; {base.name} is a {base.side} hand.")
    key = (rest.key(), base.spec.to_json())
    hit = _MANO_HANDS.get(key)
    if hit is not None:
        return hit
    J = rest.joints
    R = rest_frame(rest)
    local = (J - J[0]) @ R  # R^T (J - J0): rest joints in our hand frame
    lengths = mano_lengths(rest)
    mano_len = float(np.linalg.norm(local[4])) + sum(lengths[f"middle:{s}"] for s in ("proximal", "middle", "distal"))
    ours = float(np.linalg.norm(base.base_position["middle"])) + sum(
        base.segment_length[("middle", s)] for s in ("proximal", "middle", "distal")
    )
    scaled = scale_hand(base, mano_len / ours)
    positions = {
        f"{f}_{'CMC' if f == 'thumb' else 'MCP'}": tuple(float(v) for v in local[FINGER_MANO[f][0][0]])
        for f in FINGER_MANO
    }
    spec = scaled.spec.updated(
        name=f"mano-{base.name}",
        segment_lengths_m={**scaled.spec.segment_lengths_m, **lengths},
        joint_positions_m={**scaled.spec.joint_positions_m, **positions},
    )
    hand = Hand(spec)
    if len(_MANO_HANDS) > 8:
        _MANO_HANDS.clear()
    _MANO_HANDS[key] = hand
    return hand


def _min_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking direction ``a`` onto direction ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    s = float(np.linalg.norm(v))
    c = float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return rotvec_to_matrix(np.pi * axis / np.linalg.norm(axis))
    return rotvec_to_matrix(v / s * np.arctan2(s, c))


def positions_to_mano(rest: ManoRest, points) -> tuple[np.ndarray, np.ndarray]:
    """MANO pose and translation whose posed joints and tips (:func:`mano_points`) are ``points``.

    Exact when the points have MANO's palm shape and bone lengths (the joints of
    :func:`mano_hand` in any pose whose little MCP flexion stays below the palm arch's start:
    the arch's CMC V flexion moves the little MCP, which MANO's rigid palm cannot): the global
    rotation aligns the palm (Kabsch on the wrist, the finger MCPs and the thumb CMC), each
    joint's rotation is the smallest turn that lays its rest bone along the posed one (no
    twist about the bone).

    Parameters
    ----------
    rest : ManoRest
    points : (21, 3) float, metres, MANO order

    Returns
    -------
    mano_pose : (48,) float, radians;  mano_trans : (3,) float, metres
    """
    P = np.asarray(points, dtype=float)
    if P.shape != (21, 3):
        raise GravError(f"expected 21 points in MANO order, got shape {P.shape}.")
    J = rest.joints
    palm = [0, 1, 4, 7, 10, 13]
    a = J[palm] - J[0]
    b = P[palm] - P[0]
    U, _, Vt = np.linalg.svd(b.T @ a)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    A = {0: U @ D @ Vt}
    theta = np.zeros((16, 3))
    theta[0] = matrix_to_rotvec(A[0])
    for (j1, j2, j3), tip in FINGER_MANO.values():
        ends = {j1: P[j2], j2: P[j3], j3: P[16 + tip]}
        rest_bone = {j1: J[j2] - J[j1], j2: J[j3] - J[j2], j3: J[j3] - J[j2]}
        start = {j1: P[j1], j2: P[j2], j3: P[j3]}
        for k in (j1, j2, j3):
            par = MANO_PARENTS[k]
            cur = A[par] @ rest_bone[k]
            Ak = _min_rotation(cur, ends[k] - start[k]) @ A[par]
            A[k] = Ak
            theta[k] = matrix_to_rotvec(A[par].T @ Ak)
    trans = P[0] - J[0]
    return theta.reshape(48), trans


def projected_levenberg_marquardt(batch, x0, lo, hi, max_iter: int = 40, eps: float = 1e-6, tol: float = 1e-12):
    """Minimise ``0.5·|r(x)|²`` within the box ``[lo, hi]`` (damped Gauss-Newton, steps clipped to the box).

    ``batch(X)`` maps (N, n) parameter rows to (N, m) residual rows; the Jacobian comes from
    one batched forward difference per iteration (over the free variables only). Each iteration
    tries up to 8 dampings (×4 each): the first alone, and when it does not lower the cost the
    other 7 in one batched call, the first that lowers it taken (the iterates of trying them one
    by one, at one call's cost). Normal equations are formed with ``einsum`` (no multi-threaded
    BLAS: small dense problems on a shared machine).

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
    cols = np.flatnonzero(free)  # fixed variables (lo == hi) need no column of the Jacobian
    if not len(cols):
        return x
    for _ in range(max_iter):
        step = np.where(x + eps <= hi, eps, -eps)
        X = np.repeat(x[None], len(cols), axis=0)
        X[np.arange(len(cols)), cols] += step[cols]
        J = np.zeros((n, len(r)))
        J[cols] = (batch(X) - r[None]) / step[cols, None]  # row i = d r / d x_i
        A = np.einsum("im,jm->ij", J, J)
        g = np.einsum("im,m->i", J, r)
        # variables at a bound with the gradient pushing outwards stay put
        blocked = ((x <= lo + 1e-12) & (g > 0)) | ((x >= hi - 1e-12) & (g < 0)) | ~free
        lams = lam * 4.0 ** np.arange(8)
        xs = _damped_steps(A, g, blocked, x, lo, hi, lams[:1])
        rs = batch(xs)
        cs = np.einsum("nm,nm->n", rs, rs)
        if not cs[0] < cost:
            xs = _damped_steps(A, g, blocked, x, lo, hi, lams[1:])
            rs = batch(xs)
            cs = np.einsum("nm,nm->n", rs, rs)
            lams = lams[1:]
        ok = np.flatnonzero(cs < cost)
        if not len(ok):
            break
        k = int(ok[0])
        improved = cost - float(cs[k]) > tol * max(cost, 1e-30)
        x, r, cost = xs[k], rs[k], float(cs[k])
        lam = max(float(lams[k]) / 3.0, 1e-9)
        if not improved:
            break
    return x


def _damped_steps(A, g, blocked, x, lo, hi, lams) -> np.ndarray:
    """(len(lams), n): the Levenberg-Marquardt steps from ``x`` for each damping (Marquardt's
    diagonal scaling), blocked variables held, clipped to the box."""
    n = len(x)
    D = np.diag(np.diag(A)) + 1e-12 * np.eye(n)
    rhs = np.where(blocked, 0.0, -g)
    out = np.empty((len(lams), n))
    for i, lam in enumerate(lams):
        M = A + lam * D
        M[blocked] = 0.0
        M[:, blocked] = 0.0
        M[blocked, blocked] = 1.0
        out[i] = np.clip(x + np.linalg.solve(M, rhs), lo, hi)
    return out


def moved_wrist_poses(pose0: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(N, 4, 4): the wrist pose ``pose0`` rotated by ``X[:, :3]`` (rotation vectors, about the
    wrist) and translated by ``X[:, 3:6]`` (metres): the wrist part of a closing's variables."""
    n = len(X)
    out = np.zeros((n, 4, 4))
    out[:, :3, :3] = rotvec_to_matrix(X[:, :3]) @ pose0[:3, :3]
    out[:, :3, 3] = pose0[:3, 3] + X[:, 3:6]
    out[:, 3, 3] = 1.0
    return out
