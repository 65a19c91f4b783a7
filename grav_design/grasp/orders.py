"""Joint orders of hand trackers and their mapping onto the 21 joints of :data:`JOINTS`.

Three orders are understood (tables in ``docs/grasps.md``):

``"mediapipe"`` (21 points)
    MediaPipe Hands landmarks: wrist, then thumb CMC, MCP, IP, tip, then index, middle, ring,
    little (pinky) MCP, PIP, DIP, tip. This is exactly the order of :data:`JOINTS`.
``"mano"`` (21 points)
    The 16 joints of the MANO model as produced by ``manopth``'s ``ManoLayer`` (wrist, index
    1-3, middle 1-3, pinky 1-3, ring 1-3, thumb 1-3) followed by the five fingertips that
    ``manopth`` appends from mesh vertices 745, 317, 444, 556, 673 (thumb, index, middle, ring,
    pinky tips).
``"openxr"`` (26 points)
    ``XrHandJointEXT`` of the ``XR_EXT_hand_tracking`` extension: palm, wrist, thumb
    metacarpal, proximal, distal, tip, then for index, middle, ring and little: metacarpal,
    proximal, intermediate, distal, tip. An OpenXR joint sits at the proximal end of the bone
    it is named after, so ``THUMB_METACARPAL`` is the thumb CMC, ``INDEX_PROXIMAL`` the index
    MCP, ``INDEX_INTERMEDIATE`` the PIP and ``INDEX_DISTAL`` the DIP. The palm and the four
    finger-metacarpal joints (at the carpus) have no counterpart in our model and are not
    used by the fit.
"""

from __future__ import annotations

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.names import JOINTS

MEDIAPIPE_ORDER: tuple[str, ...] = (
    "WRIST",
    "THUMB_CMC",
    "THUMB_MCP",
    "THUMB_IP",
    "THUMB_TIP",
    "INDEX_FINGER_MCP",
    "INDEX_FINGER_PIP",
    "INDEX_FINGER_DIP",
    "INDEX_FINGER_TIP",
    "MIDDLE_FINGER_MCP",
    "MIDDLE_FINGER_PIP",
    "MIDDLE_FINGER_DIP",
    "MIDDLE_FINGER_TIP",
    "RING_FINGER_MCP",
    "RING_FINGER_PIP",
    "RING_FINGER_DIP",
    "RING_FINGER_TIP",
    "PINKY_MCP",
    "PINKY_PIP",
    "PINKY_DIP",
    "PINKY_TIP",
)

MANO_ORDER: tuple[str, ...] = (
    "wrist",
    "index1",
    "index2",
    "index3",
    "middle1",
    "middle2",
    "middle3",
    "pinky1",
    "pinky2",
    "pinky3",
    "ring1",
    "ring2",
    "ring3",
    "thumb1",
    "thumb2",
    "thumb3",
    "thumb_tip",
    "index_tip",
    "middle_tip",
    "ring_tip",
    "pinky_tip",
)

OPENXR_ORDER: tuple[str, ...] = (
    "PALM",
    "WRIST",
    "THUMB_METACARPAL",
    "THUMB_PROXIMAL",
    "THUMB_DISTAL",
    "THUMB_TIP",
    "INDEX_METACARPAL",
    "INDEX_PROXIMAL",
    "INDEX_INTERMEDIATE",
    "INDEX_DISTAL",
    "INDEX_TIP",
    "MIDDLE_METACARPAL",
    "MIDDLE_PROXIMAL",
    "MIDDLE_INTERMEDIATE",
    "MIDDLE_DISTAL",
    "MIDDLE_TIP",
    "RING_METACARPAL",
    "RING_PROXIMAL",
    "RING_INTERMEDIATE",
    "RING_DISTAL",
    "RING_TIP",
    "LITTLE_METACARPAL",
    "LITTLE_PROXIMAL",
    "LITTLE_INTERMEDIATE",
    "LITTLE_DISTAL",
    "LITTLE_TIP",
)

