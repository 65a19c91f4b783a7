"""optimize_layout on a synthetic GraV: every constraint checked independently, brute force, diagnosis."""

from __future__ import annotations

import itertools
import json
import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from grav_design.hand.names import FINGERS
from grav_design.layout.optimize import LayoutInfeasible, _build, _params, optimize_layout
from grav_design.layout.synthetic import BOX_TOP_Z, synthetic_box, synthetic_grav
from grav_design.layout.widgets import coerce_widgets

KEYS = {"name", "finger", "position_mm", "normal", "cost_deg", "to_boundary_mm", "to_nearest_widget_mm", "to_rest_mm"}
TOP = {"widgets", "objective", "optimal", "gap", "seconds", "constraints"}


@pytest.fixture(scope="module")
def grav():
    return synthetic_grav()


def radius_mm(w: dict) -> float:
    s = w["size_mm"]
    return 0.5 * float(np.hypot(*s)) if isinstance(s, list) else 0.5 * float(s)


def check_layout(grav, layout: dict, spec: list[dict], forbid_boxes=(), surface_mesh=None) -> None:
    """Independent checker: recomputes every constraint from the GraV arrays and the layout JSON."""
    assert TOP <= set(layout)
    c = layout["constraints"]
    ws = {w["name"]: w for w in layout["widgets"]}
    assert set(ws) == {s["name"] for s in spec}
    rest = {}
    for f in set(grav.finger.tolist()):
        m = (grav.finger == f) & (grav.cost <= 1e-9)
        rest[FINGERS[f]] = grav.points[m].mean(axis=0) * 1000
    trees = {FINGERS[f]: cKDTree(grav.points[grav.finger == f] * 1000) for f in set(grav.finger.tolist())}
    for s in spec:
        w = ws[s["name"]]
        assert KEYS <= set(w)
        p = np.asarray(w["position_mm"])
        n = np.asarray(w["normal"])
        ax = np.asarray(w["axis"])
        assert np.linalg.norm(n) == pytest.approx(1, abs=1e-5) and abs(n @ ax) < 1e-5
        if "fingers" in s:
            assert w["finger"] in s["fingers"]
        R = radius_mm(w)
        # rest clearance from every finger's rest fingertip
        for f, r in rest.items():
            assert np.linalg.norm(p - r) >= c["rest_clearance_mm"] + R - 1e-6, (s["name"], f)
        assert w["to_rest_mm"] == pytest.approx(min(np.linalg.norm(p - r) for r in rest.values()), abs=1e-2)
        # footprint reachable: centre and rim (8 directions) within the finger's field
        v = np.cross(n, ax)
        if w["kind"] == "slider":
            L, Wd = w["size_mm"]
            samples = [p + a * ax + b * v for a in np.linspace(-L / 2, L / 2, 5) for b in (-Wd / 2, 0, Wd / 2)]
        else:
            rr = w["size_mm"] / 2
            samples = [p] + [p + rr * (np.cos(t) * ax + np.sin(t) * v) for t in np.arange(8) * np.pi / 4]
        samples = np.asarray(samples)
        if w["placement"] == "air":
            d, _ = trees[w["finger"]].query(samples)
            assert d.max() <= c["reach_tolerance_mm"][w["finger"]] + 1e-6, s["name"]
            # the cost is the GraV cost of a point of that finger at the centre
            d0, k = trees[w["finger"]].query(p)
            pts_f = np.flatnonzero(grav.finger == FINGERS.index(w["finger"]))
            assert d0 < 1e-3 and grav.cost[pts_f[k]] == pytest.approx(w["cost_deg"], abs=1e-3)
            # distance to the field's edge: a ball of that radius (less one voxel of the raster)
            # lies inside the field, and one voxel beyond it some point is outside
            tol, vox, tb = c["reach_tolerance_mm"][w["finger"]], c["voxel_mm"], w["to_boundary_mm"]
            dirs = np.random.default_rng(0).normal(size=(2000, 3))
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            inner = p + max(tb - 1.5 * vox, 0.0) * dirs
            assert trees[w["finger"]].query(inner)[0].max() <= tol + 1e-6, s["name"]
            shell = p + np.linspace(0.0, tb + 1.5 * vox, 12)[:, None, None] * dirs[None]
            assert trees[w["finger"]].query(shell.reshape(-1, 3))[0].max() > tol, s["name"]
        else:
            assert surface_mesh is not None
            _, dist, _ = __import__("trimesh").proximity.closest_point(surface_mesh, (p / 1000)[None])
            assert dist[0] < 1e-5
        mc = s.get("max_cost_deg", c.get("max_cost_deg"))
        if mc is not None:
            assert w["cost_deg"] <= mc + 1e-9
        for lo, hi in forbid_boxes:
            inside = np.all((samples >= lo) & (samples <= hi), axis=1)
            assert not inside.any(), s["name"]
    # spacing between every pair, and the reported nearest distance
    names = list(ws)
    for a, b in itertools.combinations(names, 2):
        d = np.linalg.norm(np.subtract(ws[a]["position_mm"], ws[b]["position_mm"]))
        assert d >= c["min_spacing_mm"] + radius_mm(ws[a]) + radius_mm(ws[b]) - 1e-6, (a, b)
    for a in names:
        others = [np.linalg.norm(np.subtract(ws[a]["position_mm"], ws[b]["position_mm"])) for b in names if b != a]
        if others:
            assert ws[a]["to_nearest_widget_mm"] == pytest.approx(min(others), abs=1e-2)
    for o in c["order"]:
        d = np.subtract(ws[o["after"]]["position_mm"], ws[o["before"]]["position_mm"]) @ np.asarray(o["axis"])
        assert d >= o["gap_mm"] * np.linalg.norm(o["axis"]) - 1e-6


