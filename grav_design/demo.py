"""The demo: the GraV paper's workshop scenario, a cooking assistant, end to end.

A novice chef follows an AR recipe without putting the tool down (Aponte et al., DIS 2024,
"Design Workshop"): four widgets (next, back, recipe, video) must sit where the fingers
of the hand holding the tool can reach them. :func:`run_demo` runs the whole toolkit on it:

=================  ===================================================================
scenario           hand, object, grasp
=================  ===================================================================
``knife``          default hand (adult-male-50), built-in knife, power grip with the index
                   extended (Feix 17, index finger extension: thumb and index free)
                   on the knife's ``handle`` frame
``knife-injured``  the same hand with the index amputated at the PIP: half of the finger
                   removed (the paper's "injured finger" model), in the same wrist pose and joint angles
``fork``           default hand, built-in fork, the fork's ``handle`` frame, the ring grip
                   (Feix 31: thumb and index round the handle; middle, ring, little free)
``pitcher``        default hand, built-in pitcher, the pitcher's ``handle`` frame (wrap)
=================  ===================================================================

For every scenario the GraV is simulated (fast backend, 5 degree lattice) and written as
``.grav.npz``, PLY (Unity frame, for Pcx) and GLB (Unity frame via the importer convention;
Blender reads it back in the object frame), with the grasp as ``.grasp.json``. The knife
scenario adds the analysis folder (motion/object boundaries, haptic patches, metrics), the
healthy-vs-injured comparison (JSON + bar chart) and the four widgets' layouts for the healthy
and the injured hand. PNG renders of every scenario (the healthy and injured knife on one shared
colour scale, each in the view where no surface hides a widget), one interactive ``report.html``
of the whole scenario (every GraV as a 3-D scene, the comparison, both layouts, the analysis,
with navigation) and a ``summary.json`` close the run. A failing scenario (or a missing layer of the toolkit) is
recorded with its one-sentence reason and the run continues; only a failing knife scenario
makes the run fail (``summary["ok"] is False``).

Imports: the core layers (objects, hand, grasp, simulate, analysis, io) are imported at the
top. The two optional layers, drawing (``grav_design.viz``, through :func:`_viz`) and the
widget layout (``grav_design.layout.optimize``, through :func:`_layout_optimizer`), are
imported inside the steps that use them, so that a missing or broken one (an ImportError) is
recorded as that step's problem and the run goes on (tests/test_demo.py removes both). The
CLI imports this module only for the ``demo`` command.
"""

from __future__ import annotations

import html
import json
import math
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable

from grav_design.analysis.analyze import analyze
from grav_design.analysis.compare import compare, volume_chart
from grav_design.analysis.haptics import haptic_surfaces
from grav_design.analysis.reach import compute_reach
from grav_design.errors import GravError
from grav_design.grasp import Grasp, grasp_from_template
from grav_design.hand import amputate, get_hand
from grav_design.hand.names import DOFS
from grav_design.io.atomic import atomic_write_text
from grav_design.io.export import export_grav, export_mesh
from grav_design.objects import get_object
from grav_design.simulate import simulate

__all__ = ["DEMO_WIDGETS", "SCENARIOS", "SUMMARY_FORMAT", "run_demo"]

SUMMARY_FORMAT = "grav_design.demo/1"

#: The workshop's four widgets (paper, "Design Workshop": forward and back through the
#: instructions, the full recipe, a help video), as a widget file for ``optimize_layout``;
#: the same list as ``examples/widgets_cooking.json`` (a test keeps them equal). Buttons of
#: 12 mm; stepping through the recipe matters most and should be easy, recipe and video are
#: "guarded" (a middle cost band, away from the resting thumb, against accidental taps).
#: "back" comes before "next" along the knife's long axis (object +X, towards the blade).
DEMO_WIDGETS: dict[str, Any] = {
    "widgets": [
        {"name": "next", "kind": "button", "size_mm": 12, "priority": 3, "intent": "easy"},
        {"name": "back", "kind": "button", "size_mm": 12, "priority": 2, "intent": "easy"},
        {"name": "recipe", "kind": "button", "size_mm": 12, "priority": 1, "intent": "guarded"},
        {"name": "video", "kind": "button", "size_mm": 12, "priority": 1, "intent": "guarded"},
    ],
    "order": [{"before": "back", "after": "next", "axis": [1, 0, 0], "gap_mm": 0}],
}

#: name -> (object, grasp template, grasp frame, title). ``None`` as the template: the grasp
#: search's best valid type (the pitcher). The fork's is named: the ring grip (Feix 31) frees the
#: ring and the little, which move together, so the co-movement layout (step 7b) has something to
#: change; the search's best type moves with small changes of the check (tripod variation and
#: lateral tripod score within 0.4 % of the ring grip, and the tripod variation frees the index
#: and the little, which do not co-move).
SCENARIOS: dict[str, tuple[str, str | None, str, str]] = {
    "knife": (
        "knife",
        "index_finger_extension",
        "handle",
        "Knife, power grip with the index extended (Feix 17), healthy hand",
    ),
    "knife-injured": (
        "knife",
        "index_finger_extension",
        "handle",
        "Knife, the same grip, index amputated at the PIP (half of the finger removed)",
    ),
    "fork": ("fork", "ring", "handle", "Fork, the ring grip on its handle (Feix 31)"),
    "pitcher": ("pitcher", None, "handle", "Pitcher, grip on its handle"),
}

