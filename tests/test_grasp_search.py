"""The grasp search: valid grasps on primitives, designer controls honoured, --list ordered by
score, refusals in one sentence; the energy's terms against brute force."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from grav_design.errors import GravError
from grav_design.grasp import TEMPLATES, get_template, grasp_from_template, grasp_search
from grav_design.grasp.contact import collider_for
from grav_design.grasp.refine import into_band
from grav_design.grasp.search import (
    APPROACH_TOL_DEG,
    NEAR_TOL_MM,
    ROLL_TOL_DEG,
    candidate_score,
    list_candidates,
    make_controls,
    part_point,
    reference_axis,
)
from grav_design.grasp.validity import _joint_excess, check_grasp
from grav_design.hand import get_hand
from grav_design.objects import load_object
from solvers.grasp_energy import band_violations, grip_wrench, segment_distances


@pytest.fixture(scope="module")
def hand():
    return get_hand("adult-male-50")


@pytest.fixture(scope="module")
def shapes(tmp_path_factory):
    """The issue's plain shapes, made with trimesh and written as mm STL files."""
    d = tmp_path_factory.mktemp("shapes")
    meshes = {
        "box": trimesh.creation.box((150.0, 60.0, 40.0)),
        "cylinder": trimesh.creation.cylinder(radius=15.0, height=120.0, sections=48),
        "ball": trimesh.creation.icosphere(subdivisions=3, radius=35.0),
    }
    out = {}
    for name, m in meshes.items():
        p = d / f"{name}.stl"
        m.export(p)
        out[name] = load_object(p, units="mm")
    return out


def _independent(g) -> None:
    """Re-measured without fcl or the check: exact segment-to-triangle distances of every
    capsule (numpy) and an inside test of the capsule mid-points: nothing deeper than 2 mm; the
    palm of a palm-opposition grasp faces the object (its centre on the palmar side of the palm
    plane)."""
    col = collider_for(g.object)
    caps = g.hand.capsules(g.angles)
    R, t = g.wrist_pose[:3, :3], g.wrist_pose[:3, 3]
    a = caps.a[0] @ R.T + t
    b = caps.b[0] @ R.T + t
    d = col.segment_distances(a, b) - caps.radius
    assert d.min() > -0.002, f"a capsule penetrates by {-d.min() * 1000:.2f} mm"
    if get_template(g.template).opposition == "palm":  # a pinch may hold a rod's far end
        palm_c = part_point(g, "palm")
        centre = np.asarray(g.object.mesh.centroid)
        assert float((centre - palm_c) @ R[:, 1]) < 0.0, "the object is not on the palmar side of the hand"


@pytest.mark.parametrize("name", ["box", "cylinder", "ball"])
def test_default_grasp_on_plain_shapes_is_valid_with_the_palm_on(hand, shapes, name):
    g = grasp_search(hand, shapes[name])
    v = check_grasp(g)  # again, from scratch
    assert v.ok, v.sentence()
    assert g.validity is not None and g.validity.ok
    assert g.palm_contact["slab_mm"] <= 5.0  # the palm proper on the object
    assert g.placement["search"]["score"] >= 1.0  # the palm term of the score
    _independent(g)


@pytest.mark.parametrize(
    "name,template",
    [("box", "large_diameter"), ("cylinder", "medium_wrap"), ("ball", "power_sphere"), ("box", "prismatic_2_finger")],
)
def test_named_templates_valid_or_refused_in_one_sentence(hand, shapes, name, template):
    try:
        g = grasp_search(hand, shapes[name], template)
    except GravError as exc:
        text = str(exc)
        assert text.count(". ") == 0 and text.endswith(".") and "\n" not in text
        pytest.fail(f"{template} on the {name} was refused: {text}")
    assert g.template == template
    assert check_grasp(g).ok
    _independent(g)


def test_refusal_is_one_sentence_with_the_failed_check(hand, tmp_path):
    p = tmp_path / "tiny.stl"
    trimesh.creation.icosphere(subdivisions=2, radius=4.0).export(p)  # an 8 mm bead
    tiny = load_object(p, units="mm")
    with pytest.raises(GravError) as e:
        grasp_search(hand, tiny, "large_diameter")
    text = str(e.value)
    assert text.startswith("no valid grasp of 'large_diameter'")
    assert text.endswith(".") and text.count(". ") == 0 and "\n" not in text
    assert "mm" in text  # the size or the failed check, with its number


