"""Where the time of one closed-loop tick goes: each stage of ``run_closed_loop`` timed call by call.

The run is the ordinary one (:func:`taut.sim.closed_loop.run_closed_loop` on a packaged scenario); each stage
of its tick (:mod:`taut.sim.ticks`) is wrapped in a timer: the state check, the reference, the controller's
request, the allocation (``Allocator.solve_arrays``, with the LP and the fallback of infeasible ticks), the log
(the row's copy, and a chunk's conversion to the log's fields when the block is full), and the plant's period;
with the built-in planar plant and the paper's controller, "between" is the one compiled call that does the row's
copy, the period and the next tick's check, reference and request (``taut.sim.between``), and the stages timed
one by one are then only those of the first tick and of the ticks it leaves to them.
"other" is the loop's own work (the row's time and state, the stop check, the loop itself).  A short run goes
first, so no figure holds an import or a compile.

Printed as one JSON line: per stage the median µs per call and the mean µs per tick (the mean holds the
transient's infeasible ticks, each confirmed by an LP, and the descheduling of a loaded machine), the wall and
CPU time per tick, the real-time factor and the load average.  Compare two checkouts by running this script
with ``PYTHONPATH=<checkout>/src``, alternating the two from round to round (docs/performance.md, "Closed
loop"); it times the stages of this checkout's loop.

Usage: ``python benchmarks/loop_budget.py [SCENARIO] [DURATION_S]`` (default ``crane-reduced 5``).
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import taut.sim.closed_loop as closed_loop
from taut.config import load_config
from taut.machine import load_average
from taut.sim.scenario import build_scenario
from taut.sim.ticks import TickLog


def timed(times: dict[str, list[float]], label: str, function: Callable[..., Any]) -> Callable[..., Any]:
    """``function`` with each call's duration (s) appended to ``times[label]``."""
    bucket = times.setdefault(label, [])

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        result = function(*args, **kwargs)
        bucket.append(time.perf_counter() - start)
        return result

    return wrapper


def main(name: str, duration: float) -> dict[str, Any]:
    """The budget of one run of scenario ``name`` lasting ``duration`` simulated seconds."""
    closed_loop.run_closed_loop(build_scenario(load_config(name, {"simulation.duration": 0.05})))
    scenario = build_scenario(load_config(name, {"simulation.duration": duration}))
    times: dict[str, list[float]] = {}
    plant_kind = type(scenario.plant)
    original = (plant_kind.advance, plant_kind.compiled_period, closed_loop._StateCheck.__call__,
                closed_loop._request_stage, closed_loop._References.__call__, closed_loop._Allocation.__call__,
                TickLog.commit, closed_loop._between)
    # the plant's period as the loop calls it: its compiled period bound to the row, or advance()
    plant_kind.advance = timed(times, "plant", plant_kind.advance)  # type: ignore[method-assign]
    bind = plant_kind.compiled_period

    def compiled_period(self: Any, *args: Any) -> Any:
        step = bind(self, *args)
        return None if step is None else timed(times, "plant", step)

    plant_kind.compiled_period = compiled_period  # type: ignore[method-assign]
    fused = closed_loop._between

    def between(*args: Any) -> Any:
        call = fused(*args)
        return None if call is None else timed(times, "between", call)

    closed_loop._between = between  # type: ignore[assignment]
    closed_loop._StateCheck.__call__ = timed(times, "check_state", closed_loop._StateCheck.__call__)  # type: ignore
    stage = closed_loop._request_stage
    closed_loop._request_stage = lambda *args: timed(times, "controller", stage(*args))  # type: ignore[assignment]
    closed_loop._References.__call__ = timed(times, "reference", closed_loop._References.__call__)  # type: ignore
    closed_loop._Allocation.__call__ = timed(times, "allocation", closed_loop._Allocation.__call__)  # type: ignore
    TickLog.commit = timed(times, "log", TickLog.commit)  # type: ignore[method-assign]
    try:
        wall, cpu = time.perf_counter(), time.process_time()
        result = closed_loop.run_closed_loop(scenario)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    finally:
        (plant_kind.advance, plant_kind.compiled_period, closed_loop._StateCheck.__call__,  # type: ignore
         closed_loop._request_stage, closed_loop._References.__call__, closed_loop._Allocation.__call__,
         TickLog.commit, closed_loop._between) = original
    ticks = result.summary["n_ticks"]
    out: dict[str, Any] = {"scenario": name, "ticks": ticks, "tick_wall_us": wall / ticks * 1e6,
                           "tick_cpu_us": cpu / ticks * 1e6, "realtime_factor": duration / wall,
                           "load_average": load_average()}
    for label, values in times.items():
        if not values:          # a stage the compiled call between allocations took over
            continue
        micro = np.array(values) * 1e6
        out[label] = {"median_us": float(np.median(micro)), "mean_us_per_tick": float(micro.sum() / ticks)}
    out["other_us_per_tick"] = out["tick_wall_us"] - sum(out[label]["mean_us_per_tick"] for label in times
                                                         if label in out)
    return out


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1] if len(sys.argv) > 1 else "crane-reduced",
                          float(sys.argv[2]) if len(sys.argv) > 2 else 5.0)))
