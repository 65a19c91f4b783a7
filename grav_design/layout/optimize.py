"""optimize_layout: place a widget list inside a GraV (objective, constraints, diagnosis, output).

Constraints (all lengths mm where a person types them)
------------------------------------------------------
* reachability: every footprint sample lies in the assigned finger's field (air) or on its
  haptic patch (surface); see :mod:`grav_design.layout.candidates`;
* spacing: for widgets ``w``, ``v``: ``|p_w - p_v| >= min_spacing_mm + R_w + R_v``, with ``R``
  the radius of the smallest circle around the footprint (``d/2``, slider ``hypot(l, w)/2``);
* rest clearance: for every finger's rest fingertip ``r_f``: ``|p_w - r_f| >= rest_clearance_mm + R_w``;
* forbid blockers: no footprint sample inside a ``forbid`` blocker;
* cost: ``cost_deg <= max_cost_deg`` (per widget, or for all);
* co-movement (``comovement``, default the hand spec's, ``typical``): for widget ``w`` on a
  candidate, the fingertips of the other free fingers that move along (at the candidate's
  configuration and along the straight joint-space path to it; see
  :mod:`grav_design.layout.comovement`) are its shadows, and every other widget ``v`` keeps
  ``|p_v - shadow| >= min_spacing_mm + R_v`` ("accidental activation");
* one widget per candidate; order rules ``(p_after - p_before) . axis >= gap_mm``.

Objective: ``sum_w priority_w * term_w`` with ``n = cost_deg / cost_scale_deg`` (``cost_scale_deg``
= the GraV's largest cost, so ``n`` is in [0, 1] and degrees weigh the same on every finger);
``easy``: ``term = n``; ``guarded``: ``term`` = distance of ``n`` to the band ``[lo, hi]``
(default [0.35, 0.65]; 0 inside the band).
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from grav_design.analysis.haptics import HapticSurfaces
from grav_design.errors import GravError
from grav_design.grav import GraV
from grav_design.hand.comovement import FLEXION_DOFS, comovement_matrix, describe
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS
from grav_design.io.atomic import atomic_write_text
from grav_design.io.kinds import check_data_kind
from grav_design.io.userfile import read_json
from grav_design.layout.candidates import (
    DIGITS,
    CandidateSet,
    SurfacePatch,
    air_candidates,
    all_rest_fingertips,
    digits_of,
    finger_fields,
    footprint_reach,
    grasp_context,
    parse_forbid,
    surface_candidates,
    surface_patches,
)
from grav_design.layout.comovement import from_grav
from grav_design.layout.diagnose import FILTERS, LayoutInfeasible, diagnose, time_limit_error
from grav_design.layout.model import LayoutModel
from grav_design.layout.widgets import Widget, coerce_widgets
from grav_design.objects.reload import ObjectMissing, object_from_metadata
from solvers.placement import PlacementResult, solve_placement

DEFAULTS: dict[str, Any] = {
    "min_spacing_mm": 15.0,
    "rest_clearance_mm": 10.0,
    "time_limit_s": 10.0,
    "max_candidates": 5000,
    "voxel_mm": 2.0,
    "reach_tolerance_mm": None,
    "guarded_band": (0.35, 0.65),
    "max_cost_deg": None,
    "contact_tolerance_mm": 1.5,
    "forbid": (),
    "comovement": None,
}
#: A widget list longer than this is refused at once (the model and its checks grow as W^2).
MAX_WIDGETS = 1000
#: Share of the time left after building that the solve may use (the rest explains a failure).
DIAGNOSIS_SHARE = 0.7
#: Old keyword names without units, still accepted with a DeprecationWarning.
DEPRECATED_NAMES = {
    "time_limit": "time_limit_s",
    "min_spacing": "min_spacing_mm",
    "rest_clearance": "rest_clearance_mm",
}
#: How far past ``time_limit_s`` a layout may end on an idle machine: the stages check the one
#: deadline between steps, and a step that cannot be interrupted (one candidate filter over all
#: positions, one LP, cvxpy's compile of the MILP) is only started when it should end in time.
DEADLINE_MARGIN_S = 1.0


@dataclass
class PlacedWidget:
    """One placed widget (positions in the object frame)."""

    name: str
    finger: str
    position_mm: list[float]
    normal: list[float]
    cost_deg: float
    to_boundary_mm: float | None  # None: no distance (a surface patch with no untouched samples)
    to_nearest_widget_mm: float | None
    to_rest_mm: float
    kind: str
    size_mm: Any
    placement: str
    intent: str
    priority: float
    axis: list[float]
    objective_term: float
    co_moved: list[dict[str, Any]] = field(default_factory=list)
    midas_risk: float | None = None
    configuration_deg: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "finger": self.finger,
            "position_mm": self.position_mm,
            "normal": self.normal,
            "cost_deg": self.cost_deg,
            "to_boundary_mm": self.to_boundary_mm,
            "to_nearest_widget_mm": self.to_nearest_widget_mm,
            "to_rest_mm": self.to_rest_mm,
            "kind": self.kind,
            "size_mm": self.size_mm,
            "placement": self.placement,
            "intent": self.intent,
            "priority": self.priority,
            "axis": self.axis,
            "objective_term": self.objective_term,
            "co_moved": [dict(c) for c in self.co_moved],
            "midas_risk": self.midas_risk,
            "configuration_deg": dict(self.configuration_deg),
        }


@dataclass(eq=False, repr=False)
class Layout:
    """The result of :func:`optimize_layout`.

    Attributes
    ----------
    widgets : list of PlacedWidget
    objective : float, sum of priority x intent term (dimensionless)
    optimal : bool, proven optimal by the MILP (False: heuristic / time limit)
    gap : float or None, relative optimality gap (0 when proven optimal)
    seconds : float, wall time of the whole optimisation
    constraints : dict, the values used
    method : str, "milp" or "heuristic" (where the returned layout came from)
    status : str
    notes : list of str
    """

    widgets: list[PlacedWidget]
    objective: float
    optimal: bool
    gap: float | None
    seconds: float
    constraints: dict[str, Any]
    method: str = "milp"
    status: str = ""
    notes: list[str] = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        """Short: ``<Layout 4 widgets (next, back, recipe, video), optimal, objective 3.2>``."""
        names = ", ".join(w.name for w in self.widgets)
        state = "optimal" if self.optimal else (f"gap {self.gap:.3g}" if self.gap is not None else "not proven optimal")
        return f"<Layout {len(self.widgets)} widget{'' if len(self.widgets) == 1 else 's'} ({names}), {state}, objective {self.objective:.4g}>"

    def to_dict(self) -> dict[str, Any]:
        """The layout JSON (keys fixed by issue 5, plus ``method``, ``status``, ``notes``, ``stats``)."""
        return {
            "widgets": [w.to_dict() for w in self.widgets],
            "objective": self.objective,
            "optimal": bool(self.optimal),
            "gap": self.gap,
            "seconds": self.seconds,
            "constraints": self.constraints,
            "method": self.method,
            "status": self.status,
            "notes": list(self.notes),
            "stats": self.stats,
            "frame": "object",
            "units": {"position_mm": "mm", "cost_deg": "degrees"},
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the layout JSON atomically; returns the path."""
        return atomic_write_text(path, self.to_json() + "\n")

    def widget(self, name: str) -> PlacedWidget:
        for w in self.widgets:
            if w.name == name:
                return w
        raise GravError(f"the layout has no widget '{name}'.")

    def summary_table(self):
        """A rich Table: one row per widget, with units in the headers."""
        from rich.table import Table

        gap = "n/a" if self.gap is None else f"{100 * self.gap:.3g} %"
        title = (
            f"Layout: objective {self.objective:.4f}, {'proven optimal' if self.optimal else 'not proven optimal'}"
            f" (gap {gap}, {self.method}), {self.seconds:.2f} s"
        )
        t = Table(title=title)
        for col in (
            "widget",
            "kind",
            "finger",
            "placement",
            "position mm (object frame)",
            "cost deg",
            "to boundary mm",
            "to nearest widget mm",
            "to rest mm",
        ):
            t.add_column(col, justify="right" if "mm" in col or "deg" in col else "left")
        for w in self.widgets:
            t.add_row(
                w.name,
                w.kind,
                w.finger,
                w.placement,
                "(" + ", ".join(f"{c:.1f}" for c in w.position_mm) + ")",
                f"{w.cost_deg:.1f}",
                "-" if w.to_boundary_mm is None else f"{w.to_boundary_mm:.1f}",
                "-" if w.to_nearest_widget_mm is None else f"{w.to_nearest_widget_mm:.1f}",
                f"{w.to_rest_mm:.1f}",
            )
        return t


