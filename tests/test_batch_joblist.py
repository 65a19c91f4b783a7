"""The batch's explicit job list (``jobs:``): spec checks, hashing shared with the cross
product, resume after a kill, YCB-Affordance record grasps (a record without scan is skipped)
and the ``dataset ycb-affordance`` command running on the batch machinery."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from grav_design.batch import load_spec, plan_jobs, read_manifest, resolve_spec, run_batch
from grav_design.grav import load_grav
from tests.test_batch_run import REPO, assert_same_outputs, fake_job, run_and_kill
from tests.test_ycb_affordance import synthetic_data  # noqa: F401 - the fixture, shared

INJURED = {"preset": "adult-male-50", "amputate": "index:DIP", "name": "injured"}


def write_job_spec(folder: Path, rules: dict[str, dict], jobs: list[dict], extra: dict | None = None) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, r in rules.items():
        (folder / f"{name}.json").write_text(json.dumps(r))
    path = folder / "spec.yaml"
    path.write_text(yaml.safe_dump({"jobs": jobs, "step_deg": 15, **(extra or {})}))
    return path


def test_job_list_keeps_order_ids_and_the_cross_product_hashes(tmp_path):
    jobs = [
        {"object": "knife", "grasp": "g1.json", "id": "first"},
        {"object": "mug", "grasp": "g2.json", "hand": INJURED},
        {"object": "knife", "grasp": "g1.json"},
        {"object": "knife", "grasp": "g1.json"},  # the same job again gets its own id
    ]
    spec = load_spec(write_job_spec(tmp_path, {"g1": {}, "g2": {}}, jobs))
    assert spec.n_jobs == 4 and [o.label for o in spec.objects] == ["knife", "mug"]
    planned = plan_jobs(spec)
    ids = [j.job_id for j in planned]
    assert ids[:3] == ["first", "mug__g2__injured", "knife__g1__adult-male-50"]
    assert len(set(ids)) == 4 and ids[3].startswith("knife__g1__adult-male-50-")
    assert planned[0].input_hash == planned[2].input_hash == planned[3].input_hash != planned[1].input_hash
    # the same inputs in the cross-product form hash the same (a job list reuses a product's files)
    cross = plan_jobs(resolve_spec({"objects": ["knife"], "grasps": ["g1.json"], "step_deg": 15}, base_dir=tmp_path))
    assert cross[0].input_hash == planned[0].input_hash
    assert planned[1].hand.label == "injured" and planned[1].grasp.kind == "file"


@pytest.mark.parametrize(
    "spec, sentence",
    [
        ({"jobs": [{"object": "knife", "grasp": "g1.json", "colour": "red"}]}, "unknown key 'colour' in jobs entry 1"),
        ({"jobs": [{"object": "knife", "grasp": "g1.json"}], "objects": ["knife"]}, "has both 'jobs' and 'objects'"),
        (
            {
                "jobs": [
                    {"object": "knife", "grasp": "g1.json", "id": "a"},
                    {"object": "mug", "grasp": "g1.json", "id": "a"},
                ]
            },
            "the id 'a' is given to two jobs",
        ),
        ({"jobs": [{"grasp": "g1.json"}]}, "jobs entry 1 has no 'object'"),
        ({"jobs": [{"object": "knife", "grasp": "all"}]}, "one template name, one grasp file"),
        ({"jobs": [{"grasp": {"ycb_affordance": 0}}]}, "needs 'ycb_affordance'"),
        ({"jobs": [{"grasp": {"ycb_affordance": 0, "data": "nowhere"}}]}, "does not exist"),
        ({"jobs": [{"object": "nosuchthing", "grasp": "g1.json"}]}, "unknown object 'nosuchthing'"),
        ({"jobs": []}, "'jobs' in the batch spec must be a non-empty list"),
        ({"jobs": [{"object": "knife", "grasp": "g1.json", "id": "a/b"}]}, "must use only letters"),
        (
            {"jobs": [{"object": "knife", "grasp": "g1.json", "id": "manifest"}]},
            "reserved for the batch's own manifest",
        ),
    ],
)
def test_bad_job_list_is_one_sentence_before_any_job(tmp_path, capsys, spec, sentence):
    from grav_design.cli import main

    (tmp_path / "g1.json").write_text("{}")
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    assert main(["batch", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert sentence in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_job_list_resume_after_a_kill_reproduces_the_manifest(tmp_path):
    rules = {"g1": {"sleep_s": 0.25}, "g2": {"sleep_s": 0.25, "fail_on": "mug"}, "g3": {"skip": True}}
    jobs = [
        {"object": "knife", "grasp": "g1.json", "id": "k1"},
        {"object": "mug", "grasp": "g2.json", "id": "m2"},
        {"object": "fork", "grasp": "g3.json"},
        {"object": "mug", "grasp": "g1.json", "hand": INJURED},
        {"object": "knife", "grasp": "g2.json", "hand": INJURED, "id": "k2i"},
        {"object": "fork", "grasp": "g1.json"},
    ]
    spec = write_job_spec(tmp_path / "s", rules, jobs)
    ref = run_batch(spec, tmp_path / "ref", executor="inline", job_runner=fake_job)
    assert [r["status"] for r in ref.rows] == ["ok", "failed", "skipped", "ok", "ok", "ok"]
    assert [r["job_id"] for r in ref.rows][:3] == ["k1", "m2", "fork__g3__adult-male-50"]
    out = tmp_path / "killed"
    run_and_kill(
        spec, out, lambda: len(list(out.glob("*.grav.npz"))) >= 1 and len(list(out.glob("*.failed.json"))) >= 1
    )
    finished = len(list(out.glob("*.grav.npz"))) + len(list(out.glob("*.failed.json")))
    assert 2 <= finished < len(ref.rows)
    assert any(r["status"] == "pending" for r in read_manifest(out / "manifest.csv"))
    resumed = run_batch(spec, out, executor="local", workers=2, job_runner=fake_job)
    assert resumed.reused == finished and resumed.computed == len(ref.rows) - finished
    assert_same_outputs(tmp_path / "ref", out)


def test_ycb_affordance_records_in_a_yaml_job_list(synthetic_data, tmp_path):  # noqa: F811
    from grav_design.grasp.ycb_affordance import load_ycb_affordance_record
    from grav_design.simulate import simulate

    root, _ = synthetic_data
    jobs = [
        {"grasp": {"ycb_affordance": 0, "data": str(root)}},
        {"grasp": {"ycb_affordance": "obj_91_grasp_0.pickle", "data": str(root)}, "id": "absent"},
        {
            "object": "900_cylinder",
            "grasp": {"ycb_affordance": "data/grasps/obj_90_grasp_1.pickle", "data": str(root)},
            "id": "lateral",
        },
    ]
    spec_path = write_job_spec(tmp_path / "s", {}, jobs, {"fingers": ["index", "middle", "ring", "little", "thumb"]})
    spec = load_spec(spec_path)
    planned = plan_jobs(spec)
    assert [j.job_id for j in planned] == ["900_cylinder__900_cylinder_3__adult-male-50", "absent", "lateral"]
    assert planned[0].grasp.kind == "ycb_affordance" and planned[0].grasp.record == 0
    assert planned[0].describe()["grasp_source"].endswith("#data/grasps/obj_90_grasp_0.pickle")
    report = run_batch(spec, tmp_path / "out", executor="inline")
    status = {r["job_id"]: r for r in report.rows}
    assert [r["status"] for r in report.rows] == ["ok", "skipped", "ok"]
    assert "there is no scan of 901_absent" in status["absent"]["error"]
    failed = json.loads((tmp_path / "out" / "absent.failed.json").read_text())
    assert failed["status"] == "skipped" and "901_absent" in failed["error"]
    # the batch's GraV is the one the importer and the simulator give directly
    direct = simulate(load_ycb_affordance_record(root, 0, hand="adult-male-50"), step_deg=15)  # the job's hand
    grav = load_grav(tmp_path / "out" / f"{planned[0].job_id}.grav.npz")
    assert grav.equals(direct, metadata=False) and len(grav) == int(status[planned[0].job_id]["points"]) > 0
    again = run_batch(spec, tmp_path / "out", executor="inline")
    assert again.reused == 3 and again.computed == 0
    # a record naming another object than its own is refused
    bad = [{"object": "knife", "grasp": {"ycb_affordance": 0, "data": str(root)}}]
    with pytest.raises(Exception, match="its ycb_affordance record grasps 900_cylinder"):
        resolve_spec({"jobs": bad})


def test_a_scan_that_appears_changes_the_skipped_records_hash(synthetic_data, tmp_path):  # noqa: F811
    root, _ = synthetic_data
    data = tmp_path / "data"
    shutil.copytree(root, data)
    spec = {"jobs": [{"grasp": {"ycb_affordance": 2, "data": str(data)}}]}
    before = plan_jobs(resolve_spec(spec))[0]
    shutil.copy(data / "ycb" / "900_cylinder.ply", data / "ycb" / "901_absent.ply")
    after = plan_jobs(resolve_spec(spec))[0]
    assert before.job_id == after.job_id and before.input_hash != after.input_hash
    assert before.grasp.hash == after.grasp.hash and before.object.hash != after.object.hash


def _timeless(rows: list[dict]) -> list[dict]:
    return [
        {k: v for k, v in r.items() if k not in ("seconds", "run", "import_seconds", "simulate_seconds")} for r in rows
    ]


def test_dataset_killed_mid_run_resumes_to_the_same_dataset(synthetic_data, tmp_path):  # noqa: F811
    from grav_design.batch.ycb_dataset import build_ycb_affordance_dataset

    root, _ = synthetic_data
    ref = build_ycb_affordance_dataset(root, tmp_path / "ref", step_deg=15, limit=3)
    assert [r["status"] for r in ref["rows"]] == ["ok", "ok", "skipped"]
    out = tmp_path / "killed"
    code = (
        "import os, signal, sys; sys.path.insert(0, %r)\n"
        "import grav_design.batch.ycb_dataset as D\n"
        "run = D.ycb_affordance_job\n"
        "def killing(job):\n"
        "    if job.grasp.record == 1:\n"
        "        os.kill(os.getpid(), signal.SIGKILL)  # the whole run dies during the second record\n"
        "    return run(job)\n"
        "D.ycb_affordance_job = killing\n"
        "D.build_ycb_affordance_dataset(%r, %r, step_deg=15, limit=3)\n"
    ) % (str(REPO), str(root), str(out))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.decode()[-500:]
    first = ref["rows"][0]["stem"]
    assert sorted(p.name for p in out.glob("*.grav.npz")) == [f"{first}.grav.npz"]
    # the batch's manifest is rewritten every few seconds: it may still show the first as pending
    assert [r["status"] for r in read_manifest(out / "batch.csv")][1:] == ["pending", "pending"]
    assert not (out / "manifest.csv").exists()
    # resumed on a local pool of 2: the runner and its files travel to the workers
    resumed = build_ycb_affordance_dataset(root, out, step_deg=15, workers=2, limit=3)
    assert resumed["summary"]["reused"] == 1 and resumed["summary"]["computed"] == 2
    assert [r["run"] for r in resumed["rows"]] == ["reused", "computed", "computed"]
    assert _timeless(resumed["rows"]) == _timeless(ref["rows"])
    disk = json.loads((out / "manifest.json").read_text())["rows"]
    assert _timeless(disk) == _timeless(json.loads((tmp_path / "ref" / "manifest.json").read_text())["rows"])
    for r in ref["rows"][:2]:
        a, b = load_grav(tmp_path / "ref" / r["grav"]), load_grav(out / r["grav"])
        assert a.equals(b, metadata=False) and a.metadata["label"] == b.metadata["label"] == r["label"]
        ga = json.loads((tmp_path / "ref" / r["grasp"]).read_text())
        gb = json.loads((out / r["grasp"]).read_text())
        assert ga == gb
        assert (out / r["ply"]).read_bytes().startswith(b"ply")
        assert r["volume_cm3_" + r["free_fingers"].split(";")[0]] != ""
    # a deleted PLY is noticed: that record alone is recomputed
    (out / ref["rows"][1]["ply"]).unlink()
    again = build_ycb_affordance_dataset(root, out, step_deg=15, limit=3)
    assert [r["run"] for r in again["rows"]] == ["reused", "recomputed (missing output)", "reused"]
    assert (out / ref["rows"][1]["ply"]).is_file()
    assert np.isclose(float(again["rows"][1]["volume_cm3"]), float(ref["rows"][1]["volume_cm3"]))


def test_real_records_without_scan_are_skipped_by_the_batch(shared_data_dir, tmp_path):
    from grav_design.grasp import ycb_affordance as Y

    recs = [r for r in Y.read_records(shared_data_dir) if r.ycb_id == "027_skillet"][:3]
    assert len(recs) == 3
    jobs = [{"grasp": {"ycb_affordance": r.file, "data": str(shared_data_dir)}} for r in recs]
    report = run_batch(resolve_spec({"jobs": jobs}), tmp_path / "out", executor="inline")
    assert [r["status"] for r in report.rows] == ["skipped"] * 3
    assert all("there is no scan of 027_skillet" in r["error"] and r["object"] == "027_skillet" for r in report.rows)
    assert len({r["job_id"] for r in report.rows}) == 3  # records of one object and type stay apart


def _ply_vertices(path: Path) -> np.ndarray:
    import trimesh

    return np.asarray(trimesh.load(path, process=False).vertices, dtype=np.float64)


def test_batch_exports_ply_in_the_unity_frame_beside_each_grav(tmp_path):
    """``exports: [ply]`` + ``frame: unity``: one PLY per job, its points the GraV's mapped to
    Unity's frame (x, y, z)_unity = (-x, z, -y)_object; a changed frame recomputes the export."""
    spec = {
        "objects": ["knife"],
        "grasps": ["index_finger_extension"],
        "step_deg": 15,
        "exports": ["ply"],
        "frame": "unity",
    }
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    rep = run_batch(load_spec(path), tmp_path / "out")
    (row,) = rep.rows
    assert row["status"] == "ok"
    grav = load_grav(tmp_path / "out" / row["output"])
    ply = tmp_path / "out" / f"{row['job_id']}.ply"
    assert ply.read_bytes().startswith(b"ply\nformat binary_little_endian")
    v = _ply_vertices(ply)
    p = grav.points.astype(np.float64)
    assert np.allclose(v, np.c_[-p[:, 0], p[:, 2], -p[:, 1]], atol=1e-6)
    # the same spec in the object frame is a different job input: recomputed, PLY rewritten
    path.write_text(yaml.safe_dump({**spec, "frame": "object"}))
    rep2 = run_batch(load_spec(path), tmp_path / "out")
    assert rep2.rows[0]["run"] == "recomputed (inputs changed)"
    assert np.allclose(_ply_vertices(ply), p, atol=1e-6)


