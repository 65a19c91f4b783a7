"""Batch specs: a YAML file naming objects, grasps, hands and simulation options.

The product objects x grasps x hands is the job list (:func:`plan_jobs`). Everything a job
needs is resolved and hashed here, before any job starts, so that a bad spec is refused with
one sentence and a rerun can tell which outputs are still valid.

Spec keys (unknown keys are refused by name)::

    objects:   [knife, meshes/*.ply, {path: cup.obj, units: mm, name: cup}]
    grasps:    [all] | [power_small_diameter, my_grasp.json, ...]
    hands:     [adult-male-50, my_hand.json,
                {preset: adult-male-50, amputate: "index:DIP", name: injured}]
    step_deg: 5          # simulation options, by their CLI names
    backend: fast
    fingers: [index, thumb]   # default: every free finger of each grasp
    blockers: []
    elements: [centre]
    rom_tolerance_deg: 0
    ignore_other_fingers: false   # true: fingers pass through each other (as the paper does)
    max_configurations: 20000000  # refuse a larger joint lattice per job (null: no limit)
    joint_model: anatomical       # or independent (the paper's); default: each hand spec's

Or, instead of ``objects`` / ``grasps`` / ``hands``, an explicit job list (one job per entry,
in order; no cross product)::

    jobs:
      - {object: knife, grasp: power_small_diameter, hand: adult-male-50, id: knife_power}
      - {object: cup.obj, grasp: my_grasp.json}          # hand: the default hand
      - {grasp: {ycb_affordance: data/grasps/obj_0_grasp_0.pickle, data: ../ycb-data}}
      - {grasp: {ycb_affordance: 17, data: ../ycb-data}, id: rec17}   # a 0-based line number

A ``ycb_affordance`` grasp is one record of ``DATA/ycb_affordance/grasps.jsonl``, imported by
:func:`grav_design.grasp.ycb_affordance.load_ycb_affordance_record`; its object is the record's
scan ``DATA/ycb/<ycb_id>.ply`` (``object`` may be left out or name that ``ycb_id``). A record
whose scan is absent is recorded as ``skipped`` with the reason.

Relative paths and globs are relative to the spec file's folder.
"""

from __future__ import annotations

import glob as _glob
import json
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import grav_design
from grav_design import __version__
from grav_design.errors import GravError, clip, quote
from grav_design.grasp import TEMPLATES
from grav_design.grasp.templates import TEMPLATE_ALIASES
from grav_design.grasp.ycb_affordance import IMPORT_VERSION, AffordanceRecord, get_record, mesh_path, rest_path
from grav_design.hand import PRESETS, amputate, get_hand, limit_rom, scale, stiffen, with_rom_percentile, with_side
from grav_design.hand.names import ELEMENTS, FINGERS
from grav_design.io.atomic import content_hash
from grav_design.io.export import FORMATS, FRAMES
from grav_design.io.kinds import check_data_kind
from grav_design.io.userfile import check_tree, is_user_file, parse_json, parse_yaml, path_kind, read_text
from grav_design.objects.api import parse_builtin_spec
from grav_design.objects.builtin import BUILTIN_OBJECTS, builtin_object
from grav_design.objects.loader import MESH_FORMATS, check_units
from grav_design.simulate.blockers import as_blockers

SPEC_KEYS: tuple[str, ...] = (
    "jobs",
    "objects",
    "grasps",
    "hands",
    "step_deg",
    "backend",
    "fingers",
    "blockers",
    "elements",
    "rom_tolerance_deg",
    "ignore_other_fingers",
    "joint_model",
    "exports",
    "frame",
    "max_configurations",
)
OBJECT_KEYS = ("path", "builtin", "units", "name")
JOB_KEYS = ("object", "grasp", "hand", "id")
YCB_AFFORDANCE_KEYS = ("ycb_affordance", "data")
HAND_KEYS = ("preset", "file", "name", "rom_percentile", "amputate", "limit_rom", "stiffen", "scale", "side")
BACKENDS = ("fast", "exact")
DEFAULT_HAND = "adult-male-50"

_GLOB_CHARS = re.compile(r"[*?\[]")


@dataclass(frozen=True)
class ObjectInput:
    """One object of a batch: a built-in name (``source = "builtin:<spec>"``) or a mesh path."""

    label: str
    source: str
    units: str | None
    hash: str