def load_layout_dict(path: str | os.PathLike) -> dict[str, Any]:
    """Read a layout JSON written by :meth:`Layout.save` (as a dict)."""
    p = Path(path)
    data = read_json(p, "layout file")
    check_data_kind(data, str(p), "a layout file")
    if not isinstance(data, dict) or "widgets" not in data:
        raise GravError(f"{p} is not a layout file (no 'widgets').")
    return data


def _number(p: dict[str, Any], k: str, low: float, high: float, low_open: bool = False) -> float:
    """``p[k]`` as a finite float in ``[low, high]`` (``(low, high]`` with ``low_open``), or one sentence."""
    v = p[k]
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise GravError(f"{k} must be a number, got {str(v)[:40]!r}.") from None
    if isinstance(v, bool) or not math.isfinite(x) or x > high or (x <= low if low_open else x < low):
        what = f"{'above' if low_open else 'at least'} {low:g} and at most {high:g}"
        raise GravError(f"{k} must be a finite number {what}, got {x:g}.")
    return x


#: Upper bounds of the numbers a person types (plausible, far above any real use).
_LIMITS = {
    "min_spacing_mm": 1000.0,
    "rest_clearance_mm": 1000.0,
    "time_limit_s": 86_400.0,
    "voxel_mm": 100.0,
    "reach_tolerance_mm": 100.0,
    "max_cost_deg": 100_000.0,
    "contact_tolerance_mm": 100.0,
}


