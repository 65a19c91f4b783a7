"""Grasp frames proposed from a mesh's shape, for files that come without any.

:func:`auto_frames` samples the surface, finds the principal (longest) axis by PCA, cuts the
object into slabs along that axis and measures each slab's cross-section. The longest run of
slabs whose smaller cross-section width is graspable by a wrap (15–90 mm) becomes a
``"handle"`` frame; the thinner end of the object becomes a ``"tip"`` frame for pinches; a
``"body"`` frame at the centre is always proposed. Each frame's ``description`` says what was
chosen so a user can adjust it.

Handles that are a *part* of a larger object — a mug's or pitcher's handle, a drill's pistol
grip — are found by :func:`handle_frames`: the surface samples are cut into slabs along each of
the three principal axes; inside every slab the samples are split into connected clusters
(points closer than ``HANDLE_LINK_M``); a cluster whose cross-section is bar-like (both
extents in ``HANDLE_WIDTH_RANGE_M``, aspect at most ``HANDLE_MAX_ASPECT``) continues a run when
a bar-like cluster of the previous slab lies next to it. A run at least ``HANDLE_MIN_LENGTH_M``
long is a handle: its middle cluster's centre is the origin, the line through the run's
centres the axis, and the palm goes on the side away from the rest of the object.
"""

from __future__ import annotations

import numpy as np

from grav_design.objects.types import GraspFrame

#: Cross-section widths (smaller dimension, metres) a power wrap can close around.
WRAP_WIDTH_RANGE_M = (0.010, 0.090)
#: A handle is a bar: its cross-section's larger dimension is at most this many times the smaller.
WRAP_MAX_ASPECT = 2.0
#: A stem (pen-like part held in a tripod) is thinner than the wrap range and at most this broad, metres.
STEM_MAX_BREADTH_M = 0.030
#: Largest thickness offered for a pinch, metres.
PINCH_MAX_M = 0.060
#: How far in from the end of the principal axis a pinch is placed, metres.
PINCH_INSET_M = 0.010


#: Cross-section extents (metres) of a bar a hand can wrap or hook (a mug handle to a drill grip);
#: the larger extent must also reach ``HANDLE_MIN_BREADTH_M`` (a pen is a stem, not a handle).
HANDLE_WIDTH_RANGE_M = (0.006, 0.065)
HANDLE_MIN_BREADTH_M = 0.010
#: A handle's cross-section is at most this many times longer in one direction than the other.
HANDLE_MAX_ASPECT = 2.6
#: Shortest handle, metres (room for at least three fingers).
HANDLE_MIN_LENGTH_M = 0.030
#: Surface samples closer than this (metres) belong to the same part of a slab.
HANDLE_LINK_M = 0.008
#: A principal-axis "handle" at least this wide (metres) is the object's body, not a handle.
HANDLE_BULKY_M = 0.045
#: A bar whose axis passes at least this far (metres) from the centre of the rest of the object
#: sticks out sideways: a real handle (a mug's, a pitcher's, a drill's grip), not a cap.
HANDLE_SIDE_OFFSET_M = 0.025


def _side_offset(pts: np.ndarray, frame: GraspFrame) -> float:
    """Distance (metres) of the centroid of the surface samples more than 15 mm from the frame's
    axis line to that line."""
    rel = pts - frame.origin
    perp = rel - np.outer(rel @ frame.axis, frame.axis)
    far = np.linalg.norm(perp, axis=1) > 0.015
    if not far.any():
        return 0.0
    c = perp[far].mean(axis=0)
    return float(np.linalg.norm(c))


def templates_for_width(width_m: float, kind: str) -> tuple[str, ...]:
    """Feix template names that suit a part of this thickness and kind, best first.

    Parameters
    ----------
    width_m : float
        Thickness of the part along the approach, metres.
    kind : str
        Frame kind (``"handle"``, ``"stem"``, ``"rim"``, ``"body"``, ``"tip"``).
    """
    w = width_m * 1000.0
    if kind in ("tip", "rim"):
        if w <= 12:
            return ("tip_pinch", "palmar_pinch", "lateral", "tripod")
        if w <= PINCH_MAX_M * 1000:
            return ("palmar_pinch", "tripod")
        return ("palmar_pinch",)
    if kind == "stem":
        if w <= 12:
            return ("writing_tripod", "tripod", "tip_pinch", "palmar_pinch", "lateral")
        return ("tripod", "palmar_pinch", "small_diameter")
    # handle / body: wraps
    if w <= 12:
        return ("small_diameter", "index_finger_extension", "writing_tripod", "lateral")
    if w <= 30:
        return ("small_diameter", "medium_wrap", "index_finger_extension", "tripod")
    if w <= 50:
        return ("medium_wrap", "large_diameter", "small_diameter")
    return ("large_diameter",)


