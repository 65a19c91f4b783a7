"""solvers/parallel.py: the thread setting, map_threads' order and errors, split_rows' ranges."""

from __future__ import annotations

import threading

import pytest

from solvers import parallel


def test_the_setting_decides(monkeypatch):
    monkeypatch.delenv(parallel.ENV, raising=False)
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    assert parallel.threads() == parallel.cores()
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")  # what the batch's workers set
    assert parallel.threads() == 1
    monkeypatch.setenv(parallel.ENV, "3")
    assert parallel.threads() == 3
    with parallel.limit(2):
        assert parallel.threads() == 2
    assert parallel.threads() == 3
    monkeypatch.setenv(parallel.ENV, "zero")  # not a count: the next source
    assert parallel.threads() == 1
    with pytest.raises(ValueError, match="thread count"):
        with parallel.limit(0):
            pass


def test_map_threads_keeps_the_items_order_and_runs_on_threads():
    names = []

    def work(x):
        names.append(threading.current_thread().name)
        return x * x

    items = list(range(9))
    assert parallel.map_threads(work, items, 3, weight=lambda x: -x) == [x * x for x in items]
    assert all(n.startswith("grav-finger") for n in names)
    names.clear()
    assert parallel.map_threads(work, items, 1) == [x * x for x in items]
    assert set(names) == {threading.current_thread().name}


def test_map_threads_raises_the_first_failing_item_in_order():
    def work(x):
        if x in (2, 5):
            raise ValueError(f"item {x}")
        return x

    with pytest.raises(ValueError, match="item 2"):
        parallel.map_threads(work, list(range(8)), 2, weight=lambda x: x)  # 5 starts before 2


def test_threads_inherit_the_limit_of_the_caller():
    with parallel.limit(3):
        seen = parallel.map_threads(lambda _x: parallel.threads(), [0, 1, 2], 2)
    assert seen == [3, 3, 3]


@pytest.mark.parametrize("n, parts", [(0, 2), (1, 3), (10, 3), (11, 4), (100, 1)])
def test_split_rows_covers_every_row_once_in_order(n, parts):
    pieces = parallel.split_rows(n, lambda lo, hi: list(range(lo, hi)), parts)
    assert [r for p in pieces for r in p] == list(range(n))
    assert len(pieces) == max(1, min(parts, n))