SPEC = [
    {"name": "next", "priority": 3, "fingers": ["thumb"]},
    {"name": "back", "priority": 2, "fingers": ["thumb"]},
    {"name": "recipe", "kind": "toggle", "intent": "guarded", "fingers": ["index", "middle"]},
    {"name": "video", "kind": "slider", "size_mm": [30, 10], "fingers": ["middle", "ring"]},
]


def test_layout_satisfies_every_constraint_and_has_the_contract_keys(grav, tmp_path):
    spec = SPEC + [{"name": "menu", "kind": "dial", "max_cost_deg": 60}]
    order = [{"before": "back", "after": "next", "axis": [0, 1, 0], "gap_mm": 5}]
    lay = optimize_layout(grav, {"widgets": spec, "order": order}, max_candidates=800, time_limit_s=20)
    d = lay.to_dict()
    check_layout(grav, d, spec)
    assert d["optimal"] is True and d["gap"] <= 1e-4
    assert d["constraints"]["min_spacing_mm"] == 15 and d["constraints"]["rest_clearance_mm"] == 10
    # the guarded toggle sits in the band (0.35 .. 0.65 of the cost scale) when it can
    rec = lay.widget("recipe")
    scale = d["constraints"]["cost_scale_deg"]
    assert 0.35 * scale - 1e-9 <= rec.cost_deg <= 0.65 * scale + 1e-9
    out = lay.save(tmp_path / "layout.json")
    again = json.loads(out.read_text())
    assert again["widgets"] == json.loads(json.dumps(d["widgets"]))


def brute_objective(model) -> float | None:
    best = None
    pos = model.cands.positions
    for combo in itertools.product(*[range(len(a)) for a in model.allowed]):
        cands = [int(model.allowed[w][k]) for w, k in enumerate(combo)]
        ok = all(
            cands[a] != cands[b] and np.linalg.norm(pos[cands[a]] - pos[cands[b]]) >= model.min_dist[a, b]
            for a, b in itertools.combinations(range(len(cands)), 2)
        )
        ok = ok and all((pos[cands[a]] - pos[cands[b]]) @ ax >= gap - 1e-12 for b, a, ax, gap in model.order)
        if ok:
            v = sum(float(model.coef[w][k]) for w, k in enumerate(combo))
            best = v if best is None or v < best else best
    return best


