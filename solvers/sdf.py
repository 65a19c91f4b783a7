"""Signed distance fields: grids of triangle meshes (robust for open scans) and analytic shapes.

Mesh grid (:func:`mesh_sdf`)
----------------------------
Nodes ``origin + h·(i, j, k)`` on the mesh's bounding box grown by ``band + h``.

1. **Unsigned distance, exact within a band.** For every triangle, every node inside the
   triangle's bounding box grown by ``band`` gets the exact point–triangle distance
   (Ericson's closest-point test) and keeps the minimum. A node closer than ``band`` to the
   surface is inside the grown box of its nearest triangle, so every value below ``band`` is
   the exact distance to the mesh; all other nodes hold ``band`` (clamped).
2. **Sign by voxel fill.** Shell = nodes with unsigned distance ``<= h/2`` (the segment
   between two face-adjacent nodes on opposite sides of the surface always has an end within
   ``h/2`` of it, so the shell separates inside from outside). Holes of open scans up to about
   ``2·close_holes·h`` wide are closed by dilating the shell ``close_holes`` times before the
   exterior is flooded from the grid border (face connectivity); the exterior is then grown
   back (geodesically, not across the shell) by ``close_holes + 1`` nodes. Non-shell nodes not
   reached are inside (negative). Shell nodes are inside when they touch an inside node.

With ``bounds`` (e.g. the hand's reach) only that part of the grid is built; the border can
then lie inside the object, so each connected region of non-shell nodes takes its sign from the
generalised winding number at one of its nodes.

Error: node values are exact up to the band; the sign can be wrong only on shell nodes
(``|d| <= h/2``) and near holes wider than the closing. Trilinear interpolation between
nodes adds at most ``h·√3/2`` (the distance is 1-Lipschitz), typically far less on flat
parts; errors are largest at sharp edges and thin parts thinner than ``h``.

Grids are cached in memory by the content of the vertex/face arrays and the parameters, and,
when the caller passes a ``store`` (an object with ``load(key)`` and ``save(key, origin,
spacing, values, band)``, e.g. grav_design's on-disk cache), persistently. With ``snap_nodes``
the crop box is grown outward to whole blocks of that many nodes on the mesh's lattice, so
bounds that move a little (a nudged wrist) give the same grid, hence the same cache entry,
and identical node values.
"""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from solvers.geometry import _min_tri_sq, _pt_tri_sq, winding_number
from solvers.kernels import kernel

__all__ = [
    "SDFGrid",
    "mesh_sdf",
    "sample_grid",
    "capsule_sdf",
    "sphere_sdf",
    "box_sdf",
    "ConvexPolytope",
    "clear_cache",
]

_CACHE: "OrderedDict[str, SDFGrid]" = OrderedDict()
_CACHE_SIZE = 16


@dataclass(frozen=True)
class SDFGrid:
    """A signed distance grid.

    Attributes
    ----------
    origin : (3,) float64
        Position of node (0, 0, 0), metres.
    spacing : float
        Node spacing h, metres.
    values : (nx, ny, nz) float64
        Signed distance at the nodes (negative inside), clamped to ``[-band, band]``.
    band : float
        Distances are exact below this magnitude, metres.
    """

    origin: np.ndarray
    spacing: float
    values: np.ndarray
    band: float

    @property
    def shape(self) -> tuple[int, int, int]:
        nx, ny, nz = self.values.shape
        return (nx, ny, nz)

    def sample(self, points: np.ndarray) -> np.ndarray:
        """Trilinear signed distance at ``points`` (n, 3); ``band`` + distance to the box outside it."""
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        return sample_grid(self.values, self.origin, self.spacing, self.band, pts)


