"""What the allocator makes of a back-end's answer that is not a verified optimum (steps 2-5 of its tick).

:func:`verified` checks the back-end's tensions (:func:`taut.allocation.tick.finish_tick`),
:func:`_status_of` decides whether tensions that passed are optimal or only feasible (a
certificate for the objectives other than the 2-norm), and :func:`_recovered` asks a Farkas
certificate from the least-squares residual, or else the feasibility LP, what to return when
they did not pass (module docstring of :mod:`taut.allocation.allocator`).  Everything they read of the allocator is its
:class:`Policy`, passed in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taut.allocation import feasibility
from taut.allocation.fallback import least_squares_tensions
from taut.allocation.qp_data import TWO_NORM, QPData
from taut.allocation.result import (
    DETAIL_NOT_CERTIFIED,
    DETAIL_RATE_LIMIT,
    DETAIL_TIME_LIMIT,
    AllocationResult,
    BackendSolution,
    Status,
)
from taut.allocation.tick import (
    BOUND_TOL,
    CHECKED_BOUND_TOL,
    CHECKED_RESIDUAL_TOL,
    MARGIN,
    NOT_FINITE,
    PASSED,
    RATE_LIMITED,
    RESIDUAL,
    RESIDUAL_TOL,
    TENSION_UNIT,
    VIOLATION,
    Workspace,
    finish_tick,
)
from taut.allocation.verify import Check
from taut.typing import FLOAT64, FloatArray


@dataclass(slots=True)
class Policy:
    """The settings of an allocator (what its verdicts and its kernels read) and the note its next result carries.

    Parameters
    ----------
    backend_name : str
        The back-end's name, reported in each result.
    optimizer : bool
        Whether the back-end optimises (its capabilities): only an
        optimiser's answer can be ``optimal``.
    fallback : {"none", "least-squares"}
        What an infeasible problem's result is.
    time_limit : float
        Wall-time budget of one back-end call, s.
    rtol_gap : float
        Duality-gap tolerance certifying optima other than the 2-norm's.
    max_rate : float or None
        Largest tension change per tick, N (named in a rate-limit verdict).
    null_space_info : bool
        Whether r = 1 results carry the null-space interval.
    rtol_residual, rtol_bound : float
        The verification's tolerances, which the tick's kernels read (:mod:`taut.allocation.verify`).
    note : str
        Said once, in the next result's message (a restart of the warm start).
    """

    backend_name: str
    optimizer: bool
    fallback: str
    time_limit: float
    rtol_gap: float
    max_rate: float | None
    null_space_info: bool
    rtol_residual: float
    rtol_bound: float
    note: str = ""


def result(policy: Policy, workspace: Workspace, tensions: FloatArray, status: Status, solve_time: float,
           backend: str, message: str, solution: BackendSolution) -> AllocationResult:
    """The result of the tensions ``finish_tick`` checked last (its figures, objective and interval).

    Parameters
    ----------
    policy : Policy
        The allocator's settings (its note is said here, once).
    workspace : Workspace
        The tick's workspace, holding the figures of the check.
    tensions : (n,) array
        The checked tensions, N.
    status : Status
        The verdict.
    solve_time : float
        The back-end's wall time, s.
    backend : str
        What produced the tensions (the back-end's name, ``+least-squares`` for the fallback).
    message : str
        What happened.
    solution : BackendSolution
        The back-end's claim (its multipliers are kept only with its own tensions).

    Returns
    -------
    AllocationResult
        The verified result.
    """
    info = solution.info  # the back-end's fresh dict for this call, extended in place
    own = tensions is solution.tensions
    if not own:
        info.pop("m", None)  # the back-end's m and multipliers belong to tensions that were replaced
    if policy.note:
        message = f"{message}; {policy.note}"
        policy.note = ""
    workspace.warm = True                   # finish_tick kept the tensions as the previous ones
    residual, violation, margin, value, m_lo, m_hi, m = workspace.figures.tolist()
    interval = None
    if workspace.interval and policy.null_space_info and ("m_interval" not in info or "m" not in info):
        interval = (m_lo, m_hi, m)
    return AllocationResult._verified(
        tensions, status, residual, violation, margin, value, solve_time, backend, message, solution.iterations,
        solution.eq_multipliers if own else None, solution.bound_multipliers if own else None, info, "",
        interval)


def verified(policy: Policy, workspace: Workspace, qp: QPData, solution: BackendSolution,
             solve_time: float) -> AllocationResult:
    """The back-end's answer checked, certified or recovered (steps 2-5 of the allocator's tick).

    Parameters
    ----------
    policy : Policy
        The allocator's settings.
    workspace : Workspace
        The tick's workspace.
    qp : QPData
        The problem the back-end solved.
    solution : BackendSolution
        Its claim.
    solve_time : float
        Its wall time, s (over ``policy.time_limit``: failed, whatever the tensions).

    Returns
    -------
    AllocationResult
        Finite tensions within the bounds and what happened.
    """
    late = solve_time > policy.time_limit
    if late:
        solution = BackendSolution(solution.tensions, Status.FAILED,
                                   f"over the time budget: the back-end took {solve_time:.3g} s, time_limit = "
                                   f"{policy.time_limit:g} s ({solution.message})", info=solution.info)
    tensions = solution.tensions
    check = None
    if tensions is not None:
        if type(tensions) is not np.ndarray or tensions.dtype is not FLOAT64:
            tensions = np.asarray(tensions, dtype=float)
        code = NOT_FINITE
        if tensions.ndim == 1 and tensions.shape[0] == qp.n:
            # A back-end's tensions are its answer to this call: checked (and clipped) in place.
            final = tensions if tensions.flags.writeable else tensions.copy()
            code = finish_tick(tensions, final, workspace.flat)
        if code == NOT_FINITE:
            solution.message += f" [tensions of shape {tensions.shape} or non-finite rejected]"
            tensions = None
        else:
            solution.tensions = tensions = final
            status = solution.status
            if code == PASSED and status is Status.OPTIMAL and policy.optimizer and qp.objective == TWO_NORM:
                return result(policy, workspace, tensions, Status.OPTIMAL, solve_time, policy.backend_name,
                              solution.message, solution)
            if code == PASSED and (status is Status.OPTIMAL or status is Status.FEASIBLE):
                status, detail, message = _status_of(policy, workspace, qp, tensions, solution)
                passed = result(policy, workspace, tensions, status, solve_time, policy.backend_name, message,
                                solution)
                passed.detail = detail
                return passed
            check = _figures(workspace)
    recovery = _recovered(policy, workspace, qp, solution, tensions, check, solve_time)
    if late:
        # A late answer missed its deadline: failed, whatever its tensions are worth (the LP's
        # verdict on an infeasible problem stands).
        if recovery.status is Status.INACCURATE:
            recovery.status = Status.FAILED
        recovery.detail = DETAIL_TIME_LIMIT
    return recovery


def _figures(workspace: Workspace) -> Check:
    """The verification's figures of the workspace's last check and their tolerances."""
    flat = workspace.flat
    return Check(float(flat[RESIDUAL]), float(flat[VIOLATION]), float(flat[MARGIN]), float(flat[CHECKED_RESIDUAL_TOL]),
                 float(flat[CHECKED_BOUND_TOL]))


def _checked(workspace: Workspace, qp: QPData, tensions: FloatArray) -> tuple[FloatArray, Check]:
    """Finite tensions of a fallback checked like a back-end's (they are the next tick's previous ones)."""
    final = np.empty(qp.n)
    finish_tick(tensions, final, workspace.flat)
    return final, _figures(workspace)


def _status_of(policy: Policy, workspace: Workspace, qp: QPData, tensions: FloatArray,
               solution: BackendSolution) -> tuple[Status, str, str]:
    """``(status, detail, message)`` of tensions that passed the checks: optimal only when certified.

    A method that does not optimise (capabilities ``optimizer`` False) or
    that says ``feasible`` is ``feasible``; an optimiser's claimed optimum of
    an objective other than the 2-norm needs the duality gap of its
    multipliers (:mod:`taut.allocation.certificate`).
    """
    message = solution.message
    if solution.status is Status.FEASIBLE:
        return Status.FEASIBLE, solution.detail, message
    if not policy.optimizer:
        return Status.FEASIBLE, "", f"{message} (a method that does not optimise: feasible, not optimal)"
    if qp.objective == TWO_NORM:
        return Status.OPTIMAL, "", message
    if solution.eq_multipliers is None:
        return Status.FEASIBLE, DETAIL_NOT_CERTIFIED, f"{message}; no multipliers to certify the optimum"
    from taut.allocation.certificate import certificate  # loaded with the allocator if its back-end needs it

    proof = certificate(qp, tensions, solution.eq_multipliers, solution.bound_multipliers,
                        float(workspace.flat[TENSION_UNIT]))
    if proof.passed(policy.rtol_gap):
        return Status.OPTIMAL, "", f"{message}; {proof.describe()}"
    return Status.FEASIBLE, DETAIL_NOT_CERTIFIED, (f"{message}; optimum not certified: {proof.describe()} "
                                                   f"(rtol_gap {policy.rtol_gap:g})")


def _recovered(policy: Policy, workspace: Workspace, qp: QPData, solution: BackendSolution,
               tensions: FloatArray | None, check: Check | None, solve_time: float) -> AllocationResult:
    """Status and tensions when the back-end's answer is not a verified optimum (steps 4 and 5).

    ``infeasible`` or ``relaxed`` (proved by the least-squares residual's
    Farkas certificate or, where that proves nothing, by the LP),
    ``inaccurate`` (the back-end's tensions, clipped) or ``failed`` (the LP's
    point, or the least-squares tensions when the LP gives no verdict).
    """
    claim = solution.message or "(no message)"
    if check is not None and not check.passed:
        reason = f"back-end claimed {solution.status.value} ({claim}) but {check.describe()}"
    elif check is not None:
        reason = f"back-end reported {solution.status.value} ({claim}); its tensions pass the checks"
    else:
        reason = f"back-end reported {solution.status.value} without usable tensions ({claim})"
    name = policy.backend_name
    best = least_squares_tensions(qp.W, qp.w, qp.t_lo, qp.t_hi)
    residual_tol, bound_tol = float(workspace.flat[RESIDUAL_TOL]), float(workspace.flat[BOUND_TOL])
    # The least-squares residual is a Farkas vector: when it proves that every tension within the bounds
    # misses the wrench by more than the verification accepts, the LP has nothing left to decide.
    residual = qp.w - qp.W @ best.tensions
    proof = feasibility.farkas_certificate(qp.W, qp.w, qp.t_lo, qp.t_hi, residual, residual_tol, bound_tol)
    if proof.proved:
        why = f"infeasible ({proof.describe()})"
    else:
        try:
            verdict = feasibility.feasible_tensions(qp.W, qp.w, qp.t_lo, qp.t_hi)
        except Exception as error:
            final, _ = _checked(workspace, qp, best.tensions)
            return result(policy, workspace, final, Status.FAILED, solve_time, f"{name}+least-squares",
                          f"{reason}; the feasibility LP gave no verdict ({type(error).__name__}: {error}); "
                          f"tensions from {best.message}", solution)
        if verdict.feasible:
            if check is not None and tensions is not None:   # a check is made of tensions only
                if check.bound_violation > 0.0:
                    # Bounds (slack, rating, rate limit) matter more to the plant than the last
                    # digits of the wrench: clip, and report the residual of the clipped tensions.
                    tensions, check = _checked(workspace, qp, np.clip(tensions, qp.t_lo, qp.t_hi))
                    reason += "; tensions clipped to the bounds"
                return result(policy, workspace, tensions, Status.INACCURATE, solve_time, name,
                              f"{reason}; the LP finds the problem feasible", solution)
            assert verdict.tensions is not None  # a feasible verdict comes with its point
            final, _ = _checked(workspace, qp, np.clip(verdict.tensions, qp.t_lo, qp.t_hi))
            return result(policy, workspace, final, Status.FAILED, solve_time, name,
                          f"{reason}; the LP finds the problem feasible: its feasible point (not optimal) is "
                          f"returned", solution)
        why = f"infeasible (confirmed by LP: {verdict.message})"
    status = Status.RELAXED if policy.fallback == "least-squares" else Status.INFEASIBLE
    if not best.ok:
        status = Status.FAILED
    detail = ""
    if workspace.flat[RATE_LIMITED] and not feasibility.farkas_certificate(
            qp.W, qp.w, qp.t_min, qp.t_max, residual, residual_tol, bound_tol).proved \
            and feasibility.feasible_tensions(qp.W, qp.w, qp.t_min, qp.t_max).feasible:
        detail = DETAIL_RATE_LIMIT
        why = (f"infeasible only because of the rate limit (max_rate = {policy.max_rate:g} N per tick around "
               f"the previous tensions; the wrench is feasible within t_min/t_max, confirmed by LP)")
    final, _ = _checked(workspace, qp, best.tensions)
    relaxed = result(policy, workspace, final, status, solve_time, f"{name}+least-squares",
                     f"{reason}; {why}; tensions from {best.message}", solution)
    relaxed.detail = detail
    return relaxed
