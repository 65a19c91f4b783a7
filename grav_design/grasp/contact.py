"""Exact distances between the hand (capsules, palm slab) and an object mesh.

Distances are surface to surface, metres, signed: positive = clear gap, negative = the
hand penetrates the object by that depth. The gap comes from python-fcl (capsule or palm
hull against the object's triangle BVH, exact); when fcl reports an intersection, or when a
capsule lies wholly inside the object (fcl only sees surfaces), the depth is measured by
sampling the capsule axis every 0.5 mm against the object's signed distance field
(trimesh closest points; the inside test is exact for watertight meshes and a generalised
winding number for open scans).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

#: Spacing of the axis samples used to measure a penetration depth, metres.
DEPTH_SAMPLE_M = 0.0005

_CACHE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _rotation_z_to(d: np.ndarray) -> np.ndarray:
    """A rotation taking +Z onto the unit vector ``d``."""
    z = d / np.linalg.norm(d)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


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
        den = la * lb * lc + lc * np.einsum("...i,...i", a, b) + la * np.einsum("...i,...i", b, c) + lb * np.einsum("...i,...i", c, a)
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
        self._capsules: dict[tuple[float, float], object] = {}
        self._palms: dict[bytes, object] = {}
        self._prox = None

    # --- basic queries ------------------------------------------------------------------
    def contains(self, points) -> np.ndarray:
        """(n,) bool: points strictly inside the object."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        if len(p) == 0:
            return np.zeros(0, dtype=bool)
        if self.watertight:
            return np.asarray(self.mesh.contains(p), dtype=bool)
        return _winding_inside(self.mesh, p)

    def signed_distance(self, points) -> np.ndarray:
        """(n,) float, metres: distance to the surface, positive outside, negative inside."""
        import trimesh

        p = np.atleast_2d(np.asarray(points, dtype=float))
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
            geom = fcl.Capsule(radius, length) if length > 1e-9 else fcl.Sphere(radius)
            obj = fcl.CollisionObject(geom, fcl.Transform())
            self._capsules[key] = obj
        return obj

    def _gap(self, obj) -> float:
        fcl = self._fcl
        res = fcl.DistanceResult()
        d = fcl.distance(self._obj, obj, fcl.DistanceRequest(), res)
        return float(d)

    # --- capsules -------------------------------------------------------------------------
    def capsule_depth(self, a: np.ndarray, b: np.ndarray, radius: float) -> float:
        """Penetration depth (>= 0, metres) of one capsule by sampling its axis."""
        length = float(np.linalg.norm(b - a))
        n = max(2, int(np.ceil(length / DEPTH_SAMPLE_M)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        pts = a[None] + t * (b - a)[None]
        sd = self.signed_distance(pts)
        return float(max(0.0, np.max(radius - sd)))

    def capsule_distances(self, a, b, radius, check_inside: bool = True, depth: bool = True) -> np.ndarray:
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

        Returns
        -------
        (S,) float, metres — gap (> 0) or minus the penetration depth.
        """
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radius, dtype=float), (len(a),))
        out = np.empty(len(a))
        fcl = self._fcl
        for i in range(len(a)):
            d = b[i] - a[i]
            length = float(np.linalg.norm(d))
            obj = self._capsule_object(float(r[i]), length)
            rot = _rotation_z_to(d) if length > 1e-9 else np.eye(3)
            obj.setTransform(fcl.Transform(rot, 0.5 * (a[i] + b[i])))
            out[i] = self._gap(obj)
        pen = out <= 0.0
        if check_inside and (~pen).any():
            idx = np.flatnonzero(~pen)
            pen[idx[self.contains(0.5 * (a[idx] + b[idx]))]] = True
        for i in np.flatnonzero(pen):
            out[i] = -max(self.capsule_depth(a[i], b[i], float(r[i])), 1e-9) if depth else -1e-9
        return out

    # --- palm -------------------------------------------------------------------------------
    def palm_distance(self, palm_vertices: np.ndarray, pose: np.ndarray, check_inside: bool = True, depth: bool = True) -> float:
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
            inside_hull = hull.contains(local[near]) if hull.is_watertight else np.ones(int(near.sum()), bool)
            if inside_hull.any():
                _, dist, _ = trimesh.proximity.closest_point(hull, local[near][inside_hull])
                depth = max(depth, float(np.max(dist)))
        return depth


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