@kernel()
def _trilinear(values, ox, oy, oz, inv_h, band, px, py, pz):
    nx, ny, nz = values.shape
    fx = (px - ox) * inv_h
    fy = (py - oy) * inv_h
    fz = (pz - oz) * inv_h
    if fx < 0.0 or fy < 0.0 or fz < 0.0 or fx > nx - 1 or fy > ny - 1 or fz > nz - 1:
        # outside the grid: the box is grown by >= band, so the surface is >= band away
        h = 1.0 / inv_h
        dx = max(max(-fx, fx - (nx - 1)), 0.0) * h
        dy = max(max(-fy, fy - (ny - 1)), 0.0) * h
        dz = max(max(-fz, fz - (nz - 1)), 0.0) * h
        return band + math.sqrt(dx * dx + dy * dy + dz * dz)
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    k = min(int(fz), nz - 2)
    tx = fx - i
    ty = fy - j
    tz = fz - k
    c00 = values[i, j, k] * (1 - tx) + values[i + 1, j, k] * tx
    c01 = values[i, j, k + 1] * (1 - tx) + values[i + 1, j, k + 1] * tx
    c10 = values[i, j + 1, k] * (1 - tx) + values[i + 1, j + 1, k] * tx
    c11 = values[i, j + 1, k + 1] * (1 - tx) + values[i + 1, j + 1, k + 1] * tx
    c0 = c00 * (1 - ty) + c10 * ty
    c1 = c01 * (1 - ty) + c11 * ty
    return c0 * (1 - tz) + c1 * tz


@kernel("f8[::1](rf8[:,:,::1], rf8[::1], f8, f8, rf8[:,::1])")
def sample_grid(values, origin, spacing, band, points):
    """Trilinear interpolation of a node grid at points (n, 3) -> (n,); see :class:`SDFGrid`."""
    n = points.shape[0]
    out = np.empty(n)
    inv_h = 1.0 / spacing
    for q in range(n):
        out[q] = _trilinear(
            values, origin[0], origin[1], origin[2], inv_h, band, points[q, 0], points[q, 1], points[q, 2]
        )
    return out


@kernel("f8[:,:,::1](f8[:,:,::1], f8[::1], f8, i8[::1], f8)")  # in the AOT module: a cold grid needs no numba
def _unsigned_band(tris, origin, h, shape, band):
    nx, ny, nz = shape[0], shape[1], shape[2]
    out = np.full((nx, ny, nz), band * band)
    for t in range(tris.shape[0]):
        ax, ay, az = tris[t, 0, 0], tris[t, 0, 1], tris[t, 0, 2]
        bx, by, bz = tris[t, 1, 0], tris[t, 1, 1], tris[t, 1, 2]
        cx, cy, cz = tris[t, 2, 0], tris[t, 2, 1], tris[t, 2, 2]
        lo0 = max(int(math.floor((min(ax, min(bx, cx)) - band - origin[0]) / h)), 0)
        lo1 = max(int(math.floor((min(ay, min(by, cy)) - band - origin[1]) / h)), 0)
        lo2 = max(int(math.floor((min(az, min(bz, cz)) - band - origin[2]) / h)), 0)
        hi0 = min(int(math.ceil((max(ax, max(bx, cx)) + band - origin[0]) / h)), nx - 1)
        hi1 = min(int(math.ceil((max(ay, max(by, cy)) + band - origin[1]) / h)), ny - 1)
        hi2 = min(int(math.ceil((max(az, max(bz, cz)) + band - origin[2]) / h)), nz - 1)
        # bounding sphere of the triangle: |p - c| - R is a lower bound of its distance
        gx, gy, gz = (ax + bx + cx) / 3.0, (ay + by + cy) / 3.0, (az + bz + cz) / 3.0
        rad = math.sqrt(
            max(
                (ax - gx) ** 2 + (ay - gy) ** 2 + (az - gz) ** 2,
                max((bx - gx) ** 2 + (by - gy) ** 2 + (bz - gz) ** 2, (cx - gx) ** 2 + (cy - gy) ** 2 + (cz - gz) ** 2),
            )
        )
        for i in range(lo0, hi0 + 1):
            px = origin[0] + i * h
            for j in range(lo1, hi1 + 1):
                py = origin[1] + j * h
                for k in range(lo2, hi2 + 1):
                    pz = origin[2] + k * h
                    lb = math.sqrt((px - gx) ** 2 + (py - gy) ** 2 + (pz - gz) ** 2) - rad
                    if lb > 0.0 and lb * lb >= out[i, j, k]:
                        continue
                    d = _pt_tri_sq(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz)
                    if d < out[i, j, k]:
                        out[i, j, k] = d
    return np.sqrt(out)


def _key(vertices: np.ndarray, faces: np.ndarray, *params) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    h.update(repr(params).encode())
    return h.hexdigest()


