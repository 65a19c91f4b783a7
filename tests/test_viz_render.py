"""Renders: colours, cameras, the rasteriser, PNG output, analysis/layout layers, CLI, viewer."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from PIL import Image

from grav_design.errors import GravError
from grav_design.grav import GraV
from grav_design.hand.names import FINGERS
from grav_design.viz import Camera, camera_for_view, cost_colors, render, render_camera, render_image
from grav_design.viz.raster import Canvas
from grav_design.viz.scene import load_analysis


def grid_grav(spacing_m: float = 0.012, n_side: int = 8, y_m: float = -0.06, metadata: dict | None = None) -> GraV:
    """Points on a square grid in the plane y = y_m (object frame), cost rising along x."""
    u = (np.arange(n_side) - (n_side - 1) / 2) * spacing_m
    xx, zz = np.meshgrid(u, u + 0.05, indexing="ij")
    pts = np.stack([xx.ravel(), np.full(xx.size, y_m), zz.ravel()], axis=1)
    cost = (xx.ravel() - u.min()) / (u.max() - u.min()) * 90.0
    finger = np.arange(len(pts)) % 5
    return GraV(
        pts,
        cost,
        finger,
        np.zeros(len(pts), np.int8),
        np.zeros((len(pts), 21), np.float32),
        metadata=metadata or {"object": {"name": "synthetic grid"}},
    )


def hand_grav(n_per: int = 400, seed: int = 0) -> GraV:
    """A GraV-like cloud from the real hand's FK: random joint angles inside the RoM."""
    from grav_design.hand import get_hand
    from grav_design.hand.names import FINGER_DOFS

    hand = get_hand()
    rng = np.random.default_rng(seed)
    pose = np.eye(4)
    pose[:3, 3] = [0.0, -0.09, -0.02]
    pts, cost, fing, ja = [], [], [], []
    for fi, f in enumerate(FINGERS):
        sl = FINGER_DOFS[f]
        q = rng.uniform(hand.rom_min[sl], hand.rom_max[sl], size=(n_per, sl.stop - sl.start))
        pos, _ = hand.fk_finger(f, q)
        pts.append(pos[:, -1] @ pose[:3, :3].T + pose[:3, 3])
        cost.append(np.degrees(np.abs(q).sum(1)))
        fing.append(np.full(n_per, fi))
        a = np.zeros((n_per, 21))
        a[:, sl] = q
        ja.append(a)
    meta = {
        "hand": hand.to_dict(),
        "object": {"name": "cylinder", "source": "builtin:cylinder"},
        "grasp": {"angles": [0.0] * 21},
        "wrist_pose": pose.tolist(),
    }
    return GraV(
        np.concatenate(pts),
        np.concatenate(cost),
        np.concatenate(fing),
        np.zeros(5 * n_per, np.int8),
        np.concatenate(ja),
        metadata=meta,
    )


# ------------------------------------------------------------------------------ colours


def test_cost_colors_ramp_green_yellow_red():
    c = cost_colors(np.array([0.0, 45.0, 90.0, 200.0, np.nan]), 0.0, 90.0)
    assert c.dtype == np.uint8 and c.shape == (5, 3)
    assert c[0].tolist() == [0, 255, 0]
    assert c[1].tolist() == [255, 255, 0]
    assert c[2].tolist() == [255, 0, 0]
    assert c[3].tolist() == [255, 0, 0]  # clipped
    assert c[4].tolist() == [140, 140, 140]  # NaN
    # default range is 0 .. max
    assert cost_colors(np.array([10.0, 20.0]))[1].tolist() == [255, 0, 0]