@dataclass(frozen=True)
class GraspInput:
    """A grasp template name (``kind="template"``), a grasp JSON file (``kind="file"``) or a
    YCB-Affordance record (``kind="ycb_affordance"``: ``source`` is the record's ``file`` value,
    ``data`` the data folder, ``record`` its 0-based line number)."""

    label: str
    kind: str
    source: str
    hash: str
    data: str = ""
    record: int = -1


@dataclass(frozen=True)
class HandInput:
    """A fully resolved hand: its spec as JSON text (rebuilt in the worker) and its hash."""

    label: str
    spec_json: str
    hash: str
    rule: str

    @property
    def source(self) -> str:
        """The spec entry this hand came from (preset name, file, or the rule as JSON)."""
        return self.rule


@dataclass(frozen=True)
class Job:
    """One simulation of a batch; picklable, self-contained."""

    job_id: str
    object: ObjectInput
    grasp: GraspInput
    hand: HandInput
    options: Mapping[str, Any]
    options_hash: str
    input_hash: str
    #: :func:`code_fingerprint` at planning (part of ``input_hash``; kept apart so that a rerun
    #: can say a job reruns because the simulator code changed)
    code_hash: str = ""

    def describe(self) -> dict[str, Any]:
        """Inputs and hashes as a flat dict (the manifest's input columns)."""
        grasp_source = self.grasp.source
        if self.grasp.kind == "ycb_affordance":
            grasp_source = f"ycb_affordance:{self.grasp.data}#{self.grasp.source}"
        return {
            "job_id": self.job_id,
            "object": self.object.label,
            "object_source": self.object.source,
            "object_hash": self.object.hash,
            "grasp": self.grasp.label,
            "grasp_source": grasp_source,
            "grasp_hash": self.grasp.hash,
            "hand": self.hand.label,
            "hand_rule": self.hand.rule,
            "hand_hash": self.hand.hash,
            "options_hash": self.options_hash,
            "input_hash": self.input_hash,
        }


@dataclass
class BatchSpec:
    """A validated, resolved batch spec."""

    objects: list[ObjectInput]
    grasps: list[GraspInput]
    hands: list[HandInput]
    options: dict[str, Any]
    source: str = "<dict>"
    raw: dict[str, Any] = field(default_factory=dict)
    #: The explicit job list (``jobs:``): (object, grasp, hand, job id or None) per job, or None
    #: for the cross product objects x grasps x hands.
    jobs: list[tuple[ObjectInput, GraspInput, HandInput, str | None]] | None = None

    @property
    def n_jobs(self) -> int:
        if self.jobs is not None:
            return len(self.jobs)
        return len(self.objects) * len(self.grasps) * len(self.hands)


# ----------------------------------------------------------------------------- loading


def load_spec(path: str | os.PathLike) -> BatchSpec:
    """Read and resolve a batch spec YAML file (relative paths from its folder).

    Raises
    ------
    GravError
        Unreadable YAML, unknown keys, unknown objects/templates/hands, globs matching nothing,
        bad options: one sentence naming the entry.
    """
    p = Path(path)
    if not is_user_file(p, "batch spec"):
        raise GravError(f"batch spec not found: {clip(p)}.")
    data = parse_yaml(read_text(p, "batch spec"), f"batch spec {p.name}")
    check_data_kind(data, f"{p.name}", "a batch spec")
    return resolve_spec(data, base_dir=p.parent, source=str(p))


def resolve_spec(data: Any, base_dir: str | os.PathLike = ".", source: str = "<dict>") -> BatchSpec:
    """Validate a spec dict (as read from YAML) and resolve every entry; see :func:`load_spec`."""
    if not isinstance(data, dict):
        raise GravError(f"batch spec {clip(source)} must be a mapping with the keys objects, grasps, hands (or jobs).")
    check_tree(data, f"batch spec {Path(source).name}")  # a dict from Python is bounded like a file
    unknown = [k for k in data if k not in SPEC_KEYS]
    if unknown:
        raise GravError(
            f"unknown key {quote(unknown[0])} in batch spec {Path(source).name}; allowed keys: {', '.join(SPEC_KEYS)}."
        )
    if "jobs" in data:
        both = [k for k in ("objects", "grasps", "hands") if k in data]
        if both:
            raise GravError(
                f"batch spec {Path(source).name} has both 'jobs' and '{both[0]}'; give either a jobs list or objects and grasps."
            )
        base = Path(base_dir)
        options = _options(data, base)
        jobs = _job_list(_as_list(data["jobs"], "jobs"), base)
        return BatchSpec(
            objects=_distinct([j[0] for j in jobs]),
            grasps=_distinct([j[1] for j in jobs]),
            hands=_distinct([j[2] for j in jobs]),
            options=options,
            source=source,
            raw=dict(data),
            jobs=jobs,
        )
    for key in ("objects", "grasps"):
        if key not in data:
            raise GravError(f"batch spec {Path(source).name} has no '{key}' list.")
    base = Path(base_dir)
    options = _options(data, base)
    objects = _objects(_as_list(data["objects"], "objects"), base)
    grasps = _grasps(_as_list(data["grasps"], "grasps"), base)
    hands = _hands(_as_list(data.get("hands", [DEFAULT_HAND]), "hands"), base)
    return BatchSpec(objects=objects, grasps=grasps, hands=hands, options=options, source=source, raw=dict(data))