HAND = "adult-male-50"
#: The paper's injured index: half of the finger removed, i.e. an amputation at the PIP (the
#: middle and distal phalanges are absent; the PIP and DIP are locked at 0).
INJURY = ("index", "PIP")

#: Layout settings of the demo: fewer candidates and a short time limit keep the run under a
#: minute; the layout JSON says whether the result is proven optimal.
LAYOUT_SETTINGS: dict[str, Any] = {"max_candidates": 1000, "time_limit_s": 8.0}

# renders: (file, scenario, view, what: "layout" | "analysis" | None, title). "auto" picks the
# view in which no surface hides a widget and every free finger's volume shows best.
_RENDERS = (
    ("knife.png", "knife", "auto", "layout", None),
    ("knife-injured.png", "knife-injured", "auto", "layout", None),
    (
        "knife-analysis.png",
        "knife",
        "auto",
        "analysis",
        "Knife, power grip: GraV, motion boundaries, object boundaries, haptic patches",
    ),
    ("fork.png", "fork", "auto", None, None),
    ("pitcher.png", "pitcher", "auto", None, None),
)

#: Pictures that are compared share one colour scale: the healthy and the injured knife (and
#: the knife's analysis picture). Fork and pitcher are scaled on their own (the bar says so).
COMPARED = ("knife", "knife-injured")


def _viz() -> SimpleNamespace:
    """The drawing layer's modules (grav_design.viz: colours, scenes, PNGs, the report page)."""
    from grav_design.viz import colors, handmesh, htmlreport, png, scene  # lazy: optional layer (module docstring)

    return SimpleNamespace(colors=colors, handmesh=handmesh, htmlreport=htmlreport, png=png, scene=scene)


def _layout_optimizer() -> tuple[Callable, Callable]:
    """(midas_report, optimize_layout) of the layout layer (grav_design.layout.optimize)."""
    from grav_design.layout.optimize import midas_report, optimize_layout  # lazy: optional layer (the MILP, highspy)

    return midas_report, optimize_layout


def _scale_for(name: str, gravs: dict[str, Any]) -> tuple[tuple[float, float], str]:
    """(cost range in degrees, the sentence under the colour bar) of a scenario's pictures."""
    viz = _viz()
    group = [n for n in COMPARED if n in gravs]
    if name in group and len(group) > 1:
        lo, hi = viz.colors.shared_cost_range([gravs[n] for n in group])
        return (lo, hi), f"scale {lo:g}–{hi:.0f}° shared by the healthy and injured knife pictures"
    lo, hi = viz.colors.cost_range(gravs[name].cost)
    return (lo, hi), f"scale {lo:g}–{hi:.0f}°: 0 to this GraV's highest cost"


_STEPS = (
    "compiling kernels",
    "knife",
    "knife-injured",
    "knife analysis",
    "comparison",
    "layouts",
    "fork",
    "pitcher",
    "co-movement",
    "renders",
    "report",
    "summary",
)
_UNITS = 100  # progress units per step (simulations report within their step)


def _plain(obj: Any) -> Any:
    """JSON fallback for numpy scalars/arrays and paths."""
    return obj.tolist() if hasattr(obj, "tolist") else str(obj)


def _reason(exc: BaseException) -> str:
    """One sentence for the summary: GravError text as is, anything else with its type."""
    if isinstance(exc, GravError):
        text = str(exc)
    elif isinstance(exc, ImportError):
        text = f"this part of the toolkit is not available ({exc})"
    else:
        text = f"{type(exc).__name__}: {exc}"
    text = " ".join(text.split()) or type(exc).__name__
    return text if text.endswith((".", "!", "?")) else text + "."


class _Run:
    """Book-keeping of one demo run: files written, step progress, failures."""

    def __init__(self, out: Path, progress, log):
        self.out = out
        self.progress = progress
        self.log = log
        self.done = 0
        self.files: list[str] = []
        self.problems: list[dict[str, str]] = []

    def step(self, name: str) -> None:
        if self.log:
            self.log(name)

    def finish_step(self) -> None:
        self.done += 1
        if self.progress:
            self.progress(self.done * _UNITS, len(_STEPS) * _UNITS)

    def within_step(self, done: int, total: int) -> None:
        """Progress inside the current step (a simulation's configurations), as a share of it."""
        if self.progress and total > 0:
            share = min(max(done / total, 0.0), 1.0)
            self.progress(self.done * _UNITS + int(share * (_UNITS - 1)), len(_STEPS) * _UNITS)

    def path(self, name: str) -> Path:
        p = self.out / name
        if name not in self.files:
            self.files.append(name)
        return p

    def forget(self, *names: str) -> None:
        """A failed step: drop its names and remove stale copies from an earlier run."""
        for n in names:
            if n in self.files:
                self.files.remove(n)
            p = self.out / n
            if p.is_file():
                p.unlink()

    def problem(self, step: str, exc: BaseException) -> str:
        reason = _reason(exc)
        self.problems.append({"step": step, "reason": reason})
        return reason


def _scenario_files(name: str) -> tuple[str, ...]:
    return (
        f"{name}.grav.npz",
        f"{name}.ply",
        f"{name}.glb",
        f"{name}.grasp.json",
        f"{name}-hand.glb",
        f"{name}-object.glb",
    )


