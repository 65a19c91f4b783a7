"""The ahead-of-time kernel module (solvers/kernels.py; issue 18, a numba-free start-up).

A valid AOT module makes the simulate path run without importing numba; its functions give
the same bytes as numba JIT (serial and parallel) on the inputs of a real simulation; a
corrupt, foreign or stale module is ignored with a notice and JIT is used; a build is atomic
(a finished module or none) and a failed build falls back to JIT with one notice.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import solvers.fastcheck as fc
from solvers import kernels
from solvers.parallel import limit

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def aot_dir(tmp_path_factory) -> Path:
    """A folder holding a valid AOT module for the current sources (built once if needed: ~20 s)."""
    folder = tmp_path_factory.mktemp("aot")
    default = kernels._default_folder()
    src = kernels.build(default if os.access(default.parent, os.W_OK) else folder)
    if src.parent != folder:
        shutil.copy2(src, folder / src.name)
        shutil.copy2(kernels._manifest(src), folder / kernels._manifest(src).name)
    return folder


@pytest.fixture(autouse=True)
def store(tmp_path, monkeypatch) -> Path:
    """Each test gets its own (empty) shared store of built modules, so that a module one test
    builds (a fake one, say) is never taken by another."""
    folder = tmp_path / "store"
    monkeypatch.setattr(kernels, "store_folder", lambda: folder)
    return folder


@pytest.fixture
def backend(monkeypatch):
    """``backend(folder_or_off)``: re-decide this process's kernels with GRAV_DESIGN_AOT set so."""

    def use(value: str | Path) -> str:
        monkeypatch.setenv(kernels.ENV, str(value))
        monkeypatch.setenv(kernels.ENV_BUILD, "off")
        kernels._reset_for_tests()
        return kernels.backend()

    yield use
    kernels._reset_for_tests()


def _copy(folder: Path, tmp_path: Path) -> tuple[Path, Path]:
    dst = tmp_path / "aot"
    dst.mkdir()
    path = kernels.module_path(folder)
    assert path is not None and path.is_file()
    shutil.copy2(path, dst / path.name)
    shutil.copy2(kernels._manifest(path), dst / kernels._manifest(path).name)
    return dst, dst / path.name


def _knife_grasp():
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.objects import get_object

    return grasp_from_template(get_hand(), get_object("knife"), "index_finger_extension")


