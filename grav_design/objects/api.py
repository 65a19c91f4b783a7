"""One entry point for "an object the user named": a built-in name or a mesh file path."""

from __future__ import annotations

import os
from pathlib import Path

from grav_design.errors import GravError
from grav_design.io.userfile import user_path_exists
from grav_design.objects.builtin import _ALIASES, BUILTIN_OBJECTS, builtin_object
from grav_design.objects.loader import MESH_FORMATS, check_units, load_object
from grav_design.objects.types import GraspObject


def parse_builtin_spec(text: str) -> tuple[str, dict[str, float]] | None:
    """Split ``"cylinder:radius_mm=20,height_mm=100"`` (optionally prefixed ``builtin:``) into
    ``("cylinder", {"radius_mm": 20.0, "height_mm": 100.0})``; None if it names no built-in."""
    s = text.strip()
    if s.lower().startswith("builtin:"):
        s = s[len("builtin:") :]
    name, _, rest = s.partition(":")
    key = _ALIASES.get(name.strip().lower(), name.strip().lower())
    if key not in BUILTIN_OBJECTS:
        return None
    params: dict[str, float] = {}
    for item in filter(None, (p.strip() for p in rest.split(","))):
        k, eq, v = item.partition("=")
        if not eq:
            raise GravError(f"built-in parameter '{item}' must be written key=value (e.g. radius_mm=20).")
        try:
            params[k.strip()] = float(v)
        except ValueError:
            raise GravError(f"built-in parameter '{k.strip()}' must be a number of millimetres, got '{v}'.") from None
    return key, params


def get_object(name_or_path: str | os.PathLike | GraspObject, units: str | None = None) -> GraspObject:
    """A built-in object by name, or a mesh file by path.

    Parameters
    ----------
    name_or_path : str, PathLike or GraspObject
        A built-in name (``"knife"``, ``"builtin:mug"``, ``"cylinder:radius_mm=20,height_mm=100"``)
        or the path of an OBJ/STL/PLY/GLB/GLTF/OFF file. A GraspObject is returned unchanged.
    units : {"mm", "cm", "m"}, optional
        Unit of a mesh file (see :func:`load_object`); ignored for built-ins.

    Raises
    ------
    GravError
        Unknown name (the sentence lists the built-ins), or any loader refusal.

    Examples
    --------
    >>> import grav_design as gd
    >>> knife = gd.get_object("knife")
    >>> knife
    GraspObject('knife', 310×16×48 mm, 496 faces, frames=['handle', 'blade_pinch'])
    >>> round(knife.frame("handle").width_m * 1000)  # the handle is 16 mm thick
    16
    >>> gd.get_object("cylinder:radius_mm=20,height_mm=100")
    GraspObject('cylinder', 40×40×100 mm, 508 faces, frames=['body'])
    """
    units = check_units(units)
    if isinstance(name_or_path, GraspObject):
        return name_or_path
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise GravError(f"an object must be a built-in name or a mesh file path, got {type(name_or_path).__name__}.")
    text = os.fspath(name_or_path)
    p = Path(text)
    exists = user_path_exists(p, "object")
    if isinstance(name_or_path, str) and not exists:
        spec = parse_builtin_spec(text)
        if spec is not None:
            return builtin_object(spec[0], **spec[1])
    if exists or p.suffix.lower() in MESH_FORMATS or os.sep in text:
        return load_object(p, units=units)
    raise GravError(
        f"unknown object '{text}'; use a mesh file path (OBJ, STL, PLY, GLB, GLTF, OFF) or one of: "
        f"{', '.join(BUILTIN_OBJECTS)}."
    )