def _simulate_scenario(run: _Run, name: str, grasp, step_deg: float, backend: str) -> dict[str, Any]:
    """Simulate a grasp and write its GraV (npz, PLY, GLB), grasp JSON and the Unity assets.

    The Unity assets are the object mesh and the hand in the grasp pose as GLB in the Unity
    frame, so that object, hand, GraV and widgets line up under one transform.
    """
    grav = simulate(grasp, step_deg=step_deg, backend=backend, progress=run.within_step)
    grav.save(run.path(f"{name}.grav.npz"))
    grasp.save(run.path(f"{name}.grasp.json"))
    export_grav(grav, run.path(f"{name}.ply"), frame="unity")
    export_grav(grav, run.path(f"{name}.glb"), frame="unity")
    files = [f"{name}.grav.npz", f"{name}.ply", f"{name}.glb", f"{name}.grasp.json"]
    try:
        import trimesh  # lazy: only for the Unity meshes (an extra; the GraV above is written without it)

        scene = _viz().scene.build_scene(grav, obj=grasp.object, hand=grasp)
        for kind in ("hand", "object"):
            layers = [m for m in scene.meshes if m.kind == kind]
            parts = [trimesh.Trimesh(m.vertices, m.faces, process=False) for m in layers]
            if parts:
                # the hand's skin is one smooth mesh: its normals go along so Unity shades it smoothly
                normals = layers[0].normals if len(layers) == 1 else None
                export_mesh(
                    trimesh.util.concatenate(parts),
                    run.path(f"{name}-{kind}.glb"),
                    frame="unity",
                    comments=(f"{kind} of the {name} scenario",),
                    vertex_normals=normals,
                )
                files.append(f"{name}-{kind}.glb")
    except Exception as exc:  # noqa: BLE001 - the GraV is there; the Unity meshes are extras
        run.forget(f"{name}-hand.glb", f"{name}-object.glb")
        run.problem(f"{name} hand/object meshes", exc)
    return {
        "grav": grav,
        "free_fingers": list(grasp.free_fingers),
        "points": int(len(grav)),
        "volume_cm3": round(float(grav.volume_cm3()), 3),
        "volumes_cm3": {f: round(float(grav.volume_cm3(finger=f)), 3) for f in grasp.free_fingers},
        "files": files,
    }


def _comovement_case(run: "_Run", grav, obj, settings: dict[str, Any]) -> dict[str, Any]:
    """Lay out the workshop widgets on the fork without and with co-movement; JSON for the summary.

    Writes ``fork-layout-plain.json`` (``comovement="none"``) and ``fork-layout.json``
    (``typical``); ``differs`` says whether a widget moved, ``plain_midas_risk_mm`` is the
    plain layout's smallest distance from a co-moved fingertip to another widget (the same
    model, judged afterwards) and ``midas_risk_mm`` the co-movement layout's.
    """
    info: dict[str, Any] = {"status": "skipped", "scenario": "fork", "reason": None}
    if grav is None:
        info["reason"] = "the fork scenario failed."
        return info
    try:
        midas_report, optimize_layout = _layout_optimizer()
        plain = optimize_layout(grav, DEMO_WIDGETS, mesh=obj.mesh, comovement="none", **settings)
        aware = optimize_layout(grav, DEMO_WIDGETS, mesh=obj.mesh, comovement="typical", **settings)
        plain.save(run.path("fork-layout-plain.json"))
        aware.save(run.path("fork-layout.json"))
        judged = midas_report(grav, plain, "typical")
        risks = [r["midas_risk"] for r in judged.values() if r["midas_risk"] is not None]
        moved = [w.name for w, v in zip(aware.widgets, plain.widgets) if w.position_mm != v.position_mm]
        info.update(
            status="ok",
            differs=bool(moved),
            moved=moved,
            plain_midas_risk_mm=min(risks) if risks else None,
            midas_risk_mm=min([w.midas_risk for w in aware.widgets if w.midas_risk is not None], default=None),
            min_spacing_mm=settings.get("min_spacing_mm", 15.0),
            files=["fork-layout-plain.json", "fork-layout.json"],
            optimal=bool(aware.optimal),
        )
    except Exception as exc:  # noqa: BLE001 - recorded, the demo goes on
        run.forget("fork-layout-plain.json", "fork-layout.json")
        info.update(status="failed", reason=run.problem("co-movement", exc))
    return info


def volume_changes(healthy: dict[str, Any], variant: dict[str, Any]) -> dict[str, float | None]:
    """Per finger (and ``hand``) the change of a variant's volume against the healthy hand's, %
    (``None`` where the healthy volume is 0): the number that shows a finger's own loss."""
    out: dict[str, float | None] = {}
    a, b = healthy.get("volumes_cm3") or {}, variant.get("volumes_cm3") or {}
    for f in list(a) + [f for f in b if f not in a]:
        va, vb = float(a.get(f, 0.0)), float(b.get(f, 0.0))
        out[f] = round(100.0 * (vb - va) / va, 1) if va > 0 else None
    va, vb = float(healthy.get("volume_cm3") or 0.0), float(variant.get("volume_cm3") or 0.0)
    out["hand"] = round(100.0 * (vb - va) / va, 1) if va > 0 else None
    return out


def volume_text(row: dict[str, Any]) -> str:
    """``thumb 226.9, index 12.3; hand 239.2`` (cm³), with each finger's change against the
    healthy hand for a variant: ``index 0.6 (-95 %)``. The hand's total never stands alone."""
    changes = row.get("volume_change_pct") or {}

    def one(name: str, v: float) -> str:
        c = changes.get(name)
        return f"{name} {v:.1f}" + ("" if c is None else f" ({c:+.0f} %)")

    parts = [one(f, v) for f, v in (row.get("volumes_cm3") or {}).items()]
    return ", ".join(parts) + f"; {one('hand', float(row.get('volume_cm3') or 0.0))}"


