"""Batch machinery with a cheap deterministic job runner: resume, kills, corruption, executors.

The runners below stand in for ``simulate_job`` so the machinery is tested in seconds; they
are deterministic functions of the job's inputs (like the simulator) and read their
instructions from the grasp file, which is a real, hashed input of the job.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from grav_design.batch import (
    MANIFEST_COLUMNS,
    TIMING_COLUMNS,
    JobSkipped,
    load_spec,
    plan_jobs,
    read_manifest,
    run_batch,
)
from grav_design.errors import GravError
from grav_design.grav import GraV, load_grav

REPO = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- fake runners


def fake_job(job):
    """A GraV whose numbers depend only on the job's input hash; instructions from the grasp file."""
    rules = json.loads(Path(job.grasp.source).read_text())
    if rules.get("fail_on") == job.object.label:
        raise GravError(f"the {job.grasp.label} grasp cannot hold the {job.object.label}.")
    if rules.get("skip"):
        raise JobSkipped("the grasp leaves no free finger to simulate.")
    marker = rules.get("kill_once_marker")
    if marker and job.object.label == rules.get("kill_on") and not os.path.exists(marker):
        Path(marker).write_text("killed")
        os.kill(os.getpid(), signal.SIGKILL)
    if rules.get("kill_always_on") == job.object.label:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(float(rules.get("sleep_s", 0.0)))
    seed = int(job.input_hash, 16) % (2**32)
    rng = np.random.default_rng(seed)
    n = 10 + seed % 25
    cost = np.sort(rng.uniform(0, 90, n))
    return GraV(
        points=rng.normal(size=(n, 3)) * 0.02,
        cost=cost,
        finger=rng.integers(0, 5, n),
        element=np.zeros(n),
        joint_angles=rng.normal(size=(n, 21)),
        costs={"weighted_deg": cost * 0.7, "max_joint_deg": cost / 2},
        metadata={
            "step_deg": job.options["step_deg"],
            "backend": "fake",
            "object": {"name": job.object.label, "hash": job.object.hash},
        },
    )


# ----------------------------------------------------------------------------- helpers


def write_spec(
    folder: Path, grasp_rules: dict[str, dict], objects=("knife", "mug", "fork"), hands=None, extra=None
) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name, rules in grasp_rules.items():
        (folder / f"{name}.json").write_text(json.dumps(rules))
    spec = {
        "objects": list(objects),
        "grasps": [f"{name}.json" for name in grasp_rules],
        "hands": hands or ["adult-male-50", {"preset": "adult-male-50", "amputate": "index:DIP", "name": "injured"}],
        "step_deg": 15,
        **(extra or {}),
    }
    import yaml

    path = folder / "spec.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def manifest_without_timing(out: Path) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in read_manifest(out / "manifest.csv")]


def assert_same_outputs(a: Path, b: Path) -> None:
    assert manifest_without_timing(a) == manifest_without_timing(b)
    names_a = sorted(p.name for p in a.iterdir() if not p.name.startswith("."))
    names_b = sorted(p.name for p in b.iterdir() if not p.name.startswith("."))
    assert names_a == names_b
    for name in names_a:
        if name.endswith(".grav.npz"):
            ga, gb = load_grav(a / name), load_grav(b / name)
            assert ga.equals(gb, metadata=False)
            for g in (ga, gb):
                g.metadata.pop("created_utc", None)
                g.metadata["batch"].pop("seconds", None)
            assert ga.metadata == gb.metadata
        elif name.endswith(".failed.json"):
            ra, rb = (json.loads((d / name).read_text()) for d in (a, b))
            ra.pop("seconds"), rb.pop("seconds")
            assert ra == rb


