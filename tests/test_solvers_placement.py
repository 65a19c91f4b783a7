"""solvers.placement: candidate thinning, heuristic feasibility, MILP == brute force, infeasibility."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from solvers.placement import (
    PlacementProblem,
    farthest_point_sample,
    greedy_local_search,
    propagate_order,
    solve_placement,
    voxel_min_cost,
)


def brute_force(prob: PlacementProblem):
    """Best objective over every assignment (independent of the solver): (value, assign) or (None, None)."""
    pos = prob.positions
    best, best_a = None, None
    W = prob.n_widgets
    for combo in itertools.product(*[range(len(a)) for a in prob.allowed]):
        cands = [int(prob.allowed[w][k]) for w, k in enumerate(combo)]
        ok = True
        for w, v in itertools.combinations(range(W), 2):
            d = np.linalg.norm(pos[cands[w]] - pos[cands[v]])
            if cands[w] == cands[v] or d < prob.min_dist[w, v]:
                ok = False
                break
        if ok:
            for b, a, ax, gap in prob.order:
                if (pos[cands[a]] - pos[cands[b]]) @ ax < gap - 1e-12:
                    ok = False
                    break
        if not ok:
            continue
        val = sum(float(prob.coef[w][k]) for w, k in enumerate(combo))
        if best is None or val < best - 1e-12:
            best, best_a = val, cands
    return best, best_a


def max_placeable(prob: PlacementProblem) -> int:
    """Largest number of widgets that can be placed together (brute force)."""
    W = prob.n_widgets
    for k in range(W, 0, -1):
        for sub in itertools.combinations(range(W), k):
            if brute_force(prob.subset(sub))[0] is not None:
                return k
    return 0


def random_problem(seed: int, n_widgets: int, n_cand: int = 40, order: bool = False, spread: float = 0.06):
    rng = np.random.default_rng(seed)
    pos = rng.random((n_cand, 3)) * spread
    allowed, coef = [], []
    for _ in range(n_widgets):
        k = int(rng.integers(6, 13))
        a = np.sort(rng.choice(n_cand, size=k, replace=False))
        allowed.append(a)
        coef.append(np.round(rng.random(k) * 3, 3))
    radii = rng.uniform(0.004, 0.01, n_widgets)
    md = 0.012 + radii[:, None] + radii[None, :]
    np.fill_diagonal(md, 0.0)
    rules = []
    if order and n_widgets >= 2:
        rules.append((0, 1, np.array([1.0, 0.0, 0.0]), 0.0))
    return PlacementProblem(pos, allowed, coef, md, rules)


def test_voxel_min_cost_picks_the_cheapest_point_of_each_voxel():
    pts = np.array([[0.1, 0.1, 0.1], [0.2, 0.3, 0.4], [1.5, 0.1, 0.1], [1.2, 0.9, 0.5], [0.9, 0.9, 0.9]])
    cost = np.array([5.0, 2.0, 7.0, 1.0, 3.0])
    idx = voxel_min_cost(pts, cost, 1.0)
    assert sorted(idx.tolist()) == [1, 3]  # voxel (0,0,0): point 1 (cost 2); voxel (1,0,0): point 3 (cost 1)


def test_farthest_point_sample_spreads_and_is_deterministic():
    rng = np.random.default_rng(0)
    a = rng.normal(0, 0.01, (200, 3))
    b = rng.normal(0, 0.01, (200, 3)) + [1.0, 0, 0]
    pts = np.vstack([a, b])
    s1 = farthest_point_sample(pts, 2, start=0)
    s2 = farthest_point_sample(pts, 2, start=0)
    assert np.array_equal(s1, s2)
    assert (s1 < 200).sum() == 1 and (s1 >= 200).sum() == 1  # one point in each cluster
    assert len(farthest_point_sample(pts, 1000)) == len(pts)


@pytest.mark.parametrize("seed", range(8))
def test_milp_equals_brute_force(seed):
    n_widgets = 2 + seed % 3  # 2..4 widgets, 40 candidates
    prob = random_problem(seed, n_widgets, order=seed % 2 == 1)
    ref, _ = brute_force(prob)
    res = solve_placement(prob, time_limit=20)
    if ref is None:
        assert not res.feasible and res.status == "infeasible"
        return
    assert res.feasible and res.optimal
    assert res.objective == pytest.approx(ref, rel=1e-4, abs=1e-9)  # HiGHS proves optimality to 1e-4
    assert prob.violations(res.assign) == []
    assert res.gap <= 1e-4


@pytest.mark.parametrize("seed", range(3))
def test_pruning_and_lazy_rows_do_not_change_the_optimum(seed):
    prob = random_problem(100 + seed, 4)
    ref, _ = brute_force(prob)
    if ref is None:
        pytest.skip("random instance happened to be infeasible")
    plain = solve_placement(prob, time_limit=20, prune=False, use_balls=False)
    lazy = solve_placement(prob, time_limit=20, max_full_nnz=0)
    assert plain.objective == pytest.approx(ref, rel=1e-4, abs=1e-9)
    assert lazy.objective == pytest.approx(ref, rel=1e-4, abs=1e-9)
    assert lazy.optimal and plain.optimal


def test_heuristic_returns_a_feasible_layout():
    prob = random_problem(7, 4, spread=0.2)
    sol = greedy_local_search(prob, time_limit=0.5)
    assert sol is not None
    assert prob.violations(sol) == []
    ref, _ = brute_force(prob)
    assert prob.value(sol) >= ref - 1e-9


def test_infeasible_spacing_is_reported_and_max_count_matches_brute_force():
    # 5 candidates on a line 10 mm apart; widgets need 25 mm: at most 2 fit (0, 30 or 40 mm ...)
    pos = np.array([[0.01 * i, 0.0, 0.0] for i in range(5)])
    W = 3
    prob = PlacementProblem(
        pos, [np.arange(5)] * W, [np.arange(5, dtype=float)] * W, np.full((W, W), 0.025) - np.eye(W) * 0.025
    )
    assert brute_force(prob)[0] is None
    res = solve_placement(prob, time_limit=10)
    assert not res.feasible and res.status == "infeasible"
    most = solve_placement(prob, time_limit=10, require_all=False)
    assert int(np.sum(most.assign >= 0)) == max_placeable(prob) == 2


def test_order_rules_hold_and_propagation_is_exact():
    pos = np.array([[0.0, 0, 0], [0.05, 0, 0], [0.10, 0, 0], [0.15, 0, 0]])
    coef = [np.array([0.0, 1.0, 2.0, 3.0]), np.array([3.0, 2.0, 1.0, 0.0])]
    # widget 1 must come after widget 0 along -x by 60 mm (so widget 1 left of widget 0)
    prob = PlacementProblem(
        pos,
        [np.arange(4), np.arange(4)],
        coef,
        np.array([[0, 0.02], [0.02, 0]]),
        [(0, 1, np.array([-1.0, 0, 0]), 0.06)],
    )
    keep = propagate_order(prob)
    assert keep[0].tolist() == [2, 3] and keep[1].tolist() == [0, 1]
    ref, ref_a = brute_force(prob)
    res = solve_placement(prob, time_limit=10)
    assert res.objective == pytest.approx(ref)
    assert res.assign.tolist() == ref_a == [2, 0]
    impossible = PlacementProblem(
        pos, [np.arange(4), np.arange(4)], coef, np.array([[0, 0.02], [0.02, 0]]), [(0, 1, np.array([1.0, 0, 0]), 0.2)]
    )
    assert solve_placement(impossible, time_limit=10).status == "infeasible"


def test_time_limit_returns_a_heuristic_layout_marked_not_optimal():
    rng = np.random.default_rng(3)
    pos = rng.random((3000, 3)) * 0.08
    W = 8
    coef = [np.linalg.norm(pos - pos[k], axis=1) for k in rng.choice(3000, W)]
    md = np.full((W, W), 0.027)
    np.fill_diagonal(md, 0)
    prob = PlacementProblem(pos, [np.arange(3000)] * W, coef, md)
    res = solve_placement(prob, time_limit=0.3, heuristic_seconds=0.2)
    assert res.feasible
    assert prob.violations(res.assign) == []
    # 8 widgets x 3000 candidates cannot be proven in 0.3 s: the heuristic's layout comes back,
    # marked not optimal, with the gap to the proven lower bound
    assert not res.optimal and res.method == "heuristic"
    assert "heuristic" in res.status
    assert res.bound is not None and res.bound <= res.objective
    assert res.gap == pytest.approx((res.objective - res.bound) / res.objective) and res.gap > 1e-4


def all_feasible(prob: PlacementProblem):
    """Every feasible assignment (candidate index per widget) by enumeration."""
    pos = prob.positions
    out = []
    for combo in itertools.product(*[range(len(a)) for a in prob.allowed]):
        cands = [int(prob.allowed[w][k]) for w, k in enumerate(combo)]
        if all(
            cands[w] != cands[v] and np.linalg.norm(pos[cands[w]] - pos[cands[v]]) >= prob.min_dist[w, v]
            for w, v in itertools.combinations(range(prob.n_widgets), 2)
        ):
            out.append(combo)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_ball_clique_rows_cut_off_no_feasible_layout(seed):
    # the rows are valid inequalities: every feasible 0/1 layout (so the brute-force optimum too)
    # satisfies them, with the size-dependent radii of ball_radii
    from solvers.placement import _ball_rows, ball_radii

    prob = random_problem(200 + seed, 2 + seed % 3, n_cand=30, spread=0.04)
    W = prob.n_widgets
    r = ball_radii(prob, range(W))
    for w, v in itertools.combinations(range(W), 2):
        assert r[w] + r[v] <= prob.min_dist[w, v] + 1e-15
    kept = [np.arange(len(a)) for a in prob.allowed]
    offsets = np.concatenate([[0], np.cumsum([len(a) for a in prob.allowed])])
    rows = _ball_rows(prob, list(range(W)), offsets, kept)
    assert rows is not None and rows.shape[0] > 0
    feasible = all_feasible(prob)
    ref, _ = brute_force(prob)
    assert (ref is None) == (not feasible)
    for combo in feasible:
        x = np.zeros(int(offsets[-1]))
        x[[offsets[w] + k for w, k in enumerate(combo)]] = 1.0
        assert np.all(rows @ x <= 1.0 + 1e-12)
    # and the rows are not empty constraints: some infeasible pair of placements violates one
    full = rows.toarray()
    assert np.any(full.sum(axis=1) >= 2)


def test_objective_quantum():
    from solvers.placement import objective_quantum

    assert objective_quantum([np.array([1 / 66, 3 / 660, 2.0]), np.array([0.5])]) == pytest.approx(1 / 660)
    assert objective_quantum([np.array([0.25, 0.75]), np.array([1.5])]) == pytest.approx(0.25)
    assert objective_quantum([np.array([0.1, np.pi])]) is None  # no common quantum worth using
    assert objective_quantum([np.zeros(3)]) is None


@pytest.mark.parametrize("seed", range(6))
def test_quantised_costs_lp_proof_equals_brute_force(seed):
    # costs on a lattice (multiples of 1/7) exercise the quantum proof and the ball-only LP stage
    prob = random_problem(300 + seed, 2 + seed % 3)
    prob = PlacementProblem(prob.positions, prob.allowed, [np.round(c * 7) / 7 for c in prob.coef], prob.min_dist)
    ref, _ = brute_force(prob)
    res = solve_placement(prob, time_limit=20)
    if ref is None:
        assert not res.feasible
        return
    assert res.feasible and res.optimal
    assert res.objective == pytest.approx(ref, rel=1e-9, abs=1e-9)
    assert prob.violations(res.assign) == []
    assert res.bound <= ref + 1e-9
    no_balls = solve_placement(prob, time_limit=20, use_balls=False)
    assert no_balls.objective == pytest.approx(ref, rel=1e-9, abs=1e-9)


def test_order_reduced_problem_keeps_the_comovement_shadows():
    """Order rules that narrow the candidates must not drop the shadows: the cheapest layout
    without them (a at x=0, b at x=20 mm) puts b on a's co-moved fingertip, so it is refused."""
    pos = np.array([[0.01 * i, 0.0, 0.0] for i in range(10)])
    cand = np.arange(10)
    coef = [np.abs(pos[:, 0] - 0.0), np.abs(pos[:, 0] - 0.02)]  # a wants x=0, b wants x=20 mm
    md = np.array([[0.0, 0.001], [0.001, 0.0]])
    rule = [(0, 1, np.array([1.0, 0.0, 0.0]), 0.015)]  # b at least 15 mm right of a: narrows b's candidates
    plain = PlacementProblem(pos, [cand, cand], coef, md, rule)
    assert propagate_order(plain)[1].tolist() == list(range(2, 10))
    res0 = solve_placement(plain, time_limit=10)
    assert res0.optimal and pos[res0.assign][:, 0].tolist() == [0.0, 0.02]
    # candidate 0's shadow lies at x=20 mm: a widget within 5 mm of it conflicts with a on 0
    shadowed = PlacementProblem(
        pos,
        [cand, cand],
        coef,
        md,
        rule,
        shadow_points=[[0.02, 0.0, 0.0]],
        shadow_owner=[0],
        shadow_dist=[0.005, 0.005],
    )
    res = solve_placement(shadowed, time_limit=10)
    assert res.feasible and res.optimal
    assert shadowed.violations(res.assign) == []
    assert res.objective == pytest.approx(0.01)  # the best layout clear of the shadow costs 10 mm more


