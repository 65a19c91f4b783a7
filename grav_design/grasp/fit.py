"""Fit the hand to tracked joint positions: wrist pose + 21 joint angles (+ lengths).

Given 21 (MANO, MediaPipe) or 26 (OpenXR) tracked points, :func:`fit_positions` solves

    min  Σ_j | W · fk_j(q, L) − p_j |²      q within [rom_min, rom_max]

over the wrist pose W (rotation vector + translation), the 21 joint angles q and, with
``fit_lengths=True``, the 15 segment lengths L and one palm scale factor k (base joints and
palm scaled by k), with ``scipy.optimize.least_squares`` (trust-region reflective, bounds).

Initialisation (exact for noise-free data from our own model):

* wrist pose: Kabsch / Umeyama alignment of the six rigid palm points (wrist, thumb CMC and
  the four finger MCPs; the finger metacarpals are static in our model);
* angles: joint by joint from the tracked segment directions expressed in the parent joint
  frame (flexion = asin(-y), abduction = atan2(x, z) for two-axis joints; flexion =
  atan2(-y, z) for hinges), clipped into the RoM;
* lengths: the tracked distances between consecutive joints.

A tie-break residual of 1e-4 mm per radian pulls each angle towards its initial estimate, so
DOFs that the points cannot determine (an MCP abduction when the finger is flexed 90° at the
MCP with straight PIP and DIP, where the abduction axis lines up with the segment) stay put
instead of drifting; it changes well-determined angles by far less than 0.01°.
"""

from __future__ import annotations

import math

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.core import grasp_from_angles
from grav_design.grasp.orders import check_order, to_hand_joints
from grav_design.grasp.validity import validate
from grav_design.hand import Hand, get_hand
from grav_design.hand import scale as scale_hand
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS, JOINTS, SEGMENTS, finger_joint_indices

#: Rigid palm joints used for the wrist-pose initialisation.
PALM_JOINTS = ("wrist", "thumb_CMC", "index_MCP", "middle_MCP", "ring_MCP", "little_MCP")
_PALM_IDX = np.array([JOINTS.index(j) for j in PALM_JOINTS])
_TIE_BREAK = 1e-4  # mm of residual per radian away from the initial estimate
#: With ``fit_arch``: residual, mm, of the full palm arch (scale 1), so that the fit keeps an
#: arch only where the tracked joints ask for one (it must lower the summed squared joint
#: error by more than 1 mm²; our choice: well below one joint's 1-2 mm tracking noise).
ARCH_PRIOR_MM = 1.0


def _rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _cmc_axial(hand, f: str, flex0: float, abd0: float) -> np.ndarray:
    """The thumb CMC's axial rotation Rz(−s·ψ) (identity for the fingers), docs/hand.md "Thumb"."""
    if f != "thumb":
        return np.eye(3)
    t = -hand.abduction_sign[f] * float(hand.thumb_pronation(flex0, abd0))
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _finger_cols(finger: str, q: np.ndarray):
    if finger == "thumb":
        return q[0], q[1], q[2], q[3], q[4]
    return q[0], q[1], q[2], 0.0, q[3]


def model_fk(
    hand, angles: np.ndarray, lengths: dict | None = None, palm_scale: float = 1.0, arch_scale: float = 1.0
) -> np.ndarray:
    """(21, 3) joint positions (hand frame, metres) of ``hand`` with other segment lengths.

    Implements the contract formula (docs/architecture.md) with the hand's base positions
    (times ``palm_scale``), rest rotations, abduction signs and palm arch (its angles times
    ``arch_scale``); with ``lengths=None``, ``palm_scale=1`` and ``arch_scale=1`` it equals
    ``hand.fk(angles)``.
    """
    out = np.zeros((21, 3))
    for f in FINGERS:
        q = np.asarray(angles, float)[FINGER_DOFS[f]]
        f0, a0, f1, a1, f2 = _finger_cols(f, q)
        s = hand.abduction_sign[f]
        B = hand.rest_rotation[f]
        L = [(lengths or {}).get((f, seg), hand.segment_length[(f, seg)]) for seg in SEGMENTS[f]]
        idx = finger_joint_indices(f)
        p = np.asarray(hand.base_position[f], float) * palm_scale
        R = B @ _ry(s * a0) @ _rx(f0) @ _cmc_axial(hand, f, f0, a0)
        cmc, Rc = hand.palm_arch_rotation(f, f0, scale=arch_scale)  # identity off the ring/little
        cmc = cmc * palm_scale
        p = cmc + Rc[0] @ (p - cmc)
        R = Rc[0] @ R
        out[idx[0]] = p
        p = p + R[:, 2] * L[0]
        out[idx[1]] = p
        R = R @ _ry(s * a1) @ _rx(f1)
        p = p + R[:, 2] * L[1]
        out[idx[2]] = p
        R = R @ _rx(f2)
        out[idx[3]] = p + R[:, 2] * L[2]
    return out


