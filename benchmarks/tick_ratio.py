"""A control tick through taut beside each back-end's own raw solver call, interleaved call by call.

The tick is the documented one — ``allocator.solve(AllocationProblem(W, w, t_min, t_max,
terms=[QuadraticTerm(a, b, rho)]))``, a new problem every tick — on the crane's recorded 5x6 ticks
(``tests/data/crane_reduced_ticks.npz``, the optimal ones).  Beside it, the raw calls the registry names
for the back-end (``raw_calls``: e.g. ``qpsolvers.solve_qp`` for ``qpsolvers:daqp``, OSQP's update and
solve for ``osqp``) on the same QP, formed before the timing (a raw caller has its H and f ready).  The
order of the two calls alternates from call to call; the figure is the median over ticks of the median
over passes.

Usage: ``python benchmarks/tick_ratio.py [PASSES] [BACKEND ...]`` from a checkout.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from taut import AllocationProblem, Allocator, QuadraticTerm
from taut.bench.contenders import raw_solvers_for

TICKS = Path(__file__).resolve().parents[1] / "tests" / "data" / "crane_reduced_ticks.npz"
RHO = 100.0  # the crane-reduced scenario's weight of the psi_b term, 1/m^2
T_MIN = 50.0  # N


def main(passes: int, backends: list[str]) -> None:
    """Print, per back-end, the median per-tick time through taut and through each raw call, and their ratio."""
    data = np.load(TICKS)
    optimal = np.flatnonzero(data["status_daqp"] == "optimal")
    W, w, a, b = (data[key][optimal] for key in ("W", "w", "term_a", "term_b"))

    def problem(k: int) -> AllocationProblem:
        return AllocationProblem(W=W[k], w=w[k], t_min=T_MIN, t_max=np.inf,
                                 terms=[QuadraticTerm(a[k], float(b[k]), RHO)])

    qps = [problem(k).qp() for k in range(len(optimal))]
    for name in backends:
        allocator = Allocator(name, fallback="none")
        for raw in raw_solvers_for(name):
            for k, qp in enumerate(qps):  # warm both sides (imports, workspaces, caches)
                allocator.solve(problem(k))
                raw.solve(qp)
            through_taut = np.empty((passes, len(qps)))
            direct = np.empty((passes, len(qps)))
            clock = time.perf_counter
            for p in range(passes):
                for k, qp in enumerate(qps):
                    if (p + k) % 2:
                        start = clock()
                        allocator.solve(problem(k))
                        middle = clock()
                        raw.solve(qp)
                        end = clock()
                        through_taut[p, k], direct[p, k] = middle - start, end - middle
                    else:
                        start = clock()
                        raw.solve(qp)
                        middle = clock()
                        allocator.solve(problem(k))
                        end = clock()
                        direct[p, k], through_taut[p, k] = middle - start, end - middle
            taut_us = float(np.median(np.median(through_taut, axis=0))) * 1e6
            raw_us = float(np.median(np.median(direct, axis=0))) * 1e6
            print(f"{name:16s} per tick {taut_us:7.2f} us   {raw.name:28s} {raw_us:7.2f} us   "
                  f"ratio {taut_us / raw_us:5.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30,
         sys.argv[2:] or ["closed-form", "daqp", "qpsolvers:daqp", "osqp", "clarabel"])
