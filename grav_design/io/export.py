"""Exports of GraVs and meshes for Unity, Blender, MeshLab and spreadsheets.

Formats (chosen by the file suffix):

``.csv``
    One row per GraV point, first line a ``#`` comment naming the frame and units, second
    line the header ``x_mm, y_mm, z_mm, cost_deg, finger, element, <other costs>,
    <DOF>_deg ...`` (see :func:`csv_columns` and ``docs/file-formats.md``).
``.ply``
    Binary little-endian PLY: per vertex ``float x, y, z`` (metres), ``uchar red, green,
    blue`` and the extra properties ``float cost`` (degrees), ``uchar finger`` and
    ``uchar element``. This is the layout Pcx (the Unity point-cloud importer) reads; it
    refuses ASCII PLY.
``.obj``
    ``v x y z r g b`` lines (metres, colours as floats in [0, 1]); meshes add ``f`` lines.
``.glb``
    glTF 2.0 binary: one POINTS primitive with ``POSITION`` and ``COLOR_0`` (plus the
    application attribute ``_COST``); the GraV metadata sits in ``asset.extras``.

Frames (``frame=``):

``"object"``
    The object frame as the mesh defines it (right-handed, metres; YCB scans and the
    built-in objects are Z-up).
``"unity"``
    Unity's left-handed, Y-up frame in metres:
    ``(x, y, z)_unity = (-x, z, -y)_object`` (:data:`UNITY_FROM_OBJECT`). PLY (read
    verbatim by Pcx) and CSV hold these coordinates. OBJ and GLB are right-handed formats
    whose Unity importers (Unity's model importer, glTFast, UnityGLTF) mirror x on import,
    so for them the file holds the right-handed Y-up coordinates ``(x, z, -y)_object``
    that those importers turn into exactly the Unity coordinates above. Blender's glTF
    importer turns the same file back into the object frame.
``"y_up"``
    Right-handed Y-up (the glTF / OBJ convention): ``(x, y, z)_file = (x, z, -y)_object``.

Cost colours: the green -> yellow -> red ramp of the pictures (:func:`grav_design.colors.cost_colors`,
re-exported here), green = low cost, red = high, over ``[0, max cost]`` unless ``cost_range_deg``
is given; NaN costs are grey; the range used is written into every file (PLY/OBJ comment, GLB
extras).
"""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from grav_design import __version__
from grav_design.colors import COLORMAP_TEXT, check_cost_range, cost_colors, cost_range
from grav_design.colors import FINGER_COLORS as _PALETTE
from grav_design.colors import finger_colors as _finger_colors
from grav_design.errors import GravError
from grav_design.io.atomic import atomic_path
from grav_design.jsonable import json_default_or_str
from grav_design.names import DOFS, FINGERS, POINT_ELEMENTS

__all__ = [
    "FRAMES",
    "FORMATS",
    "UNITY_FROM_OBJECT",
    "Y_UP_FROM_OBJECT",
    "FINGER_COLORS",
    "cost_colors",
    "finger_colors",
    "frame_matrix",
    "csv_columns",
    "grav_colors",
    "export_grav",
    "export_points",
    "export_mesh",
]

FRAMES: tuple[str, ...] = ("object", "unity", "y_up")
FORMATS: tuple[str, ...] = ("csv", "ply", "obj", "glb")

#: Object frame (right-handed, Z-up, m) -> Unity (left-handed, Y-up, m): (x, y, z) -> (-x, z, -y).
UNITY_FROM_OBJECT = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: Object frame -> right-handed Y-up (glTF/OBJ convention): (x, y, z) -> (x, z, -y).
Y_UP_FROM_OBJECT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

_AXES_TEXT = {
    "object": "file (x, y, z) = object (x, y, z); right-handed; metres",
    "unity": "file (x, y, z) = object (-x, z, -y); Unity left-handed, Y up; metres",
    "y_up": "file (x, y, z) = object (x, z, -y); right-handed, Y up (glTF/OBJ convention); metres",
    "unity_via_importer": (
        "file (x, y, z) = object (x, z, -y), right-handed Y up; a Unity importer mirrors x on import, "
        "giving Unity (-x, z, -y) = object mapped to Unity's left-handed Y-up frame; metres"
    ),
}