def clear_cache() -> None:
    """Forget all cached grids."""
    _CACHE.clear()


def mesh_sdf(
    vertices: np.ndarray,
    faces: np.ndarray,
    spacing: float = 0.002,
    band: float = 0.02,
    close_holes: int = 2,
    signed: bool = True,
    cache: bool = True,
    bounds: np.ndarray | None = None,
    snap_nodes: int = 0,
    store=None,
) -> SDFGrid:
    """Signed distance grid of a triangle mesh (watertight or an open scan).

    Parameters
    ----------
    vertices : (v, 3) float, metres
    faces : (t, 3) int
    spacing : float, metres
        Node spacing h (default 2 mm).
    band : float, metres
        Distances are exact below ``band`` and clamped to it beyond; pick at least the largest
        query radius plus ``h·√3``.
    close_holes : int
        Holes in open scans up to about ``2·close_holes·spacing`` wide are closed for the sign.
    signed : bool
        False gives the unsigned distance (e.g. for a face selection, a surface patch).
    cache : bool
        Reuse a grid built earlier for the same arrays and parameters.
    bounds : (2, 3) float, metres, optional
        Only build the grid inside this box (e.g. the hand's reach around the wrist), so large
        objects stay cheap. When the box cuts the mesh's own box, the sign of each connected
        region of non-shell nodes is taken from the generalised winding number at one of its
        nodes instead of from the border (which may then lie inside the object).
    snap_nodes : int
        Grow the ``bounds`` outward to whole blocks of this many nodes (0: no snapping).
    store : object with ``load(key)`` / ``save(key, origin, spacing, values, band)``, optional
        Persistent cache consulted after the in-memory one (``cache`` must be True).

    Returns
    -------
    SDFGrid
    """
    vertices = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0 or len(vertices) == 0:
        raise ValueError("the mesh has no triangles")
    if not (spacing > 0 and band > 0):
        raise ValueError("spacing and band must be positive")
    h = float(spacing)
    if bounds is not None and snap_nodes > 0:
        b = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
        full_lo = vertices.min(axis=0) - band - h
        block = h * int(snap_nodes)
        bounds = np.stack(
            [full_lo + np.floor((b[0] - full_lo) / block) * block, full_lo + np.ceil((b[1] - full_lo) / block) * block]
        )
    bkey = None if bounds is None else np.asarray(bounds, dtype=np.float64).reshape(2, 3).round(9).tolist()
    key = _key(vertices, faces, float(spacing), float(band), int(close_holes), bool(signed), bkey)
    if cache and key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    if cache and store is not None:
        hit = store.load(key)
        if hit is not None:
            grid = SDFGrid(*hit)
            _remember(key, grid)
            return grid

    from scipy import ndimage  # lazy, after the caches: a cached grid needs no scipy.ndimage

    lo = vertices.min(axis=0) - band - h
    hi = vertices.max(axis=0) + band + h
    cropped = False
    if bounds is not None:
        b = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
        cropped = bool(np.any(b[0] > lo) or np.any(b[1] < hi))
        lo = np.maximum(lo, b[0])
        hi = np.minimum(hi, b[1])
        if np.any(hi <= lo):
            raise ValueError("the bounds do not overlap the mesh (grown by the band)")
        # keep the nodes on the uncropped lattice so that cropping does not move them
        full_lo = vertices.min(axis=0) - band - h
        lo = full_lo + np.floor((lo - full_lo) / h) * h
    shape = np.ceil((hi - lo) / h).astype(np.int64) + 1
    tris = np.ascontiguousarray(vertices[faces])
    ud = _unsigned_band(
        tris,
        np.ascontiguousarray(lo, dtype=np.float64),
        float(h),
        np.ascontiguousarray(shape, dtype=np.int64),
        float(band),
    )
    if not signed:
        grid = SDFGrid(lo, h, ud, float(band))
    else:
        shell = ud <= 0.5 * h * (1 + 1e-9)
        face = ndimage.generate_binary_structure(3, 1)
        blocked = ndimage.binary_dilation(shell, face, iterations=close_holes) if close_holes > 0 else shell
        lab, n_lab = ndimage.label(~blocked, face)
        if not cropped:  # the border is at least band + h from the surface: outside
            border = np.unique(
                np.concatenate(
                    [
                        lab[0].ravel(),
                        lab[-1].ravel(),
                        lab[:, 0].ravel(),
                        lab[:, -1].ravel(),
                        lab[:, :, 0].ravel(),
                        lab[:, :, -1].ravel(),
                    ]
                )
            )
            outside_labels = border[border > 0]
        else:  # one winding-number test per connected region
            flat = lab.ravel()
            labels, first = np.unique(flat, return_index=True)
            keep = labels > 0
            labels, first = labels[keep], first[keep]
            nodes = lo + h * np.stack(np.unravel_index(first, lab.shape), axis=1)
            w = winding_number(np.ascontiguousarray(nodes), vertices, faces)
            outside_labels = labels[w <= 0.5]
        exterior = np.isin(lab, outside_labels)
        if close_holes > 0:
            exterior = ndimage.binary_dilation(exterior, face, iterations=close_holes + 1, mask=~shell)
        inside = ~shell & ~exterior
        shell_in = shell & ndimage.binary_dilation(inside, face)
        sdf = np.where(inside | shell_in, -ud, ud)
        grid = SDFGrid(lo, h, sdf, float(band))
    if cache:
        _remember(key, grid)
        if store is not None:
            store.save(key, grid.origin, grid.spacing, grid.values, grid.band)
    return grid


