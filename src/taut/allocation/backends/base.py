"""The interface every back-end implements."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from taut.allocation import kernels
from taut.allocation.qp_data import QPData
from taut.allocation.result import BackendSolution
from taut.allocation.verify import RTOL_BOUND, tolerance_units
from taut.errors import BackendOptionError


@runtime_checkable
class Backend(Protocol):
    """A solver of :class:`~taut.allocation.qp_data.QPData`.

    A back-end object may keep state between calls (a persistent solver
    workspace, a compiled cvxpy problem, the last solution for warm starts);
    :meth:`reset` forgets it.  ``solve`` returns the solver's claim as a
    :class:`BackendSolution`; when the solver raises, ``solve`` may let the
    exception through (after putting its own state right): the
    :class:`~taut.allocation.allocator.Allocator` turns it into ``failed`` with
    the exception's text, so no back-end needs to catch everything itself.

    A back-end object may also carry ``capabilities``
    (:class:`~taut.allocation.registry.Capabilities`); back-ends built from a
    registry name get theirs from the registry.
    """

    name: str

    def solve(self, qp: QPData) -> BackendSolution:
        """Solve one problem: the back-end's claim, which the allocator verifies.

        Parameters
        ----------
        qp : QPData
            The problem: ``H``, ``f``, ``W``, ``w`` and the (rate-limited) bounds
            ``t_lo``, ``t_hi`` in N, its objective, and the warm start ``t_warm``.

        Returns
        -------
        BackendSolution
            The tensions (N) and the claim: ``optimal`` (an optimiser's optimum),
            ``feasible`` (the answer of a method that does not optimise),
            ``infeasible``, ``inaccurate``, or ``failed`` (no answer); the
            solver's own words, and its multipliers in taut's convention
            ``H T + f + W'y + z = 0``.
        """
        ...

    def reset(self) -> None:
        """Forget any state kept between calls (workspaces, compiled problems, warm starts)."""
        ...


class CompiledTick:
    """A back-end whose whole allocation tick can be one compiled call (:mod:`taut.allocation.tick`).

    ``tick`` is that kernel, called with the arguments of
    :func:`taut.allocation.tick.prepare_tick` and then ``final, y, z`` (the
    checked tensions and the multipliers it writes), returning ``-code`` for
    a failed input check or a code of :func:`~taut.allocation.tick.finish_tick`
    (``NO_TENSIONS``: the method gave none); None where this back-end object
    has none (each tick then calls ``solve``).  ``tick_redundancy`` is the
    largest r it solves.  The allocator uses it only while the back-end's
    class does not override ``solve``: a subclass's own ``solve`` is called.
    """

    tick: Any = None
    tick_redundancy: float = -1

    def tick_area(self, m: int, n: int) -> np.ndarray | None:
        """The initial content of the tick's own part of an (m, n) workspace (None: it needs none).

        Parameters
        ----------
        m, n : int
            Wrench rows and cables.
        """
        return None

    @staticmethod
    def claim(redundancy: int, ws: np.ndarray, tensions: np.ndarray, y: np.ndarray,
              z: np.ndarray) -> BackendSolution:
        """What the back-end's ``solve`` would have returned for the tick ``tick`` ran.

        Parameters
        ----------
        redundancy : int
            r of the problem.
        ws : array
            The workspace as ``tick`` left it.
        tensions : (n,) array
            The tensions of the claim (the checked ones, or the method's own).
        y, z : arrays
            The multipliers ``tick`` wrote.
        """
        raise NotImplementedError


def compiled_tick(backend: Backend) -> Any:
    """The back-end's whole tick as one compiled call (its ``tick``, with ``claim``), or None.

    A method whose tick is a kernel (the closed form, DAQP called from inside
    the kernel) offers it (:class:`CompiledTick`); a subclass that overrides
    the method's ``solve`` has its own solve called instead.

    Parameters
    ----------
    backend : Backend
        The allocator's back-end.

    Returns
    -------
    callable or None
        The kernel :class:`CompiledTick` describes.
    """
    kind = type(backend)
    owner = next((cls for cls in kind.__mro__ if "tick" in vars(cls)), None)
    tick = getattr(backend, "tick", None)
    if owner is None or tick is None or not callable(getattr(backend, "claim", None)) \
            or getattr(kind, "solve", None) is not getattr(owner, "solve", None):
        return None
    return tick


#: Wall-time budget of one back-end call, s (``Allocator(time_limit=...)``).
DEFAULT_TIME_LIMIT = 1.0


class FixedWorkMethod(Backend):
    """Base of the closed forms and classic methods: a fixed amount of work, no state, a bound tolerance.

    Parameters
    ----------
    bound_rtol : float
        A closed-form point counts as within the bounds when it violates them
        by at most ``bound_rtol * tau``, tau the problem's tension scale
        (:func:`taut.allocation.verify.tension_scale`; default: the
        allocator's bound tolerance), so that rounding never flips a verdict
        and a huge point near a singular pose cannot pass by its own size.
    """

    def __init__(self, bound_rtol: float = RTOL_BOUND) -> None:
        self.bound_rtol = float(bound_rtol)

    def reset(self) -> None:
        """Nothing to forget: the method is stateless."""

    def bound_tolerance(self, qp: QPData) -> float:
        """``bound_rtol * tau`` of ``qp``, N.

        Parameters
        ----------
        qp : QPData
            The problem.
        """
        return self.bound_rtol * tolerance_units(*kernels.scales(qp.W, qp.w, qp.t_lo, qp.t_hi))[1]


@dataclass(frozen=True)
class SolverLimits:
    """How taut bounds one solver's work, through the solver's own options.

    Parameters
    ----------
    time_option : str or None
        The option that takes a wall-time limit in s (None: the solver has none;
        its iteration cap bounds its time).
    iteration_option : str or None
        The option that caps iterations (None: a finite method, e.g. quadprog).
    iteration_cap : int or None
        The cap taut sets; each value is the solver's own default unless a
        measurement is given where the table is defined.
    """

    time_option: str | None
    iteration_option: str | None = None
    iteration_cap: int | None = None

    def options(self, time_limit: float) -> dict[str, Any]:
        """The solver options that impose these limits with a budget of ``time_limit`` s.

        Parameters
        ----------
        time_limit : float
            Wall-time budget of one call, s.
        """
        out: dict[str, Any] = {}
        if self.time_option is not None:
            out[self.time_option] = float(time_limit)
        if self.iteration_option is not None:
            out[self.iteration_option] = self.iteration_cap
        return out

    def settings(self, time_limit: float, options: Mapping[str, Any],
                 defaults: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """A solver's settings: taut's ``defaults``, over them these limits, over both the user's ``options``.

        Parameters
        ----------
        time_limit : float
            Wall-time budget of one call, s.
        options : mapping
            The user's options (they win).
        defaults : mapping, optional
            taut's defaults for the solver (e.g. its tolerances).
        """
        return {**(defaults or {}), **self.options(time_limit), **options}


#: The limits of a solver taut knows no option of (its own defaults bound its work).
NO_LIMITS = SolverLimits(None)


#: Option names (any back-end) that count iterations: a whole number >= 1.
_ITERATION_OPTIONS = frozenset({"max_iter", "max_iters", "maxiters", "maxiter", "iter_limit", "max_iterations",
                                "qp_iteration_limit", "inner_max_iter", "cycle_tol"})
#: Option names that take a wall-time limit in s: a finite number > 0.
_TIME_OPTIONS = frozenset({"time_limit", "time_limit_secs"})
#: Tolerances that must be >= 0 (DAQP's eps_prox and eta_prox are signed on purpose, and are not here).
_TOLERANCE_OPTIONS = frozenset({"eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf", "eps_abs_in", "eps_rel_in",
                                "tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio", "tol_infeas_abs",
                                "tol_infeas_rel", "abstol", "reltol", "feastol", "primal_tol", "dual_tol",
                                "zero_tol", "pivot_tol", "progress_tol", "sing_tol", "refactor_tol", "tolerance",
                                "primal_feasibility_tolerance", "dual_feasibility_tolerance"})


def check_option_values(backend: str, options: dict[str, Any]) -> None:
    """Refuse option values that a solver would take without complaint and then fail every solve with.

    Every number must be finite (a NaN tolerance is accepted by DAQP and then
    breaks each solve); booleans are not numbers; iteration counts are whole
    numbers >= 1 (DAQP takes ``iter_limit = -5``); time limits are > 0;
    tolerances are >= 0.  Names a solver does not know are its own to refuse.

    Parameters
    ----------
    backend : str
        The back-end's name, for messages.
    options : dict
        The user's options.

    Raises
    ------
    BackendOptionError
        Naming the option and what it must be.
    """
    for key, value in options.items():
        where = f"option {key!r} of back-end {backend!r}"
        if isinstance(value, bool):
            if key in _ITERATION_OPTIONS | _TIME_OPTIONS | _TOLERANCE_OPTIONS:
                raise BackendOptionError(f"{where} must be a number, got {value!r}")
            continue
        if isinstance(value, float) and not math.isfinite(value):
            raise BackendOptionError(f"{where} must be finite, got {value!r}")
        if key in _ITERATION_OPTIONS and not (isinstance(value, int) and value >= 1):
            raise BackendOptionError(f"{where} counts iterations: a whole number >= 1, got {value!r}")
        if key in _TIME_OPTIONS and not (isinstance(value, (int, float)) and value > 0):
            raise BackendOptionError(f"{where} is a time limit in s: a number > 0, got {value!r}")
        if key in _TOLERANCE_OPTIONS and not (isinstance(value, (int, float)) and value >= 0):
            raise BackendOptionError(f"{where} is a tolerance: a number >= 0, got {value!r}")


def check_options(backend: str, options: dict[str, Any], allowed: dict[str, type | tuple[type, ...]]) -> None:
    """Raise :class:`BackendOptionError` for unknown or mistyped options.

    Parameters
    ----------
    backend, options
        As for :func:`check_option_values`.
    allowed : dict
        Option name -> the type (or tuple of types) its value must have.

    Raises
    ------
    BackendOptionError
        An option not in ``allowed`` or a value of another type.
    """
    for key, value in options.items():
        if key not in allowed:
            raise BackendOptionError(
                f"unknown option {key!r} for back-end {backend!r}; allowed: {sorted(allowed)}"
            )
        if not isinstance(value, allowed[key]):
            raise BackendOptionError(
                f"option {key!r} of back-end {backend!r} must be {allowed[key]}, got {type(value).__name__}"
            )


#: A family's registry hook, ``make_backend(variant, options, time_limit)`` (see ``BackendSpec.module``).
BackendHook = Callable[[str | None, dict[str, Any], float], Backend]


def method_without_variants(name: str, method: Callable[..., Backend],
                            allowed: dict[str, type | tuple[type, ...]]) -> BackendHook:
    """The registry hook (``make_backend``) of a method that has no variants and does a fixed amount of work.

    The hook checks the options against ``allowed`` (:func:`check_options`)
    and builds ``method(**options)``; its ``time_limit`` is not used, since
    the method's work is bounded by construction.  A variant never reaches it
    (the registry refuses ``name:<variant>`` of a family without variants).

    Parameters
    ----------
    name : str
        The back-end's name, for messages.
    method : callable
        The back-end class, called with the options as keywords.
    allowed : dict
        Option name -> the type (or tuple of types) its value must have.

    Returns
    -------
    callable
        ``make_backend(variant, options, time_limit)``.
    """

    def make_backend(variant: str | None, options: dict[str, Any], time_limit: float = DEFAULT_TIME_LIMIT) -> Backend:
        check_options(name, options, allowed)
        return method(**options)

    return make_backend