def test_an_absolute_deadline_shortens_the_solve():
    """solve_placement(deadline=...) ends by the caller's deadline even with a long time_limit."""
    import time

    rng = np.random.default_rng(3)
    pos = rng.random((3000, 3)) * 0.08
    W = 8
    coef = [np.linalg.norm(pos - pos[k], axis=1) for k in rng.choice(3000, W)]
    md = np.full((W, W), 0.027)
    np.fill_diagonal(md, 0)
    prob = PlacementProblem(pos, [np.arange(3000)] * W, coef, md)
    t0 = time.perf_counter()
    res = solve_placement(prob, time_limit=120, deadline=t0 + 0.6)
    wall = time.perf_counter() - t0
    # on a quiet machine the MILP may even be proven optimal inside the 0.6 s; either way the
    # answer is a valid layout and the call ends by the caller's deadline, not the time_limit
    assert res.feasible and prob.violations(res.assign) == []
    assert wall < 0.6 + 4.0, wall  # generous for a loaded machine; the time_limit alone would allow 120 s
    t0 = time.perf_counter()
    sol = greedy_local_search(prob, time_limit=120, deadline=t0 + 0.3)
    assert sol is not None and time.perf_counter() - t0 < 0.3 + 4.0


def twin_problem(seed: int, groups: tuple[int, ...], n_cand: int = 14, spread: float = 0.05) -> PlacementProblem:
    """Groups of identical widgets (same candidates, costs and size) on random candidates."""
    rng = np.random.default_rng(seed)
    pos = rng.random((n_cand, 3)) * spread
    allowed, coef, radii = [], [], []
    for size in groups:
        k = int(rng.integers(7, n_cand + 1))
        a = np.sort(rng.choice(n_cand, size=k, replace=False))
        c = np.round(rng.random(k) * 3, 3)
        r = rng.uniform(0.003, 0.008)
        for _ in range(size):
            allowed.append(a.copy())
            coef.append(c.copy())
            radii.append(r)
    rad = np.array(radii)
    md = 0.01 + rad[:, None] + rad[None, :]
    np.fill_diagonal(md, 0.0)
    return PlacementProblem(pos, allowed, coef, md, [])


