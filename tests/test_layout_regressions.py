"""Regressions found while type-checking the layout (issue 13): each test fails on the old code."""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from grav_design.errors import GravError
from grav_design.layout.optimize import Layout, PlacedWidget
from grav_design.layout.widgets import parse_widgets


@pytest.mark.parametrize(
    "rule, words",
    [
        ({"widget": "b", "axis": [0, 0, 0]}, "the axis must be a non-zero vector"),
        ({"widget": "b", "gap_mm": 1e9}, "less than or equal to 1000"),
        ({"widget": "b", "bogus": 1}, "unknown key"),
        ({"widget": ""}, "at least 1 character"),
        (5, "each entry is a widget name or a rule"),
    ],
)
def test_a_bad_after_rule_is_named_by_what_is_wrong_with_it(rule, words):
    # the old `list[str | OrderRule]` reported every bad rule as "Input should be a valid string"
    with pytest.raises(GravError) as e:
        parse_widgets([{"name": "a", "after": [rule]}, "b"])
    msg = str(e.value)
    assert "widget 1 ('a'), key 'after'" in msg and words in msg
    assert "valid string" not in msg


def test_after_names_and_rules_still_parse_to_order_rules():
    (a, b, c) = parse_widgets(
        [{"name": "a", "after": ["b", {"widget": "c", "axis": [0, 2, 0], "gap_mm": 5}]}, "b", "c"]
    )
    assert [(r.widget, r.axis, r.gap_mm) for r in a.after] == [("b", (1.0, 0.0, 0.0), 0.0), ("c", (0.0, 2.0, 0.0), 5.0)]
    assert b.after == [] and c.after == []


def _placed(name: str, to_boundary_mm: float | None) -> PlacedWidget:
    return PlacedWidget(
        name=name,
        finger="index",
        position_mm=[1.0, 2.0, 3.0],
        normal=[0.0, 0.0, 1.0],
        cost_deg=12.5,
        to_boundary_mm=to_boundary_mm,
        to_nearest_widget_mm=None,
        to_rest_mm=30.25,
        kind="button",
        size_mm=12.0,
        placement="surface",
        intent="easy",
        priority=1.0,
        axis=[1.0, 0.0, 0.0],
        objective_term=0.5,
    )


def test_summary_table_shows_a_missing_boundary_distance_as_a_dash():
    # a surface patch with no untouched samples has no distance to its edge (to_boundary_mm null in
    # the JSON); the table formatted it with :.1f and raised TypeError
    layout = Layout([_placed("next", None), _placed("back", 4.56)], 1.0, True, 0.0, 0.1, {})
    out = io.StringIO()
    Console(file=out, width=200).print(layout.summary_table())
    rows = {
        line.split("│")[1].strip(): [c.strip() for c in line.split("│")[1:-1]]
        for line in out.getvalue().splitlines()
        if line.count("│") > 2 and ("next" in line or "back" in line)
    }
    assert rows["next"][6] == "-" and rows["back"][6] == "4.6"
    assert layout.to_dict()["widgets"][0]["to_boundary_mm"] is None