@pytest.mark.parametrize(
    "spec, sentence",
    [
        ({"exports": ["stl"]}, "exports must be a list drawn from csv, ply, obj, glb"),
        ({"frame": "z_up"}, "frame must be one of object, unity, y_up"),
    ],
)
def test_bad_exports_or_frame_is_refused(tmp_path, spec, sentence):
    from grav_design.errors import GravError

    with pytest.raises(GravError, match=sentence):
        resolve_spec({"objects": ["knife"], "grasps": ["medium_wrap"], **spec})


def test_dataset_frame_unity_writes_unity_plys(synthetic_data, tmp_path, capsys):  # noqa: F811
    from grav_design.cli import main

    root, _ = synthetic_data
    out = tmp_path / "ds"
    assert (
        main(
            [
                "dataset",
                "ycb-affordance",
                "--data",
                str(root),
                "--out",
                str(out),
                "--step",
                "15",
                "--frame",
                "unity",
                "--json",
            ]
        )
        == 0
    )
    rows = [r for r in json.loads(capsys.readouterr().out)["rows"] if r["status"] == "ok"]
    assert rows
    for r in rows:
        p = load_grav(out / r["grav"]).points.astype(np.float64)
        assert np.allclose(_ply_vertices(out / r["ply"]), np.c_[-p[:, 0], p[:, 2], -p[:, 1]], atol=1e-6)
    assert main(["dataset", "ycb-affordance", "--data", str(root), "--out", str(out), "--frame", "x_up"]) == 2
    assert "--frame must be one of object, unity, y_up" in capsys.readouterr().err
    bad_out = tmp_path / "never"
    assert main(["dataset", "ycb-affordance", "--data", str(root), "--out", str(bad_out), "--frame", "x_up"]) == 2
    assert not bad_out.exists()  # refused before the output folder is made
