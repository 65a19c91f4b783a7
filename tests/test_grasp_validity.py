"""The grasp validity check (issue 24): hand-built failing cases with their numbers, and the check
held against a second, independent implementation written here (trimesh signed distances and
closest points on capsule-axis samples, brute-force sampled overlaps, scipy's linprog with
polyhedral soft-finger cones) on primitive shapes and on the shared YCB scans.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from grav_design.errors import GravError
from grav_design.grasp import Grasp, grasp_from_template, load_grasp
from grav_design.grasp.auto import grasp_from_template as place_template
from grav_design.grasp.templates import TEMPLATES, get_template
from grav_design.grasp.validity import DIRECTIONS, Validity, ValidityLimits, check_grasp, validate
from grav_design.hand import get_hand
from grav_design.hand.names import DOFS
from grav_design.objects import get_object
from grav_design.objects.mass import YCB_MASS_G, mass_properties

G = 9.81


@pytest.fixture(scope="module")
def hand():
    return get_hand("adult-male-50")


@pytest.fixture(scope="module")
def slab_box():
    # top face at z = +20 mm; 60 mm across, so the flat thumb (radial, 15-27 mm palmar) lies beyond it
    return get_object("box:x_mm=60,y_mm=200,z_mm=40")


def _palm_down(hand, obj, gap_m, angles=None, template="large_diameter", top_m=0.02):
    """A hand with its palm facing -z, the palm slab's palmar face ``gap_m`` above z = top_m."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # hand x, y, z columns
    pose[:3, 3] = [0.0, 0.04, top_m + hand.palm.thickness_m / 2.0 + gap_m]
    q = hand.clip_to_rom(np.zeros(len(DOFS)) if angles is None else angles)
    roles = dict(TEMPLATES[template].roles) if template else {f: "free" for f in TEMPLATES["large_diameter"].roles}
    return Grasp(hand, obj, pose, q, roles, template)


# ------------------------------------------------------------------ hand-built failing cases
def test_palm_floating_fails_the_palm_check_with_its_distance(hand, slab_box):
    v = check_grasp(_palm_down(hand, slab_box, 0.020))
    c = v.checks["palm"]
    assert not c.ok and c.value == pytest.approx(20.0, abs=0.01) and c.limit == 5.0
    assert v.checks["penetration"].ok  # the thenar hangs 16.6 mm below the slab: 3.4 mm clear
    assert not v.ok and "the palm proper is 20.0 mm from the object (limit 5 mm)" in v.sentence()
    near = check_grasp(_palm_down(hand, slab_box, 0.003))
    assert near.checks["palm"].ok and near.checks["palm"].value == pytest.approx(3.0, abs=0.01)


def test_thenar_inside_fails_the_penetration_check_with_its_depth(hand, slab_box):
    p = hand.palm
    gap = 0.001
    # thenar axis (hand y) maps to object z: its lowest point lies at top + t/2 + gap + y - r
    lowest = 0.02 + p.thickness_m / 2 + gap + float(p.thenar_a[1]) - p.thenar_radius_m
    depth_mm = (0.02 - lowest) * 1000.0
    assert depth_mm > 10
    v = check_grasp(_palm_down(hand, slab_box, gap))
    c = v.checks["penetration"]
    assert not c.ok and c.detail == "the thenar eminence" and c.value == pytest.approx(depth_mm, abs=0.05)
    assert v.checks["palm"].ok and v.checks["palm"].value == pytest.approx(1.0, abs=0.01)
    assert v.failed()[0].name == "penetration" and f"by {depth_mm:.1f} mm" in v.sentence()


def test_crossed_fingers_fail_the_overlap_check_with_the_sampled_depth(hand, slab_box):
    q = np.zeros(len(DOFS))
    q[DOFS.index("index_MCP:abduction")] = hand.rom_min[DOFS.index("index_MCP:abduction")]  # towards the middle
    q[DOFS.index("middle_MCP:abduction")] = hand.rom_max[DOFS.index("middle_MCP:abduction")]  # towards the index
    g = _palm_down(hand, slab_box, 0.100, angles=q, template=None)
    v = check_grasp(g)
    c = v.checks["overlap"]
    assert not c.ok and "index" in c.detail and "middle" in c.detail
    # brute force: axis samples every 0.05 mm, the knuckle region (15 mm) of the proximal phalanges left out
    caps = hand.capsules(g.angles)
    pts = {}
    for i, (f, s) in enumerate(zip(caps.finger, caps.segment)):
        a, b = caps.a[0][i], caps.b[0][i]
        t = np.linspace(0.0, 1.0, int(np.linalg.norm(b - a) / 5e-5) + 2)
        p = a + t[:, None] * (b - a)
        if s == "proximal":
            p = p[np.linalg.norm(p - a, axis=1) >= 0.015]
        pts.setdefault(f, []).append((p, caps.radius[i]))
    worst = 0.0
    for p1, r1 in pts["index"]:
        for p2, r2 in pts["middle"]:
            if len(p1) and len(p2):
                d = np.min(np.linalg.norm(p1[:, None] - p2[None], axis=2))
                worst = max(worst, r1 + r2 - d)
    assert c.value == pytest.approx(worst * 1000.0, abs=0.02) and c.value > 2.0


def test_hook_upside_down_does_not_hold(hand, tmp_path):
    """A pure hook: the middle finger curled (PIP 90, DIP 60) round a bar touching the palmar faces
    of its proximal and middle phalanges (0.5 mm), nothing else touching. Hanging (the load pulling
    the bar distally, into the curl) the middle phalanx carries it: load factor = 20 N / (m g),
    exactly. Upside down (the load towards the wrist) nothing pushes back: 0."""
    q = np.zeros(len(DOFS))
    q[DOFS.index("middle_PIP:flexion")] = math.radians(90)
    q[DOFS.index("middle_DIP:flexion")] = math.radians(60)
    q = hand.clip_to_rom(q)
    pip = hand.fk(q)[10]
    r0, r1 = hand.segment_radius[("middle", "proximal")], hand.segment_radius[("middle", "middle")]
    R = 0.008
    bar = trimesh.creation.cylinder(radius=R, height=0.016, sections=96)
    bar.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    bar.apply_translation([pip[0], pip[1] - r0 - R - 0.0005, pip[2] - r1 - R - 0.0005])
    bar.export(tmp_path / "bar.stl")
    roles = {f: "free" for f in TEMPLATES["hook"].roles} | {"middle": "grasping"}
    g = Grasp(hand, get_object(tmp_path / "bar.stl", units="m"), np.eye(4), q, roles, "hook")
    hanging = check_grasp(g, mass_g=50)
    assert hanging.directions == ("hanging",) and len(hanging.contacts) == 2
    # exactly 20 N / (m g) with the exact cones; the check's inscribed cones lose nothing here (one
    # contact pushing straight against the load: no friction needed)
    assert hanging.checks["holds"].ok and hanging.load_factor == pytest.approx(20.0 / (0.05 * G), rel=1e-3)
    assert hanging.checks["touch_middle"].value == pytest.approx(0.5, abs=0.01)
    upright = check_grasp(g, mass_g=50, gravity=(0, 0, 1))  # hand +Z: the hanging direction, given
    assert upright.load_factor == pytest.approx(hanging.load_factor, rel=1e-6)
    upside = check_grasp(g, mass_g=50, gravity=(0, 0, -1))
    c = upside.checks["holds"]
    assert not c.ok and c.value < 1e-6 and "holds" in [x.name for x in upside.failed()]
    assert c.phrase().startswith("the grip holds 0.00 times the object's weight of 50 g")
    for v in (hanging, upside):  # the independent LP brackets the exact numbers, the check's too
        _assert_numbers(v, 0.8, 20.0, g=g)


def test_pinch_off_the_centre_of_mass_fails_and_centred_holds(hand, tmp_path):
    trimesh.creation.box((300, 20, 20)).export(tmp_path / "bar.stl")
    moved = trimesh.creation.box((300, 20, 20))
    moved.apply_translation((141.0, 0, 0))  # the same faces where the pads are, its centre at the pinch
    moved.export(tmp_path / "bar_centred.stl")
    bar = get_object(tmp_path / "bar.stl", units="mm")
    g = grasp_from_template(hand, bar, "palmar_pinch", allow_invalid=True)
    pinch = g.joint_positions()[[4, 8]].mean(axis=0)
    assert pinch[0] > 0.12  # at the bar's tip frame, 130+ mm from its centre of mass
    off = check_grasp(g, mass_g=200)
    centred_obj = get_object(tmp_path / "bar_centred.stl", units="mm")
    centred = check_grasp(Grasp(hand, centred_obj, g.wrist_pose, g.angles, g.roles, g.template), mass_g=200)
    assert not off.ok and off.failed()[0].name == "holds" and off.checks["holds"].value < 0.8
    assert centred.ok and centred.checks["holds"].value > 3.0
    for v, gg in ((off, g), (centred, None)):  # the numbers: the independent LP brackets them
        _assert_numbers(v, 0.8, 20.0, g=gg, mp=None if gg else mass_properties(centred_obj, mass_g=200))


def test_validity_round_trip_and_refusal_sentence(hand, tmp_path):
    g = grasp_from_template(hand, get_object("pitcher"), "hook")
    p = g.save(tmp_path / "g.json")
    d = json.loads(p.read_text())
    assert d["validity"]["ok"] and set(d["validity"]["checks"]["holds"]) >= {"value", "limit", "ok"}
    back = load_grasp(p)
    assert back.validity is not None and back.validity.to_dict() == g.validity.to_dict()
    assert Validity.from_dict(g.validity.to_dict()).to_dict() == g.validity.to_dict()
    # another object given on load: the stored validity does not carry over
    assert load_grasp(p, obj=get_object("pitcher")).validity is None
    with pytest.raises(GravError) as exc:  # the template's own placement (the public verb would search on)
        place_template(hand, get_object("mug"), "hook")
    msg = str(exc.value)
    assert msg.startswith("the 'hook' grasp of 'mug' is not valid: ") and "allow_invalid" in msg and "\n" not in msg
    kept = grasp_from_template(hand, get_object("mug"), "hook", allow_invalid=True)
    assert not kept.validity.ok and any(n.startswith("this grasp fails its validity check") for n in kept.notes)
    with pytest.raises(GravError, match="is not valid"):
        validate(kept)


# ------------------------------------------------------------------ the independent implementation
def _axis_samples(a, b, step=5e-4):
    n = max(2, int(math.ceil(np.linalg.norm(b - a) / step)) + 1)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def _independent(g, touch_m=0.002, mass_g=None):
    """Penetration, named-part and palm distances, and contacts, from trimesh alone."""
    mesh = g.object.mesh
    hand, q, T = g.hand, np.asarray(g.angles), np.asarray(g.wrist_pose)
    caps = hand.capsules(q)
    A = caps.a[0] @ T[:3, :3].T + T[:3, 3]
    B = caps.b[0] @ T[:3, :3].T + T[:3, 3]
    R = list(caps.radius)
    names = [f"{f} {s}" for f, s in zip(caps.finger, caps.segment)]
    p = hand.palm
    A = np.vstack([A, p.thenar_a @ T[:3, :3].T + T[:3, 3]])
    B = np.vstack([B, p.thenar_b @ T[:3, :3].T + T[:3, 3]])
    R.append(p.thenar_radius_m)
    names.append("thenar")
    seg = {}
    contacts = []
    pen = 0.0
    for i in range(len(A)):
        pts = _axis_samples(A[i], B[i])
        sd = trimesh.proximity.signed_distance(mesh, pts)  # positive inside
        pen = max(pen, float(np.max(R[i] + sd)))
        k = int(np.argmax(sd))
        gap = float(-sd[k] - R[i])
        seg[names[i]] = gap
        if gap <= touch_m and sd[k] < 0:
            c, _, _ = trimesh.proximity.closest_point(mesh, pts[k][None])
            n = c[0] - pts[k]
            contacts.append((c[0], n / np.linalg.norm(n)))
    # palm slab: dense samples of its surface
    hull = trimesh.convex.convex_hull(p.vertices)
    s, _ = trimesh.sample.sample_surface_even(hull, 4000, seed=1)
    s = np.vstack([s, hull.vertices]) @ T[:3, :3].T + T[:3, 3]
    sd = trimesh.proximity.signed_distance(mesh, s)
    slab = float(-sd.max())
    pen = max(pen, float(sd.max()))
    # palm contacts: where those slab samples lie within the touch distance of the surface (either
    # side), the object's inward face normal there, up to 4 spread out; only when the slab touches
    near = np.flatnonzero(np.abs(sd) <= touch_m) if slab <= touch_m else np.zeros(0, int)
    if len(near):
        cp, dist, tri = trimesh.proximity.closest_point(mesh, s[near])
        inward = -mesh.face_normals[tri]
        keep = [int(np.argmin(dist))]
        while len(keep) < min(4, len(near)):
            dd = np.min(np.linalg.norm(cp[:, None] - cp[keep][None], axis=2), axis=1)
            if dd.max() < 0.003:
                break
            keep.append(int(np.argmax(dd)))
        contacts += [(cp[k], inward[k]) for k in keep]
    mp = mass_properties(g.object, mass_g=mass_g)
    return {"penetration": max(pen, 0.0), "segments": seg, "slab": slab, "contacts": contacts, "mass": mp}


def _ball_polytope(k=40):
    """Unit vectors (Fibonacci) and the inradius of their convex hull."""
    i = np.arange(k) + 0.5
    z = 1 - 2 * i / k
    r = np.sqrt(1 - z * z)
    phi = math.pi * (3 - math.sqrt(5)) * i
    U = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    inr = float(np.min(-ConvexHull(U).equations[:, 3]))
    return U, inr


def _lp_load_factors(points, normals, com, L, weight, dirs, mu, fmax, e=0.004, scale=1.0):
    """Load factor per gravity direction: linprog, each soft-finger cone ||(ft1, ft2, m/e)|| <= mu fn
    replaced by the cone on the polytope ``U`` (scaled by ``scale``)."""
    U, _ = _ball_polytope()
    out = []
    cols = []
    for p, n in zip(points, normals):
        n = n / np.linalg.norm(n)
        t1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        r = p - com
        for u in U * scale:
            f = n + mu * (u[0] * t1 + u[1] * t2)
            m = np.cross(r, f) + mu * u[2] * e * n
            cols.append(np.r_[f, m / L])
    W = np.array(cols).T if cols else np.zeros((6, 0))
    nper = len(U)
    for d in dirs:
        nv = W.shape[1] + 1
        c = np.zeros(nv)
        c[-1] = -1.0
        A_eq = np.hstack([W, np.r_[weight * np.asarray(d), 0, 0, 0][:, None]])
        A_ub = np.zeros((len(points), nv))
        for j in range(len(points)):
            A_ub[j, j * nper : (j + 1) * nper] = 1.0
        res = linprog(
            c,
            A_ub=A_ub if len(points) else None,
            b_ub=np.full(len(points), fmax) if len(points) else None,
            A_eq=A_eq,
            b_eq=np.zeros(6),
            bounds=(0, None),
            method="highs",
        )
        out.append(float(res.x[-1]) if res.status == 0 else 0.0)
    return np.array(out)


def _dirs_of(v: Validity, g=None):
    if v.directions == ("hanging",):
        return [g.wrist_pose[:3, :3] @ np.array([0.0, 0.0, 1.0])]
    return [
        np.asarray(DIRECTIONS[k]) if k in DIRECTIONS else np.array(json.loads(k.replace("(", "[").replace(")", "]")))
        for k in v.directions
    ]


def _exact(v: Validity, mu, fmax, g=None, mp=None):
    """The exact (conic, cvxpy) load factor on the check's own contacts and directions."""
    from solvers import grasp_wrench as gw

    pts = np.array([c["point_mm"] for c in v.contacts]) / 1000.0
    nrm = np.array([c["normal"] for c in v.contacts])
    if not len(pts):
        return 0.0
    if mp is None:
        mp = mass_properties(g.object, mass_g=v.mass_g)
    B = gw.contact_basis(pts - mp.com, nrm, length=mp.radius_m, torsion=0.004)
    dirs = _dirs_of(v, g)
    D = np.zeros((len(dirs), 6))
    D[:, :3] = mp.mass_kg * G * np.asarray(dirs)
    return float(np.nan_to_num(gw.load_factors_socp(B, mu, np.full((len(dirs), len(pts)), fmax), D)).min())


def _assert_numbers(v: Validity, mu, fmax, g=None, mp=None):
    """The exact load factor lies between the test's inscribed and circumscribed LPs; the check's
    equals it, or (found by its own inscribed LP) lies between 1 and it."""
    if mp is None:
        mp = mass_properties(g.object, mass_g=v.mass_g)
    lo, hi = _lp_bracket(v, mu, fmax, g=g, mp=mp)
    ex = _exact(v, mu, fmax, g=g, mp=mp)
    assert lo <= ex * (1 + 1e-3) + 1e-6 and ex <= hi * (1 + 1e-3) + 1e-6, (lo, ex, hi)
    if v.equilibrium == "lp":  # a lower bound that proves the hold
        assert 1.0 - 1e-6 <= v.load_factor <= ex * (1 + 1e-4) + 1e-6, (v.load_factor, ex)
    else:
        assert v.load_factor == pytest.approx(ex, rel=1e-3, abs=1e-6), (v.equilibrium, v.load_factor, ex)
    return lo, ex, hi


def _lp_bracket(v: Validity, mu, fmax, g=None, mp=None):
    """(inner, outer) LP load factors on the check's own contacts: inscribed and circumscribed cones."""
    pts = np.array([c["point_mm"] for c in v.contacts]) / 1000.0
    nrm = np.array([c["normal"] for c in v.contacts])
    if not len(pts):
        return 0.0, 0.0
    if mp is None:
        mp = mass_properties(g.object, mass_g=v.mass_g) if g is not None else None
    com, L = mp.com, mp.radius_m
    weight = mp.mass_kg * G
    dirs = _dirs_of(v, g)
    _, inr = _ball_polytope()
    lo = _lp_load_factors(pts, nrm, com, L, weight, dirs, mu, fmax).min()
    hi = _lp_load_factors(pts, nrm, com, L, weight, dirs, mu, fmax, scale=1.0 / inr).min()
    return float(lo), float(hi)


def _compare(g, mass_g=None):
    """The check against the independent implementation; returns the rows compared."""
    v = check_grasp(g, mass_g=mass_g)
    ind = _independent(g, mass_g=mass_g)
    # penetration: within the axis sampling (0.5 mm steps, trimesh closest points)
    assert v.checks["penetration"].value == pytest.approx(ind["penetration"] * 1000, abs=0.35), (
        g.template,
        v.checks["penetration"],
        ind["penetration"],
    )
    # the palm proper
    if "palm" in v.checks:
        assert v.checks["palm"].value == pytest.approx(max(ind["slab"], 0.0) * 1000, abs=0.5)
    # each opposing digit: the check's value is at least the digit's nearest segment (named part) and
    # equals it when the nearest segment faces the object
    for name, c in v.checks.items():
        if name.startswith("touch_"):
            f = name[6:]
            best = min(d for k, d in ind["segments"].items() if k.startswith(f + " ") and not k.endswith("metacarpal"))
            assert c.value >= max(best, 0.0) * 1000 - 0.35
    # equilibrium: the conic program lies between the LP on inscribed and circumscribed cones
    mp = ind["mass"]
    lo, _, hi = _assert_numbers(v, 0.8, 20.0, g=g, mp=mp)
    lf = v.load_factor
    # and from the independent contacts (trimesh): the same verdict when the grip is not borderline
    pts = np.array([p for p, _ in ind["contacts"]])
    nrm = np.array([n for _, n in ind["contacts"]])
    lf_ind = (
        _lp_load_factors(pts, nrm, mp.com, mp.radius_m, mp.mass_kg * G, _dirs_of(v, g), 0.8, 20.0).min()
        if len(pts)
        else 0.0
    )
    return {"template": g.template, "lf": lf, "lf_independent": float(lf_ind), "lo": lo, "hi": hi}


PRIMITIVES = {
    "box": lambda: trimesh.creation.box((150, 60, 40)),
    "cylinder": lambda: trimesh.creation.cylinder(radius=15, height=120, sections=64),
    "sphere": lambda: trimesh.creation.icosphere(subdivisions=4, radius=35),
}


@pytest.mark.parametrize("shape", sorted(PRIMITIVES))
def test_check_agrees_with_the_independent_implementation_on_primitives(hand, tmp_path, shape):
    PRIMITIVES[shape]().export(tmp_path / f"{shape}.stl")
    obj = get_object(tmp_path / f"{shape}.stl", units="mm")
    rows = []
    for name in ("large_diameter", "medium_wrap", "small_diameter", "tip_pinch", "tripod", "lateral", "power_sphere"):
        try:
            g = grasp_from_template(hand, obj, name, allow_invalid=True)
        except GravError:
            continue
        rows.append(_compare(g, mass_g=150.0))
    assert len(rows) >= 3
    far = [r for r in rows if abs(r["lf"] - 1) > 0.3 and abs(r["lf_independent"] - 1) > 0.3]
    assert sum((r["lf"] >= 1) == (r["lf_independent"] >= 1) for r in far) >= 0.8 * len(far), rows


@pytest.mark.shared
@pytest.mark.parametrize(
    "scan", ["025_mug", "035_power_drill", "011_banana", "006_mustard_bottle", "021_bleach_cleanser"]
)
def test_check_agrees_with_the_independent_implementation_on_scans(hand, ycb_dir, scan):
    path = ycb_dir / f"{scan}.ply"
    if not path.exists():
        pytest.skip(f"{path} is not in ../shared")
    obj = get_object(path)
    rows = []
    for name in ("medium_wrap", "large_diameter", "tripod", "palmar_pinch", "hook"):
        try:
            g = grasp_from_template(hand, obj, name, allow_invalid=True)
        except GravError:
            continue
        rows.append(_compare(g))
    assert rows


def test_hand_built_cases_against_the_independent_geometry_and_contacts(hand, slab_box, tmp_path):
    """The palm floating and the thenar inside (:func:`_palm_down`) and the pinch off the centre of
    mass, measured again by the independent implementation: its palm-slab distance (4,000 surface
    samples), its penetration (axis samples) and its own contacts' linprog verdict."""
    for gap, failed in ((0.020, "palm"), (0.001, "penetration")):
        g = _palm_down(hand, slab_box, gap)
        v, ind = check_grasp(g), _independent(g)
        assert v.failed()[0].name == failed
        assert v.checks["palm"].value == pytest.approx(max(ind["slab"], 0.0) * 1000.0, abs=0.1)
        assert v.checks["penetration"].value == pytest.approx(ind["penetration"] * 1000.0, abs=0.35)
    trimesh.creation.box((300, 20, 20)).export(tmp_path / "bar.stl")
    g = grasp_from_template(hand, get_object(tmp_path / "bar.stl", units="mm"), "palmar_pinch", allow_invalid=True)
    row = _compare(g, mass_g=200)
    assert row["lf"] < 0.8 and row["lf_independent"] < 1.0  # the same verdict from independent contacts


def test_palm_contacts_are_where_the_palm_check_finds_the_palm(hand, tmp_path):
    """A 10 mm rod 1 mm under the ulnar palm, 17 mm distal of the wrist crease, between any of the
    palmar face's corners, edge midpoints and their halfway points (each 10 mm or more from the
    rod, 7 mm clear of it): the palm check measures 1 mm, and the hold check's palm contacts lie
    on the rod's top line within the touch distance of the slab, pushing along the rod's normal
    there; the independent implementation's dense slab samples find them too (issue 24, record 36)."""
    rod = trimesh.creation.cylinder(radius=5, height=20, sections=128)
    rod.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))  # along x
    rod.export(tmp_path / "rod.stl")
    g = _palm_down(hand, get_object(tmp_path / "rod.stl", units="mm"), 0.001, top_m=0.005)
    pose = np.array(g.wrist_pose)
    pose[:2, 3] = [0.020, 0.017]  # the rod under hand x -30..-10 mm, z +17 mm
    g = Grasp(hand, g.object, pose, g.angles, g.roles, g.template)
    pose[2, 3] += 0.001 - check_grasp(g).checks["palm"].value / 1000.0  # the palm (not flat) 1 mm above it
    g = Grasp(hand, g.object, pose, g.angles, g.roles, g.template)
    v = check_grasp(g)
    assert v.checks["palm"].value == pytest.approx(1.0, abs=0.05) and v.checks["penetration"].ok
    palm = [c for c in v.contacts if c["part"] == "palm"]
    assert len(palm) >= 2, v.contacts
    face_z = 0.005 + 0.001  # the slab's palmar face above the rod, world z
    for c in palm:
        p, n = np.array(c["point_mm"]) / 1000.0, np.array(c["normal"])
        assert math.hypot(p[1], p[2]) == pytest.approx(0.005, abs=2e-4)  # on the rod
        assert 0.0 <= face_z - p[2] <= 0.002 and -0.0101 <= p[0] <= 0.0101  # within 2 mm, under the palm
        assert np.dot(n, -np.array([0.0, p[1], p[2]]) / math.hypot(p[1], p[2])) > 0.99  # the rod's inward normal
    spread = max(abs(a["point_mm"][0] - b["point_mm"][0]) for a in palm for b in palm)
    assert spread > 10.0  # spread along the rod, not one point
    ind = [c for c, _ in _independent(g)["contacts"] if abs(c[1]) < 0.003 and c[2] > 0.003]
    assert len(ind) >= 2 and all(abs(math.hypot(c[1], c[2]) - 0.005) < 3e-4 for c in ind)


# ------------------------------------------------------------------ the reviewed zeros (issue 24)
# Two grips a reviewer found plausible that the check says hold nothing (load factor 0), rebuilt from
# their wrist pose and joint angles (as the search and the template placement made them on the
# built-in objects, 2026-12-25). The independent implementation above (trimesh signed distances on
# capsule-axis samples, its own contacts, scipy linprog) gives the same zero, and the reason is in
# the contacts themselves, so the zero is the grip's, not a fault of the check.
REVIEWED = {
    # the pitcher's adducted-thumb wrap: palm on the handle's outer face, fingertips round the body
    # outside the handle, nothing inside it
    "pitcher_adducted_thumb_wrap": (
        "pitcher",
        "adducted_thumb",
        None,
        [[0.080322, 0.996714, -0.010436, 0.123764], [-0.033328, 0.013149, 0.999358, -0.073373],
         [0.996212, -0.079923, 0.034274, 0.131761], [0.0, 0.0, 0.0, 1.0]],
        [-0.362509, 5.1e-05, 0.087299, -0.024362, 1.396263, 0.621986, 0.001452, 1.052506, 0.712685, 0.551227,
         0.008106, 0.930428, 0.630108, 0.500459, -0.001431, 0.904816, 0.61064, 0.355217, -0.006736, 1.52676,
         1.01784],
    ),
    # the fork's writing tripod (the template's own placement): three pads 21-29 mm short of the
    # centre of mass, the thumb (pushing up) proximal to the index and middle (pushing down)
    "fork_writing_tripod": (
        "fork",
        "writing_tripod",
        ("ring", "little"),
        [[0.274496, -0.809785, 0.518556, -0.054446], [0.922934, 0.373232, 0.094292, 0.001852],
         [-0.269898, 0.45271, 0.849828, -0.053796], [0.0, 0.0, 0.0, 1.0]],
        [0.324665, 0.520139, -0.082839, 2e-06, -0.158633, 0.771154, 0.0, 0.705794, 0.36403, 0.695549, 0.051843,
         1.009192, 0.655514, 0.785398, 0.0, 1.047198, 0.698132, 0.785398, 0.0, 1.047198, 0.698132],
    ),
}  # fmt: skip


def _reviewed(hand, name):
    obj_name, tpl, free, pose, q = REVIEWED[name]
    roles = {f: ("free" if free and f in free else "grasping") for f in ("thumb", "index", "middle", "ring", "little")}
    T = np.array(pose)
    u, _, vt = np.linalg.svd(T[:3, :3])  # the printed pose, rounded to 6 digits, made a rotation again
    T[:3, :3] = u @ vt
    return Grasp(hand, get_object(obj_name), T, np.array(q), roles, tpl)


def test_pitcher_wrap_zero_along_minus_x_is_the_grips(hand):
    g = _reviewed(hand, "pitcher_adducted_thumb_wrap")
    v = check_grasp(g)
    assert v.checks["penetration"].ok and v.checks["palm"].ok and v.checks["overlap"].ok
    assert v.per_direction["-x"] < 1e-6 and v.per_direction["+x"] > 5.0  # pushed towards -x, never pulled back
    row = _compare(g)
    assert row["lf_independent"] < 1e-6
    ind = _independent(g)
    # why: every contact pushes the pitcher towards -x (the palm on the handle's outer face, the
    # fingertips on the body); pulling it back along +x would need a contact inside the handle
    nx = np.array([n[0] for _, n in ind["contacts"]])
    assert len(nx) >= 5 and nx.max() < 0.05, nx
    pts = np.array([p for p, _ in ind["contacts"]])
    hi = _lp_load_factors(
        pts,
        np.array([n for _, n in ind["contacts"]]),
        ind["mass"].com,
        ind["mass"].radius_m,
        ind["mass"].mass_kg * G,
        [np.array([-1.0, 0, 0])],
        0.8,
        20.0,
        scale=1.0 / _ball_polytope()[1],
    )
    assert hi[0] < 1e-6  # even the circumscribed (larger) friction cones hold nothing along -x


def test_fork_writing_tripod_zero_is_the_grips_moment(hand):
    g = _reviewed(hand, "fork_writing_tripod")
    v = check_grasp(g)
    assert [c.name for c in v.failed()] == ["holds"]
    assert v.per_direction["-z"] < 1e-6 and v.per_direction["+z"] > 10.0
    assert {c["part"] for c in v.contacts} == {"thumb distal", "index distal", "middle distal"}
    row = _compare(g)
    assert row["lf_independent"] < 1e-6
    # why: the weight acts beyond all three pads; against gravity along -z only the thumb pushes
    # up, and it lies proximal to the index pad that pushes down, so the two cannot make the moment
    com_x = mass_properties(g.object).com[0]
    by = {c["part"]: c for c in v.contacts}
    xs = {k: c["point_mm"][0] / 1000.0 for k, c in by.items()}
    assert max(xs.values()) < com_x - 0.015
    assert by["thumb distal"]["normal"][2] > 0.9 and by["index distal"]["normal"][2] < -0.9
    assert xs["thumb distal"] < xs["index distal"] and xs["thumb distal"] < xs["middle distal"]
    # even with every part within 6 mm counted as touching (the thumb's proximal segment joins,
    # also pushing up, proximal), the independent program holds nothing along -z
    ind = _independent(g, touch_m=0.006)
    assert len(ind["contacts"]) == 4
    mp = ind["mass"]
    lf6 = _lp_load_factors(
        np.array([p for p, _ in ind["contacts"]]),
        np.array([n for _, n in ind["contacts"]]),
        mp.com,
        mp.radius_m,
        mp.mass_kg * G,
        [np.array([0, 0, -1.0])],
        0.8,
        20.0,
    )
    assert lf6[0] < 1e-6


