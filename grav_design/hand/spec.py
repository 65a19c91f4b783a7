"""HandSpec: the serialisable description of a hand (sizes, overrides, RoM, variants).

A :class:`HandSpec` is what a hand JSON file contains. :class:`grav_design.hand.Hand` resolves
it into segment lengths, joint positions, capsules and RoM arrays. Every variant
(amputation, limited or stiffened joints, scaling, side) is recorded in the spec, so a
variant hand round-trips through JSON exactly.

Units: metres for lengths (keys end in ``_m``), degrees for the RoM (``rom_deg``), because a
person edits these files.
"""

from __future__ import annotations

import json
import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from grav_design.errors import GravError
from grav_design.hand.anthropometry import ROM_PERCENTILE_BOUNDS
from grav_design.hand.comovement import comovement_matrix
from grav_design.hand.names import DOFS, FINGER_JOINTS, FINGERS, JOINT_AXES, SEGMENTS
from grav_design.io.kinds import check_data_kind
from grav_design.io.userfile import parse_json

SPEC_FORMAT: Literal["grav_design.hand/1"] = "grav_design.hand/1"

#: Base joints whose zero-pose position may be overridden (the others follow from lengths).
BASE_JOINTS: tuple[str, ...] = tuple(f"{f}_{FINGER_JOINTS[f][0]}" for f in FINGERS)

#: Keys of ``segment_lengths_m`` ("finger:segment").
SEGMENT_KEYS: tuple[str, ...] = tuple(f"{f}:{s}" for f in FINGERS for s in SEGMENTS[f])

#: Keys of ``segment_thickness_m``: the moving segments plus the finger metacarpals (palm).
THICKNESS_KEYS: tuple[str, ...] = SEGMENT_KEYS + tuple(f"{f}:metacarpal" for f in FINGERS[1:])

#: Joint models of the simulator (docs/hand.md "Joint models"); the first is the default.
JOINT_MODELS: tuple[str, ...] = ("anatomical", "independent")
DEFAULT_JOINT_MODEL = "anatomical"
#: DIP-PIP coupling: DIP ≈ 2/3 PIP (Rijpkema & Girard 1991 [R27]; Lin, Wu & Huang 2000 [R28];
#: hand-reference §4.1 "centred on 0.67"); cadaver FDP loading gives 0.70 (Nimbarte 2008).
DEFAULT_DIP_PIP_RATIO = 0.67
#: Half-width of the DIP-PIP band, degrees: the largest per-task mean absolute error of linear
#: DIP-from-PIP estimates (manipulation equations 5.9-13.7°, free-motion equations 9-17.9°,
#: Roda-Sales et al. 2022, hand-reference "Additions"), rounded up to 20°.
DEFAULT_DIP_PIP_TOLERANCE_DEG = 20.0

#: The RoM percentile of a hand spec without ``rom_percentile`` (the published means).
DEFAULT_ROM_PERCENTILE = 50.0
#: The palm arch of a hand spec without ``palm_arch_scale``: the full arch of docs/hand.md
#: "Palm arch" (half of each CMC IV / V arc of El-Shennawy et al. 2001 [R46]).
DEFAULT_PALM_ARCH_SCALE = 1.0

#: Joints at which a finger may be amputated (the segments distal to it are removed).
AMPUTATION_JOINTS: dict[str, tuple[str, ...]] = {f: FINGER_JOINTS[f][:3] for f in FINGERS}


#: Plausibility bounds of every hand dimension, metres (docs/hand.md, "Bounds"): wide enough
#: for an infant's hand and twice the largest adult's, narrow enough that a typo (1e308, or
#: millimetres written as metres) is refused before any geometry is built.
HAND_LENGTH_BOUNDS_M = (0.05, 0.40)
MAX_SEGMENT_LENGTH_M = 0.15
#: Shortest segment length given in a spec: a phalanx of 3 mm is already far below any child's
#: (docs/hand.md); shorter ones are typing slips (mm given as m, 1e-9).
MIN_SEGMENT_LENGTH_M = 0.003
MAX_SEGMENT_THICKNESS_M = 0.08
MAX_PALM_THICKNESS_M = 0.10
MAX_THUMB_CMC_OFFSET_M = 0.10
MAX_BASE_JOINT_OFFSET_M = 0.30


def _finite(v: float, what: str) -> None:
    if not math.isfinite(v):
        raise ValueError(f"{what} must be a finite number (got {v})")