def _params(constraints: dict[str, Any]) -> dict[str, Any]:
    """The constraint values (defaults filled in), each checked finite and in range."""
    p = dict(DEFAULTS)
    for k, v in constraints.items():
        if k not in DEFAULTS:
            raise GravError(f"unknown layout constraint '{str(k)[:60]}'; known: {', '.join(sorted(DEFAULTS))}.")
        p[k] = v
    for k in ("min_spacing_mm", "rest_clearance_mm", "contact_tolerance_mm"):
        p[k] = _number(p, k, 0.0, _LIMITS[k])
    p["time_limit_s"] = _number(p, "time_limit_s", 0.0, _LIMITS["time_limit_s"], low_open=True)
    mc = p["max_candidates"]
    if (
        isinstance(mc, bool)
        or not isinstance(mc, (int, float, np.integer))
        or not (1 <= mc <= 10_000_000)
        or int(mc) != mc
    ):
        raise GravError(f"max_candidates must be a whole number from 1 to 10000000, got {str(mc)[:40]}.")
    p["max_candidates"] = int(mc)
    p["voxel_mm"] = _number(p, "voxel_mm", 0.0, _LIMITS["voxel_mm"], low_open=True)
    if p["reach_tolerance_mm"] is not None:
        p["reach_tolerance_mm"] = _number(p, "reach_tolerance_mm", 0.0, _LIMITS["reach_tolerance_mm"])
    try:
        lo, hi = (float(x) for x in p["guarded_band"])
    except (TypeError, ValueError):
        raise GravError("guarded_band must be two fractions [lo, hi] of the cost scale.") from None
    if not (0 <= lo <= hi <= 1):
        raise GravError(f"guarded_band must be two fractions 0 <= lo <= hi <= 1 of the cost scale, got [{lo}, {hi}].")
    p["guarded_band"] = (lo, hi)
    if p["max_cost_deg"] is not None:
        p["max_cost_deg"] = _number(p, "max_cost_deg", 0.0, _LIMITS["max_cost_deg"])
    if p["comovement"] is not None:
        comovement_matrix(p["comovement"])  # one sentence on a bad preset or table
    return p


def _resolve_mesh(grav: GraV, mesh):
    if mesh is not None:
        return mesh
    o = _resolve_object(grav)
    return None if o is None else o.mesh


def _resolve_object(grav: GraV):
    """The GraV's object (hash checked: a changed object is a sentence), or None when it cannot be loaded."""
    try:
        return object_from_metadata(grav)
    except ObjectMissing:  # the layout goes on without the object (air candidates; a note says so)
        return None


def _out_of_time(p: dict[str, Any], what: str) -> LayoutInfeasible:
    return time_limit_error(p["time_limit_s"], while_=what)


def _check_time(p: dict[str, Any], deadline: float, what: str) -> None:
    """Stop building with the time-limit sentence once the deadline has passed."""
    if time.perf_counter() > deadline:
        raise _out_of_time(p, what)


def _widget_fingers(widgets: list[Widget], fields) -> list[list[str]]:
    """Per widget, its fingers (the GraV's free fingers by default; set on the widget); a pinch needs its targets."""
    free = [f for f in fields if f in FINGERS]
    widget_fingers: list[list[str]] = []
    for w in widgets:
        if w.fingers is None:
            w.fingers = list(free)
        widget_fingers.append(w.fingers)
        for f in w.fingers:
            if "+" in f and f not in fields:
                t, g = f.split("+")
                raise GravError(
                    f"widget '{w.name}' is a {f} pinch, but this GraV has no {t}:{g} pinch targets "
                    f"(both digits must be free; simulate with --opposition {t}:{g})."
                )
    return widget_fingers


