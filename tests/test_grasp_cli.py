"""CLI: `grav-design grasp` (template, joints, angles) and `grav-design templates list`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from grav_design.cli import main
from grav_design.grasp import from_hand_joints, load_grasp
from grav_design.hand import FINGERS, JOINTS, get_hand


def _json(capsys, argv):
    assert main(argv) == 0, capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def _fail(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err, err
    assert "Traceback" not in err and err.count("\n") == 1


def test_templates_list(capsys):
    rows = _json(capsys, ["templates", "list", "--json"])
    by = {r["name"]: r for r in rows}
    assert len(rows) == 33 and sorted(r["feix_number"] for r in rows) == list(range(1, 34))
    assert by["parallel_extension"]["feix_number"] == 22 and by["ring"]["feix_number"] == 31
    assert by["hook"]["feix_number"] == 15 and by["lateral"]["type"] == "intermediate"
    assert by["index_finger_extension"]["free"] == ["thumb", "index"]
    for r in rows:
        assert set(r) >= {"name", "feix_number", "type", "opposition", "grasping", "free"}
    assert main(["templates", "list"]) == 0
    assert "Feix" in capsys.readouterr().out


def test_grasp_template_json_and_file(capsys, tmp_path):
    out = tmp_path / "grasp.json"
    d = _json(
        capsys,
        ["grasp", "--object", "knife", "--template", "small_diameter", "--out", str(out), "--json"],
    )
    assert d["template"] == "small_diameter"
    assert [f["finger"] for f in d["fingers"]] == list(FINGERS)
    for f in d["fingers"]:
        assert set(f) >= {"finger", "role", "contact_mm", "penetration_mm"}
        assert f["role"] in ("grasping", "free")
        assert f["penetration_mm"] <= 2.0  # the validity check's limit (the search refines the pose)
        if f["role"] == "grasping":
            assert f["contact_mm"] <= 2.0  # the check's touch limit
    assert "fit_residual_mm" not in d
    assert d["validity"]["ok"]  # the template's own placement, or the search's when that was refused
    g = load_grasp(out)
    assert g.template == "small_diameter" and g.free_fingers == ("thumb",)


def test_grasp_roles_clearance_and_frame(capsys, tmp_path):
    d = _json(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--template",
            "palmar_pinch",
            "--frame",
            "blade_pinch",
            "--clearance-mm",
            "2",
            "--free",
            "index",
            "--grasping",
            "middle,ring",
            "--out",
            str(tmp_path / "g.json"),
            "--json",
        ],
    )
    roles = {f["finger"]: f["role"] for f in d["fingers"]}
    assert roles["index"] == "free" and roles["middle"] == "grasping" and roles["thumb"] == "grasping"
    assert d["placement"]["frame"] == "blade_pinch"
    for f in d["fingers"]:
        if f["role"] == "grasping":
            assert f["contact_mm"] <= 2.0


def test_grasp_from_joints_npy_and_json(capsys, tmp_path):
    hand = get_hand()
    q = np.radians(np.r_[0, 40, 20, 0, 20, [10, 5, 20, 13] * 4])
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.25, 0.0]
    pts = hand.fk(q) @ pose[:3, :3].T + pose[:3, 3]
    np.save(tmp_path / "j.npy", from_hand_joints(pts, "openxr"))
    d = _json(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--joints",
            str(tmp_path / "j.npy"),
            "--order",
            "openxr",
            "--out",
            str(tmp_path / "g.json"),
            "--json",
        ],
    )
    assert set(d["fit_residual_mm"]) == set(JOINTS)
    assert max(d["fit_residual_mm"].values()) < 0.01
    (tmp_path / "j.json").write_text(
        json.dumps({"order": "mano", "units": "mm", "positions": (from_hand_joints(pts, "mano") * 1000).tolist()})
    )
    d = _json(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--joints",
            str(tmp_path / "j.json"),
            "--fit-lengths",
            "--out",
            str(tmp_path / "g2.json"),
            "--json",
        ],
    )
    assert max(d["fit_residual_mm"].values()) < 0.01
    g = load_grasp(tmp_path / "g2.json")
    np.testing.assert_allclose(g.angles, q, atol=np.radians(0.5))


def test_grasp_from_angles_and_penetration(capsys, tmp_path):
    (tmp_path / "a.json").write_text(json.dumps({"angles_deg": {"index_MCP:flexion": 20}}))
    (tmp_path / "p.json").write_text(json.dumps({"position_mm": [-100, 0, 0], "rotation": np.eye(3).tolist()}))
    args = [
        "grasp",
        "--allow-invalid",
        "--object",
        "knife",
        "--angles",
        str(tmp_path / "a.json"),
        "--wrist-pose",
        str(tmp_path / "p.json"),
        "--out",
        str(tmp_path / "g.json"),
    ]
    _fail(capsys, args, "penetrates the object 'knife' by")
    d = _json(capsys, args + ["--back-off", "--json"])
    assert d["placement"]["back_off_mm"] > 0
    assert all(f["penetration_mm"] == 0 for f in d["fingers"])


def test_grasp_bad_input_sentences(capsys, tmp_path):
    out = str(tmp_path / "g.json")
    _fail(
        capsys,
        ["grasp", "--allow-invalid", "--object", "knife", "--template", "nope", "--out", out],
        "unknown grasp template 'nope'",
    )
    _fail(capsys, ["grasp", "--allow-invalid", "--object", "teapot", "--out", out], "unknown object 'teapot'")
    (tmp_path / "j.npy").write_bytes(b"garbage")
    _fail(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--joints",
            str(tmp_path / "j.npy"),
            "--order",
            "mano",
            "--out",
            out,
        ],
        "not a readable .npy array",
    )
    np.save(tmp_path / "s.npy", np.full((21, 3), "a"))
    _fail(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--joints",
            str(tmp_path / "s.npy"),
            "--order",
            "mano",
            "--out",
            out,
        ],
        "a joint-position file holds plain numbers",
    )
    np.save(tmp_path / "k.npy", np.zeros((21, 3)))
    _fail(
        capsys,
        ["grasp", "--allow-invalid", "--object", "knife", "--joints", str(tmp_path / "k.npy"), "--out", out],
        "--joints needs --order",
    )
    _fail(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--joints",
            str(tmp_path / "k.npy"),
            "--order",
            "openxr",
            "--out",
            out,
        ],
        "needs 26 points",
    )
    (tmp_path / "p.json").write_text(json.dumps({"position_mm": [0, 0, 0]}))
    _fail(
        capsys,
        ["grasp", "--allow-invalid", "--object", "knife", "--wrist-pose", str(tmp_path / "p.json"), "--out", out],
        "needs exactly one of 'rotation'",
    )
    (tmp_path / "a.json").write_text(json.dumps({"index_PIP:twist": 3}))
    (tmp_path / "p2.json").write_text(json.dumps({"position_mm": [0, 300, 0], "rotation": np.eye(3).tolist()}))
    _fail(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--angles",
            str(tmp_path / "a.json"),
            "--wrist-pose",
            str(tmp_path / "p2.json"),
            "--out",
            out,
        ],
        "unknown degree of freedom 'index_PIP:twist'",
    )
    _fail(
        capsys,
        ["grasp", "--allow-invalid", "--object", "knife", "--free", "pinky", "--out", out],
        "unknown finger 'pinky'",
    )
    before = (tmp_path / "a.json").read_text()
    _fail(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--object",
            "knife",
            "--angles",
            str(tmp_path / "a.json"),
            "--wrist-pose",
            str(tmp_path / "p2.json"),
            "--out",
            str(tmp_path / "a.json"),
        ],
        "is the --angles file",
    )
    assert (tmp_path / "a.json").read_text() == before


def test_grasp_from_ycb_affordance_record(capsys, tmp_path, ycb_affordance_dir, shared_data_dir):
    out = tmp_path / "g.json"
    d = _json(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--ycb-affordance",
            "0",
            "--data",
            str(shared_data_dir),
            "--free",
            "index",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert [f["finger"] for f in d["fingers"]] == list(FINGERS)
    assert {f["finger"]: f["role"] for f in d["fingers"]}["index"] == "free"
    assert load_grasp(out).object.name == d["object"]
    _fail(
        capsys,
        ["grasp", "--allow-invalid", "--ycb-affordance", "0", "--out", str(out)],
        "--ycb-affordance needs --data",
    )
    _fail(
        capsys,
        [
            "grasp",
            "--allow-invalid",
            "--ycb-affordance",
            "0",
            "--data",
            str(shared_data_dir),
            "--object",
            "knife",
            "--out",
            str(out),
        ],
        "brings its own object",
    )


def test_one_spelling_for_a_mesh_files_units_in_grasp_simulate_and_objects(capsys, tmp_path):
    import trimesh
    from typer.main import get_command

    from grav_design.cli import app

    mesh = tmp_path / "rod_mm.stl"
    trimesh.creation.cylinder(radius=12.0, height=110.0, sections=48).export(mesh)  # in mm
    new = _json(capsys, ["objects", "show", str(mesh), "--object-units", "mm", "--json"])
    old = _json(capsys, ["objects", "show", str(mesh), "--units", "mm", "--json"])
    assert new == old and new["units_in"] == "mm" and new["size_mm"][2] == pytest.approx(110.0)
    # simulate, grasp and objects show take --object-units for the mesh (simulate and objects keep --units)
    cmd = get_command(app)
    opts = {
        name: {o for p in cmd.commands[name].params for o in p.opts if "units" in o and p.name == "units"}
        for name in ("simulate",)
    }
    assert opts["simulate"] == {"--object-units", "--units"}
    grasp_opts = {p.name: set(p.opts) for p in cmd.commands["grasp"].params}
    assert grasp_opts["object_units"] == {"--object-units"}
    assert grasp_opts["units"] == {"--joint-units", "--units"}  # the unit of --joints, old spelling kept
    # --units without --joints on grasp: the sentence names the mesh flag
    _fail(
        capsys, ["grasp", "--object", str(mesh), "--units", "mm", "--out", str(tmp_path / "g.json")], "--object-units"
    )
