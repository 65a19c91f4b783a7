"""One blocker grammar for the simulation and the layout (issue 13): the same text or dict gives
the same region in both, the text form works in the layout, and what the simulation refuses
(lengths without the _mm suffix) the layout refuses with the same sentence."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.layout.candidates import Shape, parse_forbid
from grav_design.layout.optimize import optimize_layout
from grav_design.layout.synthetic import synthetic_grav
from grav_design.simulate.blockers import Blocker, as_blockers, blocker_from_dict, parse_blocker

SAME = [
    ("forbid:box:10,0,0,0,10,10", {"kind": "forbid", "shape": "box", "min_mm": [0, 0, 0], "max_mm": [10, 10, 10]}),
    ("forbid:sphere:50,0,0,5", {"kind": "forbid", "shape": "sphere", "centre_mm": [50, 0, 0], "radius_mm": 5}),
    (
        "forbid:capsule:0,50,0,0,70,0,2",
        {"kind": "forbid", "shape": "capsule", "a_mm": [0, 50, 0], "b_mm": [0, 70, 0], "radius_mm": 2},
    ),
]


@pytest.mark.parametrize("text, d", SAME)
def test_text_and_dict_give_the_same_region_in_simulation_and_layout(text, d):
    sim_text, sim_dict = parse_blocker(text), blocker_from_dict(d)
    assert sim_text == sim_dict
    shapes, notes = parse_forbid([text, d])
    assert not notes and len(shapes) == 2
    assert shapes[0].blocker == shapes[1].blocker == sim_text
    lo, hi = sim_text.bounds(None)
    q = np.random.default_rng(3).uniform(lo - 0.005, hi + 0.005, (4000, 3))
    inside = sim_text.contains(q, None)
    assert 20 < inside.sum() < len(q) - 20  # the sample straddles the region
    for s in shapes:
        assert np.array_equal(s.contains(q), inside)


def test_box_containment_numbers():
    (s,), _ = parse_forbid(["forbid:box:0,0,0,10,10,10"])
    q = np.array([[5, 5, 5], [10, 10, 10], [10.1, 5, 5], [-0.1, 5, 5]]) / 1000.0
    assert s.contains(q).tolist() == [True, True, False, False]  # the boundary counts as inside
    assert s.kind == "box" and s.label == "forbid:box:0,0,0,10,10,10"


@pytest.mark.parametrize(
    "bad",
    [
        {"kind": "forbid", "shape": "box", "min": [0, 0, 0], "max": [10, 10, 10]},
        {"kind": "forbid", "shape": "sphere", "centre_m": [0, 0, 0], "radius_mm": 5},
    ],
)
def test_a_dict_without_mm_suffix_is_refused_in_both(bad):
    with pytest.raises(GravError, match="without the _mm suffix") as sim:
        as_blockers([bad])
    with pytest.raises(GravError, match="without the _mm suffix") as lay:
        parse_forbid([bad])
    assert str(sim.value) == str(lay.value) and str(sim.value).count(".") <= 3
    with pytest.raises(GravError, match="without the _mm suffix"):
        optimize_layout(synthetic_grav(), [{"name": "a", "fingers": ["index"]}], max_candidates=100, forbid=[bad])


def test_bad_shapes_are_one_sentence_not_a_note():
    for bad, words in [
        ("forbid:cube:0,0,0,1,1,1", "the shape must be one of"),
        ({"kind": "forbid", "shape": "box", "min_mm": [0, 0], "max_mm": [1, 1, 1]}, "must have 3 numbers"),
        ({"kind": "forbid", "shape": "sphere", "centre_mm": [0, 0, 0], "radius_mm": float("nan")}, "finite"),
        ({"kind": "forbid", "shape": "faces", "group": "blade", "margin_mm": "wide"}, "must be numbers"),
        (42, "cannot use int as a blocker"),
    ]:
        with pytest.raises(GravError, match=words):
            parse_forbid([bad])


def test_obstruct_is_skipped_and_shapes_pass_through():
    keep = Shape(parse_blocker("forbid:sphere:0,0,0,1"))
    shapes, notes = parse_forbid(
        [keep, "obstruct:box:0,0,0,1,1,1", Blocker("forbid", "box", (0, 0, 0, 0.001, 0.001, 0.001))]
    )
    assert [s.kind for s in shapes] == ["sphere", "box"] and shapes[0] is keep and not notes


def test_face_group_needs_the_object_and_gets_it_lazily():
    import grav_design.objects as objects

    calls = []

    def knife():
        calls.append(1)
        return objects.get_object("knife")

    parse_forbid(["forbid:box:0,0,0,1,1,1"], obj=knife)
    assert not calls  # no faces blocker: the object is not loaded
    shapes, notes = parse_forbid(["forbid:faces:blade:5"], obj=knife)
    assert calls == [1] and len(shapes) == 1 and not notes
    k = objects.get_object("knife")
    blade = k.mesh.vertices[k.mesh.faces[k.face_group("blade")].reshape(-1)][:20]
    pts = np.vstack([blade, k.mesh.bounds[1] + 0.05])
    assert shapes[0].contains(pts).tolist() == [True] * 20 + [False]
    assert shapes[0].contains(pts).tolist() == [True] * 20 + [False]  # the region's grid is built once
    assert len(shapes[0].blocker._grids) == 1
    shapes, notes = parse_forbid(["forbid:faces:blade"], obj=lambda: None)
    assert not shapes and "not checked" in notes[0]


def test_text_forbid_box_works_in_the_layout():
    """Before issue 13 the layout dropped ``forbid:box:...`` text with only a note."""
    grav = synthetic_grav()
    spec = [{"name": "a", "fingers": ["index"]}]
    free = optimize_layout(grav, spec, max_candidates=300)
    p = np.asarray(free.widgets[0].position_mm)
    lo, hi = p - 15, p + 15
    text = "forbid:box:" + ",".join(f"{v:.6f}" for v in np.concatenate([lo, hi]))
    lay = optimize_layout(grav, spec, max_candidates=300, forbid=[text])
    assert lay.constraints["forbid_blockers"] == 1 and not any("not checked" in n for n in lay.notes)
    q = np.asarray(lay.widgets[0].position_mm)
    assert not np.all((q >= lo) & (q <= hi)) and np.linalg.norm(q - p) > 1.0
    d = {"kind": "forbid", "shape": "box", "min_mm": lo.tolist(), "max_mm": hi.tolist()}
    same = optimize_layout(grav, spec, max_candidates=300, forbid=[d])
    assert np.allclose(same.widgets[0].position_mm, q, atol=1e-6)
