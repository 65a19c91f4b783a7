"""Fast capsule validity test for many configurations at once (numba kernels, see solvers/kernels.py).

Each configuration places ``S`` capsules (segment end points ``a, b`` and radius). A
configuration is valid when, for every capsule ``s``:

- object / blocker grids (object frame; the points are mapped with the hand → object pose):
  the grid's signed distance at every sample of the axis is ``>= obj_thr[s]`` (``blk_thr[s]``);
- palm (convex polytope, hand frame): exact signed distance at every sample ``>= palm_thr[s]``;
- frozen obstacle capsules ``o``: distance between the two axes ``>= cap_thr[s, o]``;
- own segment pairs ``(i, j)``: distance between the axes ``>= self_thr[p]``.

A threshold of ``-inf`` switches a test off. Samples: ``nsamp[s]`` points evenly spaced on
the axis, both ends included. Segments are rigid: their lengths are taken from the first
configuration. Skips that cannot change the answer (bounding spheres, a Lipschitz bound at the
axis midpoint) keep most configurations at a few look-ups. Thresholds hold the capsule radius minus the contact tolerance
(see ``docs/simulation.md``), so "distance >= threshold" means "no penetration".
"""

from __future__ import annotations

import math

import numpy as np

from solvers.chain import _base_frame, _chain_one, _joint_angles, _joint_frame, chain_axes, chain_tips
from solvers.geometry import _seg_seg_sq
from solvers.kernels import kernel
from solvers.parallel import split_rows, threads
from solvers.sdf import _convex_point, _trilinear

__all__ = [
    "check_configurations",
    "check_chain_configurations",
    "chain_axes",
    "chain_tips",
]  # FK re-exported from solvers.chain

SQRT3 = math.sqrt(3.0)


REFINE_MARGIN = 0.001  # metres: refine a segment's minimum when within this of the threshold


@kernel(inline=True)
def _sample_value(
    w,
    u,
    ax,
    ay,
    az,
    dx,
    dy,
    dz,
    T,
    thr,
    palm_planes,
    palm_tris,
    obj_values,
    obj_origin,
    inv_o,
    obj_band,
    blk_values,
    blk_origin,
    inv_b,
    blk_band,
):
    """Test ``w`` (0 palm, 1 object grid, 2 blocker grid) at axis parameter ``u`` in [0, 1]."""
    px, py, pz = ax + u * dx, ay + u * dy, az + u * dz
    if w == 0:
        return _convex_point(palm_planes, palm_tris, px, py, pz, thr + REFINE_MARGIN)
    qx = T[0, 0] * px + T[0, 1] * py + T[0, 2] * pz + T[0, 3]
    qy = T[1, 0] * px + T[1, 1] * py + T[1, 2] * pz + T[1, 3]
    qz = T[2, 0] * px + T[2, 1] * py + T[2, 2] * pz + T[2, 3]
    if w == 1:
        return _trilinear(obj_values, obj_origin[0], obj_origin[1], obj_origin[2], inv_o, obj_band, qx, qy, qz)
    return _trilinear(blk_values, blk_origin[0], blk_origin[1], blk_origin[2], inv_b, blk_band, qx, qy, qz)


@kernel()
def _half_lengths(cap_a, cap_b):
    """Half the axis length of each frozen capsule (O,)."""
    cap_hl = np.empty(cap_a.shape[0])
    for o in range(cap_a.shape[0]):
        cap_hl[o] = 0.5 * math.sqrt(
            (cap_b[o, 0] - cap_a[o, 0]) ** 2 + (cap_b[o, 1] - cap_a[o, 1]) ** 2 + (cap_b[o, 2] - cap_a[o, 2]) ** 2
        )
    return cap_hl


@kernel(inline=True)
def _self_ok(a, b, c, self_i, self_j, self_thr):
    """Own non-adjacent segment pairs of configuration ``c``: axis distance >= threshold."""
    for p in range(self_i.shape[0]):
        i = self_i[p]
        j = self_j[p]
        d2 = _seg_seg_sq(
            a[c, i, 0],
            a[c, i, 1],
            a[c, i, 2],
            b[c, i, 0],
            b[c, i, 1],
            b[c, i, 2],
            a[c, j, 0],
            a[c, j, 1],
            a[c, j, 2],
            b[c, j, 0],
            b[c, j, 1],
            b[c, j, 2],
        )
        t = self_thr[p]
        if t > 0.0 and d2 < t * t:
            return False
    return True


