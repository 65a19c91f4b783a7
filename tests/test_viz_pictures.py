"""What a picture must show: shared colour scales, widgets never silently hidden, a key, the
cost distribution per finger, views that show every free finger (issue 16)."""

from __future__ import annotations

import json

import numpy as np
import trimesh

from grav_design.grav import GraV
from grav_design.viz import colors as C
from grav_design.viz.annotate import _frame_geometry, _key_entries
from grav_design.viz.png import BACKGROUND, render, render_image_info, render_info
from grav_design.viz.scene import build_scene, layer_label
from tests.test_viz_render import _write_analysis, grid_grav

WIDGET = {
    "widgets": [
        {"name": "next", "finger": "index", "position_mm": [0, -60, 50], "normal": [0, -1, 0], "cost_deg": 45.0}
    ]
}
BG = np.rint(np.asarray(BACKGROUND) * 255).astype(int)


def _wall(y_m: float = -0.09):
    """A 40 x 40 mm plate between the front camera (at -y) and the widget."""
    box = trimesh.creation.box(extents=(0.04, 0.004, 0.04))
    box.apply_translation((0.0, y_m, 0.05))
    return box


def test_a_hidden_widget_is_still_drawn_marked_and_counted():
    g = grid_grav()
    img, cam, info = render_image_info(
        g, obj=_wall(), hand=False, layout=WIDGET, view="front", size=(640, 480), annotate=False
    )
    assert info["widgets_total"] == 1 and info["widgets_visible"] == 0 and info["widgets_hidden"] == ["next"]
    r, c = cam.pixels(np.array([[0.0, -0.06, 0.05]]))[0]
    plain, _, _ = render_image_info(g, obj=_wall(), hand=False, view="front", size=(640, 480), annotate=False)
    assert (
        img[r - 12 : r + 13, c - 12 : c + 13] != plain[r - 12 : r + 13, c - 12 : c + 13]
    ).any()  # marker over the wall
    # without the wall nothing hides it
    _, _, info2 = render_image_info(
        g, obj=False, hand=False, layout=WIDGET, view="front", size=(640, 480), annotate=False
    )
    assert info2["widgets_visible"] == 1 and info2["widgets_hidden"] == []
    # a plate behind the widget (further from the eye) hides nothing
    _, _, info3 = render_image_info(
        g, obj=_wall(-0.03), hand=False, layout=WIDGET, view="front", size=(640, 480), annotate=False
    )
    assert info3["widgets_visible"] == 1


def test_auto_view_turns_to_where_the_widget_shows():
    g = grid_grav()
    _, cam, info = render_image_info(g, obj=_wall(), hand=False, layout=WIDGET, view="auto", size=(480, 360))
    assert info["widgets_visible"] == 1 and cam.name.startswith("auto")
    assert cam.forward @ np.array([0.0, 1.0, 0.0]) < 0.9  # not the front view the wall blocks


def test_render_json_reports_widgets_and_scale(tmp_path, capsys):
    from grav_design.cli import main

    f = grid_grav().save(tmp_path / "g.grav.npz")
    (tmp_path / "lay.json").write_text(json.dumps(WIDGET))
    rc = main(
        [
            "render",
            str(f),
            "--layout",
            str(tmp_path / "lay.json"),
            "--no-object",
            "--no-hand",
            "-o",
            str(tmp_path / "g.png"),
            "--size",
            "400x300",
            "--cost-range",
            "0,120",
            "--json",
        ]
    )
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["widgets_visible"] == 1 and doc["widgets_total"] == 1 and doc["cost_range_deg"] == [0.0, 120.0]
    assert render_info(tmp_path / "g.png")["widgets_total"] == 1


