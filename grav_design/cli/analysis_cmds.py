"""CLI: ``grav-design analyze`` (boundaries, haptic patches, metrics) and ``grav-design compare``.

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import List, Optional

import typer

from grav_design.cli._tables import fold
from grav_design.errors import GravError, quote
from grav_design.io.userfile import is_user_file


def _bands(text: Optional[str]) -> Optional[tuple[float, float]]:
    if text is None:
        return None
    try:
        lo, hi = (float(p) for p in text.replace(":", ",").split(","))
    except ValueError:
        raise GravError(f"--bands must be two numbers of degrees like 30,60, got {quote(text)}.") from None
    if not all(math.isfinite(v) for v in (lo, hi)):
        raise GravError(f"--bands must be two finite numbers of degrees like 30,60, got {quote(text)}.")
    return lo, hi


def _formats(text: str) -> list[str]:
    return [t.strip().lower().lstrip(".") for t in text.split(",") if t.strip()]


def _console():
    """A rich console; wide enough for the tables when output goes to a file or pipe."""
    from grav_design.cli._tables import console

    return console()


def analyze_cmd(
    file: Path = typer.Argument(..., help="A .grav.npz file (from grav-design simulate)."),
    out: Path = typer.Option(..., "--out", "-o", help="Folder for the meshes and JSON files (created)."),
    json_out: bool = typer.Option(False, "--json", help="Print analysis.json to stdout."),
    tolerance_mm: float = typer.Option(
        1.5, "--tolerance-mm", help="Haptic touch tolerance beyond the element clearance, mm."
    ),
    free_hand: Optional[bool] = typer.Option(
        None,
        "--free-hand/--no-free-hand",
        help="Simulate the free hand (no object) for the object boundary (default: on for fast-backend GraVs, "
        "off for exact ones, whose free-hand run takes minutes).",
    ),
    free_hand_file: Optional[Path] = typer.Option(
        None, "--free-hand-file", help="A free-hand .grav.npz to use instead of simulating it."
    ),
    voxel_mm: float = typer.Option(2.0, "--voxel-mm", help="Voxel edge of the reach fields, mm."),
    closing_mm: Optional[float] = typer.Option(
        None,
        "--closing-mm",
        help="Extra closing of the reach fields, mm (default: none; the field is the GraV's volume).",
    ),
    bands: Optional[str] = typer.Option(
        None, "--bands", help="Cost band edges in degrees, 'LOW,HIGH' (default: terciles of the cost range)."
    ),
    blocker: Optional[List[str]] = typer.Option(
        None, "--blocker", help="Extra blocker kind:shape:values (mm), repeatable, e.g. forbid:faces:blade."
    ),
    object_arg: Optional[str] = typer.Option(
        None, "--object", help="The object (built-in name or mesh path) if the GraV's source moved."
    ),
    formats: str = typer.Option("ply,obj,glb", "--formats", help="Mesh formats, comma separated (ply, obj, glb)."),
    frame: str = typer.Option("object", "--frame", help="Frame of the exported meshes: object, unity or y_up."),
) -> None:
    """Boundaries (motion, object), opportunistic haptic patches and reach metrics of a GraV."""
    from grav_design.analysis.analyze import analyze, check_mesh_options
    from grav_design.cli._common import print_json, progress_callback
    from grav_design.cli.grav_cmds import _fmt as _num
    from grav_design.cli.grav_cmds import read_grav

    if not tolerance_mm >= 0:
        raise GravError(f"--tolerance-mm must be zero or positive, got {tolerance_mm:g}.")
    if not voxel_mm > 0:
        raise GravError(f"--voxel-mm must be positive, got {voxel_mm:g}.")
    check_mesh_options(_formats(formats), frame)  # before the analysis, which can take minutes
    grav = read_grav(file)
    obj = None
    if object_arg:
        from grav_design.objects import get_object

        # a moved mesh file is read in the unit the GraV was simulated in (e.g. a scan in mm)
        units = (grav.metadata.get("object") or {}).get("units") if is_user_file(object_arg, "object") else None
        obj = get_object(object_arg, units=units)
    fh = None
    if free_hand_file is not None:
        fh = read_grav(free_hand_file)
    elif free_hand or (free_hand is None and grav.metadata.get("backend", "fast") == "fast"):
        fh = True
    update, close = progress_callback("analysing")
    try:
        result = analyze(
            grav,
            obj,
            tolerance_mm=tolerance_mm,
            voxel_mm=voxel_mm,
            closing_mm=closing_mm,
            band_edges_deg=_bands(bands),
            free_hand=fh,
            blockers=blocker or (),
            progress=update,
        )
        summary = result.write(out, formats=_formats(formats), frame=frame)
    finally:
        close()
    if json_out:
        print_json(summary)
        return
    from rich.table import Table

    console = _console()
    table = Table(title=f"{file.name}: reach, boundaries and haptic patches (written to {out})")
    for col in ("finger", "pts", "vol cm3", "occ cm3", "p50 deg", "L/M/H", "motion cm2", "obj cm2", "haptic mm2"):
        table.add_column(col, justify="left" if col == "finger" else "right", no_wrap=True)
    motion = {r["finger"]: r for r in summary["boundaries"]["motion_boundary"]}
    objb = {r["finger"]: r for r in (summary["boundaries"]["object_boundary"] or [])}
    hap = {r["finger"]: r for r in ((summary["haptic_patches"] or {}).get("fingers") or [])}
    hap_total = sum(r["area_mm2"] for r in hap.values()) if hap else None
    for row in summary["metrics"]["fingers"] + [summary["metrics"]["hand"]]:
        f = row["finger"]
        share = row["cost_band_share"]
        table.add_row(
            f,
            str(row["points"]),
            _num(row["volume_cm3"]),
            _num(row["occupied_volume_cm3"]),
            _num(row["cost_percentiles_deg"]["p50"]),
            "/".join(f"{100 * share[b]:.0f}" if share[b] is not None else "-" for b in ("low", "medium", "high")),
            _num(motion.get(f, {}).get("area_cm2")),
            _num(objb.get(f, {}).get("area_cm2")),
            _num(hap.get(f, {}).get("area_mm2") if f != "hand" else hap_total),
        )
    console.print(fold(table))
    for pair, row in (summary.get("pinch_targets") or {}).items():
        console.print(
            f"pinch targets {pair}: {row['points']} points, {_num(row['volume_cm3'])} cm3 (occupied "
            f"{summary['metrics']['voxel_mm']:g} mm voxels), cheapest {_num(row['cost_min_deg'])} deg (both digits)"
        )
    if summary["boundaries"]["object_boundary_reason"]:
        console.print(f"object boundary: {summary['boundaries']['object_boundary_reason']}")
    console.print(
        f"vol cm3 = GraV volume (the image of the reachable joint region in {summary['metrics']['voxel_mm']:g} mm "
        "voxels, what the motion boundary encloses; as grav-design info); occ cm3 = voxels holding a raw point"
    )
    console.print(
        f"L/M/H: % of the volume in the cost bands low < {summary['metrics']['band_edges_deg'][0]:g} deg "
        f"<= medium < {summary['metrics']['band_edges_deg'][1]:g} deg <= high"
    )
    stab = summary.get("stability")
    if stab:
        st = Table(
            title=f"stability: {'holds' if stab['holds'] else 'does NOT hold'} (load factor {stab['load_factor']:.2f}), "
            f"quality {stab['quality']:.3f}; may leave together: {', '.join(stab['releasable']['exact']) or 'none'}"
        )
        for col in ("finger", "required", "quality without", "load factor without"):
            st.add_column(col, justify="left" if col in ("finger", "required") else "right", no_wrap=True)
        for r in stab["fingers"]:
            st.add_row(
                r["finger"],
                "yes" if r["required"] else "no",
                f"{r['quality_without']:.3f}",
                f"{r['load_factor_without']:.2f}",
            )
        console.print(st)
    elif summary.get("stability_reason"):
        console.print(f"stability: {summary['stability_reason']}", markup=False, highlight=False)


def compare_cmd(
    files: List[Path] = typer.Argument(..., help="Two or more .grav.npz files; the first is the reference."),
    json_out: bool = typer.Option(False, "--json", help="Print the comparison as JSON."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the comparison JSON here (atomic)."),
    png: bool = typer.Option(
        False, "--png", help="Also write a bar chart of per-finger volumes (PNG): at --png-out, else beside --out."
    ),
    png_out: Optional[Path] = typer.Option(None, "--png-out", help="Path of the chart (implies --png)."),
    voxel_mm: float = typer.Option(2.0, "--voxel-mm", help="Voxel edge of the reach fields, mm."),
    tolerance_mm: float = typer.Option(1.5, "--tolerance-mm", help="Haptic touch tolerance, mm."),
    no_haptics: bool = typer.Option(
        False, "--no-haptics", help="Skip the haptic-area deltas (no object meshes needed)."
    ),
    names: Optional[str] = typer.Option(None, "--names", help="Comma-separated labels for the GraVs."),
    render_dir: Optional[Path] = typer.Option(
        None,
        "--render-dir",
        help="Also render each GraV to DIR/<file stem>.png, "
        "all on one shared colour scale (view auto), for side-by-side reading.",
    ),
) -> None:
    """Compare GraVs (hand, grasp or object axis): volume and haptic-area deltas, Jaccard, cost shift."""
    from grav_design.analysis.analyze import object_for
    from grav_design.analysis.compare import compare, volume_chart
    from grav_design.cli._common import print_json
    from grav_design.cli.grav_cmds import _fmt as _num
    from grav_design.cli.grav_cmds import read_grav

    if len(files) < 2:
        raise GravError("compare needs at least two GraV files.")
    if out is not None:
        if out.suffix.lower() != ".json":
            raise GravError(f"--out must name a .json file, got {out.name!r}.")
        if any(Path(f).resolve() == out.resolve() for f in files):
            raise GravError(f"--out {out} is one of the GraVs being compared; write the comparison to its own file.")
    png = png or png_out is not None
    if png and png_out is None:
        if out is None:
            raise GravError(
                "--png needs a place for the chart: give --png-out FILE.png, or --out FILE.json to put it beside."
            )
        png_out = out.with_suffix(".png")
    if png_out is not None:  # checked before any work; the chart must never replace one of the inputs
        if png_out.suffix.lower() != ".png":
            raise GravError(f"--png-out must name a .png file, got {png_out.name!r}.")
        if any(Path(f).resolve() == png_out.resolve() for f in files):
            raise GravError(f"--png-out {png_out} is one of the GraVs being compared; give the chart its own file.")
    if render_dir is not None and render_dir.exists() and not render_dir.is_dir():
        raise GravError(f"--render-dir {render_dir} exists and is not a folder.")
    gravs = [read_grav(f) for f in files]
    labels = (
        [t.strip() for t in names.split(",")] if names else [f"{chr(65 + i)}: {f.name}" for i, f in enumerate(files)]
    )
    if len(labels) != len(files):
        raise GravError(f"--names gives {len(labels)} labels for {len(files)} files.")
    objects = None
    note = None
    if not no_haptics:
        try:
            objects = [object_for(g) for g in gravs]
        except GravError as exc:
            objects, note = None, f"haptic areas left out: {exc}"
        if objects is not None and any(o is None for o in objects):
            objects, note = None, "haptic areas left out: a GraV has no object."
    result = compare(gravs, objects=objects, names=labels, voxel_mm=voxel_mm, tolerance_mm=tolerance_mm)
    if note:
        result["notes"] = [note]
    if png_out is not None:
        volume_chart(result, png_out)
        result["png"] = str(png_out)
    if render_dir is not None:
        result["renders"] = _shared_scale_renders(files, gravs, labels, render_dir)
    if out is not None:
        from grav_design.io.atomic import atomic_write_text
        from grav_design.jsonable import json_default

        atomic_write_text(out, json.dumps(result, indent=2, default=json_default) + "\n")
    if json_out:
        print_json(result)
        return
    from rich.table import Table

    console = _console()
    for c in result["comparisons"]:
        table = Table(title=f"{c['a']}  vs  {c['b']}: {c['differs']}")
        for col in (
            "finger",
            "A cm3",
            "B cm3",
            "d cm3",
            "d %",
            "Jacc",
            "A-B cm3",
            "B-A cm3",
            "shift deg",
            "hapA mm2",
            "hapB mm2",
        ):
            table.add_column(col, justify="left" if col == "finger" else "right", no_wrap=True)
        for r in c["fingers"] + [c["hand"]]:
            table.add_row(
                r["finger"],
                _num(r["volume_a_cm3"]),
                _num(r["volume_b_cm3"]),
                _num(r["volume_delta_cm3"]),
                _num(r["volume_change_pct"], 0),
                _num(r["jaccard"], 3),
                _num(r["only_a_cm3"]),
                _num(r["only_b_cm3"]),
                _num(r["cost_shift_median_deg"]),
                _num(r["haptic_area_a_mm2"]),
                _num(r["haptic_area_b_mm2"]),
            )
        console.print(fold(table))
        for n in c["notes"]:
            console.print(f"note: {n}")
    for n in result.get("notes", []):
        console.print(f"note: {n}")
    console.print(
        f"cm3: GraV volumes (the image of the reachable joint region, {result['voxel_mm']:g} mm voxels; the same "
        "numbers as grav-design info and analyze); d % = change of B against A"
    )
    if out is not None:
        console.print(f"wrote {out}")
    if png_out is not None:
        console.print(f"chart written to {png_out}")
    for r in result.get("renders", []):
        console.print(
            f"picture written to {r['file']} (colour scale {r['cost_range_deg'][0]:g}-"
            f"{r['cost_range_deg'][1]:g} deg, shared; {r['widgets_visible']} of {r['widgets_total']} widgets visible)",
            markup=False,
            highlight=False,
        )


def _shared_scale_renders(files, gravs, labels, folder: Path) -> list[dict]:
    """One PNG per compared GraV, all on one colour scale; returns what each shows."""
    from grav_design.viz.colors import shared_cost_range
    from grav_design.viz.png import render, render_info

    folder.mkdir(parents=True, exist_ok=True)
    rng = shared_cost_range(gravs)
    note = f"scale {rng[0]:g}–{rng[1]:.0f}° shared by the {len(gravs)} compared pictures"
    out = []
    seen: set[str] = set()
    for f, g, label in zip(files, gravs, labels):
        stem = Path(f).name.removesuffix(".npz").removesuffix(".grav")
        while stem in seen:
            stem += "_"
        seen.add(stem)
        target = folder / f"{stem}.png"
        if any(Path(x).resolve() == target.resolve() for x in files):
            raise GravError(f"--render-dir would write {target} over one of the compared files.")
        render(g, view="auto", size=(1000, 750), out=target, cost_range_deg=rng, scale_note=note, title=label)
        info = render_info(target)
        out.append(
            {
                "file": str(target),
                "label": label,
                "cost_range_deg": info["cost_range_deg"],
                "view": info["view"],
                "widgets_visible": info["widgets_visible"],
                "widgets_total": info["widgets_total"],
            }
        )
    return out


def register(app: typer.Typer) -> None:
    """Add ``analyze`` and ``compare`` to the app."""
    app.command("analyze")(analyze_cmd)
    app.command("compare")(compare_cmd)