@kernel(inline=True)
def _caps_ok(a, b, c, s, lengths, cap_hl, cap_a, cap_b, cap_thr):
    """Segment ``s`` of configuration ``c`` against the frozen capsules (other fingers)."""
    mx = 0.5 * (a[c, s, 0] + b[c, s, 0])
    my = 0.5 * (a[c, s, 1] + b[c, s, 1])
    mz = 0.5 * (a[c, s, 2] + b[c, s, 2])
    hl = 0.5 * lengths[s]
    for o in range(cap_a.shape[0]):
        t = cap_thr[s, o]
        if t <= 0.0:
            continue
        # bounding spheres of the two axes: far apart -> no need for the exact distance
        ox = 0.5 * (cap_a[o, 0] + cap_b[o, 0]) - mx
        oy = 0.5 * (cap_a[o, 1] + cap_b[o, 1]) - my
        oz = 0.5 * (cap_a[o, 2] + cap_b[o, 2]) - mz
        reach = t + hl + cap_hl[o]
        if ox * ox + oy * oy + oz * oz >= reach * reach:
            continue
        d2 = _seg_seg_sq(
            a[c, s, 0],
            a[c, s, 1],
            a[c, s, 2],
            b[c, s, 0],
            b[c, s, 1],
            b[c, s, 2],
            cap_a[o, 0],
            cap_a[o, 1],
            cap_a[o, 2],
            cap_b[o, 0],
            cap_b[o, 1],
            cap_b[o, 2],
        )
        if d2 < t * t:
            return False
    return True


