"""taut: optimisation-based tension allocation for cable-driven robots.

The tasks of a session, from the top level::

    import taut
    robot = taut.load_robot("cogiro")                       # or taut.from_caspr(bodies_xml, cables_xml)
    pose = taut.Pose.from_euler_xyz(0.5, -0.2, 2.0, 0.05, 0.0, 0.1)
    problem = taut.problem_at(robot, pose, payload=20.0)    # W T = w, t_min <= T <= t_max
    result = taut.Allocator("daqp").solve(problem)          # or taut.allocate(problem, "daqp")
    taut.wrench_feasible(robot, pose).margin                # certified capacity margin, N
    run = taut.run_closed_loop(taut.load_config("cogiro-pick"), "runs/cogiro-pick")   # a closed-loop run

Every public name is imported on first use (PEP 562, with scientific-python's ``lazy_loader``
and the names in ``taut/__init__.pyi``), so
``import taut`` and the command line start without loading numpy, scipy or any
solver.  The errors live in :mod:`taut.errors`; ``TautError``, the base of them
all, is listed here, and every other error class is importable from ``taut`` as
well (``from taut import ConfigError``) without cluttering ``dir(taut)``.
"""

import lazy_loader

from taut import errors

__version__ = "0.1.0"

__getattr__, _, _names = lazy_loader.attach_stub(__name__, __file__)
# Every name of taut.errors resolves from the top level (the stub declares them for type checkers);
# __all__ and dir(taut) list only TautError of them.
__all__ = [name for name in _names if name == "TautError" or name not in errors.__all__]


def __dir__() -> list[str]:
    return sorted({*__all__, "__version__"})