def _build(
    grav: GraV, widgets: list[Widget], p: dict[str, Any], mesh, patches, progress, deadline: float = float("inf")
) -> LayoutModel:
    if len(grav) == 0:
        raise GravError("the GraV has no points, so there is nowhere to place widgets.")
    if len(widgets) > MAX_WIDGETS:
        raise LayoutInfeasible(
            f"the widget list has {len(widgets)} widgets; a layout places at most {MAX_WIDGETS} "
            "(split the list into groups).",
            "size",
        )
    notes: list[str] = []
    voxel = p["voxel_mm"] / 1000.0
    tol = None if p["reach_tolerance_mm"] is None else float(p["reach_tolerance_mm"]) / 1000.0
    fields = finger_fields(grav, voxel, tol)
    _check_time(p, deadline, "the fingers' reachable fields were computed")
    # rest clearance is from every finger's rest fingertip (hand model), not only the free fingers'
    rests, rest_note = all_rest_fingertips(grav)
    if rest_note:
        notes.append(rest_note)
    widget_fingers = _widget_fingers(widgets, fields)
    used = [f for f in DIGITS if any(f in wf for wf in widget_fingers) and f in fields]
    want_air = any(w.placement in ("air", "any") for w in widgets)
    want_surface = any(w.placement in ("surface", "any") for w in widgets)
    parts = []
    if want_air:
        parts.append(air_candidates(fields, used, p["max_candidates"]))
        _check_time(p, deadline, "the candidate positions were computed")
    pt: dict[str, SurfacePatch] = {}
    if want_surface:
        if isinstance(patches, HapticSurfaces):  # from the analysis
            pt = surface_patches(grav, patches.mesh, used, haptics=patches)
        elif patches is not None:
            pt = dict(patches)
        else:
            m = _resolve_mesh(grav, mesh)
            if m is None:
                needs = [w.name for w in widgets if w.placement == "surface"]
                if needs:
                    raise GravError(
                        f"widget '{needs[0]}' asks for placement 'surface' but no object mesh is available "
                        "(pass mesh=..., or use placement 'air')."
                    )
                notes.append("no object mesh is available, so 'any' widgets were placed in the air only")
            else:
                pt = surface_patches(
                    grav,
                    m,
                    used,
                    contact_tolerance_m=p["contact_tolerance_mm"] / 1000.0,
                    obj=_resolve_object(grav) if mesh is None else None,
                )
        _check_time(p, deadline, "the haptic surface patches were computed")
        if pt:
            parts.append(surface_candidates(pt, used, p["max_candidates"]))
    cands = CandidateSet.concat(parts)
    if progress:
        progress(1, 3)
    C = len(cands)
    _check_time(p, deadline, "the candidate positions were computed")
    for f in used:  # the fields' distance grids for the output's to_boundary_mm, inside the limit too
        if want_air and f in fields:
            fields[f].distance_to_boundary(fields[f].points[:1], voxel)
            _check_time(p, deadline, f"the {f}'s distance grid was computed")
    blockers = list(grav.metadata.get("blockers") or []) + list(p["forbid"] or [])
    shapes, bnotes = parse_forbid(blockers, obj=lambda: _resolve_object(grav))  # the object only for faces blockers
    notes.extend(bnotes)
    all_rest = np.array([rests[f] for f in rests]) if rests else np.zeros((0, 3))
    d_rest = (
        np.min(np.linalg.norm(cands.positions[:, None, :] - all_rest[None], axis=2), axis=1)
        if len(all_rest) and C
        else np.full(C, np.inf)
    )
    costs = [grav.cost.max()] if len(grav) else [1.0]
    cost_scale = float(max(costs[0], 1e-9))
    lo, hi = p["guarded_band"]
    masks: dict[str, list[np.ndarray]] = {k: [] for k in FILTERS}
    allowed, coef, axes = [], [], []
    reach_cache: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    n_cost = cands.cost / cost_scale
    for wi, w in enumerate(widgets):
        _check_time(p, deadline, f"the model was built ({wi} of {len(widgets)} widgets)")
        fmask = np.isin(cands.finger, [DIGITS.index(f) for f in widget_fingers[wi] if f in DIGITS])
        if w.placement == "air":
            pmask = ~cands.surface
        elif w.placement == "surface":
            pmask = cands.surface.copy()
        else:
            pmask = np.ones(C, dtype=bool)
        key = (w.kind, w.size_mm if not isinstance(w.size_mm, list) else tuple(w.size_mm))
        if key not in reach_cache:
            reach_cache[key] = footprint_reach(cands, fields, pt, shapes, w)
        reach, forbid_ok = reach_cache[key][0], reach_cache[key][1]
        axes.append(reach_cache[key][2])
        R = w.radius_mm / 1000.0
        rmask = d_rest >= p["rest_clearance_mm"] / 1000.0 + R - 1e-12
        mc = w.max_cost_deg if w.max_cost_deg is not None else p["max_cost_deg"]
        cmask = np.ones(C, dtype=bool) if mc is None else cands.cost <= mc + 1e-9
        for k, m in zip(FILTERS, (fmask, pmask, reach, rmask, forbid_ok, cmask)):
            masks[k].append(m)
        ok = fmask & pmask & reach & rmask & forbid_ok & cmask
        idx = np.flatnonzero(ok)
        allowed.append(idx)
        if w.intent == "easy":
            term = n_cost[idx]
        else:
            term = np.maximum(0.0, lo - n_cost[idx]) + np.maximum(0.0, n_cost[idx] - hi)
        coef.append(w.priority * term)
    if progress:
        progress(2, 3)
    s = p["min_spacing_mm"]
    radii = np.array([w.radius_mm for w in widgets], dtype=np.float64)
    min_dist = (s + radii[:, None] + radii[None, :]) / 1000.0  # vectorised (no W^2 Python loop)
    np.fill_diagonal(min_dist, 0.0)
    index = {w.name: i for i, w in enumerate(widgets)}
    order = []
    for i, w in enumerate(widgets):
        for r in w.after:
            order.append((index[r.widget], i, np.asarray(r.axis, dtype=float), r.gap_mm / 1000.0))
    model = LayoutModel(
        widgets,
        cands,
        fields,
        pt,
        rests,
        masks,
        allowed,
        coef,
        axes,
        min_dist,
        order,
        cost_scale,
        p,
        shapes,
        notes,
        grav=grav,
    )
    _check_time(p, deadline, "the model was built")
    _add_comovement(model, grav, radii, deadline)
    return model