@pytest.mark.parametrize("n_widgets, candidates", [(2, 40), (3, 30), (4, 24)])
def test_small_layouts_equal_brute_force(grav, n_widgets, candidates):
    spec = [
        {
            "name": f"w{i}",
            "priority": 1 + i,
            "intent": "guarded" if i == 2 else "easy",
            "fingers": [FINGERS[i % 2], "middle"],
        }
        for i in range(n_widgets)
    ]
    spec[0]["after"] = ["w1"] if n_widgets > 1 else []
    ws = coerce_widgets(spec)
    model = _build(grav, ws, _params({"max_candidates": candidates, "min_spacing_mm": 10}), None, None, None)
    assert len(model.cands) <= 40
    ref = brute_objective(model)
    if ref is None:
        with pytest.raises(LayoutInfeasible):
            optimize_layout(grav, spec, max_candidates=candidates, min_spacing_mm=10)
        return
    lay = optimize_layout(grav, spec, max_candidates=candidates, min_spacing_mm=10)
    assert lay.objective == pytest.approx(ref, rel=1e-4, abs=1e-9)  # proven to HiGHS's 1e-4 gap
    assert lay.optimal
    check_layout(grav, lay.to_dict(), spec)


def test_spacing_infeasibility_names_the_finger_and_how_many_fit(grav):
    spec = [{"name": f"b{i}", "fingers": ["middle"]} for i in range(5)]
    # 80 candidates give the same answer (4 fit) as 120 at a quarter of the cost; the limit covers the diagnosis too
    kw = {"min_spacing_mm": 45, "max_candidates": 80, "time_limit_s": 40}
    with pytest.raises(LayoutInfeasible) as exc:
        optimize_layout(grav, spec, **kw)
    e = exc.value
    msg = str(e)
    assert e.binding == "spacing" and msg.startswith("the middle's GraV cannot hold 5 widgets")
    assert f"at most {e.max_fit} fit; all 5 fit " in msg and "45 mm apart" in msg
    # what would work: the spacing the refusal names holds all five (issue 26 item 4)
    would = float(re.search(r"all 5 fit ([0-9.]+) mm apart", msg).group(1))
    assert 0 <= would < 45
    lay = optimize_layout(grav, spec, **{**kw, "min_spacing_mm": would})
    assert len(lay.widgets) == 5
    # the count is right: max_fit widgets fit, one more does not (when one more is all 5, the
    # call above already showed it; the same call again would only repeat it)
    assert 1 <= e.max_fit < len(spec)
    optimize_layout(grav, spec[: e.max_fit], **kw)
    if e.max_fit + 1 < len(spec):
        with pytest.raises(LayoutInfeasible):
            optimize_layout(grav, spec[: e.max_fit + 1], **kw)


@pytest.mark.parametrize(
    "spec, kw, binding, words",
    [
        (
            [{"name": "a", "fingers": ["index"], "max_cost_deg": 3}],
            {},
            "max_cost",
            ["costs at most 3 degrees", "the cheapest position there costs"],
        ),
        (
            [{"name": "a", "fingers": ["index"]}],
            {"rest_clearance_mm": 300},
            "rest_clearance",
            ["300 mm", "rest fingertips", "the most any position there allows is"],
        ),
        (
            [{"name": "a", "kind": "slider", "size_mm": [300, 10], "fingers": ["ring"]}],
            {},
            "reach",
            ["slider, 300 x 10 mm", "ring's GraV"],
        ),
        (
            [
                {"name": "a", "fingers": ["thumb"]},
                {"name": "b", "fingers": ["thumb"], "after": [{"widget": "a", "axis": [0, 0, 1], "gap_mm": 500}]},
            ],
            {},
            "order",
            ["'a' before 'b'", "500 mm"],
        ),
    ],
)
def test_infeasible_instances_name_the_binding_constraint(grav, spec, kw, binding, words):
    with pytest.raises(LayoutInfeasible) as exc:
        optimize_layout(grav, spec, max_candidates=300, **kw)
    assert exc.value.binding == binding
    for w in words:
        assert w in str(exc.value), str(exc.value)


