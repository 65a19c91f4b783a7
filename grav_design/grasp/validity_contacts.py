"""The posed hand against the object, and the contacts that hold it: one implementation for the
validity check's ``holds`` (:mod:`grav_design.grasp.validity`) and the ``stability`` command
(:mod:`grav_design.stability.contacts`), so the two agree on every grasp (issue 24).

* :func:`hand_geometry`: the finger and thumb capsules (plus the thenar eminence) and the palm
  slab at the grasp pose, object frame; the slab cupped by the palm arch at the grasp's angles
  (:func:`grav_design.hand.palmarch.posed_palm`, the palm the skin and the pictures show; issue
  25 item 1), with each capsule's nearest surface point, signed distance and the slab's.
* :func:`hold_contacts`: one contact per capsule within the touch distance (or penetrating), at
  the surface point nearest its axis, pushing along the direction from the axis to it; up to
  :data:`PALM_CONTACTS` on the palm slab (:func:`palm_contacts`).
* :func:`palm_contacts`: where the slab's whole surface (sampled 3 mm apart, coarse to fine, or
  when every sample misses, the slab's point nearest the object) lies within the touch distance
  of the object's surface, the object's inward normal there, at most four, spread out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from grav_design.grasp.contact import collider_for, transform_points
from grav_design.objects.meshlock import MESH_QUERY_LOCK

#: Most palm-slab contacts kept (spread over the touching part of its surface).
PALM_CONTACTS = 4
#: Spacings of the palm-slab surface samples that find its contacts, coarse to fine, metres (the
#: last finer than a contact patch).
PALM_SAMPLE_LEVELS_M = (0.012, 0.006, 0.003)
#: Palm contacts closer than this to a kept one are not kept, metres.
PALM_CONTACT_SPREAD_M = 0.003
_SLAB_SAMPLES: dict[tuple[bytes, float], np.ndarray] = {}


@dataclass(frozen=True)
class HandGeometry:
    """The posed hand of a grasp against its object (object frame, metres). Rows of ``a``, ``b``,
    ``r``, ``names``, ``axis``, ``surf``, ``sd``, ``inside_mid``: the capsules of
    ``caps`` (``n_caps`` of them), then the thenar eminence when the palm has one. ``sd`` is the
    signed distance (negative: penetrating, then the depth); ``slab`` the palm slab's; ``palm``
    the slab at the pose (arched)."""

    caps: Any
    palm: Any
    pose: np.ndarray
    a: np.ndarray
    b: np.ndarray
    r: np.ndarray
    names: list[str]
    axis: np.ndarray
    surf: np.ndarray
    sd: np.ndarray
    inside_mid: np.ndarray
    slab: float

    @property
    def n_caps(self) -> int:
        return len(self.caps.finger)


def hand_geometry(grasp, col=None) -> HandGeometry:
    """The :class:`HandGeometry` of ``grasp`` (with an object); ``col`` its collider (default
    :func:`collider_for` the object)."""
    hand = grasp.hand
    col = col if col is not None else collider_for(grasp.object)
    q = np.asarray(grasp.angles, dtype=float)
    pose = np.asarray(grasp.wrist_pose, dtype=float)
    caps = hand.capsules(q)
    a = transform_points(pose, caps.a[0])
    b = transform_points(pose, caps.b[0])
    r = np.asarray(caps.radius, dtype=float)
    names = [f"the {f} {s} segment" for f, s in zip(caps.finger, caps.segment)]
    palm = hand.palm
    if palm.thenar_a is not None and palm.thenar_radius_m > 0:
        a = np.vstack([a, transform_points(pose, np.asarray(palm.thenar_a)[None])])
        b = np.vstack([b, transform_points(pose, np.asarray(palm.thenar_b)[None])])
        r = np.append(r, palm.thenar_radius_m)
        names.append("the thenar eminence")
    axis, surf, dist = col.segment_nearest(a, b)
    sd = dist - r
    inside_mid = col.contains(0.5 * (a + b)) if len(a) else np.zeros(0, bool)
    pen = (dist <= 1e-7) | (sd <= 0) | inside_mid
    for i in np.flatnonzero(pen):
        sd[i] = -max(col.capsule_depth(a[i], b[i], float(r[i])), 1e-9)
    slab = float(col.palm_distance(palm.vertices, pose, check_inside=True, depth=True))
    return HandGeometry(caps, palm, pose, a, b, r, names, axis, surf, sd, inside_mid, slab)


def _slab_samples(palm, spacing_m: float) -> np.ndarray:
    """(n, 3) points on the whole surface of the palm slab (hand frame; the geometry the ``palm``
    check measures), neighbours at most ``spacing_m`` apart along each triangle edge of its hull
    (a grid on every triangle). Remembered per slab and spacing."""
    key = (np.ascontiguousarray(palm.vertices, dtype=np.float64).tobytes(), float(spacing_m))
    pts = _SLAB_SAMPLES.get(key)
    if pts is None:
        out = []
        for t in np.asarray(palm.mesh.triangles, dtype=float):
            n1, n2 = (max(1, int(math.ceil(float(np.linalg.norm(t[k] - t[0])) / spacing_m))) for k in (1, 2))
            i, j = np.meshgrid(np.arange(n1 + 1) / n1, np.arange(n2 + 1) / n2, indexing="ij")
            keep = i + j <= 1.0 + 1e-9
            out.append(t[0] + i[keep][:, None] * (t[1] - t[0]) + j[keep][:, None] * (t[2] - t[0]))
        pts = np.unique(np.round(np.vstack(out), 9), axis=0)
        pts.setflags(write=False)
        if len(_SLAB_SAMPLES) > 256:  # many poses of arched palms: keep the memory bounded
            _SLAB_SAMPLES.clear()
        _SLAB_SAMPLES[key] = pts
    return pts


def _nearest_on_object(col, pts):
    """(closest points (n, 3), unsigned distances (n,), inward face normals (n, 3)) on the object."""
    import trimesh  # lazy: heavy (the check runs it; importing this module does not)

    with MESH_QUERY_LOCK:  # the mesh's rtree is not safe to query from two threads
        q, d, tri = trimesh.proximity.closest_point(col.mesh, np.asarray(pts, dtype=float))
    return np.asarray(q), np.asarray(d), -np.asarray(col.mesh.face_normals, dtype=float)[np.asarray(tri, dtype=int)]


def palm_contacts(col, palm, pose, tol_m):
    """Palm-slab contacts (object points (k, 3), inward object normals (k, 3), distances (k,)):
    where the surface of the slab ``palm`` (hand frame, placed by ``pose``; :func:`_slab_samples`,
    or when they all miss, the slab's point nearest the object) lies within ``tol_m`` of the
    object's surface (either side), at most :data:`PALM_CONTACTS` spread out."""
    import trimesh  # lazy: heavy (see _nearest_on_object)

    # coarse to fine: the distance to the surface changes by at most the distance moved, so a
    # finer sample farther than tol from the surface by that bound needs no exact query
    q, d, nq, at = np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    for spacing in PALM_SAMPLE_LEVELS_M:
        world = transform_points(pose, _slab_samples(palm, spacing))
        if len(at):
            bound = np.max(d[None] - np.linalg.norm(world[:, None] - at[None], axis=2), axis=1)
            world = world[bound <= tol_m]
        if len(world):
            qw, dw, nw = _nearest_on_object(col, world)
            q, d, nq, at = np.vstack([q, qw]), np.r_[d, dw], np.vstack([nq, nw]), np.vstack([at, world])
    if d.min() > tol_m:  # the samples miss it (an edge of the object): the slab's nearest point,
        inv = np.linalg.inv(pose)  # by alternate projections from the nearest sample
        p = at[int(np.argmin(d))]
        for _ in range(2):
            qs, ds, ns = _nearest_on_object(col, p[None])
            with MESH_QUERY_LOCK:
                pl, _, _ = trimesh.proximity.closest_point(palm.mesh, transform_points(inv, qs))
            p = transform_points(pose, np.asarray(pl))[0]
        qs, ds, ns = _nearest_on_object(col, p[None])
        q, d, nq = np.vstack([qs, q]), np.r_[ds, d], np.vstack([ns, nq])
    cand = np.flatnonzero(d <= tol_m)
    if not len(cand):
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    order = [int(cand[np.argmin(d[cand])])]
    while len(order) < min(PALM_CONTACTS, len(cand)):
        dist = np.min(np.linalg.norm(q[cand][:, None] - q[order][None], axis=2), axis=1)
        if dist.max() < PALM_CONTACT_SPREAD_M:
            break
        order.append(int(cand[np.argmax(dist)]))
    return q[order], nq[order], d[order]


def surface_inward(col, p) -> np.ndarray:
    """The inward surface normal of the object at the surface point nearest ``p``."""
    _, _, n = _nearest_on_object(col, np.asarray(p, float)[None])
    return n[0]


@dataclass(frozen=True)
class HoldContacts:
    """The contacts of the equilibrium, object frame: ``points`` (k, 3) m on the object's surface,
    ``normals`` (k, 3) unit, inward; per contact ``parts`` (``"index distal"``, ``"thenar"``,
    ``"palm"``), ``fingers`` (a finger name, or ``"palm"`` for the slab and the thenar, which do
    not move with a digit) and ``gaps`` m (negative: penetration)."""

    points: np.ndarray
    normals: np.ndarray
    parts: tuple[str, ...]
    fingers: tuple[str, ...]
    gaps: np.ndarray


def hold_contacts(col, geom: HandGeometry, tol_m: float) -> HoldContacts:
    """The contacts (module doc) of the posed hand ``geom`` within ``tol_m``."""
    S = geom.n_caps
    pts, nrm, parts, fingers, gaps = [], [], [], [], []
    for i in np.flatnonzero(geom.sd <= tol_m):
        n = geom.surf[i] - geom.axis[i]
        ln = float(np.linalg.norm(n))
        if ln < 1e-9 or geom.inside_mid[i]:
            n, ln = surface_inward(col, 0.5 * (geom.a[i] + geom.b[i])), 1.0
        pts.append(geom.surf[i])
        nrm.append(n / ln)
        parts.append("thenar" if i >= S else f"{geom.caps.finger[i]} {geom.caps.segment[i]}")
        fingers.append("palm" if i >= S else str(geom.caps.finger[i]))
        gaps.append(float(geom.sd[i]))
    if geom.slab <= tol_m:
        pp, pn, pd = palm_contacts(col, geom.palm, geom.pose, tol_m)
        pts += list(pp)
        nrm += list(pn)
        parts += ["palm"] * len(pp)
        fingers += ["palm"] * len(pp)
        gaps += [float(x) for x in pd]
    return HoldContacts(
        np.asarray(pts, dtype=float).reshape(-1, 3),
        np.asarray(nrm, dtype=float).reshape(-1, 3),
        tuple(parts),
        tuple(fingers),
        np.asarray(gaps, dtype=float),
    )


def grasp_hold_contacts(grasp, tol_m: float) -> HoldContacts:
    """:func:`hold_contacts` of a grasp (with an object) at its pose."""
    col = collider_for(grasp.object)
    return hold_contacts(col, hand_geometry(grasp, col), tol_m)