def test_cost_colors_are_the_exporters():
    """One ramp: the pictures and the exporters use the same function, and an exported file
    holds the colours a render gives (NaN grey included)."""
    import grav_design.colors as leaf
    import grav_design.io.export as export
    from grav_design.viz import colors as C

    assert export.cost_colors is cost_colors is C.cost_colors is leaf.cost_colors
    cost = np.random.default_rng(1).uniform(0, 140, 500)
    cost[7] = np.nan
    g = SimpleNamespace(cost=cost, finger=np.zeros(500, np.int64), costs={})
    got, info = export.grav_colors(g, "cost", (20, 80))
    assert np.array_equal(got, cost_colors(cost, 20, 80)) and info["cost_range_deg"] == [20.0, 80.0]
    assert got[7].tolist() == [140, 140, 140]
    got, info = export.grav_colors(g, "cost")
    assert np.array_equal(got, cost_colors(cost)) and info["cost_range_deg"] == [0.0, float(np.nanmax(cost))]


# ------------------------------------------------------------------------------ cameras


def test_standard_views_orient_the_object_frame():
    bounds = np.array([[-0.1, -0.1, -0.1], [0.1, 0.1, 0.1]])
    p = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]])
    front = camera_for_view("front", bounds, (400, 300)).project(p)[0]
    side = camera_for_view("side", bounds, (400, 300)).project(p)[0]
    top = camera_for_view("top", bounds, (400, 300)).project(p)[0]
    # front: +x right, +z up (image y down)
    assert front[1, 0] > front[0, 0] and abs(front[1, 1] - front[0, 1]) < 1e-9
    assert front[3, 1] < front[0, 1]
    # side: +y right, +z up
    assert side[2, 0] > side[0, 0] and side[3, 1] < side[0, 1]
    # top: +x right, +y up
    assert top[1, 0] > top[0, 0] and top[2, 1] < top[0, 1]
    # the bounds centre lands in the middle of the image
    assert np.allclose(front[0], [200, 150])


