"""Compiled kernels that start without numba: ahead-of-time (AOT) module first, numba JIT second.

The hot loops are written for numba and declared with :func:`kernel` instead of ``numba.njit``.
Importing a kernel module then imports neither numba nor llvmlite. A kernel resolves on its
first call, once per process for all kernels:

1. **AOT module.** ``numba.pycc`` compiled every kernel that declares signatures (the same
   sources, the same LLVM, no fastmath, for this machine's CPU) into one plain CPython
   extension module, ``_grav_kernels_<key>``. It needs numpy at run time, not numba. The key
   hashes the kernel sources (:data:`KERNEL_MODULES` and this file), the numba, llvmlite, numpy
   and Python versions and the CPU, so a module built from other sources, by another compiler
   or for another machine is never loaded; its SHA-256 (in the manifest beside it) and the key
   it reports are checked before use. A module that fails these checks is ignored with a
   one-line notice, removed and rebuilt.
   Its wrappers release the GIL around the compiled call (numba's ``release_gil`` flag, which
   pycc does not expose: :func:`build` hands its compiler flags with it set), as the JIT
   dispatchers do (``nogil=True``), so threads run kernels side by side (solvers/parallel.py).
2. **numba JIT** (``cache=True``, as before) when there is no valid module, when
   ``GRAV_DESIGN_AOT=off``, for the ``parallel=True`` variants (pycc compiles serial code
   only), and for any call whose argument types are not among the declared signatures (the
   compiled wrappers of pycc do not check types, so every AOT call is matched against them
   first: dtype, dimensions, C order, alignment, read-only flag, scalar kinds).

Where and when the module is built
    In ``solvers/__pycache__/`` beside the sources (where numba's own cache lives), or when
    that is not writable in ``$XDG_CACHE_HOME/grav_design/kernels`` (``~/.cache/...``).
    ``GRAV_DESIGN_AOT=FOLDER`` puts it there; ``GRAV_DESIGN_AOT=off`` or
    ``GRAV_DESIGN_CACHE=off`` (``grav-design --no-cache``) runs numba JIT only. The first
    process that finds no module carries on with numba JIT and schedules one background build
    for when it exits (or after :data:`BUILD_DELAY_S`): detached, ``nice`` 19, and a file lock
    makes concurrent processes start at most one. The build writes to a temporary folder and
    renames the finished module into place, so readers see a complete module or none. A
    failed build leaves one notice line (its log beside it) and is not retried for the same
    key, nor is one after :data:`MAX_BUILD_ATTEMPTS` background builds that died without a
    word. ``GRAV_DESIGN_AOT_BUILD=off`` disables the background build; ``python -m
    solvers.kernels build`` builds in the foreground (an image, a read-only install).

The shared store
    Every module built is also copied to :func:`store_folder` (``~/.cache/grav_design/kernels``,
    the newest :data:`STORE_KEEP`). A build, or a process that finds no module, first looks
    there for one of the same key whose manifest vouches for its bytes and copies it into
    place: a second clone of the same sources, or a fresh venv with the same numba, llvmlite,
    numpy and Python, starts on the AOT module at once instead of compiling for ~30 s of CPU (16 s
    before the helpers were inlined, issue 29).

Bit for bit
    The AOT functions and the JIT dispatchers compile the same Python functions; the tests
    compare their outputs exactly (tests/test_aot.py).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

__all__ = ["kernel", "prange", "numba_loaded", "backend", "build", "module_path"]

ENV = "GRAV_DESIGN_AOT"
ENV_BUILD = "GRAV_DESIGN_AOT_BUILD"
ENV_CACHE = "GRAV_DESIGN_CACHE"  # the rule of grav_design.cache.cache_dir (solvers imports nothing from grav_design)
_OFF = {"off", "0", "no", "false", "none", "disable", "disabled", "jit"}

#: Modules whose kernels go into the AOT module: the build imports them, their sources are hashed
#: into the key. (A name here is data, not an import: solvers imports nothing from grav_design.)
KERNEL_MODULES = (
    "solvers.geometry",
    "solvers.sdf",
    "solvers.chain",
    "solvers.fastcheck",
    "solvers.floodfill",
    "solvers.raster",
    "solvers.volume",
    "grav_design.simulate.cost",
)

#: ``range`` until numba is loaded, then ``numba.prange`` (set in every kernel module's globals,
#: so the ``parallel=True`` variants see numba's parallel loop; serial code treats it as range)
prange = range

_REGISTRY: list["LazyKernel"] = []
_LOCK = threading.RLock()
_STATE: dict[str, Any] = {}  # "backend": "aot" | "jit", "module": the loaded extension, "path"
_BUILDER: list[subprocess.Popen] = []  # keeps the background build's handle alive
_BUILDING = False  # True inside the build: dispatchers without the numba cache (pycc links IR)


def numba_loaded() -> bool:
    """True when numba is imported in this process (its start-up cost is paid)."""
    return "numba" in sys.modules


def _notice(text: str) -> None:
    print(f"notice: {text}", file=sys.stderr)


# ------------------------------------------------------------------ signatures
_DTYPES = {
    "f8": np.dtype(np.float64),
    "f4": np.dtype(np.float32),
    "i8": np.dtype(np.int64),
    "i1": np.dtype(np.int8),
    "b1": np.dtype(np.bool_),
}


def _split_top(text: str) -> list[str]:
    """Split ``text`` at the commas outside brackets and parentheses."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    if cur.strip():
        parts.append(cur.strip())
    return parts


