"""Benchmark: the GraV volume's cost against the simulation that produced the GraV.

For each GraV (knife ``index_finger_extension``, pitcher ``medium_wrap``; default hand, the
grasp's free fingers, fast backend) and step, in ONE process: best-of-``--repeat`` CPU seconds
(``time.process_time``; the machine is shared, so wall time says more about the load than the
code) of the ``simulate()`` call and of the volume call (``image_volume.volumes_cm3`` on a
fresh copy of the GraV, so the GraV's cache is not hit), their ratio, and the volumes (whole
hand and per finger, cm³). With ``--profile`` the volume's stages are timed once more
(building the cells, rasterising, the union) and the rasteriser without the interior cells
(every face neighbour reachable), with the volume change that lever costs.

    python bench/bench_volume.py [--steps 10,5,2.5] [--repeat 3] [--profile]

Compilation is not counted: both calls run once before the timed runs.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from grav_design import image_volume as iv
from grav_design.grasp import grasp_from_template
from grav_design.hand import DEFAULT_PRESET, get_hand
from grav_design.names import FINGER_DOFS, FINGERS
from grav_design.objects import get_object
from grav_design.simulate import simulate
from solvers.volume import lattice_nodes

CASES = (("knife", "index_finger_extension"), ("pitcher", "medium_wrap"))
VOXEL_M = 0.002


def best_cpu(fn, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        c0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - c0)
    return best, out


def interior(grav, finger: str) -> np.ndarray:
    """(n,) bool per cell of ``finger_zonotopes`` (one element): every face neighbour on every
    unlocked axis reachable, so that (the map being open where its Jacobian has full rank) the
    cell's image lies inside its neighbours' images."""
    sl = FINGER_DOFS[finger]
    fm = (grav.finger == FINGERS.index(finger)) & (grav.element != iv._OPPOSITION)
    angles = np.ascontiguousarray(grav.joint_angles, np.float32)
    step = math.radians(grav.step_deg)
    out = []
    for e in np.unique(grav.element[fm]):  # the elements in the order of finger_zonotopes
        rows = np.flatnonzero(fm & (grav.element == e))
        ref = angles[rows[0], sl].astype(np.float64)
        k = lattice_nodes(angles, rows, sl.start, sl.stop - sl.start, ref, step)
        plus, minus = iv._neighbours(k)
        lo, hi = iv._range_steps(grav, finger, ref, step)
        unlocked = np.ones(k.shape[1], bool) if lo is None or hi is None else (hi - lo) > 1e-9
        out.append(np.all((plus[:, unlocked] >= 0) & (minus[:, unlocked] >= 0), axis=1))
    return np.concatenate(out) if out else np.zeros(0, bool)


def profile(grav) -> str:
    """CPU seconds of the volume's stages on one GraV (one run each), and of the rasteriser
    without the interior cells (a measured lever, not the library's: it moves the volume)."""
    t: dict[str, float] = {"cells": 0.0, "rasterise": 0.0, "rasterise without interior cells": 0.0}
    grids, skipped, n_int, n = [], [], 0, 0
    for f in grav.fingers:
        c0 = time.process_time()
        c, g, cost, box = iv.finger_zonotopes(grav, f)
        t["cells"] += time.process_time() - c0
        c0 = time.process_time()
        grids.append(iv.rasterise(c, g, cost, VOXEL_M, box))
        t["rasterise"] += time.process_time() - c0
        keep = ~interior(grav, f)
        n_int += int((~keep).sum())
        n += len(keep)
        c0 = time.process_time()
        skipped.append(iv.rasterise(c[keep], g[keep], cost[keep], VOXEL_M, box))
        t["rasterise without interior cells"] += time.process_time() - c0
    c0 = time.process_time()
    full = iv.union_count(grids)
    t["union"] = time.process_time() - c0
    change = 100 * (iv.union_count(skipped) / max(full, 1) - 1)
    return (
        ", ".join(f"{k} {v:.3f} s" for k, v in t.items())
        + f" (interior {n_int:,} of {n:,} cells, volume {change:+.2f} %)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="10,5,2.5")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    steps = [float(s) for s in args.steps.split(",")]
    hand = get_hand(DEFAULT_PRESET)
    print(
        f"# GraV volume vs simulate(), CPU s best of {args.repeat} (load average {os.getloadavg()[0]:.2f} "
        f"on {os.cpu_count()} cores, shared machine), voxel {VOXEL_M * 1000:g} mm"
    )
    print("| GraV | step° | simulate s | volume s | ratio | volume cm³ | per finger cm³ |")
    print("|---|---:|---:|---:|---:|---:|---|")
    notes = []
    for obj_name, template in CASES:
        grasp = grasp_from_template(hand, get_object(obj_name), template)
        simulate(grasp, step_deg=15.0)  # warm-up (kernels loaded)
        for step in steps:
            t_sim, grav = best_cpu(lambda s=step: simulate(grasp, step_deg=s), args.repeat)
            iv.volumes_cm3(grav, VOXEL_M)  # warm-up
            t_vol, (vols, _off) = best_cpu(lambda g=grav: iv.volumes_cm3(g, VOXEL_M), args.repeat)
            per = ", ".join(f"{f} {v:.1f}" for f, v in vols.items() if f != "hand")
            print(
                f"| {obj_name} `{template}` | {step:g} | {t_sim:.3f} | {t_vol:.3f} | {100 * t_vol / t_sim:.0f} % "
                f"| {vols['hand']:.1f} | {per} |"
            )
            if args.profile:
                notes.append(f"{obj_name} {step:g}°: {profile(grav)} ({len(grav):,} points)")
            del grav
    for n in notes:
        print(n)


if __name__ == "__main__":
    main()
