"""Build a GraV dataset over the YCB scans: every scan x every built-in grasp template.

Usage::

    python examples/batch_ycb.py PATH/TO/ycb --out ycb_gravs [--step 15] [--workers 2]
        [--limit N] [--grasps medium_wrap,palmar_pinch] [--scheduler tcp://host:8786]

The spec is ``examples/batch_ycb.yaml`` with ``objects`` replaced by ``PATH/TO/ycb/*.ply``.
Rerunning the same command resumes: finished jobs are reused, only missing or corrupt ones
run. Prints how many jobs succeeded, the time, and the failure reasons.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from grav_design.batch import resolve_spec, run_batch
from grav_design.batch.summary import failure_kinds, per_grasp, rerun_reasons
from grav_design.errors import GravError

HERE = Path(__file__).resolve().parent


def ycb_spec(ycb_dir: Path, step_deg: float | None = None, limit: int | None = None, grasps: list[str] | None = None):
    """The batch spec of the example, objects taken from ``ycb_dir``."""
    data = yaml.safe_load((HERE / "batch_ycb.yaml").read_text())
    scans = sorted(ycb_dir.glob("*.ply"))
    if not scans:
        raise GravError(f"no YCB scans (*.ply) in {ycb_dir}.")
    data["objects"] = [str(p) for p in scans[:limit]] if limit else [str(ycb_dir / "*.ply")]
    if step_deg is not None:
        data["step_deg"] = step_deg
    if grasps:
        data["grasps"] = grasps
    return resolve_spec(data, base_dir=HERE, source=str(HERE / "batch_ycb.yaml"))


def summarise(report) -> str:
    """Counts, time and failure reasons (by kind, and per template) as printable text."""
    lines = [
        f"{len(report.rows)} jobs in {report.seconds:.1f} s on {report.workers} {report.executor} worker(s): "
        + ", ".join(f"{n} {status}" for status, n in sorted(report.counts.items())),
        f"{report.computed} computed{rerun_reasons(report.rows)}, {report.reused} reused; manifest {report.manifest}",
        "failure reasons:",
    ]
    for text, n in failure_kinds(report.rows).most_common(10):
        lines.append(f"  {n:4d} x {text}")
    lines.append("ok jobs per template:")
    for grasp, (ok, total) in per_grasp(report.rows).items():
        lines.append(f"  {grasp:28s} {ok:4d} ok / {total}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ycb_dir", type=Path, help="folder with the YCB scans (*.ply)")
    ap.add_argument("--out", type=Path, default=Path("ycb_gravs"), help="output folder")
    ap.add_argument("--step", type=float, default=None, help="joint step in degrees (default: the spec's)")
    ap.add_argument("--workers", type=int, default=None, help="local processes (default: every core)")
    ap.add_argument("--limit", type=int, default=None, help="use only the first N scans")
    ap.add_argument("--grasps", default=None, help="comma-separated templates (default: all)")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address")
    args = ap.parse_args(argv)
    try:
        spec = ycb_spec(args.ycb_dir, args.step, args.limit, args.grasps.split(",") if args.grasps else None)
        from grav_design.cli._common import progress_callback

        update, close = progress_callback("YCB batch")
        try:
            report = run_batch(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=update)
        finally:
            close()
    except GravError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted; finished jobs are kept, run the same command again to resume.", file=sys.stderr)
        return 130
    print(summarise(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
