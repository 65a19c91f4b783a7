"""Objects as cache entries (grav_design/cache.py, kind ``objects/``): plain arrays and a JSON
document that give the object back bit for bit (vertices, faces, face groups, every frame's
numbers as stored, not normalised again), checked against the content hash on the way in."""

from __future__ import annotations

from typing import Any

import numpy as np

from grav_design.io import content_hash as _content_hash
from grav_design.objects.types import GraspFrame


def mesh_hash(mesh) -> str:
    """Content hash of a mesh: SHA-256 of its float64 vertex and int64 face bytes (16 hex chars).

    ``mesh`` is anything with ``vertices`` and ``faces`` (a Trimesh, a GraspObject)."""
    v = np.ascontiguousarray(mesh.vertices, dtype="<f8")
    f = np.ascontiguousarray(mesh.faces, dtype="<i8")
    return _content_hash(v.tobytes(), f.tobytes())


class _Arrays:
    """Vertices and faces with the attribute names :func:`mesh_hash` reads."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices, self.faces = vertices, faces


def encode(
    vertices: np.ndarray,
    faces: np.ndarray,
    content_hash: str,
    watertight: bool,
    face_groups: dict[str, np.ndarray],
    frames,
    extra: dict[str, Any],
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(arrays, doc) of one object; ``extra`` is any further JSON the caller keeps (floats exact)."""
    arrays = {"vertices": np.asarray(vertices, dtype=np.float64), "faces": np.asarray(faces, dtype=np.int64)}
    groups = list(face_groups)
    for i, g in enumerate(groups):
        arrays[f"group_{i}"] = np.asarray(face_groups[g], dtype=np.int64)
    doc = {
        "hash": content_hash,
        "watertight": bool(watertight),
        "groups": groups,
        "frames": [
            {
                "name": f.name,
                "kind": f.kind,
                "origin": [float(v) for v in f.origin],
                "axis": [float(v) for v in f.axis],
                "approach": [float(v) for v in f.approach],
                "width_m": float(f.width_m),
                "templates": list(f.templates),
                "description": f.description,
            }
            for f in frames
        ],
        "extra": extra,
    }
    return arrays, doc


def decode(arrays: dict[str, np.ndarray], doc: dict[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`encode`: dict of vertices, faces, hash, watertight, face_groups, frames
    (a list) and extra. Refuses (ValueError) an entry that does not hold together."""
    vertices = np.ascontiguousarray(arrays["vertices"], dtype=np.float64)
    faces = np.ascontiguousarray(arrays["faces"], dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3 or not len(faces):
        raise ValueError("its mesh arrays are malformed")
    if not np.isfinite(vertices).all() or faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError("its mesh arrays are malformed")
    if mesh_hash(_Arrays(vertices, faces)) != doc["hash"]:
        raise ValueError("its mesh does not match its content hash")
    groups = {}
    for i, g in enumerate(doc["groups"]):
        idx = np.ascontiguousarray(arrays[f"group_{i}"], dtype=np.int64).reshape(-1)
        if len(idx) and (idx.min() < 0 or idx.max() >= len(faces)):
            raise ValueError(f"its face group '{g}' is out of range")
        groups[str(g)] = idx
    frames = [
        GraspFrame.restore(
            f["name"], f["kind"], f["origin"], f["axis"], f["approach"], f["width_m"], f["templates"], f["description"]
        )
        for f in doc["frames"]
    ]
    if not isinstance(doc["extra"], dict):
        raise ValueError("its record is malformed")
    return dict(
        vertices=vertices,
        faces=faces,
        hash=str(doc["hash"]),
        watertight=bool(doc["watertight"]),
        face_groups=groups,
        frames=frames,
        extra=doc["extra"],
    )