def _umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool):
    """R, t, k minimising |k R src + t - dst|² (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    cov = b.T @ a / len(src)
    U, S, Vt = np.linalg.svd(cov)
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1
    R = U @ D @ Vt
    k = float(np.trace(np.diag(S) @ D) / (a**2).sum() * len(src)) if with_scale else 1.0
    t = mu_d - k * R @ mu_s
    return R, t, k


def _two_axis(local: np.ndarray, s: float):
    """(flexion, abduction) with Ry(s·abd)·Rx(flex)·ẑ ∥ local."""
    d = local / np.linalg.norm(local)
    flex = math.asin(float(np.clip(-d[1], -1.0, 1.0)))
    beta = math.atan2(float(d[0]), float(d[2])) if math.cos(flex) > 1e-9 else 0.0
    return flex, beta / s


def _hinge(local: np.ndarray):
    return math.atan2(float(-local[1]), float(local[2]))


def initial_angles(hand, joints_hand: np.ndarray) -> np.ndarray:
    """(21,) radians from joint positions already in the hand frame (see module doc)."""
    q = np.zeros(len(DOFS))
    for f in FINGERS:
        idx = finger_joint_indices(f)
        p = joints_hand[idx]
        sl = FINGER_DOFS[f]
        s = hand.abduction_sign[f]
        R = np.asarray(hand.rest_rotation[f], float)
        flex0, abd0 = _two_axis(R.T @ (p[1] - p[0]), s)
        R = R @ _ry(s * abd0) @ _rx(flex0) @ _cmc_axial(hand, f, flex0, abd0)
        if f == "thumb":
            flex1, abd1 = _two_axis(R.T @ (p[2] - p[1]), s)
            R = R @ _ry(s * abd1) @ _rx(flex1)
            flex2 = _hinge(R.T @ (p[3] - p[2]))
            q[sl] = [flex0, abd0, flex1, abd1, flex2]
        else:
            flex1 = _hinge(R.T @ (p[2] - p[1]))
            R = R @ _rx(flex1)
            flex2 = _hinge(R.T @ (p[3] - p[2]))
            q[sl] = [flex0, abd0, flex1, flex2]
    return np.clip(q, hand.rom_min, hand.rom_max)


def _rotvec_to_matrix(v: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(v).as_matrix()


def _check_positions(p: np.ndarray) -> None:
    span = float(np.max(np.linalg.norm(p[:, None] - p[None], axis=-1)))
    if not (0.03 <= span <= 0.5):
        hint = " (they look like millimetres; pass units='mm')" if 30 <= span <= 500 else ""
        hint = hint or (" (they look like centimetres; pass units='cm')" if 3 <= span <= 50 else "")
        raise GravError(f"the tracked joints span {span:.4g} units, not a hand's 3-50 cm in metres{hint}.")


def fit_positions(hand, positions, order: str, fit_lengths: bool = False, units: str = "m", fit_arch: bool = False):
    """Fit wrist pose, joint angles (and segment lengths) to tracked joint positions.

    Parameters
    ----------
    hand : Hand
    positions : (21, 3) or (26, 3) array_like, in ``units``, object (or world) frame
    order : {"mano", "mediapipe", "openxr"}
    fit_lengths : bool
        Also fit the 15 segment lengths and a palm scale factor.
    units : {"m", "cm", "mm"}
    fit_arch : bool
        Also fit the palm arch's scale in [0, 1] (``HandSpec.palm_arch_scale``; docs/hand.md
        "Palm arch"), pulled towards 0 by :data:`ARCH_PRIOR_MM`: joints without cupping (MANO's
        rigid palm) get a flat palm instead of a compromise of the other angles.

    Returns
    -------
    dict with ``hand`` (the input hand, or a new one with the fitted lengths and arch),
    ``wrist_pose`` (4, 4), ``angles`` (21,) radians, ``residual_mm`` dict joint -> mm,
    ``rms_mm``, ``lengths_m`` (dict or None), ``palm_scale``, ``palm_arch_scale``, ``success``.
    """
    from scipy.optimize import least_squares

    key = check_order(order)
    scale = {"m": 1.0, "cm": 0.01, "mm": 0.001}.get(str(units).lower())
    if scale is None:
        raise GravError(f"units must be m, cm or mm (got '{units}').")
    target = to_hand_joints(positions, key) * scale
    if target.ndim != 2:
        raise GravError("fit one hand at a time: positions must have shape (n, 3).")
    _check_positions(target)

    zero = hand.fk(np.zeros(len(DOFS)))
    R0, t0, k0 = _umeyama(zero[_PALM_IDX], target[_PALM_IDX], with_scale=fit_lengths)
    k0 = float(np.clip(k0, 0.5, 2.0))
    local = (target - t0) @ R0  # hand frame (R0ᵀ (p - t0)), before scale
    local = local / k0
    q0 = initial_angles(hand, local)

    segs = [(f, s) for f in FINGERS for s in SEGMENTS[f] if hand.present[(f, s)]]
    seg_lengths: list[float] = []
    for f, s in segs:
        idx = finger_joint_indices(f)
        k = SEGMENTS[f].index(s)
        seg_lengths.append(
            float(np.linalg.norm(target[idx[k + 1]] - target[idx[k]])) if fit_lengths else hand.segment_length[(f, s)]
        )
    L0 = np.array(seg_lengths)
    Lref = np.array([hand.segment_length[x] for x in segs])
    if fit_lengths:
        L0 = np.clip(L0, 0.3 * Lref, 3.0 * Lref)

    from scipy.spatial.transform import Rotation

    rv0 = Rotation.from_matrix(R0).as_rotvec()
    lo_q, hi_q = hand.rom_min.copy(), hand.rom_max.copy()
    locked = hi_q - lo_q <= 1e-12
    hi_q[locked] += 1e-9  # least_squares needs lo < hi
    n_q = len(DOFS)
    # the arch scale is fitted against the full arch (a hand built with palm_arch_scale 1)
    arch_hand = hand if not fit_arch or hand.palm_arch_scale == 1.0 else Hand(hand.spec.updated(palm_arch_scale=1.0))

    def unpack(x):
        rv, t, q = x[:3], x[3:6], x[6 : 6 + n_q]
        if fit_lengths:
            L = dict(zip(segs, x[6 + n_q : 6 + n_q + len(segs)]))
            k = float(x[6 + n_q + len(segs)])
        else:
            L, k = None, 1.0
        return rv, t, q, L, k

    def residual(x):
        rv, t, q, L, k = unpack(x)
        if fit_arch:
            p = model_fk(arch_hand, q, L, k, float(x[-1])) @ _rotvec_to_matrix(rv).T + t
            return np.r_[((p - target) * 1000.0).ravel(), _TIE_BREAK * (q - q0), ARCH_PRIOR_MM * x[-1]]
        if fit_lengths:
            p = model_fk(hand, q, L, k) @ _rotvec_to_matrix(rv).T + t
        else:  # the hand's own forward kinematics (follows any change of the model)
            p = hand.fk(q) @ _rotvec_to_matrix(rv).T + t
        return np.r_[((p - target) * 1000.0).ravel(), _TIE_BREAK * (q - q0)]

    def jacobian(x):
        """Forward differences with one batched forward-kinematics call (fixed lengths)."""
        n = len(x)
        h = 1e-7 * np.maximum(1.0, np.abs(x))
        h = np.where(x + h <= ub, h, -h)
        X = np.repeat(x[None], n + 1, axis=0)
        X[1 + np.arange(n), np.arange(n)] += h
        R = Rotation.from_rotvec(X[:, :3]).as_matrix()
        p = np.einsum("nij,nkj->nki", R, hand.fk(X[:, 6 : 6 + n_q])) + X[:, None, 3:6]
        r = np.concatenate([((p - target) * 1000.0).reshape(n + 1, -1), _TIE_BREAK * (X[:, 6 : 6 + n_q] - q0)], axis=1)
        return ((r[1:] - r[0]) / h[:, None]).T

    x0 = np.r_[rv0, t0, np.clip(q0, lo_q, hi_q)]
    lb = np.r_[[-np.inf] * 6, lo_q]
    ub = np.r_[[np.inf] * 6, hi_q]
    if fit_lengths:
        x0 = np.r_[x0, L0, k0]
        lb = np.r_[lb, 0.25 * Lref, 0.5]
        ub = np.r_[ub, 4.0 * Lref, 2.0]
    if fit_arch:  # start from the hand's own arch
        x0, lb, ub = np.r_[x0, hand.palm_arch_scale], np.r_[lb, 0.0], np.r_[ub, 1.0]
    sol = least_squares(
        residual,
        x0,
        jac="2-point" if fit_lengths or fit_arch else jacobian,
        bounds=(lb, ub),
        method="trf",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
        max_nfev=2000,
    )
    rv, t, q, L, k = unpack(sol.x)
    q = np.clip(q, hand.rom_min, hand.rom_max)
    out_hand = hand
    if fit_lengths:
        scaled = scale_hand(hand, k)
        lengths = {f"{f}:{s}": float(v) for (f, s), v in L.items()}

        out_hand = Hand(scaled.spec.updated(segment_lengths_m={**scaled.spec.segment_lengths_m, **lengths}))
    if fit_arch:
        out_hand = Hand(out_hand.spec.updated(palm_arch_scale=round(float(sol.x[-1]), 6)))
    pose = np.eye(4)
    pose[:3, :3] = _rotvec_to_matrix(rv)
    pose[:3, 3] = t
    fitted = out_hand.fk(q) @ pose[:3, :3].T + pose[:3, 3]
    res = np.linalg.norm(fitted - target, axis=1) * 1000.0
    return {
        "hand": out_hand,
        "wrist_pose": pose,
        "angles": q,
        "residual_mm": {j: round(float(r), 4) for j, r in zip(JOINTS, res)},
        "rms_mm": float(np.sqrt(np.mean(res**2))),
        "lengths_m": None if L is None else {f"{f}:{s}": float(v) for (f, s), v in L.items()},
        "palm_scale": k,
        "palm_arch_scale": out_hand.palm_arch_scale,
        "success": bool(sol.success),
    }


def grasp_from_positions(
    hand,
    obj,
    positions,
    order: str,
    fit_lengths: bool = False,
    units: str = "m",
    roles=None,
    back_off: bool = False,
    allow_invalid: bool = False,
    mass_g: float | None = None,
    fit_arch: bool = False,
):
    """A grasp fitted to tracked joint positions (in the object's frame).

    Parameters
    ----------
    hand : Hand (or preset name / path)
    obj : GraspObject, name / path, or None
    positions : (21, 3) or (26, 3) array_like — MANO / MediaPipe (21) or OpenXR (26) order
    order : {"mano", "mediapipe", "openxr"}
    fit_lengths : bool
        Also fit segment lengths and a palm scale (the grasp's hand is then the fitted hand).
    units : {"m", "cm", "mm"}
    roles : dict, optional
        Default: digits within 5 mm of the object are grasping (see ``grasp_from_angles``).
    back_off : bool
        Resolve a penetrating fit by backing off instead of refusing.
    fit_arch : bool
        Also fit the palm arch's scale (:func:`fit_positions`; the grasp's hand then has it).
    allow_invalid, mass_g : bool, float
        With an object the fitted grasp is checked (:mod:`grav_design.grasp.validity`): one that
        fails is refused with the sentence of its worst check unless ``allow_invalid``;
        ``mass_g`` is the object's mass for the check.

    Returns
    -------
    Grasp with ``fit_residual_mm`` (joint -> mm) and ``validity``.
    """
    hand = get_hand(hand)
    fit = fit_positions(hand, positions, order, fit_lengths=fit_lengths, units=units, fit_arch=fit_arch)
    g = grasp_from_angles(fit["hand"], obj, fit["angles"], fit["wrist_pose"], roles=roles, back_off=back_off)
    g.fit_residual_mm = fit["residual_mm"]
    g.placement = dict(
        g.placement or {},
        source=f"fit to {check_order(order)} joint positions",
        rms_mm=round(fit["rms_mm"], 4),
        fit_lengths=bool(fit_lengths),
        palm_scale=round(fit["palm_scale"], 6),
        **({"palm_arch_scale": fit["palm_arch_scale"]} if fit_arch else {}),
    )
    return validate(g, allow_invalid=allow_invalid, mass_g=mass_g, what="the grasp fitted to the joint positions")
