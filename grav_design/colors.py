"""The colours of GraV points: the cost ramp and the finger palette, defined once.

A leaf module (it imports only numpy and :mod:`grav_design.names`): the pictures
(``grav_design.viz.colors`` re-exports everything here) and the point-cloud exporters
(``grav_design.io.export`` writes the same colours into PLY/OBJ/GLB) use the same functions,
so a point has the same colour in a render, in the report and in Unity.

Cost ramp: green (0, 255, 0) at the low end (the grasp pose, cost 0) -> yellow
(255, 255, 0) halfway -> red (255, 0, 0) at the high end, linear in between and clipped.
The default range is ``[0, max cost]`` degrees; NaN costs are grey (:data:`NAN_COLOR`).
"""

from __future__ import annotations

import math

import numpy as np

from grav_design.errors import GravError
from grav_design.names import FINGERS

#: Stops of the cost ramp: (position in [0, 1], (r, g, b) 0..255). Low cost is green.
COST_STOPS: tuple[tuple[float, tuple[int, int, int]], ...] = (
    (0.0, (0, 255, 0)),
    (0.5, (255, 255, 0)),
    (1.0, (255, 0, 0)),
)

#: The ramp in words (written into exported files).
COLORMAP_TEXT = (
    "green (0,255,0) at the low end -> yellow (255,255,0) halfway -> red (255,0,0) at the high end, linear, clipped"
)

#: Colour of points whose cost is not a number.
NAN_COLOR: tuple[int, int, int] = (140, 140, 140)

#: One colour per finger (keys are ``grav_design.names.FINGERS``), none of them on the
#: cost ramp's green-red axis.
FINGER_COLORS: dict[str, tuple[int, int, int]] = {
    "thumb": (255, 127, 14),  # orange
    "index": (31, 119, 180),  # blue
    "middle": (148, 103, 189),  # purple
    "ring": (23, 190, 207),  # teal
    "little": (227, 119, 194),  # pink
}


def cost_range(cost: np.ndarray, vmin: float | None = None, vmax: float | None = None) -> tuple[float, float]:
    """The ``(vmin, vmax)`` a cost array is coloured with.

    Parameters
    ----------
    cost : (n,) float, degrees
    vmin, vmax : float, optional
        Given limits win. Missing ``vmin`` is 0 (the grasp pose), or the minimum cost when
        some costs are negative; missing ``vmax`` is the finite maximum of ``cost``. A range
        of zero width becomes ``[vmin, vmin + 1]``.

    Returns
    -------
    (float, float)
    """
    c = np.asarray(cost, dtype=float).ravel()
    finite = c[np.isfinite(c)]
    lo = float(vmin) if vmin is not None else (min(0.0, float(finite.min())) if finite.size else 0.0)
    hi = float(vmax) if vmax is not None else (float(finite.max()) if finite.size else 1.0)
    if not hi > lo:
        hi = lo + 1.0
    return lo, hi


def check_cost_range(cost_range_deg) -> tuple[float, float]:
    """A colour range a person typed, ``(lo, hi)`` degrees: two finite numbers with lo < hi, or one sentence."""
    try:
        lo, hi = (float(v) for v in cost_range_deg)
    except (TypeError, ValueError):
        raise GravError(
            f"the cost colour range must be two numbers lo < hi in degrees, got {cost_range_deg!r}."
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise GravError(f"the cost colour range must be two finite numbers lo < hi in degrees, got {cost_range_deg!r}.")
    return lo, hi


def cost_colors(cost: np.ndarray, vmin: float | None = None, vmax: float | None = None) -> np.ndarray:
    """Colour each cost with the green (low) -> red (high) ramp.

    Parameters
    ----------
    cost : (n,) float
        Cost per point, degrees of total joint rotation from the grasp pose.
    vmin, vmax : float, optional
        Cost (degrees) mapped to pure green / pure red; values outside are clipped.
        Defaults: 0 and the maximum cost (see :func:`cost_range`).

    Returns
    -------
    (n, 3) uint8
        RGB per point; NaN costs get :data:`NAN_COLOR`.
    """
    c = np.asarray(cost, dtype=float).ravel()
    lo, hi = cost_range(c, vmin, vmax)
    finite = np.isfinite(c)
    t = np.clip((np.where(finite, c, lo) - lo) / (hi - lo), 0.0, 1.0)
    xs = np.array([s[0] for s in COST_STOPS])
    rgb = np.array([s[1] for s in COST_STOPS], dtype=float)
    out = np.empty((c.size, 3), dtype=float)
    for k in range(3):
        out[:, k] = np.interp(t, xs, rgb[:, k])
    out = np.rint(out).astype(np.uint8)
    out[~finite] = NAN_COLOR
    return out


def finger_colors(finger: np.ndarray) -> np.ndarray:
    """Colour each point by its finger.

    Parameters
    ----------
    finger : (n,) int
        Index into ``FINGERS``; other values get :data:`NAN_COLOR`.

    Returns
    -------
    (n, 3) uint8
    """
    f = np.asarray(finger).astype(np.int64).ravel()
    table = np.array([FINGER_COLORS[name] for name in FINGERS] + [NAN_COLOR], dtype=np.uint8)
    f = np.where((f >= 0) & (f < len(FINGERS)), f, len(FINGERS))
    return table[f]
