"""Names of fingers, joints, degrees of freedom and segments: the single source of truth.

Joint order is MediaPipe's (wrist, then thumb, index, middle, ring, little, each from base
to tip), so joint index ``1 + 4*f + j`` is joint ``j`` of finger ``f``.

A leaf module: it imports nothing from the package, so every layer (``io``, ``hand``, the GraV
type, ...) can use the names without depending on another. ``grav_design.hand.names`` re-exports
it unchanged.
"""

from __future__ import annotations

__all__ = [
    "DOFS",
    "ELEMENTS",
    "FINGERS",
    "FINGER_DOFS",
    "FINGER_JOINTS",
    "JOINTS",
    "JOINT_AXES",
    "N_DOFS",
    "N_JOINTS",
    "POINT_ELEMENTS",
    "SEGMENTS",
    "dof_index",
    "finger_joint_indices",
    "joint_index",
]

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")

FINGER_JOINTS: dict[str, tuple[str, ...]] = {
    "thumb": ("CMC", "MCP", "IP", "tip"),
    "index": ("MCP", "PIP", "DIP", "tip"),
    "middle": ("MCP", "PIP", "DIP", "tip"),
    "ring": ("MCP", "PIP", "DIP", "tip"),
    "little": ("MCP", "PIP", "DIP", "tip"),
}

JOINTS: tuple[str, ...] = ("wrist",) + tuple(
    f"{finger}_{joint}" for finger in FINGERS for joint in FINGER_JOINTS[finger]
)

# Degrees of freedom per joint (axis names); tips have none.
JOINT_AXES: dict[str, tuple[str, ...]] = {
    "thumb_CMC": ("flexion", "abduction"),
    "thumb_MCP": ("flexion", "abduction"),
    "thumb_IP": ("flexion",),
    **{
        f"{finger}_{joint}": axes
        for finger in FINGERS[1:]
        for joint, axes in (("MCP", ("flexion", "abduction")), ("PIP", ("flexion",)), ("DIP", ("flexion",)))
    },
}

DOFS: tuple[str, ...] = tuple(
    f"{finger}_{joint}:{axis}"
    for finger in FINGERS
    for joint in FINGER_JOINTS[finger][:3]
    for axis in JOINT_AXES[f"{finger}_{joint}"]
)

FINGER_DOFS: dict[str, slice] = {}
_start = 0
for _finger in FINGERS:
    _n = sum(len(JOINT_AXES[f"{_finger}_{j}"]) for j in FINGER_JOINTS[_finger][:3])
    FINGER_DOFS[_finger] = slice(_start, _start + _n)
    _start += _n
N_DOFS = _start
N_JOINTS = len(JOINTS)

SEGMENTS: dict[str, tuple[str, ...]] = {
    "thumb": ("metacarpal", "proximal", "distal"),
    **{finger: ("proximal", "middle", "distal") for finger in FINGERS[1:]},
}

ELEMENTS: tuple[str, ...] = ("centre", "pad", "nail")

#: Element names of GraV points: the fingertip elements plus ``opposition`` (a thumb-to-finger
#: pinch target, see grav_design/simulate/opposition.py; its ``finger`` is the thumb's partner).
POINT_ELEMENTS: tuple[str, ...] = ELEMENTS + ("opposition",)


def joint_index(name: str) -> int:
    """Index of joint ``name`` (e.g. ``"index_PIP"``) in :data:`JOINTS`."""
    return JOINTS.index(name)


def dof_index(name: str) -> int:
    """Index of DOF ``name`` (e.g. ``"index_MCP:abduction"``) in :data:`DOFS`."""
    return DOFS.index(name)


def finger_joint_indices(finger: str) -> list[int]:
    """Indices in :data:`JOINTS` of the four joints (base .. tip) of ``finger``."""
    f = FINGERS.index(finger)
    return [1 + 4 * f + j for j in range(4)]


assert N_DOFS == 21 and N_JOINTS == 21
assert FINGER_DOFS["thumb"] == slice(0, 5) and FINGER_DOFS["little"] == slice(17, 21)