def _sample(mesh, n: int) -> np.ndarray:
    """(k, 3) deterministic area-weighted surface samples plus the vertices."""
    faces = np.asarray(mesh.faces)
    tri = np.asarray(mesh.vertices)[faces]
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    total = area.sum()
    rng = np.random.default_rng(0)
    if total <= 0 or n <= 0:
        return np.asarray(mesh.vertices, dtype=np.float64)
    idx = rng.choice(len(faces), size=n, p=area / total)
    r = rng.random((n, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    t = tri[idx]
    pts = t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])
    return np.concatenate([pts, np.asarray(mesh.vertices, dtype=np.float64)])


def _longest_run(mask: np.ndarray) -> tuple[int, int]:
    """(start, stop) of the longest run of True in a 1-D mask; (0, 0) when none."""
    best = (0, 0)
    start = None
    for i, m in enumerate(np.append(mask, False)):
        if m and start is None:
            start = i
        elif not m and start is not None:
            if i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    return best


def _clusters_2d(pts: np.ndarray, link: float) -> list[np.ndarray]:
    """Index arrays of the connected clusters of 2-D points (single linkage at ``link``)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if len(pts) == 0:
        return []
    pairs = cKDTree(pts).query_pairs(link, output_type="ndarray")
    n = len(pts)
    g = (
        coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        if len(pairs)
        else coo_matrix((n, n))
    )
    k, lab = connected_components(g, directed=False)
    return [np.flatnonzero(lab == i) for i in range(k)]


#: Surface samples per square metre for :func:`handle_frames` (one per 4 mm^2), clipped to a range.
HANDLE_SAMPLE_DENSITY = 250000.0
HANDLE_SAMPLES = (8000, 60000)


def handle_frames(mesh, n_samples: int | None = None, slab_m: float = 0.004) -> list[GraspFrame]:
    """Handles found from the shape: bar-like parts of an object (see the module docstring).

    Parameters
    ----------
    mesh : trimesh.Trimesh (metres)
    n_samples : int, optional
        Surface samples (deterministic, seed 0); default one per 4 mm^2 of surface, 8000-60000.
    slab_m : float
        Slab thickness, metres.

    Returns
    -------
    list of GraspFrame (kind ``"handle"``), longest first, named ``"handle"``, ``"handle_2"``, ...
    Their ``description`` says how each was found. Vertical handles (axis within 45 deg of the
    object's +Z, which is up in the YCB scans) get the index at the top; others point the
    index towards the rest of the object (a hammer's head, a drill's barrel).
    """
    if float(np.linalg.norm(mesh.extents)) < HANDLE_MIN_BREADTH_M:
        # no slab cluster can be HANDLE_MIN_BREADTH_M across: return before the 2-D clustering,
        # whose neighbour pairs grow with the square of the samples on so small an object
        return []
    if n_samples is None:
        n_samples = int(np.clip(float(mesh.area) * HANDLE_SAMPLE_DENSITY, *HANDLE_SAMPLES))
    pts = _sample(mesh, n_samples)
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
    lo_w, hi_w = HANDLE_WIDTH_RANGE_M
    runs = []  # (length, axis_index, list of (slab, member indices))
    for k in range(3):
        e = vt[k]
        basis = np.array([vt[(k + 1) % 3], vt[(k + 2) % 3]])
        t = (pts - centre) @ e
        uv = (pts - centre) @ basis.T
        t0 = float(t.min())
        nb = int(np.ceil((float(t.max()) - t0) / slab_m)) + 1
        b = np.clip(((t - t0) / slab_m).astype(int), 0, nb - 1)
        prev: list[tuple[np.ndarray, np.ndarray, int]] = []  # (centre uv, members, run id)
        chains: list[list[tuple[int, np.ndarray]]] = []
        for i in range(nb):
            sel = np.flatnonzero(b == i)
            cur = []
            for c in _clusters_2d(uv[sel], HANDLE_LINK_M):
                if len(c) < 6:
                    continue
                m = sel[c]
                ext = uv[m].max(axis=0) - uv[m].min(axis=0)
                small, large = float(ext.min()), float(ext.max())
                if not (lo_w <= small and HANDLE_MIN_BREADTH_M <= large <= hi_w and large <= HANDLE_MAX_ASPECT * small):
                    continue
                cuv = 0.5 * (uv[m].max(axis=0) + uv[m].min(axis=0))
                rid = None
                for puv, _, pid in prev:
                    if np.linalg.norm(puv - cuv) <= max(2 * slab_m, 0.004) and rid is None:
                        rid = pid
                if rid is None:
                    rid = len(chains)
                    chains.append([])
                chains[rid].append((i, m))
                cur.append((cuv, m, rid))
            prev = cur
        for ch in chains:
            length = (ch[-1][0] - ch[0][0] + 1) * slab_m
            if length >= HANDLE_MIN_LENGTH_M:
                runs.append((length, k, ch))
    runs.sort(key=lambda r: -r[0])
    frames: list[GraspFrame] = []
    up = np.array([0.0, 0.0, 1.0])
    for length, k, ch in runs:
        members = np.unique(np.concatenate([m for _, m in ch]))
        cents = np.array([pts[m].mean(axis=0) for _, m in ch])
        cc = cents.mean(axis=0)
        _, _, w = np.linalg.svd(cents - cc, full_matrices=False)
        axis = w[0] if len(cents) > 2 else vt[k]
        mid = ch[len(ch) // 2][1]
        ext_lo, ext_hi = pts[mid].min(axis=0), pts[mid].max(axis=0)
        origin = cc + ((0.5 * (ext_lo + ext_hi) - cc) @ axis) * axis  # on the run's centre line
        origin = 0.5 * (ext_lo + ext_hi) - ((0.5 * (ext_lo + ext_hi) - origin) @ axis) * axis
        # duplicates: a run found along another slab axis, or a part of a longer one
        if any(
            np.linalg.norm(np.cross(f.origin - origin, f.axis)) < 0.02 and abs(float(f.axis @ axis)) > 0.8
            for f in frames
        ):
            continue
        rest = np.ones(len(pts), bool)
        rest[members] = False
        away = origin - (pts[rest].mean(axis=0) if rest.any() else centre)
        if abs(float(axis @ up)) > 0.7071:
            axis = axis if axis @ up > 0 else -axis
        elif rest.any() and float(away @ axis) > 0:
            axis = -axis  # the index towards the rest of the object
        perp = away - (away @ axis) * axis
        q = pts[mid] - pts[mid].mean(axis=0)
        q = q - np.outer(q @ axis, axis)
        _, sv, wq = np.linalg.svd(q, full_matrices=False)
        if np.linalg.norm(perp) > 0.01:
            appr = perp / np.linalg.norm(perp)
        else:
            appr = wq[1] - (wq[1] @ axis) * axis
            appr /= np.linalg.norm(appr)
        proj = pts[mid] @ appr
        width = float(proj.max() - proj.min())
        other = np.cross(axis, appr)
        breadth = float((pts[mid] @ other).max() - (pts[mid] @ other).min())
        name = "handle" if not frames else f"handle_{len(frames) + 1}"
        desc = (
            f"automatic: bar-like part found from the shape ({width * 1000:.0f} x {breadth * 1000:.0f} mm "
            f"cross-section, {length * 1000:.0f} mm long); palm on the side away from the rest of the object"
        )
        frames.append(
            GraspFrame(
                name=name,
                kind="handle",
                origin=origin,
                axis=axis,
                approach=appr,
                width_m=max(width, 1e-4),
                templates=templates_for_width(width, "handle"),
                description=desc,
            )
        )
        if len(frames) >= 2:
            break
    return frames


def auto_frames(mesh, n_samples: int = 4000, slab_m: float | None = None) -> list[GraspFrame]:
    """Propose grasp frames for a mesh that has none.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Metres, object frame.
    n_samples : int
        Surface samples used for the shape analysis (deterministic, seed 0).
    slab_m : float, optional
        Slab thickness along the principal axis; default max(3 mm, length / 60).

    Returns
    -------
    list of GraspFrame
        ``"handle"`` (when a graspable run exists, or a bar-like part is found by
        :func:`handle_frames`; further bar-like parts are ``"grip"``, ``"grip_2"``), ``"stem"``,
        ``"tip"`` (when an end is thin enough to pinch) and ``"body"`` (always), each with a
        ``description`` of how it was chosen.
    """
    sl = _Slabs(mesh, n_samples, slab_m)
    frames = _with_shape_handles(mesh, sl, _run_frames(sl))
    tip = _tip_frame(sl)
    if tip is not None:
        frames.append(tip)
    frames.append(_body_frame(sl))
    return frames


class _Slabs:
    """The shape along the principal axis: surface samples cut into slabs, each slab's
    cross-section widths (``wu``, ``wv``) and centre (``cu``, ``cv``) in the other two axes."""

    def __init__(self, mesh, n_samples: int, slab_m: float | None):
        pts = _sample(mesh, n_samples)
        centre = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - centre, full_matrices=False)
        e1, e2, e3 = vt[0], vt[1], vt[2]
        # deterministic signs: largest component positive
        e1 = e1 * np.sign(e1[np.argmax(np.abs(e1))])
        e2 = e2 * np.sign(e2[np.argmax(np.abs(e2))])
        e3 = np.cross(e1, e2)
        rel = pts - centre
        t, u, v = rel @ e1, rel @ e2, rel @ e3
        t0, t1 = float(t.min()), float(t.max())
        length = t1 - t0
        slab = slab_m or max(0.003, length / 60.0)
        nbins = max(1, int(np.ceil(length / slab)))
        b = np.clip(((t - t0) / slab).astype(int), 0, nbins - 1)
        wu, wv, cu, cv = np.zeros(nbins), np.zeros(nbins), np.zeros(nbins), np.zeros(nbins)
        has = np.zeros(nbins, bool)
        for i in range(nbins):
            sel = b == i
            if sel.sum() < 3:
                continue
            has[i] = True
            uu, vv = u[sel], v[sel]
            wu[i] = uu.max() - uu.min()
            wv[i] = vv.max() - vv.min()
            cu[i] = 0.5 * (uu.max() + uu.min())
            cv[i] = 0.5 * (vv.max() + vv.min())
        self.pts, self.centre, self.e1, self.e2, self.e3 = pts, centre, e1, e2, e3
        self.t, self.t0, self.length, self.slab, self.nbins, self.b = t, t0, length, slab, nbins, b
        self.wu, self.wv, self.cu, self.cv, self.has = wu, wv, cu, cv, has
        self.small = np.minimum(wu, wv)
        self.large = np.maximum(wu, wv)

    def frame_at(self, i: int, name: str, kind: str, axis: np.ndarray, desc: str) -> GraspFrame:
        """The frame at slab ``i``: its centre (a tip: the nearest surface sample), approach across the thinner width."""
        tc = self.t0 + (i + 0.5) * self.slab
        origin = self.centre + tc * self.e1 + self.cu[i] * self.e2 + self.cv[i] * self.e3
        if kind == "tip":  # a pinch point lies on the material: the nearest surface sample
            sel = np.flatnonzero(self.b == i)
            origin = self.pts[sel[np.argmin(np.linalg.norm(self.pts[sel] - origin, axis=1))]]
        appr = self.e2 if self.wu[i] <= self.wv[i] else self.e3
        width = float(min(self.wu[i], self.wv[i]))
        # palm on the outside: approach points away from the object's centre where possible
        if (self.centre - origin) @ appr > 0:
            appr = -appr
        return GraspFrame(
            name=name,
            kind=kind,
            origin=origin,
            axis=axis,
            approach=appr,
            width_m=max(width, 1e-4),
            templates=templates_for_width(width, kind),
            description=desc,
        )


def _run_frames(sl: _Slabs) -> list[GraspFrame]:
    """ "handle" and "stem": the middle of the longest run of slabs with a wrap (stem: pinch) cross-section."""
    t, slab, small = sl.t, sl.slab, sl.small
    frames: list[GraspFrame] = []
    lo, hi = WRAP_WIDTH_RANGE_M
    graspable = sl.has & (small >= lo) & (small <= hi) & (sl.large <= WRAP_MAX_ASPECT * small)
    stem = sl.has & (small > 0) & (small < lo) & (sl.large <= STEM_MAX_BREADTH_M)
    for name, mask, what in (("handle", graspable, "wrap"), ("stem", stem, "tripod/pinch")):
        s, e = _longest_run(mask)
        if e - s < 2 or (e - s) * slab < 0.02:
            continue
        mid = (s + e - 1) // 2
        run_t = sl.t0 + np.array([s, e]) * slab
        # index side towards the rest of the object (the head of a hammer, a knife's blade)
        rest = (t < run_t[0]) | (t > run_t[1])
        axis = sl.e1.copy()
        if rest.any():
            if np.mean(t[rest]) < 0.5 * (run_t[0] + run_t[1]):
                axis = -axis
        desc = (
            f"automatic: longest part with a {name} cross-section ({small[s:e].min() * 1000:.0f}–"
            f"{small[s:e].max() * 1000:.0f} mm wide, {(e - s) * slab * 1000:.0f} mm long) along the "
            f"principal axis; {what} at its middle"
        )
        frames.append(sl.frame_at(mid, name, name, axis, desc))
    return frames


def _renamed(f: GraspFrame, name: str) -> GraspFrame:
    """A copy of a handle frame under another name (kind "handle")."""
    return GraspFrame(
        name=name,
        kind="handle",
        origin=f.origin,
        axis=f.axis,
        approach=f.approach,
        width_m=f.width_m,
        templates=f.templates,
        description=f.description,
    )


def _with_shape_handles(mesh, sl: _Slabs, frames: list[GraspFrame]) -> list[GraspFrame]:
    """``frames`` with the handles that are a part of the object (a mug's, a pitcher's, a drill's
    grip) found from the shape by :func:`handle_frames`, named and ordered."""
    pca_handle = next((f for f in frames if f.name == "handle"), None)
    bars = []
    for bar in handle_frames(mesh):
        if (
            pca_handle is not None
            and abs(float(bar.axis @ pca_handle.axis)) > 0.8
            and np.linalg.norm(np.cross(bar.origin - pca_handle.origin, pca_handle.axis)) < 0.02
        ):
            continue  # the principal-axis handle already
        bars.append(bar)
    # a bar that sticks out sideways from the rest of a bulky object (a mug's handle next to its
    # body) comes first and is "the handle"; otherwise bars are extra "grip" frames
    fat = pca_handle is None or pca_handle.width_m >= HANDLE_BULKY_M
    first = [bar for bar in bars if fat and _side_offset(sl.pts, bar) >= HANDLE_SIDE_OFFSET_M]
    rest_bars = [bar for bar in bars if not any(bar is f for f in first)]
    out: list[GraspFrame] = []
    n_grip = 0
    for bar in first[:1] + rest_bars + first[1:]:
        if not out and first:
            name = "handle"
        else:
            n_grip += 1
            name = "grip" if n_grip == 1 else f"grip_{n_grip}"
        out.append(_renamed(bar, name))
    if first:
        if pca_handle is not None:  # the principal-axis run was the bulky body: keep it as a grip
            n_grip += 1
            frames = [_renamed(pca_handle, "grip" if n_grip == 1 else f"grip_{n_grip}")] + frames[1:]
        return out[:1] + frames + out[1:]
    if pca_handle is None:
        return out + frames
    return frames[:1] + out + frames[1:]


def _tip_frame(sl: _Slabs) -> GraspFrame | None:
    """Thin extremity: a point PINCH_INSET_M in from each end; the thinner one is pinched (None: neither is thin)."""
    length, slab, nbins = sl.length, sl.slab, sl.nbins
    inset = int(np.clip(np.floor(min(PINCH_INSET_M, 0.1 * length) / slab), 0, nbins - 1))
    ends = []
    for side, j in (("low", inset), ("high", nbins - 1 - inset)):
        js = np.flatnonzero(sl.has)
        j = int(js[np.argmin(np.abs(js - j))])
        ends.append((sl.small[j], side, j))
    w, side, j = min(ends)
    if not (0 < w <= PINCH_MAX_M and nbins >= 3):
        return None
    axis = -sl.e1 if side == "low" else sl.e1
    desc = (
        f"automatic: thinner end of the principal axis, {min(PINCH_INSET_M, 0.1 * length) * 1000:.0f} mm "
        f"in from the end ({w * 1000:.0f} mm thick), pinch point"
    )
    return sl.frame_at(j, "tip", "tip", axis, desc)


def _body_frame(sl: _Slabs) -> GraspFrame:
    """Body: the middle slab, always."""
    has, wu, wv = sl.has, sl.wu, sl.wv
    mid_bin = int(np.clip(((0.0 - sl.t0) / sl.slab), 0, sl.nbins - 1))
    if not has[mid_bin]:
        mid_bin = int(np.flatnonzero(has)[np.argmin(np.abs(np.flatnonzero(has) - mid_bin))])
    desc = (
        f"automatic: centre of the object, principal axis {sl.length * 1000:.0f} mm long, "
        f"cross-section {min(wu[mid_bin], wv[mid_bin]) * 1000:.0f}×{max(wu[mid_bin], wv[mid_bin]) * 1000:.0f} mm"
    )
    return sl.frame_at(mid_bin, "body", "body", sl.e1, desc)
