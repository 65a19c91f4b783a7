"""Reload the object a GraV (or a grasp file, or a batch job) was made with, from its record.

One function, one policy, for every caller (analysis, layout, export, pictures, grasp files,
batch workers):

* **No record** (a free-hand GraV, a grasp without object): :func:`object_from_metadata`
  returns None; nothing was grasped, so every caller can go on.
* **The source cannot be loaded** (the record names no source, the file was moved or deleted,
  the built-in is unknown): :class:`ObjectMissing`, one sentence naming the source.
* **The content hash differs** from the recorded one (the file was edited since):
  :class:`ObjectChanged`, one sentence with both hashes. The hash is always checked when the
  record has one.

Both are :class:`~grav_design.errors.GravError`, so a caller that needs the object (analysis,
``grav export --object-out``, loading a grasp file, a batch job) simply lets the sentence
through. Only callers that can do their job without the object catch them, and say so: a
picture is drawn without the object mesh (a note gives the sentence), and the layout places
widgets in the air only when the object is missing (``ObjectMissing``; a changed object is
still an error there, since the GraV describes another object).
"""

from __future__ import annotations

import os
from typing import Any, Mapping

from grav_design.errors import GravError
from grav_design.objects.api import get_object
from grav_design.objects.types import GraspObject


class ObjectMissing(GravError):
    """The recorded object cannot be loaded (no source, file moved or deleted, unknown built-in)."""


class ObjectChanged(GravError):
    """The recorded object loads, but its content hash is not the recorded one."""


def reload_object(
    source: str | os.PathLike,
    units: str | None = None,
    content_hash: str | None = None,
    *,
    what: str = "GraV's object",
    since: str = "the GraV was simulated",
) -> GraspObject:
    """Load a recorded object and check it is the one that was recorded.

    Parameters
    ----------
    source : str or PathLike
        ``"builtin:<name>[:params]"`` or a mesh file path (the object's ``source``).
    units : {"mm", "cm", "m"}, optional
        Unit the mesh file was read in (ignored for built-ins).
    content_hash : str, optional
        The recorded :attr:`GraspObject.content_hash`; checked when given.
    what, since : str
        Words of the sentences: "cannot reload the {what} from ...", "has changed since {since}".

    Raises
    ------
    ObjectMissing, ObjectChanged
        See the module docstring.
    """
    src = os.fspath(source)
    builtin = src.startswith("builtin:")
    try:
        obj = get_object(src, units=None if builtin else units)
    except GravError as exc:
        raise ObjectMissing(f"cannot reload the {what} from '{src}': {str(exc).rstrip('.')}.") from None
    if content_hash and obj.content_hash != content_hash:
        raise ObjectChanged(
            f"the object '{src}' has changed since {since} (content hash {obj.content_hash} instead "
            f"of {content_hash}); pass the original object."
        )
    return obj


def object_from_metadata(grav_or_metadata: Any, units: str | None = None) -> GraspObject | None:
    """The object of a GraV, from ``metadata["object"]`` (``source``, ``units``, ``hash``).

    Parameters
    ----------
    grav_or_metadata : GraV or its metadata dict
    units : str, optional
        Overrides the recorded unit of a mesh file.

    Returns
    -------
    GraspObject, or None when the GraV records no object (free hand).

    Raises
    ------
    ObjectMissing, ObjectChanged
        See the module docstring (a record without ``source`` is ``ObjectMissing``).
    """
    meta = getattr(grav_or_metadata, "metadata", grav_or_metadata) or {}
    rec = meta.get("object") if isinstance(meta, Mapping) else None
    if not rec:
        return None
    src = rec.get("source") if isinstance(rec, Mapping) else None
    if not src:
        raise ObjectMissing(
            "this GraV does not record its object's source (metadata object.source), so the object "
            "cannot be reloaded; pass the object explicitly."
        )
    return reload_object(str(src), units=units or rec.get("units"), content_hash=rec.get("hash"))