@kernel(inline=True)
def _sampled_state(
    a,
    b,
    c,
    s,
    nsamp,
    lengths,
    T,
    obj_values,
    obj_origin,
    obj_h,
    obj_band,
    obj_thr,
    blk_values,
    blk_origin,
    blk_h,
    blk_band,
    blk_thr,
    palm_planes,
    palm_tris,
    palm_thr,
    obj_eps,
):
    """Grid and palm tests of segment ``s`` of configuration ``c``: -1 invalid, 1 valid but its
    smallest object-grid value lies within ``obj_eps[s]`` of the threshold, 0 valid for certain."""
    inv_o = 1.0 / obj_h
    inv_b = 1.0 / blk_h
    near = 0
    n = nsamp[s]
    ax, ay, az = a[c, s, 0], a[c, s, 1], a[c, s, 2]
    dx, dy, dz = b[c, s, 0] - ax, b[c, s, 1] - ay, b[c, s, 2] - az
    to = obj_thr[s]
    tb = blk_thr[s]
    tp = palm_thr[s]
    # conservative skips at the axis midpoint: the palm's plane bound is 1-Lipschitz and a
    # trilinear grid of a distance field is sqrt(3)-Lipschitz (plus one spacing for sign
    # errors on shell nodes), so if the midpoint clears the threshold by that much, every
    # sample does
    hl = 0.5 * lengths[s]
    mx, my, mz = ax + 0.5 * dx, ay + 0.5 * dy, az + 0.5 * dz
    if tp > -np.inf:
        if _convex_point(palm_planes, palm_tris, mx, my, mz, tp + hl) - hl >= tp:
            tp = -np.inf
    if to > -np.inf or tb > -np.inf:
        qx = T[0, 0] * mx + T[0, 1] * my + T[0, 2] * mz + T[0, 3]
        qy = T[1, 0] * mx + T[1, 1] * my + T[1, 2] * mz + T[1, 3]
        qz = T[2, 0] * mx + T[2, 1] * my + T[2, 2] * mz + T[2, 3]
        if to > -np.inf:
            if (
                _trilinear(obj_values, obj_origin[0], obj_origin[1], obj_origin[2], inv_o, obj_band, qx, qy, qz)
                - SQRT3 * hl
                - obj_h
                >= to
            ):
                to = -np.inf
        if tb > -np.inf:
            if (
                _trilinear(blk_values, blk_origin[0], blk_origin[1], blk_origin[2], inv_b, blk_band, qx, qy, qz)
                - SQRT3 * hl
                - blk_h
                >= tb
            ):
                tb = -np.inf
    if to == -np.inf and tb == -np.inf and tp == -np.inf:
        return 0
    # dense samples (sample-major: one hand -> object mapping per sample); each test keeps
    # its smallest value and the values on either side of it for the refinement below
    INF = np.inf
    bp = bo = bb = INF  # best
    ap = ao = ab_ = 0  # argmin
    pp = po = pb = INF  # previous sample's value
    lp = lo = lb = INF  # value before the best
    rp = ro = rb = INF  # value after the best
    for k in range(n):
        u = k / (n - 1) if n > 1 else 0.0
        px, py, pz = ax + u * dx, ay + u * dy, az + u * dz
        if tp > -INF:
            v = _convex_point(palm_planes, palm_tris, px, py, pz, tp + REFINE_MARGIN)
            if v < tp:
                return -1
            if k == ap + 1:
                rp = v
            if v < bp:
                bp, ap, lp, rp = v, k, pp, INF
            pp = v
        if to > -INF or tb > -INF:
            qx = T[0, 0] * px + T[0, 1] * py + T[0, 2] * pz + T[0, 3]
            qy = T[1, 0] * px + T[1, 1] * py + T[1, 2] * pz + T[1, 3]
            qz = T[2, 0] * px + T[2, 1] * py + T[2, 2] * pz + T[2, 3]
            if to > -INF:
                v = _trilinear(obj_values, obj_origin[0], obj_origin[1], obj_origin[2], inv_o, obj_band, qx, qy, qz)
                if v < to:
                    return -1
                if k == ao + 1:
                    ro = v
                if v < bo:
                    bo, ao, lo, ro = v, k, po, INF
                po = v
            if tb > -INF:
                v = _trilinear(blk_values, blk_origin[0], blk_origin[1], blk_origin[2], inv_b, blk_band, qx, qy, qz)
                if v < tb:
                    return -1
                if k == ab_ + 1:
                    rb = v
                if v < bb:
                    bb, ab_, lb, rb = v, k, pb, INF
                pb = v
    # near-contact refinement: the minimum along the axis can fall between two samples (by
    # about spacing²/8R for a surface of curvature radius R); one more probe at the vertex of
    # the parabola through the smallest sample and its neighbours (half a step in at an end)
    if n > 1:
        for w in range(3):
            thr = tp if w == 0 else (to if w == 1 else tb)
            if thr == -INF:
                continue
            best = bp if w == 0 else (bo if w == 1 else bb)
            if best >= thr + (max(REFINE_MARGIN, obj_eps[s]) if w == 1 else REFINE_MARGIN):
                continue
            arg = ap if w == 0 else (ao if w == 1 else ab_)
            left = lp if w == 0 else (lo if w == 1 else lb)
            right = rp if w == 0 else (ro if w == 1 else rb)
            if arg == 0:
                uk = 0.5
            elif arg == n - 1:
                uk = n - 1.5
            else:
                curv = left - 2.0 * best + right
                uk = arg + (min(max(0.5 * (left - right) / curv, -0.5), 0.5) if curv > 0.0 else 0.0)
            v = _sample_value(
                w, uk / (n - 1), ax, ay, az, dx, dy, dz, T, thr, palm_planes, palm_tris,
                obj_values, obj_origin, inv_o, obj_band, blk_values, blk_origin, inv_b, blk_band,
            )  # fmt: skip
            if v < thr:
                return -1
            if w == 1 and min(best, v) < thr + obj_eps[s]:
                near = 1  # trilinear interpolation may overestimate the distance this much
    elif to > -INF and bo < to + obj_eps[s]:
        near = 1
    return near


