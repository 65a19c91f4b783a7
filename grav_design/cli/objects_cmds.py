"""CLI commands ``grav-design objects list`` and ``grav-design objects show``.

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

from typing import Optional

import typer

from grav_design.cli._common import print_json

objects_app = typer.Typer(
    name="objects",
    help="Objects to hold: the built-in catalogue and mesh files (OBJ, STL, PLY, GLB, GLTF, OFF).",
    no_args_is_help=True,
    add_completion=False,
)


@objects_app.command("list")
def list_cmd(
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """List the built-in objects: name, size (mm), grasp frames, watertightness."""
    from grav_design.objects import list_builtin

    rows = list_builtin()
    if as_json:
        print_json(rows)
        return
    from rich.table import Table

    from grav_design.cli._tables import console as user_console
    from grav_design.cli._tables import fold

    table = Table(title="built-in objects (sizes in mm, x × y × z)")
    for col in ("name", "size_mm", "frames", "watertight", "description"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["name"],
            " × ".join(f"{v:.0f}" for v in r["size_mm"]),
            ", ".join(r["frames"]),
            "yes" if r["watertight"] else "no",
            r["description"],
        )
    user_console().print(fold(table))


@objects_app.command("show")
def show_cmd(
    name_or_path: str = typer.Argument(
        ..., metavar="NAME|PATH", help="Built-in name (e.g. knife, cylinder:radius_mm=20,height_mm=100) or mesh file."
    ),
    units: Optional[str] = typer.Option(
        None,
        "--object-units",
        "--units",
        help="Unit of a mesh file: mm, cm or m (default: metres, size-checked); --units is the older spelling.",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of text."),
) -> None:
    """Show one object: bounding box (mm), faces, watertightness, hash, grasp frames."""
    from grav_design.objects import get_object

    obj = get_object(name_or_path, units=units)
    info = obj.summary()
    if as_json:
        print_json(info)
        return
    from grav_design.cli._common import styled
    from grav_design.cli._tables import console as user_console

    con = user_console()
    fmt = lambda v: " ".join(f"{x:.1f}" for x in v)  # noqa: E731
    con.print(styled((info["name"], "bold"), f"  {info['description']}"))
    con.print(f"source        {info['source']} (read in {info['units_in']})")
    con.print(f"size_mm       {' × '.join(f'{v:.1f}' for v in info['size_mm'])}")
    con.print(f"bbox_mm       min {fmt(info['bbox_min_mm'])}   max {fmt(info['bbox_max_mm'])}")
    con.print(
        f"mesh          {info['vertices']} vertices, {info['faces']} faces, "
        f"{'watertight' if info['watertight'] else 'NOT watertight'}"
        + (f", {info['volume_cm3']:.1f} cm³" if info["volume_cm3"] is not None else "")
    )
    con.print(f"hash          {info['hash']}")
    if info["face_groups"]:
        con.print("face groups   " + ", ".join(f"{k} ({v} faces)" for k, v in info["face_groups"].items()))
    con.print("grasp frames  (object frame; origin in mm)" if info["frames"] else "grasp frames  none")
    for f in info["frames"]:
        con.print(
            styled(
                "  ",
                (f["name"], "bold"),
                f" ({f['kind']}): origin {fmt(f['origin_mm'])} mm, width {f['width_mm']:.1f} mm, "
                f"axis {' '.join(f'{x:+.3f}' for x in f['axis'])}, approach {' '.join(f'{x:+.3f}' for x in f['approach'])}",
            )
        )
        con.print(f"      templates {', '.join(f['templates'])}; {f['description']}")


def register(app: typer.Typer) -> None:
    """Add the ``objects`` sub-app (``list``, ``show``) to the main app."""
    app.add_typer(objects_app, name="objects")