@pytest.mark.parametrize("seed", range(8))
def test_twin_search_equals_brute_force(seed):
    from solvers.placement import search_groups, twin_groups

    prob = twin_problem(300 + seed, ((3, 1), (2, 2), (4,), (2, 1, 1), (3, 2), (5,), (2, 2, 1), (1, 3))[seed])
    groups = twin_groups(prob)
    assert sum(len(g) for g in groups) == prob.n_widgets
    assert max(len(g) for g in groups) >= 2  # the problem has twins, so the search is what runs
    want, _ = brute_force(prob)
    kept = [np.arange(len(a)) for a in prob.allowed]
    found = search_groups(prob, kept, lambda best: best - 1e-9, np.inf, deadline=np.inf, groups=groups)
    assert found is not None and found.proven
    res = solve_placement(prob, time_limit=30)
    if want is None:
        assert found.assign is None
        assert not res.feasible and res.status == "infeasible"
        return
    assert found.assign is not None and not prob.violations(found.assign)
    assert prob.value(found.assign) == pytest.approx(want, abs=1e-9)
    assert res.optimal and res.objective == pytest.approx(want, abs=1e-9)
    assert not prob.violations(res.assign)
    # the MILP alone (no twin search) proves the same optimum
    milp = solve_placement(prob, time_limit=30, twin_search=False)
    assert milp.optimal and milp.objective == pytest.approx(want, abs=1e-9) and milp.method == "milp"