def _as_list(value: Any, key: str) -> list[Any]:
    if isinstance(value, (str, dict)):
        value = [value]
    if not isinstance(value, list) or not value:
        raise GravError(f"'{key}' in the batch spec must be a non-empty list.")
    return value


def _blocker_paths(blockers: list[Any], base: Path) -> tuple[list[Any], list[str]]:
    """Mesh-blocker paths made absolute (relative to the spec's folder) and their file hashes."""
    out, hashes = [], []
    for b in blockers:
        path: Path | None = None
        if isinstance(b, str):
            parts = b.split(":", 2)
            if len(parts) == 3 and parts[1].strip().lower() == "mesh":
                p = Path(os.path.expanduser(parts[2].strip()))
                p = p if p.is_absolute() else base / p
                b = f"{parts[0]}:{parts[1]}:{p}"
                path = p
        elif isinstance(b, dict) and "path" in b:
            p = Path(os.path.expanduser(str(b["path"])))
            p = p if p.is_absolute() else base / p
            b = {**b, "path": str(p)}
            path = p
        if path is not None and is_user_file(path, "blockers entry"):
            hashes.append(_file_hash(Path(path)))
        out.append(b)
    return out, hashes


def _options(data: Mapping[str, Any], base: Path = Path(".")) -> dict[str, Any]:
    step = data.get("step_deg", 5.0)
    if isinstance(step, bool) or not isinstance(step, (int, float)) or not (0 < step <= 45):
        raise GravError(f"step_deg must be a number of degrees in (0, 45], got {quote(step)}.")
    backend = data.get("backend", "fast")
    if backend not in BACKENDS:
        raise GravError(f"backend must be one of {', '.join(BACKENDS)}, got {quote(backend)}.")
    fingers = data.get("fingers")
    if fingers is not None:
        if isinstance(fingers, str):
            fingers = [f.strip() for f in fingers.split(",") if f.strip()]
        if not isinstance(fingers, list) or not fingers:
            raise GravError("fingers must be a list of finger names (or left out for every free finger).")
        for f in fingers:
            if f not in FINGERS:
                raise GravError(f"unknown finger {quote(f)} in the batch spec; fingers are {', '.join(FINGERS)}.")
        fingers = [f for f in FINGERS if f in fingers]
    elements = data.get("elements", ["centre"])
    if isinstance(elements, str):
        elements = [e.strip() for e in elements.split(",") if e.strip()]
    if not isinstance(elements, list) or not elements:
        raise GravError(f"elements must be a list drawn from {', '.join(ELEMENTS)}.")
    for e in elements:
        if e not in ELEMENTS:
            raise GravError(f"unknown element {quote(e)} in the batch spec; elements are {', '.join(ELEMENTS)}.")
    blockers = data.get("blockers", [])
    if blockers is None:
        blockers = []
    if not isinstance(blockers, list):
        raise GravError("blockers must be a list (each entry as the simulate command's --blocker takes it).")
    tol = data.get("rom_tolerance_deg", 0.0)
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0 <= tol <= sys.float_info.max:
        raise GravError(f"rom_tolerance_deg must be a number of degrees >= 0, got {quote(tol)}.")
    try:
        json.dumps(blockers, sort_keys=True)
    except TypeError:
        raise GravError("blockers must hold plain values (strings, numbers, lists, mappings).") from None
    # a mapping may also come as JSON text: parsed as user input (NaN/Infinity refused, bounded)
    blockers = [
        parse_json(b, f"blocker {i + 1} of the batch spec") if isinstance(b, str) and b.lstrip().startswith("{") else b
        for i, b in enumerate(blockers)
    ]

    blockers, blocker_hashes = _blocker_paths(blockers, base)
    as_blockers(blockers)  # refuse a bad blocker now, before any job starts
    ignore = data.get("ignore_other_fingers", False)
    if not isinstance(ignore, bool):
        raise GravError(f"ignore_other_fingers must be true or false, got {quote(ignore)}.")
    joint_model = data.get("joint_model")
    if joint_model is not None and joint_model not in ("anatomical", "independent"):
        raise GravError(f"joint_model must be anatomical or independent, got {quote(joint_model)}.")
    exports = data.get("exports", [])
    if isinstance(exports, str):
        exports = [e.strip() for e in exports.split(",") if e.strip()]
    if not isinstance(exports, list) or any(not isinstance(e, str) or e.lower() not in FORMATS for e in exports):
        raise GravError(f"exports must be a list drawn from {', '.join(FORMATS)}, got {quote(exports)}.")
    frame = data.get("frame", "object")
    if frame not in FRAMES:
        raise GravError(f"frame must be one of {', '.join(FRAMES)}, got {quote(frame)}.")
    extra: dict[str, Any] = {}
    if "max_configurations" in data:  # only when given, so that older specs keep their hashes
        cap = data["max_configurations"]
        if cap is not None and (isinstance(cap, bool) or not isinstance(cap, int) or cap < 1):
            raise GravError(f"max_configurations must be a whole number >= 1 (or null for no limit), got {quote(cap)}.")
        extra["max_configurations"] = cap
    return {
        **extra,
        "step_deg": float(step),
        "backend": backend,
        "fingers": fingers,
        "elements": [e for e in ELEMENTS if e in elements],
        "blockers": blockers,
        "rom_tolerance_deg": float(tol),
        "ignore_other_fingers": ignore,
        **({"joint_model": joint_model} if joint_model is not None else {}),
        "blocker_hashes": blocker_hashes,
        "exports": [f for f in FORMATS if f in [e.lower() for e in exports]],
        "frame": frame,
    }


