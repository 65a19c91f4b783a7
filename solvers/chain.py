"""Forward kinematics of one finger chain for many configurations (numba kernels, see solvers/kernels.py).

A finger's joints turn its capsules in order: the base joint (position ``p0``, rest orientation
``B``) then one frame per segment, ``R_j = R_{j-1} · Ry(abduction) · Rx(flexion) · Rz(axial)``, and
segment ``j`` runs from joint ``j`` along ``R_j·ẑ`` for its length. The thumb's CMC pronation and
the palm arch of the ring and little fingers enter through ``pron`` (:func:`_base_frame`). The
capsule validity kernels (solvers/fastcheck.py) call these per configuration.
"""

from __future__ import annotations

import math

import numpy as np

from solvers.kernels import kernel

__all__ = ["chain_axes", "chain_tips"]


@kernel(inline=True)
def _joint_angles(q, c, jn, s, thumb, pron):
    """(abduction, flexion, axial rotation) of joint ``jn`` of configuration ``q[c]``, radians."""
    if jn == 0:
        psi = -s * (pron[0] + pron[1] * q[c, 0] + pron[2] * q[c, 1]) if thumb else 0.0
        return s * q[c, 1], q[c, 0], psi
    if jn == 1:
        return (s * q[c, 3] if thumb else 0.0), q[c, 2], 0.0
    return 0.0, (q[c, 4] if thumb else q[c, 3]), 0.0


@kernel(inline=True)
def _joint_frame(r00, r01, r02, r10, r11, r12, r20, r21, r22, ab, fl, psi):
    """``R · Ry(ab) · Rx(fl) · Rz(psi)`` (a zero ``ab`` or ``psi`` skips that factor)."""
    if ab != 0.0:  # R = R · Ry(ab): columns x, z
        ca, sa = math.cos(ab), math.sin(ab)
        r00, r02 = ca * r00 - sa * r02, sa * r00 + ca * r02
        r10, r12 = ca * r10 - sa * r12, sa * r10 + ca * r12
        r20, r22 = ca * r20 - sa * r22, sa * r20 + ca * r22
    cf, sf = math.cos(fl), math.sin(fl)  # R = R · Rx(fl): columns y, z
    r01, r02 = cf * r01 + sf * r02, -sf * r01 + cf * r02
    r11, r12 = cf * r11 + sf * r12, -sf * r11 + cf * r12
    r21, r22 = cf * r21 + sf * r22, -sf * r21 + cf * r22
    if psi != 0.0:  # R = R · Rz(psi): columns x, y (the thumb CMC's axial rotation)
        cp, sp = math.cos(psi), math.sin(psi)
        r00, r01 = cp * r00 + sp * r01, -sp * r00 + cp * r01
        r10, r11 = cp * r10 + sp * r11, -sp * r10 + cp * r11
        r20, r21 = cp * r20 + sp * r21, -sp * r20 + cp * r21
    return r00, r01, r02, r10, r11, r12, r20, r21, r22


