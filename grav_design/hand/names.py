"""The names of fingers, joints, DOFs, segments and elements: re-exported from the leaf
module :mod:`grav_design.names` (the single source of truth), so that ``io`` and the GraV type
need not import the ``hand`` package for them."""

from __future__ import annotations

from grav_design.names import (  # noqa: F401 - re-exports
    DOFS,
    ELEMENTS,
    FINGER_DOFS,
    FINGER_JOINTS,
    FINGERS,
    JOINT_AXES,
    JOINTS,
    N_DOFS,
    N_JOINTS,
    POINT_ELEMENTS,
    SEGMENTS,
    __all__,
    dof_index,
    finger_joint_indices,
    joint_index,
)
