"""Why a layout is infeasible: the binding constraint, found by relaxing constraints one at a time.

:func:`diagnose` is called by :func:`grav_design.layout.optimize.optimize_layout` when the
placement has no solution (or none was found in time). It checks, in this order: a widget with
no candidate at all (fingers, placement, reach, cost, forbid blockers, rest clearance), then
spacing (per finger, then all widgets), co-movement, and the order rules; each finding is one
sentence in a :class:`LayoutInfeasible`. Every sub-solve runs inside the caller's deadline.
"""

from __future__ import annotations

import re
import time
from dataclasses import replace
from typing import Any

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.names import FINGERS
from grav_design.layout.candidates import DIGITS, footprint_reach
from grav_design.layout.model import LayoutModel
from grav_design.layout.widgets import Widget
from solvers.placement import PlacementProblem, greedy_local_search, solve_placement

#: The per-widget candidate filters, in the order the diagnosis reports them.
FILTERS = ("fingers", "placement", "reach", "rest_clearance", "forbid", "max_cost")
#: What to do when the time limit binds (the one place this advice is written).
TIME_LIMIT_ADVICE = "raise the time limit (--time-limit, time_limit_s) or lower max_candidates (--max-candidates)"


class LayoutInfeasible(GravError):
    """No layout satisfies the constraints; the message names the binding constraint.

    Attributes
    ----------
    binding : str, one of "reach", "fingers", "placement", "rest_clearance", "forbid",
        "max_cost", "spacing", "comovement", "order", "time_limit", "size"
    widgets : list of str, the widgets concerned
    max_fit : int or None, how many of them fit when the binding constraint is spacing
    """

    def __init__(self, message: str, binding: str, widgets: list[str] | None = None, max_fit: int | None = None):
        super().__init__(message)
        self.binding = binding
        self.widgets = widgets or []
        self.max_fit = max_fit


def time_limit_error(
    time_limit_s: float, detail: str | None = None, *, while_: str | None = None, widgets: list[str] | None = None
) -> LayoutInfeasible:
    """The one sentence for a layout stopped by its time limit (binding ``"time_limit"``).

    ``while_``: the stage that was running ("the model was built"); ``detail``: what else to say
    in brackets (the solver's status, ...).
    """
    if while_ is not None:
        head = f"the time limit of {time_limit_s:g} s ran out while {while_}"
    else:
        head = f"no layout was found within the time limit of {time_limit_s:g} s"
    if detail:
        head += f" ({detail})"
    return LayoutInfeasible(f"{head}; {TIME_LIMIT_ADVICE}.", "time_limit", widgets)


def _fmt_mm(x: float) -> str:
    return f"{x:g} mm"


def _finger_phrase(fingers: list[str]) -> str:
    if len(fingers) == 1:
        return f"the {fingers[0]}'s GraV"
    return "the GraV of " + ", ".join(fingers[:-1]) + " and " + fingers[-1]


