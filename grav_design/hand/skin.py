"""The hand's skin: one smooth, closed surface over the collision capsules and the palm (display only).

The collision geometry of a posed hand is a union of solids: a capsule per present segment
(:meth:`Hand.capsules`) and the palm (:attr:`Hand.palm`). The skin is the zero level set of a
*smooth union* of their exact signed distances, meshed with marching cubes:

    f(x) = smin_k(d1(x), d2(x)),   smin_k(a, b) = min(a, b) − k/4 · h²,   h = max(k − |a − b|, 0) / k

where ``d1 <= d2`` are the two smallest signed distances at ``x`` among all primitives and ``k``
is the blend width (:data:`DEFAULT_BLEND_MM`). ``smin_k`` is the quadratic polynomial smooth
minimum (Quilez, "smooth minimum", 2013); it equals ``min`` where the two nearest surfaces are
more than ``k`` apart, and ``min − k/4 <= smin_k <= min`` everywhere. Consequences, exact for
the level set itself:

* the skin encloses the collision geometry (``f <= min d``): nothing that collides is outside it;
* every skin point lies outside the collision geometry at a distance of at most ``k/4``
  (1 mm at the default ``k`` = 4 mm): there ``min d = k/4 · h² <= k/4``;
* the blend fills creases between touching solids (finger webs, joints where the radius
  changes, the palm's edges) and bridges gaps narrower than ``k/2`` (fingers that touch).

Marching cubes (``skimage.measure.marching_cubes``, Lewiner) places vertices by linear
interpolation on the grid edges, which adds a small error (a fraction of a millimetre at the
default voxel, measured by :func:`skin_deviation` and ``bench/bench_skin.py``).

The grid lies on the lattice ``voxel · (i, j, k)`` of the hand frame, so the skin of a left hand
is the mirror image of the right hand's, and the same hand and pose always give the same mesh.
Far from every primitive the distances are clamped (only each primitive's bounding box grown by
the blend and two voxels is evaluated), which keeps a hand to a fraction of a second.

The primitives come from the hand's public geometry: ``hand.capsules(angles)`` and
``hand.palm``. The palm's signed distance is taken generically: ``palm.sdf(points)`` when the
palm provides it, the exact convex-polytope distance of ``palm.vertices`` when the palm is
convex (the test the simulator uses), otherwise the exact distance to ``palm.mesh`` with the
sign from its winding number; static capsules of the palm (``<name>_a``, ``<name>_b``,
``<name>_radius_m`` attributes, e.g. a thenar eminence) are solids of their own.

Collisions never use the skin: the simulator tests the exact capsules and palm.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import OrderedDict
from dataclasses import dataclass
from typing import Callable

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.names import N_DOFS
from grav_design.hand.palmarch import posed_palm
from solvers.geometry import points_triangles_min_distance, winding_number
from solvers.sdf import ConvexPolytope, capsule_sdf

#: Grid spacing of the marching cubes, mm (capped at a third of the thinnest capsule radius).
DEFAULT_VOXEL_MM = 1.5
#: Blend width ``k`` of the smooth union, mm; skin points lie at most ``k/4`` outside the solids.
DEFAULT_BLEND_MM = 4.0

_CACHE: "OrderedDict[tuple, SkinMesh]" = OrderedDict()
_CACHE_SIZE = 8


@dataclass(frozen=True)
class SkinMesh:
    """A closed triangle mesh of the hand's skin, hand frame.

    Attributes
    ----------
    vertices : (n, 3) float, metres, hand frame (read-only)
    faces : (m, 3) int64, counter-clockwise seen from outside (read-only)
    normals : (n, 3) float, unit outward vertex normals from the field's gradient (read-only)
    voxel_m, blend_m : float, metres
        Grid spacing and blend width the mesh was made with.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    voxel_m: float
    blend_m: float

    def transformed(self, matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vertices and normals moved by a (4, 4) rigid transform (e.g. the wrist pose), and the faces."""
        m = np.asarray(matrix, dtype=float).reshape(4, 4)
        return self.vertices @ m[:3, :3].T + m[:3, 3], self.faces, self.normals @ m[:3, :3].T

    def to_trimesh(self):
        """trimesh.Trimesh of the skin (hand frame, metres; not processed)."""
        import trimesh

        return trimesh.Trimesh(self.vertices.copy(), self.faces.copy(), process=False)


# ----------------------------------------------------------------------------- primitives


@dataclass(frozen=True)
class _Primitive:
    """One solid of the collision geometry: its signed distance and a box it lies in."""

    name: str
    sdf: Callable[[np.ndarray], np.ndarray]
    lo: np.ndarray
    hi: np.ndarray


def _capsule_sdf(a: np.ndarray, b: np.ndarray, r: float):
    return lambda p: capsule_sdf(p, a, b, r)


def palm_sdf(palm) -> Callable[[np.ndarray], np.ndarray]:
    """Exact signed distance function of the palm, points (n, 3) m -> (n,) m (negative inside).

    ``palm.sdf`` when the palm has one; else the convex polytope of ``palm.vertices`` when the
    palm's mesh is convex (today's slab, the same test the simulator runs); else the distance to
    ``palm.mesh`` with the sign of its generalised winding number.
    """
    own = getattr(palm, "sdf", None)
    if callable(own):
        return lambda p: np.asarray(own(p), dtype=float).reshape(-1)
    vertices = np.asarray(palm.vertices, dtype=np.float64).reshape(-1, 3)
    mesh = getattr(palm, "mesh", None)
    if mesh is None or bool(getattr(mesh, "is_convex", True)):
        poly = ConvexPolytope.from_points(vertices)
        return poly.sdf
    mv = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    mf = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    tris = np.ascontiguousarray(mv[mf])

    def sdf(p):
        p = np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 3)
        d = points_triangles_min_distance(p, tris)
        return np.where(winding_number(p, mv, mf) > 0.5, -d, d)

    return sdf


def palm_capsules(palm) -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """Static capsules that belong to the palm besides its slab (e.g. a thenar eminence).

    Found generically: every ``<name>_a``, ``<name>_b`` (3,) metres and ``<name>_radius_m > 0``
    triple of attributes of the palm. None when the palm computes its whole signed distance
    itself (``palm.sdf``).

    Returns
    -------
    list of (name, a (3,), b (3,), radius), metres, hand frame.
    """
    if callable(getattr(palm, "sdf", None)):
        return []
    names = [f.name for f in dataclasses.fields(palm)] if dataclasses.is_dataclass(palm) else sorted(vars(palm))
    out = []
    for n in names:
        if not n.endswith("_a"):
            continue
        stem = n[:-2]
        a, b, r = getattr(palm, n, None), getattr(palm, f"{stem}_b", None), getattr(palm, f"{stem}_radius_m", None)
        if a is None or b is None or r is None or not float(r) > 0:
            continue
        out.append((stem, np.asarray(a, dtype=float).reshape(3), np.asarray(b, dtype=float).reshape(3), float(r)))
    return out


def _capsule_primitive(name: str, a: np.ndarray, b: np.ndarray, r: float) -> _Primitive:
    return _Primitive(name, _capsule_sdf(a, b, r), np.minimum(a, b) - r, np.maximum(a, b) + r)


def _primitives(hand, angles) -> list[_Primitive]:
    """The posed hand's solids (hand frame): one capsule per present segment, then the palm
    (its slab, then its static capsules)."""
    caps = hand.capsules(angles)
    a = np.asarray(caps.a, dtype=float).reshape(-1, 3)
    b = np.asarray(caps.b, dtype=float).reshape(-1, 3)
    radius = np.asarray(caps.radius, dtype=float).reshape(-1)
    if len(a) != len(radius):
        raise GravError("the hand skin is built for one pose at a time (give (21,) joint angles).")
    out = [
        _capsule_primitive(f"{caps.finger[i]}:{caps.segment[i]}", a[i], b[i], float(radius[i]))
        for i in range(len(radius))
    ]
    palm = posed_palm(hand, angles)
    if palm is not None:
        pv = np.asarray(getattr(palm, "mesh", palm).vertices, dtype=float).reshape(-1, 3)
        out.append(_Primitive("palm", palm_sdf(palm), pv.min(0), pv.max(0)))
        out += [_capsule_primitive(f"palm:{n}", pa, pb, r) for n, pa, pb, r in palm_capsules(palm)]
    return out


def collision_distances(hand, angles, points) -> np.ndarray:
    """Exact signed distance of points to every solid of the posed hand's collision geometry.

    Parameters
    ----------
    hand : Hand
    angles : (21,) float, radians
    points : (n, 3) float, metres, hand frame

    Returns
    -------
    (n, P) float, metres: one column per present segment's capsule (FINGERS then SEGMENTS
    order, as :meth:`Hand.capsules`), then the palm, then the palm's static capsules
    (:func:`palm_capsules`). The row minimum is the signed distance to the union, exact
    outside it.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    prims = _primitives(hand, angles)
    return (
        np.stack([np.asarray(q.sdf(p), dtype=float).reshape(-1) for q in prims], axis=1)
        if prims
        else np.full((len(p), 0), np.inf)
    )