#: Per-finger colours (sRGB, uchar) for ``color_by="finger"``, row = finger index: the palette
#: of :data:`grav_design.colors.FINGER_COLORS` (thumb orange, index blue, middle purple, ring
#: teal, little pink; none of them on the cost ramp's green-red axis).
FINGER_COLORS = np.array([_PALETTE[f] for f in FINGERS], dtype=np.uint8)


# --------------------------------------------------------------------------- colours


def finger_colors(finger: np.ndarray) -> np.ndarray:
    """(N,) int finger indices (into FINGERS) -> (N, 3) uint8 colours from :data:`FINGER_COLORS`
    (:func:`grav_design.colors.finger_colors`, which the pictures use; an export refuses an index
    outside 0..4 instead of colouring it grey)."""
    idx = np.asarray(finger, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= len(FINGERS)):
        raise GravError(f"finger indices must lie in 0..{len(FINGERS) - 1}, got {int(idx.min())}..{int(idx.max())}.")
    return _finger_colors(idx)


def grav_colors(
    grav: Any, color_by: str = "cost", cost_range_deg: Sequence[float] | None = None
) -> tuple[np.ndarray, dict[str, Any]]:
    """Per-point colours of a GraV and a description of the mapping.

    Parameters
    ----------
    grav : GraV
    color_by : ``"cost"`` (total joint rotation), ``"finger"``, or a key of ``grav.costs``
        (e.g. ``"weighted_deg"``).
    cost_range_deg : (lo, hi), optional, degrees mapped to pure green / pure red (finite, lo < hi;
        default ``(0, max cost)``, see :func:`grav_design.colors.cost_range`).

    Returns
    -------
    colors : (N, 3) uint8
    info : dict with ``color_by``, and for costs ``cost_range_deg`` and ``colormap``.
    """
    if color_by == "finger":
        names = ", ".join(f"{f}=({r},{g},{b})" for f, (r, g, b) in zip(FINGERS, FINGER_COLORS.tolist()))
        return finger_colors(grav.finger), {"color_by": "finger", "colormap": names}
    if color_by == "cost":
        values = np.asarray(grav.cost)
    else:
        costs = getattr(grav, "costs", {}) or {}
        if color_by not in costs:
            options = ", ".join(["cost", "finger", *sorted(costs)])
            raise GravError(f"unknown colouring {color_by!r}; choose one of: {options}.")
        values = np.asarray(costs[color_by])
    rng = cost_range(values, *(check_cost_range(cost_range_deg) if cost_range_deg is not None else (None, None)))
    colors = cost_colors(values, *rng)
    return colors, {"color_by": color_by, "cost_range_deg": [rng[0], rng[1]], "colormap": COLORMAP_TEXT}


# --------------------------------------------------------------------------- frames


def _check_frame(frame: str) -> str:
    if frame not in FRAMES:
        raise GravError(f"unknown frame {frame!r}; choose one of: {', '.join(FRAMES)}.")
    return frame


def frame_matrix(frame: str, fmt: str) -> tuple[np.ndarray, str]:
    """The 3x3 matrix taking object-frame coordinates to the coordinates stored in a file.

    Parameters
    ----------
    frame : one of :data:`FRAMES`
    fmt : one of :data:`FORMATS`

    Returns
    -------
    matrix : (3, 3) float; ``stored = matrix @ p_object``
    axes : str, the sentence written into the file describing the mapping
    """
    _check_frame(frame)
    if frame == "object":
        return np.eye(3), _AXES_TEXT["object"]
    if frame == "y_up":
        return Y_UP_FROM_OBJECT.copy(), _AXES_TEXT["y_up"]
    if fmt in ("obj", "glb"):  # right-handed formats; Unity's importers mirror x themselves
        return Y_UP_FROM_OBJECT.copy(), _AXES_TEXT["unity_via_importer"]
    return UNITY_FROM_OBJECT.copy(), _AXES_TEXT["unity"]


