"""Benchmark: the joint fit alone on YCB-Affordance's posed MANO joints, fixed arch vs fitted arch.

    python bench/bench_grasp_fit.py DIR [--limit N]

DIR holds ycb_affordance/ and ycb/ (read in place). For the first N records of the file that
have a scan (default 40, the records of ``bench/bench_ycb_import.py DIR --limit 40``), the
MANO-sized hand (``mano_hand``) is fitted to the 21 posed MANO joints
(:func:`grav_design.grasp.fit.fit_positions`) with the hand's own palm arch and with
``fit_arch=True``, and the error of the 16 matched joints (wrist, finger MCP / PIP / DIP,
thumb CMC / MCP / IP; the fitted hand's own forward kinematics) is printed as median / p95 /
max over joints x records, with the fitted arch scales and the CPU time. No closing, no scan
geometry: this is the import's "after the fit" error (docs/hand.md "Palm arch").
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def measure(data: str, limit: int, fit_arch: bool) -> dict:
    """Joint errors (records, 16) mm, arch scales and CPU / wall seconds of one fit mode."""
    from grav_design.grasp import ycb_affordance as Y
    from grav_design.grasp.fit import fit_positions
    from grav_design.grasp.orders import to_hand_joints
    from grav_design.grasp.ycb_affordance_data import mano_hand, mesh_path, read_rest
    from grav_design.hand.names import JOINTS

    recs = Y.read_records(data)[:limit]
    rest, hand = read_rest(data), mano_hand(data)
    matched = np.array([JOINTS.index(j) for j in JOINTS if not j.endswith("_tip")])
    errs, scales = [], []
    t0, c0 = time.perf_counter(), time.process_time()
    for rec in recs:
        if not mesh_path(data, rec.ycb_id).is_file():
            continue
        P = Y.mano_points(rest, rec.mano_pose, rec.mano_trans)
        fit = fit_positions(hand, P, "mano", fit_arch=fit_arch)
        W = fit["wrist_pose"]
        pos = fit["hand"].fk(fit["angles"]) @ W[:3, :3].T + W[:3, 3]
        errs.append(np.linalg.norm(pos - to_hand_joints(P, "mano"), axis=1)[matched] * 1000.0)
        scales.append(fit["palm_arch_scale"])
    return {
        "errors": np.array(errs),
        "scales": np.array(scales),
        "cpu": time.process_time() - c0,
        "wall": time.perf_counter() - t0,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data", help="folder holding ycb_affordance/ and ycb/")
    ap.add_argument("--limit", type=int, default=40, help="the first N records of the file (default 40)")
    a = ap.parse_args(argv)
    if not (Path(a.data) / "ycb_affordance").is_dir():
        print(f"{a.data} has no ycb_affordance/ folder.", file=sys.stderr)
        return 2
    print("| fit | records | joint error median / p95 / max, mm | arch scale median / max (> 0.01) | CPU s | wall s |")
    print("|---|---|---|---|---|---|")
    for fit_arch in (False, True):
        m = measure(a.data, a.limit, fit_arch)
        E, s = m["errors"], m["scales"]
        if not len(E):
            print(f"none of the first {a.limit} records has a scan in {a.data}.", file=sys.stderr)
            return 2
        print(
            f"| {'fit_arch' if fit_arch else 'fixed arch'} | {len(E)} | {np.median(E):.2f} / "
            f"{np.percentile(E, 95):.2f} / {E.max():.2f} | {np.median(s):.3f} / {s.max():.3f} "
            f"({int((s > 0.01).sum())}) | {m['cpu']:.1f} | {m['wall']:.1f} |"
        )
    if hasattr(os, "getloadavg"):
        print(f"load average (1 min) at the end: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
