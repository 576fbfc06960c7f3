"""Benchmark problems: an allocation problem plus what the bench knows about it.

Every problem carries the verdict of a feasibility LP (HiGHS, through
:func:`taut.allocation.feasibility.feasible_tensions`) so that each back-end's
status can be scored against it.  It is the LP the allocator confirms a
back-end's "infeasible" with, so an "infeasible" the allocator let through
agrees with it by construction; what the bench does not take from the
allocator is the rest of the score: its own check of every answer's residual
and bounds (:mod:`taut_bench.metrics`) and the exact reference optima of
independent solvers (:mod:`taut_bench.reference`).  A problem on which the LP
gives no verdict is not admitted to a set (the LP raises).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from taut.allocation.feasibility import feasible_tensions
from taut.allocation.problem import AllocationProblem


@dataclass(frozen=True)
class BenchProblem:
    """One allocation problem of a problem set.

    Parameters
    ----------
    problem : AllocationProblem
        What every back-end is asked to solve.
    lp_feasible : bool
        Verdict of the feasibility LP ``W T = w, t_min <= T <= t_max``.
    group : str
        Sub-family inside the set (e.g. ``"6x8-trajectory"``, ``"m3-n5-terms"``);
        problems of one sequence share a group.
    index : int
        Position inside the set (tick number for sequences).
    meta : dict
        Generator parameters worth keeping (pose, seed, ...), JSON-serialisable.
    """

    problem: AllocationProblem
    lp_feasible: bool
    group: str
    index: int
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ProblemSet:
    """A named, seeded list of problems.

    Groups named in ``sequence_groups`` are consecutive ticks of a motion:
    the bench runs them in order, warm started (and also cold), and reports
    the largest tension step between ticks.  ``note`` says what a reader of
    the results should know about the set (e.g. a recording that stopped early).

    Parameters
    ----------
    name : str
        The set's name (``"crane-trajectory"``, ...).
    description : str
        One line on what the set holds.
    problems : tuple of BenchProblem
        The problems, in order.
    seed : int
        The seed it was generated from.
    sequence_groups : tuple of str
        The groups that are sequences of ticks.
    note : str
        What a reader of the results should know ("" for nothing).
    """

    name: str
    description: str
    problems: tuple[BenchProblem, ...]
    seed: int
    sequence_groups: tuple[str, ...] = ()
    note: str = ""

    @property
    def groups(self) -> list[str]:
        """Group names in order of first appearance."""
        return list(dict.fromkeys(p.group for p in self.problems))

    @property
    def group_shapes(self) -> dict[str, str]:
        """Group -> the shape ``"mxn"`` (wrench rows x cables) of its problems: a group holds one shape."""
        return {p.group: f"{p.problem.m}x{p.problem.n}" for p in reversed(self.problems)}

    def group(self, name: str) -> list[BenchProblem]:
        """The problems of group ``name`` in set order.

        Parameters
        ----------
        name : str
            A group of :attr:`groups`.
        """
        return [p for p in self.problems if p.group == name]


def bench_problem(problem: AllocationProblem, group: str, index: int, **meta: Any) -> BenchProblem:
    """Wrap ``problem`` with its LP verdict.

    Parameters
    ----------
    problem : AllocationProblem
        The problem.
    group : str
        Its group inside the set.
    index : int
        Its position inside the set.
    **meta
        Generator parameters worth keeping (JSON-serialisable).

    Returns
    -------
    BenchProblem
    """
    verdict = feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible
    return BenchProblem(problem=problem, lp_feasible=verdict, group=group, index=index, meta=dict(meta))


def for_objective(problem: AllocationProblem, objective: str, p: float | None = None) -> AllocationProblem:
    """``problem`` (its W, wrench, bounds, weights and T_ref) under another objective.

    The quadratic terms are dropped for every objective but the 2-norm (they
    belong to it, :class:`~taut.allocation.problem.AllocationProblem`), and
    the weights and T_ref for max-margin (it has none); the feasible set is
    the same, so the LP verdict carries over.

    Parameters
    ----------
    problem : AllocationProblem
        A problem of a set (2-norm).
    objective : str
        One of :data:`taut.allocation.qp_data.OBJECTIVES`.
    p : float, optional
        The p-norm's exponent.
    """
    if objective == problem.objective:
        return problem
    margin = objective == "max-margin"
    return AllocationProblem(W=problem.W, w=problem.w, t_min=problem.t_min, t_max=problem.t_max,
                             weights=None if margin else problem.weights, t_ref=None if margin else problem.t_ref,
                             terms=problem.terms if objective == "2-norm" else (), objective=objective,
                             p=p if objective == "p-norm" else None)


def set_for_objective(problem_set: ProblemSet, objective: str, p: float | None = None) -> ProblemSet:
    """``problem_set`` with every problem under ``objective`` (:func:`for_objective`); same groups and verdicts.

    Parameters
    ----------
    problem_set : ProblemSet
        A set as built (2-norm).
    objective : str
        The objective.
    p : float, optional
        The p-norm's exponent.
    """
    if objective == "2-norm":
        return problem_set
    items = tuple(BenchProblem(for_objective(item.problem, objective, p), item.lp_feasible, item.group, item.index,
                               item.meta) for item in problem_set.problems)
    return ProblemSet(problem_set.name, problem_set.description, items, problem_set.seed,
                      problem_set.sequence_groups, problem_set.note)
