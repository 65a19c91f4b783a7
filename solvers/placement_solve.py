"""Widget placement, the exact solve: heuristic bound, pruning, LP + reduced-cost fixing, MILP rounds (cvxpy + HiGHS)."""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy import sparse

from solvers.placement_heuristic import _lp_round, greedy_local_search
from solvers.placement_model import PlacementProblem, PlacementResult, propagate_order
from solvers.placement_rows import _ball_rows, _order_rows, _pair_count, _star_rows
from solvers.placement_search import MAX_SEARCH_WIDGETS, search_groups, twin_groups


# ----------------------------------------------------------------------------------- MILP
@contextlib.contextmanager
def _stdout_to_devnull():
    """Silence HiGHS's C-level banner on stdout (it would corrupt ``--json`` output)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def objective_quantum(
    coef: Sequence[np.ndarray], max_denominator: int = 100_000, deadline: float | None = None
) -> float | None:
    """The largest ``q > 0`` with every coefficient an integer multiple of ``q``, or None.

    Coefficients here are priority x cost on a joint lattice, so they often share a quantum
    (e.g. 1/660). Then every layout value is a multiple of ``q``, and a lower bound above
    ``UB - q`` proves the incumbent ``UB`` optimal; a better layout must have value ``<= UB - q``.
    Each coefficient is matched to a fraction with denominator ``<= max_denominator`` to 1e-9
    (relative), and ``q`` is the gcd of those fractions; None when no such fraction exists or
    ``q`` is below ``1e-6`` of the largest coefficient. Callers keep a margin of
    ``2 W 1e-9 max(1, |coef|)`` for the matching error. None too when the absolute ``deadline``
    (``time.perf_counter``) passes first (no quantum is always valid, only a weaker proof).
    """
    from fractions import Fraction
    from math import gcd

    vals = np.unique(
        np.abs(
            np.concatenate([np.asarray(c, dtype=np.float64).reshape(-1) for c in coef]) if len(coef) else np.zeros(0)
        )
    )
    vals = vals[vals > 0]
    if len(vals) == 0 or len(vals) > 200_000:
        return None
    num_g, den_l = 0, 1
    for i, v in enumerate(vals):
        if deadline is not None and i % 1024 == 0 and time.perf_counter() > deadline:
            return None
        f = Fraction(float(v)).limit_denominator(max_denominator)
        if abs(float(f) - v) > 1e-9 * max(1.0, v):
            return None
        num_g = gcd(num_g, f.numerator)
        den_l = den_l * f.denominator // gcd(den_l, f.denominator)
        if den_l > 10**9:
            return None
    # gcd of fractions a_i / b_i (reduced) = gcd(a_i) / lcm(b_i)
    q = num_g / den_l
    # a quantum far below the coefficients' scale proves nothing useful (and may be rounding)
    return q if q >= 1e-6 * float(vals.max()) else None


_HIGHS_OPTS: dict = {"presolve": "off"}  # HiGHS presolve (clique probing) is very slow on these set-packing rows
MAX_FULL_NNZ = 2_500_000  # above this many star-row nonzeros, rows are generated lazily
MAX_BALL_NNZ = 1_500_000  # ball-clique rows are thinned to about this many nonzeros
MILP_NNZ_PER_SECOND = 300_000  # rough set-up speed (cvxpy + HiGHS) used to skip a MILP that cannot finish
MAX_PENDING_PAIRS = 20_000  # lazy mode: more conflicting widget pairs than this is too large to prove
MAX_BALL_WIDGETS = 60  # above this many widgets no ball-clique rows (their set-up is not time-limited)
MAX_LP_COLUMNS = 300_000  # above this many (widget, candidate) pairs no LP relaxation / reduced-cost fixing
COLUMNS_PER_SECOND = 2_000_000  # rough speed of building the columns and their rows; more than fit the time left: skip


@dataclass(frozen=True)
class Clock:
    """One time budget for a whole solve: ``limit`` seconds from ``start`` (``time.perf_counter``).

    Every stage of :func:`solve_placement` asks it for what is left (``left``) or whether a share
    of the budget is used up (``past``), so that the heuristic, the row building, the LP and the
    MILP hand-off all end by the same deadline.
    """

    start: float
    limit: float

    @classmethod
    def starting_now(cls, limit: float, deadline: float | None = None) -> "Clock":
        """A clock of ``limit`` seconds from now, shortened to end by the absolute ``deadline``."""
        now = time.perf_counter()
        if deadline is not None:
            limit = min(limit, deadline - now)
        return cls(now, max(float(limit), 0.0))

    @property
    def end(self) -> float:
        return self.start + self.limit

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def left(self) -> float:
        return self.limit - self.elapsed()

    def past(self, share: float = 1.0) -> bool:
        """True when more than ``share`` of the budget is used."""
        return self.elapsed() > share * self.limit

    def at(self, share: float) -> float:
        """The absolute time at which ``share`` of the budget is used."""
        return self.start + share * self.limit


@dataclass
class _Incumbent:
    """The best feasible layout found so far (the upper bound of every exact reduction)."""

    assign: np.ndarray | None = None
    value: float = np.inf
    source: str = "none"

    def offer(self, assign, value: float, source: str) -> bool:
        """Keep ``assign`` when it is better than the incumbent by more than rounding; True if kept."""
        if value < self.value - 1e-12:
            self.assign, self.value, self.source = np.asarray(assign, dtype=np.int64), float(value), source
            return True
        return False


@dataclass(frozen=True)
class _Proof:
    """When a lower bound proves the incumbent optimal: objective quantum, rounding margins, MIP gap."""

    quantum: float | None
    margin: float
    tol: float
    mip_rel_gap: float

    def threshold(self, best: float) -> float:
        """Value a layout must reach to beat ``best``: ``best - q`` (+ margin) with a quantum, else ``best`` (+ tol)."""
        return best - self.quantum + self.margin if self.quantum is not None else best + self.tol

    def closes(self, lb: float | None, inc: _Incumbent) -> bool:
        """True when the lower bound ``lb`` proves the incumbent optimal (quantum or ``mip_rel_gap``)."""
        if lb is None or inc.assign is None:
            return False
        return lb > self.threshold(inc.value) or inc.value - lb <= self.mip_rel_gap * max(abs(inc.value), 1e-9)

    def proven_bound(self, bound: float | None, inc: _Incumbent) -> float | None:
        """A bound above ``UB - q`` proves that no layout lies in (bound, UB): the bound is then UB."""
        if bound is not None and self.quantum is not None and bound > inc.value - self.quantum + self.margin:
            return inc.value
        return bound


@dataclass(frozen=True)
class _Columns:
    """The MILP's columns: one binary per kept (widget, candidate) pair, with the rows that need only them.

    ``kept[w]`` indexes ``problem.allowed[w]``; columns are grouped by widget (``offsets``);
    ``a_rows`` are the assignment rows, ``o_mat``/``o_rhs`` the order (and twin) rows.
    """

    kept: list
    sizes: np.ndarray
    offsets: np.ndarray
    cvec: np.ndarray
    cand_of: np.ndarray
    widget_of: np.ndarray
    a_rows: sparse.csr_matrix
    o_mat: sparse.csr_matrix | None
    o_rhs: np.ndarray | None

    @property
    def n(self) -> int:
        return int(self.offsets[-1])

    @classmethod
    def build(
        cls, problem: PlacementProblem, coef: list, kept: list, require_all: bool, deadline: float | None = None
    ) -> "_Columns":
        W = problem.n_widgets
        sizes = np.array([len(k) for k in kept], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        n = int(offsets[-1])
        cvec = np.concatenate([coef[w][kept[w]] for w in range(W)])
        cand_of = np.concatenate([problem.allowed[w][kept[w]] for w in range(W)])
        widget_of = np.repeat(np.arange(W), sizes)
        a_rows = sparse.csr_matrix((np.ones(n), (widget_of, np.arange(n))), shape=(W, n))
        o_mat, o_rhs = _order_rows(problem, require_all, cand_of, widget_of, n, deadline=deadline)
        return cls(list(kept), sizes, offsets, cvec, cand_of, widget_of, a_rows, o_mat, o_rhs)

    def restrict(
        self,
        problem: PlacementProblem,
        coef: list,
        keep_cols: np.ndarray,
        require_all: bool,
        deadline: float | None = None,
    ) -> "_Columns":
        """The columns where ``keep_cols`` (n,) is True."""
        kept = [self.kept[w][keep_cols[self.offsets[w] : self.offsets[w + 1]]] for w in range(problem.n_widgets)]
        return _Columns.build(problem, coef, kept, require_all, deadline=deadline)

    def incumbent_cols(self, problem: PlacementProblem, inc: _Incumbent) -> list[np.ndarray]:
        """Per widget, the position of the incumbent's candidate in ``kept[w]`` (kept by every reduction)."""
        assign = inc.assign
        assert assign is not None, "only called once an incumbent exists (see solve_placement)"
        return [np.flatnonzero(problem.allowed[w][self.kept[w]] == assign[w]) for w in range(problem.n_widgets)]


