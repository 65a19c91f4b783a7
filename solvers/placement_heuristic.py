"""Widget placement, the heuristic: greedy construction + local search, and the rounding of an LP solution."""

from __future__ import annotations

import itertools
import time

import numpy as np

from solvers.placement_model import PlacementProblem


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
