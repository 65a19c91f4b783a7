"""Complete, deterministic flood fill over an integer lattice (a discretised joint space).

The lattice holds every integer vector ``k`` with ``lower <= k <= upper`` (one axis per
degree of freedom). Two nodes are neighbours when they differ by one step along exactly one
axis (2·d neighbours, "face" connectivity). :func:`flood_fill` returns the connected
component of valid nodes that contains ``start``, evaluating validity only on the frontier
(nodes adjacent to already-accepted ones), in vectorised batches. It has no caps and no
pruning: the answer equals the brute-force answer (:func:`flood_fill_bruteforce`, every node
evaluated, then :func:`scipy.ndimage.label`), which the tests check on random grids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from solvers.kernels import kernel

__all__ = ["FloodFillResult", "flood_fill", "flood_fill_bruteforce"]

# Above this many lattice nodes the visited set is kept as a sorted key array instead of a
# dense byte grid (memory stays proportional to the explored region).
DENSE_LIMIT = 200_000_000


@dataclass(frozen=True)
class FloodFillResult:
    """Result of a flood fill.

    Attributes
    ----------
    valid : (M, d) int64
        Lattice indices of the valid nodes connected to ``start`` (including ``start`` when it
        is valid), sorted lexicographically.
    n_evaluated : int
        Number of nodes whose validity was evaluated (each node at most once).
    invalid : (K, d) int64
        The evaluated invalid nodes (the invalid frontier: every one is a neighbour of a valid
        node, or ``start`` itself), sorted lexicographically.
    """

    valid: np.ndarray
    n_evaluated: int
    invalid: np.ndarray


def _as_int_vector(x, d: int | None, name: str) -> np.ndarray:
    a = np.asarray(x)
    if a.ndim != 1 or (d is not None and len(a) != d):
        raise ValueError(f"{name} must be a 1-D vector of length {d}, got shape {a.shape}")
    if not np.all(np.asarray(a) == np.round(a)):
        raise ValueError(f"{name} must hold integers")
    return a.astype(np.int64)


def _check(lower, upper, start):
    lower = _as_int_vector(lower, None, "lower")
    d = len(lower)
    upper = _as_int_vector(upper, d, "upper")
    start = _as_int_vector(start, d, "start")
    if d == 0:
        raise ValueError("the lattice needs at least one axis")
    if np.any(upper < lower):
        raise ValueError("upper must be >= lower on every axis")
    if np.any(start < lower) or np.any(start > upper):
        raise ValueError("start must lie inside [lower, upper]")
    return lower, upper, start


def _sorted_rows(a: np.ndarray, shape: np.ndarray, lower: np.ndarray) -> np.ndarray:
    if len(a) == 0:
        return a.reshape(0, len(shape))
    keys = np.ravel_multi_index(tuple((a - lower).T), tuple(shape))
    return a[np.argsort(keys, kind="stable")]


@kernel("i8[:,::1](ri8[::1], ri8[::1], ri8[::1])")
def _nodes_of(keys, strides, lower):
    """Lattice nodes (n, d) of row-major keys (n,)."""
    d = strides.shape[0]
    out = np.empty((keys.shape[0], d), dtype=np.int64)
    for r in range(keys.shape[0]):
        rem = keys[r]
        for i in range(d):
            c = rem // strides[i]
            rem -= c * strides[i]
            out[r, i] = c + lower[i]
    return out


@kernel("i8[::1](ri8[::1], b1[::1], ri8[::1], ri8[::1])")
def _expand_dense(frontier, seen, strides, shape):
    """Unseen lattice neighbours of the frontier keys (marked seen on the way), unsorted."""
    d = strides.shape[0]
    out = np.empty(frontier.shape[0] * 2 * d, dtype=np.int64)
    n = 0
    for f in range(frontier.shape[0]):
        key = frontier[f]
        rem = key
        for i in range(d):
            c = rem // strides[i]
            rem = rem - c * strides[i]
            if c + 1 < shape[i]:
                nk = key + strides[i]
                if not seen[nk]:
                    seen[nk] = True
                    out[n] = nk
                    n += 1
            if c > 0:
                nk = key - strides[i]
                if not seen[nk]:
                    seen[nk] = True
                    out[n] = nk
                    n += 1
    return out[:n]


def flood_fill(
    lower,
    upper,
    start,
    is_valid_batch: Callable[[np.ndarray], np.ndarray],
    progress: Callable[[int, int], None] | None = None,
    batch_size: int = 131_072,
) -> FloodFillResult:
    """Connected component of valid lattice nodes containing ``start`` (breadth-first).

    Parameters
    ----------
    lower, upper : (d,) int
        Inclusive bounds of the lattice per axis.
    start : (d,) int
        Seed node (the grasp pose), inside the bounds.
    is_valid_batch : callable
        ``is_valid_batch(k) -> (len(k),) bool`` for ``k`` a ``(n, d)`` int64 array of lattice
        indices. Called only on not-yet-evaluated nodes adjacent to accepted ones, in
        batches of at most ``batch_size`` rows; every node is evaluated at most once.
    progress : callable, optional
        ``progress(evaluated, lattice_size)`` after every batch.
    batch_size : int
        Maximum number of rows per ``is_valid_batch`` call.

    Returns
    -------
    FloodFillResult
        ``valid`` (M, d) and ``invalid`` (K, d), both sorted lexicographically, and
        ``n_evaluated`` (= M + K).

    Notes
    -----
    Deterministic: the traversal is level by level (breadth-first) and each level is sorted,
    so the sequence of ``is_valid_batch`` calls and the output depend on the inputs only.
    """
    lower, upper, start = _check(lower, upper, start)
    d = len(lower)
    shape = upper - lower + 1
    total = int(np.prod(shape.astype(object)))  # exact even for huge lattices
    if total >= 2**62:
        raise ValueError("the lattice is too large to index with 64-bit keys")
    strides = np.ones(d, dtype=np.int64)
    for i in range(d - 2, -1, -1):
        strides[i] = strides[i + 1] * shape[i + 1]

    dense = total <= DENSE_LIMIT
    if dense:
        seen = np.zeros(total, dtype=bool)
    else:
        seen_keys = np.zeros(0, dtype=np.int64)

    def key_of(nodes: np.ndarray) -> np.ndarray:
        return (nodes - lower) @ strides

    def node_of(keys: np.ndarray) -> np.ndarray:
        return _nodes_of(keys, strides, lower)

    def evaluate(nodes: np.ndarray) -> np.ndarray:
        res = np.empty(len(nodes), dtype=bool)
        for s in range(0, len(nodes), batch_size):
            chunk = nodes[s : s + batch_size]
            r = np.asarray(is_valid_batch(chunk), dtype=bool).reshape(-1)
            if len(r) != len(chunk):
                raise ValueError(f"is_valid_batch returned {len(r)} values for {len(chunk)} nodes")
            res[s : s + len(chunk)] = r
        return res

    n_eval = 0
    valid_keys: list[np.ndarray] = []
    invalid_keys: list[np.ndarray] = []
    start_key = np.array([key_of(start[None, :])[0]], dtype=np.int64)
    frontier_keys = start_key
    if dense:
        seen[start_key] = True
    else:
        seen_keys = start_key.copy()
    ok = evaluate(start[None, :])
    n_eval += 1
    if progress is not None:
        progress(n_eval, total)
    if not ok[0]:
        return FloodFillResult(np.zeros((0, d), np.int64), n_eval, start[None, :].copy())
    valid_keys.append(frontier_keys)

    while len(frontier_keys):
        if dense:
            cand = np.sort(_expand_dense(frontier_keys, seen, strides, shape))
        else:
            nodes = node_of(frontier_keys)
            parts: list[np.ndarray] = []
            for i in range(d):
                up = nodes[:, i] < upper[i]
                parts.append(frontier_keys[up] + strides[i])
                dn = nodes[:, i] > lower[i]
                parts.append(frontier_keys[dn] - strides[i])
            cand = np.unique(np.concatenate(parts))
            pos = np.searchsorted(seen_keys, cand)
            pos_c = np.minimum(pos, len(seen_keys) - 1)
            cand = cand[seen_keys[pos_c] != cand]
            seen_keys = np.union1d(seen_keys, cand)
        if len(cand) == 0:
            break
        ok = evaluate(node_of(cand))
        n_eval += len(cand)
        if progress is not None:
            progress(n_eval, total)
        frontier_keys = cand[ok]
        valid_keys.append(frontier_keys)
        invalid_keys.append(cand[~ok])

    vk = np.sort(np.concatenate(valid_keys))
    ik = np.sort(np.concatenate(invalid_keys)) if invalid_keys else np.zeros(0, np.int64)
    return FloodFillResult(node_of(vk), n_eval, node_of(ik))


def flood_fill_bruteforce(lower, upper, start, is_valid_batch: Callable[[np.ndarray], np.ndarray]) -> FloodFillResult:
    """Reference implementation: evaluate every node, then label face-connected components.

    Same parameters and result as :func:`flood_fill`, except that ``n_evaluated`` is the
    lattice size and ``invalid`` lists the invalid nodes adjacent to the component (what
    :func:`flood_fill` would have evaluated), so both results can be compared field by field.
    """
    from scipy import ndimage

    lower, upper, start = _check(lower, upper, start)
    d = len(lower)
    shape = tuple(int(s) for s in upper - lower + 1)
    grid = np.indices(shape).reshape(d, -1).T + lower
    valid = np.asarray(is_valid_batch(grid), dtype=bool).reshape(shape)
    if not valid[tuple(start - lower)]:
        return FloodFillResult(np.zeros((0, d), np.int64), int(np.prod(shape)), start[None, :].copy())
    labels, _ = ndimage.label(valid, structure=ndimage.generate_binary_structure(d, 1))
    comp = labels == labels[tuple(start - lower)]
    touched = ndimage.binary_dilation(comp, structure=ndimage.generate_binary_structure(d, 1))
    inv = touched & ~valid
    v = np.argwhere(comp).astype(np.int64) + lower
    i = np.argwhere(inv).astype(np.int64) + lower
    return FloodFillResult(v, int(np.prod(shape)), i)