@dataclass(frozen=True)
class _LPStep:
    """Outcome of an LP relaxation with reduced-cost fixing: its bound, the columns left, which were kept."""

    bound: float | None
    columns: _Columns
    cols: np.ndarray | None  # indices of the previous columns that were kept; None: all kept
    fixed: int  # columns dropped


@dataclass
class _Rows:
    """Star rows built so far (``blocks``), the widget pairs they cover, and the per-pair size estimates."""

    blocks: list = field(default_factory=list)
    active: set = field(default_factory=set)
    estimate: dict = field(default_factory=dict)
    nnz: int = 0
    lazy: bool = False


@dataclass(frozen=True)
class _MilpOutcome:
    """What the MILP rounds established."""

    status: str
    optimal: bool
    bound: float | None
    iterations: int
    infeasible: bool = False
    method: str = "milp"  # what proved it: "milp" (LP/MILP) or "search" (twin branch-and-bound)


@dataclass(frozen=True)
class _Options:
    """The knobs of :func:`solve_placement` (see its parameters), handed on to a re-solve."""

    require_all: bool
    mip_rel_gap: float
    heuristic_seconds: float | None
    prune: bool
    initial: np.ndarray | None
    verbose: bool
    use_balls: bool
    max_full_nnz: int
    lp_fixing: bool
    max_lazy_nnz: int
    twin_search: bool


