"""Make the pictures of docs/visualisation.md from real tool output (rerunnable).

    python docs/make_figures.py [--out docs/images] [--work build/figures] [--reuse]

Pipeline (the public API, the same as the CLI): the default hand holds the built-in knife
with the index-finger-extension grasp, ``simulate`` computes the GraV at 5 degrees (thumb and
index free), ``analyze`` writes the motion boundaries and haptic patches, ``optimize_layout``
places four widgets (next, back, recipe, video), and ``render`` draws the figures. The
intermediate files are written to ``--work`` (``--reuse`` reads them from a previous run
instead of recomputing, for quick re-renders); the interactive report is written there too
(``report.html``). Stages whose module is missing are
skipped with a message, so the script runs on a partial tree.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

WIDGETS = [
    {"name": "next", "kind": "button"},
    {"name": "back", "kind": "button"},
    {"name": "recipe", "kind": "slider"},
    {"name": "video", "kind": "toggle", "placement": "surface"},
]


def _grav(work: Path, force: bool):
    from grav_design.grav import load_grav

    path = work / "knife.grav.npz"
    if path.is_file() and not force:
        return load_grav(path)
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.objects import get_object
    from grav_design.simulate import simulate

    grasp = grasp_from_template(get_hand(), get_object("knife"), "index_finger_extension")
    grav = simulate(grasp, step_deg=5.0)
    grav.save(path)
    return grav


def _analysis(grav, work: Path, force: bool) -> Path | None:
    out = work / "analysis"
    if (out / "analysis.json").is_file() and not force:
        return out
    try:
        from grav_design.analysis.analyze import analyze
    except ImportError as exc:
        print(f"skipping the analysis figures: {exc}")
        return None
    analyze(grav).write(out, formats=("ply",))
    return out


def _layout(grav, work: Path, force: bool) -> Path | None:
    out = work / "layout.json"
    if out.is_file() and not force:
        return out
    try:
        from grav_design.layout.optimize import optimize_layout
    except ImportError as exc:
        print(f"skipping the layout figures: {exc}")
        return None
    layout = optimize_layout(grav, WIDGETS, time_limit_s=10)
    from grav_design.io.atomic import atomic_write_text

    atomic_write_text(out, json.dumps(layout.to_dict(), indent=2, default=float) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "images", help="folder for the PNGs")
    ap.add_argument("--work", type=Path, default=REPO / "build" / "figures", help="folder for intermediate files")
    ap.add_argument("--reuse", action="store_true", help="reuse the GraV, analysis and layout of a previous run")
    ap.add_argument("--size", default="800x600", help="image size WIDTHxHEIGHT, pixels")
    args = ap.parse_args(argv)
    args.work.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)

    from grav_design.viz import render, report

    t0 = time.perf_counter()
    force = not args.reuse
    grav = _grav(args.work, force)
    analysis = _analysis(grav, args.work, force)
    layout = _layout(grav, args.work, force)
    print(f"inputs ready in {time.perf_counter() - t0:.1f} s: {len(grav.points):,} GraV points")

    figures = [
        ("viz-front.png", dict(view="front")),
        ("viz-side.png", dict(view="side")),
        ("viz-top.png", dict(view="top")),
        ("viz-iso-fingers.png", dict(view="iso", color_by="finger")),
        ("viz-designer.png", dict(view={"azimuth_deg": -35, "elevation_deg": 20, "fov_deg": 30})),
    ]
    if analysis is not None:
        figures.append(("viz-analysis.png", dict(view="iso", analysis=analysis)))
    if layout is not None:
        figures.append(("viz-layout.png", dict(view="iso", layout=layout)))
    for name, kw in figures:
        t = time.perf_counter()
        render(grav, size=args.size, out=args.out / name, supersample=2, **kw)
        print(f"{name:24s} {time.perf_counter() - t:5.1f} s  {(args.out / name).stat().st_size / 1024:6.0f} KB")
    t = time.perf_counter()
    rep = report(grav, layout=layout, analysis=analysis, out=args.work / "report.html")
    print(f"{'report.html':24s} {time.perf_counter() - t:5.1f} s  {rep.stat().st_size / 1e6:6.1f} MB  ({rep})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
