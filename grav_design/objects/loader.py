"""Load meshes from files into :class:`GraspObject` (metres, cleaned, with grasp frames).

Formats (through trimesh): OBJ, STL, PLY, GLB, GLTF, OFF. Scenes (several meshes, node
transforms) are flattened into one mesh in the scene's root frame.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from grav_design import cache
from grav_design.errors import GravError
from grav_design.io.kinds import describe_file
from grav_design.io.userfile import path_kind
from grav_design.objects import stored
from grav_design.objects.frames import auto_frames
from grav_design.objects.stored import mesh_hash
from grav_design.objects.types import GraspObject

#: File suffix → trimesh file type.
MESH_FORMATS: dict[str, str] = {
    ".obj": "obj",
    ".stl": "stl",
    ".ply": "ply",
    ".glb": "glb",
    ".gltf": "gltf",
    ".off": "off",
}

#: Unit name → metres per unit.
UNIT_SCALE: dict[str, float] = {"mm": 0.001, "cm": 0.01, "m": 1.0}

_UNIT_WORDS = {"mm": "millimetres", "cm": "centimetres", "m": "metres"}

#: Without ``units=``, a mesh whose largest bounding-box extent (in file units read as metres)
#: lies outside this range is refused: hand-held objects are between 5 mm and 2 m.
MIN_EXTENT_M = 0.005
MAX_EXTENT_M = 2.0
#: A mesh given explicitly in metres is accepted at any size, with a :class:`MeshUnitsWarning`
#: outside this range (a file in millimetres read as metres is 1000 times too large).
MIN_PLAUSIBLE_M = 0.003
MAX_PLAUSIBLE_M = 3.0


class MeshUnitsWarning(UserWarning):
    """A mesh loaded with ``units='m'`` has an implausible size for a hand-held object."""


#: Largest vertex coordinate (file units) read: 1 km in millimetres. Larger values are corrupt
#: data, and squaring them (areas, normals) overflows float64.
MAX_COORDINATE = 1e6
#: Largest mesh file read, bytes, and most triangles / vertices a mesh may declare.
MAX_MESH_BYTES = 1 << 30
MAX_MESH_ELEMENTS = 20_000_000


def warn_metres(p: Path, extent: float) -> None:
    """A :class:`MeshUnitsWarning` when a mesh read in metres is implausibly large or small."""
    if MIN_PLAUSIBLE_M <= extent <= MAX_PLAUSIBLE_M:
        return
    guess = guess_unit(extent)
    fix = f"--units {guess}" if guess else "rescaling the file"
    warnings.warn(
        f"{p.name} read in metres is {extent:.4g} m across, "
        f"{'larger than 3 m' if extent > MAX_PLAUSIBLE_M else 'smaller than 3 mm'} for a hand-held object; "
        f"if its coordinates are in {_UNIT_WORDS[guess] if guess else 'another unit'}, load it with {fix} "
        f"(units='{guess or 'mm'}').",
        MeshUnitsWarning,
        stacklevel=3,
    )


def check_units(units: str | None) -> str | None:
    """Validate a ``units`` argument (None, "mm", "cm", "m"); returns it lower-cased."""
    if units is None:
        return None
    u = str(units).strip().lower()
    if u not in UNIT_SCALE:
        raise GravError(f"units must be one of mm, cm, m, got '{units}'.")
    return u


def guess_unit(extent: float) -> str | None:
    """The unit (``"mm"``, ``"cm"``) that makes a largest extent of ``extent`` file units a
    plausible hand-held size, or None.

    Among the units that bring the size into [5 mm, 2 m], the one closest (in log scale) to
    150 mm, a typical tool length, wins.
    """
    best, best_d = None, np.inf
    for unit in ("mm", "cm"):
        size = extent * UNIT_SCALE[unit]
        if MIN_EXTENT_M <= size <= MAX_EXTENT_M:
            d = abs(np.log(size / 0.15))
            if d < best_d:
                best, best_d = unit, d
    return best


def _read_geometry(path: Path, file_type: str):
    """Read a file with trimesh: all its triangles in the root frame.

    Returns
    -------
    vertices : (n, 3) float
    faces : (m, 3) int
    names : list of str
        One name per part (scene node, or the file stem for a single mesh).
    part : (m,) int
        Index into ``names`` for every face.
    """
    import warnings

    import trimesh

    _check_declared_size(path, file_type)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), file_type=file_type, process=False, force=None)
    except MemoryError:
        raise GravError(f"{path} declares more data than fits in memory, so it is corrupt or crafted.") from None
    except Exception as exc:  # noqa: BLE001 - any parser failure becomes one sentence
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        kind = describe_file(path)
        if kind and file_type.upper() not in kind:
            raise GravError(f"{path} is {kind}, not a mesh ({file_type.upper()}).") from None
        raise GravError(f"could not read {path} as {file_type.upper()}: {reason.rstrip('.!')}.") from None

    parts: list[tuple[str, trimesh.Trimesh]] = []
    others: set[str] = set()
    if isinstance(loaded, trimesh.Scene):
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry.get(geom_name)
            if isinstance(geom, trimesh.Trimesh):
                if len(geom.faces):
                    g = geom.copy()
                    g.apply_transform(transform)
                    parts.append((str(node), g))
            elif geom is not None:
                others.add(type(geom).__name__)
    elif isinstance(loaded, trimesh.Trimesh):
        if len(loaded.faces):
            parts.append((path.stem, loaded))
    else:
        others.add(type(loaded).__name__)
    if not parts:
        extra = f" (it holds only {', '.join(sorted(others))})" if others else ""
        kind = describe_file(path)
        if kind and file_type.upper() not in kind and "mesh" not in kind:
            raise GravError(f"{path} is {kind}, not a mesh ({file_type.upper()}).")
        raise GravError(f"{path} contains no triangles{extra}; a grasp object needs a surface mesh.")
    vertices, faces, part, offset = [], [], [], 0
    for k, (_, m) in enumerate(parts):
        v = np.asarray(m.vertices, dtype=np.float64)
        vertices.append(v)
        faces.append(np.asarray(m.faces, dtype=np.int64) + offset)
        part.append(np.full(len(m.faces), k, dtype=np.int64))
        offset += len(v)
    return np.concatenate(vertices), np.concatenate(faces), [n for n, _ in parts], np.concatenate(part)


def _check_declared_size(path: Path, file_type: str) -> None:
    """Refuse a mesh file whose header declares more triangles or vertices than its bytes can
    hold (truncated or crafted), or more than :data:`MAX_MESH_ELEMENTS`, before any parser
    allocates what the header claims."""
    import re

    size = path.stat().st_size
    if size > MAX_MESH_BYTES:
        raise GravError(f"{path} is {size / 1e9:.2f} GB; mesh files are read up to {MAX_MESH_BYTES / 1e9:.2f} GB.")
    with open(path, "rb") as fh:
        head = fh.read(4096)
    kind = describe_file(path)
    if kind and file_type.upper() not in kind and "mesh" not in kind:
        raise GravError(f"{path} is {kind}, not a mesh ({file_type.upper()}).")
    declared: list[tuple[str, int, int]] = []  # (what, count, least bytes per item)
    if file_type == "stl" and len(head) >= 84:
        n = int.from_bytes(head[80:84], "little")
        ascii_stl = head.lstrip().startswith(b"solid") and b"facet" in head
        if not ascii_stl:
            if 84 + 50 * n != size:
                raise GravError(
                    f"{path} is a truncated or corrupt binary STL: its header declares {n:,} triangles "
                    f"({84 + 50 * n:,} bytes) but the file has {size:,} bytes."
                )
            declared.append(("triangles", n, 50))
    elif file_type == "ply" and head.startswith(b"ply"):
        binary = b"format binary" in head[:200]
        for what, count in re.findall(rb"element\s+(vertex|face)\s+(\d+)", head):
            declared.append(
                (
                    "vertices" if what == b"vertex" else "faces",
                    int(count),
                    (12 if what == b"vertex" else 13) if binary else 6,
                )
            )
    elif file_type == "off":
        m = re.match(rb"\s*[A-Z]*OFF\s+(?:#[^\n]*\n\s*)*(\d+)\s+(\d+)", head)
        if m:
            declared += [("vertices", int(m.group(1)), 6), ("faces", int(m.group(2)), 8)]
    for what, count, least in declared:
        if count > MAX_MESH_ELEMENTS:
            raise GravError(f"{path} declares {count:,} {what}; meshes are read up to {MAX_MESH_ELEMENTS:,}.")
        if count * least > size:
            raise GravError(
                f"{path} is truncated or corrupt: its header declares {count:,} {what} "
                f"but the file has only {size:,} bytes."
            )


def clean_mesh(vertices: np.ndarray, faces: np.ndarray, label: str):
    """Build a cleaned ``trimesh.Trimesh`` or refuse a degenerate one with a sentence.

    Merges duplicate vertices, drops zero-area and repeated faces and unused vertices,
    makes the winding consistent with outward normals where possible.

    Returns
    -------
    mesh : trimesh.Trimesh
    kept : (m',) int
        For every face of ``mesh``, the index of the input face it came from.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    label : str
        Name of the source, used in error sentences.
    """
    import trimesh

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        raise GravError(f"{label} has no faces; a grasp object needs a surface mesh.")
    if not np.all(np.isfinite(vertices)):
        raise GravError(f"{label} has NaN or infinite vertex coordinates.")
    big = float(np.abs(vertices).max()) if len(vertices) else 0.0
    if big > MAX_COORDINATE:
        raise GravError(
            f"{label} has vertex coordinates up to {big:.3g}, beyond ±{MAX_COORDINATE:g} in any unit "
            "(a hand-held object is at most 2 m across), so the file is corrupt."
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise GravError(f"{label} has faces that refer to vertices that do not exist.")
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    mesh.merge_vertices()
    keep = mesh.nondegenerate_faces(height=1e-12) & mesh.unique_faces()
    if not keep.any():
        raise GravError(f"{label} has only degenerate faces (zero area).")
    mesh.update_faces(keep)
    kept = np.flatnonzero(keep)
    mesh.remove_unreferenced_vertices()
    area = float(mesh.area)
    extent = float(np.max(mesh.extents))
    if not np.isfinite(area) or area <= 1e-12 * max(extent, 1e-12) ** 2 or extent <= 0:
        raise GravError(f"{label} has zero surface area.")
    centred = mesh.vertices - mesh.vertices.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if len(sv) < 3 or sv[2] <= 1e-7 * sv[0]:
        raise GravError(f"{label} is flat (all vertices lie in one plane), so it has zero volume.")
    trimesh.repair.fix_normals(mesh, multibody=True)
    if mesh.is_watertight:
        vol = float(mesh.volume)
        if abs(vol) <= 1e-9 * extent**3:
            raise GravError(f"{label} encloses zero volume.")
        if vol < 0:
            mesh.invert()
    if len(mesh.faces) != len(kept):  # pragma: no cover - trimesh keeps the face order
        raise RuntimeError("face bookkeeping lost while cleaning a mesh")
    return mesh, kept


def load_object(
    path: str | os.PathLike, units: str | None = None, name: str | None = None, auto: bool = True, cache: bool = True
) -> GraspObject:
    """Load a mesh file as a :class:`GraspObject` in metres.

    Parameters
    ----------
    path : str or PathLike
        OBJ, STL, PLY, GLB, GLTF or OFF file. A scene is merged into one mesh.
    units : {"mm", "cm", "m"}, optional
        The unit of the file's coordinates. Without it the file is read as metres and refused
        when its largest bounding-box extent is above 2 m or below 5 mm (the sentence says
        which unit it looks like).
    name : str, optional
        Object name; defaults to the file name without its suffix.
    auto : bool
        Propose grasp frames from the shape (:func:`grav_design.objects.auto_frames`).
    cache : bool
        Keep the parsed mesh in the disk cache (the design server's uploads do not).

    Returns
    -------
    GraspObject
        ``mesh`` cleaned (merged vertices, no degenerate faces, outward normals),
        ``watertight`` reported, ``content_hash`` of the vertices + faces in metres.

    Raises
    ------
    GravError
        One sentence naming the file: missing, unreadable, unsupported format, no faces,
        degenerate, or implausible size without ``units``.
    """
    p = Path(path)
    units = check_units(units)
    kind = path_kind(p, "object file")
    if kind is None:
        raise GravError(f"object file not found: {p}.")
    if kind == "dir":
        raise GravError(f"{p} is a folder, not a mesh file.")
    suffix = p.suffix.lower()
    if suffix not in MESH_FORMATS:
        kind = describe_file(p)
        if kind:
            raise GravError(f"{p} is {kind}, not a mesh; use OBJ, STL, PLY, GLB, GLTF or OFF.")
        raise GravError(
            f"{p} has the unsupported mesh format '{suffix or '(none)'}'; use OBJ, STL, PLY, GLB, GLTF or OFF."
        )
    try:
        with open(p, "rb") as fh:
            head = fh.read(1)
    except OSError as exc:
        raise GravError(f"{p} cannot be read ({exc.strerror or exc}).") from None
    if not head:
        raise GravError(f"{p} is empty (0 bytes).")

    if not cache:
        return _load_file(p, suffix, units, name, auto)
    key = _file_key(p, units, name, auto)
    hit = _STORE.load(key, stored.decode)
    if hit is not None:
        extra = hit["extra"]
        if units == "m" and len(hit["vertices"]):
            warn_metres(p, float(np.max(np.ptp(np.asarray(hit["vertices"]), axis=0))))
        return GraspObject(
            name=str(extra["name"]),
            vertices=hit["vertices"],
            faces=hit["faces"],
            frames={f.name: f for f in hit["frames"]},
            content_hash=hit["hash"],
            watertight=hit["watertight"],
            source=str(p.resolve()),
            units_in=str(extra["units_in"]),
            face_groups=hit["face_groups"],
            description=str(extra["description"]),
        )
    obj = _load_file(p, suffix, units, name, auto)
    _STORE.save(
        key,
        *stored.encode(
            obj.vertices,
            obj.faces,
            obj.content_hash,
            obj.watertight,
            obj.face_groups,
            obj.frames.values(),
            {"name": obj.name, "units_in": obj.units_in, "description": obj.description},
        ),
    )
    return obj


#: Sources and libraries whose content is part of every mesh-file entry's key (trimesh reads and
#: cleans the file; networkx and scipy serve its repairs).
_FILE_CODE = (("objects", "io/kinds.py"), ("trimesh", "numpy", "scipy", "networkx"))
_STORE = cache.ResultStore("objects", lambda: cache.source_version(*_FILE_CODE))


def _file_key(p: Path, units: str | None, name: str | None, auto: bool) -> str:
    """The ``objects/`` key of one mesh file: its resolved path and content (SHA-256 of the
    bytes), the unit, the name and ``auto``."""
    import hashlib

    h = hashlib.sha256()
    with open(p, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return cache.key_of(
        {"file": str(p.resolve()), "bytes": h.hexdigest(), "units": units, "name": name, "auto": bool(auto)}
    )


def _load_file(p: Path, suffix: str, units: str | None, name: str | None, auto: bool) -> GraspObject:
    """:func:`load_object` after the checks of the path, without the disk cache."""
    vertices, faces, part_names, part = _read_geometry(p, MESH_FORMATS[suffix])
    return object_from_geometry(p, vertices, faces, part_names, part, units, name, auto)


def object_from_geometry(
    p: Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    part_names: list[str],
    part: np.ndarray,
    units: str | None,
    name: str | None,
    auto: bool,
) -> GraspObject:
    """The :class:`GraspObject` of geometry read from the file ``p`` (vertices in file units,
    one part index per face): cleaned, scaled to metres, checked for a plausible size, framed."""
    units = check_units(units)
    mesh, kept = clean_mesh(vertices, faces, str(p))
    face_groups: dict[str, np.ndarray] = {}
    if len(part_names) > 1:  # a scene: every node becomes a face group (usable as a blocker)
        part = part[kept]
        for k, node in enumerate(part_names):
            idx = np.flatnonzero(part == k).astype(np.int64)
            if len(idx):
                key = node if node not in face_groups else f"{node}_{k}"
                face_groups[key] = idx

    extent = float(np.max(mesh.extents))
    if units is None:
        if extent > MAX_EXTENT_M or extent < MIN_EXTENT_M:
            guess = guess_unit(extent)
            if guess is not None:
                hint = f"which looks like {_UNIT_WORDS[guess]}; pass units='{guess}' (CLI: --object-units {guess}, or --units {guess} outside grav-design grasp)"
            elif extent < MIN_EXTENT_M:
                hint = "which is smaller than 5 mm if read as metres; pass units='m' if it really is that small"
            else:
                hint = "which is larger than 2 m if read as metres and fits no known unit; pass units='m' to accept it or rescale the file"
            raise GravError(f"{p} is {extent:.4g} units across, {hint}.")
        units_in = "m"
    else:
        units_in = units
        if units != "m":
            mesh.apply_scale(UNIT_SCALE[units])
        else:
            warn_metres(p, extent)

    frames = {}
    if auto:
        frames = {f.name: f for f in auto_frames(mesh)}
    return GraspObject(
        name=name or p.stem,
        mesh=mesh,
        frames=frames,
        content_hash=mesh_hash(mesh),
        watertight=bool(mesh.is_watertight),
        source=str(p.resolve()),
        units_in=units_in,
        face_groups=face_groups,
        description=f"mesh file {p.name}",
    )
