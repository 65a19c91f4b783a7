"""CLI: ``grav-design simulate`` — simulate the GraV of a grasp and write a ``.grav.npz`` file.

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from grav_design.errors import GravError
from grav_design.io.userfile import is_user_file


def _segments(finger: str):
    from grav_design.hand.names import SEGMENTS

    return SEGMENTS[finger]


def _split(text: Optional[str]) -> Optional[list[str]]:
    if text is None:
        return None
    return [t.strip() for t in text.split(",") if t.strip()]


def _bar_would_show() -> bool:
    """Whether rich's progress bar on stderr would be enabled (rich's ``Console.is_terminal``
    rules: ``TTY_COMPATIBLE``, ``FORCE_COLOR``, else ``isatty``), decided without importing rich."""
    import os
    import sys

    env = os.environ
    if env.get("TTY_COMPATIBLE", "") in ("0", "1") or "FORCE_COLOR" in env:
        return True  # rich decides from the variables (rich is imported)
    isatty = getattr(sys.stderr, "isatty", None)
    try:
        return bool(isatty is not None and isatty())
    except ValueError:
        return False


def _progress(description: str):
    """:func:`grav_design.cli._common.progress_callback`, or two no-ops when stderr is a pipe or a
    file (where that bar is disabled): a redirected run does not import rich's progress machinery."""
    if not _bar_would_show():
        return (lambda done, total: None), (lambda: None)
    from grav_design.cli._common import progress_callback

    return progress_callback(description)


def build_grasp(
    object_arg: Optional[str],
    grasp_arg: str,
    hand_arg: Optional[str],
    frame: Optional[str] = None,
    units: Optional[str] = None,
    rom_percentile: Optional[float] = None,
):
    """The grasp named on the command line: a template on an object, or a grasp JSON file.

    ``units`` (mm, cm, m) is the unit of a mesh file given as ``object_arg``; ``rom_percentile``
    (1-99) puts the hand's default RoM limits at that percentile (docs/hand.md).
    """
    from grav_design.hand import DEFAULT_PRESET, get_hand, with_rom_percentile

    hand = get_hand(hand_arg) if hand_arg else None
    if rom_percentile is not None and hand is None and not grasp_arg.lower().endswith(".json"):
        hand = get_hand(DEFAULT_PRESET)
    if rom_percentile is not None and hand is not None:
        hand = with_rom_percentile(hand, rom_percentile)
    gpath = Path(grasp_arg)
    is_file = grasp_arg.lower().endswith(".json") or is_user_file(gpath, "grasp")
    if not is_file:
        from grav_design.grasp.templates import get_template

        get_template(grasp_arg)  # an unknown template is said before the object is built
    obj = None
    if object_arg:
        from grav_design.objects import get_object

        obj = get_object(object_arg, units=units)
    if is_file:
        from grav_design.grasp import load_grasp

        if not is_user_file(gpath, "grasp file"):
            raise GravError(f"grasp file not found: {grasp_arg}.")
        if rom_percentile is not None and hand is None:  # the grasp file's own hand at that percentile
            hand = with_rom_percentile(load_grasp(gpath, obj=obj).hand, rom_percentile)
        return load_grasp(gpath, hand=hand, obj=obj)
    from grav_design.grasp import grasp_from_template

    if obj is None:
        raise GravError("--object is needed with a grasp template (or give a grasp .json file).")
    return grasp_from_template(hand if hand is not None else get_hand(DEFAULT_PRESET), obj, grasp_arg, frame=frame)


