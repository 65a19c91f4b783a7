"""Colours shared by every picture and export: the cost ramp and the finger palette.

The ramp and the palette are defined once, in the leaf module :mod:`grav_design.colors`
(re-exported here), and used by the PNG renders, the HTML report and the point-cloud exporters
(``grav_design.io.export`` writes the same colours into PLY/OBJ/GLB), so a point has the
same colour in a render, in the report and in Unity. This module adds the scene-layer colours
and the matplotlib / plotly forms of the ramp.

Cost ramp: green (0, 255, 0) at the low end (the grasp pose, cost 0) -> yellow
(255, 255, 0) halfway -> red (255, 0, 0) at the high end, linear in between and clipped.
The default range is ``[0, max cost]`` degrees.
"""

from __future__ import annotations

import numpy as np

from grav_design.colors import (  # noqa: F401 - re-exported: the one definition
    COST_STOPS,
    FINGER_COLORS,
    NAN_COLOR,
    cost_colors,
    cost_range,
    finger_colors,
)

#: Surface colours of the scene layers, (r, g, b) 0..255.
OBJECT_COLOR: tuple[int, int, int] = (176, 180, 188)
HAND_COLOR: tuple[int, int, int] = (232, 190, 160)
PATCH_COLOR: tuple[int, int, int] = (66, 135, 245)
BOUNDARY_COLOR: tuple[int, int, int] = (90, 110, 200)
WIDGET_COLOR: tuple[int, int, int] = (30, 30, 40)
BLOCKER_COLOR: tuple[int, int, int] = (120, 95, 80)


#: What the cost colour bar shows (every picture's bar is labelled with it).
COST_LABEL = "cost (deg): joint rotation from the grasp pose"


def shared_cost_range(costs, vmin: float | None = None, vmax: float | None = None) -> tuple[float, float]:
    """One ``(vmin, vmax)`` for pictures that are compared with each other.

    Parameters
    ----------
    costs : iterable of (n,) float arrays (degrees), or of GraVs (their ``cost``)
    vmin, vmax : float, optional
        Given limits win (as in :func:`cost_range`).

    Returns
    -------
    (float, float)
        :func:`cost_range` of all the costs together: the same colour means the same cost
        in every picture.
    """
    arrays = [np.asarray(getattr(c, "cost", c), dtype=float).ravel() for c in costs]
    joined = np.concatenate(arrays) if arrays else np.zeros(0)
    return cost_range(joined, vmin, vmax)


def cost_colormap():
    """The cost ramp as a matplotlib colormap (imports matplotlib)."""
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list(
        "grav_cost", [(t, tuple(v / 255.0 for v in rgb)) for t, rgb in COST_STOPS], N=256
    )


def plotly_colorscale() -> list[list]:
    """The cost ramp as a plotly colorscale ``[[t, "rgb(r,g,b)"], ...]``."""
    return [[t, f"rgb({r},{g},{b})"] for t, (r, g, b) in COST_STOPS]


def hex_color(rgb: tuple[int, int, int]) -> str:
    """``(r, g, b)`` 0..255 -> ``"#rrggbb"``."""
    return "#{:02x}{:02x}{:02x}".format(*(int(v) for v in rgb))
