"""Voxelising the image of a joint lattice: the union of one zonotope per lattice cell.

A finger's reachable region is a connected set of joint configurations sampled on a lattice
(``q = q0 + k * step``). Its fingertip image is a solid; its volume is what a GraV's volume
estimates. Each reachable node ``k`` owns the joint-space cell ``k + [a, b]`` (``a_i >= -1/2``,
``b_i <= 1/2`` in steps: the half-way planes to its neighbours, clipped to the range of
motion). Linearised at the node (the tip map's Jacobian from the neighbouring nodes' tips, a
central difference), the image of that cell is the zonotope

    Z = { c + sum_i t_i g_i : |t_i| <= 1 }

in 3-D, with ``c`` the image of the cell's centre and ``g_i`` the half-edges of the cell
mapped by the Jacobian. The union of the zonotopes is the image of the reachable region up
to the linearisation error, second order in the step. :func:`zonotope_voxels` marks the voxels
whose centres lie in at least one zonotope, keeping per voxel the smallest cost of the
zonotopes covering it.

A zonotope in 3-D is the intersection of the slabs ``|n . (p - c)| <= sum_k |n . g_k|`` over
the normals ``n = g_i x g_j`` of its generator pairs (its facets), so a voxel centre is tested
exactly with ``d (d - 1) / 2`` dot products. A zonotope of rank below 3 has no volume and no
voxel centre is counted for it.
"""

from __future__ import annotations

import math

import numpy as np

from solvers.kernels import kernel

__all__ = ["lattice_cells", "lattice_cells_dense", "lattice_nodes", "zonotope_voxels"]

#: (centres, half-generators) from (points, nodes, plus, minus, range low, range high)
CELLS_SIGNATURE = (
    "(f8[:,::1], f8[:,:,::1], f8[::1])(rf8[:,::1], ri8[:,::1], ri8[:,::1], ri8[:,::1], rf8[::1], rf8[::1])"
)
#: (nodes,) from (joint angles, rows, first column, columns, reference angles, step)
NODES_SIGNATURE = "i8[:,::1](rf4[:,::1], ri8[::1], i8, i8, rf8[::1], f8)"
#: (centres, half-generators, box, ok) from (points, nodes, lowest node, lattice size, range low, range high)
DENSE_CELLS_SIGNATURE = (
    "(f8[:,::1], f8[:,:,::1], f8[::1], b1)(rf8[:,::1], ri8[:,::1], ri8[::1], ri8[::1], rf8[::1], rf8[::1])"
)
#: (cost grid,) from (centres, half-generators, costs, order, origin x/y/z, dims x/y/z, voxel)
SIGNATURE = "f8[::1](rf8[:,::1], rf8[:,:,::1], rf8[::1], ri8[::1], i8, i8, i8, i8, i8, i8, f8)"


#: Facet slabs tried on a column before checking whether it is drawn already.
FIRST_SLABS = 2


@kernel()
def _node_cell(points, k, q, up, dn, t_lo, t_hi, centres, gens, box):
    """Node ``q``'s cell: on every axis ``i`` its extent ``[max(k - 1/2, t_lo), min(k + 1/2, t_hi)]``
    (steps) and the map's derivative from the neighbours' rows ``up[i]`` / ``dn[i]`` (-1: not
    reachable; central difference with both, one-sided with one, zero with none), written as the
    cell's centre and half-generators; ``box`` (lower, upper corner) grown by its bounding box."""
    d = k.shape[1]
    c0 = points[q, 0]
    c1 = points[q, 1]
    c2 = points[q, 2]
    e0 = e1 = e2 = 0.0  # the bounding box's half-extents
    for i in range(d):
        kf = float(k[q, i])
        a = max(-0.5, t_lo[i] - kf)
        b = min(0.5, t_hi[i] - kf)
        if b < a:
            b = a
        u = up[i]
        w = dn[i]
        if u >= 0 and w >= 0:
            s = 0.5
        else:
            s = 1.0
            if u < 0:
                u = q
            if w < 0:
                w = q
        m = 0.5 * (a + b) * s
        h = 0.5 * (b - a) * s
        g0 = points[u, 0] - points[w, 0]
        g1 = points[u, 1] - points[w, 1]
        g2 = points[u, 2] - points[w, 2]
        c0 += g0 * m
        c1 += g1 * m
        c2 += g2 * m
        gens[q, i, 0] = g0 * h
        gens[q, i, 1] = g1 * h
        gens[q, i, 2] = g2 * h
        e0 += abs(g0 * h)
        e1 += abs(g1 * h)
        e2 += abs(g2 * h)
    centres[q, 0] = c0
    centres[q, 1] = c1
    centres[q, 2] = c2
    box[0] = min(box[0], c0 - e0)
    box[1] = min(box[1], c1 - e1)
    box[2] = min(box[2], c2 - e2)
    box[3] = max(box[3], c0 + e0)
    box[4] = max(box[4], c1 + e1)
    box[5] = max(box[5], c2 + e2)


