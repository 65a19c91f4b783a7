"""Benchmark issue 17 (co-movement, pinch targets) and the layout-size item of issue 12.

Rows
----
* ``pinch knife``: the opposition step (thumb:index pinch targets) of the knife's
  index-finger-extension grasp at 5 deg; target <= 1 s. The thumb and index pads of this
  grasp never come within the tolerance, so it finds no targets; the free-hand row shows a
  pair that meets.
* ``pinch free hand``: thumb:index and thumb:little in the free (flat) hand at 5 deg.
* ``layout knife``: the four workshop widgets (demo settings, 1000 candidates) with and
  without co-movement, warm (second call in the process); target: with co-movement proven
  optimal in <= 3 s.
* ``layout fork``: the same widgets on the fork's writing tripod (ring and little free), where
  the co-movement changes the layout.
* ``N widgets``: N 2 mm buttons on the synthetic GraV with a 4 s limit: a layout or a
  sentence, within the limit (issue 12: the model building used to be an O(W^2) loop outside
  it); 10,000 widgets are refused at once.

Run: ``python bench/bench_comovement.py [--quick]`` (quick: no fork, no 1000 widgets).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cvxpy  # noqa: E402,F401  (imported up front so the timings exclude its import)
import numpy as np  # noqa: E402


def _row(rows, what, seconds, cpu, result, target=""):
    rows.append((what, f"{seconds:.2f}", f"{cpu:.2f}", result, target))
    print(f"  {what}: {seconds:.2f} s wall, {cpu:.2f} s CPU, {result}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)

    from grav_design.demo import DEMO_WIDGETS, LAYOUT_SETTINGS
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.hand.names import FINGERS
    from grav_design.layout.optimize import LayoutInfeasible, optimize_layout
    from grav_design.layout.synthetic import synthetic_grav
    from grav_design.objects import get_object
    from grav_design.simulate import simulate

    hand = get_hand("adult-male-50")
    rows: list[tuple[str, str, str, str]] = []
    load0 = os.getloadavg()[0]

    knife = get_object("knife")
    g = grasp_from_template(hand, knife, "index_finger_extension", frame="handle")
    simulate(g, step_deg=20.0, elements=("pad",), opposition=["thumb:index"])  # warm the compiled kernels
    grav = simulate(g, step_deg=5.0, elements=("pad",), opposition=["thumb:index"])
    m = grav.metadata["opposition"]["thumb:index"]
    _row(
        rows,
        "pinch knife thumb:index 5 deg (opposition step)",
        m["seconds"],
        m["cpu_seconds"],
        f"{m['points']} targets, {m['pad_pairs_checked']} pad pairs within the tolerance",
        "<= 1 s",
    )

    free = SimpleNamespace(
        hand=hand,
        object=None,
        wrist_pose=np.eye(4),
        angles=np.zeros(21),
        free_fingers=tuple(FINGERS),
        roles={f: "free" for f in FINGERS},
        template=None,
    )
    for f in ("index", "little"):
        fg = simulate(free, fingers=["thumb", f], step_deg=5.0, elements=("pad",), opposition=[f"thumb:{f}"])
        m = fg.metadata["opposition"][f"thumb:{f}"]
        _row(
            rows,
            f"pinch free hand thumb:{f} 5 deg (opposition step)",
            m["seconds"],
            m["cpu_seconds"],
            f"{m['points']} targets, {m['pad_pairs_checked']} pad pairs within the tolerance, "
            f"{m['pad_pairs_touching']} touching",
            "",
        )

    kgrav = simulate(g, step_deg=5.0)
    settings = dict(LAYOUT_SETTINGS, time_limit_s=30.0)
    optimize_layout(kgrav, DEMO_WIDGETS, mesh=knife.mesh, **settings)  # warm
    for cm in ("none", "typical"):
        t0, c0 = time.perf_counter(), time.process_time()
        lay = optimize_layout(kgrav, DEMO_WIDGETS, mesh=knife.mesh, comovement=cm, **settings)
        _row(
            rows,
            f"layout knife 4 widgets, comovement {cm}",
            time.perf_counter() - t0,
            time.process_time() - c0,
            f"{'proven optimal' if lay.optimal else 'not proven'}, objective {lay.objective:.4f}",
            "<= 3 s" if cm == "typical" else "",
        )

    if not args.quick:
        fork = get_object("fork")
        fgr = grasp_from_template(hand, fork, "writing_tripod", frame="handle")
        fgrav = simulate(fgr, step_deg=5.0)
        pos = {}
        for cm in ("none", "typical"):
            t0, c0 = time.perf_counter(), time.process_time()
            lay = optimize_layout(fgrav, DEMO_WIDGETS, mesh=fork.mesh, comovement=cm, **settings)
            pos[cm] = [(w.name, w.finger, w.position_mm) for w in lay.widgets]
            _row(
                rows,
                f"layout fork 4 widgets, comovement {cm}",
                time.perf_counter() - t0,
                time.process_time() - c0,
                f"{'proven optimal' if lay.optimal else 'not proven'}, objective {lay.objective:.4f}",
                "",
            )
        rows.append(("fork layouts differ", "", "", str(pos["none"] != pos["typical"]), ""))

    sg = synthetic_grav()
    for n in (200,) if args.quick else (200, 1000):
        ws = [{"name": f"w{i}", "size_mm": 2} for i in range(n)]
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            lay = optimize_layout(sg, ws, min_spacing_mm=0.5, rest_clearance_mm=0, time_limit_s=4.0)
            res = f"placed {len(lay.widgets)}, {'proven optimal' if lay.optimal else 'not proven optimal'}"
        except LayoutInfeasible as exc:
            res = f"sentence ({exc.binding}): {str(exc)[:70]}..."
        _row(
            rows,
            f"{n} widgets, synthetic GraV, --time-limit 4",
            time.perf_counter() - t0,
            time.process_time() - c0,
            res,
            "<= 4 s",
        )
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        optimize_layout(sg, [{"name": f"w{i}"} for i in range(10_000)], time_limit_s=4.0)
        res = "placed (unexpected)"
    except LayoutInfeasible as exc:
        res = f"sentence ({exc.binding})"
    _row(rows, "10,000 widgets, --time-limit 4", time.perf_counter() - t0, time.process_time() - c0, res, "<= 4 s")

    w = max(len(r[0]) for r in rows)
    print(f"\nload average at start {load0:.2f}, at end {os.getloadavg()[0]:.2f} (2 cores, shared)")
    print(f"{'case':<{w}}  {'wall s':>7}  {'CPU s':>6}  {'target':>7}  result")
    for what, sec, cpu, res, target in rows:
        print(f"{what:<{w}}  {sec:>7}  {cpu:>6}  {target:>7}  {res}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