def run_and_kill(spec: Path, out: Path, ready) -> None:
    """Run the batch ``spec`` (fake_job, local pool of 2) in a child process and kill it, with
    its forkserver and workers, as soon as ``ready()`` is true."""
    code = (
        "import sys; sys.path.insert(0, %r)\n"
        "from tests.test_batch_run import fake_job\n"
        "from grav_design.batch import run_batch\n"
        "run_batch(%r, %r, executor='local', workers=2, job_runner=fake_job, manifest_interval_s=0)\n"
    ) % (str(REPO), str(spec), str(out))
    proc = subprocess.Popen(
        [sys.executable, "-c", code], start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.time() + 60
    try:
        while time.time() < deadline:
            if out.is_dir() and ready():
                break
            if proc.poll() is not None:
                pytest.fail(f"the batch ended before it could be killed: {proc.stderr.read().decode()[-500:]}")
            time.sleep(0.02)
        else:
            pytest.fail("the batch wrote no output within 60 s")
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the driver, the forkserver and the workers
        except ProcessLookupError:
            pass
        proc.wait()


# ----------------------------------------------------------------------------- tests


def test_plan_is_the_product_with_hashes(tmp_path):
    spec = load_spec(write_spec(tmp_path, {"g1": {}, "g2": {"sleep_s": 0}}))
    jobs = plan_jobs(spec)
    assert len(jobs) == 3 * 2 * 2 == spec.n_jobs
    ids = [j.job_id for j in jobs]
    assert len(set(ids)) == len(ids)
    assert ids[0] == "knife__g1__adult-male-50" and ids[1] == "knife__g1__injured"
    assert len({j.input_hash for j in jobs}) == len(jobs)
    injured = [j for j in jobs if j.hand.label == "injured"][0]
    healthy = [j for j in jobs if j.hand.label == "adult-male-50"][0]
    assert injured.hand.hash != healthy.hand.hash
    assert json.loads(injured.hand.spec_json) != json.loads(healthy.hand.spec_json)
    # re-planning the same spec gives the same ids and hashes (resume depends on it)
    again = plan_jobs(load_spec(tmp_path / "spec.yaml"))
    assert [(j.job_id, j.input_hash) for j in again] == [(j.job_id, j.input_hash) for j in jobs]


def test_inline_run_records_ok_failed_skipped(tmp_path):
    spec = write_spec(
        tmp_path / "s",
        {"g1": {"fail_on": "mug"}, "g2": {"skip": True}},
        objects=("knife", "mug"),
        hands=["adult-male-50"],
    )
    report = run_batch(spec, tmp_path / "out", executor="inline", job_runner=fake_job)
    rows = {r["job_id"]: r for r in report.rows}
    assert report.counts == {"ok": 1, "failed": 1, "skipped": 2}
    assert rows["knife__g1__adult-male-50"]["status"] == "ok"
    assert rows["mug__g1__adult-male-50"]["error"] == "the g1 grasp cannot hold the mug."
    assert rows["knife__g2__adult-male-50"]["status"] == "skipped"
    man = read_manifest(tmp_path / "out" / "manifest.csv")
    assert list(man[0]) == list(MANIFEST_COLUMNS)
    assert [r["job_id"] for r in man] == [r["job_id"] for r in report.rows]
    ok = load_grav(tmp_path / "out" / "knife__g1__adult-male-50.grav.npz")
    assert int(man[0]["points"]) == len(ok) and ok.metadata["batch"]["input_hash"] == man[0]["input_hash"]
    assert (tmp_path / "out" / "mug__g1__adult-male-50.failed.json").exists()
    # a rerun computes nothing
    again = run_batch(spec, tmp_path / "out", executor="inline", job_runner=fake_job)
    assert again.computed == 0 and again.reused == 4
    assert manifest_without_timing(tmp_path / "out") == [
        {k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in man
    ]


def test_worker_killed_mid_run_gives_the_same_results(tmp_path):
    marker = tmp_path / "marker"
    rules = {"g1": {"kill_on": "mug", "kill_once_marker": str(marker), "sleep_s": 0.05}, "g2": {"fail_on": "fork"}}
    spec = write_spec(tmp_path / "s", rules)
    marker.write_text("already")  # reference run: nobody is killed
    ref = run_batch(spec, tmp_path / "ref", executor="inline", job_runner=fake_job)
    marker.unlink()
    report = run_batch(spec, tmp_path / "killed", executor="local", workers=2, job_runner=fake_job)
    assert marker.exists()  # a worker process really was SIGKILLed by a job
    assert report.counts == ref.counts
    assert_same_outputs(tmp_path / "ref", tmp_path / "killed")


def test_job_that_always_kills_its_worker_is_recorded_as_failed(tmp_path):
    spec = write_spec(
        tmp_path / "s", {"g1": {"kill_always_on": "mug"}}, objects=("knife", "mug", "fork"), hands=["adult-male-50"]
    )
    report = run_batch(spec, tmp_path / "out", executor="local", workers=2, job_runner=fake_job)
    rows = {r["job_id"]: r for r in report.rows}
    assert rows["mug__g1__adult-male-50"]["status"] == "failed"
    assert "worker process died" in rows["mug__g1__adult-male-50"]["error"]
    assert rows["knife__g1__adult-male-50"]["status"] == rows["fork__g1__adult-male-50"]["status"] == "ok"


def test_resume_after_killing_the_whole_run(tmp_path):
    rules = {"g1": {"sleep_s": 0.25}, "g2": {"sleep_s": 0.25, "fail_on": "mug"}}
    spec = write_spec(tmp_path / "s", rules, objects=("knife", "mug"))
    ref = run_batch(spec, tmp_path / "ref", executor="inline", job_runner=fake_job)
    out = tmp_path / "killed"
    run_and_kill(spec, out, lambda: len(list(out.glob("*.grav.npz"))) >= 2)
    finished = len(list(out.glob("*.grav.npz"))) + len(list(out.glob("*.failed.json")))
    assert 2 <= finished < len(ref.rows)
    rows = read_manifest(out / "manifest.csv")
    assert any(r["status"] == "pending" for r in rows)
    resumed = run_batch(spec, out, executor="local", workers=2, job_runner=fake_job)
    assert resumed.reused == finished and resumed.computed == len(ref.rows) - finished
    assert not [p for p in out.iterdir() if p.name.startswith(".") and p.name != ".batch.lock"]
    assert_same_outputs(tmp_path / "ref", out)


def test_corrupt_outputs_are_recomputed(tmp_path):
    spec = write_spec(tmp_path / "s", {"g1": {}}, hands=["adult-male-50"])
    run_batch(spec, tmp_path / "ref", executor="inline", job_runner=fake_job)  # the reference outputs
    out = tmp_path / "out"
    run_batch(spec, out, executor="inline", job_runner=fake_job)
    knife = out / "knife__g1__adult-male-50.grav.npz"
    mug = out / "mug__g1__adult-male-50.grav.npz"
    data = knife.read_bytes()
    knife.write_bytes(data[: len(data) // 2])  # truncated
    data = bytearray(mug.read_bytes())
    mid = len(data) // 3
    data[mid : mid + 16] = bytes(16)  # bytes zeroed inside the compressed arrays
    mug.write_bytes(bytes(data))
    (out / ".fork__g1__adult-male-50.grav.npz.tmp-abc12345.npz").write_bytes(b"half a file")  # killed write
    report = run_batch(spec, out, executor="inline", job_runner=fake_job)
    runs = {r["job_id"]: r["run"] for r in report.rows}
    assert runs == {
        "knife__g1__adult-male-50": "recomputed (corrupt output)",
        "mug__g1__adult-male-50": "recomputed (corrupt output)",
        "fork__g1__adult-male-50": "reused",
    }
    assert not (out / ".fork__g1__adult-male-50.grav.npz.tmp-abc12345.npz").exists()
    assert_same_outputs(tmp_path / "ref", out)


def test_changed_input_is_recomputed(tmp_path):
    folder = tmp_path / "s"
    spec = write_spec(folder, {"g1": {}, "g2": {}}, objects=("knife",), hands=["adult-male-50"])
    out = tmp_path / "out"
    first = run_batch(spec, out, executor="inline", job_runner=fake_job)
    (folder / "g2.json").write_text(json.dumps({"edited": True}))
    second = run_batch(spec, out, executor="inline", job_runner=fake_job)
    runs = {r["job_id"]: r["run"] for r in second.rows}
    assert runs == {"knife__g1__adult-male-50": "reused", "knife__g2__adult-male-50": "recomputed (inputs changed)"}
    h1 = {r["job_id"]: r["input_hash"] for r in first.rows}
    h2 = {r["job_id"]: r["input_hash"] for r in second.rows}
    assert h1["knife__g1__adult-male-50"] == h2["knife__g1__adult-male-50"]
    assert h1["knife__g2__adult-male-50"] != h2["knife__g2__adult-male-50"]


def test_dask_and_local_give_identical_outputs(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = write_spec(tmp_path / "s", {"g1": {"fail_on": "fork"}, "g2": {}})
    run_batch(spec, tmp_path / "local", executor="local", workers=2, job_runner=fake_job)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        report = run_batch(spec, tmp_path / "dask", scheduler=cluster.scheduler_address, job_runner=fake_job)
    assert report.executor == "dask" and report.workers == 1
    assert_same_outputs(tmp_path / "local", tmp_path / "dask")


def test_unreachable_scheduler_is_one_sentence(tmp_path):
    pytest.importorskip("distributed")
    spec = write_spec(tmp_path / "s", {"g1": {}}, objects=("knife",), hands=["adult-male-50"])
    with pytest.raises(GravError, match="Dask scheduler"):
        run_batch(spec, tmp_path / "out", scheduler="tcp://127.0.0.1:9", job_runner=fake_job, scheduler_timeout_s=2)


@pytest.mark.parametrize(
    "address, words",
    [("localhost", "must look like tcp://host:8786"), ("http://127.0.0.1:80", "unknown scheme 'http'")],
)
def test_malformed_scheduler_address_is_one_sentence(tmp_path, address, words):
    pytest.importorskip("distributed")
    spec = write_spec(tmp_path / "s", {"g1": {}}, objects=("knife",), hands=["adult-male-50"])
    with pytest.raises(GravError, match=words):
        run_batch(spec, tmp_path / "out", scheduler=address, job_runner=fake_job, scheduler_timeout_s=2)
    assert not (tmp_path / "out").exists()


def test_a_port_that_is_not_a_scheduler_fails_fast(tmp_path):
    """A listener that accepts and never answers (Client(timeout=...) alone hangs for ever)."""
    import socket
    import threading

    pytest.importorskip("distributed")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    held = []
    threading.Thread(target=lambda: held.append(server.accept()), daemon=True).start()
    spec = write_spec(tmp_path / "s", {"g1": {}}, objects=("knife",), hands=["adult-male-50"])
    t0 = time.monotonic()
    try:
        with pytest.raises(GravError, match="no Dask scheduler answered"):
            run_batch(
                spec,
                tmp_path / "out",
                scheduler=f"tcp://127.0.0.1:{server.getsockname()[1]}",
                job_runner=fake_job,
                scheduler_timeout_s=2,
            )
    finally:
        server.close()
    assert time.monotonic() - t0 < 20


def test_second_batch_on_the_same_folder_is_refused(tmp_path):
    spec = write_spec(tmp_path / "s", {"g1": {}}, objects=("knife",), hands=["adult-male-50"])
    out = tmp_path / "out"
    out.mkdir()
    from grav_design.batch.run import _lock, _unlock

    lock = _lock(out)  # a live batch holds the folder (the kernel's flock, not the file's content)
    try:
        with pytest.raises(GravError, match="another batch"):
            run_batch(spec, out, executor="inline", job_runner=fake_job)
    finally:
        _unlock(lock)
    (out / ".batch.lock").write_text("999999999")  # a lock file left by a killed run holds nothing
    assert run_batch(spec, out, executor="inline", job_runner=fake_job).counts == {"ok": 1}


def test_progress_counts_the_jobs_this_run_computes(tmp_path):
    spec = write_spec(tmp_path / "s", {"g1": {}}, hands=["adult-male-50"])
    calls: list[tuple[int, int]] = []
    run_batch(
        spec, tmp_path / "out", executor="inline", job_runner=fake_job, progress=lambda d, t: calls.append((d, t))
    )
    assert calls == [(0, 3), (1, 3), (2, 3), (3, 3)]
    (tmp_path / "out" / "mug__g1__adult-male-50.grav.npz").unlink()
    calls.clear()
    run_batch(
        spec, tmp_path / "out", executor="inline", job_runner=fake_job, progress=lambda d, t: calls.append((d, t))
    )
    assert calls == [(0, 1), (1, 1)]


def test_changed_code_is_recomputed_and_said(tmp_path, monkeypatch):
    """A simulator edited between two runs (an upgrade, a checkout mid-batch) reruns every job, and
    the manifest and the summary say that the code, not the inputs, changed."""
    import grav_design.batch.spec as spec_mod
    from grav_design.batch.summary import rerun_reasons

    spec = write_spec(tmp_path / "s", {"g1": {}, "g2": {}}, objects=("knife",), hands=["adult-male-50"])
    out = tmp_path / "out"
    monkeypatch.setattr(spec_mod, "code_fingerprint", lambda: "simulator-v1")
    first = run_batch(spec, out, executor="inline", job_runner=fake_job)
    assert rerun_reasons(first.rows) == ""
    same = run_batch(spec, out, executor="inline", job_runner=fake_job)
    assert same.reused == 2 and rerun_reasons(same.rows) == ""
    monkeypatch.setattr(spec_mod, "code_fingerprint", lambda: "simulator-v2")
    second = run_batch(spec, out, executor="inline", job_runner=fake_job)
    assert second.computed == 2 and {r["run"] for r in second.rows} == {"recomputed (code changed)"}
    assert rerun_reasons(second.rows) == " (2 recomputed (code changed))"
