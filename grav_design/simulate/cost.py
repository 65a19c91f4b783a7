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

import numpy as np

from grav_design.hand.names import FINGER_DOFS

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
    rot = joint_rotations(finger, q, q_grasp)
    w = np.asarray(weights, dtype=np.float64)[FINGER_DOFS[finger]]
    d = np.abs(np.asarray(q, dtype=np.float64) - np.asarray(q_grasp, dtype=np.float64)[None, :])
    return {
        "total_rotation_deg": np.degrees(rot.sum(axis=1)),
        "weighted_deg": np.degrees(d @ w),
        "max_joint_deg": np.degrees(rot.max(axis=1)),
    }