@kernel(inline=True)
def _config_ok(
    a,
    b,
    c,
    nsamp,
    lengths,
    cap_hl,
    T,
    obj_values,
    obj_origin,
    obj_h,
    obj_band,
    obj_thr,
    blk_values,
    blk_origin,
    blk_h,
    blk_band,
    blk_thr,
    palm_planes,
    palm_tris,
    palm_thr,
    cap_a,
    cap_b,
    cap_thr,
    self_i,
    self_j,
    self_thr,
    obj_eps,
):
    """-1 when configuration ``c`` is invalid, else a bit mask of the segments whose smallest
    object-grid value lies within ``obj_eps[s]`` of the threshold (0: valid for certain).

    The per-configuration kernel: own pairs, then every segment against the frozen capsules,
    then every segment's grid and palm tests, stopping at the first failure."""
    S = nsamp.shape[0]
    if not _self_ok(a, b, c, self_i, self_j, self_thr):
        return -1
    for s in range(S):
        if not _caps_ok(a, b, c, s, lengths, cap_hl, cap_a, cap_b, cap_thr):
            return -1
    near = 0
    for s in range(S):
        st = _sampled_state(
            a,
            b,
            c,
            s,
            nsamp,
            lengths,
            T,
            obj_values,
            obj_origin,
            obj_h,
            obj_band,
            obj_thr,
            blk_values,
            blk_origin,
            blk_h,
            blk_band,
            blk_thr,
            palm_planes,
            palm_tris,
            palm_thr,
            obj_eps,
        )
        if st < 0:
            return -1
        near |= st << s
    return near


@kernel()
def check_configurations(
    a,
    b,
    nsamp,
    T,
    obj_values,
    obj_origin,
    obj_h,
    obj_band,
    obj_thr,
    blk_values,
    blk_origin,
    blk_h,
    blk_band,
    blk_thr,
    palm_planes,
    palm_tris,
    palm_thr,
    cap_a,
    cap_b,
    cap_thr,
    self_i,
    self_j,
    self_thr,
):
    """Validity of N configurations.

    Parameters
    ----------
    a, b : (N, S, 3) float64
        Capsule axis end points per configuration, hand frame, metres.
    nsamp : (S,) int64
        Samples per axis for the grid and palm tests (>= 2).
    T : (4, 4) float64
        Hand frame → object frame.
    obj_values, obj_origin, obj_h, obj_band
        Object SDF grid (see :class:`solvers.sdf.SDFGrid`), object frame.
    obj_thr : (S,) float64
        Minimum allowed signed distance per capsule (``-inf``: no test).
    blk_values, blk_origin, blk_h, blk_band, blk_thr
        Obstruct-blocker SDF grid, object frame, and thresholds.
    palm_planes : (m, 4), palm_tris : (t, 3, 3)
        Palm polytope, hand frame. palm_thr : (S,) thresholds.
    cap_a, cap_b : (O, 3) float64
        Frozen capsule axes (hand frame). cap_thr : (S, O) minimum axis distances.
    self_i, self_j : (P,) int64, self_thr : (P,) float64
        Own segment pairs and their minimum axis distances.

    Returns
    -------
    (N,) bool
    """
    N = a.shape[0]
    out = np.empty(N, dtype=np.bool_)
    S = nsamp.shape[0]
    lengths = np.empty(S)
    if N > 0:
        for s in range(S):
            lengths[s] = math.sqrt(
                (b[0, s, 0] - a[0, s, 0]) ** 2 + (b[0, s, 1] - a[0, s, 1]) ** 2 + (b[0, s, 2] - a[0, s, 2]) ** 2
            )
    _rows_ok(
        a, b, nsamp, lengths, _half_lengths(cap_a, cap_b), T, obj_values, obj_origin, obj_h, obj_band, obj_thr,
        blk_values, blk_origin, blk_h, blk_band, blk_thr, palm_planes, palm_tris, palm_thr,
        cap_a, cap_b, cap_thr, self_i, self_j, self_thr, np.zeros(S), out,
    )  # fmt: skip
    return out