@kernel(CELLS_SIGNATURE)
def lattice_cells(points, k, plus, minus, t_lo, t_hi):
    """Centres and half-generators of the linearised images of the lattice cells of ``k``.

    Node ``q`` owns the cell ``[max(k - 1/2, t_lo), min(k + 1/2, t_hi)]`` on every axis (steps);
    the map's derivative along axis ``i`` is the central difference of the neighbours' images
    ``points[plus[q, i]]`` and ``points[minus[q, i]]`` (``-1``: no neighbour; one-sided with
    one, zero with none).

    Parameters
    ----------
    points : (n, 3) float64
    k : (n, d) int64
    plus, minus : (n, d) int64
        Row of the neighbour ``k + e_i`` / ``k - e_i``, -1 where it is not reachable.
    t_lo, t_hi : (d,) float64
        Range of each axis in steps, same coordinates as ``k`` (``-inf`` / ``inf``: none).

    Returns
    -------
    centres : (n, 3) float64
    gens : (n, d, 3) float64
    box : (6,) float64
        Lower and upper corner of the zonotopes' bounding box, metres (``inf``/``-inf`` if n = 0).
    """
    n = points.shape[0]
    d = k.shape[1]
    centres = np.empty((n, 3))
    gens = np.zeros((n, d, 3))
    box = np.empty(6)
    for c in range(3):
        box[c] = np.inf
        box[3 + c] = -np.inf
    for q in range(n):
        _node_cell(points, k, q, plus[q], minus[q], t_lo, t_hi, centres, gens, box)
    return centres, gens, box


@kernel(NODES_SIGNATURE)
def lattice_nodes(angles, rows, c0, d, ref, step):
    """Lattice nodes ``rint((angles[rows, c0:c0 + d] - ref) / step)`` (float64 arithmetic).

    Parameters
    ----------
    angles : (N, D) float32
        Joint angles, radians.
    rows : (n,) int64
        The rows to read.
    c0, d : int
        First column and number of columns.
    ref : (d,) float64
        Angles of node 0.
    step : float
        Lattice step, radians.

    Returns
    -------
    (n, d) int64
    """
    n = rows.shape[0]
    k = np.empty((n, d), np.int64)
    for r in range(n):
        for i in range(d):
            k[r, i] = int(np.rint((np.float64(angles[rows[r], c0 + i]) - ref[i]) / step))
    return k


@kernel(DENSE_CELLS_SIGNATURE)
def lattice_cells_dense(points, k, kmin, dims, t_lo, t_hi):
    """:func:`lattice_cells` with the neighbours found in a dense table of the box
    ``kmin <= k < kmin + dims`` (row-major) instead of given: the same centres and generators.

    Returns
    -------
    centres, gens, box
        As :func:`lattice_cells`.
    ok : bool
        False when two rows share a node (the other results are then not filled).
    """
    n = points.shape[0]
    d = k.shape[1]
    strides = np.ones(d, np.int64)
    for i in range(d - 2, -1, -1):
        strides[i] = strides[i + 1] * dims[i + 1]
    total = 1
    for i in range(d):
        total *= dims[i]
    lut = np.full(total, -1, np.int64)
    key = np.empty(n, np.int64)
    centres = np.empty((n, 3))
    gens = np.zeros((n, d, 3))
    box = np.empty(6)
    for c in range(3):
        box[c] = np.inf
        box[3 + c] = -np.inf
    for q in range(n):
        kq = 0
        for i in range(d):
            kq += (k[q, i] - kmin[i]) * strides[i]
        if lut[kq] >= 0:
            return centres, gens, box, False
        lut[kq] = q
        key[q] = kq
    up = np.empty(d, np.int64)
    dn = np.empty(d, np.int64)
    for q in range(n):
        for i in range(d):
            r = k[q, i] - kmin[i]
            up[i] = lut[key[q] + strides[i]] if r + 1 < dims[i] else -1
            dn[i] = lut[key[q] - strides[i]] if r > 0 else -1
        _node_cell(points, k, q, up, dn, t_lo, t_hi, centres, gens, box)
    return centres, gens, box, True


