"""The exact optimum J* each answer's objective gap is measured against.

2-norm: two independent exact solvers, both active-set methods that finish at machine
precision on these small strictly convex QPs: quadprog (dual, Goldfarb-Idnani)
and DAQP (dual active set).  Where taut's ``closed-form`` back-end applies
(its registry capabilities: r <= 1) it is a third opinion.  quadprog is an
optional package (DAQP is in the core): without it the reference has one raw
solver fewer, and :attr:`ReferenceSolver.left_out` says so (the results keep
it).  The reference is the lowest objective
among the answers that pass the bench's residual and bound checks; the spread
between the exact solvers is recorded so that a reference that is itself in
doubt shows up in the results.  When none of them passes, the problem has no
reference (``objective`` None) and a claimed optimum on it is scored
``unverified``.

The other objectives (:data:`OBJECTIVE_REFERENCES`): the LPs from HiGHS's dual
simplex and its interior-point method (two algorithms) and Clarabel; the
p-norm from Clarabel's power cones and cvxpy's own second-order-cone
reformulation (where cvxpy is installed).  The best verified answer is the
reference (the lowest objective, the largest margin), with the spread.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taut.allocation import allocate
from taut.allocation.problem import AllocationProblem
from taut.allocation.qp_data import MAXIMISED
from taut.allocation.registry import capabilities
from taut.errors import MissingDependencyError
from taut_bench.metrics import Tolerances, primal_residuals, relative_gap
from taut_bench.raw import DaqpRaw, LinprogRaw, QuadprogRaw, RawSolver, clarabel_raw, cvxpy_raw


@dataclass(frozen=True)
class Reference:
    """J* of one problem, who produced it, and how far the exact solvers were apart.

    Parameters
    ----------
    objective : float or None
        J*, in the units of the problem's objective (N^2 for the 2-norm with
        unit weights, N for the others); None when no solver's answer passed
        the checks.
    tensions : ndarray or None
        The tensions (n, N) achieving it.
    source : str
        The solver that produced it (``"none"`` without a reference).
    spread : float
        The largest relative gap of an accepted answer to J* (NaN without a
        reference).
    """

    objective: float | None
    tensions: np.ndarray | None
    source: str
    spread: float


#: taut's own exact back-end consulted beside the raw solvers, where its capabilities allow.
CLOSED_FORM = "closed-form"

#: The raw exact solvers the 2-norm reference asks, where installed.
RAW_REFERENCES: tuple[type[QuadprogRaw] | type[DaqpRaw], ...] = (QuadprogRaw, DaqpRaw)


def _objective_solvers() -> dict[str, list[RawSolver]]:
    """The reference solvers of the objectives other than the 2-norm (cvxpy where installed)."""
    import importlib.util

    linear: list[RawSolver] = [LinprogRaw("highs-ds"), LinprogRaw("highs-ipm"), clarabel_raw()]
    cones: list[RawSolver] = [clarabel_raw()]
    if importlib.util.find_spec("cvxpy") is not None:
        cones.append(cvxpy_raw("CLARABEL"))
    return {"1-norm": linear, "inf-norm": linear, "max-margin": linear, "p-norm": cones}


#: What answers the reference of each objective other than the 2-norm (names of the raw calls).
OBJECTIVE_REFERENCES = {"1-norm": ["linprog:highs-ds", "linprog:highs-ipm", "clarabel"],
                        "inf-norm": ["linprog:highs-ds", "linprog:highs-ipm", "clarabel"],
                        "max-margin": ["linprog:highs-ds", "linprog:highs-ipm", "clarabel"],
                        "p-norm": ["clarabel", "cvxpy-resolve:CLARABEL (where cvxpy is installed)"]}


class ReferenceSolver:
    """Computes :class:`Reference` values (holds the raw solvers).

    Parameters
    ----------
    tolerances : Tolerances
        The residual and bound thresholds an answer must pass to count.
    """

    def __init__(self, tolerances: Tolerances = Tolerances()) -> None:
        self._solvers: list[RawSolver] = []
        #: Reference solvers not installed here, with the message naming the extra.
        self.left_out: dict[str, str] = {}
        for solver in RAW_REFERENCES:
            try:
                self._solvers.append(solver())
            except MissingDependencyError as error:
                self.left_out[solver.name] = str(error)
        self._tolerances = tolerances
        self._closed_form = capabilities(CLOSED_FORM)
        self._by_objective: dict[str, list[RawSolver]] | None = None

    @property
    def sources(self) -> list[str]:
        """Who is asked: the raw solvers installed here, then the closed form (where it applies)."""
        return [solver.name for solver in self._solvers] + [CLOSED_FORM]

    def __call__(self, problem: AllocationProblem, lp_feasible: bool) -> Reference:
        """The reference of ``problem`` (no objective when the LP says infeasible).

        Parameters
        ----------
        problem : AllocationProblem
            The problem.
        lp_feasible : bool
            The feasibility LP's verdict on it.
        """
        if not lp_feasible:
            return Reference(None, None, "lp-infeasible", 0.0)
        qp = problem.qp()
        candidates: list[tuple[float, np.ndarray, str]] = []
        if problem.objective == "2-norm":
            solvers = self._solvers
        else:
            if self._by_objective is None:
                self._by_objective = _objective_solvers()
            solvers = self._by_objective[problem.objective]
        for solver in solvers:
            try:
                tensions = solver.solve(qp)
            except Exception:   # a reference solver that fails on a problem is no reference there
                tensions = None
            if tensions is not None:
                candidates.append((problem.objective_value(tensions), np.asarray(tensions), solver.name))
        if problem.objective == "2-norm" and self._closed_form.supports_redundancy(problem.redundancy):
            result = allocate(problem, backend=CLOSED_FORM, fallback="none")
            if str(result.status) == "optimal":
                candidates.append((problem.objective_value(result.tensions), result.tensions, CLOSED_FORM))
        accepted = []
        for objective, tensions, source in candidates:
            residual, violation = primal_residuals(problem, tensions)
            if residual <= self._tolerances.residual and violation <= self._tolerances.bounds:
                accepted.append((objective, tensions, source))
        if not accepted:
            return Reference(None, None, "none", float("nan"))
        maximised = problem.objective in MAXIMISED
        best = (max if maximised else min)(accepted, key=lambda item: item[0])
        spread = max(relative_gap(value, best[0], maximised) for value, _, _ in accepted)
        return Reference(best[0], best[1], best[2], spread)