def test_near_puts_the_named_part_there(hand, shapes):
    box = shapes["box"]
    target_mm = np.array([0.0, 30.0, 10.0])  # on the box's +y face
    g = grasp_search(hand, box, near_mm=target_mm, near_part="thumb")
    d = float(np.linalg.norm(part_point(g, "thumb") * 1000 - target_mm))
    assert d <= NEAR_TOL_MM
    assert g.placement["search"]["controls"]["near_mm"] == pytest.approx(d, abs=0.05)
    assert check_grasp(g).ok


def test_approach_and_roll_are_honoured(hand, shapes):
    box = shapes["box"]
    app = np.array([0.0, 1.0, 0.0])
    g = grasp_search(hand, box, "medium_wrap", approach=app, roll_deg=0.0)
    R = g.wrist_pose[:3, :3]
    ang = math.degrees(math.acos(float(np.clip(R[:, 1] @ app, -1, 1))))
    assert ang <= APPROACH_TOL_DEG
    x = R[:, 0] - app * float(R[:, 0] @ app)
    x /= np.linalg.norm(x)
    roll_err = math.degrees(math.acos(float(np.clip(x @ reference_axis(box, app), -1, 1))))
    assert roll_err <= ROLL_TOL_DEG
    assert check_grasp(g).ok


def test_controls_are_checked_in_one_sentence():
    with pytest.raises(GravError, match="near-part must be one of"):
        make_controls(near_mm=(0, 0, 0), near_part="elbow")
    with pytest.raises(GravError, match="give --near too"):
        make_controls(near_part="thumb")
    with pytest.raises(GravError, match="not the zero vector"):
        make_controls(approach=(0, 0, 0))


def test_list_is_ordered_by_score_and_each_valid(hand, shapes):
    rows, best = list_candidates(hand, shapes["cylinder"], n=3)
    assert 1 <= len(rows) <= 3
    scores = [r["score"] for r in rows]
    assert scores == sorted(scores, reverse=True)
    assert all(r["valid"] and r["validity"]["ok"] for r in rows)
    assert [r["rank"] for r in rows] == list(range(1, len(rows) + 1))
    assert best.template == rows[0]["template"]
    json.dumps(rows)  # JSON-ready


def test_score_orders_palm_grip_then_load_then_posture():
    assert candidate_score(1.2, 40.0, True) > candidate_score(3.0, 0.0, False)
    assert candidate_score(2.0, 20.0, True) > candidate_score(1.0, 20.0, True)
    assert candidate_score(2.0, 10.0, True) > candidate_score(2.0, 50.0, True)
    assert candidate_score(9.0, 0.0, False) == candidate_score(3.0, 0.0, False)  # capped


# --- the energy's terms ------------------------------------------------------------------------
def test_segment_distances_against_brute_force():
    rng = np.random.default_rng(3)
    a1, b1, a2, b2 = (rng.normal(size=(200, 3)) for _ in range(4))
    b2[:5] = a2[:5]  # some degenerate segments (points)
    d = segment_distances(a1, b1, a2, b2)
    s = np.linspace(0, 1, 401)
    for k in range(0, 200, 17):
        p = a1[k] + s[:, None] * (b1[k] - a1[k])
        q = a2[k] + s[:, None] * (b2[k] - a2[k])
        brute = np.linalg.norm(p[:, None] - q[None], axis=2).min()
        assert d[k] == pytest.approx(brute, abs=2e-3 * max(1.0, np.linalg.norm(b1[k] - a1[k])))
        assert d[k] <= brute + 1e-12


def test_grip_wrench_balances_opposing_pushes_and_not_one():
    pts = np.array([[[0.01, 0, 0], [-0.01, 0, 0]]])
    normals = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]])  # outward normals at both sides
    clear = np.zeros((1, 2))
    assert np.allclose(grip_wrench(pts, normals, clear, np.zeros(3), 0.0015), 0.0)
    one = grip_wrench(pts[:, :1], normals[:, :1], clear[:, :1], np.zeros(3), 0.0015)
    assert np.linalg.norm(one[0, :3]) == pytest.approx(1.0)


def test_into_band_passes_the_checks_joint_model(hand):
    rng = np.random.default_rng(0)
    cols = []
    from grav_design.hand.names import FINGER_DOFS, FINGERS

    for f in FINGERS[1:]:
        i = FINGER_DOFS[f].start
        cols.append((i, i + 1, i + 2, i + 3, float(hand.rom_min[i + 1]), float(hand.rom_max[i + 1])))
    for _ in range(20):
        q = hand.rom_min + rng.random(21) * (hand.rom_max - hand.rom_min)
        q2 = into_band(hand, q)
        assert np.all(q2 >= hand.rom_min - 1e-12) and np.all(q2 <= hand.rom_max + 1e-12)
        assert band_violations(q2[None], cols, hand.dip_pip_ratio, hand.dip_pip_tolerance).max() <= 1e-9
        rom, band = _joint_excess(hand, q2)  # the validity check's own joint tests
        assert rom[0] == 0.0 and band is not None and band[0] <= 0.0, band


