"""Built-in objects: watertight volumes with the documented sizes, frames on the part, face groups."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.objects import (
    BUILTIN_OBJECTS,
    TEMPLATE_NAMES,
    builtin_object,
    get_object,
    list_builtin,
)
from grav_design.objects.builtin import builtin_size_mm

# documented sizes (docs/objects.md), x, y, z in mm
DOCUMENTED_MM = {
    "knife": (310, 16, 48),
    "fork": (190, 25, 3),
    "spoon": (180, 40, 8),
    "spatula": (300, 80, 18),
    "pitcher": (173, 130, 220),
    "mug": (115, 82, 95),
    "screwdriver": (208, 32, 32),
    "power_drill": (240, 76, 215),
    "hammer": (330, 29, 135),
    "cylinder": (40, 40, 120),
    "box": (50, 25, 170),
}


def test_catalogue_is_complete():
    assert set(BUILTIN_OBJECTS) == set(DOCUMENTED_MM)
    for required in (
        "knife",
        "fork",
        "spoon",
        "spatula",
        "pitcher",
        "mug",
        "screwdriver",
        "power_drill",
        "hammer",
        "cylinder",
        "box",
    ):
        assert required in BUILTIN_OBJECTS


@pytest.mark.parametrize("name", BUILTIN_OBJECTS)
def test_builtin_is_watertight_with_documented_extents(name):
    obj = builtin_object(name)
    assert obj.watertight and obj.mesh.is_watertight and obj.mesh.is_winding_consistent
    assert obj.mesh.volume > 0
    np.testing.assert_allclose(obj.size_mm, DOCUMENTED_MM[name], atol=1.0)
    np.testing.assert_allclose(builtin_size_mm(name), DOCUMENTED_MM[name], atol=1e-9)
    assert obj.source == f"builtin:{name}"
    assert obj.units_in == "m"
    # metres inside: every built-in is between 2 cm and 40 cm long
    assert 0.002 < obj.mesh.extents.max() < 0.4


@pytest.mark.parametrize("name", BUILTIN_OBJECTS)
def test_frames_are_orthonormal_and_on_the_part(name):
    obj = builtin_object(name)
    assert obj.frames, name
    hull = obj.mesh.convex_hull
    for frame in obj.frames.values():
        assert np.isclose(np.linalg.norm(frame.axis), 1.0)
        assert np.isclose(np.linalg.norm(frame.approach), 1.0)
        assert abs(frame.axis @ frame.approach) < 1e-9
        r = frame.rotation()
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.isclose(np.linalg.det(r), 1.0)
        assert set(frame.templates) <= set(TEMPLATE_NAMES) and frame.templates
        assert 0.001 <= frame.width_m <= 0.15
        inside = bool(obj.mesh.contains(frame.origin[None])[0])
        if frame.kind == "body" and name in ("mug", "pitcher"):
            # a vessel's body wrap is centred on its (hollow) axis: inside the hull, not the wall
            assert hull.contains(frame.origin[None])[0]
        else:
            assert inside, f"{name}.{frame.name} origin {frame.origin} is not inside the part"


@pytest.mark.parametrize("name", BUILTIN_OBJECTS)
def test_face_groups_partition_the_faces(name):
    obj = builtin_object(name)
    assert obj.face_groups
    allf = np.concatenate(list(obj.face_groups.values()))
    assert len(allf) == len(obj.mesh.faces)
    assert len(np.unique(allf)) == len(obj.mesh.faces)


def test_knife_geometry_and_groups():
    knife = builtin_object("knife")
    assert set(knife.face_groups) == {"handle", "blade"}
    c = knife.mesh.triangles_center
    blade = c[knife.face_group("blade")]
    handle = c[knife.face_group("handle")]
    # blade faces lie ahead of the handle (x >= 0), handle faces behind it
    assert blade[:, 0].min() >= -1e-9 and blade[:, 0].max() == pytest.approx(0.2, abs=1e-3)
    assert handle[:, 0].max() <= 1e-9 and handle[:, 0].min() >= -0.1101
    # blade 2 mm thick, handle 16 mm thick
    assert np.ptp(
        knife.mesh.vertices[knife.mesh.faces[knife.face_group("blade")]].reshape(-1, 3)[:, 1]
    ) == pytest.approx(0.002, abs=1e-6)
    sub = knife.submesh("blade")
    assert len(sub.faces) == len(knife.face_group("blade"))
    h = knife.frames["handle"]
    np.testing.assert_allclose(h.origin, [-0.055, 0, 0])
    np.testing.assert_allclose(h.axis, [1, 0, 0])
    np.testing.assert_allclose(h.approach, [0, -1, 0])
    # fingers (hand +Z) point towards the edge (-Z); palm faces the part
    np.testing.assert_allclose(h.normal, [0, 0, -1])
    assert h.width_m == pytest.approx(0.016)
    assert "blade_pinch" in knife.frames
    with pytest.raises(GravError, match="no face group 'tip'.*handle"):
        knife.face_group("tip")
    with pytest.raises(GravError, match="no grasp frame 'x'"):
        knife.frame("x")
    assert knife.frame().name == "handle"


def test_parametric_cylinder_and_box_volumes():
    cyl = builtin_object("cylinder", radius_mm=20, height_mm=100)
    # 128-gon prism: area = n/2 r^2 sin(2 pi / n)
    n = 128
    expected = 0.5 * n * 0.02**2 * np.sin(2 * np.pi / n) * 0.1
    assert cyl.mesh.volume == pytest.approx(expected, rel=1e-9)
    assert cyl.frames["body"].width_m == pytest.approx(0.04)
    assert "medium_wrap" in cyl.frames["body"].templates
    np.testing.assert_allclose(cyl.size_mm, [40, 40, 100], atol=0.01)
    assert cyl.source == "builtin:cylinder:height_mm=100,radius_mm=20"
    box = builtin_object("box", x_mm=30, y_mm=200, z_mm=60)
    assert box.mesh.volume == pytest.approx(0.03 * 0.2 * 0.06, rel=1e-12)
    f = box.frames["body"]
    np.testing.assert_allclose(f.axis, [0, 1, 0])  # longest edge
    np.testing.assert_allclose(np.abs(f.approach), [1, 0, 0])  # thinnest side
    assert f.width_m == pytest.approx(0.03)
    assert set(box.face_groups) == {"top", "bottom", "side"}
    assert len(box.face_groups["top"]) == 2


def test_parameter_errors_are_sentences():
    with pytest.raises(GravError, match="radius_mm must be between"):
        builtin_object("cylinder", radius_mm=0)
    with pytest.raises(GravError, match="height_mm must be a number of millimetres"):
        builtin_object("cylinder", height_mm=[1, 2])
    with pytest.raises(GravError, match="has no parameter 'radius_mm'"):
        builtin_object("knife", radius_mm=3)
    with pytest.raises(GravError, match="unknown built-in object 'sword'; built-ins are: knife"):
        builtin_object("sword")


def test_get_object_names_paths_and_unknown():
    assert get_object("knife").name == "knife"
    assert get_object("builtin:mug").name == "mug"
    assert get_object("drill").name == "power_drill"
    c = get_object("cylinder:radius_mm=15,height_mm=80")
    np.testing.assert_allclose(c.size_mm, [30, 30, 80], atol=0.01)
    # the source string reads back into the same geometry
    assert get_object(c.source).content_hash == c.content_hash
    with pytest.raises(GravError) as err:
        get_object("kniff")
    msg = str(err.value)
    assert "unknown object 'kniff'" in msg and "knife" in msg and "power_drill" in msg
    assert msg.count(".") >= 1 and "\n" not in msg
    with pytest.raises(GravError, match="key=value"):
        get_object("cylinder:radius_mm")
    with pytest.raises(GravError, match="units must be one of"):
        get_object("knife", units="inch")


def test_copies_are_independent_and_hash_stable():
    a = builtin_object("hammer")
    b = builtin_object("hammer")
    assert a.content_hash == b.content_hash
    a.mesh.apply_translation([1, 0, 0])
    assert np.allclose(b.mesh.bounds[0, 0], 0.0, atol=1e-9)
    assert builtin_object("hammer").content_hash == b.content_hash
    assert builtin_object("mug").content_hash != b.content_hash


def test_list_builtin_rows():
    rows = list_builtin()
    assert [r["name"] for r in rows] == list(BUILTIN_OBJECTS)
    for r in rows:
        assert set(r) >= {"name", "description", "size_mm", "frames", "watertight"}
        assert r["watertight"] is True and r["frames"]
        np.testing.assert_allclose(r["size_mm"], DOCUMENTED_MM[r["name"]], atol=1.0)


def test_frame_conventions_of_tools():
    # handles: the index side points towards the working end
    assert builtin_object("hammer").frames["handle"].axis[0] == pytest.approx(1.0)
    assert builtin_object("screwdriver").frames["handle"].axis[0] == pytest.approx(1.0)
    drill = builtin_object("power_drill")
    g = drill.frames["handle"]
    assert g.axis[2] > 0.9  # little finger at the battery, index at the trigger
    assert g.normal[0] > 0.5  # fingers wrap forwards around the grip
    for vessel in ("mug", "pitcher"):
        h = builtin_object(vessel).frames["handle"]
        np.testing.assert_allclose(h.axis, [0, 0, 1])
        np.testing.assert_allclose(h.approach, [1, 0, 0])  # palm outside the handle