@kernel()
def _cell_slabs(gens, q, scale, fa, fb, fh, sa, sb, sh):
    """The slabs of zonotope ``q``: facet slabs ``|pz + fa px + fb py| <= fh`` (one per generator
    pair with a z component, thinnest first) and shadow slabs ``|sa px + sb py| <= sh`` on the xy
    plane (the vertical facets and one per generator with an xy part), written into the arrays
    given. Returns (facet slabs, shadow slabs, rank 3)."""
    d = gens.shape[1]
    tiny = 1e-12 * scale * scale
    # facets (generator pairs); "vertical" ones (no z component) bound the shadow instead
    m = 0
    ns = 0
    vertical = 0
    for i in range(d):
        for j in range(i + 1, d):
            a0 = gens[q, i, 0]
            a1 = gens[q, i, 1]
            a2 = gens[q, i, 2]
            b0 = gens[q, j, 0]
            b1 = gens[q, j, 1]
            b2 = gens[q, j, 2]
            n0 = a1 * b2 - a2 * b1
            n1 = a2 * b0 - a0 * b2
            n2 = a0 * b1 - a1 * b0
            if abs(n0) + abs(n1) + abs(n2) <= tiny:
                continue
            h = 0.0
            for k in range(d):
                h += abs(n0 * gens[q, k, 0] + n1 * gens[q, k, 1] + n2 * gens[q, k, 2])
            h *= 1.0 + 1e-9
            if abs(n2) > 1e-9 * (abs(n0) + abs(n1)):
                # the slab |n . p| <= h in this column: z in -(n0 px + n1 py) / n2 +- h / |n2|
                fa[m] = n0 / n2
                fb[m] = n1 / n2
                fh[m] = h / abs(n2)
                m += 1
            else:
                vertical += 1
                sa[ns] = n0
                sb[ns] = n1
                sh[ns] = h
                ns += 1
    if m + vertical < 2:
        return m, ns, False  # rank below 3: no volume
    # the shadow on the xy plane: one slab per generator with an xy part
    for i in range(d):
        g0 = gens[q, i, 0]
        g1 = gens[q, i, 1]
        if abs(g0) + abs(g1) <= 1e-9 * scale:
            continue
        h = 0.0
        for k in range(d):
            h += abs(-g1 * gens[q, k, 0] + g0 * gens[q, k, 1])
        sa[ns] = -g1
        sb[ns] = g0
        sh[ns] = h * (1.0 + 1e-9)
        ns += 1
    # the facet slabs thinnest in z first (insertion sort on fh; the interval is a min/max,
    # so the order does not change it): the first few bound a column's z range closely
    for f in range(1, m):
        a_ = fa[f]
        b_ = fb[f]
        h_ = fh[f]
        g_ = f - 1
        while g_ >= 0 and fh[g_] > h_:
            fa[g_ + 1] = fa[g_]
            fb[g_ + 1] = fb[g_]
            fh[g_ + 1] = fh[g_]
            g_ -= 1
        fa[g_ + 1] = a_
        fb[g_ + 1] = b_
        fh[g_ + 1] = h_
    return m, ns, True


