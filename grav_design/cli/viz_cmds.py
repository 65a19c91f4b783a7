"""CLI commands that make pictures: ``render`` (PNG), ``report`` (HTML), ``view`` (open3d window).

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from grav_design.errors import GravError


def _read(file: Path):
    from grav_design.cli.grav_cmds import read_grav

    if not file.exists():
        raise GravError(f"GraV file not found: {file}.")
    return read_grav(file)


def _cost_range(text: Optional[str]):
    from grav_design.cli.grav_cmds import _parse_range

    rng = _parse_range(text)
    if rng is not None and not rng[1] > rng[0]:
        raise GravError(f"--cost-range needs low < high in degrees, got {text!r}.")
    return rng


def _layers(layout: Optional[Path], analysis: Optional[Path], obj: Optional[str], no_object: bool, no_hand: bool):
    if layout is not None and not layout.is_file():
        raise GravError(f"layout file not found: {layout}.")
    if analysis is not None and not analysis.is_dir():
        raise GravError(f"the analysis folder {analysis} does not exist (give the folder 'grav-design analyze' wrote).")
    o = False if no_object else obj
    h = False if no_hand else None
    return layout, analysis, o, h


def render_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file."),
    out: Path = typer.Option(..., "--out", "-o", help="PNG file to write."),
    layout: Optional[Path] = typer.Option(
        None, "--layout", help="Layout JSON (widgets drawn as discs/bars with labels)."
    ),
    analysis: Optional[Path] = typer.Option(
        None, "--analysis", help="Analysis folder (motion boundaries, haptic patches)."
    ),
    obj: Optional[str] = typer.Option(
        None, "--object", help="Object name or mesh file (default: the one in the GraV)."
    ),
    view: str = typer.Option(
        "front",
        "--view",
        help="front, back, side, left, top, iso, auto (the view where no "
        "surface hides a widget and every finger shows best), or a camera as JSON text/file "
        "(azimuth_deg, elevation_deg, distance_mm, target_mm, eye_mm, up, fov_deg).",
    ),
    size: str = typer.Option("1200x900", "--size", help="Image size WIDTHxHEIGHT in pixels."),
    color_by: str = typer.Option("cost", "--color-by", help="cost (green low -> red high, degrees) or finger."),
    cost_range: Optional[str] = typer.Option(
        None, "--cost-range", help="Colour range in degrees, e.g. 0,90 (default 0..max)."
    ),
    no_object: bool = typer.Option(False, "--no-object", help="Do not draw the object."),
    no_hand: bool = typer.Option(False, "--no-hand", help="Do not draw the hand."),
    point_radius: Optional[float] = typer.Option(
        None, "--point-radius", help="Point disc radius in pixels (default about 2 at 1200x900)."
    ),
    title: Optional[str] = typer.Option(None, "--title", help="Title text instead of the automatic one."),
    supersample: int = typer.Option(
        1, "--supersample", help="1..4: draw k times larger and scale down (smooth edges, slower)."
    ),
    json_out: bool = typer.Option(
        False, "--json", help="Print the output path, camera, colour scale and widgets_visible / widgets_total as JSON."
    ),
) -> None:
    """Render a GraV (with object, hand, analysis and widgets) to a PNG, headless."""
    from grav_design.viz.png import parse_size, render

    grav = _read(file)
    lay, an, o, h = _layers(layout, analysis, obj, no_object, no_hand)

    if out.suffix.lower() != ".png":
        raise GravError(f"--out must name a .png file, got {out.name!r}.")
    parse_size(size)
    if point_radius is not None and not 0 <= point_radius <= 50:
        raise GravError(f"--point-radius must be between 0 and 50 pixels, got {point_radius}.")
    path = render(
        grav,
        obj=o,
        hand=h,
        layout=lay,
        analysis=an,
        view=view,
        size=size,
        color_by=color_by,
        out=out,
        cost_range_deg=_cost_range(cost_range),
        point_radius_px=point_radius,
        title=title,
        supersample=supersample,
    )
    if json_out:
        from PIL import Image

        from grav_design.cli._common import print_json
        from grav_design.viz.png import png_json, render_info

        with Image.open(path) as im:
            size_px = list(im.size)
        cam = png_json(path, "grav_design.camera")
        print_json({"out": str(path), "size": size_px, "camera": cam, **render_info(path)})
    else:
        from grav_design.viz.png import render_info

        info = render_info(path)
        hidden = info.get("widgets_hidden") or []
        extra = (
            f" ({len(hidden)} of {info['widgets_total']} widgets hidden behind a surface, drawn dashed: "
            f"{', '.join(hidden)}; try --view auto)"
            if hidden
            else ""
        )
        typer.echo(f"wrote {path}{extra}")


def report_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file."),
    out: Path = typer.Option(..., "--out", "-o", help="HTML file to write (one self-contained file)."),
    layout: Optional[Path] = typer.Option(None, "--layout", help="Layout JSON (widgets with hover details)."),
    analysis: Optional[Path] = typer.Option(None, "--analysis", help="Analysis folder (boundaries, patches, metrics)."),
    obj: Optional[str] = typer.Option(
        None, "--object", help="Object name or mesh file (default: the one in the GraV)."
    ),
    max_points: int = typer.Option(
        60000, "--max-points", help="Down-sample larger GraVs to this many points in the 3-D view."
    ),
    cost_range: Optional[str] = typer.Option(None, "--cost-range", help="Colour range in degrees, e.g. 0,90."),
    no_object: bool = typer.Option(False, "--no-object", help="Do not show the object."),
    no_hand: bool = typer.Option(False, "--no-hand", help="Do not show the hand."),
    title: Optional[str] = typer.Option(None, "--title", help="Page title instead of the automatic one."),
    json_out: bool = typer.Option(False, "--json", help="Print what the report holds as JSON."),
) -> None:
    """Write an interactive HTML report: rotatable scene, finger toggles, cost bands, widgets, metrics."""
    from grav_design.viz.htmlreport import build_report_html
    from grav_design.viz.scene import build_scene

    grav = _read(file)
    lay, an, o, h = _layers(layout, analysis, obj, no_object, no_hand)
    if out.suffix.lower() not in (".html", ".htm"):
        raise GravError(f"--out must name an .html file, got {out.name!r}.")
    if max_points < 1:
        raise GravError(f"--max-points must be at least 1, got {max_points}.")
    from grav_design.viz.handmesh import REPORT_VOXEL_MM
    from grav_design.viz.htmlreport import write_page

    scene = build_scene(grav, obj=o, hand=h, layout=lay, analysis=an, hand_sectors=8, hand_voxel_mm=REPORT_VOXEL_MM)
    text, info = build_report_html(scene, max_points=max_points, title=title, cost_range_deg=_cost_range(cost_range))
    write_page(out, text)
    if json_out:
        from grav_design.cli._common import print_json

        print_json({"out": str(out), "bytes": out.stat().st_size, **info})
    else:
        extra = f" ({info['points_shown']:,} of {info['points_total']:,} points shown)" if info["downsampled"] else ""
        typer.echo(f"wrote {out}{extra}")


def view_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file."),
    layout: Optional[Path] = typer.Option(None, "--layout", help="Layout JSON."),
    analysis: Optional[Path] = typer.Option(None, "--analysis", help="Analysis folder."),
    obj: Optional[str] = typer.Option(None, "--object", help="Object name or mesh file."),
    color_by: str = typer.Option("cost", "--color-by", help="cost or finger."),
) -> None:
    """Open the GraV in an open3d window (needs a display; otherwise use render or report)."""
    from grav_design.viz.viewer import NO_DISPLAY_MESSAGE, has_display, view

    if not has_display():
        raise GravError(NO_DISPLAY_MESSAGE)
    grav = _read(file)
    lay, an, o, _ = _layers(layout, analysis, obj, False, False)
    view(grav, obj=o, layout=lay, analysis=an, color_by=color_by)


def register(app: typer.Typer) -> None:
    """Add ``render``, ``report`` and ``view`` to the app."""
    app.command("render")(render_cmd)
    app.command("report")(report_cmd)
    app.command("view")(view_cmd)