def solve_placement(
    problem: PlacementProblem,
    time_limit: float = 10.0,
    require_all: bool = True,
    mip_rel_gap: float = 1e-4,
    heuristic_seconds: float | None = None,
    prune: bool = True,
    initial: np.ndarray | None = None,
    verbose: bool = False,
    use_balls: bool = True,
    max_full_nnz: int = MAX_FULL_NNZ,
    lp_fixing: bool = True,
    max_lazy_nnz: int = 2 * MAX_FULL_NNZ,
    deadline: float | None = None,
    twin_search: bool = True,
) -> PlacementResult:
    """Solve a placement instance exactly: heuristic, pruning, MILP (cvxpy + HiGHS).

    Steps: (1) greedy + local search gives a feasible layout (upper bound ``UB``); (2) bound
    pruning drops (widget, candidate) pairs that cannot beat ``UB`` (``UB - q`` with an objective
    quantum ``q``); (3a) the LP over the ball-clique rows alone gives a bound and reduced-cost
    fixing (and, rounded, maybe a better ``UB``): if the bound closes the gap, ``UB`` is returned
    as proven optimal with no MILP; (3b) the star rows of every
    widget pair (plus ball cliques) are built, and if they are small enough the LP relaxation is
    solved and reduced-cost fixing drops every pair ``j`` with ``LP + rc_j > UB``; (4) the MILP
    is solved with HiGHS. If the star rows are too many (``max_full_nnz``), they are generated
    lazily instead: only for widget pairs that the relaxed optimum puts in conflict, round after
    round, until the relaxed optimum satisfies every constraint. All steps are exact.

    Parameters
    ----------
    problem : PlacementProblem
    time_limit : float
        Seconds for the whole solve (importing cvxpy, heuristic, pruning, rows, LP and every
        MILP round). Each stage checks the one deadline; a stage that cannot be interrupted
        (one KD-tree query batch, one LP, cvxpy's compile) is started only when it is expected
        to finish in time, so the solve ends within the limit plus about one such step.
    require_all : bool
        True: minimise the objective with every widget placed. False: maximise the number of
        placed widgets (used to explain infeasibility; the objective is then ``-count``).
    mip_rel_gap : float
        HiGHS relative gap at which the MILP counts as solved (``optimal``).
    heuristic_seconds : float, optional
        Time for the greedy + local-search heuristic (default ``min(0.15 T, 0.3 s)``).
    prune : bool
        Use bound pruning and reduced-cost fixing (exact; switch off only to test them).
    initial : (W,) int, optional
        A known feasible assignment (an upper bound).
    verbose : bool
        Show the HiGHS log (on stdout).
    use_balls : bool
        Add the ball-clique rows (valid inequalities that tighten the LP relaxation).
    max_full_nnz : int
        Build all star rows up front when they have at most this many nonzeros.
    lp_fixing : bool
        Solve the LP relaxation first and drop columns by reduced-cost fixing.
    max_lazy_nnz : int
        In lazy mode, stop (and return the heuristic layout, not optimal) when the generated
        rows would exceed this many nonzeros: such instances are too big to prove in time.
    deadline : float, optional
        An absolute ``time.perf_counter()`` value the solve must end by (the caller's own
        deadline); the budget is ``min(time_limit, deadline - now)``.
    twin_search : bool
        With groups of identical widgets and no order rules, first try the exact
        branch-and-bound of :mod:`solvers.placement_search` (up to 3/4 of the budget: the MILP
        rarely proves a symmetric instance in the rest).

    Returns
    -------
    PlacementResult
        ``optimal`` is True only when HiGHS solved the (final) MILP to ``mip_rel_gap`` and its
        solution satisfies every constraint. When the time limit stops the MILP, the best
        feasible layout found (MILP or heuristic) is returned with ``optimal=False`` and the gap
        to the best proven lower bound.
    """
    clock = Clock.starting_now(time_limit, deadline)  # before importing cvxpy: the import counts too
    opts = _Options(
        require_all,
        mip_rel_gap,
        heuristic_seconds,
        prune,
        initial,
        verbose,
        use_balls,
        max_full_nnz,
        lp_fixing,
        max_lazy_nnz,
        twin_search,
    )
    W = problem.n_widgets
    empty = np.full(W, -1, dtype=np.int64)
    if W == 0:
        return PlacementResult(np.zeros(0, np.int64), True, 0.0, True, 0.0, 0.0, 0.0, "none", "no widgets")
    if require_all and any(len(a) == 0 for a in problem.allowed):
        return PlacementResult(empty, False, None, True, None, None, clock.elapsed(), "none", "infeasible")
    if require_all and problem.order:
        consistent = propagate_order(problem)
        if any(len(k) == 0 for k in consistent):
            return PlacementResult(empty, False, None, True, None, None, clock.elapsed(), "none", "infeasible")
        if any(len(k) < len(a) for k, a in zip(consistent, problem.allowed)):
            # the same instance (shadows included) on the candidates consistent with the order rules
            reduced = dataclasses.replace(
                problem,
                allowed=[a[k] for a, k in zip(problem.allowed, consistent)],
                coef=[c[k] for c, k in zip(problem.coef, consistent)],
            )
            res = solve_placement(reduced, time_limit=max(0.05, clock.left()), deadline=deadline, **vars(opts))
            return dataclasses.replace(res, seconds=clock.elapsed())
    return _solve(problem, clock, opts)


