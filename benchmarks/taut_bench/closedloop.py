"""Closed loop per back-end on the crane (reduced controller), via control's ``run_closed_loop``.

Per back-end: tracking RMS of each controlled coordinate, psi_b range, share of
ticks with a feasible (optimal) allocation, the allocation's share of the
loop's wall time (``Allocator.solve`` timed around each call, verification
included), the solver's share (sum of ``AllocationResult.solve_time``, the
back-end call alone) and the real-time factor (simulated s per wall s).
Short runs (the suite's ``closed_loop.duration``) on a shared machine: the
real-time factor is indicative.  The allocator is wrapped by
:class:`TimedAllocator` through ``dataclasses.replace`` on control's
``Scenario``; nothing of control's code is changed.  The back-ends are the
suite's ``closed_loop.backends`` that the run chose; the others are listed
under ``left_out`` with the reason.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from taut_bench.suite import ClosedLoop

if TYPE_CHECKING:
    from taut.allocation.allocator import Allocator


class TimedAllocator:
    """Wraps the scenario's allocator and adds up the wall time of its ``solve`` calls (verification included).

    Parameters
    ----------
    allocator : Allocator
        The scenario's allocator.
    """

    def __init__(self, allocator: Any) -> None:
        self._allocator = allocator
        self.total_s = 0.0

    def solve(self, problem: Any) -> Any:
        """``allocator.solve(problem)``, timed.

        Parameters
        ----------
        problem : AllocationProblem
            The tick's problem.
        """
        start = time.perf_counter()
        try:
            return self._allocator.solve(problem)
        finally:
            self.total_s += time.perf_counter() - start

    def reset(self) -> None:
        """``allocator.reset()``."""
        self._allocator.reset()


def measure(settings: ClosedLoop, chosen: list[str], skipped: dict[str, str] | None = None,
            log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """One short closed-loop run per back-end of ``settings.backends`` that is in ``chosen``.

    Parameters
    ----------
    settings : ClosedLoop
        The suite's ``[closed_loop]`` table.
    chosen : list of str
        The back-ends of this run (available here).
    skipped : dict, optional
        Back-ends the run left out, with the reason (given again for those of the closed loop).
    log : callable
        Told which back-end runs.
    """
    from taut.config import load_config
    from taut.sim.closed_loop import build_scenario, run_closed_loop

    backends = [name for name in settings.backends if name in chosen]
    left_out = {name: (skipped or {}).get(name, "not among the back-ends of this run")
                for name in settings.backends if name not in chosen}
    runs: list[dict[str, Any]] = []
    for backend in backends:
        log(f"closed loop: {backend}")
        try:
            config = load_config(settings.scenario, overrides={"simulation.duration": settings.duration,
                                                                "allocation.backend": backend})
            scenario = build_scenario(config)
            timer = TimedAllocator(scenario.allocator)
            # the loop calls only solve and reset, which TimedAllocator passes on
            result = run_closed_loop(dataclasses.replace(scenario, allocator=cast("Allocator", timer)))
        except Exception as error:
            runs.append({"backend": backend, "error": f"{type(error).__name__}: {error}"})
            continue
        summary, log_data = result.summary, result.log
        status = log_data["status"].astype(str)
        solve = log_data["solve_time"]
        wall = summary.get("wall_time_s") or float("nan")
        runs.append({
            "backend": backend, "completed": result.completed, "stop_reason": result.message,
            "ticks": len(log_data), "tracking_rms": summary.get("tracking_rms"),
            "psi_b_range_deg": summary.get("psi_b_range_deg"),
            "fraction_feasible": float(np.mean(np.isin(status, ("optimal", "feasible")))),
            "allocation_share": timer.total_s / wall if wall else None,
            "solver_share": float(np.sum(solve) / wall) if wall else None,
            "allocation_median_us": float(np.median(solve) * 1e6),
            "realtime_factor": summary.get("realtime_factor"),
        })
    return {"scenario": settings.scenario, "duration_s": settings.duration, "runs": runs, "left_out": left_out}