def _row(name: str, status: str, seconds: float, **extra: Any) -> dict[str, Any]:
    obj, template, frame, title = SCENARIOS[name]
    hand = f"{HAND}, {INJURY[0]} amputated at the {INJURY[1]}" if name == "knife-injured" else HAND
    row: dict[str, Any] = {
        "name": name,
        "title": title,
        "object": obj,
        "hand": hand,
        "template": template,
        "frame": frame,
        "status": status,
        "reason": None,
        "free_fingers": [],
        "points": 0,
        "volume_cm3": 0.0,
        "volumes_cm3": {},
        "volume_change_pct": None,
        "widgets_placed": None,
        "layout": None,
        "seconds": 0.0,
        "files": [],
    }
    row.update(extra)
    row["seconds"] = round(seconds, 2)
    return row


#: Points per GraV in the demo report's 3-D scenes (four scenes in one page).
REPORT_POINTS = 30_000


#: Titles of the report's 3-D scenes.
_SCENE_TITLES = {
    "knife": "Knife, healthy hand",
    "knife-injured": "Knife, injured index",
    "fork": "Fork",
    "pitcher": "Pitcher",
}


class _Page:
    """The report page being built: its sections and the section ids already taken."""

    def __init__(self, viz: SimpleNamespace):
        self.viz = viz
        self.taken: set[str] = set()
        self.sections: list = []

    def add(self, key: str, title: str, body: list[str]) -> None:
        hr = self.viz.htmlreport
        self.sections.append(hr.Section(hr.section_id(key, self.taken), title, "\n".join(body)))


def _overview_section(page: _Page, rows, renders) -> None:
    """The report's first section: one row per scenario and one per picture with its colour scale."""
    table_html = page.viz.htmlreport.table_html
    ov_rows = [
        {
            "scenario": r["name"],
            "what": r["title"],
            "hand": r["hand"],
            "grasp": r.get("template"),
            "status": r["status"],
            "free fingers": r["free_fingers"],
            "points": r["points"],
            "volume per finger; hand (cm³)": volume_text(r) if r["status"] == "ok" else None,
            "widgets placed": r["widgets_placed"],
            "reason": r.get("reason"),
        }
        for r in rows.values()
    ]
    scales = [
        {
            "picture": x["file"],
            "scenario": x["scenario"],
            "colour scale (deg)": " – ".join(f"{v:g}" for v in x.get("cost_range_deg") or []) or None,
            "scale": x.get("scale"),
            "view": x.get("view"),
            "widgets visible": (f"{x['widgets_visible']} of {x['widgets_total']}" if x.get("widgets_total") else None),
        }
        for x in renders
        if x.get("status") == "ok"
    ]
    page.add(
        "overview",
        "Overview",
        [
            "<h2>Overview</h2>",
            '<p class="sub">The GraV paper\'s design workshop: a cooking assistant with four widgets (next, back, '
            "recipe, video) for a hand that holds the tool. Each scene below can be rotated; the links at the top jump "
            "between them. Pictures that are compared (healthy and injured knife) share one colour scale.</p>",
            table_html(ov_rows, "scenarios"),
            table_html(scales, "pictures written (PNG) and their colour scales"),
        ],
    )


def _scene_of(page: _Page, out: Path, name: str, demo: "_Demo", renders, with_analysis: bool) -> None:
    """A scenario's 3-D scene, opened from the side its PNG shows (no widget hidden there)."""
    viz = page.viz
    if name not in demo.gravs:
        return
    rng, note = _scale_for(name, demo.gravs)
    scene = viz.scene.build_scene(
        demo.gravs[name],
        obj=demo.obj_of(name),
        hand=demo.grasps[name],
        layout=demo.layouts.get(name),
        analysis=(out / "knife-analysis") if with_analysis else None,
        hand_sectors=8,
        hand_voxel_mm=viz.handmesh.REPORT_VOXEL_MM,
    )
    eye = None
    png = next(
        (x["file"] for x in renders if x.get("scenario") == name and x.get("status") == "ok" and not x.get("analysis")),
        None,
    )
    if png:
        cam = viz.png.png_json(out / png, "grav_design.camera")
        if cam.get("eye_mm") and cam.get("target_mm"):
            eye = [a - b for a, b in zip(cam["eye_mm"], cam["target_mm"])]
    page.sections.append(
        viz.htmlreport.scene_section(
            scene,
            viz.htmlreport.section_id(name, page.taken),
            title=_SCENE_TITLES[name],
            max_points=REPORT_POINTS,
            cost_range_deg=rng,
            scale_note=note,
            intro=SCENARIOS[name][3],
            analysis_tables=False,
            eye_direction=eye,
        )
    )


def _comparison_section(page: _Page, out: Path, comparison: dict[str, Any]) -> None:
    """Healthy vs injured index: the comparison JSON this run wrote, as tables, and its bar chart."""
    hr = page.viz.htmlreport
    doc = json.loads((out / comparison["json"]).read_text(encoding="utf-8"))  # written by this run
    body = ["<h2>Healthy vs injured index</h2>"]
    for c in doc["comparisons"]:
        body.append(
            f'<p class="sub">{html.escape(c["a"])} vs {html.escape(c["b"])}; differs in: '
            f"{html.escape(', '.join(c['axes']) or 'none')}</p>"
        )
        body += [f'<p class="note">{html.escape(n)}</p>' for n in c["notes"]]
        body.append(
            hr.table_html(
                [{k: v for k, v in r.items()} for r in c["fingers"] + [c["hand"]]],
                "per finger (cm³: GraV volumes, as in the table above; a = healthy, b = injured)",
            )
        )
    body.append(
        hr.image_html(
            out / comparison["png"],
            "reach per free finger, healthy vs injured",
            "reach per free finger, healthy vs injured (knife-compare.png)",
        )
    )
    page.add("comparison", "Comparison", body)