def _solve(problem: PlacementProblem, clock: Clock, opts: "_Options") -> PlacementResult:
    """Steps 1-4 of :func:`solve_placement` (the instance is consistent with its order rules)."""
    require_all, mip_rel_gap, prune, use_balls, lp_fixing = (
        opts.require_all,
        opts.mip_rel_gap,
        opts.prune,
        opts.use_balls,
        opts.lp_fixing,
    )
    W = problem.n_widgets
    empty = np.full(W, -1, dtype=np.int64)
    coef = problem.coef if require_all else [-np.ones(len(a)) for a in problem.allowed]

    # 1. heuristic upper bound
    inc = _heuristic_incumbent(problem, opts.initial, opts.heuristic_seconds, clock) if require_all else _Incumbent()
    tol = 1e-9 * max(1.0, abs(inc.value)) if np.isfinite(inc.value) else 0.0
    # objective quantum: a better layout than the incumbent has value <= UB - q (exact, see
    # objective_quantum); without one, a better layout has value <= UB (+ rounding)
    quantum = (
        objective_quantum(coef, deadline=clock.at(0.3)) if (require_all and prune and not clock.past(0.3)) else None
    )
    margin = 2.0 * W * 1e-9 * max(1.0, max((float(np.abs(c).max()) for c in coef if len(c)), default=1.0))
    proof = _Proof(quantum, margin, tol, mip_rel_gap)

    # 2. bound pruning (exact)
    kept = (
        _prune(problem, coef, inc, proof) if (require_all and prune) else [np.arange(len(a)) for a in problem.allowed]
    )
    n_cols = int(sum(len(k) for k in kept))
    if require_all and opts.twin_search and not problem.order and not clock.past(0.2):
        # 2b. groups of identical widgets: branch-and-bound without their k! symmetric copies
        found = _twin_search(problem, kept, inc, proof, clock)
        if found is not None and found.infeasible:
            return PlacementResult(empty, False, None, True, None, None, clock.elapsed(), "search", "infeasible")
        if found is not None:
            return _result(problem, coef, inc, proof, found, clock, require_all, n_cols, 0, False)
    if clock.past(0.4) or n_cols > COLUMNS_PER_SECOND * clock.left():
        # the columns alone (millions for many widgets x candidates) would not be built in time
        return _result(
            problem, coef, inc, proof, _MilpOutcome(_TOO_LARGE, False, None, 0), clock, require_all, n_cols, 0, False
        )
    columns = _Columns.build(problem, coef, kept, require_all, deadline=clock.at(0.4))
    bound: float | None = None
    closed = False
    n_lp_fixed = 0
    # bounded: ball rows and the LP relaxations are set up outside HiGHS's time limit, so very
    # large instances (many widgets x candidates) skip them and go to the lazy rounds directly
    if W > MAX_BALL_WIDGETS or columns.n > MAX_LP_COLUMNS:
        use_balls, lp_fixing = False, False
    fixing = require_all and prune and lp_fixing
    if fixing and use_balls and inc.assign is not None and W >= 2 and not clock.past(0.4):
        # 3a. LP over the ball cliques only (cheap, no star rows yet) + reduced-cost fixing (exact:
        # any subset of valid rows is a relaxation). It often proves the incumbent optimal
        # outright, and otherwise shrinks the pairs before the (quadratic) star rows are built.
        ball = _ball_rows(problem, list(range(W)), columns.offsets, columns.kept, max_nnz=MAX_BALL_NNZ)
        step = _lp_fix(problem, coef, columns, ball, inc, proof, clock, require_all)
        columns, n_lp_fixed = step.columns, n_lp_fixed + step.fixed
        if step.bound is not None:
            bound = step.bound
            closed = proof.closes(bound, inc)

    # 3b. star rows of every pair, unless they get too many (then: lazy rows in the MILP rounds)
    rows = _Rows() if closed else _upfront_rows(problem, columns, clock, opts.max_full_nnz)
    packing = None
    if not rows.lazy and not closed:
        columns, packing, bound, closed, n_fixed = _full_rows_lp(
            problem, coef, columns, rows, inc, proof, clock, require_all, use_balls, fixing, bound
        )
        n_lp_fixed += n_fixed

    # 4. MILP (one round with all rows, or lazy rounds)
    if closed:
        milp = _MilpOutcome("optimal", True, proof.proven_bound(bound, inc), 0)
    else:
        milp = _milp_rounds(
            problem,
            columns,
            rows,
            packing,
            inc,
            bound,
            clock,
            require_all,
            mip_rel_gap,
            opts.verbose,
            use_balls,
            opts.max_lazy_nnz,
        )
    if milp.infeasible:
        # a relaxation of the problem is infeasible, so the problem is
        res = PlacementResult(empty, False, None, True, None, None, clock.elapsed(), "milp", "infeasible")
        return dataclasses.replace(
            res, iterations=milp.iterations, pairs_kept=columns.n, lp_fixed=n_lp_fixed, lazy=rows.lazy
        )
    return _result(problem, coef, inc, proof, milp, clock, require_all, columns.n, n_lp_fixed, rows.lazy)


