"""CLI commands ``dataset ...``: GraV datasets from annotated grasps (YCB-Affordance).

``grav-design dataset ycb-affordance --data DIR --out OUT [--step 5] [--workers N] [--limit N]
[--scheduler tcp://host:port]`` imports every record of ``DIR/ycb_affordance/grasps.jsonl``
(docs/ycb-affordance.md), simulates one GraV per record with a scan and writes, per record,
``<stem>.grav.npz``, ``<stem>.ply`` and ``<stem>.grasp.json`` plus ``manifest.csv`` /
``manifest.json``. It runs on the batch machinery (``grav_design.batch``): one job per record
in an explicit job list, so hashing, atomic writes, resume (a rerun reuses every record whose
GraV carries the same input hash and whose PLY and grasp exist), the local pool or Dask and
the failure records are the batch's; the batch's own manifest is ``batch.csv``.

One record alone: ``grav-design grasp --ycb-affordance RECORD --data DIR --out grasp.json``
(the ``grasp`` command, over ``grav_design.grasp.ycb_affordance.load_ycb_affordance_record``).

The dataset itself is library code: :func:`grav_design.batch.ycb_dataset.build_ycb_affordance_dataset`
(and its job runner); this module only parses the options and prints the summary.

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer


def dataset_ycb_affordance_cmd(
    data: Path = typer.Option(
        ..., "--data", help="Folder holding ycb_affordance/ (grasps.jsonl) and ycb/ (scans); read in place."
    ),
    out: Path = typer.Option(
        ..., "--out", "-o", help="Output folder: <stem>.grav.npz, .ply, .grasp.json per record, manifest.csv/json."
    ),
    step: float = typer.Option(5.0, "--step", help="Joint-lattice step of the simulation, degrees."),
    workers: int = typer.Option(1, "--workers", help="Worker processes."),
    limit: Optional[int] = typer.Option(None, "--limit", help="Only the first N records."),
    hand: Optional[str] = typer.Option(
        None,
        "--hand",
        help="Hand preset or hand JSON to retarget the grasps to (default: our hand with the annotations' MANO segment lengths).",
    ),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Run on a Dask cluster, e.g. tcp://host:8786 (default: --workers local processes)."
    ),
    frame: str = typer.Option(
        "object", "--frame", help="Frame of the PLY files: object (default), unity (left-handed, Y up, metres) or y_up."
    ),
    joint_model: Optional[str] = typer.Option(
        None, "--joint-model", help="anatomical or independent (default the hand spec's)."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print the summary and the rows as JSON."),
) -> None:
    """One GraV per YCB-Affordance grasp with a scan; a rerun resumes where it stopped."""
    from grav_design.batch.ycb_dataset import build_ycb_affordance_dataset  # lazy: the CLI starts without batch
    from grav_design.cli._common import print_json, progress_callback

    update, close = progress_callback("ycb-affordance")
    try:
        report = build_ycb_affordance_dataset(
            data,
            out,
            step_deg=step,
            workers=workers,
            limit=limit,
            hand=hand,
            progress=update,
            scheduler=scheduler,
            frame=frame,
            joint_model=joint_model,
        )
    finally:
        close()
    if json_out:
        print_json(report)
        return
    s = report["summary"]
    typer.echo(
        f"{s['records']} records in {s['seconds']:.1f} s on {s['workers']} worker(s): "
        + ", ".join(f"{n} {k}" for k, n in sorted(s["counts"].items()))
        + f"; {s['computed']} computed, {s['reused']} reused; manifest: {report['manifest']}"
    )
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
