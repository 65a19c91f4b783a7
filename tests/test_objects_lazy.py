"""GraspObject keeps plain vertex/face arrays and builds its trimesh.Trimesh on first ``.mesh``."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.objects import GraspObject, builtin_object, get_object


def test_bounds_size_and_summary_need_no_trimesh_and_match_it():
    knife = builtin_object("knife")
    assert not knife.mesh_built
    bounds, size, rep = knife.bounds, knife.size_mm, repr(knife)
    assert not knife.mesh_built  # none of these built the Trimesh
    mesh = knife.mesh
    assert knife.mesh_built and knife.mesh is mesh  # built once
    assert np.array_equal(bounds, np.asarray(mesh.bounds)) and np.array_equal(size, np.asarray(mesh.extents) * 1000.0)
    assert rep == "GraspObject('knife', 310×16×48 mm, 496 faces, frames=['handle', 'blade_pinch'])"
    assert np.array_equal(mesh.vertices, knife.vertices) and np.array_equal(mesh.faces, knife.faces)
    assert mesh.is_watertight and knife.summary()["volume_cm3"] == pytest.approx(46.809, abs=1e-3)


def test_bounds_count_only_the_vertices_the_faces_use():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [5, 5, 5]], dtype=float) * 0.01
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    obj = GraspObject("tet", vertices=v, faces=f, content_hash="x", watertight=True, source="test")
    assert np.array_equal(obj.bounds, [[0, 0, 0], [0.01, 0.01, 0.01]])
    assert np.array_equal(obj.bounds, obj.mesh.bounds)  # trimesh agrees once built


def test_the_arrays_are_read_only_and_mesh_edits_show_everywhere():
    a = builtin_object("hammer")
    with pytest.raises(ValueError):
        a.vertices[0, 0] = 1.0
    before = a.bounds.copy()
    a.mesh.apply_translation([1.0, 0.0, 0.0])  # the Trimesh is the geometry once built
    assert np.allclose(a.bounds, before + [[1, 0, 0], [1, 0, 0]])
    assert np.allclose(a.vertices, a.mesh.vertices)
    b = builtin_object("hammer")  # another copy is untouched
    assert np.array_equal(b.bounds, before)


def test_an_object_from_a_trimesh_still_works_as_before():
    import trimesh

    box = trimesh.creation.box(extents=(0.04, 0.03, 0.02))
    obj = GraspObject("box", box, {}, "h", True, "test")
    assert obj.mesh is box and obj.mesh_built
    assert np.array_equal(obj.faces, box.faces) and obj.size_mm == pytest.approx([40, 30, 20])


def test_an_object_needs_one_geometry():
    with pytest.raises(GravError, match="needs a mesh, or its vertices and faces"):
        GraspObject("none")
    with pytest.raises(GravError, match="not both"):
        GraspObject("both", builtin_object("box").mesh, vertices=np.zeros((3, 3)), faces=np.zeros((1, 3)))


def test_a_loaded_file_keeps_its_cleaned_trimesh(tmp_path):
    path = tmp_path / "k.stl"
    builtin_object("knife").mesh.export(path)
    obj = get_object(str(path))
    assert obj.mesh_built and len(obj.faces) == 496  # STL is float32: the hash differs from the built-in's
    assert obj.size_mm == pytest.approx(builtin_object("knife").size_mm, abs=1e-3)


def test_getting_a_builtin_and_its_bounds_imports_no_trimesh(tmp_path):
    code = (
        "import sys\n"
        "from grav_design.objects import get_object\n"
        "k = get_object('knife'); k.bounds\n"
        "print('trimesh' in sys.modules, 'manifold3d' in sys.modules, k.content_hash)\n"
    )
    env = dict(os.environ, GRAV_DESIGN_CACHE=str(tmp_path / "c"))
    runs = [
        subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        for _ in (1, 2)
    ]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr + runs[1].stderr
    cold, warm = (r.stdout.split() for r in runs)
    assert cold[:2] == ["True", "True"] and warm[:2] == ["False", "False"] and cold[2] == warm[2]


def test_loading_a_mesh_file_again_imports_no_trimesh(tmp_path):
    path = tmp_path / "knife.ply"
    mesh = builtin_object("knife").mesh.copy()
    mesh.apply_scale(1000.0)
    mesh.export(path)
    code = (
        "import sys\n"
        "from grav_design.objects import get_object\n"
        f"k = get_object({str(path)!r}, units='mm'); k.bounds\n"
        "print('trimesh' in sys.modules, k.content_hash, sorted(k.frames))\n"
    )
    env = dict(os.environ, GRAV_DESIGN_CACHE=str(tmp_path / "c"))
    runs = [
        subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        for _ in (1, 2)
    ]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr + runs[1].stderr
    cold, warm = (r.stdout.split(" ", 1) for r in runs)
    assert cold[0] == "True" and warm[0] == "False" and cold[1] == warm[1]
