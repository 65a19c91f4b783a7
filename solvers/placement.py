"""Widget placement as a conflict-constrained assignment: exact MILP (cvxpy + HiGHS) and heuristic.

The problem (arrays only; units are whatever the caller uses consistently, the layout module
uses metres):

* ``positions`` (C, 3): candidate centres.
* widget ``w`` may sit on the candidates ``allowed[w]`` (int array into ``positions``) at the
  objective coefficient ``coef[w]`` (same length, >= 0 is not required).
* ``min_dist`` (W, W): widgets ``w`` and ``v`` conflict when their centres are closer than
  ``min_dist[w, v]`` (strictly), or sit on the same candidate / the same point (one widget per
  candidate).
* ``order``: tuples ``(w_before, w_after, axis (3,), gap)`` meaning
  ``(p_after - p_before) . axis >= gap`` (axis is normalised here).
* optional *shadows* (co-movement): points ``shadow_points`` (S, 3) owned by candidates
  ``shadow_owner`` (S,), and a per-widget radius ``shadow_dist`` (W,). A widget ``w`` on candidate
  ``c`` casts the shadows of ``c``; any other widget ``v`` whose centre lies closer than
  ``shadow_dist[v]`` (strictly) to one of them conflicts with ``w`` on ``c``. Shadow conflicts
  enter the same pairwise structure as distance conflicts (star rows, heuristic, checks).

Minimise ``sum_w coef[w][chosen]`` with every widget placed exactly once (``require_all``) or,
for diagnosis, maximise the number of widgets that can be placed at all.

Formulation
-----------
One binary ``x[w, c]`` per allowed (widget, candidate) pair; ``sum_c x[w, c] = 1``; one linear
row per order constraint (``sum_c proj_c x[after, c] - sum_c proj_c x[before, c] >= gap``; exact
because each widget sits on exactly one candidate); and for a widget pair ``(w, v)`` the
*neighbourhood (star) rows*

    x[w, c] + sum_{c' in N_wv(c)} x[v, c'] <= 1       for every candidate c of w,

where ``N_wv(c)`` are the candidates of ``v`` that conflict with ``w`` on ``c``. Each star row is
a clique of the conflict graph (the ``x[v, .]`` are pairwise exclusive because ``v`` is placed
once), so one row replaces ``|N_wv(c)|`` pairwise rows and its LP relaxation is tighter.

*Ball-clique rows* ``sum_w sum_{c' in B(c, r_w)} x[w, c'] <= 1`` (radii ``r_w + r_v <= D_wv``,
see :func:`ball_radii`) are valid inequalities for every candidate centre ``c``; with
size-dependent radii they make the LP relaxation tight on GraV-like instances (on the benchmark
the LP optimum equals the integer optimum for 10 widgets x 5k candidates).

Exact reductions keep big instances small:

1. *Bound pruning*: with a feasible layout of value ``UB`` (from the heuristic) and the
   conflict-free lower bound ``LB = sum_w min_c coef[w, c]``, a pair with
   ``coef[w, c] - min_c coef[w, c] > UB - LB`` cannot be in any layout better than ``UB``, so it
   is dropped. The optimum over the kept pairs is the optimum of the full problem.
2. *Objective quantum*: when every coefficient is an integer multiple of ``q``
   (:func:`objective_quantum`), a layout better than ``UB`` has value ``<= UB - q``, so the
   thresholds above use ``UB - q``, and a lower bound ``> UB - q`` proves ``UB`` optimal.
3. *LP over the ball rows only, then reduced-cost fixing*: a relaxation (a subset of valid
   rows), so its value is a lower bound and a pair with ``LP + rc > UB (- q)`` is in no better
   layout. A rounding of the LP solution (greedy + local search) may improve ``UB``. When the
   bound closes the gap the incumbent is returned as proven optimal without any MILP; otherwise
   the star rows are built for the pairs left, the LP is solved again with them, and the MILP
   follows.
4. *Lazy pair rows*: star rows of a widget pair are added only once the relaxed optimum puts
   that pair in conflict (row generation). Every relaxed optimum is a valid lower bound, and the
   loop stops when the relaxed optimum satisfies every constraint, so it is proven optimal.


The code lives in sibling modules (issue 28): :mod:`solvers.placement_model` (the instance and
its result), :mod:`solvers.placement_rows` (the constraint rows), :mod:`solvers.placement_heuristic`
(greedy + local search) and :mod:`solvers.placement_solve` (the exact solve); this module is the
public face that re-exports them.
"""

from __future__ import annotations

from solvers.placement_heuristic import (  # noqa: F401
    _free_mask,
    _greedy,
    _local_search,
    _lp_round,
    greedy_local_search,
)
from solvers.placement_model import (  # noqa: F401
    COINCIDENT,
    Assignment,
    PlacementProblem,
    PlacementResult,
    farthest_point_sample,
    propagate_order,
    voxel_min_cost,
)
from solvers.placement_rows import (  # noqa: F401
    _ball_rows,
    _close_pairs,
    _conflict_pairs,
    _order_rows,
    _pair_count,
    _shadow_pairs,
    _star_rows,
    ball_radii,
    twin_pairs,
)
from solvers.placement_search import (  # noqa: F401
    SearchOutcome,
    search_groups,
    twin_groups,
)
from solvers.placement_solve import (  # noqa: F401
    _HIGHS_OPTS,
    _TOO_LARGE,
    COLUMNS_PER_SECOND,
    MAX_BALL_NNZ,
    MAX_BALL_WIDGETS,
    MAX_FULL_NNZ,
    MAX_LP_COLUMNS,
    MAX_PENDING_PAIRS,
    MILP_NNZ_PER_SECOND,
    Clock,
    _add_star_rows,
    _Columns,
    _decode,
    _dual_bound,
    _heuristic_incumbent,
    _Incumbent,
    _lp_fix,
    _LPStep,
    _milp_rounds,
    _MilpOutcome,
    _Proof,
    _prune,
    _reduced_cost_fixing,
    _result,
    _Rows,
    _stdout_to_devnull,
    _upfront_rows,
    objective_quantum,
    solve_placement,
)