def _format_of(path: str | os.PathLike, fmt: str | None) -> str:
    if fmt is None:
        fmt = Path(path).suffix.lower().lstrip(".")
    fmt = fmt.lower()
    if fmt not in FORMATS:
        raise GravError(
            f"cannot export to {Path(path).name!r}: the file name must end in one of "
            f"{', '.join('.' + f for f in FORMATS)}."
        )
    return fmt


def _ascii(text: str) -> str:
    """One line of 7-bit ASCII (Pcx counts header bytes as characters)."""
    return "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in str(text).replace("\n", " "))


def _version() -> str:
    return str(__version__)


# --------------------------------------------------------------------------- writers (low level)


def _ply_bytes(
    vertices: np.ndarray,
    colors: np.ndarray | None,
    extra: Sequence[tuple[str, str, np.ndarray]] = (),
    faces: np.ndarray | None = None,
    comments: Sequence[str] = (),
) -> bytes:
    """Binary little-endian PLY; vertex properties float x y z, uchar red green blue, extras."""
    n = len(vertices)
    fields: list[tuple[str, str]] = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    header = ["ply", "format binary_little_endian 1.0"]
    header += [f"comment {_ascii(c)}" for c in comments]
    header.append(f"element vertex {n}")
    header += ["property float x", "property float y", "property float z"]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        header += ["property uchar red", "property uchar green", "property uchar blue"]
    ply_type = {"float": "<f4", "uchar": "u1", "int": "<i4", "double": "<f8"}
    for name, kind, _ in extra:
        fields.append((name, ply_type[kind]))
        header.append(f"property {kind} {name}")
    if faces is not None:
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    header.append("end_header")
    rec = np.zeros(n, dtype=np.dtype(fields))
    v = np.asarray(vertices, dtype=np.float64)
    rec["x"], rec["y"], rec["z"] = v[:, 0], v[:, 1], v[:, 2]
    if colors is not None:
        c = np.asarray(colors, dtype=np.uint8)
        rec["red"], rec["green"], rec["blue"] = c[:, 0], c[:, 1], c[:, 2]
    for name, _, values in extra:
        rec[name] = values
    out = ("\n".join(header) + "\n").encode("ascii") + rec.tobytes()
    if faces is not None:
        f = np.asarray(faces, dtype=np.int64)
        frec = np.zeros(len(f), dtype=np.dtype([("n", "u1"), ("i", "<i4", (3,))]))
        frec["n"] = 3
        frec["i"] = f
        out += frec.tobytes()
    return out


def _obj_text(
    vertices: np.ndarray, colors: np.ndarray | None, faces: np.ndarray | None, comments: Sequence[str]
) -> str:
    lines = [f"# {_ascii(c)}" for c in comments]
    v = np.asarray(vertices, dtype=np.float64)
    if colors is not None:
        c = np.asarray(colors, dtype=np.float64)[:, :3] / 255.0
        block = np.column_stack([v, c])
        body = "\n".join(["v %.7g %.7g %.7g %.4f %.4f %.4f" % tuple(row) for row in block.tolist()])
    else:
        body = "\n".join(["v %.7g %.7g %.7g" % tuple(row) for row in v.tolist()])
    if body:
        lines.append(body)
    if faces is not None and len(faces):
        f = np.asarray(faces, dtype=np.int64) + 1
        lines.append("\n".join(["f %d %d %d" % tuple(row) for row in f.tolist()]))
    return "\n".join(lines) + "\n"


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    s = np.asarray(c, dtype=np.float64) / 255.0
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)