# ------------------------------------------------------------------ no numba at run time
def test_kernel_modules_import_without_numba():
    code = (
        "import sys, solvers.fastcheck, solvers.sdf, solvers.geometry, solvers.floodfill, grav_design.simulate\n"
        "print(','.join(m for m in ('numba', 'llvmlite') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO)
    assert out.stdout.strip() == ""


def test_simulation_with_a_valid_module_does_not_import_numba(aot_dir, tmp_path):
    folder, _ = _copy(aot_dir, tmp_path)
    code = (
        "import sys, json\n"
        "from grav_design.grasp import grasp_from_template\n"
        "from grav_design.hand import get_hand\n"
        "from grav_design.objects import get_object\n"
        "from grav_design.simulate import simulate\n"
        "from solvers import kernels\n"
        "g = grasp_from_template(get_hand(), get_object('knife'), 'index_finger_extension')\n"
        "grav = simulate(g, fingers=['index', 'thumb'], step_deg=10.0)\n"
        "print(json.dumps({'backend': kernels.backend(), 'points': len(grav),\n"
        "    'numba': 'numba' in sys.modules, 'llvmlite': 'llvmlite' in sys.modules}))\n"
    )
    env = {**os.environ, kernels.ENV: str(folder), kernels.ENV_BUILD: "off", "GRAV_DESIGN_CACHE": str(tmp_path / "c")}
    runs = []
    for _ in range(2):  # the first run builds the object's distance grid into the disk cache
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    got = runs[1]
    assert got == {"backend": "aot", "points": runs[0]["points"], "numba": False, "llvmlite": False}
    assert got["points"] > 1000
    assert "notice" not in out.stderr


# ------------------------------------------------------------------ bit for bit
def _copies(args):
    return [a.copy() if isinstance(a, np.ndarray) else a for a in args]


def _same(a, b) -> bool:
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
    return type(a) is type(b) and (a == b or (a != a and b != b))


def _on_threads(fn, n):
    def run(*args):
        with limit(n):
            return fn(*args)

    return run


def test_aot_functions_equal_serial_and_parallel_jit_on_real_inputs(aot_dir, backend, monkeypatch):
    assert backend(aot_dir) == "aot"
    seen: dict[str, list] = {}
    call = kernels.LazyKernel.__call__

    def record(self, *args):
        if self.exported:
            seen.setdefault(self.__name__, _copies(args))
        return call(self, *args)

    monkeypatch.setattr(kernels.LazyKernel, "__call__", record)
    from grav_design.simulate import simulate

    simulate(_knife_grasp(), fingers=["index", "thumb"], step_deg=10.0)
    monkeypatch.setattr(kernels.LazyKernel, "__call__", call)
    exported = {k.__name__: k for k in kernels._REGISTRY if k.exported}
    for name in ("chain_tips", "prefix_todo", "prefix_level", "prefix_last", "sample_grid", "_costs_kernel"):
        assert name in seen, f"{name} was not called on the simulate path"
    parallel = {"prefix_level": fc.prefix_level_parallel, "prefix_last": fc.prefix_last_parallel}
    compared = 0
    for name, args in seen.items():
        k = exported[name]
        assert k.aot_functions, f"{name} did not resolve to its AOT function"
        fn = next(f for check, f in k.aot_functions if check(tuple(args)))
        runs = {"aot": fn, "jit": k.dispatcher}
        if name in parallel:  # cut into 2 and 3 row ranges on threads (solvers/parallel.py)
            for n in (2, 3):
                runs[f"{n} threads"] = _on_threads(parallel[name], n)
        results = {}
        for label, f in runs.items():
            a = _copies(args)
            results[label] = (f(*a), a)  # the output and the arguments it wrote into
        ref_out, ref_args = results["aot"]
        for label, (out, a) in results.items():
            assert _same(out, ref_out), f"{name}: {label} output differs from AOT"
            for x, y in zip(a, ref_args):
                assert _same(x, y), f"{name}: {label} wrote different tables than AOT"
        compared += 1
    assert compared >= 6


def test_a_cold_distance_grid_is_built_by_the_aot_module_bit_for_bit(aot_dir, backend):
    """The grid builder of a new object (``sdf._unsigned_band``) is in the AOT module: a cold grid
    needs no numba, and its node values equal numba JIT's byte for byte."""
    import solvers.sdf as S
    from grav_design.objects import get_object

    obj = get_object("knife")
    v = np.asarray(obj.vertices, dtype=np.float64)
    tris = np.ascontiguousarray(v[np.asarray(obj.faces)])
    h, band = 0.002, 0.01
    lo = v.min(axis=0) - band - h
    shape = (np.ceil((v.max(axis=0) + band + h - lo) / h)).astype(np.int64) + 1
    args = (tris, np.ascontiguousarray(lo), h, shape, band)
    assert backend(aot_dir) == "aot"
    k = S._unsigned_band
    aot = k(*_copies(args))  # the first call resolves the kernel: to its AOT function
    assert any(check(args) for check, _ in k.aot_functions), "mesh_sdf's call does not match the exported signature"
    jit = k.dispatcher(*_copies(args))
    assert aot.shape == tuple(shape) and aot.dtype == np.float64
    assert aot.tobytes() == jit.tobytes()
    assert 0.0 <= aot.min() < h < band == aot.max()  # nodes on the surface and the clamped band


def test_grav_with_aot_kernels_equals_jit_bit_for_bit(aot_dir, backend, monkeypatch):
    from grav_design.simulate import simulate

    g = _knife_grasp()
    assert backend(aot_dir) == "aot"
    a = simulate(g, fingers=["index", "thumb"], step_deg=7.5)
    assert backend("off") == "jit"
    b = simulate(g, fingers=["index", "thumb"], step_deg=7.5)
    monkeypatch.setattr(fc, "PARALLEL_MIN_BATCH", 1)  # numba is loaded: every batch on the parallel kernels
    monkeypatch.setenv("GRAV_DESIGN_THREADS", "2")  # pytest -n workers run one thread (conftest.py)
    assert fc.use_parallel(1)
    c = simulate(g, fingers=["index", "thumb"], step_deg=7.5)
    assert len(a) > 5000
    for other in (b, c):
        assert a.points.tobytes() == other.points.tobytes()
        assert a.joint_angles.tobytes() == other.joint_angles.tobytes()
        assert a.cost.tobytes() == other.cost.tobytes()


# ------------------------------------------------------------------ argument matching
def test_calls_with_other_argument_types_go_to_jit_and_agree(aot_dir, backend):
    assert backend(aot_dir) == "aot"
    from solvers.floodfill import _nodes_of

    keys = np.arange(0, 60, dtype=np.int64)
    strides = np.array([12, 4, 1], dtype=np.int64)
    lower = np.array([-1, 0, 2], dtype=np.int64)
    want = _nodes_of(keys, strides, lower)  # AOT
    assert _nodes_of.aot_functions
    strided = np.repeat(keys, 2)[::2]  # the same keys, not C-contiguous: not the AOT signature
    assert not _nodes_of.aot_functions[0][0]((strided, strides, lower))
    assert _nodes_of.aot_functions[0][0]((keys, strides, lower))
    got = _nodes_of(strided, strides, lower)  # numba JIT compiles this one
    assert got.tobytes() == want.tobytes()
    assert want[5].tolist() == [-1, 1, 3]


@pytest.mark.parametrize(
    "spec, value, ok",
    [
        ("f8[:,::1]", np.zeros((2, 3)), True),
        ("f8[:,::1]", np.zeros((2, 3), dtype=np.float32), False),
        ("f8[:,::1]", np.zeros((3, 2)).T, False),  # Fortran order
        ("f8[:,::1]", np.zeros(6), False),
        ("f8[::1]", np.zeros(6).view(np.ndarray)[::2], False),
        ("f8[::1]", np.zeros(3, dtype=">f8"), False),  # byte order
        ("rf8[::1]", np.zeros(3), True),  # read-only signature, writeable array: the kernel only reads it
        ("f8[::1]", np.zeros(3).view(np.ndarray), True),
        ("f8", 1.5, True),
        ("f8", np.float64(1.5), True),
        ("f8", 1, False),
        ("i8", 3, True),
        ("i8", np.int64(3), True),
        ("i8", np.int32(3), False),
        ("i8", True, False),
        ("i8", 2**63, False),
        ("b1", True, True),
        ("b1", np.bool_(False), True),
        ("b1", 1, False),
    ],
)
def test_argument_matching(spec, value, ok):
    assert kernels._arg_matches(kernels._parse_type(spec), value) is ok


def test_readonly_array_does_not_match_a_writeable_signature():
    a = np.zeros(4)
    a.flags.writeable = False
    assert not kernels._arg_matches(kernels._parse_type("f8[::1]"), a)
    assert kernels._arg_matches(kernels._parse_type("rf8[::1]"), a)


def test_signature_parsing():
    ret, args = kernels._parse_signature("(f8[:,:,::1], i8[::1])(rf8[:,::1], i8, b1)")
    assert ret == ("t", (("a", "f8", 3, False), ("a", "i8", 1, False)))
    assert args == (("a", "f8", 2, True), ("s", "i8"), ("s", "b1"))
    assert kernels._parse_signature("void(i1[::1])") == (("v",), (("a", "i1", 1, False),))
    with pytest.raises(ValueError, match="C-order"):
        kernels._parse_type("f8[:, :]")


# ------------------------------------------------------------------ bad modules
def _assert_ignored(capsys, folder: Path, path: Path, reason: str):
    err = capsys.readouterr().err
    assert f"notice: ignoring the compiled kernel module {path.name}" in err
    assert reason in err
    assert err.count("\n") == 1
    assert not path.exists() and not kernels._manifest(path).exists()  # removed, to be rebuilt


def test_corrupt_module_is_ignored_and_jit_used(aot_dir, tmp_path, backend, capsys):
    folder, path = _copy(aot_dir, tmp_path)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte: dlopen might well load it
    path.write_bytes(bytes(data))
    capsys.readouterr()
    assert backend(folder) == "jit"
    _assert_ignored(capsys, folder, path, "does not match its manifest")
    from solvers.sdf import sample_grid

    v = np.arange(8.0).reshape(2, 2, 2)
    assert sample_grid(v, np.zeros(3), 1.0, 5.0, np.array([[0.5, 0.5, 0.5]]))[0] == pytest.approx(3.5)
    assert not sample_grid.aot_functions


def test_unloadable_module_is_ignored(aot_dir, tmp_path, backend, capsys):
    folder, path = _copy(aot_dir, tmp_path)
    path.write_bytes(b"\x7fELF not really a shared object")
    m = kernels._manifest(path)
    meta = json.loads(m.read_text())
    meta["sha256"] = kernels._sha256(path)  # the manifest vouches for it: dlopen itself must fail
    m.write_text(json.dumps(meta))
    capsys.readouterr()
    assert backend(folder) == "jit"
    _assert_ignored(capsys, folder, path, "")


def test_module_of_other_sources_is_never_loaded(aot_dir, tmp_path, backend, capsys, monkeypatch):
    """A valid module of another key, renamed to this key's file, with a manifest that claims it."""
    folder, real = _copy(aot_dir, tmp_path)
    other_key = "f" * 64
    monkeypatch.setattr(kernels, "aot_key", lambda: other_key)
    path = kernels.module_path(folder, other_key)
    real.rename(path)
    kernels._manifest(real).unlink()
    kernels._manifest(path).write_text(json.dumps({"key": other_key, "sha256": kernels._sha256(path)}))
    capsys.readouterr()
    assert backend(folder) == "jit"
    _assert_ignored(capsys, folder, path, "")


def test_stale_manifest_key_is_ignored(aot_dir, tmp_path, backend, capsys):
    folder, path = _copy(aot_dir, tmp_path)
    m = kernels._manifest(path)
    meta = json.loads(m.read_text())
    meta["key"] = "0" * 64
    m.write_text(json.dumps(meta))
    capsys.readouterr()
    assert backend(folder) == "jit"
    _assert_ignored(capsys, folder, path, "built for other sources")


def test_aot_off_means_jit_only(backend, monkeypatch, tmp_path):
    assert backend("off") == "jit"
    assert kernels.aot_folder() is None
    monkeypatch.setenv(kernels.ENV, str(tmp_path))
    monkeypatch.setenv(kernels.ENV_CACHE, "off")  # grav-design --no-cache
    assert kernels.aot_folder() is None


def test_aot_folder_follows_the_cache_rule(monkeypatch):
    from grav_design import cache

    for value in ("off", "0", "none", ""):
        monkeypatch.setenv(kernels.ENV_CACHE, value)
        assert cache.cache_dir() is None and kernels.aot_folder() is None
    monkeypatch.delenv(kernels.ENV_CACHE)
    monkeypatch.delenv(kernels.ENV, raising=False)
    assert kernels.aot_folder() is not None


# ------------------------------------------------------------------ building
def _fake_compile(content: bytes | None):
    def compile(self):
        if content is None:
            raise RuntimeError("gcc failed")
        Path(self.output_dir, self.output_file).write_bytes(content)

    return compile


def test_build_is_atomic_and_a_failed_build_leaves_nothing(tmp_path, monkeypatch, capsys):
    with warnings.catch_warnings():  # pycc: "pending deprecation"
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    folder = tmp_path / "k"
    monkeypatch.setattr(CC, "compile", _fake_compile(None))
    assert kernels._main(["build", "--dir", str(folder)]) == 1
    err = capsys.readouterr().err
    assert "notice: the AOT kernel module could not be built (RuntimeError: gcc failed); numba JIT is used." in err
    names = sorted(p.name for p in folder.iterdir())
    name = kernels.module_name(kernels.aot_key())
    assert names == [".build.lock", f"{name}.failed"]  # no module, no manifest, no temporary folder
    # the next process says so once and does not start another build
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: pytest.fail("a build was started"))
    monkeypatch.delenv(kernels.ENV_BUILD, raising=False)
    kernels._BUILDER.clear()
    kernels._PENDING.clear()
    kernels._start_background_build(folder)
    kernels._start_background_build(folder)
    assert kernels._PENDING == {}
    err = capsys.readouterr().err
    assert err.count("notice: the compiled kernel module could not be built (RuntimeError: gcc failed)") == 1

    # a build that works: the file appears complete (renamed from a temporary folder), with a
    # manifest that vouches for its bytes
    monkeypatch.setattr(CC, "compile", _fake_compile(b"compiled bytes"))
    path = kernels.build(folder)
    assert path.read_bytes() == b"compiled bytes"
    meta = json.loads(kernels._manifest(path).read_text())
    assert meta["key"] == kernels.aot_key() and meta["sha256"] == kernels._sha256(path)
    assert "prefix_last" in " ".join(meta["exports"]) and not any("parallel" in e for e in meta["exports"])
    assert not [p for p in folder.iterdir() if p.name.startswith(".build-")]
    assert kernels.build(folder) == path  # valid already: not rebuilt
    assert path.read_bytes() == b"compiled bytes"