class HandSpec(BaseModel):
    """Serialisable hand description; unknown keys are rejected.

    Attributes
    ----------
    format : str
        Always ``"grav_design.hand/1"``.
    name : str
        Label, e.g. the preset name.
    side : {"right", "left"}
    hand_length_m, hand_breadth_m : float
        HL (wrist crease to middle fingertip) and HB (across the MCP heads II-V), metres.
    segment_lengths_m : dict "finger:segment" -> m
        Overrides of the Buchholz lengths (e.g. ``{"index:distal": 0.02}``).
    joint_positions_m : dict base joint -> (x, y, z) m
        Overrides of the zero-pose positions of thumb_CMC and the finger MCPs (hand frame).
    segment_thickness_m : dict "finger:segment" -> m
        Overrides of segment thickness (diameter; capsule radius = thickness / 2). Finger
        metacarpals (``"index:metacarpal"``) set the palm-side thickness.
    palm_thickness_m : float or None
        Palm slab thickness (palmar-dorsal); default 1.2 × mean proximal-phalanx thickness.
    thumb_cmc_palmar_offset_m : float or None
        Palmar offset of the thumb CMC below the metacarpal plane; default 0.08 × HB.
    thumb_rest_deg : dict or None
        ``{"radial": 45, "palmar": 15, "pronation": 70}`` rest orientation of the thumb chain.
    rom_deg : dict "joint:axis" -> (min, max) degrees
        RoM overrides (defaults: AAOS [R14]).
    weights : dict "joint:axis" -> float >= 0
        Cost weight per DOF (default 1).
    amputations : dict finger -> joint
        ``{"index": "DIP"}``: the segments distal to that joint are absent.
    joint_model : {"anatomical", "independent"}
        ``anatomical`` (default): the simulator adds the joint-space limits of docs/hand.md
        "Joint models" (DIP-PIP coupling band, MCP abduction narrowing with flexion,
        neighbour-spread limits); ``independent``: every DOF moves on its own within its RoM
        (the GraV paper's model).
    dip_pip_ratio : float > 0
        k of the DIP-PIP band ``|ΔDIP − k·ΔPIP| <= tolerance`` (default 0.67 [R27, R28]).
    dip_pip_tolerance_deg : float >= 0
        Half-width of that band, degrees (default 20).
    rom_percentile : float in [1, 99]
        Which person's range of motion the default limits describe (default 50, the mean):
        every default limit moves outwards by z·SD (z the normal quantile of P/100), docs/hand.md
        "Range-of-motion percentile". ``rom_deg`` overrides are absolute and do not move.
    palm_arch_scale : float in [0, 1]
        Multiplies the palm arch's CMC IV / V flexion and rotation (default 1, the arch of
        docs/hand.md "Palm arch"; 0: the rigid palm, as MANO's). Set by the joint fit with
        ``fit_arch=True`` (grav_design.grasp.fit) when the tracked joints show less cupping.
    comovement : str or dict
        Finger co-movement (enslaving): ``"typical"`` (default), ``"free-hand"``, ``"none"`` or a
        ``{finger: {finger: fraction in [0, 1]}}`` table (see ``grav_design.hand.comovement``).
    notes : str
        Free text (assumptions behind a preset).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    format: Literal["grav_design.hand/1"] = SPEC_FORMAT
    name: str = "custom"
    side: Literal["right", "left"] = "right"
    hand_length_m: float = Field(gt=0.0, lt=1.0)
    hand_breadth_m: float = Field(gt=0.0, lt=1.0)
    segment_lengths_m: dict[str, float] = Field(default_factory=dict)
    joint_positions_m: dict[str, tuple[float, float, float]] = Field(default_factory=dict)
    segment_thickness_m: dict[str, float] = Field(default_factory=dict)
    palm_thickness_m: float | None = Field(default=None, gt=0.0, le=MAX_PALM_THICKNESS_M)
    thumb_cmc_palmar_offset_m: float | None = Field(default=None, ge=-MAX_THUMB_CMC_OFFSET_M, le=MAX_THUMB_CMC_OFFSET_M)
    thumb_rest_deg: dict[str, float] | None = None
    rom_deg: dict[str, tuple[float, float]] = Field(default_factory=dict)
    weights: dict[str, float] = Field(default_factory=dict)
    amputations: dict[str, str] = Field(default_factory=dict)
    joint_model: str = DEFAULT_JOINT_MODEL
    dip_pip_ratio: float = DEFAULT_DIP_PIP_RATIO
    dip_pip_tolerance_deg: float = DEFAULT_DIP_PIP_TOLERANCE_DEG
    comovement: str | dict[str, dict[str, float]] = "typical"
    rom_percentile: float = DEFAULT_ROM_PERCENTILE
    palm_arch_scale: float = DEFAULT_PALM_ARCH_SCALE
    notes: str = ""

    @field_validator("palm_arch_scale")
    @classmethod
    def _check_arch_scale(cls, v: float) -> float:
        _finite(v, "the palm arch scale")
        if not (0.0 <= v <= 1.0):
            raise ValueError(f"the palm arch scale must be between 0 and 1 (got {v:g})")
        return v

    @field_validator("rom_percentile")
    @classmethod
    def _check_percentile(cls, v: float) -> float:
        _finite(v, "the RoM percentile")
        lo, hi = ROM_PERCENTILE_BOUNDS
        if not (lo <= v <= hi):
            raise ValueError(f"the RoM percentile must be between {lo:g} and {hi:g} (got {v:g})")
        return v

    @field_validator("joint_model")
    @classmethod
    def _check_joint_model(cls, v: str) -> str:
        if v not in JOINT_MODELS:
            raise ValueError(f"unknown joint model '{v}' (use {' or '.join(JOINT_MODELS)})")
        return v

    @field_validator("dip_pip_ratio")
    @classmethod
    def _check_ratio(cls, v: float) -> float:
        _finite(v, "the DIP-PIP coupling ratio")
        if not (0.0 < v <= 2.0):
            raise ValueError(f"the DIP-PIP coupling ratio must be more than 0 and at most 2 (got {v})")
        return v

    @field_validator("dip_pip_tolerance_deg")
    @classmethod
    def _check_tolerance(cls, v: float) -> float:
        _finite(v, "the DIP-PIP coupling tolerance")
        if not (0.0 <= v <= 180.0):
            raise ValueError(f"the DIP-PIP coupling tolerance must be between 0 and 180 degrees (got {v})")
        return v

    @field_validator("comovement")
    @classmethod
    def _check_comovement(cls, v: str | dict[str, dict[str, float]]) -> str | dict[str, dict[str, float]]:
        try:
            comovement_matrix(v)
        except GravError as exc:
            raise ValueError(str(exc).rstrip(".")) from None
        return v

    @field_validator("segment_lengths_m")
    @classmethod
    def _check_lengths(cls, v: dict[str, float]) -> dict[str, float]:
        return _positive_by_segment(
            v, SEGMENT_KEYS, "length", "'index:distal'", MAX_SEGMENT_LENGTH_M, MIN_SEGMENT_LENGTH_M
        )

    @field_validator("segment_thickness_m")
    @classmethod
    def _check_thickness(cls, v: dict[str, float]) -> dict[str, float]:
        return _positive_by_segment(
            v, THICKNESS_KEYS, "thickness", "'index:distal' or 'index:metacarpal'", MAX_SEGMENT_THICKNESS_M
        )

    @field_validator("joint_positions_m")
    @classmethod
    def _check_positions(cls, v: dict[str, tuple[float, float, float]]) -> dict[str, tuple[float, float, float]]:
        for key, val in v.items():
            if key not in BASE_JOINTS:
                raise ValueError(
                    f"joint '{key}' cannot be placed (only the base joints {', '.join(BASE_JOINTS)}; "
                    "the others follow from the segment lengths)"
                )
            for c in val:
                _finite(c, f"the position of '{key}'")
                if abs(c) > MAX_BASE_JOINT_OFFSET_M:
                    raise ValueError(
                        f"the position of '{key}' must lie within {MAX_BASE_JOINT_OFFSET_M:g} m of the wrist in each axis (got {c:g})"
                    )
        return v

    @field_validator("thumb_rest_deg")
    @classmethod
    def _check_thumb_rest(cls, v: dict[str, float] | None) -> dict[str, float] | None:
        if v is None:
            return v
        for key, val in v.items():
            if key not in ("radial", "palmar", "pronation"):
                raise ValueError(f"unknown thumb rest angle '{key}' (use radial, palmar, pronation)")
            _finite(val, f"thumb rest angle '{key}'")
        return v

    @field_validator("rom_deg")
    @classmethod
    def _check_rom(cls, v: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        for key, (lo, hi) in v.items():
            _check_dof_name(key)
            _finite(lo, f"the RoM minimum of '{key}'")
            _finite(hi, f"the RoM maximum of '{key}'")
            if lo > hi:
                raise ValueError(f"the RoM of '{key}' has min {lo}° > max {hi}°")
            if lo < -180 or hi > 180:
                raise ValueError(f"the RoM of '{key}' must lie within -180° to 180° (got {lo}° to {hi}°)")
        return v

    @field_validator("weights")
    @classmethod
    def _check_weights(cls, v: dict[str, float]) -> dict[str, float]:
        for key, val in v.items():
            _check_dof_name(key)
            _finite(val, f"the weight of '{key}'")
            if val < 0:
                raise ValueError(f"the weight of '{key}' must be >= 0 (got {val})")
        return v

    @field_validator("amputations")
    @classmethod
    def _check_amputations(cls, v: dict[str, str]) -> dict[str, str]:
        for finger, joint in v.items():
            if finger not in FINGERS:
                raise ValueError(f"unknown finger '{finger}' (use one of {', '.join(FINGERS)})")
            if joint not in AMPUTATION_JOINTS[finger]:
                raise ValueError(
                    f"cannot amputate the {finger} at '{joint}' (use one of {', '.join(AMPUTATION_JOINTS[finger])})"
                )
        return v

    @model_validator(mode="after")
    def _check_breadth(self) -> "HandSpec":
        lo, hi = HAND_LENGTH_BOUNDS_M
        if not (lo <= self.hand_length_m <= hi):
            raise ValueError(
                f"hand_length_m is {self.hand_length_m:g} m, implausible (allowed {lo:g}-{hi:g} m; adults are about 0.165-0.210)"
            )
        if not (0.2 <= self.hand_breadth_m / self.hand_length_m <= 1.0):
            raise ValueError(
                f"hand_breadth_m / hand_length_m is {self.hand_breadth_m / self.hand_length_m:.2f}, "
                "implausible (adult hands are about 0.43-0.46; allowed 0.2-1.0)"
            )
        return self

    # --- serialisation -------------------------------------------------------------------
    def _dump_exclude(self) -> set[str] | None:
        # the default percentile and arch scale are left out, so a default hand's JSON (and its
        # content hash, which caches and batch jobs key on) stays what it was before the keys existed
        out = {"rom_percentile"} if self.rom_percentile == DEFAULT_ROM_PERCENTILE else set()
        if self.palm_arch_scale == DEFAULT_PALM_ARCH_SCALE:
            out.add("palm_arch_scale")
        return out or None

    def to_json(self) -> str:
        """JSON text (indented) of this spec."""
        return self.model_dump_json(indent=2, exclude=self._dump_exclude())

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable dict of this spec."""
        return json.loads(self.model_dump_json(exclude=self._dump_exclude()))

    @classmethod
    def from_json(cls, text: str, source: str = "hand spec") -> "HandSpec":
        """Parse JSON text; raise GravError naming the bad key."""
        data = parse_json(text, source)
        check_data_kind(data, source, "a hand spec")
        return cls.from_dict(data, source=source)

    @classmethod
    def from_dict(cls, data: Any, source: str = "hand spec") -> "HandSpec":
        """Validate a dict; raise GravError naming the bad key."""
        if not isinstance(data, dict):
            raise GravError(
                f"{source} must be a JSON object with keys such as 'hand_length_m' (got {type(data).__name__})."
            )
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise GravError(spec_error_sentence(exc, source)) from None

    def updated(self, **changes: Any) -> "HandSpec":
        """A validated copy with ``changes`` applied (GravError on a bad value)."""
        data = self.to_dict()
        data.update(changes)
        return HandSpec.from_dict(data)


