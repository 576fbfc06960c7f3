"""Closed loop per back-end on the crane (reduced controller), via control's ``run_closed_loop``.

Per back-end: tracking RMS of each controlled coordinate, psi_b range, share of
ticks with a feasible (optimal) allocation, the allocation's share of the
loop's wall time (the sum of the log's ``allocation_time``: the whole
allocation stage of each tick, verification and fallback included), the
solver's share (the sum of the log's ``solve_time``, the back-end call alone)
and the real-time factor (simulated s per wall s).  Short runs (the suite's
``closed_loop.duration``) on a shared machine: the real-time factor is
indicative.  The back-ends are the suite's ``closed_loop.backends`` that the
run chose; the others are listed under ``left_out`` with the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from taut_bench.suite import ClosedLoop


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
            result = run_closed_loop(build_scenario(config))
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
            "allocation_share": float(np.sum(log_data["allocation_time"]) / wall) if wall else None,
            "solver_share": float(np.sum(solve) / wall) if wall else None,
            "allocation_median_us": float(np.median(solve) * 1e6),
            "realtime_factor": summary.get("realtime_factor"),
        })
    return {"scenario": settings.scenario, "duration_s": settings.duration, "runs": runs, "left_out": left_out}
