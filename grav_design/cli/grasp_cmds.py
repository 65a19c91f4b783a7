"""CLI commands ``grav-design grasp`` and ``grav-design templates list``.

``grasp`` builds one grasp from one source and writes ``grasp.json``:

* a template (``--template NAME``, or none: the object's frames suggest one) placed at a grasp
  frame (``--frame``) or at ``--wrist-pose pose.json``;
* tracked joint positions (``--joints joints.npy|.json --order mano|mediapipe|openxr``);
* joint angles (``--angles angles.json`` with ``--wrist-pose``);
* a YCB-Affordance record (``--ycb-affordance RECORD --data DIR``; the object is the
  record's scan, see ``grav_design.grasp.ycb_affordance``);
* another grasp held by another hand (``--like GRASP.json --hand H``: same wrist pose and
  joint angles, only what lost contact re-closed, see ``grav_design.grasp.auto.grasp_like``).

Each source is one function below (``_from_template``, ``_from_joints``, ``_from_angles``)
taking the resolved hand and object; a further source (e.g. a YCB-Affordance record) is one
more option plus one more such function.

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from grav_design.errors import GravError
from grav_design.io.userfile import user_path_exists

templates_app = typer.Typer(
    name="templates",
    help="Grasp templates of the Feix GRASP taxonomy (names, numbers, roles of the fingers).",
    no_args_is_help=True,
    add_completion=False,
)


def _load_joints(path: Path, order: str | None, units: str | None):
    """(positions, order, units) from a .npy array or a JSON file."""

    import numpy as np

    if not user_path_exists(path, "joint-position file"):
        raise GravError(f"joint-position file not found: {path}.")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        from grav_design.io.userfile import load_small_npy

        return load_small_npy(path, "joint-position file"), order, units
    if suffix == ".json":
        from grav_design.io.userfile import read_json

        data = read_json(path, "joint-position file")
        if isinstance(data, dict):
            unknown = sorted(set(data) - {"positions", "order", "units", "description"})
            if unknown:
                raise GravError(f"{path.name} has an unknown key '{unknown[0]}' (allowed: positions, order, units).")
            if "positions" not in data:
                raise GravError(f"{path.name} needs a 'positions' list of [x, y, z] points.")
            order = order or data.get("order")
            units = units or data.get("units")
            data = data["positions"]
        try:
            arr = np.asarray(data, dtype=float)
        except (TypeError, ValueError):
            raise GravError(f"the positions in {path.name} must be a list of [x, y, z] numbers.") from None
        return arr, order, units
    raise GravError(f"joint positions must be a .npy or .json file (got '{path.name}').")


def _roles(free: List[str], grasping: List[str]) -> dict[str, str] | None:
    from grav_design.hand.names import FINGERS

    roles: dict[str, str] = {}
    for names, role in ((free, "free"), (grasping, "grasping")):
        for item in names:
            for f in filter(None, (x.strip() for x in item.split(","))):
                if f not in FINGERS:
                    raise GravError(f"unknown finger '{f}' (use {', '.join(FINGERS)}).")
                roles[f] = role
    return roles or None


def _from_template(
    hand, obj, template, frame, pose, clearance_m, roles, back_off, allow_unreached, allow_invalid, mass_g
):
    from grav_design.grasp import grasp_from_template

    return grasp_from_template(
        hand,
        obj,
        template,
        frame=frame,
        wrist_pose=pose,
        clearance_m=clearance_m,
        roles=roles,
        back_off=back_off,
        require_all=not allow_unreached,
        allow_invalid=allow_invalid,
        mass_g=mass_g,
    )


def _vector_mm(text: str | None, flag: str):
    """Three comma-separated numbers (``X,Y,Z``) or None; one sentence when malformed."""
    if text is None:
        return None
    parts = [p.strip() for p in str(text).split(",")]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise GravError(f"{flag} needs three numbers X,Y,Z separated by commas (got '{text}').") from None
    if len(vals) != 3:
        raise GravError(f"{flag} needs three numbers X,Y,Z separated by commas (got {len(vals)}: '{text}').")
    return vals


def _search(hand, obj, template, frame, clearance_m, roles, controls, data, mass_g, allow_invalid, list_n):
    """The grasp search (grav_design.grasp.search): the best valid grasp, or the ``list_n`` best."""
    from grav_design.grasp.search import grasp_from_template, grasp_search, list_candidates

    if template is not None and list_n is None and all(v is None for v in controls.values()):
        # a named template: its own placement when valid, else the search (the same grasp as simulate --grasp T)
        return grasp_from_template(
            hand, obj, template, frame=frame, clearance_m=clearance_m, roles=roles, data_dir=data,
            mass_g=mass_g, allow_invalid=allow_invalid,
        )  # fmt: skip
    if list_n is not None:
        return list_candidates(
            hand, obj, template, n=list_n, frame=frame, clearance_m=clearance_m, roles=roles,
            data_dir=data, mass_g=mass_g, **controls,
        )  # fmt: skip
    return grasp_search(
        hand, obj, template, frame=frame, clearance_m=clearance_m, roles=roles, data_dir=data,
        mass_g=mass_g, allow_invalid=allow_invalid, **controls,
    )  # fmt: skip


def _print_list(rows: list[dict]) -> None:
    from rich.table import Table

    from grav_design.cli._tables import console as user_console
    from grav_design.cli._tables import fold

    t = Table(title="Best valid grasp candidates (score: palm on the object + grip quality + posture)")
    for col in ("rank", "template", "score", "load factor", "palm (mm)", "candidate", "s"):
        t.add_column(col, justify="right" if col in ("rank", "score", "load factor", "palm (mm)", "s") else "left")
    for r in rows:
        checks = (r.get("validity") or {}).get("checks") or {}
        lf = (checks.get("holds") or {}).get("value")
        palm = (checks.get("palm") or {}).get("value")
        t.add_row(
            str(r["rank"]),
            r["template"],
            f"{r['score']:.3f}",
            "-" if lf is None else f"{lf:.2f}",
            "-" if palm is None else f"{palm:.1f}",
            r["candidate"],
            f"{r['seconds']:.2f}",
        )
    user_console().print(fold(t))


def _from_joints(hand, obj, joints, order, units, fit_lengths, roles, back_off, allow_invalid, mass_g):
    from grav_design.grasp import grasp_from_positions

    positions, order, units = _load_joints(joints, order, units)
    if not order:
        raise GravError("--joints needs --order mano, mediapipe or openxr (or an 'order' key in the JSON file).")
    return grasp_from_positions(
        hand,
        obj,
        positions,
        order,
        fit_lengths=fit_lengths,
        units=units or "m",
        roles=roles,
        back_off=back_off,
        allow_invalid=allow_invalid,
        mass_g=mass_g,
    )


def _from_angles(hand, obj, angles_path, pose, roles, back_off, template, allow_invalid, mass_g):
    from grav_design.grasp import grasp_from_angles, load_angles

    if pose is None:
        raise GravError("--angles needs --wrist-pose pose.json (where the wrist is in the object frame).")
    return grasp_from_angles(
        hand,
        obj,
        load_angles(angles_path),
        pose,
        roles=roles,
        back_off=back_off,
        template=template,
        allow_invalid=allow_invalid,
        mass_g=mass_g,
    )


def _from_ycb_affordance(hand, record, data, allow_invalid, mass_g):
    from grav_design.grasp.ycb_affordance import load_ycb_affordance_record

    if data is None:
        raise GravError("--ycb-affordance needs --data DIR (the folder holding ycb_affordance/ and ycb/).")
    return load_ycb_affordance_record(data, record, hand=hand, allow_invalid=allow_invalid, mass_g=mass_g)


def _print_grasp(summary: dict, out: Path) -> None:
    from rich.table import Table

    from grav_design.cli._common import styled
    from grav_design.cli._tables import console as user_console
    from grav_design.cli._tables import fold

    console = user_console()
    pl = summary.get("placement") or {}
    where = pl.get("frame") or pl.get("source") or "given pose"
    console.print(
        styled(
            (summary["hand"], "bold"),
            " holding ",
            (summary["object"], "bold"),
            f": template {summary['template']}, placement {where}"
            + (f" ({pl['candidate']})" if pl.get("candidate") else ""),
        )
    )
    if pl.get("frame_description"):
        console.print(f"frame: {pl['frame_description']}", style="dim")
    t = Table(title="Fingers (distances to the object surface, mm)")
    for col in ("finger", "role", "contact (mm)", "penetration (mm)", "closest segment"):
        t.add_column(col, justify="right" if "mm" in col else "left")
    for f in summary["fingers"]:
        c = "-" if f["contact_mm"] is None else f"{f['contact_mm']:.2f}"
        p = "-" if f["penetration_mm"] is None else f"{f['penetration_mm']:.2f}"
        t.add_row(f["finger"], f["role"], c, p, f.get("segment") or "-")
    console.print(fold(t))
    if summary.get("fit_residual_mm"):
        res = summary["fit_residual_mm"]
        worst = max(res, key=res.get)
        console.print(f"fit residual: mean {sum(res.values()) / len(res):.2f} mm, worst {res[worst]:.2f} mm at {worst}")
    v = summary.get("validity")
    if v:
        vt = Table(title="Validity (each check: a number against its limit)")
        for col in ("check", "value", "limit", "ok", "detail"):
            vt.add_column(col, justify="right" if col in ("value", "limit") else "left")
        for name, c in v["checks"].items():
            vt.add_row(
                name,
                f"{c['value']:.2f} {c['unit']}",
                f"{c['limit']:g}",
                "yes" if c["ok"] else "NO",
                c.get("detail") or "",
            )
        console.print(fold(vt))
        mass = f"{v['mass_g']:.4g} g ({v['mass_source']})" if v.get("mass_g") is not None else "-"
        console.print(
            ("valid" if v["ok"] else "NOT valid: " + v["sentence"])
            + f"; load factor {v['load_factor']:.2f} (mass {mass}, mu {v['mu']:g}, at most {v['max_force_n']:g} N per contact)"
        )
    for n in summary.get("notes") or []:
        console.print(styled(("note", "yellow"), f": {n}"))
    console.print(f"wrote {out}")


def _check_sources(out, wrist_pose, joints, angles, hand, object, like, template, order, fit_lengths, units) -> None:
    """One sentence for flags that do not go together (or --out over an input file)."""
    for flag, given in (
        ("--wrist-pose", wrist_pose),
        ("--joints", joints),
        ("--angles", angles),
        ("--hand", hand),
        ("--object", object),
        ("--like", like),
    ):
        if given is not None and out is not None and Path(given).resolve() == Path(out).resolve():
            raise GravError(f"--out {out} is the {flag} file; write the grasp to its own file.")
    if joints is not None and angles is not None:
        raise GravError("give either --joints (tracked positions) or --angles (joint angles), not both.")
    if joints is not None and template is not None:
        raise GravError("--template places a template; it cannot be combined with --joints.")
    if joints is None and (order is not None or fit_lengths or units is not None):
        raise GravError(
            "--order, --joint-units (--units) and --fit-lengths only apply to --joints"
            + ("; the unit of a mesh file is --object-units." if units is not None else ".")
        )


def _make_hand(hand, rom_percentile, joint_model):
    """The hand of ``--hand`` with ``--rom-percentile`` and ``--joint-model`` applied."""
    from grav_design.hand import get_hand, with_joint_model, with_rom_percentile

    h = get_hand(hand)
    if rom_percentile is not None:
        h = with_rom_percentile(h, rom_percentile)
    if joint_model is not None:
        h = with_joint_model(h, joint_model)
    return h


def _like_cmd(
    like, hand, object, template, joints, angles, wrist_pose, frame, ycb_affordance, rom_percentile, joint_model,
    free, grasping, clearance_mm, allow_invalid, mass_g, out, json_out,
) -> None:  # fmt: skip
    """``grasp --like GRASP.json --hand H``: the same pose for another hand."""
    clashing = [
        flag
        for flag, v in (
            ("--object", object),
            ("--template", template),
            ("--joints", joints),
            ("--angles", angles),
            ("--wrist-pose", wrist_pose),
            ("--frame", frame),
            ("--ycb-affordance", ycb_affordance),
        )
        if v is not None
    ]
    if clashing:
        raise GravError(f"--like keeps the object and pose of its grasp file; drop {', '.join(clashing)}.")
    if hand is None:
        raise GravError("--like needs --hand (the hand that takes over the grasp: a preset or a hand JSON file).")
    from grav_design.grasp import load_grasp
    from grav_design.grasp.auto import grasp_like

    new_hand = _make_hand(hand, rom_percentile, joint_model)
    roles = _roles(free, grasping)
    g = grasp_like(
        load_grasp(like),
        new_hand,
        clearance_m=clearance_mm / 1000.0,
        allow_invalid=allow_invalid or bool(roles),
        mass_g=mass_g,
    )
    if roles:
        g = g.with_roles(roles)
    assert out is not None  # checked above: only --list runs without --out
    _write(g, out, json_out, allow_invalid, mass_g)


#: The options of ``grav-design grasp`` (module level: the signature below stays one line per flag).
_OPT_OBJECT = typer.Option(None, "--object", help="Built-in object name (knife, mug, ...) or a mesh file.")
_OPT_OUT = typer.Option(None, "--out", "-o", help="Where to write grasp.json (required unless --list).")
_OPT_TEMPLATE = typer.Option(
    None,
    "--template",
    help="Feix template (see 'templates list'); default: the best valid grasp among the types whose size fits.",
)
_OPT_HAND = typer.Option(None, "--hand", help="Hand preset or hand JSON file (default adult-male-50).")
_OPT_FRAME = typer.Option(None, "--frame", help="Grasp frame of the object to place the template at.")
_OPT_WRIST_POSE = typer.Option(
    None, "--wrist-pose", help="Wrist pose JSON (position_mm + rotation), hand -> object frame."
)
_OPT_CLEARANCE_MM = typer.Option(1.0, "--clearance-mm", help="Closing fingers stop this close to the surface, mm.")
_OPT_JOINTS = typer.Option(None, "--joints", help="Tracked joint positions (.npy or .json) to fit.")
_OPT_ORDER = typer.Option(None, "--order", help="Joint order of --joints: mano, mediapipe (21) or openxr (26).")
_OPT_UNITS = typer.Option(
    None,
    "--joint-units",
    "--units",
    help="Units of --joints: m (default), cm or mm (--units is the older spelling).",
)
_OPT_FIT_LENGTHS = typer.Option(False, "--fit-lengths", help="Also fit segment lengths and palm size to --joints.")
_OPT_ANGLES = typer.Option(None, "--angles", help="Joint angles JSON (degrees by DOF name); needs --wrist-pose.")
_OPT_FREE = typer.Option([], "--free", help="Make these fingers free (repeat or comma-separate).")
_OPT_GRASPING = typer.Option([], "--grasping", help="Make these fingers grasping.")
_OPT_BACK_OFF = typer.Option(
    False, "--back-off", help="Resolve a penetrating pose by backing the hand off instead of refusing."
)
_OPT_ALLOW_UNREACHED = typer.Option(
    False,
    "--allow-unreached",
    help="Keep a template grasp whose grasping fingers cannot reach the surface (listed as notes).",
)
_OPT_OBJECT_UNITS = typer.Option(
    None,
    "--object-units",
    help="Units of a mesh file (mm, cm, m) when they cannot be guessed (the same flag as simulate's).",
)
_OPT_YCB_AFFORDANCE = typer.Option(
    None,
    "--ycb-affordance",
    help="Import this YCB-Affordance record (file name or line number); the object is its scan.",
)
_OPT_DATA = typer.Option(
    None,
    "--data",
    help="Folder holding ycb_affordance/ and ycb/ (for --ycb-affordance; for the search: annotated postures of the same type).",
)
_OPT_LIST_N = typer.Option(
    None, "--list", help="Print the N best valid candidates (template, score, validity) instead of one grasp."
)
_OPT_NEAR = typer.Option(
    None, "--near", help="X,Y,Z in mm (object frame): put --near-part there (e.g. the thumb pad on a button)."
)
_OPT_NEAR_PART = typer.Option(
    None, "--near-part", help="Hand part for --near: thumb, index, middle, ring, little (its pad) or palm."
)
_OPT_APPROACH = typer.Option(
    None, "--approach", help="X,Y,Z direction (object frame) from the object towards the back of the hand."
)
_OPT_ROLL_DEG = typer.Option(
    None, "--roll-deg", help="Hand turned about the approach, degrees from the object's longest axis."
)
_OPT_SLIDE_MM = typer.Option(None, "--slide-mm", help="Grip centre along that axis from the object's centre, mm.")
_OPT_LIKE = typer.Option(
    None,
    "--like",
    help="Keep this grasp file's wrist pose and joint angles for --hand; re-close only the fingers that lost contact.",
)
_OPT_JOINT_MODEL = typer.Option(
    None,
    "--joint-model",
    help="Joint model recorded in the grasp's hand: anatomical or independent (default the hand spec's).",
)
_OPT_ALLOW_INVALID = typer.Option(
    False,
    "--allow-invalid",
    help="Keep a grasp that fails its validity check (it says so in its notes) instead of refusing it.",
)
_OPT_MASS_G = typer.Option(
    None,
    "--mass-g",
    help="The object's mass, grams, for the validity check (default: a YCB scan's published mass, else volume x density).",
)
_OPT_ROM_PERCENTILE = typer.Option(
    None,
    "--rom-percentile",
    help="Design for this percentile of the range of motion (1-99; 50 = the means; docs/hand.md).",
)
_OPT_JSON_OUT = typer.Option(False, "--json", help="Print the grasp summary as JSON.")


def grasp_cmd(
    object: Optional[str] = _OPT_OBJECT,
    out: Optional[Path] = _OPT_OUT,
    template: Optional[str] = _OPT_TEMPLATE,
    hand: Optional[str] = _OPT_HAND,
    frame: Optional[str] = _OPT_FRAME,
    wrist_pose: Optional[Path] = _OPT_WRIST_POSE,
    clearance_mm: float = _OPT_CLEARANCE_MM,
    joints: Optional[Path] = _OPT_JOINTS,
    order: Optional[str] = _OPT_ORDER,
    units: Optional[str] = _OPT_UNITS,
    fit_lengths: bool = _OPT_FIT_LENGTHS,
    angles: Optional[Path] = _OPT_ANGLES,
    free: List[str] = _OPT_FREE,
    grasping: List[str] = _OPT_GRASPING,
    back_off: bool = _OPT_BACK_OFF,
    allow_unreached: bool = _OPT_ALLOW_UNREACHED,
    object_units: Optional[str] = _OPT_OBJECT_UNITS,
    ycb_affordance: Optional[str] = _OPT_YCB_AFFORDANCE,
    data: Optional[Path] = _OPT_DATA,
    list_n: Optional[int] = _OPT_LIST_N,
    near: Optional[str] = _OPT_NEAR,
    near_part: Optional[str] = _OPT_NEAR_PART,
    approach: Optional[str] = _OPT_APPROACH,
    roll_deg: Optional[float] = _OPT_ROLL_DEG,
    slide_mm: Optional[float] = _OPT_SLIDE_MM,
    like: Optional[Path] = _OPT_LIKE,
    joint_model: Optional[str] = _OPT_JOINT_MODEL,
    allow_invalid: bool = _OPT_ALLOW_INVALID,
    mass_g: Optional[float] = _OPT_MASS_G,
    rom_percentile: Optional[float] = _OPT_ROM_PERCENTILE,
    json_out: bool = _OPT_JSON_OUT,
) -> None:
    """Make a grasp: a template at a grasp frame, a fit to tracked joints, joint angles, a YCB-Affordance record, or another grasp for another hand (--like)."""
    from grav_design.grasp import load_pose
    from grav_design.objects import get_object

    if out is None and list_n is None:
        raise GravError("--out is required (where to write grasp.json), unless --list N prints candidates.")
    if list_n is not None and not (1 <= list_n <= 50):
        raise GravError(f"--list takes a number of candidates from 1 to 50 (got {list_n}).")
    controls = {
        "near_mm": _vector_mm(near, "--near"),
        "near_part": near_part,
        "approach": _vector_mm(approach, "--approach"),
        "roll_deg": roll_deg,
        "slide_mm": slide_mm,
    }
    steering = [
        f
        for f, v in zip(("--near", "--near-part", "--approach", "--roll-deg", "--slide-mm"), controls.values())
        if v is not None
    ]
    searching = joints is None and angles is None and wrist_pose is None and like is None and ycb_affordance is None
    if not searching and (steering or list_n is not None):
        flags = ", ".join(steering + (["--list"] if list_n is not None else []))
        raise GravError(
            f"{flags} steer the grasp search; they cannot be combined with --wrist-pose, --joints, --angles, "
            "--like or --ycb-affordance."
        )
    _check_sources(out, wrist_pose, joints, angles, hand, object, like, template, order, fit_lengths, units)
    if like is not None:
        _like_cmd(
            like, hand, object, template, joints, angles, wrist_pose, frame, ycb_affordance, rom_percentile,
            joint_model, free, grasping, clearance_mm, allow_invalid, mass_g, out, json_out,
        )  # fmt: skip
        return
    h = _make_hand(hand, rom_percentile, joint_model)
    roles = _roles(free, grasping)
    if ycb_affordance is not None:
        if object is not None or joints is not None or angles is not None or template is not None:
            raise GravError(
                "--ycb-affordance brings its own object and pose; drop --object, --template, --joints and --angles."
            )
        # default: the MANO-sized hand; with new roles the check runs again in _write
        g = _from_ycb_affordance(
            None if hand is None else h, ycb_affordance, data, allow_invalid or bool(roles), mass_g
        )
        if roles:
            g = g.with_roles(roles)
        assert out is not None  # checked above: only --list runs without --out
        _write(g, out, json_out, allow_invalid, mass_g)
        return
    if object is None:
        raise GravError("--object is required (a built-in name such as knife, or a mesh file).")
    if template is not None:
        from grav_design.grasp.templates import get_template

        get_template(template)  # an unknown template is said before the object is built
    obj = get_object(object, units=object_units)
    pose = load_pose(wrist_pose) if wrist_pose is not None else None
    if mass_g is not None:
        from grav_design.objects.mass import check_mass_g

        check_mass_g(mass_g)
    if joints is not None:
        g = _from_joints(h, obj, joints, order, units, fit_lengths, roles, back_off, allow_invalid, mass_g)
    elif angles is not None:
        g = _from_angles(h, obj, angles, pose, roles, back_off, template, allow_invalid, mass_g)
    elif pose is None:
        if back_off:
            raise GravError("--back-off applies to a given --wrist-pose; the search always starts outside the object.")
        res = _search(
            h, obj, template, frame, clearance_mm / 1000.0, roles, controls, data, mass_g,
            allow_invalid or allow_unreached, list_n,
        )  # fmt: skip
        if list_n is not None:
            rows, best = res
            if out is not None:
                best.save(out)
            if json_out:
                from grav_design.cli._common import print_json

                print_json({"object": obj.name, "candidates": rows, "out": None if out is None else str(out)})
            else:
                _print_list(rows)
            return
        g = res
    else:
        g = _from_template(
            h,
            obj,
            template,
            frame,
            pose,
            clearance_mm / 1000.0,
            roles,
            back_off,
            allow_unreached,
            allow_invalid,
            mass_g,
        )
    assert out is not None  # checked above: only --list runs without --out
    _write(g, out, json_out, allow_invalid or allow_unreached, mass_g)


def _write(g, out: Path, json_out: bool, allow_invalid: bool = False, mass_g: float | None = None) -> None:
    from grav_design.cli._common import print_json
    from grav_design.grasp.validity import validate

    g = validate(g, allow_invalid=allow_invalid, mass_g=mass_g)  # no-op when checked already (roles unchanged)
    g.save(out)
    summary = g.summary()
    summary["out"] = str(out)
    if json_out:
        print_json(summary)
    else:
        _print_grasp(summary, out)


@templates_app.command("list")
def templates_list(json_out: bool = typer.Option(False, "--json", help="Print the templates as JSON.")) -> None:
    """The grasp templates: name, Feix number, type, opposition, grasping and free fingers."""
    from grav_design.cli._common import print_json
    from grav_design.grasp import TEMPLATES

    rows = [t.summary() for t in TEMPLATES.values()]
    if json_out:
        print_json(rows)
        return
    from rich.table import Table

    from grav_design.cli._tables import console as user_console
    from grav_design.cli._tables import fold

    t = Table(title="Grasp templates (Feix et al. 2016 GRASP taxonomy)")
    for col in ("name", "Feix #", "type", "opposition", "thumb", "grasping", "free"):
        t.add_column(col)
    for r in rows:
        t.add_row(
            r["name"],
            str(r["feix_number"]),
            r["type"],
            r["opposition"],
            r["thumb"],
            ", ".join(r["grasping"]),
            ", ".join(r["free"]) or "-",
        )
    user_console().print(fold(t))


def register(app: typer.Typer) -> None:
    """Add ``grasp`` and ``templates`` to the app."""
    app.command("grasp")(grasp_cmd)
    app.add_typer(templates_app, name="templates")