def diagnose(
    model: LayoutModel, time_limit: float, proven: bool = True, deadline: float | None = None
) -> LayoutInfeasible:
    """Find the binding constraint by relaxing constraints one at a time.

    ``proven``: the full model was proven infeasible. When it only ran out of time (False),
    only findings proven by a sub-problem are returned (or a spacing that no arrangement was
    found for, said to be unproven), each sub-solve gets a quarter of the time limit, and
    otherwise the sentence is the time limit's.
    """
    widgets = model.widgets
    p = model.params
    s = p["min_spacing_mm"]
    # 1. a widget with no candidate at all
    for i, w in enumerate(widgets):
        if len(model.allowed[i]):
            continue
        wf = w.fingers
        assert wf is not None, "the model fills in every widget's fingers (the free fingers by default)"
        fingers = [f for f in wf if f in model.fields]
        if not fingers:
            return LayoutInfeasible(
                f"widget '{w.name}' may only use {', '.join(wf)}, which {'has' if len(wf) == 1 else 'have'} "
                f"no points in this GraV (grasping or not simulated); free fingers are {', '.join(model.fields)}.",
                "fingers",
                [w.name],
            )
        full = {k: model.masks[k][i] for k in FILTERS}
        base = full["fingers"] & full["placement"]
        if not base.any():
            where = "haptic surface" if w.placement == "surface" else "candidate"
            return LayoutInfeasible(
                f"widget '{w.name}' wants placement '{w.placement}' but {_finger_phrase(fingers)} "
                f"has no {where} position.",
                "placement",
                [w.name],
            )
        checks = ("reach", "max_cost", "forbid", "rest_clearance")
        # a constraint that alone leaves no position is binding by itself
        for k in checks:
            if not (base & full[k]).any():
                sentence = _filter_sentence(w, k, fingers, p)
                if k == "reach":
                    sentence = sentence[:-1] + _largest_fit(model, w, base & full["max_cost"])
                else:
                    rest = base.copy()
                    for k2 in checks:
                        if k2 != k:
                            rest &= full[k2]
                    # what the positions that meet every other constraint would need
                    sentence = sentence[:-1] + (_what_would_work(model, w, k, rest) if rest.any() else ".")
                return LayoutInfeasible(sentence, k, [w.name])
        # otherwise: the first constraint whose relaxation (alone) frees a position
        for k in checks:
            others = base.copy()
            for k2 in checks:
                if k2 != k:
                    others &= full[k2]
            if others.any():
                sentence = _filter_sentence(w, k, fingers, p, together=True)
                hint = _largest_fit(model, w, base & full["max_cost"]) if k == "reach" else ""
                return LayoutInfeasible(sentence[:-1] + (hint or _what_would_work(model, w, k, others)), k, [w.name])
        return LayoutInfeasible(
            f"widget '{w.name}' has no place in {_finger_phrase(fingers)}: its footprint, the "
            f"{_fmt_mm(p['rest_clearance_mm'])} rest clearance, the cost limit and the forbid "
            "blockers exclude every position together.",
            "reach",
            [w.name],
        )
    names = [w.name for w in widgets]
    base = model.problem(names)
    budget0 = max(1.0, time_limit if proven else 0.25 * time_limit)
    if deadline is None:
        deadline = time.perf_counter() + 4 * budget0

    class _Expired(Exception):
        pass

    def budget_now() -> float:
        left = deadline - time.perf_counter()
        if left <= 0.05:
            raise _Expired
        return min(budget0, left)

    def feasible(prob: PlacementProblem) -> bool | None:
        r = solve_placement(prob, time_limit=budget_now(), prune=True, deadline=deadline)
        if r.feasible:
            return True
        return False if r.status == "infeasible" or r.optimal else None

    try:
        return _diagnose_pairs(model, base, names, feasible, budget_now, time_limit, proven, s, deadline)
    except _Expired:
        return time_limit_error(
            time_limit, "it ran out while looking for the binding constraint", widgets=[w.name for w in widgets]
        )


