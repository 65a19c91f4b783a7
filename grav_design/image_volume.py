"""The GraV's volume: the volume of the fingertip image of the reachable joint region.

A finger's GraV is the image, under the fingertip map, of a connected region of its joint
space that the flood fill sampled on the lattice ``q = q_grasp + k * step``. The points alone
are a sample of that solid whose density depends on the step (at 10° a fingertip moves about
14 mm between neighbouring configurations), so counting occupied voxels measures the sampling
more than the hand. This module measures the solid:

1. The lattice index ``k`` of every point is read back from its stored joint angles.
2. Each reachable node owns the joint cell ``k + [a, b]`` (in steps, ``a_i = -1/2``,
   ``b_i = 1/2``: half-way to its neighbours; clipped to the finger's range of motion, which
   the simulator records as ``lattice_range_deg``; a locked joint has an empty range). Half a
   step is also where the boundary is put between a reachable node and an unreachable one
   (a collision or a joint limit), which is first-order unbiased.
3. The tip map is linearised at the node: its derivative along each lattice axis is the
   central difference of the neighbouring nodes' tips (one-sided where only one neighbour is
   reachable, zero where none is). The cell's image is then a zonotope (the image of a box
   under a linear map), and :func:`solvers.volume.zonotope_voxels` marks the voxels whose
   centres it contains.
4. The volume is the number of marked voxels (default 2 mm) times the voxel volume: per
   finger (the union over its elements) and for the hand (the union over its fingers).

Errors (docs/simulation.md "Volume" has the measurements): the linearisation misplaces the
image of a cell by second-order terms (about ``R (step/2)^2 / 2``, 0.3 mm for a 80 mm
lever at 10°); the half-step boundary misplaces a collision boundary by at most half a step
(its error is of either sign and averages out to first order); and counting voxel centres
measures the image with an error of a fraction of a voxel over its surface, of either sign
(not the +half-voxel bias of occupied voxels). Thumb-to-finger pinch targets are not part of
any finger's volume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grav_design.errors import GravError
from grav_design.names import FINGER_DOFS, FINGERS, POINT_ELEMENTS

#: The ``volume_method`` of every GraV volume (info, analyze, compare, the demo, batches, the server).
VOLUME_METHOD = (
    "image volume: per reachable lattice node, the fingertip image of its joint cell (half a step each "
    "way, clipped to the range of motion) linearised from the neighbouring nodes' tips, as a zonotope; "
    "voxel centres (2 mm) inside the union, per finger and for the hand (docs/simulation.md#volume)"
)
#: Largest dense neighbour table (lattice nodes) before the lookup falls back to a binary search.
MAX_DENSE_LOOKUP = 1 << 25
_OPPOSITION = POINT_ELEMENTS.index("opposition")


@dataclass(frozen=True)
class ImageGrid:
    """One finger's image on the voxel lattice ``floor(p / voxel_m)``.

    Attributes
    ----------
    origin : (3,) int64
        Lattice index of ``cost[0, 0, 0]``.
    cost : (nx, ny, nz) float64
        Smallest cost (deg) of the cells whose image covers the voxel centre; ``inf`` outside.
    voxel_m : float
    lattice : bool
        False when the finger's points do not sit on distinct nodes of a joint lattice (a GraV
        put together by hand): the grid then holds the occupied voxels of the points.
    """

    origin: np.ndarray
    cost: np.ndarray
    voxel_m: float
    lattice: bool = True

    @property
    def count(self) -> int:
        return int(np.count_nonzero(np.isfinite(self.cost)))

    @property
    def volume_cm3(self) -> float:
        return self.count * (self.voxel_m * 100.0) ** 3


class NotALattice(ValueError):
    """The points of one finger and element do not sit on distinct lattice nodes."""


def _neighbours(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, d) row indices of the lattice neighbours k + e_i (plus) and k - e_i (minus), -1 if
    absent, by a binary search over the nodes' keys (for a lattice box too large for a dense
    table); :class:`NotALattice` when two rows share a node."""
    n, d = k.shape
    lo = k.min(axis=0)
    rel = k - lo
    dims = rel.max(axis=0) + 1
    strides = np.ones(d, np.int64)
    for i in range(d - 2, -1, -1):
        strides[i] = strides[i + 1] * dims[i + 1]
    key = rel @ strides
    plus = np.full((n, d), -1, np.int64)
    minus = np.full((n, d), -1, np.int64)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    if n > 1 and not np.all(sk[1:] != sk[:-1]):
        raise NotALattice("two points share a lattice node")
    for i in range(d):
        for out, sign in ((plus, 1), (minus, -1)):
            want = key + sign * strides[i]
            pos = np.minimum(np.searchsorted(sk, want), n - 1)
            hit = sk[pos] == want
            ok = hit & (rel[:, i] + sign >= 0) & (rel[:, i] + sign < dims[i])
            out[ok, i] = order[pos[ok]]
    return plus, minus


