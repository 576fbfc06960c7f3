"""Batched allocation: ``allocate_batch`` on 5x6 static-grid problems vs per-call results.

What a workspace analysis or an offline planner pays per problem when it
allocates many at once, and whether the batch gives the per-call answers: the
batch is the crane's static grid
(:func:`taut_bench.sets.static_grid.grid_arrays`) at ``ceil(sqrt(size))^2``
poses cut to ``size``; the agreement check solves a sample of them one by one
with the ``closed-form`` back-end and must agree to :data:`AGREEMENT_RTOL`.
There is no raw call to interleave with, so the time is absolute and follows
the machine's load: the median of the timed calls is reported, the fastest
call beside it.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from taut.allocation import allocate, allocate_batch
from taut.allocation.batch import STATUS_CODES
from taut.errors import RankDeficientError
from taut_bench.profiling import top_functions
from taut_bench.reference import CLOSED_FORM
from taut_bench.sets.static_grid import GridArrays, grid_arrays

#: Largest relative difference allowed between batched and per-call tensions.
AGREEMENT_RTOL = 1e-9


def measure(size: int, repeats: int, seed: int, sample: int = 200) -> dict[str, Any]:
    """Time ``allocate_batch`` on ``size`` problems and check it against per-call results.

    Parameters
    ----------
    size : int
        Problems per batch.
    repeats : int
        Timed batch calls (the median is reported).
    seed : int
        Picks the problems re-solved one by one.
    sample : int
        How many are re-solved.
    """
    side = math.ceil(math.sqrt(size))
    arrays = grid_arrays(side, side)
    keep = slice(0, size)
    W, w, a, b = arrays.W[keep], arrays.w[keep], arrays.a[keep], arrays.b[keep]

    def call() -> Any:
        return allocate_batch(W, w, arrays.t_min, arrays.t_max, term_a=a, term_b=b, rho=arrays.rho)

    call()  # first call outside the timing (imports, caches)
    times = []
    for _ in range(repeats):
        start = time.perf_counter_ns()
        batch_result = call()
        times.append((time.perf_counter_ns() - start) * 1e-3)
    per_problem = float(np.median(times)) / size
    agreement = _agreement(batch_result, arrays, size, sample, seed)
    profile = [{"function": row["function"], "calls": row["calls"],
                "own_us_per_problem": row["own_us_per_solve"] / size,
                "cumulative_us_per_problem": row["cumulative_us_per_solve"] / size}
               for row in top_functions(call, calls=1, top=12)]
    return {"size": size, "shape": list(W.shape[1:]), "repeats": repeats, "median_call_us": float(np.median(times)),
            "us_per_problem": per_problem, "us_per_problem_min": float(np.min(times)) / size,
            **agreement, "cprofile_top": profile}


def _agreement(batch_result: Any, arrays: GridArrays, size: int, sample: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    picks = rng.choice(size, size=min(sample, size), replace=False)
    tensions = np.asarray(batch_result.tensions)
    status = np.array([str(STATUS_CODES[code]) for code in batch_result.status])
    worst, status_mismatch, compared = 0.0, 0, 0
    for k in picks:
        try:
            single = allocate(arrays.problem(int(k)), backend=CLOSED_FORM, fallback="none")
        except RankDeficientError:  # a singular pose: the batch flags it, there is no per-call problem
            continue
        if str(single.status) != status[k]:
            status_mismatch += 1
            continue
        if str(single.status) == "optimal":
            compared += 1
            scale = max(1.0, float(np.max(np.abs(single.tensions))))
            worst = max(worst, float(np.max(np.abs(tensions[k] - single.tensions))) / scale)
    return {"agreement_sample": len(picks), "agreement_compared": compared,
            "agreement_max_relative": worst, "agreement_status_mismatches": status_mismatch,
            "agreement_rtol": AGREEMENT_RTOL, "agreement_met": worst <= AGREEMENT_RTOL and status_mismatch == 0,
            "optimal_fraction": float(np.mean(status == "optimal"))}