@kernel(refcount=False)
def _rows_ok(
    a, b, nsamp, lengths, cap_hl, T, obj_values, obj_origin, obj_h, obj_band, obj_thr,
    blk_values, blk_origin, blk_h, blk_band, blk_thr, palm_planes, palm_tris, palm_thr,
    cap_a, cap_b, cap_thr, self_i, self_j, self_thr, no_eps, out,
):  # fmt: skip
    """The loop of :func:`check_configurations` without reference counting (``out`` (N,) bool)."""
    for c in range(a.shape[0]):
        out[c] = (
            _config_ok(
                a,
                b,
                c,
                nsamp,
                lengths,
                cap_hl,
                T,
                obj_values,
                obj_origin,
                obj_h,
                obj_band,
                obj_thr,
                blk_values,
                blk_origin,
                blk_h,
                blk_band,
                blk_thr,
                palm_planes,
                palm_tris,
                palm_thr,
                cap_a,
                cap_b,
                cap_thr,
                self_i,
                self_j,
                self_thr,
                no_eps,
            )  # fmt: skip
            >= 0
        )


@kernel()
def check_chain_configurations(
    q,
    p0,
    B,
    s,
    eff_len,
    thumb,
    pron,
    nsamp,
    T,
    obj_values,
    obj_origin,
    obj_h,
    obj_band,
    obj_thr,
    blk_values,
    blk_origin,
    blk_h,
    blk_band,
    blk_thr,
    palm_planes,
    palm_tris,
    palm_thr,
    cap_a,
    cap_b,
    cap_thr,
    self_i,
    self_j,
    self_thr,
    obj_eps,
):
    """:func:`check_configurations` for the capsules of one finger chain at joint angles q (N, k).

    The FK of :func:`chain_axes` runs per configuration inside the loop (no (N, S, 3) arrays).

    Returns
    -------
    (N,) int64: -1 invalid; otherwise a bit mask of the segments (bit ``s``) whose smallest
    object-grid value is within ``obj_eps[s]`` (S,) of the threshold, so that the caller can
    settle them exactly (0: valid for certain).
    """
    N = q.shape[0]
    S = nsamp.shape[0]
    out = np.empty(N, dtype=np.int64)
    a = np.empty((1, S, 3))
    b = np.empty((1, S, 3))
    y = np.empty((1, 3))
    lengths = np.empty(S)
    for k in range(S):
        lengths[k] = eff_len[k]
    _chain_rows(
        q, p0, B, s, eff_len, thumb, pron, nsamp, T, obj_values, obj_origin, obj_h, obj_band, obj_thr,
        blk_values, blk_origin, blk_h, blk_band, blk_thr, palm_planes, palm_tris, palm_thr,
        cap_a, cap_b, cap_thr, self_i, self_j, self_thr, obj_eps, lengths, _half_lengths(cap_a, cap_b), a, b, y, out,
    )  # fmt: skip
    return out


@kernel(refcount=False)
def _chain_rows(
    q, p0, B, s, eff_len, thumb, pron, nsamp, T, obj_values, obj_origin, obj_h, obj_band, obj_thr,
    blk_values, blk_origin, blk_h, blk_band, blk_thr, palm_planes, palm_tris, palm_thr,
    cap_a, cap_b, cap_thr, self_i, self_j, self_thr, obj_eps, lengths, cap_hl, a, b, y, out,
):  # fmt: skip
    """The loop of :func:`check_chain_configurations` without reference counting (scratch
    ``a``, ``b`` (1, S, 3), ``y`` (1, 3); ``out`` (N,) the states)."""
    S = nsamp.shape[0]
    for c in range(q.shape[0]):
        _chain_one(q, c, p0, B, s, eff_len, thumb, pron, S, a, b, y, 0)
        out[c] = _config_ok(
            a, b, 0, nsamp, lengths, cap_hl, T, obj_values, obj_origin, obj_h, obj_band, obj_thr,
            blk_values, blk_origin, blk_h, blk_band, blk_thr, palm_planes, palm_tris, palm_thr,
            cap_a, cap_b, cap_thr, self_i, self_j, self_thr, obj_eps,
        )  # fmt: skip


# ------------------------------------------------------------------ prefix kernel
# A segment's pose depends only on the joints before it (a finger's proximal phalanx on the
# MCP's two angles, the middle on three, the distal on all four; the thumb's metacarpal on the
# CMC's two, its proximal phalanx on four, its distal on all five). The prefix kernel tests every
# segment but the last once per distinct prefix of the lattice and keeps the answer, the segment's
# end point and its frame in flat per-level tables; the last segment, the own-pair tests (they
# need the whole configuration) and the look-ups run per configuration. Every value is computed
# by the same functions from the same numbers as in the per-configuration kernel, so the states
# are the same bit for bit.