def test_refusals_say_what_would_work_and_it_does(grav):
    """The cheapest cost and the largest rest clearance a refusal names are accepted."""
    import re

    for kw, key in (({"max_cost_deg": 3}, "max_cost"), ({"rest_clearance_mm": 300}, "rest_clearance")):
        spec = [{"name": "a", "fingers": ["index"], **({"max_cost_deg": 3} if key == "max_cost" else {})}]
        with pytest.raises(LayoutInfeasible) as exc:
            optimize_layout(grav, spec, max_candidates=300, **({} if key == "max_cost" else kw))
        value = float(re.search(r"(?:costs|allows is) ([\d.]+)", str(exc.value).split(";")[-1]).group(1))
        if key == "max_cost":
            ok = optimize_layout(
                grav, [{"name": "a", "fingers": ["index"], "max_cost_deg": value + 5}], max_candidates=300
            )
        else:
            ok = optimize_layout(
                grav, [{"name": "a", "fingers": ["index"]}], max_candidates=300, rest_clearance_mm=value - 0.05
            )
        assert ok.widgets[0].finger == "index"


@pytest.mark.parametrize("spec", [{"kind": "slider", "size_mm": [300, 10]}, {"kind": "button", "size_mm": 150}])
def test_a_widget_that_fits_nowhere_names_the_largest_size_that_fits_and_where(grav, spec):
    import re

    with pytest.raises(LayoutInfeasible) as exc:
        optimize_layout(grav, [{"name": "a", "fingers": ["ring"], **spec}], max_candidates=300)
    msg = str(exc.value)
    assert (
        exc.value.binding == "reach" and re.search("the largest that fits is an? ", msg) and "ring's GraV near (" in msg
    )
    nums = [float(x) for x in re.search(r"the largest that fits is an? ([\d.]+)(?: x ([\d.]+))? mm", msg).groups() if x]
    # that size is placed (it is what the sentence promises); a quarter more is refused again
    lay = optimize_layout(
        grav,
        [{"name": "a", "fingers": ["ring"], **spec, "size_mm": nums if len(nums) > 1 else nums[0]}],
        max_candidates=300,
    )
    assert lay.widgets[0].finger == "ring"
    bigger = [x * 1.25 for x in nums]
    with pytest.raises(LayoutInfeasible) as again:
        optimize_layout(
            grav,
            [{"name": "a", "fingers": ["ring"], **spec, "size_mm": bigger if len(bigger) > 1 else bigger[0]}],
            max_candidates=300,
        )
    assert again.value.binding == "reach"


def test_a_spacing_nothing_holds_is_named_even_when_the_solve_runs_out_of_time(grav):
    """8 widgets 150 mm apart on 5k candidates: the full model is too large for the limit, and the
    relaxation (without the spacing they fit) still names the spacing, not just the time."""
    with pytest.raises(LayoutInfeasible) as exc:
        optimize_layout(grav, [f"w{i}" for i in range(8)], min_spacing_mm=150, max_candidates=5000, time_limit_s=4)
    assert exc.value.binding == "spacing"
    assert "8 widgets 150 mm apart" in str(exc.value) and "without the spacing they fit" in str(exc.value)


def test_grasping_finger_is_refused_with_a_sentence():
    g = synthetic_grav(fingers=("thumb", "index"))
    with pytest.raises(LayoutInfeasible, match="ring.*no points in this GraV"):
        optimize_layout(g, [{"name": "a", "fingers": ["ring"]}], max_candidates=200)


