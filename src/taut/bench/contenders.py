"""What the bench times "through taut", and which raw calls go beside it.

A contender is anything with ``name``, ``solve(problem) -> AllocationResult``
and ``reset()``: normally a :class:`~taut.allocation.allocator.Allocator`
(fallback ``none``, so that an infeasible problem is reported as such), in
tests a stub.  :func:`raw_solvers_for` maps a back-end name to the raw calls
it is compared with in the same run.
"""

from __future__ import annotations

from typing import Protocol

from taut.allocation.problem import AllocationProblem
from taut.allocation.result import AllocationResult
from taut.bench import raw


class Contender(Protocol):
    """A tension allocator under test."""

    name: str

    def solve(self, problem: AllocationProblem) -> AllocationResult: ...

    def reset(self) -> None: ...


class TautContender:
    """``Allocator(backend, fallback="none", **settings)``: the public, verified path."""

    def __init__(self, backend: str, **settings: object) -> None:
        from taut.allocation import Allocator

        self.name = backend
        self.allocator = Allocator(backend, fallback="none", **settings)
        self.solve = self.allocator.solve  # bound once: the bench times the allocator, not a wrapper
        self.reset = self.allocator.reset


def make_contender(backend: str) -> tuple[TautContender | None, str]:
    """``(contender, "")``, or ``(None, why)`` when the back-end cannot be built here."""
    try:
        return TautContender(backend), ""
    except (ImportError, ValueError) as error:
        return None, f"{type(error).__name__}: {error}"


def applicable(backend: str, redundancy: int) -> bool:
    """Whether ``backend`` is meant for problems of redundancy r (interval: r = 1, closed-form: r <= 1)."""
    if backend == "interval":
        return redundancy == 1
    if backend == "closed-form":
        return redundancy <= 1
    return True


def raw_solvers_for(backend: str) -> list[raw.RawSolver]:
    """The raw calls timed beside ``backend`` (same settings as the back-end where it has defaults).

    ``qpsolvers:<s>``: ``qpsolvers.solve_qp`` with the back-end's default
    options, plus the solver's own API for daqp and quadprog; ``osqp`` and
    ``clarabel``: a persistent workspace updated in place; ``cvxpy[:S]``:
    cvxpy re-solving its own parameterised problem; ``daqp``: ``daqp.solve``
    (without the warm start the back-end passes as ``primal_start``);
    ``closed-form`` and ``interval``: the raw daqp call (the fastest exact
    solver available).
    """
    family, _, variant = backend.partition(":")
    if family == "qpsolvers":
        from taut.allocation.backends import qpsolvers_backend

        solvers: list[raw.RawSolver] = []
        if variant == "daqp":
            solvers.append(raw.DaqpRaw())
        if variant == "quadprog":
            solvers.append(raw.QuadprogRaw())
        solvers.append(raw.QpsolversRaw(variant, qpsolvers_backend.DEFAULT_OPTIONS.get(variant, {})))
        return solvers
    if family == "osqp":
        from taut.allocation.backends import osqp_backend

        return [raw.OsqpRaw(osqp_backend.DEFAULT_SETTINGS)]
    if family == "clarabel":
        return [raw.ClarabelRaw(_clarabel_settings())]
    if family == "cvxpy":
        from taut.allocation.backends import cvxpy_backend

        solver = (variant or cvxpy_backend.DEFAULT_SOLVER).upper()
        return [raw.CvxpyRaw(solver, cvxpy_backend.DEFAULT_OPTIONS.get(solver, {}))]
    if family in ("daqp", "closed-form", "interval"):
        return [raw.DaqpRaw()]
    return []


def _clarabel_settings() -> dict:
    """The taut clarabel back-end's default settings (``verbose`` is the raw adapter's own)."""
    from taut.allocation.backends import clarabel_backend

    return {key: value for key, value in clarabel_backend.DEFAULT_SETTINGS.items() if key != "verbose"}
