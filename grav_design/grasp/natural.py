"""Grasp types people make on an object of this shape: the default search's preference.

The default grasp (``grav-design grasp`` without ``--template``) ranks the valid candidates of
every type whose size range fits. Among those, a person holding the object picks only a few
(Feix et al. 2016; the YCB-Affordance annotations, Corona et al. 2020, docs/grasps.md "Natural
defaults"). This module turns that into a rule on the object's geometry alone (its oriented
bounding box and the width of its two ends), so it applies to a designer's own mesh as to a
scan; no object name is looked at.

* **Slender tool** (a fork, spoon, knife, spatula, marker, a thin rod): the thinnest extent at
  most :data:`SLENDER_MAX_T_MM`, the longest at least :data:`SLENDER_MIN_L_MM` and at least
  :data:`SLENDER_RATIO` times the middle one. People hold such a handle between the thumb and
  the index and middle pads (prismatic 2-finger, writing tripod, tripod) or with the index
  extended along it (:data:`SLENDER_TYPES`, in that order), and on the handle, not on the head:
  when one end is at least :data:`HEAD_RATIO` times as wide as the other, the wide end is the
  head (tines, bowl, blade) and the grip centre must be on the other half.
* **Bottle-size body** (a bottle, a can, a box one can wrap): the two smaller extents both in
  :data:`BOTTLE_MM` and the longest at least :data:`BOTTLE_RATIO` times the middle one and at
  least :data:`BOTTLE_MIN_L_MM`: a wrap
  with the thumb opposing the fingers (large diameter, medium wrap; the wider body first to the
  large diameter, a cross-section up to :data:`MEDIUM_MAX_MM` first to the medium wrap).
* Anything else: no preference (the search's own ranking).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grav_design.grasp.search_candidates import principal_frame

#: Slender tool: thinnest extent at most this, mm.
SLENDER_MAX_T_MM = 25.0
#: ... the longest extent at least this, mm.
SLENDER_MIN_L_MM = 100.0
#: ... and at least this many times the middle extent.
SLENDER_RATIO = 3.5
#: Types people use on a slender tool's handle, preferred first (precision grips with the thumb
#: opposing the index and middle pads, then the index extended along the handle).
SLENDER_TYPES = ("prismatic_2_finger", "writing_tripod", "tripod", "index_finger_extension")
#: One end at least this many times as wide as the other is the head (the grip avoids it).
HEAD_RATIO = 1.25
#: Bottle-size body: the two smaller extents both in this range, mm.
BOTTLE_MM = (40.0, 110.0)
#: ... the longest at least this, mm (a fruit or a short can is not wrapped like a bottle).
BOTTLE_MIN_L_MM = 105.0
#: ... and the longest at least this many times the middle one.
BOTTLE_RATIO = 1.3
#: A body whose middle extent is at most this is wrapped with the medium wrap first, mm.
MEDIUM_MAX_MM = 70.0
#: Thumb-opposed wraps, wider body first.
BOTTLE_TYPES_WIDE = ("large_diameter", "medium_wrap")
BOTTLE_TYPES_NARROW = ("medium_wrap", "large_diameter")


@dataclass(frozen=True)
class Preference:
    """The rule that applies to an object: its name, the preferred types (best first) and, for
    a slender tool with a head, the long axis and which way the head lies."""

    rule: str
    types: tuple[str, ...]
    centre: np.ndarray
    axis: np.ndarray
    head: int  # +1 / -1: the head is at +axis / -axis; 0: no head told apart

    def on_handle(self, point: np.ndarray) -> bool:
        """Whether an object-frame point lies on the handle half (always true without a head)."""
        if self.head == 0:
            return True
        return float((np.asarray(point, float) - self.centre) @ self.axis) * self.head <= 0.0

    def rank(self, template: str, point: np.ndarray | None) -> tuple[int, bool]:
        """(rank, complete): rank grows with the preference (0: not a preferred type; a preferred
        one on the head ranks below every preferred one on the handle); complete: nothing more to
        look for (not a preferred type, or one on the handle)."""
        if template not in self.types:
            return 0, True
        on = point is None or self.on_handle(point)
        return (len(self.types) - self.types.index(template)) + (len(self.types) if on else 0), on

    def to_dict(self) -> dict:
        return {"rule": self.rule, "types": list(self.types), "head": self.head}


def _end_widths(obj, centre: np.ndarray, axes: np.ndarray, length: float) -> tuple[float, float]:
    """Width (along the middle principal axis, 2nd-98th percentile) of the object's -axis and
    +axis end thirds, metres."""
    v = np.asarray(obj.mesh.vertices, float) - centre
    s = v @ axes[:, 0]
    w = v @ axes[:, 1]
    out = []
    for sel in (s <= s.min() + length / 3.0, s >= s.max() - length / 3.0):
        ww = w[sel]
        out.append(float(np.percentile(ww, 98) - np.percentile(ww, 2)) if len(ww) >= 3 else 0.0)
    return out[0], out[1]


def preference(obj) -> Preference | None:
    """The rule (module docstring) that applies to ``obj``, or None."""
    centre, axes, ext = principal_frame(obj)
    L, W, T = (float(e) * 1000 for e in ext)
    if T <= SLENDER_MAX_T_MM and L >= SLENDER_MIN_L_MM and L >= SLENDER_RATIO * W:
        lo, hi = _end_widths(obj, centre, axes, float(ext[0]))
        head = 1 if hi >= HEAD_RATIO * lo else -1 if lo >= HEAD_RATIO * hi else 0
        return Preference("slender tool", SLENDER_TYPES, centre, axes[:, 0].copy(), head)
    if BOTTLE_MM[0] <= T and W <= BOTTLE_MM[1] and L >= max(BOTTLE_RATIO * W, BOTTLE_MIN_L_MM):
        types = BOTTLE_TYPES_NARROW if W <= MEDIUM_MAX_MM else BOTTLE_TYPES_WIDE
        return Preference("bottle-size body", types, centre, axes[:, 0].copy(), 0)
    return None
