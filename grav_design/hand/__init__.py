"""grav_design.hand: the anthropometric hand (spec, FK, capsules, palm, presets, variants).

See docs/hand.md for frames, conventions, the RoM table with sources and the JSON format.

The names (``FINGERS``, ``DOFS``, ...) are imported at once; the model, spec, presets and
variants on first use (PEP 562), so that a module needing only the names (``grav_design.grav``,
``grav-design info``) does not pay for pydantic and the hand model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from grav_design.hand.names import DOFS, ELEMENTS, FINGER_DOFS, FINGERS, JOINTS, SEGMENTS
from grav_design.lazy_exports import lazy_exports

#: public name -> submodule that defines it (imported on first access)
_LAZY = {
    "Capsules": "model",
    "Hand": "model",
    "Palm": "model",
    "thumb_rest_rotation": "model",
    "DEFAULT_PRESET": "presets",
    "PRESETS": "presets",
    "get_hand": "presets",
    "load_hand": "presets",
    "preset_hand": "presets",
    "HandSpec": "spec",
    "amputate": "variants",
    "limit_rom": "variants",
    "mirror": "variants",
    "scale": "variants",
    "stiffen": "variants",
    "with_joint_model": "variants",
    "with_rom_percentile": "variants",
    "with_side": "variants",
}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from grav_design.hand.model import Capsules, Hand, Palm, thumb_rest_rotation
    from grav_design.hand.presets import DEFAULT_PRESET, PRESETS, get_hand, load_hand, preset_hand
    from grav_design.hand.spec import HandSpec
    from grav_design.hand.variants import (
        amputate,
        limit_rom,
        mirror,
        scale,
        stiffen,
        with_joint_model,
        with_rom_percentile,
        with_side,
    )


#: submodules reachable as attributes (``grav_design.hand.model``), as when this package imported them
_SUBMODULES = ("anthropometry", "comovement", "model", "names", "presets", "skin", "spec", "variants")


__getattr__, __dir__ = lazy_exports(globals(), _LAZY, _SUBMODULES)

__all__ = [
    "Capsules",
    "DEFAULT_PRESET",
    "DOFS",
    "ELEMENTS",
    "FINGERS",
    "FINGER_DOFS",
    "Hand",
    "HandSpec",
    "JOINTS",
    "PRESETS",
    "Palm",
    "SEGMENTS",
    "amputate",
    "get_hand",
    "limit_rom",
    "load_hand",
    "mirror",
    "preset_hand",
    "scale",
    "stiffen",
    "thumb_rest_rotation",
    "with_joint_model",
    "with_rom_percentile",
    "with_side",
]
