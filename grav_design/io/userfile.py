"""Reading the text files a user writes (hand specs, widget lists, batch specs, grasp files).

Every loader of such a file goes through :func:`read_json` / :func:`read_yaml` (or
:func:`read_text` and :func:`parse_json` / :func:`parse_yaml` for text it has already), so
that every one of them refuses, with one sentence:

* a missing file, a folder, an unreadable file;

* a file larger than :data:`MAX_TEXT_BYTES` or that is not UTF-8 text;
* JSON ``NaN`` / ``Infinity`` and YAML ``.nan`` / ``.inf`` anywhere (every number a user
  gives must be finite; strings such as ``"Infinity"`` are refused by the models that read
  numbers, which forbid non-finite values);
* nesting deeper than :data:`MAX_DEPTH` levels;
* content that expands to more than :data:`MAX_VALUES` values: YAML anchors and aliases
  share one object in memory but every alias counts, so a 500-byte "billion laughs" spec is
  refused in milliseconds instead of being expanded.
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
from pathlib import Path
from typing import Any

from grav_design.errors import GravError, clip, quote
from grav_design.io.kinds import describe_file

#: Largest user text file (hand spec, widget list, batch spec, grasp file) read, bytes.
MAX_TEXT_BYTES = 16 * 1024 * 1024
#: Most values (scalars, list items, mapping entries; every YAML alias counted) a file may expand to.
MAX_VALUES = 200_000
#: Deepest nesting of lists / mappings.
MAX_DEPTH = 64

#: ``stat`` errors that mean "nothing usable there" (as :meth:`pathlib.Path.exists` treats them).
_ABSENT = (errno.ENOENT, errno.ENOTDIR, errno.EBADF, errno.ELOOP)


def path_kind(path: str | os.PathLike, what: str) -> str | None:
    """``"file"``, ``"dir"``, ``"other"`` or None (nothing there) for a path a user typed.

    Unlike :meth:`pathlib.Path.exists` / ``is_file``, a path the system refuses to look up
    (a name too long, no permission, ...) is one sentence naming ``what`` (for example
    "objects entry") and the clipped path, never an ``OSError``.
    """
    try:
        st = os.stat(path)
    except ValueError:  # an embedded NUL: no such file can exist
        return None
    except OSError as exc:
        if exc.errno in _ABSENT:
            return None
        reason = (exc.strerror or type(exc).__name__).lower()
        raise GravError(f"the {what} '{clip(os.fspath(path), 80)}' cannot be used as a path ({reason}).") from None
    if stat.S_ISREG(st.st_mode):
        return "file"
    return "dir" if stat.S_ISDIR(st.st_mode) else "other"


def is_user_file(path: str | os.PathLike, what: str) -> bool:
    """``Path(path).is_file()`` for a path a user typed (see :func:`path_kind`)."""
    return path_kind(path, what) == "file"


def user_path_exists(path: str | os.PathLike, what: str) -> bool:
    """``Path(path).exists()`` for a path a user typed (see :func:`path_kind`)."""
    return path_kind(path, what) is not None


def read_text(path: str | os.PathLike, what: str) -> str:
    """The UTF-8 text of a user file (``what`` names it in the sentence: "hand file", ...)."""
    p = Path(path)
    if not p.exists():
        raise GravError(f"{what} not found: {clip(p)}.")
    if p.is_dir():
        raise GravError(f"expected a {what} but got a folder: {clip(p)}.")
    try:
        size = p.stat().st_size
        if size > MAX_TEXT_BYTES:
            raise GravError(
                f"{what} {clip(p)} is {size / 1e6:.1f} MB; files of this kind are at most {MAX_TEXT_BYTES / 1e6:.0f} MB."
            )
        with open(p, "rb") as fh:
            raw = fh.read(MAX_TEXT_BYTES + 1)
    except OSError as exc:
        raise GravError(f"{what} {clip(p)} cannot be read ({exc.strerror or type(exc).__name__}).") from None
    if len(raw) > MAX_TEXT_BYTES:
        raise GravError(
            f"{what} {clip(p)} is larger than {MAX_TEXT_BYTES / 1e6:.0f} MB, the limit for files of this kind."
        )
    if b"\x00" in raw[:8192]:
        raise GravError(_not_text(p, what, "a binary file, not text"))
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise GravError(_not_text(p, what, "not UTF-8 text")) from None


def _not_text(p: Path, what: str, why: str) -> str:
    kind = describe_file(p)
    if kind:
        return f"{clip(p)} is {kind}, not a {what}."
    return f"{what} {clip(p)} is {why}."


def _constant(name: str) -> Any:
    raise _NonFinite(name)


class _NonFinite(ValueError):
    pass


def parse_json(text: str, source: str) -> Any:
    """Parse JSON text of the user file ``source``; refuses NaN/Infinity and bombs (see module doc)."""
    try:
        data = json.loads(text, parse_constant=_constant)
    except _NonFinite as exc:
        raise GravError(f"{clip(source)} holds {exc.args[0]}; every number must be finite.") from None
    except json.JSONDecodeError as exc:
        raise GravError(
            f"{clip(source)} is not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})."
        ) from None
    except RecursionError:
        raise GravError(f"{clip(source)} nests lists or objects more than {MAX_DEPTH} levels deep.") from None
    check_tree(data, source)
    return data


def read_json(path: str | os.PathLike, what: str) -> Any:
    """The parsed JSON of the user file ``path``; ``what`` names it in every sentence
    ("blocker file", "grasp file", ...). Bounded and finite as :func:`parse_json`."""
    p = Path(path)
    return parse_json(read_text(p, what), f"{what} {p}")


def read_yaml(path: str | os.PathLike, what: str) -> Any:
    """The parsed YAML of the user file ``path`` (see :func:`read_json`)."""
    p = Path(path)
    return parse_yaml(read_text(p, what), f"{what} {p}")


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text (safe loader) of the user file ``source``; bounded as :func:`parse_json`."""
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: about 20 times faster on large files
    try:
        data = yaml.load(text, Loader=loader)  # noqa: S506 - a safe loader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise GravError(f"{clip(source)} is not valid YAML{where}.") from None
    except RecursionError:
        raise GravError(f"{clip(source)} nests lists or mappings more than {MAX_DEPTH} levels deep.") from None
    check_tree(data, source)
    return data


