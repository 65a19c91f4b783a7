"""Widget placement, exact branch-and-bound over groups of identical widgets (issue 29).

Interchangeable widgets (:func:`solvers.placement_rows.twin_pairs`: the same candidates, costs,
spacing and shadows, no order rule) make the MILP symmetric: ``k`` identical buttons have ``k!``
equal layouts, and HiGHS spends its time on the copies (5 identical thumb buttons on a box GraV
stopped at a 13 % gap after 30 s). Here each group of ``k`` twins is one set of ``k`` distinct
candidates, chosen in increasing candidate order (the symmetry is gone, not just cut by rows),
by a depth-first search with bit-set compatibility masks:

* candidates of each group are sorted by cost, and a node's candidates for group ``h`` are the
  bits of ``mask[h]`` (compatible with every widget placed so far, distance and shadows);
* the lower bound of a node is its cost plus, for every group, the sum of the ``need[h]``
  cheapest compatible candidates (their conflicts with each other ignored: a relaxation); a node
  whose bound exceeds the proof threshold of the best layout so far (``UB - q`` with an objective
  quantum) is cut, and as the bound only grows along a group's sorted candidates, the loop over
  them stops at the first cut.

Exact when it finishes: every layout better than the incumbent is reached unless a valid bound
cut it. It stops at its deadline with the best layout found (not proven).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from solvers.placement_model import PlacementProblem
from solvers.placement_rows import _conflict_pairs, twin_pairs

#: Above this many mask bits (sum over group pairs of n_g x n_h) the masks are not built.
MAX_MASK_BITS = 12_000_000
#: Rough speed of building the masks (conflict pairs + packing; one pair of groups is not
#: interruptible): with fewer seconds left than the bits need at this speed, no search.
MASK_BITS_PER_SECOND = 5_000_000
#: More widgets than this: no search (its recursion is one level per widget).
MAX_SEARCH_WIDGETS = 200


@dataclass
class SearchOutcome:
    """What the search established: its best layout (None: none better than ``upper``) and whether it is proven."""

    assign: np.ndarray | None
    value: float
    proven: bool
    nodes: int


def twin_groups(problem: PlacementProblem, deadline: float | None = None) -> list[list[int]]:
    """The widgets as groups of interchangeable widgets (chains of :func:`twin_pairs`; singletons too)."""
    parent = list(range(problem.n_widgets))
    for w, v in twin_pairs(problem, deadline=deadline):
        parent[v] = parent[w]  # pairs come as consecutive chains (w, v), (v, u), ... of one group
    groups: dict[int, list[int]] = {}
    for w in range(problem.n_widgets):
        r = w
        while parent[r] != r:
            r = parent[r]
        groups.setdefault(r, []).append(w)
    return list(groups.values())


def _masks(problem: PlacementProblem, groups, cands, deadline: float) -> list[list[list[int]]] | None:
    """``comp[g][h][i]``: bit set of group ``h``'s candidates compatible with a widget of ``g`` on its ``i``-th."""
    G = len(groups)
    comp: list[list[list[int]]] = [[[] for _ in range(G)] for _ in range(G)]
    for g in range(G):
        for h in range(g, G):
            if time.perf_counter() > deadline:
                return None
            ok = np.ones((len(cands[g]), len(cands[h])), dtype=bool)
            if g != h or len(groups[g]) > 1:
                wg = groups[g][0]
                wh = groups[h][1] if g == h else groups[h][0]  # a group's two widgets for its own spacing
                i, j = _conflict_pairs(problem, wg, wh, cands[g], cands[h])
                ok[i, j] = False
                if g == h:
                    ok[j, i] = False
            if g == h:
                np.fill_diagonal(ok, False)  # one widget per candidate
            for a, b, m in ((g, h, ok), (h, g, ok.T)) if g != h else ((g, h, ok),):
                packed = np.packbits(m, axis=1, bitorder="little")
                comp[a][b] = [int.from_bytes(row.tobytes(), "little") for row in packed]
    return comp


