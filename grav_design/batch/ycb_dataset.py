"""The YCB-Affordance GraV dataset: one GraV per annotated grasp with a scan, on the batch machinery.

:func:`build_ycb_affordance_dataset` imports every record of ``DIR/ycb_affordance/grasps.jsonl``
(docs/ycb-affordance.md), simulates one GraV per record with a scan and writes, per record,
``<stem>.grav.npz``, ``<stem>.ply`` and ``<stem>.grasp.json`` plus ``manifest.csv`` /
``manifest.json``. It runs on the batch machinery: one job per record in an explicit job list
(:func:`ycb_affordance_job` is the job runner), so hashing, atomic writes, resume (a rerun
reuses every record whose GraV carries the same input hash and whose PLY and grasp exist), the
local pool or Dask and the failure records are the batch's; the batch's own manifest is
``batch.csv``. The CLI ``grav-design dataset ycb-affordance`` only parses its options and calls
:func:`build_ycb_affordance_dataset`.

The dataset loop lives in ``batch`` (not in ``grav_design.grasp``) because it simulates and
exports, which the grasp layer must not import.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from grav_design.batch.jobs import JobOutput, JobSkipped, export_files, simulate_grasp, ycb_affordance_job_grasp
from grav_design.batch.run import check_scheduler_address, run_batch
from grav_design.batch.spec import BatchSpec, Job, resolve_spec
from grav_design.errors import GravError
from grav_design.grasp.ycb_affordance import AffordanceRecord, mano_hand, read_records
from grav_design.hand.presets import get_hand
from grav_design.io.atomic import atomic_write_text
from grav_design.io.export import FRAMES
from grav_design.names import FINGERS

__all__ = [
    "BATCH_MANIFEST",
    "DATASET_COLUMNS",
    "MANIFEST_CSV",
    "MANIFEST_JSON",
    "build_ycb_affordance_dataset",
    "ycb_affordance_job",
]

#: Manifest columns (one row per record of the annotation file).
DATASET_COLUMNS: tuple[str, ...] = (
    "stem",
    "label",
    "record",
    "file",
    "object",
    "taxonomy",
    "taxonomy_name",
    "status",
    "reason",
    "free_fingers",
    "grasping_fingers",
    "points",
    "volume_cm3",
    "volume_cm3_thumb",
    "volume_cm3_index",
    "volume_cm3_middle",
    "volume_cm3_ring",
    "volume_cm3_little",
    "tip_gap_median_mm",
    "max_penetration_mm",
    "import_seconds",
    "simulate_seconds",
    "seconds",
    "grav",
    "ply",
    "grasp",
    "input_hash",
    "run",
)
MANIFEST_CSV = "manifest.csv"
MANIFEST_JSON = "manifest.json"


# --- the dataset ----------------------------------------------------------------------------------------------
#: The batch machinery's own manifest in the output folder (``manifest.csv`` is the dataset's).
BATCH_MANIFEST = "batch.csv"


def _stem(rec: AffordanceRecord) -> str:
    return f"{rec.label}_{rec.index:03d}"


def _base_row(rec: AffordanceRecord, stem: str) -> dict[str, Any]:
    row: dict[str, Any] = {c: "" for c in DATASET_COLUMNS}
    row.update(
        stem=stem,
        label=rec.label,
        record=rec.index,
        file=rec.file,
        object=rec.ycb_id,
        taxonomy=rec.taxonomy,
        taxonomy_name=rec.taxonomy_name,
    )
    return row


def ycb_affordance_job(job: Job) -> JobOutput:
    """Batch job runner of the dataset: import the record, simulate every free finger, export.

    Returns a :class:`~grav_design.batch.jobs.JobOutput` with the GraV, its PLY and the grasp
    JSON as files and the manifest values (free fingers, volume per finger, timings) as info.
    Raises :class:`~grav_design.batch.jobs.JobSkipped` when the scan is absent or no finger
    is free.
    """
    t0 = time.perf_counter()
    grasp, m = ycb_affordance_job_grasp(job)
    t1 = time.perf_counter()
    info: dict[str, Any] = {
        "free_fingers": ";".join(grasp.free_fingers),
        "grasping_fingers": ";".join(grasp.grasping_fingers),
        "tip_gap_median_mm": (round(float(np.median(np.abs(m["tip_gap_mm"]))), 4) if m["tip_gap_mm"] else ""),
        "max_penetration_mm": m["max_penetration_mm"],
        "import_seconds": round(t1 - t0, 3),
    }
    if not grasp.free_fingers:
        raise JobSkipped(
            "every digit is grasping in this grasp (its Feix type requires all five): no free finger to simulate.", info
        )
    grav = simulate_grasp(job, grasp)
    t2 = time.perf_counter()
    vols = {f: (round(float(grav.volume_cm3(finger=f)), 4) if f in grav.fingers else "") for f in FINGERS}
    info.update(
        points=int(grav.n_points),
        volume_cm3=round(float(grav.volume_cm3()), 4),
        **{f"volume_cm3_{f}": v for f, v in vols.items()},
        simulate_seconds=round(t2 - t1, 3),
    )
    placement = grasp.placement or {}
    grav.metadata["label"] = placement.get("label", job.grasp.label)
    grav.metadata["ycb_affordance"] = {
        k: placement.get(k) for k in ("label", "record", "file", "ycb_id", "taxonomy", "taxonomy_name")
    }
    files = export_files(grav, ["ply"], job.options.get("frame", "object"))
    with tempfile.TemporaryDirectory(prefix="grav-ycb-") as tmp:
        grasp.save(Path(tmp) / "g.grasp.json")
        files[".grasp.json"] = (Path(tmp) / "g.grasp.json").read_bytes()
    return JobOutput(grav, files, info)


def build_ycb_affordance_dataset(
    data_dir: str | os.PathLike,
    out_dir: str | os.PathLike,
    step_deg: float = 5.0,
    workers: int = 1,
    limit: int | None = None,
    hand: Any = None,
    progress: Callable[[int, int], None] | None = None,
    scheduler: Any = None,
    frame: str = "object",
    joint_model: str | None = None,
) -> dict[str, Any]:
    """One GraV per YCB-Affordance record with a scan, on the batch machinery (resumable).

    Parameters
    ----------
    data_dir : folder holding ``ycb_affordance/`` and ``ycb/`` (read in place)
    out_dir : output folder (created)
    step_deg : joint-lattice step of the simulation, degrees
    workers : local processes (1: this process, one record after the other)
    limit : only the first ``limit`` records
    hand : Hand, preset or path; None (default): the hand fitted to the annotations' MANO hand
        (:func:`grav_design.grasp.ycb_affordance.mano_hand`); another hand retargets every grasp
    progress : callable(done, total) over the records this run computes
    scheduler : Dask scheduler address or ``distributed.Client`` (runs there instead)
    frame : frame of the PLY files: ``object`` (default), ``unity`` or ``y_up`` (see
        :func:`grav_design.io.export.export_grav`); the GraV files stay in the object frame
    joint_model : "anatomical" or "independent" (None: the hand spec's), docs/hand.md

    Returns
    -------
    dict — ``summary`` (counts per status, computed/reused, seconds, workers), ``rows`` and
    ``manifest``. The folder holds per record ``<stem>.grav.npz``, ``.ply``, ``.grasp.json``
    (or ``<stem>.failed.json``), the dataset's ``manifest.csv`` / ``manifest.json`` and the
    batch's ``batch.csv``.
    """
    t0 = time.perf_counter()
    if not (0 < float(step_deg) <= 45):
        raise GravError(f"--step must be in (0, 45] degrees, got {step_deg}.")
    if workers < 1:
        raise GravError(f"--workers must be at least 1, got {workers}.")
    if limit is not None and limit < 0:
        raise GravError(f"--limit must be >= 0, got {limit}.")
    if frame not in FRAMES:
        raise GravError(f"--frame must be one of {', '.join(FRAMES)}, got {frame!r}.")
    if scheduler is not None:  # before the output folder is made
        check_scheduler_address(scheduler, 30.0)
    records = read_records(data_dir)
    # default: our hand with the annotations' MANO segment lengths (no retargeting)
    hand = mano_hand(data_dir) if hand is None else get_hand(hand)
    if limit is not None:
        records = records[:limit]
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise GravError(f"--out {out} is a file; give a folder.")
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    reused, used_workers = 0, workers
    if records:
        spec = _dataset_spec(data_dir, records, hand, step_deg, frame, joint_model)
        executor = "dask" if scheduler is not None else ("inline" if workers == 1 else "local")
        report = run_batch(
            spec,
            out,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            job_runner=ycb_affordance_job,
            progress=progress,
            manifest_name=BATCH_MANIFEST,
        )
        reused, used_workers = report.reused, report.workers
        for rec, brow in zip(records, report.rows):
            rows.append(_dataset_row(rec, brow, report.info.get(brow["job_id"], {})))
    summary = _summary(rows, reused, t0, used_workers)
    _write_manifest(out, rows, summary)
    return {"summary": summary, "rows": rows, "manifest": str(out / MANIFEST_CSV)}


def _dataset_spec(
    data_dir: str | os.PathLike,
    records: list[AffordanceRecord],
    hand: Any,
    step_deg: float,
    frame: str = "object",
    joint_model: str | None = None,
) -> BatchSpec:
    """The batch spec of the dataset: one job per record, id ``<ycb_id>_<taxonomy>_<record:03d>``
    (records are passed as such, so that records repeating a ``file`` value stay apart)."""
    data = str(Path(data_dir).expanduser().resolve())
    jobs = [{"grasp": {"ycb_affordance": rec, "data": data}, "hand": hand, "id": _stem(rec)} for rec in records]
    extra = {"joint_model": joint_model} if joint_model is not None else {}
    return resolve_spec(
        {"jobs": jobs, "step_deg": float(step_deg), "frame": frame, **extra}, base_dir=".", source="ycb-affordance"
    )


def _dataset_row(rec: AffordanceRecord, brow: dict[str, Any], info: dict[str, Any]) -> dict[str, Any]:
    """The dataset's manifest row of one record from its batch row and its runner's info."""
    stem = brow["job_id"]
    row = _base_row(rec, stem)
    row.update({k: v for k, v in info.items() if k in row})
    row.update(
        status=brow["status"],
        reason=brow["error"],
        seconds=brow["seconds"],
        input_hash=brow["input_hash"],
        run=brow["run"],
    )
    if brow["status"] == "ok":
        row.update(points=int(brow["points"]), grav=f"{stem}.grav.npz", ply=f"{stem}.ply", grasp=f"{stem}.grasp.json")
    else:
        row["points"] = ""
    return row


def _write_manifest(out: Path, rows: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(DATASET_COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    atomic_write_text(out / MANIFEST_CSV, buf.getvalue())
    atomic_write_text(out / MANIFEST_JSON, json.dumps({"summary": summary, "rows": rows}, indent=1, default=str) + "\n")


def _summary(rows: list[dict[str, Any]], reused: int, t0: float, workers: int) -> dict[str, Any]:
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return {
        "records": len(rows),
        "counts": counts,
        "reused": reused,
        "computed": len(rows) - reused,
        "points": int(sum(int(r["points"] or 0) for r in rows)),
        "seconds": round(time.perf_counter() - t0, 2),
        "workers": workers,
    }
