"""Benchmark: GraV simulation of the knife power grip, default hand, all five fingers.

Prints, per finger and for the whole hand, at 5° and 2.5°: configurations evaluated and
reachable, points, seconds (wall and CPU) and configurations per second of the fast backend,
and the exact (FCL) backend's rate on the same grid. The exact backend is run on a random
subsample of the configurations the fast flood fill evaluated (``--exact-sample`` per finger,
valid and invalid alike) and its full-fill time is extrapolated from that rate; the table says
so. Peak memory: tracemalloc peak (numpy buffers included; from a second, untimed run, as
tracemalloc slows Python-level code), the peak RSS (VmHWM) of a fresh process per kernel and
step, and this process's max RSS.

    python bench/bench_simulate.py [--steps 5,2.5] [--exact-sample 600]

The kernel table runs the fast backend's per-configuration kernel (the reference) and the prefix
kernel (the default) on the whole hand in the same run, interleaved, at each step: best-of wall
and CPU seconds, configurations per second, the tracemalloc peak of an extra run, and whether
the GraVs are the same bit for bit (points, joint angles, costs).

The last table compares the two joint models (docs/hand.md "Joint models") on the same grasp in
the same run: whole hand at 5°, best of three CPU times each, interleaved.

The machine is shared, so wall time depends on the load (printed); CPU time is the one-core
compute figure (rates and the fast/exact ratio use CPU time). Numba compilation is done in a warm-up run and not counted.
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import math
import os
import resource
import subprocess
import sys
import time
import tracemalloc

import numpy as np

ARGS = None


def kernel_table(grasp, steps, repeat: int) -> None:
    """Per-configuration vs prefix kernel, whole hand, same run (interleaved, best of ``repeat``)."""
    from grav_design.hand import FINGERS
    from grav_design.simulate import simulate

    print(
        f"\n## fast kernels, whole hand (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores, "
        f"threads {numba_threads()})"
    )
    print(
        "| step° | kernel | evaluated | points | wall s (best) | CPU s (best) | cfg/s (wall) | vs reference (wall) "
        "| vs reference (CPU) | tracemalloc peak MB | peak RSS MB (fresh process, VmHWM) | same bit for bit |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for step in steps:
        best: dict[str, tuple[float, float]] = {}
        digest: dict[str, bytes] = {}
        evaluated = {}
        points = {}
        for _ in range(repeat):
            for kernel in ("configuration", "prefix"):
                c0, t0 = time.process_time(), time.perf_counter()
                g = simulate(grasp, fingers=FINGERS, step_deg=step, fast_kernel=kernel)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                w0, c0_ = best.get(kernel, (math.inf, math.inf))
                best[kernel] = (min(w0, wall), min(c0_, cpu))
                digest[kernel] = hashlib.sha256(
                    g.points.tobytes() + g.joint_angles.tobytes() + g.cost.tobytes()
                ).digest()
                evaluated[kernel] = sum(m["configurations_evaluated"] for m in g.metadata["fingers"].values())
                points[kernel] = len(g)
                del g
        peak = {}
        for kernel in ("configuration", "prefix"):
            tracemalloc.start()
            simulate(grasp, fingers=FINGERS, step_deg=step, fast_kernel=kernel)
            peak[kernel] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
        rss = {k: child_rss_mb(step, k) for k in ("configuration", "prefix")}
        HWM[step] = rss["prefix"]
        same = digest["configuration"] == digest["prefix"] and evaluated["configuration"] == evaluated["prefix"]
        ref_w, ref_c = best["configuration"]
        for kernel in ("configuration", "prefix"):
            w, c = best[kernel]
            print(
                f"| {step:g} | {kernel} | {evaluated[kernel]:,} | {points[kernel]:,} | {w:.3f} | {c:.3f} "
                f"| {evaluated[kernel] / w:,.0f} | {ref_w / w:.2f}x | {ref_c / c:.2f}x | {peak[kernel]:.0f} | {rss[kernel]:.0f} "
                f"| {'yes' if same else 'NO'} |"
            )
    print(
        "peak RSS: the VmHWM (/proc/self/status) of a fresh process that builds the grasp and runs one whole-hand "
        "simulation with that kernel (libraries, SDF grid and the finished GraV included; numba allocations too, "
        "which tracemalloc does not see)."
    )
    if 5.0 in HWM and len(HWM) > 1:
        for step, mb in HWM.items():
            if step != 5.0:
                print(
                    f"prefix kernel at {step:g}°: peak RSS {mb:.0f} MB, {mb - HWM[5.0]:.0f} MB above the 5° process "
                    f"({HWM[5.0]:.0f} MB, same libraries and grid). Old figure of this bench: 1143 MB vs 388 MB, which was "
                    "the child's ru_maxrss: Linux carries the parent's high-water mark over to the child across "
                    "fork/exec, so it measured this bench process, not the simulation."
                )
    print(
        "targets (prefix kernel, inside the library): whole hand at 5° <= 0.3 s, at 2.5° <= 3 s, peak memory at "
        "2.5° <= 600 MB, the same points bit for bit as the per-configuration kernel."
    )


def threads_table(grasp, steps, repeat: int) -> None:
    """One thread vs two (fingers side by side, large kernel calls cut in two; solvers/parallel.py),
    whole hand, prefix kernel, same run (interleaved, best of ``repeat`` wall), same GraV bit for bit."""
    from grav_design.hand import FINGERS
    from grav_design.simulate import simulate

    print(f"\n## threads, whole hand, prefix kernel (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)")
    print(
        "| step° | threads | evaluated | wall s (best) | CPU s (median) | cfg/s (wall) | cfg/s/core (CPU) "
        "| 2 threads vs 1 (wall) | load | same bit for bit |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for step in steps:
        wall: dict[int, list[float]] = {1: [], 2: []}
        cpu: dict[int, list[float]] = {1: [], 2: []}
        digest: dict[int, bytes] = {}
        evaluated = 0
        loads = []
        for _ in range(repeat):
            for n in (1, 2):
                loads.append(os.getloadavg()[0])
                c0, t0 = time.process_time(), time.perf_counter()
                g = simulate(grasp, fingers=FINGERS, step_deg=step, threads=n)
                wall[n].append(time.perf_counter() - t0)
                cpu[n].append(time.process_time() - c0)
                digest[n] = hashlib.sha256(g.points.tobytes() + g.joint_angles.tobytes() + g.cost.tobytes()).digest()
                evaluated = sum(m["configurations_evaluated"] for m in g.metadata["fingers"].values())
                del g
        same = digest[1] == digest[2]
        for n in (1, 2):
            w, c = min(wall[n]), sorted(cpu[n])[len(cpu[n]) // 2]
            print(
                f"| {step:g} | {n} | {evaluated:,} | {w:.3f} | {c:.3f} | {evaluated / w:,.0f} | {evaluated / c:,.0f} "
                f"| {min(wall[1]) / w:.2f}x | {min(loads):.1f}-{max(loads):.1f} | {'yes' if same else 'NO'} |"
            )
    print(
        "targets: whole hand at 5° <= 0.1 s wall on 2 cores, at 2.5° <= 1.5 s; the same points bit for bit as one "
        "thread. On a shared machine the wall ratio is bounded by the cores the other processes leave free."
    )


def breakdown_table(grasp, step: float) -> None:
    """Where a configuration's time goes (whole hand, prefix kernel, one thread), next to the limit.

    The fill is timed by wrapping its parts: the joint-model masks (``JointLimits.mask``), the
    prefix kernels (``prefix_todo``: the prefix bookkeeping; ``prefix_level`` / ``prefix_last``: FK
    steps and every geometric test), the exact settling of near contacts, and the rest (the flood
    fill's queue: expanding the frontier, sorting, key <-> node conversion, Python). The kernel's
    share of SDF / palm look-ups is the time of its ``prefix_last`` calls replayed with the grid and
    palm thresholds at -inf (no look-ups) subtracted from the same calls replayed as they were. The
    limit is one full FK plus ten trilinear look-ups per configuration, from the same kernels'
    own costs measured here (``chain_tips`` per configuration, ``sample_grid`` per point)."""
    import grav_design.simulate.core as core
    import solvers.fastcheck as fc
    from grav_design.hand import FINGERS
    from grav_design.simulate import simulate
    from grav_design.simulate.joints import JointLimits
    from solvers.sdf import sample_grid

    spent: dict[str, float] = {}
    last_calls: list[tuple] = []

    def timed(name, fn, record=False):
        def run(*args, **kwargs):
            t0 = time.process_time()
            out = fn(*args, **kwargs)
            spent[name] = spent.get(name, 0.0) + time.process_time() - t0
            if record:
                last_calls.append(args)  # read-only inputs; the tables only gain entries afterwards
            return out

        return run

    patches = [
        (JointLimits, "mask", timed("masks", JointLimits.mask)),
        (core.FingerProblem, "flood", timed("flood", core.FingerProblem.flood)),
        (core.FingerProblem, "_settle_near", timed("settle", core.FingerProblem._settle_near)),
        (fc, "prefix_todo", timed("todo", fc.prefix_todo)),
        (fc, "prefix_level", timed("level", fc.prefix_level)),
        (fc, "prefix_last", timed("last", fc.prefix_last, record=True)),
    ]
    saved = [(obj, name, getattr(obj, name)) for obj, name, _ in patches]
    for obj, name, fn in patches:
        setattr(obj, name, fn)
    try:
        simulate(grasp, fingers=FINGERS, step_deg=step, threads=1)  # warm (grid, tables), untimed
        spent.clear()
        last_calls.clear()
        t0 = time.process_time()
        g = simulate(grasp, fingers=FINGERS, step_deg=step, threads=1)
        total = time.process_time() - t0
    finally:
        for obj, name, fn in saved:
            setattr(obj, name, fn)
    meta = g.metadata["fingers"]
    evaluated = sum(m["configurations_evaluated"] for m in meta.values())
    fill = sum(m["cpu_seconds"] for m in meta.values())  # flood fill + points per finger
    # replay prefix_last with and without look-ups (the object, blocker and palm thresholds at -inf)
    names = list(inspect.signature(fc._prefix_last).parameters)
    cut_at = [names.index(n) for n in ("obj_thr", "blk_thr", "palm_thr")]
    on = off = 0.0
    for _ in range(3):  # interleaved, three rounds
        for args in last_calls:
            cut = list(args)
            for i in cut_at:
                cut[i] = np.full_like(cut[i], -np.inf)
            t0 = time.process_time()
            fc.prefix_last(*args)
            t1 = time.process_time()
            fc.prefix_last(*cut)
            on, off = on + t1 - t0, off + time.process_time() - t1
    lookups = max(0.0, on - off) / on * spent.get("last", 0.0) if on > 0 else 0.0
    # primitive costs: full FK of a 4-DOF chain, one trilinear look-up
    p = core.FingerProblem(core.Scene(grasp, [], 0.002, 0.0005), "index", math.radians(step))
    q = np.ascontiguousarray(p.angles(np.zeros((200_000, 4), np.int64)) + np.linspace(0, 0.5, 200_000)[:, None])
    fc.chain_tips(q[:10], *p._chain_args, p.S)
    fk = math.inf
    for _ in range(3):
        t0 = time.process_time()
        fc.chain_tips(q, *p._chain_args, p.S)
        fk = min(fk, (time.process_time() - t0) / len(q))
    grid = p.scene.object_grid
    pts = np.ascontiguousarray(grid.origin + np.random.default_rng(0).random((1_000_000, 3)) * 0.05)
    look = math.inf
    for _ in range(3):
        t0 = time.process_time()
        sample_grid(grid.values, grid.origin, grid.spacing, grid.band, pts)
        look = min(look, (time.process_time() - t0) / len(pts))
    limit = 1.0 / (fk + 10 * look)
    kernel = spent.get("level", 0.0) + spent.get("last", 0.0)
    parts = [
        ("joint-model masks", spent.get("masks", 0.0)),
        ("prefix bookkeeping (prefix_todo)", spent.get("todo", 0.0)),
        ("kernel: SDF / palm look-ups (est.)", lookups),
        ("kernel: FK, capsule pairs, rest", kernel - lookups),
        ("exact settling of near contacts", spent.get("settle", 0.0)),
    ]
    known = sum(t for _, t in parts)
    parts.append(("flood-fill queue: frontier, sorting, keys <-> nodes, Python", max(0.0, spent["flood"] - known)))
    parts.append(("points, costs and joint angles of the GraV", max(0.0, fill - spent["flood"])))
    print(
        f"\n## where a configuration's time goes: whole hand at {step:g}°, prefix kernel, 1 thread "
        f"(load average {os.getloadavg()[0]:.2f}); {evaluated:,} configurations, {total:.3f} s CPU (process time)"
    )
    print("| part | s (CPU) | share | µs per configuration (CPU) |")
    print("|---|---|---|---|")
    for name, t in parts:
        print(f"| {name} | {t:.4f} | {t / fill * 100:.0f} % | {t / evaluated * 1e6:.2f} |")
    print(
        f"| total (fingers' fill + points) | {fill:.4f} | 100 % | {fill / evaluated * 1e6:.2f} |\n"
        f"limit on this machine: FK {fk * 1e9:.0f} ns + 10 look-ups x {look * 1e9:.0f} ns = "
        f"{(fk + 10 * look) * 1e9:.0f} ns per configuration = {limit:,.0f} configurations/s per core; "
        f"this run {evaluated / fill:,.0f}/s (CPU) = {limit / (evaluated / fill):.1f}x from it; "
        f"{ISSUE_LIMIT / (evaluated / fill):.0f}x from issue 29's estimate of the limit ({ISSUE_LIMIT:.0e}/s per core).\n"
        "target (issue 29): >= 1.2 M configurations/s per core (CPU), whole fill plus points."
    )


#: issue 29's estimate of the limit: FK plus about ten distance look-ups per configuration,
#: from the primitive costs of ../shared/docs/measurements.md (the table above measures its own)
ISSUE_LIMIT = 2e7

_CHILD = """
import resource, sys
from grav_design.grasp import grasp_from_template
from grav_design.hand import DEFAULT_PRESET, FINGERS, get_hand
from grav_design.objects import get_object
from grav_design.simulate import simulate
g = grasp_from_template(get_hand(DEFAULT_PRESET), get_object(sys.argv[3]), sys.argv[4])
simulate(g, fingers=FINGERS, step_deg=float(sys.argv[1]), fast_kernel=sys.argv[2])
print([int(l.split()[1]) / 1024 for l in open("/proc/self/status") if l.startswith("VmHWM")][0])
"""


HWM: dict[float, float] = {}


def child_rss_mb(step: float, kernel: str) -> float:
    """Peak RSS (MB, VmHWM) of a fresh process running one whole-hand simulation with ``kernel``.

    Not ``ru_maxrss``: Linux keeps the parent's high-water mark in the child's across fork/exec,
    so a child started from this (large) bench process would report the bench's own peak.
    """
    args = ARGS
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(step), kernel, args.object, args.template],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return float(out.strip().splitlines()[-1])


def numba_threads() -> int:
    from solvers.parallel import threads

    return threads()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="5,2.5", help="joint steps in degrees, comma-separated")
    ap.add_argument(
        "--exact-sample", type=int, default=600, help="exact checks per finger (subsample of the fast grid)"
    )
    ap.add_argument("--object", default="knife")
    ap.add_argument("--template", default="medium_wrap")
    ap.add_argument(
        "--repeat", type=int, default=2, help="timed runs per kernel and step in the kernel table (best kept)"
    )
    ap.add_argument("--kernels-only", action="store_true", help="print the threads and kernel tables only")
    ap.add_argument("--threads-only", action="store_true", help="print the threads table only")
    args = ap.parse_args()
    global ARGS
    ARGS = args

    from grav_design.grasp import grasp_from_template
    from grav_design.hand import DEFAULT_PRESET, FINGERS, get_hand
    from grav_design.objects import get_object
    from grav_design.simulate import FingerProblem, Scene, simulate

    hand = get_hand(DEFAULT_PRESET)
    obj = get_object(args.object)
    grasp = grasp_from_template(hand, obj, args.template)
    print(
        f"# knife power grip: object {obj.name} ({len(obj.mesh.faces)} faces), template {args.template}, "
        f"hand {hand.name}, fingers {', '.join(FINGERS)} (grasp's free fingers: {', '.join(grasp.free_fingers)})"
    )
    print(f"# load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")

    for kernel in ("configuration", "prefix"):  # warm-up: numba compile / cache load, SDF grid
        simulate(grasp, fingers=FINGERS, step_deg=15.0, fast_kernel=kernel)
        simulate(grasp, fingers=FINGERS, step_deg=10.0, fast_kernel=kernel)
    steps = [float(s) for s in args.steps.split(",")]
    breakdown_table(grasp, steps[0])
    threads_table(grasp, steps, max(3, args.repeat))
    if args.threads_only:
        return
    kernel_table(grasp, steps, args.repeat)
    if args.kernels_only:
        return

    rows = []
    for step in steps:
        c0, t0 = time.process_time(), time.perf_counter()
        grav = simulate(grasp, fingers=FINGERS, step_deg=step)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        meta = grav.metadata["fingers"]
        n_points = len(grav)
        del grav
        # peak memory in a second run: tracemalloc slows Python-level code, so it is kept out of the timed one
        tracemalloc.start()
        simulate(grasp, fingers=FINGERS, step_deg=step)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()

        # exact backend on a subsample of the same grid
        scene = Scene(grasp, [], 0.002, 0.0005)
        rng = np.random.default_rng(0)
        exact_rate = {}
        agree = {}
        for f in FINGERS:
            p = FingerProblem(scene, f, math.radians(step))
            res = p.flood("fast")
            nodes = np.vstack([res.valid, res.invalid])
            k = nodes[np.sort(rng.choice(len(nodes), min(args.exact_sample, len(nodes)), replace=False))]
            _ = p.exact_checker  # build the FCL objects outside the timing
            p.valid(k[:8], "exact")  # and warm its first call (lazy set-up) outside the timing too
            te = time.process_time()
            ex = p.valid(k, "exact")
            exact_rate[f] = len(k) / (time.process_time() - te)
            agree[f] = float(np.mean(ex == p.valid(k, "fast")))
        for f in FINGERS:
            m = meta[f]
            rate = m["configurations_evaluated"] / m["cpu_seconds"]
            rows.append(
                (
                    step,
                    f,
                    m["configurations_evaluated"],
                    m["configurations_reachable"],
                    m["points"],
                    m["seconds"],
                    m["cpu_seconds"],
                    rate,
                    exact_rate[f],
                    rate / exact_rate[f],
                    m["configurations_evaluated"] / exact_rate[f],
                    agree[f],
                    None,
                )
            )
        ev = sum(meta[f]["configurations_evaluated"] for f in FINGERS)
        total_exact_s = sum(meta[f]["configurations_evaluated"] / exact_rate[f] for f in FINGERS)
        rows.append(
            (
                step,
                "whole hand",
                ev,
                sum(meta[f]["configurations_reachable"] for f in FINGERS),
                n_points,
                wall,
                cpu,
                ev / cpu,
                ev / total_exact_s,
                (ev / cpu) / (ev / total_exact_s),
                total_exact_s,
                float(np.mean(list(agree.values()))),
                peak / 2**20,
            )
        )

    head = (
        "step°",
        "finger",
        "evaluated",
        "reachable",
        "points",
        "fast s (wall)",
        "fast s (CPU)",
        "fast cfg/s (CPU)",
        "exact cfg/s (CPU)*",
        "fast/exact",
        "exact s (CPU, est.)*",
        "agree*",
        "tracemalloc peak MB",
    )
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        cells = [
            f"{r[0]:g}",
            r[1],
            f"{r[2]:,}",
            f"{r[3]:,}",
            f"{r[4]:,}",
            f"{r[5]:.3f}",
            f"{r[6]:.3f}",
            f"{r[7]:,.0f}",
            f"{r[8]:,.0f}",
            f"{r[9]:.0f}x",
            f"{r[10]:.1f}",
            f"{r[11] * 100:.1f}%",
            "" if r[12] is None else f"{r[12]:.0f}",
        ]
        print("| " + " | ".join(cells) + " |")
    # the two joint models in the same run (interleaved, best of 3 CPU seconds each), whole hand at 5°
    print(
        "\n| joint model | evaluated | reachable | fast s (CPU, best of 3) | vs independent | CPU µs per evaluated configuration | vs independent |"
    )
    print("|---|---|---|---|---|---|---|")
    best = {}
    counts = {}
    for _ in range(3):
        for jm in ("independent", "anatomical"):
            c0 = time.process_time()
            g = simulate(grasp, fingers=FINGERS, step_deg=5.0, joint_model=jm)
            cpu = time.process_time() - c0
            best[jm] = min(best.get(jm, float("inf")), cpu)
            m = g.metadata["fingers"]
            counts[jm] = (
                sum(m[f]["configurations_evaluated"] for f in FINGERS),
                sum(m[f]["configurations_reachable"] for f in FINGERS),
            )
            del g
    per = {jm: best[jm] / counts[jm][0] * 1e6 for jm in best}
    for jm in ("independent", "anatomical"):
        print(
            f"| {jm} | {counts[jm][0]:,} | {counts[jm][1]:,} | {best[jm]:.3f} | {best[jm] / best['independent']:.2f}x "
            f"| {per[jm]:.2f} | {per[jm] / per['independent']:.2f}x |"
        )
    print(
        "target: the anatomical model's joint-space tests slow the whole-hand 5° GraV by at most 20 % (<= 1.20x); "
        "the per-configuration column charges the cheap masks against the smaller lattice they leave."
    )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"\n* exact backend timed on {args.exact_sample} random configurations per finger drawn from the fast grid "
        f"(valid and invalid); 'exact s (est.)' = evaluated / exact rate; 'agree' = same class on that sample."
    )
    print(f"peak resident memory of the process (max RSS): {rss:.0f} MB")
    print("targets: whole hand at 5° <= 1 s fast; fast >= 100x exact; peak memory <= 2 GB.")


if __name__ == "__main__":
    main()