# For each order: tracker name -> our joint name (None: not in our model, ignored by the fit).
_MANO_TO_OURS = {
    "wrist": "wrist",
    **{
        f"{m}{k}": f"{o}_{j}"
        for m, o in (("index", "index"), ("middle", "middle"), ("pinky", "little"), ("ring", "ring"))
        for k, j in ((1, "MCP"), (2, "PIP"), (3, "DIP"))
    },
    "thumb1": "thumb_CMC",
    "thumb2": "thumb_MCP",
    "thumb3": "thumb_IP",
    "thumb_tip": "thumb_tip",
    "index_tip": "index_tip",
    "middle_tip": "middle_tip",
    "ring_tip": "ring_tip",
    "pinky_tip": "little_tip",
}
_OPENXR_TO_OURS = {
    "PALM": None,
    "WRIST": "wrist",
    "THUMB_METACARPAL": "thumb_CMC",
    "THUMB_PROXIMAL": "thumb_MCP",
    "THUMB_DISTAL": "thumb_IP",
    "THUMB_TIP": "thumb_tip",
    **{
        f"{x}_{k}": (None if j is None else f"{o}_{j}")
        for x, o in (("INDEX", "index"), ("MIDDLE", "middle"), ("RING", "ring"), ("LITTLE", "little"))
        for k, j in (
            ("METACARPAL", None),
            ("PROXIMAL", "MCP"),
            ("INTERMEDIATE", "PIP"),
            ("DISTAL", "DIP"),
            ("TIP", "tip"),
        )
    },
}

ORDERS: dict[str, tuple[str, ...]] = {"mediapipe": MEDIAPIPE_ORDER, "mano": MANO_ORDER, "openxr": OPENXR_ORDER}

#: For each order, the index in that order of each of our 21 joints (JOINTS order).
ORDER_INDEX: dict[str, np.ndarray] = {
    "mediapipe": np.arange(21),
    "mano": np.array([MANO_ORDER.index(next(k for k, v in _MANO_TO_OURS.items() if v == j)) for j in JOINTS]),
    "openxr": np.array([OPENXR_ORDER.index(next(k for k, v in _OPENXR_TO_OURS.items() if v == j)) for j in JOINTS]),
}

#: Our joint name for every entry of each order (None where our model has no such joint).
ORDER_TO_JOINTS: dict[str, tuple[str | None, ...]] = {
    "mediapipe": tuple(JOINTS),
    "mano": tuple(_MANO_TO_OURS[n] for n in MANO_ORDER),
    "openxr": tuple(_OPENXR_TO_OURS[n] for n in OPENXR_ORDER),
}


def check_order(order: str) -> str:
    """Return ``order`` lower-cased, or raise GravError naming the known orders."""
    key = str(order).lower()
    if key not in ORDERS:
        raise GravError(f"unknown joint order '{order}'; use one of {', '.join(sorted(ORDERS))}.")
    return key


def to_hand_joints(positions, order: str) -> np.ndarray:
    """Reorder tracked joint positions into the 21 joints of :data:`JOINTS`.

    Parameters
    ----------
    positions : (..., n, 3) array_like
        Points in the tracker's order (n = 21 for mano/mediapipe, 26 for openxr).
    order : {"mano", "mediapipe", "openxr"}

    Returns
    -------
    (..., 21, 3) float
        The same points in :data:`JOINTS` order (extra OpenXR joints dropped).
    """
    key = check_order(order)
    try:
        p = np.asarray(positions, dtype=float)
    except (TypeError, ValueError):
        raise GravError("the joint positions must be numbers (x, y, z per point).") from None
    n = len(ORDERS[key])
    if p.ndim < 2 or p.shape[-2:] != (n, 3):
        raise GravError(f"the '{key}' order needs {n} points of 3 coordinates, got an array of shape {tuple(p.shape)}.")
    if not np.all(np.isfinite(p)):
        raise GravError("the joint positions contain NaN or infinite values.")
    return p[..., ORDER_INDEX[key], :]


def from_hand_joints(joints21, order: str) -> np.ndarray:
    """Write our 21 joint positions in a tracker's order (the inverse of :func:`to_hand_joints`).

    For ``"openxr"`` the five points our model does not have are synthesised: the palm at the
    midpoint of the wrist and the middle MCP, each finger metacarpal joint 15 % of the way from
    the wrist to that finger's MCP. They are for export and tests; the fit ignores them.

    Parameters
    ----------
    joints21 : (..., 21, 3) array_like
    order : {"mano", "mediapipe", "openxr"}

    Returns
    -------
    (..., n, 3) float
    """
    key = check_order(order)
    j = np.asarray(joints21, dtype=float)
    if j.shape[-2:] != (21, 3):
        raise GravError(f"expected 21 joint positions of 3 coordinates, got shape {tuple(j.shape)}.")
    out = np.zeros(j.shape[:-2] + (len(ORDERS[key]), 3))
    out[..., ORDER_INDEX[key], :] = j
    if key == "openxr":
        wrist = j[..., 0, :]
        out[..., 0, :] = 0.5 * (wrist + j[..., JOINTS.index("middle_MCP"), :])
        for finger in ("index", "middle", "ring", "little"):
            mcp = j[..., JOINTS.index(f"{finger}_MCP"), :]
            out[..., OPENXR_ORDER.index(f"{finger.upper()}_METACARPAL"), :] = wrist + 0.15 * (mcp - wrist)
    return out
