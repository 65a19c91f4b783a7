"""Triangle meshes for the things a render shows: capsules, discs, bars, coarse copies.

All functions take and return numpy arrays: vertices ``(n, 3)`` float (metres) and faces
``(m, 3)`` int.
"""

from __future__ import annotations

import numpy as np


def _frame_from_axis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to each ``axis`` (k, 3) and to each other."""
    axis = np.asarray(axis, dtype=float).reshape(-1, 3)
    helper = np.where(np.abs(axis[:, 2:3]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
    u = np.cross(axis, helper)
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    v = np.cross(axis, u)
    return u, v


def capsule_template(sectors: int = 12, rings: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit capsule template along +Z.

    Parameters
    ----------
    sectors : int
        Vertices around the axis.
    rings : int
        Latitude rings per hemisphere (besides the pole).

    Returns
    -------
    sphere : (n, 3) float
        Unit-sphere offsets of the vertices.
    upper : (n,) bool
        Vertices that belong to the far end (moved by the capsule's length).
    faces : (m, 3) int
    """
    lats_low = np.linspace(-np.pi / 2, 0.0, rings + 1)  # south pole .. equator
    lats_high = np.linspace(0.0, np.pi / 2, rings + 1)  # equator .. north pole
    lats = np.concatenate([lats_low, lats_high])
    upper_ring = np.concatenate([np.zeros(rings + 1, bool), np.ones(rings + 1, bool)])
    phi = np.linspace(0.0, 2 * np.pi, sectors, endpoint=False)
    vert_rings: list[np.ndarray] = []
    upper_rings: list[np.ndarray] = []
    for lat, up in zip(lats, upper_ring):
        ring = np.stack([np.cos(lat) * np.cos(phi), np.cos(lat) * np.sin(phi), np.full(sectors, np.sin(lat))], 1)
        vert_rings.append(ring)
        upper_rings.append(np.full(sectors, up))
    verts = np.concatenate(vert_rings)
    upper = np.concatenate(upper_rings)
    faces = []
    n_rings = len(lats)
    for r in range(n_rings - 1):
        for s in range(sectors):
            a = r * sectors + s
            b = r * sectors + (s + 1) % sectors
            c = (r + 1) * sectors + s
            d = (r + 1) * sectors + (s + 1) % sectors
            faces.append((a, b, d))
            faces.append((a, d, c))
    return verts, upper, np.asarray(faces, dtype=np.int64)


def capsules_mesh(
    a: np.ndarray, b: np.ndarray, radius: np.ndarray, sectors: int = 12, rings: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """One triangle mesh for many capsules.

    Parameters
    ----------
    a, b : (k, 3) float, metres
        Axis end points.
    radius : (k,) float, metres

    Returns
    -------
    vertices : (k * n, 3) float, metres
    faces : (k * m, 3) int
    """
    a = np.asarray(a, float).reshape(-1, 3)
    b = np.asarray(b, float).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radius, float).reshape(-1), (len(a),))
    sphere, upper, faces = capsule_template(sectors, rings)
    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    z = np.where(length[:, None] > 1e-12, axis / np.maximum(length[:, None], 1e-12), np.array([[0.0, 0.0, 1.0]]))
    u, v = _frame_from_axis(z)
    # vertex = a + r * (sx u + sy v + sz z) + upper * (b - a)
    off = (
        sphere[None, :, 0:1] * u[:, None, :]
        + sphere[None, :, 1:2] * v[:, None, :]
        + sphere[None, :, 2:3] * z[:, None, :]
    ) * r[:, None, None]
    verts = a[:, None, :] + off + upper[None, :, None] * axis[:, None, :]
    n = len(sphere)
    all_faces = faces[None, :, :] + (np.arange(len(a)) * n)[:, None, None]
    return verts.reshape(-1, 3), all_faces.reshape(-1, 3)


def disc_mesh(
    centre: np.ndarray, normal: np.ndarray, radius: float, thickness: float = 0.0015, sectors: int = 24
) -> tuple[np.ndarray, np.ndarray]:
    """A flat cylinder (a button) centred on ``centre`` facing ``normal``.

    Parameters
    ----------
    centre : (3,) metres; normal : (3,); radius, thickness : metres

    Returns
    -------
    vertices (2 * sectors + 2, 3), faces (4 * sectors, 3)
    """
    c = np.asarray(centre, float).reshape(3)
    nrm = np.asarray(normal, float).reshape(3)
    nn = np.linalg.norm(nrm)
    nrm = nrm / nn if nn > 1e-12 else np.array([0.0, 0.0, 1.0])
    u, v = _frame_from_axis(nrm[None])
    u, v = u[0], v[0]
    phi = np.linspace(0, 2 * np.pi, sectors, endpoint=False)
    ring = radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    top = c + ring + nrm * thickness / 2
    bot = c + ring - nrm * thickness / 2
    verts = np.concatenate([top, bot, [c + nrm * thickness / 2], [c - nrm * thickness / 2]])
    ct, cb = 2 * sectors, 2 * sectors + 1
    faces = []
    for s in range(sectors):
        t0, t1 = s, (s + 1) % sectors
        b0, b1 = sectors + s, sectors + (s + 1) % sectors
        faces += [(ct, t0, t1), (cb, b1, b0), (t0, b0, b1), (t0, b1, t1)]
    return verts, np.asarray(faces, dtype=np.int64)


def box_mesh(centre: np.ndarray, axes: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An oriented box: ``axes`` (3, 3) rows are unit axes, ``half`` (3,) half extents (m)."""
    c = np.asarray(centre, float).reshape(3)
    ax = np.asarray(axes, float).reshape(3, 3)
    h = np.asarray(half, float).reshape(3)
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    verts = c + (signs * h) @ ax
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ],
        dtype=np.int64,
    )
    return verts, faces


def cluster_simplify(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """A coarse copy of a mesh by vertex clustering on a grid (deterministic).

    Vertices in one grid cell merge into their mean; faces that collapse are dropped. The grid
    is refined until the face count is at most ``max_faces`` or cannot shrink further.

    Parameters
    ----------
    vertices : (n, 3) float; faces : (m, 3) int; max_faces : int

    Returns
    -------
    vertices (n', 3), faces (m', 3) with m' <= max(m, ...) (the input when it is small enough)
    """
    vertices = np.asarray(vertices, float)
    faces = np.asarray(faces, np.int64)
    if len(faces) <= max_faces or not len(vertices):
        return vertices, faces
    lo = vertices.min(0)
    extent = float(np.max(vertices.max(0) - lo)) or 1.0
    # cells along the longest side: faces ~ 2 * cells^2 for a closed surface
    cells = max(4, int(np.sqrt(max_faces / 2.0) * 1.1))
    best = (vertices, faces)
    for _ in range(12):
        size = extent / cells
        key = np.floor((vertices - lo) / size).astype(np.int64)
        _, inverse = np.unique(key, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        counts = np.bincount(inverse)
        new_v = np.zeros((len(counts), 3))
        np.add.at(new_v, inverse, vertices)
        new_v /= counts[:, None]
        f = inverse[faces]
        keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
        f = f[keep]
        if len(f):
            f = np.unique(np.sort(f, axis=1), axis=0, return_index=True)[1]
            f = inverse[faces][keep][np.sort(f)]
        best = (new_v, f)
        if len(f) <= max_faces:
            break
        cells = max(4, int(cells * 0.8))
    return best