def _glb_bytes(
    vertices: np.ndarray,
    colors: np.ndarray | None,
    faces: np.ndarray | None,
    cost: np.ndarray | None,
    extras: Mapping[str, Any],
    name: str,
    normals: np.ndarray | None = None,
) -> bytes:
    """glTF 2.0 binary with one primitive: POINTS (``faces`` None) or TRIANGLES.

    Attributes ``POSITION`` (float VEC3), ``NORMAL`` (float VEC3, unit) when ``normals`` is
    given, ``COLOR_0`` (normalised ubyte VEC4, linear), and ``_COST`` (float SCALAR, degrees)
    when ``cost`` is given; uint32 indices for triangles.
    """
    n = len(vertices)
    if n == 0:
        raise GravError("cannot write a GLB of an empty point set: glTF needs at least one vertex.")
    pos = np.ascontiguousarray(vertices, dtype="<f4")
    chunks: list[bytes] = [pos.tobytes()]
    accessors: list[dict[str, Any]] = [
        {
            "bufferView": 0,
            "componentType": 5126,
            "count": n,
            "type": "VEC3",
            "min": [float(v) for v in pos.min(axis=0)],
            "max": [float(v) for v in pos.max(axis=0)],
        }
    ]
    targets = [34962]
    attributes = {"POSITION": 0}
    if normals is not None:
        nrm = np.asarray(normals, dtype=np.float64).reshape(n, 3)
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        attributes["NORMAL"] = len(accessors)
        accessors.append({"bufferView": len(chunks), "componentType": 5126, "count": n, "type": "VEC3"})
        chunks.append(np.ascontiguousarray(nrm, dtype="<f4").tobytes())
        targets.append(34962)
    if colors is not None:
        # glTF vertex colours are linear; our colours are sRGB, so convert.
        col = np.empty((n, 4), dtype=np.uint8)
        col[:, :3] = np.round(_srgb_to_linear(colors[:, :3]) * 255.0).astype(np.uint8)
        col[:, 3] = 255
        attributes["COLOR_0"] = len(accessors)
        accessors.append(
            {"bufferView": len(chunks), "componentType": 5121, "normalized": True, "count": n, "type": "VEC4"}
        )
        chunks.append(col.tobytes())
        targets.append(34962)
    if cost is not None:
        attributes["_COST"] = len(accessors)
        accessors.append({"bufferView": len(chunks), "componentType": 5126, "count": n, "type": "SCALAR"})
        chunks.append(np.ascontiguousarray(cost, dtype="<f4").tobytes())
        targets.append(34962)
    primitive: dict[str, Any] = {"attributes": attributes, "mode": 0}
    if faces is not None:
        idx = np.ascontiguousarray(faces, dtype="<u4").reshape(-1)
        primitive = {"attributes": attributes, "mode": 4, "indices": len(accessors)}
        accessors.append({"bufferView": len(chunks), "componentType": 5125, "count": int(idx.size), "type": "SCALAR"})
        chunks.append(idx.tobytes())
        targets.append(34963)
    views, offset = [], 0
    for chunk, target in zip(chunks, targets):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(chunk), "target": target})
        offset += len(chunk)  # every chunk length is a multiple of 4
    binary = b"".join(chunks)
    gltf = {
        "asset": {"version": "2.0", "generator": f"grav_design {_version()}", "extras": dict(extras)},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": name}],
        "meshes": [{"name": name, "primitives": [primitive]}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(binary)}],
    }
    return _glb_container(gltf, binary)


