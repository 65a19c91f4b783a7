"""The widget list a designer writes: validated with pydantic, read from JSON or YAML.

File shape (keys fixed so scripts can write it)::

    {"widgets": [{"name": "next", "kind": "button", "size_mm": 12, "priority": 3,
                  "fingers": ["thumb"], "placement": "air", "intent": "easy"}],
     "order": [{"before": "back", "after": "next", "axis": [1, 0, 0], "gap_mm": 0}]}

A bare list of widgets is accepted too. Only ``name`` is required; see :class:`Widget` for the
defaults. See ``docs/layout.md``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from grav_design.errors import GravError, clip, printable, quote
from grav_design.hand.names import FINGERS
from grav_design.io.kinds import check_data_kind
from grav_design.io.userfile import check_tree, read_json, read_yaml

KINDS = ("button", "slider", "toggle", "dial")
#: Bounds of the numbers a widget file gives (a widget is operated by one fingertip).
MAX_SIZE_MM = 500.0
#: Smallest widget size (diameter, or a slider's width), mm: below it no finger can find or press it.
MIN_SIZE_MM = 2.0
MAX_PRIORITY = 1e6
MAX_COST_DEG = 4000.0  # 21 joints x 180 deg is the largest total rotation
MAX_GAP_MM = 1000.0
_AXIS_MAX = 1e6
DEFAULT_SIZE_MM: dict[str, Any] = {"button": 12.0, "toggle": 15.0, "dial": 20.0, "slider": [40.0, 12.0]}


class OrderRule(BaseModel):
    """``widget`` comes first along ``axis``: ``(p_self - p_widget) . axis >= gap_mm``."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    widget: str = Field(min_length=1)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    gap_mm: float = Field(default=0.0, ge=-MAX_GAP_MM, le=MAX_GAP_MM)

    @field_validator("axis")
    @classmethod
    def _axis_nonzero(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(c) and abs(c) <= _AXIS_MAX for c in v) or math.sqrt(sum(c * c for c in v)) == 0:
            raise ValueError("the axis must be a non-zero vector [x, y, z] in the object frame")
        return v


