"""Preset hands and loading: ``get_hand("adult-male-50")`` or ``get_hand("my_hand.json")``."""

from __future__ import annotations

import os
from pathlib import Path

from grav_design.errors import GravError
from grav_design.hand import anthropometry as A
from grav_design.hand.model import Hand
from grav_design.hand.spec import HandSpec
from grav_design.io.userfile import read_text, user_path_exists


def _preset_specs() -> dict[str, HandSpec]:
    specs: dict[str, HandSpec] = {}
    for name, (hl_mm, hb_mm, note) in A.PRESET_SIZES_MM.items():
        specs[name] = HandSpec(name=name, hand_length_m=hl_mm / 1000.0, hand_breadth_m=hb_mm / 1000.0, notes=note)
    for name, stature_mm in A.CHILD_STATURE_MM.items():
        hl = A.HL_PER_STATURE * stature_mm
        hb = A.HB_PER_HL_ADULT * hl
        specs[name] = HandSpec(
            name=name,
            hand_length_m=round(hl) / 1000.0,
            hand_breadth_m=round(hb) / 1000.0,
            notes=(
                f"Stop-gap child hand (hand-reference §1.5, an assumption): stature {stature_mm:.0f} mm "
                f"(50th percentile at age 10, CDC 2000 charts), hand length = 0.11 x stature [R4], "
                f"hand breadth = 0.445 x hand length, adult segment proportions [R1]; young children's "
                f"hands are not adult-proportioned, so treat this hand as approximate."
            ),
        )
    return specs


_PRESETS = _preset_specs()

#: Preset name -> HandSpec (right hands).
PRESETS: dict[str, HandSpec] = dict(_PRESETS)

#: The hand used when none is given.
DEFAULT_PRESET = "adult-male-50"


def preset_hand(name: str, side: str = "right") -> Hand:
    """The preset hand ``name`` (see :data:`PRESETS`), right or left."""
    if name not in PRESETS:
        raise GravError(f"unknown hand preset '{name}' (presets: {', '.join(PRESETS)}).")
    spec = PRESETS[name]
    if side != "right":
        spec = spec.updated(side=side)
    return Hand(spec)


def load_hand(path: str | os.PathLike) -> Hand:
    """Load a hand JSON file (a HandSpec); GravError with one sentence on bad input."""
    p = Path(path)
    return Hand(HandSpec.from_json(read_text(p, "hand file"), source=f"hand file {p.name}"))


def get_hand(preset_or_path: "str | os.PathLike | Hand | HandSpec | None" = None) -> Hand:
    """A Hand from a preset name, a JSON path, a HandSpec or a Hand (None: the default preset).

    Raises
    ------
    GravError
        Neither a preset (the sentence lists them) nor an existing hand JSON file.

    Examples
    --------
    >>> import grav_design as gd
    >>> hand = gd.get_hand("adult-male-50")
    >>> hand
    Hand(name='adult-male-50', side='right', hand_length_mm=193.0, hand_breadth_mm=88.0)
    >>> round(hand.segment_length[("index", "proximal")] * 1000, 3)  # 0.245 x 193 mm (Buchholz)
    47.285
    >>> gd.get_hand() == hand  # the default preset
    True
    >>> gd.get_hand("adult-giant")
    Traceback (most recent call last):
        ...
    grav_design.errors.GravError: 'adult-giant' is neither a hand preset (...) nor an existing hand JSON file.
    """
    if preset_or_path is None:
        return preset_hand(DEFAULT_PRESET)
    if isinstance(preset_or_path, Hand):
        return preset_or_path
    if isinstance(preset_or_path, HandSpec):
        return Hand(preset_or_path)
    if isinstance(preset_or_path, dict):
        return Hand(HandSpec.from_dict(preset_or_path))
    text = os.fspath(preset_or_path)
    if text in PRESETS:
        return preset_hand(text)
    p = Path(text)
    if p.suffix.lower() == ".json" or user_path_exists(p, "hand"):
        return load_hand(p)
    raise GravError(f"'{text}' is neither a hand preset ({', '.join(PRESETS)}) nor an existing hand JSON file.")
