"""``daqp``: the DAQP active-set solver called through its own Python API.

``daqp.solve(H, f, A, bupper, blower, sense)`` takes the bounds as "simple
bounds" (the first n entries of ``bupper``/``blower``, no rows of ``A``) and
``W T = w`` as the m rows of ``A = W`` marked equality (``sense = 5``).  This
is the same call ``qpsolvers:daqp`` ends in, without qpsolvers' ``Problem``
and ``Solution`` objects and their checks (docs/performance.md gives what
each costs per tick).

DAQP's multipliers ``lam`` follow taut's convention ``H T + f + W'y + z = 0``
(``lam[:n]`` is ``z``, negative at an active lower bound; ``lam[n:]`` is ``y``);
``tests/test_solver_backends.py`` checks the signs on a problem with known
multipliers.

Warm start: with option ``warm_start = True``, ``qp.t_warm`` (the previous
tensions) is passed as ``primal_start`` (DAQP starts from the constraints
nearly active there).  It is off by default: on the crane's recorded 5x6
ticks it saves almost no iterations (2.0 to 1.8 on average from the start of
the run, 1 either way later) and converting the start point costs more per
call than DAQP's whole solve (docs/performance.md); each solve then starts
from an empty working set, as ``daqp.solve`` itself does.

The tick: with the installed ``daqp`` of the version whose C declarations
taut carries (:mod:`taut.allocation.backends.daqp_tick`, ``pyproject.toml``
declares the same range) and without the warm start, the allocator's tick is
one compiled call that calls DAQP's C solver itself, as ``daqp.solve`` does,
with the same settings (:meth:`DaqpBackend.tick`).  The back-end checks that
path when it is made, on small problems solved both ways (the same exit flag,
iterations, tensions and multipliers to the bit); with another version, with
``NUMBA_DISABLE_JIT=1``, or when that check fails (one warning naming the
version and what differed), each tick calls ``daqp.solve`` from Python
(:meth:`DaqpBackend.solve`), the same answers at about twice the time.

Exit flags (DAQP ``constants.h``): 1 optimal, 2 optimal with soft constraints
relaxed (not used by taut), -1 infeasible, -2 cycling, -3 unbounded, -4
iteration limit, -5 non-convex, -6 over-determined initial working set.
"""

from __future__ import annotations

import functools
import importlib.metadata
import inspect
import math
import warnings
from typing import Any

import numpy as np

from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, Backend, CompiledTick, SolverLimits
from taut.allocation.kernels import OPTIMAL
from taut.allocation.problem import AllocationProblem
from taut.allocation.qp_data import QPData
from taut.allocation.result import BackendSolution, Status
from taut.allocation.tick import EXTRA, ITERATIONS, STATUS
from taut.errors import BackendOptionError
from taut.jit import COMPILED
from taut.typing import FloatArray

#: DAQP's exit flags, for messages.
EXIT_FLAGS = {1: "optimal", 2: "soft optimal", -1: "infeasible", -2: "cycling", -3: "unbounded",
              -4: "iteration limit", -5: "non-convex", -6: "over-determined initial working set"}

#: The message of each exit flag, made once (formatting it on every call is a measurable part of a tick).
_WORDS = {flag: f"daqp exitflag {flag} ({text})" for flag, text in EXIT_FLAGS.items()}

#: Arguments of ``daqp.solve`` that the back-end fills itself (not options).
_OWN_ARGUMENTS = frozenset({"H", "f", "A", "bupper", "blower", "sense", "break_points", "is_avi",
                            "primal_start", "dual_start"})

#: DAQP's time limit and its default iteration cap (an active-set method on a handful of cables
#: needs tens of iterations; the cap bounds a cycling case).
LIMITS = SolverLimits("time_limit", "iter_limit", 10000)

#: ``sense`` codes: 0 inequality (a simple bound), 5 equality.
_BOUND, _EQUALITY = 0, 5

#: The DAQP release (major, minor) whose C declarations :mod:`taut.allocation.backends.daqp_tick` carries; the
#: ``daqp`` dependency of ``pyproject.toml`` is this release.
HEADER_VERSION = (0, 11)


def _settings_names() -> frozenset[str]:
    """The keyword settings ``daqp.solve`` accepts (``primal_tol``, ``iter_limit``, ...)."""
    import daqp

    return frozenset(inspect.signature(daqp.solve).parameters) - _OWN_ARGUMENTS