# ----------------------------------------------------------------------------- objects


def _file_hash(path: Path) -> str:
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    hit = _FILE_HASHES.get(key)
    if hit is None:
        hit = _FILE_HASHES[key] = _hash_file(path)
    return hit


#: File hashes by (path, mtime, size): a job list names the same scan for many jobs.
_FILE_HASHES: dict[tuple[str, int, int], str] = {}


def _hash_file(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def _objects(entries: list[Any], base: Path) -> list[ObjectInput]:
    out: list[ObjectInput] = []
    for entry in entries:
        units = None
        label = None
        if isinstance(entry, dict):
            bad = [k for k in entry if k not in OBJECT_KEYS]
            if bad:
                raise GravError(f"unknown key {quote(bad[0])} in an objects entry; allowed: {', '.join(OBJECT_KEYS)}.")
            units = check_units(entry.get("units"))
            label = _name(entry.get("name"), "the name of an objects entry")
            if ("path" in entry) == ("builtin" in entry):
                raise GravError("an objects entry given as a mapping needs exactly one of 'path' or 'builtin'.")
            text = str(entry.get("path", entry.get("builtin")))
            is_builtin = "builtin" in entry
        elif isinstance(entry, str):
            text = entry
            is_builtin = False
        else:
            raise GravError(f"objects entries must be names, paths, globs or mappings, got {quote(entry)}.")
        path = Path(os.path.expanduser(text))
        if not path.is_absolute():
            path = base / path
        if not is_builtin and _GLOB_CHARS.search(text):
            matches = sorted(Path(m) for m in _glob.glob(str(path), recursive=True))
            matches = [m for m in matches if m.is_file() and m.suffix.lower() in MESH_FORMATS]
            if not matches:
                raise GravError(f"the objects glob {quote(text)} matches no mesh file ({', '.join(MESH_FORMATS)}).")
            for m in matches:
                out.append(ObjectInput(m.stem, str(m.resolve()), units, _file_hash(m)))
            continue
        kind = None if is_builtin else path_kind(path, "objects entry")
        if kind is not None:
            if kind != "file":
                raise GravError(
                    f"object {quote(text)} is a folder; use a glob such as {quote(text.rstrip('/') + '/*.ply')}."
                )
            if path.suffix.lower() not in MESH_FORMATS:
                raise GravError(f"object {quote(text)} is not a mesh file ({', '.join(MESH_FORMATS)}).")
            out.append(ObjectInput(label or path.stem, str(path.resolve()), units, _file_hash(path)))
            continue
        spec = parse_builtin_spec(text)
        if spec is None:
            if is_builtin or path.suffix.lower() not in MESH_FORMATS:
                raise GravError(
                    f"unknown object {quote(text)}: not a built-in ({', '.join(BUILTIN_OBJECTS)}) and no such file."
                )
            raise GravError(f"object file not found: {clip(text)} (looked in {clip(path.parent)}).")
        name, params = spec
        obj = builtin_object(name, **params)
        canon = name + (":" + ",".join(f"{k}={v:g}" for k, v in sorted(params.items())) if params else "")
        default_label = name + ("-" + "-".join(f"{k}{v:g}" for k, v in sorted(params.items())) if params else "")
        out.append(ObjectInput(label or default_label, f"builtin:{canon}", None, obj.content_hash))
    return _unique_labels(out)


def _unique_labels(items: list[Any]) -> list[Any]:
    """Make labels unique (a short source hash is appended to repeated labels); drop exact repeats."""
    from dataclasses import replace

    seen_sources: set[tuple[str, str, str | None]] = set()
    kept = []
    for it in items:
        key = (it.source, getattr(it, "spec_json", it.hash), getattr(it, "units", None))
        if key in seen_sources:
            continue
        seen_sources.add(key)
        kept.append(it)
    counts: dict[str, int] = {}
    for it in kept:
        counts[it.label] = counts.get(it.label, 0) + 1
    return [
        replace(it, label=f"{it.label}-{content_hash(it.source, it.hash, length=6)}") if counts[it.label] > 1 else it
        for it in kept
    ]


# ----------------------------------------------------------------------------- grasps


def _templates() -> dict[str, Any]:
    return dict(TEMPLATES)


def _template_name(entry: str, templates: Mapping[str, Any]) -> str | None:
    """The template an entry names (its own name or an accepted alias such as 'power'), or None."""
    if entry in templates:
        return entry
    key = entry.strip().lower().replace("-", "_").replace(" ", "_")
    name = TEMPLATE_ALIASES.get(key, key)
    return name if name in templates else None


def template_hash(name: str, template: Any) -> str:
    """Hash of a grasp template's definition (its dict form when it has one, else its repr)."""
    for attr in ("to_dict", "model_dump", "dict"):
        fn = getattr(template, attr, None)
        if callable(fn):
            try:
                return content_hash(json.dumps(fn(), sort_keys=True, default=repr))
            except Exception:  # noqa: BLE001 - fall back to the repr below
                break
    return content_hash(name, repr(template))


def _grasps(entries: list[Any], base: Path) -> list[GraspInput]:
    templates = None
    out: list[GraspInput] = []
    for entry in entries:
        if not isinstance(entry, str):
            raise GravError(f"grasps entries must be template names, grasp file paths or 'all', got {quote(entry)}.")
        if entry.strip().lower() == "all":
            templates = templates if templates is not None else _templates()
            out += [GraspInput(n, "template", f"template:{n}", template_hash(n, t)) for n, t in templates.items()]
            continue
        path = Path(os.path.expanduser(entry))
        if not path.is_absolute():
            path = base / path
        if _GLOB_CHARS.search(entry):
            matches = sorted(m for m in (Path(x) for x in _glob.glob(str(path), recursive=True)) if m.is_file())
            if not matches:
                raise GravError(f"the grasps glob {quote(entry)} matches no file.")
            out += [GraspInput(m.stem, "file", str(m.resolve()), _file_hash(m)) for m in matches]
            continue
        if is_user_file(path, "grasps entry"):
            out.append(GraspInput(path.stem.replace(".grasp", ""), "file", str(path.resolve()), _file_hash(path)))
            continue
        if path.suffix.lower() == ".json":
            raise GravError(f"grasp file not found: {clip(entry)} (looked in {clip(path.parent)}).")
        templates = templates if templates is not None else _templates()
        name = _template_name(entry, templates)
        if name is not None:
            out.append(GraspInput(name, "template", f"template:{name}", template_hash(name, templates[name])))
            continue
        raise GravError(
            f"unknown grasp {quote(entry)}: not a template ({', '.join(templates)}), a grasp file or 'all'."
        )
    return _unique_labels(out)


# ----------------------------------------------------------------------------- hands


def _hands(entries: list[Any], base: Path) -> list[HandInput]:
    out = [_hand(entry, base) for entry in entries]
    return _unique_labels(out)


def _base_hand(text: str, base: Path):
    if text in PRESETS:
        return get_hand(text), text
    path = Path(os.path.expanduser(text))
    if not path.is_absolute():
        path = base / path
    if is_user_file(path, "hands entry"):
        return get_hand(path), path.stem
    raise GravError(f"unknown hand {quote(text)}: not a preset ({', '.join(PRESETS)}) and no such hand file.")


def _split(rule: Any, n: int, what: str, example: str) -> list[list[str]]:
    items = rule if isinstance(rule, list) else [rule]
    out = []
    for item in items:
        parts = [p.strip() for p in str(item).split(":")]
        if len(parts) != n or not all(parts):
            raise GravError(f"the hand rule {what} must be written like '{example}', got {quote(item)}.")
        out.append(parts)
    return out


def _number(text: str, what: str) -> float:
    import math

    try:
        v = float(text)
    except ValueError:
        raise GravError(f"{what} must be a number, got {quote(text)}.") from None
    if not math.isfinite(v):
        raise GravError(f"{what} must be a finite number, got {quote(text)}.")
    return v


def _hand(entry: Any, base: Path) -> HandInput:
    import numpy as np

    if isinstance(entry, str):
        hand, label = _base_hand(entry, base)
        return HandInput(label, hand.to_json(), content_hash(hand.to_json()), entry)
    if not isinstance(entry, dict):
        raise GravError(f"hands entries must be preset names, hand files or rule mappings, got {quote(entry)}.")
    bad = [k for k in entry if k not in HAND_KEYS]
    if bad:
        raise GravError(f"unknown key {quote(bad[0])} in a hands entry; allowed: {', '.join(HAND_KEYS)}.")
    if "preset" in entry and "file" in entry:
        raise GravError("a hands entry takes 'preset' or 'file', not both.")
    hand, label = _base_hand(str(entry.get("preset", entry.get("file", DEFAULT_HAND))), base)
    parts = [label]
    if "rom_percentile" in entry:
        pct = _number(str(entry["rom_percentile"]), "the hand rule rom_percentile")
        hand = with_rom_percentile(hand, pct)
        parts.append(f"rom-p{pct:g}")
    if "side" in entry:
        hand = with_side(hand, str(entry["side"]))
        parts.append(str(entry["side"]))
    if "scale" in entry:
        k = _number(str(entry["scale"]), "the hand rule scale")
        hand = scale(hand, k)
        parts.append(f"x{k:g}")
    if "amputate" in entry:
        for finger, joint in _split(entry["amputate"], 2, "amputate", "index:DIP"):
            hand = amputate(hand, finger, joint)
            parts.append(f"{finger}-{joint}")
    if "limit_rom" in entry:
        for joint, axis, lo, hi in _split(entry["limit_rom"], 4, "limit_rom", "index_PIP:flexion:0:60 (degrees)"):
            lo_d, hi_d = _number(lo, "a limit_rom bound"), _number(hi, "a limit_rom bound")
            hand = limit_rom(hand, joint, axis, float(np.radians(lo_d)), float(np.radians(hi_d)))
            parts.append(f"{joint}-{axis}-{lo_d:g}-{hi_d:g}")
    if "stiffen" in entry:
        for joint, factor in _split(entry["stiffen"], 2, "stiffen", "index_PIP:0.5"):
            hand = stiffen(hand, joint, _number(factor, "a stiffen factor"))
            parts.append(f"{joint}-stiff{factor}")
    text = hand.to_json()
    rule = json.dumps(entry, sort_keys=True)
    return HandInput(
        _name(entry.get("name"), "the name of a hands entry") or "_".join(parts), text, content_hash(text), rule
    )


# ----------------------------------------------------------------------------- job list


def _distinct(items: list[Any]) -> list[Any]:
    """Items in first-seen order without repeats (by source and hash)."""
    seen, out = set(), []
    for it in items:
        key = (it.source, it.hash, getattr(it, "spec_json", ""))
        if key not in seen:
            seen.add(key)
            out.append(it)
    return out


def ycb_affordance_grasp_input(ref: Any, data_dir: str | os.PathLike) -> tuple[GraspInput, ObjectInput]:
    """The grasp and object inputs of one YCB-Affordance record (its file value, line number or
    :class:`~grav_design.grasp.ycb_affordance.AffordanceRecord`).

    The grasp hash covers the record's MANO pose, translation and Feix type, MANO's rest joints
    and the import version; the object hash is the scan's file hash (``absent`` when there is
    no scan: such a job is recorded as skipped, and recomputed once the scan appears).
    """
    if isinstance(ref, bool) or not isinstance(ref, (str, int, AffordanceRecord)):
        raise GravError(f"a ycb_affordance grasp names a record by its file value or line number, got {quote(ref)}.")
    data = Path(os.path.expanduser(str(data_dir))).resolve()
    rec = get_record(data, ref)
    doc = {
        "file": rec.file,
        "ycb_id": rec.ycb_id,
        "taxonomy": rec.taxonomy,
        "pose": [round(float(v), 12) for v in rec.mano_pose],
        "trans": [round(float(v), 12) for v in rec.mano_trans],
        "import": IMPORT_VERSION,
        "rest": _file_hash(rest_path(data)) if rest_path(data).is_file() else "absent",
    }
    grasp = GraspInput(
        rec.label, "ycb_affordance", rec.file, content_hash(json.dumps(doc, sort_keys=True)), str(data), rec.index
    )
    mesh = mesh_path(data, rec.ycb_id)
    obj_hash = _file_hash(mesh) if mesh.is_file() else content_hash("absent", str(mesh))
    return grasp, ObjectInput(rec.ycb_id, str(mesh), "m", obj_hash)


def _job_grasp(entry: Any, base: Path) -> tuple[GraspInput, ObjectInput | None]:
    if isinstance(entry, dict):
        bad = [k for k in entry if k not in YCB_AFFORDANCE_KEYS]
        if bad:
            raise GravError(
                f"unknown key {quote(bad[0])} in a jobs grasp mapping; allowed: {', '.join(YCB_AFFORDANCE_KEYS)}."
            )
        if "ycb_affordance" not in entry or "data" not in entry:
            raise GravError(
                "a jobs grasp given as a mapping needs 'ycb_affordance' (a record's file or line number) and 'data' (the data folder)."
            )
        data = Path(os.path.expanduser(str(entry["data"])))
        return ycb_affordance_grasp_input(entry["ycb_affordance"], data if data.is_absolute() else base / data)
    if not isinstance(entry, str) or entry.strip().lower() == "all" or _GLOB_CHARS.search(entry):
        raise GravError(
            f"a jobs grasp must be one template name, one grasp file or a ycb_affordance mapping, got {quote(entry)}."
        )
    return _grasps([entry], base)[0], None


def _job_hand(entry: Any, base: Path, cache: dict[str, HandInput]) -> HandInput:
    if hasattr(entry, "to_json") and hasattr(entry, "name"):  # a Hand, from Python
        text = entry.to_json()
        return HandInput(str(entry.name), text, content_hash(text), str(entry.name))
    key = json.dumps(entry, sort_keys=True, default=str)
    if key not in cache:
        cache[key] = _hand(entry, base)
    return cache[key]


def _job_list(entries: list[Any], base: Path) -> list[tuple[ObjectInput, GraspInput, HandInput, str | None]]:
    """Resolve the entries of a ``jobs:`` list (see the module docstring)."""
    out = []
    hands: dict[str, HandInput] = {}
    objects: dict[str, ObjectInput] = {}
    ids: set[str] = set()
    for n, entry in enumerate(entries, 1):
        if not isinstance(entry, dict):
            raise GravError(
                f"jobs entry {n} must be a mapping with the keys {', '.join(JOB_KEYS)}, got {quote(entry)}."
            )
        bad = [k for k in entry if k not in JOB_KEYS]
        if bad:
            raise GravError(f"unknown key {quote(bad[0])} in jobs entry {n}; allowed: {', '.join(JOB_KEYS)}.")
        if "grasp" not in entry:
            raise GravError(f"jobs entry {n} has no 'grasp'.")
        grasp, obj = _job_grasp(entry["grasp"], base)
        if obj is not None:
            if "object" in entry and str(entry["object"]) != obj.label:
                raise GravError(
                    f"jobs entry {n} names the object {quote(entry['object'])} but its ycb_affordance record grasps {obj.label}."
                )
        elif "object" not in entry:
            raise GravError(f"jobs entry {n} has no 'object' (only a ycb_affordance grasp brings its own).")
        else:
            key = json.dumps(entry["object"], sort_keys=True, default=str)
            if key not in objects:
                objects[key] = _objects([entry["object"]], base)[0]
            obj = objects[key]
        hand = _job_hand(entry.get("hand", DEFAULT_HAND), base, hands)
        job_id = _name(entry.get("id"), f"the id of jobs entry {n}")
        if job_id is not None:
            if job_id.startswith("."):
                raise GravError(
                    f"the id {quote(job_id)} of jobs entry {n} must not start with '.' (hidden files are not results); choose another."
                )
            if _slug(job_id) != job_id:
                raise GravError(
                    f"the id {quote(job_id)} of jobs entry {n} must use only letters, digits, '.', '_' and '-'."
                )
            if job_id.lower() in ("manifest", "batch"):
                raise GravError(
                    f"the id {quote(job_id)} of jobs entry {n} is reserved for the batch's own manifest files; choose another."
                )
            if job_id in ids:
                raise GravError(f"the id {quote(job_id)} is given to two jobs (entry {n} repeats it).")
            ids.add(job_id)
        out.append((obj, grasp, hand, job_id))
    return out


# ----------------------------------------------------------------------------- jobs


def _slug(text: str) -> str:
    """A file-name safe id: letters, digits, '.', '_' and '-', never starting with '.' (a hidden file)."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-").lstrip(".").strip("-") or "x"


def _name(value: Any, what: str) -> str | None:
    """A name or id given in a spec: text (a number is taken as its text), or None when absent."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise GravError(f"{what} must be text, got {quote(value)}.")
    text = str(value)
    if not text.strip():
        raise GravError(f"{what} is empty.")
    return text


#: The code a job's result depends on; its fingerprint is part of every input hash.
JOB_CODE = (
    "grav_design/hand",
    "grav_design/objects",
    "grav_design/grasp",
    "grav_design/simulate",
    "grav_design/grav.py",
    "grav_design/batch/jobs.py",
    "grav_design/io/export.py",
    "solvers",
)


def code_fingerprint() -> str:
    """Hash of the grav_design version and the source of the modules a job runs (:data:`JOB_CODE`).

    An edited or upgraded simulator therefore never passes old outputs off as current ones.
    Read from disk at every plan (tens of milliseconds), never cached.
    """
    root = Path(grav_design.__file__).resolve().parent.parent
    chunks: list[bytes | str] = [__version__]
    for rel in JOB_CODE:
        p = root / rel
        files = sorted(p.rglob("*.py")) if p.is_dir() else ([p] if p.is_file() else [])
        for f in files:
            chunks += [str(f.relative_to(root)), f.read_bytes()]
    return content_hash(*chunks)


def plan_jobs(spec: BatchSpec) -> list[Job]:
    """The job list: the spec's ``jobs`` list, or objects x grasps x hands, in spec order,
    with ids and input hashes.

    ``job_id`` is the job's ``id`` when the job list gives one, else
    ``<object>__<grasp>__<hand>`` (file-name safe); ``input_hash`` covers the
    object, grasp and hand content hashes, the options and :func:`code_fingerprint`, so that a
    changed input (or simulator code) makes a rerun recompute that job.
    """
    code = code_fingerprint()
    opts = dict(spec.options)
    options_hash = content_hash(json.dumps(opts, sort_keys=True))
    if spec.jobs is not None:
        triples = list(spec.jobs)
    else:
        triples = [(o, g, h, None) for o in spec.objects for g in spec.grasps for h in spec.hands]
    jobs: list[Job] = []
    seen: set[str] = {t[3] for t in triples if t[3] is not None}
    for obj, grasp, hand, given in triples:
        job_id = given
        if job_id is None:
            job_id = "__".join(_slug(s) for s in (obj.label, grasp.label, hand.label))
            if job_id in seen:  # labels that differ only in characters the slug drops, or repeated labels
                job_id = f"{job_id}-{content_hash(obj.source, grasp.source, grasp.data, hand.hash, length=6)}"
            k, first = 2, job_id
            while job_id in seen:  # the very same job listed twice
                job_id, k = f"{first}-{k}", k + 1
            seen.add(job_id)
        input_hash = content_hash(obj.hash, obj.units or "", grasp.hash, hand.hash, options_hash, code)
        jobs.append(Job(job_id, obj, grasp, hand, opts, options_hash, input_hash, code))
    return jobs
