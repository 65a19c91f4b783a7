"""The on-disk cache of object distance grids: same answers warm and cold, never trusts a bad entry."""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pytest

from grav_design import cache
from solvers import sdf


@pytest.fixture()
def store(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.ENV, str(tmp_path / "c"))
    sdf.clear_cache()
    yield cache.SDFStore()
    sdf.clear_cache()


def _box():
    import trimesh

    m = trimesh.creation.box(extents=(0.04, 0.03, 0.02))
    return np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)


def _entries(tmp_path):
    return sorted((tmp_path / "c" / "sdf").glob("*.npz"))


def test_a_warm_grid_is_bit_identical_to_the_cold_one(store, tmp_path):
    v, f = _box()
    bounds = np.array([[-0.05, -0.05, -0.05], [0.01, 0.05, 0.05]])  # cropped: winding-number signs
    cold = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, bounds=bounds, snap_nodes=4, store=store)
    assert len(_entries(tmp_path)) == 1
    sdf.clear_cache()  # force the disk path
    warm = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, bounds=bounds, snap_nodes=4, store=store)
    assert warm is not cold
    assert np.array_equal(warm.values, cold.values) and np.array_equal(warm.origin, cold.origin)
    assert warm.spacing == cold.spacing and warm.band == cold.band
    uncached = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, bounds=bounds, snap_nodes=4, cache=False)
    assert np.array_equal(uncached.values, cold.values)


def test_snapping_makes_nudged_bounds_share_one_grid(store, tmp_path):
    v, f = _box()
    b = np.array([[-0.05, -0.05, -0.05], [0.01, 0.05, 0.05]])
    g1 = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, bounds=b, snap_nodes=16, store=store)
    g2 = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, bounds=b + 0.0013, snap_nodes=16, store=store)
    assert g1 is g2 and len(_entries(tmp_path)) == 1
    # the snapped grid holds the same node values as the unsnapped one where they overlap
    g0 = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, bounds=b, cache=False)
    off = np.rint((g0.origin - g1.origin) / 0.002).astype(int)
    assert np.all(off >= 0)
    sub = g1.values[off[0] : off[0] + g0.shape[0], off[1] : off[1] + g0.shape[1], off[2] : off[2] + g0.shape[2]]
    assert np.array_equal(sub, g0.values)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign"])
def test_a_bad_entry_is_ignored_rebuilt_and_said(store, tmp_path, capsys, damage):
    v, f = _box()
    good = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, store=store)
    (entry,) = _entries(tmp_path)
    if damage == "truncate":
        entry.write_bytes(entry.read_bytes()[:200])
    elif damage == "garbage":
        entry.write_bytes(b"not a zip file at all")
    else:  # a valid entry of another grid under this grid's name
        other = sdf.mesh_sdf(v * 2, f, spacing=0.002, band=0.01, store=store)
        other_entry = [e for e in _entries(tmp_path) if e != entry][0]
        entry.write_bytes(other_entry.read_bytes())
        assert other.shape != good.shape
    sdf.clear_cache()
    capsys.readouterr()
    again = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, store=store)
    err = capsys.readouterr().err
    assert err.startswith("notice: ignoring the unreadable cache entry") and err.count("\n") == 1
    assert np.array_equal(again.values, good.values)
    sdf.clear_cache()
    capsys.readouterr()
    sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, store=store)  # rebuilt entry is good now
    assert capsys.readouterr().err == ""


def test_concurrent_writers_leave_one_complete_entry(store, tmp_path):
    v, f = _box()
    grid = sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, cache=False)
    key = "k" * 64
    threads = [
        threading.Thread(target=store.save, args=(key, grid.origin, grid.spacing, grid.values, grid.band))
        for _ in range(8)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    files = list((tmp_path / "c" / "sdf").iterdir())
    assert len(files) == 1 and not files[0].name.startswith(".")  # no temporary file left behind
    origin, spacing, values, band = store.load(key)
    assert np.array_equal(values, grid.values)


def test_the_size_limit_evicts_the_oldest_entries(store, tmp_path, monkeypatch):
    v, f = _box()
    monkeypatch.setenv(cache.ENV_MAX_MB, "0.05")  # 50 kB: room for about one small grid
    for s in (1.0, 1.5, 2.0):
        sdf.mesh_sdf(v * s, f, spacing=0.002, band=0.01, store=store)
    entries = _entries(tmp_path)
    assert len(entries) == 1  # each grid is larger than the limit: only the newest stays
    monkeypatch.setenv(cache.ENV_MAX_MB, "100")
    sdf.clear_cache()
    for s in (1.0, 1.5):
        sdf.mesh_sdf(v * s, f, spacing=0.002, band=0.01, store=store)
    assert len(_entries(tmp_path)) == 3


def test_disabled_cache_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.ENV, "off")
    assert cache.cache_dir() is None
    v, f = _box()
    sdf.clear_cache()
    sdf.mesh_sdf(v, f, spacing=0.002, band=0.01, store=cache.SDFStore())
    assert not any(tmp_path.iterdir())


def test_the_cli_no_cache_flag_writes_nothing_and_the_default_does(tmp_path):
    env_code = (
        "import os, sys\n"
        f"os.environ['GRAV_DESIGN_CACHE'] = {str(tmp_path / 'c')!r}\n"
        "from grav_design.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    # the knife's small-diameter wrap: one distance grid (the knife's), and a grasp found in 0.1 s
    args = ["simulate", "--object", "knife", "--grasp", "small_diameter", "--fingers", "index", "--step", "20"]
    run = subprocess.run(
        [sys.executable, "-c", env_code, "--no-cache", *args, "--out", str(tmp_path / "a.grav.npz")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert not (tmp_path / "c").exists()
    run = subprocess.run(
        [sys.executable, "-c", env_code, *args, "--out", str(tmp_path / "b.grav.npz")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert len(list((tmp_path / "c" / "sdf").glob("*.npz"))) == 1
    a, b = np.load(tmp_path / "a.grav.npz"), np.load(tmp_path / "b.grav.npz")
    assert np.array_equal(a["points"], b["points"])
