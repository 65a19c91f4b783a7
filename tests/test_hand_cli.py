"""CLI: `grav-design hand show` and `grav-design hand variant`."""

from __future__ import annotations

import json

import pytest

from grav_design.cli import main
from grav_design.hand import DOFS, JOINTS, load_hand


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_show_json_keys(capsys):
    d = _json(capsys, ["hand", "show", "adult-male-50", "--json"])
    for key in ("side", "hand_length_mm", "hand_breadth_mm", "segments", "joints", "rom"):
        assert key in d
    assert d["side"] == "right" and d["hand_length_mm"] == 193.0 and d["hand_breadth_mm"] == 88.0
    segs = {(s["finger"], s["segment"]): s for s in d["segments"]}
    assert len(segs) == 19  # 15 moving + 4 finger metacarpals
    assert segs[("index", "proximal")]["length_mm"] == pytest.approx(0.245 * 193, abs=1e-3)
    assert segs[("index", "proximal")]["radius_mm"] == pytest.approx(0.229 * 88 / 2, abs=1e-3)
    assert ("middle", "metacarpal") in segs
    for s in d["segments"]:
        assert set(s) >= {"finger", "segment", "length_mm", "radius_mm"}
        assert s["segment"] in ("metacarpal", "proximal", "middle", "distal")
    assert [j["name"] for j in d["joints"]] == list(JOINTS)
    assert d["joints"][JOINTS.index("middle_MCP")]["position_mm"] == pytest.approx([0, 0, 0.446 * 193], abs=1e-3)
    assert [f"{r['joint']}:{r['axis']}" for r in d["rom"]] == list(DOFS)
    pip = d["rom"][DOFS.index("index_PIP:flexion")]
    assert (pip["min_deg"], pip["max_deg"]) == (0.0, 100.0)


def test_show_table(capsys):
    assert main(["hand", "show", "adult-female-50"]) == 0
    out = capsys.readouterr().out
    assert "Range of motion" in out and "index_PIP" in out and "180.0 mm" in out


def test_variant_writes_hand(tmp_path, capsys):
    out = tmp_path / "v.json"
    argv = [
        "hand",
        "variant",
        "adult-male-50",
        "--amputate",
        "index:DIP",
        "--limit-rom",
        "thumb_MCP:flexion:0:30",
        "--limit-rom",
        "thumb_IP:flexion:-5:40",
        "--stiffen",
        "index_PIP:0.5",
        "--scale",
        "0.8",
        "--side",
        "left",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert "wrote" in capsys.readouterr().out
    h = load_hand(out)
    assert h.side == "left" and h.hand_length_m == pytest.approx(0.8 * 0.193)
    assert not h.present[("index", "distal")]
    import math

    i = DOFS.index("thumb_MCP:flexion")
    assert math.degrees(h.rom_max[i]) == pytest.approx(30) and math.degrees(h.rom_min[i]) == pytest.approx(0)
    assert math.degrees(h.rom_min[DOFS.index("thumb_IP:flexion")]) == pytest.approx(-5)
    assert math.degrees(h.rom_max[DOFS.index("index_PIP:flexion")]) == pytest.approx(50)
    # the written file is a valid input again
    d = _json(capsys, ["hand", "show", str(out), "--json"])
    assert d["side"] == "left" and d["amputations"] == {"index": "DIP"}


@pytest.mark.parametrize(
    "argv, words",
    [
        (["hand", "show", "adult-alien-50"], ["neither a hand preset"]),
        (
            ["hand", "variant", "adult-male-50", "--amputate", "index", "--out", "{out}"],
            ["--amputate expects FINGER:JOINT"],
        ),
        (["hand", "variant", "adult-male-50", "--amputate", "pinky:DIP", "--out", "{out}"], ["unknown finger 'pinky'"]),
        (
            ["hand", "variant", "adult-male-50", "--limit-rom", "thumb_MCP:flexion:0", "--out", "{out}"],
            ["--limit-rom expects"],
        ),
        (
            ["hand", "variant", "adult-male-50", "--limit-rom", "thumb_MCP:flexion:a:30", "--out", "{out}"],
            ["'a' is not a number"],
        ),
        (
            ["hand", "variant", "adult-male-50", "--limit-rom", "thumb_MCP:flexion:40:30", "--out", "{out}"],
            ["min 40.0° > max 30.0°"],
        ),
        (["hand", "variant", "adult-male-50", "--stiffen", "index_PIP:2", "--out", "{out}"], ["(0, 1]"]),
        (["hand", "variant", "adult-male-50", "--scale", "-1", "--out", "{out}"], ["positive"]),
        (["hand", "variant", "adult-male-50", "--side", "up", "--out", "{out}"], ["--side must be"]),
        (
            ["hand", "variant", "adult-male-50", "--scale", "big", "--out", "{out}"],
            ["--scale expects", "'big' is not a number"],
        ),
        (["hand", "show", "{out}"], ["hand file not found"]),
    ],
)
def test_bad_input_one_sentence_exit_2(tmp_path, capsys, argv, words):
    out = tmp_path / "v.json"
    argv = [a.replace("{out}", str(out)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert "Traceback" not in err and err.strip().count("\n") == 0
    assert not out.exists()


def test_bad_hand_file(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(
        json.dumps({"hand_length_m": 0.19, "hand_breadth_m": 0.085, "rom_deg": {"index_PIP:flexion": [90, 10]}})
    )
    assert main(["hand", "show", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "index_PIP:flexion" in err and "min 90" in err
