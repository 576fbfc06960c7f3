"""What the bench times "through taut": the verified allocator, or a control tick built from arrays.

A contender is anything with ``name``, ``capabilities``, ``solve(problem) ->
AllocationResult`` and ``reset()``: normally a
:class:`~taut.allocation.allocator.Allocator` (fallback ``none``, so that an
infeasible problem is reported as such), in tests a stub.  What a back-end
can do comes from the registry (:func:`taut.allocation.registry.capabilities`),
never from its name: which problems and objectives it runs (:func:`objectives_of`; the runner asks
``capabilities.takes`` per problem),
whether it is an optimiser, exact, persistent; which raw calls are timed beside
it is the bench's own table (:func:`taut_bench.raw.raw_solvers_for`).
"""

from __future__ import annotations

from typing import Any, Protocol

from taut.allocation.problem import AllocationProblem
from taut.allocation.qp_data import OBJECTIVES
from taut.allocation.registry import Capabilities, capabilities, description
from taut.allocation.result import AllocationResult
from taut.errors import BackendError, MissingDependencyError
from taut_bench import raw


class Contender(Protocol):
    """A tension allocator under test."""

    name: str
    capabilities: Capabilities

    def solve(self, problem: AllocationProblem) -> AllocationResult:
        """Allocate one problem.

        Parameters
        ----------
        problem : AllocationProblem
            The problem (tensions in N).

        Returns
        -------
        AllocationResult
            The contender's verified answer.
        """
        ...

    def reset(self) -> None:
        """Forget the state of earlier calls (warm starts, workspaces): the next call is a cold start."""
        ...


class TautContender:
    """``Allocator(backend, fallback="none", **settings)``: the public, verified path.

    Parameters
    ----------
    backend : str
        A registry name.
    **settings
        Further :class:`~taut.allocation.allocator.Allocator` arguments (``null_space_info``, ...).
    """

    def __init__(self, backend: str, **settings: Any) -> None:
        from taut.allocation import Allocator

        self.name = backend
        self.allocator = Allocator(backend, fallback="none", **settings)
        self.capabilities = self.allocator.capabilities
        self.solve = self.allocator.solve  # bound once: the bench times the allocator, not a wrapper
        self.reset = self.allocator.reset


class TickContender(TautContender):
    """A control tick as a controller writes it: ``Allocator.solve_arrays`` on the problem's arrays.

    ``solve(problem)`` calls ``solve_arrays(W, w, t_min, t_max, term_a, term_b,
    rho, weights, t_ref)`` with the given problem's arrays, a bound, weight or
    reference that is one value for every cable as that float (as a
    controller passes it): the timed path includes the problem's checks and
    factorisation, as on every tick of a control loop.  The arguments of a
    problem are gathered on its first call.

    Parameters
    ----------
    backend : str
        A registry name.
    **settings
        Further :class:`~taut.allocation.allocator.Allocator` arguments.
    """

    def __init__(self, backend: str, **settings: Any) -> None:
        super().__init__(backend, **settings)
        solve = self.allocator.solve_arrays
        arguments: dict[int, tuple[Any, ...]] = {}

        def tick(problem: AllocationProblem) -> AllocationResult:
            found = arguments.get(id(problem))
            if found is None:
                found = arguments[id(problem)] = _arguments(problem)
            return solve(*found)

        self.solve = tick


def _arguments(problem: AllocationProblem) -> tuple[Any, ...]:
    """``solve_arrays``'s arguments for ``problem`` (see :class:`TickContender`)."""
    from taut.allocation.qp_data import is_constant_vector

    def scalar(vector: Any) -> Any:
        first = float(vector[0])
        return first if is_constant_vector(vector, first) else vector

    rows = problem.packed_terms
    term_a: Any
    term_b: Any
    rho: Any
    if rows.shape[0] == 1:
        term_a, term_b, rho = rows[0, :-2].copy(), float(rows[0, -2]), float(rows[0, -1])
    elif rows.shape[0]:
        term_a, term_b, rho = rows[:, :-2], rows[:, -2], rows[:, -1]
    else:
        term_a, term_b, rho = None, None, 1.0
    weights, t_ref = scalar(problem.weights), scalar(problem.t_ref)
    return (problem.W, problem.w, scalar(problem.t_min), scalar(problem.t_max), term_a, term_b, rho,
            None if isinstance(weights, float) and weights == 1.0 else weights,
            None if isinstance(t_ref, float) and t_ref == 0.0 else t_ref)


def make_contender(backend: str, per_tick: bool = False, **settings: Any) -> tuple[TautContender | None, str]:
    """``(contender, "")``, or ``(None, why)`` when the back-end cannot be built here.

    Parameters
    ----------
    backend : str
        A registry name.
    per_tick : bool
        A :class:`TickContender` (the problem rebuilt from its arrays on every call).
    **settings
        Further :class:`~taut.allocation.allocator.Allocator` arguments.
    """
    try:
        return (TickContender if per_tick else TautContender)(backend, **settings), ""
    except (BackendError, MissingDependencyError) as error:
        return None, f"{type(error).__name__}: {error}"


def objectives_of(backend: str, objectives: list[str]) -> list[str]:
    """The objectives among ``objectives`` that ``backend`` runs in the bench.

    An optimiser runs every one it declares (its registry capabilities); a
    method that does not optimise does not use the objective and runs once,
    on the sets' own 2-norm problems.

    Parameters
    ----------
    backend : str
        An available back-end name.
    objectives : list of str
        The suite's objectives.
    """
    found = capabilities(backend)
    if not found.optimizer:
        return ["2-norm"] if "2-norm" in found.objectives else []
    return [objective for objective in objectives if objective in found.objectives]


def describe_backends(names: list[str]) -> dict[str, dict[str, Any]]:
    """What each of ``names`` can do, JSON-ready (the ``capabilities`` of results.json), and the raw calls
    the bench times beside it.

    Names that are not available on this machine are left out.

    Parameters
    ----------
    names : list of str
        Back-end names.
    """
    described: dict[str, dict[str, Any]] = {}
    for name in names:
        try:
            found = capabilities(name)
        except BackendError:
            continue
        described[name] = {"description": description(name), "redundancy": found.describe_redundancy(),
                           "objectives": [objective for objective in OBJECTIVES if objective in found.objectives],
                           "optimizer": found.optimizer, "bounded": found.bounded, "exact": found.exact,
                           "warm_start": found.warm_start, "persistent": found.persistent,
                           "raw_calls": [solver.name for solver in raw.raw_solvers_for(name)]}
    return described