# ----------------------------------------------------------------------------- the field


def smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Quadratic polynomial smooth minimum; ``min(a, b) - k/4 <= result <= min(a, b)``."""
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - 0.25 * k * h * h


def _thinnest_radius(hand, angles) -> float:
    caps = hand.capsules(angles)
    r = np.asarray(caps.radius, dtype=float)
    return float(r.min()) if len(r) else float("inf")


def _grid_and_field(prims: list[_Primitive], h: float, k: float):
    """Lattice-aligned grid (origin, shape) and the smooth-union field on it (float32)."""
    margin = k + 3.0 * h
    lo = np.min([q.lo for q in prims], axis=0) - margin
    hi = np.max([q.hi for q in prims], axis=0) + margin
    i0 = np.floor(lo / h).astype(np.int64)
    i1 = np.ceil(hi / h).astype(np.int64)
    shape = tuple(int(v) for v in (i1 - i0 + 1))
    if int(np.prod(shape)) > 60_000_000:
        raise GravError(f"the hand skin grid would have {int(np.prod(shape)):,} nodes; use a larger voxel.")
    far = k + 2.0 * h  # beyond this distance the exact value is not needed (clamped)
    d1 = np.full(shape, far)
    d2 = np.full(shape, far)
    for q in prims:
        j0 = np.maximum(np.floor((q.lo - margin) / h).astype(np.int64) - i0, 0)
        j1 = np.minimum(np.ceil((q.hi + margin) / h).astype(np.int64) - i0 + 1, np.array(shape))
        axes = [(np.arange(j0[c], j1[c]) + i0[c]) * h for c in range(3)]
        gx, gy, gz = np.meshgrid(*axes, indexing="ij")
        pts = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
        d = np.minimum(np.asarray(q.sdf(pts), dtype=float).reshape(gx.shape), far)
        sl = tuple(slice(int(j0[c]), int(j1[c])) for c in range(3))
        b1, b2 = d1[sl], d2[sl]
        np.minimum(b2, np.maximum(b1, d), out=b2)
        np.minimum(b1, d, out=b1)
    field = smooth_min(d1, d2, k).astype(np.float32)
    field[field == 0.0] = np.float32(1e-9)  # no vertex exactly on a node: no degenerate triangles
    return i0 * h, shape, field


def skin_mesh(hand, angles, voxel_mm: float | None = None, blend_mm: float = DEFAULT_BLEND_MM) -> SkinMesh:
    """The posed hand's skin as a closed triangle mesh in the hand frame.

    Parameters
    ----------
    hand : Hand
    angles : (21,) float, radians (DOFS order), e.g. the grasp pose
    voxel_mm : float, optional
        Marching-cubes grid spacing, mm (0.2..10; default :data:`DEFAULT_VOXEL_MM`), always capped
        at a third of the thinnest capsule radius so that every segment is resolved.
    blend_mm : float
        Blend width ``k`` of the smooth union, mm (0 < k <= 20). Skin points lie outside the
        collision geometry by at most ``k/4`` plus the marching-cubes error.

    Returns
    -------
    SkinMesh
        Watertight (for every hand and pose the tests cover), outward winding. The same inputs
        give the same mesh; results are cached in memory (the last 8).
    """
    a = np.asarray(angles, dtype=float)
    if a.shape != (N_DOFS,):
        raise GravError(
            f"the hand skin is built for one pose at a time: give {N_DOFS} joint angles in radians "
            f"(got shape {a.shape})."
        )
    if not np.all(np.isfinite(a)):
        raise GravError("the hand skin needs finite joint angles.")
    if not (0.0 < float(blend_mm) <= 20.0):
        raise GravError(f"the skin blend width must be in (0, 20] mm (got {blend_mm}).")
    if voxel_mm is None:
        voxel_mm = DEFAULT_VOXEL_MM
    if not (0.2 <= float(voxel_mm) <= 10.0):
        raise GravError(f"the skin voxel must be in [0.2, 10] mm (got {voxel_mm}).")
    h = min(float(voxel_mm) / 1000.0, _thinnest_radius(hand, a) / 3.0)
    k = float(blend_mm) / 1000.0
    prims = _primitives(hand, a)
    if not prims:
        raise GravError("the hand has no geometry to put a skin on.")
    key = _geometry_key(hand, a, h, k)
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    from skimage.measure import marching_cubes

    origin, _shape, field = _grid_and_field(prims, h, k)
    verts, faces, normals, _v = marching_cubes(
        field, level=0.0, spacing=(h, h, h), allow_degenerate=False, method="lewiner"
    )
    verts = verts.astype(np.float64) + origin
    faces = faces.astype(np.int64)
    normals = normals.astype(np.float64)
    # skimage orients faces for a field that grows inwards; ours grows outwards: flip if needed
    if _signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1].copy()
    # the gradient normals point up the field (outwards) or down it, depending on skimage's
    # convention: agree with the outward faces
    t = verts[faces]
    fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    if float(np.einsum("ij,ij->", fn, normals[faces].sum(axis=1))) < 0:
        normals = -normals
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    for arr in (verts, faces, normals):
        arr.setflags(write=False)
    skin = SkinMesh(verts, faces, normals, h, k)
    _CACHE[key] = skin
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return skin


def _geometry_key(hand, angles: np.ndarray, h: float, k: float) -> tuple:
    """Cache key: the posed solids themselves (capsules, palm vertices and capsules), not only
    the spec, so any object with the hand's geometry API is cached correctly."""
    caps = hand.capsules(angles)
    dig = hashlib.sha256()
    for arr in (caps.a, caps.b, caps.radius):
        dig.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    palm = posed_palm(hand, angles)
    if palm is not None:
        if callable(getattr(palm, "sdf", None)):
            dig.update(repr(id(palm)).encode())
        dig.update(np.ascontiguousarray(getattr(palm, "mesh", palm).vertices, dtype=np.float64).tobytes())
        for name, pa, pb, r in palm_capsules(palm):
            dig.update(name.encode() + pa.tobytes() + pb.tobytes() + np.float64(r).tobytes())
    return dig.hexdigest(), round(h, 12), round(k, 12)


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    t = vertices[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def skin_deviation(hand, angles, vertices) -> dict[str, float]:
    """How far skin vertices lie from the collision geometry's surface.

    Parameters
    ----------
    hand : Hand
    angles : (21,) float, radians
    vertices : (n, 3) float, metres, hand frame (e.g. ``skin_mesh(...).vertices``)

    Returns
    -------
    dict with ``p50_mm``, ``p95_mm``, ``max_mm`` of the absolute signed distance to the union of
    the capsules and the palm, ``inside_max_mm`` (the deepest vertex inside the solids, 0 if
    none) and ``vertices``. The distance is exact for vertices outside the solids (where the
    skin lies by construction) and a lower bound of the depth for the few inside.
    """
    d = collision_distances(hand, angles, vertices).min(axis=1) * 1000.0
    ad = np.abs(d)
    return {
        "vertices": int(len(d)),
        "p50_mm": float(np.percentile(ad, 50)) if len(d) else 0.0,
        "p95_mm": float(np.percentile(ad, 95)) if len(d) else 0.0,
        "max_mm": float(ad.max()) if len(d) else 0.0,
        "inside_max_mm": float(max(0.0, -d.min())) if len(d) else 0.0,
    }
