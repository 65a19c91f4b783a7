"""Widget-list files: defaults, bare lists, YAML, order rules, one-sentence errors naming the key."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from grav_design.errors import GravError
from grav_design.layout.widgets import DEFAULT_SIZE_MM, load_widgets, parse_widgets

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "widgets_cooking.json"


def test_only_name_is_required_and_defaults_are_documented_values():
    (w,) = parse_widgets([{"name": "next"}])
    assert (w.kind, w.size_mm, w.priority, w.fingers, w.placement, w.intent) == (
        "button",
        12.0,
        1.0,
        None,
        "air",
        "easy",
    )
    assert w.radius_mm == 6.0
    (s,) = parse_widgets([{"name": "vol", "kind": "slider"}])
    assert s.size_mm == tuple(DEFAULT_SIZE_MM["slider"])
    assert s.radius_mm == pytest.approx(0.5 * (40**2 + 12**2) ** 0.5)
    names = parse_widgets(["a", "b"])
    assert [w.name for w in names] == ["a", "b"]


def test_file_shape_with_order_and_yaml(tmp_path):
    data = {
        "widgets": [
            {
                "name": "next",
                "kind": "button",
                "size_mm": 12,
                "priority": 3,
                "fingers": ["thumb"],
                "placement": "air",
                "intent": "easy",
            },
            {"name": "back"},
        ],
        "order": [{"before": "back", "after": "next", "axis": [0, 1, 0], "gap_mm": 5}],
    }
    p = tmp_path / "w.json"
    p.write_text(json.dumps(data))
    ws = load_widgets(p)
    nxt = ws[0]
    assert nxt.fingers == ["thumb"] and nxt.priority == 3
    assert len(nxt.after) == 1 and nxt.after[0].widget == "back" and nxt.after[0].axis == (0, 1, 0)
    assert nxt.after[0].gap_mm == 5
    y = tmp_path / "w.yaml"
    y.write_text("- name: next\n  after: [back]\n- name: back\n  kind: dial\n")
    ws = load_widgets(y)
    assert ws[0].after[0].widget == "back" and ws[0].after[0].axis == (1.0, 0.0, 0.0)
    assert ws[1].size_mm == 20.0


def test_the_cooking_example_is_valid():
    ws = load_widgets(EXAMPLE)
    assert [w.name for w in ws] == ["next", "back", "recipe", "video"]


@pytest.mark.parametrize(
    "data, words",
    [
        ([{"name": "a", "colour": "red"}], ["widget 1 ('a')", "'colour'", "unknown key"]),
        ([{"name": "a", "kind": "knob"}], ["'kind'", "widget 1"]),
        ([{"name": "a", "kind": "slider", "size_mm": 12}], ["[length, width]"]),
        ([{"name": "a", "size_mm": [10, 5]}], ["one diameter"]),
        ([{"name": "a", "fingers": ["pinky"]}], ["unknown finger 'pinky'"]),
        ([{"name": "a", "priority": -1}], ["'priority'"]),
        ([{"name": "a"}, {"name": "a"}], ["'a'", "more than once"]),
        ([{"kind": "button"}], ["'name'", "required"]),
        ({"widgets": [{"name": "a"}], "order": [{"before": "zz", "after": "a"}]}, ["unknown widget 'zz'"]),
        ({"widgets": [{"name": "a", "after": ["a"]}]}, ["after itself"]),
        ({"widgets": [{"name": "a"}], "order": [{"before": "a", "after": "a"}]}, ["before itself"]),
        ({"widgets": []}, ["empty"]),
        ({"buttons": []}, ["'widgets'"]),
        ({"widgets": [{"name": "a", "placement": "floor"}]}, ["'placement'"]),
    ],
)
def test_bad_widget_lists_give_one_sentence_naming_the_key(data, words):
    with pytest.raises(GravError) as exc:
        parse_widgets(data, source="w.json")
    msg = str(exc.value)
    assert msg.startswith("w.json") and msg.endswith(".") and "\n" not in msg
    for word in words:
        assert word in msg, msg


def test_unreadable_files(tmp_path):
    with pytest.raises(GravError, match="not found"):
        load_widgets(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{widgets: [")
    with pytest.raises(GravError, match="not valid JSON"):
        load_widgets(bad)
    bad_y = tmp_path / "bad.yaml"
    bad_y.write_text("widgets: [\n  - name: a\n   x")
    with pytest.raises(GravError, match="not valid YAML"):
        load_widgets(bad_y)
