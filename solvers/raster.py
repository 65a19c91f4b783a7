"""Scanline triangle rasterisation with a z-buffer (numba), for the software renderer.

:func:`nearest_fragments` is the inner loop of ``grav_design.viz.raster.Canvas.draw_mesh``:
for every triangle, every pixel row whose centre lies in its y range, every pixel centre of
the row's span inside the triangle, the depth key from the triangle's screen-space plane, and
per pixel the nearest fragment. It performs, fragment by fragment, the same floating-point
operations in the same order as the vectorised numpy expansion it replaces
(``Canvas._triangle_fragments`` followed by ``Canvas._nearest``, kept there as the reference),
so both give the same picture bit for bit (tests/test_viz_raster_kernel.py); it needs no
fragment arrays, which is what made the numpy path slow on the auto camera's 22 small views.
"""

from __future__ import annotations

import math

import numpy as np

from solvers.kernels import kernel

__all__ = ["nearest_fragments"]


#: (key, owner) from (xy, key, depth, faces, perspective, cx0, cy0, cx1, cy1, width, npix)
SIGNATURE = "(f8[::1], i8[::1])(rf8[:,::1], rf8[::1], rf8[::1], ri8[:,::1], b1, i8, i8, i8, i8, i8, i8)"


@kernel(SIGNATURE)
def nearest_fragments(xy, key, depth, faces, perspective, cx0, cy0, cx1, cy1, width, npix):
    """Per pixel the smallest depth key of any triangle covering its centre, and that triangle.

    A triangle is drawn when its corners are finite (and in front of the eye, ``depth >
    1e-6``, under ``perspective``), its screen box meets the viewport and its screen area is
    not degenerate (``|area| > 1e-9`` px²). Its key at pixel centre (x, y) comes from the
    plane through its corners' keys, clamped to their range; rows and columns are those whose
    centres lie inside it, within the viewport.

    Parameters
    ----------
    xy : (n, 2) float64
        Screen positions (column, row) of the vertices, pixels.
    key, depth : (n,) float64
        Depth key (smaller is nearer) and distance along the view direction of the vertices.
    faces : (m, 3) int64
    perspective : bool
    cx0, cy0, cx1, cy1 : int
        Viewport: ``cx0 <= column < cx1``, ``cy0 <= row < cy1``.
    width, npix : int
        Image width and number of pixels (rows x width).

    Returns
    -------
    key : (npix,) float64
        ``inf`` where no triangle covers the pixel centre.
    owner : (npix,) int64
        Face index of the nearest fragment, -1 where none; of equal keys on one pixel the
        later fragment (face order, then row, then column) wins.
    """
    best = np.full(npix, np.inf)
    owner = np.full(npix, -1, np.int64)
    tx = np.empty(3)
    ty = np.empty(3)
    tk = np.empty(3)
    for t in range(faces.shape[0]):
        ok = True
        for j in range(3):
            v = faces[t, j]
            tx[j] = xy[v, 0]
            ty[j] = xy[v, 1]
            tk[j] = key[v]
            if not (math.isfinite(tx[j]) and math.isfinite(ty[j]) and math.isfinite(tk[j])):
                ok = False
            if perspective and not depth[v] > 1e-6:
                ok = False
        if not ok:
            continue
        xmin = min(tx[0], min(tx[1], tx[2]))
        xmax = max(tx[0], max(tx[1], tx[2]))
        ymin = min(ty[0], min(ty[1], ty[2]))
        ymax = max(ty[0], max(ty[1], ty[2]))
        if not (xmax >= cx0 and xmin <= cx1 and ymax >= cy0 and ymin <= cy1):
            continue
        x0, y0, k0 = tx[0], ty[0], tk[0]
        dx1, dy1, dk1 = tx[1] - x0, ty[1] - y0, tk[1] - k0
        dx2, dy2, dk2 = tx[2] - x0, ty[2] - y0, tk[2] - k0
        area = dx1 * dy2 - dx2 * dy1
        if not abs(area) > 1e-9:
            continue
        ga = (dk1 * dy2 - dk2 * dy1) / area  # d key / d x
        gb = (dx1 * dk2 - dx2 * dk1) / area  # d key / d y
        gc = k0 - ga * x0 - gb * y0
        kmin = min(tk[0], min(tk[1], tk[2]))
        kmax = max(tk[0], max(tk[1], tk[2]))
        r0 = int(max(np.ceil(ymin - 0.5), float(cy0)))
        r1 = int(min(np.floor(ymax - 0.5), float(cy1 - 1)))
        for row in range(r0, r1 + 1):
            yc = row + 0.5
            lo = np.inf
            hi = -np.inf
            for e in range(3):
                a = e
                b = (e + 1) % 3  # the edges (0, 1), (1, 2), (2, 0)
                ya = ty[a]
                yb = ty[b]
                if (ya - yc) * (yb - yc) <= 0 and ya != yb:
                    xa = tx[a]
                    xi = xa + (yc - ya) * (tx[b] - xa) / (yb - ya)
                    if xi < lo:
                        lo = xi
                    if xi > hi:
                        hi = xi
            if not (math.isfinite(lo) and math.isfinite(hi)):
                continue
            c0f = max(np.ceil(lo - 0.5 - 1e-9), float(cx0))  # floats, as numpy's: no int overflow
            c1f = min(np.floor(hi - 0.5 + 1e-9), float(cx1 - 1))
            if c1f < c0f:
                continue
            base = row * width
            for px in range(int(c0f), int(c1f) + 1):
                kk = ga * (px + 0.5) + gb * yc + gc
                if kk < kmin:
                    kk = kmin
                if kk > kmax:
                    kk = kmax
                p = base + px
                if kk <= best[p]:
                    best[p] = kk
                    owner[p] = t
    return best, owner
