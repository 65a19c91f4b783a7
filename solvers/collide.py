"""Exact capsule collision tests with python-fcl, one configuration at a time (the oracle).

The same rules as :mod:`solvers.fastcheck`, but every test is an exact FCL query:

- object (and mesh blockers): ``fcl.Capsule`` of the threshold radius vs an ``fcl.BVHModel``
  of the triangles. FCL only tests the *surfaces* of a BVH model, so a capsule lying wholly
  inside a closed mesh would not collide; when there is no surface contact one point of the
  axis is tested with the generalised winding number (``w > 0.5`` inside), which is robust
  for open scans. A connected capsule that does not touch the surface is wholly inside or
  wholly outside, so one point decides.
- palm: ``fcl.Convex`` (a solid) vs the capsule.
- box / sphere / capsule blockers: FCL solids.
- surface patches (face selections, "within margin of these faces"): capsule of radius
  threshold + margin vs the patch's BVH, no inside test (a patch has no inside).
- frozen capsules and own segment pairs: ``fcl.Capsule`` vs ``fcl.Capsule`` with radii
  summing to the axis-distance threshold.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from solvers.geometry import winding_number

__all__ = ["ExactChecker", "MeshObstacle", "capsule_transform"]


def capsule_transform(a: np.ndarray, b: np.ndarray) -> fcl.Transform:
    """FCL transform placing a z-axis capsule centred at the origin onto the axis ``a b``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    d = b - a
    n = float(np.linalg.norm(d))
    z = d / n if n > 0 else np.array([0.0, 0.0, 1.0])
    # rotation taking +z to z (Rodrigues about z × target)
    c = z[2]
    if c < -1 + 1e-12:
        R = np.diag([1.0, -1.0, -1.0])
    else:
        v = np.array([-z[1], z[0], 0.0])
        k = 1.0 / (1.0 + c)
        vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
        R = np.eye(3) + vx + vx @ vx * k
    return fcl.Transform(R, 0.5 * (a + b))


def _bvh(vertices: np.ndarray, faces: np.ndarray) -> fcl.BVHModel:
    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(faces))
    m.addSubModel(np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64))
    m.endModel()
    return m


@dataclass
class MeshObstacle:
    """A triangle mesh obstacle in its own frame (``solid``: has an inside; else a patch)."""

    vertices: np.ndarray
    faces: np.ndarray
    solid: bool = True
    margin: float = 0.0
    _obj: fcl.CollisionObject = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        self._obj = fcl.CollisionObject(_bvh(self.vertices, self.faces), fcl.Transform())

    def inside(self, point: np.ndarray) -> bool:
        """Winding-number inside test of one point (same frame as the mesh)."""
        if not self.solid:
            return False
        return bool(
            winding_number(np.asarray(point, dtype=np.float64).reshape(1, 3), self.vertices, self.faces)[0] > 0.5
        )


