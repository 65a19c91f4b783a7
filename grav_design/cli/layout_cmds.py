"""CLI: ``grav-design layout``, place a widget list inside a GraV (see docs/layout.md).

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional

import typer

from grav_design.errors import GravError


def layout_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file (the GraV to place the widgets in)."),
    widgets: Path = typer.Option(..., "--widgets", "-w", help="Widget list, JSON or YAML (see docs/layout.md)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the layout JSON here (atomic)."),
    min_spacing: float = typer.Option(
        15.0, "--min-spacing", help="Gap between widget edges, mm (centre distance >= this + both radii)."
    ),
    rest_clearance: float = typer.Option(
        10.0, "--rest-clearance", help="Gap between a widget's edge and every rest fingertip, mm."
    ),
    time_limit: float = typer.Option(
        10.0,
        "--time-limit",
        help="Seconds for the whole layout (reading the files, building, solving); past it the best layout found is returned, marked not optimal.",
    ),
    max_candidates: int = typer.Option(
        5000, "--max-candidates", help="Candidate positions over all fingers (thinned from 2 mm voxels)."
    ),
    max_cost: Optional[float] = typer.Option(None, "--max-cost", help="Highest cost allowed for any widget, degrees."),
    comovement: Optional[str] = typer.Option(
        None,
        "--comovement",
        help="Finger co-movement kept clear of other widgets: typical, free-hand or none "
        "(default: the hand spec's, typical).",
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the layout JSON instead of the table."),
) -> None:
    """Place the widgets inside the GraV: MILP (HiGHS) on cost, spacing, rest clearance and order."""
    import math
    import time

    started = time.perf_counter()  # --time-limit counts from here: reading the files is inside it
    from grav_design.cli._common import print_json, progress_callback
    from grav_design.cli.grav_cmds import read_grav
    from grav_design.layout.optimize import optimize_layout
    from grav_design.layout.widgets import load_widgets

    if out is not None:
        for name, given in (("the GraV", file), ("the widget file", widgets)):
            if Path(out).resolve() == Path(given).resolve():
                raise GravError(f"--out {out} is {name}; write the layout to its own file.")
    ws = load_widgets(widgets)
    grav = read_grav(file)
    constraints: dict[str, Any] = {
        "min_spacing_mm": min_spacing,
        "rest_clearance_mm": rest_clearance,
        "time_limit_s": time_limit,
        "max_candidates": max_candidates,
    }
    if max_cost is not None:
        constraints["max_cost_deg"] = max_cost
    if comovement is not None:
        from grav_design.hand.comovement import PRESETS

        if comovement not in PRESETS:
            raise GravError(f"--comovement must be one of {', '.join(PRESETS)} (got '{comovement[:40]}').")
        constraints["comovement"] = comovement
    update, close = progress_callback("layout")
    try:
        deadline = started + time_limit if math.isfinite(time_limit) else None
        lay = optimize_layout(grav, ws, progress=update, deadline=deadline, **constraints)
    finally:
        close()
    if out is not None:
        lay.save(out)
    if json_out:
        print_json(lay.to_dict())
        return
    from grav_design.cli._tables import console as user_console
    from grav_design.cli._tables import fold

    console = user_console()
    console.print(fold(lay.summary_table()))
    for note in lay.notes:
        console.print(f"note: {note}")
    if out is not None:
        console.print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    """Add ``layout`` to the app."""
    app.command("layout")(layout_cmd)