def _parse_type(tok: str) -> tuple:
    """``f8`` / ``f4`` / ``i8`` / ``i1`` / ``b1`` scalars, ``f8[:,::1]`` C-order arrays (``r`` prefix: read-only),
    ``(t1, t2)`` tuples -> a small spec tuple."""
    tok = tok.strip()
    if tok.startswith("("):
        return ("t", tuple(_parse_type(t) for t in _split_top(tok[1:-1])))
    readonly = tok.startswith("r")
    if readonly:
        tok = tok[1:]
    if "[" in tok:
        code, dims = tok.split("[", 1)
        dims = dims.rstrip("]")
        if not dims.endswith("::1"):
            raise ValueError(f"kernel signatures hold C-order arrays only, got {tok!r}")
        return ("a", code, dims.count(",") + 1, readonly)
    if tok == "void":
        return ("v",)
    if tok not in _DTYPES:
        raise ValueError(f"unknown type {tok!r} in a kernel signature")
    return ("s", tok)


def _parse_signature(sig: str) -> tuple[tuple, tuple]:
    """``RET(ARG, ...)`` -> (return spec, argument specs)."""
    sig = sig.strip()
    depth = 0
    for i in range(len(sig) - 1, -1, -1):  # the argument list is the last top-level parenthesis
        if sig[i] == ")":
            depth += 1
        elif sig[i] == "(":
            depth -= 1
            if depth == 0:
                break
    ret, args = sig[:i], sig[i + 1 : -1]
    return _parse_type(ret), tuple(_parse_type(t) for t in _split_top(args))


def _numba_type(spec: Any) -> Any:
    from numba import types
    from numba.np.numpy_support import from_dtype

    if spec[0] == "v":
        return types.none
    if spec[0] == "t":
        return types.Tuple(tuple(_numba_type(s) for s in spec[1]))
    dtype: Any = _DTYPES[spec[1]]
    if spec[0] == "a":
        array: Any = types.Array
        return array(from_dtype(dtype), spec[2], "C", readonly=spec[3])
    return from_dtype(dtype)


_C_CONTIGUOUS, _ALIGNED, _WRITEABLE = 0x1, 0x100, 0x400  # numpy's array flag bits (ndarray.flags.num)
_I64_MIN, _I64_MAX = -(2**63), 2**63 - 1