class Widget(BaseModel):
    """One UI widget to place.

    Attributes (defaults in brackets)
    ---------------------------------
    name : str, required, unique
    kind : "button" | "slider" | "toggle" | "dial"  ["button"]
    size_mm : diameter in mm, or [length, width] in mm for a slider
        [button 12, toggle 15, dial 20, slider [40, 12]]
    priority : weight >= 0 of the widget's cost in the objective  [1]
    fingers : fingers allowed to operate it, or pinch gestures ``"thumb+index"`` placed at the
        pair's pinch targets (``simulate --opposition thumb:index``)  [the GraV's free fingers]
    placement : "air" (in the reachable volume) | "surface" (on a haptic patch of the object)
        | "any"  ["air"]
    intent : "easy" (prefer low cost) | "guarded" (prefer the cost band away from rest)  ["easy"]
    max_cost_deg : optional upper bound on the widget's cost, degrees  [none]
    after : order rules: this widget comes after the named widgets along their axes  [none]
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str = Field(min_length=1, max_length=200)
    kind: Literal["button", "slider", "toggle", "dial"] = "button"
    size_mm: Union[float, tuple[float, float], None] = None
    priority: float = Field(default=1.0, ge=0.0, le=MAX_PRIORITY)
    fingers: list[str] | None = None
    placement: Literal["air", "surface", "any"] = "air"
    intent: Literal["easy", "guarded"] = "easy"
    max_cost_deg: float | None = Field(default=None, gt=0.0, le=MAX_COST_DEG)
    after: list[OrderRule] = Field(default_factory=list)

    @field_validator("name")
    @classmethod
    def _printable_name(cls, v: str) -> str:
        # control and direction-override characters are escaped (\x00, \u202e): the name is
        # shown in terminals, HTML reports and JSON, where they would hide or reorder text
        return printable(v)

    @field_validator("fingers")
    @classmethod
    def _known_fingers(cls, v: list[str] | None) -> list[str] | None:
        if v is None:
            return v
        if not v:
            raise ValueError("list at least one finger, or leave 'fingers' out to allow the free fingers")
        out = []
        for f in v:
            if "+" in f:  # a pinch gesture: "thumb+index" (thumb and one finger, either order)
                a, _, b = f.partition("+")
                for d in (a, b):
                    if d not in FINGERS:
                        raise ValueError(
                            f"unknown digit {quote(d)} in the pinch {quote(f)} (digits are {', '.join(FINGERS)})"
                        )
                if a == b:
                    raise ValueError(
                        f"the pinch {quote(f)} names the {a} twice; a pinch needs the thumb and one finger"
                    )
                if "thumb" not in (a, b):
                    raise ValueError(
                        f"the pinch {quote(f)} has no thumb (pinches are thumb+index, thumb+middle, "
                        "thumb+ring, thumb+little)"
                    )
                f = f"thumb+{b if a == 'thumb' else a}"
            elif f not in FINGERS:
                raise ValueError(
                    f"unknown finger {quote(f)} (fingers are {', '.join(FINGERS)}, or a pinch such as thumb+index)"
                )
            out.append(f)
        return list(dict.fromkeys(out))

    @field_validator("after", mode="before")
    @classmethod
    def _rules(cls, v: Any) -> Any:
        # a bare name is the rule {"widget": name}; a rule's own keys are then validated as a rule
        # (a union str | OrderRule reported every bad rule as "Input should be a valid string")
        if not isinstance(v, list):
            return v
        out = []
        for r in v:
            if isinstance(r, str):
                r = {"widget": r}
            elif not isinstance(r, (dict, OrderRule)):
                raise ValueError(
                    'each entry is a widget name or a rule {"widget": name, "axis": [x, y, z], "gap_mm": g}'
                )
            out.append(r)
        return out

    @model_validator(mode="after")
    def _size(self) -> "Widget":
        if self.size_mm is None:
            d = DEFAULT_SIZE_MM[self.kind]
            object.__setattr__(self, "size_mm", tuple(d) if isinstance(d, list) else d)
        s = self.size_mm
        if s is None:  # unreachable: every kind has a default size (DEFAULT_SIZE_MM)
            raise ValueError(f"a {self.kind} needs size_mm in mm")
        if self.kind == "slider":
            if not isinstance(s, tuple):
                raise ValueError("a slider's size_mm must be [length, width] in mm")
            if not all(math.isfinite(x) and MIN_SIZE_MM <= x <= MAX_SIZE_MM for x in s) or s[0] < s[1]:
                raise ValueError(
                    f"a slider's size_mm must be [length, width] with {MAX_SIZE_MM:g} >= length >= width >= "
                    f"{MIN_SIZE_MM:g} mm"
                )
        else:
            if isinstance(s, tuple):
                raise ValueError(f"a {self.kind}'s size_mm is one diameter in mm ([length, width] is for sliders)")
            if not (math.isfinite(s) and MIN_SIZE_MM <= s <= MAX_SIZE_MM):
                raise ValueError(f"size_mm must be between {MIN_SIZE_MM:g} and {MAX_SIZE_MM:g} mm")
        return self

    @property
    def radius_mm(self) -> float:
        """Radius of the smallest circle around the footprint, mm (used for spacing/clearance)."""
        if self.kind == "slider":
            length, width = self.size_mm  # type: ignore[misc]
            return 0.5 * math.hypot(length, width)
        return 0.5 * float(self.size_mm)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        d = self.model_dump()
        d["size_mm"] = list(self.size_mm) if isinstance(self.size_mm, tuple) else self.size_mm
        d["after"] = [{"widget": r.widget, "axis": list(r.axis), "gap_mm": r.gap_mm} for r in self.after]
        return d


class _OrderEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    before: str = Field(min_length=1)
    after: str = Field(min_length=1)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    gap_mm: float = Field(default=0.0, ge=-MAX_GAP_MM, le=MAX_GAP_MM)


class WidgetFile(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    widgets: list[Widget]
    order: list[_OrderEntry] = Field(default_factory=list)


def _sentence(exc: ValidationError, source: str, raw: Any) -> str:
    err = exc.errors()[0]
    loc = list(err.get("loc", ()))
    where = ""
    if len(loc) >= 2 and loc[0] in ("widgets", "order") and isinstance(loc[1], int):
        i = loc[1]
        label = f"widget {i + 1}" if loc[0] == "widgets" else f"order rule {i + 1}"
        try:
            nm = raw[loc[0]][i].get("name") if loc[0] == "widgets" else None
        except (AttributeError, IndexError, KeyError, TypeError):
            nm = None
        if nm:
            label += f" ({quote(nm)})"
        key = ".".join(str(p) for p in loc[2:] if not str(p).startswith(("function-", "tagged-")))
        # pydantic adds the union branch (e.g. 'float') to the location; keep the user's key
        key = key.split(".")[0] if key else ""
        where = f"{label}, key '{key}'" if key else label
    else:
        where = f"key '{'.'.join(str(p) for p in loc)}'" if loc else "the file"
    msg = str(err.get("msg", "invalid value"))
    msg = msg.removeprefix("Value error, ")
    if err.get("type") == "extra_forbidden":
        msg = "unknown key (check the spelling; see docs/layout.md for the keys)"
    if err.get("type") == "missing":
        msg = "this key is required"
    return f"{clip(source)}: {where}: {msg}."


def parse_widgets(data: Any, source: str = "widget list") -> list[Widget]:
    """Validate widget data (the file's content) and return the widgets, order folded in.

    ``data`` is ``{"widgets": [...], "order": [...]}`` or a bare list of widgets. Raises
    :class:`GravError` with one sentence naming the widget and key on bad input.
    """
    if isinstance(data, list):
        data = {"widgets": data}
    if not isinstance(data, dict):
        raise GravError(f"{clip(source)}: expected an object with a 'widgets' list, or a list of widgets.")

    check_tree(data, source)
    if "widgets" not in data:
        raise GravError(f"{source}: the key 'widgets' is missing (a list of widgets).")
    data = dict(data)
    if data["widgets"] is not None and not isinstance(data["widgets"], list):
        raise GravError(f"{source}: 'widgets' must be a list of widgets, got {quote(data['widgets'])}.")
    data["widgets"] = [{"name": w} if isinstance(w, str) else w for w in (data["widgets"] or [])]
    try:
        wf = WidgetFile.model_validate(data)
    except ValidationError as exc:
        raise GravError(_sentence(exc, source, data)) from None
    widgets = wf.widgets
    if not widgets:
        raise GravError(f"{source}: the widget list is empty.")
    from collections import Counter

    counts = Counter(w.name for w in widgets)  # linear (a list.count per name was quadratic)
    dup = sorted(n for n, c in counts.items() if c > 1)
    if dup:
        raise GravError(f"{source}: widget name {quote(dup[0])} is used more than once.")
    by_name = {w.name: w for w in widgets}
    for k, o in enumerate(wf.order):
        for role in ("before", "after"):
            if getattr(o, role) not in by_name:
                raise GravError(
                    f"{source}: order rule {k + 1} names an unknown widget {quote(getattr(o, role))} as '{role}'."
                )
        if o.before == o.after:
            raise GravError(f"{source}: order rule {k + 1} puts {quote(o.before)} before itself.")
        try:
            rule = OrderRule(widget=o.before, axis=o.axis, gap_mm=o.gap_mm)
        except ValidationError as exc:
            raise GravError(
                f"{source}: order rule {k + 1}: {exc.errors()[0]['msg'].removeprefix('Value error, ')}."
            ) from None
        by_name[o.after].after.append(rule)
    for w in widgets:
        for r in w.after:
            if r.widget not in by_name:
                raise GravError(f"{source}: widget {quote(w.name)}, key 'after': unknown widget {quote(r.widget)}.")
            if r.widget == w.name:
                raise GravError(f"{source}: widget {quote(w.name)}, key 'after': a widget cannot come after itself.")
    return widgets


def load_widgets(path: str | os.PathLike) -> list[Widget]:
    """Read a widget list from a JSON or YAML file (``.json``, ``.yaml``, ``.yml``).

    Raises
    ------
    GravError
        Missing file, unparsable text, or invalid content (one sentence naming the key).
    """
    p = Path(path)
    data = (read_yaml if p.suffix.lower() in (".yaml", ".yml") else read_json)(p, "widget file")
    check_data_kind(data, str(p), "a widget file")
    return parse_widgets(data, source=str(p))


def coerce_widgets(widgets: Any) -> list[Widget]:
    """Accept a path, a list of :class:`Widget` / dicts / names, or the file's dict."""
    if isinstance(widgets, (str, os.PathLike)):
        return load_widgets(widgets)
    if isinstance(widgets, list) and widgets and all(isinstance(w, Widget) for w in widgets):
        return [w.model_copy(deep=True) for w in widgets]
    if isinstance(widgets, list):
        widgets = [w.to_dict() if isinstance(w, Widget) else w for w in widgets]
    return parse_widgets(widgets)