def _remember(key: str, grid: SDFGrid) -> None:
    _CACHE[key] = grid
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)


# ----------------------------------------------------------------------------- analytic shapes
def capsule_sdf(points: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """Exact signed distance (n,) to the capsule with axis ``a b`` (3,) and ``radius``, metres."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    a = np.asarray(a, dtype=np.float64)
    ab = np.asarray(b, dtype=np.float64) - a
    den = float(ab @ ab)
    t = np.clip(((p - a) @ ab) / den, 0.0, 1.0) if den > 0 else np.zeros(len(p))
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1) - radius


def sphere_sdf(points: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Exact signed distance (n,) to a sphere, metres."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.linalg.norm(p - np.asarray(centre, dtype=np.float64), axis=1) - radius


def box_sdf(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Exact signed distance (n,) to the axis-aligned box ``[lo, hi]``, metres."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    c = 0.5 * (lo + hi)
    e = 0.5 * (hi - lo)
    q = np.abs(p - c) - e
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


@dataclass(frozen=True)
class ConvexPolytope:
    """A convex polytope (e.g. the palm slab) with an exact signed distance.

    Attributes
    ----------
    planes : (m, 4) float64
        Outward unit normals and offsets: ``n·x + d <= 0`` inside.
    triangles : (t, 3, 3) float64
        Hull triangles, for the exact distance outside.
    """

    planes: np.ndarray
    triangles: np.ndarray

    @classmethod
    def from_points(cls, points: np.ndarray) -> "ConvexPolytope":
        """Convex hull of points (k, 3)."""
        from scipy.spatial import ConvexHull

        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        hull = ConvexHull(pts)
        eq = hull.equations
        # merge coplanar facets so the plane test is cheap
        keys = np.round(eq / 1e-9).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        planes = np.ascontiguousarray(eq[np.sort(first)])
        return cls(planes, np.ascontiguousarray(pts[hull.simplices]))

    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance (n,), metres."""
        p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        return convex_sdf(self.planes, self.triangles, p)


@kernel()
def _convex_point(planes, tris, px, py, pz, stop):
    """Signed distance of one point to a convex polytope; returns early once > ``stop``."""
    m = -np.inf
    for f in range(planes.shape[0]):
        v = planes[f, 0] * px + planes[f, 1] * py + planes[f, 2] * pz + planes[f, 3]
        if v > m:
            m = v
    if m <= 0.0 or m > stop:
        return m  # inside: exact; outside beyond stop: a lower bound is enough
    return math.sqrt(_min_tri_sq(px, py, pz, tris))


@kernel("f8[::1](rf8[:,::1], rf8[:,:,::1], rf8[:,::1])")
def convex_sdf(planes, tris, points):
    """Exact signed distance (n,) of points (n, 3) to the polytope given by planes / triangles."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = _convex_point(planes, tris, points[i, 0], points[i, 1], points[i, 2], np.inf)
    return out
