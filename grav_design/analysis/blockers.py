"""Region blockers in the analysis: ``obstruct`` shrinks reach fields, ``forbid`` removes faces.

The blockers are those of :mod:`grav_design.simulate.blockers` (object frame). The GraV's own
blockers (metadata ``blockers``) apply automatically in :func:`grav_design.analysis.analyze`;
more can be added there.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable

import numpy as np

from grav_design.simulate.blockers import as_blockers
from solvers.sdf import mesh_sdf


def grav_blockers(grav, extra: Iterable[Any] = ()) -> list:
    """The GraV's recorded blockers plus ``extra`` (Blocker, ``kind:shape:values`` text, dict)."""
    return as_blockers(list(grav.metadata.get("blockers") or []) + list(extra or ()))


def object_inside(obj, spacing_m: float = 0.002) -> Callable[[np.ndarray], np.ndarray] | None:
    """``inside(points (n, 3) m) -> (n,) bool`` for the object's solid, or None without an object.

    Uses the robust signed-distance grid of ``solvers.sdf`` (voxel-fill sign, works for open
    scans), negative inside.
    """
    if obj is None:
        return None
    mesh = getattr(obj, "mesh", obj)
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        return None
    grid = mesh_sdf(
        np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64), spacing=spacing_m, band=4 * spacing_m
    )

    def inside(points: np.ndarray) -> np.ndarray:
        return grid.sample(np.asarray(points, np.float64).reshape(-1, 3)) < 0.0

    return inside


def keep_out_for(blockers: Iterable[Any], obj=None, spacing_m: float = 0.002):
    """Space a reach field's closing may not fill: ``obstruct`` blockers and the object's solid.

    Returns
    -------
    callable(points (n, 3) m) -> (n,) bool, or None when there is nothing to keep out.
    """
    obstruct = [b for b in blockers if b.kind == "obstruct"]
    inside = object_inside(obj, spacing_m)
    if not obstruct and inside is None:
        return None

    def keep_out(points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, np.float64).reshape(-1, 3)
        out = np.zeros(len(p), bool)
        if inside is not None:
            out |= inside(p)
        for b in obstruct:
            out |= b.contains(p, obj, spacing=spacing_m)
        return out

    return keep_out


def forbid_for(blockers: Iterable[Any], obj=None, spacing_m: float = 0.002):
    """Faces the haptic patches may not use: inside a ``forbid`` blocker.

    A face is forbidden when its centroid lies inside the blocker's region; for a face-group
    blocker (``forbid:faces:blade``) the group's own faces are always forbidden too, however
    small the margin.

    Returns
    -------
    callable(refined_mesh, centroids (F, 3) m, parent (F,) int) -> (F,) bool, or None.
    """
    forbid = [b for b in blockers if b.kind == "forbid"]
    if not forbid:
        return None
    groups = getattr(obj, "face_groups", {}) or {}

    def forbidden(mesh, centroids: np.ndarray, parent: np.ndarray) -> np.ndarray:
        out = np.zeros(len(centroids), bool)
        for b in forbid:
            if b.shape == "faces" and b.group in groups:
                out |= np.isin(parent, np.asarray(groups[b.group], np.int64))
            out |= b.contains(centroids, obj, spacing=spacing_m)
        return out

    return forbidden
