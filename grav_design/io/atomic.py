"""Atomic file writes: write to a temporary file in the same folder, then rename.

A killed process therefore leaves either the old file or the complete new one, never a
half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path
from typing import Iterator


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    Parameters
    ----------
    path : str or PathLike
        Final destination. Its folder is created if missing.
    suffix : str, optional
        Suffix for the temporary file (some writers, e.g. ``numpy.savez``, pick the format
        from the suffix). Defaults to the destination's own suffixes.

    On an exception the temporary file is removed and ``path`` is left untouched.
    """
    dest = Path(path)
    if dest.is_dir():
        from grav_design.errors import GravError

        raise GravError(f"{dest} is a folder; give a file name to write to.")
    dest.parent.mkdir(parents=True, exist_ok=True)
    if suffix is None:
        suffix = "".join(dest.suffixes) or ".tmp"
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=suffix, dir=dest.parent)
    except PermissionError:  # name the file the user asked for, not the temporary one
        from grav_design.errors import GravError

        raise GravError(f"cannot write {dest}: the folder {dest.parent} is not writable.") from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file 0600; give it the permissions a plain open() would (0666 & ~umask)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode(encoding))


def content_hash(*chunks: bytes | str, length: int = 16) -> str:
    """SHA-256 hex digest (first ``length`` characters) of the concatenated chunks."""
    h = hashlib.sha256()
    for c in chunks:
        h.update(c.encode("utf-8") if isinstance(c, str) else c)
    return h.hexdigest()[:length]