def _full_rows_lp(
    problem: PlacementProblem,
    coef: list,
    columns: _Columns,
    rows: _Rows,
    inc: _Incumbent,
    proof: _Proof,
    clock: Clock,
    require_all: bool,
    use_balls: bool,
    fixing: bool,
    bound: float | None,
):
    """Step 3b with every star row built: ball cliques added, LP + reduced-cost fixing on all rows.

    Returns ``(columns, packing, bound, closed, n_fixed)``; ``rows.blocks`` becomes the one
    (sliced) packing block.
    """
    W = problem.n_widgets
    closed = False
    n_lp_fixed = 0
    packing = None
    ball = (
        _ball_rows(problem, list(range(W)), columns.offsets, columns.kept, max_nnz=MAX_BALL_NNZ) if use_balls else None
    )
    if rows.blocks or ball is not None:
        packing = sparse.vstack(rows.blocks + ([ball] if ball is not None else []), format="csr")
    if fixing and inc.assign is not None and not clock.past():
        # LP relaxation with every row + reduced-cost fixing (exact); rows are sliced, not rebuilt
        step = _lp_fix(problem, coef, columns, packing, inc, proof, clock, require_all)
        columns, n_lp_fixed = step.columns, n_lp_fixed + step.fixed
        if step.bound is not None:
            bound = step.bound if bound is None else max(bound, step.bound)
            closed = proof.closes(bound, inc)
        if step.cols is not None and packing is not None:
            packing = packing[:, step.cols].tocsr()
            packing = packing[np.diff(packing.indptr) >= 2]
            if packing.shape[0] == 0:
                packing = None
    rows.blocks = [packing] if packing is not None else []
    return columns, packing, bound, closed, n_lp_fixed


def _twin_search(
    problem: PlacementProblem, kept: list, inc: _Incumbent, proof: _Proof, clock: Clock
) -> _MilpOutcome | None:
    """Step 2b: the twin-group branch-and-bound; its outcome when it proved the optimum, else None.

    A better layout it finds becomes the incumbent either way (the MILP then starts from it).
    """
    if problem.n_widgets > MAX_SEARCH_WIDGETS:
        return None
    groups = twin_groups(problem, deadline=clock.at(0.25))
    if all(len(g) == 1 for g in groups):
        return None
    found = search_groups(problem, kept, proof.threshold, inc.value, deadline=clock.at(0.75), groups=groups)
    if found is None:
        return None
    if found.assign is not None and not problem.violations(found.assign):
        inc.offer(found.assign, problem.value(found.assign), "search")
    if not found.proven:
        return None
    if inc.assign is None:
        return _MilpOutcome("infeasible", False, None, 0, infeasible=True, method="search")
    return _MilpOutcome("optimal", True, inc.value, 0, method="search")


