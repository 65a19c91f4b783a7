"""grav_design.simulate: the Grasp Interaction Volume simulator (see docs/simulation.md).

    simulate(grasp, fingers=None, step_deg=5.0, backend="fast", elements=("centre",),
             blockers=(), other_fingers_block=True, rom_tolerance_deg=0.0, progress=None) -> GraV
"""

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