def test_builds_that_die_silently_are_not_retried_forever(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: pytest.fail("a build was started"))
    monkeypatch.delenv(kernels.ENV_BUILD, raising=False)
    kernels._BUILDER.clear()
    kernels._PENDING.clear()
    name = kernels.module_name(kernels.aot_key())
    (tmp_path / f"{name}.attempts").write_text(f"{kernels.MAX_BUILD_ATTEMPTS}\n")  # both died (no marker)
    kernels._start_background_build(tmp_path)
    assert kernels._PENDING == {}
    err = capsys.readouterr().err
    assert f"{kernels.MAX_BUILD_ATTEMPTS} background builds ended without a module" in err
    assert err.count("\n") == 1


def test_one_background_build_at_a_time(tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: started.append(a))
    monkeypatch.delenv(kernels.ENV_BUILD, raising=False)
    kernels._BUILDER.clear()
    with kernels._build_lock(tmp_path, blocking=False) as got:
        assert got
        kernels._spawn_build(tmp_path)  # another process holds the lock
    assert started == []
    kernels._spawn_build(tmp_path)
    assert len(started) == 1 and started[0][0][1:4] == ["-m", "solvers.kernels", "build"]
    kernels._spawn_build(tmp_path)  # one per process
    assert len(started) == 1
    kernels._BUILDER.clear()