def _layouts_section(page: _Page, layouts: dict[str, dict[str, Any]]) -> None:
    """Where each widget went for the healthy and the injured hand, and each layout's own row."""
    table_html = page.viz.htmlreport.table_html
    names = [w["name"] for lay in layouts.values() for w in lay["widgets"]]
    lrows = []
    for wname in dict.fromkeys(names):
        row: dict[str, Any] = {"widget": wname}
        for key, label in (("knife", "healthy"), ("knife-injured", "injured")):
            w = next((x for x in (layouts.get(key) or {}).get("widgets", []) if x["name"] == wname), None)
            row[f"{label}: finger"] = w["finger"] if w else "not placed"
            row[f"{label}: cost (deg)"] = w.get("cost_deg") if w else None
            row[f"{label}: position (mm)"] = w.get("position_mm") if w else None
        lrows.append(row)
    body = [
        "<h2>Layouts of the four widgets</h2>",
        '<p class="sub">Placed by the layout optimiser in each hand\'s GraV (object frame, mm); the 3-D scenes '
        "above show them. Files: knife-layout.json, knife-injured-layout.json.</p>",
        table_html(lrows, "widgets, healthy and injured hand"),
    ]
    for key in ("knife", "knife-injured"):
        lay = layouts.get(key)
        if lay:
            body.append(
                table_html([{k: v for k, v in lay.items() if not isinstance(v, (dict, list))}], f"{key} layout")
            )
    page.add("layouts", "Layouts", body)


def _analysis_section(page: _Page, out: Path) -> None:
    """The healthy knife's analysis folder: its picture and its summary tables."""
    hr = page.viz.htmlreport
    summary = page.viz.scene.load_analysis(out / "knife-analysis")["summary"]
    body = [
        "<h2>Analysis of the healthy knife</h2>",
        '<p class="sub">Motion boundaries, object boundaries and haptic patches (folder knife-analysis/; drawn '
        "in the healthy knife's 3-D scene).</p>",
    ]
    if (out / "knife-analysis.png").is_file():
        body.append(hr.image_html(out / "knife-analysis.png", "the knife's analysis layers", "knife-analysis.png"))
    body.append(hr.analysis_html(summary))
    page.add("analysis", "Analysis", body)


def _write_report(demo: "_Demo", analysis_info, comparison, renders) -> dict[str, Any]:
    """``report.html``: every GraV of the demo (healthy and injured knife, fork, pitcher) as a
    3-D scene, the comparison, both layouts and the analysis, with navigation between them."""
    viz = _viz()
    out = demo.run.out
    page = _Page(viz)
    _overview_section(page, demo.rows, renders)
    _scene_of(page, out, "knife", demo, renders, analysis_info.get("status") == "ok")
    _scene_of(page, out, "knife-injured", demo, renders, False)
    if comparison.get("status") == "ok":
        _comparison_section(page, out, comparison)
    if demo.layouts:
        _layouts_section(page, demo.layouts)
    if analysis_info.get("status") == "ok":
        _analysis_section(page, out)
    _scene_of(page, out, "fork", demo, renders, False)
    _scene_of(page, out, "pitcher", demo, renders, False)
    text = viz.htmlreport.build_page(
        "GraV demo: cooking assistant (knife, fork, pitcher; healthy and injured hand)",
        page.sections,
        subtitle="coordinates: object frame, mm; cost: total joint rotation from the grasp pose, degrees",
    )
    viz.htmlreport.write_page(demo.run.path("report.html"), text)
    return {
        "status": "ok",
        "file": "report.html",
        "reason": None,
        "sections": [{"id": sec.id, "title": sec.title} for sec in page.sections],
    }