def _diagnose_pairs(
    model: LayoutModel,
    base: PlacementProblem,
    names: list[str],
    feasible,
    budget_now,
    time_limit: float,
    proven: bool,
    s: float,
    deadline: float,
) -> LayoutInfeasible:
    """Steps 2-4 of :func:`diagnose`: spacing, co-movement, order (sub-solves within the deadline)."""
    widgets = model.widgets
    # 2. spacing: groups of widgets that share one finger, then everything (co-movement off:
    # it is checked on its own below)
    flat = model.problem(names, with_shadows=False)
    relaxed_spacing = replace(flat, min_dist=np.zeros_like(base.min_dist))
    no_order = replace(base, order=[])
    spacing_alone = feasible(relaxed_spacing)
    if spacing_alone:
        groups: dict[str, list[int]] = {}
        for i in range(len(widgets)):
            fs = np.unique(model.cands.finger[model.allowed[i]])
            if len(fs) == 1:
                groups.setdefault(DIGITS[int(fs[0])], []).append(i)
        for f in FINGERS:
            g = groups.get(f, [])
            if len(g) < 2:
                continue
            sub = flat.subset(g)
            sub_sp = replace(sub, order=[])
            r = solve_placement(sub_sp, time_limit=budget_now(), require_all=False, deadline=deadline)
            fit = int(np.sum(r.assign >= 0))
            if fit < len(g) and feasible(sub_sp) is not True:
                group_names = ", ".join(widgets[i].name for i in g)
                most = _most_fit(fit, r.optimal)
                return LayoutInfeasible(
                    f"the {f}'s GraV cannot hold {len(g)} widgets ({group_names}) {s:g} mm apart plus their sizes"
                    f"{most}{_spacing_that_fits(sub_sp, [widgets[i] for i in g], s, deadline)}.",
                    "spacing",
                    [widgets[i].name for i in g],
                    fit,
                )
        sp_only = replace(flat, order=[])
        verdict = feasible(sp_only)
        if verdict is not True:
            r = solve_placement(sp_only, time_limit=budget_now(), require_all=False, deadline=deadline)
            fit = int(np.sum(r.assign >= 0))
            most = _most_fit(fit, r.optimal)
            used = sorted(
                {DIGITS[int(x)] for i in range(len(widgets)) for x in np.unique(model.cands.finger[model.allowed[i]])},
                key=DIGITS.index,
            )
            if verdict is False:
                return LayoutInfeasible(
                    f"{_finger_phrase(used)} cannot hold all {len(widgets)} widgets {s:g} mm apart plus their sizes"
                    f"{most}{_spacing_that_fits(sp_only, widgets, s, deadline)}.",
                    "spacing",
                    [w.name for w in widgets],
                    fit,
                )
            if fit < len(widgets):  # not proven, but the spacing is what the search ran into
                best = most if fit > 0 else ""
                return LayoutInfeasible(
                    f"no arrangement of all {len(widgets)} widgets {s:g} mm apart plus their sizes was found in "
                    f"{_finger_phrase(used)} within the time limit of {time_limit:g} s (without the spacing they "
                    f"fit){best}; lower the spacing or raise the time limit.",
                    "spacing",
                    [w.name for w in widgets],
                    fit if fit > 0 else None,
                )
    # co-movement: everything fits without the shadows, so they are what binds
    if proven and base.has_shadows and feasible(flat):
        preset = (model.comovement or {}).get("preset", "custom")
        return LayoutInfeasible(
            f"the widgets fit {s:g} mm apart, but not also {s:g} mm (plus their radii) clear of the fingertips that move "
            f"along with the pressing finger (co-movement '{preset}'); lower the spacing or use --comovement none.",
            "comovement",
            [w.name for w in widgets],
        )
    # 3. order rules, one at a time
    if model.order and spacing_alone is False:
        for b, a, ax, gap in model.order:
            pa = model.cands.positions[model.allowed[a]] @ ax
            pb = model.cands.positions[model.allowed[b]] @ ax
            reach_mm = float(pa.max() - pb.min()) * 1000  # the largest (after - before) . axis
            if reach_mm < gap * 1000 - 1e-9:
                return LayoutInfeasible(
                    f"the order rule '{widgets[b].name}' before '{widgets[a].name}' along "
                    f"[{', '.join(f'{c:g}' for c in ax)}] with gap {gap * 1000:g} mm cannot hold: their positions "
                    f"allow at most {reach_mm:.1f} mm along that axis.",
                    "order",
                    [widgets[b].name, widgets[a].name],
                )
    if not proven:
        return time_limit_error(time_limit)
    if model.order and feasible(no_order):
        for k, (b, a, ax, gap) in enumerate(model.order):
            rest = [o for j, o in enumerate(model.order) if j != k]
            if feasible(replace(base, order=rest)):
                return LayoutInfeasible(
                    f"the order rule '{widgets[b].name}' before '{widgets[a].name}' along "
                    f"[{', '.join(f'{c:g}' for c in ax)}] (gap {gap * 1000:g} mm) cannot hold together with the "
                    f"{s:g} mm spacing in this GraV.",
                    "order",
                    [widgets[b].name, widgets[a].name],
                )
        return LayoutInfeasible(
            "the order rules cannot all hold together with the spacing in this GraV.",
            "order",
            [w.name for w in widgets],
        )
    if spacing_alone is None:
        return time_limit_error(time_limit)
    if model.order:
        return LayoutInfeasible(
            f"the widgets cannot be placed {s:g} mm apart plus their sizes while keeping the order rules in this GraV.",
            "spacing",
            [w.name for w in widgets],
        )
    return time_limit_error(time_limit)


