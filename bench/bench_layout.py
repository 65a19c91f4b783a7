"""Benchmark the layout optimiser: widgets x candidates -> seconds, gap, objective, optimal.

The GraV is the synthetic, GraV-like cloud of ``grav_design.layout.synthetic`` (five planar
three-link fingers swept on a 2.5 degree joint lattice above a box, ~130k points; not a hand
simulation), so the benchmark runs without the simulation module. Candidates are thinned to
1k, 5k and 20k; the widget lists are deterministic mixes of buttons, toggles, dials and
one slider per ten widgets (index or middle), priorities 1-3, easy and guarded intents, and
one or two allowed fingers each.

Run: ``python bench/bench_layout.py [--quick] [--time-limit 10] [--many 200 --many-limit 4]``.
Target: 10 widgets x 5k candidates proven optimal in <= 2 s ("solve s"; "build s" is building
the candidates beforehand). Wall and CPU seconds are printed side by side with the load average
(a loaded machine stretches wall time, not CPU time). ``--many N`` also runs N 2 mm buttons
through :func:`optimize_layout` with ``--many-limit`` seconds: it must solve or stop with a
sentence within the limit plus ``DEADLINE_MARGIN_S`` (issue 12).

A second table (issue 29): identical widgets, 5 and 6 identical 12 mm thumb buttons (the
newcomer's case of a box GraV with 5 thumb buttons), with the twin-group branch-and-bound of
``solvers.placement_search`` on and off (off: the MILP with its twin order rows only), with the
time limit of the CLI (10 s; the solve gets about 7 s of it).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


import cvxpy  # noqa: E402,F401  (imported up front so the timings exclude its ~1 s import)

from grav_design.hand.names import FINGERS  # noqa: E402
from grav_design.layout.optimize import _build, _params  # noqa: E402
from grav_design.layout.synthetic import synthetic_grav  # noqa: E402
from grav_design.layout.widgets import coerce_widgets  # noqa: E402
from solvers.placement import PlacementProblem, solve_placement  # noqa: E402


def widget_list(n: int) -> list[dict]:
    """A deterministic widget mix of size ``n``."""
    kinds = ["button", "button", "toggle", "dial", "button"]
    out = []
    for i in range(n):
        kind = "slider" if i % 10 == 4 else kinds[i % len(kinds)]
        f1 = FINGERS[i % 5]
        f2 = FINGERS[(i + 1) % 5]
        w = {
            "name": f"w{i:02d}",
            "kind": kind,
            "priority": float(1 + (i * 7) % 3),
            "fingers": ["index", "middle"] if kind == "slider" else ([f1] if i % 3 == 0 else [f1, f2]),
            "intent": "guarded" if i % 4 == 3 else "easy",
        }
        if kind == "button":
            w["size_mm"] = 10.0 + (i % 3) * 2.0
        out.append(w)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only 4 and 10 widgets x 1k and 5k candidates")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per solve")
    ap.add_argument("--many", type=int, default=0, help="also run this many 2 mm buttons through optimize_layout")
    ap.add_argument("--many-limit", type=float, default=4.0, help="time_limit_s of the --many run")
    args = ap.parse_args(argv)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} cores")
    t = time.perf_counter()
    grav = synthetic_grav(step_deg=2.5)
    print(f"synthetic GraV: {len(grav)} points, 5 fingers, built in {time.perf_counter() - t:.1f} s")
    sizes_w = (4, 10) if args.quick else (4, 10, 20)
    sizes_c = (1000, 5000) if args.quick else (1000, 5000, 20000)
    rows = []
    for nc in sizes_c:
        for nw in sizes_w:
            ws = coerce_widgets(widget_list(nw))
            p = _params({"max_candidates": nc, "time_limit_s": args.time_limit})
            t = time.perf_counter()
            model = _build(grav, ws, p, None, None, None)
            t_build = time.perf_counter() - t
            prob = PlacementProblem(
                model.cands.positions, model.allowed, model.coef, model.min_dist, model.order, [w.name for w in ws]
            )
            c = time.process_time()
            res = solve_placement(prob, time_limit=args.time_limit)
            cpu = time.process_time() - c
            pairs = sum(len(a) for a in model.allowed)
            rows.append(
                (
                    nw,
                    len(model.cands),
                    pairs,
                    res.pairs_kept,
                    ("lazy " if res.lazy else "") + str(res.iterations),
                    t_build,
                    res.seconds,
                    cpu,
                    res.gap,
                    res.objective,
                    res.optimal,
                    res.method,
                )
            )
            print(".", end="", flush=True)
    print()
    head = (
        "widgets",
        "candidates",
        "pairs",
        "kept",
        "rounds",
        "build s",
        "solve s",
        "solve CPU s",
        "gap",
        "objective",
        "optimal",
        "from",
    )
    print(" | ".join(f"{h:>10}" for h in head))
    print("-" * (13 * len(head)))
    for r in rows:
        nw, nc, pairs, kept, it, tb, ts, tc, gap, obj, opt, meth = r
        print(
            " | ".join(
                f"{v:>10}"
                for v in (
                    nw,
                    nc,
                    pairs,
                    kept,
                    it,
                    f"{tb:.2f}",
                    f"{ts:.2f}",
                    f"{tc:.2f}",
                    "n/a" if gap is None else f"{gap:.2e}",
                    "n/a" if obj is None else f"{obj:.4f}",
                    str(opt),
                    meth,
                )
            )
        )
    print()
    print("identical widgets (12 mm thumb buttons), twin search on / off:")
    head2 = ("widgets", "candidates", "twin search", "solve s", "solve CPU s", "gap", "objective", "optimal", "from")
    print(" | ".join(f"{h:>11}" for h in head2))
    print("-" * (14 * len(head2)))
    for nb in (5, 6):
        ws = coerce_widgets([{"name": f"b{i}", "size_mm": 12, "fingers": ["thumb"]} for i in range(nb)])
        model = _build(grav, ws, _params({"time_limit_s": args.time_limit}), None, None, None)
        prob = model.problem([w.name for w in ws])
        for twins in (True, False):
            c = time.process_time()
            res = solve_placement(prob, time_limit=0.7 * args.time_limit, twin_search=twins)
            cpu = time.process_time() - c
            gap = "n/a" if res.gap is None else f"{res.gap:.2e}"
            obj = "n/a" if res.objective is None else f"{res.objective:.4f}"
            vals = (nb, len(prob.allowed[0]), "on" if twins else "off", f"{res.seconds:.2f}", f"{cpu:.2f}", gap, obj)
            print(" | ".join(f"{v:>11}" for v in (*vals, str(res.optimal), res.method)))
    if args.many:
        from grav_design.layout.optimize import DEADLINE_MARGIN_S, LayoutInfeasible, optimize_layout

        many = [{"name": f"w{i}", "size_mm": 2} for i in range(args.many)]
        t, c = time.perf_counter(), time.process_time()
        try:
            lay = optimize_layout(grav, many, min_spacing_mm=0.5, rest_clearance_mm=0, time_limit_s=args.many_limit)
            what = f"{len(lay.widgets)} placed, {lay.status}"
        except LayoutInfeasible as exc:
            what = f"stopped: {exc}"
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        ok = wall <= args.many_limit + DEADLINE_MARGIN_S
        print(
            f"{args.many} widgets, time_limit_s {args.many_limit:g}: wall {wall:.2f} s, CPU {cpu:.2f} s "
            f"({'within' if ok else 'OVER'} the limit + {DEADLINE_MARGIN_S:g} s); load "
            f"{os.getloadavg()[0]:.2f}; {what[:160]}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