def test_forbid_blocker_keeps_footprints_out(grav):
    spec = [{"name": "a", "fingers": ["index"]}]
    free = optimize_layout(grav, spec, max_candidates=400)
    p = np.asarray(free.widgets[0].position_mm)
    box = {"kind": "forbid", "shape": "box", "min_mm": (p - 15).tolist(), "max_mm": (p + 15).tolist()}
    lay = optimize_layout(grav, spec, max_candidates=400, forbid=[box])
    check_layout(grav, lay.to_dict(), spec, forbid_boxes=[(p - 15, p + 15)])
    assert lay.objective >= free.objective
    assert lay.constraints["forbid_blockers"] == 1


def test_surface_widgets_sit_on_the_object(grav):
    mesh = synthetic_box()
    spec = [
        {"name": "pad", "placement": "surface", "fingers": ["index", "middle"]},
        {"name": "air", "fingers": ["thumb"]},
    ]
    lay = optimize_layout(grav, spec, mesh=mesh, max_candidates=600, time_limit_s=60)  # the limit covers the patches
    d = lay.to_dict()
    check_layout(grav, d, spec, surface_mesh=mesh)
    pad = lay.widget("pad")
    assert pad.placement == "surface"
    assert pad.position_mm[2] == pytest.approx(BOX_TOP_Z * 1000, abs=0.5)
    assert pad.normal == pytest.approx([0, 0, 1], abs=1e-6)


def test_surface_without_mesh_is_a_sentence(grav):
    from grav_design.errors import GravError

    with pytest.raises(GravError, match="no object mesh"):
        optimize_layout(grav, [{"name": "pad", "placement": "surface"}], max_candidates=200)


def test_unknown_constraint_is_refused(grav):
    from grav_design.errors import GravError

    with pytest.raises(GravError, match="unknown layout constraint 'spacing_mm'"):
        optimize_layout(grav, ["a"], spacing_mm=3)


def test_forbid_shapes_parse_the_simulation_blocker_forms():
    from grav_design.layout.candidates import parse_forbid

    shapes, notes = parse_forbid(
        [
            {"kind": "forbid", "shape": "box", "min_mm": [0, 0, 0], "max_mm": [10, 10, 10]},
            {"kind": "forbid", "shape": "sphere", "centre_mm": [50, 0, 0], "radius_mm": 5},
            {"kind": "forbid", "shape": "capsule", "a_mm": [0, 50, 0], "b_mm": [0, 70, 0], "radius_mm": 2},
            {"kind": "obstruct", "shape": "box", "min_mm": [0, 0, 0], "max_mm": [1, 1, 1]},
        ]
    )
    assert [s.kind for s in shapes] == ["box", "sphere", "capsule"] and not notes
    q = np.array([[5, 5, 5], [53, 0, 0], [0, 60, 1.5], [20, 20, 20]]) / 1000.0
    inside = np.array([[s.contains(p[None])[0] for s in shapes] for p in q])
    assert inside.tolist() == [[True, False, False], [False, True, False], [False, False, True], [False, False, False]]


def test_face_group_forbid_uses_the_object_regions():
    import grav_design.objects as objects
    from grav_design.layout.candidates import parse_forbid

    knife = objects.get_object("knife")
    shapes, notes = parse_forbid([{"kind": "forbid", "shape": "faces", "group": "blade", "margin_mm": 5}], obj=knife)
    assert len(shapes) == 1 and not notes
    blade = knife.mesh.vertices[knife.mesh.faces[knife.face_group("blade")].reshape(-1)]
    far = knife.mesh.bounds[1] + 0.05
    hit = shapes[0].contains(np.vstack([blade[:20], far[None]]))
    assert hit[:20].all() and not hit[-1]
    # without the object it is skipped with a note, not silently
    shapes, notes = parse_forbid([{"kind": "forbid", "shape": "faces", "group": "blade"}])
    assert not shapes and "not checked" in notes[0]