def _checker(specs: tuple) -> Callable[[tuple], bool]:
    """A function ``check(args) -> bool``: whether numba would type ``args`` as ``specs``
    (exact dtype, dimensions, C order, aligned; a read-only spec also takes a writeable array).
    Generated code, a few microseconds for the 37 arguments of the prefix kernel."""
    names: dict[str, Any] = {"_nd": np.ndarray, "_f": float, "_i": int, "_b": bool}
    names.update(_nf8=np.float64, _ni8=np.int64, _nb=np.bool_, _lo=_I64_MIN, _hi=_I64_MAX)
    conds = [f"len(args) == {len(specs)}"]
    for i, spec in enumerate(specs):
        x = f"args[{i}]"
        if spec[0] == "a":
            names[f"_dt{i}"] = _DTYPES[spec[1]]
            want = _C_CONTIGUOUS | _ALIGNED | (0 if spec[3] else _WRITEABLE)
            conds.append(
                f"(type({x}) is _nd and {x}.ndim == {spec[2]} and ({x}.dtype is _dt{i} or {x}.dtype == _dt{i})"
                f" and ({x}.flags.num & {want}) == {want})"
            )
        elif spec[0] == "s" and spec[1] == "f8":
            conds.append(f"(type({x}) is _f or type({x}) is _nf8)")
        elif spec[0] == "s" and spec[1] == "i8":
            conds.append(f"((type({x}) is _i and _lo <= {x} <= _hi) or type({x}) is _ni8)")
        elif spec[0] == "s" and spec[1] == "b1":
            conds.append(f"(type({x}) is _b or type({x}) is _nb)")
        else:
            conds.append("False")  # no AOT argument of this kind
    exec("def check(args):\n    return " + " and ".join(conds) + "\n", names)  # noqa: S102 - our own text
    return names["check"]


def _arg_matches(spec: tuple, x: Any) -> bool:
    """Whether numba would type ``x`` as ``spec`` (one argument; see :func:`_checker`)."""
    return _checker((spec,))((x,))


# ------------------------------------------------------------------ the lazy kernel
class LazyKernel:
    """A numba kernel that compiles (JIT) or loads (AOT) on its first call.

    Call it like the function. ``py_func`` is the Python function, ``dispatcher`` the numba
    dispatcher (importing numba), ``aot_functions`` the AOT functions of the declared
    signatures (empty when the AOT module is not in use)."""

    def __init__(
        self,
        py_func: Callable,
        sigs: tuple[str, ...],
        parallel: bool,
        name: str | None,
        inline: bool = False,
        refcount: bool = True,
    ) -> None:
        self.py_func = py_func
        self.inline = inline
        self.refcount = refcount
        self.__name__ = name or py_func.__name__
        self.__qualname__ = self.__name__
        self.__module__ = py_func.__module__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func
        self.sigs = sigs
        self.parallel = parallel
        self._parsed = tuple(_parse_signature(s) for s in sigs)
        self._dispatcher: Any = None
        self._checks = tuple(_checker(args) for _, args in self._parsed)
        self.aot_functions: list[tuple[Callable, Callable]] = []  # (check(args), AOT function)
        self._impl: Callable = self._first_call
        _REGISTRY.append(self)

    def __repr__(self) -> str:
        return f"<kernel {self.__module__}.{self.__name__}{' parallel' if self.parallel else ''}>"

    @property
    def export_names(self) -> list[str]:
        short = self.__module__.rsplit(".", 1)[-1]
        return [f"{short}__{self.__name__}__{i}" for i in range(len(self.sigs))]

    # numba's untyped inlining pass reads a called global's ``targetoptions`` and ``py_func``
    # (duck-typed): an ``inline`` kernel is inlined into every kernel that calls it, JIT and AOT
    @property
    def targetoptions(self) -> dict[str, Any]:
        return {"inline": "always"} if self.inline else {}

    # numba types a global LazyKernel (a kernel calling another) as its dispatcher
    @property
    def _numba_type_(self):
        from numba import types

        return types.Dispatcher(self.dispatcher)

    @property
    def dispatcher(self):
        if self._dispatcher is None:
            with _LOCK:
                if self._dispatcher is None:
                    _activate_numba()
                    import numba

                    opts: dict[str, Any] = {"cache": not _BUILDING, "nogil": True}
                    if self.parallel:
                        opts["parallel"] = True
                    if self.inline:
                        opts["inline"] = "always"
                    if not self.refcount:
                        opts["_nrt"] = False
                    self._dispatcher = numba.njit(**opts)(self.py_func)
        return self._dispatcher

    def __call__(self, *args):
        return self._impl(*args)

    def _first_call(self, *args):
        with _LOCK:
            if self._impl == self._first_call:
                self._impl = self._resolve()
        return self._impl(*args)

    @property
    def exported(self) -> bool:
        """Whether the AOT module holds this kernel (signatures, serial, in :data:`KERNEL_MODULES`)."""
        return bool(self.sigs) and not self.parallel and self.__module__ in KERNEL_MODULES

    def _resolve(self) -> Callable:
        if self.exported:
            mod = _aot_module()
            if mod is not None:
                try:
                    self.aot_functions = [
                        (check, getattr(mod, name)) for check, name in zip(self._checks, self.export_names)
                    ]
                except AttributeError:
                    self.aot_functions = []
                if self.aot_functions:
                    return self._call_aot
        return self.dispatcher

    def _call_aot(self, *args):
        for check, fn in self.aot_functions:
            if check(args):
                return fn(*args)
        return self.dispatcher(*args)  # another signature: numba compiles it (correct, slower)


