"""grav-design layout: JSON output with the contract keys, file written, exit 2 on bad input."""

from __future__ import annotations

import json

import pytest

from grav_design.cli import main
from grav_design.layout.synthetic import synthetic_grav


@pytest.fixture(scope="module")
def grav_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("lay") / "s.grav.npz"
    synthetic_grav().save(p)
    return p


def write(tmp_path, name, data):
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return p


def test_layout_command_writes_json(grav_file, tmp_path, capsys):
    w = write(
        tmp_path,
        "w.json",
        {"widgets": [{"name": "next", "fingers": ["thumb"]}, {"name": "back", "fingers": ["index"]}]},
    )
    out = tmp_path / "layout.json"
    rc = main(
        [
            "layout",
            str(grav_file),
            "--widgets",
            str(w),
            "--out",
            str(out),
            "--max-candidates",
            "400",
            "--min-spacing",
            "12",
            "--rest-clearance",
            "8",
            "--time-limit",
            "10",
            "--json",
        ]
    )
    assert rc == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads(out.read_text())
    assert printed["widgets"] == saved["widgets"]
    assert {"widgets", "objective", "optimal", "gap", "seconds", "constraints"} <= set(saved)
    assert saved["constraints"]["min_spacing_mm"] == 12 and saved["constraints"]["rest_clearance_mm"] == 8
    assert {w["name"] for w in saved["widgets"]} == {"next", "back"}
    assert set(saved["widgets"][0]) >= {
        "name",
        "finger",
        "position_mm",
        "normal",
        "cost_deg",
        "to_boundary_mm",
        "to_nearest_widget_mm",
        "to_rest_mm",
    }


def test_layout_table_output(grav_file, tmp_path, capsys):
    w = write(tmp_path, "w.yaml", "- name: next\n  fingers: [thumb]\n")
    assert main(["layout", str(grav_file), "--widgets", str(w), "--max-candidates", "300"]) == 0
    assert "next" in capsys.readouterr().out


@pytest.mark.parametrize(
    "content, words",
    [
        ({"widgets": [{"name": "a", "size": 3}]}, "'size'"),
        ("{not json", "not valid JSON"),
        ({"widgets": [{"name": "a", "fingers": ["index"], "max_cost_deg": 1}]}, "costs at most 1 degrees"),
    ],
)
def test_bad_input_exits_2_with_one_sentence(grav_file, tmp_path, capsys, content, words):
    w = write(tmp_path, "w.json", content)
    rc = main(["layout", str(grav_file), "--widgets", str(w), "--max-candidates", "200"])
    err = capsys.readouterr().err
    assert rc == 2
    assert words in err and "Traceback" not in err and err.count("\n") == 1


def test_missing_files_exit_2(grav_file, tmp_path, capsys):
    w = write(tmp_path, "w.json", ["a"])
    assert main(["layout", str(tmp_path / "none.grav.npz"), "--widgets", str(w)]) == 2
    assert main(["layout", str(grav_file), "--widgets", str(tmp_path / "none.json")]) == 2
    assert main(["layout", str(grav_file)]) == 2  # --widgets is required
    err = capsys.readouterr().err
    assert "Traceback" not in err


def test_out_never_replaces_an_input(grav_file, tmp_path, capsys):
    w = write(tmp_path, "w.json", {"widgets": [{"name": "next", "fingers": ["thumb"]}]})
    grav_copy = tmp_path / "g.grav.npz"
    grav_copy.write_bytes(grav_file.read_bytes())
    for out in (w, grav_copy):
        before = out.read_bytes()
        assert main(["layout", str(grav_copy), "--widgets", str(w), "--out", str(out), "--max-candidates", "200"]) == 2
        err = capsys.readouterr().err
        assert "write the layout to its own file" in err and err.count("\n") == 1
        assert out.read_bytes() == before
