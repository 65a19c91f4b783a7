"""GraspFrame validation and algebra; auto_frames on shapes whose answer is known."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from grav_design.cli import main
from grav_design.errors import GravError
from grav_design.objects import GraspFrame, auto_frames, builtin_object, templates_for_width


def _frame(**kw):
    base = dict(
        name="f",
        kind="handle",
        origin=(0, 0, 0),
        axis=(2, 0, 0),
        approach=(0.3, -1, 0),
        width_m=0.02,
        templates=("medium_wrap",),
    )
    base.update(kw)
    return GraspFrame(**base)


def test_frame_normalises_and_orthogonalises():
    f = _frame()
    np.testing.assert_allclose(f.axis, [1, 0, 0])
    np.testing.assert_allclose(f.approach, [0, -1, 0])  # component along the axis removed
    np.testing.assert_allclose(f.normal, [0, 0, -1])
    m = f.matrix()
    np.testing.assert_allclose(m[:3, :3], np.column_stack([[1, 0, 0], [0, -1, 0], [0, 0, -1]]))
    with pytest.raises(ValueError):
        f.origin[0] = 1.0  # read-only arrays


@pytest.mark.parametrize(
    "kw, words",
    [
        (dict(kind="blade"), "has kind 'blade'"),
        (dict(axis=(0, 0, 0)), "zero vector"),
        (dict(approach=(1, 0, 0)), "parallel to its axis"),
        (dict(width_m=0.0), "width_m must be a positive"),
        (dict(origin=(0, np.nan, 0)), "origin must be 3 finite"),
        (dict(templates=("power_sphere_x",)), "unknown template 'power_sphere_x'"),
    ],
)
def test_frame_refuses_bad_values(kw, words):
    with pytest.raises(GravError, match=words):
        _frame(**kw)


def test_frame_dict_round_trip_and_transform():
    f = _frame(origin=(0.01, 0.02, 0.03), description="d")
    d = f.to_dict()
    assert d["origin_mm"] == [10.0, 20.0, 30.0] and d["width_mm"] == 20.0
    g = GraspFrame.from_dict(json.loads(json.dumps(d)))
    np.testing.assert_allclose(g.origin, f.origin)
    np.testing.assert_allclose(g.rotation(), f.rotation())
    assert g.templates == f.templates and g.description == "d"
    with pytest.raises(GravError, match="missing the key 'kind'"):
        GraspFrame.from_dict(
            {"name": "x", "origin_mm": [0, 0, 0], "axis": [1, 0, 0], "approach": [0, 1, 0], "width_mm": 3}
        )
    # rotate 90 degrees about Z and shift
    t = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])
    t[:3, 3] = [1, 2, 3]
    h = f.transformed(t)
    np.testing.assert_allclose(h.origin, [1 - 0.02, 2 + 0.01, 3.03])
    np.testing.assert_allclose(h.axis, [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(h.approach, [1, 0, 0], atol=1e-12)
    assert h.width_m == pytest.approx(0.02)


def test_templates_for_width():
    assert templates_for_width(0.005, "stem")[0] == "writing_tripod"
    assert templates_for_width(0.02, "handle")[0] == "small_diameter"
    assert templates_for_width(0.04, "handle")[0] == "medium_wrap"
    assert templates_for_width(0.08, "body") == ("large_diameter",)
    assert "tip_pinch" in templates_for_width(0.003, "tip")


def test_auto_frames_on_a_rod():
    rod = trimesh.creation.cylinder(radius=0.015, height=0.2, sections=64)
    frames = {f.name: f for f in auto_frames(rod)}
    h = frames["handle"]
    assert abs(h.axis[2]) > 0.999  # along the rod
    assert h.width_m == pytest.approx(0.030, abs=0.001)
    assert np.linalg.norm(h.origin[:2]) < 0.001  # on the centre line
    assert abs(h.origin[2]) < 0.01  # middle of the rod
    assert "small_diameter" in h.templates or "medium_wrap" in h.templates
    b = frames["body"]
    assert b.width_m == pytest.approx(0.030, abs=0.001)


def test_auto_frames_on_a_hammer_like_t():
    handle = trimesh.creation.box(extents=(0.25, 0.025, 0.03))
    handle.apply_translation([0.125, 0, 0])
    head = trimesh.creation.box(extents=(0.03, 0.025, 0.12))
    head.apply_translation([0.265, 0, 0])
    mesh = trimesh.util.concatenate([handle, head])
    frames = {f.name: f for f in auto_frames(mesh)}
    h = frames["handle"]
    assert h.axis[0] > 0.99  # index side towards the head
    assert 0.0 < h.origin[0] < 0.25  # on the handle, not the head
    assert h.width_m == pytest.approx(0.025, abs=0.002)  # thinner side of the 25 x 30 handle
    assert abs(h.approach[1]) > 0.99
    assert "handle" in h.description and "mm" in h.description
    t = frames["tip"]
    assert t.origin[0] < 0.02  # the thin end is the butt, not the head
    assert t.axis[0] < -0.99  # pointing out of the thin end


def test_auto_frames_on_a_pen_is_a_stem():
    pen = trimesh.creation.cylinder(radius=0.004, height=0.14, sections=32)
    names = {f.name: f for f in auto_frames(pen)}
    assert "stem" in names and "handle" not in names
    assert names["stem"].templates[0] == "writing_tripod"
    assert names["stem"].width_m == pytest.approx(0.008, abs=0.0005)


def test_auto_frames_of_a_builtin_knife_match_its_handle():
    knife = builtin_object("knife")
    frames = {f.name: f for f in auto_frames(knife.mesh)}
    h = frames["handle"]
    assert -0.11 < h.origin[0] < 0.0  # on the handle
    assert h.axis[0] > 0.99  # towards the blade
    assert h.width_m == pytest.approx(0.016, abs=0.001)


def test_cli_objects_list(capsys):
    assert main(["objects", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    knife = next(r for r in rows if r["name"] == "knife")
    assert set(knife) >= {"name", "description", "size_mm", "frames", "watertight"}
    assert knife["frames"] == ["handle", "blade_pinch"] and knife["watertight"] is True
    np.testing.assert_allclose(knife["size_mm"], [310, 16, 48], atol=1)
    assert main(["objects", "list"]) == 0
    out = capsys.readouterr().out
    assert "power_drill" in out and "knife" in out


def test_cli_objects_show_builtin(capsys):
    assert main(["objects", "show", "knife", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["hash"] == builtin_object("knife").content_hash
    assert info["face_groups"]["blade"] > 0 and info["watertight"] is True
    assert [f["name"] for f in info["frames"]] == ["handle", "blade_pinch"]
    np.testing.assert_allclose(info["frames"][0]["origin_mm"], [-55, 0, 0])
    assert main(["objects", "show", "mug"]) == 0
    out = capsys.readouterr().out
    assert "watertight" in out and "handle" in out and "rim" in out