def _most_fit(fit: int, optimal: bool) -> str:
    """``"; at most 3 fit"`` (proven), ``"; the best arrangement found holds 3 (not proven the most)"``, or
    ``""`` when the unproven search placed none (a count of 0 says nothing)."""
    if optimal:
        return f"; at most {fit} fit"
    return f"; the best arrangement found holds {fit} (not proven the most)" if fit > 0 else ""


def _spacing_that_fits(prob: PlacementProblem, widgets: list[Widget], s: float, deadline: float) -> str:
    """``"; all 5 fit 9.5 mm apart"``: the largest spacing below ``s`` (mm, 0.5 mm steps) at which
    the heuristic places every widget of ``prob`` (a layout found is the proof), or ``""``.

    Bisection over the spacing on the same candidates (sizes kept: centre distance >= spacing +
    both radii); each step is one short greedy + local search inside the caller's deadline.
    """
    radii = np.array([w.radius_mm for w in widgets], dtype=np.float64)

    def fits(sp: float) -> bool:
        md = (sp + radii[:, None] + radii[None, :]) / 1000.0
        np.fill_diagonal(md, 0.0)
        left = deadline - time.perf_counter()
        return (
            left > 0.1 and greedy_local_search(replace(prob, min_dist=md), time_limit=min(0.3, 0.2 * left)) is not None
        )

    lo, hi = 0.0, float(s)
    if not fits(lo):
        return "; the widgets' own sizes do not fit even with no gap between their edges"
    for _ in range(6):
        if hi - lo <= 0.5 or time.perf_counter() > deadline:
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    sp = np.floor(lo * 2) / 2
    return f"; all {len(widgets)} fit {sp:g} mm apart" if fits(sp) else ""


def _what_would_work(model: LayoutModel, w: Widget, k: str, where: np.ndarray) -> str:
    """The value of constraint ``k`` that the positions ``where`` would meet, as the end of a
    refusal ("; the cheapest position there costs 12.5 degrees.")."""
    if k == "max_cost":
        return f"; the cheapest position there costs {float(model.cands.cost[where].min()):.1f} degrees."
    if k == "rest_clearance":
        most = float(_rest_distance(model)[where].max()) * 1000.0 - w.radius_mm
        return f"; the most any position there allows is {max(most, 0.0):.1f} mm (rest_clearance_mm)."
    return "."


def _rest_distance(model: LayoutModel) -> np.ndarray:
    """(C,) distance (m) from every candidate position to the nearest rest fingertip."""
    rests = [np.asarray(v, np.float64).reshape(-1, 3) for v in model.rests.values()]
    all_rest = np.concatenate(rests) if rests else np.zeros((0, 3))
    pos = model.cands.positions
    if not (len(all_rest) and len(pos)):
        return np.full(len(pos), np.inf)
    return np.min(np.linalg.norm(pos[:, None, :] - all_rest[None], axis=2), axis=1)


