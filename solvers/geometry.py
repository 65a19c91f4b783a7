"""Exact point/segment/triangle distance kernels (numba), shared by the SDF and collision code.

All inputs are float64 arrays in one consistent length unit (the library uses metres).
"""

from __future__ import annotations

import math

import numpy as np

from solvers.kernels import kernel

__all__ = [
    "point_triangle_distance",
    "points_triangles_min_distance",
    "segment_segment_distance",
    "point_segment_distance",
    "winding_number",
    "farthest_point_order",
]


@kernel()
def _pt_tri_sq(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Squared distance from point p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        den = d1 - d3
        v = d1 / den if den != 0.0 else 0.0
        qx, qy, qz = ax + v * abx - px, ay + v * aby - py, az + v * abz - pz
        return qx * qx + qy * qy + qz * qz
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        den = d2 - d6
        w = d2 / den if den != 0.0 else 0.0
        qx, qy, qz = ax + w * acx - px, ay + w * acy - py, az + w * acz - pz
        return qx * qx + qy * qy + qz * qz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        den = (d4 - d3) + (d5 - d6)
        w = (d4 - d3) / den if den != 0.0 else 0.0
        qx = bx + w * (cx - bx) - px
        qy = by + w * (cy - by) - py
        qz = bz + w * (cz - bz) - pz
        return qx * qx + qy * qy + qz * qz
    den = va + vb + vc
    if den == 0.0:  # degenerate triangle: fall back to its vertices
        da = apx * apx + apy * apy + apz * apz
        db = bpx * bpx + bpy * bpy + bpz * bpz
        dc = cpx * cpx + cpy * cpy + cpz * cpz
        return min(da, min(db, dc))
    v = vb / den
    w = vc / den
    qx = ax + abx * v + acx * w - px
    qy = ay + aby * v + acy * w - py
    qz = az + abz * v + acz * w - pz
    return qx * qx + qy * qy + qz * qz


@kernel()
def point_triangle_distance(p, a, b, c):
    """Distance from point ``p`` (3,) to triangle ``a, b, c`` (3,) each."""
    return math.sqrt(_pt_tri_sq(p[0], p[1], p[2], a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]))


@kernel()
def _min_tri_sq(px, py, pz, tris):
    """Squared distance from point p to the nearest of the triangles ``tris`` (t, 3, 3)."""
    best = np.inf
    for t in range(tris.shape[0]):
        d = _pt_tri_sq(
            px,
            py,
            pz,
            tris[t, 0, 0],
            tris[t, 0, 1],
            tris[t, 0, 2],
            tris[t, 1, 0],
            tris[t, 1, 1],
            tris[t, 1, 2],
            tris[t, 2, 0],
            tris[t, 2, 1],
            tris[t, 2, 2],
        )
        if d < best:
            best = d
    return best


@kernel("f8[::1](rf8[:,::1], rf8[:,:,::1])")
def points_triangles_min_distance(points, tris):
    """Distance from each point to the nearest of the triangles (brute force).

    Parameters
    ----------
    points : (n, 3) float64
    tris : (t, 3, 3) float64, triangle vertices

    Returns
    -------
    (n,) float64
    """
    n = points.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = math.sqrt(_min_tri_sq(points[i, 0], points[i, 1], points[i, 2], tris))
    return out