#: prefix state: not yet tested / queued for testing in the current batch
PREFIX_UNKNOWN = -2
PREFIX_QUEUED = -3


@kernel(inline=True)
def _level_key(k, c, lvl, lower, depth, strides, offset):
    key = offset[lvl]
    for i in range(depth[lvl]):
        key += (k[c, i] - lower[i]) * strides[lvl, i]
    return key


@kernel("(i8[::1], i8[::1])(ri8[:,::1], i8, ri8[::1], ri8[::1], ri8[:,::1], ri8[::1], i1[::1])")
def prefix_todo(k, lvl, lower, depth, strides, offset, state):
    """Configurations (rows of ``k``) whose level-``lvl`` prefix is still untested and whose
    earlier levels passed, one row per distinct prefix; their states are set to
    :data:`PREFIX_QUEUED`. Returns ``(rows, keys)``, int64 each."""
    n_cfg = k.shape[0]
    rows = np.empty(n_cfg, dtype=np.int64)
    keys = np.empty(n_cfg, dtype=np.int64)
    n = 0
    for c in range(n_cfg):
        ok = True
        for m in range(lvl):
            if state[_level_key(k, c, m, lower, depth, strides, offset)] != 0:
                ok = False
                break
        if not ok:
            continue
        key = _level_key(k, c, lvl, lower, depth, strides, offset)
        if state[key] == PREFIX_UNKNOWN:
            state[key] = PREFIX_QUEUED
            rows[n] = c
            keys[n] = key
            n += 1
    return rows[:n], keys[:n]


@kernel(inline=True)
def _parent_frame(q, k, c, lvl, lower, depth, strides, offset, p0, B, thumb, pron, end, frame):
    """Joint position and frame (12-tuple) before segment ``lvl`` of configuration ``c``."""
    if lvl == 0:
        return _base_frame(q, c, p0, B, thumb, pron)
    pk = _level_key(k, c, lvl - 1, lower, depth, strides, offset)
    return (
        end[pk, 0],
        end[pk, 1],
        end[pk, 2],
        frame[pk, 0],
        frame[pk, 1],
        frame[pk, 2],
        frame[pk, 3],
        frame[pk, 4],
        frame[pk, 5],
        frame[pk, 6],
        frame[pk, 7],
        frame[pk, 8],
    )


@kernel(inline=True)
def _next_segment(q, k, c, lvl, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, end, frame, a, b):
    """Segment ``lvl`` of configuration ``c`` from the tabled frame before it (the FK step of
    :func:`_chain_one`): its axis into ``a[0, lvl], b[0, lvl]``; returns its frame (9-tuple)."""
    px, py, pz, r00, r01, r02, r10, r11, r12, r20, r21, r22 = _parent_frame(
        q, k, c, lvl, lower, depth, strides, offset, p0, B, thumb, pron, end, frame
    )
    ab, fl, psi = _joint_angles(q, c, lvl, s, thumb, pron)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _joint_frame(r00, r01, r02, r10, r11, r12, r20, r21, r22, ab, fl, psi)
    L = eff_len[lvl]
    a[0, lvl, 0], a[0, lvl, 1], a[0, lvl, 2] = px, py, pz
    b[0, lvl, 0], b[0, lvl, 1], b[0, lvl, 2] = px + L * r02, py + L * r12, pz + L * r22
    return r00, r01, r02, r10, r11, r12, r20, r21, r22


