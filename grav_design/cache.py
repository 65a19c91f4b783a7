"""The on-disk cache of per-object precomputations.

A designer who nudges a grasp and simulates again should not wait for work already done. Five
kinds of entry are stored in a user cache folder, each keyed by everything its result depends
on, including the *code* that computes it (a hash of the sources, plus the versions of the
libraries whose algorithms shape the result), so an entry made by another version is never used:

``sdf/``
    An object's signed-distance grid (:class:`SDFStore`): mesh content, grid parameters,
    ``solvers/sdf.py`` + ``geometry.py``.
``objects/``
    A built-in object (:func:`grav_design.objects.builtin_object`: name and parameters; the
    sources of ``grav_design/objects`` and the trimesh and manifold3d versions) or a mesh file
    as read and cleaned (:func:`grav_design.objects.load_object`: resolved path, SHA-256 of the
    bytes, unit, name, ``auto``; the trimesh, scipy and networkx versions): vertices, faces,
    face groups, frames, description and hash.
``grasps/``
    A template grasp (:func:`grav_design.grasp.grasp_from_template`): the object's content,
    name and frames, the full hand spec, the template and every option; the sources of
    ``grav_design/grasp``, ``grav_design/hand`` and ``grav_design/objects`` and the versions of
    trimesh, python-fcl, scipy, numpy and rtree.
``checks/``
    The start-pose penetration check of :func:`grav_design.simulate.simulate` (hand spec,
    object, wrist pose, angles, tolerance; the same code and libraries as ``grasps/``).
``palms/``
    The palm's convex polytope of a simulation (``solvers.sdf.ConvexPolytope``): the palm
    vertices' bits; ``solvers/sdf.py`` and the scipy and numpy versions (qhull).

With all five warm, ``grav-design simulate`` of a built-in object and a template grasp does not
import trimesh, scipy.spatial, networkx or manifold3d (python-fcl stays: the simulation's
near-threshold exact settlement uses it).

Where
    ``$GRAV_DESIGN_CACHE`` if set (a folder), else ``$XDG_CACHE_HOME/grav_design``, else
    ``~/.cache/grav_design``. ``GRAV_DESIGN_CACHE=off`` (or ``0``, ``no``, ``false``, ``none``)
    disables it; so does ``grav-design --no-cache COMMAND`` (which sets that variable for the
    command and the worker processes it starts).
Safety
    An entry is written to a temporary file and renamed into place, so concurrent writers of
    the same entry (two batch workers) each leave a complete file; the last rename wins and
    both wrote the same content. An entry that cannot be read, or whose stored key is not the
    one asked for, is ignored, deleted and rebuilt, with a one-line notice on stderr — never
    trusted. Entries hold plain arrays and JSON text (``allow_pickle=False``).
Size
    At most ``$GRAV_DESIGN_CACHE_MAX_MB`` megabytes (default 2048) over all kinds; the least
    recently used entries are removed first (the entry just written is always kept).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import zipfile
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, TypeVar

import numpy as np

import solvers
from grav_design import __version__
from grav_design.errors import GravError
from grav_design.io.atomic import atomic_path
from grav_design.jsonable import json_default

ENV = "GRAV_DESIGN_CACHE"
ENV_MAX_MB = "GRAV_DESIGN_CACHE_MAX_MB"
DEFAULT_MAX_MB = 2048.0
_OFF = {"off", "0", "no", "false", "none", "disable", "disabled"}

#: Solver sources whose content is part of every SDF key ("the code version").
_SDF_SOURCES = ("sdf.py", "geometry.py")

#: The entry kinds (sub-folders) of the cache.
KINDS = ("sdf", "objects", "grasps", "checks", "palms")

T = TypeVar("T")


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is disabled."""
    value = os.environ.get(ENV)
    if value is not None:
        if value.strip().lower() in _OFF or not value.strip():
            return None
        return Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "grav_design"


def disable() -> None:
    """Turn the cache off for this process and the processes it starts."""
    os.environ[ENV] = "off"


