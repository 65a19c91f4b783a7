"""Batch specs: resolution of objects / grasps / hands, and bad specs refused before any job."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from grav_design.batch import load_spec, plan_jobs
from grav_design.cli import main
from grav_design.errors import GravError


def write(folder: Path, spec: dict, name: str = "spec.yaml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "grasp_a.json").write_text(json.dumps({"a": 1}))
    path = folder / name
    path.write_text(yaml.safe_dump(spec))
    return path


BASE = {"objects": ["knife"], "grasps": ["grasp_a.json"], "hands": ["adult-male-50"]}


def test_objects_globs_and_paths_resolve_relative_to_the_spec(tmp_path):
    import trimesh

    meshes = tmp_path / "s" / "meshes"
    meshes.mkdir(parents=True)
    for i, r in enumerate((0.02, 0.03)):
        trimesh.creation.icosphere(radius=r).export(meshes / f"ball{i}.ply")
    (meshes / "notes.txt").write_text("not a mesh")
    spec = load_spec(
        write(
            tmp_path / "s",
            {
                **BASE,
                "objects": [
                    "mug",
                    "meshes/*.ply",
                    {"path": "meshes/ball0.ply", "name": "small", "units": "m"},
                    "cylinder:radius_mm=20,height_mm=100",
                ],
            },
        )
    )
    labels = [o.label for o in spec.objects]
    assert labels == ["mug", "ball0", "ball1", "small", "cylinder-height_mm100-radius_mm20"]
    assert spec.objects[1].hash != spec.objects[2].hash
    assert spec.objects[0].source == "builtin:mug"
    assert all(Path(o.source).is_absolute() for o in spec.objects[1:4])


def test_hand_rules(tmp_path):
    spec = load_spec(
        write(
            tmp_path,
            {
                **BASE,
                "hands": [
                    "adult-female-50",
                    {"preset": "adult-male-50", "amputate": "index:DIP"},
                    {
                        "preset": "adult-male-50",
                        "limit_rom": "index_PIP:flexion:0:60",
                        "stiffen": "index_MCP:0.5",
                        "name": "arthritic",
                    },
                    {"preset": "adult-male-50", "scale": 1.1, "side": "left"},
                ],
            },
        )
    )
    labels = [h.label for h in spec.hands]
    assert labels == ["adult-female-50", "adult-male-50_index-DIP", "arthritic", "adult-male-50_left_x1.1"]
    assert len({h.hash for h in spec.hands}) == 4
    from grav_design.hand import Hand

    amputated = Hand.from_json(spec.hands[1].spec_json)
    assert not amputated.present[("index", "distal")] and amputated.present[("index", "middle")]
    limited = Hand.from_json(spec.hands[2].spec_json)
    import numpy as np

    from grav_design.hand.names import dof_index

    assert np.degrees(limited.rom_max[dof_index("index_PIP:flexion")]) == pytest.approx(60.0)
    assert Hand.from_json(spec.hands[3].spec_json).side == "left"


def test_all_templates(tmp_path):
    from grav_design.grasp import TEMPLATES as templates

    spec = load_spec(write(tmp_path, {**BASE, "grasps": ["all"], "objects": ["knife", "mug"]}))
    assert [g.label for g in spec.grasps] == list(templates)
    assert len(plan_jobs(spec)) == 2 * len(templates)
    with pytest.raises(GravError, match="unknown grasp 'no_such_grip'"):
        load_spec(write(tmp_path, {**BASE, "grasps": ["no_such_grip"]}))


BAD_SPECS = [
    ({**BASE, "stepdeg": 5}, "unknown key 'stepdeg'"),
    ({**BASE, "objects": ["meshes/*.stl"]}, "the objects glob 'meshes/*.stl' matches no mesh file"),
    ({**BASE, "objects": ["teapot"]}, "unknown object 'teapot'"),
    ({**BASE, "objects": ["scans/cup.ply"]}, "object file not found: scans/cup.ply"),
    ({**BASE, "objects": [{"path": "x.ply", "colour": "red"}]}, "unknown key 'colour' in an objects entry"),
    ({**BASE, "grasps": ["missing.json"]}, "grasp file not found: missing.json"),
    ({**BASE, "hands": ["adult-giant"]}, "unknown hand 'adult-giant'"),
    (
        {**BASE, "hands": [{"preset": "adult-male-50", "amputate": "index"}]},
        "amputate must be written like 'index:DIP'",
    ),
    (
        {**BASE, "hands": [{"preset": "adult-male-50", "amputate": "index:elbow"}]},
        "cannot amputate the index at 'elbow'",
    ),
    ({**BASE, "hands": [{"preset": "adult-male-50", "wings": 2}]}, "unknown key 'wings' in a hands entry"),
    ({**BASE, "step_deg": 0}, "step_deg must be a number of degrees in (0, 45]"),
    ({**BASE, "step_deg": 60}, "step_deg must be a number of degrees in (0, 45]"),
    ({**BASE, "backend": "gpu"}, "backend must be one of fast, exact"),
    ({**BASE, "fingers": ["index", "pinky"]}, "unknown finger 'pinky'"),
    ({**BASE, "blockers": ["forbid:cube:1,2,3"]}, "blocker"),
    ({"grasps": ["grasp_a.json"]}, "has no 'objects' list"),
    ({**BASE, "objects": []}, "'objects' in the batch spec must be a non-empty list"),
]


@pytest.mark.parametrize("spec,sentence", BAD_SPECS, ids=[s for _, s in BAD_SPECS])
def test_bad_spec_is_one_sentence_before_any_job(tmp_path, capsys, spec, sentence):
    path = write(tmp_path / "s", spec)
    out = tmp_path / "out"
    assert main(["batch", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and sentence in err, err
    assert len(err.splitlines()) == 1
    assert not out.exists()  # refused before anything ran or was written


_BOX = {"kind": "forbid", "shape": "box", "min_mm": [0, 0, 0], "max_mm": [10, 10, 10]}


@pytest.mark.parametrize("bad", ["NaN", "Infinity", "-Infinity"])
def test_a_blocker_as_json_text_with_a_non_finite_number_is_one_sentence(tmp_path, capsys, bad):
    """Issue 12: a blocker mapping given as JSON text is read as user input (NaN/Infinity refused)."""
    text = json.dumps(_BOX).replace("[0, 0, 0]", f"[{bad}, 0, 0]")
    path = write(tmp_path / "s", {**BASE, "blockers": [text]})
    out = tmp_path / "out"
    assert main(["batch", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: blocker 1 of the batch spec holds {bad}; every number must be finite.", err
    assert not out.exists()
    from grav_design.batch.jobs import _blockers  # the job side decodes the same text the same way

    with pytest.raises(GravError, match=f"holds {bad}; every number must be finite"):
        _blockers((text,))


def test_a_blocker_as_json_text_is_the_same_blocker_as_the_mapping(tmp_path):
    as_text = load_spec(write(tmp_path / "a", {**BASE, "blockers": [json.dumps(_BOX)]}))
    as_map = load_spec(write(tmp_path / "b", {**BASE, "blockers": [_BOX]}))
    assert as_text.options["blockers"] == as_map.options["blockers"] == [_BOX]


def test_bad_yaml_and_missing_spec(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: [knife\ngrasps: x: y\n")
    assert main(["batch", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "not valid YAML" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "batch spec not found" in capsys.readouterr().err


def test_dry_run_lists_jobs(tmp_path, capsys):
    path = write(tmp_path, {**BASE, "objects": ["knife", "mug"], "hands": ["adult-male-50", "adult-female-50"]})
    assert main(["batch", str(path), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    out = capsys.readouterr().out.split()
    assert out == [
        "knife__grasp_a__adult-male-50",
        "knife__grasp_a__adult-female-50",
        "mug__grasp_a__adult-male-50",
        "mug__grasp_a__adult-female-50",
    ]
    assert not (tmp_path / "o").exists()


def test_mesh_blocker_paths_are_relative_to_the_spec_and_hashed(tmp_path):
    import trimesh

    folder = tmp_path / "s"
    folder.mkdir()
    trimesh.creation.box((0.05, 0.05, 0.05)).export(folder / "wall.stl")
    spec = load_spec(write(folder, {**BASE, "blockers": ["obstruct:mesh:wall.stl", "forbid:sphere:0,0,0,10"]}))
    assert spec.options["blockers"][0] == f"obstruct:mesh:{folder / 'wall.stl'}"
    h1 = plan_jobs(spec)[0].options_hash
    trimesh.creation.box((0.06, 0.05, 0.05)).export(folder / "wall.stl")
    assert plan_jobs(load_spec(folder / "spec.yaml"))[0].options_hash != h1  # edited blocker mesh -> rerun


def test_failure_kinds_and_per_grasp():
    from grav_design.batch.summary import failure_kinds, per_grasp, reason_kind

    a = "no placement of the grasp works on '003_cracker_box': these digits cannot reach: index (45.2 mm), little (53.6 mm)."
    b = "no placement of the grasp works on '004_sugar_box': these digits cannot reach: middle (3.1 mm)."
    assert (
        reason_kind(a)
        == reason_kind(b)
        == "no placement of the grasp works on <name>: these digits cannot reach: <fingers>."
    )
    rows = [
        {"grasp": "g1", "status": "ok", "error": ""},
        {"grasp": "g1", "status": "failed", "error": a},
        {"grasp": "g2", "status": "failed", "error": b},
        {"grasp": "g2", "status": "pending", "error": ""},
    ]
    assert failure_kinds(rows) == {reason_kind(a): 2}
    assert per_grasp(rows) == {"g1": (1, 2), "g2": (0, 1)}


def test_failure_lines_name_the_real_objects():
    from grav_design.batch.summary import failure_groups, failure_lines

    a = "no placement of the grasp works on '003_cracker_box': these digits cannot reach: index (45.2 mm)."
    b = "no placement of the grasp works on '004_sugar_box': these digits cannot reach: middle (3.1 mm)."
    c = "the object 'mug' has no frame 'rim'."
    rows = [
        {"job_id": "j1", "status": "failed", "error": a},
        {"job_id": "j2", "status": "ok", "error": ""},
        {"job_id": "j3", "status": "failed", "error": b},
        {"job_id": "j4", "status": "skipped", "error": c},
    ]
    groups = failure_groups(rows)
    assert [(g["count"], g["example"], g["jobs"]) for g in groups] == [(2, a, ["j1", "j3"]), (1, c, ["j4"])]
    lines = failure_lines(rows)
    assert lines[1] == f"  2 x {a} (1 more like it: j3)" and lines[2] == f"  1 x {c}"
    assert not any("<name>" in ln or "<fingers>" in ln for ln in lines)
    assert failure_lines([{"job_id": "x", "status": "ok", "error": ""}]) == []


def test_input_hash_covers_the_simulator_code(tmp_path, monkeypatch):
    import grav_design.batch.spec as spec_mod

    spec = load_spec(write(tmp_path, BASE))
    assert len(spec_mod.code_fingerprint()) == 16
    monkeypatch.setattr(spec_mod, "code_fingerprint", lambda: "simulator-v1")
    first = plan_jobs(spec)[0].input_hash
    assert plan_jobs(spec)[0].input_hash == first  # same code, same hash
    monkeypatch.setattr(spec_mod, "code_fingerprint", lambda: "simulator-v2")
    assert plan_jobs(spec)[0].input_hash != first  # edited simulator: every job reruns


def test_template_aliases_resolve_like_the_grasp_command(tmp_path):
    """'power', 'Fixed hook' and a Feix number name the same templates in a batch spec as in `grasp --template`."""
    from grav_design.grasp import get_template

    entries = ["power", "Fixed hook", "17"]
    spec = load_spec(write(tmp_path, {**BASE, "grasps": entries}))
    assert [g.label for g in spec.grasps] == [get_template(e).name for e in entries]
    assert [g.label for g in spec.grasps] == ["medium_wrap", "hook", spec.grasps[2].label]
    assert spec.grasps[2].source == f"template:{get_template('17').name}"