def check_tree(data: Any, source: str, max_values: int = MAX_VALUES, max_depth: int = MAX_DEPTH) -> None:
    """Refuse data that expands to more than ``max_values`` values, nests deeper than
    ``max_depth`` or holds a non-finite float (one sentence naming where)."""
    count = 0
    stack: list[tuple[Any, int, tuple]] = [(data, 0, ())]
    while stack:
        node, depth, path = stack.pop()
        count += 1
        if count > max_values:
            raise GravError(
                f"{clip(source)} expands to more than {max_values} values (YAML anchors and aliases count "
                "once per use); split it or write the values out."
            )
        if depth > max_depth:
            raise GravError(f"{clip(source)} nests lists or mappings more than {max_depth} levels deep.")
        if isinstance(node, float):
            if not math.isfinite(node):
                where = ".".join(str(p) for p in path) or "the top level"
                raise GravError(
                    f"{clip(source)} holds a non-finite number ({node}) at {clip(where, 80)}; every number must be finite."
                )
        elif isinstance(node, dict):
            count += len(node)
            if count > max_values:
                continue  # refused at the next pop
            for k, v in node.items():
                stack.append((v, depth + 1, path + (k,) if len(path) < 8 else path))
        elif isinstance(node, (list, tuple)):
            count += len(node)
            if count > max_values:
                continue  # refused at the next pop
            for i, v in enumerate(node):
                stack.append((v, depth + 1, path + (i,) if len(path) < 8 else path))


def load_small_npy(path: str | os.PathLike, what: str, max_items: int = 100_000):
    """A small numeric ``.npy`` array a user gives (e.g. joint positions), checked from its
    header before any data is read: at most ``max_items`` numbers, sizes that agree with the
    file, no object arrays, every value finite."""
    import numpy as np
    from numpy.lib import format as npformat

    p = Path(path)
    try:
        with open(p, "rb") as fh:
            version = npformat.read_magic(fh)
            reader = npformat.read_array_header_1_0 if version == (1, 0) else npformat.read_array_header_2_0
            shape, fortran, dtype = reader(fh)
            header = fh.tell()
        size = p.stat().st_size
    except (ValueError, OSError, EOFError) as exc:
        raise GravError(f"{clip(p)} is not a readable .npy array ({' '.join(str(exc).split())[:120]}).") from None
    n = 1
    for d in shape:
        n *= int(d)
    if dtype.hasobject or dtype.kind not in "fiu":
        raise GravError(f"{clip(p)} holds {dtype} values; a {what} holds plain numbers.")
    if n > max_items:
        raise GravError(f"{clip(p)} declares {n:,} numbers; a {what} holds at most {max_items:,}.")
    if header + n * dtype.itemsize != size:
        raise GravError(
            f"{clip(p)} is a truncated or corrupt .npy array (its header declares {n * dtype.itemsize:,} bytes, the file holds {max(size - header, 0):,})."
        )
    arr = np.load(p, allow_pickle=False)
    if not np.all(np.isfinite(arr)):
        raise GravError(f"{clip(p)} holds NaN or infinite values; every number must be finite.")
    return arr


def number_field(value: Any, what: str) -> float:
    """``value`` as a float, or one sentence naming the field ``what`` ("the grasp file's
    'validity.mu'") when it is not a finite number (strings, booleans, lists are refused)."""
    if not isinstance(value, bool) and isinstance(value, (int, float)):
        try:
            if math.isfinite(value):
                return float(value)
        except OverflowError:  # an integer beyond float range
            pass
    raise GravError(f"{what} must be a finite number, got {quote(value)}.")


def typed_field(value: Any, types: type | tuple[type, ...], what: str, expected: str) -> Any:
    """``value`` unchanged when it is an instance of ``types``; otherwise one sentence naming the
    field ``what`` and the ``expected`` type in words ("a list of strings")."""
    if isinstance(value, types) and not (isinstance(value, bool) and bool not in _as_tuple(types)):
        return value
    raise GravError(f"{what} must be {expected}, got {quote(value)}.")


def _as_tuple(types: type | tuple[type, ...]) -> tuple[type, ...]:
    return types if isinstance(types, tuple) else (types,)
