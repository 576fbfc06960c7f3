"""The kernels every allocation shares: the checks, the problem's preparation, the interval, the verification.

Each function is a :func:`taut.jit.kernel` (or, where only kernels call it,
a :func:`taut.jit.inner` helper): compiled by numba, or plain Python with
``NUMBA_DISABLE_JIT=1`` (the same code, :mod:`taut.jit`).  The scales, the
interval, the gradient and the check are written lane by lane (``lane_*``):
every array has the problem as its last index, so a batch runs them on a block
of problems at once, vectorised, and one problem's kernel (:func:`scales`,
:func:`interval_limits`, :func:`check_tensions`) is the call with one lane;
a tick calls them with its workspace as scratch (:func:`scales_into`,
:func:`check_tensions_into`, :func:`prepare` and :func:`interval_limits` take
it), so that it allocates nothing.
:mod:`taut.allocation.problem`, every method's kernel (the closed forms of
:mod:`taut.allocation.backends.closed_form`, the puncture and barycentric
methods), the :class:`~taut.allocation.allocator.Allocator`'s verification,
:func:`~taut.allocation.batch.allocate_batch` and the exact workspace method
(:mod:`taut.workspace.kernel`) all call these, so a single tick, a batch of
ten thousand and a workspace grid run the same arithmetic.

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
    BAD_T_REF, BAD_TERM_ROW, BAD_TERM_TARGET, BAD_TERM_WEIGHT, FORCES_OVERFLOW = range(1, 15)

#: Status codes of the kernels (the Python side maps them to :class:`~taut.allocation.result.Status`).
OPTIMAL, INFEASIBLE, FAILED = 0, 1, 2

#: Objective codes (:data:`taut.allocation.qp_data.OBJECTIVE_CODES` names them).
TWO_NORM, ONE_NORM, INF_NORM, MAX_MARGIN, P_NORM = range(5)

#: The smallest normal double, the floor of the tolerances' units (a Python float: numpy scalars are slow in
#: Python arithmetic).
TINY = float(np.finfo(np.float64).tiny)
#: The largest cable force ``||W||_inf tau`` a problem may set: its square is the largest double.  Norms, the
#: least-squares fallback and the LP square the forces or sum them; above this they overflow.
LARGEST_FORCE = math.sqrt(float(np.finfo(np.float64).max))


@inner
def tolerance_units(wrench: float, matrix: float, tension: float) -> tuple[float, float]:
    """The units the verification's tolerances are relative to: ``(max(||w||, ||W|| tau, tiny), max(tau, tiny))``.

    The residual tolerance is ``rtol_residual`` times the first, the bound
    tolerance ``rtol_bound`` times the second (:mod:`taut.allocation.verify`);
    the floor at the smallest normal double lets a zero problem pass
    exactly.  Compiled callers call this; Python callers call its Python
    function (:func:`taut.jit.as_python`), the same code, which a call from
    Python does not compile in the middle of a run.

    Parameters
    ----------
    wrench, matrix, tension : float
        ``||w||_inf``, ``||W||_inf`` and ``tau`` (N) of :func:`scales`.
    """
    return max(wrench, matrix * tension, TINY), max(tension, TINY)


@inner
def lane_scales(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, count: int,
                out: np.ndarray) -> None:
    """``(||w||_inf, ||W||_inf, tau)`` of lanes ``0 .. count - 1``: the magnitudes the verification is relative to.

    ``tau`` is the larger of the largest finite bound and ``max_i |w_i| /
    ||W_i||_1``, the smallest ``||T||_inf`` any exact solution has
    (:mod:`taut.allocation.verify`).  Lane b is the problem in the last index
    of every array; each step is a loop over the lanes without a branch,
    which numba vectorises; :func:`scales` is the one-lane call.

    Parameters
    ----------
    W, w : (m, n, L), (m, L) arrays
        Structure matrices and wrenches.
    t_lo, t_hi : (n, L) arrays
        Bounds, N.
    count : int
        Lanes to compute.
    out : (4, L) array
        Overwritten: rows ``||w||_inf``, ``||W||_inf`` and ``tau``; row 3 scratch.
    """
    m, n = W.shape[0], W.shape[1]
    wrench, matrix, tension, row = out[0], out[1], out[2], out[3]
    for b in range(count):
        wrench[b] = 0.0
        matrix[b] = 0.0
        tension[b] = 0.0
    for i in range(m):
        for b in range(count):
            row[b] = 0.0
        for j in range(n):
            for b in range(count):
                row[b] += abs(W[i, j, b])
        for b in range(count):
            matrix[b] = max(matrix[b], row[b])
            wrench[b] = max(wrench[b], abs(w[i, b]))
            share = abs(w[i, b]) / (row[b] if row[b] > 0.0 else 1.0)
            tension[b] = max(tension[b], share) if row[b] > 0.0 else tension[b]
    for j in range(n):
        for b in range(count):
            low, high = abs(t_lo[j, b]), abs(t_hi[j, b])
            tension[b] = max(tension[b], low) if low < math.inf else tension[b]
            tension[b] = max(tension[b], high) if high < math.inf else tension[b]


@kernel("f2 f1 f1 f1")
def scales(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray) -> tuple[float, float, float]:
    """``(||w||_inf, ||W||_inf, tau)`` of one problem: :func:`lane_scales` with one lane.

    Parameters
    ----------
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Bounds, N.
    """
    return scales_into(W, w, t_lo, t_hi, np.empty(4))


# declared, not inner: every caller's arrays take this one version, so the one-lane kernel is compiled once
@kernel("f2 f1 f1 f1 w1")
def scales_into(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray,
                scratch: np.ndarray) -> tuple[float, float, float]:
    """:func:`scales` with the caller's scratch, so that a tick allocates nothing for it.

    Parameters
    ----------
    W, w, t_lo, t_hi : arrays
        As :func:`scales`.
    scratch : (>= 4,) array
        Overwritten.
    """
    out = scratch[:4][:, None]
    lane_scales(W[:, :, None], w[:, None], t_lo[:, None], t_hi[:, None], 1, out)
    return out[0, 0], out[1, 0], out[2, 0]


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


@kernel("f2 f1 f1 f1 f1 f1 f2 w2 w1")
def prepare(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, weights: np.ndarray,
            t_ref: np.ndarray, terms: np.ndarray, qr: np.ndarray,
            scratch: np.ndarray) -> tuple[int, int, float, float, float, float]:
    """What a new problem needs, in one call: :func:`check_inputs`, :func:`factorize`, :func:`scales`.

    Parameters
    ----------
    W, w, t_lo, t_hi, weights, t_ref : arrays
        The problem.
    terms : (k, n + 2) array
        Its quadratic terms, ``[a_k, b_k, rho_k]`` per row.
    qr : (n + 2, m) array
        Overwritten with the factorisation (when the checks pass).
    scratch : (>= 4,) array
        Overwritten (:func:`scales_into`'s; a tick's workspace, so that it allocates nothing).

    Returns
    -------
    (code, index, value, wrench, matrix, tension)
        ``code`` 0, a ``BAD_*`` code (``BAD_W_RANK`` with the rank estimate
        in ``value``) or ``FORCES_OVERFLOW`` (``||W||_inf tau`` above
        :data:`LARGEST_FORCE`, in ``value``), then the three scales of :func:`scales`.
    """
    code, index, value = check_inputs(W, w, t_lo, t_hi, weights, t_ref, terms)
    if code != 0:
        return code, index, value, 0.0, 0.0, 0.0
    ratio = factorize(W, qr)
    if not ratio > RANK_TOL:
        return BAD_W_RANK, -1, ratio, 0.0, 0.0, 0.0
    wrench, matrix, tension = scales_into(W, w, t_lo, t_hi, scratch)
    if not matrix * tension <= LARGEST_FORCE:
        return FORCES_OVERFLOW, -1, matrix * tension, 0.0, 0.0, 0.0
    return 0, -1, ratio, wrench, matrix, tension


@inner
def lane_interval(t_particular: np.ndarray, direction: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, count: int,
                  out: np.ndarray) -> None:
    """The interval ``[m_lo, m_hi]`` of ``t_lo <= T_bar + n m <= t_hi`` (eq. 34) and its end cables, lane by lane.

    Cable i bounds m between ``(t_lo,i - T_bar,i) / n_i`` and ``(t_hi,i - T_bar,i) / n_i``.
    Cables with ``|n_i| <= NULL_COMPONENT_TOL`` are not divided by: they
    constrain nothing when ``T_bar_i`` is within its bounds (to a slack of
    ``FIXED_CABLE_RTOL`` times ``max(|T_bar|_inf, largest finite |bound|)``)
    and empty the interval, ``(inf, -inf)``, otherwise.  Lane b is the
    problem in the last index of every array; each step is a loop over the
    lanes without a branch, which numba vectorises; :func:`interval_limits`
    is the one-lane call.

    Parameters
    ----------
    t_particular, direction : (n, L) arrays
        ``T_bar`` and the unit null vector n.
    t_lo, t_hi : (n, L) arrays
        Bounds, N.
    count : int
        Lanes to compute.
    out : (6, L) array
        Overwritten: rows ``m_lo``, ``m_hi`` (N) and the first cable setting
        each end (-1.0 for an infinite end, both -1.0 when a fixed cable
        empties the interval); rows 4 and 5 scratch.
    """
    n = t_particular.shape[0]
    m_lo, m_hi, cable_lo, cable_hi, scale, fixed = out[0], out[1], out[2], out[3], out[4], out[5]
    for b in range(count):
        m_lo[b], m_hi[b] = -math.inf, math.inf
        cable_lo[b], cable_hi[b] = -1.0, -1.0
        scale[b] = 0.0
    for i in range(n):
        for b in range(count):
            n_i = direction[i, b]
            free = abs(n_i) > NULL_COMPONENT_TOL
            divisor = n_i if free else 1.0
            from_lo = (t_lo[i, b] - t_particular[i, b]) / divisor
            from_hi = (t_hi[i, b] - t_particular[i, b]) / divisor
            swap = from_lo > from_hi
            low, high = (from_hi, from_lo) if swap else (from_lo, from_hi)
            raise_lo = free and low > m_lo[b]
            lower_hi = free and high < m_hi[b]
            m_lo[b] = low if raise_lo else m_lo[b]
            cable_lo[b] = float(i) if raise_lo else cable_lo[b]
            m_hi[b] = high if lower_hi else m_hi[b]
            cable_hi[b] = float(i) if lower_hi else cable_hi[b]
            bound_lo, bound_hi = abs(t_lo[i, b]), abs(t_hi[i, b])
            scale[b] = max(scale[b], abs(t_particular[i, b]))
            scale[b] = max(scale[b], bound_lo) if bound_lo < math.inf else scale[b]
            scale[b] = max(scale[b], bound_hi) if bound_hi < math.inf else scale[b]
    for b in range(count):
        fixed[b] = 0.0
        scale[b] *= FIXED_CABLE_RTOL
    for i in range(n):
        for b in range(count):
            outside = (abs(direction[i, b]) <= NULL_COMPONENT_TOL
                       and (t_particular[i, b] < t_lo[i, b] - scale[b] or t_particular[i, b] > t_hi[i, b] + scale[b]))
            fixed[b] = 1.0 if outside else fixed[b]
    for b in range(count):
        blocked = fixed[b] != 0.0
        m_lo[b] = math.inf if blocked else m_lo[b]
        m_hi[b] = -math.inf if blocked else m_hi[b]
        cable_lo[b] = -1.0 if blocked else cable_lo[b]
        cable_hi[b] = -1.0 if blocked else cable_hi[b]


# its one-lane call of lane_interval is of the types of the closed form's (writable T_bar and n), so that
# lane_interval has one one-lane version
@kernel("w1 w1 f1 f1 w1")
def interval_limits(t_particular: np.ndarray, direction: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray,
                    scratch: np.ndarray) -> tuple[float, float, int, int]:
    """The interval ``[m_lo, m_hi]`` of one problem and the cables at its ends: :func:`lane_interval`, one lane.

    Parameters
    ----------
    t_particular, direction : (n,) writable arrays
        ``T_bar`` and the unit null vector n (not written).
    t_lo, t_hi : (n,) arrays
        Bounds, N.
    scratch : (>= 6,) array
        Overwritten (a tick's workspace, so that it allocates nothing).

    Returns
    -------
    (m_lo, m_hi, cable_lo, cable_hi)
        The interval (N) and the first cable setting each end (-1 for an
        infinite end, both -1 when a fixed cable empties the interval).
    """
    out = scratch[:6][:, None]
    lane_interval(t_particular[:, None], direction[:, None], t_lo[:, None], t_hi[:, None], 1, out)
    return out[0, 0], out[1, 0], int(out[2, 0]), int(out[3, 0])


@inner
def lane_gradient(T: np.ndarray, weights: np.ndarray, t_ref: np.ndarray, terms: np.ndarray, count: int,
                  g: np.ndarray, miss: np.ndarray) -> None:
    """``H T + f``, the gradient of J at T, into ``g``, without forming H, lane by lane.

    ``H = diag(c) + sum_k rho_k a_k a_k'`` and ``f = -c T_ref - sum_k rho_k b_k a_k``.

    Parameters
    ----------
    T : (n, L) array
        Tensions, N.
    weights, t_ref : (n, L) arrays
        ``c`` and ``T_ref``.
    terms : (k, n + 2, L) array
        The quadratic terms, one per row: ``a_k``, then ``b_k``, then ``rho_k``.
    count : int
        Lanes to compute.
    g : (n, L) array
        Overwritten with the gradient.
    miss : (L,) array
        Scratch.
    """
    n = T.shape[0]
    for i in range(n):
        for b in range(count):
            g[i, b] = weights[i, b] * (T[i, b] - t_ref[i, b])
    for k in range(terms.shape[0]):
        for b in range(count):
            miss[b] = -terms[k, n, b]
        for i in range(n):
            for b in range(count):
                miss[b] += terms[k, i, b] * T[i, b]
        for b in range(count):
            miss[b] *= terms[k, n + 1, b]
        for i in range(n):
            for b in range(count):
                g[i, b] += miss[b] * terms[k, i, b]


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


@inner
def lane_check(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, T: np.ndarray,
               residual_tol: np.ndarray, bound_tol: np.ndarray, residual_rtol: float, bound_rtol: float, count: int,
               out: np.ndarray) -> None:
    """Residual ``||W T - w||_inf``, worst bound violation, margin, and whether both are within tolerance, by lane.

    The tolerances applied are the problem's, and no more than the same
    relative tolerances of the answer's own size, where its rounding lives
    (:mod:`taut.allocation.verify`): the residual within ``min(residual_tol,
    residual_rtol max(||w||_inf, ||W||_inf ||T||_inf, tiny))``, the violation
    within ``min(bound_tol, bound_rtol max(||T||_inf, tiny))``.  Non-finite
    tensions give an infinite residual and ``passed`` False.  Lane b is the
    problem in the last index of every array; each step is a loop over the
    lanes without a branch, which numba vectorises; :func:`check_tensions` is
    the one-lane call.

    Parameters
    ----------
    W, w : (m, n, L), (m, L) arrays
        Structure matrices and wrenches.
    t_lo, t_hi : (n, L) arrays
        The bounds T must satisfy (possibly rate-limited), N.
    T : (n, L) array
        Tensions, N.
    residual_tol, bound_tol : (L,) arrays
        The problems' tolerances (:mod:`taut.allocation.verify`).
    residual_rtol, bound_rtol : float
        The relative tolerances they were made with.
    count : int
        Lanes to check.
    out : (7, L) array
        Overwritten: rows residual, violation, ``margin = min_i min(T_i -
        t_lo,i, t_hi,i - T_i)`` (N; inf when no bound is finite, negative when
        one is violated), passed (1.0 or 0.0), the residual and the bound
        tolerance applied (:func:`tolerance_units` of the answer, capped by the
        problem's); row 6 scratch.
    """
    m, n = W.shape[0], W.shape[1]
    residual, violation, margin, passed = out[0], out[1], out[2], out[3]
    applied, applied_bound, matrix = out[4], out[5], out[6]
    # scratch until the rows are written: W T - w and |W_i|_1 of a row, ||T||_inf, ||w||_inf
    total, row_sum, size, wrench = applied, violation, margin, applied_bound
    for b in range(count):
        residual[b] = 0.0
        size[b] = 0.0
        matrix[b] = 0.0
        wrench[b] = 0.0
        passed[b] = 1.0                # all finite until the end
    for j in range(n):
        for b in range(count):
            passed[b] = passed[b] if abs(T[j, b]) < math.inf else 0.0
            size[b] = max(size[b], abs(T[j, b]))
    for i in range(m):
        for b in range(count):
            total[b] = -w[i, b]
            row_sum[b] = 0.0
        for j in range(n):
            for b in range(count):
                total[b] += W[i, j, b] * T[j, b]
                row_sum[b] += abs(W[i, j, b])
        for b in range(count):
            residual[b] = max(residual[b], abs(total[b]))
            matrix[b] = max(matrix[b], row_sum[b])
            wrench[b] = max(wrench[b], abs(w[i, b]))
    for b in range(count):
        residual_unit, tension_unit = tolerance_units(wrench[b], matrix[b], size[b])
        applied[b] = min(residual_tol[b], residual_rtol * residual_unit)
        applied_bound[b] = min(bound_tol[b], bound_rtol * tension_unit)
        margin[b] = -math.inf          # the worst excess over a bound until the end
    for j in range(n):
        for b in range(count):
            margin[b] = max(margin[b], t_lo[j, b] - T[j, b], T[j, b] - t_hi[j, b])
    for b in range(count):
        finite = passed[b] != 0.0
        worst = margin[b]
        applied[b] = applied[b] if finite else residual_tol[b]
        applied_bound[b] = applied_bound[b] if finite else bound_tol[b]
        violation[b] = max(worst, 0.0) if finite else math.inf
        residual[b] = residual[b] if finite else math.inf
        margin[b] = -worst if finite else -math.inf
        passed[b] = 1.0 if finite and residual[b] <= applied[b] and violation[b] <= applied_bound[b] else 0.0


@kernel("f2 f1 f1 f1 f1 f f f f")
def check_tensions(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, T: np.ndarray,
                   residual_tol: float, bound_tol: float, residual_rtol: float,
                   bound_rtol: float) -> tuple[float, float, float, bool, float, float]:
    """The check of one problem's tensions: :func:`lane_check` with one lane.

    Parameters
    ----------
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        The bounds T must satisfy (possibly rate-limited), N.
    T : (n,) array
        Tensions, N.
    residual_tol, bound_tol : float
        The problem's tolerances (:mod:`taut.allocation.verify`).
    residual_rtol, bound_rtol : float
        The relative tolerances they were made with.

    Returns
    -------
    (residual, violation, margin, passed, residual tolerance applied, bound tolerance applied)
        As :func:`lane_check`'s rows (non-finite tensions: inf, inf, -inf, False and the problem's tolerances).
    """
    scratch = np.empty(9)
    scratch[7] = residual_tol
    scratch[8] = bound_tol
    return check_tensions_into(W, w, t_lo, t_hi, T, scratch[7:8], scratch[8:9], residual_rtol, bound_rtol, scratch)


# declared, not inner: every caller's arrays take this one version, so the one-lane kernel is compiled once
@kernel("f2 f1 f1 f1 f1 f1 f1 f f w1")
def check_tensions_into(W: np.ndarray, w: np.ndarray, t_lo: np.ndarray, t_hi: np.ndarray, T: np.ndarray,
                        residual_tol: np.ndarray, bound_tol: np.ndarray, residual_rtol: float, bound_rtol: float,
                        scratch: np.ndarray) -> tuple[float, float, float, bool, float, float]:
    """:func:`check_tensions` with the tolerances as one-entry arrays and the caller's scratch (a tick's workspace).

    Parameters
    ----------
    W, w, t_lo, t_hi, T, residual_rtol, bound_rtol
        As :func:`check_tensions`.
    residual_tol, bound_tol : (1,) arrays
        The tolerances.
    scratch : (>= 7,) array
        Overwritten (not overlapping the other arguments).
    """
    out = scratch[:7][:, None]
    lane_check(W[:, :, None], w[:, None], t_lo[:, None], t_hi[:, None], T[:, None], residual_tol, bound_tol,
               residual_rtol, bound_rtol, 1, out)
    return out[0, 0], out[1, 0], out[2, 0], out[3, 0] != 0.0, out[4, 0], out[5, 0]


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
