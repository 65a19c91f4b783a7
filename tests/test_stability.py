"""Grasp stability (grav_design.stability, solvers/grasp_wrench.py): closed-form cases, the LP
cross-check, contacts and mass from real geometry, the CLI and its one-sentence errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from solvers import grasp_wrench as gw

G = 9.81


def _weight(mass_kg, direction=(0.0, 0.0, -1.0)):
    d = np.asarray(direction, float)
    return np.r_[mass_kg * G * d / np.linalg.norm(d), 0.0, 0.0, 0.0][None]


# --- the engine on closed-form cases -----------------------------------------------------------
@pytest.mark.parametrize("torsion", [None, 0.004])
@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0])
def test_two_opposing_fingertips_on_a_box_hold_iff_the_cone_admits_the_weight(mu, torsion):
    # fingertips on the faces x = +-20 mm of a box, pressing inwards; gravity -z through the centre
    a, fmax = 0.02, 10.0
    basis = gw.contact_basis(
        np.array([[a, 0, 0], [-a, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]]), length=0.05, torsion=torsion
    )
    limit_kg = 2 * mu * fmax / G  # the two cones carry at most 2 mu fmax upwards
    for m, holds in ((0.98 * limit_kg, True), (1.02 * limit_kg, False)):
        alpha = gw.load_factors_socp(basis, mu, np.full((1, 2), fmax), _weight(m))[0]
        assert alpha == pytest.approx(2 * mu * fmax / (m * G), rel=1e-5)
        assert (alpha >= 1.0) == holds
        lp = gw.load_factors_lp(basis, mu, np.full((1, 2), fmax), _weight(m), edges=64)[0]
        if torsion is None:  # a generator of the 64 lies along the vertical tangent: exact
            assert lp == pytest.approx(alpha, rel=1e-6)
        else:  # an inscribed polytope of the (ft1, ft2, tau) ball: below, and close
            assert 0.9 * alpha <= lp <= alpha * (1 + 1e-9)


def test_a_single_contact_never_holds_a_tilted_weight():
    rng = np.random.default_rng(3)
    tilted = gw.tangent_frames(np.array([[0.0, 0, -1]]))[0][0]
    dirs = [np.array([0, 0, -1.0]) * math.cos(0.5) + tilted * math.sin(0.5)]
    for _ in range(20):
        p = rng.normal(size=(1, 3)) * 0.03
        n = rng.normal(size=(1, 3))
        for torsion in (None, 0.004):
            basis = gw.contact_basis(p, n / np.linalg.norm(n), length=0.05, torsion=torsion)
            for d in dirs + [np.array([0, 0, -1.0])]:
                assert gw.load_factors_socp(basis, 0.5, np.full((1, 1), 10.0), _weight(0.05, d))[0] < 1e-6
    # even right under the centre of mass, pushing straight up, it slips or tips once tilted
    basis = gw.contact_basis(np.array([[0, 0, -0.02]]), np.array([[0, 0, 1.0]]), length=0.05)
    assert gw.load_factors_socp(basis, 0.5, np.full((1, 1), 10.0), _weight(0.05))[0] == pytest.approx(
        10 / (0.05 * G), rel=1e-5
    )
    assert gw.load_factors_socp(basis, 0.5, np.full((1, 1), 10.0), _weight(0.05, dirs[0]))[0] < 1e-6


def test_the_lp_is_an_inner_approximation_that_converges_to_the_cone():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(6, 3)) * 0.03
    basis = gw.contact_basis(p, -p / np.linalg.norm(p, axis=1, keepdims=True), length=0.05)
    d = np.vstack([_weight(0.2, rng.normal(size=3)) for _ in range(5)])
    exact = gw.load_factors_socp(basis, 0.5, np.full((5, 6), 10.0), d)
    prev = None
    for edges in (4, 8, 32, 128):
        lp = gw.load_factors_lp(basis, 0.5, np.full((5, 6), 10.0), d, edges=edges)
        assert np.all(lp <= exact * (1 + 1e-6) + 1e-9)
        if prev is not None:
            assert np.all(lp >= prev - 1e-7)
        prev = lp
    assert prev == pytest.approx(exact, rel=2e-3)


def test_an_offset_that_cannot_be_resisted_is_nan_and_absent_contacts_carry_nothing():
    basis = gw.contact_basis(
        np.array([[0.02, 0, 0], [-0.02, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]]), length=0.05
    )
    heavy = _weight(10.0)  # 98 N against 2 x 0.5 x 10 N of friction
    unit = np.array([[1.0, 0, 0, 0, 0, 0]])
    assert np.isnan(gw.load_factors_socp(basis, 0.5, np.full((1, 2), 10.0), unit, heavy)).all()
    assert np.isnan(gw.load_factors_lp(basis, 0.5, np.full((1, 2), 10.0), unit, heavy)).all()
    # one contact's bound 0: the pair cannot pinch any more
    assert gw.load_factors_socp(basis, 0.5, np.array([[10.0, 0.0]]), _weight(0.01))[0] < 1e-6


# --- the domain on hand-made contacts (closed form) -------------------------------------------
@pytest.fixture(scope="module")
def box_grasp():
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.objects import builtin_object

    return grasp_from_template(get_hand("adult-male-50"), builtin_object("box"), "tripod", allow_invalid=True)


def _pinch_on_palm(mass_kg):
    """Thumb and index pinch the box sides (x = +-20 mm); the palm supports it from below."""
    from grav_design.stability import Contact, MassProperties

    contacts = [
        Contact("thumb", "distal", np.array([0.02, 0, 0]), np.array([-1.0, 0, 0]), 0.0),
        Contact("index", "distal", np.array([-0.02, 0, 0]), np.array([1.0, 0, 0]), 0.0),
        Contact("palm", "palm", np.array([0.0, 0, -0.03]), np.array([0.0, 0, 1.0]), 0.0),
    ]
    return contacts, MassProperties(mass_kg, np.zeros(3), 0.05, None, "mesh", None)


@pytest.mark.parametrize("method", ["socp", "lp"])
def test_required_and_releasable_follow_the_closed_form(box_grasp, method):
    from grav_design.stability import stability

    fmax, mu = 10.0, 0.5
    # (a) light: the palm alone carries it (no tilt) -> both fingers may leave together
    c, m = _pinch_on_palm(0.8 * fmax / G)
    r = stability(box_grasp, contacts=c, mass=m, tilt_deg=0, method=method, friction=mu, max_force_n=fmax)
    assert r.holds and not r.required
    assert r.releasable["exact"] == r.releasable["greedy"] == ["thumb", "index", "middle", "ring", "little"]
    assert r.load_factor == pytest.approx(fmax * (1 + 2 * mu) / (m.mass_kg * G), rel=1e-4 if method == "socp" else 2e-2)
    # (b) heavier than the palm alone (fmax) but within palm + the pinch's friction fmax (1 + 2 mu)
    c, m = _pinch_on_palm(1.5 * fmax / G)
    r = stability(box_grasp, contacts=c, mass=m, tilt_deg=0, method=method, friction=mu, max_force_n=fmax)
    assert r.holds and r.required == ("thumb", "index")
    assert r.releasable["exact"] == ["middle", "ring", "little"]
    assert [f["quality_without"] for f in r.fingers if f["required"]] == [0.0, 0.0]
    # (c) heavier than that: nothing holds it
    c, m = _pinch_on_palm(1.05 * fmax * (1 + 2 * mu) / G)
    r = stability(box_grasp, contacts=c, mass=m, tilt_deg=0, method=method, friction=mu, max_force_n=fmax)
    assert not r.holds and r.quality == 0.0 and any("cannot hold" in n for n in r.notes)
    # the friction cone decides: the same mass holds with mu = 0.8
    r = stability(box_grasp, contacts=c, mass=m, tilt_deg=0, method=method, friction=0.8, max_force_n=fmax)
    assert r.holds


def test_the_tilt_cone_is_the_worst_case(box_grasp):
    from grav_design.stability import gravity_directions, stability

    d = gravity_directions((0, 0, -2), 30)
    assert len(d) == 7 and np.allclose(np.linalg.norm(d, axis=1), 1)
    assert np.degrees(np.arccos(np.clip(d[1:] @ [0, 0, -1.0], -1, 1))) == pytest.approx(np.full(6, 30.0))
    # the palm alone under a 30 degree tilt: the weight no longer points through the contact
    c, m = _pinch_on_palm(0.5 / G)
    assert stability(box_grasp, contacts=c[2:], mass=m, tilt_deg=0, friction=0.5).holds
    assert not stability(box_grasp, contacts=c[2:], mass=m, tilt_deg=30, friction=0.5).holds


def test_force_closure_and_quality(box_grasp):
    from grav_design.stability import Contact, MassProperties, stability

    # six contacts, two on each pair of opposite faces of a 40 mm cube: force closure
    e = np.eye(3)
    contacts = []
    for k, f in zip(range(3), ("thumb", "index", "middle")):
        for s in (1, -1):
            off = 0.01 * e[(k + 1) % 3]
            contacts.append(Contact(f, "distal", s * 0.02 * e[k] + off, -s * e[k], 0.0))
    m = MassProperties(0.1, np.zeros(3), 0.04, None, "mesh", None)
    r = stability(box_grasp, contacts=contacts, mass=m)
    assert r.force_closure and r.holds and r.quality > 0
    # the same grasp at twice the mass: the same extra force, half as many weights
    r2 = stability(box_grasp, contacts=contacts, mass=MassProperties(0.2, np.zeros(3), 0.04, None, "mesh", None))
    assert 0 < r2.quality < r.quality
    # two opposing point contacts are never force closure (no torque about their line)
    r3 = stability(box_grasp, contacts=contacts[:2], mass=m, tilt_deg=0, contact_model="point")
    assert not r3.force_closure


# --- real geometry ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def knife_grasp():
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.objects import builtin_object

    return grasp_from_template(get_hand("adult-male-50"), builtin_object("knife"), "medium_wrap", allow_invalid=True)


def test_contacts_lie_on_the_surface_with_inward_normals(knife_grasp):
    import trimesh

    from grav_design.stability import grasp_contacts

    cs = grasp_contacts(knife_grasp)
    assert cs and {c.finger for c in cs} <= {"thumb", "index", "middle", "ring", "little", "palm"}
    mesh = knife_grasp.object.mesh
    pts = np.array([c.point for c in cs])
    nrm = np.array([c.normal for c in cs])
    _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
    assert dist.max() < 1e-6
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0)
    assert not mesh.contains(pts - 0.002 * nrm).any()  # behind the contact: the hand
    assert mesh.contains(pts + 0.0005 * nrm).mean() > 0.8  # ahead: the object (thin edges aside)
    # every grasping digit the grasp reports within the tolerance has a contact
    for f, c in knife_grasp.contacts.items():
        if c.get("distance_mm") is not None and c["distance_mm"] <= 1.0:
            assert f in {x.finger for x in cs}


def test_mass_from_volume_density_override_and_open_scan(tmp_path):
    import trimesh

    from grav_design.errors import GravError
    from grav_design.objects import builtin_object, load_object
    from grav_design.objects.types import GraspObject
    from grav_design.stability import mass_properties

    box = builtin_object("box")
    m = mass_properties(box)
    assert m.mass_kg == pytest.approx(box.mesh.volume * 1e6 * 0.7 / 1000) and m.note is None
    assert np.allclose(m.com, box.mesh.center_mass)
    assert mass_properties(box, mass_g=250).mass_kg == pytest.approx(0.25)
    assert mass_properties(box, density_g_cm3=1.4).mass_kg == pytest.approx(2 * m.mass_kg)
    # an open box: its convex hull, said so
    mesh = trimesh.creation.box((0.05, 0.06, 0.08))
    mesh.faces = mesh.faces[2:]
    mesh.export(tmp_path / "open.obj")
    op = mass_properties(load_object(tmp_path / "open.obj"))
    assert op.source == "convex hull" and "convex hull" in op.note and "not watertight" in op.note
    assert op.mass_kg == pytest.approx(0.05 * 0.06 * 0.08 * 1e6 * 0.7 / 1000, rel=1e-6)
    # no volume at all: one sentence, unless the mass is given
    flat = trimesh.creation.box((0.05, 0.05, 0.0))
    obj = GraspObject("sheet", flat, {}, "x", False, "test")
    with pytest.raises(GravError, match="volume of the object 'sheet' cannot be computed.*--mass-g"):
        mass_properties(obj)
    assert mass_properties(obj, mass_g=10).source == "surface"


def _check_lp_against_the_cones(grasp):
    """The LP's inscribed 16-gon lies between the cone of mu and that of mu cos(pi/16): its load
    factors are sandwiched between the two conic solves, and its `required` decisions agree with
    the conic one except inside that gap. Returns the number of disagreements (all in the gap)."""
    from grav_design.stability import stability

    r = stability(grasp)
    lp = stability(grasp, method="lp", contacts=r.contacts, mass=r.mass)
    inner = stability(grasp, friction=0.5 * math.cos(math.pi / 16), contacts=r.contacts, mass=r.mass)
    assert inner.load_factor * (1 - 1e-5) - 1e-7 <= lp.load_factor <= r.load_factor * (1 + 1e-5) + 1e-7
    gaps = 0
    for f, f_lp, f_in in zip(r.fingers, lp.fingers, inner.fingers):
        if f["required"] != f_lp["required"]:
            assert not f["required"] and f_lp["required"] and f_in["required"], f["finger"]  # only in the gap
            gaps += 1
    return r, gaps


def test_lp_agrees_with_the_conic_solve_on_builtin_grasps(knife_grasp):
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.objects import builtin_object

    hand = get_hand("adult-male-50")
    grasps = [knife_grasp] + [
        grasp_from_template(hand, builtin_object(o), t, frame=fr, allow_invalid=True)
        for o, fr, t in (("mug", "handle", "hook"), ("cylinder", "body", "medium_wrap"), ("spatula", "neck", "tripod"))
    ]
    held = 0
    for g in grasps:
        r, gaps = _check_lp_against_the_cones(g)
        assert gaps == 0, g.object.name
        held += r.holds
    assert held >= 2


def test_the_knife_power_grip_spares_fingers_and_the_json_has_the_issue_keys(knife_grasp):
    from grav_design.stability import stability

    r = stability(knife_grasp)
    d = r.to_dict()
    assert set(d) == {
        "fingers",
        "releasable",
        "contacts",
        "mass_g",
        "mass_source",
        "mass_citation",
        "com_mm",
        "contact_model",
        "friction",
        "force_closure",
        "quality",
        "max_force_n",
    }
    assert d["contact_model"] == "soft" and d["max_force_n"] == 20.0 and d["mass_source"] == "volume x density"
    assert [set(f) for f in d["fingers"]] == [{"finger", "required", "quality_without"}] * 5
    assert all(set(c) == {"finger", "part", "point_mm", "normal"} for c in d["contacts"])
    assert r.holds and d["releasable"]["exact"] and set(d["releasable"]["greedy"]) <= set(r.spare)
    # the exact set is at least as large as the greedy one, and both hold
    assert len(d["releasable"]["exact"]) >= len(d["releasable"]["greedy"])
    # a heavier knife loses margin: fewer spare fingers, never more
    heavy = stability(knife_grasp, mass_g=1500)
    assert set(heavy.spare) <= set(r.spare)


def test_bad_input_sentences(knife_grasp):
    from grav_design.errors import GravError
    from grav_design.grasp.core import Grasp
    from grav_design.stability import stability

    far = np.array(knife_grasp.wrist_pose)
    far[:3, 3] += [0, 0.5, 0]
    away = Grasp(knife_grasp.hand, knife_grasp.object, far, knife_grasp.angles, knife_grasp.roles)
    with pytest.raises(GravError, match="does not touch the object 'knife'"):
        stability(away)
    for kw, words in (
        ({"mass_g": 0}, "mass must be a number more than 0 g"),
        ({"mass_g": -5}, "mass must be"),
        ({"friction": 0}, "friction coefficient must be a number more than 0"),
        ({"friction": float("nan")}, "friction coefficient must be"),
        ({"friction": {"knife": -1}}, "friction coefficient of 'knife'"),
        ({"max_force_n": 0}, "maximum contact force"),
        ({"gravity": (0, 0, 0)}, "gravity must be"),
        ({"tilt_deg": 90}, "tilt"),
        ({"contact_model": "sticky"}, "contact model"),
    ):
        with pytest.raises(GravError, match=words):
            stability(knife_grasp, **kw)


def test_per_object_friction_mapping(knife_grasp):
    from grav_design.stability import friction_for

    assert friction_for(knife_grasp.object) == 0.8  # the validity check's (issue 24)
    assert friction_for(knife_grasp.object, {"knife": 0.3, "default": 0.9}) == 0.3
    assert friction_for(knife_grasp.object, {"mug": 0.3, "default": 0.9}) == 0.9


def test_cli_stability_json_and_errors(knife_grasp, tmp_path, capsys):
    from grav_design.cli import main

    path = tmp_path / "knife.json"
    knife_grasp.save(path)
    assert main(["stability", str(path), "--json", "--mass-g", "40", "--friction", "0.6"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["mass_g"] == 40 and doc["friction"] == 0.6 and len(doc["fingers"]) == 5
    assert main(["stability", str(path)]) == 0
    out = capsys.readouterr().out
    assert "required" in out and "releasable together (exact)" in out
    for args, words in (
        (["--mass-g", "0"], "mass"),
        (["--friction", "nan"], "friction"),
        (["--friction", "-1"], "friction"),
        (["--gravity", "1,2"], "--gravity"),
    ):
        assert main(["stability", str(path), *args]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert main(["stability", str(tmp_path / "missing.json")]) == 2


def test_importing_stability_does_not_load_cvxpy():
    code = "import sys, grav_design.stability, grav_design.cli.stability_cmds; print('cvxpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_simulate_releasable_records_the_stability_check(knife_grasp):
    from grav_design.simulate import simulate

    grav = simulate(knife_grasp, fingers="releasable", step_deg=30, backend="exact")
    meta = grav.metadata["stability"]
    assert meta["holds"] and set(grav.fingers) == set(meta["spare"]) and meta["contact_model"] == "soft"
    # with the validity check's soft contacts, mu 0.8 and 20 N the 33 g knife spares any one finger
    # (with point contacts, mu 0.5 and 10 N the little finger was required: docs/stability.md)
    assert "thumb" in grav.fingers and "little" in grav.fingers
    point = simulate(knife_grasp, fingers="releasable", step_deg=30, backend="exact", mass_g=33)
    assert point.metadata["stability"]["mass_g"] == pytest.approx(33.0)


def test_real_ycb_affordance_grasps_agree_with_the_lp(shared_data_dir):
    from grav_design.errors import GravError
    from grav_design.grasp import ycb_affordance as ya

    recs = [r for r in ya.read_records(shared_data_dir) if ya.mesh_path(shared_data_dir, r.ycb_id).is_file()]
    picks = [recs[i].file for i in np.linspace(0, len(recs) - 1, 4).round().astype(int)]
    n = 0
    for res in ya.import_all(shared_data_dir, records=picks):
        if res.status != "ok":
            continue
        try:
            _check_lp_against_the_cones(res.grasp)
        except GravError as exc:  # a record without contacts is a sentence, nothing else
            assert "does not touch" in str(exc)
            continue
        n += 1
    assert n >= 2


def test_stability_and_the_validity_check_hold_a_grasp_with_the_same_contacts(knife_grasp):
    """One contact implementation (issue 24): on the knife's power grip (palm on the handle) the
    stability command's contacts are the validity check's ``holds`` contacts, palm ones included
    (same points, normals, parts), and with gravity along each of the check's six directions, no
    tilt and the exact cones, stability's load factor is the check's for that direction."""
    from grav_design.grasp.validity import DIRECTIONS, check_grasp
    from grav_design.stability import grasp_contacts, stability

    v = check_grasp(knife_grasp, method="socp")
    cs = grasp_contacts(knife_grasp)
    assert sum(c.finger == "palm" and c.part == "palm" for c in cs) >= 2  # the palm holds it too
    assert len(cs) == len(v.contacts)
    for c in cs:  # each stability contact is one of the check's (the JSON rounds to 0.1 um)
        part = c.part if c.finger == "palm" else f"{c.finger} {c.part}"
        same = [
            x
            for x in v.contacts
            if x["part"] == part and np.allclose(np.array(x["point_mm"]) / 1000.0, c.point, atol=1e-7)
        ]
        assert len(same) == 1 and np.allclose(same[0]["normal"], c.normal, atol=1e-6), (part, c.point)
    for name, d in DIRECTIONS.items():
        s = stability(knife_grasp, gravity=d, tilt_deg=0, contacts=cs)
        assert s.load_factor == pytest.approx(v.per_direction[name], rel=1e-4, abs=1e-6), name
    assert v.per_direction["-z"] > 1.0  # a grip that holds, not two zeros