def kernel(
    *sigs: str, parallel: bool = False, name: str | None = None, inline: bool = False, refcount: bool = True
) -> Callable[[Callable], LazyKernel]:
    """Decorator: a numba kernel compiled ahead of time for ``sigs`` (``RET(ARG, ...)``; types
    ``f8 i8 b1``, C-order arrays ``f8[:,::1]``, ``r`` for read-only, tuples ``(t, t)``) and by
    numba JIT (``cache=True``) otherwise. No signatures: JIT only, or compiled into the AOT
    functions that call it. ``parallel=True`` kernels always run on numba JIT. ``inline=True``:
    numba inlines the function into the kernels that call it (its IR, before typing), so a
    helper that takes arrays costs no call: a call passes every array with a reference-count
    increment and decrement, atomic operations that cost a per-configuration helper with a
    dozen array arguments about 250 ns (measured in the prefix kernel, issue 29), and the
    inlined copy still counts references to its parameters. ``refcount=False``: compiled without
    numba's reference counting (``_nrt=False``): the function and every ``inline`` helper
    inlined into it pass and bind arrays for free, but it may not allocate (no ``np.empty``),
    so its caller hands it the output and scratch arrays; the per-row loops of the kernels."""

    def wrap(fn: Callable) -> LazyKernel:
        return LazyKernel(fn, sigs, parallel, name, inline, refcount)

    return wrap


def _activate_numba() -> None:
    """Import numba and give every kernel module ``numba.prange``."""
    import numba

    for k in list(_REGISTRY):
        g = k.py_func.__globals__
        if g.get("prange") is range:
            g["prange"] = numba.prange


# ------------------------------------------------------------------ the key, the folder
def _off(value: str | None) -> bool:
    return value is not None and (value.strip().lower() in _OFF or not value.strip())


def _package_file(module: str) -> Path | None:
    """Source file of ``module`` without importing it (nor its parents)."""
    top, *rest = module.split(".")
    spec = importlib.util.find_spec(top)
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(next(iter(spec.submodule_search_locations))).joinpath(*rest)
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def _cpu() -> str:
    """The CPU model and its instruction-set flags (the AOT module is compiled for this CPU)."""
    text = platform.machine() + "|" + platform.processor()
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            seen = set()
            for line in f:
                field = line.split(":", 1)[0].strip()
                if field in ("vendor_id", "model name", "flags", "cpu family", "model") and field not in seen:
                    seen.add(field)
                    text += "|" + line.strip()
                if len(seen) == 5:
                    break
    return text


