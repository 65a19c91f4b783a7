"""CLI command ``batch``: many simulations from a YAML spec, resumable, local pool or Dask.

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Optional

import typer


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C so that every ``finally`` runs."""


def batch_cmd(
    spec: Path = typer.Argument(
        ...,
        help="Batch spec YAML (keys objects, grasps, hands or a jobs list; step_deg, backend, fingers, blockers, ...).",
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder: one .grav.npz per job and manifest.csv."),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Run on a Dask cluster, e.g. tcp://host:8786 (default: a local process pool)."
    ),
    workers: Optional[int] = typer.Option(None, "--workers", help="Local pool size (default: every core)."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run jobs again whose recorded status is failed."),
    dry_run: bool = typer.Option(False, "--dry-run", help="Check the spec and list the jobs without running them."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Run every object x grasp x hand job of SPEC (or its jobs list) into OUT; a rerun resumes where it stopped."""
    from grav_design.batch import load_spec, plan_jobs, run_batch
    from grav_design.cli._common import print_json, progress_callback

    bspec = load_spec(spec)
    if dry_run:
        jobs = plan_jobs(bspec)
        if json_out:
            print_json({"jobs": [j.describe() for j in jobs], "options": bspec.options})
        else:
            for j in jobs:
                typer.echo(j.job_id)
            if bspec.jobs is not None:
                typer.echo(f"{len(jobs)} jobs (the spec's job list)", err=True)
            else:
                typer.echo(
                    f"{len(jobs)} jobs ({len(bspec.objects)} objects x {len(bspec.grasps)} grasps x {len(bspec.hands)} hands)",
                    err=True,
                )
        return
    update, close = progress_callback("batch")
    seen = [0, 0]  # jobs done, jobs to do (for the sentence on a stop)

    def counted(done: int, total: int) -> None:
        seen[:] = [done, total]
        update(done, total)

    def terminate(signum, frame):  # SIGTERM as Ctrl-C: run_batch writes the manifest and drops the lock
        raise _Terminated

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        report = run_batch(
            bspec, out, scheduler=scheduler, workers=workers, retry_failed=retry_failed, progress=counted
        )
    except KeyboardInterrupt as exc:
        close()
        how = "SIGTERM" if isinstance(exc, _Terminated) else "Ctrl-C"
        typer.echo(
            f"stopped by {how} after {seen[0]} of {seen[1]} jobs; the folder is unlocked, "
            f"{out / 'manifest.csv'} lists every job, and the same command resumes the rest.",
            err=True,
        )
        raise typer.Exit(143 if how == "SIGTERM" else 130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
        close()
    if json_out:
        print_json(report.to_dict())
        return
    from rich.table import Table

    from grav_design.cli._tables import console as user_console
    from grav_design.cli._tables import fold

    console = user_console()
    table = Table(
        title=f"batch {spec.name}: {len(report.rows)} jobs in {report.seconds:.1f} s on {report.workers} {report.executor} worker(s)"
    )
    for col in ("status", "jobs", "points"):
        table.add_column(col, justify="left" if col == "status" else "right")
    for status in ("ok", "failed", "skipped", "pending"):
        rows = [r for r in report.rows if r["status"] == status]
        if rows:
            table.add_row(status, str(len(rows)), str(sum(int(r["points"] or 0) for r in rows)))
    console.print(fold(table))
    from grav_design.batch.summary import failure_lines, rerun_reasons

    why = rerun_reasons(report.rows)
    console.print(
        f"{report.computed} computed{why}, {report.reused} reused from earlier runs; manifest: {report.manifest}"
    )

    for line in failure_lines(report.rows):
        console.print(line, markup=False, highlight=False)


def register(app: typer.Typer) -> None:
    """Add ``batch`` to the app."""
    app.command("batch")(batch_cmd)
