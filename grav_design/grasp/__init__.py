"""grav_design.grasp: grasps of an object by a hand (data type, templates, fitting, auto-grasp).

    Grasp, load_grasp                      the data type and its ``grasp.json``
    TEMPLATES, GraspTemplate, get_template the Feix GRASP taxonomy templates
    grasp_from_template(hand, obj, ...)    automatic grasp: the template's placement, else the search
    grasp_search(hand, obj, template=None, ...)  the grasp search (candidates over the whole
                                           object, closed, refined, checked, ranked; designer controls)
    grasp_from_angles(hand, obj, ...)      from joint angles + wrist pose
    grasp_from_positions(hand, obj, ...)   from tracked joint positions (MANO, MediaPipe, OpenXR)

See docs/grasps.md.

The names are imported on first use (PEP 562, as in ``grav_design.hand``): ``simulate`` of a
grasp file needs the data type (``core``), not the grasp search (``search`` and with it
``auto``, ``refine``, ``closing``, ``mano``, the YCB-Affordance importer), which was about
60 % of this package's import time.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from grav_design.lazy_exports import lazy_exports

#: public name -> submodule that defines it (imported on first access)
_LAZY = {
    "Grasp": "core",
    "angles_from_dict": "core",
    "angles_to_dict": "core",
    "grasp_from_angles": "core",
    "load_angles": "core",
    "load_grasp": "core",
    "load_pose": "core",
    "pose_from_dict": "core",
    "pose_to_dict": "core",
    "fit_positions": "fit",
    "grasp_from_positions": "fit",
    "ORDERS": "orders",
    "from_hand_joints": "orders",
    "to_hand_joints": "orders",
    "grasp_from_template": "search",
    "grasp_search": "search",
    "TEMPLATES": "templates",
    "GraspTemplate": "templates",
    "get_template": "templates",
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from grav_design.grasp.core import (
        Grasp,
        angles_from_dict,
        angles_to_dict,
        grasp_from_angles,
        load_angles,
        load_grasp,
        load_pose,
        pose_from_dict,
        pose_to_dict,
    )
    from grav_design.grasp.fit import fit_positions, grasp_from_positions
    from grav_design.grasp.orders import ORDERS, from_hand_joints, to_hand_joints
    from grav_design.grasp.search import grasp_from_template, grasp_search
    from grav_design.grasp.templates import TEMPLATES, GraspTemplate, get_template


#: submodules reachable as attributes (``grav_design.grasp.search``), as when this package imported them
_SUBMODULES = (
    "auto",
    "cached",
    "closing",
    "contact",
    "core",
    "fit",
    "mano",
    "orders",
    "refine",
    "search",
    "search_candidates",
    "taxonomy",
    "template_file",
    "templates",
    "validity",
    "ycb_affordance",
    "ycb_affordance_close",
    "ycb_affordance_data",
    "ycb_affordance_report",
)


__getattr__, __dir__ = lazy_exports(globals(), _LAZY, _SUBMODULES)

__all__ = [
    "Grasp",
    "GraspTemplate",
    "ORDERS",
    "TEMPLATES",
    "angles_from_dict",
    "angles_to_dict",
    "fit_positions",
    "from_hand_joints",
    "get_template",
    "grasp_from_angles",
    "grasp_from_positions",
    "grasp_from_template",
    "grasp_search",
    "load_angles",
    "load_grasp",
    "load_pose",
    "pose_from_dict",
    "pose_to_dict",
    "to_hand_joints",
]
