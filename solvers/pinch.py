"""Pinch targets: pairs of points of two clouds that lie within a tolerance, cheapest per voxel.

Arrays only (no grav_design imports). Used by ``grav_design.simulate.opposition``: the clouds
are the thumb's and a finger's pad points of every reachable configuration.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def close_pairs(
    pa: np.ndarray, pb: np.ndarray, tol: float, max_pairs: int = 20_000_000
) -> tuple[np.ndarray, np.ndarray]:
    """All index pairs (i, j) with ``|pa[i] - pb[j]| <= tol`` (exact).

    Points of either cloud with no partner within ``tol`` are dropped first (one nearest-
    neighbour query each), so the pair search runs on the overlap only. Raises ValueError when
    there would be more than ``max_pairs`` pairs (a memory bound).
    """
    pa = np.asarray(pa, dtype=np.float64).reshape(-1, 3)
    pb = np.asarray(pb, dtype=np.float64).reshape(-1, 3)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64))
    if len(pa) == 0 or len(pb) == 0:
        return empty
    tb = cKDTree(pb)
    da, _ = tb.query(pa, k=1, distance_upper_bound=tol * (1 + 1e-12))
    ia = np.flatnonzero(da <= tol)
    if len(ia) == 0:
        return empty
    ta = cKDTree(pa[ia])
    db, _ = ta.query(pb, k=1, distance_upper_bound=tol * (1 + 1e-12))
    ib = np.flatnonzero(db <= tol)
    tb2 = cKDTree(pb[ib])
    n = ta.count_neighbors(tb2, tol)
    if n > max_pairs:
        raise ValueError(f"{n} close pairs exceed the bound of {max_pairs}")
    m = ta.sparse_distance_matrix(tb2, tol, output_type="ndarray")
    i, j = ia[m["i"].astype(np.int64)], ib[m["j"].astype(np.int64)]
    d = np.linalg.norm(pa[i] - pb[j], axis=1)
    keep = d <= tol
    return i[keep], j[keep]
