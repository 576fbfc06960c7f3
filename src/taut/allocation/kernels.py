"""The numerical kernels of one allocation: checks, factorisation, closed forms, verification.

Each function works on one problem's arrays and is a :func:`taut.jit.kernel`:
compiled by numba when it is installed, plain Python otherwise (the same code,
:mod:`taut.jit`).  :mod:`taut.allocation.problem`, the ``closed-form`` and
``interval`` back-ends, the :class:`~taut.allocation.allocator.Allocator`'s
verification and :func:`~taut.allocation.batch.allocate_batch` all call these,
so a single tick and a batch of ten thousand run the same arithmetic.

The factorisation is a Householder QR of ``W'`` (n x m) with column pivoting
(the rows of W taken in order of decreasing remaining norm, as LAPACK's
``dgeqp3``): ``W' P = Q R``, stored in one ``(n + 2, m)`` array ``qr``: rows
``0..n-1`` hold R in the upper m x m triangle and the Householder vectors
below the diagonal (with an implicit leading 1), row ``n`` their scalars
``beta``, row ``n + 1`` the permutation (row ``perm[j]`` of W is column j of
``W' P``).  One array, written into a buffer the caller owns: numba then
returns only scalars, which costs a fraction of returning arrays.  Then

* ``W T = w`` is ``R'(Q'T) = P'w``: ``T_bar = Q [y; 0]`` with ``R'y = P'w`` is
  the minimum-norm solution (eq. 32) and ``Q [0; I]`` spans ``ker W`` (eq. 31);
* ``W'y = v`` (multipliers) is ``R (P'y) = (Q'v)[:m]``;
* ``|R_mm| / |R_11|`` estimates ``sigma_min / sigma_max`` of W (within a small
  factor with pivoting): the rank test.
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import kernel

#: Relative size of the last pivot of the QR of W' below which W counts as rank deficient.
RANK_TOL = 1e-10
#: Components ``|n_i|`` of the unit null vector at or below this are zero: cable i does not depend on m.
NULL_COMPONENT_TOL = 1e-10
#: Relative slack (of the tension scale) with which a cable that does not depend on m must be in its bounds.
FIXED_CABLE_RTOL = 1e-9

#: Codes of :func:`check_inputs` (0: all good); the Python side turns them into messages.
BAD_W, BAD_W_RANK, BAD_WRENCH, NAN_T_MIN, NAN_T_MAX, INF_T_MIN, NEG_INF_T_MAX, T_MIN_ABOVE_T_MAX, BAD_WEIGHTS, \
    BAD_T_REF = range(1, 11)

#: Status codes of the kernels (the Python side maps them to :class:`~taut.allocation.result.Status`).
OPTIMAL, INFEASIBLE, FAILED = 0, 1, 2

#: Objective codes (:data:`taut.allocation.problem.OBJECTIVE_CODES` names them).
TWO_NORM, ONE_NORM, INF_NORM, MAX_MARGIN, P_NORM = range(5)

_TINY = np.finfo(np.float64).tiny


@kernel("f2 w2")
def factorize(W: np.ndarray, qr: np.ndarray) -> float:
    """Column-pivoted Householder QR of ``W'`` into ``qr`` (see the module docstring).

    Parameters
    ----------
    W : (m, n) array, m <= n
        Structure matrix.
    qr : (n + 2, m) array
        Overwritten with the factorisation.

    Returns
    -------
    float
        ``|R_mm| / |R_11|`` (0 for a zero W), the rank estimate.
    """
    m, n = W.shape
    for i in range(m):
        for j in range(n):
            qr[j, i] = W[i, j]
        qr[n, i] = 0.0
        qr[n + 1, i] = i
    for j in range(m):
        # Pivot: the remaining column of largest norm (recomputed: m is a handful).
        best, best_norm = j, -1.0
        for k in range(j, m):
            total = 0.0
            for i in range(j, n):
                total += qr[i, k] * qr[i, k]
            if total > best_norm:
                best, best_norm = k, total
        if best != j:
            for i in range(n + 2):
                if i != n:
                    qr[i, j], qr[i, best] = qr[i, best], qr[i, j]
        if not best_norm > 0.0:
            continue        # a zero (or overflowed, NaN) column: no reflector; the rank test flags it
        norm = math.sqrt(best_norm)
        head = qr[j, j]
        alpha = -norm if head >= 0.0 else norm
        v0 = head - alpha
        # v = (1, x[1:] / v0); beta = -v0 / alpha makes H x = alpha e_1.
        for i in range(j + 1, n):
            qr[i, j] /= v0
        beta = -v0 / alpha
        qr[n, j] = beta
        qr[j, j] = alpha
        for k in range(j + 1, m):
            dot = qr[j, k]
            for i in range(j + 1, n):
                dot += qr[i, j] * qr[i, k]
            dot *= beta
            qr[j, k] -= dot
            for i in range(j + 1, n):
                qr[i, k] -= dot * qr[i, j]
    first = abs(qr[0, 0])
    return abs(qr[m - 1, m - 1]) / first if first > 0.0 else 0.0


@kernel("f2 w1 b")
def apply_q(qr: np.ndarray, x: np.ndarray, transpose: bool) -> None:
    """``x <- Q x`` (or ``Q' x``) in place, Q of :func:`factorize`.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    x : (n,) array
        Overwritten.
    transpose : bool
        Apply ``Q'`` instead of ``Q``.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    for step in range(m):
        j = step if transpose else m - 1 - step
        beta = qr[n, j]
        if beta == 0.0:
            continue
        dot = x[j]
        for i in range(j + 1, n):
            dot += qr[i, j] * x[i]
        dot *= beta
        x[j] -= dot
        for i in range(j + 1, n):
            x[i] -= dot * qr[i, j]


@kernel("f2 f1 w1")
def particular_solution(qr: np.ndarray, w: np.ndarray, x: np.ndarray) -> None:
    """The minimum-norm solution ``T_bar = W^+ w`` of ``W T = w`` (eq. 32) into ``x``, N.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    w : (m,) array
        The wrench.
    x : (n,) array
        Overwritten with ``T_bar``.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    for i in range(n):
        x[i] = 0.0
    for i in range(m):                       # R' y = P' w, R' lower triangular
        total = w[int(qr[n + 1, i])]
        for k in range(i):
            total -= qr[k, i] * x[k]
        x[i] = total / qr[i, i]
    apply_q(qr, x, False)


@kernel("f2 w1")
def null_direction(qr: np.ndarray, x: np.ndarray) -> None:
    """The unit null vector ``n = Q e_n`` of W for r = 1 (eq. 31) into ``x``, signed as in the paper's Fig. 8.

    Its largest-magnitude component is positive (a tie between a positive and
    a negative one counts as positive).

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize` of a W with n = m + 1.
    x : (n,) array
        Overwritten.
    """
    n = qr.shape[0] - 2
    for i in range(n):
        x[i] = 0.0
    x[n - 1] = 1.0
    apply_q(qr, x, False)
    if x.max() + x.min() < 0.0:
        for i in range(n):
            x[i] = -x[i]


@kernel("f2 w2")
def null_basis(qr: np.ndarray, basis: np.ndarray) -> None:
    """An orthonormal basis ``Q [0; I]`` of ``ker W`` (eq. 31) into ``basis`` (n, r); r = 1 as :func:`null_direction`.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    basis : (n, n - m) array
        Overwritten.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    column = np.zeros(n)
    for k in range(n - m):
        if n - m == 1:
            null_direction(qr, column)
        else:
            column[:] = 0.0
            column[m + k] = 1.0
            apply_q(qr, column, False)
        for i in range(n):
            basis[i, k] = column[i]


@kernel("f2 w1 w1")
def transpose_solve(qr: np.ndarray, v: np.ndarray, y: np.ndarray) -> None:
    """``y`` minimising ``||W'y - v||`` (exact when v is in the range of W'), e.g. multipliers.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    v : (n,) array
        Right-hand side; overwritten (it holds ``Q'v`` and the solution's steps).
    y : (m,) array
        Overwritten with the solution.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    apply_q(qr, v, True)
    for i in range(m - 1, -1, -1):           # R u = (Q'v)[:m], u in place of v[:m]
        total = v[i]
        for k in range(i + 1, m):
            total -= qr[i, k] * v[k]
        v[i] = total / qr[i, i]
    for i in range(m):
        y[int(qr[n + 1, i])] = v[i]


@kernel("f2 f1 f1 f1")
def scales(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray) -> tuple[float, float, float]:
    """``(||w||_inf, ||W||_inf, tau)``: the magnitudes the verification is relative to.

    ``tau`` is the larger of the largest finite bound and ``max_i |w_i| /
    ||W_i||_1``, the smallest ``||T||_inf`` any exact solution has
    (:mod:`taut.allocation.verify`).

    Parameters
    ----------
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Bounds, N.
    """
    m, n = W.shape
    wrench = 0.0
    matrix = 0.0
    tension = 0.0
    for i in range(m):
        row = 0.0
        for j in range(n):
            row += abs(W[i, j])
        matrix = max(matrix, row)
        wrench = max(wrench, abs(w[i]))
        if row > 0.0:
            tension = max(tension, abs(w[i]) / row)
    for j in range(n):
        if math.isfinite(t_lo[j]):
            tension = max(tension, abs(t_lo[j]))
        if math.isfinite(t_hi[j]):
            tension = max(tension, abs(t_hi[j]))
    return wrench, matrix, tension


@kernel("f2 f1 f1 f1 f1 f1")
def check_inputs(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                 t_ref: np.ndarray) -> tuple[int, int, float]:
    """The value checks of an allocation problem whose shapes are right: ``(code, index, value)``.

    ``code`` is 0 when every check passes, else one of the ``BAD_*`` codes of
    this module with the offending index and value (for the message).  The
    quadratic terms are checked when they are made.

    Parameters
    ----------
    W, w, t_lo, t_hi, weights, t_ref : arrays
        The problem's arrays.
    """
    m, n = W.shape
    for i in range(m):
        for j in range(n):
            if not math.isfinite(W[i, j]):
                return BAD_W, i, W[i, j]
        if not math.isfinite(w[i]):
            return BAD_WRENCH, i, w[i]
    for j in range(n):
        if math.isnan(t_lo[j]):
            return NAN_T_MIN, j, t_lo[j]
        if math.isnan(t_hi[j]):
            return NAN_T_MAX, j, t_hi[j]
    for j in range(n):
        if t_lo[j] == math.inf:
            return INF_T_MIN, j, t_lo[j]
        if t_hi[j] == -math.inf:
            return NEG_INF_T_MAX, j, t_hi[j]
    for j in range(n):
        if t_lo[j] > t_hi[j]:
            return T_MIN_ABOVE_T_MAX, j, t_lo[j]
    for j in range(n):
        if not (math.isfinite(weights[j]) and weights[j] > 0.0):
            return BAD_WEIGHTS, j, weights[j]
        if not math.isfinite(t_ref[j]):
            return BAD_T_REF, j, t_ref[j]
    return 0, -1, 0.0


@kernel("f2 f1 f1 f1 f1 f1 w2")
def prepare(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
            t_ref: np.ndarray, qr: np.ndarray) -> tuple[int, int, float, float, float, float]:
    """What a new problem needs, in one call: :func:`check_inputs`, :func:`factorize`, :func:`scales`.

    Parameters
    ----------
    W, w, t_lo, t_hi, weights, t_ref : arrays
        The problem.
    qr : (n + 2, m) array
        Overwritten with the factorisation (when the checks pass).

    Returns
    -------
    (code, index, value, wrench, matrix, tension)
        ``code`` 0 or a ``BAD_*`` code (``BAD_W_RANK`` with the rank estimate
        in ``value``), then the three scales of :func:`scales`.
    """
    code, index, value = check_inputs(W, w, t_lo, t_hi, weights, t_ref)
    if code != 0:
        return code, index, value, 0.0, 0.0, 0.0
    ratio = factorize(W, qr)
    if not ratio > RANK_TOL:
        return BAD_W_RANK, -1, ratio, 0.0, 0.0, 0.0
    wrench, matrix, tension = scales(W, w, t_lo, t_hi)
    return 0, -1, ratio, wrench, matrix, tension


@kernel("f1 f1 f1 f1")
def interval_limits(t_particular: np.ndarray, direction: np.ndarray, t_lo: np.ndarray,
                    t_hi: np.ndarray) -> tuple[float, float, int, int]:
    """The interval ``[m_lo, m_hi]`` of ``t_lo <= T_bar + n m <= t_hi`` (eq. 34) and the cables at its ends.

    Cable i bounds m between ``(t_lo,i - T_bar,i) / n_i`` and ``(t_hi,i - T_bar,i) / n_i``.
    Cables with ``|n_i| <= NULL_COMPONENT_TOL`` are not divided by: they
    constrain nothing when ``T_bar_i`` is within its bounds (to a slack of
    ``FIXED_CABLE_RTOL`` times ``max(|T_bar|_inf, largest finite |bound|)``)
    and empty the interval, ``(inf, -inf)``, otherwise.

    Parameters
    ----------
    t_particular, direction : (n,) arrays
        ``T_bar`` and the unit null vector n.
    t_lo, t_hi : (n,) arrays
        Bounds, N.

    Returns
    -------
    (m_lo, m_hi, cable_lo, cable_hi)
        The interval (N) and the first cable setting each end (-1 for an
        infinite end, both -1 when a fixed cable empties the interval).
    """
    n = t_particular.shape[0]
    m_lo, m_hi = -math.inf, math.inf
    cable_lo, cable_hi = -1, -1
    any_fixed = False
    for i in range(n):
        n_i = direction[i]
        if abs(n_i) <= NULL_COMPONENT_TOL:
            any_fixed = True
            continue
        from_lo = (t_lo[i] - t_particular[i]) / n_i
        from_hi = (t_hi[i] - t_particular[i]) / n_i
        if from_lo > from_hi:
            from_lo, from_hi = from_hi, from_lo
        if from_lo > m_lo:
            m_lo, cable_lo = from_lo, i
        if from_hi < m_hi:
            m_hi, cable_hi = from_hi, i
    if any_fixed:
        scale = 0.0
        for i in range(n):
            scale = max(scale, abs(t_particular[i]))
            if math.isfinite(t_lo[i]):
                scale = max(scale, abs(t_lo[i]))
            if math.isfinite(t_hi[i]):
                scale = max(scale, abs(t_hi[i]))
        slack = FIXED_CABLE_RTOL * scale
        for i in range(n):
            if abs(direction[i]) <= NULL_COMPONENT_TOL and (
                    t_particular[i] < t_lo[i] - slack or t_particular[i] > t_hi[i] + slack):
                return math.inf, -math.inf, -1, -1
    return m_lo, m_hi, cable_lo, cable_hi


@kernel("f1 f1 f1 f2 w1")
def gradient_at(T: np.ndarray, weights: np.ndarray, t_ref: np.ndarray, terms: np.ndarray, g: np.ndarray) -> None:
    """``H T + f``, the gradient of J at T, into ``g``, without forming H.

    ``H = diag(c) + sum_k rho_k a_k a_k'`` and ``f = -c T_ref - sum_k rho_k b_k a_k``.

    Parameters
    ----------
    T : (n,) array
        Tensions, N.
    weights, t_ref : (n,) arrays
        ``c`` and ``T_ref``.
    terms : (k, n + 2) array
        The quadratic terms, one per row: ``a_k``, then ``b_k``, then ``rho_k``.
    g : (n,) array
        Overwritten with the gradient.
    """
    n = T.shape[0]
    for i in range(n):
        g[i] = weights[i] * (T[i] - t_ref[i])
    for k in range(terms.shape[0]):
        miss = -terms[k, n]
        for i in range(n):
            miss += terms[k, i] * T[i]
        miss *= terms[k, n + 1]
        for i in range(n):
            g[i] += miss * terms[k, i]


@kernel("f1 f1 f1 f2")
def objective(T: np.ndarray, weights: np.ndarray, t_ref: np.ndarray, terms: np.ndarray) -> float:
    """``J(T) = 1/2 sum c_i (T_i - T_ref,i)^2 + 1/2 sum rho_k (a_k . T - b_k)^2``, N^2.

    Parameters
    ----------
    T : (n,) array
        Tensions, N.
    weights, t_ref : (n,) arrays
        ``c`` and ``T_ref``.
    terms : (k, n + 2) array
        ``[a_k, b_k, rho_k]`` per row.
    """
    n = T.shape[0]
    value = 0.0
    for i in range(n):
        value += weights[i] * (T[i] - t_ref[i]) ** 2
    for k in range(terms.shape[0]):
        miss = -terms[k, n]
        for i in range(n):
            miss += terms[k, i] * T[i]
        value += terms[k, n + 1] * miss * miss
    return 0.5 * value


@kernel("f1 f1 f2 w2 w1")
def quadratic(weights: np.ndarray, t_ref: np.ndarray, terms: np.ndarray, H: np.ndarray, f: np.ndarray) -> None:
    """``H`` and ``f`` of ``1/2 T'HT + f'T`` (J without its constant) into the given arrays, for the QP back-ends.

    Parameters
    ----------
    weights, t_ref : (n,) arrays
        ``c`` and ``T_ref``.
    terms : (k, n + 2) array
        ``[a_k, b_k, rho_k]`` per row.
    H, f : (n, n), (n,) arrays
        Overwritten.
    """
    n = weights.shape[0]
    for i in range(n):
        for j in range(n):
            H[i, j] = 0.0
        H[i, i] = weights[i]
        f[i] = -weights[i] * t_ref[i]
    for k in range(terms.shape[0]):
        target, rho = terms[k, n], terms[k, n + 1]
        for i in range(n):
            f[i] -= rho * target * terms[k, i]
            for j in range(n):
                H[i, j] += rho * terms[k, i] * terms[k, j]


@kernel("f2 f1 f1 f1 f1 f1 f2 f b w1 w1 w1 w2")
def closed_form_into(qr: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                     t_ref: np.ndarray, terms: np.ndarray, bound_tol: float, multipliers: bool, T: np.ndarray,
                     y: np.ndarray, z: np.ndarray, work: np.ndarray) -> tuple[int, float, float, float, float]:
    """:func:`closed_form` with the caller's workspace, the multipliers optional (a batch needs none).

    Parameters
    ----------
    qr, w, t_lo, t_hi, weights, t_ref, terms, bound_tol, T, y, z
        As :func:`closed_form` (``y`` and ``z`` untouched without ``multipliers``).
    multipliers : bool
        Compute y and z.
    work : (3, n) array
        Scratch space.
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
            gradient_at(T, weights, t_ref, terms, gradient)
            for i in range(n):
                gradient[i] = -gradient[i]
            transpose_solve(qr, gradient, y)
        return OPTIMAL, math.nan, math.nan, math.nan, worst
    direction = work[1]
    null_direction(qr, direction)
    m_lo, m_hi, cable_lo, cable_hi = interval_limits(T, direction, t_lo, t_hi)
    gradient_at(T, weights, t_ref, terms, gradient)
    # H n: the gradient's change per unit of m (the terms' targets do not enter it).
    Hn = work[2]
    for i in range(n):
        Hn[i] = weights[i] * direction[i]
    for k in range(terms.shape[0]):
        slope = 0.0
        for i in range(n):
            slope += terms[k, i] * direction[i]
        slope *= terms[k, n + 1]
        for i in range(n):
            Hn[i] += slope * terms[k, i]
    slope0 = 0.0
    curvature = 0.0
    for i in range(n):
        slope0 += direction[i] * gradient[i]
        curvature += direction[i] * Hn[i]
    m_free = -slope0 / curvature
    if m_lo > m_hi:
        # No feasible m: T is the unclipped optimum of J(m) (outside the bounds, finite, flagged).
        for i in range(n):
            T[i] += direction[i] * m_free
        return INFEASIBLE, m_lo, m_hi, m_free, m_free
    m_opt = min(max(m_free, m_lo), m_hi)
    for i in range(n):
        T[i] += direction[i] * m_opt
    if multipliers:
        for i in range(n):
            gradient[i] += Hn[i] * m_opt
            z[i] = 0.0
        if m_opt != m_free:
            active = cable_lo if m_free < m_lo else cable_hi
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
                            np.empty((3, T.shape[0])))


@kernel("f2 f1 f1 f1 f1 f f")
def check_tensions(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, T: np.ndarray,
                   residual_tol: float, bound_tol: float) -> tuple[float, float, float, bool]:
    """Residual ``||W T - w||_inf``, worst bound violation, margin, and whether both are within tolerance.

    Non-finite tensions give an infinite residual and ``passed`` False.

    Parameters
    ----------
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        The bounds T must satisfy (possibly rate-limited), N.
    T : (n,) array
        Finite tensions, N.
    residual_tol, bound_tol : float
        Tolerances (:mod:`taut.allocation.verify`).

    Returns
    -------
    (residual, violation, margin, passed)
        ``margin = min_i min(T_i - t_lo,i, t_hi,i - T_i)`` (N; inf when no
        bound is finite, negative when one is violated).
    """
    m, n = W.shape
    for j in range(n):
        if not math.isfinite(T[j]):
            return math.inf, math.inf, -math.inf, False
    residual = 0.0
    for i in range(m):
        total = -w[i]
        for j in range(n):
            total += W[i, j] * T[j]
        residual = max(residual, abs(total))
    worst = -math.inf
    for j in range(n):
        worst = max(worst, t_lo[j] - T[j], T[j] - t_hi[j])
    violation = max(worst, 0.0)
    return residual, violation, -worst, residual <= residual_tol and violation <= bound_tol


@kernel("f1")
def all_finite(x: np.ndarray) -> bool:
    """Whether every entry of ``x`` is finite.

    Parameters
    ----------
    x : (k,) array
        A vector (``ravel`` a matrix first).
    """
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return True


#: Status codes of :func:`batch_closed_form`, indices into ``taut.allocation.batch.STATUS_CODES``.
BATCH_OPTIMAL, BATCH_INFEASIBLE, BATCH_INACCURATE, BATCH_FAILED = 0, 1, 2, 3


@kernel("f3 f2 f2 f2 f2 f2 f3 f f w2 wi1 w1 w1 w1 w1 w1")
def batch_closed_form(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                      t_ref: np.ndarray, terms: np.ndarray, rtol_residual: float, rtol_bound: float,
                      tensions: np.ndarray, status: np.ndarray, residual: np.ndarray, violation: np.ndarray,
                      m_lo: np.ndarray, m_hi: np.ndarray, m_chosen: np.ndarray) -> None:
    """:func:`closed_form` and :func:`check_tensions` on K problems of one shape, one after the other.

    Parameters
    ----------
    W, w : (K, m, n), (K, m) arrays
        Structure matrices and wrenches.
    t_lo, t_hi, weights, t_ref : (K, n) arrays
        Bounds (N), cost weights and references (broadcast views are fine).
    terms : (K, q, n + 2) array
        The quadratic terms of each problem, ``[a, b, rho]`` per row.
    rtol_residual, rtol_bound : float
        The allocator's verification tolerances.
    tensions : (K, n) array
        Overwritten: the tensions (0 for a rank-deficient W).
    status : (K,) int array
        Overwritten with ``BATCH_*`` codes.
    residual, violation, m_lo, m_hi, m_chosen : (K,) arrays
        Overwritten: wrench residual, bound violation, and for r = 1 the
        interval of m and the chosen m (NaN for r = 0).
    """
    K, m, n = W.shape
    qr = np.empty((n + 2, m))
    y = np.empty(m)
    z = np.empty(n)
    work = np.empty((3, n))
    tiny = np.finfo(np.float64).tiny
    for k in range(K):
        T = tensions[k]
        ratio = factorize(W[k], qr)
        if not ratio > RANK_TOL:
            for i in range(n):
                T[i] = 0.0
            status[k] = BATCH_FAILED
            residual[k], violation[k], m_lo[k], m_hi[k], m_chosen[k] = math.nan, math.nan, math.nan, math.nan, math.nan
            continue
        wrench, matrix, tension = scales(W[k], w[k], t_lo[k], t_hi[k])
        bound_tol = rtol_bound * max(tension, tiny)
        code, low, high, chosen, _ = closed_form_into(qr, w[k], t_lo[k], t_hi[k], weights[k], t_ref[k], terms[k],
                                                      bound_tol, False, T, y, z, work)
        res, vio, _, passed = check_tensions(W[k], w[k], t_lo[k], t_hi[k], T,
                                             rtol_residual * max(wrench, matrix * tension, tiny), bound_tol)
        residual[k], violation[k], m_lo[k], m_hi[k], m_chosen[k] = res, vio, low, high, chosen
        if code == INFEASIBLE:
            status[k] = BATCH_INFEASIBLE
        elif not passed:
            status[k] = BATCH_INACCURATE
        else:
            status[k] = BATCH_OPTIMAL


@kernel("i f f1 f1 f1 f1 f1")
def norm_objective(code: int, p: float, T: np.ndarray, weights: np.ndarray, t_ref: np.ndarray, t_min: np.ndarray,
                   t_max: np.ndarray) -> float:
    """The value of a non-quadratic objective at T (docs/allocation.md defines each).

    ``ONE_NORM``: ``sum c_i |T_i - T_ref,i|``; ``INF_NORM``: ``max_i c_i |T_i - T_ref,i|``;
    ``P_NORM``: ``(sum c_i |T_i - T_ref,i|^p)^(1/p)`` (evaluated as
    ``M (sum (x_i / M)^p)^(1/p)`` with ``x_i = c_i^(1/p) |T_i - T_ref,i|``,
    ``M = max x_i``, which cannot overflow); ``MAX_MARGIN``: the margin
    ``min_i min(T_i - t_min,i, t_max,i - T_i)`` over the finite bounds (inf
    when none is finite).

    Parameters
    ----------
    code : int
        ``ONE_NORM``, ``INF_NORM``, ``MAX_MARGIN`` or ``P_NORM``.
    p : float
        The exponent of ``P_NORM`` (unused otherwise).
    T, weights, t_ref : (n,) arrays
        Tensions (N), weights ``c``, reference (N).
    t_min, t_max : (n,) arrays
        The problem's bounds, N (``MAX_MARGIN`` only).
    """
    n = T.shape[0]
    if code == MAX_MARGIN:
        margin = math.inf
        for i in range(n):
            if math.isfinite(t_min[i]):
                margin = min(margin, T[i] - t_min[i])
            if math.isfinite(t_max[i]):
                margin = min(margin, t_max[i] - T[i])
        return margin
    if code == ONE_NORM:
        total = 0.0
        for i in range(n):
            total += weights[i] * abs(T[i] - t_ref[i])
        return total
    if code == INF_NORM:
        largest = 0.0
        for i in range(n):
            largest = max(largest, weights[i] * abs(T[i] - t_ref[i]))
        return largest
    if code == P_NORM:
        largest = 0.0
        for i in range(n):
            largest = max(largest, weights[i] ** (1.0 / p) * abs(T[i] - t_ref[i]))
        if largest == 0.0:
            return 0.0
        total = 0.0
        for i in range(n):
            total += (weights[i] ** (1.0 / p) * abs(T[i] - t_ref[i]) / largest) ** p
        return largest * total ** (1.0 / p)
    return math.nan


@kernel("i f f2 f1 f1 f1 f1 f1 f1 f1 f1 f1 f")
def dual_bound(code: int, p: float, W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray,
               t_min: np.ndarray, t_max: np.ndarray, weights: np.ndarray, t_ref: np.ndarray, y: np.ndarray,
               z: np.ndarray, tension_unit: float) -> tuple[float, float, float]:
    """The Lagrange dual bound of a non-quadratic objective at the multipliers ``(y, z)``: an optimality certificate.

    The problem is ``min F(T)`` subject to ``W T = w``, ``t_lo <= T <= t_hi``
    (``F = -margin`` for ``MAX_MARGIN``).  With taut's multiplier convention
    (``0 in dF(T) + W'y + z``, ``z < 0`` at an active lower bound) the
    Lagrangian is ``F(T) + y'(W T - w) + sum_i z+_i (T_i - t_hi,i) + z-_i (t_lo,i - T_i)``
    (``z+ = max(z, 0)``, ``z- = max(-z, 0)``), and its minimum over all T,

        d(y, z) = -y'w - z+ . t_hi + z- . t_lo + phi(W'y + z),   phi(g) = min_T F(T) + g'T,

    is at most the optimum for every ``(y, z)`` (weak duality).  ``phi`` is the
    negative conjugate of F:

    * ``ONE_NORM``: ``g'T_ref`` if ``|g_i| <= c_i`` for every i;
    * ``INF_NORM``: ``g'T_ref`` if ``sum |g_i| / c_i <= 1``;
    * ``P_NORM``: ``g'T_ref`` if ``||(g_i c_i^(-1/p))||_q <= 1``, ``1/p + 1/q = 1``;
    * ``MAX_MARGIN`` (F the largest of ``t_min,i - T_i`` and ``T_i - t_max,i``
      over the finite bounds): ``sum_(g_i > 0) g_i t_min,i - sum_(g_i < 0) |g_i| t_max,i``
      if ``sum |g_i| = 1``; a smaller sum is made up by equal weights on both
      bounds of the narrowest doubly bounded cable (lowering phi by half the
      missing weight times its width).

    and ``-inf`` outside those sets.  Multipliers from a solver are feasible
    only to its tolerance, so the violation is returned as ``residual``
    (dimensionless, relative to the weights; a ``z`` on an infinite bound
    counts as violation too, and is dropped) and ``phi`` is evaluated at the
    formula's value regardless: the certificate is the pair (gap, residual).

    Parameters
    ----------
    code : int
        ``ONE_NORM``, ``INF_NORM``, ``MAX_MARGIN`` or ``P_NORM``.
    p : float
        The exponent of ``P_NORM``.
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        The hard bounds of the call (possibly rate-limited), N.
    t_min, t_max : (n,) arrays
        The problem's bounds (the margin's, for ``MAX_MARGIN``), N.
    weights, t_ref : (n,) arrays
        ``c`` and ``T_ref``.
    y, z : (m,), (n,) arrays
        The multipliers.
    tension_unit : float
        The problem's tension scale tau, N (for ``scale``).

    Returns
    -------
    (dual, residual, scale)
        ``d(y, z)``, the dual infeasibility, and the magnitude the gap is
        compared with: tau times ``sum c`` (1-norm), ``max c`` (inf-norm),
        ``(sum c)^(1/p)`` (p-norm), 1 (max-margin).
    """
    m, n = W.shape
    g = np.empty(n)
    dual = 0.0
    residual = 0.0
    for i in range(m):
        dual -= y[i] * w[i]
    for j in range(n):
        total = z[j]
        unit = 1.0 if code == MAX_MARGIN else weights[j]
        if total > 0.0:
            if math.isfinite(t_hi[j]):
                dual -= total * t_hi[j]
            else:
                residual = max(residual, total / unit)
                total = 0.0
        elif total < 0.0:
            if math.isfinite(t_lo[j]):
                dual -= total * t_lo[j]
            else:
                residual = max(residual, -total / unit)
                total = 0.0
        for i in range(m):
            total += W[i, j] * y[i]
        g[j] = total
    scale = 0.0
    if code == MAX_MARGIN:
        mass = 0.0
        narrowest = math.inf
        for j in range(n):
            if g[j] > 0.0:
                if math.isfinite(t_min[j]):
                    dual += g[j] * t_min[j]
                    mass += g[j]
                else:
                    residual = max(residual, g[j])
            elif g[j] < 0.0:
                if math.isfinite(t_max[j]):
                    dual += g[j] * t_max[j]
                    mass -= g[j]
                else:
                    residual = max(residual, -g[j])
            if math.isfinite(t_min[j]) and math.isfinite(t_max[j]):
                narrowest = min(narrowest, t_max[j] - t_min[j])
        if mass > 1.0:
            residual = max(residual, mass - 1.0)
        elif mass < 1.0:
            if math.isfinite(narrowest):
                dual -= 0.5 * (1.0 - mass) * narrowest
            else:
                residual = max(residual, 1.0 - mass)
        return dual, residual, tension_unit
    for j in range(n):
        dual += g[j] * t_ref[j]
    if code == ONE_NORM:
        for j in range(n):
            residual = max(residual, (abs(g[j]) - weights[j]) / weights[j])
            scale += weights[j]
    elif code == INF_NORM:
        total = 0.0
        for j in range(n):
            total += abs(g[j]) / weights[j]
            scale = max(scale, weights[j])
        residual = max(residual, total - 1.0)
    else:
        q = p / (p - 1.0)
        largest = 0.0
        for j in range(n):
            largest = max(largest, abs(g[j]) * weights[j] ** (-1.0 / p))
            scale += weights[j]
        total = 0.0
        if largest > 0.0:
            for j in range(n):
                total += (abs(g[j]) * weights[j] ** (-1.0 / p) / largest) ** q
            residual = max(residual, largest * total ** (1.0 / q) - 1.0)
        scale = scale ** (1.0 / p)
    return dual, max(residual, 0.0), scale * tension_unit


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


@kernel("f1 f1 f1 f1 f w1")
def puncture(t_particular: np.ndarray, t_closed: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, bound_tol: float,
             T: np.ndarray) -> float:
    """The puncture method (Mueller et al. 2015): the first point of the segment from ``T_bar`` to a feasible ``T_cf``
    that is within the bounds.

    Both ends solve ``W T = w``, so every point ``T_bar + s (T_cf - T_bar)``
    does; the feasible ``s`` form an interval that contains 1 (``T_cf`` is
    feasible) and the answer is its lower end, 0 when the minimum-norm
    solution ``T_bar`` itself is within the bounds (to ``bound_tol``).

    Parameters
    ----------
    t_particular, t_closed : (n,) arrays
        ``T_bar = W^+ w`` and a feasible closed-form solution, N.
    t_lo, t_hi : (n,) arrays
        Bounds, N.
    bound_tol : float
        Allowed bound violation of ``T_bar``, N.
    T : (n,) array
        Overwritten with the answer.

    Returns
    -------
    float
        ``s`` in [0, 1].
    """
    n = T.shape[0]
    inside = True
    for j in range(n):
        if t_particular[j] < t_lo[j] - bound_tol or t_particular[j] > t_hi[j] + bound_tol:
            inside = False
    start = 0.0
    if not inside:
        for j in range(n):
            step = t_closed[j] - t_particular[j]
            if step > 0.0:
                start = max(start, (t_lo[j] - t_particular[j]) / step)
            elif step < 0.0:
                start = max(start, (t_hi[j] - t_particular[j]) / step)
        start = min(start, 1.0)
    for j in range(n):
        T[j] = t_particular[j] + start * (t_closed[j] - t_particular[j])
    return start


#: Vertices of the feasible polygon closer than this (relative to the tension scale) are one vertex.
VERTEX_RTOL = 1e-9


@kernel("f2 f1 f1 f1 f b w1")
def polygon_centroid(qr: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, tension_unit: float,
                     by_area: bool, T: np.ndarray) -> tuple[int, int, float]:
    """The centroid of the feasible polygon of an r = 2 problem (Lamaury and Gouttefarde 2013; Gouttefarde et al. 2015).

    With ``T = T_bar + N lam`` (``N`` an orthonormal basis of ``ker W``, so
    ``lam`` is in N) each cable's bounds are two half-planes
    ``t_lo,i - T_bar,i <= N_i lam <= t_hi,i - T_bar,i``; the feasible set of
    ``lam`` is their intersection, a convex polygon (bounded: the bounds are
    finite).  Its vertices are the intersections of two bound lines of
    different cables that satisfy every other bound (to ``VERTEX_RTOL``
    times the tension scale), found by enumerating the ``C(2n, 2)`` pairs.
    The answer is the polygon's area centroid (``by_area``; Gouttefarde et
    al.'s barycentre) or the mean of its vertices (Mikelsons et al. 2008);
    a polygon that has collapsed to a segment or a point (zero area) gives
    the segment's midpoint or the point.  A cable with ``N_i = 0`` does not
    depend on ``lam``: within its bounds it constrains nothing, outside them
    the polygon is empty.

    Parameters
    ----------
    qr : (n + 2, m) array
        :func:`factorize` of W, n = m + 2.
    w : (m,) array
        Wrench.
    t_lo, t_hi : (n,) arrays
        Finite bounds, N.
    tension_unit : float
        The problem's tension scale, N (for the tolerances).
    by_area : bool
        Area centroid (True) or vertex mean.
    T : (n,) array
        Overwritten with the tensions at the centroid (``T_bar`` when the
        polygon is empty).

    Returns
    -------
    (status, vertices, area)
        ``OPTIMAL`` (a centroid) or ``INFEASIBLE`` (empty polygon), the
        number of distinct vertices and the polygon's area, N^2; ``FAILED``
        for an infinite bound (the polygon may be unbounded).
    """
    n = qr.shape[0] - 2
    for i in range(n):
        if not (math.isfinite(t_lo[i]) and math.isfinite(t_hi[i])):
            return FAILED, 0, math.inf
    slack = VERTEX_RTOL * tension_unit
    basis = np.empty((n, 2))
    null_basis(qr, basis)
    particular_solution(qr, w, T)
    # Half-planes a . lam <= b: two per cable that depends on lam.
    a = np.empty((2 * n, 2))
    b = np.empty(2 * n)
    owner = np.empty(2 * n, dtype=np.int64)
    rows = 0
    for i in range(n):
        if abs(basis[i, 0]) + abs(basis[i, 1]) <= NULL_COMPONENT_TOL:
            if T[i] < t_lo[i] - slack or T[i] > t_hi[i] + slack:
                return INFEASIBLE, 0, 0.0
            continue
        a[rows, 0], a[rows, 1], b[rows], owner[rows] = -basis[i, 0], -basis[i, 1], T[i] - t_lo[i], i
        a[rows + 1, 0], a[rows + 1, 1], b[rows + 1], owner[rows + 1] = basis[i, 0], basis[i, 1], t_hi[i] - T[i], i
        rows += 2
    vx = np.empty(rows * (rows - 1) // 2 + 1)
    vy = np.empty(rows * (rows - 1) // 2 + 1)
    count = 0
    for q1 in range(rows):
        for q2 in range(q1 + 1, rows):
            if owner[q1] == owner[q2]:
                continue
            det = a[q1, 0] * a[q2, 1] - a[q1, 1] * a[q2, 0]
            if abs(det) <= 1e-12:
                continue
            x = (b[q1] * a[q2, 1] - a[q1, 1] * b[q2]) / det
            y = (a[q1, 0] * b[q2] - b[q1] * a[q2, 0]) / det
            feasible = True
            for q in range(rows):
                if a[q, 0] * x + a[q, 1] * y > b[q] + slack:
                    feasible = False
                    break
            if not feasible:
                continue
            duplicate = False
            for k in range(count):
                if abs(vx[k] - x) <= slack and abs(vy[k] - y) <= slack:
                    duplicate = True
                    break
            if not duplicate:
                vx[count], vy[count] = x, y
                count += 1
    if count == 0:
        return INFEASIBLE, 0, 0.0
    mean_x, mean_y = 0.0, 0.0
    for k in range(count):
        mean_x += vx[k]
        mean_y += vy[k]
    mean_x /= count
    mean_y /= count
    angles = np.empty(count)
    for k in range(count):
        angles[k] = math.atan2(vy[k] - mean_y, vx[k] - mean_x)
    order = np.argsort(angles)
    area, cx, cy = 0.0, 0.0, 0.0
    for k in range(count):
        x0, y0 = vx[order[k]] - mean_x, vy[order[k]] - mean_y
        x1, y1 = vx[order[(k + 1) % count]] - mean_x, vy[order[(k + 1) % count]] - mean_y
        cross = x0 * y1 - x1 * y0
        area += cross
        cx += (x0 + x1) * cross
        cy += (y0 + y1) * cross
    area *= 0.5
    if by_area and abs(area) > slack * slack:
        lam_x, lam_y = mean_x + cx / (6.0 * area), mean_y + cy / (6.0 * area)
    elif count > 2 and abs(area) <= slack * slack:
        # Collinear vertices: the midpoint of the two farthest apart.
        best, k0, k1 = -1.0, 0, 0
        for k in range(count):
            for l in range(k + 1, count):
                d = (vx[k] - vx[l]) ** 2 + (vy[k] - vy[l]) ** 2
                if d > best:
                    best, k0, k1 = d, k, l
        lam_x, lam_y = 0.5 * (vx[k0] + vx[k1]), 0.5 * (vy[k0] + vy[k1])
    else:
        lam_x, lam_y = mean_x, mean_y
    for i in range(n):
        T[i] += basis[i, 0] * lam_x + basis[i, 1] * lam_y
    return OPTIMAL, count, abs(area)
