"""Exact FCL checker: analytic cases (including a capsule wholly inside a mesh) and fast-vs-exact agreement."""

from __future__ import annotations

import numpy as np
import trimesh

from solvers.collide import ExactChecker, MeshObstacle, capsule_transform
from solvers.fastcheck import check_configurations
from solvers.geometry import segment_segment_distance
from solvers.sdf import ConvexPolytope, mesh_sdf

BOX = trimesh.creation.box((0.1, 0.1, 0.1))  # [-0.05, 0.05]^3


def _checker(**kw):
    return ExactChecker([0.02], np.eye(4), **kw)


def test_capsule_inside_a_closed_mesh_is_a_collision():
    c = _checker(object_mesh=MeshObstacle(BOX.vertices, BOX.faces), obj_thr=[0.005])
    a = np.array([[0.0, 0.0, -0.01]])
    b = np.array([[0.0, 0.0, 0.01]])
    assert not c.is_valid(a, b)  # wholly inside: no surface contact, caught by the inside test
    assert not c.is_valid(a + [0, 0, 0.05], b + [0, 0, 0.05])  # crossing the top face
    assert c.is_valid(a + [0, 0, 0.0651], b + [0, 0, 0.0651])  # 0.1 mm clear of the top face
    assert not c.is_valid(a + [0, 0, 0.0649], b + [0, 0, 0.0649])  # 0.1 mm into it


def test_open_patch_has_no_inside():
    patch = MeshObstacle(BOX.vertices, BOX.faces, solid=False, margin=0.002)
    c = ExactChecker([0.02], np.eye(4), blockers=[("mesh", patch, [0.005])])
    a = np.array([[0.0, 0.0, -0.01]])
    b = np.array([[0.0, 0.0, 0.01]])
    assert c.is_valid(a, b)
    # within radius + margin of the surface -> blocked
    assert not c.is_valid(a + [0, 0, 0.0665], b + [0, 0, 0.0665])
    assert c.is_valid(a + [0, 0, 0.0675], b + [0, 0, 0.0675])


def test_capsule_pairs_and_palm_match_analytic_distances():
    rng = np.random.default_rng(0)
    palm_pts = np.array([[x, y, z] for x in (-0.03, 0.03) for y in (-0.01, 0.01) for z in (0.0, 0.08)])
    poly = ConvexPolytope.from_points(palm_pts)
    cap_a = np.array([[0.0, 0.0, 0.1]])
    cap_b = np.array([[0.0, 0.0, 0.14]])
    for _ in range(300):
        a = rng.uniform(-0.06, 0.06, (1, 3)) + [0, 0, 0.06]
        d = rng.normal(size=3)
        b = a + 0.02 * d / np.linalg.norm(d)
        c = ExactChecker(
            [0.02],
            np.eye(4),
            palm_vertices=palm_pts,
            palm_thr=[0.006],
            cap_a=cap_a,
            cap_b=cap_b,
            cap_thr=np.array([[0.015]]),
        )
        seg = segment_segment_distance(a[0], b[0], cap_a[0], cap_b[0])
        u = np.linspace(0, 1, 400)[:, None]
        palm_d = poly.sdf(a + u * (b - a)).min()
        expect = seg >= 0.015 and palm_d >= 0.006
        if abs(seg - 0.015) > 1e-4 and abs(palm_d - 0.006) > 1e-4:
            assert c.is_valid(a, b) == expect


def test_capsule_transform_places_the_axis():
    a, b = np.array([0.01, -0.02, 0.03]), np.array([-0.01, 0.02, 0.05])
    tf = capsule_transform(a, b)
    R, t = tf.getRotation(), tf.getTranslation()
    half = np.linalg.norm(b - a) / 2
    np.testing.assert_allclose(t + R @ [0, 0, half], b, atol=1e-12)
    np.testing.assert_allclose(t - R @ [0, 0, half], a, atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_fast_and_exact_agree_on_random_configurations():
    """Random 3-capsule chains around a torus (object) + a palm box: same class off the boundary."""
    rng = np.random.default_rng(5)
    torus = trimesh.creation.torus(major_radius=0.04, minor_radius=0.012)
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.02]  # hand -> object
    radius = np.array([0.009, 0.008, 0.007])
    lengths = np.array([0.04, 0.025, 0.015])
    tol = 0.0005
    thr = radius - tol
    grid = mesh_sdf(torus.vertices, torus.faces, spacing=0.002, band=0.02)
    palm_pts = np.array([[x, y, z] for x in (-0.03, 0.03) for y in (-0.01, 0.01) for z in (-0.09, -0.06)])
    poly = ConvexPolytope.from_points(palm_pts)
    N = 3000
    a = np.empty((N, 3, 3))
    b = np.empty((N, 3, 3))
    start = rng.uniform(-0.07, 0.07, (N, 3))
    for s in range(3):
        d = rng.normal(size=(N, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        a[:, s] = start
        b[:, s] = start + lengths[s] * d
        start = b[:, s]
    nsamp = np.maximum(2, np.ceil(lengths / (0.5 * radius)).astype(np.int64) + 1)
    ninf = np.full(3, -np.inf)
    fast = check_configurations(
        a,
        b,
        nsamp,
        T,
        grid.values,
        grid.origin,
        grid.spacing,
        grid.band,
        thr,
        grid.values,
        grid.origin,
        grid.spacing,
        grid.band,
        ninf,
        poly.planes,
        poly.triangles,
        thr,
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros((3, 0)),
        np.array([0]),
        np.array([2]),
        np.array([radius[0] + radius[2] - tol]),
    )
    ex = ExactChecker(
        lengths,
        T,
        object_mesh=MeshObstacle(torus.vertices, torus.faces),
        obj_thr=thr,
        palm_vertices=palm_pts,
        palm_thr=thr,
        self_pairs=[(0, 2)],
        self_thr=[radius[0] + radius[2] - tol],
    )
    exact = ex.check(a, b)
    agree = fast == exact
    assert agree.mean() >= 0.99
    assert 0.05 < exact.mean() < 0.95  # a real mix of valid and invalid configurations
    # every disagreement is near a collision boundary: the exact clearance to the torus is within
    # the grid's interpolation error (h·√3/2) plus the sampling error of the threshold (the palm
    # and pair tests are analytic in both backends)
    from solvers.geometry import points_triangles_min_distance

    tris = np.ascontiguousarray(torus.vertices[torus.faces])
    for c in np.flatnonzero(~agree):
        u = np.linspace(0, 1, 200)[:, None]
        best = min(
            points_triangles_min_distance(a[c, s] + u * (b[c, s] - a[c, s]) + T[:3, 3], tris).min() - thr[s]
            for s in range(3)
        )
        assert abs(best) < 0.002 * np.sqrt(3) / 2 + 0.0005, (c, best)
