"""Result types: what a back-end claims and what the allocator reports."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from taut.allocation import kernels
from taut.errors import ProblemError
from taut.typing import FloatArray

#: ``AllocationResult.detail`` of a tick that is infeasible only within the rate-limited bounds.
DETAIL_RATE_LIMIT = "rate limit"
#: ``AllocationResult.detail`` of a back-end call that took longer than the allocator's ``time_limit``.
DETAIL_TIME_LIMIT = "time limit"
#: ``AllocationResult.detail`` of a ``feasible`` answer whose claimed optimum the duality gap did not certify.
DETAIL_NOT_CERTIFIED = "not certified"
#: ``AllocationResult.detail`` of a ``feasible`` answer to a problem whose objective has no optimum (a margin
#: that grows without limit: infinite bounds and a null-space direction that tightens every bounded cable).
DETAIL_UNBOUNDED = "unbounded"


class Status(str, Enum):
    """Outcome of an allocation, as verified by the allocator.

    ``optimal``: feasible to tolerance and optimal for the problem's objective:
    reported optimal by an optimiser (a back-end whose capabilities say
    ``optimizer``) and, for the objectives other than the 2-norm, certified by
    the duality gap of its multipliers (:mod:`taut.allocation.certificate`).
    ``feasible``: feasible to tolerance (wrench residual and bounds checked),
    not claimed or not certified optimal: the answer of a rule or a classic
    method that does not optimise (the interval rule, the closed forms, the
    puncture and barycentric methods), or of an optimiser whose optimality
    could not be certified (``detail`` says why).
    ``relaxed``: no feasible T exists; the fallback's best-effort tensions
    (within bounds, wrench error reported) are returned.
    ``inaccurate``: the back-end claimed success but its answer failed the
    allocator's residual or bound checks.
    ``infeasible``: no T satisfies ``W T = w`` within the bounds (confirmed by
    an independent LP).
    ``failed``: the back-end raised, returned nothing, or gave non-finite
    tensions on a feasible problem.
    """

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    RELAXED = "relaxed"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    FAILED = "failed"

    def __str__(self) -> str:
        return self.value


#: The statuses in the order of their codes: a status's code (what
#: :meth:`~taut.allocation.allocator.Allocator.solve_into` returns) is its index, ``optimal`` 0.
STATUSES: tuple[Status, ...] = tuple(Status)

#: What :meth:`~taut.allocation.allocator.Allocator.solve_into` writes into its ``figures`` buffer, in this order:
#: the result's ``solve_time`` (s), ``wrench_residual``, ``bound_violation`` (N), ``margin`` (N), ``objective``,
#: for r = 1 the interval of m and m (``info["m_interval"]``, ``info["m"]``; NaN where the result has none) and
#: ``iterations`` (0 where the back-end reports none).
FIGURES = ("solve_time", "wrench_residual", "bound_violation", "margin", "objective", "m_lo", "m_hi", "m",
           "iterations")


@dataclass(slots=True)
class BackendSolution:
    """A back-end's raw answer, before the allocator checks it.

    Parameters
    ----------
    tensions : (n,) array or None
        The back-end's tensions in N (None when it produced none).
    status : Status
        The back-end's own claim: OPTIMAL, FEASIBLE (a method that does not
        optimise), INFEASIBLE, INACCURATE or FAILED.
    message : str
        The solver's own words (status string, exception text).
    eq_multipliers : (m,) array or None
        Multipliers ``y`` of ``W T = w`` in the convention ``H T + f + W'y + z = 0``.
    bound_multipliers : (n,) array or None
        Multipliers ``z`` of the bounds, same convention (z_i < 0 at an active
        lower bound, > 0 at an active upper bound).
    iterations : int or None
    info : dict
        Back-end specific extras (e.g. the interval rule's ``m_interval``).
    detail : str
        With a FEASIBLE claim: why the answer is not an optimum where that is
        not the method's nature (``"unbounded"``: the objective has none);
        passed on as ``AllocationResult.detail``.
    """

    tensions: FloatArray | None
    status: Status
    message: str = ""
    eq_multipliers: FloatArray | None = None
    bound_multipliers: FloatArray | None = None
    iterations: int | None = None
    info: dict[str, Any] = field(default_factory=dict)
    detail: str = ""


class AllocationResult:
    """The allocator's verified answer.

    Parameters
    ----------
    tensions : (n,) array
        Always finite, N (the caller's own array).
    status : Status
        What happened (see :class:`Status`).
    wrench_residual : float
        ``||W T - w||_inf`` in the wrench's units (N, N m).
    bound_violation : float
        Worst violation of ``t_lo <= T <= t_hi`` in N (0 when within bounds).
    margin : float
        Smallest distance of T to its (possibly rate-limited) bounds in N;
        negative when a bound is violated.
    objective : float
        The value of the problem's objective at the tensions
        (:meth:`~taut.allocation.problem.AllocationProblem.objective_value`:
        J(T) in N^2 for the 2-norm, the margin in N for max-margin).
    solve_time : float
        Wall time of the back-end call in s (verification excluded; for a
        method that is itself a kernel, its one compiled call:
        :mod:`taut.allocation.tick`).
    backend : str
        Name of the back-end that produced ``tensions`` (the fallback's name
        when it was used).
    message : str
        The back-end's own message, and the allocator's reason for a
        downgraded status.
    iterations : int or None
        The solver's iteration count, when it reports one.
    eq_multipliers, bound_multipliers : arrays or None
        As in :class:`BackendSolution`.
    info : dict, optional
        Back-end extras, e.g. ``m_interval`` ((lo, hi) of the null-space
        variable for r = 1) and ``m``.
    detail : str
        Why the status is what it is, where the status alone does not say:
        ``"rate limit"`` when no feasible T exists within the rate-limited
        bounds although the wrench is feasible within ``t_min``/``t_max``;
        ``"time limit"`` when the back-end call took longer than the
        allocator's ``time_limit`` (status ``failed`` unless the LP proved the
        problem infeasible); with status ``feasible`` from an optimiser,
        ``"not certified"`` when the duality gap of its multipliers did not
        certify its claimed optimum and ``"unbounded"`` when the objective has
        no optimum (a margin without limit); ``""`` otherwise.

    Raises
    ------
    ProblemError
        Non-finite tensions (the allocator never returns them).
    """

    __slots__ = ("_info", "_interval", "backend", "bound_multipliers", "bound_violation", "detail",
                 "eq_multipliers", "iterations", "margin", "message", "objective", "solve_time", "status", "tensions",
                 "wrench_residual")

    tensions: FloatArray
    status: Status
    wrench_residual: float
    bound_violation: float
    margin: float
    objective: float
    solve_time: float
    backend: str
    message: str
    iterations: int | None
    eq_multipliers: FloatArray | None
    bound_multipliers: FloatArray | None
    detail: str
    _info: dict[str, Any]
    _interval: tuple[float, float, float] | None

    def __init__(self, tensions: FloatArray, status: Status, wrench_residual: float, bound_violation: float,
                 margin: float, objective: float, solve_time: float, backend: str, message: str = "",
                 iterations: int | None = None, eq_multipliers: FloatArray | None = None,
                 bound_multipliers: FloatArray | None = None, info: dict[str, Any] | None = None,
                 detail: str = "") -> None:
        if not kernels.all_finite(tensions):
            raise ProblemError("AllocationResult.tensions must be finite")
        made = AllocationResult._verified(tensions, status, wrench_residual, bound_violation, margin, objective,
                                          solve_time, backend, message, iterations, eq_multipliers, bound_multipliers,
                                          {} if info is None else info, detail, None)
        for name in self.__slots__:
            setattr(self, name, getattr(made, name))

    @classmethod
    def _verified(cls, tensions: FloatArray, status: Status, wrench_residual: float, bound_violation: float,
                  margin: float, objective: float, solve_time: float, backend: str, message: str,
                  iterations: int | None, eq_multipliers: FloatArray | None, bound_multipliers: FloatArray | None,
                  info: dict[str, Any], detail: str, interval: tuple[float, float, float] | None) -> AllocationResult:
        """A result whose tensions the allocator has just checked: the constructor's fields, then the
        interval of m and m, ``(m_lo, m_hi, m)``, for ``info`` (or None)."""
        result = cls.__new__(cls)
        result.tensions = tensions
        result.status = status
        result.wrench_residual = wrench_residual
        result.bound_violation = bound_violation
        result.margin = margin
        result.objective = objective
        result.solve_time = solve_time
        result.backend = backend
        result.message = message
        result.iterations = iterations
        result.eq_multipliers = eq_multipliers
        result.bound_multipliers = bound_multipliers
        result._info = info
        result.detail = detail
        result._interval = interval
        return result

    @property
    def ok(self) -> bool:
        """True when the tensions are verified optimal."""
        return self.status is Status.OPTIMAL

    @property
    def usable(self) -> bool:
        """True when the tensions are verified feasible: ``optimal`` or ``feasible``."""
        return self.status is Status.OPTIMAL or self.status is Status.FEASIBLE

    @property
    def info(self) -> dict[str, Any]:
        """Back-end extras; for r = 1 also ``m_interval`` (eq. 34) and ``m`` (put in on first read)."""
        if self._interval is not None:
            (m_lo, m_hi, m), self._interval = self._interval, None
            self._info.update({"m_interval": (m_lo, m_hi), "m": m})
        return self._info

    def __repr__(self) -> str:
        return (f"AllocationResult(status={self.status.value!r}, tensions={self.tensions!r}, "
                f"wrench_residual={self.wrench_residual!r}, bound_violation={self.bound_violation!r}, "
                f"backend={self.backend!r}, detail={self.detail!r}, message={self.message!r})")