def _heuristic_incumbent(
    problem: PlacementProblem, initial, heuristic_seconds: float | None, clock: Clock
) -> _Incumbent:
    """Step 1: the best feasible layout of the greedy + local-search heuristic and ``initial``."""
    W = problem.n_widgets
    if heuristic_seconds is not None:
        hs = heuristic_seconds
    elif W <= 20:
        hs = min(0.15 * clock.limit, 0.3)
    else:  # many widgets: the greedy pass itself takes time per widget
        hs = min(0.5 * clock.limit, 0.3 + 0.003 * W)
    inc = _Incumbent()
    heuristic = greedy_local_search(problem, time_limit=hs, deadline=clock.end)
    for cand, src in ((heuristic, "heuristic"), (initial, "initial")):
        if cand is not None and np.all(np.asarray(cand) >= 0) and not problem.violations(cand):
            inc.offer(cand, problem.value(cand), src)
    return inc


def _prune(problem: PlacementProblem, coef: list, inc: _Incumbent, proof: _Proof) -> list[np.ndarray]:
    """Step 2, bound pruning: per widget the allowed positions that may be in a layout better than the incumbent."""
    if inc.assign is None:
        return [np.arange(len(a)) for a in problem.allowed]
    mins = np.array([c.min() if len(c) else 0.0 for c in coef])
    upper = proof.threshold(inc.value)
    slack = upper - float(mins.sum())
    kept = []
    for w in range(problem.n_widgets):
        keep = coef[w] - mins[w] <= slack
        keep[problem.allowed[w] == inc.assign[w]] = True
        kept.append(np.flatnonzero(keep))
    return kept


def _lp_fix(
    problem: PlacementProblem,
    coef: list,
    columns: _Columns,
    packing,
    inc: _Incumbent,
    proof: _Proof,
    clock: Clock,
    require_all: bool,
) -> _LPStep:
    """Step 3: LP relaxation over ``packing`` + reduced-cost fixing, and an LP rounding offered to the incumbent."""
    unchanged = _LPStep(None, columns, None, 0)
    if clock.left() <= 0.05:
        return unchanged
    fixed = _reduced_cost_fixing(
        columns.cvec,
        columns.a_rows,
        packing,
        columns.o_mat,
        columns.o_rhs,
        proof.threshold(inc.value),
        time_limit=max(0.05, 0.5 * clock.left()),
    )
    if fixed is None:
        return unchanged
    lb, keep_cols, xlp = fixed
    # LP rounding: each widget on its largest LP value; a feasible rounding that beats the
    # incumbent becomes the incumbent (an integral LP optimum is then proven optimal)
    rounded = _lp_round(
        problem,
        xlp,
        columns.cvec,
        columns.widget_of,
        columns.cand_of,
        deadline=min(clock.at(0.8), time.perf_counter() + max(1.0, 0.15 * clock.limit)),
    )
    if rounded is not None and not problem.violations(rounded):
        inc.offer(rounded, problem.value(rounded), "milp")  # the exact pipeline's own layout
    for w, k in enumerate(columns.incumbent_cols(problem, inc)):
        keep_cols[columns.offsets[w] + k] = True
    if keep_cols.all():
        return _LPStep(lb, columns, None, 0)
    new = columns.restrict(problem, coef, keep_cols, require_all, deadline=clock.end)
    return _LPStep(lb, new, np.flatnonzero(keep_cols), columns.n - new.n)


def _add_star_rows(problem: PlacementProblem, rows: _Rows, columns: _Columns, w: int, v: int) -> None:
    """The star rows of the widget pair (w, v), centred on the widget with fewer columns."""
    a, b = (w, v) if columns.sizes[w] <= columns.sizes[v] else (v, w)
    blk = _star_rows(problem, a, b, columns.offsets, columns.kept)
    if blk is not None:
        rows.blocks.append(blk)
    rows.active.add((w, v))


def _upfront_rows(problem: PlacementProblem, columns: _Columns, clock: Clock, max_full_nnz: int) -> _Rows:
    """Star rows of every widget pair, or ``lazy`` when they would be too many or take too long."""
    W = problem.n_widgets
    rows = _Rows()
    total_est = 0
    for pair in itertools.combinations(range(W), 2):
        # bounded: counting every pair of many widgets is itself quadratic, so stop counting
        # (and generate rows lazily) once it takes too long or the rows are too many anyway
        if total_est > max_full_nnz or clock.past(0.4):
            rows.lazy = True
            break
        rows.estimate[pair] = _pair_count(problem, pair[0], pair[1], columns.kept)
        total_est += rows.estimate[pair]
    if sum(rows.estimate.values()) > max_full_nnz:
        rows.lazy = True
    if rows.lazy:
        return rows
    for w, v in itertools.combinations(range(W), 2):
        if clock.past(0.5):
            rows.lazy = True
            break
        _add_star_rows(problem, rows, columns, w, v)
    if rows.lazy:
        rows.blocks, rows.active = [], set()
    return rows


_TOO_LARGE = "model too large for the time limit; heuristic layout"


