"""Widget placement as a conflict-constrained assignment: exact MILP (cvxpy + HiGHS) and heuristic.

The problem (arrays only; units are whatever the caller uses consistently, the layout module
uses metres):

* ``positions`` (C, 3): candidate centres.
* widget ``w`` may sit on the candidates ``allowed[w]`` (int array into ``positions``) at the
  objective coefficient ``coef[w]`` (same length, >= 0 is not required).
* ``min_dist`` (W, W): widgets ``w`` and ``v`` conflict when their centres are closer than
  ``min_dist[w, v]`` (strictly), or sit on the same candidate / the same point (one widget per
  candidate).
* ``order``: tuples ``(w_before, w_after, axis (3,), gap)`` meaning
  ``(p_after - p_before) . axis >= gap`` (axis is normalised here).
* optional *shadows* (co-movement): points ``shadow_points`` (S, 3) owned by candidates
  ``shadow_owner`` (S,), and a per-widget radius ``shadow_dist`` (W,). A widget ``w`` on candidate
  ``c`` casts the shadows of ``c``; any other widget ``v`` whose centre lies closer than
  ``shadow_dist[v]`` (strictly) to one of them conflicts with ``w`` on ``c``. Shadow conflicts
  enter the same pairwise structure as distance conflicts (star rows, heuristic, checks).

Minimise ``sum_w coef[w][chosen]`` with every widget placed exactly once (``require_all``) or,
for diagnosis, maximise the number of widgets that can be placed at all.

Formulation
-----------
One binary ``x[w, c]`` per allowed (widget, candidate) pair; ``sum_c x[w, c] = 1``; one linear
row per order constraint (``sum_c proj_c x[after, c] - sum_c proj_c x[before, c] >= gap``; exact
because each widget sits on exactly one candidate); and for a widget pair ``(w, v)`` the
*neighbourhood (star) rows*

    x[w, c] + sum_{c' in N_wv(c)} x[v, c'] <= 1       for every candidate c of w,

where ``N_wv(c)`` are the candidates of ``v`` that conflict with ``w`` on ``c``. Each star row is
a clique of the conflict graph (the ``x[v, .]`` are pairwise exclusive because ``v`` is placed
once), so one row replaces ``|N_wv(c)|`` pairwise rows and its LP relaxation is tighter.

*Ball-clique rows* ``sum_w sum_{c' in B(c, r_w)} x[w, c'] <= 1`` (radii ``r_w + r_v <= D_wv``,
see :func:`ball_radii`) are valid inequalities for every candidate centre ``c``; with
size-dependent radii they make the LP relaxation tight on GraV-like instances (on the benchmark
the LP optimum equals the integer optimum for 10 widgets x 5k candidates).

Exact reductions keep big instances small:

1. *Bound pruning*: with a feasible layout of value ``UB`` (from the heuristic) and the
   conflict-free lower bound ``LB = sum_w min_c coef[w, c]``, a pair with
   ``coef[w, c] - min_c coef[w, c] > UB - LB`` cannot be in any layout better than ``UB``, so it
   is dropped. The optimum over the kept pairs is the optimum of the full problem.
2. *Objective quantum*: when every coefficient is an integer multiple of ``q``
   (:func:`objective_quantum`), a layout better than ``UB`` has value ``<= UB - q``, so the
   thresholds above use ``UB - q``, and a lower bound ``> UB - q`` proves ``UB`` optimal.
3. *LP over the ball rows only, then reduced-cost fixing*: a relaxation (a subset of valid
   rows), so its value is a lower bound and a pair with ``LP + rc > UB (- q)`` is in no better
   layout. A rounding of the LP solution (greedy + local search) may improve ``UB``. When the
   bound closes the gap the incumbent is returned as proven optimal without any MILP; otherwise
   the star rows are built for the pairs left, the LP is solved again with them, and the MILP
   follows.
4. *Lazy pair rows*: star rows of a widget pair are added only once the relaxed optimum puts
   that pair in conflict (row generation). Every relaxed optimum is a valid lower bound, and the
   loop stops when the relaxed optimum satisfies every constraint, so it is proven optimal.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import sparse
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


# ------------------------------------------------------------------------------ heuristic
def greedy_local_search(
    problem: PlacementProblem,
    time_limit: float = 1.0,
    restarts: int = 8,
    seed: int = 0,
    deadline: float | None = None,
) -> np.ndarray | None:
    """A feasible assignment by greedy construction + 1-move/swap local search, or None.

    Deterministic for a given ``seed``. Widgets are placed by decreasing coefficient spread
    (the ones that lose most by moving first), each on its cheapest candidate that does not
    conflict with the widgets already placed; if a widget has no such candidate the
    conflicting widgets are evicted and re-queued (bounded). Local search then moves single
    widgets to their best free candidate and swaps pairs of widgets until nothing improves.
    It stops after ``time_limit`` seconds or at the absolute ``deadline`` (``time.perf_counter``),
    whichever comes first, with the best layout found so far (None if none was completed).
    """
    t0 = time.perf_counter()
    end = t0 + time_limit if deadline is None else min(t0 + time_limit, deadline)
    W = problem.n_widgets
    if W == 0:
        return np.zeros(0, np.int64)
    if any(len(a) == 0 for a in problem.allowed):
        return None
    rng = np.random.default_rng(seed)
    spread = np.array([float(np.ptp(c)) if len(c) else 0.0 for c in problem.coef])
    sizes = np.array([len(a) for a in problem.allowed])
    orders = [list(np.lexsort((np.arange(W), sizes, -spread))), list(np.argsort(sizes, kind="stable"))]
    best, best_val = None, np.inf
    for r in range(max(restarts, 2)):
        if r >= len(orders):
            orders.append(list(rng.permutation(W)))
        sol = _greedy(problem, orders[r], rng, deadline=end)
        if sol is not None:
            sol = _local_search(problem, sol, end)
            val = problem.value(sol)
            if val < best_val - 1e-12:
                best, best_val = sol, val
        if time.perf_counter() > end:
            break
    return None if best is None else np.asarray(best, dtype=np.int64)


def _free_mask(problem: PlacementProblem, w: int, assign: list[int]) -> np.ndarray:
    a = np.asarray(assign, dtype=np.int64).reshape(-1)
    vs = np.flatnonzero(a >= 0)
    vs = vs[vs != w]
    return ~problem.blocked_by_many(w, vs, a[vs])


def _greedy(
    problem: PlacementProblem, order: list[int], rng: np.random.Generator, deadline: float = float("inf")
) -> list[int] | None:
    W = problem.n_widgets
    assign = [-1] * W
    queue = list(order)
    evictions = 0
    while queue:
        if time.perf_counter() > deadline:
            return None
        w = queue.pop(0)
        mask = _free_mask(problem, w, assign)
        if mask.any():
            free = np.flatnonzero(mask)
            assign[w] = int(problem.allowed[w][free[np.argmin(problem.coef[w][free])]])
            continue
        if evictions > 4 * W:
            return None
        # place w where it conflicts with the fewest placed widgets, evict those
        placed = [v for v in range(W) if assign[v] >= 0]
        n = len(problem.allowed[w])
        count = np.zeros(n, dtype=np.int64)
        blocks = {}
        for v in placed:
            if time.perf_counter() > deadline:  # one query per placed widget: many widgets take a while
                return None
            blocks[v] = problem.blocked_by(w, v, assign[v])
            count += blocks[v]
        score = count + rng.random(n) * 0.5
        k = int(np.argmin(score))
        for v in placed:
            if blocks[v][k]:
                assign[v] = -1
                queue.append(v)
                evictions += 1
        assign[w] = int(problem.allowed[w][k])
    return assign


def _local_search(problem: PlacementProblem, assign: list[int], deadline: float) -> list[int]:
    W = problem.n_widgets
    assign = list(assign)
    cur = [float(problem.coef[w][np.flatnonzero(problem.allowed[w] == assign[w])[0]]) for w in range(W)]
    improved = True
    while improved and time.perf_counter() < deadline:
        improved = False
        for w in range(W):
            if time.perf_counter() > deadline:
                return assign
            mask = _free_mask(problem, w, assign)
            if not mask.any():
                continue
            k = np.flatnonzero(mask)
            j = k[np.argmin(problem.coef[w][k])]
            if problem.coef[w][j] < cur[w] - 1e-12:
                assign[w] = int(problem.allowed[w][j])
                cur[w] = float(problem.coef[w][j])
                improved = True
        # pair moves: relocate two widgets jointly (best of w given v moved to its best spot)
        for w, v in itertools.combinations(range(W), 2):
            if time.perf_counter() > deadline:
                break
            saved = (assign[w], assign[v])
            assign[w] = assign[v] = -1
            best = (cur[w] + cur[v], saved[0], saved[1], cur[w], cur[v])
            for first, second in ((w, v), (v, w)):
                mask = _free_mask(problem, first, assign)
                if not mask.any():
                    continue
                k = np.flatnonzero(mask)
                cand = k[np.argsort(problem.coef[first][k], kind="stable")[:5]]
                for j in cand:
                    assign[first] = int(problem.allowed[first][j])
                    m2 = _free_mask(problem, second, assign)
                    if m2.any():
                        k2 = np.flatnonzero(m2)
                        j2 = k2[np.argmin(problem.coef[second][k2])]
                        tot = problem.coef[first][j] + problem.coef[second][j2]
                        if tot < best[0] - 1e-12:
                            cf, cs = float(problem.coef[first][j]), float(problem.coef[second][j2])
                            a_first, a_second = int(problem.allowed[first][j]), int(problem.allowed[second][j2])
                            if first == w:
                                best = (tot, a_first, a_second, cf, cs)
                            else:
                                best = (tot, a_second, a_first, cs, cf)
                    assign[first] = -1
            assign[w], assign[v] = best[1], best[2]
            if best[1] != saved[0] or best[2] != saved[1]:
                cur[w], cur[v] = best[3], best[4]
                improved = True
    return assign


# ----------------------------------------------------------------------------------- MILP
@contextlib.contextmanager
def _stdout_to_devnull():
    """Silence HiGHS's C-level banner on stdout (it would corrupt ``--json`` output)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def _close_pairs(pa: np.ndarray, pb: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) with ``|pa[i] - pb[j]| < r`` (chunked brute force; exact, includes 0)."""
    if len(pa) == 0 or len(pb) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    r2 = r * r
    lo, hi = pb.min(axis=0) - r, pb.max(axis=0) + r
    cand_a = np.flatnonzero(np.all((pa > lo) & (pa < hi), axis=1))
    out_i, out_j = [], []
    step = max(1, 2_000_000 // max(1, len(pb)))
    nb = np.sum(pb * pb, axis=1)
    for s in range(0, len(cand_a), step):
        ia = cand_a[s : s + step]
        a = pa[ia]
        d2 = np.sum(a * a, axis=1)[:, None] + nb[None, :] - 2.0 * (a @ pb.T)
        ii, jj = np.nonzero(d2 < r2 + 1e-15)
        if len(ii):
            # recheck exactly (the expansion above can round)
            exact = np.sum((a[ii] - pb[jj]) ** 2, axis=1) < r2
            out_i.append(ia[ii[exact]])
            out_j.append(jj[exact])
    if not out_i:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(out_i).astype(np.int64), np.concatenate(out_j).astype(np.int64)


def _shadow_pairs(
    problem: PlacementProblem, aw: np.ndarray, av: np.ndarray, rw: float, rv: float
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) where ``aw[i]`` and ``av[j]`` conflict through a shadow (exact).

    A shadow of ``aw[i]`` closer than ``rv`` to ``av[j]``'s position, or a shadow of ``av[j]``
    closer than ``rw`` to ``aw[i]``'s position.
    """
    out_i, out_j = [], []
    for src, dst, r, flip in ((aw, av, rv, False), (av, aw, rw, True)):
        if r <= 0 or len(src) == 0 or len(dst) == 0:
            continue
        pts, which = problem.shadows_of(src)
        if len(pts) == 0:
            continue
        a, b = _close_pairs(pts, problem.positions[dst], r)
        if len(a):
            si, dj = which[a], b
            if flip:
                si, dj = dj, si
            out_i.append(si)
            out_j.append(dj)
    if not out_i:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    key = np.unique(np.stack([np.concatenate(out_i), np.concatenate(out_j)], axis=1), axis=0)
    return key[:, 0].astype(np.int64), key[:, 1].astype(np.int64)


def _conflict_pairs(
    problem: PlacementProblem, w: int, v: int, aw: np.ndarray, av: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """All conflicting index pairs (i, j) of ``aw`` (widget w) x ``av`` (widget v): distance and shadows."""
    r = problem.conflict_radius(w, v)
    i, j = _close_pairs(problem.positions[aw], problem.positions[av], r)
    if problem.has_shadows:
        si, sj = _shadow_pairs(problem, aw, av, float(problem.shadow_radii[w]), float(problem.shadow_radii[v]))
        if len(si):
            key = np.unique(np.stack([np.concatenate([i, si]), np.concatenate([j, sj])], axis=1), axis=0)
            i, j = key[:, 0].astype(np.int64), key[:, 1].astype(np.int64)
    return i, j


def _pair_count(problem: PlacementProblem, w: int, v: int, kept: list[np.ndarray]) -> int:
    """Nonzeros of the star rows of (w, v): conflicting candidate pairs plus one per row (fast count)."""
    aw = problem.allowed[w][kept[w]]
    av = problem.allowed[v][kept[v]]
    if len(aw) == 0 or len(av) == 0:
        return 0
    r = problem.conflict_radius(w, v) * (1 - 1e-12)
    n = int(cKDTree(problem.positions[aw]).count_neighbors(cKDTree(problem.positions[av]), r)) + len(aw)
    if problem.has_shadows:
        n += len(_shadow_pairs(problem, aw, av, float(problem.shadow_radii[w]), float(problem.shadow_radii[v]))[0])
    return n


def _star_rows(problem: PlacementProblem, w: int, v: int, offsets: np.ndarray, kept: list[np.ndarray]):
    """Star rows ``x[w, c] + sum_{c' in N_wv(c)} x[v, c'] <= 1`` of the pair (w, v), CSR (rows, n) or None."""
    aw = problem.allowed[w][kept[w]]
    av = problem.allowed[v][kept[v]]
    n = int(offsets[-1])
    if len(aw) == 0 or len(av) == 0:
        return None
    r = problem.conflict_radius(w, v)
    key = (
        len(aw),
        hash(aw.tobytes()),
        len(av),
        hash(av.tobytes()),
        r,
        float(problem.shadow_radii[w]),
        float(problem.shadow_radii[v]),
    )
    cache = problem._pair_cache
    if key not in cache:
        cache[key] = _conflict_pairs(problem, w, v, aw, av)
    i, j = cache[key]
    if len(i) == 0:
        return None
    rows_of, row_id = np.unique(i, return_inverse=True)
    nr = len(rows_of)
    r_idx = np.concatenate([np.arange(nr), row_id])
    c_idx = np.concatenate([offsets[w] + rows_of, offsets[v] + j])
    return sparse.csr_matrix((np.ones(len(r_idx)), (r_idx, c_idx)), shape=(nr, n))


def ball_radii(problem: PlacementProblem, widgets: Sequence[int]) -> dict[int, float]:
    """Per-widget ball radii ``r_w`` with ``r_w + r_v <= D_wv`` for every pair of the given widgets.

    Starts from ``r_w = min_v D_wv / 2`` (valid: each half is at most half of the pair's distance)
    and then enlarges each radius in turn to ``min_v (D_wv - r_v)``, which keeps every pair valid.
    With the size-additive spacing of the layout module (``D_wv = s + a_w + a_v``) a big widget
    (a slider) gets a bigger ball than a small button, so the rows cover more conflicts.
    """
    ws = sorted(set(int(w) for w in widgets))
    if len(ws) < 2:
        return {w: 0.0 for w in ws}
    D = np.maximum(problem.min_dist[np.ix_(ws, ws)], COINCIDENT)
    np.fill_diagonal(D, np.inf)
    r = 0.5 * D.min(axis=1)
    for k in range(len(ws)):  # sequential, as each enlargement uses the radii before it
        r[k] = float(np.min(D[k] - r + np.where(np.arange(len(ws)) == k, np.inf, 0.0)))
    return {w: float(r[k]) for k, w in enumerate(ws)}


def _ball_rows(
    problem: PlacementProblem,
    widgets: list[int],
    offsets: np.ndarray,
    kept: list[np.ndarray],
    max_nnz: int | None = None,
):
    """Ball-clique rows over the given widgets, as a CSR block, or None.

    With radii ``r_w`` from :func:`ball_radii` (``r_w + r_v <= D_wv``), any two (widget,
    candidate) pairs whose candidates lie within their widget's radius of one common centre
    conflict: different widgets are closer than ``r_w + r_v <= D_wv`` (the balls are open), the
    same widget is placed once. So at most one of them is chosen:
    ``sum_w sum_{c' in B(c, r_w)} x[w, c'] <= 1`` for a centre at every candidate ``c``.
    These rows are implied by the star rows for integer ``x`` but cut off fractional LP
    solutions of several widgets sharing a region; on the benchmark they close the LP gap.
    With ``max_nnz``, rows are centred on a deterministic random subset of the candidates so
    that the block has about that many nonzeros (fewer rows: still valid, a bit weaker).
    """
    ws = sorted(set(widgets))
    if len(ws) < 2:
        return None
    radii = ball_radii(problem, ws)
    n = int(offsets[-1])
    pos_all = [problem.positions[problem.allowed[w][kept[w]]] for w in ws]
    if sum(len(p) for p in pos_all) < 2:
        return None
    centres = np.unique(np.concatenate(pos_all), axis=0)
    ctree = cKDTree(centres)
    if max_nnz is not None:
        est = sum(
            int(ctree.count_neighbors(cKDTree(pos), radii[w] * (1 - 1e-9))) for w, pos in zip(ws, pos_all) if len(pos)
        )
        if est > max_nnz:
            n_keep = max(1, int(len(centres) * max_nnz / est))
            centres = centres[np.sort(np.random.default_rng(0).choice(len(centres), size=n_keep, replace=False))]
            ctree = cKDTree(centres)
    ri, ci = [], []
    for w, pos in zip(ws, pos_all):
        if len(pos) == 0:
            continue
        dm = ctree.sparse_distance_matrix(cKDTree(pos), radii[w] * (1 - 1e-9), output_type="ndarray")
        ri.append(dm["i"].astype(np.int64))
        ci.append(offsets[w] + dm["j"].astype(np.int64))
    if not ri:
        return None
    r_idx, c_idx = np.concatenate(ri), np.concatenate(ci)
    m = sparse.csr_matrix((np.ones(len(r_idx)), (r_idx, c_idx)), shape=(len(centres), n))
    m.sum_duplicates()
    m.sort_indices()
    rows, seen = [], set()
    for k in np.flatnonzero(np.diff(m.indptr) >= 2):
        key = m.indices[m.indptr[k] : m.indptr[k + 1]].tobytes()
        if key not in seen:
            seen.add(key)
            rows.append(k)
    if not rows:
        return None
    out = m[np.asarray(rows)]
    out.data[:] = 1.0
    return out.tocsr()


def objective_quantum(
    coef: Sequence[np.ndarray], max_denominator: int = 100_000, deadline: float | None = None
) -> float | None:
    """The largest ``q > 0`` with every coefficient an integer multiple of ``q``, or None.

    Coefficients here are priority x cost on a joint lattice, so they often share a quantum
    (e.g. 1/660). Then every layout value is a multiple of ``q``, and a lower bound above
    ``UB - q`` proves the incumbent ``UB`` optimal; a better layout must have value ``<= UB - q``.
    Each coefficient is matched to a fraction with denominator ``<= max_denominator`` to 1e-9
    (relative), and ``q`` is the gcd of those fractions; None when no such fraction exists or
    ``q`` is below ``1e-6`` of the largest coefficient. Callers keep a margin of
    ``2 W 1e-9 max(1, |coef|)`` for the matching error. None too when the absolute ``deadline``
    (``time.perf_counter``) passes first (no quantum is always valid, only a weaker proof).
    """
    from fractions import Fraction
    from math import gcd

    vals = np.unique(
        np.abs(
            np.concatenate([np.asarray(c, dtype=np.float64).reshape(-1) for c in coef]) if len(coef) else np.zeros(0)
        )
    )
    vals = vals[vals > 0]
    if len(vals) == 0 or len(vals) > 200_000:
        return None
    num_g, den_l = 0, 1
    for i, v in enumerate(vals):
        if deadline is not None and i % 1024 == 0 and time.perf_counter() > deadline:
            return None
        f = Fraction(float(v)).limit_denominator(max_denominator)
        if abs(float(f) - v) > 1e-9 * max(1.0, v):
            return None
        num_g = gcd(num_g, f.numerator)
        den_l = den_l * f.denominator // gcd(den_l, f.denominator)
        if den_l > 10**9:
            return None
    # gcd of fractions a_i / b_i (reduced) = gcd(a_i) / lcm(b_i)
    q = num_g / den_l
    # a quantum far below the coefficients' scale proves nothing useful (and may be rounding)
    return q if q >= 1e-6 * float(vals.max()) else None


_HIGHS_OPTS: dict = {"presolve": "off"}  # HiGHS presolve (clique probing) is very slow on these set-packing rows
MAX_FULL_NNZ = 2_500_000  # above this many star-row nonzeros, rows are generated lazily
MAX_BALL_NNZ = 1_500_000  # ball-clique rows are thinned to about this many nonzeros
MILP_NNZ_PER_SECOND = 300_000  # rough set-up speed (cvxpy + HiGHS) used to skip a MILP that cannot finish
MAX_PENDING_PAIRS = 20_000  # lazy mode: more conflicting widget pairs than this is too large to prove
MAX_BALL_WIDGETS = 60  # above this many widgets no ball-clique rows (their set-up is not time-limited)
MAX_LP_COLUMNS = 300_000  # above this many (widget, candidate) pairs no LP relaxation / reduced-cost fixing
COLUMNS_PER_SECOND = 2_000_000  # rough speed of building the columns and their rows; more than fit the time left: skip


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


@dataclass(frozen=True)
class Clock:
    """One time budget for a whole solve: ``limit`` seconds from ``start`` (``time.perf_counter``).

    Every stage of :func:`solve_placement` asks it for what is left (``left``) or whether a share
    of the budget is used up (``past``), so that the heuristic, the row building, the LP and the
    MILP hand-off all end by the same deadline.
    """

    start: float
    limit: float

    @classmethod
    def starting_now(cls, limit: float, deadline: float | None = None) -> "Clock":
        """A clock of ``limit`` seconds from now, shortened to end by the absolute ``deadline``."""
        now = time.perf_counter()
        if deadline is not None:
            limit = min(limit, deadline - now)
        return cls(now, max(float(limit), 0.0))

    @property
    def end(self) -> float:
        return self.start + self.limit

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def left(self) -> float:
        return self.limit - self.elapsed()

    def past(self, share: float = 1.0) -> bool:
        """True when more than ``share`` of the budget is used."""
        return self.elapsed() > share * self.limit

    def at(self, share: float) -> float:
        """The absolute time at which ``share`` of the budget is used."""
        return self.start + share * self.limit


@dataclass
class _Incumbent:
    """The best feasible layout found so far (the upper bound of every exact reduction)."""

    assign: np.ndarray | None = None
    value: float = np.inf
    source: str = "none"

    def offer(self, assign, value: float, source: str) -> bool:
        """Keep ``assign`` when it is better than the incumbent by more than rounding; True if kept."""
        if value < self.value - 1e-12:
            self.assign, self.value, self.source = np.asarray(assign, dtype=np.int64), float(value), source
            return True
        return False


@dataclass(frozen=True)
class _Proof:
    """When a lower bound proves the incumbent optimal: objective quantum, rounding margins, MIP gap."""

    quantum: float | None
    margin: float
    tol: float
    mip_rel_gap: float

    def threshold(self, best: float) -> float:
        """Value a layout must reach to beat ``best``: ``best - q`` (+ margin) with a quantum, else ``best`` (+ tol)."""
        return best - self.quantum + self.margin if self.quantum is not None else best + self.tol

    def closes(self, lb: float | None, inc: _Incumbent) -> bool:
        """True when the lower bound ``lb`` proves the incumbent optimal (quantum or ``mip_rel_gap``)."""
        if lb is None or inc.assign is None:
            return False
        return lb > self.threshold(inc.value) or inc.value - lb <= self.mip_rel_gap * max(abs(inc.value), 1e-9)

    def proven_bound(self, bound: float | None, inc: _Incumbent) -> float | None:
        """A bound above ``UB - q`` proves that no layout lies in (bound, UB): the bound is then UB."""
        if bound is not None and self.quantum is not None and bound > inc.value - self.quantum + self.margin:
            return inc.value
        return bound


@dataclass(frozen=True)
class _Columns:
    """The MILP's columns: one binary per kept (widget, candidate) pair, with the rows that need only them.

    ``kept[w]`` indexes ``problem.allowed[w]``; columns are grouped by widget (``offsets``);
    ``a_rows`` are the assignment rows, ``o_mat``/``o_rhs`` the order (and twin) rows.
    """

    kept: list
    sizes: np.ndarray
    offsets: np.ndarray
    cvec: np.ndarray
    cand_of: np.ndarray
    widget_of: np.ndarray
    a_rows: sparse.csr_matrix
    o_mat: sparse.csr_matrix | None
    o_rhs: np.ndarray | None

    @property
    def n(self) -> int:
        return int(self.offsets[-1])

    @classmethod
    def build(
        cls, problem: PlacementProblem, coef: list, kept: list, require_all: bool, deadline: float | None = None
    ) -> "_Columns":
        W = problem.n_widgets
        sizes = np.array([len(k) for k in kept], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        n = int(offsets[-1])
        cvec = np.concatenate([coef[w][kept[w]] for w in range(W)])
        cand_of = np.concatenate([problem.allowed[w][kept[w]] for w in range(W)])
        widget_of = np.repeat(np.arange(W), sizes)
        a_rows = sparse.csr_matrix((np.ones(n), (widget_of, np.arange(n))), shape=(W, n))
        o_mat, o_rhs = _order_rows(problem, require_all, cand_of, widget_of, n, deadline=deadline)
        return cls(list(kept), sizes, offsets, cvec, cand_of, widget_of, a_rows, o_mat, o_rhs)

    def restrict(
        self,
        problem: PlacementProblem,
        coef: list,
        keep_cols: np.ndarray,
        require_all: bool,
        deadline: float | None = None,
    ) -> "_Columns":
        """The columns where ``keep_cols`` (n,) is True."""
        kept = [self.kept[w][keep_cols[self.offsets[w] : self.offsets[w + 1]]] for w in range(problem.n_widgets)]
        return _Columns.build(problem, coef, kept, require_all, deadline=deadline)

    def incumbent_cols(self, problem: PlacementProblem, inc: _Incumbent) -> list[np.ndarray]:
        """Per widget, the position of the incumbent's candidate in ``kept[w]`` (kept by every reduction)."""
        assign = inc.assign
        assert assign is not None, "only called once an incumbent exists (see solve_placement)"
        return [np.flatnonzero(problem.allowed[w][self.kept[w]] == assign[w]) for w in range(problem.n_widgets)]


@dataclass(frozen=True)
class _LPStep:
    """Outcome of an LP relaxation with reduced-cost fixing: its bound, the columns left, which were kept."""

    bound: float | None
    columns: _Columns
    cols: np.ndarray | None  # indices of the previous columns that were kept; None: all kept
    fixed: int  # columns dropped


@dataclass
class _Rows:
    """Star rows built so far (``blocks``), the widget pairs they cover, and the per-pair size estimates."""

    blocks: list = field(default_factory=list)
    active: set = field(default_factory=set)
    estimate: dict = field(default_factory=dict)
    nnz: int = 0
    lazy: bool = False


@dataclass(frozen=True)
class _MilpOutcome:
    """What the MILP rounds established."""

    status: str
    optimal: bool
    bound: float | None
    iterations: int
    infeasible: bool = False


def solve_placement(
    problem: PlacementProblem,
    time_limit: float = 10.0,
    require_all: bool = True,
    mip_rel_gap: float = 1e-4,
    heuristic_seconds: float | None = None,
    prune: bool = True,
    initial: np.ndarray | None = None,
    verbose: bool = False,
    use_balls: bool = True,
    max_full_nnz: int = MAX_FULL_NNZ,
    lp_fixing: bool = True,
    max_lazy_nnz: int = 2 * MAX_FULL_NNZ,
    deadline: float | None = None,
) -> PlacementResult:
    """Solve a placement instance exactly: heuristic, pruning, MILP (cvxpy + HiGHS).

    Steps: (1) greedy + local search gives a feasible layout (upper bound ``UB``); (2) bound
    pruning drops (widget, candidate) pairs that cannot beat ``UB`` (``UB - q`` with an objective
    quantum ``q``); (3a) the LP over the ball-clique rows alone gives a bound and reduced-cost
    fixing (and, rounded, maybe a better ``UB``): if the bound closes the gap, ``UB`` is returned
    as proven optimal with no MILP; (3b) the star rows of every
    widget pair (plus ball cliques) are built, and if they are small enough the LP relaxation is
    solved and reduced-cost fixing drops every pair ``j`` with ``LP + rc_j > UB``; (4) the MILP
    is solved with HiGHS. If the star rows are too many (``max_full_nnz``), they are generated
    lazily instead: only for widget pairs that the relaxed optimum puts in conflict, round after
    round, until the relaxed optimum satisfies every constraint. All steps are exact.

    Parameters
    ----------
    problem : PlacementProblem
    time_limit : float
        Seconds for the whole solve (importing cvxpy, heuristic, pruning, rows, LP and every
        MILP round). Each stage checks the one deadline; a stage that cannot be interrupted
        (one KD-tree query batch, one LP, cvxpy's compile) is started only when it is expected
        to finish in time, so the solve ends within the limit plus about one such step.
    require_all : bool
        True: minimise the objective with every widget placed. False: maximise the number of
        placed widgets (used to explain infeasibility; the objective is then ``-count``).
    mip_rel_gap : float
        HiGHS relative gap at which the MILP counts as solved (``optimal``).
    heuristic_seconds : float, optional
        Time for the greedy + local-search heuristic (default ``min(0.15 T, 0.3 s)``).
    prune : bool
        Use bound pruning and reduced-cost fixing (exact; switch off only to test them).
    initial : (W,) int, optional
        A known feasible assignment (an upper bound).
    verbose : bool
        Show the HiGHS log (on stdout).
    use_balls : bool
        Add the ball-clique rows (valid inequalities that tighten the LP relaxation).
    max_full_nnz : int
        Build all star rows up front when they have at most this many nonzeros.
    lp_fixing : bool
        Solve the LP relaxation first and drop columns by reduced-cost fixing.
    max_lazy_nnz : int
        In lazy mode, stop (and return the heuristic layout, not optimal) when the generated
        rows would exceed this many nonzeros: such instances are too big to prove in time.
    deadline : float, optional
        An absolute ``time.perf_counter()`` value the solve must end by (the caller's own
        deadline); the budget is ``min(time_limit, deadline - now)``.

    Returns
    -------
    PlacementResult
        ``optimal`` is True only when HiGHS solved the (final) MILP to ``mip_rel_gap`` and its
        solution satisfies every constraint. When the time limit stops the MILP, the best
        feasible layout found (MILP or heuristic) is returned with ``optimal=False`` and the gap
        to the best proven lower bound.
    """
    clock = Clock.starting_now(time_limit, deadline)  # before importing cvxpy: the import counts too
    W = problem.n_widgets
    empty = np.full(W, -1, dtype=np.int64)
    if W == 0:
        return PlacementResult(np.zeros(0, np.int64), True, 0.0, True, 0.0, 0.0, 0.0, "none", "no widgets")
    if require_all and any(len(a) == 0 for a in problem.allowed):
        return PlacementResult(empty, False, None, True, None, None, clock.elapsed(), "none", "infeasible")
    if require_all and problem.order:
        consistent = propagate_order(problem)
        if any(len(k) == 0 for k in consistent):
            return PlacementResult(empty, False, None, True, None, None, clock.elapsed(), "none", "infeasible")
        if any(len(k) < len(a) for k, a in zip(consistent, problem.allowed)):
            # the same instance (shadows included) on the candidates consistent with the order rules
            reduced = dataclasses.replace(
                problem,
                allowed=[a[k] for a, k in zip(problem.allowed, consistent)],
                coef=[c[k] for c, k in zip(problem.coef, consistent)],
            )
            res = solve_placement(
                reduced,
                time_limit=max(0.05, clock.left()),
                require_all=True,
                mip_rel_gap=mip_rel_gap,
                heuristic_seconds=heuristic_seconds,
                prune=prune,
                initial=initial,
                verbose=verbose,
                use_balls=use_balls,
                max_full_nnz=max_full_nnz,
                lp_fixing=lp_fixing,
                max_lazy_nnz=max_lazy_nnz,
                deadline=deadline,
            )
            return dataclasses.replace(res, seconds=clock.elapsed())
    coef = problem.coef if require_all else [-np.ones(len(a)) for a in problem.allowed]

    # 1. heuristic upper bound
    inc = _heuristic_incumbent(problem, initial, heuristic_seconds, clock) if require_all else _Incumbent()
    tol = 1e-9 * max(1.0, abs(inc.value)) if np.isfinite(inc.value) else 0.0
    # objective quantum: a better layout than the incumbent has value <= UB - q (exact, see
    # objective_quantum); without one, a better layout has value <= UB (+ rounding)
    quantum = (
        objective_quantum(coef, deadline=clock.at(0.3)) if (require_all and prune and not clock.past(0.3)) else None
    )
    margin = 2.0 * W * 1e-9 * max(1.0, max((float(np.abs(c).max()) for c in coef if len(c)), default=1.0))
    proof = _Proof(quantum, margin, tol, mip_rel_gap)

    # 2. bound pruning (exact)
    kept = (
        _prune(problem, coef, inc, proof) if (require_all and prune) else [np.arange(len(a)) for a in problem.allowed]
    )
    n_cols = int(sum(len(k) for k in kept))
    if clock.past(0.4) or n_cols > COLUMNS_PER_SECOND * clock.left():
        # the columns alone (millions for many widgets x candidates) would not be built in time
        return _result(
            problem, coef, inc, proof, _MilpOutcome(_TOO_LARGE, False, None, 0), clock, require_all, n_cols, 0, False
        )
    columns = _Columns.build(problem, coef, kept, require_all, deadline=clock.at(0.4))
    bound: float | None = None
    closed = False
    n_lp_fixed = 0
    # bounded: ball rows and the LP relaxations are set up outside HiGHS's time limit, so very
    # large instances (many widgets x candidates) skip them and go to the lazy rounds directly
    if W > MAX_BALL_WIDGETS or columns.n > MAX_LP_COLUMNS:
        use_balls, lp_fixing = False, False
    fixing = require_all and prune and lp_fixing
    if fixing and use_balls and inc.assign is not None and W >= 2 and not clock.past(0.4):
        # 3a. LP over the ball cliques only (cheap, no star rows yet) + reduced-cost fixing (exact:
        # any subset of valid rows is a relaxation). It often proves the incumbent optimal
        # outright, and otherwise shrinks the pairs before the (quadratic) star rows are built.
        ball = _ball_rows(problem, list(range(W)), columns.offsets, columns.kept, max_nnz=MAX_BALL_NNZ)
        step = _lp_fix(problem, coef, columns, ball, inc, proof, clock, require_all)
        columns, n_lp_fixed = step.columns, n_lp_fixed + step.fixed
        if step.bound is not None:
            bound = step.bound
            closed = proof.closes(bound, inc)

    # 3b. star rows of every pair, unless they get too many (then: lazy rows in the MILP rounds)
    rows = _Rows() if closed else _upfront_rows(problem, columns, clock, max_full_nnz)
    packing = None
    if not rows.lazy and not closed:
        ball = (
            _ball_rows(problem, list(range(W)), columns.offsets, columns.kept, max_nnz=MAX_BALL_NNZ)
            if use_balls
            else None
        )
        if rows.blocks or ball is not None:
            packing = sparse.vstack(rows.blocks + ([ball] if ball is not None else []), format="csr")
        if fixing and inc.assign is not None and not clock.past():
            # LP relaxation with every row + reduced-cost fixing (exact); rows are sliced, not rebuilt
            step = _lp_fix(problem, coef, columns, packing, inc, proof, clock, require_all)
            columns, n_lp_fixed = step.columns, n_lp_fixed + step.fixed
            if step.bound is not None:
                bound = step.bound if bound is None else max(bound, step.bound)
                closed = proof.closes(bound, inc)
            if step.cols is not None and packing is not None:
                packing = packing[:, step.cols].tocsr()
                packing = packing[np.diff(packing.indptr) >= 2]
                if packing.shape[0] == 0:
                    packing = None
        rows.blocks = [packing] if packing is not None else []

    # 4. MILP (one round with all rows, or lazy rounds)
    if closed:
        milp = _MilpOutcome("optimal", True, proof.proven_bound(bound, inc), 0)
    else:
        milp = _milp_rounds(
            problem,
            columns,
            rows,
            packing,
            inc,
            bound,
            clock,
            require_all,
            mip_rel_gap,
            verbose,
            use_balls,
            max_lazy_nnz,
        )
    if milp.infeasible:
        # a relaxation of the problem is infeasible, so the problem is
        return PlacementResult(
            empty,
            False,
            None,
            True,
            None,
            None,
            clock.elapsed(),
            "milp",
            "infeasible",
            milp.iterations,
            columns.n,
            n_lp_fixed,
            rows.lazy,
        )
    return _result(problem, coef, inc, proof, milp, clock, require_all, columns.n, n_lp_fixed, rows.lazy)


def _heuristic_incumbent(
    problem: PlacementProblem, initial, heuristic_seconds: float | None, clock: Clock
) -> _Incumbent:
    """Step 1: the best feasible layout of the greedy + local-search heuristic and ``initial``."""
    W = problem.n_widgets
    if heuristic_seconds is not None:
        hs = heuristic_seconds
    elif W <= 20:
        hs = min(0.15 * clock.limit, 0.3)
    else:  # many widgets: the greedy pass itself takes time per widget
        hs = min(0.5 * clock.limit, 0.3 + 0.003 * W)
    inc = _Incumbent()
    heuristic = greedy_local_search(problem, time_limit=hs, deadline=clock.end)
    for cand, src in ((heuristic, "heuristic"), (initial, "initial")):
        if cand is not None and np.all(np.asarray(cand) >= 0) and not problem.violations(cand):
            inc.offer(cand, problem.value(cand), src)
    return inc


def _prune(problem: PlacementProblem, coef: list, inc: _Incumbent, proof: _Proof) -> list[np.ndarray]:
    """Step 2, bound pruning: per widget the allowed positions that may be in a layout better than the incumbent."""
    if inc.assign is None:
        return [np.arange(len(a)) for a in problem.allowed]
    mins = np.array([c.min() if len(c) else 0.0 for c in coef])
    upper = proof.threshold(inc.value)
    slack = upper - float(mins.sum())
    kept = []
    for w in range(problem.n_widgets):
        keep = coef[w] - mins[w] <= slack
        keep[problem.allowed[w] == inc.assign[w]] = True
        kept.append(np.flatnonzero(keep))
    return kept


def _lp_fix(
    problem: PlacementProblem,
    coef: list,
    columns: _Columns,
    packing,
    inc: _Incumbent,
    proof: _Proof,
    clock: Clock,
    require_all: bool,
) -> _LPStep:
    """Step 3: LP relaxation over ``packing`` + reduced-cost fixing, and an LP rounding offered to the incumbent."""
    unchanged = _LPStep(None, columns, None, 0)
    if clock.left() <= 0.05:
        return unchanged
    fixed = _reduced_cost_fixing(
        columns.cvec,
        columns.a_rows,
        packing,
        columns.o_mat,
        columns.o_rhs,
        proof.threshold(inc.value),
        time_limit=max(0.05, 0.5 * clock.left()),
    )
    if fixed is None:
        return unchanged
    lb, keep_cols, xlp = fixed
    # LP rounding: each widget on its largest LP value; a feasible rounding that beats the
    # incumbent becomes the incumbent (an integral LP optimum is then proven optimal)
    rounded = _lp_round(
        problem,
        xlp,
        columns.cvec,
        columns.widget_of,
        columns.cand_of,
        deadline=min(clock.at(0.8), time.perf_counter() + max(1.0, 0.15 * clock.limit)),
    )
    if rounded is not None and not problem.violations(rounded):
        inc.offer(rounded, problem.value(rounded), "milp")  # the exact pipeline's own layout
    for w, k in enumerate(columns.incumbent_cols(problem, inc)):
        keep_cols[columns.offsets[w] + k] = True
    if keep_cols.all():
        return _LPStep(lb, columns, None, 0)
    new = columns.restrict(problem, coef, keep_cols, require_all, deadline=clock.end)
    return _LPStep(lb, new, np.flatnonzero(keep_cols), columns.n - new.n)


def _add_star_rows(problem: PlacementProblem, rows: _Rows, columns: _Columns, w: int, v: int) -> None:
    """The star rows of the widget pair (w, v), centred on the widget with fewer columns."""
    a, b = (w, v) if columns.sizes[w] <= columns.sizes[v] else (v, w)
    blk = _star_rows(problem, a, b, columns.offsets, columns.kept)
    if blk is not None:
        rows.blocks.append(blk)
    rows.active.add((w, v))


def _upfront_rows(problem: PlacementProblem, columns: _Columns, clock: Clock, max_full_nnz: int) -> _Rows:
    """Star rows of every widget pair, or ``lazy`` when they would be too many or take too long."""
    W = problem.n_widgets
    rows = _Rows()
    total_est = 0
    for pair in itertools.combinations(range(W), 2):
        # bounded: counting every pair of many widgets is itself quadratic, so stop counting
        # (and generate rows lazily) once it takes too long or the rows are too many anyway
        if total_est > max_full_nnz or clock.past(0.4):
            rows.lazy = True
            break
        rows.estimate[pair] = _pair_count(problem, pair[0], pair[1], columns.kept)
        total_est += rows.estimate[pair]
    if sum(rows.estimate.values()) > max_full_nnz:
        rows.lazy = True
    if rows.lazy:
        return rows
    for w, v in itertools.combinations(range(W), 2):
        if clock.past(0.5):
            rows.lazy = True
            break
        _add_star_rows(problem, rows, columns, w, v)
    if rows.lazy:
        rows.blocks, rows.active = [], set()
    return rows


_TOO_LARGE = "model too large for the time limit; heuristic layout"


def _milp_rounds(
    problem: PlacementProblem,
    columns: _Columns,
    rows: _Rows,
    packing,
    inc: _Incumbent,
    bound: float | None,
    clock: Clock,
    require_all: bool,
    mip_rel_gap: float,
    verbose: bool,
    use_balls: bool,
    max_lazy_nnz: int,
) -> _MilpOutcome:
    """Step 4: HiGHS on the rows (one round), or lazy rounds adding the star rows of violated pairs.

    cvxpy is imported only when a round is about to be built (its import takes about a second on
    a loaded machine, inside the same deadline).
    """
    W = problem.n_widgets
    kept = columns.kept
    value = problem.value if require_all else (lambda assign: -float(np.sum(np.asarray(assign) >= 0)))
    if clock.past(0.6):  # no time left for a round: do not even look for the violated pairs
        return _MilpOutcome(_TOO_LARGE, False, bound, 0)
    if rows.lazy:
        first = np.array(
            [
                int(problem.allowed[w][kept[w][np.argmin(columns.cvec[columns.offsets[w] : columns.offsets[w + 1]])]])
                if columns.sizes[w]
                else -1
                for w in range(W)
            ]
        )
        pending = {
            (w, v)
            for w, v, kind in problem.violations(first, limit=MAX_PENDING_PAIRS + 1)
            if kind in ("spacing", "comovement")
        }
    else:
        pending = set()
    status, optimal, iterations = "time limit reached", False, 0
    while True:
        if len(pending - rows.active) > MAX_PENDING_PAIRS or clock.past(0.6):
            status = _TOO_LARGE
            break
        too_big = False
        for w, v in sorted(pending - rows.active):
            pair = (min(w, v), max(w, v))
            if pair not in rows.estimate:
                rows.estimate[pair] = _pair_count(problem, pair[0], pair[1], kept)
            rows.nnz += rows.estimate[pair]
            if rows.nnz > max_lazy_nnz or clock.past(0.6):
                too_big = True
                break
            _add_star_rows(problem, rows, columns, w, v)
        if too_big:
            status = _TOO_LARGE
            break
        if rows.lazy:
            ball = (
                _ball_rows(
                    problem, [w for pair in rows.active for w in pair], columns.offsets, kept, max_nnz=MAX_BALL_NNZ
                )
                if use_balls
                else None
            )
            packing = (
                sparse.vstack(rows.blocks + ([ball] if ball is not None else []), format="csr")
                if (rows.blocks or ball is not None)
                else None
            )
        remaining = clock.left()
        if remaining <= 0.01:
            break
        setup = (packing.nnz if packing is not None else 0) + (columns.o_mat.nnz if columns.o_mat is not None else 0)
        if packing is not None and setup > MILP_NNZ_PER_SECOND * remaining:
            # cvxpy's compile and HiGHS's set-up are not covered by its time limit: do not start
            status = "model too large for the time limit; best layout found so far"
            break
        import cvxpy as cp  # heavy: only when a round is built (see the docstring)

        x = cp.Variable(columns.n, boolean=True)
        cons = [columns.a_rows @ x == 1] if require_all else [columns.a_rows @ x <= 1]
        if packing is not None:
            cons.append(packing @ x <= 1)
        if columns.o_mat is not None:
            cons.append(columns.o_mat @ x <= columns.o_rhs)
        prob = cp.Problem(cp.Minimize(columns.cvec @ x), cons)
        iterations += 1
        try:
            with contextlib.nullcontext() if verbose else _stdout_to_devnull(), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(
                    solver=cp.HIGHS,
                    time_limit=float(max(0.01, clock.left())),
                    mip_rel_gap=mip_rel_gap,
                    verbose=verbose,
                    **dict(_HIGHS_OPTS),
                )
        except cp.error.SolverError as exc:
            status = f"HiGHS failed ({exc})"
            break
        info = prob.solver_stats.extra_stats if prob.solver_stats is not None else None
        solved = prob.status == cp.OPTIMAL
        round_bound = _dual_bound(info)
        if prob.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            if inc.assign is None:
                return _MilpOutcome("infeasible", False, bound, iterations, infeasible=True)
            # nothing better than the incumbent exists below the objective bound: it is optimal
            return _MilpOutcome("optimal", True, inc.value, iterations)
        if round_bound is not None:
            # every round is a relaxation of the (pruned, exact) problem: a valid lower bound
            bound = round_bound if bound is None else max(bound, round_bound)
        assign = _decode(x.value, columns.widget_of, columns.cand_of, W, require_all)
        if assign is None:
            if inc.assign is not None and solved:
                return _MilpOutcome("optimal", True, inc.value, iterations)
            status = "time limit reached before HiGHS found a better layout"
            break
        viol = problem.violations(assign, limit=MAX_PENDING_PAIRS + 1)
        if not viol:
            inc.offer(assign, value(assign), "milp")
            if solved:
                optimal, status = True, "optimal"
            break
        if not solved:
            break
        pending = {(w, v) for w, v, kind in viol if kind in ("spacing", "comovement")}
        if not pending or not rows.lazy:
            status = "constraint rows violated (numerical trouble)"
            break
    return _MilpOutcome(status, optimal, bound, iterations)


def _result(
    problem: PlacementProblem,
    coef: list,
    inc: _Incumbent,
    proof: _Proof,
    milp: _MilpOutcome,
    clock: Clock,
    require_all: bool,
    n: int,
    lp_fixed: int,
    lazy: bool,
) -> PlacementResult:
    """The PlacementResult of a solve: the incumbent, its proof of optimality or its gap."""
    optimal, status, bound = milp.optimal, milp.status, milp.bound
    if not optimal and require_all and proof.closes(bound, inc):
        # a better incumbent found late (MILP or LP rounding) meets an earlier proven bound
        optimal, status = True, "optimal"
        bound = proof.proven_bound(bound, inc)
    seconds = clock.elapsed()
    if inc.assign is None:
        return PlacementResult(
            np.full(problem.n_widgets, -1, dtype=np.int64),
            False,
            None,
            False,
            None,
            bound,
            seconds,
            "none",
            status if status != "optimal" else "no feasible layout found",
            milp.iterations,
            n,
            lp_fixed,
            lazy,
        )
    obj = float(inc.value)
    if bound is None and require_all:
        bound = float(sum(c.min() for c in coef if len(c)))  # conflict-free bound: always valid
    gap = None
    if optimal:
        gap = 0.0 if bound is None else max(0.0, (obj - bound) / max(abs(obj), 1e-9))
        gap = 0.0 if gap < 1e-9 else gap
    elif bound is not None:
        gap = max(0.0, (obj - bound) / max(abs(obj), 1e-9))
    return PlacementResult(
        np.asarray(inc.assign, dtype=np.int64),
        True,
        obj,
        optimal,
        gap,
        bound,
        seconds,
        "milp" if optimal else inc.source,
        status,
        milp.iterations,
        n,
        lp_fixed,
        lazy,
    )


def _lp_round(
    problem: PlacementProblem,
    xlp: np.ndarray,
    cvec: np.ndarray,
    widget_of: np.ndarray,
    cand_of: np.ndarray,
    deadline: float,
) -> np.ndarray | None:
    """A feasible assignment from an LP solution (greedy by LP value, then local search), or None.

    Columns are taken in order of decreasing LP value (ties: lower coefficient); a column is
    used when its widget is still free and it conflicts with no widget placed so far. Widgets
    the LP left unplaced take their cheapest free candidate. Then :func:`_local_search`.
    """
    W = problem.n_widgets
    assign = [-1] * W
    order = np.lexsort((cvec, -np.round(xlp, 9)))
    for j in order:
        w = int(widget_of[j])
        if assign[w] >= 0 or xlp[j] <= 1e-6:
            continue
        if time.perf_counter() > deadline:
            return None
        k = np.flatnonzero(problem.allowed[w] == cand_of[j])[0]
        if _free_mask(problem, w, assign)[k]:
            assign[w] = int(cand_of[j])
    for w in range(W):
        if assign[w] < 0:
            mask = _free_mask(problem, w, assign)
            if not mask.any():
                return None
            k = np.flatnonzero(mask)
            assign[w] = int(problem.allowed[w][k[np.argmin(problem.coef[w][k])]])
    return np.asarray(_local_search(problem, assign, deadline), dtype=np.int64)


def _decode(xv, widget_of: np.ndarray, cand_of: np.ndarray, W: int, require_all: bool) -> np.ndarray | None:
    """Assignment from a MILP column vector, or None when it is not a valid 0/1 assignment."""
    if xv is None:
        return None
    xv = np.asarray(xv, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(xv)) or np.any(np.abs(xv - np.round(xv)) > 1e-4):
        return None
    on = xv > 0.5
    counts = np.bincount(widget_of[on], minlength=W)
    if np.any(counts > 1) or (require_all and np.any(counts != 1)):
        return None
    assign = np.full(W, -1, dtype=np.int64)
    assign[widget_of[on]] = cand_of[on]
    return assign


def twin_pairs(problem: PlacementProblem, deadline: float | None = None) -> list[tuple[int, int]]:
    """Consecutive pairs of interchangeable widgets (same candidates, costs and spacing; no order rules).

    Swapping two such widgets changes neither the objective nor feasibility, so requiring the
    first to sit on a lower candidate index than the second (symmetry breaking) is exact. At the
    absolute ``deadline`` (``time.perf_counter``) the grouping stops: the pairs found so far are
    returned, and any subset of these chains is still exact (it only breaks less symmetry).
    """
    in_order = {w for b, a, _, _ in problem.order for w in (a, b)}
    W = problem.n_widgets
    # widgets with the same candidates, coefficients and shadow radius are grouped by a hash
    # first (no loop over all pairs), then checked exactly against the group's first member
    buckets: dict[tuple, list[list[int]]] = {}
    for w in range(W):
        if deadline is not None and time.perf_counter() > deadline:
            break
        if w in in_order:
            continue
        key = (problem.allowed[w].tobytes(), problem.coef[w].tobytes(), float(problem.shadow_radii[w]))
        groups = buckets.setdefault(key, [])
        for g in groups:
            v = g[0]
            others = np.ones(W, dtype=bool)
            others[[v, w]] = False
            if np.allclose(problem.min_dist[v, others], problem.min_dist[w, others]):
                g.append(w)
                break
        else:
            groups.append([w])
    return [(g[i], g[i + 1]) for groups in buckets.values() for g in groups for i in range(len(g) - 1)]


def _order_rows(problem: PlacementProblem, require_all: bool, cand_of, widget_of, n, deadline: float | None = None):
    """Order constraints (and twin symmetry breaking) as rows ``M x <= rhs``; exact because each widget sits once.

    Built sparse (one row touches only the columns of its two widgets), so many twins do not
    make a dense rows x columns matrix.
    """
    cols_of: dict[int, np.ndarray] = {}

    def cols(w: int) -> np.ndarray:
        if w not in cols_of:
            cols_of[w] = np.flatnonzero(widget_of == w)
        return cols_of[w]

    ri: list[np.ndarray] = []
    ci: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    rhs: list[float] = []

    def add(parts: list[tuple[np.ndarray, np.ndarray]], b: float) -> None:
        k = len(rhs)
        for c, v in parts:
            ri.append(np.full(len(c), k, np.int64))
            ci.append(c)
            vals.append(np.asarray(v, dtype=np.float64))
        rhs.append(b)

    if widget_of is not None and len(widget_of) and problem.n_widgets > 1:
        # widget_of is sorted (columns grouped by widget): slice instead of a full comparison per widget
        bounds = np.searchsorted(widget_of, np.arange(problem.n_widgets + 1))
        cols_of = (
            {w: np.arange(bounds[w], bounds[w + 1]) for w in range(problem.n_widgets)}
            if np.all(np.diff(widget_of) >= 0)
            else {}
        )
    for w, v in twin_pairs(problem, deadline=deadline):
        if deadline is not None and time.perf_counter() > deadline:
            break  # fewer symmetry rows: still exact (see twin_pairs)
        cw, cv = cols(w), cols(v)
        if require_all:  # label(w) <= label(v) - 1 with label = candidate index
            add([(cw, cand_of[cw].astype(np.float64)), (cv, -cand_of[cv].astype(np.float64))], -1.0)
        else:  # placed(v) <= placed(w)
            add([(cv, np.ones(len(cv))), (cw, -np.ones(len(cw)))], 0.0)
    for b, a, ax, gap in problem.order:
        proj = problem.positions[cand_of] @ ax if n else np.zeros(0)
        ca, cb = cols(a), cols(b)
        if require_all:  # -(proj_a - proj_b) <= -gap
            add([(ca, -proj[ca]), (cb, proj[cb])], -gap)
        else:
            # binding only when both are placed: proj_a - proj_b >= gap - M (2 - s_a - s_b)
            big = 2.0 * float(np.abs(proj).max(initial=0.0)) + abs(gap) + 1.0
            add([(ca, -proj[ca] + big), (cb, proj[cb] + big)], 2.0 * big - gap)
    if not rhs:
        return None, None
    m = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(ri), np.concatenate(ci))), shape=(len(rhs), n))
    m.sum_duplicates()
    return m, np.asarray(rhs)