def _prefix_level(
    q, k, rows, keys, lvl, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, nsamp, T,
    obj_values, obj_origin, obj_h, obj_band, obj_thr, blk_values, blk_origin, blk_h, blk_band, blk_thr,
    palm_planes, palm_tris, palm_thr, cap_a, cap_b, cap_thr, obj_eps, state, end, frame,
):  # fmt: skip
    """Test segment ``lvl`` once for each queued prefix ``keys`` (represented by configuration
    ``rows``): writes its state (-1 invalid, 1 near the object's threshold, 0 valid), end point
    and frame into ``state``, ``end`` (P, 3) and ``frame`` (P, 9)."""
    S = nsamp.shape[0]
    a = np.empty((1, S, 3))
    b = np.empty((1, S, 3))
    _level_rows(
        q, k, rows, keys, lvl, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, nsamp, T,
        obj_values, obj_origin, obj_h, obj_band, obj_thr, blk_values, blk_origin, blk_h, blk_band, blk_thr,
        palm_planes, palm_tris, palm_thr, cap_a, cap_b, cap_thr, obj_eps, state, end, frame,
        _half_lengths(cap_a, cap_b), a, b,
    )  # fmt: skip


@kernel(refcount=False)
def _level_rows(
    q, k, rows, keys, lvl, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, nsamp, T,
    obj_values, obj_origin, obj_h, obj_band, obj_thr, blk_values, blk_origin, blk_h, blk_band, blk_thr,
    palm_planes, palm_tris, palm_thr, cap_a, cap_b, cap_thr, obj_eps, state, end, frame, cap_hl, a, b,
):  # fmt: skip
    """The loop of :func:`_prefix_level` without reference counting (its helpers are inlined;
    ``a``, ``b`` (1, S, 3) scratch)."""
    for i in range(rows.shape[0]):
        c = rows[i]
        key = keys[i]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _next_segment(
            q, k, c, lvl, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, end, frame, a, b
        )
        end[key, 0], end[key, 1], end[key, 2] = b[0, lvl, 0], b[0, lvl, 1], b[0, lvl, 2]
        frame[key, 0], frame[key, 1], frame[key, 2] = r00, r01, r02
        frame[key, 3], frame[key, 4], frame[key, 5] = r10, r11, r12
        frame[key, 6], frame[key, 7], frame[key, 8] = r20, r21, r22
        if not _caps_ok(a, b, 0, lvl, eff_len, cap_hl, cap_a, cap_b, cap_thr):
            state[key] = -1
            continue
        state[key] = _sampled_state(
            a, b, 0, lvl, nsamp, eff_len, T, obj_values, obj_origin, obj_h, obj_band, obj_thr,
            blk_values, blk_origin, blk_h, blk_band, blk_thr, palm_planes, palm_tris, palm_thr, obj_eps,
        )  # fmt: skip


def _prefix_last(
    q, k, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, nsamp, T,
    obj_values, obj_origin, obj_h, obj_band, obj_thr, blk_values, blk_origin, blk_h, blk_band, blk_thr,
    palm_planes, palm_tris, palm_thr, cap_a, cap_b, cap_thr, self_i, self_j, self_thr, obj_eps, state, end, frame,
):  # fmt: skip
    """States (N,) int64 of configurations ``q`` (lattice nodes ``k``) from the settled prefix
    tables: -1 invalid; otherwise ``1 << (S-1)`` when the last segment is near the object's
    threshold (to be settled exactly), else 0. Every earlier level must be in the tables
    (:func:`prefix_todo` / :func:`prefix_level`)."""
    S = nsamp.shape[0]
    out = np.empty(q.shape[0], dtype=np.int64)
    a = np.empty((1, S, 3))
    b = np.empty((1, S, 3))
    _last_rows(
        q, k, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, nsamp, T,
        obj_values, obj_origin, obj_h, obj_band, obj_thr, blk_values, blk_origin, blk_h, blk_band, blk_thr,
        palm_planes, palm_tris, palm_thr, cap_a, cap_b, cap_thr, self_i, self_j, self_thr, obj_eps, state, end, frame,
        _half_lengths(cap_a, cap_b), a, b, out,
    )  # fmt: skip
    return out


