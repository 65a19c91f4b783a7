"""Voxel fields of fingertip reach: occupancy, closing, per-voxel cost.

All fields live on one global lattice anchored at the origin of the object frame: voxel
``(i, j, k)`` covers ``[i*s, (i+1)*s) x [j*s, (j+1)*s) x [k*s, (k+1)*s)`` for voxel size ``s``.
Two fields of the same voxel size therefore line up voxel for voxel, which is what makes
overlaps (Jaccard) and "reachable in A but not in B" exact set operations.

Two fields are derived from a GraV point cloud:

* the **occupied** field: voxels that hold at least one GraV point (``occupied_volume``);
* the **reach** field: the occupied field closed (dilation then erosion with a Euclidean
  ball) by half the sampling gap of the flood fill, with enclosed cavities filled. A GraV is a
  sample of a continuous motion: the fingertip passes through the space between the tips of
  two configurations one joint step apart, so the closing bridges exactly the gaps of that
  size. Closing never removes an occupied voxel, and it keeps every concavity of the reach
  wider than the ball (e.g. around a handle). The reach field is what the motion boundary
  encloses and what ``volume_cm3`` measures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from grav_design.errors import GravError
from grav_design.grav import VoxelField

DEFAULT_VOXEL_MM = 2.0
# below 0.5 mm the dense fields and keep-out grids of a hand's reach need several GB
# (0.5 mm: about 3.7 GB and 2 minutes for the knife's thumb + index; 1 mm: 0.9 GB, 17 s)
MIN_VOXEL_MM = 0.5
MAX_VOXEL_MM = 20.0


def check_voxel_mm(voxel_mm) -> float:
    """The voxel edge in mm as a float, or a GravError sentence when outside [0.5, 20] mm."""
    try:
        v = float(voxel_mm)
    except (TypeError, ValueError):
        raise GravError(f"the voxel size must be a number of millimetres, got {voxel_mm!r}.") from None
    if not (MIN_VOXEL_MM <= v <= MAX_VOXEL_MM):
        raise GravError(f"the voxel size must be between {MIN_VOXEL_MM:g} and {MAX_VOXEL_MM:g} mm, got {v:g} mm.")
    return v


@dataclass(frozen=True)
class DenseField:
    """A dense boolean field on the global lattice with a per-voxel minimum cost.

    Attributes
    ----------
    origin : (3,) int64
        Lattice index of element ``[0, 0, 0]`` of the arrays.
    occupied : (nx, ny, nz) bool
        True where the field is set.
    cost : (nx, ny, nz) float64
        Minimum cost (degrees) of the configurations in the voxel; voxels added by closing
        take the cost of the nearest occupied voxel; NaN where not occupied.
    voxel_m : float
        Edge length of a voxel, metres.
    """

    origin: np.ndarray
    occupied: np.ndarray
    cost: np.ndarray
    voxel_m: float

    @property
    def count(self) -> int:
        """Number of set voxels."""
        return int(np.count_nonzero(self.occupied))

    @property
    def volume_m3(self) -> float:
        """Set voxels times the voxel volume, m^3 (exact for the voxel set)."""
        return self.count * self.voxel_m**3

    @property
    def volume_cm3(self) -> float:
        """Set voxels times the voxel volume, cm^3."""
        return self.volume_m3 * 1e6

    def indices(self) -> np.ndarray:
        """(n, 3) int64 global lattice indices of the set voxels."""
        return np.argwhere(self.occupied).astype(np.int64) + self.origin

    def centres(self) -> np.ndarray:
        """(n, 3) float, metres: centres of the set voxels."""
        return (self.indices() + 0.5) * self.voxel_m

    def costs(self) -> np.ndarray:
        """(n,) float, degrees: cost of the set voxels, in :meth:`indices` order."""
        return self.cost[self.occupied]

    def lookup(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: whether each point (n, 3) m falls in a set voxel."""
        idx = np.floor(np.asarray(points, float) / self.voxel_m).astype(np.int64) - self.origin
        shape = np.array(self.occupied.shape)
        inside = np.all((idx >= 0) & (idx < shape), axis=1)
        out = np.zeros(len(idx), bool)
        out[inside] = self.occupied[tuple(idx[inside].T)]
        return out


def empty_field(voxel_m: float) -> DenseField:
    """A field with no voxels."""
    return DenseField(np.zeros(3, np.int64), np.zeros((1, 1, 1), bool), np.full((1, 1, 1), np.nan), float(voxel_m))


def dense_field(voxels: VoxelField, pad: int = 0) -> DenseField:
    """The dense form of a sparse :class:`grav_design.grav.VoxelField`.

    Parameters
    ----------
    voxels : grav_design.grav.VoxelField
        Occupied voxels (``GraV.voxel_field``), lattice ``floor(p / voxel_m)``.
    pad : int
        Empty voxels added on every side of the bounding box.
    """
    if len(voxels.index) == 0:
        return empty_field(voxels.voxel_m)
    lo = voxels.index.min(axis=0) - pad
    hi = voxels.index.max(axis=0) + pad
    shape = tuple((hi - lo + 1).tolist())
    rel = tuple((voxels.index - lo).T)
    occupied = np.zeros(shape, bool)
    occupied[rel] = True
    cost = np.full(shape, np.nan)
    cost[rel] = voxels.min_cost
    return DenseField(lo.astype(np.int64), occupied, cost, float(voxels.voxel_m))


