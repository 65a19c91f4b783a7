"""A small deterministic software rasteriser in numpy (no display, no GPU).

z-buffered triangles with flat Lambert shading, splatted round points, and one translucent
layer blended over the opaque scene. Everything is vectorised: each triangle is expanded
row by row into the pixel centres it covers (scanline spans), its depth taken from its
screen-space plane, and the nearest fragment per pixel wins.
"""

from __future__ import annotations

import numpy as np

from grav_design.viz.camera import Camera
from solvers.raster import nearest_fragments

#: Fragments processed per chunk (bounds memory to a few hundred MB at most).
CHUNK_FRAGMENTS = 3_000_000


def _mesh_inputs(vertices, faces, color) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (n, 3) float, faces (m, 3) int64 and a colour in [0, 1] (0..255 accepted)."""
    base = np.asarray(color, dtype=float)
    if base.size and base.max() > 1.0:
        base = base / 255.0
    return (np.asarray(vertices, dtype=float).reshape(-1, 3), np.asarray(faces, dtype=np.int64).reshape(-1, 3), base)


class Canvas:
    """An RGB image with a depth buffer, drawn through one camera.

    Parameters
    ----------
    camera : Camera
    background : (3,) float in [0, 1]

    Attributes
    ----------
    color : (height, width, 3) float32 in [0, 1]
    depth : (height, width) float64, depth key (smaller is nearer; +inf = empty)
    kind : (height, width) int8, what owns a pixel: 0 background, 1 surface, 2 point, 3 marker
    owner : (height * width,) int64, the point (index into the last :meth:`draw_points` call)
        that owns a point pixel, -1 elsewhere
    """

    def __init__(self, camera: Camera, background=(1.0, 1.0, 1.0)) -> None:
        self.camera = camera
        h, w = camera.height, camera.width
        self.color = np.empty((h, w, 3), dtype=np.float32)
        self.color[:] = np.asarray(background, dtype=np.float32)
        self.depth = np.full((h, w), np.inf)
        self.kind = np.zeros((h, w), dtype=np.int8)
        #: index of the point that owns a pixel (-1: none), set by :meth:`draw_points`
        self.owner = np.full(h * w, -1, dtype=np.int64)
        x0, y0, vw, vh = camera.viewport
        self._clip = (max(0, x0), max(0, y0), min(w, x0 + vw), min(h, y0 + vh))

    # -- shading ------------------------------------------------------------------------
    def shade(
        self, vertices: np.ndarray, faces: np.ndarray, base: np.ndarray, ambient: float = 0.38, diffuse: float = 0.62
    ) -> np.ndarray:
        """Flat two-sided Lambert shading with a light over the viewer's upper-left shoulder.

        Parameters
        ----------
        vertices : (n, 3) metres; faces : (m, 3) int
        base : (3,) or (m, 3) float in [0, 1]

        Returns
        -------
        (m, 3) float in [0, 1]
        """
        cam = self.camera
        light = -cam.forward + 0.45 * cam.image_up - 0.35 * cam.right
        light = light / np.linalg.norm(light)
        tri = vertices[faces]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
        lam = np.abs(n @ light)
        shade = ambient + diffuse * lam
        return np.clip(np.broadcast_to(base, (len(faces), 3)) * shade[:, None], 0.0, 1.0)

    def _smooth_shade(
        self, vertices, faces, normals, base, pix, tri, ambient: float = 0.38, diffuse: float = 0.62
    ) -> np.ndarray:
        """Per-pixel colours (k, 3) of pixels ``pix`` owned by triangles ``tri``: the vertex
        normals interpolated with the pixel centre's screen-space barycentric weights, then the
        same two-sided Lambert term as :meth:`shade`."""
        cam = self.camera
        light = -cam.forward + 0.45 * cam.image_up - 0.35 * cam.right
        light = light / np.linalg.norm(light)
        xy = cam.project(vertices)[0]
        t = faces[tri]
        p0, p1, p2 = xy[t[:, 0]], xy[t[:, 1]], xy[t[:, 2]]
        w = cam.width
        p = np.stack([pix % w + 0.5, pix // w + 0.5], axis=1).astype(float)
        e1, e2, d = p1 - p0, p2 - p0, p - p0
        area = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        area = np.where(np.abs(area) > 1e-12, area, 1e-12)
        l1 = np.clip((d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / area, 0.0, 1.0)
        l2 = np.clip((e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / area, 0.0, 1.0)
        l0 = np.clip(1.0 - l1 - l2, 0.0, 1.0)
        n = l0[:, None] * normals[t[:, 0]] + l1[:, None] * normals[t[:, 1]] + l2[:, None] * normals[t[:, 2]]
        norm = np.linalg.norm(n, axis=1)
        lam = np.abs(n @ light) / np.where(norm > 0, norm, 1.0)
        col = np.broadcast_to(base, (len(faces), 3))[tri]
        return np.clip(col * (ambient + diffuse * lam)[:, None], 0.0, 1.0)

    # -- fragment generation -----------------------------------------------------------
    def _triangle_setup(self, vertices: np.ndarray, faces: np.ndarray):
        """Per drawable triangle (finite, facing any way, not degenerate, overlapping the
        viewport): ``(ids, tx, ty, ga, gb, gc, kmin, kmax, r0, r1)``, or None if there is none.

        ``ids`` are the face indices; ``tx``, ``ty`` (k, 3) the screen corners; the depth key
        at pixel centre (x, y) is ``clip(ga * x + gb * y + gc, kmin, kmax)`` (the key is linear
        in screen space for both projections); ``r0..r1`` the pixel rows whose centre lies in
        the triangle's y range, clipped to the viewport.
        """
        cam = self.camera
        xy, key, depth = cam.project(vertices)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if not len(faces):
            return None
        txy = xy[faces]  # (m, 3, 2)
        tkey = key[faces]  # (m, 3)
        ok = np.all(np.isfinite(txy), axis=(1, 2)) & np.all(np.isfinite(tkey), axis=1)
        if cam.projection == "perspective":
            ok &= np.all(depth[faces] > 1e-6, axis=1)
        cx0, cy0, cx1, cy1 = self._clip
        tx, ty = txy[..., 0], txy[..., 1]
        with np.errstate(invalid="ignore"):
            ok &= (tx.max(1) >= cx0) & (tx.min(1) <= cx1) & (ty.max(1) >= cy0) & (ty.min(1) <= cy1)
        x0, y0, k0 = tx[:, 0], ty[:, 0], tkey[:, 0]
        dx1, dy1, dk1 = tx[:, 1] - x0, ty[:, 1] - y0, tkey[:, 1] - k0
        dx2, dy2, dk2 = tx[:, 2] - x0, ty[:, 2] - y0, tkey[:, 2] - k0
        area = dx1 * dy2 - dx2 * dy1
        ok &= np.abs(area) > 1e-9
        ids = np.nonzero(ok)[0]
        if not len(ids):
            return None
        tx, ty, area = tx[ids], ty[ids], area[ids]
        ga = (dk1[ids] * dy2[ids] - dk2[ids] * dy1[ids]) / area  # d key / d x
        gb = (dx1[ids] * dk2[ids] - dx2[ids] * dk1[ids]) / area  # d key / d y
        gc = k0[ids] - ga * x0[ids] - gb * y0[ids]
        kmin, kmax = tkey[ids].min(1), tkey[ids].max(1)
        # rows whose centre (r + 0.5) lies within the triangle's y range
        r0 = np.maximum(np.ceil(ty.min(1) - 0.5), cy0).astype(np.int64)
        r1 = np.minimum(np.floor(ty.max(1) - 0.5), cy1 - 1).astype(np.int64)
        return ids, tx, ty, ga, gb, gc, kmin, kmax, r0, r1

    def _triangle_fragments(self, vertices: np.ndarray, faces: np.ndarray):
        """Yield ``(pixel_index, key, face_index)`` chunks for the triangles.

        Scanline expansion (numpy): for each triangle and pixel row, the span of pixel centres
        inside the triangle, with the depth key of :meth:`_triangle_setup`. Fragments come in
        triangle, row, column order.
        """
        setup = self._triangle_setup(vertices, faces)
        if setup is None:
            return
        ids, tx, ty, ga, gb, gc, kmin, kmax, r0, r1 = setup
        cam = self.camera
        cx0, cy0, cx1, cy1 = self._clip
        nrows = np.maximum(r1 - r0 + 1, 0)
        width = cam.width
        # process triangles in chunks so that the row and pixel arrays stay bounded
        rows_cum = np.cumsum(nrows)
        start = 0
        while start < len(ids):
            base = rows_cum[start - 1] if start else 0
            stop = max(int(np.searchsorted(rows_cum, base + CHUNK_FRAGMENTS // 8, side="right")), start + 1)
            sl = slice(start, stop)
            nr = nrows[sl]
            t_loc = np.repeat(np.arange(start, stop), nr)
            if not len(t_loc):
                start = stop
                continue
            row = r0[t_loc] + (np.arange(len(t_loc)) - np.repeat(np.cumsum(nr) - nr, nr))
            yc = row + 0.5
            lo = np.full(len(t_loc), np.inf)
            hi = np.full(len(t_loc), -np.inf)
            for a, b in ((0, 1), (1, 2), (2, 0)):
                ya, yb = ty[t_loc, a], ty[t_loc, b]
                xa, xb = tx[t_loc, a], tx[t_loc, b]
                cross = ((ya - yc) * (yb - yc) <= 0) & (ya != yb)
                with np.errstate(divide="ignore", invalid="ignore"):
                    xi = xa + (yc - ya) * (xb - xa) / (yb - ya)
                lo = np.where(cross, np.minimum(lo, xi), lo)
                hi = np.where(cross, np.maximum(hi, xi), hi)
            c0 = np.maximum(np.ceil(lo - 0.5 - 1e-9), cx0)
            c1 = np.minimum(np.floor(hi - 0.5 + 1e-9), cx1 - 1)
            good = np.isfinite(c0) & np.isfinite(c1) & (c1 >= c0)
            t_loc, row, c0, c1 = t_loc[good], row[good], c0[good].astype(np.int64), c1[good].astype(np.int64)
            span = c1 - c0 + 1
            # split the pixel expansion so no array exceeds CHUNK_FRAGMENTS
            span_cum = np.cumsum(span)
            s0 = 0
            while s0 < len(span):
                b0 = span_cum[s0 - 1] if s0 else 0
                s1 = max(int(np.searchsorted(span_cum, b0 + CHUNK_FRAGMENTS, side="right")), s0 + 1)
                sp = span[s0:s1]
                rep = np.repeat(np.arange(s0, s1), sp)
                px = c0[rep] + (np.arange(len(rep)) - np.repeat(np.cumsum(sp) - sp, sp))
                py = row[rep]
                t = t_loc[rep]
                kk = np.clip(ga[t] * (px + 0.5) + gb[t] * (py + 0.5) + gc[t], kmin[t], kmax[t])
                yield py * width + px, kk, ids[t]
                s0 = s1
            start = stop

    def _mesh_nearest(self, vertices: np.ndarray, faces: np.ndarray, reference: bool = False):
        """``(pixel_index, key, face_index)`` of the nearest fragment of each covered pixel, in
        pixel order; of equal keys on one pixel the later fragment wins.

        The compiled scanline loop :func:`solvers.raster.nearest_fragments` by default;
        ``reference=True``: the numpy expansion :meth:`_triangle_fragments` with
        :meth:`_nearest` per chunk of :data:`CHUNK_FRAGMENTS` (the same operations, the same
        bits; it materialises every fragment, so it is slower and bounded by chunks).
        """
        empty = np.zeros(0, np.int64)
        if reference:
            pix_all, key_all, tri_all = [], [], []
            for pix, key, tri in self._triangle_fragments(vertices, faces):
                # keep only the nearest per pixel inside each chunk to bound memory
                sel = self._nearest(pix, key)
                pix_all.append(pix[sel])
                key_all.append(key[sel])
                tri_all.append(tri[sel])
            if not pix_all:
                return empty, np.zeros(0), empty
            pix, key, tri = np.concatenate(pix_all), np.concatenate(key_all), np.concatenate(tri_all)
            sel = self._nearest(pix, key)
            return pix[sel], key[sel], tri[sel]
        faces = np.ascontiguousarray(faces, np.int64).reshape(-1, 3)
        if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise ValueError(f"a face refers to a vertex outside 0..{len(vertices) - 1}.")
        cam = self.camera
        xy, key, depth = cam.project(vertices)
        cx0, cy0, cx1, cy1 = self._clip
        best, owner = nearest_fragments(
            np.ascontiguousarray(xy, np.float64),
            np.ascontiguousarray(key, np.float64),
            np.ascontiguousarray(depth, np.float64),
            faces,
            cam.projection == "perspective",
            *(int(v) for v in (cx0, cy0, cx1, cy1, cam.width, self.depth.size)),
        )
        pix = np.flatnonzero(owner >= 0)
        return pix, best[pix], owner[pix]

    def _biased(self, key: np.ndarray, bias_m: float) -> np.ndarray:
        """Depth keys moved ``bias_m`` metres along the view direction."""
        if self.camera.projection == "orthographic":
            return key + bias_m
        return key / (1.0 - bias_m * key)  # key = -1/z  ->  -1/(z + bias)

    def _nearest(self, pix: np.ndarray, key: np.ndarray):
        """Per pixel one fragment with the smallest key; returns indices into the arrays.

        Ties (equal keys on one pixel) keep the last such fragment.
        """
        if not len(pix):
            return np.zeros(0, dtype=np.int64)
        best = np.full(self.depth.size, np.inf)
        np.minimum.at(best, pix, key)
        cand = np.nonzero(key <= best[pix])[0]
        owner = np.full(self.depth.size, -1, dtype=np.int64)
        owner[pix[cand]] = cand
        return owner[owner >= 0]

    # -- primitives ----------------------------------------------------------------------
    def draw_mesh(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        color,
        shaded: bool = True,
        depth_bias: float = 0.0,
        over_points: bool = False,
        normals: np.ndarray | None = None,
    ) -> int:
        """Draw opaque triangles.

        Parameters
        ----------
        vertices : (n, 3) float, metres, object frame
        faces : (m, 3) int
        color : (3,) or (m, 3) float in [0, 1]
            Base colour (shaded with :meth:`shade` when ``shaded``).
        depth_bias : float, metres
            Shift along the view direction (negative pulls the mesh towards the viewer, e.g.
            patches lying on the object surface).
        over_points : bool
            Draw over splatted points regardless of depth (markers such as widgets stay
            visible inside a dense cloud); surfaces still hide the mesh.
        normals : (n, 3) float, optional
            Vertex normals: smooth (Gouraud-style) shading, the normal interpolated across each
            triangle at every pixel (a curved surface such as the hand's skin); without them
            each triangle is shaded flat.

        Returns
        -------
        int
            Number of pixels written.
        """
        vertices, faces, base = _mesh_inputs(vertices, faces, color)
        if not len(faces):
            return 0
        fc = self.shade(vertices, faces, base) if shaded else np.broadcast_to(base, (len(faces), 3))
        pix, key, tri = self._mesh_nearest(vertices, faces)
        if not len(pix):
            return 0
        if depth_bias:
            key = self._biased(key, depth_bias)
        dflat = self.depth.reshape(-1)
        kflat = self.kind.reshape(-1)
        current = dflat[pix]
        if over_points:
            current = np.where(kflat[pix] == 2, np.inf, current)
        win = key < current
        pix, key, tri = pix[win], key[win], tri[win]
        dflat[pix] = key
        if normals is not None and shaded:
            fc = self._smooth_shade(vertices, faces, np.asarray(normals, dtype=float).reshape(-1, 3), base, pix, tri)
            self.color.reshape(-1, 3)[pix] = fc
        else:
            self.color.reshape(-1, 3)[pix] = fc[tri]
        kflat[pix] = 1
        self.owner[pix] = -1
        return int(len(pix))

    def draw_translucent(
        self, vertices: np.ndarray, faces: np.ndarray, color, alpha: float = 0.3, silhouette: float = 0.75
    ) -> int:
        """Blend a translucent surface over what is drawn so far (call it last).

        Every layer of the surface in front of the opaque scene counts: a pixel covered by
        ``k`` layers gets opacity ``1 - (1 - alpha)^k`` with the nearest layer's shade. The
        outline of the surface (covered pixels next to uncovered ones) is drawn with opacity
        ``silhouette`` in a darker shade, so the shape reads even over a dense cloud.

        Returns
        -------
        int
            Number of pixels changed.
        """
        vertices, faces, base = _mesh_inputs(vertices, faces, color)
        if not len(faces):
            return 0
        fc = self.shade(vertices, faces, base, ambient=0.55, diffuse=0.45)
        dflat = self.depth.reshape(-1)
        pix_all, key_all, tri_all = [], [], []
        cover = np.zeros(dflat.size, dtype=bool)  # every pixel the surface projects to
        for pix, key, tri in self._triangle_fragments(vertices, faces):
            cover[pix] = True
            front = key < dflat[pix]
            pix_all.append(pix[front])
            key_all.append(key[front])
            tri_all.append(tri[front])
        if not pix_all:
            return 0
        pix = np.concatenate(pix_all)
        key = np.concatenate(key_all)
        tri = np.concatenate(tri_all)
        if not len(pix):
            return 0
        layers = np.bincount(pix, minlength=dflat.size)
        sel = self._nearest(pix, key)
        p = pix[sel]
        a = 1.0 - (1.0 - alpha) ** layers[p]
        col = fc[tri[sel]]
        if silhouette > 0:
            cover = cover.reshape(self.depth.shape)
            edge = np.zeros_like(cover)
            edge[1:, :] |= cover[1:, :] & ~cover[:-1, :]
            edge[:-1, :] |= cover[:-1, :] & ~cover[1:, :]
            edge[:, 1:] |= cover[:, 1:] & ~cover[:, :-1]
            edge[:, :-1] |= cover[:, :-1] & ~cover[:, 1:]
            on_edge = edge.reshape(-1)[p]
            a = np.where(on_edge, np.maximum(a, silhouette), a)
            col = np.where(on_edge[:, None], col * 0.65, col)
        cflat = self.color.reshape(-1, 3)
        cflat[p] = (1.0 - a[:, None]) * cflat[p] + a[:, None] * col
        return int(len(p))

    def draw_points(self, points: np.ndarray, colors: np.ndarray, radius_px: float = 2.0, outline: float = 0.0) -> int:
        """Splat points as round discs of ``radius_px`` pixels, depth-tested.

        Parameters
        ----------
        points : (n, 3) float, metres, object frame
        colors : (n, 3) uint8 or float in [0, 1]
            Drawn unshaded, so a pixel shows exactly the point's colour.
        radius_px : float
            Disc radius in pixels (a disc always covers at least the centre pixel).
        outline : float
            Darkening (0..1) of the disc rim pixels, for separation in dense clouds.

        Returns
        -------
        int
            Number of pixels written.
        """
        cam = self.camera
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        if not len(pts):
            return 0
        cols = np.asarray(colors)
        cols = cols.astype(np.float32) / 255.0 if cols.dtype == np.uint8 else cols.astype(np.float32)
        xy, key, depth = cam.project(pts)
        ok = np.all(np.isfinite(xy), axis=1) & np.isfinite(key)
        if cam.projection == "perspective":
            ok &= depth > 1e-6
        idx = np.nonzero(ok)[0]
        col = np.floor(xy[idx, 0]).astype(np.int64)
        row = np.floor(xy[idx, 1]).astype(np.int64)
        r = max(float(radius_px), 0.0)
        ri = int(np.ceil(r))
        dy, dx = np.mgrid[-ri : ri + 1, -ri : ri + 1]
        keep = (dx * dx + dy * dy) <= r * r + 1e-9
        dx, dy = dx[keep], dy[keep]
        rim = (dx * dx + dy * dy) > max(r - 1.0, 0.0) ** 2 if r >= 1.5 else np.zeros(len(dx), bool)
        cx0, cy0, cx1, cy1 = self._clip
        dflat = self.depth.reshape(-1)
        cflat = self.color.reshape(-1, 3)
        kflat = self.kind.reshape(-1)
        written = 0
        per = max(1, CHUNK_FRAGMENTS // max(len(dx), 1))
        for s in range(0, len(idx), per):
            ii = idx[s : s + per]
            pc = (col[s : s + per, None] + dx[None, :]).ravel()
            pr = (row[s : s + per, None] + dy[None, :]).ravel()
            src = np.repeat(ii, len(dx))
            rr = np.tile(rim, len(ii))
            inside = (pc >= cx0) & (pc < cx1) & (pr >= cy0) & (pr < cy1)
            pix = pr[inside] * cam.width + pc[inside]
            kk = key[src[inside]]
            src = src[inside]
            rr = rr[inside]
            sel = self._nearest(pix, kk)
            pix, kk, src, rr = pix[sel], kk[sel], src[sel], rr[sel]
            win = kk < dflat[pix]
            pix, kk, src, rr = pix[win], kk[win], src[win], rr[win]
            dflat[pix] = kk
            c = cols[src]
            if outline > 0:
                c = np.where(rr[:, None], c * (1.0 - outline), c)
            cflat[pix] = c
            kflat[pix] = 2
            self.owner[pix] = src
            written += len(pix)
        return written

    def outline_edges(self, strength: float = 0.55, threshold_m: float = 0.004) -> None:
        """Darken surface pixels at depth discontinuities (silhouettes), like ink lines."""
        cam = self.camera
        d = self.depth
        surf = self.kind == 1
        if cam.projection == "perspective":
            with np.errstate(divide="ignore"):
                metric = np.where(np.isfinite(d), -1.0 / d, 1e9)
        else:
            metric = np.where(np.isfinite(d), d, 1e9)
        edge = np.zeros_like(surf)
        for axis in (0, 1):
            diff = np.abs(np.diff(metric, axis=axis)) > threshold_m
            if axis == 0:
                edge[1:, :] |= diff
                edge[:-1, :] |= diff
            else:
                edge[:, 1:] |= diff
                edge[:, :-1] |= diff
        edge &= surf
        self.color[edge] *= 1.0 - strength

    def image(self) -> np.ndarray:
        """(height, width, 3) uint8 RGB."""
        return np.rint(np.clip(self.color, 0.0, 1.0) * 255.0).astype(np.uint8)


def _capsule_mask(
    shape: tuple[int, int], a: np.ndarray, b: np.ndarray, radius: float, box: tuple[int, int, int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels (rows, cols) within ``radius`` of the screen segment a-b, and their distance."""
    h, w = shape
    x0, y0, x1, y1 = box
    lo = np.floor(np.minimum(a, b) - radius - 1).astype(int)
    hi = np.ceil(np.maximum(a, b) + radius + 1).astype(int)
    c0, r0 = max(lo[0], x0, 0), max(lo[1], y0, 0)
    c1, r1 = min(hi[0], x1, w), min(hi[1], y1, h)
    if c1 <= c0 or r1 <= r0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, np.zeros(0)
    rr, cc = np.mgrid[r0:r1, c0:c1]
    p = np.stack([cc.ravel() + 0.5, rr.ravel() + 0.5], axis=1)
    ab = b - a
    L2 = float(ab @ ab)
    t = np.clip(((p - a) @ ab) / L2, 0.0, 1.0) if L2 > 1e-12 else np.zeros(len(p))
    d = np.linalg.norm(p - (a + t[:, None] * ab), axis=1)
    keep = d <= radius
    return rr.ravel()[keep], cc.ravel()[keep], d[keep]


def draw_marker(
    canvas: Canvas, a, b, radius_px: float, fill, ring=(0.07, 0.07, 0.09), halo=(1.0, 1.0, 1.0), hollow: bool = False
) -> int:
    """Draw a widget marker on top of everything: a screen-space capsule from ``a`` to ``b``
    (pixels, (x, y); ``a == b`` gives a disc) of ``radius_px``, filled with ``fill``, with a dark
    ring and a white halo round it, so it reads over any background.

    ``hollow`` (a widget hidden behind a surface) draws the ring and halo with a light,
    half-transparent fill, so the marker says "it is there, behind".

    Returns
    -------
    int
        Number of pixels written.
    """
    a = np.asarray(a, float).reshape(2)
    b = np.asarray(b, float).reshape(2)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return 0
    ring_w = max(1.5, 0.18 * radius_px)
    halo_w = max(1.0, 0.12 * radius_px)
    outer = radius_px + halo_w
    rows, cols, d = _capsule_mask(canvas.color.shape[:2], a, b, outer, canvas._clip)
    if not len(rows):
        return 0
    fill = np.asarray(fill, float)
    fill = fill / 255.0 if fill.max() > 1.0 else fill
    ring = np.asarray(ring, float)
    halo = np.asarray(halo, float)
    cur = canvas.color[rows, cols].astype(float)
    inner = d <= radius_px - ring_w
    on_ring = (d > radius_px - ring_w) & (d <= radius_px)
    on_halo = d > radius_px
    out = cur.copy()
    if hollow:
        out[inner] = 0.55 * cur[inner] + 0.45 * (0.6 * fill + 0.4)
        # dashed ring: every other 40 degrees of the angle about the centre is left light
        centre = 0.5 * (a + b)
        ang = np.degrees(np.arctan2(rows + 0.5 - centre[1], cols + 0.5 - centre[0])) % 80.0
        dash = ang < 40.0
        out[on_ring & dash] = ring
        out[on_ring & ~dash] = halo
    else:
        out[inner] = fill
        out[on_ring] = ring
    out[on_halo] = halo
    canvas.color[rows, cols] = out.astype(np.float32)
    canvas.kind[rows, cols] = 3
    return int(len(rows))