@kernel(inline=True)
def _base_frame(q, c, p0, B, thumb, pron):
    """Base joint position and rest frame (12-tuple) of configuration ``q[c]``.

    A finger with a palm arch (``pron`` of length 12: ``pron[3:6]`` the CMC point,
    ``pron[6]`` the CMC flexion and ``pron[7]`` the signed axial rotation at 90° of MCP
    flexion, ``pron[8:11]`` the metacarpal's unit axis, ``pron[11]`` the MCP flexion where the
    arch starts) turns its metacarpal about the CMC by ``Rc = Rx(f·pron[6]) · Rot(axis,
    f·pron[7])``, ``f = (clip(flex0, pron[11], 90°) − pron[11]) / (90° − pron[11])``:
    ``p0' = C + Rc·(p0 − C)``, ``B' = Rc·B``. Otherwise ``p0``, ``B`` unchanged.
    """
    if thumb or pron.shape[0] < 12 or (pron[6] == 0.0 and pron[7] == 0.0):
        return (p0[0], p0[1], p0[2], B[0, 0], B[0, 1], B[0, 2], B[1, 0], B[1, 1], B[1, 2], B[2, 0], B[2, 1], B[2, 2])
    f0 = pron[11]
    f = q[c, 0]
    if f < f0:
        f = f0
    if f > 0.5 * math.pi:
        f = 0.5 * math.pi
    f = (f - f0) / (0.5 * math.pi - f0)
    al, be = f * pron[6], f * pron[7]
    ux, uy, uz = pron[8], pron[9], pron[10]
    cb, sb = math.cos(be), math.sin(be)
    t = 1.0 - cb
    # Rodrigues: rotation by be about (ux, uy, uz)
    a00, a01, a02 = cb + ux * ux * t, ux * uy * t - uz * sb, ux * uz * t + uy * sb
    a10, a11, a12 = uy * ux * t + uz * sb, cb + uy * uy * t, uy * uz * t - ux * sb
    a20, a21, a22 = uz * ux * t - uy * sb, uz * uy * t + ux * sb, cb + uz * uz * t
    ca, sa = math.cos(al), math.sin(al)  # Rc = Rx(al) · A
    m00, m01, m02 = a00, a01, a02
    m10, m11, m12 = ca * a10 - sa * a20, ca * a11 - sa * a21, ca * a12 - sa * a22
    m20, m21, m22 = sa * a10 + ca * a20, sa * a11 + ca * a21, sa * a12 + ca * a22
    dx, dy, dz = p0[0] - pron[3], p0[1] - pron[4], p0[2] - pron[5]
    px = pron[3] + m00 * dx + m01 * dy + m02 * dz
    py = pron[4] + m10 * dx + m11 * dy + m12 * dz
    pz = pron[5] + m20 * dx + m21 * dy + m22 * dz
    return (
        px,
        py,
        pz,
        m00 * B[0, 0] + m01 * B[1, 0] + m02 * B[2, 0],
        m00 * B[0, 1] + m01 * B[1, 1] + m02 * B[2, 1],
        m00 * B[0, 2] + m01 * B[1, 2] + m02 * B[2, 2],
        m10 * B[0, 0] + m11 * B[1, 0] + m12 * B[2, 0],
        m10 * B[0, 1] + m11 * B[1, 1] + m12 * B[2, 1],
        m10 * B[0, 2] + m11 * B[1, 2] + m12 * B[2, 2],
        m20 * B[0, 0] + m21 * B[1, 0] + m22 * B[2, 0],
        m20 * B[0, 1] + m21 * B[1, 1] + m22 * B[2, 1],
        m20 * B[0, 2] + m21 * B[1, 2] + m22 * B[2, 2],
    )


@kernel(inline=True)
def _chain_one(q, c, p0, B, s, eff_len, thumb, pron, n_present, a, b, y_last, o):
    """FK of configuration ``q[c]`` written into ``a[o], b[o]`` (n_present, 3) and ``y_last[o]``."""
    px, py, pz, r00, r01, r02, r10, r11, r12, r20, r21, r22 = _base_frame(q, c, p0, B, thumb, pron)
    for jn in range(n_present):
        ab, fl, psi = _joint_angles(q, c, jn, s, thumb, pron)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _joint_frame(
            r00, r01, r02, r10, r11, r12, r20, r21, r22, ab, fl, psi
        )
        L = eff_len[jn]
        a[o, jn, 0], a[o, jn, 1], a[o, jn, 2] = px, py, pz
        px, py, pz = px + L * r02, py + L * r12, pz + L * r22
        b[o, jn, 0], b[o, jn, 1], b[o, jn, 2] = px, py, pz
        if jn == n_present - 1:
            y_last[o, 0], y_last[o, 1], y_last[o, 2] = r01, r11, r21