def simulate_cmd(
    object: Optional[str] = typer.Option(
        None, "--object", help="Built-in object name or mesh file (OBJ/STL/PLY/GLB/OFF)."
    ),
    grasp: Optional[str] = typer.Option(
        None, "--grasp", "-g", help="Grasp template name (e.g. medium_wrap) or a grasp .json file."
    ),
    free_hand: bool = typer.Option(
        False,
        "--free-hand",
        help="No object: the free hand's workspace from its relaxed pose (hand frame; docs/hand.md).",
    ),
    hand: Optional[str] = typer.Option(
        None, "--hand", help="Hand preset name or hand .json file (default adult-male-50)."
    ),
    units: Optional[str] = typer.Option(
        None,
        "--object-units",
        "--units",
        help="Unit of a mesh file given as --object: mm, cm or m (default: metres, size-checked); "
        "--units is the older spelling.",
    ),
    frame: Optional[str] = typer.Option(
        None, "--frame", help="Grasp frame of the object for a template (default its first)."
    ),
    fingers: Optional[str] = typer.Option(
        None,
        "--fingers",
        help="Fingers to move, comma-separated (default the grasp's free fingers), or 'releasable': every finger the grip can spare (grav-design stability).",
    ),
    mass_g: Optional[float] = typer.Option(
        None,
        "--mass-g",
        help="With --fingers releasable: the object's mass, grams (default: a YCB scan's published mass, else volume x density).",
    ),
    step: float = typer.Option(5.0, "--step", help="Joint step in degrees (more than 0, at most 45)."),
    backend: str = typer.Option(
        "fast", "--backend", help="fast (SDF grids, default) or exact (FCL per configuration, slow)."
    ),
    blocker: Optional[List[str]] = typer.Option(
        None,
        "--blocker",
        help="Region blocker (repeatable), mm in the object frame: forbid:box:x0,y0,z0,x1,y1,z1, "
        "obstruct:sphere:x,y,z,r, forbid:capsule:x0,y0,z0,x1,y1,z1,r, obstruct:mesh:PATH, forbid:faces:GROUP[:margin], or a .json file.",
    ),
    elements: str = typer.Option(
        "centre", "--elements", help="Fingertip elements, comma-separated: centre, pad, nail."
    ),
    ignore_other_fingers: bool = typer.Option(
        False,
        "--ignore-other-fingers",
        help="Let the moving finger pass through the other fingers (as the paper does).",
    ),
    rom_tolerance: float = typer.Option(
        0.0, "--rom-tolerance", help="Widen every joint's range of motion by this many degrees."
    ),
    sdf_spacing: float = typer.Option(
        2.0, "--sdf-spacing", help="Node spacing of the fast backend's distance grid, mm (finer for thin parts)."
    ),
    max_configurations: int = typer.Option(
        20_000_000,
        "--max-configurations",
        help="Refuse a joint lattice larger than this over all moving fingers "
        "(estimated from the step before anything runs; 20 million is about 30 s and 3 GB).",
    ),
    joint_model: Optional[str] = typer.Option(
        None,
        "--joint-model",
        help="anatomical (DIP-PIP coupling, spread limits) or independent (the paper's); default the hand spec's (anatomical).",
    ),
    opposition: Optional[List[str]] = typer.Option(
        None,
        "--opposition",
        help="Pinch targets of a thumb-finger pair, e.g. thumb:index (repeatable; both digits free).",
    ),
    opposition_tolerance: float = typer.Option(
        1.0,
        "--opposition-tolerance",
        help="Fingertip surfaces closer than this meet pad to pad, mm (pinch targets).",
    ),
    rom_percentile: Optional[float] = typer.Option(
        None,
        "--rom-percentile",
        help="Design for this percentile of the range of motion (1-99; 50 = the means; docs/hand.md).",
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Output GraV file (.grav.npz)."),
    json_out: bool = typer.Option(False, "--json", help="Print a JSON summary of the result."),
) -> None:
    """Simulate the Grasp Interaction Volume of a grasp (flood fill over each free finger's joints)."""
    import warnings

    if not str(out).endswith(".npz"):
        raise GravError(f"--out must be a .grav.npz file (got {out}); export other formats with grav-design convert.")
    if step <= 0 or step > 45:
        raise GravError(f"the step must be more than 0° and at most 45°, got {step:g}°.")
    if max_configurations < 1:
        raise GravError(f"--max-configurations must be at least 1, got {max_configurations}.")
    if joint_model is not None and joint_model not in ("anatomical", "independent"):
        raise GravError(f"--joint-model must be anatomical or independent, got '{joint_model}'.")
    from grav_design.simulate import SimulationWarning, simulate
    from grav_design.simulate.core import finger_names

    if fingers is not None and fingers.strip().lower() != "releasable":
        finger_names(fingers)  # simulate's own check, before the object is built and the grasp made
    if mass_g is not None and (fingers or "").strip().lower() != "releasable":
        raise GravError("--mass-g is the mass for the stability check of --fingers releasable; add that or drop it.")

    g, fingers = _cli_grasp(free_hand, object, grasp, hand, frame, units, rom_percentile, fingers)
    update, close = _progress("simulating")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SimulationWarning)
            grav = simulate(
                g,
                fingers="releasable" if (fingers or "").strip().lower() == "releasable" else _split(fingers),
                step_deg=step,
                backend=backend,
                elements=_split(elements) or [],
                blockers=blocker or [],
                other_fingers_block=not ignore_other_fingers,
                rom_tolerance_deg=rom_tolerance,
                progress=update,
                sdf_spacing_mm=sdf_spacing,
                max_configurations=max_configurations,
                joint_model=joint_model,
                mass_g=mass_g,
                opposition=opposition or None,
                opposition_tolerance_mm=opposition_tolerance,
            )
    finally:
        close()
    for w in caught:
        if issubclass(w.category, SimulationWarning):
            typer.echo(f"warning: {w.message}", err=True)
    _print_result(grav, grav.save(out), json_out)


