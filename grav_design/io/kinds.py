"""What kind of grav_design (or other) file a file is, for "this is a grasp, not a GraV" sentences.

:func:`describe_file` reads at most a few kilobytes and never parses a whole file; loaders
call :func:`wrong_kind` when a file is not what they expect, so that every command given
the wrong kind of file says what the file actually is.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from grav_design.errors import GravError, clip

#: JSON ``"format"`` markers of grav_design's own files -> what to call them.
FORMAT_NAMES = {
    "grav_design.grasp/1": "a grasp file",
    "grav_design.hand/1": "a hand spec",
    "grav_design.analysis/1": "an analysis file",
    "grav_design.demo/1": "a demo summary",
    "grav_design.grav/1": "a GraV file",
}

_FORMAT_RE = re.compile(rb'"format"\s*:\s*"(grav_design\.[a-z_]+/\d+)"')


def describe_bytes(head: bytes) -> str | None:
    """A short name ("a grasp file", "a PNG image", ...) of a file from its first bytes, or None."""
    if head.startswith(b"\x89PNG"):
        return "a PNG image"
    if head.startswith(b"PK\x03\x04"):
        return "a ZIP archive (a .grav.npz GraV file is one)"
    if head.startswith(b"\x93NUMPY"):
        return "a NumPy .npy array"
    if head.startswith(b"glTF"):
        return "a GLB mesh"
    if head.startswith(b"ply"):
        return "a PLY mesh"
    if head.startswith(b"%PDF"):
        return "a PDF document"
    if head.lstrip().startswith(b"solid"):
        return "an ASCII STL mesh"
    if head.startswith(b"\x80") and len(head) > 1 and head[1] in range(2, 6):
        return "a Python pickle (never loaded)"
    m = _FORMAT_RE.search(head)
    if m:
        return FORMAT_NAMES.get(m.group(1).decode(), None)
    text = head.lstrip()[:64].lower()
    if text.startswith(b"<!doctype html") or text.startswith(b"<html"):
        return "an HTML page"
    if text.startswith(b"{") and b'"widgets"' in head:
        return "a widget file"
    if text.startswith(b"{") and b'"hand_length_m"' in head:
        return "a hand spec"
    if b"job_id,status" in head[:64]:
        return "a batch manifest (CSV)"
    return None


def describe_file(path: str | os.PathLike) -> str | None:
    """A short name of what ``path`` holds (see :func:`describe_bytes`), or None when unknown."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    kind = describe_bytes(head)
    if head.lstrip()[:1] == b"{":
        kind = _json_kind(p) or kind
    if kind and kind.startswith("a ZIP archive"):
        import zipfile

        try:
            with zipfile.ZipFile(p) as z:
                names = set(z.namelist())
        except (zipfile.BadZipFile, OSError, ValueError):
            return kind
        if "format.npy" in names and "points.npy" in names:
            return "a GraV file"
        if any(n.endswith(".npy") for n in names):
            return "a NumPy .npz archive"
    return kind


def _json_kind(p: Path) -> str | None:
    """The kind of a small JSON file from its top-level keys (None if it is not one we know)."""
    import json

    try:
        if p.stat().st_size > 16 * 1024 * 1024:
            return None
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return kind_of_data(data)


def kind_of_data(data: object) -> str | None:
    """The kind of a parsed user file from its top-level keys ("a grasp file", ...), or None."""
    if not isinstance(data, dict):
        return None
    fmt = data.get("format")
    if isinstance(fmt, str) and fmt in FORMAT_NAMES:
        return FORMAT_NAMES[fmt]
    if "widgets" in data and "objective" in data:
        return "a layout file"
    if "widgets" in data:
        return "a widget file"
    if "hand_length_m" in data:
        return "a hand spec"
    if "wrist_pose" in data and "angles_deg" in data:
        return "a grasp file"
    if "jobs" in data or ("objects" in data and "grasps" in data):
        return "a batch spec"
    return None


def check_data_kind(data: object, source: str, expected: str) -> None:
    """Refuse parsed data that is recognisably another kind of file than ``expected``."""
    kind = kind_of_data(data)
    if kind is not None and kind != expected:
        raise GravError(f"{clip(source)} is {kind}, not {expected}.")


def wrong_kind(path: str | os.PathLike, expected: str, command_hint: str = "") -> str | None:
    """The sentence "X is <kind>, not <expected>" when ``path`` is recognisably another kind of
    file, else None. ``expected`` is like "a GraV file"."""
    kind = describe_file(path)
    if kind is None or kind == expected:
        return None
    return f"{clip(path)} is {kind}, not {expected}{command_hint}."