def test_the_build_waits_for_the_run_that_needs_it(tmp_path, monkeypatch):
    """Scheduled, not started: it starts at exit (or after BUILD_DELAY_S), once."""
    started = []
    registered = []
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: started.append(a))
    monkeypatch.setattr("atexit.register", registered.append)
    monkeypatch.delenv(kernels.ENV_BUILD, raising=False)
    kernels._BUILDER.clear()
    kernels._PENDING.clear()
    kernels._start_background_build(tmp_path)
    kernels._start_background_build(tmp_path)
    assert started == [] and registered == [kernels._run_pending]
    kernels._run_pending()  # what exit (or the timer) does
    kernels._run_pending()
    assert len(started) == 1
    assert kernels._PENDING["timer"].finished.is_set()  # the timer was cancelled
    kernels._BUILDER.clear()
    kernels._PENDING.clear()
    monkeypatch.setenv(kernels.ENV_BUILD, "off")
    kernels._start_background_build(tmp_path)
    assert kernels._PENDING == {}


def test_parallel_rule(monkeypatch):
    n = fc.PARALLEL_MIN_BATCH
    monkeypatch.delenv("GRAV_DESIGN_THREADS", raising=False)
    with limit(2):
        assert not fc.use_parallel(n - 1)
        assert fc.use_parallel(n)
    with limit(1):
        assert not fc.use_parallel(10 * n)
    monkeypatch.setenv("GRAV_DESIGN_THREADS", "1")
    assert not fc.use_parallel(10 * n)