@kernel("(f8[:,:,::1], f8[:,:,::1], f8[:,::1])(rf8[:,::1], rf8[::1], rf8[:,::1], f8, rf8[::1], b1, rf8[::1], i8)")
def chain_axes(q, p0, B, s, eff_len, thumb, pron, n_present):
    """Capsule axes of one finger chain for N configurations (the hand's FK formula).

    ``R0 = B·Ry(s·abd0)·Rx(flex0)·[Rz(−s·ψ)]``, ``R1 = R0·[Ry(s·abd1)]·Rx(flex1)`` (the brackets
    for the thumb only; ``ψ = pron[0] + pron[1]·flex0 + pron[2]·abd0``, the CMC's axial
    rotation: rest offset plus the coupling to flexion and abduction),
    ``R2 = R1·Rx(flex2)``; joint ``j+1`` = joint ``j`` + ``R_j·(0, 0, L_j)``.
    Capsule ``j`` runs from joint ``j`` to joint ``j`` + ``eff_len[j]·R_j·ẑ``.

    Parameters
    ----------
    q : (N, k) float64, radians
        Finger DOFs (thumb: flex0, abd0, flex1, abd1, flex2; fingers: flex0, abd0, flex1, flex2).
    p0 : (3,) float64, base joint, metres
    B : (3, 3) float64, rest orientation
    s : float, abduction sign
    eff_len : (3,) float64
        Axis length of each capsule (segment length; for the last present segment its length
        minus its radius, so the capsule ends at the fingertip).
    thumb : bool
    pron : (3,) or (12,) float64
        Thumb CMC pronation ``(ψ0, k_f, k_a)`` (ignored for the fingers); for a finger with a
        palm arch (ring, little) 12 entries, the arch in ``pron[3:12]`` (:func:`_base_frame`).
    n_present : int
        Number of present segments (capsules returned).

    Returns
    -------
    a, b : (N, n_present, 3) float64, hand frame, metres
    y_last : (N, 3) float64
        The y axis (dorsal) of the last present segment's frame (for the pad / nail points).
    """
    N = q.shape[0]
    a = np.empty((N, n_present, 3))
    b = np.empty((N, n_present, 3))
    y_last = np.empty((N, 3))
    _axes_rows(q, p0, B, s, eff_len, thumb, pron, n_present, a, b, y_last)
    return a, b, y_last


@kernel(refcount=False)
def _axes_rows(q, p0, B, s, eff_len, thumb, pron, n_present, a, b, y_last):
    """The loop of :func:`chain_axes` without reference counting (its FK inlined)."""
    for c in range(q.shape[0]):
        _chain_one(q, c, p0, B, s, eff_len, thumb, pron, n_present, a, b, y_last, c)


@kernel("(f8[:,::1], f8[:,::1])(rf8[:,::1], rf8[::1], rf8[:,::1], f8, rf8[::1], b1, rf8[::1], i8)")
def chain_tips(q, p0, B, s, eff_len, thumb, pron, n_present):
    """Fingertip centre (end of the last capsule) and the last frame's y axis, (N, 3) each.

    Same FK as :func:`chain_axes` without the per-capsule arrays (for the GraV points).
    """
    N = q.shape[0]
    a = np.empty((1, n_present, 3))
    b = np.empty((1, n_present, 3))
    y1 = np.empty((1, 3))
    centre = np.empty((N, 3))
    y = np.empty((N, 3))
    _tips_rows(q, p0, B, s, eff_len, thumb, pron, n_present, a, b, y1, centre, y)
    return centre, y


@kernel(refcount=False)
def _tips_rows(q, p0, B, s, eff_len, thumb, pron, n_present, a, b, y1, centre, y):
    """The loop of :func:`chain_tips` without reference counting (scratch ``a``, ``b``, ``y1``)."""
    last = n_present - 1
    for c in range(q.shape[0]):
        _chain_one(q, c, p0, B, s, eff_len, thumb, pron, n_present, a, b, y1, 0)
        centre[c, 0], centre[c, 1], centre[c, 2] = b[0, last, 0], b[0, last, 1], b[0, last, 2]
        y[c, 0], y[c, 1], y[c, 2] = y1[0, 0], y1[0, 1], y1[0, 2]