def _positive_by_segment(
    v: dict[str, float], keys: tuple[str, ...], what: str, example: str, most: float = math.inf, least: float = 0.0
) -> dict[str, float]:
    for key, val in v.items():
        if key not in keys:
            raise ValueError(f"unknown segment '{key}' (use finger:segment, e.g. {example})")
        _finite(val, f"the {what} of '{key}'")
        if least > 0 and not least <= val <= most:
            raise ValueError(
                f"the {what} of '{key}' must be between {least * 1000:g} mm and {most * 1000:g} mm "
                f"({least:g}-{most:g} m, a plausible human finger segment; got {val:g} m)"
            )
        if val <= 0 or val > most:
            raise ValueError(f"the {what} of '{key}' must be > 0 m and at most {most:g} m (got {val:g})")
    return v


def _check_dof_name(key: str) -> None:
    if key in DOFS:
        return
    joint, _, axis = key.partition(":")
    if joint not in JOINT_AXES:
        raise ValueError(f"unknown joint '{joint}' in '{key}' (joints with DOFs: {', '.join(JOINT_AXES)})")
    raise ValueError(f"joint '{joint}' has no axis '{axis}' (its axes: {', '.join(JOINT_AXES[joint])})")


def spec_error_sentence(exc: ValidationError, source: str = "hand spec") -> str:
    """One sentence naming the first bad key of a pydantic ValidationError."""
    err = exc.errors()[0]
    loc = [str(p) for p in err.get("loc", ())]
    key = ".".join(loc) if loc else "(top level)"
    typ = err.get("type", "")
    msg = str(err.get("msg", "invalid value"))
    if typ == "extra_forbidden":
        allowed = ", ".join(HandSpec.model_fields)
        return f"unknown key '{key}' in the {source} (allowed keys: {allowed})."
    if typ == "missing":
        return f"the {source} lacks the required key '{key}'."
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    if loc:
        return f"bad value for '{key}' in the {source}: {msg}."
    return f"bad {source}: {msg}."