def _add_comovement(model: LayoutModel, grav: GraV, radii_mm: np.ndarray, deadline: float) -> None:
    """Shadows (co-moved fingertips) of every candidate any widget may use; see the module docstring."""
    p = model.params
    cands = model.cands
    try:
        ctx = grasp_context(grav)
    except (GravError, ValueError, TypeError, KeyError) as exc:
        if p["comovement"] not in (None, "none"):
            model.notes.append(f"co-movement was not modelled: {str(exc).rstrip('.')}")
        model.comovement = {"preset": "none", "source": "no hand model in the GraV's metadata", "matrix": {}}
        return
    value = p["comovement"] if p["comovement"] is not None else getattr(ctx.hand.spec, "comovement", "typical")
    E = comovement_matrix(value)
    model.comovement = describe(value)
    if not E.any() or len(cands) == 0:
        return
    cm = from_grav(grav, E, ctx)
    model.comove = cm
    model.notes.extend(cm.notes)
    used = np.unique(np.concatenate([a for a in model.allowed if len(a)] or [np.zeros(0, np.int64)]))
    src = cands.source
    assert src is not None, "CandidateSet.__post_init__ sets source"
    missing = used[src[used] < 0]
    if len(missing):  # surface candidates: the finger's nearest GraV point gives the configuration
        for fi in np.unique(cands.finger[missing]):
            ff = model.fields[DIGITS[int(fi)]]
            sel = missing[cands.finger[missing] == fi]
            _, k = ff.tree.query(cands.positions[sel], k=1)
            src[sel] = ff.index[k]
    _check_time(p, deadline, "the co-movement was modelled")
    q = grav.joint_angles[src[used]].astype(np.float64)
    moving = [digits_of(DIGITS[int(f)]) for f in cands.finger[used]]
    pts, own, fin = cm.shadows(q, moving)
    model.shadows = (pts, used[own], fin)
    model.shadow_dist = (p["min_spacing_mm"] + radii_mm) / 1000.0


