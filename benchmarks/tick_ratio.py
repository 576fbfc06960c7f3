"""A control tick through taut beside each back-end's own raw solver calls, interleaved call by call.

``taut bench`` times every exact back-end's tick beside ``daqp.solve``; this script times it beside the raw
calls the bench names for that back-end (``taut_bench.raw.raw_solvers_for``: e.g. ``qpsolvers.solve_qp`` for
``qpsolvers:daqp``, OSQP's update and solve for ``osqp``).  It is the bench's machinery — the
``crane-trajectory`` set (the crane's 5x6 closed loop from t = 0.5 s, with the psi_b term), the per-tick
contender that builds ``AllocationProblem(W, w, t_min, t_max, terms=[QuadraticTerm(a, b, rho)])`` from the
arrays every call, and ``run_group``'s interleaving, warm as in a control loop — with other raw calls.
The figure is the median over ticks of the median over passes.

Usage: ``python benchmarks/tick_ratio.py [PASSES] [BACKEND ...]``.
"""

from __future__ import annotations

import sys

import numpy as np

from taut_bench.contenders import make_contender
from taut_bench.raw import raw_solvers_for
from taut_bench.runner import run_group
from taut_bench.sets.trajectory import build

TICKS = 150  # as the quick suite's fast path


def main(passes: int, backends: list[str]) -> None:
    """Print, per back-end and raw call, the median per-tick time through taut and raw, and their ratio."""
    items = list(build("crane-trajectory", TICKS, 0.5, 0).problems)
    for name in backends:
        contender, why = make_contender(name, per_tick=True)
        if contender is None:
            print(f"{name:16s} not measured: {why}")
            continue
        raws = raw_solvers_for(name)
        timing = run_group(items, contender, raws, True, passes)
        taut_us = float(np.median(np.median(timing.taut_us, axis=0)))
        for j, raw in enumerate(raws):
            raw_us = float(np.nanmedian(np.nanmedian(timing.raw_us[:, j, :], axis=0)))
            print(f"{name:16s} per tick {taut_us:7.2f} us   {raw.name:28s} {raw_us:7.2f} us   "
                  f"ratio {taut_us / raw_us:5.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30,
         sys.argv[2:] or ["closed-form", "daqp", "qpsolvers:daqp", "osqp", "clarabel"])