def cell_zonotopes(
    k: np.ndarray, points: np.ndarray, t_lo: np.ndarray | None = None, t_hi: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (n, 3), half-generators (n, d, 3) and the bounding box (6,) (lower, upper corner,
    metres) of the linearised images of lattice cells.

    Parameters
    ----------
    k : (n, d) int
        Distinct lattice nodes (one point each).
    points : (n, 3) float
        Their images (fingertip positions), metres.
    t_lo, t_hi : (d,) float, optional
        The continuous range of each axis in steps, in the coordinates of ``k`` (node ``k`` has
        the cell ``[max(k - 1/2, t_lo), min(k + 1/2, t_hi)]``); default unbounded (half a step
        beyond the outermost nodes).
    """
    from solvers.volume import lattice_cells, lattice_cells_dense  # lazy: kernels module, 50 ms import (issue 18)

    k = np.ascontiguousarray(k, np.int64)
    pts = np.ascontiguousarray(points, np.float64)
    d = k.shape[1]
    lo = np.full(d, -np.inf) if t_lo is None else np.ascontiguousarray(t_lo, np.float64)
    hi = np.full(d, np.inf) if t_hi is None else np.ascontiguousarray(t_hi, np.float64)
    if len(k) == 0:
        return lattice_cells(pts, k, np.zeros((0, d), np.int64), np.zeros((0, d), np.int64), lo, hi)
    kmin = k.min(axis=0)
    dims = k.max(axis=0) - kmin + 1
    if float(np.prod(dims.astype(np.float64))) <= MAX_DENSE_LOOKUP:
        centres, gens, box, ok = lattice_cells_dense(pts, k, kmin, dims, lo, hi)
        if not ok:
            raise NotALattice("two points share a lattice node")
        return centres, gens, box
    plus, minus = _neighbours(k)
    return lattice_cells(pts, k, plus, minus, lo, hi)


def rasterise(
    centres: np.ndarray, gens: np.ndarray, cost: np.ndarray, voxel_m: float, box: np.ndarray | None = None
) -> ImageGrid:
    """The voxels (lattice ``floor(p / voxel_m)``) whose centres lie in at least one zonotope
    (``box``: their bounding box, lower and upper corner, metres; computed when not given)."""
    from solvers.volume import zonotope_voxels  # lazy: kernels module, 50 ms import (issue 18)

    if not voxel_m > 0:
        raise GravError(f"the voxel size must be positive, got {voxel_m * 1000:g} mm.")
    c = np.ascontiguousarray(centres, np.float64)
    g = np.ascontiguousarray(gens, np.float64)
    if len(c) == 0:
        return ImageGrid(np.zeros(3, np.int64), np.full((1, 1, 1), np.inf), float(voxel_m))
    if box is None:
        ext = np.abs(g).sum(axis=1)
        box = np.concatenate([(c - ext).min(axis=0), (c + ext).max(axis=0)])
    lo = np.floor(np.asarray(box[:3]) / voxel_m).astype(np.int64)
    hi = np.floor(np.asarray(box[3:]) / voxel_m).astype(np.int64)
    origin = lo
    dims = [int(x) for x in hi - lo + 1]
    if float(np.prod(np.asarray(dims, np.float64))) > 5e8:
        raise GravError(f"the GraV spans {np.prod(np.asarray(dims, np.float64)):.2g} voxels; use a larger voxel size.")
    cost = np.ascontiguousarray(cost, np.float64)
    out = zonotope_voxels(
        c,
        g,
        cost,
        np.arange(len(cost), dtype=np.int64),
        int(origin[0]),
        int(origin[1]),
        int(origin[2]),
        dims[0],
        dims[1],
        dims[2],
        float(voxel_m),
    )
    return ImageGrid(origin, out.reshape(dims), float(voxel_m))


def _range_steps(grav, finger: str, ref: np.ndarray, step: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The finger's recorded joint range (``lattice_range_deg``) in steps relative to ``ref``."""
    stats = grav.metadata.get("fingers", {})
    stats = stats.get(finger, {}) if isinstance(stats, dict) else {}
    rng = stats.get("lattice_range_deg") if isinstance(stats, dict) else None
    try:
        lo, hi = (np.radians(np.asarray(r, np.float64)) for r in rng)  # type: ignore[union-attr]
        if lo.shape != ref.shape or hi.shape != ref.shape:
            raise ValueError
    except (TypeError, ValueError):
        return None, None  # written before the range was recorded: half a step beyond the outer nodes
    return (lo - ref) / step, (hi - ref) / step


def finger_zonotopes(grav, finger: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Centres (n, 3), half-generators (n, 5, 3), costs (n,) and bounding box (6,) of one
    finger's cells, all elements."""
    step_deg = grav.step_deg
    if not step_deg or step_deg <= 0:
        raise GravError("this GraV has no joint step ('step_deg'), so its volume cannot be computed.")
    from solvers.volume import lattice_nodes  # lazy: kernels module, 50 ms import (issue 18)

    step = math.radians(step_deg)
    sl = FINGER_DOFS[finger]
    fm = (grav.finger == FINGERS.index(finger)) & (grav.element != _OPPOSITION)
    cs, gs, costs, boxes = [], [], [], []
    width = sl.stop - sl.start
    angles = np.ascontiguousarray(grav.joint_angles, np.float32)
    for e in np.unique(grav.element[fm]):
        m = fm & (grav.element == e)
        rows = np.flatnonzero(m)
        pts = grav.points[rows]
        ref = angles[rows[0], sl].astype(np.float64)
        k = lattice_nodes(angles, rows, sl.start, width, ref, step)
        t_lo, t_hi = _range_steps(grav, finger, ref, step)
        c, g, box = cell_zonotopes(k, pts, t_lo, t_hi)
        boxes.append(box)
        if g.shape[1] < width:
            g = np.concatenate([g, np.zeros((len(g), width - g.shape[1], 3))], axis=1)
        cs.append(c)
        gs.append(g)
        costs.append(grav.cost[rows])
    if not cs:
        return np.zeros((0, 3)), np.zeros((0, width, 3)), np.zeros(0), np.array([np.inf] * 3 + [-np.inf] * 3)
    bx = np.array(boxes)
    box = np.concatenate([bx[:, :3].min(axis=0), bx[:, 3:].max(axis=0)])
    if len(cs) == 1:
        return cs[0], gs[0], costs[0], box
    return np.concatenate(cs), np.concatenate(gs), np.concatenate(costs), box


def finger_images(grav, voxel_m: float, fingers=None) -> dict[str, ImageGrid]:
    """Per finger (default: every finger with points), its image on the voxel lattice."""
    names = list(grav.fingers) if fingers is None else list(fingers)
    out = {}
    for f in names:
        if f not in FINGERS:
            raise GravError(f"unknown finger '{f}'; fingers are {', '.join(FINGERS)}.")
        try:
            c, g, cost, box = finger_zonotopes(grav, f)
        except NotALattice:
            out[f] = occupied_grid(grav.points[grav.finger_mask(f)], grav.cost[grav.finger_mask(f)], voxel_m)
            continue
        out[f] = rasterise(c, g, cost, voxel_m, box)
    return out


def occupied_grid(points: np.ndarray, cost: np.ndarray, voxel_m: float) -> ImageGrid:
    """The voxels holding at least one point (minimum cost), as an :class:`ImageGrid`."""
    if len(points) == 0:
        return ImageGrid(np.zeros(3, np.int64), np.full((1, 1, 1), np.inf), float(voxel_m), False)
    idx = np.floor(np.asarray(points, np.float64) / voxel_m).astype(np.int64)
    lo = idx.min(axis=0)
    shape = tuple((idx.max(axis=0) - lo + 1).tolist())
    grid = np.full(shape, np.inf)
    np.minimum.at(grid, tuple((idx - lo).T), np.asarray(cost, np.float64))
    return ImageGrid(lo, grid, float(voxel_m), False)


def union_count(grids: list[ImageGrid]) -> int:
    """Voxels covered by at least one of the grids (one voxel size)."""
    grids = [gr for gr in grids if gr.count]
    if not grids:
        return 0
    lo = np.min([gr.origin for gr in grids], axis=0)
    hi = np.max([gr.origin + np.array(gr.cost.shape) for gr in grids], axis=0)
    occ = np.zeros(tuple((hi - lo).tolist()), bool)
    for gr in grids:
        sl = tuple(slice(o, o + s) for o, s in zip(gr.origin - lo, gr.cost.shape))
        occ[sl] |= np.isfinite(gr.cost)
    return int(np.count_nonzero(occ))


def volumes_cm3(grav, voxel_m: float) -> tuple[dict[str, float], list[str]]:
    """``{finger: cm3, ..., "hand": cm3}`` of a GraV's image (the hand: union of the fingers),
    and the fingers whose points sit on no joint lattice (counted as occupied voxels)."""
    grids = finger_images(grav, voxel_m)
    v = (voxel_m * 100.0) ** 3
    out = {f: gr.count * v for f, gr in grids.items()}
    out["hand"] = union_count(list(grids.values())) * v
    return out, [f for f, gr in grids.items() if not gr.lattice]
