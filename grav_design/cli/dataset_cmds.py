"""CLI commands ``dataset ...``: GraV datasets from annotated grasps (YCB-Affordance).

``grav-design dataset ycb-affordance --data DIR --out OUT [--step 5] [--workers N] [--limit N]``
imports every record of ``DIR/ycb_affordance/grasps.jsonl`` (docs/ycb-affordance.md),
simulates one GraV per record with a scan and writes, per record, ``<stem>.grav.npz``,
``<stem>.ply`` and ``<stem>.grasp.json`` plus ``manifest.csv`` / ``manifest.json``. A rerun
reuses every record whose `<stem>.row.json` (written last) carries the same input hash.

One record alone: ``grav-design grasp --ycb-affordance RECORD --data DIR --out grasp.json``
(the ``grasp`` command, over ``grav_design.grasp.ycb_affordance.load_ycb_affordance_record``).

The dataset loop lives here (not in ``grav_design.grasp``) because it simulates and exports,
which the grasp layer must not import; :func:`build_ycb_affordance_dataset` is its API.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable, Optional

import typer

#: Manifest columns (one row per record of the annotation file).
DATASET_COLUMNS: tuple[str, ...] = (
    "stem", "label", "record", "file", "object", "taxonomy", "taxonomy_name", "status", "reason",
    "free_fingers", "grasping_fingers", "points", "volume_cm3",
    "volume_cm3_thumb", "volume_cm3_index", "volume_cm3_middle", "volume_cm3_ring", "volume_cm3_little",
    "tip_gap_median_mm", "max_penetration_mm", "import_seconds", "simulate_seconds", "seconds",
    "grav", "ply", "grasp", "input_hash", "run",
)
MANIFEST_CSV = "manifest.csv"
MANIFEST_JSON = "manifest.json"
DATASET_VERSION = 1


# --- the dataset ----------------------------------------------------------------------------------------------
def _stem(rec) -> str:
    return f"{rec.label}_{rec.index:03d}"


def _input_hash(rec, hand, step_deg: float) -> str:
    from grav_design.grasp.ycb_affordance import DEFAULT_CALIBRATION, REFINEMENT_VERSION
    from grav_design.io.atomic import content_hash

    doc = {
        "file": rec.file, "pose": [round(float(v), 12) for v in rec.mano_pose],
        "trans": [round(float(v), 12) for v in rec.mano_trans], "hand": hand.to_json(), "step_deg": float(step_deg),
        "calibration": DEFAULT_CALIBRATION.to_dict(), "refinement": REFINEMENT_VERSION, "version": DATASET_VERSION,
    }
    return content_hash(json.dumps(doc, sort_keys=True))


def _base_row(rec, stem: str) -> dict[str, Any]:
    row = {c: "" for c in DATASET_COLUMNS}
    row.update(stem=stem, label=rec.label, record=rec.index, file=rec.file, object=rec.ycb_id, taxonomy=rec.taxonomy,
               taxonomy_name=rec.taxonomy_name)
    return row


def _reuse(out: Path, rec, hand, step_deg: float) -> dict[str, Any] | None:
    """The stored row of a finished record: its ``<stem>.row.json`` (written last, after the
    GraV and the PLY) carries the same input hash and the files it names exist."""
    stem = _stem(rec)
    side = out / f"{stem}.row.json"
    if not side.is_file():
        return None
    try:
        row = json.loads(side.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(row, dict) or row.get("input_hash") != _input_hash(rec, hand, step_deg):
        return None
    for key in ("grav", "ply", "grasp"):
        name = row.get(key)
        if name and not ((out / name).is_file() and (out / name).stat().st_size > 0):
            return None
    row["run"] = "reused"
    return row


def _process_object(args) -> list[dict[str, Any]]:
    """Worker: import and simulate every record of one object (its scan and grids load once)."""
    data_dir, out_dir, indices, hand_json, step_deg = args
    import numpy as np

    from grav_design.errors import GravError
    from grav_design.grasp.ycb_affordance import MeshMissing, read_records, ycb_affordance_grasp
    from grav_design.hand import Hand
    from grav_design.hand.names import FINGERS
    from grav_design.io.export import export_grav
    from grav_design.simulate import simulate

    hand = Hand.from_json(hand_json)
    records = read_records(data_dir)
    out = Path(out_dir)
    rows = []
    for i in indices:
        rec = records[i]
        stem = _stem(rec)
        row = _base_row(rec, stem)
        row["run"] = "computed"
        t0 = time.perf_counter()
        try:
            grasp, m = ycb_affordance_grasp(hand, data_dir, rec)
            t1 = time.perf_counter()
            row.update(free_fingers=";".join(grasp.free_fingers), grasping_fingers=";".join(grasp.grasping_fingers),
                       tip_gap_median_mm=(round(float(np.median(np.abs(m["tip_gap_mm"]))), 4) if m["tip_gap_mm"] else ""),
                       max_penetration_mm=m["max_penetration_mm"], import_seconds=round(t1 - t0, 3))
            if not grasp.free_fingers:
                row.update(status="skipped", reason="every finger touches the object in this grasp: no free finger to simulate.",
                           seconds=round(time.perf_counter() - t0, 3), input_hash=_input_hash(rec, hand, step_deg))
                _finish_record(out, stem, row)
                rows.append(row)
                continue
            grasp.save(out / f"{stem}.grasp.json")
            grav = simulate(grasp, step_deg=step_deg)
            t2 = time.perf_counter()
            vols = {f: (round(float(grav.volume_cm3(finger=f)), 4) if f in grav.fingers else "") for f in FINGERS}
            row.update(status="ok", points=int(grav.n_points), volume_cm3=round(float(grav.volume_cm3()), 4),
                       **{f"volume_cm3_{f}": v for f, v in vols.items()}, simulate_seconds=round(t2 - t1, 3),
                       grav=f"{stem}.grav.npz", ply=f"{stem}.ply", grasp=f"{stem}.grasp.json",
                       input_hash=_input_hash(rec, hand, step_deg))
            row["seconds"] = round(time.perf_counter() - t0, 3)
            grav.metadata["label"] = rec.label
            grav.metadata["ycb_affordance"] = {k: row[k] for k in ("label", "record", "file", "object", "taxonomy",
                                                                    "taxonomy_name", "input_hash")}
            export_grav(grav, out / f"{stem}.ply")
            grav.save(out / f"{stem}.grav.npz")
            _finish_record(out, stem, row)  # last: marks the record done
        except MeshMissing as exc:
            row.update(status="skipped", reason=str(exc), seconds=round(time.perf_counter() - t0, 3))
        except GravError as exc:
            row.update(status="failed", reason=str(exc), seconds=round(time.perf_counter() - t0, 3))
        except Exception as exc:  # noqa: BLE001 - one broken record must not stop the dataset; it is recorded
            msg = " ".join(str(exc).split())[:300]
            row.update(status="failed", reason=f"internal error {type(exc).__name__}: {msg}", seconds=round(time.perf_counter() - t0, 3))
        rows.append(row)
    return rows


def _finish_record(out: Path, stem: str, row: dict[str, Any]) -> None:
    from grav_design.io.atomic import atomic_write_text

    stored = dict(row)
    stored["run"] = ""
    atomic_write_text(out / f"{stem}.row.json", json.dumps(stored, default=str) + "\n")


def _write_manifest(out: Path, rows: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    import csv
    import io

    from grav_design.io.atomic import atomic_write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(DATASET_COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    atomic_write_text(out / MANIFEST_CSV, buf.getvalue())
    atomic_write_text(out / MANIFEST_JSON, json.dumps({"summary": summary, "rows": rows}, indent=1, default=str) + "\n")


def build_ycb_affordance_dataset(data_dir, out_dir, step_deg: float = 5.0, workers: int = 1, limit: int | None = None,
                                 hand=None, progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """One GraV per YCB-Affordance record with a scan (resumable; see the module docstring).

    Parameters
    ----------
    data_dir : folder holding ``ycb_affordance/`` and ``ycb/`` (read in place)
    out_dir : output folder (created)
    step_deg : joint-lattice step of the simulation, degrees
    workers : processes (records are grouped by object so each scan loads once per worker)
    limit : only the first ``limit`` records
    hand : Hand, preset or path (default hand when None)
    progress : callable(done, total) over the records

    Returns
    -------
    dict — ``summary`` (counts per status, computed/reused, seconds, workers) and ``rows``.
    """
    from grav_design.errors import GravError
    from grav_design.grasp.ycb_affordance import read_records
    from grav_design.hand import get_hand

    t0 = time.perf_counter()
    if not (0 < float(step_deg) <= 45):
        raise GravError(f"--step must be in (0, 45] degrees, got {step_deg}.")
    if workers < 1:
        raise GravError(f"--workers must be at least 1, got {workers}.")
    if limit is not None and limit < 0:
        raise GravError(f"--limit must be >= 0, got {limit}.")
    hand = get_hand(hand)
    records = read_records(data_dir)
    if limit is not None:
        records = records[:limit]
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise GravError(f"--out {out} is a file; give a folder.")
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[int, dict[str, Any]] = {}
    todo: dict[str, list[int]] = {}
    for rec in records:
        row = _reuse(out, rec, hand, step_deg)
        if row is not None:
            rows[rec.index] = row
        else:
            todo.setdefault(rec.ycb_id, []).append(rec.index)
    reused = len(rows)
    total = len(records)
    done = [reused]

    def finish(batch_rows):
        for r in batch_rows:
            rows[int(r["record"])] = r
        done[0] += len(batch_rows)
        if progress:
            progress(done[0], total)
        ordered = [rows[r.index] for r in records if r.index in rows]
        _write_manifest(out, ordered, _summary(ordered, reused, t0, workers))

    if progress:
        progress(done[0], total)
    tasks = [(str(data_dir), str(out), idx, hand.to_json(), float(step_deg)) for idx in todo.values()]
    tasks.sort(key=lambda t: -len(t[2]))  # big objects first: better load balance
    if workers == 1 or len(tasks) <= 1:
        for t in tasks:
            finish(_process_object(t))
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futs = [pool.submit(_process_object, t) for t in tasks]
            for fut in as_completed(futs):
                finish(fut.result())
    ordered = [rows[r.index] for r in records]
    summary = _summary(ordered, reused, t0, workers)
    _write_manifest(out, ordered, summary)
    return {"summary": summary, "rows": ordered, "manifest": str(out / MANIFEST_CSV)}


def _summary(rows: list[dict[str, Any]], reused: int, t0: float, workers: int) -> dict[str, Any]:
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return {"records": len(rows), "counts": counts, "reused": reused, "computed": len(rows) - reused,
            "points": int(sum(int(r["points"] or 0) for r in rows)), "seconds": round(time.perf_counter() - t0, 2),
            "workers": workers}


def dataset_ycb_affordance_cmd(
    data: Path = typer.Option(..., "--data", help="Folder holding ycb_affordance/ (grasps.jsonl) and ycb/ (scans); read in place."),
    out: Path = typer.Option(..., "--out", help="Output folder: <stem>.grav.npz, .ply, .grasp.json per record, manifest.csv/json."),
    step: float = typer.Option(5.0, "--step", help="Joint-lattice step of the simulation, degrees."),
    workers: int = typer.Option(1, "--workers", help="Worker processes."),
    limit: Optional[int] = typer.Option(None, "--limit", help="Only the first N records."),
    hand: Optional[str] = typer.Option(None, "--hand", help="Hand preset or hand JSON (default: the default hand)."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary and the rows as JSON."),
) -> None:
    """One GraV per YCB-Affordance grasp with a scan; a rerun resumes where it stopped."""
    from grav_design.cli._common import print_json, progress_callback

    update, close = progress_callback("ycb-affordance")
    try:
        report = build_ycb_affordance_dataset(data, out, step_deg=step, workers=workers, limit=limit, hand=hand, progress=update)
    finally:
        close()
    if json_out:
        print_json(report)
        return
    s = report["summary"]
    typer.echo(f"{s['records']} records in {s['seconds']:.1f} s on {s['workers']} worker(s): "
               + ", ".join(f"{n} {k}" for k, n in sorted(s["counts"].items()))
               + f"; {s['computed']} computed, {s['reused']} reused; manifest: {report['manifest']}")
    reasons: dict[str, int] = {}
    for r in report["rows"]:
        if r["status"] in ("failed", "skipped"):
            key = r["reason"].split(":")[-1].strip() if r["reason"].startswith("skipped record") else r["reason"]
            reasons[key] = reasons.get(key, 0) + 1
    for text, n in sorted(reasons.items(), key=lambda kv: -kv[1])[:10]:
        typer.echo(f"  {n} x {text}")


def register(app: typer.Typer) -> None:
    """Add the ``dataset`` command group."""
    group = typer.Typer(help="GraV datasets from annotated grasps.", no_args_is_help=True)
    group.command("ycb-affordance")(dataset_ycb_affordance_cmd)
    app.add_typer(group, name="dataset")