class _Demo:
    """The state of one run shared by its steps: the scenarios' rows, GraVs, grasps and layouts.

    Hands and objects are made on first use, inside the scenarios' error handling, so that
    even a broken lower layer ends in a summary with its reason rather than a traceback.
    """

    def __init__(self, run: _Run, step_deg: float, backend: str):
        self.run = run
        self.step_deg = step_deg
        self.backend = backend
        self.rows: dict[str, dict[str, Any]] = {}
        self.gravs: dict[str, Any] = {}
        self.grasps: dict[str, Any] = {}
        self.layouts: dict[str, dict[str, Any]] = {}
        self.analyses: dict[str, Any] = {}
        self._objects: dict[str, Any] = {}
        self._hands: dict[str, Any] = {}

    def obj_of(self, name: str):
        key = SCENARIOS[name][0]
        if key not in self._objects:
            self._objects[key] = get_object(key)
        return self._objects[key]

    def default_hand(self):
        if HAND not in self._hands:
            self._hands[HAND] = get_hand(HAND)
        return self._hands[HAND]

    def template_grasp(self, name: str):
        _, template, frame, _ = SCENARIOS[name]
        return grasp_from_template(self.default_hand(), self.obj_of(name), template, frame=frame)

    def injured_grasp(self):
        """The workshop's injured model: the same hand model in the same pose, with half of the
        index removed (amputation at the PIP). The PIP and DIP are locked at 0 (no range left)."""
        if "knife" not in self.grasps:
            raise GravError("the injured-hand scenario reuses the healthy knife grasp, which failed.")
        healthy = self.grasps["knife"]
        injured = amputate(self.default_hand(), *INJURY)
        angles = healthy.angles.copy()
        for k, dof in enumerate(DOFS):
            if not (injured.rom_min[k] <= angles[k] <= injured.rom_max[k]) and dof.startswith(INJURY[0] + "_"):
                angles[k] = 0.0
        return Grasp(
            injured,
            healthy.object,
            healthy.wrist_pose,
            angles,
            healthy.roles,
            healthy.template,
            placement=healthy.placement,
            notes=[f"the healthy knife grasp with the {INJURY[0]} amputated at the {INJURY[1]}"],
        )

    def scenario(self, name: str, make_grasp) -> None:
        """One scenario as its own step: the grasp, its GraV and files, and its summary row."""
        run = self.run
        run.step(name)
        t0 = time.perf_counter()
        try:
            grasp = make_grasp()
            res = _simulate_scenario(run, name, grasp, self.step_deg, self.backend)
        except Exception as exc:  # noqa: BLE001 - recorded, the demo goes on
            run.forget(*_scenario_files(name), f"{name}.png", f"{name}-layout.json")
            self.rows[name] = _row(name, "failed", time.perf_counter() - t0, reason=run.problem(name, exc))
        else:
            self.gravs[name] = res.pop("grav")
            self.grasps[name] = grasp
            self.rows[name] = _row(name, "ok", time.perf_counter() - t0, template=grasp.template, **res)
            if name == "knife-injured" and self.rows.get("knife", {}).get("status") == "ok":
                self.rows[name]["volume_change_pct"] = volume_changes(self.rows["knife"], self.rows[name])
        run.finish_step()


def _compile_kernels(demo: _Demo) -> tuple[float, float]:
    """(wall, CPU) seconds of loading the compiled simulation kernels.

    The ahead-of-time module (solvers/kernels.py, built by the setup script) or, without it,
    numba, which compiles them on the very first run and caches them on disk (cache=True);
    later runs load them. A coarse knife simulation does it here, as its own step, so that the
    first run says where its time goes (summary "compile_seconds"; well under a second once cached).
    """
    demo.run.step("compiling kernels")
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        simulate(demo.template_grasp("knife"), step_deg=45.0, backend=demo.backend)
    except Exception:  # noqa: BLE001 - the knife scenario itself reports any problem
        pass
    seconds = round(time.perf_counter() - t0, 2), round(time.process_time() - c0, 2)
    demo.run.finish_step()
    return seconds


def _knife_analysis(demo: _Demo) -> dict[str, Any]:
    """The healthy knife's analysis folder (boundaries, haptic patches, metrics); its summary entry."""
    run = demo.run
    run.step("knife analysis")
    info: dict[str, Any] = {"status": "skipped", "reason": None, "dir": None, "files": []}
    t0 = time.perf_counter()
    if "knife" in demo.gravs:
        try:
            an = analyze(demo.gravs["knife"], demo.obj_of("knife"), free_hand=True)
            summary = an.write(run.out / "knife-analysis", formats=("ply", "glb"), frame="object")
            demo.analyses["knife"] = an
            files = [f"knife-analysis/{f}" for f in summary["files"]]
            run.files.extend(files)
            metrics = summary.get("metrics") or {}
            info = {
                "status": "ok",
                "reason": None,
                "dir": "knife-analysis",
                "files": files,
                "haptic_area_mm2": round(float(an.haptics.area_mm2()), 1) if an.haptics else 0.0,
                "metrics_keys": sorted(metrics),
            }
        except Exception as exc:  # noqa: BLE001
            info = {"status": "failed", "reason": run.problem("knife analysis", exc), "dir": None, "files": []}
    else:
        info["reason"] = "the knife scenario failed, so there is nothing to analyse."
    info["seconds"] = round(time.perf_counter() - t0, 2)
    run.finish_step()
    return info


def _compare_knives(demo: _Demo) -> dict[str, Any]:
    """The healthy vs injured comparison (``knife-compare.json`` and its bar chart)."""
    pair = [demo.gravs["knife"], demo.gravs["knife-injured"]]
    reaches, areas = [], []
    for key, g in zip(("knife", "knife-injured"), pair):
        prior = demo.analyses.get(key)
        reaches.append(prior.reach if prior is not None else compute_reach(g))
        hs = prior.haptics if prior is not None and prior.haptics is not None else haptic_surfaces(g, demo.obj_of(key))
        areas.append({f: hs.area_mm2(f) for f in g.fingers} | {"hand": hs.area_mm2()})
    result = compare(
        pair,
        names=["healthy hand", f"{INJURY[0]} amputated at the {INJURY[1]}"],
        reaches=reaches,
        haptic_areas=areas,
    )
    atomic_write_text(demo.run.path("knife-compare.json"), json.dumps(result, indent=2, default=_plain) + "\n")
    volume_chart(
        result,
        demo.run.path("knife-compare.png"),
        title="Knife, power grip: reach per free finger, healthy vs injured index",
    )
    hand_row = result["comparisons"][0]["hand"]
    return {
        "status": "ok",
        "reason": None,
        "json": "knife-compare.json",
        "png": "knife-compare.png",
        "reach_volume_healthy_cm3": hand_row.get("volume_a_cm3"),
        "reach_volume_injured_cm3": hand_row.get("volume_b_cm3"),
        "jaccard": hand_row.get("jaccard"),
    }


