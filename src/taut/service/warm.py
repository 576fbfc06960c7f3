"""Warming a process of ``taut serve`` up before its first request, on no request's deadline.

A fresh process pays, at its first request, for what it has not loaded yet:
``scipy.optimize`` (the allocator's infeasibility LP and least squares), the
compiled kernels (loaded from numba's cache), a solver package's first call
(up to 0.9 s for the first ``daqp`` session of a process, measured).  Within a
50 ms deadline that would cost the first session its life.  So the server
warms the back-ends it serves in its own thread at start (:func:`warm_up`), and
importing this module warms the allocator's common path once in the fork
server of the worker processes; each worker runs :func:`warm_up` again before it
says it is ready, because a forked process still pays, on first use, for every
page of the fork server's memory it writes to (Python's reference counts write
to every object touched): the first infeasible tick of a fresh worker took
38-43 ms without that, 15-18 ms with it.
"""

from __future__ import annotations

import atexit
import gc
from collections.abc import Callable, Iterable

import numpy as np

from taut.allocation.allocator import Allocator
from taut.allocation.problem import AllocationProblem

_W = np.array([[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]])


def warm_up(backends: Iterable[str] = ("closed-form:pott",), give_up: Callable[[], bool] = lambda: False) -> None:
    """Build each back-end and solve a feasible and an infeasible planar problem with it (r = 1 or 2), through
    both doors a session uses: ``Allocator.solve`` and ``Allocator.solve_arrays`` with one quadratic term (a
    kernel's first call with a kind of argument loads it).

    Parameters
    ----------
    backends : iterable of str
        Back-end names taking the 2-norm objective (default: Pott's closed form, which needs only numpy
        and takes the allocator's whole path, the LP and the least squares of an infeasible tick included).
    give_up : callable
        Asked before each back-end: True stops the warm-up (the server is stopping).
    """
    for name in backends:
        if give_up():
            return
        for t_max in (2000.0, 100.0):       # feasible, then infeasible
            allocator = Allocator(name)
            W = _W[:, :3] if allocator.capabilities.max_redundancy == 1 else _W
            allocator.solve(AllocationProblem(W=W, w=[10.0, 981.0], t_min=10.0, t_max=t_max))
            allocator.solve_arrays(W.copy(), np.array([10.0, 981.0]), 10.0, t_max, W[0].copy(), 1.0, 0.01)


warm_up()
# What the fork server holds lives as long as its workers: collections in a worker need not scan (and so
# write to, and copy) the pages of those objects.  At a normal exit they are handed back to the collector,
# so that the interpreter frees them as it would have (nanobind's modules count what is left as leaks).
gc.collect()
gc.freeze()
atexit.register(gc.unfreeze)