def aot_key() -> str:
    """Hex key of the AOT module for these sources, compiler, numpy, Python and CPU."""
    h = hashlib.sha256(b"grav_design kernels v1\n")
    h.update(Path(__file__).read_bytes())
    for mod in KERNEL_MODULES:
        path = _package_file(mod)
        h.update(mod.encode() + b"\n")
        h.update(path.read_bytes() if path is not None and path.is_file() else b"missing")
    for tool in ("numba", "llvmlite"):
        path = _package_file(f"{tool}._version")
        h.update(path.read_bytes() if path is not None and path.is_file() else b"absent")
    h.update(np.__version__.encode())
    h.update(sys.version.encode() + sys.implementation.cache_tag.encode())
    h.update(_cpu().encode())
    return h.hexdigest()


def module_name(key: str) -> str:
    return f"_grav_kernels_{key[:16]}"


def _key_int(key: str) -> int:
    return int(key[:15], 16)  # fits an int64: the module reports it from a compiled function


def aot_folder() -> Path | None:
    """Where the AOT module lives, or None when AOT is off."""
    value = os.environ.get(ENV)
    if _off(value) or _off(os.environ.get(ENV_CACHE)):
        return None
    if value is not None and value.strip().lower() not in ("on", "1", "yes", "true", "auto"):
        return Path(value).expanduser()
    here = _default_folder()
    with contextlib.suppress(OSError):
        here.mkdir(exist_ok=True)
    if os.access(here, os.W_OK):
        return here
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "grav_design" / "kernels"


def module_path(folder: Path | None = None, key: str | None = None) -> Path | None:
    """The AOT module's file for the current key (it may not exist), or None when AOT is off."""
    folder = folder if folder is not None else aot_folder()
    if folder is None:
        return None
    key = key or aot_key()
    return folder / (module_name(key) + importlib.machinery.EXTENSION_SUFFIXES[0])


def _manifest(path: Path) -> Path:
    return path.with_name(path.name.split(".", 1)[0] + ".json")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


#: Where the last :func:`build` of this process got its module: "store" or "compiled".
_LAST_BUILD: dict[str, str] = {}

#: Built modules kept in the shared store (the newest by modification time; about 1 MB each).
STORE_KEEP = 8


def store_folder() -> Path | None:
    """The store of built modules that every checkout and virtual environment of this user
    shares: ``$GRAV_DESIGN_CACHE/kernels`` (default ``~/.cache/grav_design/kernels``), or None
    when the cache is off. A module is found there by its key (sources, compiler, CPU) and
    checked against its manifest's SHA-256 like any other, so a second clone of the same
    sources, or a new venv with the same library versions, takes it instead of compiling."""
    value = os.environ.get(ENV_CACHE)
    if value is not None:
        if _off(value) or not value.strip():
            return None
        return Path(value).expanduser() / "kernels"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "grav_design" / "kernels"


def _valid(path: Path, key: str) -> bool:
    """The file and its manifest exist, the manifest names ``key`` and vouches for the bytes."""
    try:
        meta = json.loads(_manifest(path).read_text())
        return meta.get("key") == key and meta.get("sha256") == _sha256(path)
    except (OSError, ValueError, AttributeError):
        return False


def _copy_module(src: Path, dst: Path) -> None:
    """Copy a module and its manifest next to ``dst`` atomically (temporary files renamed into
    place, the module first, then the manifest that vouches for it)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    for a, b in ((src, dst), (_manifest(src), _manifest(dst))):
        fd, tmp = tempfile.mkstemp(prefix=".copy-", dir=dst.parent)
        os.close(fd)
        try:
            shutil.copy2(a, tmp)
            os.replace(tmp, b)
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _from_store(path: Path, key: str) -> bool:
    """Put the store's valid module for ``key`` at ``path``; False when the store has none."""
    store = store_folder()
    if store is None or not store.is_dir() or store.resolve() == path.parent.resolve():
        return False
    src = store / path.name
    if not _valid(src, key):
        return False
    try:
        _copy_module(src, path)
    except OSError:
        return False
    return _valid(path, key)


def _to_store(path: Path) -> None:
    """Keep a copy of a freshly built module in the store (best effort) and drop the oldest
    beyond :data:`STORE_KEEP`."""
    store = store_folder()
    if store is None or store.resolve() == path.parent.resolve():
        return
    with contextlib.suppress(OSError):
        _copy_module(path, store / path.name)
        mods = sorted(store.glob("_grav_kernels_*.json"), key=lambda m: m.stat().st_mtime, reverse=True)
        for man in mods[STORE_KEEP:]:
            for f in store.glob(man.name[: -len(".json")] + ".*"):
                f.unlink()