def test_fitted_cameras_keep_the_bounds_inside_the_viewport():
    bounds = np.array([[-0.2, -0.03, -0.05], [0.15, 0.02, 0.01]])
    corners = np.array([[bounds[i, 0], bounds[j, 1], bounds[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    vp = (0, 40, 500, 360)
    for view in (
        "front",
        "side",
        "top",
        "iso",
        {"azimuth_deg": 30, "elevation_deg": 20},
        {"eye_mm": [300, -400, 200], "target_mm": [0, 0, 0], "fov_deg": 40},
    ):
        cam = camera_for_view(view, bounds, (600, 400), viewport=vp)
        xy = cam.project(corners)[0]
        if isinstance(view, dict) and "eye_mm" in view:
            continue  # a given eye is not refitted
        assert np.all(xy[:, 0] >= vp[0] - 1e-6) and np.all(xy[:, 0] <= vp[0] + vp[2] + 1e-6), view
        assert np.all(xy[:, 1] >= vp[1] - 1e-6) and np.all(xy[:, 1] <= vp[1] + vp[3] + 1e-6), view


def test_perspective_camera_projects_like_a_pinhole():
    cam = Camera(
        np.array([0.0, -1.0, 0.0]),
        np.zeros(3),
        np.array([0.0, 0.0, 1.0]),
        200,
        200,
        (0, 0, 200, 200),
        projection="perspective",
        fov_deg=90.0,
    )
    # focal = 100 px; a point 0.5 m right at depth 1 m lands 50 px right of the centre
    xy, key, depth = cam.project(np.array([[0.5, 0.0, 0.0], [0.5, 1.0, 0.0]]))
    assert np.allclose(xy[0], [150, 100]) and np.allclose(depth, [1.0, 2.0])
    assert np.allclose(xy[1], [125, 100])
    assert key[0] < key[1]  # nearer is smaller


def test_camera_dict_errors_are_sentences():
    b = np.array([[0, 0, 0], [0.1, 0.1, 0.1]])
    with pytest.raises(GravError, match="unknown camera key 'azimuth'"):
        camera_for_view({"azimuth": 30}, b)
    with pytest.raises(GravError, match="unknown view"):
        camera_for_view("diagonal", b)
    with pytest.raises(GravError, match="three numbers"):
        camera_for_view({"eye_mm": [1, 2]}, b)
    with pytest.raises(GravError, match="'azimuth_deg' needs a number"):
        camera_for_view({"azimuth_deg": "x"}, b)
    with pytest.raises(GravError, match="'fov_deg' has a non-finite"):
        camera_for_view({"fov_deg": float("nan")}, b)
    with pytest.raises(GravError, match="projection 'fisheye'"):
        camera_for_view({"projection": "fisheye"}, b)


# ---------------------------------------------------------------------------- rasteriser


def _ortho(width=100, height=100, span_m=1.0):
    return Camera(
        np.array([0.0, -5.0, 0.0]),
        np.zeros(3),
        np.array([0.0, 0.0, 1.0]),
        width,
        height,
        (0, 0, width, height),
        projection="orthographic",
        ortho_height_m=span_m,
    )


def test_square_covers_its_area_and_nearer_surface_wins():
    cam = _ortho()  # 100 px per metre
    canvas = Canvas(cam, background=(0, 0, 0))
    sq = np.array([[-0.2, 0, -0.2], [0.2, 0, -0.2], [0.2, 0, 0.2], [-0.2, 0, 0.2]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    near = sq + [0.1, -0.5, 0.1]  # closer to the eye (eye at y = -5)
    far = sq + [0.0, 0.5, 0.0]
    canvas.draw_mesh(near, faces, (1.0, 0.0, 0.0), shaded=False)
    canvas.draw_mesh(far, faces, (0.0, 0.0, 1.0), shaded=False)  # drawn later, but behind
    img = canvas.image()
    red = np.all(img == [255, 0, 0], axis=2)
    blue = np.all(img == [0, 0, 255], axis=2)
    assert red.sum() == 40 * 40  # 0.4 m x 0.4 m at 100 px/m, pixel centres inside
    assert blue.sum() == 40 * 40 - 30 * 30
    assert red[50, 60] and not blue[50, 60]


def test_translucent_layer_tints_without_hiding():
    cam = _ortho()
    canvas = Canvas(cam, background=(1, 1, 1))
    canvas.draw_points(np.array([[0.0, 0.0, 0.0]]), np.array([[255, 0, 0]], np.uint8), radius_px=3)
    sq = np.array([[-0.3, -1, -0.3], [0.3, -1, -0.3], [0.3, -1, 0.3], [-0.3, -1, 0.3]])
    canvas.draw_translucent(sq, np.array([[0, 1, 2], [0, 2, 3]]), (0.0, 0.0, 1.0), alpha=0.3)
    img = canvas.image().astype(int)
    c = img[50, 50]
    assert c[0] > 120 and c[2] > 20 and c[1] < 40  # red seen through a blue veil
    assert img[10, 10].tolist() == [255, 255, 255]


def test_points_keep_their_exact_colour_at_the_projected_pixel():
    cam = _ortho(200, 200, 1.0)
    canvas = Canvas(cam)
    pts = np.array([[-0.3, 0, 0.2], [0.1, 0, -0.25], [0.35, 0, 0.3]])
    cols = np.array([[10, 200, 30], [250, 10, 10], [30, 40, 250]], np.uint8)
    canvas.draw_points(pts, cols, radius_px=2, outline=0.3)
    img = canvas.image()
    rc = cam.pixels(pts)
    for (r, c), col in zip(rc, cols):
        assert img[r, c].tolist() == col.tolist()


# -------------------------------------------------------------------------------- render


def test_render_png_size_and_cost_coloured_pixels_where_points_project(tmp_path):
    g = grid_grav()
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.12))
    box.apply_translation((0.0, 0.05, 0.05))  # behind the grid in the front view
    out = render(g, obj=box, hand=False, view="front", size=(640, 480), out=tmp_path / "fig.png")
    assert out.is_file()
    with Image.open(out) as im:
        assert im.size == (640, 480) and im.mode == "RGB"
        img = np.asarray(im)
        assert json.loads(im.text["grav_design.camera"])["name"] == "front"
    cam = render_camera(g, obj=box, hand=False, view="front", size=(640, 480))
    rc = cam.pixels(g.points)
    assert np.all(rc >= 0)
    expect = cost_colors(g.cost)
    got = img[rc[:, 0], rc[:, 1]]
    match = np.all(got == expect, axis=1)
    assert match.mean() >= 0.97, f"only {match.mean():.0%} of points show their cost colour"
    # green-ish on the low-cost side, red-ish on the high-cost side
    low, high = got[np.argmin(g.cost)], got[np.argmax(g.cost)]
    assert low[1] > 200 and low[0] < 60 and high[0] > 200 and high[1] < 60
    # the object is drawn (grey) between points, and the colour bar strip holds cost colours
    centre = cam.pixels(np.array([[0.006, 0.05, 0.05]]))[0]
    r, c = centre
    assert abs(int(img[r, c, 0]) - int(img[r, c, 2])) < 40 and img[r, c, 0] < 240
    strip = img[:, 560:, :].reshape(-1, 3).astype(int)
    assert np.any((strip[:, 0] > 240) & (strip[:, 1] < 20)) and np.any((strip[:, 1] > 240) & (strip[:, 0] < 20))


def test_render_is_deterministic_and_views_differ(tmp_path):
    g = hand_grav(200)
    a = render(g, view="front", size=(320, 240), out=tmp_path / "a.png").read_bytes()
    b = render(g, view="front", size=(320, 240), out=tmp_path / "b.png").read_bytes()
    assert a == b
    imgs = {v: render_image(g, view=v, size=(320, 240))[0] for v in ("front", "side", "top")}
    assert not np.array_equal(imgs["front"], imgs["side"])
    assert not np.array_equal(imgs["front"], imgs["top"])
    assert not np.array_equal(imgs["side"], imgs["top"])
    # the same cloud projects differently: side view orders points by y, front by x
    cams = {v: render_camera(g, view=v, size=(320, 240)) for v in ("front", "side")}
    i, j = int(np.argmin(g.points[:, 0])), int(np.argmax(g.points[:, 0]))
    assert cams["front"].pixels(g.points[[i]])[0, 1] < cams["front"].pixels(g.points[[j]])[0, 1]
    i, j = int(np.argmin(g.points[:, 1])), int(np.argmax(g.points[:, 1]))
    assert cams["side"].pixels(g.points[[i]])[0, 1] < cams["side"].pixels(g.points[[j]])[0, 1]


def test_render_shows_hand_from_metadata_and_finger_colours():
    g = hand_grav(150)
    with_hand, cam = render_image(g, obj=False, view="front", size=(400, 300), annotate=False)
    without, _ = render_image(g, obj=False, hand=False, view="front", size=(400, 300), annotate=False)
    skin = np.all(np.abs(with_hand.astype(int) - [232, 190, 160]) < 60, axis=2) & (with_hand[..., 2] < 200)
    assert skin.sum() > 200 and (with_hand != without).any(axis=2).sum() > 200
    fing, _ = render_image(g, obj=False, hand=False, view="front", size=(400, 300), color_by="finger", annotate=False)
    from grav_design.viz.colors import FINGER_COLORS

    for name in FINGERS:
        assert np.all(fing == FINGER_COLORS[name], axis=2).sum() > 20, name


def test_hand_of_a_scaled_grav_is_scaled_with_its_points():
    """GraV.scale keeps the unscaled hand spec: the drawn hand must shrink about the wrist too."""
    from grav_design.hand import get_hand
    from grav_design.viz.scene import build_scene

    g = hand_grav(30)
    s = g.scale(0.7)
    wrist = np.asarray(g.metadata["wrist_pose"])[:3, 3]
    ha = {m.name: m for m in build_scene(g, obj=False).meshes}
    hb = {m.name: m for m in build_scene(s, obj=False).meshes}
    assert set(ha) == set(hb) == {"hand"}  # the skin: one closed surface
    for name in ha:
        assert np.allclose(hb[name].vertices, wrist + 0.7 * (ha[name].vertices - wrist), atol=1e-9)
    # the zero-pose index tip of the scaled cloud lies on the drawn (scaled) fingertip, not 50 mm off
    tip = get_hand().fk(np.zeros(21))[8] @ np.eye(3) + wrist
    tip_scaled = wrist + 0.7 * (tip - wrist)
    r = get_hand().segment_radius[("index", "distal")] * 0.7
    assert np.linalg.norm(hb["hand"].vertices - tip_scaled, axis=1).min() <= r * 1.05
    # a hand passed explicitly is drawn as given
    hc = {m.name: m for m in build_scene(s, obj=False, hand=get_hand()).meshes}
    assert np.allclose(hc["hand"].vertices, ha["hand"].vertices)


def test_render_object_from_metadata_or_a_note():
    g = hand_grav(50)
    from grav_design.viz.scene import build_scene

    scene = build_scene(g)
    assert any(m.kind == "object" for m in scene.meshes) and not scene.notes
    g.metadata["object"] = {"name": "lost", "source": "/nowhere/lost.ply"}
    scene = build_scene(g)
    assert not any(m.kind == "object" for m in scene.meshes)
    assert any("lost" in n for n in scene.notes)


def test_object_file_in_mm_is_reloaded_in_its_unit_and_a_changed_file_is_not_drawn(tmp_path):
    from grav_design.objects import get_object
    from grav_design.viz.scene import build_scene

    path = tmp_path / "scan.stl"
    trimesh.creation.box((30.0, 20.0, 10.0)).export(path)  # a scan in millimetres
    obj = get_object(str(path), units="mm")
    g = hand_grav(20)
    g.metadata["object"] = {"name": "scan", "hash": obj.content_hash, "units": "mm", "source": str(path)}
    scene = build_scene(g, hand=False)
    (layer,) = [m for m in scene.meshes if m.kind == "object"]
    assert np.allclose(np.ptp(layer.vertices, axis=0), [0.03, 0.02, 0.01]) and not scene.notes
    trimesh.creation.box((40.0, 20.0, 10.0)).export(path)  # edited after the simulation
    scene = build_scene(g, hand=False)
    assert not [m for m in scene.meshes if m.kind == "object"]
    assert scene.notes and "changed since the GraV was simulated" in scene.notes[0]
    # a mesh file given explicitly (e.g. moved) is read in the GraV's unit too
    moved = tmp_path / "moved.stl"
    trimesh.creation.box((30.0, 20.0, 10.0)).export(moved)
    (layer,) = [m for m in build_scene(g, obj=str(moved), hand=False).meshes if m.kind == "object"]
    assert np.allclose(np.ptp(layer.vertices, axis=0), [0.03, 0.02, 0.01])


def test_widgets_are_drawn_and_labelled():
    g = grid_grav()
    layout = {
        "widgets": [
            {"name": "next", "finger": "index", "position_mm": [20, -80, 60], "normal": [0, -1, 0], "cost_deg": 12.0},
            {
                "name": "volume",
                "finger": "thumb",
                "position_mm": [-20, -80, 40],
                "normal": [0, -1, 0],
                "size_mm": [30, 8],
                "cost_deg": 40.0,
            },
        ]
    }
    img, cam = render_image(g, obj=False, hand=False, layout=layout, view="front", size=(640, 480), annotate=False)
    plain, _ = render_image(g, obj=False, hand=False, view="front", size=(640, 480), annotate=False)
    for w in layout["widgets"]:
        r, c = cam.pixels(np.array(w["position_mm"])[None] / 1000.0)[0]
        assert (img[r, c] != plain[r, c]).any() and img[r, c].max() < 150  # a dark marker over the cloud
    labelled, _ = render_image(g, obj=False, hand=False, layout=layout, view="front", size=(640, 480))
    unlabelled, _ = render_image(g, obj=False, hand=False, layout=layout, view="front", size=(640, 480), annotate=False)
    r, c = cam.pixels(np.array([[0.02, -0.08, 0.06]]))[0]
    assert (labelled[r - 40 : r, c : c + 80] != unlabelled[r - 40 : r, c : c + 80]).any()


def test_bad_layout_and_options_are_sentences(tmp_path):
    g = grid_grav()
    with pytest.raises(GravError, match="position_mm"):
        render_image(g, layout={"widgets": [{"name": "x"}]}, obj=False, hand=False)
    with pytest.raises(GravError, match="colouring"):
        render_image(g, color_by="rainbow", obj=False, hand=False)
    with pytest.raises(GravError, match="size"):
        render_image(g, size="big", obj=False, hand=False)
    with pytest.raises(GravError, match=".png"):
        render(g, obj=False, hand=False, out=tmp_path / "x.jpg")
    (tmp_path / "bad.json").write_text("{nope")
    with pytest.raises(GravError, match="not valid JSON"):
        render_image(g, layout=tmp_path / "bad.json", obj=False, hand=False)
    # a JSON object that is not a layout (no 'widgets', e.g. analysis.json) is refused, not drawn empty
    (tmp_path / "other.json").write_text('{"format": "grav_design.analysis/1"}')
    with pytest.raises(GravError, match="'widgets' list"):
        render_image(g, layout=tmp_path / "other.json", obj=False, hand=False)


def _write_analysis(folder, with_summary=True):
    folder.mkdir()
    blob = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    blob.apply_translation((0.0, -0.12, 0.05))
    blob.export(folder / "motion_boundary_index.ply")
    patch = trimesh.creation.box(extents=(0.03, 0.002, 0.03))
    patch.apply_translation((0.0, -0.02, 0.05))
    patch.export(folder / "haptic_patch_0.ply")
    if with_summary:
        (folder / "summary.json").write_text(
            json.dumps(
                {
                    "volume_cm3": 123.4,
                    "boundaries": [
                        {"finger": "index", "kind": "motion", "file": "motion_boundary_index.ply", "area_cm2": 201.1}
                    ],
                    "haptic": {
                        "patches": [{"id": 0, "finger": "thumb", "file": "haptic_patch_0.ply", "area_mm2": 900.0}]
                    },
                }
            )
        )
    return folder


def test_analysis_folder_layers(tmp_path):
    folder = _write_analysis(tmp_path / "an")
    an = load_analysis(folder)
    assert an["summary"]["volume_cm3"] == 123.4
    assert [b["finger"] for b in an["boundaries"]] == ["index"]
    assert len(an["patches"]) == 1 and an["patches"][0]["info"].get("area_mm2") == 900.0
    g = grid_grav()
    with_an, cam = render_image(
        g, obj=False, hand=False, analysis=folder, view="front", size=(640, 480), annotate=False
    )
    plain, _ = render_image(g, obj=False, hand=False, view="front", size=(640, 480), annotate=False)
    # the boundary sphere is in front of the grid (y = -0.12 < -0.06): points show through, tinted
    rc = cam.pixels(g.points)
    inside = np.linalg.norm(g.points[:, [0, 2]] - [0.0, 0.05], axis=1) < 0.02
    a = with_an[rc[inside, 0], rc[inside, 1]].astype(int)
    b = plain[rc[inside, 0], rc[inside, 1]].astype(int)
    assert np.all(np.abs(a - b).sum(axis=1) > 10)  # tinted
    assert np.all(np.abs(a - b).sum(axis=1) < 400)  # but not hidden
    # without a summary the file names still say what is what
    bare = load_analysis(_write_analysis(tmp_path / "bare", with_summary=False))
    assert len(bare["boundaries"]) == 1 and len(bare["patches"]) == 1 and bare["summary"] == {}
    with pytest.raises(GravError, match="does not exist"):
        load_analysis(tmp_path / "missing")
    # meshes exported in the Unity frame are refused, not drawn mirrored in the object frame
    summary = json.loads((folder / "summary.json").read_text())
    (folder / "summary.json").write_text(json.dumps({**summary, "mesh_frame": "unity"}))
    with pytest.raises(GravError, match="'unity' frame"):
        load_analysis(folder)


def test_render_real_object_knife(tmp_path):
    from grav_design.objects import get_object

    knife = get_object("knife")
    g = grid_grav(y_m=-0.03)
    img, cam = render_image(g, obj=knife, hand=False, view="top", size=(500, 400), annotate=False)
    rc = cam.pixels(knife.mesh.vertices.mean(axis=0)[None])[0]
    assert img.shape == (400, 500, 3)
    # the knife spans x -110..200 mm: in the top view it is wider than tall on screen
    mask = np.all(np.abs(img.astype(int) - [176, 180, 188]) < 90, axis=2) & (np.ptp(img.astype(int), axis=2) < 40)
    mask &= img.sum(axis=2) < 3 * 240
    ys, xs = np.nonzero(mask)
    assert np.ptp(xs) > 3 * np.ptp(ys)
    assert rc[0] >= 0


# ----------------------------------------------------------------------------------- CLI


def test_cli_render_report_and_errors(tmp_path, capsys):
    from grav_design.cli import main

    g = hand_grav(100)
    f = g.save(tmp_path / "g.grav.npz")
    assert (
        main(
            [
                "render",
                str(f),
                "--out",
                str(tmp_path / "s.png"),
                "--view",
                "side",
                "--size",
                "300x200",
                "--color-by",
                "finger",
            ]
        )
        == 0
    )
    with Image.open(tmp_path / "s.png") as im:
        assert im.size == (300, 200)
    assert capsys.readouterr().out.startswith("wrote ")
    cam = '{"azimuth_deg": 30, "elevation_deg": 20}'
    assert main(["render", str(f), "--out", str(tmp_path / "d.png"), "--view", cam, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["camera"]["name"] == "designer" and doc["size"] == [1200, 900]
    assert main(["render", str(f), "--out", str(tmp_path / "e.png"), "--size", "huge"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "size" in err[0]
    assert main(["render", str(tmp_path / "none.grav.npz"), "--out", str(tmp_path / "n.png")]) == 2
    assert main(["render", str(f), "--out", str(tmp_path / "l.png"), "--layout", str(tmp_path / "no.json")]) == 2
    assert "layout file not found" in capsys.readouterr().err


def test_cli_view_without_display_gives_the_sentence(tmp_path, monkeypatch, capsys):
    from grav_design.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    f = grid_grav().save(tmp_path / "g.grav.npz")
    assert main(["view", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "no display" in err[0] and "grav-design render" in err[0] and "grav-design report" in err[0]
    from grav_design.viz.viewer import view

    with pytest.raises(GravError, match="no display"):
        view(grid_grav())


def test_blockers_from_metadata_are_drawn():
    from grav_design.objects import get_object
    from grav_design.viz.scene import build_scene

    g = grid_grav(
        metadata={
            "object": {"name": "knife", "source": "builtin:knife"},
            "blockers": [
                {"kind": "obstruct", "shape": "sphere", "centre_mm": [0, -100, 50], "radius_mm": 15},
                {"kind": "forbid", "shape": "box", "min_mm": [-20, -30, 0], "max_mm": [20, -10, 30]},
                {"kind": "forbid", "shape": "faces", "group": "blade", "margin_mm": 10},
                {"kind": "obstruct", "shape": "capsule", "a_mm": [0, 0, 0], "b_mm": [1, 1]},  # unreadable
            ],
        }
    )
    scene = build_scene(g, hand=False)
    blockers = [m for m in scene.meshes if m.kind == "blocker"]
    assert [m.alpha for m in blockers] == [1.0, 0.25, 1.0]
    assert blockers[2].info.get("overlay") and len(blockers[2].faces) == len(get_object("knife").face_group("blade"))
    sphere = blockers[0].vertices
    assert np.allclose(np.linalg.norm(sphere - [0, -0.1, 0.05], axis=1), 0.015)
    assert any("blocker 4" in n for n in scene.notes)
    img, cam = render_image(g, hand=False, view="front", size=(400, 300), annotate=False)
    r, c = cam.pixels(np.array([[0.0, -0.1, 0.05]]))[0]
    assert np.all(np.abs(img[r, c].astype(int) - [120, 95, 80]) < 70)  # the obstruct sphere, shaded brown


def test_supersampling_smooths_edges_and_keeps_the_framing():
    g = grid_grav()
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    ball.apply_translation((0.0, 0.05, 0.05))
    plain, cam1 = render_image(g, obj=ball, hand=False, size=(320, 240), annotate=False)
    smooth, cam2 = render_image(g, obj=ball, hand=False, size=(320, 240), annotate=False, supersample=2)
    assert smooth.shape == plain.shape and cam1.to_dict() == cam2.to_dict()

    # flat shading and exact point colours give few colours; averaging edges gives many more
    def n_colours(img):
        return len(np.unique(img.reshape(-1, 3), axis=0))

    assert n_colours(smooth) > 2 * n_colours(plain)
    # point centres keep their colour: a 3 px disc drawn at 6 px covers whole 2x2 blocks
    dots, _ = render_image(g, obj=ball, hand=False, size=(320, 240), annotate=False, supersample=2, point_radius_px=3)
    rc = cam1.pixels(g.points)
    match = np.all(dots[rc[:, 0], rc[:, 1]] == cost_colors(g.cost), axis=1)
    assert match.mean() > 0.9
    with pytest.raises(GravError, match="supersample"):
        render_image(g, obj=False, hand=False, supersample=8)


def test_outputs_get_the_usual_file_mode(tmp_path):
    import os
    import stat

    from grav_design.viz import report

    mask = os.umask(0o022)
    try:
        png = render(grid_grav(), obj=False, hand=False, size=(64, 48), out=tmp_path / "a.png")
        page = report(grid_grav(), obj=False, hand=False, out=tmp_path / "a.html")
    finally:
        os.umask(mask)
    for p in (png, page):
        assert stat.S_IMODE(p.stat().st_mode) == 0o644
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.html", "a.png"]  # no temporary files left


@pytest.mark.parametrize(
    "view, words",
    [
        ('{"azimuth_deg": NaN}', "holds NaN"),
        ('{"elevation_deg": -Infinity}', "holds -Infinity"),
        ('{"distance_mm": 1e308}', "'distance_mm' must be finite and within"),
        ('{"target_mm": [0, 0, 1e300]}', "'target_mm' must be finite and within"),
        ('{"elevation_deg": 91}', "'elevation_deg' must be finite and within -90..90"),
        ('{"up": [0, 0, 0]}', "'up' must not be the zero vector"),
        ({"azimuth_deg": float("inf")}, "'azimuth_deg' must be finite"),
    ],
)
def test_camera_numbers_are_checked_finite_and_in_range(tmp_path, capsys, view, words):
    """issue 12: every number of a designer camera (text, file or dict) is finite and in range."""
    from grav_design.cli import main
    from grav_design.viz.png import parse_view

    with pytest.raises(GravError, match=words):
        parse_view(view)
    if isinstance(view, str):
        (tmp_path / "cam.json").write_text(view)
        with pytest.raises(GravError, match=words):
            parse_view(str(tmp_path / "cam.json"))
        f = grid_grav().save(tmp_path / "g.grav.npz")
        assert main(["render", str(f), "--out", str(tmp_path / "x.png"), "--view", view]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:") and words.split(" must")[0] in err[0]
        assert not (tmp_path / "x.png").exists()