def optimize_layout(
    grav: GraV,
    widgets,
    *,
    mesh=None,
    patches=None,
    progress: Callable[[int, int], None] | None = None,
    min_spacing_mm: float = DEFAULTS["min_spacing_mm"],
    rest_clearance_mm: float = DEFAULTS["rest_clearance_mm"],
    time_limit_s: float = DEFAULTS["time_limit_s"],
    max_candidates: int = DEFAULTS["max_candidates"],
    voxel_mm: float = DEFAULTS["voxel_mm"],
    reach_tolerance_mm: float | None = DEFAULTS["reach_tolerance_mm"],
    guarded_band: tuple[float, float] = DEFAULTS["guarded_band"],
    max_cost_deg: float | None = DEFAULTS["max_cost_deg"],
    contact_tolerance_mm: float = DEFAULTS["contact_tolerance_mm"],
    forbid=DEFAULTS["forbid"],
    comovement: Any = DEFAULTS["comovement"],
    deadline: float | None = None,
    **deprecated: Any,
) -> Layout:
    """Place widgets in a GraV: exact MILP (cvxpy + HiGHS) with a heuristic fallback.

    Parameters
    ----------
    grav : GraV
    widgets : path to a widget file, a list of :class:`Widget` / dicts, or the file's dict
    mesh : trimesh.Trimesh, optional, the object (object frame, metres) for ``surface`` widgets;
        defaults to the object named in the GraV metadata when the objects module can load it
    patches : HapticSurfaces (from :func:`grav_design.analysis.haptics.haptic_surfaces`, e.g. an
        analysis already run) or dict finger -> SurfacePatch, optional: the touchable surface for
        ``surface`` widgets; computed from ``mesh`` when not given
    progress : callable(done, total), optional
    min_spacing_mm : float, default 15
        Clear space between two widgets' footprint circles (mm).
    rest_clearance_mm : float, default 10
        Clear space between a widget's footprint circle and every rest fingertip (mm).
    time_limit_s : float, default 10
        Seconds for everything: building the candidates and the model, solving, and naming the
        binding constraint of a failure (ends within about :data:`DEADLINE_MARGIN_S` of it).
    max_candidates : int, default 5000
        Candidate positions over all fingers (thinned from ``voxel_mm`` voxels).
    voxel_mm : float, default 2
    reach_tolerance_mm : float, optional
        How far outside the GraV's points a footprint sample may lie (default: the GraV's
        sampling spacing).
    guarded_band : (lo, hi), default (0.35, 0.65)
        The cost band of ``guarded`` widgets, as fractions of ``cost_scale_deg``.
    max_cost_deg : float, optional
        Highest cost for every widget (a widget's own ``max_cost_deg`` wins).
    contact_tolerance_mm : float, default 1.5
        Distance from the object at which a fingertip touches it (haptic patches).
    forbid : list, optional
        Extra forbid blockers (see :func:`grav_design.layout.candidates.parse_forbid`).
    comovement : str or dict, optional
        Co-movement preset or table (default: the hand spec's, ``typical``); ``"none"`` turns
        it off.
    deadline : float, optional
        An absolute ``time.perf_counter()`` value to finish by when it comes before
        ``time_limit_s`` from now (e.g. a command that already spent time reading its files).
    **deprecated
        ``time_limit``, ``min_spacing`` and ``rest_clearance`` (the old names without units) are
        still accepted with a DeprecationWarning; any other keyword is refused with a sentence.

    Returns
    -------
    Layout

    Raises
    ------
    LayoutInfeasible
        (a GravError) when no layout exists; the sentence names the binding constraint.
    GravError
        On bad input (unknown constraint, bad widget list, surface widget without a mesh).

    Examples
    --------
    Two buttons on the synthetic, GraV-like cloud (no hand simulation needed):

    >>> from grav_design.layout.synthetic import synthetic_grav
    >>> grav = synthetic_grav(step_deg=10.0)
    >>> layout = optimize_layout(grav, [{"name": "next", "fingers": ["thumb"]},
    ...                                 {"name": "back", "fingers": ["index"]}],
    ...                          max_candidates=200, min_spacing_mm=12, time_limit_s=30)
    >>> [(w.name, w.finger) for w in layout.widgets]
    [('next', 'thumb'), ('back', 'index')]
    >>> layout.optimal, layout.constraints["min_spacing_mm"]
    (True, 12.0)
    >>> all(w.to_nearest_widget_mm >= 12 for w in layout.widgets)
    True
    """
    t0 = time.perf_counter()
    ws = coerce_widgets(widgets)
    given = {
        "min_spacing_mm": min_spacing_mm,
        "rest_clearance_mm": rest_clearance_mm,
        "time_limit_s": time_limit_s,
        "max_candidates": max_candidates,
        "voxel_mm": voxel_mm,
        "reach_tolerance_mm": reach_tolerance_mm,
        "guarded_band": guarded_band,
        "max_cost_deg": max_cost_deg,
        "contact_tolerance_mm": contact_tolerance_mm,
        "forbid": forbid,
        "comovement": comovement,
    }
    for old, value in deprecated.items():
        if old not in DEPRECATED_NAMES:
            raise GravError(f"unknown layout constraint '{str(old)[:60]}'; known: {', '.join(sorted(DEFAULTS))}.")
        warnings.warn(
            f"optimize_layout({old}=...) is deprecated; use {DEPRECATED_NAMES[old]}=... (with its unit).",
            DeprecationWarning,
            stacklevel=2,
        )
        given[DEPRECATED_NAMES[old]] = value
    p = _params(given)
    # the time limit covers everything: reading the widgets (above), building the model, solving, and
    # explaining a failure; one deadline for all of it
    end = t0 + p["time_limit_s"]
    if deadline is not None:
        if not isinstance(deadline, (int, float)) or not math.isfinite(deadline):
            raise GravError("deadline must be a finite time.perf_counter() value.")
        end = min(end, float(deadline))
    model = _build(grav, ws, p, mesh, patches, progress, deadline=end)
    problem = model.problem([w.name for w in ws])
    remaining = end - time.perf_counter()
    if remaining <= 0.05:
        raise _out_of_time(p, "the model was built")
    # the solve gets 70 % of what is left; the rest is kept to name the binding constraint of
    # a failure (the diagnosis re-solves relaxed models within the same deadline) and to
    # write out the layout
    res = solve_placement(problem, time_limit=max(0.05, DIAGNOSIS_SHARE * remaining), deadline=end)
    if progress:
        progress(3, 3)
    if not res.feasible:
        if res.status == "infeasible" or any(len(a) == 0 for a in model.allowed):
            raise diagnose(model, p["time_limit_s"], deadline=end)
        # nothing found in time: relaxing the constraints one at a time often proves which one
        # binds (e.g. a spacing no finger can hold) even when the full model is too large
        found = diagnose(model, p["time_limit_s"], proven=False, deadline=end)
        if found.binding != "time_limit":
            raise found
        raise time_limit_error(p["time_limit_s"], res.status, widgets=[w.name for w in ws])
    return _assemble(model, res, time.perf_counter() - t0)


