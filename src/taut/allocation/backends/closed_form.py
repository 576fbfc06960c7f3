"""``closed-form``: the exact optimum for r = 0 and r = 1, with KKT multipliers; and Pott's closed forms.

r = 0 (W square): ``T = W^-1 w`` is the only solution of ``W T = w``; it is
the optimum when within the bounds and the problem is infeasible otherwise.

r = 1: with ``T = T_bar + n m`` (eqs. 31-32) the objective is the 1-D
quadratic ``J(m) = 1/2 (n'Hn) m^2 + n'(H T_bar + f) m + const``, minimised at
``m* = -n'(H T_bar + f) / n'Hn`` (``n'Hn > 0`` since H is positive definite),
and the bounds restrict m to ``[m_lo, m_hi]`` (eq. 34); the constrained
optimum is ``m*`` clipped to that interval.  H and f include every quadratic
term, so this is the exact optimum of the full problem.

The variants are the field's classic closed forms, methods that do not
optimise (their answers are ``feasible``, never ``optimal``), for any r and
finite bounds:

``closed-form:pott``
    A. Pott, T. Bruckmann, L. Mikelsons, "Closed-form force distribution for
    parallel wire robots", *Computational Kinematics* (Proc. 5th Int.
    Workshop), Springer 2009, pp. 25-34:
    ``T = T_m + W^+ (w - W T_m)`` with ``T_m = (t_min + t_max) / 2`` the
    middle of the bounds, the solution of ``W T = w`` nearest to ``T_m``
    (:func:`pott_closed_form`).  Guarantee: when it
    is within the bounds it is returned, verified; otherwise the method has
    no answer although the problem may well be feasible (it solves only the
    wrenches whose nearest solution to ``T_m`` is feasible, a subset of the
    feasible set), and it says so by failing: the allocator's LP then
    decides ``infeasible`` or ``failed`` (with the LP's feasible point).  Its
    tensions are affine in ``w`` and smooth in ``W``: continuous along a
    trajectory as long as it has an answer.
``closed-form:improved``
    A. Pott, "An improved force distribution algorithm for over-constrained
    cable-driven parallel robots", *Computational Kinematics* (Proc. 6th
    Int. Workshop CK2013), Mechanisms and Machine Science 15, Springer 2014,
    pp. 139-146: the closed form, and while a cable violates a bound, the
    worst one is fixed at that bound and the closed form repeated on the
    others (:func:`improved_closed_form`, at most
    r + 1 closed forms).  Guarantee: as the closed form's, on a larger set
    of wrenches; it fails when no redundancy is left.  Its tensions jump
    when the set of fixed cables changes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from taut.allocation.backends.base import CompiledTick, FixedWorkMethod, check_options
from taut.allocation.kernels import (
    FAILED,
    INFEASIBLE,
    OPTIMAL,
    lane_gradient,
    lane_interval,
    scales_into,
    tolerance_units,
)
from taut.allocation.qp_data import QPData
from taut.allocation.qr import RANK_TOL, factorize, null_direction, particular_solution, transpose_solve
from taut.allocation.result import BackendSolution, Status
from taut.allocation.tick import (
    EXTRA,
    HEAD,
    LANE,
    M_HI,
    M_LO,
    METHOD_BOUND_RTOL,
    NO_TENSIONS,
    NOT_FINITE,
    STATUS,
    M,
    begin,
    describe,
    layout,
    terms_of,
    verify,
)
from taut.errors import BackendError, UnknownBackendError
from taut.jit import inner, kernel

_OPTIONS: dict[str, type | tuple[type, ...]] = {"bound_rtol": (float, int)}


@inner
def line_optimum(T: np.ndarray, direction: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                 t_ref: np.ndarray, terms: np.ndarray, count: int, gradient: np.ndarray, Hn: np.ndarray,
                 out: np.ndarray) -> None:
    """The r = 1 optimum on the line ``T = T_bar + n m`` (eqs. 33-34), lane by lane: ``T <- T_bar + n m_opt``.

    ``J(m) = 1/2 (n'Hn) m^2 + n'(H T_bar + f) m + const`` is minimised at
    ``m* = -n'(H T_bar + f) / n'Hn`` (``n'Hn > 0``: H is positive definite),
    clipped to the interval of :func:`~taut.allocation.kernels.lane_interval`.
    A lane with ``n'Hn <= 0`` (weights that
    :func:`~taut.allocation.kernels.check_inputs` refuses) gets m* NaN and
    non-finite tensions, not an exception.  Lane b is the problem in the last index of every array; each step is a
    loop over the lanes without a branch, which numba vectorises.  Any
    factorisation that gives ``T_bar`` and the unit null vector n calls it:
    the single tick's QR with one lane (:func:`closed_form_into`), the
    batch's LU with a block of lanes.

    Parameters
    ----------
    T : (n, L) array
        ``T_bar`` on entry (N); overwritten with ``T_bar + n m_opt``, or with
        the unclipped ``T_bar + n m*`` when the interval is empty.
    direction : (n, L) array
        The unit null vector n.
    t_lo, t_hi, weights, t_ref : (n, L) arrays
        Bounds (N), cost weights c and references (N).
    terms : (k, n + 2, L) array
        ``[a_k, b_k, rho_k]`` per row.
    count : int
        Lanes to solve.
    gradient, Hn : (n, L) arrays
        Overwritten with the gradient ``H T_bar + f`` and with ``H n``.
    out : (9, L) array
        Overwritten: rows status (``OPTIMAL``, or ``INFEASIBLE`` for an empty
        interval), ``m_lo``, ``m_hi`` (N), the chosen m, the unclipped m*, the
        cable whose bound sets the clipped end (-1.0 when m* is inside the
        interval); rows 6-8 scratch.
    """
    n = T.shape[0]
    status, m_lo, m_hi, m_opt, m_free, active = out[0], out[1], out[2], out[3], out[4], out[5]
    slope, curvature = out[6], out[7]
    # The interval into rows 1 and 2 and its end cables into rows 3 and 4, read there before m and m* replace them.
    lane_interval(T, direction, t_lo, t_hi, count, out[1:7])
    lane_gradient(T, weights, t_ref, terms, count, gradient, out[8])
    # H n: the gradient's change per unit of m (the terms' targets do not enter it).
    for i in range(n):
        for b in range(count):
            Hn[i, b] = weights[i, b] * direction[i, b]
    for k in range(terms.shape[0]):
        for b in range(count):
            slope[b] = 0.0
        for i in range(n):
            for b in range(count):
                slope[b] += terms[k, i, b] * direction[i, b]
        for b in range(count):
            slope[b] *= terms[k, n + 1, b]
        for i in range(n):
            for b in range(count):
                Hn[i, b] += slope[b] * terms[k, i, b]
    for b in range(count):
        slope[b] = 0.0
        curvature[b] = 0.0
    for i in range(n):
        for b in range(count):
            slope[b] += direction[i, b] * gradient[i, b]
            curvature[b] += direction[i, b] * Hn[i, b]
    for b in range(count):
        # n'Hn > 0 for a positive definite H (check_inputs refuses weights <= 0); anything else, such as a lane
        # of a block that holds no problem, gives m* NaN and non-finite tensions, which the check reports.
        free = -slope[b] / (curvature[b] if curvature[b] > 0.0 else math.nan)
        empty = m_lo[b] > m_hi[b]
        clipped = min(max(free, m_lo[b]), m_hi[b])
        cable_lo, cable_hi = out[3, b], out[4, b]
        # No feasible m: T is the unclipped optimum of J(m) (outside the bounds, finite, flagged).
        chosen = free if empty else clipped
        side = cable_lo if free < m_lo[b] else cable_hi
        active[b] = -1.0 if empty or clipped == free else side
        status[b] = INFEASIBLE if empty else OPTIMAL
        m_opt[b] = chosen
        m_free[b] = free
    for i in range(n):
        for b in range(count):
            T[i, b] += direction[i, b] * m_opt[b]


@kernel("f2 f1 f1 f1 f1 f1 f2 f b w1 w1 w1 w2 w1")
def closed_form_into(qr: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                     t_ref: np.ndarray, terms: np.ndarray, bound_tol: float, multipliers: bool, T: np.ndarray,
                     y: np.ndarray, z: np.ndarray, work: np.ndarray,
                     scratch: np.ndarray) -> tuple[int, float, float, float, float]:
    """:func:`closed_form` with the caller's workspace, the multipliers optional (a batch needs none).

    Parameters
    ----------
    qr, w, t_lo, t_hi, weights, t_ref, terms, bound_tol, T, y, z
        As :func:`closed_form` (``y`` and ``z`` untouched without ``multipliers``).
    multipliers : bool
        Compute y and z.
    work : (3, n) array
        Scratch space.
    scratch : (>= 9,) array
        Scratch space: the output rows of the one-lane :func:`line_optimum`.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    particular_solution(qr, w, T)
    gradient = work[0]
    if n == m:
        worst = 0.0
        for i in range(n):
            worst = max(worst, t_lo[i] - T[i], T[i] - t_hi[i])
        if worst > bound_tol:
            return INFEASIBLE, math.nan, math.nan, math.nan, worst
        if multipliers:
            for i in range(n):
                z[i] = 0.0
            # a scratch row of the type of line_optimum's, so that lane_gradient has one one-lane version
            lane_gradient(T[:, None], weights[:, None], t_ref[:, None], terms[:, :, None], 1, gradient[:, None],
                          scratch[:1])
            for i in range(n):
                gradient[i] = -gradient[i]
            transpose_solve(qr, gradient, y)
        return OPTIMAL, math.nan, math.nan, math.nan, worst
    direction = work[1]
    null_direction(qr, direction)
    Hn = work[2]
    out = scratch[:9][:, None]
    line_optimum(T[:, None], direction[:, None], t_lo[:, None], t_hi[:, None], weights[:, None], t_ref[:, None],
                 terms[:, :, None], 1, gradient[:, None], Hn[:, None], out)
    m_lo, m_hi, m_opt, m_free, active = out[1, 0], out[2, 0], out[3, 0], out[4, 0], int(out[5, 0])
    if out[0, 0] == INFEASIBLE:
        return INFEASIBLE, m_lo, m_hi, m_free, m_free
    if multipliers:
        for i in range(n):
            gradient[i] += Hn[i] * m_opt
            z[i] = 0.0
        if active >= 0:
            slope = 0.0
            for i in range(n):
                slope += direction[i] * gradient[i]
            z[active] = -slope / direction[active]
            gradient[active] += z[active]
        for i in range(n):
            gradient[i] = -gradient[i]
        transpose_solve(qr, gradient, y)
    return OPTIMAL, m_lo, m_hi, m_opt, m_free


@kernel("f2 f1 f1 f1 f1 f1 f2 f w1 w1 w1")
def closed_form(qr: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                t_ref: np.ndarray, terms: np.ndarray, bound_tol: float, T: np.ndarray, y: np.ndarray,
                z: np.ndarray) -> tuple[int, float, float, float, float]:
    """The exact optimum for r = 0 and r = 1, with its KKT multipliers.

    r = 0: ``T = W^-1 w`` is the only solution of ``W T = w``; optimal when it
    is within the bounds to ``bound_tol`` N, infeasible otherwise.  r = 1: with
    ``T = T_bar + n m`` the objective is the 1-D quadratic
    ``J(m) = 1/2 (n'Hn) m^2 + n'(H T_bar + f) m + const``, minimised at
    ``m* = -n'(H T_bar + f) / n'Hn`` (``n'Hn > 0``: H is positive definite)
    and clipped to ``[m_lo, m_hi]`` (eq. 34); the cable whose bound sets the
    clipped end carries the bound multiplier (projecting
    ``H T + f + W'y + z = 0`` on n gives ``n'g + n_i z_i = 0``).

    Parameters
    ----------
    qr : (n + 2, m) array
        :func:`factorize` of W.
    w, t_lo, t_hi, weights, t_ref : arrays
        The problem.
    terms : (k, n + 2) array
        ``[a_k, b_k, rho_k]`` per row.
    bound_tol : float
        r = 0: allowed bound violation of ``W^-1 w``, N.
    T, y, z : (n,), (m,), (n,) arrays
        Overwritten: the tensions, the multipliers y of ``W T = w`` and the
        bound multipliers z, in the convention ``H T + f + W'y + z = 0``
        (z < 0 at an active lower bound).

    Returns
    -------
    (status, m_lo, m_hi, m, extra)
        Status code; for r = 1 the interval, the chosen m and, in ``extra``,
        the unclipped m (an empty interval: T is the unclipped optimum, m the
        unclipped m); for r = 0 NaN and, in ``extra``, the worst bound
        violation of ``W^-1 w`` (T is ``W^-1 w`` either way).
    """
    return closed_form_into(qr, w, t_lo, t_hi, weights, t_ref, terms, bound_tol, True, T, y, z,
                            np.empty((3, T.shape[0])), np.empty(9))


@kernel("f2 f2 f1 f1 f1 f w1")
def pott_closed_form(W: np.ndarray, qr: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray,
                     bound_tol: float, T: np.ndarray) -> tuple[int, int, float]:
    """Pott's closed form ``T = T_m + W^+ (w - W T_m)``, ``T_m = (t_lo + t_hi) / 2`` (Pott et al. 2009).

    The solution of ``W T = w`` nearest (2-norm) to the middle of the bounds,
    the bounds themselves ignored; it is an answer only when it lies within
    them (to ``bound_tol``).

    Parameters
    ----------
    W : (m, n) array
        Structure matrix.
    qr : (n + 2, m) array
        :func:`factorize` of W.
    w : (m,) array
        Wrench.
    t_lo, t_hi : (n,) arrays
        Finite bounds, N.
    bound_tol : float
        Allowed bound violation, N.
    T : (n,) array
        Overwritten with the closed form (whether or not within the bounds).

    Returns
    -------
    (status, cable, violation)
        ``OPTIMAL`` (within the bounds) or ``INFEASIBLE`` (outside: the
        method has no answer), the worst cable and its violation, N;
        ``FAILED`` and the cable when a bound is infinite (no middle).
    """
    m, n = W.shape
    for j in range(n):
        if not (math.isfinite(t_lo[j]) and math.isfinite(t_hi[j])):
            return FAILED, j, math.inf
    residual = np.empty(m)
    for i in range(m):
        total = w[i]
        for j in range(n):
            total -= W[i, j] * 0.5 * (t_lo[j] + t_hi[j])
        residual[i] = total
    particular_solution(qr, residual, T)
    worst, cable = 0.0, -1
    for j in range(n):
        T[j] += 0.5 * (t_lo[j] + t_hi[j])
        excess = max(t_lo[j] - T[j], T[j] - t_hi[j])
        if excess > worst:
            worst, cable = excess, j
    return (OPTIMAL if worst <= bound_tol else INFEASIBLE), cable, worst


@kernel("f2 f1 f1 f1 f w1 wi1")
def improved_closed_form(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, bound_tol: float,
                         T: np.ndarray, fixed: np.ndarray) -> tuple[int, int, float]:
    """Pott's improved closed form (Pott 2013): the closed form, fixing the worst cable at its bound until feasible.

    Start with every cable free; take Pott's closed form on the free cables
    (``T_f = T_m,f + W_f^+ (w' - W_f T_m,f)`` with ``w'`` the wrench minus
    the fixed cables' share); if some free cable violates a bound, fix the
    one with the largest violation (N) at that bound and repeat.  Each step
    removes one cable, so there are at most ``r + 1`` closed forms; with
    fewer free cables than wrench rows, or a rank-deficient ``W_f``, the
    method has no answer.

    Parameters
    ----------
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Finite bounds, N.
    bound_tol : float
        Allowed bound violation, N.
    T : (n,) array
        Overwritten with the last iterate.
    fixed : (n,) int array
        Overwritten: 0 for a free cable, -1 fixed at its lower bound, +1 at its upper bound.

    Returns
    -------
    (status, steps, violation)
        ``OPTIMAL`` (within the bounds), ``INFEASIBLE`` (no redundancy left)
        or ``FAILED`` (a rank-deficient ``W_f``, or an infinite bound: no
        middle); the number of cables fixed; the worst violation of the last
        iterate, N.
    """
    m, n = W.shape
    for j in range(n):
        if not (math.isfinite(t_lo[j]) and math.isfinite(t_hi[j])):
            return FAILED, 0, math.inf
    wrench = w.copy()
    for j in range(n):
        fixed[j] = 0
    steps = 0
    while True:
        free = 0
        for j in range(n):
            if fixed[j] == 0:
                free += 1
        if free < m:
            return INFEASIBLE, steps, math.inf
        sub = np.empty((m, free))
        index = np.empty(free, dtype=np.int64)
        k = 0
        for j in range(n):
            if fixed[j] == 0:
                index[k] = j
                for i in range(m):
                    sub[i, k] = W[i, j]
                k += 1
        qr = np.empty((free + 2, m))
        if not factorize(sub, qr) > RANK_TOL:
            return FAILED, steps, math.inf
        residual = np.empty(m)
        for i in range(m):
            total = wrench[i]
            for k in range(free):
                j = index[k]
                total -= sub[i, k] * 0.5 * (t_lo[j] + t_hi[j])
            residual[i] = total
        step = np.empty(free)
        particular_solution(qr, residual, step)
        worst, cable, side = 0.0, -1, 0
        for k in range(free):
            j = index[k]
            T[j] = 0.5 * (t_lo[j] + t_hi[j]) + step[k]
            if t_lo[j] - T[j] > worst:
                worst, cable, side = t_lo[j] - T[j], j, -1
            if T[j] - t_hi[j] > worst:
                worst, cable, side = T[j] - t_hi[j], j, 1
        if worst <= bound_tol:
            return OPTIMAL, steps, worst
        T[cable] = t_lo[cable] if side < 0 else t_hi[cable]
        fixed[cable] = side
        for i in range(m):
            wrench[i] -= W[i, cable] * T[cable]
        steps += 1


@kernel("f2 f1 f1 f1 f2 f1 f f c1 w1 w1 w1")
def closed_form_tick(W: np.ndarray, w: np.ndarray, t_min: np.ndarray, t_max: np.ndarray, terms: np.ndarray,
                     term_a: np.ndarray, term_b: float, rho: float, ws: np.ndarray, final: np.ndarray, y: np.ndarray,
                     z: np.ndarray) -> int:
    """A whole allocation tick with the closed form as its method, in one compiled call (:mod:`taut.allocation.tick`).

    Step 1 (:func:`taut.allocation.tick.begin`), :func:`closed_form_into` on
    the tick's bounds (r = 0 with the workspace's ``METHOD_BOUND_RTOL``), and step 3
    (the verification, the objective and the previous tensions; the interval
    of m and m are the closed form's own).

    Parameters
    ----------
    W, w, t_min, t_max, terms, term_a, term_b, rho, ws
        As :func:`taut.allocation.tick.prepare_tick`.
    final : (n,) array
        Overwritten with the checked tensions, N.
    y, z : (m,), (n,) arrays
        Overwritten with the multipliers.

    Returns
    -------
    int
        ``-code`` for a failed check of step 1, else ``PASSED``,
        ``FAILED_CHECK``, ``NOT_FINITE`` or ``NO_TENSIONS`` (an empty interval
        of m) of :mod:`taut.allocation.tick`; the closed form's code is in
        ``STATUS``, :func:`closed_form`'s ``extra`` in ``EXTRA``.
    """
    code = begin(W, w, t_min, t_max, terms, term_a, term_b, rho, ws)
    if code != 0:
        return -code
    m, n = W.shape
    _, _, vectors0, qr0, lower0, upper0, _, _, work0, prev0, _ = layout(m, n)
    weights, t_ref = ws[vectors0 + 2 * n:vectors0 + 3 * n], ws[vectors0 + 3 * n:qr0]
    qr = ws[qr0:lower0].reshape((n + 2, m))
    t_lo, t_hi = ws[lower0 + m:lower0 + m + n], ws[upper0 + m:upper0 + m + n]
    work = ws[work0:prev0].reshape((4, n))
    scratch = ws[LANE:HEAD]
    bound_tol = ws[METHOD_BOUND_RTOL] * tolerance_units(*scales_into(W, w, t_lo, t_hi, scratch))[1] if n == m else 0.0
    T = work[3]
    status, m_lo, m_hi, m_opt, extra = closed_form_into(qr, w, t_lo, t_hi, weights, t_ref, terms_of(ws), bound_tol,
                                                        True, T, y, z, work, scratch)
    ws[STATUS] = status
    ws[M_LO] = m_lo
    ws[M_HI] = m_hi
    ws[M] = m_opt
    ws[EXTRA] = extra
    if status == INFEASIBLE and n > m:
        return NO_TENSIONS
    code = verify(ws, T, final)
    if code != NOT_FINITE:
        describe(ws, final, False)
    return code


class ClosedFormBackend(FixedWorkMethod, CompiledTick):
    """Exact solution of :class:`QPData` for redundancy 0 or 1.

    The allocator runs it as one compiled call per tick
    (:func:`closed_form_tick`, through :meth:`tick` and :meth:`claim`); its
    :meth:`solve` is the same closed form on a :class:`QPData`.

    Parameters
    ----------
    bound_rtol : float
        r = 0 only: how far ``W^-1 w`` may lie outside the bounds and count
        as within them (:class:`~taut.allocation.backends.base.FixedWorkMethod`).
    """

    name = "closed-form"

    def solve(self, qp: QPData) -> BackendSolution:
        n, m_rows = qp.n, qp.m
        redundancy = n - m_rows
        if redundancy > 1:
            return BackendSolution(None, Status.FAILED, f"closed-form supports r <= 1, got r = {redundancy}")
        bound_tol = self.bound_tolerance(qp) if redundancy == 0 else 0.0
        tensions, y, z = np.empty(n), np.empty(m_rows), np.empty(n)
        status, m_lo, m_hi, m, extra = closed_form(
            qp.qr, qp.w, qp.t_lo, qp.t_hi, qp.weights, qp.t_ref, qp.terms, bound_tol, tensions, y, z)
        return _claim(redundancy, status, m_lo, m_hi, m, extra, tensions, y, z)

    #: One allocation tick in one compiled call (the allocator writes this back-end's ``bound_rtol`` into the
    #: workspace's ``METHOD_BOUND_RTOL``).
    tick = staticmethod(closed_form_tick)
    tick_redundancy = 1

    @staticmethod
    def claim(redundancy: int, ws: np.ndarray, tensions: np.ndarray, y: np.ndarray,
              z: np.ndarray) -> BackendSolution:
        return _claim(redundancy, int(ws[STATUS]), float(ws[M_LO]), float(ws[M_HI]), float(ws[M]),
                      float(ws[EXTRA]), tensions, y, z)


def _claim(redundancy: int, status: int, m_lo: float, m_hi: float, m: float, extra: float, tensions: np.ndarray,
           y: np.ndarray, z: np.ndarray) -> BackendSolution:
    """The back-end's answer from the closed form's figures (:func:`closed_form`)."""
    if redundancy == 0:
        if status == INFEASIBLE:
            return BackendSolution(tensions, Status.INFEASIBLE,
                                   f"W^-1 w violates the bounds by {extra:.3g} N (r = 0: no other solution)")
        return BackendSolution(tensions, Status.OPTIMAL, "r = 0: T = W^-1 w", eq_multipliers=y, bound_multipliers=z)
    if status == INFEASIBLE:
        return BackendSolution(None, Status.INFEASIBLE, f"empty interval of m: [{m_lo:.6g}, {m_hi:.6g}]",
                               info={"m_interval": (m_lo, m_hi)})
    return BackendSolution(tensions, Status.OPTIMAL, "r = 1: 1-D quadratic in m clipped to its interval",
                           eq_multipliers=y, bound_multipliers=z,
                           info={"m_interval": (m_lo, m_hi), "m": m, "m_unconstrained": extra})


class PottClosedForm(FixedWorkMethod):
    """Pott's closed form ``T = T_m + W^+ (w - W T_m)`` (Pott et al. 2009; module docstring): feasible or no answer.

    Parameters
    ----------
    bound_rtol : float
        How far the closed form may lie outside the bounds and count as within
        them (:class:`~taut.allocation.backends.base.FixedWorkMethod`).
    """

    name = "closed-form:pott"

    def solve(self, qp: QPData) -> BackendSolution:
        tensions = np.empty(qp.n)
        status, cable, excess = pott_closed_form(qp.W, qp.qr, qp.w, qp.t_lo, qp.t_hi,
                                                         self.bound_tolerance(qp), tensions)
        if status == OPTIMAL:
            return BackendSolution(tensions, Status.FEASIBLE, "Pott's closed form T = T_m + W^+ (w - W T_m) is "
                                                              "within the bounds")
        if status == FAILED:
            return BackendSolution(None, Status.FAILED, f"Pott's closed form needs finite bounds (cable {cable})")
        return BackendSolution(None, Status.FAILED,
                               f"Pott's closed form leaves cable {cable}'s bounds by {excess:.3g} N: the method has "
                               f"no answer here (this does not mean the problem is infeasible)")


class ImprovedClosedForm(FixedWorkMethod):
    """Pott's improved closed form (Pott 2013; module docstring): feasible or no answer.

    Parameters
    ----------
    bound_rtol : float
        As :class:`PottClosedForm`.
    """

    name = "closed-form:improved"

    def solve(self, qp: QPData) -> BackendSolution:
        tensions, fixed = np.empty(qp.n), np.empty(qp.n, dtype=np.int64)
        status, steps, excess = improved_closed_form(qp.W, qp.w, qp.t_lo, qp.t_hi,
                                                             self.bound_tolerance(qp), tensions, fixed)
        info = {"fixed_lower": np.flatnonzero(fixed < 0).tolist(), "fixed_upper": np.flatnonzero(fixed > 0).tolist()}
        if status == OPTIMAL:
            return BackendSolution(tensions, Status.FEASIBLE, f"improved closed form within the bounds after fixing "
                                                              f"{steps} cable(s) at a bound", info=info)
        if status == INFEASIBLE:
            why = f"no redundancy left after fixing {steps} cable(s) at their bounds"
        elif steps == 0 and not np.isfinite(excess) and not (np.all(np.isfinite(qp.t_lo))
                                                             and np.all(np.isfinite(qp.t_hi))):
            why = "it needs finite bounds"
        else:
            why = f"the free cables' structure matrix is rank deficient after fixing {steps} cable(s)"
        return BackendSolution(None, Status.FAILED, f"the improved closed form has no answer: {why} (this does not "
                                                    f"mean the problem is infeasible)", info=info)


#: The classes of the variants of ``closed-form``.
VARIANTS: dict[str, type[PottClosedForm] | type[ImprovedClosedForm]] = {"pott": PottClosedForm,
                                                                       "improved": ImprovedClosedForm}


def variant_error(variant: str) -> BackendError:
    """Why ``closed-form:<variant>`` does not exist.

    Parameters
    ----------
    variant : str
        The name after ``closed-form:``.

    Returns
    -------
    BackendError
        An :class:`~taut.errors.UnknownBackendError` listing the variants.
    """
    return UnknownBackendError(f"closed-form has no variant {variant!r}; its variants are {sorted(VARIANTS)} "
                               f"(and 'closed-form' itself, the exact optimum for r <= 1)")


def make_backend(variant: str | None, options: dict[str, Any],
                 time_limit: float = 1.0) -> ClosedFormBackend | PottClosedForm | ImprovedClosedForm:
    """Registry hook: ``closed-form`` (exact, r <= 1) or ``closed-form:pott`` / ``:improved``; option ``bound_rtol``.

    Parameters
    ----------
    variant : str or None
        None, ``"pott"`` or ``"improved"``.
    options : dict
        ``{"bound_rtol": float}``.
    time_limit : float
        Unused: a closed form does a fixed amount of work.
    """
    name = "closed-form" if variant is None else f"closed-form:{variant}"
    check_options(name, options, _OPTIONS)
    if variant is None:
        return ClosedFormBackend(**options)
    return VARIANTS[variant](**options)
