"""Flood fill over a lattice: equal to the brute-force labelling on random validity grids."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.floodfill import flood_fill, flood_fill_bruteforce


def _oracle(lower, valid_grid):
    calls = []

    def f(k):
        calls.append(len(k))
        return valid_grid[tuple((k - lower).T)]

    return f, calls


@st.composite
def lattices(draw):
    d = draw(st.integers(1, 5))
    shape = [draw(st.integers(1, 6)) for _ in range(d)]
    lower = np.array([draw(st.integers(-4, 0)) for _ in range(d)], dtype=np.int64)
    upper = lower + np.array(shape) - 1
    start = np.array([draw(st.integers(int(lo), int(hi))) for lo, hi in zip(lower, upper)], dtype=np.int64)
    p = draw(st.floats(0.2, 0.95))
    seed = draw(st.integers(0, 2**31 - 1))
    valid = np.random.default_rng(seed).random(shape) < p
    return lower, upper, start, valid


@settings(max_examples=300, deadline=None)
@given(lattices(), st.integers(1, 50))
def test_flood_fill_equals_bruteforce(case, batch):
    lower, upper, start, valid = case
    f, calls = _oracle(lower, valid)
    got = flood_fill(lower, upper, start, f, batch_size=batch)
    ref = flood_fill_bruteforce(lower, upper, start, _oracle(lower, valid)[0])
    np.testing.assert_array_equal(got.valid, ref.valid)
    np.testing.assert_array_equal(got.invalid, ref.invalid)
    # only the component and its invalid frontier are evaluated, each once, in bounded batches
    assert got.n_evaluated == len(got.valid) + len(got.invalid) == sum(calls)
    assert max(calls) <= batch


def test_known_grid_and_order():
    # 2-D corridor: a wall at column 2 with a gap in row 3
    valid = np.ones((5, 5), bool)
    valid[:, 2] = False
    valid[3, 2] = True
    valid[0, 4] = False
    lower = np.array([0, 0])
    f, _ = _oracle(lower, valid)
    r = flood_fill(lower, [4, 4], [0, 0], f)
    assert len(r.valid) == 5 * 5 - 5 + 1 - 1
    keys = r.valid[:, 0] * 5 + r.valid[:, 1]
    assert np.all(np.diff(keys) > 0)  # lexicographic
    # removing the gap cuts the right half off
    valid[3, 2] = False
    r2 = flood_fill(lower, [4, 4], [0, 0], _oracle(lower, valid)[0])
    assert len(r2.valid) == 10 and np.all(r2.valid[:, 1] < 2)


def test_invalid_start():
    valid = np.zeros((3, 3), bool)
    r = flood_fill([0, 0], [2, 2], [1, 1], _oracle(np.array([0, 0]), valid)[0])
    assert len(r.valid) == 0 and r.n_evaluated == 1 and r.invalid.tolist() == [[1, 1]]


def test_sparse_visited_set_matches_dense(monkeypatch):
    import solvers.floodfill as ff

    rng = np.random.default_rng(3)
    valid = rng.random((7, 6, 5, 4)) < 0.7
    valid[3, 3, 2, 1] = True
    lower = np.array([-3, -3, -2, -1])
    a = flood_fill(lower, lower + [6, 5, 4, 3], [0, 0, 0, 0], _oracle(lower, valid)[0])
    monkeypatch.setattr(ff, "DENSE_LIMIT", 10)
    b = flood_fill(lower, lower + [6, 5, 4, 3], [0, 0, 0, 0], _oracle(lower, valid)[0])
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_array_equal(a.invalid, b.invalid)
    assert a.n_evaluated == b.n_evaluated


def test_bad_arguments():
    with pytest.raises(ValueError):
        flood_fill([0, 0], [2, 2], [3, 0], lambda k: np.ones(len(k), bool))
    with pytest.raises(ValueError):
        flood_fill([0, 0], [-1, 2], [0, 0], lambda k: np.ones(len(k), bool))
    with pytest.raises(ValueError):
        flood_fill([0, 0], [2, 2], [0, 0], lambda k: np.ones(len(k) + 1, bool))