def _octahedra(points: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Each point -> a small octahedron: (6N, 3) vertices and (8N, 3) outward faces."""
    offsets = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)
    tri = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    n = len(points)
    verts = (points[:, None, :] + radius_m * offsets[None]).reshape(-1, 3)
    faces = (tri[None] + 6 * np.arange(n)[:, None, None]).reshape(-1, 3)
    return verts, faces


def _glb_container(gltf: Mapping[str, Any], binary: bytes) -> bytes:
    js = json.dumps(gltf, separators=(",", ":"), default=json_default_or_str).encode("utf-8")
    js += b" " * (-len(js) % 4)
    binary = binary + b"\x00" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return (
        struct.pack("<4sII", b"glTF", 2, total)
        + struct.pack("<I4s", len(js), b"JSON")
        + js
        + struct.pack("<I4s", len(binary), b"BIN\x00")
        + binary
    )


def _write_bytes(path: Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        # the temporary file is private (0600); an export is for other programs and people
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
    return path


# --------------------------------------------------------------------------- public writers


def export_points(
    points: np.ndarray,
    path: str | os.PathLike,
    colors: np.ndarray | None = None,
    frame: str = "object",
    extra: Sequence[tuple[str, str, np.ndarray]] = (),
    comments: Sequence[str] = (),
    extras: Mapping[str, Any] | None = None,
    fmt: str | None = None,
) -> Path:
    """Write a coloured point set as PLY, OBJ or GLB (atomically).

    Parameters
    ----------
    points : (N, 3) float, metres, object frame
    path : destination; the suffix picks the format (``.ply``, ``.obj``, ``.glb``)
    colors : (N, 3) uint8 sRGB, optional (white when omitted)
    frame : one of :data:`FRAMES`
    extra : PLY-only extra vertex properties ``(name, "float"|"uchar"|"int", (N,) values)``
    comments : lines for the PLY/OBJ header
    extras : JSON-serialisable dict stored in the GLB ``asset.extras``
    fmt : force a format instead of the suffix

    Returns
    -------
    Path of the written file.
    """
    path = Path(path)
    fmt = _format_of(path, fmt)
    if fmt == "csv":
        raise GravError("CSV export needs a GraV (use export_grav); points alone go to .ply, .obj or .glb.")
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if colors is None:
        colors = np.full((len(p), 3), 255, dtype=np.uint8)
    colors = np.asarray(colors, dtype=np.uint8)
    if colors.ndim != 2 or colors.shape[1] not in (3, 4) or len(colors) != len(p):
        raise GravError(f"colours must be ({len(p)}, 3) or ({len(p)}, 4) uint8, got shape {colors.shape}.")
    colors = colors[:, :3]
    for name, _, values in extra:
        if np.asarray(values).reshape(-1).shape != (len(p),):
            raise GravError(f"extra property '{name}' needs one value per point ({len(p)}).")
    m, axes = frame_matrix(frame, fmt)
    stored = p @ m.T
    notes = [*comments, f"frame {frame}: {axes}"]
    if fmt == "ply":
        return _write_bytes(path, _ply_bytes(stored, colors, extra, None, notes))
    if fmt == "obj":
        return _write_bytes(path, _obj_text(stored, colors, None, notes).encode("ascii"))
    meta = dict(extras or {})
    meta.setdefault("frame", frame)
    meta.setdefault("axes", axes)
    cost = None
    for name, _, values in extra:
        if name == "cost":
            cost = np.asarray(values)
    return _write_bytes(path, _glb_bytes(stored, colors, None, cost, meta, path.name.split(".")[0] or "points"))


def csv_columns(grav: Any) -> list[str]:
    """Header of the CSV export of ``grav`` (see docs/file-formats.md for each column)."""
    costs = getattr(grav, "costs", {}) or {}
    other = [_cost_column(k) for k in costs if k != "total_rotation_deg"]
    return ["x_mm", "y_mm", "z_mm", "cost_deg", "finger", "element", *other, *(f"{d}_deg" for d in DOFS)]


def _cost_column(key: str) -> str:
    return key if key.endswith("_deg") else f"{key}_deg"


def _grav_comments(grav: Any, frame: str, axes: str, info: Mapping[str, Any]) -> list[str]:
    meta = getattr(grav, "metadata", {}) or {}
    obj = meta.get("object") or {}
    lines = [f"grav_design {_version()} GraV export: {len(grav.points)} fingertip points"]
    if obj:
        lines.append(f"object {obj.get('name', '?')} hash {obj.get('hash', '?')}")
    lines.append(
        f"step_deg {meta.get('step_deg', '?')} backend {meta.get('backend', '?')} scale {meta.get('scale', 1.0)}"
    )
    lines.append(f"frame {frame}: {axes}")
    if "cost_range_deg" in info:
        lo, hi = info["cost_range_deg"]
        lines.append(f"colour by {info['color_by']}: {info['colormap']}; range_deg {lo:.6g} {hi:.6g}")
    else:
        lines.append(f"colour by {info['color_by']}: {info['colormap']}")
    lines.append("cost: total joint rotation from the grasp pose, degrees")
    lines.append("finger: " + " ".join(f"{i}={f}" for i, f in enumerate(FINGERS)))
    lines.append("element: " + " ".join(f"{i}={e}" for i, e in enumerate(POINT_ELEMENTS)))
    return lines


def export_grav(
    grav: Any,
    path: str | os.PathLike,
    frame: str = "object",
    color_by: str = "cost",
    cost_range_deg: Sequence[float] | None = None,
    fmt: str | None = None,
    splat_mm: float | None = None,
) -> Path:
    """Export a GraV to CSV, PLY, OBJ or GLB, chosen by the suffix of ``path`` (atomic write).

    Parameters
    ----------
    grav : GraV
        ``points`` (N, 3) m object frame, ``cost`` (N,) deg, ``costs``, ``finger``, ``element``,
        ``joint_angles`` (N, 21) rad, ``metadata``.
    path : str or PathLike
        ``*.csv``, ``*.ply``, ``*.obj`` or ``*.glb``.
    frame : ``"object"`` (default), ``"unity"`` or ``"y_up"``; see the module docstring for
        the exact axis maps.
    color_by : ``"cost"`` (green = low, red = high), ``"finger"`` or a key of ``grav.costs``.
    cost_range_deg : (lo, hi) degrees, optional
        Colour range; default ``(0, max cost)``. Fix it to compare several files.
    fmt : str, optional
        Force a format instead of the suffix.
    splat_mm : float, optional, GLB only
        Write every point as a small coloured octahedron of this radius (mm) instead of a
        POINTS primitive, for viewers that draw no points (Blender renders, open3d's glTF
        reader, which skips POINTS primitives).

    Returns
    -------
    Path of the written file.
    """
    path = Path(path)
    fmt = _format_of(path, fmt)
    _check_frame(frame)
    if splat_mm is not None and (fmt != "glb" or not np.isfinite(splat_mm) or splat_mm <= 0):
        raise GravError("splat_mm applies to GLB exports only and must be a positive size in mm.")
    points = np.asarray(grav.points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    cost = np.asarray(grav.cost, dtype=np.float64).reshape(-1)
    finger = np.asarray(grav.finger).reshape(-1)
    element = np.asarray(grav.element).reshape(-1)
    if not (len(cost) == len(finger) == len(element) == n):
        raise GravError("the GraV is inconsistent: points, cost, finger and element differ in length.")
    m, axes = frame_matrix(frame, fmt)
    stored = points @ m.T
    if fmt == "csv":
        return _write_bytes(path, _grav_csv(grav, stored, frame, axes).encode("utf-8"))
    colors, info = grav_colors(grav, color_by, cost_range_deg)
    comments = _grav_comments(grav, frame, axes, info)
    if fmt == "ply":
        extra = [("cost", "float", cost), ("finger", "uchar", finger), ("element", "uchar", element)]
        return _write_bytes(path, _ply_bytes(stored, colors, extra, None, comments))
    if fmt == "obj":
        return _write_bytes(path, _obj_text(stored, colors, None, comments).encode("ascii"))
    extras = {
        "grav_design": _version(),
        "frame": frame,
        "axes": axes,
        "units": "metres",
        **info,
        "cost": "total joint rotation from the grasp pose, degrees (vertex attribute _COST)",
        "metadata": getattr(grav, "metadata", {}) or {},
    }
    if splat_mm is None:
        return _write_bytes(path, _glb_bytes(stored, colors, None, cost, extras, "GraV"))
    verts, faces = _octahedra(stored, splat_mm / 1000.0)
    extras["splat_mm"] = float(splat_mm)
    extras["splat"] = "each point is the centre of an octahedron (6 vertices, 8 triangles) of this radius"
    return _write_bytes(
        path, _glb_bytes(verts, np.repeat(colors, 6, axis=0), faces, np.repeat(cost, 6), extras, "GraV")
    )


def _grav_csv(grav: Any, stored_m: np.ndarray, frame: str, axes: str) -> str:
    n = len(stored_m)
    columns = csv_columns(grav)
    costs = getattr(grav, "costs", {}) or {}
    numeric: list[np.ndarray] = [stored_m[:, 0] * 1000.0, stored_m[:, 1] * 1000.0, stored_m[:, 2] * 1000.0]
    numeric.append(np.asarray(grav.cost, dtype=np.float64))
    other = [np.asarray(costs[k], dtype=np.float64) for k in costs if k != "total_rotation_deg"]
    angles = np.asarray(grav.joint_angles, dtype=np.float64).reshape(n, len(DOFS)) if n else np.zeros((0, len(DOFS)))
    deg = np.degrees(angles)
    fnames = (
        np.array(FINGERS, dtype=object)[np.asarray(grav.finger, dtype=np.int64)] if n else np.array([], dtype=object)
    )
    enames = (
        np.array(POINT_ELEMENTS, dtype=object)[np.asarray(grav.element, dtype=np.int64)]
        if n
        else np.array([], dtype=object)
    )
    head = np.column_stack(numeric) if n else np.zeros((0, 4))
    tail = np.column_stack(other + [deg]) if n else np.zeros((0, len(other) + len(DOFS)))
    row_fmt = ",".join(["%.4f"] * head.shape[1] + ["%s", "%s"] + ["%.4f"] * tail.shape[1])
    rows = [
        row_fmt % (*h, f, e, *t) for h, f, e, t in zip(head.tolist(), fnames.tolist(), enames.tolist(), tail.tolist())
    ]
    comment = (
        f"# grav_design {_version()} GraV CSV, {n} points; frame {frame}: {axes.replace('metres', 'millimetres')}; "
        "positions in mm, costs and joint angles in degrees"
    )
    return "\n".join([comment, ",".join(columns), *rows]) + "\n"


def export_mesh(
    mesh: Any,
    path: str | os.PathLike,
    frame: str = "object",
    vertex_colors: np.ndarray | None = None,
    fmt: str | None = None,
    comments: Sequence[str] = (),
    vertex_normals: np.ndarray | None = None,
) -> Path:
    """Write a triangle mesh as PLY (binary little-endian), OBJ or GLB, atomically.

    Parameters
    ----------
    mesh : trimesh.Trimesh (or anything with ``vertices`` (V, 3) m and ``faces`` (F, 3) int)
    path : destination; suffix ``.ply``, ``.obj`` or ``.glb``
    frame : one of :data:`FRAMES`, same axis maps as :func:`export_grav` so that an object
        and its GraV exported with the same frame and format line up in the target tool.
    vertex_colors : (V, 3) or (V, 4) uint8, optional
    comments : extra PLY/OBJ header lines
    vertex_normals : (V, 3) float, optional
        GLB only: written as the ``NORMAL`` attribute (mapped by the same frame matrix), so
        Blender, Unity and three.js shade a smooth surface (the hand's skin) smoothly.

    Returns
    -------
    Path of the written file.

    Notes
    -----
    Triangle order is kept. In the ``unity`` frame the mirror turns the counter-clockwise
    (outward) winding into clockwise, which is Unity's front-face convention.
    """
    path = Path(path)
    fmt = _format_of(path, fmt)
    if fmt == "csv":
        raise GravError("a mesh cannot be exported as CSV; use .ply, .obj or .glb.")
    _check_frame(frame)
    vertices = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    colors = None
    if vertex_colors is not None:
        colors = np.asarray(vertex_colors, dtype=np.uint8)
        if colors.ndim != 2 or len(colors) != len(vertices) or colors.shape[1] not in (3, 4):
            raise GravError(f"vertex_colors must be ({len(vertices)}, 3) or ({len(vertices)}, 4) uint8.")
        colors = colors[:, :3]
    normals = None
    if vertex_normals is not None:
        normals = np.asarray(vertex_normals, dtype=np.float64)
        if normals.shape != vertices.shape or not np.all(np.isfinite(normals)):
            raise GravError(f"vertex_normals must be ({len(vertices)}, 3) finite numbers.")
    m, axes = frame_matrix(frame, fmt)
    stored = vertices @ m.T
    notes = [f"grav_design {_version()} mesh export", *comments, f"frame {frame}: {axes}"]
    if fmt == "ply":
        return _write_bytes(path, _ply_bytes(stored, colors, (), faces, notes))
    if fmt == "obj":
        return _write_bytes(path, _obj_text(stored, colors, faces, notes).encode("ascii"))
    extras = {"grav_design": _version(), "frame": frame, "axes": axes, "units": "metres", "comments": list(comments)}
    return _write_bytes(
        path,
        _glb_bytes(
            stored,
            colors,
            faces,
            None,
            extras,
            path.name.split(".")[0] or "mesh",
            normals=None if normals is None else normals @ m.T,
        ),
    )