class DaqpBackend(Backend, CompiledTick):
    """DAQP on :class:`QPData`, one ``daqp.solve`` per call; stateless apart from the options and the ``sense`` arrays.

    Parameters
    ----------
    options : dict
        DAQP settings passed to ``daqp.solve`` as keywords (defaults: DAQP's,
        an exact active-set method), and ``warm_start`` (bool, default False:
        module docstring).

    Raises
    ------
    BackendOptionError
        An option that is not a DAQP setting.
    """

    name = "daqp"

    def __init__(self, options: dict[str, Any]) -> None:
        import daqp

        options = dict(options)
        warm_start = options.pop("warm_start", False)
        if not isinstance(warm_start, bool):
            raise BackendOptionError(f"option 'warm_start' of back-end 'daqp' must be true or false, "
                                     f"got {warm_start!r}")
        unknown = sorted(set(options) - _settings_names())
        if unknown:
            raise BackendOptionError(f"unknown option(s) {unknown} for back-end 'daqp'; "
                                     f"allowed: {sorted(_settings_names() | {'warm_start'})}")
        self._solve = daqp.solve
        self.options = options
        self.warm_start = warm_start
        self._rows: tuple[Any, ...] = (None, None)
        self._check_values()
        self._settings: Any = None
        if not warm_start:
            self.tick, self._settings = _compiled(options)

    #: The whole tick as one compiled call (module docstring), or None: each tick calls :meth:`solve`.
    tick: Any = None
    tick_redundancy = math.inf

    def tick_area(self, m: int, n: int) -> FloatArray:
        # DAQP's settings and the constraints' kinds (sense).
        from taut.allocation.backends.daqp_tick import area

        return area(self._settings, m, n)

    @staticmethod
    def claim(redundancy: int, ws: np.ndarray, tensions: np.ndarray, y: np.ndarray,
              z: np.ndarray) -> BackendSolution:
        exitflag = int(ws[EXTRA])
        return _claim(exitflag, int(ws[ITERATIONS]), tensions if ws[STATUS] == OPTIMAL else None, y, z)

    def _check_values(self) -> None:
        """Probe solve of ``min 1/2 |T|^2, T1 + T2 = 1, 0 <= T <= 2`` so that a mistyped value fails here."""
        probe = AllocationProblem(np.ones((1, 2)), np.ones(1), 0.0, 2.0).qp()
        try:
            self._solve(probe.H, probe.f, probe.W, np.array([2.0, 2.0, 1.0]), np.array([0.0, 0.0, 1.0]),
                        np.array([_BOUND, _BOUND, _EQUALITY], dtype=np.intc), **self.options)
        except (TypeError, ValueError, OverflowError) as error:
            raise BackendOptionError(f"options {sorted(self.options)} rejected by daqp: "
                                     f"{type(error).__name__}: {error}") from error

    def reset(self) -> None:
        """Nothing to forget: DAQP keeps no workspace between calls here."""

    def solve(self, qp: QPData) -> BackendSolution:
        m, n = qp.m, qp.n
        upper, lower = qp.upper_rows, qp.lower_rows
        if upper is not self._rows[0] or lower is not self._rows[1]:
            # [t_hi; w] and [t_lo; w], DAQP's layout, as views of the rows; kept while the QP's rows are the same
            # arrays (an allocator's, tick after tick).
            sense = np.full(n + m, _BOUND, dtype=np.intc)
            sense[n:] = _EQUALITY
            self._rows = (upper, lower, upper[m:], lower[m:], sense)
        _, _, bupper, blower, sense = self._rows
        if self.warm_start:
            x, _, exitflag, info = self._solve(qp.H, qp.f, qp.W, bupper, blower, sense, primal_start=qp.t_warm,
                                               **self.options)
        else:
            x, _, exitflag, info = self._solve(qp.H, qp.f, qp.W, bupper, blower, sense, **self.options)
        multipliers = info["lam"]
        return _claim(exitflag, info["iterations"], x, multipliers[n:], multipliers[:n])


def _claim(exitflag: int, iterations: int, x: FloatArray | None, y: FloatArray, z: FloatArray) -> BackendSolution:
    """The back-end's answer from DAQP's exit flag, iterations, solution and multipliers."""
    words = _WORDS.get(exitflag) or f"daqp exitflag {exitflag} (unknown)"
    if exitflag < 1 or x is None:
        status = Status.INFEASIBLE if exitflag == -1 else Status.FAILED
        return BackendSolution(None, status, words, None, None, iterations)
    return BackendSolution(x, Status.OPTIMAL, words, y, z, iterations)


@functools.cache
def installed_version() -> str:
    """The installed ``daqp``'s version (its distribution's metadata; looked up once, some ms)."""
    return importlib.metadata.version("daqp")


def _compiled(options: dict[str, Any]) -> tuple[Any, Any]:
    """The compiled tick and its DAQP settings for ``options``, or ``(None, None)`` (with a warning why).

    Only with compiled kernels, the installed ``daqp`` of the version whose
    C declarations taut carries, and a self-check that agrees with
    ``daqp.solve`` (:func:`taut.allocation.backends.daqp_tick.self_check`).
    """
    if not COMPILED:
        return None, None                       # the debugging mode: kernels as Python cannot call C
    version = installed_version()
    try:
        release = tuple(int(part) for part in version.split(".")[:2])
    except ValueError:
        release = ()
    if release != HEADER_VERSION:
        why = f"taut carries the C declarations of daqp {'.'.join(map(str, HEADER_VERSION))}.x"
    else:
        try:
            from taut.allocation.backends import daqp_tick

            settings = daqp_tick.settings_of(options)
            why = daqp_tick.self_check(settings, options)
        except Exception as error:              # a missing symbol, a value ctypes refuses: the Python path
            why = f"{type(error).__name__}: {error}"
        if not why:
            return daqp_tick.daqp_tick, settings
    warnings.warn(f"daqp {version}: {why}; the daqp back-end calls daqp.solve from Python each tick",
                  RuntimeWarning, stacklevel=4)
    return None, None


def make_backend(variant: str | None, options: dict[str, Any],
                 time_limit: float = DEFAULT_TIME_LIMIT) -> DaqpBackend:
    """Registry hook: ``daqp`` takes no variant.

    Parameters
    ----------
    variant : None
        No variants.
    options : dict
        DAQP settings (keywords of ``daqp.solve``), over taut's limits.
    time_limit : float
        Wall-time budget of one solve, s (DAQP's ``time_limit``).
    """
    return DaqpBackend(LIMITS.settings(time_limit, options))
