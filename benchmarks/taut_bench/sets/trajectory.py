"""``crane-trajectory`` and ``paper-trajectory``: 5x6 problems recorded from closed-loop runs.

The closed loop of :func:`taut.sim.closed_loop.run_closed_loop` (reduced
controller, psi_b dropped, eqs. 30-35) logs at every tick the allocation problem
it solved: ``alloc_W`` (5x6), ``alloc_w``, the psi_b term ``alloc_term_a``,
``alloc_term_b`` and ``rho``, ``t_min``, ``t_max``.  The set replays ``ticks``
consecutive ticks after ``skip`` seconds, with the term, as a sequence (warm
starts and continuity matter).  The run uses the scenario's own back-end; the
problems do not depend on it beyond rounding because every exact back-end
returns the same tensions.  Ticks the loop flagged ``singular`` (rank-deficient
W, no allocation problem) are left out.  A suite may give the cables a finite
rating ``t_max`` (the scenarios have none): the problems are then replayed
with it, so that the methods built on the middle of the bounds apply.
"""

from __future__ import annotations

import numpy as np

from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut_bench.problems import BenchProblem, ProblemSet, bench_problem

#: Problem-set name -> packaged closed-loop scenario.
SCENARIOS = {"crane-trajectory": "crane-reduced", "paper-trajectory": "paper-reduced"}


def record(scenario: str, ticks: int, skip: float, rating: float | None = None
           ) -> tuple[list[AllocationProblem], dict]:
    """Run the closed loop of ``scenario`` and return its allocation problems from ``skip`` s on.

    Parameters
    ----------
    scenario : str
        A packaged scenario.
    ticks : int
        Ticks to record.
    skip : float
        Simulated time before the recording starts, s.
    rating : float, optional
        A finite ``t_max`` (N) for the replayed problems instead of the scenario's.
    """
    from taut.config import load_config
    from taut.sim.closed_loop import run_closed_loop

    config = load_config(scenario)
    rate = config.simulation.control_rate
    duration = skip + ticks / rate
    config = load_config(scenario, overrides={"simulation.duration": duration})
    result = run_closed_loop(config)
    log = result.log
    meta = log.metadata
    rho, t_min, t_max = float(meta["rho"]), float(meta["t_min"]), float(meta["t_max"])
    if rating is not None:
        t_max = float(rating)
    start = round(skip * rate)
    status = log["status"].astype(str)
    problems = []
    for k in range(start, len(log)):
        if status[k] == "singular":
            continue
        a, b = log["alloc_term_a"][k], float(log["alloc_term_b"][k])
        terms = (QuadraticTerm(a, b, rho),) if rho > 0.0 and np.any(a != 0.0) else ()
        problems.append(AllocationProblem(W=log["alloc_W"][k], w=log["alloc_w"][k], t_min=t_min, t_max=t_max,
                                          terms=terms))
    info = {"scenario": scenario, "control_rate": rate, "rho": rho, "t_min": t_min, "t_max": t_max,
            "completed": result.completed, "ticks_logged": len(log), "start_tick": start,
            "tracking_rms": result.summary.get("tracking_rms")}
    return problems, info


def build(name: str, ticks: int, skip: float, seed: int, rating: float | None = None) -> ProblemSet:
    """The recorded trajectory set ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`SCENARIOS`.
    ticks : int
        Consecutive control ticks to record.
    skip : float
        Simulated time before the recording starts, s.
    seed : int
        The suite's seed (recorded; the closed loop is deterministic).
    rating : float, optional
        A finite ``t_max`` (N) replacing the scenario's.
    """
    scenario = SCENARIOS[name]
    description = (f"{ticks} consecutive 5x6 allocation problems (psi_b term) of the {scenario!r} closed loop "
                   f"from t = {skip} s")
    problems, info = record(scenario, ticks, skip, rating)
    items: list[BenchProblem] = [bench_problem(problem, "trajectory", k, tick=info["start_tick"] + k)
                                 for k, problem in enumerate(problems)]
    note = "" if info["completed"] else "the closed loop stopped early; fewer ticks than asked"
    bounds = f"t_min = {info['t_min']} N" + (f", t_max = {info['t_max']} N (a rating; the scenario has none)"
                                             if rating is not None else "")
    return ProblemSet(name, description + f" (rho = {info['rho']}, {bounds})", tuple(items),
                      seed, sequence_groups=("trajectory",), note=note)
