"""Exact distances between the hand (capsules, palm slab) and an object mesh.

Distances are surface to surface, metres, signed: positive = clear gap, negative = the
hand penetrates the object by that depth. The gap of a capsule is the distance from
its axis segment to the object's triangle BVH (python-fcl, the segment as a 1 nm capsule)
minus its radius; the palm hull's comes from python-fcl too. A pure-numpy exact
segment-to-triangles distance (:meth:`ObjectCollider.segment_distances`) cross-checks it. When a capsule or the palm touches the surface, or lies wholly inside the
object (surface distances cannot see that), the depth is measured by
sampling the capsule axis every 0.5 mm against the object's signed distance field
(trimesh closest points; the inside test is exact for watertight meshes and a generalised
winding number for open scans).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from grav_design.objects.meshlock import MESH_QUERY_LOCK

if TYPE_CHECKING:  # trimesh is imported lazily at run time
    import trimesh

#: Spacing of the axis samples used to measure a penetration depth, metres.
DEPTH_SAMPLE_M = 0.0005

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _rotation_z_to(d: np.ndarray) -> np.ndarray:
    """A rotation taking +Z onto the direction of ``d``."""
    z0, z1, z2 = d / math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if abs(z0) < 0.9:  # x = (1, 0, 0) x z
        x0, x1, x2 = 0.0, -z2, z1
    else:  # x = (0, 1, 0) x z
        x0, x1, x2 = z2, 0.0, -z0
    n = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / n, x1 / n, x2 / n
    y0, y1, y2 = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])


def _seg_seg(p1, q1, p2, q2):
    """Distances between segment pairs (n, 3) (Ericson, Real-Time Collision Detection 5.1.9)."""
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    eps = 1e-18
    denom = a * e - b * b
    s = np.where(denom > eps, np.clip((b * f - c * e) / np.where(denom > eps, denom, 1.0), 0.0, 1.0), 0.0)
    t = np.where(e > eps, (b * s + f) / np.where(e > eps, e, 1.0), 0.0)
    # clamp t and recompute s
    t_lo, t_hi = t < 0.0, t > 1.0
    s = np.where(t_lo, np.clip(-c / np.where(a > eps, a, 1.0), 0.0, 1.0), s)
    s = np.where(t_hi, np.clip((b - c) / np.where(a > eps, a, 1.0), 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    s = np.where(a > eps, s, 0.0)
    c1 = p1 + s[:, None] * d1
    c2 = p2 + t[:, None] * d2
    return np.linalg.norm(c1 - c2, axis=1)


def _seg_hits_tri(p, q, v0, v1, v2):
    """(n,) bool: segment p-q crosses triangle (v0, v1, v2) (Möller-Trumbore)."""
    d = q - p
    e1 = v1 - v0
    e2 = v2 - v0
    h = np.cross(d, e2)
    a = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(a) > 1e-18
    inv = 1.0 / np.where(ok, a, 1.0)
    s = p - v0
    u = inv * np.einsum("ij,ij->i", s, h)
    qv = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", d, qv)
    t = inv * np.einsum("ij,ij->i", e2, qv)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def _winding_inside(mesh, points: np.ndarray) -> np.ndarray:
    """Generalised winding number > 0.5 (robust inside test for open meshes)."""
    tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    inside = np.zeros(len(points), dtype=bool)
    for i in range(0, len(points), 64):
        p = points[i : i + 64]
        a = tri[None, :, 0] - p[:, None]
        b = tri[None, :, 1] - p[:, None]
        c = tri[None, :, 2] - p[:, None]
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        det = np.einsum("...i,...i", a, np.cross(b, c))
        den = (
            la * lb * lc
            + lc * np.einsum("...i,...i", a, b)
            + la * np.einsum("...i,...i", b, c)
            + lb * np.einsum("...i,...i", c, a)
        )
        w = np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)
        inside[i : i + 64] = np.abs(w) > 0.5
    return inside


@dataclass
class Clearance:
    """Signed distances of a set of capsules (and optionally the palm) to the object.

    Attributes
    ----------
    capsule : (S,) float, metres — per capsule, negative = penetration depth
    palm : float or None, metres
    """

    capsule: np.ndarray
    palm: float | None = None


class ObjectCollider:
    """Distance queries against one object mesh (object frame, metres).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    """

    def __init__(self, mesh):
        import fcl

        self.mesh = mesh
        self.watertight = bool(mesh.is_watertight)
        v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        f = np.ascontiguousarray(mesh.faces, dtype=np.int32)
        bvh = fcl.BVHModel()
        bvh.beginModel(len(v), len(f))
        bvh.addSubModel(v, f)
        bvh.endModel()
        self._fcl = fcl
        self._obj = fcl.CollisionObject(bvh, fcl.Transform())
        tri = np.asarray(mesh.vertices, dtype=np.float64)[np.asarray(mesh.faces)]
        self._tri = tri
        self._centroid = tri.mean(axis=1)
        self._tri_radius = np.linalg.norm(tri - self._centroid[:, None], axis=2).max(axis=1)
        self._capsules: dict[tuple[float, float], object] = {}
        self._palms: dict[bytes, tuple[Any, trimesh.Trimesh]] = {}  # fcl.CollisionObject (untyped), hull
        self._prox = None

    # --- basic queries ------------------------------------------------------------------
    def contains(self, points) -> np.ndarray:
        """(n,) bool: points strictly inside the object."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        if len(p) == 0:
            return np.zeros(0, dtype=bool)
        if self.watertight:
            return mesh_contains(self.mesh, p)
        return _winding_inside(self.mesh, p)

    def signed_distance(self, points) -> np.ndarray:
        """(n,) float, metres: distance to the surface, positive outside, negative inside."""
        import trimesh

        p = np.atleast_2d(np.asarray(points, dtype=float))
        with MESH_QUERY_LOCK:  # the mesh's rtree is not safe to query from two threads
            if self._prox is None:
                self._prox = trimesh.proximity.ProximityQuery(self.mesh)
            _, dist, _ = self._prox.on_surface(p)
            inside = self.contains(p)
        return np.where(inside, -dist, dist)

    def _capsule_object(self, radius: float, length: float):
        key = (round(radius, 9), round(length, 9))
        obj = self._capsules.get(key)
        if obj is None:
            fcl = self._fcl
            geom = fcl.Capsule(radius, length) if length > 1e-12 else fcl.Sphere(max(radius, 1e-9))
            obj = fcl.CollisionObject(geom, fcl.Transform())
            self._capsules[key] = obj
        return obj

    def _gap(self, obj) -> float:
        fcl = self._fcl
        res = fcl.DistanceResult()
        d = fcl.distance(self._obj, obj, fcl.DistanceRequest(), res)
        return float(d)

    def segment_distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(S,) exact distances (metres) from segments a-b (S, 3) to the mesh surface.

        Triangles are pruned with bounding spheres (distance to the centroid minus the
        circumradius against the best centroid distance); for the rest the exact
        segment-triangle distance is the minimum of the end-point-to-triangle distances, the
        distances to the three edges, and 0 when the segment crosses the triangle.
        """
        import trimesh

        a = np.asarray(a, float).reshape(-1, 3)
        b = np.asarray(b, float).reshape(-1, 3)
        d = b - a
        dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-30)
        rel = self._centroid[None, :, :] - a[:, None, :]  # (S, T, 3)
        u = np.clip(np.einsum("stk,sk->st", rel, d) / dd[:, None], 0.0, 1.0)
        close = a[:, None, :] + u[..., None] * d[:, None, :]
        dc = np.linalg.norm(close - self._centroid[None], axis=2)
        ub = dc.min(axis=1)
        cand = (dc - self._tri_radius[None]) <= ub[:, None] + 1e-12
        si, ti = np.nonzero(cand)
        tri = self._tri[ti]
        pa, pb = a[si], b[si]
        best = np.minimum(
            np.linalg.norm(trimesh.triangles.closest_point(tri, pa) - pa, axis=1),
            np.linalg.norm(trimesh.triangles.closest_point(tri, pb) - pb, axis=1),
        )
        for i, j in ((0, 1), (1, 2), (2, 0)):
            best = np.minimum(best, _seg_seg(pa, pb, tri[:, i], tri[:, j]))
        best = np.where(_seg_hits_tri(pa, pb, tri[:, 0], tri[:, 1], tri[:, 2]), 0.0, best)
        out = np.full(len(a), np.inf)
        np.minimum.at(out, si, best)
        return out

    def fcl_segment_distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(S,) distances (metres) from segments to the mesh surface with python-fcl (0 when a
        segment crosses the surface).

        The segment is an fcl capsule of radius 1 nm: fcl's mesh-versus-capsule distance is
        about 100 times faster for a thin capsule than for a finger-thick one, and the
        capsule's own radius is subtracted afterwards. Agrees with
        :meth:`segment_distances` to about 0.03 mm (fcl's GJK tolerance; it errs on the long
        side, which the closing loop's half-clearance margin absorbs).
        """
        a = np.asarray(a, float).reshape(-1, 3)
        b = np.asarray(b, float).reshape(-1, 3)
        return np.fromiter(self._fcl_gaps(a, b), np.float64, len(a))

    def _fcl_gaps(self, a: np.ndarray, b: np.ndarray) -> Iterator[float]:
        """fcl's distance (>= 0, metres) of each segment a[i]-b[i] to the mesh, one at a time
        (a caller may stop early)."""
        fcl = self._fcl
        for i in range(len(a)):
            d = b[i] - a[i]
            length = float(np.linalg.norm(d))
            obj = self._capsule_object(1e-9, length)
            rot = _rotation_z_to(d) if length > 1e-12 else np.eye(3)
            obj.setTransform(fcl.Transform(rot, 0.5 * (a[i] + b[i])))
            yield max(self._gap(obj), 0.0)

    def segment_nearest(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest points of segments a[i]-b[i] (S, 3) and the mesh surface (python-fcl, a 1 nm
        capsule along each segment).

        Returns
        -------
        axis : (S, 3) the point of each segment nearest the surface
        surface : (S, 3) the surface point nearest it
        dist : (S,) their distance, metres (0 where the segment crosses the surface; then
            ``axis`` and ``surface`` are the segment's point and surface point nearest each
            other among the segment's 0.5 mm samples, by trimesh's closest points)
        """
        import trimesh

        fcl = self._fcl
        a = np.asarray(a, float).reshape(-1, 3)
        b = np.asarray(b, float).reshape(-1, 3)
        axis = np.empty_like(a)
        surf = np.empty_like(a)
        dist = np.empty(len(a))
        req = fcl.DistanceRequest(enable_nearest_points=True)
        for i in range(len(a)):
            d = b[i] - a[i]
            length = float(np.linalg.norm(d))
            obj = self._capsule_object(1e-9, length)
            obj.setTransform(fcl.Transform(_rotation_z_to(d) if length > 1e-12 else np.eye(3), 0.5 * (a[i] + b[i])))
            res = fcl.DistanceResult()
            g = float(fcl.distance(self._obj, obj, req, res))
            if g > 1e-7:
                q, p = (np.asarray(x, dtype=float) for x in res.nearest_points)
                axis[i], surf[i], dist[i] = p, q, float(np.linalg.norm(q - p))
                continue
            n = max(2, int(np.ceil(length / DEPTH_SAMPLE_M)) + 1)
            pts = a[i][None] + np.linspace(0.0, 1.0, n)[:, None] * d[None]
            with MESH_QUERY_LOCK:
                q, dd, _ = trimesh.proximity.closest_point(self.mesh, pts)
            j = int(np.argmin(dd))
            axis[i], surf[i], dist[i] = pts[j], np.asarray(q)[j], 0.0
        return axis, surf, dist

    # --- capsules -------------------------------------------------------------------------
    def capsule_depth(self, a: np.ndarray, b: np.ndarray, radius: float) -> float:
        """Penetration depth (>= 0, metres) of one capsule by sampling its axis."""
        length = float(np.linalg.norm(b - a))
        n = max(2, int(np.ceil(length / DEPTH_SAMPLE_M)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        pts = a[None] + t * (b - a)[None]
        sd = self.signed_distance(pts)
        return float(max(0.0, np.max(radius - sd)))

    def capsule_distances(
        self, a, b, radius, check_inside: bool = True, depth: bool = True, exact: bool = False
    ) -> np.ndarray:
        """Signed surface distances of capsules to the object.

        Parameters
        ----------
        a, b : (S, 3) float, metres, object frame — capsule axis end points
        radius : (S,) float, metres
        check_inside : bool
            Also detect capsules lying wholly inside the object (one batched inside test).
            Continuous motions that start clear and never touch the surface cannot end inside,
            so the closing loop skips it.
        depth : bool
            Measure the depth of penetrating capsules (sampling). With False they get -1e-9
            (enough for "is it clear?" questions, much faster).
        exact : bool
            Use the numpy segment-triangle distance (exact to rounding) instead of fcl (fast,
            within about 0.03 mm: GJK tolerance). Reported contacts use ``exact=True``.

        Returns
        -------
        (S,) float, metres — gap (> 0) or minus the penetration depth.
        """
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radius, dtype=float), (len(a),))
        out = (self.segment_distances(a, b) if exact else self.fcl_segment_distances(a, b)) - r
        pen = out <= 0.0
        if check_inside and (~pen).any():
            idx = np.flatnonzero(~pen)
            pen[idx[self.contains(0.5 * (a[idx] + b[idx]))]] = True
        for i in np.flatnonzero(pen):
            out[i] = -max(self.capsule_depth(a[i], b[i], float(r[i])), 1e-9) if depth else -1e-9
        return out

    def capsules_clear(self, a, b, radius) -> bool:
        """Whether every capsule is clear of the object: the same answer as
        ``(capsule_distances(a, b, radius, depth=False) > 0).all()`` (fcl distances, and no
        capsule wholly inside), but it stops at the first capsule that touches and then casts
        no inside-test rays: the back-off searches ask only this, and about half their
        questions are asked of a penetrating hand."""
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radius, dtype=float), (len(a),))
        if any(gap - r[i] <= 0.0 for i, gap in enumerate(self._fcl_gaps(a, b))):  # stops at the first
            return False
        # no axis meets the surface, so a chain of capsules joined end to start (a digit's
        # segments) lies wholly inside or wholly outside: one inside test per chain answers
        # for all of them (the same answer, a third of the rays)
        first = np.ones(len(a), bool)
        first[1:] = ~np.all(a[1:] == b[:-1], axis=1)
        return not (len(a) and self.contains(0.5 * (a[first] + b[first])).any())

    # --- palm -------------------------------------------------------------------------------
    def palm_clear(self, palm_vertices: np.ndarray, pose: np.ndarray) -> bool:
        """Whether the palm slab is clear of the object: ``palm_distance(..., depth=False) > 0``."""
        return self.palm_distance(palm_vertices, pose, check_inside=True, depth=False) > 0.0

    def palm_distance(
        self, palm_vertices: np.ndarray, pose: np.ndarray, check_inside: bool = True, depth: bool = True
    ) -> float:
        """Signed distance (metres) of the convex palm slab, placed by ``pose`` (4, 4), to the object."""
        import trimesh

        fcl = self._fcl
        key = np.ascontiguousarray(palm_vertices, dtype=np.float64).tobytes()
        entry = self._palms.get(key)
        if entry is None:
            hull = trimesh.convex.convex_hull(np.asarray(palm_vertices, dtype=float))
            bvh = fcl.BVHModel()
            bvh.beginModel(len(hull.vertices), len(hull.faces))
            bvh.addSubModel(np.asarray(hull.vertices, dtype=np.float64), np.asarray(hull.faces, dtype=np.int32))
            bvh.endModel()
            entry = (fcl.CollisionObject(bvh, fcl.Transform()), hull)
            self._palms[key] = entry
        obj, hull = entry
        rot, t = pose[:3, :3], pose[:3, 3]
        obj.setTransform(fcl.Transform(np.ascontiguousarray(rot), np.ascontiguousarray(t)))
        gap = self._gap(obj)
        if gap > 0.0 and not (check_inside and self._palm_inside(hull, pose)):
            return gap
        return -max(self._palm_depth(hull, pose), 1e-9) if depth else -1e-9

    def _palm_inside(self, hull, pose) -> bool:
        centre = pose[:3, :3] @ hull.centroid + pose[:3, 3]
        return bool(self.contains(centre)[0])

    def _palm_depth(self, hull, pose) -> float:
        """Depth of the object inside the palm slab or of the palm inside the object, sampled."""
        import trimesh

        pts, _ = trimesh.sample.sample_surface(hull, 400, seed=0)
        pts = np.vstack([np.asarray(pts), hull.vertices])
        world = pts @ pose[:3, :3].T + pose[:3, 3]
        sd = self.signed_distance(world)
        depth = float(max(0.0, -np.min(sd)))
        # object vertices inside the palm slab (the palm can swallow a thin object part)
        inv = np.linalg.inv(pose)
        local = np.asarray(self.mesh.vertices) @ inv[:3, :3].T + inv[:3, 3]
        lo, hi = hull.bounds
        near = np.all((local >= lo - 1e-9) & (local <= hi + 1e-9), axis=1)
        if near.any():
            inside_hull = mesh_contains(hull, local[near]) if hull.is_watertight else np.ones(int(near.sum()), bool)
            if inside_hull.any():
                with MESH_QUERY_LOCK:
                    _, dist, _ = trimesh.proximity.closest_point(hull, local[near][inside_hull])
                depth = max(depth, float(np.max(dist)))
        return depth


def mesh_contains(mesh, points) -> np.ndarray:
    """(n,) bool ``mesh.contains(points)``, the same in every run and whatever ran before.

    trimesh casts one ray per point and, where the ray's answer is ambiguous (it grazes an edge
    or a vertex, common on regular meshes such as the built-in objects), casts again in a
    direction drawn from one process-wide generator seeded from OS entropy. The answer for such
    a point then depended on the process and on how many draws earlier calls made, which made
    batch results differ with a worker's history. Here each call draws from a generator
    seeded with 0.
    """
    import trimesh.util as tutil

    saved = getattr(tutil, "_RANDOM_DEFAULT", None)
    if saved is None:  # pragma: no cover - another trimesh version: its own behaviour
        return np.asarray(mesh.contains(points), dtype=bool)
    with MESH_QUERY_LOCK:  # the generator swap and the mesh's ray index, one thread at a time
        tutil._RANDOM_DEFAULT = np.random.default_rng(0)
        try:
            return np.asarray(mesh.contains(points), dtype=bool)
        finally:
            tutil._RANDOM_DEFAULT = saved


def collider_for(obj) -> ObjectCollider:
    """The (cached) :class:`ObjectCollider` of a GraspObject or trimesh mesh."""
    mesh = getattr(obj, "mesh", obj)
    col = _CACHE.get(mesh)
    if col is None:
        col = ObjectCollider(mesh)
        _CACHE[mesh] = col
    return col


def transform_points(pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) rigid transform to (..., 3) points."""
    return pts @ pose[:3, :3].T + pose[:3, 3]
