"""``linprog``: the LP objectives (1-norm, inf-norm, max-margin) solved by scipy's HiGHS (``scipy.optimize.linprog``).

Each call builds the LP of :mod:`taut.allocation.backends.conic_forms` (the
reformulation with auxiliary variables is documented there) and solves it
with HiGHS's dual simplex (``method="highs-ds"``, option ``method``): a
vertex of the feasible set, optimal to round-off, with exact duals.  The
multipliers map to taut's convention from scipy's marginals (the
sensitivities of the optimum to the right-hand sides):
``y = -eqlin.marginals`` (first m rows) and
``z = -(lower.marginals + upper.marginals)`` of the tension variables
(``z < 0`` at an active lower bound); the allocator certifies the claimed
optimum with them (:mod:`taut.allocation.certificate`).

An LP optimum is in general not unique (the 1-norm and the max-margin leave
the cables that do not set the optimum free): the simplex returns one vertex
of the optimal face, so consecutive ticks of a trajectory may jump from one
vertex to another.  A max-margin problem whose margin grows without limit
(infinite bounds and a null-space direction that raises every bounded
cable's distance) has no optimum: the answer is a feasible point (the same
LP with a zero cost), ``feasible`` with ``detail = "unbounded"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import linprog

from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, Backend, SolverLimits, check_options
from taut.allocation.backends.conic_forms import ConicForm, conic_form
from taut.allocation.qp_data import QPData
from taut.allocation.result import DETAIL_UNBOUNDED, BackendSolution, Status
from taut.errors import BackendOptionError
from taut.typing import FloatArray

#: HiGHS methods of ``linprog``: dual simplex (default), HiGHS's choice, interior point (with crossover).
METHODS = ("highs-ds", "highs", "highs-ipm")

#: The options scipy's HiGHS interface takes (it only warns about others), with their types.
_OPTIONS: dict[str, type | tuple[type, ...]] = {
    "method": str, "presolve": bool, "maxiter": int, "time_limit": (float, int),
    "dual_feasibility_tolerance": (float, int), "primal_feasibility_tolerance": (float, int),
    "ipm_optimality_tolerance": (float, int), "simplex_dual_edge_weight_strategy": str,
}

#: HiGHS's time limit and an iteration cap: LPs of a few dozen cables take a few dozen simplex iterations.
LIMITS = SolverLimits("time_limit", "maxiter", 10000)

#: ``scipy.optimize.linprog`` exit codes.
_OPTIMAL, _ITERATION_LIMIT, _INFEASIBLE, _UNBOUNDED = 0, 1, 2, 3


def bounds_of(form: ConicForm) -> list[tuple[float | None, float | None]]:
    """``linprog``'s bounds of ``form``'s variables (None for an infinite one).

    Parameters
    ----------
    form : ConicForm
        The programme.

    Returns
    -------
    list of tuple
        ``(lower, upper)`` per variable of ``x``.
    """
    return [(None if np.isinf(lo) else float(lo), None if np.isinf(hi) else float(hi))
            for lo, hi in zip(form.lower, form.upper)]


def solve_form(form: ConicForm, method: str, options: dict[str, Any], zero_cost: bool = False) -> Any:
    """``scipy.optimize.linprog`` on ``form`` (``zero_cost``: a feasibility LP on the same constraints).

    Parameters
    ----------
    form : ConicForm
        An LP (no cones).
    method : str
        One of :data:`METHODS`.
    options : dict
        HiGHS options of ``linprog``.
    zero_cost : bool
        Replace the cost by zeros.
    """
    cost = np.zeros_like(form.cost) if zero_cost else form.cost
    return linprog(cost, A_ub=form.A_ub if form.b_ub.size else None, b_ub=form.b_ub if form.b_ub.size else None,
                   A_eq=form.A_eq, b_eq=form.b_eq, bounds=bounds_of(form), method=method, options=options)


class LinprogBackend(Backend):
    """scipy's HiGHS on the LP of a 1-norm, inf-norm or max-margin problem.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    options : dict
        HiGHS options of ``linprog`` (:data:`_OPTIONS`), over taut's limits.
    time_limit : float
        Wall-time budget of one solve, s.
    """

    name = "linprog"

    def __init__(self, method: str = "highs-ds", options: dict[str, Any] | None = None,
                 time_limit: float = DEFAULT_TIME_LIMIT) -> None:
        if method not in METHODS:
            raise BackendOptionError(f"option 'method' of back-end 'linprog' must be one of {METHODS}, got {method!r}")
        self.method = method
        self.options: dict[str, Any] = LIMITS.settings(time_limit, options or {})

    def reset(self) -> None:
        """Nothing to forget: each call solves afresh (the simplex is not warm started through linprog)."""

    def solve(self, qp: QPData) -> BackendSolution:
        form = conic_form(qp)
        outcome = solve_form(form, self.method, self.options, zero_cost=form.unbounded)
        if outcome.status == _UNBOUNDED or (form.unbounded and outcome.status == _OPTIMAL):
            return self._unbounded(form, outcome)
        if outcome.status == _OPTIMAL:
            y, z = self.multipliers(form, outcome)
            return BackendSolution(form.tensions(outcome.x), Status.OPTIMAL, outcome.message, eq_multipliers=y,
                                   bound_multipliers=z, iterations=int(outcome.nit))
        if outcome.status == _INFEASIBLE:
            return BackendSolution(None, Status.INFEASIBLE, outcome.message, iterations=int(outcome.nit))
        tensions = form.tensions(outcome.x) if outcome.x is not None else None
        status = Status.INACCURATE if outcome.status == _ITERATION_LIMIT and tensions is not None else Status.FAILED
        return BackendSolution(tensions, status, outcome.message, iterations=int(outcome.nit))

    def _unbounded(self, form: ConicForm, outcome: Any) -> BackendSolution:
        """The margin has no optimum: a feasible point of the same constraints, or the LP's verdict on them."""
        point = outcome if form.unbounded else solve_form(form, self.method, self.options, zero_cost=True)
        reason = ("no finite bound: the margin is unbounded" if form.unbounded else
                  f"{outcome.message}: the margin grows without limit")
        if point.status != _OPTIMAL:
            return BackendSolution(None, Status.INFEASIBLE if point.status == _INFEASIBLE else Status.FAILED,
                                   f"{reason}; feasibility LP: {point.message}")
        return BackendSolution(form.tensions(point.x), Status.FEASIBLE, f"{reason}; a feasible point is returned",
                               detail=DETAIL_UNBOUNDED)

    @staticmethod
    def multipliers(form: ConicForm, outcome: Any) -> tuple[FloatArray, FloatArray]:
        """taut's ``(y, z)`` from scipy's marginals (unit-free, see the module docstring).

        Parameters
        ----------
        form : ConicForm
            The programme that was solved.
        outcome : scipy.optimize.OptimizeResult
            ``linprog``'s result (HiGHS marginals).

        Returns
        -------
        y : ndarray
            Multipliers of ``W T = w`` (m).
        z : ndarray
            Bound multipliers per cable (n), taut's sign convention.
        """
        y = -np.asarray(outcome.eqlin.marginals, dtype=float)[:form.m]
        z = -(np.asarray(outcome.lower.marginals, dtype=float) + np.asarray(outcome.upper.marginals, dtype=float))
        return y, z[:form.n]


def make_backend(variant: str | None, options: dict[str, Any], time_limit: float = DEFAULT_TIME_LIMIT
                 ) -> LinprogBackend:
    """Registry hook: ``linprog`` takes no variant; options: ``method`` and HiGHS's options of ``linprog``.

    Parameters
    ----------
    variant : None
        No variants.
    options : dict
        ``method`` (:data:`METHODS`) and HiGHS options.
    time_limit : float
        Wall-time budget of one solve, s (HiGHS's ``time_limit``).

    Raises
    ------
    BackendOptionError
        An unknown option or a mistyped value.
    """
    check_options("linprog", options, _OPTIONS)
    options = dict(options)
    method = options.pop("method", "highs-ds")
    return LinprogBackend(method, options, time_limit)
