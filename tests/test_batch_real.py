"""Batches of real simulations (grasp templates + simulate) at a coarse step.

Every executor must give the same GraVs; the YCB subset runs the example on real scans.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

from grav_design.batch import TIMING_COLUMNS, read_manifest, resolve_spec, run_batch
from grav_design.grav import load_grav

REPO = Path(__file__).resolve().parents[1]

SPEC = {
    "objects": ["knife", "screwdriver"],  # the validity check refuses every medium_wrap and tip_pinch of the spoon
    "grasps": ["medium_wrap", "tip_pinch"],
    "hands": ["adult-male-50", {"preset": "adult-male-50", "amputate": "index:DIP", "name": "injured"}],
    "fingers": ["index", "middle"],
    "step_deg": 15,
}


def _outputs(out: Path) -> dict[str, object]:
    return {p.name: load_grav(p) for p in sorted(out.glob("*.grav.npz"))}


def _manifest(out: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in read_manifest(out / "manifest.csv")]


@pytest.fixture(scope="module")
def inline_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("inline")
    report = run_batch(resolve_spec(SPEC, "."), out, executor="inline")
    return out, report


def test_real_jobs_ok_and_skipped(inline_run):
    out, report = inline_run
    rows = {r["job_id"]: r for r in report.rows}
    assert len(rows) == 8
    # medium_wrap grasps with index and middle, so with fingers [index, middle] nothing is free;
    # also for the injured hand: its template placement is refused, the grasp search's valid medium_wrap replaces it
    for rid, r in rows.items():
        if "__medium_wrap__" in rid:
            assert r["status"] == "skipped" and "no free finger" in r["error"], r
        else:
            assert r["status"] == "ok" and int(r["points"]) > 0, r
    g = load_grav(out / "knife__tip_pinch__adult-male-50.grav.npz")
    assert set(g.fingers) <= {"index", "middle"} and g.metadata["step_deg"] == 15
    assert g.metadata["batch"]["input_hash"] == rows["knife__tip_pinch__adult-male-50"]["input_hash"]
    assert g.cost.min() == 0.0  # the grasp pose itself is in the GraV
    injured = load_grav(out / "knife__tip_pinch__injured.grav.npz")
    assert injured.metadata["hand"] != g.metadata["hand"]
    assert not injured.equals(g, metadata=False)  # a shorter index changes the pinch and its GraV


def test_local_pool_and_dask_match_inline(inline_run, tmp_path):
    distributed = pytest.importorskip("distributed")
    ref_out, _ = inline_run
    ref = _outputs(ref_out)
    run_batch(resolve_spec(SPEC, "."), tmp_path / "local", executor="local", workers=2)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        run_batch(resolve_spec(SPEC, "."), tmp_path / "dask", scheduler=cluster.scheduler_address)
    for name in ("local", "dask"):
        got = _outputs(tmp_path / name)
        assert sorted(got) == sorted(ref)
        for key, g in got.items():
            assert g.equals(ref[key], metadata=False), (name, key)
        assert _manifest(tmp_path / name) == _manifest(ref_out)


def _example():
    spec = importlib.util.spec_from_file_location("batch_ycb", REPO / "examples" / "batch_ycb.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["batch_ycb"] = module
    spec.loader.exec_module(module)
    return module


#: One template per outcome on the first two scans (the chef can, the cracker box): a pinch that
#: places (ok), a four-finger prismatic grasp that leaves no finger free (skipped) and a medium
#: wrap their 64-100 mm are too thick for (refused by its 15-60 mm size range: failed).
YCB_GRASPS = ["tip_pinch", "prismatic_4_finger", "medium_wrap"]


@pytest.mark.slow
def test_ycb_subset_ok_skipped_refused_and_reused(ycb_dir, tmp_path, capsys):
    example = _example()
    argv = [str(ycb_dir), "--out", str(tmp_path / "ycb"), "--limit", "2", "--step", "20", "--workers", "2"]
    argv += ["--grasps", ",".join(YCB_GRASPS)]
    assert example.main(argv) == 0
    text = capsys.readouterr().out
    rows = read_manifest(tmp_path / "ycb" / "manifest.csv")
    assert len(rows) == 2 * len(YCB_GRASPS)
    assert text.startswith(f"{len(rows)} jobs in ") and "2 failed, 2 ok, 2 skipped" in text, text
    assert f"{len(rows)} computed, 0 reused" in text
    assert "  tip_pinch                       2 ok / 2" in text and "medium_wrap                     0 ok / 2" in text
    status = {"tip_pinch": "ok", "prismatic_4_finger": "skipped", "medium_wrap": "failed"}
    for r in rows:
        assert r["status"] == status[r["grasp"]], r
        assert (r["status"] == "ok") == (r["error"] == "")
        if r["status"] == "ok":
            g = load_grav(tmp_path / "ycb" / r["output"])
            assert len(g) == int(r["points"]) > 0
            assert g.metadata["object"]["hash"]
            assert g.metadata["batch"]["input_hash"] == r["input_hash"]
        elif r["status"] == "skipped":
            assert "no free finger" in r["error"], r
        else:  # the refusal names the size range and the part's thickness (64 and 100 mm)
            m = re.search(r"the part is (\d+) mm thick there, and 'medium_wrap' holds 15-60 mm", r["error"])
            assert m and int(m.group(1)) > 60, r["error"]
    assert "failure reasons:" in text and "no free finger" in text
    # rerun: everything is reused, with the same outcomes
    assert example.main(argv) == 0
    text = capsys.readouterr().out
    assert f"0 computed, {len(rows)} reused" in text, text
    again = read_manifest(tmp_path / "ycb" / "manifest.csv")
    assert [(r["job_id"], r["status"], r["error"], r["input_hash"]) for r in again] == [
        (r["job_id"], r["status"], r["error"], r["input_hash"]) for r in rows
    ]
    assert {r["run"] for r in again} == {"reused"}


def test_cli_batch_runs_and_resumes(tmp_path, capsys):
    import json

    import yaml

    from grav_design.cli import main

    spec = tmp_path / "spec.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "objects": ["knife"],
                "grasps": ["tip_pinch", "medium_wrap"],
                "hands": ["adult-male-50"],
                "fingers": ["middle"],
                "step_deg": 20,
            }
        )
    )
    out = tmp_path / "out"
    assert main(["batch", str(spec), "--out", str(out), "--workers", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["jobs"] == 2 and doc["counts"] == {"ok": 1, "skipped": 1} and doc["computed"] == 2
    assert doc["failures"][0]["job_id"] == "knife__medium_wrap__adult-male-50"
    g = load_grav(out / "knife__tip_pinch__adult-male-50.grav.npz")
    assert g.fingers == ["middle"]
    assert main(["batch", str(spec), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "0 computed, 2 reused" in text and "no free finger" in text
