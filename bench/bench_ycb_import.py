"""Benchmark: import every YCB-Affordance record by MANO joint positions and print the Targets.

    python bench/bench_ycb_import.py DIR [--workers N] [--sample N | --limit N] [--hand H]

DIR holds ycb_affordance/ and ycb/ (read in place). One run prints, over all records with a
scan (issue 11's Targets, docs/ycb-affordance.md):

* joint-position error of our 16 matched joints (wrist, finger MCP/PIP/DIP, thumb CMC/MCP/IP)
  vs the posed MANO joints, median / p95, before and after the closing step;
* share of records where every Feix-required digit touches (<= 5 mm: grasping) and where every
  one is within 3 mm, and the reasons of the rest;
* the deepest penetration of any hand part per record;
* the palm gap of the palm-opposition grasps beside the annotation's own;
* the annotation's own required-digit gaps (posed joint centre minus 8 mm), how often and how
  far the wrist moved, wall and CPU time, load.

Nothing per record is printed. Records are grouped by object so that each scan and its distance
grid load once per worker. The code uses only the Hand's public forward kinematics, so the same
command re-measures after a change of the hand model.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _object_job(args):
    data_dir, indices, hand = args
    from grav_design.grasp import ycb_affordance as Y

    t = time.process_time()
    recs = Y.read_records(data_dir)
    out = []
    for i in indices:
        try:
            _, m = Y.ycb_affordance_grasp(hand, data_dir, recs[i])
            out.append(("ok", m))
        except Y.MeshMissing as exc:
            out.append(("skipped", str(exc)))
        except Y.GravError as exc:
            out.append(("failed", str(exc)))
    return out, time.process_time() - t


def run(data, workers=2, records=None, hand=None):
    """Import ``records`` (AffordanceRecords) on ``workers`` processes: (results, wall s, CPU s)."""
    from grav_design.grasp import ycb_affordance as Y

    groups = by_object(records)
    tasks = [(data, v, hand) for v in groups]
    t0 = time.perf_counter()
    parts = pool_map(_object_job, tasks, workers)
    wall = time.perf_counter() - t0
    all_recs = Y.read_records(data)
    results = []
    for (_, idx, _), (rows, _) in zip(tasks, parts):
        for i, (status, payload) in zip(idx, rows):
            results.append(
                Y.ImportResult(
                    all_recs[i], status, None if status == "ok" else payload, None, payload if status == "ok" else None
                )
            )
    results.sort(key=lambda r: r.record.index)
    return results, wall, sum(p[1] for p in parts)


def select(data, sample=None, limit=None):
    """All records (first ``limit``), or ``sample`` records with a scan evenly spread over the file."""
    import numpy as np

    from grav_design.grasp import ycb_affordance as Y

    recs = Y.read_records(data)
    if sample:
        with_scan = [r for r in recs if Y.mesh_path(data, r.ycb_id).is_file()]
        idx = np.unique(np.linspace(0, len(with_scan) - 1, min(sample, len(with_scan))).round().astype(int))
        return [with_scan[i] for i in idx]
    return recs[:limit]


def table(s: dict, wall: float, cpu: float, workers: int) -> str:
    def d(x, keys=("median", "p95")):
        return " / ".join("-" if x.get(k) is None else f"{x[k]:.2f}" for k in keys)

    pct = lambda v: f"{100.0 * v:.1f} %"  # noqa: E731
    rows = [
        ("records: imported / skipped (no scan) / failed", f"{s['ok']} / {s['skipped']} / {s['failed']}"),
        ("records that pass the validity check (issue 24)", f"{s['valid']} ({pct(s['valid_share'])})"),
        ("failed checks, worst per record", ", ".join(f"{k} {n}" for k, n in s["failed_first"].items()) or "none"),
        (
            "failed checks, any (a record may fail several)",
            ", ".join(f"{k} {n}" for k, n in s["failed_any"].items()) or "none",
        ),
        ("per-record median joint error after, mm: median / p95", d(s["joint_error_record_median_mm"])),
        (
            "joint error before closing, mm: median / p95 / max (16 joints x records)",
            d(s["joint_error_before_mm"], ("median", "p95", "max")),
        ),
        ("joint error after closing, mm: median / p95 / max", d(s["joint_error_after_mm"], ("median", "p95", "max"))),
        ("records with every required digit grasping (<= 5 mm)", pct(s["all_required_grasping"])),
        ("records with every required digit within 3 mm", pct(s["all_required_within_3mm"])),
        ("required-digit gap, mm: median / p95 / max", d(s["required_gap_mm"], ("median", "p95", "max"))),
        (
            "required digits not touching (per digit)",
            ", ".join(f"{f} {n}" for f, n in sorted(s["unconfirmed_digits"].items())) or "none",
        ),
        (
            "reasons",
            "; ".join(f"{n} x {k}" for k, n in sorted(s["unconfirmed_reasons"].items(), key=lambda kv: -kv[1]))
            or "none",
        ),
        (
            "deepest penetration per record, mm: median / p95 / max",
            d(s["max_penetration_mm"], ("median", "p95", "max")),
        ),
        (f"palm gap, palm-opposition grasps ({s['palm_records']}), mm: median / p95 — ours", d(s["palm_gap_mm"])),
        ("  — the annotation's own (posed MANO joints)", d(s["annotation_palm_gap_mm"])),
        (
            "annotation: records with every required digit within 5 mm (joint centre - 8 mm)",
            pct(s["annotation_all_required_within_5mm"]),
        ),
        (
            "annotation: worst required digit, mm: median / p90",
            d(s["annotation_worst_required_gap_mm"], ("median", "p90")),
        ),
        ("records whose wrist moved", f"{s['wrist_moved_records']} of {s['ok']}"),
        ("  wrist translation, mm: median / p95 / max", d(s["wrist_moved_mm"], ("median", "p95", "max"))),
        ("  wrist rotation, deg: median / p95 / max", d(s["wrist_rotated_deg"], ("median", "p95", "max"))),
        (
            "largest joint-angle change per record, deg: median / p95 / max",
            d(s["max_angle_change_deg"], ("median", "p95", "max")),
        ),
        ("import time per record, s: median / p95", d(s["seconds_per_record"])),
        (f"wall time, s ({workers} worker(s))", f"{wall:.1f}"),
        ("CPU time of the workers, s", f"{cpu:.1f}"),
        ("load average at the end (1 min)", f"{os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else "-"),
    ]
    return "\n".join(["| quantity | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows])


def parser(doc: str) -> argparse.ArgumentParser:
    """The arguments the YCB benches share: DIR, --workers, --limit, --sample."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[1])
    ap.add_argument("data")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--limit", type=int, default=None, help="only the first N records of the file")
    ap.add_argument("--sample", type=int, default=None, help="N records with a scan, evenly spread")
    return ap


def by_object(records) -> list[list[int]]:
    """Record indices grouped by object, largest group first."""
    groups: dict[str, list[int]] = {}
    for r in records:
        groups.setdefault(r.ycb_id, []).append(r.index)
    return sorted(groups.values(), key=len, reverse=True)


def pool_map(fn, tasks, workers: int):
    """``[fn(t) for t in tasks]`` on ``workers`` spawned processes (in this one when 1)."""
    if workers > 1:
        import multiprocessing as mp

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            return list(pool.map(fn, tasks))
    return [fn(t) for t in tasks]


def main() -> int:
    ap = parser(__doc__)
    ap.add_argument("--hand", default=None, help="retarget to this hand (default: the MANO-sized hand)")
    a = ap.parse_args()
    from grav_design.grasp import ycb_affordance as Y

    results, wall, cpu = run(a.data, a.workers, select(a.data, a.sample, a.limit), a.hand)
    for r in results:
        if r.status == "failed":
            print(f"failed: {r.reason}", file=sys.stderr)
    print(table(Y.summarize(results), wall, cpu, a.workers))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
