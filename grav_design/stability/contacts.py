"""Contacts of a grasp: where the hand touches the object, the inward normal, which part.

The geometry is the simulation's: the hand's collision capsules (one per present finger
segment) and the convex palm slab, placed by the grasp's wrist pose and joint angles, against
the object's mesh (object frame, metres).

* **Finger segments.** A capsule whose surface is within ``tolerance_mm`` of the object (or
  penetrates it) touches. Its contact point is the object-surface point closest to the capsule
  axis (python-fcl nearest points); the inward normal points from the axis to that point (into
  the object), reversed if the axis point itself is inside the object.
* **Palm.** The palmar face of the slab is sampled (its 6 corners, edge midpoints, centre and
  the points half-way to the centre); every sample within the tolerance gives a contact
  candidate at the closest object-surface point, with the palm's normal (the hand's -Y, into
  the object) as the inward normal. At most :data:`PALM_CONTACTS` of them, spread out
  (farthest-point order from the closest one), are kept: a flat patch resists torques.

The thumb's metacarpal belongs to the thumb (it moves with the thumb's CMC joint when the
thumb leaves).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from grav_design.grasp.contact import collider_for
from grav_design.hand.names import FINGERS
from grav_design.objects.meshlock import MESH_QUERY_LOCK

#: Distance under which a hand part counts as touching, mm: the grasp validity check's touch
#: limit (issue 24; the automatic grasp closes each digit to within 1 mm).
DEFAULT_CONTACT_TOLERANCE_MM = 2.0

#: Most palm contacts kept (spread over the touching part of the palmar face).
PALM_CONTACTS = 4

_AXIS_STEP_M = 0.0005

_FCL: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class Contact:
    """One contact: ``finger`` (a finger name, or "palm"), ``part`` (segment name or "palm"),
    ``point`` (3,) m and ``normal`` (3,) unit, inward, object frame; ``gap`` m (negative =
    penetration)."""

    finger: str
    part: str
    point: np.ndarray
    normal: np.ndarray
    gap: float

    def to_dict(self) -> dict:
        return {
            "finger": self.finger,
            "part": self.part,
            "point_mm": [round(float(v) * 1000.0, 3) for v in self.point],
            "normal": [round(float(v), 6) for v in self.normal],
        }


def _transform(pose, pts):
    return pts @ pose[:3, :3].T + pose[:3, 3]


def _palm_samples(palmar: np.ndarray) -> np.ndarray:
    """Sample points of the palmar face polygon (6, 3): corners, edge midpoints, centre, half-way."""
    c = palmar.mean(axis=0)
    mids = 0.5 * (palmar + np.roll(palmar, -1, axis=0))
    return np.vstack([palmar, mids, c[None], 0.5 * (palmar + c), 0.5 * (mids + c)])


def _closest(mesh, pts):
    import trimesh

    with MESH_QUERY_LOCK:  # the mesh's rtree is not safe to query from two threads
        q, d, tri = trimesh.proximity.closest_point(mesh, pts)
    return np.asarray(q), np.asarray(d), np.asarray(tri)


def _fcl_mesh(mesh):
    """The (cached) python-fcl BVH of a mesh."""
    import fcl

    obj = _FCL.get(mesh)
    if obj is None:
        bvh = fcl.BVHModel()
        v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        f = np.ascontiguousarray(mesh.faces, dtype=np.int32)
        bvh.beginModel(len(v), len(f))
        bvh.addSubModel(v, f)
        bvh.endModel()
        obj = fcl.CollisionObject(bvh, fcl.Transform())
        _FCL[mesh] = obj
    return obj


def _rotation_z_to(d: np.ndarray) -> np.ndarray:
    z = d / np.linalg.norm(d)
    x = np.cross([1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _points_closest(mesh, pts):
    """Closest mesh points (n, 3) and distances (n,) of points outside the mesh (python-fcl
    nearest points of a 1 nm sphere; trimesh's closest points where fcl sees an overlap)."""
    import fcl

    body = _fcl_mesh(mesh)
    q = np.empty_like(pts)
    d = np.empty(len(pts))
    for i, p in enumerate(pts):
        res = fcl.DistanceResult()
        dist = fcl.distance(
            body,
            fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform(p)),
            fcl.DistanceRequest(enable_nearest_points=True),
            res,
        )
        if dist > 1e-7:
            q[i], d[i] = res.nearest_points[0], float(np.linalg.norm(res.nearest_points[0] - p))
        else:
            qi, di, _ = _closest(mesh, p[None])
            q[i], d[i] = qi[0], di[0]
    return q, d