def _comparison_step(demo: _Demo) -> dict[str, Any]:
    """Step 4: the comparison when both knife scenarios worked; its summary entry."""
    run = demo.run
    run.step("comparison")
    comparison: dict[str, Any] = {"status": "skipped", "reason": None}
    t0 = time.perf_counter()
    if "knife" in demo.gravs and "knife-injured" in demo.gravs:
        try:
            comparison = _compare_knives(demo)
        except Exception as exc:  # noqa: BLE001
            run.forget("knife-compare.json", "knife-compare.png")
            comparison = {"status": "failed", "reason": run.problem("comparison", exc)}
    else:
        run.forget("knife-compare.json", "knife-compare.png")
        comparison["reason"] = "the comparison needs both knife scenarios, and at least one failed."
    comparison["seconds"] = round(time.perf_counter() - t0, 2)
    run.finish_step()
    return comparison


def _layout_step(demo: _Demo, lay_settings: dict[str, Any]) -> None:
    """Step 5: the four widgets laid out for the healthy and the injured knife (rows updated)."""
    run, rows = demo.run, demo.rows
    run.step("layouts")
    atomic_write_text(run.path("widgets.json"), json.dumps(DEMO_WIDGETS, indent=2) + "\n")
    for name in ("knife", "knife-injured"):
        if name not in demo.gravs:
            continue
        t0 = time.perf_counter()
        fname = f"{name}-layout.json"
        try:
            _, optimize_layout = _layout_optimizer()
            lay = optimize_layout(demo.gravs[name], DEMO_WIDGETS, mesh=demo.obj_of(name).mesh, **lay_settings)
            lay.save(run.path(fname))
            demo.layouts[name] = lay.to_dict()
            rows[name]["widgets_placed"] = len(lay.widgets)
            rows[name]["layout"] = fname
            rows[name]["layout_optimal"] = bool(lay.optimal)
        except Exception as exc:  # noqa: BLE001
            run.forget(fname)
            rows[name]["widgets_placed"] = 0
            rows[name]["layout_reason"] = run.problem(f"{name} layout", exc)
        rows[name]["seconds"] = round(rows[name]["seconds"] + time.perf_counter() - t0, 2)
    run.finish_step()


def _render_one(demo: _Demo, fname: str, name: str, view: str, what: str | None, title: str | None) -> dict[str, Any]:
    """One PNG of a scenario (with its layout or the knife's analysis); its entry in ``renders``."""
    viz = _viz()
    out = demo.run.out
    with_layout = what == "layout" and name in demo.layouts
    rng, note = _scale_for(name, demo.gravs)
    viz.png.render(
        demo.gravs[name],
        obj=demo.obj_of(name),
        hand=False if what == "analysis" else demo.grasps[name],
        layout=demo.layouts[name] if with_layout else None,
        analysis=(out / "knife-analysis") if what == "analysis" else None,
        view=view,
        size=(1000, 750),
        out=demo.run.path(fname),
        title=title or SCENARIOS[name][3],
        cost_range_deg=rng,
        scale_note=note,
    )
    shown = viz.png.render_info(out / fname)
    return {
        "file": fname,
        "scenario": name,
        "status": "ok",
        "reason": None,
        "layout": with_layout,
        "analysis": what == "analysis",
        "cost_range_deg": shown.get("cost_range_deg"),
        "scale": note,
        "view": shown.get("view"),
        "widgets_visible": shown.get("widgets_visible"),
        "widgets_total": shown.get("widgets_total"),
    }


def _render_step(demo: _Demo, analysis_info: dict[str, Any]) -> list[dict[str, Any]]:
    """Step 8: the PNGs of :data:`_RENDERS` (skipped for a failed scenario or analysis)."""
    run = demo.run
    run.step("renders")
    renders: list[dict[str, Any]] = []
    for fname, name, view, what, title in _RENDERS:
        if name not in demo.gravs:
            renders.append(
                {"file": None, "scenario": name, "status": "skipped", "reason": f"the {name} scenario failed."}
            )
            continue
        if what == "analysis" and analysis_info["status"] != "ok":
            run.forget(fname)
            renders.append(
                {"file": None, "scenario": name, "status": "skipped", "reason": "the knife analysis failed."}
            )
            continue
        t0 = time.perf_counter()
        try:
            renders.append(_render_one(demo, fname, name, view, what, title))
            demo.rows[name]["files"].append(fname)
        except Exception as exc:  # noqa: BLE001
            run.forget(fname)
            renders.append(
                {"file": None, "scenario": name, "status": "failed", "reason": run.problem(f"render {fname}", exc)}
            )
        demo.rows[name]["seconds"] = round(demo.rows[name]["seconds"] + time.perf_counter() - t0, 2)
    run.finish_step()
    return renders


def _report_step(demo: _Demo, analysis_info, comparison, renders) -> dict[str, Any]:
    """Step 9: one interactive report of the whole scenario; its summary entry."""
    run = demo.run
    run.step("report")
    report_info: dict[str, Any] = {"status": "skipped", "file": None, "reason": None}
    if "knife" in demo.gravs:
        try:
            report_info = _write_report(demo, analysis_info, comparison, renders)
        except Exception as exc:  # noqa: BLE001
            run.forget("report.html")
            report_info = {"status": "failed", "file": None, "reason": run.problem("report", exc)}
    else:
        run.forget("report.html")
        report_info["reason"] = "the knife scenario failed."
    run.finish_step()
    return report_info


