"""Widget placement, the instance and its result: candidate thinning, ``PlacementProblem``, ``PlacementResult``.

See :mod:`solvers.placement` for the problem and its formulation."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from solvers.geometry import farthest_point_order

COINCIDENT = 1e-9  # two candidates closer than this are the same place

# widget -> candidate index (-1 = unplaced): a list or an int array
Assignment = Sequence[int] | np.ndarray


# ----------------------------------------------------------------------------- candidates
def voxel_min_cost(points: np.ndarray, cost: np.ndarray, voxel: float) -> np.ndarray:
    """Indices of the lowest-cost point in every occupied voxel of side ``voxel``.

    Parameters
    ----------
    points : (n, 3) float
    cost : (n,) float
    voxel : float, > 0, same unit as ``points``

    Returns
    -------
    (k,) int64 indices into ``points``, sorted by voxel (deterministic; ties → lowest index).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros(0, np.int64)
    key = np.floor(pts / voxel).astype(np.int64)
    order = np.lexsort((np.arange(len(pts)), np.asarray(cost, dtype=np.float64), key[:, 2], key[:, 1], key[:, 0]))
    k = key[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = np.any(k[1:] != k[:-1], axis=1)
    return order[first].astype(np.int64)


def farthest_point_sample(points: np.ndarray, k: int, start: int = 0) -> np.ndarray:
    """Deterministic farthest-point sampling: ``k`` indices spread evenly over ``points``.

    Starts at ``start`` and repeatedly adds the point farthest from the chosen set (ties → the
    lowest index). Returns all indices when ``k >= n``. O(k n) in a compiled loop (:func:`solvers.geometry.farthest_point_order`).
    """
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    if k >= n:
        return np.arange(n, dtype=np.int64)
    if k <= 0:
        return np.zeros(0, np.int64)
    return np.sort(farthest_point_order(pts, int(k), int(start)))


# ------------------------------------------------------------------------------- problem
@dataclass
class PlacementProblem:
    """A placement instance (see the module docstring).

    Attributes
    ----------
    positions : (C, 3) float
    allowed : list of (n_w,) int64, candidate indices per widget
    coef : list of (n_w,) float64, objective coefficient per allowed candidate
    min_dist : (W, W) float64, required centre distance per widget pair
    order : list of (before, after, axis (3,), gap)
    names : list of str, widget names (for messages)
    """

    positions: np.ndarray
    allowed: list
    coef: list
    min_dist: np.ndarray
    order: list = field(default_factory=list)
    names: list[str] | None = None
    shadow_points: np.ndarray | None = None
    shadow_owner: np.ndarray | None = None
    shadow_dist: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
        self.allowed = [np.asarray(a, dtype=np.int64).reshape(-1) for a in self.allowed]
        self.coef = [np.asarray(c, dtype=np.float64).reshape(-1) for c in self.coef]
        W = len(self.allowed)
        if len(self.coef) != W:
            raise ValueError("allowed and coef must have one entry per widget")
        for a, c in zip(self.allowed, self.coef):
            if len(a) != len(c):
                raise ValueError("each widget needs one coefficient per allowed candidate")
        self.min_dist = np.asarray(self.min_dist, dtype=np.float64).reshape(W, W)
        order = []
        for b, a, axis, gap in self.order:
            ax = np.asarray(axis, dtype=np.float64).reshape(3)
            norm = np.linalg.norm(ax)
            if norm == 0:
                raise ValueError("an order axis must not be zero")
            order.append((int(b), int(a), ax / norm, float(gap)))
        self.order = order
        if self.names is None:
            self.names = [f"widget {i}" for i in range(W)]
        self._trees: dict = {}
        self._pair_cache: dict = {}
        self._init_shadows()

    def _init_shadows(self) -> None:
        W = len(self.allowed)
        pts = (
            np.zeros((0, 3))
            if self.shadow_points is None
            else np.asarray(self.shadow_points, np.float64).reshape(-1, 3)
        )
        own = (
            np.zeros(0, np.int64) if self.shadow_owner is None else np.asarray(self.shadow_owner, np.int64).reshape(-1)
        )
        if len(own) != len(pts):
            raise ValueError("shadow_points and shadow_owner must have the same length")
        dist = np.zeros(W) if self.shadow_dist is None else np.asarray(self.shadow_dist, np.float64).reshape(-1)
        if len(dist) != W:
            raise ValueError("shadow_dist needs one radius per widget")
        order = np.argsort(own, kind="stable")
        self.shadow_points, self.shadow_owner, self.shadow_dist = pts[order], own[order], dist
        self._sh_tree = cKDTree(self.shadow_points) if len(pts) else None

    @property
    def has_shadows(self) -> bool:
        return self._sh_tree is not None and bool(np.any(self.shadow_radii > 0))

    @property
    def shadow_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(shadow_points, shadow_owner, shadow_dist)`` as arrays (``__post_init__`` sets all three)."""
        pts, own, dist = self.shadow_points, self.shadow_owner, self.shadow_dist
        assert pts is not None and own is not None and dist is not None, "shadows are set by __post_init__"
        return pts, own, dist

    @property
    def shadow_radii(self) -> np.ndarray:
        """(W,) float: ``shadow_dist`` as an array (zeros when the problem has no shadows)."""
        return self.shadow_arrays[2]

    def shadows_of(self, cands) -> tuple[np.ndarray, np.ndarray]:
        """Shadow points of the given candidates and, per point, the position of its owner in ``cands``."""
        cands = np.asarray(cands, dtype=np.int64).reshape(-1)
        if not self.has_shadows or len(cands) == 0:
            return np.zeros((0, 3)), np.zeros(0, np.int64)
        shadow_points, shadow_owner, _ = self.shadow_arrays
        lo = np.searchsorted(shadow_owner, cands, side="left")
        hi = np.searchsorted(shadow_owner, cands, side="right")
        cnt = hi - lo
        if cnt.sum() == 0:
            return np.zeros((0, 3)), np.zeros(0, np.int64)
        which = np.repeat(np.arange(len(cands)), cnt)
        idx = np.repeat(lo - np.concatenate([[0], np.cumsum(cnt)[:-1]]), cnt) + np.arange(int(cnt.sum()))
        return shadow_points[idx], which

    @property
    def n_widgets(self) -> int:
        return len(self.allowed)

    def subset(self, widgets: Sequence[int]) -> "PlacementProblem":
        """The instance restricted to some widgets (order constraints among them kept)."""
        ws = list(widgets)
        remap = {w: i for i, w in enumerate(ws)}
        names = self.names if self.names is not None else [f"widget {i}" for i in range(self.n_widgets)]
        return PlacementProblem(
            positions=self.positions,
            allowed=[self.allowed[w] for w in ws],
            coef=[self.coef[w] for w in ws],
            min_dist=self.min_dist[np.ix_(ws, ws)],
            order=[(remap[b], remap[a], ax, g) for b, a, ax, g in self.order if b in remap and a in remap],
            names=[names[w] for w in ws],
            shadow_points=self.shadow_points,
            shadow_owner=self.shadow_owner,
            shadow_dist=self.shadow_radii[ws] if len(ws) else np.zeros(0),
        )

    def replace(self, **changes) -> "PlacementProblem":
        """A copy with some fields changed (e.g. ``min_dist``, ``order``); shadows kept unless given.

        The same as ``dataclasses.replace(problem, **changes)`` (the copy is validated again).
        """
        return dataclasses.replace(self, **changes)

    def tree(self, w: int) -> cKDTree:
        """KD-tree of widget ``w``'s allowed candidate positions (cached)."""
        t = self._trees.get(w)
        if t is None:
            # widgets with the same candidates share one tree (many identical widgets are common)
            key = ("same", len(self.allowed[w]), hash(self.allowed[w].tobytes()))
            t = self._trees.get(key)
            if t is None:
                t = cKDTree(self.positions[self.allowed[w]])
                self._trees[key] = t
            self._trees[w] = t
        return t

    def conflict_radius(self, w: int, v: int) -> float:
        return max(float(self.min_dist[w, v]), COINCIDENT)

    def blocked_by(self, w: int, v: int, cand: int) -> np.ndarray:
        """(n_w,) bool: which of ``w``'s allowed candidates conflict with ``v`` placed on ``cand``."""
        return self.blocked_by_many(w, [v], [cand])

    def blocked_by_many(self, w: int, vs: Sequence[int] | np.ndarray, cands: Sequence[int] | np.ndarray) -> np.ndarray:
        """(n_w,) bool: ``w``'s allowed candidates that conflict with any widget ``vs[i]`` on ``cands[i]``.

        One batched KD-tree query per kind of conflict (distance, same candidate, shadows), a
        loop only over the order rules that involve ``w``.
        """
        n = len(self.allowed[w])
        mask = np.zeros(n, dtype=bool)
        vs = np.asarray(vs, dtype=np.int64).reshape(-1)
        cands = np.asarray(cands, dtype=np.int64).reshape(-1)
        if n == 0 or len(vs) == 0:
            return mask
        aw = self.allowed[w]
        P = self.positions[cands]
        r = np.maximum(self.min_dist[w, vs], COINCIDENT)
        tree = self.tree(w)
        hits = tree.query_ball_point(P, r * (1 - 1e-12))
        sizes = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
        if sizes.sum():
            sel = np.concatenate([np.asarray(h, dtype=np.int64) for h in hits if len(h)])
            src = np.repeat(np.arange(len(P)), sizes)
            d = np.linalg.norm(self.positions[aw[sel]] - P[src], axis=1)
            mask[sel[d < r[src]]] = True
        mask |= np.isin(aw, cands)
        if self.has_shadows:
            shadow_points, shadow_owner, shadow_dist = self.shadow_arrays
            # (a) the placed widgets' shadows near w's candidates
            rw = float(shadow_dist[w])
            if rw > 0:
                pts, _ = self.shadows_of(cands)
                if len(pts):
                    for h, p in zip(tree.query_ball_point(pts, rw * (1 - 1e-12)), pts):
                        if h:
                            h = np.asarray(h, dtype=np.int64)
                            d = np.linalg.norm(self.positions[aw[h]] - p, axis=1)
                            mask[h[d < rw]] = True
            # (b) w's candidates whose shadows lie near a placed widget
            rv = shadow_dist[vs]
            on = rv > 0
            if on.any() and self._sh_tree is not None:  # has_shadows: the tree exists
                owners = []
                for h, p, rr in zip(self._sh_tree.query_ball_point(P[on], rv[on] * (1 - 1e-12)), P[on], rv[on]):
                    if h:
                        h = np.asarray(h, dtype=np.int64)
                        d = np.linalg.norm(shadow_points[h] - p, axis=1)
                        owners.append(shadow_owner[h[d < rr]])
                if owners:
                    mask |= np.isin(aw, np.concatenate(owners))
        if self.order:
            proj = self.positions[aw]
            for b, a, ax, gap in self.order:
                for v, c in zip(vs.tolist(), cands.tolist()):
                    p = self.positions[c]
                    if b == w and a == v:  # w before v: (p_v - p_w).ax >= gap
                        mask |= (p @ ax - proj @ ax) < gap - 1e-12
                    elif b == v and a == w:  # v before w: (p_w - p_v).ax >= gap
                        mask |= (proj @ ax - p @ ax) < gap - 1e-12
        return mask

    def violations(self, assign: Assignment, limit: int | None = None) -> list[tuple[int, int, str]]:
        """Violated pair constraints of an assignment (widget → candidate index, -1 = unplaced).

        Kinds: ``"spacing"`` (too close or the same candidate), ``"comovement"`` (a widget inside
        another's shadow), ``"order"``. Found with KD-tree queries (no loop over all pairs).
        With ``limit``, at most about that many spacing / co-movement violations are listed
        (enough to tell that there are many).
        """
        assign = np.asarray(assign, dtype=np.int64).reshape(-1)
        placed = np.flatnonzero(assign >= 0)
        found: set[tuple[int, int, str]] = set()
        if len(placed) >= 2:
            P = self.positions[assign[placed]]
            tree = cKDTree(P)
            rmax = max(float(self.min_dist[np.ix_(placed, placed)].max(initial=0.0)), COINCIDENT)
            pairs = tree.query_pairs(rmax, output_type="ndarray")
            if len(pairs):
                i, j = pairs[:, 0], pairs[:, 1]
                w, v = placed[i], placed[j]
                d = np.linalg.norm(P[i] - P[j], axis=1)
                rad = np.maximum(self.min_dist[w, v], COINCIDENT)
                bad = (d < rad) | (assign[w] == assign[v])
                a, b = np.minimum(w[bad], v[bad]), np.maximum(w[bad], v[bad])
                if limit is not None:
                    a, b = a[:limit], b[:limit]
                found.update(zip(a.tolist(), b.tolist(), itertools.repeat("spacing")))
            if self.has_shadows and (limit is None or len(found) < limit):
                pts, which = self.shadows_of(assign[placed])
                rs = self.shadow_radii[placed]
                if len(pts) and rs.max() > 0:
                    for k, h in enumerate(tree.query_ball_point(pts, float(rs.max()))):
                        owner = int(placed[which[k]])
                        for j in h:
                            v = int(placed[j])
                            if v != owner and np.linalg.norm(P[j] - pts[k]) < rs[j]:
                                pair = (min(owner, v), max(owner, v))
                                if (pair[0], pair[1], "spacing") not in found:
                                    found.add((pair[0], pair[1], "comovement"))
        out = sorted(found)
        pos = self.positions
        for b, a, ax, gap in self.order:
            cb, ca = assign[b], assign[a]
            if cb >= 0 and ca >= 0 and (pos[ca] - pos[cb]) @ ax < gap - 1e-9:
                out.append((b, a, "order"))
        return out

    def value(self, assign: Assignment) -> float:
        """Objective of an assignment (unplaced widgets contribute nothing)."""
        total = 0.0
        for w, c in enumerate(assign):
            if c >= 0:
                k = np.flatnonzero(self.allowed[w] == c)
                total += float(self.coef[w][k[0]])
        return total


@dataclass(frozen=True)
class PlacementResult:
    """Outcome of a placement solve.

    Attributes
    ----------
    assign : (W,) int64, candidate index per widget, -1 where nothing was placed
    feasible : bool, every widget placed and every constraint satisfied
    objective : float or None
    optimal : bool, proven optimal (within ``gap``)
    gap : float or None, relative optimality gap ``(objective - bound) / max(|objective|, 1e-9)``
    bound : float or None, proven lower bound on the optimum
    seconds : float
    method : str, "milp", "heuristic" or "none"
    status : str, a short description
    iterations : int, MILP rounds (row generation)
    pairs_kept : int, (widget, candidate) pairs left after bound pruning
    lp_fixed : int, pairs dropped by reduced-cost fixing
    lazy : bool, the star rows were generated lazily (too many to build up front)
    """

    assign: np.ndarray
    feasible: bool
    objective: float | None
    optimal: bool
    gap: float | None
    bound: float | None
    seconds: float
    method: str
    status: str
    iterations: int = 0
    pairs_kept: int = 0
    lp_fixed: int = 0
    lazy: bool = False


def propagate_order(problem: PlacementProblem) -> list[np.ndarray]:
    """Per widget, the allowed-candidate positions (indices into ``allowed[w]``) consistent with the order rules.

    Bounds propagation to a fixpoint: for ``before -> after`` along ``axis`` with ``gap``, an
    ``after`` candidate needs ``proj >= min(proj of before) + gap`` and a ``before`` candidate
    needs ``proj <= max(proj of after) - gap``. Exact: removed candidates are in no feasible
    layout. An empty array means the instance is infeasible.
    """
    keep = [np.arange(len(a)) for a in problem.allowed]
    if not problem.order:
        return keep
    changed = True
    while changed:
        changed = False
        for b, a, ax, gap in problem.order:
            if len(keep[a]) == 0 or len(keep[b]) == 0:
                return keep
            pa = problem.positions[problem.allowed[a][keep[a]]] @ ax
            pb = problem.positions[problem.allowed[b][keep[b]]] @ ax
            ka = pa >= pb.min() + gap - 1e-12
            kb = pb <= pa.max() - gap + 1e-12
            if not ka.all():
                keep[a] = keep[a][ka]
                changed = True
            if not kb.all():
                keep[b] = keep[b][kb]
                changed = True
    return keep
