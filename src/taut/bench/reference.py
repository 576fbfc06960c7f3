"""The exact optimum J* each answer's objective gap is measured against.

Two independent exact solvers, both active-set methods that finish at machine
precision on these small strictly convex QPs: quadprog (dual, Goldfarb-Idnani)
and DAQP (dual active set).  For r <= 1 taut's ``closed-form`` back-end is a
third opinion when it is installed.  The reference is the lowest objective
among the answers that pass the bench's residual and bound checks; the spread
between the exact solvers is recorded so that a reference that is itself in
doubt shows up in the results.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taut.allocation.problem import AllocationProblem
from taut.bench.metrics import Tolerances, primal_residuals, relative_gap
from taut.bench.raw import DaqpRaw, QuadprogRaw


@dataclass(frozen=True)
class Reference:
    """J* (N^2) of one problem, who produced it, and how far the exact solvers were apart."""

    objective: float | None
    tensions: np.ndarray | None
    source: str
    spread: float


class ReferenceSolver:
    """Computes :class:`Reference` values (holds the raw solvers)."""

    def __init__(self, tolerances: Tolerances = Tolerances()) -> None:
        self._solvers = [QuadprogRaw(), DaqpRaw()]
        self._tolerances = tolerances
        self._closed_form = _closed_form_solver()

    def __call__(self, problem: AllocationProblem, lp_feasible: bool) -> Reference:
        if not lp_feasible:
            return Reference(None, None, "lp-infeasible", 0.0)
        qp = problem.qp()
        candidates: list[tuple[float, np.ndarray, str]] = []
        for solver in self._solvers:
            tensions = solver.solve(qp)
            if tensions is not None:
                candidates.append((problem.objective(tensions), np.asarray(tensions), solver.name))
        if self._closed_form is not None and problem.redundancy <= 1:
            tensions = self._closed_form(problem)
            if tensions is not None:
                candidates.append((problem.objective(tensions), tensions, "closed-form"))
        accepted = []
        for objective, tensions, source in candidates:
            residual, violation = primal_residuals(problem, tensions)
            if residual <= self._tolerances.residual and violation <= self._tolerances.bounds:
                accepted.append((objective, tensions, source))
        if not accepted:
            return Reference(None, None, "none", float("nan"))
        objectives = [objective for objective, _, _ in accepted]
        best = min(accepted, key=lambda item: item[0])
        spread = max(relative_gap(value, best[0]) for value in objectives)
        return Reference(best[0], best[1], best[2], spread)


def _closed_form_solver():
    """taut's closed-form back-end as ``problem -> tensions or None``, or None if not installed."""
    try:
        from taut import allocate
    except ImportError:  # the allocator is not part of this checkout
        return None

    def solve(problem: AllocationProblem) -> np.ndarray | None:
        result = allocate(problem, backend="closed-form", fallback="none")
        return result.tensions if str(result.status) == "optimal" else None

    return solve
