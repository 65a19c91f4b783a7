"""SDF grids and analytic distances against brute force; winding number; open scans."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from solvers.geometry import points_triangles_min_distance, segment_segment_distance, winding_number
from solvers.sdf import ConvexPolytope, box_sdf, capsule_sdf, mesh_sdf, sphere_sdf


def _reference(mesh: trimesh.Trimesh, pts: np.ndarray) -> np.ndarray:
    ud = points_triangles_min_distance(pts, np.ascontiguousarray(mesh.vertices[mesh.faces]))
    inside = winding_number(pts, np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)) > 0.5
    return np.where(inside, -ud, ud)


@pytest.mark.parametrize("shape", ["box", "sphere", "torus"])
def test_grid_nodes_are_exact_in_the_band(shape):
    if shape == "box":
        m = trimesh.creation.box((0.05, 0.03, 0.02))
    elif shape == "sphere":
        m = trimesh.creation.icosphere(subdivisions=3, radius=0.02)
    else:
        m = trimesh.creation.torus(major_radius=0.03, minor_radius=0.008)
    g = mesh_sdf(m.vertices, m.faces, spacing=0.002, band=0.015, cache=False)
    idx = np.argwhere(np.ones(g.shape, bool))
    idx = idx[np.random.default_rng(0).choice(len(idx), min(len(idx), 8000), replace=False)]
    nodes = g.origin + g.spacing * idx
    ref = _reference(m, nodes)
    vals = g.values[tuple(idx.T)]
    band = np.abs(ref) < g.band - 1e-9
    shell = np.abs(ref) <= 0.5 * g.spacing * (1 + 1e-6)
    # magnitudes exact within the band, clamped beyond
    np.testing.assert_allclose(np.abs(vals[band]), np.abs(ref[band]), atol=1e-12)
    assert np.all(np.abs(vals[~band]) >= g.band - 1e-9)
    # sign right everywhere except possibly on shell nodes (|d| <= h/2)
    assert np.all(np.sign(vals[~shell]) == np.sign(ref[~shell]))


def test_trilinear_error_bound():
    m = trimesh.creation.icosphere(subdivisions=4, radius=0.025)
    g = mesh_sdf(m.vertices, m.faces, spacing=0.002, band=0.02, cache=False)
    rng = np.random.default_rng(0)
    p = rng.uniform(-0.035, 0.035, (5000, 3))
    ref = _reference(m, p)
    got = g.sample(p)
    near = np.abs(ref) < 0.015
    err = np.abs(got - ref)[near]
    assert err.max() <= 0.002 * np.sqrt(3) / 2 + 1e-9
    assert err.mean() < 1e-4
    # far outside the grid: at least the band
    assert np.all(g.sample(np.array([[1.0, 0, 0], [0, -2.0, 0]])) >= g.band)


def test_open_scan_with_small_hole_keeps_its_inside():
    m = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    # cut a hole (faces near the top pole, ~6 mm across)
    c = m.triangles_center
    keep = ~((c[:, 2] > 0.029) & (np.hypot(c[:, 0], c[:, 1]) < 0.004))
    open_mesh = trimesh.Trimesh(m.vertices, m.faces[keep], process=False)
    assert not open_mesh.is_watertight and keep.sum() < len(m.faces)
    g = mesh_sdf(open_mesh.vertices, open_mesh.faces, spacing=0.002, band=0.02, close_holes=2, cache=False)
    pts = np.array([[0, 0, 0.0], [0.01, 0, 0], [0, 0, 0.02], [0, 0, 0.05], [0.04, 0, 0]])
    d = g.sample(pts)
    assert np.all(d[:3] < -0.005) and np.all(d[3:] > 0.005)
    w = winding_number(pts, np.asarray(open_mesh.vertices), np.asarray(open_mesh.faces, np.int64))
    assert np.all(w[:3] > 0.5) and np.all(w[3:] < 0.5)
    # without hole closing the exterior leaks in (documented behaviour)
    leaky = mesh_sdf(open_mesh.vertices, open_mesh.faces, spacing=0.002, band=0.02, close_holes=0, cache=False)
    assert leaky.sample(pts[:1])[0] > 0


def test_cache_returns_the_same_grid():
    m = trimesh.creation.box((0.02, 0.02, 0.02))
    a = mesh_sdf(m.vertices, m.faces, spacing=0.002, band=0.01)
    b = mesh_sdf(m.vertices.copy(), m.faces.copy(), spacing=0.002, band=0.01)
    assert a is b
    c = mesh_sdf(m.vertices, m.faces, spacing=0.001, band=0.01)
    assert c is not a


def test_knife_scan_against_brute_force(ycb_dir):
    m = trimesh.load(ycb_dir / "032_knife.ply", force="mesh")
    g = mesh_sdf(m.vertices, m.faces, spacing=0.002, band=0.02)
    rng = np.random.default_rng(1)
    p = m.bounds[0] + rng.random((4000, 3)) * m.extents
    ref = _reference(m, p)
    near = np.abs(ref) < 0.015
    err = np.abs(g.sample(p) - ref)[near]
    assert err.max() <= 0.002 * np.sqrt(3) / 2 + 1e-6


def test_analytic_sdfs():
    rng = np.random.default_rng(3)
    p = rng.uniform(-0.05, 0.05, (2000, 3))
    # sphere, box, capsule against meshes
    np.testing.assert_allclose(sphere_sdf(p, [0.01, 0, 0], 0.02), np.linalg.norm(p - [0.01, 0, 0], axis=1) - 0.02)
    lo, hi = np.array([-0.02, -0.01, -0.03]), np.array([0.02, 0.015, 0.01])
    box = trimesh.creation.box(hi - lo)
    box.apply_translation((lo + hi) / 2)
    np.testing.assert_allclose(box_sdf(p, lo, hi), _reference(box, p), atol=1e-12)
    a, b, r = np.array([0, 0, -0.02]), np.array([0.01, 0.01, 0.02]), 0.008
    seg = np.array([segment_segment_distance(q, q, a, b) for q in p])
    np.testing.assert_allclose(capsule_sdf(p, a, b, r), seg - r, atol=1e-12)
    # convex polytope (the palm's kind of shape)
    hull_pts = rng.normal(size=(30, 3)) * [0.03, 0.01, 0.04]
    poly = ConvexPolytope.from_points(hull_pts)
    hull = trimesh.convex.convex_hull(hull_pts)
    np.testing.assert_allclose(poly.sdf(p), _reference(hull, p), atol=1e-12)


def test_winding_number_of_closed_mesh():
    m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    pts = np.array([[0, 0, 0], [0.5, 0.2, 0.1], [2, 0, 0], [0, 0, -1.5]])
    w = winding_number(pts, np.asarray(m.vertices), np.asarray(m.faces, np.int64))
    np.testing.assert_allclose(w, [1, 1, 0, 0], atol=1e-9)


def test_cropped_grid_matches_the_full_grid():
    """A grid built only inside a box (the hand's reach) equals the full grid there, signs included."""
    m = trimesh.creation.box((0.4, 0.05, 0.05))  # a long bar, cropped through its middle
    full = mesh_sdf(m.vertices, m.faces, spacing=0.002, band=0.01, cache=False)
    box = np.array([[-0.05, -0.06, -0.06], [0.07, 0.06, 0.06]])
    crop = mesh_sdf(m.vertices, m.faces, spacing=0.002, band=0.01, cache=False, bounds=box)
    assert np.prod(crop.shape) < 0.5 * np.prod(full.shape)
    rng = np.random.default_rng(4)
    p = rng.uniform(box[0] + 0.002, box[1] - 0.002, (3000, 3))
    np.testing.assert_allclose(crop.sample(p), full.sample(p), atol=1e-12)
    assert crop.sample(np.array([[0.0, 0.0, 0.0]]))[0] < -0.009  # deep inside, although the crop cuts the bar