def _reduced_cost_fixing(cvec, a_rows, packing, o_mat, o_rhs, upper: float, time_limit: float = 10.0):
    """LP relaxation bound and the columns that may still be 1 in a layout of value <= ``upper``.

    A column at its lower bound 0 with reduced cost ``rc`` raises the LP value to at least
    ``LP + rc`` when set to 1, so if ``LP + rc > upper`` no layout better than ``upper`` uses it.
    """
    from scipy.optimize import linprog

    n = len(cvec)
    if n == 0:
        return None
    blocks, rhs = [], []
    if packing is not None:
        blocks.append(packing)
        rhs.append(np.ones(packing.shape[0]))
    if o_mat is not None:
        blocks.append(o_mat)
        rhs.append(o_rhs)
    A_ub = sparse.vstack(blocks, format="csr") if blocks else None
    b_ub = np.concatenate(rhs) if rhs else None
    try:
        r = linprog(
            cvec,
            A_ub=A_ub,
            b_ub=b_ub,
            A_eq=a_rows,
            b_eq=np.ones(a_rows.shape[0]),
            bounds=(0, 1),
            method="highs-ds",
            options={"time_limit": float(time_limit)},
        )
    except ValueError:
        return None
    if r.status != 0 or r.lower is None or r.lower.marginals is None:
        return None
    rc = np.asarray(r.lower.marginals, dtype=np.float64)
    keep = (float(r.fun) + rc <= upper + 1e-9 * max(1.0, abs(upper))) | (r.x > 1e-9)
    return float(r.fun), keep, np.asarray(r.x, dtype=np.float64)


def _dual_bound(info) -> float | None:
    raw = getattr(info, "mip_dual_bound", None)
    if raw is None:
        return None
    try:
        b = float(raw)
    except (TypeError, ValueError):
        return None
    if not np.isfinite(b) or abs(b) > 1e20:
        return None
    return b