def _milp_rounds(
    problem: PlacementProblem,
    columns: _Columns,
    rows: _Rows,
    packing,
    inc: _Incumbent,
    bound: float | None,
    clock: Clock,
    require_all: bool,
    mip_rel_gap: float,
    verbose: bool,
    use_balls: bool,
    max_lazy_nnz: int,
) -> _MilpOutcome:
    """Step 4: HiGHS on the rows (one round), or lazy rounds adding the star rows of violated pairs.

    cvxpy is imported only when a round is about to be built (its import takes about a second on
    a loaded machine, inside the same deadline).
    """
    W = problem.n_widgets
    kept = columns.kept
    value = problem.value if require_all else (lambda assign: -float(np.sum(np.asarray(assign) >= 0)))
    if clock.past(0.6):  # no time left for a round: do not even look for the violated pairs
        return _MilpOutcome(_TOO_LARGE, False, bound, 0)
    if rows.lazy:
        first = np.array(
            [
                int(problem.allowed[w][kept[w][np.argmin(columns.cvec[columns.offsets[w] : columns.offsets[w + 1]])]])
                if columns.sizes[w]
                else -1
                for w in range(W)
            ]
        )
        pending = {
            (w, v)
            for w, v, kind in problem.violations(first, limit=MAX_PENDING_PAIRS + 1)
            if kind in ("spacing", "comovement")
        }
    else:
        pending = set()
    status, optimal, iterations = "time limit reached", False, 0
    while True:
        if len(pending - rows.active) > MAX_PENDING_PAIRS or clock.past(0.6):
            status = _TOO_LARGE
            break
        too_big = False
        for w, v in sorted(pending - rows.active):
            pair = (min(w, v), max(w, v))
            if pair not in rows.estimate:
                rows.estimate[pair] = _pair_count(problem, pair[0], pair[1], kept)
            rows.nnz += rows.estimate[pair]
            if rows.nnz > max_lazy_nnz or clock.past(0.6):
                too_big = True
                break
            _add_star_rows(problem, rows, columns, w, v)
        if too_big:
            status = _TOO_LARGE
            break
        if rows.lazy:
            ball = (
                _ball_rows(
                    problem, [w for pair in rows.active for w in pair], columns.offsets, kept, max_nnz=MAX_BALL_NNZ
                )
                if use_balls
                else None
            )
            packing = (
                sparse.vstack(rows.blocks + ([ball] if ball is not None else []), format="csr")
                if (rows.blocks or ball is not None)
                else None
            )
        remaining = clock.left()
        if remaining <= 0.01:
            break
        setup = (packing.nnz if packing is not None else 0) + (columns.o_mat.nnz if columns.o_mat is not None else 0)
        if packing is not None and setup > MILP_NNZ_PER_SECOND * remaining:
            # cvxpy's compile and HiGHS's set-up are not covered by its time limit: do not start
            status = "model too large for the time limit; best layout found so far"
            break
        import cvxpy as cp  # heavy: only when a round is built (see the docstring)

        x = cp.Variable(columns.n, boolean=True)
        cons = [columns.a_rows @ x == 1] if require_all else [columns.a_rows @ x <= 1]
        if packing is not None:
            cons.append(packing @ x <= 1)
        if columns.o_mat is not None:
            cons.append(columns.o_mat @ x <= columns.o_rhs)
        prob = cp.Problem(cp.Minimize(columns.cvec @ x), cons)
        iterations += 1
        try:
            with contextlib.nullcontext() if verbose else _stdout_to_devnull(), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(
                    solver=cp.HIGHS,
                    time_limit=float(max(0.01, clock.left())),
                    mip_rel_gap=mip_rel_gap,
                    verbose=verbose,
                    **dict(_HIGHS_OPTS),
                )
        except cp.error.SolverError as exc:
            status = f"HiGHS failed ({exc})"
            break
        info = prob.solver_stats.extra_stats if prob.solver_stats is not None else None
        solved = prob.status == cp.OPTIMAL
        round_bound = _dual_bound(info)
        if prob.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            if inc.assign is None:
                return _MilpOutcome("infeasible", False, bound, iterations, infeasible=True)
            # nothing better than the incumbent exists below the objective bound: it is optimal
            return _MilpOutcome("optimal", True, inc.value, iterations)
        if round_bound is not None:
            # every round is a relaxation of the (pruned, exact) problem: a valid lower bound
            bound = round_bound if bound is None else max(bound, round_bound)
        assign = _decode(x.value, columns.widget_of, columns.cand_of, W, require_all)
        if assign is None:
            if inc.assign is not None and solved:
                return _MilpOutcome("optimal", True, inc.value, iterations)
            status = "time limit reached before HiGHS found a better layout"
            break
        viol = problem.violations(assign, limit=MAX_PENDING_PAIRS + 1)
        if not viol:
            inc.offer(assign, value(assign), "milp")
            if solved:
                optimal, status = True, "optimal"
            break
        if not solved:
            break
        pending = {(w, v) for w, v, kind in viol if kind in ("spacing", "comovement")}
        if not pending or not rows.lazy:
            status = "constraint rows violated (numerical trouble)"
            break
    return _MilpOutcome(status, optimal, bound, iterations)


