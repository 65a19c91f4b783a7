"""Contact-wrench feasibility of a grasp: exact friction cones (SOCP, cvxpy) and a linearised LP.

Arrays only; consistent units (the stability module uses newtons and metres, torques divided
by a length so every row is in newtons).

Contact model
-------------
Contact ``i`` at ``points[i]`` (relative to the reference point about which torques are taken)
pushes along its inward unit normal ``normals[i]``. Its local force ``x = (fn, ft1, ft2[, tau])``
(normal, two tangential components, and for a soft finger the torsional moment divided by the
torsion length ``e``) lies in the friction cone

    ||(ft1, ft2[, tau])|| <= mu_i * fn,        0 <= fn <= bound_i

(point contact with friction, or the elliptic soft-finger cone of Howe & Cutkosky with a
torsional coefficient ``mu * e``). The contact wrench is ``B_i @ x`` with ``B_i`` (6, k) from
:func:`contact_basis`: rows 0-2 the force, rows 3-5 the torque ``p x f (+ e tau n)`` divided by
``length``.

Load factors
------------
A *scenario* ``j`` is a force bound per contact (``bounds[j]``, 0 = the contact is absent), a
wrench direction ``d_j`` (6,) and an optional fixed offset wrench ``o_j`` (6,). Its load factor
is

    alpha_j = max alpha >= 0  such that  sum_i B_i x_ji + o_j + alpha d_j = 0,  x_ji in cone_i

With ``o_j = 0`` and ``d_j`` = the weight wrench, ``alpha_j >= 1`` says the contacts can hold
the weight (``alpha = 0, x = 0`` is always feasible, so no scenario is infeasible). With an
offset (the weight) and a unit disturbance ``d_j`` it is the largest disturbance resisted on top
of it (``nan`` when the offset itself cannot be resisted). Scenarios are independent; all of
them are solved in one conic program (maximise the sum of the alphas), or in one LP.

:func:`load_factors_socp` uses the exact second-order cones (cvxpy, imported lazily, an
open-source conic solver: Clarabel by default). :func:`load_factors_lp` is an independent
implementation on scipy's ``linprog`` (HiGHS) with each cone replaced by the polyhedral cone
spanned by ``edges`` generators on its boundary (inscribed: LP feasible implies SOCP feasible,
so ``alpha_lp <= alpha_socp``); it is the cross-check.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

#: Conic solver used by :func:`load_factors_socp` unless one is named.
DEFAULT_SOLVER = "CLARABEL"
#: Clarabel tolerances (1e-7: below the 1e-6 margin the callers use to call a load factor >= 1).
CLARABEL_OPTIONS = {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7}


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (n, 3) each, orthogonal to the unit ``normals`` (n, 3) and to each other."""
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    helper = np.where(np.abs(n[:, [0]]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


def contact_basis(
    points: np.ndarray, normals: np.ndarray, length: float = 1.0, torsion: float | None = None
) -> np.ndarray:
    """(n, 6, k) maps from local contact forces to wrenches (k = 3, or 4 with ``torsion``).

    Parameters
    ----------
    points : (n, 3) contact points relative to the torque reference point
    normals : (n, 3) inward unit normals (the direction the hand pushes)
    length : float > 0
        Torques are divided by it (their rows then have force units).
    torsion : float or None
        Soft-finger torsion length ``e``: the 4th local component ``tau`` is the moment about
        the normal divided by ``e``.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    t1, t2 = tangent_frames(n)
    dirs = [n, t1, t2]
    k = 3 if torsion is None else 4
    out = np.zeros((len(p), 6, k))
    for c, d in enumerate(dirs):
        out[:, :3, c] = d
        out[:, 3:, c] = np.cross(p, d) / length
    if torsion is not None:
        out[:, 3:, 3] = n * (float(torsion) / length)
    return out


def _check(basis, mu, bounds, directions, offsets):
    B = np.asarray(basis, dtype=float)
    if B.ndim != 3 or B.shape[1] != 6 or B.shape[2] not in (3, 4):
        raise ValueError(f"basis must be (n, 6, 3|4), got {B.shape}")
    n = B.shape[0]
    mu = np.broadcast_to(np.asarray(mu, dtype=float), (n,))
    bounds = np.asarray(bounds, dtype=float)
    directions = np.asarray(directions, dtype=float)
    if bounds.ndim != 2 or bounds.shape[1] != n:
        raise ValueError(f"bounds must be (J, {n}), got {bounds.shape}")
    J = bounds.shape[0]
    if directions.shape != (J, 6):
        raise ValueError(f"directions must be ({J}, 6), got {directions.shape}")
    if offsets is not None:
        offsets = np.asarray(offsets, dtype=float)
        if offsets.shape != (J, 6):
            raise ValueError(f"offsets must be ({J}, 6), got {offsets.shape}")
    return B, mu, bounds, directions, offsets


def _active(bounds):
    """Flat (scenario, contact) pairs with a positive bound."""
    js, cs = np.nonzero(bounds > 0.0)
    return js, cs


def load_factors_socp(basis, mu, bounds, directions, offsets=None, solver: str | None = None) -> np.ndarray:
    """(J,) load factors with the exact friction cones (see the module doc).

    One second-order-cone program over all scenarios (cvxpy; ``solver`` default
    :data:`DEFAULT_SOLVER`). Returns ``nan`` for every scenario when the program is infeasible
    (only possible with ``offsets``) or the solver fails.
    """
    import cvxpy as cp
    import scipy.sparse as sp

    B, mu, bounds, directions, offsets = _check(basis, mu, bounds, directions, offsets)
    J = bounds.shape[0]
    k = B.shape[2]
    js, cs = _active(bounds)
    M = len(js)
    alpha = cp.Variable(J, nonneg=True)
    rows_d = 6 * np.repeat(np.arange(J), 6) + np.tile(np.arange(6), J)
    D = sp.csr_matrix((directions.reshape(-1), (rows_d, np.repeat(np.arange(J), 6))), shape=(6 * J, J))
    expr = D @ alpha
    cons = []
    if M:
        X = cp.Variable((M, k))
        rows = (6 * js[:, None] + np.arange(6)[None, :]).reshape(-1)
        cols = np.repeat(np.arange(M), 6)
        for c in range(k):
            A_c = sp.csr_matrix((B[cs, :, c].reshape(-1), (rows, cols)), shape=(6 * J, M))
            expr = expr + A_c @ X[:, c]
        cons += [cp.SOC(cp.multiply(mu[cs], X[:, 0]), X[:, 1:], axis=1), X[:, 0] <= bounds[js, cs]]
    rhs = np.zeros(6 * J) if offsets is None else -offsets.reshape(-1)
    cons.append(expr == rhs)
    prob = cp.Problem(cp.Maximize(cp.sum(alpha)), cons)
    name = solver or DEFAULT_SOLVER
    opts = CLARABEL_OPTIONS if name == "CLARABEL" else {}
    try:
        with warnings.catch_warnings():  # "optimal_inaccurate" is accepted below, as cvxpy would
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=name, **opts)
    except cp.error.SolverError:
        return np.full(J, np.nan)
    if prob.status not in ("optimal", "optimal_inaccurate") or alpha.value is None:
        return np.full(J, np.nan)
    return np.maximum(np.asarray(alpha.value, dtype=float), 0.0)


def cone_generators(k: int, edges: int) -> np.ndarray:
    """(E, k-1) unit tangential directions spanning the inscribed polyhedral cone.

    k = 3: ``edges`` directions evenly on the circle. k = 4 (soft finger): a Fibonacci lattice
    of ``edges`` directions on the sphere of (ft1, ft2, tau).
    """
    if k == 3:
        th = 2.0 * math.pi * np.arange(edges) / edges
        return np.stack([np.cos(th), np.sin(th)], axis=1)
    i = np.arange(edges) + 0.5
    z = 1.0 - 2.0 * i / edges
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def load_factors_lp(basis, mu, bounds, directions, offsets=None, edges: int = 16) -> np.ndarray:
    """(J,) load factors with each friction cone linearised by ``edges`` inscribed generators.

    Variables: one weight ``lam >= 0`` per (scenario, contact, generator) and the alphas; the
    generator ``g = (1, mu * u)`` in local coordinates, so ``fn = sum lam <= bound``. Solved with
    ``scipy.optimize.linprog`` (HiGHS). ``nan`` when infeasible.
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    B, mu, bounds, directions, offsets = _check(basis, mu, bounds, directions, offsets)
    J = bounds.shape[0]
    k = B.shape[2]
    U = cone_generators(k, edges)  # (E, k-1)
    E = len(U)
    js, cs = _active(bounds)
    M = len(js)
    # wrench of generator e of contact c: B[c] @ (1, mu_c * U[e])  -> (n, E, 6)
    local = np.concatenate([np.ones((len(B), E, 1)), mu[:, None, None] * U[None]], axis=2)  # (n, E, k)
    W = np.einsum("nsk,nek->nes", B, local)
    nv = M * E + J
    # equality rows: 6 per scenario
    rows = 6 * np.repeat(js, E * 6) + np.tile(np.arange(6), M * E)
    cols = np.repeat(np.arange(M * E), 6)
    vals = W[cs].reshape(-1)
    rows_d = 6 * np.repeat(np.arange(J), 6) + np.tile(np.arange(6), J)
    cols_d = M * E + np.repeat(np.arange(J), 6)
    A_eq = sp.csr_matrix(
        (np.r_[vals, directions.reshape(-1)], (np.r_[rows, rows_d], np.r_[cols, cols_d])), shape=(6 * J, nv)
    )
    b_eq = np.zeros(6 * J) if offsets is None else -offsets.reshape(-1)
    # normal-force bounds: sum over the contact's generators <= bound
    A_ub = sp.csr_matrix((np.ones(M * E), (np.repeat(np.arange(M), E), np.arange(M * E))), shape=(M, nv))
    b_ub = bounds[js, cs]
    c = np.zeros(nv)
    c[M * E :] = -1.0
    res = linprog(
        c, A_ub=A_ub if M else None, b_ub=b_ub if M else None, A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs"
    )
    if res.status != 0 or res.x is None:
        return np.full(J, np.nan)
    return np.maximum(res.x[M * E :], 0.0)
