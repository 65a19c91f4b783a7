"""The cache's result entries (grav_design/cache.py kinds objects/, grasps/, checks/, palms/):
a cached result equals the computed one exactly, a changed input misses, a bad entry is
ignored with one notice, and the warm ``grav-design simulate`` does not import trimesh."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from grav_design import cache
from grav_design.grasp import auto, cached
from grav_design.grasp.core import penetration_error
from grav_design.hand import get_hand
from grav_design.objects import BUILTIN_OBJECTS, builtin, builtin_object


@pytest.fixture()
def fresh_cache(tmp_path, monkeypatch):
    """A cache folder of this test only; the in-process memo of built objects emptied."""
    monkeypatch.setenv(cache.ENV, str(tmp_path / "c"))
    builtin._build.cache_clear()
    yield tmp_path / "c"
    builtin._build.cache_clear()


def _entries(root, kind):
    return sorted((root / kind).glob("*.npz"))


def _same_object(a, b) -> None:
    assert np.array_equal(a.vertices, b.vertices) and a.vertices.dtype == b.vertices.dtype == np.float64
    assert np.array_equal(a.faces, b.faces) and a.faces.dtype == b.faces.dtype == np.int64
    assert a.content_hash == b.content_hash and a.watertight == b.watertight
    assert (a.name, a.source, a.units_in, a.description, a.params) == (
        b.name,
        b.source,
        b.units_in,
        b.description,
        b.params,
    )
    assert list(a.face_groups) == list(b.face_groups)
    for g in a.face_groups:
        assert np.array_equal(a.face_groups[g], b.face_groups[g]) and a.face_groups[g].dtype == np.int64
    assert list(a.frames) == list(b.frames)
    for name, fa in a.frames.items():
        fb = b.frames[name]
        for attr in ("origin", "axis", "approach"):
            assert np.array_equal(getattr(fa, attr), getattr(fb, attr)), (name, attr)  # bit for bit
        assert (fa.kind, fa.width_m, fa.templates, fa.description) == (
            fb.kind,
            fb.width_m,
            fb.templates,
            fb.description,
        )


def _no_build(*_a, **_k):
    raise AssertionError("the object was built although its cache entry is warm")


@pytest.mark.parametrize("name", BUILTIN_OBJECTS)
def test_a_cached_builtin_equals_a_freshly_built_one(fresh_cache, monkeypatch, name):
    cold = builtin_object(name)  # built with manifold3d + trimesh, entry written
    assert len(_entries(fresh_cache, "objects")) == 1
    builtin._build.cache_clear()
    monkeypatch.setattr(builtin, "_construct", _no_build)
    warm = builtin_object(name)  # from the disk entry
    assert not warm.mesh_built
    _same_object(warm, cold)
    assert builtin.builtin_size_mm(name) == tuple(builtin._BUILDERS[name]()["size_mm"])
    # the lazily built Trimesh is the built one: same arrays, watertight, same volume
    fresh = builtin._BUILDERS[name]()["mesh"]
    assert np.array_equal(warm.mesh.vertices, fresh.vertices) and np.array_equal(warm.mesh.faces, fresh.faces)
    assert warm.mesh.is_watertight and warm.mesh.volume == pytest.approx(fresh.volume, rel=1e-12)
    assert warm.summary() == cold.summary()


def test_a_parametric_builtin_is_keyed_by_its_parameters(fresh_cache, monkeypatch):
    a = builtin_object("cylinder", radius_mm=15, height_mm=80)
    b = builtin_object("cylinder", radius_mm=16, height_mm=80)
    assert len(_entries(fresh_cache, "objects")) == 2 and a.content_hash != b.content_hash
    builtin._build.cache_clear()
    monkeypatch.setattr(builtin, "_construct", _no_build)
    again = builtin_object("cylinder", radius_mm=15, height_mm=80)
    _same_object(again, a)
    assert again.source == "builtin:cylinder:height_mm=80,radius_mm=15" and again.size_mm[0] == pytest.approx(30.0)


def test_another_code_version_misses(fresh_cache, monkeypatch):
    builtin_object("knife")
    builtin._build.cache_clear()
    calls = []
    real = builtin._construct
    monkeypatch.setattr(builtin, "_construct", lambda *a: calls.append(a) or real(*a))
    monkeypatch.setattr(builtin._STORE, "_code", lambda: "another-version")
    builtin_object("knife")
    assert len(calls) == 1 and len(_entries(fresh_cache, "objects")) == 2


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign", "edited"])
def test_a_bad_object_entry_is_ignored_rebuilt_and_said(fresh_cache, capsys, damage):
    good = builtin_object("knife")
    (entry,) = _entries(fresh_cache, "objects")
    if damage == "truncate":
        entry.write_bytes(entry.read_bytes()[:300])
    elif damage == "garbage":
        entry.write_bytes(b"PK\x03\x04 not really a zip")
    elif damage == "foreign":  # a valid entry of another object under the knife's name
        builtin_object("mug")
        (other,) = [e for e in _entries(fresh_cache, "objects") if e != entry]
        entry.write_bytes(other.read_bytes())
    else:  # right key, but the vertices no longer match the stored content hash
        with np.load(entry) as z:
            members = {k: np.array(z[k]) for k in z.files}
        members["a_vertices"] = members["a_vertices"] + 1e-3
        np.savez(entry, **members)
    builtin._build.cache_clear()
    capsys.readouterr()
    again = builtin_object("knife")
    err = capsys.readouterr().err
    assert err.startswith("notice: ignoring the unreadable cache entry objects/") and err.count("\n") == 1
    _same_object(again, good)
    builtin._build.cache_clear()
    builtin_object("knife")  # the rebuilt entry is good
    assert capsys.readouterr().err == ""


def test_the_disabled_cache_writes_no_object(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.ENV, "off")
    builtin._build.cache_clear()
    try:
        knife = builtin_object("knife")
    finally:
        builtin._build.cache_clear()
    assert knife.content_hash and not any(tmp_path.iterdir())


# --- template grasps ------------------------------------------------------------------------------
def _same_grasp(a, b) -> None:
    assert np.array_equal(a.wrist_pose, b.wrist_pose) and np.array_equal(a.angles, b.angles)
    assert a.roles == b.roles and a.template == b.template
    assert a.contacts == b.contacts and a.palm_contact == b.palm_contact
    assert a.placement == b.placement and a.notes == b.notes and a.fit_residual_mm == b.fit_residual_mm
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())  # every key, same order


class _Counter:
    def __init__(self, real):
        self.real, self.calls = real, 0

    def __call__(self, *a, **k):
        self.calls += 1
        return self.real(*a, **k)


def test_a_cached_template_grasp_equals_the_computed_one(fresh_cache, monkeypatch):
    hand, knife = get_hand(), builtin_object("knife")
    count = _Counter(auto._grasp_from_template)
    monkeypatch.setattr(auto, "_grasp_from_template", count)
    cold = auto.grasp_from_template(hand, knife, "index_finger_extension", allow_invalid=True)
    assert count.calls == 1 and len(_entries(fresh_cache, "grasps")) == 1
    warm = auto.grasp_from_template(hand, knife, "index_finger_extension", allow_invalid=True)
    assert count.calls == 1 and warm is not cold and warm.object is knife and warm.hand is hand
    _same_grasp(warm, cold)
    monkeypatch.setenv(cache.ENV, "off")  # the plain computation gives the same grasp
    _same_grasp(auto.grasp_from_template(hand, knife, "index_finger_extension", allow_invalid=True), warm)
    assert count.calls == 2


def test_a_changed_hand_option_template_or_object_misses(fresh_cache, monkeypatch):
    hand, knife = get_hand(), builtin_object("knife")
    count = _Counter(auto._grasp_from_template)
    monkeypatch.setattr(auto, "_grasp_from_template", count)
    base = auto.grasp_from_template(hand, knife, "medium_wrap", allow_invalid=True)
    auto.grasp_from_template(hand, knife, "medium_wrap", allow_invalid=True)
    assert count.calls == 1
    auto.grasp_from_template(get_hand("adult-male-95"), knife, "medium_wrap", allow_invalid=True)  # another hand
    assert count.calls == 2
    auto.grasp_from_template(hand, knife, "medium_wrap", clearance_m=0.002, allow_invalid=True)  # another option
    assert count.calls == 3
    auto.grasp_from_template(hand, knife, "medium_wrap", roles={"thumb": "grasping"}, allow_invalid=True)
    assert count.calls == 4
    auto.grasp_from_template(hand, knife, "index_finger_extension", allow_invalid=True)  # another template
    assert count.calls == 5
    moved = builtin_object("knife")
    moved.mesh.apply_translation([0.0, 0.0, 0.001])  # another object geometry, same name and hash field
    g = auto.grasp_from_template(hand, moved, "medium_wrap", allow_invalid=True)
    assert count.calls == 6 and not np.array_equal(g.wrist_pose, base.wrist_pose)
    assert len(_entries(fresh_cache, "grasps")) == 6


def test_a_bad_grasp_entry_is_recomputed_with_one_notice(fresh_cache, capsys):
    hand, knife = get_hand(), builtin_object("knife")
    good = auto.grasp_from_template(hand, knife, "medium_wrap", allow_invalid=True)
    (entry,) = _entries(fresh_cache, "grasps")
    with np.load(entry) as z:
        members = {k: np.array(z[k]) for k in z.files}
    doc = json.loads(str(members["doc"]))
    doc["contacts"] = ["not", "a", "dict"]
    members["doc"] = np.array(json.dumps(doc))
    np.savez(entry, **members)
    capsys.readouterr()
    again = auto.grasp_from_template(hand, knife, "medium_wrap", allow_invalid=True)
    err = capsys.readouterr().err
    assert err.startswith("notice: ignoring the unreadable cache entry grasps/") and err.count("\n") == 1
    _same_grasp(again, good)


def test_a_grasp_template_object_is_not_cached(fresh_cache):
    from grav_design.grasp import get_template

    auto.grasp_from_template(get_hand(), builtin_object("knife"), get_template("medium_wrap"), allow_invalid=True)
    assert not _entries(fresh_cache, "grasps")


def test_the_penetration_check_from_the_cache_is_the_computed_one(fresh_cache, monkeypatch):
    hand, knife = get_hand(), builtin_object("knife")
    g = auto.grasp_from_template(hand, knife, "medium_wrap", allow_invalid=True)
    deep = np.array(g.wrist_pose)
    deep[:3, 3] -= 0.01 * deep[:3, 1]  # 10 mm towards the palm: the hand penetrates
    cases = [(g.wrist_pose, 0.0005), (deep, 0.0005), (deep, 0.05)]
    expected = [penetration_error(hand, knife, p, g.angles, tol_m=t, hint="h") for p, t in cases]
    assert expected[0] is None and "penetrates the object 'knife'" in expected[1] and expected[2] is None
    got = [cached.penetration_error_cached(hand, knife, p, g.angles, t, "h") for p, t in cases]
    assert got == expected and len(_entries(fresh_cache, "checks")) == 3

    def boom(*_a, **_k):
        raise AssertionError("recomputed although cached")

    import grav_design.grasp.core as gcore

    monkeypatch.setattr(gcore, "penetration_error", boom)
    assert [cached.penetration_error_cached(hand, knife, p, g.angles, t, "h") for p, t in cases] == expected


def test_the_palm_polytope_from_the_cache_is_the_computed_one(fresh_cache):
    from grav_design.simulate.core import Scene
    from solvers.sdf import ConvexPolytope

    hand, knife = get_hand(), builtin_object("knife")
    g = auto.grasp_from_template(hand, knife, "medium_wrap", allow_invalid=True)
    scene = Scene(g, [], 0.002, 0.0002)
    # the palm at the grasp pose: cupped by the grasping ring and little (hand/palmarch.py)
    assert not np.array_equal(scene.palm_vertices, hand.palm.vertices)
    direct = ConvexPolytope.from_points(np.asarray(scene.palm_vertices, dtype=np.float64))
    cold = scene.palm
    assert len(_entries(fresh_cache, "palms")) == 1
    warm = Scene(g, [], 0.002, 0.0002).palm
    for p in (cold, warm):
        assert np.array_equal(p.planes, direct.planes) and np.array_equal(p.triangles, direct.triangles)


# --- the command, twice, in fresh processes --------------------------------------------------------
_HEAVY = ("trimesh", "manifold3d", "networkx", "scipy.spatial", "scipy.optimize", "scipy.ndimage", "rich.progress")
_WRAPPER = (
    "import json, sys\n"
    "from grav_design.cli import main\n"
    "rc = main(sys.argv[1:])\n"
    f"print('MODULES ' + json.dumps([m for m in {_HEAVY!r} if m in sys.modules]), file=sys.stderr)\n"
    "sys.exit(rc)\n"
)


def test_the_second_simulate_of_a_builtin_imports_no_trimesh(tmp_path):
    from grav_design.grav import load_grav

    env = dict(os.environ, GRAV_DESIGN_CACHE=str(tmp_path / "cache"), MPLBACKEND="Agg")
    args = ["simulate", "--object", "knife", "--grasp", "index_finger_extension", "--fingers", "index,thumb"]
    heavy = []
    for run in ("first", "second"):
        proc = subprocess.run(
            [sys.executable, "-c", _WRAPPER, *args, "--out", f"{run}.grav.npz"],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert proc.returncode == 0, proc.stderr
        line = [ln for ln in proc.stderr.splitlines() if ln.startswith("MODULES ")][-1]
        heavy.append(json.loads(line[len("MODULES ") :]))
    assert "trimesh" in heavy[0] and "manifold3d" in heavy[0]  # the cold run builds and grasps
    assert heavy[1] == []  # the warm run: objects/, grasps/, checks/, palms/ and sdf/ entries
    first, second = load_grav(tmp_path / "first.grav.npz"), load_grav(tmp_path / "second.grav.npz")
    assert len(first) > 1000 and first.equals(second, metadata=False)
    for key in ("object", "grasp", "wrist_pose"):  # ("fingers" holds timings)
        assert first.metadata[key] == second.metadata[key]


def test_the_progress_bar_is_skipped_only_where_rich_would_disable_it(monkeypatch):
    import io

    from grav_design.cli import simulate_cmds

    for var in ("TTY_COMPATIBLE", "FORCE_COLOR"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert not simulate_cmds._bar_would_show()
    update, close = simulate_cmds._progress("simulating")
    update(1, 2), close()  # no-ops
    monkeypatch.setenv("FORCE_COLOR", "1")  # rich would draw the bar: rich decides
    assert simulate_cmds._bar_would_show()

    class Tty(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.delenv("FORCE_COLOR")
    monkeypatch.setattr(sys, "stderr", Tty())
    assert simulate_cmds._bar_would_show()


# --- mesh files ---------------------------------------------------------------------------------
def _scan(tmp_path, shift=0.0):
    """A PLY file of the mug (a scene-less mesh, millimetres)."""
    mesh = builtin_object("mug").mesh.copy()
    mesh.apply_translation([shift, 0.0, 0.0])
    mesh.apply_scale(1000.0)
    path = tmp_path / "mug_scan.ply"
    mesh.export(path)
    return path


def test_a_cached_mesh_file_equals_the_loaded_one(fresh_cache, tmp_path, monkeypatch):
    from grav_design.objects import loader

    path = _scan(tmp_path)
    cold = loader.load_object(path, units="mm")
    assert cold.mesh_built and cold.frames  # auto frames
    assert len(_entries(fresh_cache, "objects")) == 2  # the mug built-in and the file

    def no_read(*_a, **_k):
        raise AssertionError("the file was read although its cache entry is warm")

    monkeypatch.setattr(loader, "_load_file", no_read)
    warm = loader.load_object(path, units="mm")
    assert not warm.mesh_built
    _same_object(warm, cold)
    assert np.array_equal(warm.mesh.faces, cold.mesh.faces) and warm.mesh.is_watertight == cold.mesh.is_watertight
    monkeypatch.undo()
    monkeypatch.setenv(cache.ENV, str(fresh_cache))
    other_unit = loader.load_object(path, units="cm", name="big")  # another unit and name: a miss
    assert other_unit.name == "big" and other_unit.size_mm[2] == pytest.approx(10 * cold.size_mm[2])
    edited = loader.load_object(_scan(tmp_path, shift=0.01), units="mm")  # the same path, new bytes
    assert edited.content_hash != cold.content_hash
    assert edited.bounds[0, 0] == pytest.approx(cold.bounds[0, 0] + 0.01)


def test_a_bad_mesh_file_is_refused_every_time(fresh_cache, tmp_path):
    from grav_design.errors import GravError
    from grav_design.objects import loader

    path = _scan(tmp_path)
    for _ in range(2):  # refusals are never cached
        with pytest.raises(GravError, match="units across"):
            loader.load_object(path)
    assert len(_entries(fresh_cache, "objects")) == 1  # the mug built-in only


def test_library_versions_are_the_installed_ones():
    from importlib import metadata

    for dist in ("trimesh", "manifold3d", "numpy", "python-fcl", "scipy", "rtree", "networkx", "python_fcl"):
        assert cache.library_version(dist) == metadata.version(dist)
    assert cache.library_version("no-such-distribution-here") == "absent"
    # a key part changes with a library's version
    assert cache.source_version(("cache.py",), ("numpy",)) != cache.source_version(("cache.py",), ("scipy",))