def test_pictures_of_one_comparison_share_one_scale(tmp_path):
    a = grid_grav()
    b = GraV(a.points, a.cost * 0.5, a.finger, a.element, a.joint_angles, metadata=a.metadata)  # max 45 deg
    rng = C.shared_cost_range([a, b])
    assert rng == (0.0, 90.0)
    pa = render(a, obj=False, hand=False, view="front", size=(400, 300), out=tmp_path / "a.png", cost_range_deg=rng)
    pb = render(b, obj=False, hand=False, view="front", size=(400, 300), out=tmp_path / "b.png", cost_range_deg=rng)
    assert render_info(pa)["cost_range_deg"] == render_info(pb)["cost_range_deg"] == [0.0, 90.0]
    # a point of cost 45 in b and the point of cost 45 in a (if any) have one colour; b's
    # highest point (45) is yellow, not the red its own range would make it
    from grav_design.viz import render_image

    img, cam = render_image(b, obj=False, hand=False, view="front", size=(400, 300), cost_range_deg=rng, annotate=False)
    k = int(np.argmax(b.cost))
    r, c = cam.pixels(b.points[k][None])[0]
    assert np.abs(img[r, c].astype(int) - C.cost_colors(np.array([45.0]), 0, 90)[0].astype(int)).max() <= 2
    own, cam2 = render_image(b, obj=False, hand=False, view="front", size=(400, 300), annotate=False)
    assert np.abs(own[r, c].astype(int) - [255, 0, 0]).max() <= 2


def test_every_picture_has_a_key_in_words(tmp_path):
    folder = _write_analysis(tmp_path / "an")
    g = grid_grav()
    scene = build_scene(g, obj=_wall(-0.02), hand=False, analysis=folder, layout=WIDGET)
    labels = [lab for lab, _ in _key_entries(scene, "cost", True)]
    assert labels[0].startswith("GraV points") and "motion boundary (index)" in labels
    assert any(lab.startswith("haptic patch") for lab in labels) and any(lab.startswith("object:") for lab in labels)
    assert "widget hidden behind a surface" in labels
    assert not any("_" in lab for lab in labels)  # never a file name
    assert {layer_label(m) for m in scene.meshes} <= set(labels) | {"motion boundary (whole hand)"}
    img, cam, _ = render_image_info(g, obj=False, hand=False, analysis=folder, view="front", size=(800, 600))
    geo = _frame_geometry((800, 600))
    band = img[cam.viewport[1] + cam.viewport[3] :, :]  # the key band under the scene
    assert band.shape[0] >= geo["key"] and (np.abs(band.astype(int) - BG).max(axis=2) > 60).sum() > 200


def test_cost_histogram_per_finger_beside_the_bar():
    g = grid_grav()  # five fingers, cost rising along x
    img, cam, _ = render_image_info(g, obj=False, hand=False, view="front", size=(1000, 750))
    strip = img[cam.viewport[1] : cam.viewport[1] + cam.viewport[3], cam.viewport[2] :]
    ramp = C.cost_colors(np.linspace(0, 90, 50), 0, 90).astype(int)
    px = strip.reshape(-1, 3).astype(int)
    near = (np.abs(px[:, None, :] - ramp[None]).max(axis=2) <= 3).any(axis=1).reshape(strip.shape[:2])
    cols = np.nonzero(near.sum(axis=0) > 5)[0]
    # the colour bar is one block of columns; the histograms add one block per finger
    blocks = np.count_nonzero(np.diff(cols) > 2) + 1 if len(cols) else 0
    assert blocks >= 1 + 5
    fimg, fcam, _ = render_image_info(g, obj=False, hand=False, view="front", size=(1000, 750), color_by="finger")
    fstrip = fimg[fcam.viewport[1] : fcam.viewport[1] + fcam.viewport[3], fcam.viewport[2] :]
    fpx = fstrip.reshape(-1, 3).astype(int)
    assert not (np.abs(fpx[:, None, :] - ramp[None]).max(axis=2) <= 3).any(axis=1).sum() > 50


def test_compare_renders_on_one_shared_scale(tmp_path, capsys):
    from grav_design.cli import main

    a = grid_grav()
    b = GraV(a.points, a.cost * 0.5, a.finger, a.element, a.joint_angles, metadata=a.metadata)
    fa, fb = a.save(tmp_path / "a.grav.npz"), b.save(tmp_path / "b.grav.npz")
    rc = main(["compare", str(fa), str(fb), "--no-haptics", "--render-dir", str(tmp_path / "pics"), "--json"])
    assert rc == 0, capsys.readouterr().err
    doc = json.loads(capsys.readouterr().out)
    assert [r["file"] for r in doc["renders"]] == [str(tmp_path / "pics" / "a.png"), str(tmp_path / "pics" / "b.png")]
    assert doc["renders"][0]["cost_range_deg"] == doc["renders"][1]["cost_range_deg"] == [0.0, 90.0]
    assert render_info(tmp_path / "pics" / "b.png")["cost_range_deg"] == [0.0, 90.0]