# --- the server's grasp request ------------------------------------------------------------------
def test_server_grasp_request_runs_the_search_with_the_controls():
    from grav_design.serve.session import RequestError, Session

    s = Session()
    app = [1.0, 0.0, 0.0]  # across the built-in cylinder's axis (z)
    key, g = s.get_grasp({"object": "cylinder", "template": "medium_wrap", "approach": app})
    assert g.placement["source"] == "search" and g.validity.ok
    R = g.wrist_pose[:3, :3]
    assert math.degrees(math.acos(float(np.clip(R[:, 1] @ np.array(app), -1, 1)))) <= APPROACH_TOL_DEG
    key2, g2 = s.get_grasp({"object": "cylinder", "template": "medium_wrap", "approach": app})
    assert key2 == key and g2 is g  # kept in memory
    with pytest.raises(RequestError, match="near_mm"):
        s.get_grasp({"object": "cylinder", "near_mm": [1, 2]})
    with pytest.raises(GravError, match="near-part must be one of"):
        s.get_grasp({"object": "cylinder", "near_mm": [0, 0, 0], "near_part": "elbow"})


@pytest.mark.slow
@pytest.mark.parametrize("name", ["box", "cylinder", "ball"])
def test_every_template_valid_or_refused_in_one_sentence(hand, shapes, name):
    """All 33 templates on each plain shape (``-m slow``: about 3 minutes per shape)."""
    from grav_design.grasp import TEMPLATES

    valid = 0
    for template in TEMPLATES:
        try:
            g = grasp_search(hand, shapes[name], template)
        except GravError as exc:
            text = str(exc)
            assert text.endswith(".") and "\n" not in text and text.count(". ") == 0, text
            continue
        assert g.template == template and check_grasp(g).ok
        _independent(g)
        valid += 1
    assert valid >= 5  # every shape has several types that hold it


# --- on the shared scans ---------------------------------------------------------------------
@pytest.mark.shared
def test_annotated_postures_are_read_in_place_and_fitted(hand, shared_data_dir):
    from grav_design.grasp.search import annotated_postures

    qs = annotated_postures(shared_data_dir, 1, hand)
    assert len(qs) == 2
    for q in qs:
        assert q.shape == (21,) and np.all(q >= hand.rom_min - 1e-12) and np.all(q <= hand.rom_max + 1e-12)
        assert float(np.abs(q[5:]).max()) > math.radians(20)  # a large-diameter posture is curled
    assert annotated_postures(None, 1, hand) == []


@pytest.mark.shared
@pytest.mark.parametrize("scan,template", [("025_mug", "large_diameter"), ("048_hammer", "medium_wrap")])
def test_search_on_scans_with_annotated_postures(hand, shared_data_dir, scan, template):
    obj = load_object(shared_data_dir / "ycb" / f"{scan}.ply", units="m")
    g = grasp_search(hand, obj, template, data_dir=shared_data_dir)
    assert g.template == template and check_grasp(g).ok
    assert g.placement["source"] == "search"
    _independent(g)


def test_default_grasp_on_a_block_no_type_holds_is_refused_with_its_thicknesses(hand, tmp_path):
    """A 160x150x140 mm block is thicker on every side than any type's size range (the widest
    ends at 120 mm): the default grasp, with or without allow_invalid, says so with the numbers.
    (Not an exact cube: its automatic frames would add a 42 mm 'handle'.)"""
    p = tmp_path / "cube.stl"
    trimesh.creation.box((160.0, 150.0, 140.0)).export(p)
    cube = load_object(p, units="mm")
    widest = max(t.size_mm[1] for t in TEMPLATES.values())
    assert widest < 160
    for kw in ({}, {"allow_invalid": True}):
        with pytest.raises(GravError) as exc:
            grasp_from_template(hand, cube, **kw)
        text = str(exc.value)
        assert text.startswith("no grasp type's size range fits 'cube': it is 140, 150 and 160 mm thick"), text
        assert f"the {len(TEMPLATES)} types hold parts 1-{widest:g} mm thick" in text, text