@kernel(SIGNATURE)
def zonotope_voxels(centres, gens, cost, order, ox, oy, oz, nx, ny, nz, voxel):
    """Per voxel of a box of the lattice ``floor(p / voxel)``, the smallest cost of the
    zonotopes that contain its centre (``inf`` where none does).

    Row by row: the rows (x) of the zonotope's box, per row the columns (y) inside the
    zonotope's shadow on the xy plane (a zonogon: one slab per generator), per column the
    z interval inside every facet slab (one per generator pair). A column whose voxels within
    the zonotope's z extent all hold a cost at most the zonotope's is skipped before its facets
    are evaluated (it cannot change; most columns of the thumb's overlapping cells are such).

    Parameters
    ----------
    centres : (n, 3) float64
        Zonotope centres, metres.
    gens : (n, d, 3) float64
        Half-generators (``Z = c + sum t_i g_i, |t_i| <= 1``), metres.
    cost : (n,) float64
        Cost of each zonotope (kept as the voxel's minimum).
    order : (m,) int64
        The zonotopes to draw, in this order.
    ox, oy, oz : int
        Lattice index of the box's first voxel.
    nx, ny, nz : int
        Box size, voxels; voxels outside the box are not marked.
    voxel : float
        Voxel edge, metres.

    Returns
    -------
    (nx * ny * nz,) float64, C order (x slowest).
    """
    out = np.full(nx * ny * nz, np.inf)
    d = gens.shape[1]
    npair = max(d * (d - 1) // 2, 1)
    fa = np.empty(npair)  # facet slab: |pz + fa * px + fb * py| <= fh
    fb = np.empty(npair)
    fh = np.empty(npair)
    sa = np.empty(npair + d)  # shadow slab: |sa * px + sb * py| <= sh
    sb = np.empty(npair + d)
    sh = np.empty(npair + d)
    rowz = np.empty(npair)
    isb = np.empty(npair + d)
    iv = 1.0 / voxel
    for r in range(order.shape[0]):
        q = order[r]
        cx = centres[q, 0]
        cy = centres[q, 1]
        cz = centres[q, 2]
        scale = 0.0
        ex = 0.0
        ey = 0.0
        ez = 0.0
        for i in range(d):
            ex += abs(gens[q, i, 0])
            ey += abs(gens[q, i, 1])
            ez += abs(gens[q, i, 2])
        scale = ex + ey + ez
        m, ns, ok = _cell_slabs(gens, q, scale, fa, fb, fh, sa, sb, sh)
        if not ok:
            continue  # rank below 3: no volume
        first = min(m, FIRST_SLABS)
        for f in range(ns):
            isb[f] = 1.0 / sb[f] if abs(sb[f]) > 1e-12 * (abs(sa[f]) + 1e-300) else 0.0
        i0 = max(int(math.ceil((cx - ex) / voxel - 0.5)), ox)
        i1 = min(int(math.floor((cx + ex) / voxel - 0.5)), ox + nx - 1)
        j0 = max(int(math.ceil((cy - ey) / voxel - 0.5)), oy)
        j1 = min(int(math.floor((cy + ey) / voxel - 0.5)), oy + ny - 1)
        k0 = max(int(math.ceil((cz - ez) / voxel - 0.5)), oz)
        k1 = min(int(math.floor((cz + ez) / voxel - 0.5)), oz + nz - 1)
        if i0 > i1 or j0 > j1 or k0 > k1:
            continue
        cq = cost[q]
        for ii in range(i0, i1 + 1):
            px = (ii + 0.5) * voxel - cx
            # the y range of this row inside the shadow
            ylo = -ey
            yhi = ey
            for f in range(ns):
                t = sa[f] * px
                if isb[f] != 0.0:
                    u = (-sh[f] - t) * isb[f]
                    v = (sh[f] - t) * isb[f]
                    if u > v:
                        u, v = v, u
                    ylo = max(ylo, u)
                    yhi = min(yhi, v)
                elif abs(t) > sh[f]:
                    ylo = 1.0
                    yhi = -1.0
            if ylo > yhi:
                continue
            ja = max(int(math.ceil((cy + ylo) / voxel - 0.5)), j0)
            jb = min(int(math.floor((cy + yhi) / voxel - 0.5)), j1)
            for f in range(m):
                rowz[f] = fa[f] * px
            for jj in range(ja, jb + 1):
                base = ((ii - ox) * ny + (jj - oy)) * nz - oz
                py = (jj + 0.5) * voxel - cy
                zlo = -ez
                zhi = ez
                for f in range(first):
                    w = rowz[f] + fb[f] * py
                    lo_f = -fh[f] - w
                    hi_f = fh[f] - w
                    if lo_f > zlo:
                        zlo = lo_f
                    if hi_f < zhi:
                        zhi = hi_f
                if zlo > zhi:
                    continue
                # drawn already: the voxel centres inside the thinnest slabs all hold a cost at
                # most this cell's, so the cell cannot change the column (the other slabs only
                # shrink the interval)
                ka = max(int(math.ceil((cz + zlo) * iv - 0.5)), k0)
                kb = min(int(math.floor((cz + zhi) * iv - 0.5)), k1)
                kk = ka
                while kk <= kb and out[base + kk] <= cq:
                    kk += 1
                if kk > kb:
                    continue
                for f in range(first, m):
                    w = rowz[f] + fb[f] * py
                    lo_f = -fh[f] - w
                    hi_f = fh[f] - w
                    if lo_f > zlo:
                        zlo = lo_f
                    if hi_f < zhi:
                        zhi = hi_f
                if zlo > zhi:
                    continue
                ka = max(int(math.ceil((cz + zlo) * iv - 0.5)), k0)
                kb = min(int(math.floor((cz + zhi) * iv - 0.5)), k1)
                for kk in range(ka, kb + 1):
                    at = base + kk
                    if cq < out[at]:
                        out[at] = cq
    return out
