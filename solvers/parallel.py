"""Threads for the simulation: one setting, two levels, the same answers bit for bit.

The compiled kernels release the GIL (``njit(nogil=True)``; the AOT module's wrappers are built
with numba's ``release_gil`` flag, solvers/kernels.py), so plain Python threads run them on
several cores without loading numba's threading layer:

- :func:`map_threads` runs independent tasks (the fingers of a simulation, largest first) on up
  to :func:`threads` threads and returns their results in the tasks' order;
- :func:`split_rows` cuts one large kernel call into row ranges, runs the first in the calling
  thread and the others on a small helper pool, and returns the pieces in order.

A kernel's rows (or prefixes) are independent, each writes only its own outputs, so the pieces
give the same values as one call; the tests compare them bit for bit.

**One setting decides:** :envvar:`GRAV_DESIGN_THREADS` (an integer >= 1); unset, the
``NUMBA_NUM_THREADS`` that the batch's worker processes set to 1 (one process per core), else
the cores this process may use. :func:`limit` overrides it for the current thread (the
``threads=`` argument of ``simulate``); the finger threads of :func:`map_threads` inherit it.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Iterator, Sequence, TypeVar

__all__ = ["ENV", "threads", "limit", "map_threads", "split_rows", "cpu_clock"]

ENV = "GRAV_DESIGN_THREADS"
T = TypeVar("T")
R = TypeVar("R")

_LOCAL = threading.local()  # .limit: this thread's override; .helper_cpu: CPU seconds of its split work
_POOL_LOCK = threading.Lock()
_POOL: dict[int, ThreadPoolExecutor] = {}


def _env_threads() -> int | None:
    for var in (ENV, "NUMBA_NUM_THREADS"):
        value = os.environ.get(var, "").strip()
        if value:
            try:
                n = int(value)
            except ValueError:
                continue
            if n >= 1:
                return n
    return None


def cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def threads() -> int:
    """Threads a simulation may use: this thread's :func:`limit`, else :envvar:`GRAV_DESIGN_THREADS`,
    else ``NUMBA_NUM_THREADS``, else :func:`cores`."""
    n = getattr(_LOCAL, "limit", None)
    if n is None:
        n = _env_threads()
    return max(1, int(n if n is not None else cores()))


@contextlib.contextmanager
def limit(n: int | None) -> Iterator[int]:
    """Use ``n`` threads (None: the setting) in this thread until the block ends; yields the count."""
    if n is not None and (not isinstance(n, int) or isinstance(n, bool) or n < 1):
        raise ValueError(f"the thread count must be an integer >= 1, got {n!r}")
    old = getattr(_LOCAL, "limit", None)
    _LOCAL.limit = n if n is not None else old
    try:
        yield threads()
    finally:
        _LOCAL.limit = old


def cpu_clock() -> float:
    """CPU seconds of this thread plus those its :func:`split_rows` pieces took on helper threads
    (per-task CPU time that stays right when tasks run side by side)."""
    return time.thread_time() + getattr(_LOCAL, "helper_cpu", 0.0)


def _helpers(n: int) -> ThreadPoolExecutor:
    """The shared helper pool with ``n`` workers (created once per size; they only run leaf work)."""
    with _POOL_LOCK:
        pool = _POOL.get(n)
        if pool is None:
            pool = _POOL[n] = ThreadPoolExecutor(max_workers=n, thread_name_prefix="grav-kernel")
        return pool


def _timed(fn: Callable[[int, int], R], lo: int, hi: int) -> tuple[R, float]:
    c0 = time.thread_time()
    out = fn(lo, hi)
    return out, time.thread_time() - c0


def split_rows(n: int, fn: Callable[[int, int], R], parts: int | None = None) -> list[R]:
    """``[fn(lo, hi) for each of `parts` contiguous ranges of range(n)]``, the first range in this
    thread and the others on helper threads (``parts`` default :func:`threads`). ``fn`` must only
    write outputs of its own rows."""
    parts = max(1, min(threads() if parts is None else parts, n))
    bounds = [n * i // parts for i in range(parts + 1)]
    if parts == 1:
        return [fn(0, n)]
    pool = _helpers(parts - 1)
    futures = [pool.submit(_timed, fn, bounds[i], bounds[i + 1]) for i in range(1, parts)]
    first = fn(bounds[0], bounds[1])
    out = [first]
    extra = 0.0
    for f in futures:
        r, cpu = f.result()
        out.append(r)
        extra += cpu
    _LOCAL.helper_cpu = getattr(_LOCAL, "helper_cpu", 0.0) + extra
    return out


def map_threads(
    fn: Callable[[T], R], items: Sequence[T], n_threads: int | None = None, weight: Callable[[T], float] | None = None
) -> list[R]:
    """``[fn(x) for x in items]`` on up to ``n_threads`` threads (default :func:`threads`), the
    heaviest ``weight`` first; results in the items' order. When tasks fail, the exception of the
    first failing item (in the items' order) is raised after all have ended."""
    n = threads() if n_threads is None else max(1, int(n_threads))
    if n <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    inherited = threads()
    order = sorted(range(len(items)), key=lambda i: -weight(items[i])) if weight is not None else range(len(items))

    def run(i: int) -> R:
        with limit(inherited):
            return fn(items[i])

    pool = ThreadPoolExecutor(max_workers=min(n, len(items)), thread_name_prefix="grav-finger")
    try:
        futures = {i: pool.submit(run, i) for i in order}
        results: list[Any] = []
        for i in range(len(items)):
            exc = futures[i].exception()
            if exc is not None:
                raise exc
            results.append(futures[i].result())
    finally:  # on an error or Ctrl-C the tasks not started yet are dropped; the running ones end
        pool.shutdown(wait=True, cancel_futures=True)
    return results