def test_aot_kernels_release_the_gil(aot_dir, backend):
    """A Python thread runs while an AOT kernel computes (the exported wrappers release the GIL).

    With a 5 s switch interval the interpreter never takes the GIL from a thread on its own, so
    the spinner (which gives the GIL up at every ``sleep(0)``) can only tick during the kernel
    call if the kernel released it."""
    import threading
    import time

    from solvers.fastcheck import chain_tips

    assert backend(aot_dir) == "aot"
    q = np.zeros((300_000, 4))
    args = (np.zeros(3), np.eye(3), 1.0, np.full(3, 0.03), False, np.zeros(3), 3)
    chain_tips(q[:2], *args)
    assert chain_tips.aot_functions
    ticks = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ticks[0] += 1
            time.sleep(0)

    old = sys.getswitchinterval()
    sys.setswitchinterval(5.0)
    t = threading.Thread(target=spin)
    try:
        t.start()
        while ticks[0] == 0:
            time.sleep(0.001)
        before = ticks[0]
        chain_tips(q, *args)
        during = ticks[0] - before
    finally:
        stop.set()
        t.join()
        sys.setswitchinterval(old)
    assert during > 10, during


# ------------------------------------------------------------------ the shared store
def _fill(store: Path, aot_dir: Path) -> None:
    """Put the valid module of ``aot_dir`` (and its manifest) into the store."""
    store.mkdir(parents=True, exist_ok=True)
    src = kernels.module_path(aot_dir)
    shutil.copy2(src, store / src.name)
    shutil.copy2(kernels._manifest(src), store / kernels._manifest(src).name)