def voxelize_dense(
    points: np.ndarray, cost: np.ndarray | None = None, voxel_m: float = DEFAULT_VOXEL_MM / 1000.0, pad: int = 0
) -> DenseField:
    """Dense occupancy of the voxels holding at least one point, straight from the points.

    Same lattice and result as ``dense_field(grav.voxelize(points, cost, voxel_m), pad)``, but
    without sorting the points (millions of points at fine steps).

    Parameters
    ----------
    points : (n, 3) float, metres
    cost : (n,) float, degrees, optional (zeros when absent); each voxel keeps the minimum
    voxel_m : float, metres
    pad : int
        Empty voxels added on every side.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not voxel_m > 0:
        raise GravError(f"the voxel size must be positive, got {voxel_m * 1000:g} mm.")
    if len(pts) == 0:
        return empty_field(voxel_m)
    c = np.zeros(len(pts)) if cost is None else np.asarray(cost, dtype=np.float64).reshape(-1)
    idx = np.floor(pts / voxel_m).astype(np.int64)
    lo = idx.min(axis=0) - pad
    shape = tuple((idx.max(axis=0) + pad - lo + 1).tolist())
    if np.prod(shape, dtype=np.float64) > 5e8:
        raise GravError(f"the points span {np.prod(shape, dtype=np.float64):.2g} voxels; use a larger voxel size.")
    flat = np.ravel_multi_index(tuple((idx - lo).T), shape)
    cmin = np.full(int(np.prod(shape)), np.inf)
    np.minimum.at(cmin, flat, c)
    cmin = cmin.reshape(shape)
    occupied = np.isfinite(cmin)
    cmin[~occupied] = np.nan
    return DenseField(lo.astype(np.int64), occupied, cmin, float(voxel_m))


def repad(field: DenseField, pad: int) -> DenseField:
    """The same voxel set cropped to its bounding box plus ``pad`` empty voxels each side."""
    if field.count == 0:
        return empty_field(field.voxel_m)
    nz = np.argwhere(field.occupied)
    lo, hi = nz.min(axis=0), nz.max(axis=0) + 1
    sl = tuple(slice(a, b) for a, b in zip(lo, hi))
    occ = np.pad(field.occupied[sl], pad, constant_values=False)
    cost = np.pad(field.cost[sl], pad, constant_values=np.nan)
    return DenseField(field.origin + lo - pad, occ, cost, field.voxel_m)


def close_field(field: DenseField, radius_m: float, fill_holes: bool = True, keep_out=None) -> DenseField:
    """Morphological closing with a Euclidean ball, then filling of enclosed cavities.

    Parameters
    ----------
    field : DenseField
        Occupied field.
    radius_m : float
        Ball radius, metres; 0 skips the closing.
    fill_holes : bool
        Fill empty regions fully enclosed by the field.
    keep_out : callable, optional
        ``keep_out(points (n, 3) m) -> (n,) bool``: voxels whose centres it marks are removed
        from the voxels the closing adds (e.g. the object's interior, ``obstruct`` blockers).

    Returns
    -------
    DenseField
        Contains every voxel of ``field``; added voxels take the cost of the nearest
        originally occupied voxel. The result is made well-composed (:func:`well_composed`)
        so that its marching-cubes surface is a closed 2-manifold.
    """
    if field.count == 0:
        return field
    s = field.voxel_m
    r_vox = max(0.0, float(radius_m) / s)
    pad = int(np.ceil(r_vox)) + 2
    f = repad(field, pad)
    occ = f.occupied
    closed = occ.copy()
    if r_vox > 0:
        # dilation: voxels within r of an occupied one; erosion: keep voxels whose distance to
        # the complement of the dilation exceeds r. Exact Euclidean ball via distance transforms.
        dilated = ndimage.distance_transform_edt(~occ) <= r_vox
        closed = ndimage.distance_transform_edt(dilated) > r_vox
        closed |= occ
    if fill_holes:
        closed = ndimage.binary_fill_holes(closed)
    added = closed & ~occ
    if keep_out is not None and added.any():
        idx = np.argwhere(added)
        centres = (idx + f.origin + 0.5) * s
        drop = np.asarray(keep_out(centres), bool)
        if drop.any():
            closed[tuple(idx[drop].T)] = False
    cost = f.cost.copy()
    if (closed & ~occ).any():
        _, nearest = ndimage.distance_transform_edt(~occ, return_indices=True)
        fill = closed & ~occ
        cost[fill] = f.cost[tuple(n[fill] for n in nearest)]
    cost[~closed] = np.nan
    return well_composed(DenseField(f.origin, closed, cost, s))


def _critical_fix(occ: np.ndarray) -> bool:
    """One pass of well-composedness repair in place; True if a voxel was added."""
    changed = False
    n = occ.ndim
    # 2-D critical squares: two diagonal voxels set, the other two empty (in each plane).
    for ax0 in range(n):
        for ax1 in range(ax0 + 1, n):

            def sl(d0, d1, ax0=ax0, ax1=ax1):
                idx = [slice(None)] * n
                idx[ax0] = slice(d0, occ.shape[ax0] - 1 + d0)
                idx[ax1] = slice(d1, occ.shape[ax1] - 1 + d1)
                return tuple(idx)

            a, b, c, d = occ[sl(0, 0)], occ[sl(1, 0)], occ[sl(0, 1)], occ[sl(1, 1)]
            m1 = a & d & ~b & ~c
            m2 = b & c & ~a & ~d
            if m1.any() or m2.any():
                changed = True
                occ[sl(1, 0)] |= m1
                occ[sl(0, 1)] |= m1
                occ[sl(0, 0)] |= m2
                occ[sl(1, 1)] |= m2
    # 3-D critical cubes: two antipodal corners alone (set or empty) in a 2x2x2 block.
    corners = [(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)]

    def cs(c):
        return tuple(slice(o, occ.shape[ax] - 1 + o) for ax, o in enumerate(c))

    blocks = {c: occ[cs(c)].copy() for c in corners}
    total = sum(v.astype(np.int8) for v in blocks.values())
    for c in corners[:4]:
        o = (1 - c[0], 1 - c[1], 1 - c[2])  # the antipodal corner
        alone = (total == 2) & blocks[c] & blocks[o]
        holes = (total == 6) & ~blocks[c] & ~blocks[o]
        if alone.any():
            changed = True
            # join the two corners along a face-connected path c -> p1 -> p2 -> o
            p1 = (o[0], c[1], c[2])
            p2 = (o[0], o[1], c[2])
            occ[cs(p1)] |= alone
            occ[cs(p2)] |= alone
        if holes.any():
            changed = True
            occ[cs(c)] |= holes
    return changed


def well_composed(field: DenseField, max_passes: int = 50) -> DenseField:
    """Add the fewest-effort voxels that make the set well-composed (manifold surface).

    A voxel set is well-composed when no 2x2 square holds exactly two diagonal voxels and no
    2x2x2 block holds two antipodal corners alone (set or empty); marching cubes on such a set
    gives a 2-manifold, watertight surface. Voxels are only ever added (each critical square
    gets its two empty voxels), so the repaired set contains the original; added voxels take
    the cost of the nearest original voxel.
    """
    if field.count == 0:
        return field
    f = repad(field, 1)
    occ = f.occupied.copy()
    for _ in range(max_passes):
        if not _critical_fix(occ):
            break
    added = occ & ~f.occupied
    if not added.any():
        return f
    cost = f.cost.copy()
    _, nearest = ndimage.distance_transform_edt(~f.occupied, return_indices=True)
    cost[added] = f.cost[tuple(n[added] for n in nearest)]
    return DenseField(f.origin, occ, cost, f.voxel_m)


def union(fields: list[DenseField]) -> DenseField:
    """Union of fields of one voxel size; the cost is the minimum over the fields."""
    fields = [f for f in fields if f.count]
    if not fields:
        return empty_field(DEFAULT_VOXEL_MM / 1000.0)
    s = fields[0].voxel_m
    if any(abs(f.voxel_m - s) > 1e-12 for f in fields):
        raise GravError("cannot combine voxel fields of different voxel sizes.")
    lo = np.min([f.origin for f in fields], axis=0)
    hi = np.max([f.origin + np.array(f.occupied.shape) for f in fields], axis=0)
    shape = tuple((hi - lo).tolist())
    occ = np.zeros(shape, bool)
    cost = np.full(shape, np.inf)
    for f in fields:
        sl = tuple(slice(o, o + n) for o, n in zip(f.origin - lo, f.occupied.shape))
        occ[sl] |= f.occupied
        c = np.where(f.occupied, f.cost, np.inf)
        cost[sl] = np.fmin(cost[sl], c)
    cost[~occ] = np.nan
    return DenseField(lo, occ, cost, s)


def aligned(a: DenseField, b: DenseField) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Both fields on their common bounding grid: (occ_a, occ_b, cost_a, cost_b)."""
    if abs(a.voxel_m - b.voxel_m) > 1e-12:
        raise GravError("cannot compare voxel fields of different voxel sizes.")
    lo = np.minimum(a.origin, b.origin)
    hi = np.maximum(a.origin + np.array(a.occupied.shape), b.origin + np.array(b.occupied.shape))
    shape = tuple((hi - lo).tolist())
    out = []
    for f in (a, b):
        occ = np.zeros(shape, bool)
        cost = np.full(shape, np.nan)
        sl = tuple(slice(o, o + n) for o, n in zip(f.origin - lo, f.occupied.shape))
        occ[sl] = f.occupied
        cost[sl] = f.cost
        out.append((occ, cost))
    return out[0][0], out[1][0], out[0][1], out[1][1]
