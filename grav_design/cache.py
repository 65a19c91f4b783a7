"""The on-disk cache of per-object precomputations (signed-distance grids).

A designer who nudges a grasp and simulates again should not wait for the object's distance
grid a second time. Grids are stored in a user cache folder, keyed by the mesh content, the
grid parameters and the *code* that computes them (a hash of the solver sources), so an entry
made by another version of the algorithm is never used.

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
    trusted. Entries hold plain arrays (``allow_pickle=False``).
Size
    At most ``$GRAV_DESIGN_CACHE_MAX_MB`` megabytes (default 2048); the least recently used
    entries are removed first (the entry just written is always kept).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from grav_design.errors import GravError

ENV = "GRAV_DESIGN_CACHE"
ENV_MAX_MB = "GRAV_DESIGN_CACHE_MAX_MB"
DEFAULT_MAX_MB = 2048.0
_OFF = {"off", "0", "no", "false", "none", "disable", "disabled"}

#: Solver sources whose content is part of every SDF key ("the code version").
_SDF_SOURCES = ("sdf.py", "geometry.py")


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
    import solvers
    from grav_design import __version__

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
            from grav_design.io.atomic import atomic_path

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
        """Remove the least recently used entries beyond the size limit (never ``keep``)."""
        entries = []
        for p in folder.glob("*.npz"):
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
    """Delete every cache entry; returns how many files were removed."""
    root = cache_dir()
    if root is None or not (root / "sdf").is_dir():
        return 0
    n = 0
    for p in (root / "sdf").iterdir():
        if p.is_file():
            with contextlib.suppress(OSError):
                p.unlink()
                n += 1
    return n


#: The store :func:`solvers.sdf.mesh_sdf` uses by default (installed by grav_design.simulate).
DEFAULT_STORE = SDFStore()
