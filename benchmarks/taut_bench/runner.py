"""Running one back-end over one problem set, interleaved with its raw calls.

Timing protocol (the same for every back-end):

* each group of a set is run ``repeats`` times ("passes"); a pass starts from
  a reset contender and reset raw solvers;
* sequence groups run in ``warm`` mode (no reset between ticks: warm starts and
  continuity as in a control loop) and in ``cold`` mode (reset before every
  tick); other groups run cold;
* inside a tick the taut call and each raw call are timed one after the other
  with ``time.perf_counter_ns``, and the order flips from tick to tick and from
  pass to pass, so that machine noise (the machine may be shared) hits both
  sides alike and ratios stay meaningful;
* a problem's time is the median over its passes; the answer scored is the
  first pass's.

The raw solvers get the QP data (built outside the timed region); taut gets
the :class:`AllocationProblem`, so taut's time includes everything it does on
top of the solver: QP assembly, the back-end adapter, verification and result
bookkeeping.  A raw call that raises has no time on that problem; how often it
raised and its first error are kept with the run (``raw_failures``,
``raw_errors``), so one crashing solver neither stops the run nor turns a
median into NaN.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from taut_bench.contenders import Contender
from taut_bench.metrics import Tolerances, largest_step, score, total_variation
from taut_bench.problems import BenchProblem, ProblemSet
from taut_bench.raw import RawSolver
from taut_bench.reference import Reference


@dataclass
class Run:
    """Per-problem figures of one back-end on one set in one mode, for one objective (columns of equal length).

    Parameters
    ----------
    set_name : str
        The problem set.
    backend : str
        The back-end's registry name.
    mode : {"cold", "warm"}
        ``cold``: reset before every problem; ``warm``: sequence groups in order
        without a reset.
    raw_names : list of str
        The raw solvers timed beside the back-end.
    objective : str
        The objective the problems were posed with.
    optimizer : bool
        The back-end's capability (a method that does not optimise is scored on
        feasibility).
    index, group, lp_feasible, status, outcome : list
        Per problem: its index in the set, its group, the LP's verdict, the
        status taut returned and the bench's outcome.
    time_us : list of float
        Per problem, the median time of a call, us.
    raw_time_us : dict
        Raw solver -> its median time per problem, us (None where it failed).
    raw_difference : dict
        Raw solver -> ``||T_raw - T_taut||_inf / max(1, ||T_taut||_inf)`` per
        problem (None where it gave no answer).
    residual, bound_violation : list of float
        Per problem, relative (:func:`~taut_bench.metrics.primal_residuals`).
    gap : list of float or None
        Per problem, the signed relative objective gap to J*.
    step : list of float or None
        Per problem of a sequence, ``||T_k - T_(k-1)||_inf`` in N (None for the
        first tick and outside sequences).
    max_step, total_variation : dict
        Per sequence group, N.
    skipped_groups : list of str
        The groups whose problems the back-end takes none of.
    skipped_problems : int
        The problems of groups it ran whose bounds it does not take (infinite
        ones).
    raw_failures : dict
        Raw solver -> how many of its calls raised.
    raw_errors : dict
        Raw solver -> the first exception's text, or None.
    """

    set_name: str
    backend: str
    mode: str
    raw_names: list[str]
    objective: str = "2-norm"
    optimizer: bool = True
    index: list[int] = field(default_factory=list)
    group: list[str] = field(default_factory=list)
    lp_feasible: list[bool] = field(default_factory=list)
    status: list[str] = field(default_factory=list)
    outcome: list[str] = field(default_factory=list)
    time_us: list[float] = field(default_factory=list)
    raw_time_us: dict[str, list[float | None]] = field(default_factory=dict)
    raw_difference: dict[str, list[float | None]] = field(default_factory=dict)
    residual: list[float] = field(default_factory=list)
    bound_violation: list[float] = field(default_factory=list)
    gap: list[float | None] = field(default_factory=list)
    step: list[float | None] = field(default_factory=list)
    max_step: dict[str, float] = field(default_factory=dict)
    total_variation: dict[str, float] = field(default_factory=dict)
    skipped_groups: list[str] = field(default_factory=list)
    skipped_problems: int = 0
    raw_failures: dict[str, int] = field(default_factory=dict)
    raw_errors: dict[str, str | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in self.raw_names:
            self.raw_time_us.setdefault(name, [])
            self.raw_difference.setdefault(name, [])
            self.raw_failures.setdefault(name, 0)
            self.raw_errors.setdefault(name, None)

    def __len__(self) -> int:
        return len(self.index)


def _timed(call: Callable[[], Any]) -> tuple[Any, float]:
    start = time.perf_counter_ns()
    value = call()
    return value, (time.perf_counter_ns() - start) * 1e-3


def _raw_difference(raw_tensions: np.ndarray | None, tensions: np.ndarray) -> float | None:
    """``||T_raw - T_taut||_inf / max(1, ||T_taut||_inf)``: do both sides solve the same problem?"""
    if raw_tensions is None:
        return None
    raw_tensions = np.asarray(raw_tensions, dtype=float)
    if raw_tensions.shape != tensions.shape or not np.all(np.isfinite(raw_tensions)):
        return None
    return float(np.max(np.abs(raw_tensions - tensions)) / max(1.0, float(np.max(np.abs(tensions)))))


@dataclass
class GroupTiming:
    """What :func:`run_group` measured on a group of K problems with R passes and J raw solvers.

    Parameters
    ----------
    results : list of AllocationResult
        The contender's answers of the first pass.
    taut_us : (R, K) array
        Time of each contender call, us.
    raw_us : (R, J, K) array
        Time of each raw call, us; NaN where the call raised.
    raw_answers : list of list
        Per raw solver, its first-pass tensions (or None) per problem.
    raw_failures : list of int
        Per raw solver, the number of problems on which it raised in some pass.
    raw_errors : list of str or None
        Per raw solver, its first exception (type and message), or None.
    """

    results: list[Any]
    taut_us: np.ndarray
    raw_us: np.ndarray
    raw_answers: list[list[np.ndarray | None]]
    raw_failures: list[int]
    raw_errors: list[str | None]


def run_group(items: list[BenchProblem], contender: Contender, raws: list[RawSolver], warm: bool,
              repeats: int) -> GroupTiming:
    """Run ``items`` in order ``repeats`` times, each taut call interleaved with the raw calls.

    Parameters
    ----------
    items : list of BenchProblem
        The problems, in sequence order.
    contender : Contender
        What is timed through taut.
    raws : list of RawSolver
        The raw calls timed beside it.
    warm : bool
        Keep the contender's and raw solvers' state between problems (reset once per pass only).
    repeats : int
        Passes over ``items``.

    Returns
    -------
    GroupTiming
    """
    qps = [item.problem.qp() for item in items]
    count = len(items)
    taut_us = np.empty((repeats, count))
    raw_us = np.empty((repeats, len(raws), count))
    results: list[Any] = []
    raw_answers: list[list[np.ndarray | None]] = [[] for _ in raws]
    raised = np.zeros((len(raws), count), dtype=bool)
    raw_errors: list[str | None] = [None for _ in raws]
    for rep in range(repeats):
        contender.reset()
        for solver in raws:
            solver.reset()
        for k, (item, qp) in enumerate(zip(items, qps)):
            if not warm:
                contender.reset()
                for solver in raws:
                    solver.reset()
            taut_first = (k + rep) % 2 == 0
            if taut_first:
                result, taut_us[rep, k] = _timed(lambda: contender.solve(item.problem))
            for j, solver in enumerate(raws):
                try:
                    answer, raw_us[rep, j, k] = _timed(lambda: solver.solve(qp))
                except Exception as error:  # a raw solver's crash is data, not the end of the run
                    answer, raw_us[rep, j, k] = None, np.nan
                    raised[j, k] = True
                    if raw_errors[j] is None:
                        raw_errors[j] = f"{type(error).__name__}: {error}"
                if rep == 0:
                    raw_answers[j].append(answer)
            if not taut_first:
                result, taut_us[rep, k] = _timed(lambda: contender.solve(item.problem))
            if rep == 0:
                results.append(result)
    return GroupTiming(results, taut_us, raw_us, raw_answers, [int(row.sum()) for row in raised], raw_errors)


def run_set(problem_set: ProblemSet, contender: Contender, raws: list[RawSolver],
            references: dict[int, Reference], repeats: int, mode: str,
            tolerances: Tolerances = Tolerances(), progress: Callable[[int], None] | None = None) -> Run:
    """One back-end on one set in ``mode``, every answer scored by the bench.

    Parameters
    ----------
    problem_set : ProblemSet
        The set (its problems under the objective the contender runs); groups whose problems the
        contender does not take (capabilities: redundancy, objective, finite bounds) are skipped (and
        listed), and so are single problems of a group it does not take (counted).
    contender : Contender
        What is timed through taut.
    raws : list of RawSolver
        The raw calls timed beside it.
    references : dict
        Problem index -> :class:`~taut_bench.reference.Reference` (the exact optimum).
    repeats : int
        Passes per problem (its time is the median over passes).
    mode : {"cold", "warm"}
        ``"cold"``: every group, reset before every problem; ``"warm"``: sequence groups only, in order.
    tolerances : Tolerances
        The bench's acceptance thresholds.
    progress : callable, optional
        Called with the number of problems done after each group.

    Returns
    -------
    Run
    """
    objective = problem_set.problems[0].problem.objective if problem_set.problems else "2-norm"
    run = Run(problem_set.name, contender.name, mode, [solver.name for solver in raws], objective,
              contender.capabilities.optimizer)
    for group in problem_set.groups:
        members = problem_set.group(group)
        is_sequence = group in problem_set.sequence_groups
        if mode == "warm" and not is_sequence:
            continue
        items = [item for item in members if contender.capabilities.takes(item.problem)]
        if not items:
            run.skipped_groups.append(group)
            continue
        run.skipped_problems += len(members) - len(items)
        timing = run_group(items, contender, raws, mode == "warm", repeats)
        results, raw_answers = timing.results, timing.raw_answers
        taut_median = np.median(timing.taut_us, axis=0)
        raw_median = np.median(timing.raw_us, axis=0)
        for j, name in enumerate(run.raw_names):
            run.raw_failures[name] += timing.raw_failures[j]
            run.raw_errors[name] = run.raw_errors[name] or timing.raw_errors[j]
        tensions = np.array([result.tensions for result in results])
        for k, (item, result) in enumerate(zip(items, results)):
            reference = references[item.index]
            verdict = score(item.problem, item.lp_feasible, str(result.status), result.tensions,
                            reference.objective, tolerances)
            run.index.append(item.index)
            run.group.append(group)
            run.lp_feasible.append(item.lp_feasible)
            run.status.append(str(result.status))
            run.outcome.append(verdict.outcome)
            run.time_us.append(float(taut_median[k]))
            run.residual.append(verdict.residual)
            run.bound_violation.append(verdict.bound_violation)
            run.gap.append(verdict.gap)
            run.step.append(float(np.max(np.abs(tensions[k] - tensions[k - 1])))
                            if is_sequence and k > 0 else None)
            for j, name in enumerate(run.raw_names):
                value = raw_median[j, k]
                run.raw_time_us[name].append(None if np.isnan(value) else float(value))
                run.raw_difference[name].append(_raw_difference(raw_answers[j][k], result.tensions))
        if is_sequence:
            run.max_step[group] = largest_step(tensions)
            run.total_variation[group] = total_variation(tensions)
        if progress is not None:
            progress(len(items))
    return run

