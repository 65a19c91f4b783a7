"""load_object: format round trips, scene merge, cleaning, units rule, refusals as one sentence."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from grav_design.cli import main
from grav_design.errors import GravError
from grav_design.objects import get_object, load_object, mesh_hash
from grav_design.objects.loader import clean_mesh, guess_unit

FORMATS = ("obj", "stl", "ply", "glb", "gltf", "off")
BOX_M = (0.04, 0.06, 0.1)


def _write(mesh_or_scene, path):
    data = mesh_or_scene.export(file_type=path.suffix[1:])
    if isinstance(data, dict):  # gltf: the json plus its buffers
        for name, blob in data.items():
            (path.parent / name).write_bytes(blob)
        if path.name != "model.gltf":
            (path.parent / "model.gltf").rename(path)
    else:
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_each_format(tmp_path, fmt):
    box = trimesh.creation.box(extents=BOX_M)
    box.apply_translation([0.01, -0.02, 0.03])
    path = _write(box, tmp_path / f"box.{fmt}")
    obj = load_object(path)
    assert obj.watertight
    assert obj.mesh.volume == pytest.approx(np.prod(BOX_M), rel=1e-6)
    np.testing.assert_allclose(obj.mesh.extents, BOX_M, atol=1e-7)
    np.testing.assert_allclose(obj.mesh.bounds.mean(axis=0), [0.01, -0.02, 0.03], atol=1e-7)
    assert len(obj.mesh.vertices) == 8 and len(obj.mesh.faces) == 12  # duplicates merged
    assert obj.units_in == "m" and obj.name == "box"
    assert obj.source.endswith(f"box.{fmt}")
    assert obj.frames  # automatic frames for a file
    assert obj.content_hash == mesh_hash(obj.mesh)


def test_scene_is_merged_with_node_transforms(tmp_path):
    a = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    b = trimesh.creation.icosphere(subdivisions=2, radius=0.015)
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a", transform=trimesh.transformations.translation_matrix([0.1, 0, 0]))
    scene.add_geometry(b, node_name="b")
    path = _write(scene, tmp_path / "two.glb")
    obj = load_object(path)
    assert obj.mesh.volume == pytest.approx(a.volume + b.volume, rel=1e-6)
    assert obj.mesh.bounds[1, 0] == pytest.approx(0.11, abs=1e-6)
    assert obj.watertight  # two closed bodies
    # every scene node becomes a face group
    assert {k: len(v) for k, v in obj.face_groups.items()} == {"a": 12, "b": len(b.faces)}
    centres = obj.mesh.triangles_center
    assert np.all(centres[obj.face_group("a")][:, 0] > 0.08)
    assert np.all(np.abs(centres[obj.face_group("b")][:, 0]) < 0.02)


def test_duplicate_vertices_merged_and_winding_fixed(tmp_path):
    box = trimesh.creation.box(extents=BOX_M)
    soup = box.vertices[box.faces].reshape(-1, 3)  # 36 unshared vertices
    faces = np.arange(36).reshape(-1, 3)
    faces[::2] = faces[::2, ::-1]  # every other face wound backwards
    raw = trimesh.Trimesh(soup, faces, process=False)
    merged = raw.copy()
    merged.merge_vertices()
    assert not merged.is_winding_consistent
    path = tmp_path / "soup.ply"
    path.write_bytes(raw.export(file_type="ply"))
    obj = load_object(path)
    assert len(obj.mesh.vertices) == 8
    assert obj.mesh.is_winding_consistent and obj.watertight
    assert obj.mesh.volume == pytest.approx(np.prod(BOX_M), rel=1e-6)  # PLY stores float32


def test_open_mesh_loads_and_reports_not_watertight(tmp_path):
    box = trimesh.creation.box(extents=BOX_M)
    box.update_faces(np.arange(len(box.faces)) != 0)
    path = tmp_path / "open.stl"
    path.write_bytes(box.export(file_type="stl"))
    obj = load_object(path)
    assert not obj.watertight
    assert obj.summary()["volume_cm3"] is None


def test_units_detection_sentence(tmp_path):
    box = trimesh.creation.box(extents=(180.0, 30.0, 20.0))  # a knife in millimetres
    path = tmp_path / "knife_mm.stl"
    path.write_bytes(box.export(file_type="stl"))
    with pytest.raises(GravError) as err:
        load_object(path)
    msg = str(err.value)
    assert str(path) in msg and "180 units across" in msg and "millimetres" in msg and "units='mm'" in msg
    obj = load_object(path, units="mm")
    np.testing.assert_allclose(obj.mesh.extents, [0.18, 0.03, 0.02], atol=1e-9)
    assert obj.units_in == "mm"
    obj_cm = load_object(path, units="CM")
    np.testing.assert_allclose(obj_cm.mesh.extents, [1.8, 0.3, 0.2], atol=1e-9)
    # 25 units: 25 mm would be tiny, 25 cm is a typical tool
    small = tmp_path / "cm.obj"
    small.write_text(trimesh.creation.box(extents=(25.0, 5.0, 4.0)).export(file_type="obj"))
    with pytest.raises(GravError, match="looks like centimetres; pass units='cm'"):
        load_object(small)
    tiny = tmp_path / "tiny.ply"
    tiny.write_bytes(trimesh.creation.box(extents=(0.004, 0.002, 0.001)).export(file_type="ply"))
    with pytest.raises(GravError, match="smaller than 5 mm"):
        load_object(tiny)
    assert load_object(tiny, units="m").mesh.extents.max() == pytest.approx(0.004)
    with pytest.raises(GravError, match="units must be one of mm, cm, m"):
        load_object(path, units="inch")


def test_guess_unit():
    assert guess_unit(180.0) == "mm"
    assert guess_unit(25.0) == "cm"
    assert guess_unit(1500.0) == "mm"
    assert guess_unit(5e6) is None


BAD_FILES = {
    # name: (bytes, expected words)
    "mesh.txt": (b"hello", "unsupported mesh format '.txt'"),
    "empty.stl": (b"", "is empty"),
    "garbage.ply": (
        b"ply\nformat binary_little_endian 1.0\nelement vertex 99\nproperty float x\nend_header\n\x00\x01",
        "truncated or corrupt: its header declares 99 vertices",
    ),
    "garbage.glb": (b"not a glb file at all", "could not read .* as GLB"),
    "cloud.obj": (b"v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\n", "no (triangles|faces)"),
    "degen.obj": (b"v 0 0 0\nv 0.1 0 0\nv 0.2 0 0\nv 0.05 0 0\nf 1 2 3\nf 1 2 4\n", "degenerate|zero"),
    "nan.ply": (
        b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
        b"element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n0.1 0 0\n0 0.1 0\n"
        b"nan 0 0.1\n3 0 1 2\n3 0 1 3\n",
        "NaN",
    ),
    "comments.obj": (b"# an exported file with nothing in it\n", "no triangles"),
    "flat.off": (b"OFF\n4 2 0\n0 0 0\n0.1 0 0\n0.1 0.1 0\n0 0.1 0\n3 0 1 2\n3 0 2 3\n", "flat"),
}


@pytest.mark.parametrize("name", list(BAD_FILES) + ["missing.ply", "folder.obj"])
def test_refusals_are_one_sentence_naming_the_file(tmp_path, name):
    path = tmp_path / name
    if name == "folder.obj":
        path.mkdir()
        words = "is a folder"
    elif name == "missing.ply":
        words = "not found"
    else:
        data, words = BAD_FILES[name]
        path.write_bytes(data)
    with pytest.raises(GravError, match=words) as err:
        load_object(path)
    msg = str(err.value)
    assert str(path) in msg, msg
    assert msg.endswith(".") and "\n" not in msg and "Traceback" not in msg


def test_clean_mesh_refusals():
    with pytest.raises(GravError, match="NaN"):
        clean_mesh(np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], float), np.array([[0, 1, 2]]), "x.ply")
    with pytest.raises(GravError, match="no faces"):
        clean_mesh(np.zeros((3, 3)), np.zeros((0, 3), int), "x.ply")
    with pytest.raises(GravError, match="do not exist"):
        clean_mesh(np.eye(3), np.array([[0, 1, 5]]), "x.ply")


def test_content_hash_depends_on_geometry_only(tmp_path):
    box = trimesh.creation.box(extents=BOX_M)
    a = load_object(_write(box, tmp_path / "a.stl"))
    b = load_object(_write(box, tmp_path / "b.stl"))
    assert a.content_hash == b.content_hash and len(a.content_hash) == 16
    box.apply_translation([0.001, 0, 0])
    c = load_object(_write(box, tmp_path / "c.stl"))
    assert c.content_hash != a.content_hash


def test_get_object_with_paths(tmp_path):
    box = trimesh.creation.box(extents=(50.0, 60.0, 100.0))
    path = _write(box, tmp_path / "boxmm.obj")
    obj = get_object(str(path), units="mm")
    np.testing.assert_allclose(obj.mesh.extents, [0.05, 0.06, 0.1], atol=1e-9)
    with pytest.raises(GravError, match="not found"):
        get_object(str(tmp_path / "missing.stl"))


def test_cli_show_file_and_errors(tmp_path, capsys):
    box = trimesh.creation.box(extents=(180.0, 30.0, 20.0))
    path = _write(box, tmp_path / "k.stl")
    assert main(["objects", "show", str(path)]) == 2
    err = capsys.readouterr().err
    assert "looks like millimetres" in err and "Traceback" not in err and str(path) in err
    assert main(["objects", "show", str(path), "--units", "mm", "--json"]) == 0
    import json

    info = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(sorted(info["size_mm"]), [20, 30, 180], atol=1e-6)
    assert info["units_in"] == "mm" and info["watertight"] is True and info["faces"] == 12
    assert main(["objects", "show", str(tmp_path / "gone.ply")]) == 2
    err = capsys.readouterr().err
    assert "object file not found" in err and "gone.ply" in err
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"xx")
    assert main(["objects", "show", str(bad)]) == 2
    assert "bad.glb" in capsys.readouterr().err
    assert main(["objects", "show", "kniff"]) == 2
    assert "unknown object 'kniff'" in capsys.readouterr().err