@kernel()
def _seg_seg_sq(p1x, p1y, p1z, q1x, q1y, q1z, p2x, p2y, p2z, q2x, q2y, q2z):
    """Squared distance between segments p1q1 and p2q2 (Ericson 5.1.9)."""
    d1x, d1y, d1z = q1x - p1x, q1y - p1y, q1z - p1z
    d2x, d2y, d2z = q2x - p2x, q2y - p2y, q2z - p2z
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-18
    if a <= eps and e <= eps:
        return rx * rx + ry * ry + rz * rz
    if a <= eps:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= eps:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            den = a * e - b * b
            if den > 0.0:
                s = min(max((b * f - c * e) / den, 0.0), 1.0)
            else:
                s = 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = min(max(-c / a, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((b - c) / a, 0.0), 1.0)
    cx = p1x + d1x * s - (p2x + d2x * t)
    cy = p1y + d1y * s - (p2y + d2y * t)
    cz = p1z + d1z * s - (p2z + d2z * t)
    return cx * cx + cy * cy + cz * cz


@kernel("f8(rf8[::1], rf8[::1], rf8[::1], rf8[::1])")
def segment_segment_distance(p1, q1, p2, q2):
    """Distance between segment ``p1 q1`` and segment ``p2 q2`` (each point (3,))."""
    return math.sqrt(_seg_seg_sq(p1[0], p1[1], p1[2], q1[0], q1[1], q1[2], p2[0], p2[1], p2[2], q2[0], q2[1], q2[2]))


@kernel()
def _pt_seg_sq(px, py, pz, ax, ay, az, bx, by, bz):
    abx, aby, abz = bx - ax, by - ay, bz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    den = abx * abx + aby * aby + abz * abz
    t = 0.0
    if den > 0.0:
        t = (apx * abx + apy * aby + apz * abz) / den
        t = min(max(t, 0.0), 1.0)
    qx, qy, qz = apx - t * abx, apy - t * aby, apz - t * abz
    return qx * qx + qy * qy + qz * qz


@kernel()
def point_segment_distance(points, a, b):
    """(n,) distances from points (n, 3) to the segment ``a b`` ((3,) each)."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = math.sqrt(_pt_seg_sq(points[i, 0], points[i, 1], points[i, 2], a[0], a[1], a[2], b[0], b[1], b[2]))
    return out


@kernel("f8[::1](rf8[:,::1], rf8[:,::1], ri8[:,::1])")
def winding_number(points, vertices, faces):
    """Generalised winding number of a triangle soup at each point (Jacobson et al. 2013).

    ``w = Σ Ω_t / 4π`` with the solid angle ``Ω_t`` of each triangle seen from the point
    (Van Oosterom & Strackee 1983). ``w ≈ 1`` inside a closed, outward-oriented surface,
    ``≈ 0`` outside, and degrades gracefully (values between) near holes of open scans;
    ``w > 0.5`` is the inside test.

    Parameters
    ----------
    points : (n, 3) float64
    vertices : (v, 3) float64
    faces : (t, 3) int64

    Returns
    -------
    (n,) float64
    """
    n = points.shape[0]
    out = np.zeros(n)
    for i in range(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        total = 0.0
        for t in range(faces.shape[0]):
            ia, ib, ic = faces[t, 0], faces[t, 1], faces[t, 2]
            ax, ay, az = vertices[ia, 0] - px, vertices[ia, 1] - py, vertices[ia, 2] - pz
            bx, by, bz = vertices[ib, 0] - px, vertices[ib, 1] - py, vertices[ib, 2] - pz
            cx, cy, cz = vertices[ic, 0] - px, vertices[ic, 1] - py, vertices[ic, 2] - pz
            la = math.sqrt(ax * ax + ay * ay + az * az)
            lb = math.sqrt(bx * bx + by * by + bz * bz)
            lc = math.sqrt(cx * cx + cy * cy + cz * cz)
            det = ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)
            den = (
                la * lb * lc
                + (ax * bx + ay * by + az * bz) * lc
                + (bx * cx + by * cy + bz * cz) * la
                + (cx * ax + cy * ay + cz * az) * lb
            )
            total += 2.0 * math.atan2(det, den)
        out[i] = total / (4.0 * math.pi)
    return out


@kernel()
def capsule_set_clearance(a1, b1, r1, a2, b2, r2):
    """(N,) smallest surface distance between two capsule sets, per configuration.

    ``a1, b1`` (N, S1, 3) axis end points and ``r1`` (S1,) radii of the first set, ``a2, b2``
    (N, S2, 3) and ``r2`` (S2,) of the second; the result is ``min_ij |seg_i seg_j| - r_i - r_j``
    (negative when they overlap).
    """
    n = a1.shape[0]
    out = np.empty(n)
    for k in range(n):
        best = np.inf
        for i in range(a1.shape[1]):
            for j in range(a2.shape[1]):
                d = math.sqrt(
                    _seg_seg_sq(
                        a1[k, i, 0],
                        a1[k, i, 1],
                        a1[k, i, 2],
                        b1[k, i, 0],
                        b1[k, i, 1],
                        b1[k, i, 2],
                        a2[k, j, 0],
                        a2[k, j, 1],
                        a2[k, j, 2],
                        b2[k, j, 0],
                        b2[k, j, 1],
                        b2[k, j, 2],
                    )
                )
                d -= r1[i] + r2[j]
                if d < best:
                    best = d
        out[k] = best
    return out


@kernel("i8[::1](rf8[:,::1], i8, i8)")
def farthest_point_order(pts, k, start):
    """Farthest-point order: ``start``, then repeatedly the point farthest (squared Euclidean)
    from those chosen, ties to the lowest index; ``k`` indices (1 <= k <= n), in that order."""
    n = pts.shape[0]
    chosen = np.empty(k, dtype=np.int64)
    chosen[0] = start
    d = np.empty(n)
    for i in range(n):
        dx = pts[i, 0] - pts[start, 0]
        dy = pts[i, 1] - pts[start, 1]
        dz = pts[i, 2] - pts[start, 2]
        d[i] = dx * dx + dy * dy + dz * dz
    for c in range(1, k):
        j = 0
        best = d[0]
        for i in range(1, n):
            if d[i] > best:  # strict: ties keep the lowest index
                best = d[i]
                j = i
        chosen[c] = j
        for i in range(n):
            dx = pts[i, 0] - pts[j, 0]
            dy = pts[i, 1] - pts[j, 1]
            dz = pts[i, 2] - pts[j, 2]
            e = dx * dx + dy * dy + dz * dz
            if e < d[i]:
                d[i] = e
    return chosen
