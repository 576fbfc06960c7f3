"""taut: optimisation-based tension allocation for cable-driven robots.

The tasks of a session, from the top level::

    import taut
    robot = taut.load_robot("cogiro")                       # or taut.from_caspr(bodies_xml, cables_xml)
    pose = taut.Pose.from_euler_xyz(0.5, -0.2, 2.0, 0.05, 0.0, 0.1)
    problem = taut.problem_at(robot, pose, payload=20.0)    # W T = w, t_min <= T <= t_max
    result = taut.Allocator("daqp").solve(problem)          # or taut.allocate(problem, "daqp")
    taut.wrench_feasible(robot, pose).margin                # certified capacity margin, N
    run = taut.run_closed_loop(taut.load_config("cogiro-pick"), "runs/cogiro-pick")   # a closed-loop run

Every public name is imported on first use (PEP 562, :mod:`taut.lazy`), so
``import taut`` and the command line start without loading numpy, scipy or any
solver.  The errors live in :mod:`taut.errors`; ``TautError``, the base of them
all, is listed here, and every other error class is importable from ``taut`` as
well (``from taut import ConfigError``) without cluttering ``dir(taut)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from taut import errors
from taut.lazy import lazy_exports

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_LAZY = {
    "load_robot": "taut.robots.loader",
    "from_caspr": "taut.robots.caspr",
    "Pose": "taut.robots.pose",
    "problem_at": "taut.tasks",
    "statics_at": "taut.tasks",
    "wrench_feasible": "taut.workspace.feasibility",
    "run_closed_loop": "taut.sim.closed_loop",
    "load_config": "taut.config",
    "AllocationProblem": "taut.allocation.problem",
    "QuadraticTerm": "taut.allocation.problem",
    "AllocationResult": "taut.allocation.result",
    "Status": "taut.allocation.result",
    "Allocator": "taut.allocation.allocator",
    "allocate": "taut.allocation.allocator",
    "allocate_batch": "taut.allocation.batch",
    "available_backends": "taut.allocation.registry",
    "null_space_interval": "taut.allocation.nullspace",
    "Backend": "taut.allocation.backends.base",
    "TautError": "taut.errors",
}
# The error classes resolve from the top level too, but dir(taut) lists only TautError and taut.errors.
_LAZY.update({name: "taut.errors" for name in errors.__all__ if name != "TautError"})

if TYPE_CHECKING:
    from taut.allocation.allocator import Allocator, allocate
    from taut.allocation.backends.base import Backend
    from taut.allocation.batch import allocate_batch
    from taut.allocation.nullspace import null_space_interval
    from taut.allocation.problem import AllocationProblem, QuadraticTerm
    from taut.allocation.registry import available_backends
    from taut.allocation.result import AllocationResult, Status
    from taut.config import load_config
    from taut.errors import TautError
    from taut.robots.caspr import from_caspr
    from taut.robots.loader import load_robot
    from taut.robots.pose import Pose
    from taut.sim.closed_loop import run_closed_loop
    from taut.tasks import problem_at, statics_at
    from taut.workspace.feasibility import wrench_feasible

__getattr__, _dir = lazy_exports(__name__, _LAZY, globals())


def __dir__() -> list[str]:
    return sorted({*_dir(), "__version__", "errors"})


__all__ = [
    "AllocationProblem",
    "AllocationResult",
    "Allocator",
    "Backend",
    "Pose",
    "QuadraticTerm",
    "Status",
    "TautError",
    "allocate",
    "allocate_batch",
    "available_backends",
    "from_caspr",
    "load_config",
    "load_robot",
    "null_space_interval",
    "problem_at",
    "run_closed_loop",
    "statics_at",
    "wrench_feasible",
]