@pytest.fixture(scope="module")
def knife_gravs():
    """Index-finger-extension grip on the built-in knife, 5 degree lattice: without and with a
    ``forbid`` blocker on the blade's faces."""
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.objects import get_object
    from grav_design.simulate import simulate

    obj = get_object("knife")
    grasp = grasp_from_template(get_hand(None), obj, "index_finger_extension")
    return obj, simulate(grasp), simulate(grasp, blockers=["forbid:faces:blade"])


@pytest.fixture(scope="module")
def knife_haptics(knife_gravs):
    """The analysis module's haptic patches of the free knife GraV (shared: about 2 s each)."""
    from grav_design.analysis.haptics import haptic_surfaces

    obj, grav, _ = knife_gravs
    return haptic_surfaces(grav, obj)


@pytest.fixture(scope="module")
def knife_surface_patches(knife_gravs):
    """The layout's surface candidates of the free and the blade-forbidden knife GraV."""
    from grav_design.layout.candidates import surface_patches

    obj, free, guarded = knife_gravs
    return surface_patches(free, obj.mesh, obj=obj), surface_patches(guarded, obj.mesh, obj=obj)


def test_surface_widgets_sit_on_the_analysis_haptic_patches(knife_gravs, knife_haptics):
    """A surface widget's footprint lies on its finger's opportunistic haptic patches as the
    analysis module computes them, and an analysis passed in is used as it is."""
    obj, grav, _ = knife_gravs
    hs = knife_haptics
    spec = [{"name": "pad", "kind": "button", "size_mm": 6, "placement": "surface"}]
    for patches in (None, hs):
        lay = optimize_layout(grav, spec, mesh=obj.mesh, patches=patches, max_candidates=400, time_limit_s=60)
        w = lay.widget("pad")
        faces = np.vstack([p.points for p in hs.patches if p.finger == w.finger])
        cost = np.concatenate([p.cost for p in hs.patches if p.finger == w.finger])
        d = np.linalg.norm(faces - np.asarray(w.position_mm) / 1000.0, axis=1)
        k = int(np.argmin(d))
        assert d[k] < 1e-6  # the centre is one of the patch faces' centroids (position_mm is rounded to 1e-4 mm)
        assert w.cost_deg == pytest.approx(float(cost[k]), abs=1e-3)  # at that face's cost


def test_surface_candidates_keep_off_a_forbidden_blade(knife_gravs, knife_haptics, knife_surface_patches):
    """With ``forbid:faces:blade`` recorded in the GraV, no surface candidate lies on the blade;
    without it, some do (the index touches the blade in this grip)."""
    obj, free, guarded = knife_gravs
    blade = set(obj.face_groups["blade"].tolist())
    # the haptics only give the refined mesh and its parent faces, the same for both GraVs
    hs = knife_haptics
    centre_face = {tuple(np.round(c, 9)): i for i, c in enumerate(hs.mesh.triangles_center)}
    for sp, expect_blade in zip(knife_surface_patches, (True, False)):
        on_blade = 0
        for patch in sp.values():
            for c in patch.points:
                on_blade += int(hs.parent_faces[centre_face[tuple(np.round(c, 9))]] in blade)
        assert (on_blade > 0) == expect_blade, (expect_blade, on_blade)


def test_surface_candidates_without_a_hand_spec_use_each_fingers_own_clearance(knife_gravs, knife_surface_patches):
    """Without a hand spec (no fingertip radius) each finger's closest approach is its clearance,
    so the thumb (thicker than the index) keeps its touchable surface."""
    from grav_design.grav import GraV
    from grav_design.layout.candidates import surface_patches

    obj, grav, _ = knife_gravs
    bare = GraV(
        points=grav.points,
        cost=grav.cost,
        finger=grav.finger,
        element=grav.element,
        joint_angles=grav.joint_angles,
        metadata={k: v for k, v in grav.metadata.items() if k != "hand"},
    )
    with_hand = knife_surface_patches[0]
    without = surface_patches(bare, obj.mesh, obj=obj)
    for f in grav.fingers:
        if len(with_hand[f].points):
            assert len(without[f].points) > 0.5 * len(with_hand[f].points), f