def _axis_closest(mesh, a, b):
    """(axis point, mesh point, axis-to-surface distance) of segment a-b: python-fcl nearest
    points (a 1 nm capsule along the axis); where the axis crosses the surface, the axis
    sampled every 0.5 mm against trimesh's closest points."""
    import fcl

    d = b - a
    length = float(np.linalg.norm(d))
    if length > 1e-9:
        seg = fcl.CollisionObject(fcl.Capsule(1e-9, length), fcl.Transform(_rotation_z_to(d), 0.5 * (a + b)))
        res = fcl.DistanceResult()
        dist = fcl.distance(_fcl_mesh(mesh), seg, fcl.DistanceRequest(enable_nearest_points=True), res)
        if dist > 1e-7:
            q, p = (np.asarray(x, dtype=float) for x in res.nearest_points)
            return p, q, float(np.linalg.norm(q - p))
    m = max(2, int(np.ceil(length / _AXIS_STEP_M)) + 1)
    pts = a[None] + np.linspace(0.0, 1.0, m)[:, None] * d[None]
    q, dist, _ = _closest(mesh, pts)
    j = int(np.argmin(dist))
    return pts[j], q[j], float(dist[j])


def grasp_contacts(grasp, tolerance_mm: float = DEFAULT_CONTACT_TOLERANCE_MM) -> list[Contact]:
    """The contacts of a grasp (see the module doc), ordered by finger (FINGERS order) then palm.

    Parameters
    ----------
    grasp : Grasp with an object
    tolerance_mm : float
        Gap under which a capsule or the palm touches, mm.
    """
    obj = grasp.object
    hand = grasp.hand
    pose = np.asarray(grasp.wrist_pose, dtype=float)
    tol = float(tolerance_mm) / 1000.0
    col = collider_for(obj)
    mesh = obj.mesh
    caps = hand.capsules(np.asarray(grasp.angles, dtype=float))
    a = _transform(pose, caps.a[0])
    b = _transform(pose, caps.b[0])
    r = np.asarray(caps.radius, dtype=float)
    out: list[Contact] = []
    near = []
    for i in range(len(a)):
        p, c, dist = _axis_closest(mesh, a[i], b[i])
        if dist - r[i] <= tol and dist >= 1e-9:
            near.append((i, p, c, dist))
    inside = col.contains(np.array([p for _, p, _, _ in near])) if near else np.zeros(0, dtype=bool)
    for (i, p, c, dist), ins in zip(near, inside):
        normal, gap = (c - p) / dist, dist - r[i]
        if ins:  # the axis itself is inside the object: push the other way
            normal, gap = -normal, -(dist + r[i])
        out.append(Contact(str(caps.finger[i]), str(caps.segment[i]), c, normal, float(gap)))
    palm_gap = col.palm_distance(hand.palm.vertices, pose, check_inside=True, depth=False)
    if palm_gap <= tol:
        palmar = hand.palm.vertices[:6]
        s = _transform(pose, _palm_samples(palmar))
        n_palm = pose[:3, :3] @ np.array([0.0, -1.0, 0.0])
        q, d = _points_closest(mesh, s)
        cand = np.flatnonzero(d <= tol)
        if not len(cand) and d.min() <= 2.0 * tol:  # the slab touches between the samples
            cand = np.array([int(np.argmin(d))])
        if len(cand):
            order = [int(cand[np.argmin(d[cand])])]
            while len(order) < min(PALM_CONTACTS, len(cand)):
                dist = np.min(np.linalg.norm(q[cand][:, None] - q[order][None], axis=2), axis=1)
                k = int(cand[np.argmax(dist)])
                if dist.max() < 0.003:  # the rest lie within 3 mm of a kept one
                    break
                order.append(k)
            for k in order:
                out.append(Contact("palm", "palm", q[k], n_palm, float(d[k])))
    rank = {f: i for i, f in enumerate(FINGERS + ("palm",))}
    out.sort(key=lambda c: rank[c.finger])
    return out
