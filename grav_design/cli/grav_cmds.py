"""CLI commands on GraV files: ``info``, ``convert``, ``scale``.

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from grav_design.cli.info_fast import _fmt, read_grav  # noqa: F401 - read_grav: other commands import it from here
from grav_design.errors import GravError, quote


def _parse_range(text: Optional[str]) -> Optional[tuple[float, float]]:
    if text is None:
        return None
    parts = text.replace(":", ",").split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise GravError(f"--cost-range must be two numbers in degrees like 0,90, got {quote(text)}.") from None
    if not all(math.isfinite(v) for v in (lo, hi)):
        raise GravError(f"--cost-range must be two finite numbers in degrees like 0,90, got {quote(text)}.")
    return lo, hi


def info_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Summarise a GraV file: points, step, backend, per-finger counts, cost range, volume."""
    from grav_design.cli.info_fast import show_info

    show_info(file, json_out)


def convert_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file."),
    to: Path = typer.Option(..., "--to", help="Output file: .csv, .ply, .obj or .glb (the suffix picks the format)."),
    frame: str = typer.Option("object", "--frame", help="object (default), unity (left-handed, Y up, metres) or y_up."),
    color_by: str = typer.Option(
        "cost", "--color-by", help="cost (green low -> red high), finger, weighted_deg or max_joint_deg."
    ),
    cost_range: Optional[str] = typer.Option(
        None, "--cost-range", help="Colour range in degrees 'lo,hi' (default 0,max cost)."
    ),
    splat_mm: Optional[float] = typer.Option(
        None, "--splat-mm", help="GLB only: draw each point as an octahedron of this radius in mm."
    ),
    object_out: Optional[Path] = typer.Option(
        None,
        "--object-out",
        help="Also export the GraV's object mesh (.ply, .obj or .glb) in the same frame, so both line up.",
    ),
) -> None:
    """Export a GraV to CSV, PLY (binary, for Unity/Pcx), OBJ or GLB."""
    from grav_design.io.export import export_grav, export_mesh

    if object_out is not None:  # check it before the GraV export, so a bad --object-out writes nothing
        if Path(object_out).suffix.lower() not in (".ply", ".obj", ".glb"):
            raise GravError(f"--object-out must end in .ply, .obj or .glb (got {object_out.name!r}).")
        if Path(object_out).resolve() == Path(to).resolve():
            raise GravError(f"--object-out and --to are the same file ({to}); give the object its own file.")
    grav = read_grav(file)
    obj = _object_of(grav) if object_out is not None else None
    out = export_grav(
        grav, to, frame=frame, color_by=color_by, cost_range_deg=_parse_range(cost_range), splat_mm=splat_mm
    )
    typer.echo(f"wrote {out} ({len(grav)} points, frame {frame})")
    if obj is not None and object_out is not None:  # obj is read only for --object-out
        mesh_out = export_mesh(
            obj.mesh, object_out, frame=frame, comments=[f"object {obj.name} hash {obj.content_hash}"]
        )
        typer.echo(f"wrote {mesh_out} (object {obj.name}, frame {frame})")


def _object_of(grav):
    """The GraspObject a GraV was simulated on, from its metadata (refused if missing or changed since)."""
    from grav_design.objects.reload import object_from_metadata  # lazy, as every CLI import: a fast --help

    obj = object_from_metadata(grav)
    if obj is None:
        raise GravError("this GraV records no object (a free-hand GraV), so --object-out has no mesh to write.")
    return obj


def scale_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file."),
    factor: float = typer.Option(
        ..., "--factor", help="Scale factor about the wrist (e.g. 1.1 for a 10% larger hand)."
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Output .grav.npz file."),
) -> None:
    """Scale a GraV about the wrist (explore other hand sizes); the factor is kept in the metadata."""
    if not str(out).endswith(".grav.npz"):
        raise GravError(f"the output of scale must be a .grav.npz file, got {out.name!r}.")
    grav = read_grav(file)
    scaled = grav.scale(factor)
    scaled.save(out)
    typer.echo(f"wrote {out} (scale {scaled.metadata.get('scale')})")


def register(app: typer.Typer) -> None:
    """Add ``info``, ``convert`` and ``scale`` to the app."""
    app.command("info")(info_cmd)
    app.command("convert")(convert_cmd)
    app.command("scale")(scale_cmd)
