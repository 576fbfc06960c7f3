"""The stateful allocation service a controller owns: back-end, verification, fallback.

``Allocator.solve(problem)``:

1. tightens the bounds by the rate limit around the previous tensions,
   ``t_lo = max(t_min, T_prev - max_rate)``, ``t_hi = min(t_max, T_prev + max_rate)``,
   and passes ``T_prev`` as warm start;
2. calls the back-end (timed with ``time.perf_counter``; exceptions become FAILED);
3. checks the answer itself (:mod:`taut.allocation.verify`): a claimed
   OPTIMAL that fails becomes INACCURATE; one that passes is OPTIMAL only from
   an optimiser (its capabilities) and, for the objectives other than the
   2-norm, with a duality gap its multipliers certify
   (:mod:`taut.allocation.certificate`), else FEASIBLE;
4. when the back-end failed, claimed infeasibility or failed the checks,
   asks an independent LP (:mod:`taut.allocation.feasibility`) whether a
   feasible T exists, so every back-end reports the same status: infeasible
   problems become INFEASIBLE (fallback ``none``) or RELAXED (fallback
   ``least-squares``) with the bounded least-squares tensions; feasible ones
   become INACCURATE (the back-end's finite tensions, clipped to the bounds)
   or FAILED (the LP's feasible point returned);
5. for r = 1 fills ``info["m_interval"]`` and ``info["m"]`` (eq. 34).

The tensions of the result are always finite and within the (rate-limited)
bounds exactly (a back-end's round-off outside a bound is clipped, and the
clipped tensions are what is checked and reported); an INACCURATE answer's
wrench residual and the reason are in ``message``.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from taut.allocation import kernels, tick, verify
from taut.allocation.allocator_settings import DEFAULT_BACKEND, DEFAULT_FALLBACK, AllocatorConfig, AllocatorSetting
from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, Backend, compiled_tick
from taut.allocation.backends.scaling import largest_coefficient
from taut.allocation.door import check_buffers, door_arguments, written
from taut.allocation.kernels import OPTIMAL
from taut.allocation.problem import AllocationProblem, input_error, quadratic_terms
from taut.allocation.qp_data import OBJECTIVE_CODES, TWO_NORM
from taut.allocation.qr import factorize, null_direction, particular_solution
from taut.allocation.registry import Capabilities, capabilities, make_backend, spec_of
from taut.allocation.result import AllocationResult, BackendSolution, Status
from taut.allocation.tick import (
    BOUND_RTOL,
    CHECK,
    HAVE_PREV,
    INDEX,
    ITERATIONS,
    MAX_RATE,
    METHOD_BOUND_RTOL,
    NULL_INFO,
    OBJECTIVE,
    PASSED,
    RESIDUAL_RTOL,
    STATUS,
    TERM_GIVEN,
    VALUE,
    P,
    Workspace,
    finish_tick,
    prepare_tick,
)
from taut.allocation.verdict import Policy, result, verified
from taut.allocation.verify import RTOL_GAP
from taut.errors import (
    BackendOptionError,
    ConfigError,
    ProblemTypeError,
    UnknownBackendError,
    UnsupportedProblemError,
)
from taut.jit import load
from taut.settings import validate_table
from taut.typing import FLOAT64, FloatArray

__all__ = ["DEFAULT_BACKEND", "DEFAULT_FALLBACK", "Allocator", "AllocatorConfig", "allocate"]

_OPTIMAL = Status.OPTIMAL


class Allocator:
    """Stateful allocation: warm start, rate limit, verification, infeasibility confirmation, fallback.

    Parameters
    ----------
    backend : str or Backend
        A registry name (``"qpsolvers:daqp"``, ``"closed-form"``, ...) or a
        ready back-end object implementing the :class:`Backend` protocol.
    options : dict, optional
        The back-end's options (only with a name).
    fallback : {"none", "least-squares"}
        What to report when no feasible T exists (see :data:`DEFAULT_FALLBACK`).
    max_rate : float, optional
        Largest change of any tension between two calls, N per tick.
    rtol_residual, rtol_bound : float
        Verification tolerances (see :mod:`taut.allocation.verify`).
    rtol_gap : float
        Duality-gap tolerance certifying the optima of the objectives other
        than the 2-norm (see :mod:`taut.allocation.certificate`).
    null_space_info : bool
        Fill ``info["m_interval"]``/``info["m"]`` for r = 1 problems.
    time_limit : float
        Wall-time budget of one back-end call, s.  It is passed to the solver
        through its own time-limit option (with an iteration cap) where it has
        one; a call that takes longer anyway is reported ``failed`` with
        ``detail = "time limit"``.

    Raises
    ------
    ConfigError
        A setting of the wrong type or value (the message names it).
    UnknownBackendError
        Unknown back-end name.
    BackendUnavailable
        The back-end's package is not installed (the message names the extra).
    BackendOptionError
        Unknown or mistyped back-end option.
    """

    def __init__(self, backend: str | Backend = DEFAULT_BACKEND, options: Mapping[str, Any] | None = None,
                 fallback: str = DEFAULT_FALLBACK, max_rate: float | None = None,
                 rtol_residual: float = verify.RTOL_RESIDUAL, rtol_bound: float = verify.RTOL_BOUND,
                 null_space_info: bool = True, time_limit: float = DEFAULT_TIME_LIMIT,
                 rtol_gap: float = RTOL_GAP) -> None:
        if isinstance(backend, str):
            spec_of(backend)  # an unknown name is an UnknownBackendError, not a settings error
            name = backend
        elif isinstance(backend, Backend):
            if options:
                raise ConfigError("options: can only be given with a back-end name, not a back-end object")
            name = DEFAULT_BACKEND  # validated as a name; the object is used as it is
        else:
            raise ConfigError(f"backend: must be a name or a Backend object, got {type(backend).__name__}")
        settings = validate_table(AllocatorConfig, {
            "backend": name, "options": dict(options or {}), "fallback": fallback, "max_rate": max_rate,
            "rtol_residual": rtol_residual, "rtol_bound": rtol_bound, "rtol_gap": rtol_gap,
            "null_space_info": null_space_info, "time_limit": time_limit})
        if isinstance(backend, str):
            self._backend = make_backend(settings.backend, settings.options, settings.time_limit)
            self.capabilities: Capabilities = capabilities(settings.backend)
        else:
            self._backend = backend
            self.capabilities = getattr(backend, "capabilities", Capabilities())
        self.backend_name: str = self._backend.name
        self._workspaces: dict[tuple[int, int], Workspace] = {}
        self._multiplier_buffers: dict[tuple[int, int], tuple[FloatArray, FloatArray]] = {}
        self._last: Workspace | None = None       # the workspace of the last tick: its previous tensions
        self._policy = Policy(self.backend_name, self.capabilities.optimizer, settings.fallback,
                              settings.time_limit, settings.rtol_gap, settings.max_rate, settings.null_space_info,
                              settings.rtol_residual, settings.rtol_bound)
        self._lock = threading.Lock()
        self._compiled_tick = compiled_tick(self._backend)
        # The kernels a tick calls from Python (its stages, a problem's preparation, an infeasible tick's
        # tolerances, the null space of r = 1, the solvers' cost scale) and the back-end's own, loaded now, not
        # on a tick; those they call come with them.
        load(tick.layout, tick.prepare_tick, tick.finish_tick, kernels.prepare, kernels.quadratic, kernels.scales,
             factorize, particular_solution, null_direction, kernels.interval_limits,
             kernels.all_finite, largest_coefficient, sys.modules[type(self._backend).__module__])
        # The largest redundancy the compiled tick solves, and the content of its own workspace area.
        self._tick_redundancy = getattr(self._backend, "tick_redundancy", -1)
        self._tick_area = getattr(self._backend, "tick_area", None) if self._compiled_tick is not None else None
        if self.capabilities.objectives != {TWO_NORM}:
            import taut.allocation.certificate

            load(taut.allocation.certificate)

    @classmethod
    def from_config(cls, table: Mapping[str, Any] | AllocatorConfig, path: str = "allocator") -> Allocator:
        """Build from a mapping (e.g. a TOML table) or a validated model; errors name the key path.

        Parameters
        ----------
        table : mapping or AllocatorConfig
            The settings; a model that extends :class:`AllocatorConfig` (a
            scenario's ``[allocation]`` table) is used for its allocator keys.
        path : str
            Key path of the table, for messages (``allocation``).

        Raises
        ------
        ConfigError
            Unknown or mistyped key; unknown or unusable back-end, bad back-end
            option (the message starts with ``path.backend`` or ``path.options``).
        BackendUnavailable
            The back-end's package is missing (the message names the extra).
        """
        config = table if isinstance(table, AllocatorConfig) else validate_table(AllocatorConfig, table, prefix=path)
        settings = {name: getattr(config, name) for name in AllocatorConfig.model_fields}
        try:
            return cls(**settings)
        except BackendOptionError as error:
            raise ConfigError(f"{path}.options: {error}") from None
        except UnknownBackendError as error:
            raise ConfigError(f"{path}.backend: {error}") from None

    def require(self, redundancy: int, key: str = "backend", objective: str = TWO_NORM,
                bounded: bool | None = None) -> None:
        """Refuse, before any tick, problems the back-end does not take (its registry capabilities).

        Parameters
        ----------
        redundancy : int
            ``r = n - m`` of the problems.
        key : str
            What the message names (a config key, or ``problem``).
        objective : str
            The problems' objective.
        bounded : bool, optional
            Whether every bound of the problems is finite (None: not checked).

        Raises
        ------
        UnsupportedProblemError
            Naming ``key``, the back-end and what it supports: its redundancies,
            its objectives, or that it needs finite bounds.
        """
        capabilities = self.capabilities
        if not capabilities.supports_redundancy(redundancy):
            raise UnsupportedProblemError(
                f"{key}: back-end {self.backend_name!r} solves {capabilities.describe_redundancy()}, "
                f"this problem has r = {redundancy}")
        if not capabilities.supports_objective(objective):
            raise UnsupportedProblemError(
                f"{key}: back-end {self.backend_name!r} solves {capabilities.describe_objectives()}, "
                f"this problem has objective {objective!r}")
        if bounded is False and capabilities.bounded:
            raise UnsupportedProblemError(
                f"{key}: back-end {self.backend_name!r} needs finite bounds (t_min > -inf and t_max < inf for "
                f"every cable), this problem has an infinite one")

    @property
    def backend(self) -> Backend:
        """The back-end object (e.g. to inspect its settings)."""
        return self._backend

    @property
    def previous_tensions(self) -> FloatArray | None:
        """A copy of the tensions of the last call (warm start, rate limit), or None."""
        last = self._last
        return last.t_prev.copy() if last is not None and last.warm else None

    #: What an infeasible problem's result is (:data:`DEFAULT_FALLBACK`).
    fallback = AllocatorSetting()
    #: Wall-time budget of one back-end call, s.
    time_limit = AllocatorSetting()
    #: Duality-gap tolerance certifying optima other than the 2-norm's (:mod:`taut.allocation.certificate`).
    rtol_gap = AllocatorSetting()
    #: Largest change of any tension between two calls, N per tick (None: no rate limit).
    max_rate = AllocatorSetting()
    #: Relative tolerance of the wrench residual (:mod:`taut.allocation.verify`).
    rtol_residual = AllocatorSetting()
    #: Relative tolerance of the bound violation (:mod:`taut.allocation.verify`).
    rtol_bound = AllocatorSetting()
    #: Whether r = 1 results carry ``info["m_interval"]`` and ``info["m"]``.
    null_space_info = AllocatorSetting()

    def _write_settings(self, *workspaces: Workspace) -> None:
        """The settings the kernels read, into the given workspaces (all of them without any)."""
        policy = self._policy
        for workspace in workspaces or tuple(self._workspaces.values()):
            flat = workspace.flat
            flat[MAX_RATE] = math.inf if policy.max_rate is None else policy.max_rate
            flat[RESIDUAL_RTOL] = policy.rtol_residual
            flat[BOUND_RTOL] = policy.rtol_bound
            flat[NULL_INFO] = 1.0 if policy.null_space_info else 0.0
            flat[METHOD_BOUND_RTOL] = getattr(self._backend, "bound_rtol", verify.RTOL_BOUND)

    def reset(self) -> None:
        """Forget the previous tensions and the back-end's warm-start state."""
        with self._lock:
            for workspace in self._workspaces.values():
                workspace.flat[HAVE_PREV] = 0.0
                workspace.warm = False
            self._policy.note = ""
            self._backend.reset()

    def solve(self, problem: AllocationProblem) -> AllocationResult:
        """Allocate tensions for ``problem``; never raises for a valid problem.

        One call at a time: calls from several threads on one Allocator are
        served in turn (a lock around the back-end, its workspace and the
        previous tensions), so sharing one is safe; for parallel solves give
        each thread its own Allocator.

        Parameters
        ----------
        problem : AllocationProblem
            The problem of this tick.

        Returns
        -------
        AllocationResult
            Verified tensions (always finite, the caller's own array) and what happened.

        Raises
        ------
        UnsupportedProblemError
            A redundancy or an objective the back-end does not solve, or an
            infinite bound for a back-end that needs finite ones.
        """
        if not isinstance(problem, AllocationProblem):
            raise ProblemTypeError(f"solve needs an AllocationProblem, got {type(problem).__name__}")
        if not self.capabilities.takes(problem):
            self.require(problem.redundancy, "problem", problem.objective, problem.bounded)
        terms = problem.packed_terms
        with self._lock:
            workspace = self._workspace(problem.m, problem.n, terms.shape[0])
            workspace.costs(problem.weights, problem.t_ref)
            workspace.qr[...] = problem.qr
            writable = workspace.writable
            return self._tick(workspace, problem.W, problem.w, writable(problem.t_min), writable(problem.t_max),
                              terms, workspace.zeros, 0.0, 0.0,
                              (False, False, problem.objective, problem.p, terms.shape[0]))

    def solve_arrays(self, W: FloatArray, w: FloatArray, t_min: ArrayLike = 0.0, t_max: ArrayLike = math.inf,
                     term_a: ArrayLike | None = None, term_b: ArrayLike | None = None, rho: ArrayLike = 1.0,
                     weights: ArrayLike | None = None, t_ref: ArrayLike | None = None) -> AllocationResult:
        """Allocate tensions for the problem of these arrays: :meth:`solve` without building the problem first.

        The door for a control loop (as qpsolvers' ``solve_qp`` beside
        ``solve_problem``): the same checks, factorisation, method and
        verification as ``solve(AllocationProblem(...))``, in one compiled call
        before the back-end's solve and one after (one in all for the closed
        form, :mod:`taut.allocation.tick`), and the same result.  The arrays
        are read during the call only: a caller may refill its buffers for the
        next tick.  Float64 numpy arrays (and floats for the scalars) take the
        short way; anything else is converted and checked as
        :class:`~taut.allocation.problem.AllocationProblem` does.

        Parameters
        ----------
        W : (m, n) array
            Structure matrix (wrench per unit tension of each cable).
        w : (m,) array
            Wrench, same frame (N, N m).
        t_min, t_max : float or (n,) array
            Tension bounds, N (``t_max`` may be inf).
        term_a : (n,) or (q, n) array, optional
            Rows of the quadratic terms ``1/2 rho (a . T - b)^2`` (e.g. the
            psi_b row of the full structure matrix).
        term_b : float or (q,) array, optional
            Their targets (required with ``term_a``).
        rho : float or (q,) array
            Their weights, >= 0.
        weights, t_ref : float or (n,) array, optional
            Cost weights (> 0, default 1) and reference tensions (N, default 0).

        Returns
        -------
        AllocationResult
            As :meth:`solve`.

        Raises
        ------
        ProblemError, ProblemTypeError, RankDeficientError
            As :class:`~taut.allocation.problem.AllocationProblem` (bad input
            names the argument).
        UnsupportedProblemError
            As :meth:`solve`.
        """
        with self._lock:
            short = door_arguments(self, W, w, t_min, t_max, term_a, term_b, rho, weights, t_ref)
            if short is not None:
                workspace, lower, upper, a, b, r, mode = short
                return self._tick(workspace, W, w, lower, upper, workspace.no_terms, a, b, r, mode)
        return self.solve(AllocationProblem(W, w, t_min, t_max, weights, t_ref, terms=quadratic_terms(term_a, term_b,
                                                                                                      rho)))

    def solve_into(self, tensions: FloatArray, figures: FloatArray, W: FloatArray, w: FloatArray,
                   t_min: ArrayLike = 0.0, t_max: ArrayLike = math.inf, term_a: ArrayLike | None = None,
                   term_b: ArrayLike | None = None, rho: ArrayLike = 1.0, weights: ArrayLike | None = None,
                   t_ref: ArrayLike | None = None) -> int:
        """:meth:`solve_arrays` into the caller's buffers: the tensions and the result's figures, and its status code.

        The door for a loop that keeps its own record of each tick (as
        OSQP's ``update`` beside its setup): the same tick as
        :meth:`solve_arrays` (the same checks, compiled tick, verification,
        verdicts and fallback), with no result object made when the tick is
        a verified optimum of a compiled tick.  Anything else (an infeasible
        or rate-limited tick, a back-end without a compiled tick, input that
        needs the checking conversion) goes the result's way and its
        result's fields are written, so the buffers hold what
        :meth:`solve_arrays` would return, to the bit.  Nothing else of the
        result is kept (its message, detail, back-end name, multipliers).

        Parameters
        ----------
        tensions : (n,) float64 array
            Overwritten with the result's tensions, N (finite, within the
            rate-limited bounds; left as they were when the input is refused).
        figures : (9,) float64 array
            Overwritten with the result's figures, in the order of
            :data:`taut.allocation.result.FIGURES`: ``solve_time`` (s),
            ``wrench_residual``, ``bound_violation`` (N), ``margin`` (N),
            ``objective``, ``m_lo``, ``m_hi``, ``m`` (N; NaN where the result
            has no ``info["m_interval"]``, ``info["m"]``) and ``iterations``
            (0 where the back-end reports none).
        W, w, t_min, t_max, term_a, term_b, rho, weights, t_ref
            As :meth:`solve_arrays`.

        Returns
        -------
        int
            The result's status as its code: its index in
            :data:`taut.allocation.result.STATUSES` (0 ``optimal``).

        Raises
        ------
        ProblemTypeError
            ``tensions`` or ``figures`` is not a writable float64 array of the
            right shape (the message names it), checked before the tick.
        ProblemError, RankDeficientError, UnsupportedProblemError
            As :meth:`solve_arrays`.
        """
        with self._lock:
            short = door_arguments(self, W, w, t_min, t_max, term_a, term_b, rho, weights, t_ref)
            if short is not None:
                workspace, lower, upper, a, b, r, mode = short
                check_buffers(tensions, figures, workspace.vector_shape)
                self._enter(workspace, W, w, mode)
                policy = self._policy
                if not (workspace.compiled and (policy.null_space_info or not workspace.interval)):
                    return written(self._tick(workspace, W, w, lower, upper, workspace.no_terms, a, b, r, mode),
                                    tensions, figures)
                flat = workspace.flat
                y, z = self._multipliers(workspace)
                start = time.perf_counter()
                code = self._compiled_tick(W, w, lower, upper, workspace.no_terms, a, b, r, flat, tensions, y, z)
                solve_time = time.perf_counter() - start
                if code == PASSED and flat[STATUS] == OPTIMAL and policy.optimizer \
                        and solve_time <= policy.time_limit and not policy.note:
                    # The verified optimum of a compiled tick, as result() would report it (module docstring).
                    workspace.warm = True
                    figures[0] = solve_time
                    if workspace.interval:
                        figures[1:8] = workspace.figures
                    else:
                        figures[1:5] = workspace.figures[:4]
                        figures[5:8] = math.nan
                    figures[8] = flat[ITERATIONS]
                    return 0
                return written(self._compiled_result(workspace, code, solve_time, lower, upper, tensions, y.copy(),
                                                      z.copy()), tensions, figures)
        problem = AllocationProblem(W, w, t_min, t_max, weights, t_ref, terms=quadratic_terms(term_a, term_b, rho))
        check_buffers(tensions, figures, (problem.n,))
        return written(self.solve(problem), tensions, figures)

    def _multipliers(self, workspace: Workspace) -> tuple[FloatArray, FloatArray]:
        """The door's buffers of a compiled tick's multipliers ``y``, ``z`` for the workspace's shape."""
        key = (workspace.m, workspace.n)
        buffers = self._multiplier_buffers.get(key)
        if buffers is None:
            buffers = self._multiplier_buffers[key] = (np.empty(workspace.m), np.empty(workspace.n))
        return buffers

    def _workspace(self, m: int, n: int, terms: int) -> Workspace:
        """The workspace of shape (m, n) with room for ``terms`` quadratic terms, made (with the settings) if needed."""
        old = self._workspaces.get((m, n))
        if old is not None and old.capacity >= terms:
            return old
        area = self._tick_area(m, n) if self._tick_area is not None else None
        workspace = self._workspaces[(m, n)] = Workspace(m, n, max(terms, 1), area)
        if old is not None:                     # more terms than before: the same tick's history, more room
            workspace.t_prev[:] = old.t_prev
            workspace.warm = old.warm
            workspace.flat[HAVE_PREV] = old.flat[HAVE_PREV]
            if self._last is old:
                self._last = workspace
        self._write_settings(workspace)
        capabilities = self.capabilities
        # The array door's short way takes what the back-end takes without a look at the values.
        workspace.door = (0 < m <= n and capabilities.supports_redundancy(n - m)
                          and TWO_NORM in capabilities.objectives and not capabilities.bounded)
        return workspace

    def _tick(self, workspace: Workspace, W: FloatArray, w: FloatArray, t_min: FloatArray, t_max: FloatArray,
              terms: FloatArray, term_a: FloatArray, term_b: float, rho: float,
              mode: tuple[bool, bool, str, float | None, int]) -> AllocationResult:
        """One tick (:mod:`taut.allocation.tick`) on the workspace's weights and reference.

        ``mode`` is ``(check, one term given, objective, p, number of terms)``:
        without ``check`` the workspace holds the problem's factorisation; with
        one term given it is ``term_a, term_b, rho`` (the array door's) and
        ``terms`` is not read.  The common case, a verified optimum, is written
        out here; everything else goes through :func:`taut.allocation.verdict.verified`.
        """
        self._enter(workspace, W, w, mode)
        flat, policy, qp = workspace.flat, self._policy, workspace.qp
        if workspace.compiled:
            n, m = workspace.n, workspace.m
            final, y, z = np.empty(n), np.empty(m), np.empty(n)
            start = time.perf_counter()
            code = self._compiled_tick(W, w, t_min, t_max, terms, term_a, term_b, rho, flat, final, y, z)
            return self._compiled_result(workspace, code, time.perf_counter() - start, t_min, t_max, final, y, z)
        code = prepare_tick(W, w, t_min, t_max, terms, term_a, term_b, rho, flat)
        if code:
            raise input_error(code, int(flat[INDEX]), float(flat[VALUE]), t_min, t_max)
        if qp._H is None:
            qp._H, qp._f = workspace.H, workspace.f
        start = time.perf_counter()
        try:
            solution = self._backend.solve(qp)
        except Exception as error:
            solution = BackendSolution(None, Status.FAILED, f"back-end raised {type(error).__name__}: {error}")
        solve_time = time.perf_counter() - start
        if solution.status is _OPTIMAL and workspace.fast and solve_time <= policy.time_limit:
            tensions = solution.tensions
            # A back-end's tensions are its answer to this call: checked (and clipped) in place when they are a
            # writable float64 vector (the kernel's argument type); any other answer takes the general way.
            passed = type(tensions) is np.ndarray and tensions.dtype == FLOAT64 and tensions.ndim == 1 \
                and tensions.flags.writeable and finish_tick(tensions, tensions, flat) == PASSED
            if passed:
                return result(policy, workspace, tensions, _OPTIMAL, solve_time,  # type: ignore[arg-type]
                              policy.backend_name, solution.message, solution)
        return verified(policy, workspace, qp, solution, solve_time)

    def _enter(self, workspace: Workspace, W: FloatArray, w: FloatArray,
               mode: tuple[bool, bool, str, float | None, int]) -> None:
        """The workspace made this tick's: the previous tensions carried over, the mode written (see
        :meth:`_tick`), W, w and the warm start in its QP."""
        if workspace is not self._last:
            self._switch(workspace)
        qp = workspace.qp
        if mode != workspace.mode:
            flat, policy = workspace.flat, self._policy
            check, given, objective, p, count = workspace.mode = mode
            flat[CHECK], flat[TERM_GIVEN] = check, given
            flat[OBJECTIVE], flat[P] = OBJECTIVE_CODES[objective], p or 0.0
            qp.objective, qp.p, qp.terms = objective, p, workspace.term_views[count]
            workspace.compiled = self._compiled_tick is not None and workspace.n - workspace.m <= \
                self._tick_redundancy and objective == TWO_NORM
            workspace.fast = policy.optimizer and objective == TWO_NORM
        qp.W, qp.w = W, w
        qp.t_warm = workspace.t_prev if workspace.warm else None

    def _compiled_result(self, workspace: Workspace, code: int, solve_time: float, t_min: FloatArray,
                         t_max: FloatArray, final: FloatArray, y: FloatArray, z: FloatArray) -> AllocationResult:
        """The result of a compiled tick that returned ``code`` after ``solve_time`` s, its checked tensions in
        ``final`` and its multipliers in ``y``, ``z`` (kept by the result)."""
        flat, policy = workspace.flat, self._policy
        if code < 0:
            raise input_error(-code, int(flat[INDEX]), float(flat[VALUE]), t_min, t_max)
        redundancy = workspace.n - workspace.m
        if code == PASSED and flat[STATUS] == OPTIMAL and policy.optimizer and solve_time <= policy.time_limit:
            solution = self._backend.claim(redundancy, flat, final, y, z)   # type: ignore[attr-defined]
            return result(policy, workspace, final, _OPTIMAL, solve_time, policy.backend_name, solution.message,
                          solution)
        qp = workspace.qp
        qp._H = qp._f = None                    # not formed by a compiled method's tick
        solution = self._backend.claim(redundancy, flat, workspace.work[3].copy(), y, z)  # type: ignore[attr-defined]
        return verified(policy, workspace, qp, solution, solve_time)

    def _switch(self, workspace: Workspace) -> None:
        """Carry the previous tensions over to the workspace of another shape (the same cables), or restart."""
        last = self._last
        self._last = workspace
        workspace.warm = last is not None and last.warm and last.n == workspace.n
        if workspace.warm:
            workspace.t_prev[:] = last.t_prev  # type: ignore[union-attr]
        elif last is not None and last.warm:
            # A new cable count: the previous tensions belong to another robot or cable set.
            self._policy.note = (f"previous tensions were for {last.n} cables, this problem has {workspace.n}: "
                                 f"warm start and rate limit restart from here")
        workspace.flat[HAVE_PREV] = 1.0 if workspace.warm else 0.0


def allocate(problem: AllocationProblem, backend: str | Backend = DEFAULT_BACKEND,
             options: Mapping[str, Any] | None = None, fallback: str = DEFAULT_FALLBACK,
             **settings: Any) -> AllocationResult:
    """One-off allocation: ``Allocator(backend, options, fallback, **settings).solve(problem)``.

    Parameters
    ----------
    problem : AllocationProblem
    backend : str or Backend
        Back-end name or object.
    options : dict, optional
        The back-end's options.
    fallback : {"none", "least-squares"}
    **settings
        Further :class:`Allocator` arguments (``rtol_residual``, ...).
    """
    return Allocator(backend, options, fallback=fallback, **settings).solve(problem)