def test_twin_groups_follow_the_twin_pairs():
    from solvers.placement import twin_groups

    prob = twin_problem(5, (3, 1, 2))
    assert sorted(map(sorted, twin_groups(prob))) == [[0, 1, 2], [3], [4, 5]]


def test_twin_search_stops_at_its_deadline_without_a_proof():
    from solvers.placement import search_groups

    prob = twin_problem(11, (4,), n_cand=14)
    kept = [np.arange(len(a)) for a in prob.allowed]
    assert search_groups(prob, kept, lambda best: best, np.inf, deadline=0.0) is None  # before its masks


def test_twin_search_refuses_what_cannot_fit():
    prob = twin_problem(3, (4,), n_cand=10, spread=0.012)  # four 16-26 mm-apart widgets in a 12 mm cube
    assert brute_force(prob)[0] is None
    res = solve_placement(prob, time_limit=30)
    assert not res.feasible and res.status == "infeasible" and res.method == "search"


@pytest.mark.parametrize("seed", range(3))
def test_twin_search_with_shadows_equals_enumeration(seed):
    """Co-movement shadows: the search's optimum equals the best enumerated layout without violations."""
    base = twin_problem(400 + seed, ((3, 1), (2, 2), (3,))[seed], n_cand=12)
    rng = np.random.default_rng(seed)
    owner = np.repeat(np.arange(12), 2)
    pts = base.positions[owner] + rng.normal(0, 0.01, (len(owner), 3))
    sd = np.full(base.n_widgets, 0.02)  # large enough that the shadows bind (seeds 0, 1: a worse optimum)
    prob = PlacementProblem(base.positions, base.allowed, base.coef, base.min_dist, [], None, pts, owner, sd)
    best = None
    for combo in itertools.product(*[range(len(a)) for a in prob.allowed]):
        cands = [int(prob.allowed[w][k]) for w, k in enumerate(combo)]
        if not prob.violations(cands):
            val = prob.value(cands)
            best = val if best is None else min(best, val)
    res = solve_placement(prob, time_limit=30)
    if best is None:
        assert not res.feasible
    else:
        assert res.optimal and res.method == "search" and res.objective == pytest.approx(best, abs=1e-9)
        assert not prob.violations(res.assign)
