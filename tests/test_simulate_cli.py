"""grav-design simulate: a real run, and bad input -> one sentence, exit 2, no file."""

from __future__ import annotations

import json
import re

import pytest

from grav_design.cli import main
from grav_design.grav import load_grav


def test_simulate_knife_template_writes_a_grav(tmp_path, capsys):
    out = tmp_path / "knife.grav.npz"
    code = main(
        [
            "simulate",
            "--object",
            "knife",
            "--grasp",
            "medium_wrap",
            "--step",
            "10",
            "--elements",
            "centre,pad",
            "--blocker",
            "forbid:faces:blade",
            "--sdf-spacing",
            "1.5",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    grav = load_grav(out)
    assert doc["points"] == len(grav) > 0
    assert grav.metadata["step_deg"] == 10.0
    assert grav.metadata["sdf_spacing_mm"] == 1.5
    assert grav.metadata["elements"] == ["centre", "pad"]
    assert grav.metadata["blockers"][0]["group"] == "blade"
    assert set(grav.metadata["fingers"]) == {f["finger"] for f in doc["fingers"]}
    assert grav.cost.min() == 0.0
    # simulate prints the volume info prints (a forbid blocker leaves holes in the lattice)
    assert doc["volume_cm3"] == pytest.approx(grav.summary()["volume_cm3"], abs=1e-4) and doc["volume_cm3"] > 0
    assert {f["finger"]: f["volume_cm3"] for f in doc["fingers"]} == {
        r["finger"]: r["volume_cm3"] for r in grav.summary()["fingers"]
    }


def test_simulate_named_fingers_exact_backend_and_ignore_other_fingers(tmp_path, capsys):
    out = tmp_path / "thumb.grav.npz"
    code = main(
        [
            "simulate",
            "--object",
            "knife",
            "-g",
            "medium_wrap",
            "--fingers",
            "thumb",
            "--step",
            "20",
            "--backend",
            "exact",
            "--ignore-other-fingers",
            "-o",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert "wrote" in capsys.readouterr().out
    grav = load_grav(out)
    assert grav.metadata["backend"] == "exact" and grav.metadata["other_fingers_block"] is False
    assert grav.fingers == ["thumb"]


def test_simulate_from_grasp_json(tmp_path, capsys):
    """The GraV of ``--grasp FILE`` is the simulation of that file's grasp, not of the template
    it came from: the thumb (the free finger) is bent 10 deg further in the file, and the GraV's
    metadata and its cost-0 thumb point are that edited pose."""
    import numpy as np

    from grav_design.grasp import grasp_from_template, load_grasp
    from grav_design.hand import DEFAULT_PRESET, get_hand
    from grav_design.objects import builtin_object

    g = grasp_from_template(get_hand(DEFAULT_PRESET), builtin_object("knife"), "medium_wrap")
    gpath = tmp_path / "grasp.json"
    g.save(gpath)
    doc = json.loads(gpath.read_text())
    doc["angles_deg"]["thumb_IP:flexion"] += 10.0
    gpath.write_text(json.dumps(doc))
    edited = load_grasp(gpath)
    assert edited.angles[0:5].tolist() != g.angles[0:5].tolist()
    out = tmp_path / "from-json.grav.npz"
    code = main(["simulate", "--grasp", str(gpath), "--step", "15", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    grav = load_grav(out)
    assert len(grav) > 0 and grav.fingers == ["thumb"]
    meta = grav.metadata["grasp"]
    assert meta["template"] == "medium_wrap" and meta["roles"] == doc["roles"]
    assert meta["angles_deg"] == pytest.approx(doc["angles_deg"], abs=1e-6)
    np.testing.assert_allclose(grav.metadata["wrist_pose"], edited.wrist_pose, atol=1e-12)
    assert grav.metadata["object"]["hash"] == g.object.content_hash
    # the cost-0 configuration is the file's pose: its thumb centre, hand -> object frame
    rest = grav.rest_points()["thumb"]
    centre = edited.hand.elements(edited.angles, ["centre"])["centre"][0]
    R, t = edited.wrist_pose[:3, :3], edited.wrist_pose[:3, 3]
    assert np.linalg.norm(rest - (centre @ R.T + t), axis=1).min() < 1e-6
    before = g.hand.elements(g.angles, ["centre"])["centre"][0] @ R.T + t
    assert np.linalg.norm(rest - before, axis=1).min() > 1e-3  # the template's own pose is not it


@pytest.mark.parametrize(
    "args, words",
    [
        (["--fingers", "pinky"], "unknown finger"),
        (["--step", "0"], "step"),
        (["--step", "50"], "step"),
        (["--fingers", "index", "--step", "-5"], "step"),
        (["--blocker", "forbid:box:1,2"], "blocker"),
        (["--backend", "gpu"], "backend"),
    ],
)
def test_bad_input_is_one_sentence_exit_2_no_file(tmp_path, capsys, args, words):
    out = tmp_path / "bad.grav.npz"
    code = main(["simulate", "--object", "knife", "--grasp", "medium_wrap", "--out", str(out), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert words in err and "Traceback" not in err
    assert err.strip().count("\n") == 0
    assert not out.exists() and not list(tmp_path.iterdir())


def test_penetrating_grasp_and_no_free_finger_are_refused(tmp_path, capsys):
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import DEFAULT_PRESET, get_hand
    from grav_design.objects import builtin_object

    g = grasp_from_template(get_hand(DEFAULT_PRESET), builtin_object("knife"), "medium_wrap")
    gpath = tmp_path / "all-grasping.json"
    g.with_roles({f: "grasping" for f in ("thumb", "index", "middle", "ring", "little")}).save(gpath)
    out = tmp_path / "x.grav.npz"
    assert main(["simulate", "--grasp", str(gpath), "--out", str(out)]) == 2
    assert "no free finger" in capsys.readouterr().err
    assert not out.exists()
    # a grasp file whose (grasping) middle finger is bent 15 mm into the handle
    doc = json.loads(gpath.read_text())
    doc["roles"] = {f: ("free" if f == "thumb" else "grasping") for f in doc["roles"]}
    doc["angles_deg"]["middle_MCP:flexion"] += 20.0
    doc["angles_deg"]["middle_PIP:flexion"] += 40.0
    pen = tmp_path / "penetrating.json"
    pen.write_text(json.dumps(doc))
    assert main(["simulate", "--grasp", str(pen), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.fullmatch(
        r"error: the middle \w+ segment penetrates the object 'knife' by \d+\.\d+ mm in this grasp pose; .*\.\n", err
    ), err
    assert not out.exists()
    # an empty object file
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    assert main(["simulate", "--object", str(empty), "--grasp", "medium_wrap", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {empty} contains no triangles; a grasp object needs a surface mesh.\n"
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [
        "all-grasping.json",
        "empty.obj",
        "penetrating.json",
    ]


def test_mesh_file_in_millimetres_needs_and_takes_units(tmp_path, capsys):
    import trimesh

    mesh = tmp_path / "bottle_mm.stl"
    trimesh.creation.cylinder(radius=18.0, height=120.0).export(mesh)  # a scan in mm
    out = tmp_path / "b.grav.npz"
    args = ["simulate", "--object", str(mesh), "--grasp", "medium_wrap", "--step", "15", "--out", str(out)]
    assert main(args) == 2 and not out.exists()
    assert "--units" in capsys.readouterr().err  # the sentence names the flag simulate takes
    assert main(args + ["--units", "mm"]) == 0
    g = load_grav(out)
    assert g.metadata["object"]["units"] == "mm"
    # 120 mm tall bottle, 36 mm across: the fingertips stay within a hand's reach of it, in metres
    assert abs(g.points).max() < 0.4


@pytest.mark.parametrize(
    "args, words",
    [
        (["simulate", "--object", "knife", "--grasp", "nope", "--out", "x.grav.npz"], "unknown grasp template 'nope'"),
        (["grasp", "--object", "knife", "--template", "nope", "--out", "g.json"], "unknown grasp template 'nope'"),
        (
            [
                "simulate",
                "--object",
                "knife",
                "--grasp",
                "medium_wrap",
                "--fingers",
                "index,toe",
                "--out",
                "x.grav.npz",
            ],
            "unknown finger 'toe'; fingers are thumb, index, middle, ring, little.",
        ),
    ],
)
def test_a_misspelt_name_is_refused_before_the_object_is_built(tmp_path, args, words):
    """A wrong template or finger name is said at once: neither the object (trimesh), nor the
    grasp search (fcl), nor the simulation kernels (numba) are loaded first."""
    import subprocess
    import sys

    probe = (
        "import sys\nfrom grav_design.cli import main\ntry:\n    code = main(sys.argv[1:])\n"
        "except SystemExit as exc:\n    code = exc.code\n"
        "print(code, *(m in sys.modules for m in ('trimesh', 'fcl', 'numba')))\n"
    )
    r = subprocess.run([sys.executable, "-c", probe, *args], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["2", "False", "False", "False"], (r.stdout, r.stderr[-800:])
    assert words in r.stderr and "Traceback" not in r.stderr
    assert not list(tmp_path.iterdir())  # nothing written


def test_simulate_info_compare_and_report_print_one_volume(tmp_path, capsys):
    """One GraV, one volume: what simulate --json, info --json, compare --out and the report's
    summary row print for a knife GraV are the same numbers, per finger and for the hand (the
    demo table's are checked against the GraV in tests/test_demo.py)."""
    path = tmp_path / "k.grav.npz"
    argv = ["simulate", "--object", "knife", "--grasp", "index_finger_extension", "--step", "10"]
    assert main([*argv, "--out", str(path), "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    cmp_path = tmp_path / "cmp.json"
    assert main(["compare", str(path), str(path), "--no-haptics", "--out", str(cmp_path)]) == 0
    capsys.readouterr()
    cmp = json.loads(cmp_path.read_text())
    html = tmp_path / "r.html"
    assert main(["report", str(path), "--out", str(html)]) == 0
    capsys.readouterr()
    hand = info["volume_cm3"]
    per = {f["finger"]: f["volume_cm3"] for f in info["fingers"]}
    assert set(per) == {"thumb", "index"} and hand > max(per.values()) > 0
    assert sim["volume_cm3"] == pytest.approx(hand, abs=1e-3)
    assert {f["finger"]: f["volume_cm3"] for f in sim["fingers"]} == pytest.approx(per, abs=1e-3)
    assert cmp["gravs"][0]["volume_cm3"] == pytest.approx(hand, abs=1e-3)
    rows = {r["finger"]: r for r in cmp["comparisons"][0]["fingers"]}
    assert {f: rows[f]["volume_a_cm3"] for f in per} == pytest.approx(per, abs=1e-3)
    assert cmp["comparisons"][0]["hand"]["volume_a_cm3"] == pytest.approx(hand, abs=1e-3)
    assert info["volume_method"] == sim["volume_method"] == cmp["volume_method"]
    text = f"thumb {per['thumb']:.1f}, index {per['index']:.1f}; {hand:.1f}"
    assert text in html.read_text(encoding="utf-8")