def _largest_fit(model: LayoutModel, w: Widget, base: np.ndarray, steps: int = 4) -> str:
    """``"; the largest that fits is a 7.9 mm button, on the thumb's haptic patch near (x, y, z) mm."``:
    the widget scaled down (bisection on its size, same shape) until one of its candidate
    positions (``base``: those its fingers, placement and cost limit allow) holds its whole
    footprint, outside the forbid blockers and its rest clearance away from the rest fingertips
    (at the smaller size), and where that position is."""

    def fits(scale: float) -> np.ndarray:
        size = w.size_mm
        scaled = [x * scale for x in size] if isinstance(size, tuple) else float(size) * scale  # type: ignore[arg-type]
        small = w.model_copy(update={"size_mm": tuple(scaled) if isinstance(scaled, list) else scaled})
        reach, free, _ = footprint_reach(model.cands, model.fields, model.patches, model.forbid_shapes, small)
        clear = d_rest >= model.params["rest_clearance_mm"] / 1000.0 + small.radius_mm / 1000.0 - 1e-12
        return reach & free & clear & base

    d_rest = _rest_distance(model)

    floor_mm = 0.5
    big = max(w.size_mm) if isinstance(w.size_mm, tuple) else float(w.size_mm)  # type: ignore[arg-type]
    # down a ladder of sizes (fitting need not be monotone in the size: the footprint samples
    # move), then bisection between the first size that fits and the one above it
    hi, lo = 1.0, 0.0
    while hi * big * 0.9 >= floor_mm:
        if fits(hi * 0.9).any():
            lo = hi * 0.9
            break
        hi *= 0.9
    if lo == 0.0:
        return f"; not even a {floor_mm:g} mm one fits (the region is thinner than a footprint sample)."
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if fits(mid).any():
            lo = mid
        else:
            hi = mid
    ok = np.flatnonzero(fits(lo))
    j = int(ok[np.argmin(model.cands.cost[ok])])
    finger = DIGITS[int(model.cands.finger[j])]
    at = ", ".join(f"{1000 * c:.0f}" for c in model.cands.positions[j])
    if isinstance(w.size_mm, tuple):
        size = f"{w.size_mm[0] * lo:.1f} x {w.size_mm[1] * lo:.1f} mm {w.kind}"
    else:
        size = f"{float(w.size_mm) * lo:.1f} mm {w.kind}"  # type: ignore[arg-type]
    where = f"the {finger}'s haptic patch" if bool(model.cands.surface[j]) else f"the {finger}'s GraV"
    article = "an" if re.match(r"(8|1[18])(\D|$)", size) else "a"  # an 8.1 mm, an 11 mm, an 18 mm
    return f"; the largest that fits is {article} {size}, on {where} near ({at}) mm (object frame)."


def _filter_sentence(w: Widget, k: str, fingers: list[str], p: dict[str, Any], together: bool = False) -> str:
    where = _finger_phrase(fingers)
    tail = " given the other constraints" if together else ""
    if k == "reach":
        size = f"{w.size_mm[0]:g} x {w.size_mm[1]:g} mm" if isinstance(w.size_mm, tuple) else f"{w.size_mm:g} mm"
        surf = " haptic patch" if w.placement == "surface" else ""
        return f"no footprint of widget '{w.name}' ({w.kind}, {size}) fits inside {where}{surf}{tail}."
    if k == "rest_clearance":
        return (
            f"no position in {where} for widget '{w.name}' is {p['rest_clearance_mm']:g} mm (plus its "
            f"{w.radius_mm:g} mm radius) clear of the rest fingertips{tail}."
        )
    if k == "forbid":
        return f"every position in {where} for widget '{w.name}' overlaps a forbid blocker{tail}."
    mc = w.max_cost_deg if w.max_cost_deg is not None else p["max_cost_deg"]
    return f"no position in {where} for widget '{w.name}' costs at most {mc:g} degrees (max_cost_deg){tail}."
