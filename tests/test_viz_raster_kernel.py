"""The compiled scanline loop (solvers.raster.nearest_fragments) against the numpy expansion it
replaced (Canvas._mesh_nearest(reference=True)): the same pixels, keys and faces bit for bit on
real scenes, the same PNG, and analytic coverage of simple triangles."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.hand import get_hand
from grav_design.objects import get_object
from grav_design.viz import camera_for_view, render_image
from grav_design.viz import raster as raster_mod
from grav_design.viz.raster import Canvas
from grav_design.viz.scene import build_scene
from tests.test_viz_render import _ortho, hand_grav


@pytest.fixture(scope="module")
def knife_scene():
    knife = get_object("knife")
    grav = hand_grav(n_per=200)
    return build_scene(grav, obj=knife, hand=get_hand())


VIEWS = [
    "front",
    "side",
    "top",
    {"azimuth_deg": 30.0, "elevation_deg": 20.0, "projection": "perspective"},
    {"azimuth_deg": 210.0, "elevation_deg": -40.0},
]


@pytest.mark.parametrize("size", [(300, 225), (1200, 900)])
@pytest.mark.parametrize("view", VIEWS, ids=["front", "side", "top", "perspective", "below"])
def test_kernel_equals_numpy_expansion_on_the_knife_and_hand(knife_scene, view, size):
    cam = camera_for_view(view, knife_scene.fit_points(), size)
    canvas = Canvas(cam)
    drawn = 0
    for layer in knife_scene.meshes:
        faces = np.asarray(layer.faces, np.int64)
        fast = canvas._mesh_nearest(layer.vertices, faces)
        exact = canvas._mesh_nearest(layer.vertices, faces, reference=True)
        for a, b in zip(fast, exact):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        drawn += len(fast[0])
    assert drawn > 0.02 * size[0] * size[1]  # the scene really covers the picture


def test_the_png_is_the_same_picture_as_with_the_numpy_expansion(knife_scene, monkeypatch):
    knife = get_object("knife")
    grav = hand_grav(n_per=200)
    fast, _ = render_image(grav, obj=knife, view="auto", size=(480, 360))
    original = Canvas._mesh_nearest
    monkeypatch.setattr(Canvas, "_mesh_nearest", lambda self, v, f, reference=False: original(self, v, f, True))
    exact, _ = render_image(grav, obj=knife, view="auto", size=(480, 360))
    assert np.array_equal(fast, exact)


def test_a_right_triangle_covers_the_pixel_centres_under_its_hypotenuse():
    cam = _ortho()  # 100 px per metre: pixel (r, c) centre at x = (c + 0.5 - 50) / 100, z = (50 - r - 0.5) / 100
    canvas = Canvas(cam)
    # corners at pixel-grid coordinates (10, 10), (50, 10), (10, 50) in (column, row) from the top left
    pts = np.array([[10, 10], [50, 10], [10, 50]], float)
    verts = np.stack([(pts[:, 0] - 50) / 100, np.zeros(3), (50 - pts[:, 1]) / 100], axis=1)
    pix, key, tri = canvas._mesh_nearest(verts, np.array([[0, 1, 2]]))
    r, c = np.divmod(pix, cam.width)
    want = [
        (rr, cc)
        for rr in range(100)
        for cc in range(100)
        if rr + 0.5 >= 10 and cc + 0.5 >= 10 and (rr + 0.5) + (cc + 0.5) <= 60
    ]
    assert sorted(zip(r.tolist(), c.tolist())) == want
    assert np.all(tri == 0) and np.allclose(key, key[0])  # a plane facing the eye: one depth


def test_the_nearer_of_two_crossing_planes_wins_per_pixel():
    cam = _ortho()
    canvas = Canvas(cam)
    # two squares tilted opposite ways about the z axis: they cross along x = 0
    sq = np.array([[-0.3, 0.0, -0.3], [0.3, 0.0, -0.3], [0.3, 0.0, 0.3], [-0.3, 0.0, 0.3]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    a = sq.copy()
    a[:, 1] = 0.5 * a[:, 0]  # nearer (smaller y) on the left
    b = sq.copy()
    b[:, 1] = -0.5 * b[:, 0]  # nearer on the right
    verts = np.concatenate([a, b])
    pix, key, tri = canvas._mesh_nearest(verts, np.concatenate([faces, faces + 4]))
    col = pix % cam.width
    x = (col + 0.5 - 50) / 100
    assert np.all(tri[x < -0.005] < 2) and np.all(tri[x > 0.005] >= 2)


def test_faces_outside_the_vertices_are_refused():
    canvas = Canvas(_ortho())
    with pytest.raises(ValueError, match="outside 0..2"):
        canvas._mesh_nearest(np.zeros((3, 3)), np.array([[0, 1, 3]]))


def test_the_module_uses_the_kernel_by_default():
    assert raster_mod.nearest_fragments.__module__ == "solvers.raster"