def _max_bytes() -> float:
    try:
        mb = float(os.environ.get(ENV_MAX_MB, DEFAULT_MAX_MB))
    except ValueError:
        mb = DEFAULT_MAX_MB
    return max(mb, 0.0) * 1e6


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the solver sources that compute cached grids (plus the package version)."""
    h = hashlib.sha256(__version__.encode())
    folder = Path(solvers.__file__).resolve().parent
    for name in _SDF_SOURCES:
        h.update((folder / name).read_bytes())
    return h.hexdigest()[:16]


def _notice(text: str) -> None:
    print(f"notice: {text}", file=sys.stderr)


class SDFStore:
    """Persistent store for :func:`solvers.sdf.mesh_sdf` (its ``store`` protocol).

    ``load(key)`` returns ``(origin, spacing, values, band)`` or None; ``save(key, ...)``
    writes an entry. ``folder`` None means the default :func:`cache_dir` (re-read at each
    call, so ``GRAV_DESIGN_CACHE`` set later still applies).
    """

    def __init__(self, folder: str | os.PathLike | None = None):
        self._folder = None if folder is None else Path(folder)

    def _path(self, key: str) -> Path | None:
        root = self._folder if self._folder is not None else cache_dir()
        if root is None:
            return None
        return root / "sdf" / f"{code_version()}-{key[:40]}.npz"

    def load(self, key: str):
        path = self._path(key)
        if path is None or not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["key"]) != key or str(z["code"]) != code_version():
                    raise ValueError("its key belongs to another grid")
                origin = np.array(z["origin"], dtype=np.float64).reshape(3)
                spacing = float(z["spacing"])
                band = float(z["band"])
                values = np.ascontiguousarray(z["values"], dtype=np.float64)
            if values.ndim != 3 or not (np.isfinite(origin).all() and spacing > 0 and band > 0):
                raise ValueError("its arrays are malformed")
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            _notice(f"ignoring the unreadable cache entry {path.name} ({exc}); rebuilding it.")
            with contextlib.suppress(OSError):
                path.unlink()
            return None
        with contextlib.suppress(OSError):
            os.utime(path)  # least-recently-used order for pruning
        return origin, spacing, values, band

    def save(self, key: str, origin, spacing: float, values, band: float) -> None:
        path = self._path(key)
        if path is None:
            return
        try:
            # atomic_path: temporary file + rename, and a killed writer's leftover is removed next time
            with atomic_path(path, suffix=".npz") as tmp:
                np.savez(
                    tmp,
                    key=np.array(key),
                    code=np.array(code_version()),
                    origin=np.asarray(origin, np.float64),
                    spacing=np.float64(spacing),
                    values=np.asarray(values, np.float64),
                    band=np.float64(band),
                )
            self._prune(path.parent, keep=path)
        except (OSError, GravError) as exc:  # a full or read-only cache never fails the computation
            _notice(
                f"could not write the cache entry {path.name} ({getattr(exc, 'strerror', None) or exc}); continuing without it."
            )

    @staticmethod
    def _prune(folder: Path, keep: Path) -> None:
        _prune(folder.parent, keep)


def _prune(root: Path, keep: Path) -> None:
    """Remove the least recently used entries (of every kind under ``root``) beyond the size
    limit (never ``keep``)."""
    entries = []
    for kind in KINDS:
        for p in (root / kind).glob("*.npz"):
            if p.name.startswith(".") or p == keep:
                continue
            with contextlib.suppress(OSError):
                st = p.stat()
                entries.append((st.st_mtime, st.st_size, p))
    total = sum(e[1] for e in entries) + keep.stat().st_size
    limit = _max_bytes()
    for _, size, p in sorted(entries, key=lambda e: e[0]):
        if total <= limit:
            break
        with contextlib.suppress(OSError):
            p.unlink()
            total -= size


def clear() -> int:
    """Delete every cache entry (of every kind); returns how many files were removed."""
    root = cache_dir()
    if root is None:
        return 0
    n = 0
    for kind in KINDS:
        if not (root / kind).is_dir():
            continue
        for p in (root / kind).iterdir():
            if p.is_file():
                with contextlib.suppress(OSError):
                    p.unlink()
                    n += 1
    return n


# --- result entries (objects, grasps, checks) -------------------------------------------------
_PACKAGE = Path(__file__).resolve().parent


def _normal(name: str) -> str:
    import re

    return re.sub(r"[-_.]+", "_", name).lower()


@lru_cache(maxsize=1)
def _installed() -> dict[str, str]:
    """Normalised distribution name -> version, from the ``NAME-VERSION.dist-info`` (or
    ``.egg-info``) folder names on ``sys.path``, the first one winning as for imports: one
    directory listing per path entry instead of importing ``importlib.metadata`` (20-40 ms)."""
    found: dict[str, str] = {}
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for n in names:
            for suffix in (".dist-info", ".egg-info"):
                if n.endswith(suffix):
                    name, sep, version = n[: -len(suffix)].partition("-")
                    if sep:
                        found.setdefault(_normal(name), version.split("-py")[0])
    return found


@lru_cache(maxsize=None)
def library_version(dist: str) -> str:
    """The installed version of a distribution (``"absent"`` when none is found on
    ``sys.path``), read from its metadata folder's name without importing it."""
    return _installed().get(_normal(dist), "absent")