# ------------------------------------------------------------- issue 13: explicit keywords with units
def test_keywords_are_explicit_with_units_and_match_the_defaults():
    import inspect

    from grav_design.layout.optimize import DEFAULTS

    sig = inspect.signature(optimize_layout)
    for name, default in DEFAULTS.items():
        assert sig.parameters[name].kind is inspect.Parameter.KEYWORD_ONLY
        assert sig.parameters[name].default == default, name
    assert "time_limit" not in sig.parameters and "min_spacing" not in sig.parameters


@pytest.mark.parametrize(
    "old, new, value, words",
    [
        ("time_limit", "time_limit_s", -1, "time_limit_s must be a finite number above 0"),
        ("min_spacing", "min_spacing_mm", float("nan"), "min_spacing_mm must be a finite number"),
        ("rest_clearance", "rest_clearance_mm", float("inf"), "rest_clearance_mm must be a finite number"),
    ],
)
def test_old_names_without_units_warn_and_still_reach_their_parameter(grav, old, new, value, words):
    from grav_design.errors import GravError

    with pytest.warns(DeprecationWarning, match=f"use {new}="), pytest.raises(GravError, match=words):
        optimize_layout(grav, ["a"], **{old: value})


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"time_limit_s": float("inf")}, "time_limit_s must be a finite number"),
        ({"voxel_mm": float("inf")}, "voxel_mm must be a finite number"),
        ({"max_cost_deg": float("nan")}, "max_cost_deg must be a finite number"),
        ({"reach_tolerance_mm": -1.0}, "reach_tolerance_mm must be a finite number at least 0"),
        ({"max_candidates": 2.5}, "max_candidates must be a whole number"),
        ({"guarded_band": (0.2, float("nan"))}, "guarded_band must be two fractions"),
        ({"deadline": float("nan")}, "deadline must be a finite"),
    ],
)
def test_every_number_is_checked_finite_and_in_range(grav, kw, words):
    from grav_design.errors import GravError

    with pytest.raises(GravError, match=words):
        optimize_layout(grav, ["a"], **kw)


def test_optimize_layout_docstring_example_runs():
    import doctest

    from grav_design.layout import optimize

    tests = [t for t in doctest.DocTestFinder().find(optimize) if t.name.endswith(".optimize_layout")]
    assert len(tests) == 1 and len(tests[0].examples) >= 4
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    runner.run(tests[0])
    assert runner.failures == 0


# ------------------------------------------------------------- issue 12: one deadline for everything
def test_the_whole_call_ends_by_its_time_limit_for_many_widgets(grav):
    """200 widgets with a 1.5 s limit: a layout or the time-limit / spacing sentence, and the
    wall time stays within the limit plus DEADLINE_MARGIN_S (plus slack for a loaded machine).
    A behavioural check that every stage honours the deadline, not a speed test."""
    import time

    from grav_design.layout.optimize import DEADLINE_MARGIN_S

    ws = [{"name": f"w{i}", "size_mm": 2 + (i % 3)} for i in range(200)]
    limit = 1.5
    t0 = time.perf_counter()
    try:
        lay = optimize_layout(grav, ws, min_spacing_mm=0.5, rest_clearance_mm=0, time_limit_s=limit)
        assert len(lay.widgets) == 200
    except LayoutInfeasible as exc:
        assert exc.binding in ("time_limit", "spacing") and "\n" not in str(exc)
    wall = time.perf_counter() - t0
    # generous: a loaded 2-core machine runs a step several times slower than an idle one
    assert wall <= limit + DEADLINE_MARGIN_S + 4.0, wall


def test_a_deadline_before_the_time_limit_is_honoured(grav):
    import time

    t0 = time.perf_counter()
    with pytest.raises(LayoutInfeasible) as exc:
        optimize_layout(grav, ["a", "b"], time_limit_s=60, deadline=time.perf_counter() + 0.01)
    assert exc.value.binding == "time_limit" and "ran out while" in str(exc.value)
    assert time.perf_counter() - t0 < 30
