"""grav_design.simulate: the Grasp Interaction Volume simulator (see docs/simulation.md).

simulate(grasp, fingers=None, step_deg=5.0, backend="fast", elements=("centre",),
         blockers=(), other_fingers_block=True, rom_tolerance_deg=0.0, progress=None) -> GraV
"""

import sys as _sys
import types as _types

from grav_design.simulate.blockers import Blocker, as_blockers, blocker_from_dict, load_blockers, parse_blocker
from grav_design.simulate.core import (
    BACKENDS,
    FingerProblem,
    Scene,
    SimulationWarning,
    simulate,
)
from grav_design.simulate.cost import finger_costs, joint_rotations

__all__ = [
    "BACKENDS",
    "Blocker",
    "FingerProblem",
    "Scene",
    "SimulationWarning",
    "as_blockers",
    "blocker_from_dict",
    "finger_costs",
    "joint_rotations",
    "load_blockers",
    "parse_blocker",
    "simulate",
]


class _CallableModule(_types.ModuleType):
    """``grav_design.simulate`` is both this package and the verb ``gd.simulate(grasp, ...)``.

    Importing any ``grav_design.simulate.*`` module binds the *package* to the name
    ``grav_design.simulate`` (Python's import system does that), which would hide the lazily
    resolved function of the same name. Calling the package therefore calls
    :func:`grav_design.simulate.core.simulate`, so ``import grav_design as gd;
    gd.simulate(grasp)`` works whatever was imported before.
    """

    def __call__(self, *args, **kwargs):
        return simulate(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule
