"""The hand's skin (grav_design.hand.skin): close to the collision geometry, closed, mirrored,
stump-true, deterministic, and what renders, reports and GLB exports draw."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.hand import amputate, get_hand, mirror
from grav_design.hand import skin as S
from grav_design.hand.palmarch import arched_palm

#: The documented bound (docs/visualisation.md): skin vertices lie within these distances of
#: the collision geometry's surface. By construction the level set lies outside the solids by
#: at most blend/4 = 1 mm; marching cubes' linear interpolation adds a fraction of a voxel.
P95_MM = 1.5
MAX_MM = 2.5
INSIDE_MM = 0.5
#: Collision-surface points: at most this far outside the skin (marching cubes cuts the palm
#: slab's sharp corners) and at most this deep under it (crevices filled by the blend).
REVERSE_OUTSIDE_MM = 1.5
REVERSE_WEB_MM = 6.0


def _grip(hand) -> np.ndarray:
    """A closed power-grip-like pose: 45 % of every DOF's range from its minimum (abduction 0)."""
    a = hand.rom_min + 0.45 * (hand.rom_max - hand.rom_min)
    for i in range(len(a)):
        if hand.rom_min[i] < 0 < hand.rom_max[i] and abs(hand.rom_min[i] + hand.rom_max[i]) < 0.6:
            a[i] = 0.0  # symmetric ranges (abduction): neutral
    return a


def _cases():
    right = get_hand("adult-male-50")
    return [
        ("adult-male-50 zero pose", right, np.zeros(21)),
        ("adult-male-50 grip", right, _grip(right)),
        ("adult-female-50 left grip", mirror(get_hand("adult-female-50")), _grip(get_hand("adult-female-50"))),
        ("child-10 grip", get_hand("child-10"), _grip(get_hand("child-10"))),
        ("index amputated at the PIP", amputate(right, "index", "PIP"), _grip(right)),
    ]


CASES = _cases()


def _union_surface_samples(hand, angles, per_capsule: int = 400, seed: int = 0) -> np.ndarray:
    """Points on the surface of the union of the collision solids (capsule and palm surface
    points that lie inside no other solid), hand frame."""
    rng = np.random.default_rng(seed)
    caps = hand.capsules(angles)
    a, b, r = caps.a[0], caps.b[0], caps.radius
    pts = []
    for i in range(len(r)):
        d = rng.normal(size=(per_capsule, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        t = rng.uniform(0, 1, size=(per_capsule, 1))
        pts.append(a[i] + t * (b[i] - a[i]) + r[i] * d)  # on the capsule's surface where nearest to its axis point
    palm = arched_palm(hand, angles).mesh  # the slab at this pose (its ring / little corner cupped)
    pts.append(palm.sample(2000, seed=seed))
    p = np.concatenate(pts)
    d = S.collision_distances(hand, angles, p).min(axis=1)
    return p[np.abs(d) < 1e-9]


@pytest.mark.parametrize("name,hand,angles", CASES, ids=[c[0] for c in CASES])
def test_skin_lies_within_the_documented_bound_of_the_collision_geometry(name, hand, angles):
    skin = S.skin_mesh(hand, angles)
    dev = S.skin_deviation(hand, angles, skin.vertices)
    assert dev["vertices"] > 5000
    assert dev["p95_mm"] <= P95_MM, dev
    assert dev["max_mm"] <= MAX_MM, dev
    assert dev["inside_max_mm"] <= INSIDE_MM, dev
    # the other way round: the collision surface is close to the skin and under it; only the
    # bottoms of crevices the blend fills (webs between the palm and the proximal phalanges,
    # gaps narrower than blend/2 between solids) lie deeper, a few millimetres
    import trimesh

    samples = _union_surface_samples(hand, angles)
    assert len(samples) > 1000
    sd = trimesh.proximity.ProximityQuery(skin.to_trimesh()).signed_distance(samples) * 1000.0  # + inside
    assert np.percentile(np.abs(sd), 95) <= P95_MM
    assert sd.min() >= -REVERSE_OUTSIDE_MM  # the palm's sharp corners are cut by at most about a voxel
    assert sd.max() <= REVERSE_WEB_MM


@pytest.mark.parametrize("name,hand,angles", CASES, ids=[c[0] for c in CASES])
def test_skin_is_one_closed_outward_surface(name, hand, angles):
    skin = S.skin_mesh(hand, angles)
    m = skin.to_trimesh()
    assert m.is_watertight and m.is_winding_consistent
    assert m.volume > 0  # outward winding
    assert len(m.split(only_watertight=False)) == 1
    # its volume is at least that of the solids it wraps (estimated on a sample) and not much more
    lo, hi = skin.vertices.min(0), skin.vertices.max(0)
    rng = np.random.default_rng(1)
    p = rng.uniform(lo, hi, size=(40_000, 3))
    inside_solids = S.collision_distances(hand, angles, p).min(axis=1) < 0
    box = float(np.prod(hi - lo))
    solids = inside_solids.mean() * box
    assert solids * 0.97 <= m.volume <= solids * 1.25, (solids, m.volume)
    # vertex normals are unit and point outwards (agree with the faces)
    assert np.allclose(np.linalg.norm(skin.normals, axis=1), 1.0)
    assert (np.einsum("ij,ij->i", skin.normals, m.vertex_normals) > 0).mean() > 0.99


def test_left_skin_is_the_mirror_image_of_the_right():
    from scipy.spatial import cKDTree

    right = get_hand("adult-male-50")
    left = mirror(right)
    q = _grip(right)
    sr, sl = S.skin_mesh(right, q), S.skin_mesh(left, q)
    assert len(sr.vertices) == len(sl.vertices) and len(sr.faces) == len(sl.faces)
    mirrored = sl.vertices * np.array([-1.0, 1.0, 1.0])
    d, _ = cKDTree(sr.vertices).query(mirrored)
    assert d.max() < 1e-6
    # the same vertices; marching cubes may split a few ambiguous cells the other way round
    assert sl.to_trimesh().volume == pytest.approx(sr.to_trimesh().volume, rel=1e-4)


@pytest.mark.parametrize("pose", ["zero", "grip"])
def test_amputated_finger_has_no_skin_beyond_the_stump(pose):
    import trimesh

    from solvers.sdf import capsule_sdf

    whole = get_hand("adult-male-50")
    cut = amputate(whole, "index", "PIP")
    q = np.zeros(21) if pose == "zero" else _grip(whole)
    skin = S.skin_mesh(cut, q)
    caps = whole.capsules(q)
    removed = [i for i in range(len(caps.radius)) if caps.finger[i] == "index" and caps.segment[i] != "proximal"]
    assert len(removed) == 2
    # skin vertices inside the whole hand's middle and distal phalanges belong to the stump's
    # rounded end (or to a neighbour): within the blend's bulge of the injured hand's solids
    in_removed = np.zeros(len(skin.vertices), bool)
    for i in removed:
        in_removed |= capsule_sdf(skin.vertices, caps.a[0, i], caps.b[0, i], float(caps.radius[i])) < 0
    d_cut = S.collision_distances(cut, q, skin.vertices[in_removed]).min(axis=1) * 1000.0
    assert np.all(d_cut <= S.DEFAULT_BLEND_MM / 4 + 0.5)
    # no skin vertex near the stump's axis lies beyond the PIP joint (where the stump's solid
    # ends) by more than the blend's bulge and the marching-cubes error
    stump = int(np.nonzero((caps.finger == "index") & (caps.segment == "proximal"))[0][0])
    base, pip = caps.a[0, stump], caps.b[0, stump]  # the whole hand's proximal phalanx: MCP -> PIP
    axis = (pip - base) / np.linalg.norm(pip - base)
    rel = skin.vertices - pip
    radial = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    near = radial < 0.6 * float(caps.radius[stump])
    assert near.sum() > 10
    assert (rel[near] @ axis).max() <= (S.DEFAULT_BLEND_MM / 4 + 0.5) / 1000.0
    if pose == "zero":  # the straight finger's removed part is in free space: all of it outside the skin
        t = np.linspace(0.0, 1.0, 20)[:, None]
        axis_pts = np.concatenate([caps.a[0, i] + t * (caps.b[0, i] - caps.a[0, i]) for i in removed])
        axis_pts = axis_pts[(axis_pts - pip) @ axis > 0.004]
        assert not trimesh.Trimesh(skin.vertices, skin.faces, process=False).contains(axis_pts).any()


def test_skin_is_deterministic_and_cached():
    hand = get_hand("adult-male-50")
    q = _grip(hand)
    a = S.skin_mesh(hand, q)
    assert S.skin_mesh(hand, q) is a  # cached
    S._CACHE.clear()
    b = S.skin_mesh(hand, q)
    assert b is not a
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert not a.vertices.flags.writeable


def test_voxel_and_blend_are_checked_and_the_voxel_is_capped_by_the_thinnest_segment():
    hand = get_hand("adult-male-50")
    with pytest.raises(GravError, match="voxel"):
        S.skin_mesh(hand, np.zeros(21), voxel_mm=0.01)
    with pytest.raises(GravError, match="blend"):
        S.skin_mesh(hand, np.zeros(21), blend_mm=0.0)
    with pytest.raises(GravError, match="one pose"):
        S.skin_mesh(hand, np.zeros((2, 21)))
    r_min = min(r for (f, s), r in hand.segment_radius.items() if hand.present[(f, s)])
    coarse = S.skin_mesh(hand, np.zeros(21), voxel_mm=5.0)
    assert coarse.voxel_m == pytest.approx(r_min / 3.0)


def test_smooth_min_bounds():
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-5, 5, 1000), rng.uniform(-5, 5, 1000)
    k = 4.0
    s = S.smooth_min(a, b, k)
    m = np.minimum(a, b)
    assert np.all(s <= m) and np.all(s >= m - k / 4 - 1e-12)
    far = np.abs(a - b) >= k
    assert np.array_equal(s[far], m[far])
    assert S.smooth_min(np.array([1.0]), np.array([1.0]), k)[0] == pytest.approx(1.0 - k / 4)


def test_palm_signed_distance_is_generic():
    import trimesh

    class OwnSdf:
        vertices = np.zeros((1, 3))

        @staticmethod
        def sdf(p):
            return np.linalg.norm(p, axis=1) - 0.01

    p = np.array([[0.02, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert np.allclose(S.palm_sdf(OwnSdf())(p), [0.01, -0.01])

    # a non-convex palm mesh (an L of two boxes): exact distance, sign by winding number
    a = trimesh.creation.box(
        extents=(0.04, 0.01, 0.01), transform=trimesh.transformations.translation_matrix((0.02, 0, 0))
    )
    b = trimesh.creation.box(
        extents=(0.01, 0.01, 0.04), transform=trimesh.transformations.translation_matrix((0.005, 0, 0.02))
    )
    ell = trimesh.boolean.union([a, b], engine="manifold") if trimesh.boolean.engines_available else None
    if ell is None:
        pytest.skip("no boolean engine for trimesh in this environment")

    class MeshPalm:
        mesh = ell
        vertices = ell.vertices

    f = S.palm_sdf(MeshPalm())
    q = np.array(
        [
            [0.03, 0.0, 0.0],  # inside the long arm, 5 mm below its top face
            [0.03, 0.0, 0.02],  # in the notch of the L: outside, 15 mm over the arm, 15 mm off the stem
            [0.005, 0.0, 0.035],
        ]
    )  # inside the stem
    assert np.allclose(f(q), [-0.005, 0.015, -0.005], atol=1e-9)
    assert not ell.is_convex


def test_scene_draws_the_skin_or_the_capsules():
    from grav_design.viz.handmesh import hand_mesh

    hand = get_hand("adult-male-50")
    q = _grip(hand)
    skin = hand_mesh(hand, q)
    assert [p[0] for p in skin] == ["hand"] and skin[0][3] is not None
    caps = hand_mesh(hand, q, style="capsules")
    names = [p[0] for p in caps]
    assert names[:2] == ["hand", "palm"] and all(n.startswith("palm ") for n in names[2:])
    assert all(p[3] is None for p in caps)
    with pytest.raises(GravError, match="hand style"):
        hand_mesh(hand, q, style="wood")


def test_skin_glb_round_trip(tmp_path):
    import trimesh

    from grav_design.io.export import export_mesh, frame_matrix

    hand = get_hand("adult-male-50")
    skin = S.skin_mesh(hand, _grip(hand))
    for frame in ("object", "unity"):
        out = export_mesh(skin.to_trimesh(), tmp_path / f"hand-{frame}.glb", frame=frame, vertex_normals=skin.normals)
        loaded = trimesh.load(out, process=False)
        g = list(loaded.geometry.values())[0] if hasattr(loaded, "geometry") else loaded
        m, _ = frame_matrix(frame, "glb")
        assert np.abs(g.vertices - skin.vertices @ m.T).max() < 1e-8  # float32 in the file
        assert np.array_equal(g.faces, skin.faces)
        assert np.abs(g.vertex_normals - skin.normals @ m.T).max() < 1e-6
        assert g.is_watertight and g.volume == pytest.approx(skin.to_trimesh().volume, rel=1e-5)
    with pytest.raises(GravError, match="vertex_normals"):
        export_mesh(skin.to_trimesh(), tmp_path / "bad.glb", vertex_normals=skin.normals[:10])


def test_vertex_normals_give_smooth_shading():
    """A coarse sphere drawn with its vertex normals has no facet steps between neighbouring pixels."""
    import trimesh

    from grav_design.viz.camera import camera_for_view
    from grav_design.viz.raster import Canvas

    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    cam = camera_for_view("iso", np.array([[-0.06] * 3, [0.06] * 3]), (300, 300))
    bends = {}
    for smooth in (False, True):
        canvas = Canvas(cam, (1.0, 1.0, 1.0))
        canvas.draw_mesh(
            sphere.vertices, sphere.faces, (0.8, 0.6, 0.5), normals=sphere.vertices / 0.05 if smooth else None
        )
        img = canvas.color.astype(float).sum(axis=2)
        inside = canvas.kind == 1
        ok = inside[:, 2:] & inside[:, 1:-1] & inside[:, :-2]
        # second difference along rows: zero inside a flat facet, a spike at every facet edge
        bends[smooth] = np.abs(img[:, 2:] - 2.0 * img[:, 1:-1] + img[:, :-2])[ok]
    assert np.percentile(bends[False], 99) > 0.1
    assert np.percentile(bends[True], 99) < 0.3 * np.percentile(bends[False], 99)
    assert np.percentile(bends[True], 90) < 0.01


def test_static_palm_capsules_such_as_a_thenar_eminence_are_part_of_the_skin():
    """A palm with ``<name>_a / _b / _radius_m`` attributes (the thenar eminence of issue 14):
    the skin wraps that capsule too, within the same bound, and the capsule view draws it."""
    from dataclasses import dataclass
    from functools import cached_property

    import trimesh

    from grav_design.viz.handmesh import hand_mesh

    base = get_hand("adult-male-50")

    @dataclass(frozen=True)
    class ThenarPalm:
        vertices: np.ndarray
        thickness_m: float
        thenar_a: np.ndarray
        thenar_b: np.ndarray
        thenar_radius_m: float

        @cached_property
        def mesh(self):
            return trimesh.convex.convex_hull(self.vertices)

    # a soft-tissue capsule on the palmar face (placed on the ulnar side, away from the thumb,
    # so that the plain skin certainly does not cover it)
    th_a, th_b = np.array([-0.03, -0.012, 0.03]), np.array([-0.028, -0.012, 0.06])
    palm = ThenarPalm(base.palm.vertices, base.palm.thickness_m, th_a, th_b, 0.010)

    @dataclass(frozen=True)
    class SlabPalm:
        vertices: np.ndarray
        thickness_m: float

        @cached_property
        def mesh(self):
            return trimesh.convex.convex_hull(self.vertices)

    class Wrapped:  # the base hand's capsules with another palm
        spec = base.spec

        def __init__(self, palm):
            self.palm = palm

        def capsules(self, angles):
            return base.capsules(angles)

    hand = Wrapped(palm)
    slab = Wrapped(SlabPalm(base.palm.vertices, base.palm.thickness_m))
    q = np.zeros(21)
    assert [c[0] for c in S.palm_capsules(palm)] == ["thenar"]
    d = S.collision_distances(hand, q, th_a[None])
    assert d.shape == (1, len(base.capsules(q).radius) + 2) and d[0, -1] == pytest.approx(-0.010)
    skin = S.skin_mesh(hand, q)
    plain = S.skin_mesh(slab, q)
    assert skin is not plain  # cached by geometry, not by the spec alone
    dev = S.skin_deviation(hand, q, skin.vertices)
    assert dev["p95_mm"] <= P95_MM and dev["max_mm"] <= MAX_MM
    m = skin.to_trimesh()
    assert m.is_watertight and m.volume > plain.to_trimesh().volume + 1e-6
    bulge = th_a + np.array([0.0, -0.0095, 0.0])  # 9.5 mm palmar of the capsule's axis: inside it
    assert m.contains(bulge[None])[0] and not plain.to_trimesh().contains(bulge[None])[0]
    names = [p[0] for p in hand_mesh(hand, q, style="capsules")]
    assert names == ["hand", "palm", "palm thenar"]


def test_report_shades_the_skin_smoothly_and_other_meshes_flat():
    import plotly.graph_objects as go

    from grav_design.viz.htmlreport import _mesh_trace
    from grav_design.viz.scene import MeshLayer

    hand = get_hand("adult-male-50")
    skin = S.skin_mesh(hand, np.zeros(21), voxel_mm=2.5)
    smooth = MeshLayer("hand", "hand", skin.vertices, skin.faces, (220, 180, 150), normals=skin.normals)
    flat = MeshLayer("box", "object", skin.vertices, skin.faces, (150, 150, 150))
    assert _mesh_trace(go, smooth, "hand", smooth.color).flatshading is False
    assert _mesh_trace(go, flat, "box", flat.color).flatshading is True