def _co_moved(
    model: LayoutModel, k: int, pos: np.ndarray, i: int
) -> tuple[list[dict[str, Any]], float | None, dict[str, float]]:
    """Co-moved fingertips of widget ``i`` on candidate ``k`` (at its configuration), its Midas risk, its angles."""
    c = model.cands
    src = int(c.source[k]) if c.source is not None else -1
    if model.grav is None or src < 0:
        return [], None, {}
    return _co_moved_entries(model.comove, model.grav, src, DIGITS[int(c.finger[k])], pos, i)


def _co_moved_entries(
    comove, grav: GraV, src: int, digit: str, pos: np.ndarray, i: int
) -> tuple[list[dict[str, Any]], float | None, dict[str, float]]:
    """``co_moved`` entries, ``midas_risk`` and ``configuration_deg`` of widget ``i`` (positions ``pos``, m)
    whose configuration is GraV row ``src`` of ``digit``."""
    q = grav.joint_angles[src].astype(np.float64)
    moving = digits_of(digit)
    config = {
        DOFS[d]: round(math.degrees(float(q[d])), 4)
        for f in moving
        for d in range(FINGER_DOFS[f].start, FINGER_DOFS[f].stop)
    }
    if comove is None:
        return [], None, config
    others = [j for j in range(len(pos)) if j != i]
    out = []
    for g, (tip, moved, a) in sorted(comove.tips(q[None], moving).items(), key=lambda kv: FINGERS.index(kv[0])):
        if not moved[0]:
            continue
        d = float(np.min(np.linalg.norm(pos[others] - tip[0], axis=1))) * 1000 if others else None
        out.append(
            {
                "finger": g,
                "tip_mm": [round(float(x) * 1000, 4) for x in tip[0]],
                "to_nearest_other_widget_mm": None if d is None else round(d, 3),
                "angles_deg": {DOFS[dd]: round(math.degrees(float(a[0, dd])), 4) for dd in FLEXION_DOFS[g]},
            }
        )
    dists = [e["to_nearest_other_widget_mm"] for e in out if e["to_nearest_other_widget_mm"] is not None]
    return out, (min(dists) if dists else None), config


def midas_report(grav: GraV, layout, comovement: Any = None) -> dict[str, dict[str, Any]]:
    """Co-moved fingertips of an existing layout (e.g. one made with ``comovement="none"``).

    Parameters
    ----------
    grav : the GraV the layout was made in
    layout : Layout or its dict
    comovement : preset or table (default: the hand spec's)

    Returns
    -------
    dict widget name -> {"co_moved": [...], "midas_risk": mm or None} (as in the layout JSON;
    the configuration of an air widget is the GraV point at its centre, of a surface widget
    the nearest point of its finger).
    """
    lay = layout.to_dict() if hasattr(layout, "to_dict") else layout
    ctx = grasp_context(grav)
    E = comovement_matrix(comovement if comovement is not None else getattr(ctx.hand.spec, "comovement", "typical"))
    cm = from_grav(grav, E, ctx) if E.any() else None
    ws = lay["widgets"]
    pos = np.array([w["position_mm"] for w in ws], dtype=np.float64).reshape(-1, 3) / 1000.0
    out = {}
    for i, w in enumerate(ws):
        digit = w["finger"]
        mask = grav.opposition_mask(digit) if "+" in digit else grav.finger_mask(digit)
        rows = np.flatnonzero(mask)
        if not len(rows):
            raise GravError(f"the layout's widget '{w['name']}' uses the {digit}, which has no points in this GraV.")
        src = int(rows[np.argmin(np.linalg.norm(grav.points[rows] - pos[i], axis=1))])
        entries, midas, _ = _co_moved_entries(cm, grav, src, digit, pos, i)
        out[w["name"]] = {"co_moved": entries, "midas_risk": midas}
    return out