def test_a_build_takes_a_valid_module_from_the_store_without_compiling(aot_dir, store, tmp_path, monkeypatch, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    _fill(store, aot_dir)
    monkeypatch.setattr(CC, "compile", lambda self: pytest.fail("compiled although the store has the module"))
    folder = tmp_path / "clone"
    assert kernels._main(["build", "--dir", str(folder)]) == 0
    assert "took " in capsys.readouterr().out
    path = kernels.module_path(folder)
    assert path is not None and path.read_bytes() == kernels.module_path(aot_dir).read_bytes()
    assert kernels._valid(path, kernels.aot_key())


def test_a_store_module_that_fails_its_manifest_is_not_taken(aot_dir, store, tmp_path, monkeypatch):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    _fill(store, aot_dir)
    bad = kernels.module_path(store)
    data = bytearray(bad.read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad.write_bytes(bytes(data))
    monkeypatch.setattr(CC, "compile", _fake_compile(b"compiled bytes"))
    path = kernels.build(tmp_path / "clone")
    assert path.read_bytes() == b"compiled bytes"  # compiled, not copied
    # and the fresh build replaced the store's bad copy (the store keeps what was built)
    assert kernels.module_path(store).read_bytes() == b"compiled bytes"
    assert kernels._valid(kernels.module_path(store), kernels.aot_key())


def test_a_process_without_a_module_takes_the_stores_and_runs_on_it(aot_dir, store, tmp_path, backend, capsys):
    _fill(store, aot_dir)
    folder = tmp_path / "empty"
    folder.mkdir()
    assert backend(folder) == "aot"
    assert capsys.readouterr().err == ""  # silently, as a module found in place
    assert kernels._valid(kernels.module_path(folder), kernels.aot_key())


def test_the_store_keeps_the_newest_modules(store, tmp_path, monkeypatch):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    store.mkdir()
    for i in range(kernels.STORE_KEEP + 2):  # older modules of other sources
        (store / f"_grav_kernels_{i:016x}.cpython-311-x86_64-linux-gnu.so").write_bytes(b"old")
        man = store / f"_grav_kernels_{i:016x}.json"
        man.write_text("{}")
        os.utime(man, (1_000_000 + i, 1_000_000 + i))
    monkeypatch.setattr(CC, "compile", _fake_compile(b"compiled bytes"))
    path = kernels.build(tmp_path / "k")
    kept = sorted(p.name for p in store.glob("*.json"))
    assert len(kept) == kernels.STORE_KEEP and kernels._manifest(path).name in kept
    assert len(list(store.glob("*.so"))) == kernels.STORE_KEEP
    assert "_grav_kernels_0000000000000000.json" not in kept  # the oldest went first


def test_the_store_follows_the_cache_rule(monkeypatch, tmp_path):
    monkeypatch.undo()  # the real store_folder
    monkeypatch.setenv(kernels.ENV_CACHE, str(tmp_path / "c"))
    assert kernels.store_folder() == tmp_path / "c" / "kernels"
    monkeypatch.setenv(kernels.ENV_CACHE, "off")
    assert kernels.store_folder() is None
    monkeypatch.delenv(kernels.ENV_CACHE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert kernels.store_folder() == tmp_path / "x" / "grav_design" / "kernels"
