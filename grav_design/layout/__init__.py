"""Widget layouts inside a GraV: widget lists, candidates, the exact placement optimiser.

    load_widgets(path) -> list[Widget]
    optimize_layout(grav, widgets, *, min_spacing_mm=15, rest_clearance_mm=10, time_limit_s=10, ...) -> Layout
    Layout.to_dict() / .save(path) / .summary_table()

See ``docs/layout.md``. cvxpy (and HiGHS) are imported only when a layout is optimised.
"""

from grav_design.layout.optimize import (
    DEFAULTS,
    Layout,
    LayoutInfeasible,
    PlacedWidget,
    load_layout_dict,
    optimize_layout,
)
from grav_design.layout.widgets import OrderRule, Widget, load_widgets, parse_widgets

__all__ = [
    "DEFAULTS",
    "Layout",
    "LayoutInfeasible",
    "OrderRule",
    "PlacedWidget",
    "Widget",
    "load_layout_dict",
    "load_widgets",
    "optimize_layout",
    "parse_widgets",
]