def search_groups(
    problem: PlacementProblem,
    kept: list[np.ndarray],
    threshold,
    upper: float,
    deadline: float,
    groups: list[list[int]] | None = None,
) -> SearchOutcome | None:
    """Branch-and-bound over twin groups on the kept candidates (see the module docstring).

    ``threshold(best)`` is the value a layout must reach to beat ``best`` (:class:`_Proof`);
    ``upper`` the incumbent's value (``inf`` for none). None when the masks are too large or the
    deadline passes while building them; else the best layout better than ``upper`` (or None)
    and whether the search finished (then nothing better exists).
    """
    if problem.n_widgets > MAX_SEARCH_WIDGETS:
        return None
    groups = twin_groups(problem, deadline) if groups is None else groups
    cands, costs = [], []
    for grp in groups:
        k = np.unique(np.concatenate([kept[w] for w in grp]))  # twins: same allowed and coef
        o = np.argsort(problem.coef[grp[0]][k], kind="stable")
        cands.append(problem.allowed[grp[0]][k[o]])
        costs.append(problem.coef[grp[0]][k[o]].astype(np.float64).tolist())
    bits = sum(len(a) * len(b) for a in cands for b in cands)
    if bits > MAX_MASK_BITS or bits > MASK_BITS_PER_SECOND * (deadline - time.perf_counter()):
        return None
    if any(len(c) < len(g) for c, g in zip(cands, groups)):
        return SearchOutcome(None, np.inf, True, 0)  # a group has fewer candidates than widgets
    comp = _masks(problem, groups, cands, deadline)
    if comp is None:
        return None
    G = len(groups)
    need0 = [len(g) for g in groups]
    # the groups that cost most first: their choice raises the bound fastest
    seq = [
        g for g in sorted(range(G), key=lambda g: (-sum(costs[g][: need0[g]]), len(cands[g]))) for _ in range(need0[g])
    ]
    state = {"best": None, "value": float(upper), "limit": threshold(upper), "nodes": 0, "stopped": False}

    def low_sum(mask: int, m: int, cost: list) -> float | None:
        s = 0.0
        for _ in range(m):
            if not mask:
                return None
            b = mask & -mask
            s += cost[b.bit_length() - 1]
            mask ^= b
        return s

    def group_bound(mask: int, m: int, h: int) -> float | None:
        # one step of look-ahead: the cheapest candidate b is used (the rest compatible with it)
        # or not (the rest without it); either way at least this much
        if m == 1 or not mask:
            return low_sum(mask, m, costs[h])
        b = mask & -mask
        i = b.bit_length() - 1
        used = low_sum(mask & comp[h][h][i], m - 1, costs[h])
        unused = low_sum(mask ^ b, m, costs[h])
        if used is None:
            return unused
        used += costs[h][i]
        return used if unused is None else min(used, unused)

    def rest_bound(masks, need, skip: int) -> float | None:
        s = 0.0
        for h in range(G):
            if h != skip and need[h]:
                v = group_bound(masks[h], need[h], h)
                if v is None:
                    return None
                s += v
        return s

    def dfs(depth: int, masks: list[int], need: list[int], cost: float, picks: list[tuple[int, int]]) -> None:
        state["nodes"] += 1
        if state["nodes"] % 2048 == 0 and time.perf_counter() > deadline:
            state["stopped"] = True
        if state["stopped"]:
            return
        if depth == len(seq):
            if cost < state["value"] - 1e-12:
                state["best"], state["value"] = list(picks), cost
                state["limit"] = threshold(cost)
            return
        g = seq[depth]
        others = rest_bound(masks, need, g)
        if others is None:
            return
        mask = masks[g]
        need[g] -= 1
        while mask:
            b = mask & -mask
            i = b.bit_length() - 1
            own = low_sum(mask, need[g] + 1, costs[g])  # this candidate and the cheapest after it
            if own is None or cost + own + others > state["limit"]:
                break  # the bound only grows along the sorted candidates
            mask ^= b
            mine = masks[g] & comp[g][g][i] & mask  # the group's next widget sits on a later candidate
            if need[g]:
                ahead = group_bound(mine, need[g], g)  # the group's rest after this pick, looking ahead
                if ahead is None or cost + costs[g][i] + ahead + others > state["limit"]:
                    continue
            nxt = [m & comp[g][h][i] for h, m in enumerate(masks)]
            nxt[g] = mine
            picks.append((g, i))
            dfs(depth + 1, nxt, need, cost + costs[g][i], picks)
            picks.pop()
            if state["stopped"]:
                break
        need[g] += 1

    full = [(1 << len(c)) - 1 for c in cands]
    dfs(0, full, list(need0), 0.0, [])
    assign = None
    if state["best"] is not None:
        assign = np.full(problem.n_widgets, -1, dtype=np.int64)
        slot = [0] * G
        for g, i in state["best"]:
            assign[groups[g][slot[g]]] = cands[g][i]
            slot[g] += 1
    return SearchOutcome(assign, float(state["value"]), not state["stopped"], int(state["nodes"]))