@kernel(refcount=False)
def _last_rows(
    q, k, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, nsamp, T,
    obj_values, obj_origin, obj_h, obj_band, obj_thr, blk_values, blk_origin, blk_h, blk_band, blk_thr,
    palm_planes, palm_tris, palm_thr, cap_a, cap_b, cap_thr, self_i, self_j, self_thr, obj_eps, state, end, frame,
    cap_hl, a, b, out,
):  # fmt: skip
    """The loop of :func:`_prefix_last` without reference counting (its helpers are inlined;
    ``a``, ``b`` (1, S, 3) scratch, ``out`` (N,) the states)."""
    last = nsamp.shape[0] - 1
    for c in range(q.shape[0]):
        ok = True
        base = _base_frame(q, c, p0, B, thumb, pron)
        px, py, pz = base[0], base[1], base[2]
        for m in range(last):
            key = _level_key(k, c, m, lower, depth, strides, offset)
            if state[key] != 0:
                ok = False
                break
            a[0, m, 0], a[0, m, 1], a[0, m, 2] = px, py, pz
            px, py, pz = end[key, 0], end[key, 1], end[key, 2]
            b[0, m, 0], b[0, m, 1], b[0, m, 2] = px, py, pz
        if not ok:
            out[c] = -1
            continue
        _next_segment(q, k, c, last, lower, depth, strides, offset, p0, B, s, eff_len, thumb, pron, end, frame, a, b)
        if not _self_ok(a, b, 0, self_i, self_j, self_thr) or not _caps_ok(
            a, b, 0, last, eff_len, cap_hl, cap_a, cap_b, cap_thr
        ):
            out[c] = -1
            continue
        st = _sampled_state(
            a, b, 0, last, nsamp, eff_len, T, obj_values, obj_origin, obj_h, obj_band, obj_thr,
            blk_values, blk_origin, blk_h, blk_band, blk_thr, palm_planes, palm_tris, palm_thr, obj_eps,
        )  # fmt: skip
        out[c] = -1 if st < 0 else st << last


# The serial kernels are compiled ahead of time (solvers/kernels.py) and release the GIL; the
# ``_parallel`` functions cut a large call into row ranges on threads (solvers/parallel.py).
_GRIDS = "rf8[:,:,::1], rf8[::1], f8, f8, rf8[::1]"  # values, origin, spacing, band, thresholds
_LAYOUT = "ri8[::1], ri8[::1], ri8[:,::1], ri8[::1]"  # lower, depth, strides, offset
_CHAIN = "rf8[::1], rf8[:,::1], f8, rf8[::1], b1, rf8[::1]"  # p0, B, s, eff_len, thumb, pron
_SCENE = (
    f"ri8[::1], rf8[:,::1], {_GRIDS}, {_GRIDS}, rf8[:,::1], rf8[:,:,::1], rf8[::1], rf8[:,::1], rf8[:,::1], rf8[:,::1]"
)
_TABLES = "rf8[::1], i1[::1], f8[:,::1], f8[:,::1]"  # obj_eps, state, end, frame
prefix_level = kernel(
    f"void(rf8[:,::1], ri8[:,::1], ri8[::1], ri8[::1], i8, {_LAYOUT}, {_CHAIN}, {_SCENE}, {_TABLES})",
    name="prefix_level",
)(_prefix_level)
prefix_last = kernel(
    f"i8[::1](rf8[:,::1], ri8[:,::1], {_LAYOUT}, {_CHAIN}, {_SCENE}, ri8[::1], ri8[::1], rf8[::1], {_TABLES})",
    name="prefix_last",
)(_prefix_last)


def prefix_level_parallel(q, k, rows, keys, lvl, *rest) -> None:
    """:func:`prefix_level` over the queued prefixes cut into ranges on threads (each prefix
    writes only its own table rows, so the tables are the same bit for bit)."""
    split_rows(len(rows), lambda lo, hi: prefix_level(q, k, rows[lo:hi], keys[lo:hi], lvl, *rest))


def prefix_last_parallel(q, k, *rest) -> np.ndarray:
    """:func:`prefix_last` over the configurations cut into ranges on threads (same states bit for bit)."""
    parts = split_rows(len(q), lambda lo, hi: prefix_last(q[lo:hi], k[lo:hi], *rest))
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


#: below this many rows a batch runs in one call (handing work to a thread costs tens of µs)
PARALLEL_MIN_BATCH = 4_096


def use_parallel(n: int) -> bool:
    """Whether a batch of ``n`` rows is cut into ranges on threads: at least
    :data:`PARALLEL_MIN_BATCH` rows and more than one thread allowed (:func:`solvers.parallel.threads`)."""
    return n >= PARALLEL_MIN_BATCH and threads() > 1