# ------------------------------------------------------------------ the masses
def test_default_mass_is_the_published_one_for_ycb_scans(ycb_dir):
    path = ycb_dir / "019_pitcher_base.ply"
    name = "025_mug"
    p = ycb_dir / f"{name}.ply"
    if not p.exists():
        pytest.skip("the YCB scans are not in ../shared")
    mp = mass_properties(get_object(p))
    assert (
        mp.mass_source == "published" and mp.mass_g == pytest.approx(YCB_MASS_G[name]) and "Calli" in mp.mass_citation
    )
    assert "published" in mp.describe()
    if path.exists():
        assert mass_properties(get_object(path)).mass_g == pytest.approx(178.0)
    given = mass_properties(get_object(p), mass_g=50)
    assert given.mass_source == "given" and given.mass_g == pytest.approx(50)
    own = mass_properties(get_object("mug"))
    assert own.mass_source == "volume x density" and own.mass_citation is None


def test_limits_are_the_issue_numbers():
    from grav_design.grasp import validity as V
    from grav_design.stability import DEFAULT_FRICTION, DEFAULT_MAX_FORCE_N

    assert (DEFAULT_FRICTION, DEFAULT_MAX_FORCE_N) == (V.DEFAULT_MU, V.DEFAULT_MAX_FORCE_N) == (0.8, 20.0)
    lim = ValidityLimits()
    assert (lim.penetration_mm, lim.overlap_mm, lim.touch_mm, lim.palm_mm, lim.load_factor) == (2, 2, 2, 5, 1)
    assert get_template("hook").feix_number == 15


# ------------------------------------------------------------------ the command line
def _run(capsys, argv):
    from grav_design.cli import main

    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_cli_refuses_an_invalid_grasp_keeps_it_with_allow_invalid_and_takes_the_mass(capsys, tmp_path):
    out = str(tmp_path / "g.json")
    # the template's own placement is refused with its number, and the search's valid grasp is written instead
    rc, text, _ = _run(capsys, ["grasp", "--object", "knife", "--template", "medium_wrap", "--out", out, "--json"])
    d = json.loads(text)
    assert rc == 0 and d["validity"]["ok"] and d["placement"]["source"] == "search"
    assert any(
        "is not valid: the thenar eminence penetrates the object by 7.1 mm (limit 2 mm)" in n for n in d["notes"]
    )
    assert load_grasp(out).validity.ok
    argv = ["grasp", "--object", "knife", "--template", "medium_wrap", "--out", out, "--allow-invalid", "--json"]
    rc, text, _ = _run(capsys, argv + ["--mass-g", "500"])
    d = json.loads(text)
    assert rc == 0 and d["validity"]["ok"] is False and d["validity"]["failed"][0] == "penetration"
    assert d["validity"]["mass_g"] == 500 and d["validity"]["mass_source"] == "given"
    assert d["validity"]["checks"]["holds"]["detail"].startswith("of 500 g")
    assert any(n.startswith("this grasp fails its validity check") for n in d["notes"])
    assert load_grasp(out).validity.to_dict() == d["validity"]
    # the stability table says it too, with the mass and its source
    rc, text, err = _run(capsys, ["stability", out])
    assert rc == 0 and "mass 32.77 g (volume x density, mesh)" in text and "fails its validity check" in err
    rc, _, err = _run(
        capsys, ["grasp", "--object", "knife", "--template", "medium_wrap", "--out", out, "--mass-g", "0"]
    )
    assert rc == 2 and "mass must be a number more than 0 g" in err
    rc, _, err = _run(
        capsys,
        ["simulate", "--grasp", out, "--fingers", "thumb", "--mass-g", "50", "--out", str(tmp_path / "x.grav.npz")],
    )
    assert rc == 2 and "--mass-g is the mass for the stability check of --fingers releasable" in err
