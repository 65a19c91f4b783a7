"""Benchmark: import every YCB-Affordance record (MANO rotations -> our hand -> refinement).

    python bench/bench_ycb_import.py DIR [--workers N] [--limit N]

DIR holds ycb_affordance/ and ycb/ (read in place). Prints a table of the wall and CPU time
(grouped by object so each scan and its distance grid load once per worker) and the aggregate
distributions of the targets (contact-fingertip gap, deepest penetration); nothing per record.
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
    data_dir, indices = args
    from grav_design.grasp import ycb_affordance as Y

    t = time.process_time()
    recs = Y.read_records(data_dir)
    out = []
    for i in indices:
        try:
            _, m = Y.ycb_affordance_grasp(None, data_dir, recs[i])
            out.append(("ok", m))
        except Y.MeshMissing as exc:
            out.append(("skipped", str(exc)))
        except Y.GravError as exc:
            out.append(("failed", str(exc)))
    return out, time.process_time() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("data")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--limit", type=int, default=None)
    a = ap.parse_args()
    from grav_design.grasp import ycb_affordance as Y

    recs = Y.read_records(a.data)[: a.limit]
    groups: dict[str, list[int]] = {}
    for r in recs:
        groups.setdefault(r.ycb_id, []).append(r.index)
    tasks = sorted(((a.data, v) for v in groups.values()), key=lambda t: -len(t[1]))
    t0 = time.perf_counter()
    if a.workers > 1:
        import multiprocessing as mp

        with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as pool:
            parts = list(pool.map(_object_job, tasks))
    else:
        parts = [_object_job(t) for t in tasks]
    wall = time.perf_counter() - t0
    cpu = sum(p[1] for p in parts)
    results = []
    for (_, idx), (rows, _) in zip(tasks, parts):
        for i, (status, payload) in zip(idx, rows):
            rec = Y.read_records(a.data)[i]
            results.append(Y.ImportResult(rec, status, None if status == "ok" else payload, None, payload if status == "ok" else None))
    s = Y.summarize(results)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"| quantity | value |\n|---|---|")
    print(f"| records (ok / skipped / failed) | {s['records']} ({s['ok']} / {s['skipped']} / {s['failed']}) |")
    print(f"| within targets | {s['within_targets']} of {s['ok']} ({100.0 * s['within_targets'] / max(s['ok'], 1):.1f} %) |")
    print(f"| contact fingertips | {s['contact_fingertips']} (per record p5/median/p95 {s['contact_fingertips_per_record']}) |")
    g, p = s["tip_gap_mm"], s["max_penetration_mm"]
    print(f"| contact-fingertip gap, mm (p5 / median / p95 / max) | {g['p5']} / {g['median']} / {g['p95']} / {g['max']} |")
    print(f"| deepest penetration per record, mm (median / p95 / max) | {p['median']} / {p['p95']} / {p['max']} |")
    print(f"| wall time, s ({a.workers} worker(s)) | {wall:.1f} |")
    print(f"| CPU time of the workers, s | {cpu:.1f} |")
    print(f"| load average at the end (1 min) | {load:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