class ExactChecker:
    """Per-configuration exact validity test of ``S`` moving capsules.

    Parameters
    ----------
    lengths : (S,) float
        Axis length of each moving capsule, metres (rigid: fixed per segment).
    T : (4, 4) float
        Hand frame → object frame (object-frame obstacles are tested after mapping).
    object_mesh : MeshObstacle or None, object frame; obj_thr (S,) threshold radii (-inf off).
    palm_vertices : (k, 3) or None, hand frame; palm_thr (S,).
    cap_a, cap_b : (O, 3) frozen capsule axes, hand frame; cap_thr (S, O) axis-distance thresholds.
    self_pairs : list of (i, j); self_thr (P,) axis-distance thresholds.
    blockers : list of (kind, geometry, thr (S,)) in the object frame, with kind "mesh" (a
        MeshObstacle) or "fcl" (an fcl geometry + its fcl.Transform as a tuple).
    """

    def __init__(
        self,
        lengths,
        T,
        object_mesh=None,
        obj_thr=None,
        palm_vertices=None,
        palm_thr=None,
        cap_a=None,
        cap_b=None,
        cap_thr=None,
        self_pairs=(),
        self_thr=(),
        blockers=(),
    ):
        self.S = len(lengths)
        self.lengths = np.asarray(lengths, dtype=np.float64)
        self.T = np.asarray(T, dtype=np.float64)
        self.req = fcl.CollisionRequest()
        self.object_mesh = object_mesh
        self.obj_thr = None if obj_thr is None else np.asarray(obj_thr, dtype=np.float64)

        # moving capsules with the radius each test needs (None = test off)
        def caps(thr_row):
            return [
                fcl.CollisionObject(fcl.Capsule(float(t), float(L)), fcl.Transform()) if t > 0 else None
                for t, L in zip(thr_row, self.lengths)
            ]

        self.obj_caps = caps(self.obj_thr) if object_mesh is not None else [None] * self.S
        self.palm = None
        if palm_vertices is not None:
            from scipy.spatial import ConvexHull

            pv = np.asarray(palm_vertices, dtype=np.float64)
            hull = ConvexHull(pv)
            faces = np.hstack([np.full((len(hull.simplices), 1), 3), hull.simplices]).ravel()
            self.palm = fcl.CollisionObject(fcl.Convex(pv, len(hull.simplices), faces), fcl.Transform())
            self.palm_caps = caps(np.asarray(palm_thr, dtype=np.float64))
        # frozen capsules: pair radii split evenly
        self.cap_pairs = []
        if cap_a is not None and len(cap_a):
            cap_thr = np.asarray(cap_thr, dtype=np.float64)
            for o in range(len(cap_a)):
                L = float(np.linalg.norm(np.asarray(cap_b[o]) - np.asarray(cap_a[o])))
                for s in range(self.S):
                    t = cap_thr[s, o]
                    if t > 0:
                        other = fcl.CollisionObject(fcl.Capsule(t / 2, L), capsule_transform(cap_a[o], cap_b[o]))
                        mine = fcl.CollisionObject(fcl.Capsule(t / 2, float(self.lengths[s])), fcl.Transform())
                        self.cap_pairs.append((s, mine, other))
        self.self_pairs = []
        for (i, j), t in zip(self_pairs, self_thr):
            if t > 0:
                self.self_pairs.append(
                    (
                        i,
                        j,
                        fcl.CollisionObject(fcl.Capsule(t / 2, float(self.lengths[i])), fcl.Transform()),
                        fcl.CollisionObject(fcl.Capsule(t / 2, float(self.lengths[j])), fcl.Transform()),
                    )
                )
        self.blockers = []
        for kind, geom, thr in blockers:
            thr = np.asarray(thr, dtype=np.float64)
            if kind == "mesh":
                extra = geom.margin
                mine = [
                    fcl.CollisionObject(fcl.Capsule(float(t + extra), float(L)), fcl.Transform())
                    if t + extra > 0
                    else None
                    for t, L in zip(thr, self.lengths)
                ]
                self.blockers.append(("mesh", geom, mine))
            else:
                g, tf = geom
                self.blockers.append(("fcl", fcl.CollisionObject(g, tf), caps(thr)))

    def _hit(self, o1, o2) -> bool:
        return fcl.collide(o1, o2, self.req, fcl.CollisionResult()) > 0

    def is_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Validity of one configuration: capsule axes ``a, b`` (S, 3), hand frame."""
        R = self.T[:3, :3]
        t = self.T[:3, 3]
        tf_hand = [capsule_transform(a[s], b[s]) for s in range(self.S)]
        ao = a @ R.T + t
        bo = b @ R.T + t
        tf_obj = [capsule_transform(ao[s], bo[s]) for s in range(self.S)]
        for i, j, ci, cj in self.self_pairs:
            ci.setTransform(tf_hand[i])
            cj.setTransform(tf_hand[j])
            if self._hit(ci, cj):
                return False
        for s, mine, other in self.cap_pairs:
            mine.setTransform(tf_hand[s])
            if self._hit(mine, other):
                return False
        if self.palm is not None:
            for s in range(self.S):
                c = self.palm_caps[s]
                if c is not None:
                    c.setTransform(tf_hand[s])
                    if self._hit(c, self.palm):
                        return False
        if self.object_mesh is not None:
            for s in range(self.S):
                c = self.obj_caps[s]
                if c is None:
                    continue
                c.setTransform(tf_obj[s])
                if self._hit(c, self.object_mesh._obj) or self.object_mesh.inside(ao[s]):
                    return False
        for kind, geom, mine in self.blockers:
            for s in range(self.S):
                c = mine[s]
                if c is None:
                    continue
                c.setTransform(tf_obj[s])
                if kind == "mesh":
                    if self._hit(c, geom._obj) or geom.inside(ao[s]):
                        return False
                elif self._hit(c, geom):
                    return False
        return True

    def object_hit(self, s: int, a_obj: np.ndarray, b_obj: np.ndarray) -> bool:
        """Whether capsule ``s`` (its object-test radius) on the axis ``a_obj b_obj`` (object
        frame) collides with the object mesh; False when that test is off."""
        c = self.obj_caps[s] if self.object_mesh is not None else None
        if c is None:
            return False
        c.setTransform(capsule_transform(a_obj, b_obj))
        return self._hit(c, self.object_mesh._obj)

    def check(self, a: np.ndarray, b: np.ndarray, progress=None) -> np.ndarray:
        """Validity (N,) bool of N configurations, ``a, b`` (N, S, 3) hand frame."""
        n = len(a)
        out = np.empty(n, dtype=bool)
        for c in range(n):
            out[c] = self.is_valid(a[c], b[c])
            if progress is not None and (c % 256 == 255 or c == n - 1):
                progress(c + 1, n)
        return out
