"""Widget placement, the constraint rows: conflict pairs, star rows, ball cliques, order and twin rows."""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from solvers.placement_model import COINCIDENT, PlacementProblem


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