def _result(
    problem: PlacementProblem,
    coef: list,
    inc: _Incumbent,
    proof: _Proof,
    milp: _MilpOutcome,
    clock: Clock,
    require_all: bool,
    n: int,
    lp_fixed: int,
    lazy: bool,
) -> PlacementResult:
    """The PlacementResult of a solve: the incumbent, its proof of optimality or its gap."""
    optimal, status, bound = milp.optimal, milp.status, milp.bound
    if not optimal and require_all and proof.closes(bound, inc):
        # a better incumbent found late (MILP or LP rounding) meets an earlier proven bound
        optimal, status = True, "optimal"
        bound = proof.proven_bound(bound, inc)
    seconds = clock.elapsed()
    if inc.assign is None:
        return PlacementResult(
            np.full(problem.n_widgets, -1, dtype=np.int64),
            False,
            None,
            False,
            None,
            bound,
            seconds,
            "none",
            status if status != "optimal" else "no feasible layout found",
            milp.iterations,
            n,
            lp_fixed,
            lazy,
        )
    obj = float(inc.value)
    if bound is None and require_all:
        bound = float(sum(c.min() for c in coef if len(c)))  # conflict-free bound: always valid
    gap = None
    if optimal:
        gap = 0.0 if bound is None else max(0.0, (obj - bound) / max(abs(obj), 1e-9))
        gap = 0.0 if gap < 1e-9 else gap
    elif bound is not None:
        gap = max(0.0, (obj - bound) / max(abs(obj), 1e-9))
    return PlacementResult(
        np.asarray(inc.assign, dtype=np.int64),
        True,
        obj,
        optimal,
        gap,
        bound,
        seconds,
        milp.method if optimal else inc.source,
        status,
        milp.iterations,
        n,
        lp_fixed,
        lazy,
    )


def _decode(xv, widget_of: np.ndarray, cand_of: np.ndarray, W: int, require_all: bool) -> np.ndarray | None:
    """Assignment from a MILP column vector, or None when it is not a valid 0/1 assignment."""
    if xv is None:
        return None
    xv = np.asarray(xv, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(xv)) or np.any(np.abs(xv - np.round(xv)) > 1e-4):
        return None
    on = xv > 0.5
    counts = np.bincount(widget_of[on], minlength=W)
    if np.any(counts > 1) or (require_all and np.any(counts != 1)):
        return None
    assign = np.full(W, -1, dtype=np.int64)
    assign[widget_of[on]] = cand_of[on]
    return assign


def _reduced_cost_fixing(cvec, a_rows, packing, o_mat, o_rhs, upper: float, time_limit: float = 10.0):
    """LP relaxation bound and the columns that may still be 1 in a layout of value <= ``upper``.

    A column at its lower bound 0 with reduced cost ``rc`` raises the LP value to at least
    ``LP + rc`` when set to 1, so if ``LP + rc > upper`` no layout better than ``upper`` uses it.
    """
    from scipy.optimize import linprog

    n = len(cvec)
    if n == 0:
        return None
    blocks, rhs = [], []
    if packing is not None:
        blocks.append(packing)
        rhs.append(np.ones(packing.shape[0]))
    if o_mat is not None:
        blocks.append(o_mat)
        rhs.append(o_rhs)
    A_ub = sparse.vstack(blocks, format="csr") if blocks else None
    b_ub = np.concatenate(rhs) if rhs else None
    try:
        r = linprog(
            cvec,
            A_ub=A_ub,
            b_ub=b_ub,
            A_eq=a_rows,
            b_eq=np.ones(a_rows.shape[0]),
            bounds=(0, 1),
            method="highs-ds",
            options={"time_limit": float(time_limit)},
        )
    except ValueError:
        return None
    if r.status != 0 or r.lower is None or r.lower.marginals is None:
        return None
    rc = np.asarray(r.lower.marginals, dtype=np.float64)
    keep = (float(r.fun) + rc <= upper + 1e-9 * max(1.0, abs(upper))) | (r.x > 1e-9)
    return float(r.fun), keep, np.asarray(r.x, dtype=np.float64)


def _dual_bound(info) -> float | None:
    raw = getattr(info, "mip_dual_bound", None)
    if raw is None:
        return None
    try:
        b = float(raw)
    except (TypeError, ValueError):
        return None
    if not np.isfinite(b) or abs(b) > 1e20:
        return None
    return b