@lru_cache(maxsize=None)
def source_version(parts: tuple[str, ...], libraries: tuple[str, ...] = ()) -> str:
    """Hash of the package version, the named sources and the named libraries' versions: the
    "code version" of a result entry.

    ``parts`` are paths relative to the ``grav_design`` package (``"solvers/..."``: relative to
    the ``solvers`` package): a ``.py`` file, or a folder (every ``.py`` file in it, sorted).
    ``libraries`` are distribution names (``"trimesh"``).
    """
    h = hashlib.sha256(__version__.encode())
    for part in parts:
        if part.startswith("solvers/"):
            base, rel = Path(solvers.__file__).resolve().parent, part[len("solvers/") :]
        else:
            base, rel = _PACKAGE, part
        path = base / rel
        files = sorted(path.glob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(part.encode() + b"/" + f.name.encode() + b"\0")
            h.update(f.read_bytes())
    for lib in libraries:
        h.update(f"{lib}=={library_version(lib)}".encode())
    return h.hexdigest()[:16]


def key_of(parts: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of a JSON description of a result's inputs (sorted keys; numbers exact)."""
    text = json.dumps(parts, sort_keys=True, default=json_default, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def exact_floats(a) -> str:
    """Hex of the little-endian float64 bytes of an array: a key part equal only for equal bits."""
    return np.ascontiguousarray(a, dtype="<f8").tobytes().hex()


class ResultStore:
    """Entries of one kind (``objects``, ``grasps``, ``checks``): named arrays plus a JSON
    document, keyed by :func:`key_of` of the inputs, under a code version.

    ``load(key, decode)`` returns ``decode(arrays, doc)``, or None when there is no usable entry:
    an entry that cannot be read, whose stored key or code version is not the one asked for,
    or that ``decode`` refuses (ValueError, KeyError, TypeError, IndexError, GravError), is
    deleted with a one-line notice. ``save(key, arrays, doc)`` writes one atomically; a full or
    read-only cache only says so. Both do nothing when the cache is disabled.
    """

    def __init__(self, kind: str, code: Callable[[], str], folder: str | os.PathLike | None = None):
        if kind not in KINDS:
            raise ValueError(f"unknown cache kind {kind!r}")
        self.kind = kind
        self._code = code
        self._folder = None if folder is None else Path(folder)

    def _root(self) -> Path | None:
        return self._folder if self._folder is not None else cache_dir()

    def path(self, key: str) -> Path | None:
        """The file of the entry ``key`` (None when the cache is disabled)."""
        root = self._root()
        if root is None:
            return None
        return root / self.kind / f"{self._code()}-{key[:40]}.npz"

    def load(self, key: str, decode: Callable[[dict[str, np.ndarray], Any], T]) -> T | None:
        path = self.path(key)
        if path is None or not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["key"]) != key or str(z["code"]) != self._code():
                    raise ValueError("its key belongs to another entry")
                doc = json.loads(str(z["doc"]))
                arrays = {name[2:]: np.array(z[name]) for name in z.files if name.startswith("a_")}
            result = decode(arrays, doc)
        except (OSError, ValueError, KeyError, TypeError, IndexError, EOFError, zipfile.BadZipFile, GravError) as exc:
            _notice(f"ignoring the unreadable cache entry {self.kind}/{path.name} ({exc}); rebuilding it.")
            with contextlib.suppress(OSError):
                path.unlink()
            return None
        with contextlib.suppress(OSError):
            os.utime(path)  # least-recently-used order for pruning
        return result

    def save(self, key: str, arrays: Mapping[str, np.ndarray], doc: Any) -> None:
        path = self.path(key)
        if path is None:
            return
        try:
            text = json.dumps(doc, allow_nan=True)
            members: dict[str, Any] = {"key": np.array(key), "code": np.array(self._code()), "doc": np.array(text)}
            members.update({f"a_{name}": np.asarray(a) for name, a in arrays.items()})
            with atomic_path(path, suffix=".npz") as tmp:
                np.savez(tmp, **members)
            _prune(path.parent.parent, keep=path)
        except (OSError, GravError) as exc:  # a full or read-only cache never fails the computation
            _notice(
                f"could not write the cache entry {self.kind}/{path.name} "
                f"({getattr(exc, 'strerror', None) or exc}); continuing without it."
            )


def json_exact(doc: Any) -> bool:
    """True when ``doc`` comes back from JSON equal and of the same types (dicts, lists, str,
    int, float, bool, None; no tuples, numpy scalars or NaN): only such documents are cached, so
    a hit gives exactly what the computation gave."""
    try:
        back = json.loads(json.dumps(doc, allow_nan=False))
    except (TypeError, ValueError):
        return False
    return _same(doc, back)


def _same(a: Any, b: Any) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(isinstance(k, str) and _same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(a == b)


def names_of(items: Iterable[str]) -> list[str]:
    """Sorted list of strings (a key part for an unordered set of names)."""
    return sorted(str(i) for i in items)


#: The store :func:`solvers.sdf.mesh_sdf` uses by default (installed by grav_design.simulate).
DEFAULT_STORE = SDFStore()
