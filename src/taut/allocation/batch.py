"""Exact allocation of many same-shape problems at once (r = 0 and r = 1).

``allocate_batch`` solves K problems ``min 1/2 T'HT + f'T, W_k T = w_k,
t_lo <= T <= t_hi`` with the closed forms of
:mod:`taut.allocation.backends.closed_form`: ``T = W^-1 w`` for r = 0 and the
1-D quadratic in the null-space variable m clipped to its interval (eqs.
31-34) for r = 1, and verifies each answer with the allocator's own check
(:func:`~taut.allocation.kernels.lane_check`, the tolerances of
:mod:`taut.allocation.verify`), all in one compiled call.

Only the factorisation differs from a single tick's, because its job
differs: a tick factorises one W (a column-pivoted Householder QR of ``W'``,
which also gives the multipliers and the rank test), the batch factorises
many.  For r = 1 it takes ``T_bar`` and the null vector from Gaussian
elimination with partial pivoting on :data:`LANES` problems side by side
(:func:`lane_lines`), with the loop over the problems innermost, which numba
vectorises, and less arithmetic than a QR and its two applications of Q; the
line ``T_bar + n m``, its interval, the 1-D optimum
(:func:`~taut.allocation.backends.closed_form.line_optimum`) and the check
(:func:`~taut.allocation.kernels.lane_check`) are the tick's own kernels,
which are written lane by lane and run on the same block of lanes (the tick
calls them with one).  A problem whose LU is not clearly well
conditioned (:data:`LU_RATIO_TOL`) or might fail the QR's rank test
(:data:`QR_RATIO_MARGIN`, a lower bound on the QR's estimate from the LU:
:func:`lane_lines`) and every r = 0 problem take the tick's QR path, with its
rank test, so rank-deficient problems are FAILED as per call.  The two
factorisations agree to the rounding of a backward-stable solve
(``tests/test_batch.py`` derives the bound).

Status codes (``BatchAllocation.status``): see :data:`STATUS_CODES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from taut.allocation import kernels
from taut.allocation.backends.closed_form import closed_form_into, line_optimum
from taut.allocation.kernels import check_tensions_into, lane_check, lane_scales, scales_into, tolerance_units
from taut.allocation.qr import RANK_TOL, factorize, null_sign
from taut.allocation.result import Status
from taut.allocation.verify import RTOL_BOUND, RTOL_RESIDUAL
from taut.errors import ProblemError, UnsupportedProblemError
from taut.jit import inner, kernel
from taut.typing import FloatArray

#: ``BatchAllocation.status[k]`` indexes this tuple.
STATUS_CODES: tuple[Status, ...] = (Status.OPTIMAL, Status.INFEASIBLE, Status.INACCURATE, Status.FAILED)
OPTIMAL, INFEASIBLE, INACCURATE, FAILED = range(4)


@dataclass(frozen=True)
class BatchAllocation:
    """Results of :func:`allocate_batch` for K problems.

    Parameters
    ----------
    tensions : (K, n) array
        Optimal tensions in N where ``status == 0``; for infeasible problems the
        r = 0 solution ``W^-1 w`` or (r = 1) the unclipped optimum of J(m)
        (outside the bounds, finite, flagged); 0 where ``status == FAILED``.
    status : (K,) int64 array
        Index into :data:`STATUS_CODES`: 0 optimal, 1 infeasible, 2 inaccurate
        (residual check failed), 3 failed (W rank deficient).
    wrench_residual : (K,) array
        ``||W_k T_k - w_k||_inf``.
    bound_violation : (K,) array
        Worst violation of the bounds in N (0 within bounds).
    m_lo, m_hi, m : (K,) arrays or None
        r = 1 only: interval of the null-space variable (eq. 34, ``m_lo > m_hi``
        when empty) and the chosen m.
    """

    tensions: FloatArray
    status: np.ndarray
    wrench_residual: FloatArray
    bound_violation: FloatArray
    m_lo: FloatArray | None = None
    m_hi: FloatArray | None = None
    m: FloatArray | None = None

    @property
    def feasible(self) -> np.ndarray:
        """(K,) bool: a T within the bounds exists (optimal or inaccurate)."""
        return (self.status == OPTIMAL) | (self.status == INACCURATE)

    def statuses(self) -> list[Status]:
        """The status codes as :class:`Status` values."""
        return [STATUS_CODES[code] for code in self.status]


def _per_cable(name: str, value: ArrayLike | None, default: float, n: int, K: int) -> tuple[FloatArray, FloatArray]:
    """A scalar, (n,) or (K, n) argument as given (to check its values once) and as a (K, n) array (a view)."""
    array = np.asarray(default if value is None else value, dtype=float)
    if array.ndim == 0 or array.shape == (n,):
        return array, np.broadcast_to(array, (K, n))
    if array.shape == (K, n):
        return array, array
    raise ProblemError(f"{name} must be a scalar, ({n},) or ({K}, {n}), got shape {array.shape}")


def _terms(term_a: ArrayLike | None, term_b: ArrayLike | None, rho: ArrayLike, n: int,
           K: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quadratic terms as (K, q, n), (K, q) and (q,) arrays: rows a, targets b, weights rho (q may be 0)."""
    if term_a is None:
        if term_b is not None:
            raise ProblemError("term_b given without term_a")
        return np.zeros((K, 0, n)), np.zeros((K, 0)), np.zeros(0)
    a = np.asarray(term_a, dtype=float)
    b = np.asarray(term_b, dtype=float) if term_b is not None else None
    if a.shape == (K, n):
        a = a[:, None, :]
    if a.ndim != 3 or a.shape[0] != K or a.shape[2] != n:
        raise ProblemError(f"term_a must have shape ({K}, {n}) or ({K}, q, {n}), got {a.shape}")
    q = a.shape[1]
    if b is None:
        raise ProblemError("term_a given without term_b")
    if b.shape == (K,) and q == 1:
        b = b[:, None]
    if b.shape != (K, q):
        raise ProblemError(f"term_b must have shape ({K},) or ({K}, {q}), got {b.shape}")
    rho_array = np.broadcast_to(np.asarray(rho, dtype=float), (q,)) if np.ndim(rho) <= 1 else None
    if rho_array is None:
        raise ProblemError(f"rho must be a scalar or have shape ({q},), got {np.shape(rho)}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and np.all(np.isfinite(rho_array))):
        raise ProblemError("term_a, term_b and rho must be finite")
    if np.any(rho_array < 0.0):
        raise ProblemError("rho must be >= 0")
    return a, b, rho_array



#: Problems factorised together, one per lane (the inner loops run over the lanes, which numba vectorises).
LANES = 32
#: The ratio ``min |U_jj| / max |U_ij|`` of the LU a problem must exceed to take the LU path (its inverse is a
#: lower bound on ``kappa(U)``); at or below it the problem takes the pivoted QR.
LU_RATIO_TOL = 1e-6
#: The factor by which the lanes' lower bound on the QR's rank estimate must exceed
#: :data:`~taut.allocation.qr.RANK_TOL` for the LU path, so that the QR's rank test would accept every
#: problem the lanes accept despite the rounding of both (relative, about ``kappa(W) 2^(m-1) n eps``, below
#: 1e-3 at the test's ``kappa = 1e10``).
QR_RATIO_MARGIN = 10.0


@inner
def lane_lines(W: np.ndarray, w: np.ndarray, count: int, order: np.ndarray, A: np.ndarray, inverse: np.ndarray,
               particular: np.ndarray, null: np.ndarray, lane: np.ndarray) -> None:
    """``T_bar = W^+ w`` and the unit null vector n of ``count`` problems of r = 1 at once, one per lane.

    Gaussian elimination on each ``W_k'`` (n x m) with partial pivoting over
    its rows, the cables (at step j the cable with the largest remaining
    entry, so ``|L| <= 1``): ``W_k'[order] = L U``.  It splits the cables into
    m basic ones and the free one ``order[m]``.  With ``z = T[order]``,
    ``W T = w`` reads ``U'L'z = w``: ``U'u = w`` and ``L_1'z_B = u`` with
    ``z_free = 0`` give a solution ``T_p``, and ``L_1'z_B = -l`` with
    ``z_free = 1`` (l the free row of L) spans the kernel (the vector of
    signed m x m minors of W divided by the free cable's minor: Cramer's
    rule).  n is that vector normalised, and ``T_bar = T_p - n (n'T_p)`` is the
    minimum-norm solution (eq. 32): the line ``T_bar + n m`` in the single
    tick's parametrisation once :func:`batch_closed_form` has signed n.  The
    problems sit side by side (the last axis of every array is the lane), so
    each step is a loop over the lanes with no branch that depends on a lane,
    which numba vectorises.  A row exchange is the one step whose addresses
    differ by lane (each lane's pivot row); it too runs with the lanes
    innermost, one column of every lane per loop.

    Parameters
    ----------
    W, w : (m, m + 1, LANES), (m, LANES) arrays
        The lanes' structure matrices and wrenches.
    count : int
        Lanes to factorise.
    order : (m + 1, LANES) int array
        Overwritten: ``order[j, b]``, the cable of row j of lane b.
    A, inverse : (m + 2, m, LANES), (m, LANES) arrays
        Scratch: the lanes' L and U with ``w'`` below them, the reciprocals of U's diagonal.
    particular, null : (m + 1, LANES) arrays
        Overwritten with ``T_bar`` (N) and n (unsigned), cable ``order[j, b]`` in row j.
    lane : (9, LANES) array
        Overwritten: row 0 is 1.0 for a lane whose LU is accepted, else 0.0;
        rows 1-8 scratch.

    Notes
    -----
    A lane is accepted when its result is finite and two tests pass.

    * ``min_j |U_jj| > LU_RATIO_TOL max_ij |U_ij|``: since
      ``||U||_2 >= max |U_ij|`` and ``||U^-1||_2 >= max_j |(U^-1)_jj| =
      1 / min_j |U_jj|``, ``max |U_ij| / min |U_jj|`` is a lower bound on
      ``kappa_2(U)``, so a lane whose U is known to be worse conditioned than
      ``1 / LU_RATIO_TOL`` takes the QR.  Unlike the ratio of the pivots
      alone it sees rows of W of very different scale (``W = [[1, 0, .5],
      [s, 1, .5 s]]`` has ``U = [[1, s], [0, 1]]``: pivots 1 and 1, but
      ``kappa(W) ~ s^2``).
    * The QR's rank test would pass.  The pivoted QR ``W'P = QR`` has
      ``|R_11| >= ... >= |R_mm|``, ``|R_11|`` the largest row norm of W and
      ``prod_j |R_jj| = sqrt(det(W W')) = prod_j |U_jj| |z|`` (``W W' = U'L'LU``
      and ``det(L'L) = 1 + |L_1^-T l|^2 = |z|^2``, Cauchy-Binet), so
      ``|R_mm| / |R_11| >= prod_j (|U_jj| / |R_11|) |z|``.  A lane is accepted
      only where that lower bound exceeds ``QR_RATIO_MARGIN * RANK_TOL``:
      the first test bounds ``kappa(U)`` from below only (at ``s = 1e5`` above
      it passes while the QR's estimate is 9e-11), this one makes every lane
      the LU accepts one the tick's rank test accepts, so the batch is FAILED
      exactly where a call is.
    """
    m = W.shape[0]
    n = m + 1
    largest, smallest, best, scale, along, total = lane[1], lane[2], lane[3], lane[4], lane[5], lane[6]
    head, volume = lane[7], lane[8]
    for b in range(count):
        scale[b] = 0.0
    for j in range(n):
        for i in range(m):
            for b in range(count):
                A[j, i, b] = W[i, j, b]
                scale[b] = max(scale[b], abs(A[j, i, b]))
        for b in range(count):
            order[j, b] = j
    for i in range(m):
        for b in range(count):
            A[n, i, b] = w[i, b]
    # |R_11|, the largest row norm of W, with the entries divided by the largest first (no overflow at any scale).
    for b in range(count):
        along[b] = 1.0 / scale[b] if scale[b] > 0.0 else 0.0
        head[b] = 0.0
    for i in range(m):
        for b in range(count):
            total[b] = 0.0
        for j in range(n):
            for b in range(count):
                total[b] += (A[j, i, b] * along[b]) ** 2
        for b in range(count):
            head[b] = max(head[b], total[b])
    for b in range(count):
        size = scale[b] * math.sqrt(head[b])
        head[b] = 1.0 / size if size > 0.0 else 0.0      # 1 / |R_11|; 0 makes the bound 0 for a zero W
        largest[b], smallest[b], volume[b] = 0.0, math.inf, 1.0
    for j in range(m):
        # Partial pivoting per lane: the cable with the largest remaining entry, swapped into row j.
        for b in range(count):
            best[b], scale[b] = j, abs(A[j, j, b])
        for p in range(j + 1, n):
            for b in range(count):
                size = abs(A[p, j, b])
                best[b] = p if size > scale[b] else best[b]
                scale[b] = max(scale[b], size)
        for i in range(m):
            for b in range(count):
                pivot = int(best[b])
                A[j, i, b], A[pivot, i, b] = A[pivot, i, b], A[j, i, b]
        for b in range(count):
            pivot = int(best[b])
            order[j, b], order[pivot, b] = order[pivot, b], order[j, b]
        for i in range(j, m):                # row j of U is final now
            for b in range(count):
                largest[b] = max(largest[b], abs(A[j, i, b]))
        for b in range(count):
            size = abs(A[j, j, b])
            smallest[b] = min(smallest[b], size)
            volume[b] *= size * head[b]
            # A zero pivot rejects the lane (its ratio is 0); 1 keeps the arithmetic finite meanwhile.
            inverse[j, b] = 1.0 / (A[j, j, b] if size > 0.0 else 1.0)
        # Row n, w' (never a pivot), is eliminated with the others: its multipliers solve U'u = w.
        for p in range(j + 1, n + 1):
            for b in range(count):
                A[p, j, b] *= inverse[j, b]
            for i in range(j + 1, m):
                for b in range(count):
                    A[p, i, b] -= A[p, j, b] * A[j, i, b]
    for b in range(count):
        particular[m, b] = 0.0
        null[m, b] = 1.0
    for i in range(m - 1, -1, -1):           # L_1'z_B = u and L_1'z_B = -l, L_1' unit upper triangular
        for b in range(count):
            particular[i, b] = A[n, i, b]
            null[i, b] = -A[m, i, b]
        for k in range(i + 1, m):
            for b in range(count):
                particular[i, b] -= A[k, i, b] * particular[k, b]
                null[i, b] -= A[k, i, b] * null[k, b]
    # n = z / |z|, signed by batch_closed_form in the cables' order.
    for b in range(count):
        scale[b] = 0.0
    for i in range(n):
        for b in range(count):
            scale[b] += null[i, b] * null[i, b]
    for b in range(count):
        length = math.sqrt(max(scale[b], 1.0))              # |z| >= 1 (z_free = 1), the max only for a NaN
        volume[b] *= length
        scale[b] = 1.0 / length
        along[b] = 0.0
    for i in range(n):
        for b in range(count):
            null[i, b] *= scale[b]
            along[b] += null[i, b] * particular[i, b]
    for b in range(count):
        total[b] = along[b]
    for i in range(n):
        for b in range(count):
            particular[i, b] -= along[b] * null[i, b]
            total[b] += particular[i, b]
    for b in range(count):
        good = (smallest[b] > LU_RATIO_TOL * largest[b] and volume[b] > QR_RATIO_MARGIN * RANK_TOL
                and math.isfinite(total[b]))
        lane[0, b] = 1.0 if good else 0.0


@inner
def problem_closed_form(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                        t_ref: np.ndarray, terms: np.ndarray, rtol_residual: float, rtol_bound: float,
                        qr: np.ndarray, y: np.ndarray, multipliers: np.ndarray, work: np.ndarray, T: np.ndarray,
                        figures: np.ndarray, scratch: np.ndarray) -> int:
    """One problem the single tick's way: the pivoted QR with its rank test, the closed form and the check.

    Parameters
    ----------
    W, w, t_lo, t_hi, weights, t_ref, terms, rtol_residual, rtol_bound
        The problem and the tolerances (as :func:`batch_closed_form`'s, one problem's rows).
    qr, y, multipliers, work : arrays
        Scratch: (n + 2, m), (m,), (n,), (3, n).
    T : (n,) array
        Overwritten with the tensions (0 for a rank-deficient W).
    figures : (5,) array
        Overwritten: residual, violation, ``m_lo``, ``m_hi``, m (NaN where they do not apply).
    scratch : (9,) array
        Scratch of the scales, the closed form and the check.

    Returns
    -------
    int
        The status code (:data:`STATUS_CODES`).
    """
    n = T.shape[0]
    ratio = factorize(W, qr)
    if not ratio > RANK_TOL:
        for i in range(n):
            T[i] = 0.0
        for i in range(5):
            figures[i] = math.nan
        return FAILED
    residual_unit, tension_unit = tolerance_units(*scales_into(W, w, t_lo, t_hi, scratch))
    bound_tol = rtol_bound * tension_unit
    code, low, high, chosen, _ = closed_form_into(qr, w, t_lo, t_hi, weights, t_ref, terms, bound_tol, False, T, y,
                                                  multipliers, work, scratch)
    scratch[7] = rtol_residual * residual_unit
    scratch[8] = bound_tol
    res, vio, _, passed, _, _ = check_tensions_into(W, w, t_lo, t_hi, T, scratch[7:8], scratch[8:9], rtol_residual,
                                                    rtol_bound, scratch)
    figures[0], figures[1], figures[2], figures[3], figures[4] = res, vio, low, high, chosen
    if code == kernels.INFEASIBLE:
        return INFEASIBLE
    return OPTIMAL if passed else INACCURATE


@kernel("f3 f2 f2 f2 f2 f2 f3 f2 f1 f f w2 wi1 w1 w1 w1 w1 w1")
def batch_closed_form(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                      t_ref: np.ndarray, term_a: np.ndarray, term_b: np.ndarray, rho: np.ndarray,
                      rtol_residual: float, rtol_bound: float, tensions: np.ndarray, status: np.ndarray,
                      residual: np.ndarray, violation: np.ndarray, m_lo: np.ndarray, m_hi: np.ndarray,
                      m_chosen: np.ndarray) -> None:
    """The closed form and the check on K problems of one shape, :data:`LANES` at a time, in one compiled call.

    Each block of problems is copied into lane-major arrays (the problem the
    last index; the quadratic terms also for r = 0, where the QR path reads
    its problem's lane) and, for r = 1, factorised by :func:`lane_lines`; n is signed
    by :func:`~taut.allocation.qr.null_sign`, the rule of
    :func:`~taut.allocation.qr.null_direction`, in the cables' order (its
    tie-break is by cable index; ``T_bar`` does not depend on it).  Then the
    single tick's kernels run on the whole block, one call each:
    :func:`~taut.allocation.kernels.lane_scales` (the tolerances'
    magnitudes), :func:`~taut.allocation.backends.closed_form.line_optimum`
    (the interval of m and the 1-D optimum) and
    :func:`~taut.allocation.kernels.lane_check`.  A problem whose LU is
    accepted takes those answers; any other (r = 0, an LU that
    :func:`lane_lines` rejects, a non-finite result) takes the single tick's
    path, :func:`problem_closed_form`: the pivoted QR with its rank test and
    :func:`~taut.allocation.backends.closed_form.closed_form_into`.

    Parameters
    ----------
    W, w : (K, m, n), (K, m) arrays
        Structure matrices and wrenches.
    t_lo, t_hi, weights, t_ref : (K, n) arrays
        Bounds (N), cost weights and references (broadcast views are fine).
    term_a, term_b, rho : (K, q, n), (K, q), (q,) arrays
        The quadratic terms ``1/2 rho_p (a_p . T - b_p)^2`` of each problem (q may be 0).
    rtol_residual, rtol_bound : float
        The allocator's verification tolerances.
    tensions : (K, n) array
        Overwritten: the tensions (0 for a rank-deficient W).
    status : (K,) int array
        Overwritten with codes indexing :data:`STATUS_CODES`.
    residual, violation, m_lo, m_hi, m_chosen : (K,) arrays
        Overwritten: wrench residual, bound violation, and for r = 1 the
        interval of m and the chosen m (NaN for r = 0).
    """
    K, m, n = W.shape
    q = rho.shape[0]
    lanes = n == m + 1
    W_lanes, w_lanes = np.empty((m, n, LANES)), np.empty((m, LANES))
    vectors = np.empty((8, n, LANES))
    lower, upper, cost, reference, T, direction, gradient, Hn = (vectors[0], vectors[1], vectors[2], vectors[3],
                                                                 vectors[4], vectors[5], vectors[6], vectors[7])
    terms = np.empty((q, n + 2, LANES))
    optimum, magnitudes, tolerance, check = np.empty((9, LANES)), np.empty((4, LANES)), np.empty((2, LANES)), \
        np.empty((7, LANES))
    order = np.empty((n, LANES), dtype=np.int64)
    A = np.empty((n + 1, m, LANES))
    inverse = np.empty((m, LANES))
    particular = np.empty((n, LANES))
    null = np.empty((n, LANES))
    lane = np.empty((9, LANES))
    qr = np.empty((n + 2, m))
    y = np.empty(m)
    multipliers = np.empty(n)
    work = np.empty((3, n))
    figures = np.empty(5)
    scratch = np.empty(9)
    for p in range(q):
        for b in range(LANES):
            terms[p, n + 1, b] = rho[p]
    # Bounds, weights and references given once for all problems (broadcast views) fill the lanes once.
    shared = t_lo.strides[0] == 0 and t_hi.strides[0] == 0 and weights.strides[0] == 0 and t_ref.strides[0] == 0
    for first in range(0, K, LANES):
        count = min(LANES, K - first)
        used = False
        # Into the lanes entry by entry, the lanes innermost: each loop streams into one row of lanes.
        for p in range(q):
            for j in range(n):
                for b in range(count):
                    terms[p, j, b] = term_a[first + b, p, j]
            for b in range(count):
                terms[p, n, b] = term_b[first + b, p]
        if lanes:
            for i in range(m):
                for j in range(n):
                    for b in range(count):
                        W_lanes[i, j, b] = W[first + b, i, j]
                for b in range(count):
                    w_lanes[i, b] = w[first + b, i]
            if first == 0 or not shared:
                for j in range(n):
                    for b in range(count):
                        k = first + b
                        lower[j, b], upper[j, b], cost[j, b], reference[j, b] = t_lo[k, j], t_hi[k, j], \
                            weights[k, j], t_ref[k, j]
            lane_lines(W_lanes, w_lanes, count, order, A, inverse, particular, null, lane)
            for b in range(count):
                # a block whose every problem takes the QR path skips the lane kernels
                used = used or lane[0, b] == 1.0
        if used:
            for b in range(count):
                for j in range(n):
                    T[order[j, b], b] = particular[j, b]
                    direction[order[j, b], b] = null[j, b]
                sign = null_sign(direction[:, b])
                for j in range(n):
                    direction[j, b] *= sign
            lane_scales(W_lanes, w_lanes, lower, upper, count, magnitudes)
            for b in range(count):
                residual_unit, tension_unit = tolerance_units(magnitudes[0, b], magnitudes[1, b], magnitudes[2, b])
                tolerance[0, b] = rtol_residual * residual_unit
                tolerance[1, b] = rtol_bound * tension_unit
            line_optimum(T, direction, lower, upper, cost, reference, terms, count, gradient, Hn, optimum)
            lane_check(W_lanes, w_lanes, lower, upper, T, tolerance[0], tolerance[1], rtol_residual, rtol_bound, count,
                       check)
        for b in range(count):
            k = first + b
            if used and lane[0, b] == 1.0:
                for j in range(n):
                    tensions[k, j] = T[j, b]
                residual[k], violation[k] = check[0, b], check[1, b]
                m_lo[k], m_hi[k], m_chosen[k] = optimum[1, b], optimum[2, b], optimum[3, b]
                if optimum[0, b] == kernels.INFEASIBLE:
                    status[k] = INFEASIBLE
                elif check[3, b] == 0.0:
                    status[k] = INACCURATE
                else:
                    status[k] = OPTIMAL
                continue
            status[k] = problem_closed_form(W[k], w[k], t_lo[k], t_hi[k], weights[k], t_ref[k], terms[:, :, b],
                                            rtol_residual, rtol_bound, qr, y, multipliers, work, tensions[k], figures,
                                            scratch)
            residual[k], violation[k], m_lo[k], m_hi[k], m_chosen[k] = figures[0], figures[1], figures[2], \
                figures[3], figures[4]


def allocate_batch(W: ArrayLike, w: ArrayLike, t_min: ArrayLike = 0.0, t_max: ArrayLike = np.inf,
                   term_a: ArrayLike | None = None, term_b: ArrayLike | None = None, rho: ArrayLike = 1.0,
                   weights: ArrayLike | None = None, t_ref: ArrayLike | None = None,
                   rtol_residual: float = RTOL_RESIDUAL, rtol_bound: float = RTOL_BOUND) -> BatchAllocation:
    """Exact optimum of K same-shape allocation problems, vectorised (r = n - m = 0 or 1).

    Parameters
    ----------
    W : (K, m, n) array
        Structure matrices (frame of the wrench).
    w : (K, m) array
        Wrenches (N, N m).
    t_min, t_max : float, (n,) or (K, n) arrays
        Bounds in N (t_max may be inf).
    term_a : (K, n) or (K, q, n) array, optional
        Rows of the quadratic terms ``1/2 rho (a . T - b)^2`` (e.g. the psi_b row).
    term_b : (K,) or (K, q) array, optional
        Their targets.
    rho : float or (q,) array
        Their weights.
    weights, t_ref : float, (n,) or (K, n) arrays, optional
        Cost weights c (> 0, default 1) and reference tensions (default 0).
    rtol_residual, rtol_bound : float
        The allocator's verification tolerances (see :mod:`taut.allocation.verify`).

    Returns
    -------
    BatchAllocation

    Raises
    ------
    ProblemError
        Wrong shapes, NaN/inf in W or w, ``t_min > t_max``, non-positive
        weights.
    UnsupportedProblemError
        r not in {0, 1}.  A rank-deficient ``W_k`` is not an error:
        its status is FAILED.
    """
    W = np.asarray(W, dtype=float)
    w = np.asarray(w, dtype=float)
    if W.ndim != 3:
        raise ProblemError(f"W must have shape (K, m, n), got {W.shape}")
    K, m, n = W.shape
    if n - m not in (0, 1):
        raise UnsupportedProblemError(f"allocate_batch supports r = n - m in {{0, 1}}, got r = {n - m}")
    if w.shape != (K, m):
        raise ProblemError(f"w must have shape ({K}, {m}), got {w.shape}")
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(w))):
        raise ProblemError("W and w must be finite (NaN or inf found)")
    lower, t_lo = _per_cable("t_min", t_min, 0.0, n, K)
    upper, t_hi = _per_cable("t_max", t_max, np.inf, n, K)
    if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower > upper) or np.any(lower == np.inf):
        raise ProblemError("bounds must not be NaN, and t_min <= t_max, t_min < inf")
    cost, c = _per_cable("weights", weights, 1.0, n, K)
    if not np.all(np.isfinite(cost)) or np.any(cost <= 0.0):
        raise ProblemError("weights must be finite and > 0")
    given_reference, reference = _per_cable("t_ref", t_ref, 0.0, n, K)
    if not np.all(np.isfinite(given_reference)):
        raise ProblemError("t_ref must be finite")
    a, b, rho_array = _terms(term_a, term_b, rho, n, K)
    tensions = np.empty((K, n))
    status = np.empty(K, dtype=np.int64)
    residual, violation = np.empty(K), np.empty(K)
    m_lo, m_hi, m_chosen = np.empty(K), np.empty(K), np.empty(K)
    batch_closed_form(W, w, t_lo, t_hi, c, reference, a, b, rho_array, float(rtol_residual), float(rtol_bound),
                      tensions, status, residual, violation, m_lo, m_hi, m_chosen)
    if n == m:
        return BatchAllocation(tensions, status, residual, violation)
    return BatchAllocation(tensions, status, residual, violation, m_lo, m_hi, m_chosen)