def _load(path: Path, key: str):
    """Load the AOT module at ``path`` after checking it; raises ValueError / ImportError / OSError."""
    meta = json.loads(_manifest(path).read_text())
    if meta.get("key") != key:
        raise ValueError("it was built for other sources, compiler or CPU")
    if meta.get("sha256") != _sha256(path):
        raise ValueError("its content does not match its manifest")
    name = module_name(key)
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    if spec is None:
        raise ImportError("no import spec")
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    if mod.aot_key() != _key_int(key):
        raise ValueError("it reports another key")
    missing = [n for k in _REGISTRY if k.exported for n in k.export_names if not hasattr(mod, n)]
    if missing:
        raise ValueError(f"it lacks {missing[0]}")
    return mod


def _aot_module():
    """The loaded AOT module, or None (then numba JIT); decided once per process."""
    with _LOCK:
        if "backend" in _STATE:
            return _STATE.get("module")
        _STATE["backend"] = "jit"
        path = module_path()
        if path is None:
            return None
        key = aot_key()
        _STATE["path"] = path
        if not path.is_file():
            _from_store(path, key)  # a module built before for the same key (another clone, venv)
        if path.is_file() and _manifest(path).is_file():
            try:
                mod = _load(path, key)
            except (ValueError, ImportError, OSError, KeyError, TypeError) as exc:
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                _notice(
                    f"ignoring the compiled kernel module {path.name} ({reason}); using numba JIT and rebuilding it."
                )
                for p in (path, _manifest(path)):
                    with contextlib.suppress(OSError):
                        p.unlink()
            else:
                _STATE.update(backend="aot", module=mod)
                return mod
        _start_background_build(path.parent)
        return None


def backend() -> str:
    """``"aot"`` or ``"jit"``: how this process runs the kernels (decides it on first use)."""
    _aot_module()
    return str(_STATE["backend"])


def _reset_for_tests() -> None:
    """Forget the process's choice (tests only; kernels already resolved keep theirs)."""
    with _LOCK:
        _STATE.clear()
        for k in _REGISTRY:
            k._impl = k._first_call
            k.aot_functions = []


# ------------------------------------------------------------------ building
#: a process that is still running this long after it found no module starts the build then
#: (a design server, a test session); shorter ones start it as they exit
BUILD_DELAY_S = 30.0
#: background builds that may die without a word (a crash, a kill) before the key counts as failed
MAX_BUILD_ATTEMPTS = 2
_PENDING: dict[str, Any] = {}


def _start_background_build(folder: Path) -> None:
    """Schedule the one background build of this process: when it exits, or after
    :data:`BUILD_DELAY_S` if it runs that long, so it does not compete with the run that found
    no module (measured: a first run 23 s wall alone, 41 s with a build started beside it)."""
    if _off(os.environ.get(ENV_BUILD)) or _BUILDER or _PENDING:
        return
    key = aot_key()
    failed = folder / f"{module_name(key)}.failed"
    with contextlib.suppress(OSError, ValueError):
        attempts = folder / f"{module_name(key)}.attempts"
        if int(attempts.read_text()) >= MAX_BUILD_ATTEMPTS and not failed.exists():
            with _build_lock(folder, blocking=False) as got:
                if got:  # no build is running: the earlier ones died without a word
                    failed.write_text(f"{MAX_BUILD_ATTEMPTS} background builds ended without a module; see the .log\n")
    if failed.exists():  # this key failed to build once: not again on every run; say so once
        with contextlib.suppress(OSError):
            text = failed.read_text()
            if not text.endswith("(noticed)\n"):
                _notice(f"the compiled kernel module could not be built ({text.strip()}); using numba JIT.")
                failed.write_text(text + "(noticed)\n")
        return
    import atexit

    _PENDING["folder"] = folder
    timer = threading.Timer(BUILD_DELAY_S, _run_pending)
    timer.daemon = True
    timer.start()
    _PENDING["timer"] = timer
    atexit.register(_run_pending)