def _cli_grasp(free_hand: bool, object, grasp, hand, frame, units, rom_percentile, fingers):
    """The grasp to simulate (``--free-hand``: the free hand's relaxed pose, moving its free
    digits that have segments unless ``--fingers`` names them) and the fingers to move."""
    if free_hand:
        if object is not None or grasp is not None:
            raise GravError("--free-hand simulates the hand without an object: leave out --object and --grasp.")
        from grav_design.hand import get_hand, with_rom_percentile
        from grav_design.simulate.workspace import free_hand_grasp

        h = get_hand(hand)
        g = free_hand_grasp(h if rom_percentile is None else with_rom_percentile(h, rom_percentile))
        if fingers is None:
            fingers = ",".join(
                f for f, r in g.roles.items() if r == "free" and any(g.hand.present[(f, sg)] for sg in _segments(f))
            )
    elif grasp is None:
        raise GravError(
            "give --grasp (a template name or a grasp .json file), or --free-hand for the hand without an object."
        )
    else:
        g = build_grasp(object, grasp, hand, frame, units=units, rom_percentile=rom_percentile)
    return g, fingers


def _print_result(grav, path, json_out: bool) -> None:
    """The one-line summary of a written GraV (or, with ``--json``, its JSON summary)."""
    fingers_meta = grav.metadata["fingers"]
    vols = grav.volumes_cm3()
    if json_out:
        from grav_design.cli._common import print_json

        print_json(
            {
                "out": str(path),
                "points": len(grav),
                "step_deg": grav.metadata["step_deg"],
                "backend": grav.metadata["backend"],
                "joint_model": grav.metadata.get("joint_model"),
                "seconds": grav.metadata["seconds"],
                "fingers": [
                    {"finger": f, **v, "volume_cm3": round(vols.get(f, 0.0), 4)} for f, v in fingers_meta.items()
                ],
                "volume_cm3": round(vols["hand"], 4),
                "volume_method": grav.volume_method,
                "opposition": grav.metadata.get("opposition", {}),
                "warnings": grav.metadata["warnings"],
            }
        )
        return
    typer.echo(
        f"wrote {path}: {len(grav)} points, "
        + ", ".join(
            f"{f} {v['configurations_reachable']}/{v['configurations_evaluated']} configurations"
            for f, v in fingers_meta.items()
        )
        + "".join(f", {pair} {v['points']} pinch targets" for pair, v in grav.metadata.get("opposition", {}).items())
        + f", {grav.metadata['seconds']:.2f} s ({grav.metadata['backend']}, {grav.metadata['step_deg']:g}°); volume cm3 "
        + ", ".join(f"{f} {vols.get(f, 0.0):.1f}" for f in fingers_meta)
        + f"; hand {vols['hand']:.1f}."
    )


def register(app: typer.Typer) -> None:
    """Add ``simulate`` to the app."""
    app.command("simulate")(simulate_cmd)
