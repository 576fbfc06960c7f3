"""The kernels every allocation shares: the checks, the problem's preparation, the interval, the verification.

Each function works on one problem's arrays and is a :func:`taut.jit.kernel`
(or, where only kernels call it, a :func:`taut.jit.inner` helper): compiled by
numba when it is installed, plain Python otherwise (the same code,
:mod:`taut.jit`).  :mod:`taut.allocation.problem`, every method's kernel (the
closed forms of :mod:`taut.allocation.backends.closed_form`, the puncture and
barycentric methods), the :class:`~taut.allocation.allocator.Allocator`'s
verification, :func:`~taut.allocation.batch.allocate_batch` and the exact
workspace method (:mod:`taut.workspace.kernel`) all call these, so a single
tick, a batch of ten thousand and a workspace grid run the same arithmetic.

The factorisation, the particular solution and the null space are :mod:`taut.allocation.qr`'s.
"""

from __future__ import annotations

import math

import numpy as np

from taut.allocation.qr import RANK_TOL, factorize
from taut.jit import inner, kernel

#: Components ``|n_i|`` of the unit null vector at or below this are zero: cable i does not depend on m.
NULL_COMPONENT_TOL = 1e-10
#: Relative slack (of the tension scale) with which a cable that does not depend on m must be in its bounds.
FIXED_CABLE_RTOL = 1e-9

#: Codes of :func:`check_inputs` (0: all good); the Python side turns them into messages.
BAD_W, BAD_W_RANK, BAD_WRENCH, NAN_T_MIN, NAN_T_MAX, INF_T_MIN, NEG_INF_T_MAX, T_MIN_ABOVE_T_MAX, BAD_WEIGHTS, \
    BAD_T_REF, BAD_TERM_ROW, BAD_TERM_TARGET, BAD_TERM_WEIGHT = range(1, 14)

#: Status codes of the kernels (the Python side maps them to :class:`~taut.allocation.result.Status`).
OPTIMAL, INFEASIBLE, FAILED = 0, 1, 2

#: Objective codes (:data:`taut.allocation.qp_data.OBJECTIVE_CODES` names them).
TWO_NORM, ONE_NORM, INF_NORM, MAX_MARGIN, P_NORM = range(5)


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


@inner
def check_inputs(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
                 t_ref: np.ndarray, terms: np.ndarray) -> tuple[int, int, float]:
    """The value checks of an allocation problem whose shapes are right: ``(code, index, value)``.

    ``code`` is 0 when every check passes, else one of the ``BAD_*`` codes of
    this module with the offending index and value (for the message).

    Parameters
    ----------
    W, w, t_lo, t_hi, weights, t_ref : arrays
        The problem's arrays.
    terms : (k, n + 2) array
        The quadratic terms, ``[a_k, b_k, rho_k]`` per row: finite, ``rho_k >= 0``.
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
    for k in range(terms.shape[0]):
        for j in range(n):
            if not math.isfinite(terms[k, j]):
                return BAD_TERM_ROW, k, terms[k, j]
        if not math.isfinite(terms[k, n]):
            return BAD_TERM_TARGET, k, terms[k, n]
        if not (math.isfinite(terms[k, n + 1]) and terms[k, n + 1] >= 0.0):
            return BAD_TERM_WEIGHT, k, terms[k, n + 1]
    return 0, -1, 0.0


@kernel("f2 f1 f1 f1 f1 f1 f2 w2")
def prepare(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
            t_ref: np.ndarray, terms: np.ndarray, qr: np.ndarray) -> tuple[int, int, float, float, float, float]:
    """What a new problem needs, in one call: :func:`check_inputs`, :func:`factorize`, :func:`scales`.

    Parameters
    ----------
    W, w, t_lo, t_hi, weights, t_ref : arrays
        The problem.
    terms : (k, n + 2) array
        Its quadratic terms, ``[a_k, b_k, rho_k]`` per row.
    qr : (n + 2, m) array
        Overwritten with the factorisation (when the checks pass).

    Returns
    -------
    (code, index, value, wrench, matrix, tension)
        ``code`` 0 or a ``BAD_*`` code (``BAD_W_RANK`` with the rank estimate
        in ``value``), then the three scales of :func:`scales`.
    """
    code, index, value = check_inputs(W, w, t_lo, t_hi, weights, t_ref, terms)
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


@inner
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
