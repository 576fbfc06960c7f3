"""The fast path: which back-end to use in a control loop, and where the time of one tick goes.

On a warm sequence of recorded control ticks (the ``crane-trajectory`` set,
5x6, r = 1), every back-end of the run that is made for a control loop runs
through ``Allocator.solve``, interleaved call by call with a solver called
directly (as in :mod:`taut_bench.runner`).  Which back-ends, and against
what, follows their registry capabilities, not their names:

* ``exact`` back-ends (closed forms, active-set solvers) against the raw DAQP
  call ``daqp.solve``: the fastest exact solver a hand-written controller
  would call, so their times compare on one yardstick;
* ``persistent`` back-ends (a workspace kept between ticks) against their own
  raw call (the first of :func:`taut_bench.raw.raw_solvers_for`: the same
  workspace updated in place, or cvxpy's own re-solve): taut's overhead on the
  same solver.

Every answer is re-checked by the bench (:func:`taut_bench.metrics.score`
against the exact reference).  The fastest exact back-end runs once more with
``Allocator(..., null_space_info=False)``.  :func:`budget` splits one tick of
a back-end into its parts, each timed through public calls only.  Times are
absolute us on this machine; the ratios are what transfers to other machines.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

from taut.allocation.allocator_settings import DEFAULT_BACKEND
from taut.allocation.registry import capabilities
from taut_bench import raw
from taut_bench.contenders import make_contender
from taut_bench.metrics import Tolerances, score
from taut_bench.problems import BenchProblem, ProblemSet
from taut_bench.profiling import top_functions
from taut_bench.reference import Reference
from taut_bench.runner import GroupTiming, run_group

#: The problem set the fast path replays (warm).
SET = "crane-trajectory"


def _entry(backend: str, raw_name: str, timing: GroupTiming, items: list[BenchProblem],
           references: dict[int, Reference], tolerances: Tolerances) -> dict[str, Any]:
    """Medians, p99s and the ratio of one back-end against one raw call; answers re-checked by the bench."""
    taut_median = np.median(timing.taut_us, axis=0)
    raw_median = np.median(timing.raw_us[:, 0, :], axis=0)
    timed = np.isfinite(raw_median)  # a problem on which the raw call raised has no raw time
    outcomes = [score(item.problem, item.lp_feasible, str(result.status), result.tensions,
                      references[item.index].objective, tolerances).outcome
                for item, result in zip(items, timing.results)]
    entry: dict[str, Any] = {
        "backend": backend, "raw": raw_name,
        "taut_median_us": float(np.median(taut_median)), "taut_p99_us": float(np.percentile(taut_median, 99)),
        "raw_median_us": None, "raw_p99_us": None, "ratio": None, "per_problem_ratio_median": None,
        "optimal": outcomes.count("optimal"), "problems": len(items),
        "raw_failures": timing.raw_failures[0], "raw_error": timing.raw_errors[0],
    }
    if timed.any():
        entry.update({
            "raw_median_us": float(np.median(raw_median[timed])),
            "raw_p99_us": float(np.percentile(raw_median[timed], 99)),
            "ratio": float(np.median(taut_median[timed]) / np.median(raw_median[timed])),
            "per_problem_ratio_median": float(np.median(taut_median[timed] / raw_median[timed])),
        })
    return entry


def _against(backend: str, solver: raw.RawSolver, items: list[BenchProblem], repeats: int,
             references: dict[int, Reference], tolerances: Tolerances, out: dict[str, Any],
             log: Callable[[str], None], per_tick: bool = False, **settings: Any) -> dict[str, Any] | None:
    """Warm ``backend`` through taut interleaved with ``solver``; None (noted in ``out``) if it cannot be built.

    With ``per_tick`` every call rebuilds its problem from the arrays first
    (:class:`~taut_bench.contenders.TickContender`): a control tick as a
    controller writes it.
    """
    contender, why = make_contender(backend, per_tick=per_tick, **settings)
    if contender is None:
        out["unavailable"][backend] = why
        return None
    log(f"fast path: {backend}{' per tick from arrays' if per_tick else ''} vs raw {solver.name}")
    timing = run_group(items, contender, [solver], True, repeats)
    return _entry(backend, solver.name, timing, items, references, tolerances)


def measure(problem_set: ProblemSet, available: list[str], references: dict[int, Reference], repeats: int,
            with_profile: bool = True, tolerances: Tolerances = Tolerances(),
            log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """The fast-path figures on ``problem_set`` (a sequence) for the back-ends in ``available``.

    Parameters
    ----------
    problem_set : ProblemSet
        A sequence of control ticks of one redundancy (``crane-trajectory``).
    available : list of str
        The back-ends of the run; those that are exact or persistent and
        solve the set's redundancy are measured.
    references : dict
        Problem index -> exact reference of the set (for the bench's re-check).
    repeats : int
        Passes over the sequence.
    with_profile : bool
        Also :func:`budget` the fastest exact back-end, the default back-end
        (:data:`~taut.allocation.allocator.DEFAULT_BACKEND`) and the fastest
        persistent one.
    tolerances : Tolerances
        The bench's thresholds.
    log : callable
        Told what is measured.
    """
    items = list(problem_set.problems)
    out: dict[str, Any] = {"set": problem_set.name, "problems": len(items), "repeats": repeats,
                           "exact": [], "persistent": [], "per_tick": [], "unavailable": {}}
    comparators: dict[str, Callable[[], raw.RawSolver]] = {}
    for backend in available:
        found = capabilities(backend)
        if not all(found.takes(item.problem) for item in items):
            continue
        if found.persistent and raw.raw_solvers_for(backend):
            comparators[backend] = partial(_own_raw_call, backend)
            group = "persistent"
        elif found.exact:
            comparators[backend] = raw.DaqpRaw
            group = "exact"
        else:
            continue
        entry = _against(backend, comparators[backend](), items, repeats, references, tolerances, out, log)
        if entry is not None:
            out[group].append(entry)
            ticked = _against(backend, comparators[backend](), items, repeats, references, tolerances, out, log,
                              per_tick=True)
            if ticked is not None:
                out["per_tick"].append(ticked)
    fastest: dict[str, str | None] = {group: min(out[group], key=lambda entry: entry["taut_median_us"])["backend"]
                                      if out[group] else None for group in ("exact", "persistent")}
    if fastest["exact"] is not None:
        out["fastest_exact"] = fastest["exact"]
        # What a caller who does not log the m interval (Fig. 8) can switch off.
        lean = _against(fastest["exact"], raw.DaqpRaw(), items, repeats, references, tolerances, out, log,
                        null_space_info=False)
        if lean is not None:
            out["lean"] = {**lean, "settings": {"null_space_info": False}}
    if with_profile:
        measured = {entry["backend"] for entry in out["exact"] + out["persistent"]}
        profiled = [name for name in (fastest["exact"], DEFAULT_BACKEND, fastest["persistent"])
                    if name is not None and name in measured]
        out["profiles"] = [budget(items, name, repeats, comparators[name](), log) for name in dict.fromkeys(profiled)]
    return out


def _own_raw_call(backend: str) -> raw.RawSolver:
    """The first of ``backend``'s raw calls (its own solver, driven directly)."""
    return raw.raw_solvers_for(backend)[0]


def _median_us(call: Callable[[], Any], count: int) -> float:
    samples = np.empty(count)
    for k in range(count):
        start = time.perf_counter_ns()
        call()
        samples[k] = (time.perf_counter_ns() - start) * 1e-3
    return float(np.median(samples))


def _paired_median_us(first: Callable[[], Any], second: Callable[[], Any], count: int) -> tuple[float, float]:
    """Median us of two calls timed alternately (the order flips each round), so that load hits both alike."""
    samples = np.empty((2, count))
    calls = (first, second)
    for k in range(count):
        for j in ((0, 1) if k % 2 == 0 else (1, 0)):
            start = time.perf_counter_ns()
            calls[j]()
            samples[j, k] = (time.perf_counter_ns() - start) * 1e-3
    return float(np.median(samples[0])), float(np.median(samples[1]))


#: The parts of one tick in :func:`budget`, in the order of a tick (public names).
BUDGET_PARTS = (
    "AllocationProblem(...) (the caller builds it, outside solve)",
    "problem.qp() (QP assembly)",
    "allocator.backend.solve(qp) (adapter and solver)",
    "the solver called directly (raw call)",
    "check_tensions(...) (verification)",
    "null-space info (solve minus solve with null_space_info=False)",
    "rest (result, objective, warm start)",
    "Allocator.solve",
    "Allocator.solve with null_space_info=False",
)


def budget(items: list[BenchProblem], backend: str, repeats: int, raw_solver: raw.RawSolver,
           log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """Where one ``Allocator.solve`` tick of ``backend`` spends its time (median us per call of each part).

    Every part is a public call, timed directly on every problem:
    constructing the ``AllocationProblem`` (validation incl. the rank check; a
    controller pays it every tick, outside ``Allocator.solve``),
    ``problem.qp()``, ``allocator.backend.solve(qp)`` and ``raw_solver`` on
    the same QP, the verification ``taut.allocation.verify.check_tensions``,
    and ``Allocator.solve`` with and without ``null_space_info`` (timed
    alternately): their difference is the r = 1 null-space info (m interval
    and m of eq. 34; "–" when the back-end reports them itself), and ``rest``
    is ``Allocator.solve`` without it minus the parts inside it.  A cProfile
    of the same calls gives the top functions by own time.

    Parameters
    ----------
    items : list of BenchProblem
        The sequence.
    backend : str
        An available back-end name.
    repeats : int
        Calls per part and problem (at least 3).
    raw_solver : RawSolver
        The solver called directly beside it.
    log : callable
        Told what is measured.
    """
    from taut.allocation import AllocationProblem
    from taut.allocation.allocator import Allocator
    from taut.allocation.verify import check_tensions

    log(f"fast path: time budget of {backend}")
    allocator = Allocator(backend, fallback="none")
    lean = Allocator(backend, fallback="none", null_space_info=False)
    construct, assemble, backend_part, raw_part, verify, nullspace, rest, full, without = BUDGET_PARTS
    parts: dict[str, list[float]] = {name: [] for name in BUDGET_PARTS}
    count = max(3, repeats)
    for item in items:
        problem = item.problem
        qp = problem.qp()
        answer = allocator.backend.solve(qp)
        tensions = answer.tensions if answer.tensions is not None else np.clip(np.zeros(problem.n), qp.t_lo, qp.t_hi)
        parts[construct].append(_median_us(
            lambda: AllocationProblem(W=problem.W, w=problem.w, t_min=problem.t_min, t_max=problem.t_max,
                                      terms=problem.terms), count))
        parts[assemble].append(_median_us(lambda: problem.qp(), count))
        parts[backend_part].append(_median_us(lambda: allocator.backend.solve(qp), count))
        try:
            parts[raw_part].append(_median_us(lambda: raw_solver.solve(qp), count))
        except Exception:  # a raw call that raises has no time (the fast-path entry says why)
            pass
        parts[verify].append(_median_us(
            lambda: check_tensions(qp.W, qp.w, qp.t_lo, qp.t_hi, tensions, problem.scale,
                                   allocator.rtol_residual, allocator.rtol_bound), count))
        with_info, without_info = _paired_median_us(lambda: allocator.solve(problem), lambda: lean.solve(problem),
                                                    count)
        parts[full].append(with_info)
        parts[without].append(without_info)
        if problem.redundancy == 1 and not {"m", "m_interval"} <= set(answer.info):
            parts[nullspace].append(with_info - without_info)
    medians: dict[str, float | None] = {name: (float(np.median(values)) if values else None)
                                        for name, values in parts.items() if name != rest}
    inside = sum(medians[name] or 0.0 for name in (assemble, backend_part, verify))
    medians[rest] = (medians[without] or 0.0) - inside
    problems = iter([item.problem for item in items])
    allocator.reset()
    return {"backend": backend, "raw": raw_solver.name,
            "median_us": {name: medians[name] for name in BUDGET_PARTS},
            "cprofile_top": top_functions(lambda: allocator.solve(next(problems)), calls=len(items))}