def _run_pending() -> None:
    with _LOCK:
        folder = _PENDING.pop("folder", None)
        timer = _PENDING.get("timer")
    if timer is not None and timer is not threading.current_thread():
        timer.cancel()
    if folder is not None:
        _spawn_build(folder)


def _spawn_build(folder: Path) -> None:
    """Start ``python -m solvers.kernels build --nice`` detached, unless another process builds."""
    if _BUILDER:
        return
    key = aot_key()
    with contextlib.suppress(OSError):
        folder.mkdir(parents=True, exist_ok=True)
        with _build_lock(folder, blocking=False) as got:
            if not got:
                return  # another process is building it
        log = open(folder / f"{module_name(key)}.log", "w")  # noqa: SIM115 - handed to the child
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "solvers.kernels", "build", "--dir", str(folder), "--nice"],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                start_new_session=True,
                cwd=str(folder),
                env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)},
            )
        finally:
            log.close()
        _BUILDER.append(proc)


@contextlib.contextmanager
def _build_lock(folder: Path, blocking: bool):
    """An exclusive ``flock`` on ``folder/.build.lock``; yields whether it was obtained."""
    import fcntl

    fd = os.open(folder / ".build.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _cpu_seconds() -> float:
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _no_gil_flags() -> type:
    """numba's compiler flags with ``release_gil`` set: pycc has no ``nogil`` option, so
    :func:`build` hands these to its module compiler; every exported CPython wrapper then
    releases the GIL around the compiled call, as ``njit(nogil=True)`` does."""
    from numba.core.compiler import Flags

    class NoGilFlags(Flags):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.release_gil = True  # type: ignore[assignment]  # numba's Option descriptor takes a bool

    return NoGilFlags


def _key_function(value: int) -> Callable[[], int]:
    def aot_key() -> int:
        return value

    return aot_key


def build(folder: Path | None = None, force: bool = False) -> Path:
    """Compile the AOT module into ``folder`` (default :func:`aot_folder`) and return its path.

    Takes the build lock (waits for another build), returns the existing module when it is valid
    unless ``force``; writes into a temporary folder and renames the finished file into place."""
    global _BUILDING
    folder = folder if folder is not None else aot_folder()
    if folder is None:
        raise RuntimeError(f"the AOT module is off ({ENV} or {ENV_CACHE} is off)")
    folder.mkdir(parents=True, exist_ok=True)
    key = aot_key()
    name = module_name(key)
    path = module_path(folder, key)
    assert path is not None
    with _build_lock(folder, blocking=True):
        if not force and path.is_file() and _manifest(path).is_file():
            with contextlib.suppress(Exception):
                meta = json.loads(_manifest(path).read_text())
                if meta.get("key") == key and meta.get("sha256") == _sha256(path):
                    return path
        if not force and _from_store(path, key):
            _LAST_BUILD["source"] = "store"
            return path
        _LAST_BUILD["source"] = "compiled"
        _BUILDING = True
        import importlib

        import llvmlite.binding as llvm  # type: ignore[import-untyped]
        from numba import types

        with warnings.catch_warnings():  # pycc is "pending deprecation" (numba 0.57+); it is what we use
            warnings.simplefilter("ignore")
            from numba.pycc import CC
            from numba.pycc import compiler as pycc_compiler

        setattr(pycc_compiler, "Flags", _no_gil_flags())  # noqa: B010 - the exported wrappers release the GIL (solvers/parallel.py threads)
        for mod in KERNEL_MODULES:
            importlib.import_module(mod)
        tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
        try:
            cc = CC(name)
            cc.output_dir = str(tmp)
            cc.output_file = path.name
            cc.target_cpu = llvm.get_host_cpu_name()
            cc.verbose = False
            exports = []
            for k in _REGISTRY:
                if not k.exported:
                    continue
                for (ret, args), export in zip(k._parsed, k.export_names):
                    sig = _numba_type(ret)(*[_numba_type(a) for a in args])
                    cc.export(export, sig)(k.py_func)
                    exports.append(export)
            cc.export("aot_key", types.int64())(_key_function(_key_int(key)))
            t0, c0 = time.perf_counter(), _cpu_seconds()
            cc.compile()
            built = tmp / path.name
            meta = {
                "key": key,
                "sha256": _sha256(built),
                "exports": exports,
                "target_cpu": cc.target_cpu,
                "python": sys.version.split()[0],
                "numpy": np.__version__,
                "build_wall_s": round(time.perf_counter() - t0, 1),
                "build_cpu_s": round(_cpu_seconds() - c0, 1),  # this process and its compiler children
            }
            (tmp / "manifest.json").write_text(json.dumps(meta, indent=1))
            os.replace(built, path)  # the module first, then the manifest that vouches for it
            os.replace(tmp / "manifest.json", _manifest(path))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        _to_store(path)
        if folder.resolve() == _default_folder():
            _remove_stale(folder, name)
    return path


def _default_folder() -> Path:
    return Path(__file__).resolve().parent / "__pycache__"


def _remove_stale(folder: Path, keep: str) -> None:
    """Remove the modules of other keys from the sources' own folder (older sources of this tree)."""
    for p in folder.glob("_grav_kernels_*"):
        if not p.name.startswith(keep + ".") and not p.name.startswith(keep + "_"):
            with contextlib.suppress(OSError):
                p.unlink()


def _main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m solvers.kernels", description="The AOT kernel module.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="compile the AOT module (foreground)")
    b.add_argument("--dir", type=Path, default=None, help="folder (default: see GRAV_DESIGN_AOT)")
    b.add_argument("--force", action="store_true", help="rebuild even when a valid module exists")
    b.add_argument("--nice", action="store_true", help="lower this process's priority (background builds)")
    sub.add_parser("status", help="print where the module is and whether this process would load it")
    a = ap.parse_args(argv)
    if a.cmd == "status":
        path = module_path()
        print(f"AOT module: {path if path is not None else 'off'}")
        print(f"backend of this process: {backend()}")
        return 0
    if a.nice:
        with contextlib.suppress(OSError):
            os.nice(19)
    t0 = time.perf_counter()
    c0 = time.process_time()
    folder = a.dir if a.dir is not None else aot_folder()
    if a.nice and folder is not None:  # a background build: count it, in case it dies (a crash, a kill)
        attempts = Path(folder) / f"{module_name(aot_key())}.attempts"
        with contextlib.suppress(OSError, ValueError):
            n = int(attempts.read_text()) if attempts.exists() else 0
            attempts.write_text(f"{n + 1}\n")
    existed = None
    with contextlib.suppress(Exception):
        existed = module_path(folder, aot_key()) if folder is not None else None
        existed = existed if existed is not None and existed.is_file() and not a.force else None
    try:
        path = build(folder, force=a.force)
    except Exception as exc:  # a failed build: one notice, a marker so it is not retried
        if folder is not None:
            with contextlib.suppress(OSError):
                (Path(folder) / f"{module_name(aot_key())}.failed").write_text(f"{type(exc).__name__}: {exc}\n")
        _notice(f"the AOT kernel module could not be built ({type(exc).__name__}: {exc}); numba JIT is used.")
        return 1
    if existed is not None and path == existed:
        print(f"up to date: {path}")
    elif _LAST_BUILD.get("source") == "store":
        print(f"took {path.name} from {store_folder()} (built before for the same sources, compiler and CPU)")
    else:
        print(f"built {path} in {time.perf_counter() - t0:.1f} s wall, {time.process_time() - c0:.1f} s CPU")
    if a.nice:  # a background build that worked: its log and count hold nothing to read
        for ext in (".log", ".attempts"):
            with contextlib.suppress(OSError):
                path.with_name(path.name.split(".", 1)[0] + ext).unlink()
    return 0


if __name__ == "__main__":  # run as solvers.kernels (the kernel modules register there, not in __main__)
    from solvers.kernels import _main as _real_main

    sys.exit(_real_main())