def _settings(step_deg: float, backend: str, lay_settings: dict[str, Any]) -> dict[str, Any]:
    """The ``settings`` entry of the summary."""
    return {
        "hand": HAND,
        "injury": {
            "finger": INJURY[0],
            "at_joint": INJURY[1],
            "description": f"{INJURY[0]} amputated at the {INJURY[1]}: half of the finger removed",
        },
        "step_deg": step_deg,
        "backend": backend,
        "export_frame": "unity",
        "layout": lay_settings,
        "widgets": "widgets.json",
    }


def _output_folder(out_dir: str | Path, step_deg: float) -> Path:
    """The checked output folder (created); a bad step or a file in the way is a sentence."""
    if not (isinstance(step_deg, (int, float)) and math.isfinite(step_deg) and 0 < step_deg <= 45):
        raise GravError(f"the demo's joint step must be more than 0 and at most 45 degrees (got {step_deg}).")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise GravError(f"the demo output {out} exists and is not a folder.")
    out.mkdir(parents=True, exist_ok=True)
    return out


def run_demo(
    out_dir: str | Path = "demo-out",
    progress: Callable[[int, int], None] | None = None,
    log: Callable[[str], None] | None = None,
    step_deg: float = 5.0,
    backend: str = "fast",
    layout_settings: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the workshop scenario and write every artefact to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder (created). Files of an earlier run are overwritten; files of a scenario
        that fails this time are removed, so the folder matches ``summary.json``.
    progress : callable(done, total), optional
        Progress of the whole run: 100 units per step (11 steps); the simulations report
        within their step, every step ends on a multiple of 100.
    log : callable(str), optional
        Called with the name of each step as it starts (the CLI shows it next to the bar).
    step_deg : float
        Joint lattice step of the simulations, degrees (default 5).
    backend : {"fast", "exact"}
        Simulation backend (default ``fast``; ``exact`` takes minutes).
    layout_settings : dict, optional
        Extra constraints for ``optimize_layout`` (default :data:`LAYOUT_SETTINGS`).

    Returns
    -------
    dict
        The ``summary.json`` document: ``format``, ``ok`` (the knife scenario worked),
        ``out_dir``, ``seconds``, ``compile_seconds`` and ``compile_cpu_seconds`` (wall and CPU
        time of loading or, on the very first run, compiling the simulation kernels), ``settings``, ``scenarios`` (one row per scenario with
        ``name``, ``status`` ("ok" | "failed"), ``reason``, ``free_fingers``, ``points``,
        ``volume_cm3`` (the GraV's volume, 2 mm voxels), ``volumes_cm3`` (per free finger),
        ``volume_change_pct`` (the injured knife: per finger and ``hand``, % against the healthy
        knife; None elsewhere), ``widgets_placed``, ``layout``, ``seconds``,
        ``files``), ``analysis``, ``comparison``, ``renders``, ``report``, ``problems``
        (every step that failed, with its reason) and ``files`` (every file written, relative
        to ``out_dir``).
    """
    t_start = time.perf_counter()
    out = _output_folder(out_dir, step_deg)
    lay_settings = dict(LAYOUT_SETTINGS if layout_settings is None else layout_settings)
    run = _Run(out, progress, log)
    demo = _Demo(run, step_deg, backend)

    compile_seconds, compile_cpu_seconds = _compile_kernels(demo)  # 0: the compiled kernels
    demo.scenario("knife", lambda: demo.template_grasp("knife"))  # 1-2: the knife, healthy and injured
    demo.scenario("knife-injured", demo.injured_grasp)
    analysis_info = _knife_analysis(demo)  # 3: the knife's analysis folder
    comparison = _comparison_step(demo)  # 4: healthy vs injured
    _layout_step(demo, lay_settings)  # 5: the four widgets, healthy and injured
    # 6-7: fork and pitcher (lean: GraV, exports and a render, no analysis or layout)
    demo.scenario("fork", lambda: demo.template_grasp("fork"))
    demo.scenario("pitcher", lambda: demo.template_grasp("pitcher"))

    # 7b: co-movement (issue 17): the workshop widgets on the fork's ring grip, where the
    # ring and the little are free and move together (the paper's P3), without and with the
    # co-movement constraint
    run.step("co-movement")
    fork = demo.obj_of("fork") if "fork" in demo.gravs else None
    comovement_info = _comovement_case(run, demo.gravs.get("fork"), fork, lay_settings)
    run.finish_step()

    renders = _render_step(demo, analysis_info)  # 8
    report_info = _report_step(demo, analysis_info, comparison, renders)  # 9

    # 10: summary
    run.step("summary")
    run.path("summary.json")
    rows = demo.rows
    summary = {
        "format": SUMMARY_FORMAT,
        "ok": rows.get("knife", {}).get("status") == "ok",
        "out_dir": str(out),
        "seconds": round(time.perf_counter() - t_start, 2),
        "compile_seconds": compile_seconds,
        "compile_cpu_seconds": compile_cpu_seconds,
        "settings": _settings(step_deg, backend, lay_settings),
        "scenarios": [rows[n] for n in SCENARIOS if n in rows],
        "analysis": analysis_info,
        "comparison": comparison,
        "comovement": comovement_info,
        "renders": renders,
        "report": report_info,
        "problems": run.problems,
        "files": sorted(run.files),
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=_plain) + "\n")
    run.finish_step()
    return summary
