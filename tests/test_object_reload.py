"""One object-reload policy (issue 13): grav_design.objects.reload, used by the analysis, the
layout, the exporter, the pictures, grasp files and batch jobs."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.analysis.analyze import object_for
from grav_design.errors import GravError
from grav_design.layout.optimize import optimize_layout
from grav_design.layout.synthetic import synthetic_grav
from grav_design.objects import ObjectChanged, ObjectMissing, get_object, object_from_metadata, reload_object
from grav_design.viz.scene import build_scene


@pytest.fixture(scope="module")
def knife():
    return get_object("knife")


def test_free_hand_has_no_object_and_a_builtin_reloads_with_its_hash(knife):
    assert object_from_metadata({}) is None and object_from_metadata({"object": None}) is None
    meta = {"object": {"name": "knife", "source": "builtin:knife", "hash": knife.content_hash, "units": "m"}}
    got = object_from_metadata(meta)
    assert got.content_hash == knife.content_hash and np.array_equal(got.mesh.faces, knife.mesh.faces)


def test_changed_missing_and_sourceless_objects_are_one_sentence(knife, tmp_path):
    with pytest.raises(ObjectChanged) as exc:
        object_from_metadata({"object": {"source": "builtin:knife", "hash": "0" * 16}})
    msg = str(exc.value)
    assert f"has changed since the GraV was simulated (content hash {knife.content_hash} instead of {'0' * 16})" in msg
    assert msg.endswith(".") and "\n" not in msg
    with pytest.raises(ObjectMissing, match=r"cannot reload the GraV's object from '.*gone\.ply'"):
        object_from_metadata({"object": {"source": str(tmp_path / "gone.ply"), "units": "mm"}})
    with pytest.raises(ObjectMissing, match="does not record its object's source"):
        object_from_metadata({"object": {"name": "knife"}})
    assert issubclass(ObjectChanged, GravError) and issubclass(ObjectMissing, GravError)


def test_a_mesh_file_is_reread_in_its_unit_and_an_edit_is_caught(tmp_path):
    import trimesh

    src = tmp_path / "box.ply"
    trimesh.creation.box((50.0, 30.0, 20.0)).export(src)  # millimetres
    first = reload_object(src, units="mm")
    assert np.allclose(first.mesh.extents, [0.05, 0.03, 0.02])
    again = reload_object(src, units="mm", content_hash=first.content_hash)
    assert again.content_hash == first.content_hash
    trimesh.creation.box((50.0, 30.0, 20.5)).export(src)  # edited since
    with pytest.raises(ObjectChanged, match="has changed since the grasp was saved .*pass the original object"):
        reload_object(src, units="mm", content_hash=first.content_hash, since="the grasp was saved")


def test_analysis_uses_the_policy(knife):
    g = synthetic_grav()
    g.metadata["object"] = {"name": "knife", "source": "builtin:knife", "hash": knife.content_hash}
    assert object_for(g).content_hash == knife.content_hash
    g.metadata["object"]["hash"] = "f" * 16
    with pytest.raises(ObjectChanged):
        object_for(g)


def test_layout_refuses_a_changed_object_and_goes_on_without_a_missing_one():
    """Before issue 13 the layout loaded the changed object without checking its hash."""
    spec = [{"name": "a", "fingers": ["index"], "placement": "any"}]
    g = synthetic_grav()
    g.metadata["object"] = {"name": "knife", "source": "builtin:knife", "hash": "0" * 16}
    with pytest.raises(ObjectChanged, match="has changed since the GraV was simulated"):
        optimize_layout(g, spec, max_candidates=100)
    g.metadata["object"] = {"name": "gone", "source": "/nowhere/gone.ply", "hash": "0" * 16}
    lay = optimize_layout(g, spec, max_candidates=100)
    assert len(lay.widgets) == 1 and any("no object mesh is available" in n for n in lay.notes)


def test_pictures_note_why_the_object_is_not_shown():
    g = synthetic_grav()
    g.metadata["object"] = {"name": "knife", "source": "builtin:knife", "hash": "0" * 16}
    scene = build_scene(g)
    assert not [m for m in scene.meshes if m.kind == "object"]
    assert any(n.startswith("object mesh not shown: the object 'builtin:knife' has changed") for n in scene.notes)
    g.metadata["object"] = {"name": "knife"}  # no source: no built-in guessed from the name
    scene = build_scene(g)
    assert not [m for m in scene.meshes if m.kind == "object"]
    assert any("does not record its object's source" in n for n in scene.notes)
