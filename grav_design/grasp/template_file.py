"""Read and check the grasp-template data file (``feix_templates.json``, shipped in the package).

:func:`read_template_records` returns one plain record per template, its keys the fields of
:class:`grav_design.grasp.templates.GraspTemplate` (plus ``citations``); a file that is not as
described raises :class:`~grav_design.errors.GravError` with one sentence naming the record and
the field. Angles stay in degrees here; :mod:`grav_design.grasp.templates` converts them.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

from grav_design.errors import GravError
from grav_design.hand.names import DOFS, FINGERS

#: The data file inside the package grav_design.grasp.
DATA_FILE = "feix_templates.json"

_TEXT = {"name", "feix_name", "grasp_type", "opposition", "thumb", "vf2", "vf3", "kind", "thumb_target", "description"}
_CHOICES = {
    "grasp_type": ("power", "intermediate", "precision"),
    "opposition": ("palm", "pad", "side"),
    "thumb": ("abducted", "adducted"),
    "kind": ("wrap", "hook", "pinch", "lateral", "adduction"),
}
_ANGLES = ("open_deg", "closed_deg", "rest_deg")
_NUMBERS = ("mcp_pip_ratio", "axis_tilt_deg")
FIELDS = ("feix_number", *sorted(_TEXT), "roles", "size_mm", *_ANGLES, *_NUMBERS, "citations")


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_record(rec: Any, where: str, references: dict) -> None:
    """Raise GravError (one sentence) unless ``rec`` is a complete, valid template record."""
    if not isinstance(rec, dict):
        raise GravError(f"{where} is not a JSON object.")
    missing = [k for k in FIELDS if k not in rec]
    if missing:
        raise GravError(f"{where} lacks the field(s) {', '.join(missing)}.")
    unknown = sorted(set(rec) - set(FIELDS))
    if unknown:
        raise GravError(f"{where} has unknown field(s) {', '.join(unknown)}; the fields are {', '.join(FIELDS)}.")
    if not isinstance(rec["feix_number"], int) or isinstance(rec["feix_number"], bool):
        raise GravError(f"{where}: feix_number must be an integer, not {rec['feix_number']!r}.")
    for k in sorted(_TEXT):
        if not isinstance(rec[k], str):
            raise GravError(f"{where}: {k} must be a string, not {rec[k]!r}.")
    for k, allowed in _CHOICES.items():
        if rec[k] not in allowed:
            raise GravError(f"{where}: {k} '{rec[k]}' is not one of {', '.join(allowed)}.")
    roles = rec["roles"]
    if not isinstance(roles, dict) or list(roles) != list(FINGERS):
        raise GravError(f"{where}: roles must give every finger in the order {', '.join(FINGERS)}.")
    bad = [f for f, r in roles.items() if r not in ("grasping", "free")]
    if bad:
        raise GravError(f"{where}: the role of {bad[0]} must be 'grasping' or 'free', not {roles[bad[0]]!r}.")
    size = rec["size_mm"]
    if not (isinstance(size, list) and len(size) == 2 and all(_number(v) for v in size) and 0 < size[0] < size[1]):
        raise GravError(f"{where}: size_mm must be two increasing positive millimetre values, not {size!r}.")
    for k in _ANGLES:
        table = rec[k]
        if not isinstance(table, dict):
            raise GravError(f"{where}: {k} must be an object of DOF -> degrees.")
        for dof, deg in table.items():
            if dof not in DOFS:
                raise GravError(f"{where}: {k} names the unknown DOF '{dof}'; the DOFs are {', '.join(DOFS)}.")
            if not _number(deg) or not -180.0 <= deg <= 180.0:
                raise GravError(f"{where}: {k} {dof} must be degrees between -180 and 180, not {deg!r}.")
    for k in _NUMBERS:
        if not _number(rec[k]):
            raise GravError(f"{where}: {k} must be a number, not {rec[k]!r}.")
    cites = rec["citations"]
    if not isinstance(cites, list) or not cites or any(c not in references for c in cites):
        raise GravError(f"{where}: citations must be a non-empty list of keys of the file's references.")


def read_template_records(text: str | None = None, source: str = DATA_FILE) -> list[dict[str, Any]]:
    """The checked template records of ``text`` (default: the packaged data file), in file order.

    ``size_mm`` becomes a tuple; everything else is as written. Raises GravError (one sentence)
    for a file that is not JSON, lacks ``templates``/``references``, has a bad record, or repeats
    a name or Feix number.
    """
    if text is None:
        text = resources.files("grav_design.grasp").joinpath(DATA_FILE).read_text(encoding="utf-8")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise GravError(f"the grasp-template file {source} is not valid JSON (line {e.lineno}: {e.msg}).") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("templates"), list):
        raise GravError(f"the grasp-template file {source} has no 'templates' list.")
    references = doc.get("references")
    if not isinstance(references, dict):
        raise GravError(f"the grasp-template file {source} has no 'references' object.")
    out: list[dict[str, Any]] = []
    seen: dict[Any, int] = {}
    for i, rec in enumerate(doc["templates"]):
        name = rec.get("name") if isinstance(rec, dict) else None
        where = f"the grasp-template file {source}, record {i + 1}" + (f" ({name})" if name else "")
        _check_record(rec, where, references)
        for key in (rec["name"], rec["feix_number"]):
            if key in seen:
                raise GravError(f"{where} repeats {key!r} of record {seen[key]}.")
            seen[key] = i + 1
        out.append({**rec, "size_mm": tuple(rec["size_mm"])})
    return out
