"""Displacement cost of finger configurations relative to the grasp pose (degrees).

Per joint, the cost is the rotation angle between the joint's current and grasp local
rotations: ``|Δθ|`` for a one-axis joint, and for a two-axis joint (MCP, thumb CMC / MCP,
local rotation ``Ry(s·abd)·Rx(flex)``) the angle of ``R_grasp^T R_current``, which is
``arccos((cos Δabd + cos Δflex + cos Δabd·cos Δflex − 1) / 2)``.

- ``total_rotation_deg``: the sum over the finger's three joints (the paper's metric);
- ``weighted_deg``: Σ over the finger's DOFs of ``weight · |Δangle|`` (weights = the hand's
  ``stiffness``, "weights" in the hand spec);
- ``max_joint_deg``: the largest single-joint rotation.
"""

from __future__ import annotations

import math

import numpy as np

from grav_design.hand.names import FINGER_DOFS
from solvers.kernels import kernel

DEG = 180.0 / math.pi

# per finger: the DOF offsets (within the finger's slice) of each joint, (flexion, abduction)
_JOINT_DOFS = {
    "thumb": ((0, 1), (2, 3), (4, None)),
    **{f: ((0, 1), (2, None), (3, None)) for f in ("index", "middle", "ring", "little")},
}


def _joint_angle(dflex: np.ndarray, dabd: np.ndarray | None) -> np.ndarray:
    if dabd is None:
        return np.abs(dflex)
    ca, cf = np.cos(dabd), np.cos(dflex)
    c = np.clip((ca + cf + ca * cf - 1.0) / 2.0, -1.0, 1.0)
    return np.arccos(c)


@kernel("(f8[::1], f8[::1], f8[::1])(rf8[:,::1], rf8[::1], rf8[::1], ri8[::1], ri8[::1])")
def _costs_kernel(q, q0, w, flex_idx, abd_idx):
    n, k = q.shape
    total = np.empty(n)
    weighted = np.empty(n)
    mx = np.empty(n)
    for c in range(n):
        t = 0.0
        m = 0.0
        for j in range(flex_idx.shape[0]):
            df = q[c, flex_idx[j]] - q0[flex_idx[j]]
            if abd_idx[j] >= 0:
                da = q[c, abd_idx[j]] - q0[abd_idx[j]]
                ca, cf = math.cos(da), math.cos(df)
                x = (ca + cf + ca * cf - 1.0) / 2.0
                x = min(1.0, max(-1.0, x))
                ang = math.acos(x)
            else:
                ang = abs(df)
            t += ang
            if ang > m:
                m = ang
        ws = 0.0
        for i in range(k):
            ws += w[i] * abs(q[c, i] - q0[i])
        total[c] = t * DEG
        weighted[c] = ws * DEG
        mx[c] = m * DEG
    return total, weighted, mx


def joint_rotations(finger: str, q: np.ndarray, q_grasp: np.ndarray) -> np.ndarray:
    """(N, 3) rotation angle of each joint from the grasp pose, radians.

    Parameters
    ----------
    finger : str
    q : (N, k) float, radians, the finger's DOFs
    q_grasp : (k,) float, radians
    """
    d = np.asarray(q, dtype=np.float64) - np.asarray(q_grasp, dtype=np.float64)[None, :]
    out = np.empty((len(d), 3))
    for j, (fi, ai) in enumerate(_JOINT_DOFS[finger]):
        out[:, j] = _joint_angle(d[:, fi], None if ai is None else d[:, ai])
    return out


def finger_costs(finger: str, q: np.ndarray, q_grasp: np.ndarray, weights: np.ndarray) -> dict[str, np.ndarray]:
    """The three cost metrics (N,) in degrees for configurations q (N, k) of ``finger``.

    ``weights`` is the full (21,) per-DOF weight vector of the hand.
    """
    jd = _JOINT_DOFS[finger]
    flex = np.array([f for f, _ in jd], dtype=np.int64)
    abd = np.array([-1 if a is None else a for _, a in jd], dtype=np.int64)
    w = np.ascontiguousarray(np.asarray(weights, dtype=np.float64)[FINGER_DOFS[finger]])
    total, weighted, mx = _costs_kernel(
        np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(q_grasp, dtype=np.float64), w, flex, abd
    )
    return {"total_rotation_deg": total, "weighted_deg": weighted, "max_joint_deg": mx}