def _assemble(model: LayoutModel, res: PlacementResult, seconds: float) -> Layout:
    ws = model.widgets
    c = model.cands
    pos = c.positions[res.assign]
    placed = []
    all_rest = np.array(list(model.rests.values()))
    voxel = model.params["voxel_mm"] / 1000.0
    for i, w in enumerate(ws):
        k = int(res.assign[i])
        f = DIGITS[int(c.finger[k])]
        others = [j for j in range(len(ws)) if j != i]
        d_near = float(np.min(np.linalg.norm(pos[others] - pos[i], axis=1))) * 1000 if others else None
        d_rest = float(np.min(np.linalg.norm(all_rest - pos[i], axis=1))) * 1000
        if c.surface[k]:
            un = model.patches[f].untouched
            d_b = float(np.min(np.linalg.norm(un - pos[i], axis=1))) * 1000 if len(un) else float("inf")
        else:
            d_b = float(model.fields[f].distance_to_boundary(pos[i][None], voxel)[0]) * 1000
        j = int(np.flatnonzero(model.allowed[i] == k)[0])
        co_moved, midas, config = _co_moved(model, k, pos, i)
        placed.append(
            PlacedWidget(
                name=w.name,
                finger=f,
                position_mm=[round(float(x) * 1000, 4) for x in pos[i]],
                normal=[round(float(x), 6) for x in c.normals[k]],
                cost_deg=round(float(c.cost[k]), 4),
                to_boundary_mm=round(d_b, 3) if math.isfinite(d_b) else None,
                to_nearest_widget_mm=None if d_near is None else round(d_near, 3),
                to_rest_mm=round(d_rest, 3),
                kind=w.kind,
                size_mm=list(w.size_mm) if isinstance(w.size_mm, tuple) else w.size_mm,
                placement="surface" if c.surface[k] else "air",
                intent=w.intent,
                priority=w.priority,
                axis=[round(float(x), 6) for x in model.axes[i][k]],
                objective_term=float(model.coef[i][j]),
                co_moved=co_moved,
                midas_risk=midas,
                configuration_deg=config,
            )
        )
    p = model.params
    constraints = {
        "min_spacing_mm": p["min_spacing_mm"],
        "spacing_rule": "centre distance >= min_spacing_mm + R_a + R_b (R = footprint circle radius: d/2, slider hypot(l, w)/2)",
        "rest_clearance_mm": p["rest_clearance_mm"],
        "rest_rule": "centre distance to every rest fingertip >= rest_clearance_mm + R",
        "time_limit_s": p["time_limit_s"],
        "max_candidates": p["max_candidates"],
        "candidates": int(len(c)),
        "voxel_mm": p["voxel_mm"],
        "reach_tolerance_mm": {f: round(ff.tolerance * 1000, 4) for f, ff in model.fields.items()},
        "guarded_band": list(p["guarded_band"]),
        "cost_scale_deg": model.cost_scale,
        "max_cost_deg": p["max_cost_deg"],
        "max_cost_deg_per_widget": {w.name: w.max_cost_deg for w in ws if w.max_cost_deg is not None},
        "forbid_blockers": len(model.forbid_shapes),
        "order": [
            {"before": ws[b].name, "after": ws[a].name, "axis": [float(x) for x in ax], "gap_mm": g * 1000}
            for b, a, ax, g in model.order
        ],
        "rest_fingertips_mm": {f: [round(float(x) * 1000, 3) for x in r] for f, r in model.rests.items()},
        "comovement": model.comovement,
        "comovement_rule": (
            "centre distance from every co-moved fingertip of another widget's configuration (and "
            "along the straight joint-space path to it) >= min_spacing_mm + R"
        ),
    }
    stats = {
        "pairs": int(sum(len(a) for a in model.allowed)),
        "pairs_after_pruning": int(res.pairs_kept),
        "milp_rounds": int(res.iterations),
        "bound": res.bound,
    }
    assert res.objective is not None, "only a feasible result is assembled, and it has an objective"
    return Layout(
        placed,
        float(res.objective),
        bool(res.optimal),
        res.gap,
        round(seconds, 4),
        constraints,
        res.method,
        res.status,
        list(model.notes),
        stats,
    )
