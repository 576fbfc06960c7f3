"""The compiled tick: what every allocation does around its method, in as few compiled calls as it can.

One tick of :meth:`~taut.allocation.allocator.Allocator.solve` (and of its
array door, :meth:`~taut.allocation.allocator.Allocator.solve_arrays`) is

1. :func:`prepare_tick`: the value checks of the problem (finite, bounds in
   order, weights positive, terms finite; the shapes are Python's), the
   column-pivoted QR of ``W'`` with its rank test (:mod:`taut.allocation.kernels`),
   the tolerances of :mod:`taut.allocation.verify`, the bounds tightened by
   the rate limit around the previous tensions, and ``H``, ``f`` of the QP;
2. the method: a back-end's ``solve`` called from Python (a solver), or, for a
   method that is itself a kernel (the closed form of
   :mod:`taut.allocation.backends.closed_form`), that kernel, inside the same
   compiled call as steps 1 and 3;
3. :func:`finish_tick`: the verification of the tensions (wrench residual and
   bounds against the tolerances; tensions outside a bound by no more than the
   tolerance are clipped onto it and checked again), the objective at them,
   for r = 1 the interval of m within the (rate-limited) bounds and m itself
   (eq. 34), and the tensions kept as the previous ones for the next tick.

The three stages (:func:`begin`, :func:`verify`, :func:`describe`) are
kernels of their own, compiled once and called by each tick kernel (one
compile of each, not one per caller).

A problem built beforehand (:class:`~taut.allocation.problem.AllocationProblem`)
was checked and factorised when it was made; its tick skips the checks and
uses its factorisation, which the allocator copies in (``CHECK`` 0).

Everything a tick keeps lives in one C-contiguous float array per problem
shape, the *workspace* (:func:`layout`): the settings the allocator writes
(``ROWS`` ... ``NULL_INFO``), the figures the kernels write (``INDEX`` ...
``ITERATIONS``), the scratch of the lane kernels' one-lane calls (``LANE``),
and the tick's arrays: copies of W, w and the problem's vectors
(t_min, t_max; weights and t_ref, which the allocator writes), the
factorisation, the rows ``[w, t_lo, w]`` and ``[w, t_hi, w]`` (so that
``[t_lo; w]``, DAQP's layout, and ``[w; t_lo]``, OSQP's, are views of them),
H, f, scratch, the previous tensions, the quadratic terms (``TERM_COUNT``
rows) and last a compiled method's own area (:func:`method_area`: what its
solver reads and writes, e.g. DAQP's C structures).  One array is one argument: numba's dispatcher spends more per
argument of a call than the arithmetic of a small tick takes; and a
tick allocates no array of its own.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from taut.allocation.kernels import (
    TWO_NORM,
    check_tensions_into,
    interval_limits,
    norm_objective,
    objective,
    prepare,
    quadratic,
    scales_into,
    tolerance_units,
)
from taut.allocation.qp_data import QPData, is_constant_vector
from taut.allocation.qr import null_direction, particular_solution
from taut.jit import inner, kernel
from taut.typing import FLOAT64, FloatArray

#: The workspace's first entries: its shape and the settings (written by the allocator), then the figures of a
#: tick (written by the kernels): a failed check's index and value; the units the tolerances are relative to and
#: the problem's tolerances and those the last check applied (``kernels.lane_check``);
#: whether the rate limit tightened a bound; the verification's figures; the objective; for r = 1 the interval
#: of m and m; a compiled method's status, one figure of its own and its iterations; then ``LANE_ROOM``
#: entries of scratch for the one-lane calls of the lane kernels (their output rows).
ROWS, CABLES, TERM_CAPACITY, HAVE_PREV, MAX_RATE, CHECK, TERM_GIVEN, RESIDUAL_RTOL, BOUND_RTOL, METHOD_BOUND_RTOL, \
    OBJECTIVE, P, NULL_INFO, TERM_COUNT, INDEX, VALUE, RESIDUAL_UNIT, TENSION_UNIT, RESIDUAL_TOL, BOUND_TOL, \
    CHECKED_RESIDUAL_TOL, CHECKED_BOUND_TOL, RATE_LIMITED, RESIDUAL, VIOLATION, MARGIN, OBJECTIVE_VALUE, M_LO, M_HI, \
    M, STATUS, EXTRA, ITERATIONS, LANE = range(34)
#: The rows of the largest one-lane output, the closed form's
#: (:func:`~taut.allocation.backends.closed_form.line_optimum`).
LANE_ROOM = 9
#: Where the tick's arrays start.
HEAD = LANE + LANE_ROOM

#: Codes of :func:`finish_tick`: the tensions passed the checks, failed them, or were not finite; and of a
#: compiled method's tick, the method gave no tensions.
PASSED, FAILED_CHECK, NOT_FINITE, NO_TENSIONS = 0, 1, 2, 3


@kernel("i i")
def layout(m: int, n: int) -> tuple[int, int, int, int, int, int, int, int, int, int, int]:
    """Where the arrays of an (m, n) tick start in its workspace.

    Parameters
    ----------
    m, n : int
        Wrench rows and cables.

    Returns
    -------
    tuple of int
        The offsets of W (m x n, row-major), w (m), the vectors t_min, t_max,
        weights and t_ref (n each), the factorisation ((n + 2) x m), the rows
        ``[w, t_lo, w]`` and ``[w, t_hi, w]`` (2m + n each), H (n x n), f (n),
        scratch (4 x n), the previous tensions (n) and the terms
        (``TERM_CAPACITY`` rows of n + 2, the last part of the workspace).
    """
    W0 = HEAD
    w0 = W0 + m * n
    vectors0 = w0 + m
    qr0 = vectors0 + 4 * n
    lower0 = qr0 + (n + 2) * m
    upper0 = lower0 + 2 * m + n
    H0 = upper0 + 2 * m + n
    f0 = H0 + n * n
    work0 = f0 + n
    prev0 = work0 + 4 * n
    return W0, w0, vectors0, qr0, lower0, upper0, H0, f0, work0, prev0, prev0 + n


@inner
def limit_bounds(t_min: np.ndarray, t_max: np.ndarray, t_prev: np.ndarray, have_prev: bool, max_rate: float,
                 t_lo: np.ndarray, t_hi: np.ndarray) -> bool:
    """``t_lo, t_hi = max(t_min, T_prev - max_rate), min(t_max, T_prev + max_rate)``; whether any tightened.

    Without previous tensions, or with an infinite ``max_rate``, the bounds
    are ``t_min`` and ``t_max``.  Where the two limits cross (T_prev was
    outside ``[t_min, t_max]`` by more than ``max_rate``: the bounds changed
    between ticks) both are the physical bound nearest to T_prev.

    Parameters
    ----------
    t_min, t_max : (n,) arrays
        The problem's bounds, N.
    t_prev : (n,) array
        The previous tensions, N (read when ``have_prev``).
    have_prev : bool
        Whether there are previous tensions.
    max_rate : float
        Largest change per tick, N (inf: none).
    t_lo, t_hi : (n,) arrays
        Overwritten with the tick's bounds, N.
    """
    limited = have_prev and max_rate < math.inf
    tightened = False
    for j in range(t_min.shape[0]):
        lo, hi = t_min[j], t_max[j]
        if limited:
            lo = max(t_min[j], t_prev[j] - max_rate)
            hi = min(t_max[j], t_prev[j] + max_rate)
            if lo > hi:
                lo = hi = min(max(t_prev[j], t_min[j]), t_max[j])
            if lo > t_min[j] or hi < t_max[j]:
                tightened = True
        t_lo[j] = lo
        t_hi[j] = hi
    return tightened


@inner
def terms_of(ws: np.ndarray) -> np.ndarray:
    """The tick's quadratic terms, a (``TERM_COUNT``, n + 2) view of the workspace.

    Parameters
    ----------
    ws : array
        The workspace.
    """
    m, n = int(ws[ROWS]), int(ws[CABLES])
    start = layout(m, n)[10]
    return ws[start:start + int(ws[TERM_COUNT]) * (n + 2)].reshape((int(ws[TERM_COUNT]), n + 2))


@inner
def method_area(ws: np.ndarray) -> int:
    """Where a compiled method's own area starts in the workspace: after the room for ``TERM_CAPACITY`` terms.

    Parameters
    ----------
    ws : array
        The workspace.
    """
    n = int(ws[CABLES])
    return layout(int(ws[ROWS]), n)[10] + int(ws[TERM_CAPACITY]) * (n + 2)


@kernel("f2 f1 f1 f1 f2 f1 f f c1")
def begin(W: np.ndarray, w: np.ndarray, t_min: np.ndarray, t_max: np.ndarray, terms: np.ndarray,
          term_a: np.ndarray, term_b: float, rho: float, ws: np.ndarray) -> int:
    """Step 1 of a tick without H and f: :func:`prepare_tick` (whose arguments these are) but for them.

    Parameters
    ----------
    W, w, t_min, t_max, terms, term_a, term_b, rho, ws
        As :func:`prepare_tick`.
    """
    m, n = W.shape
    W0, w0, vectors0, qr0, lower0, upper0, _, _, _, prev0, terms0 = layout(m, n)
    for i in range(m):
        for j in range(n):
            ws[W0 + i * n + j] = W[i, j]
        ws[w0 + i] = ws[lower0 + i] = ws[lower0 + m + n + i] = ws[upper0 + i] = ws[upper0 + m + n + i] = w[i]
    for j in range(n):
        ws[vectors0 + j] = t_min[j]
        ws[vectors0 + n + j] = t_max[j]
    if ws[TERM_GIVEN] != 0.0:
        for j in range(n):
            ws[terms0 + j] = term_a[j]
        ws[terms0 + n] = term_b
        ws[terms0 + n + 1] = rho
        ws[TERM_COUNT] = 1.0
    else:
        for k in range(terms.shape[0]):
            for j in range(n + 2):
                ws[terms0 + k * (n + 2) + j] = terms[k, j]
        ws[TERM_COUNT] = terms.shape[0]
    weights, t_ref = ws[vectors0 + 2 * n:vectors0 + 3 * n], ws[vectors0 + 3 * n:qr0]
    qr = ws[qr0:lower0].reshape((n + 2, m))
    if ws[CHECK] != 0.0:
        code, index, value, wrench, matrix, tension = prepare(W, w, t_min, t_max, weights, t_ref, terms_of(ws), qr,
                                                              ws[LANE:HEAD])
        if code != 0:
            ws[INDEX] = index
            ws[VALUE] = value
            return code
    else:
        wrench, matrix, tension = scales_into(W, w, t_min, t_max, ws[LANE:HEAD])
    ws[RESIDUAL_UNIT], ws[TENSION_UNIT] = tolerance_units(wrench, matrix, tension)
    ws[RESIDUAL_TOL] = ws[RESIDUAL_RTOL] * ws[RESIDUAL_UNIT]
    ws[BOUND_TOL] = ws[BOUND_RTOL] * ws[TENSION_UNIT]
    tightened = limit_bounds(t_min, t_max, ws[prev0:terms0], ws[HAVE_PREV] != 0.0, ws[MAX_RATE],
                             ws[lower0 + m:lower0 + m + n], ws[upper0 + m:upper0 + m + n])
    ws[RATE_LIMITED] = 1.0 if tightened else 0.0
    return 0


@kernel("f2 f1 f1 f1 f2 f1 f f c1")
def prepare_tick(W: np.ndarray, w: np.ndarray, t_min: np.ndarray, t_max: np.ndarray, terms: np.ndarray,
                 term_a: np.ndarray, term_b: float, rho: float, ws: np.ndarray) -> int:
    """Step 1 of a tick (module docstring): checks and factorisation, tolerances, rate-limited bounds, H and f.

    Parameters
    ----------
    W, w : (m, n), (m,) arrays
        Structure matrix and wrench.
    t_min, t_max : (n,) arrays
        The problem's bounds, N (the weights and the reference are the
        workspace's, written by the allocator).
    terms : (k, n + 2) array
        The quadratic terms, ``[a_k, b_k, rho_k]`` per row (not read with ``TERM_GIVEN``).
    term_a : (n,) array
        With ``TERM_GIVEN``, the row of the one term (the array door's); not read otherwise.
    term_b, rho : float
        Its target and weight.
    ws : array
        The workspace (:func:`layout`): its settings are read (with ``CHECK``
        0, its factorisation too), the rest is written (a failed check's
        ``INDEX`` and ``VALUE``, the units, the tolerances, ``RATE_LIMITED``,
        ``TERM_COUNT``, the arrays).

    Returns
    -------
    int
        0, or the ``BAD_*`` code of :func:`taut.allocation.kernels.check_inputs`
        (``BAD_W_RANK`` for a rank-deficient W, its rank estimate in ``VALUE``).
    """
    code = begin(W, w, t_min, t_max, terms, term_a, term_b, rho, ws)
    if code == 0:
        m, n = W.shape
        _, _, vectors0, qr0, _, _, H0, f0, work0, _, _ = layout(m, n)
        quadratic(ws[vectors0 + 2 * n:vectors0 + 3 * n], ws[vectors0 + 3 * n:qr0], terms_of(ws),
                  ws[H0:f0].reshape((n, n)), ws[f0:work0])
    return code


@kernel("c1 f1 w1")
def verify(ws: np.ndarray, T: np.ndarray, final: np.ndarray) -> int:
    """The verification of step 3: the figures into ``ws``, the checked (possibly clipped) tensions into ``final``.

    Parameters
    ----------
    ws, T, final
        As :func:`finish_tick`.
    """
    m, n = int(ws[ROWS]), int(ws[CABLES])
    if T.shape[0] != n or final.shape[0] != n:
        return NOT_FINITE
    W0, w0, _, _, lower0, upper0, _, _, _, _, _ = layout(m, n)
    W = ws[W0:w0].reshape((m, n))
    w = ws[w0:w0 + m]
    t_lo, t_hi = ws[lower0 + m:lower0 + m + n], ws[upper0 + m:upper0 + m + n]
    # the tolerances as views of the workspace, and its scratch of the one-lane calls
    residual_tol, bound_tol = ws[RESIDUAL_TOL:RESIDUAL_TOL + 1], ws[BOUND_TOL:BOUND_TOL + 1]
    scratch = ws[LANE:HEAD]
    rtol, bound_rtol = ws[RESIDUAL_RTOL], ws[BOUND_RTOL]
    residual, violation, margin, passed, applied, applied_bound = check_tensions_into(
        W, w, t_lo, t_hi, T, residual_tol, bound_tol, rtol, bound_rtol, scratch)
    if residual == math.inf:
        return NOT_FINITE
    for j in range(n):
        final[j] = T[j]
    if passed and violation > 0.0:
        # Within tolerance but outside a bound (solver round-off): clipped, so that the bounds and the rate
        # limit hold exactly, and the clipped tensions checked.
        for j in range(n):
            final[j] = min(max(final[j], t_lo[j]), t_hi[j])
        residual, violation, margin, passed, applied, applied_bound = check_tensions_into(
            W, w, t_lo, t_hi, final, residual_tol, bound_tol, rtol, bound_rtol, scratch)
    ws[RESIDUAL] = residual
    ws[VIOLATION] = violation
    ws[MARGIN] = margin
    ws[CHECKED_RESIDUAL_TOL] = applied
    ws[CHECKED_BOUND_TOL] = applied_bound
    return PASSED if passed else FAILED_CHECK


@kernel("c1 f1 b")
def describe(ws: np.ndarray, final: np.ndarray, interval: bool) -> None:
    """The rest of step 3: the objective, for r = 1 the interval of m and m, the tensions kept as the previous.

    Parameters
    ----------
    ws, final
        As :func:`finish_tick` (``final`` the checked tensions).
    interval : bool
        Compute the interval of m and m (r = 1 and ``NULL_INFO``).
    """
    m, n = int(ws[ROWS]), int(ws[CABLES])
    _, w0, vectors0, qr0, lower0, upper0, _, _, work0, prev0, _ = layout(m, n)
    t_min, t_max = ws[vectors0:vectors0 + n], ws[vectors0 + n:vectors0 + 2 * n]
    weights, t_ref = ws[vectors0 + 2 * n:vectors0 + 3 * n], ws[vectors0 + 3 * n:qr0]
    code = int(ws[OBJECTIVE])
    if code == TWO_NORM:
        ws[OBJECTIVE_VALUE] = objective(final, weights, t_ref, terms_of(ws))
    else:
        ws[OBJECTIVE_VALUE] = norm_objective(code, ws[P], final, weights, t_ref, t_min, t_max)
    if interval:
        qr = ws[qr0:lower0].reshape((n + 2, m))
        w = ws[w0:w0 + m]
        t_particular, direction = ws[work0:work0 + n], ws[work0 + n:work0 + 2 * n]    # work rows 0 and 1
        particular_solution(qr, w, t_particular)
        null_direction(qr, direction)
        m_lo, m_hi, _, _ = interval_limits(t_particular, direction, ws[lower0 + m:lower0 + m + n],
                                           ws[upper0 + m:upper0 + m + n], ws[LANE:HEAD])
        value = 0.0
        for j in range(n):
            value += direction[j] * (final[j] - t_particular[j])
        ws[M_LO] = m_lo
        ws[M_HI] = m_hi
        ws[M] = value
    for j in range(n):
        ws[prev0 + j] = final[j]
    ws[HAVE_PREV] = 1.0


@kernel("f1 w1 c1")
def finish_tick(T: np.ndarray, final: np.ndarray, ws: np.ndarray) -> int:
    """Step 3 of a tick (module docstring) on tensions ``T`` from a back-end or a fallback.

    Parameters
    ----------
    T : (n,) array
        The tensions to check, N.
    final : (n,) array
        Overwritten: the checked tensions (``T``, clipped onto a bound it
        leaves within tolerance).
    ws : array
        The workspace of the tick (:func:`prepare_tick`): the figures, the
        objective, for r = 1 with ``NULL_INFO`` the interval of m and m, and
        the previous tensions (``final``) are written.

    Returns
    -------
    int
        ``PASSED``, ``FAILED_CHECK`` or ``NOT_FINITE`` (not finite, or not of
        length n; then nothing else is written).
    """
    code = verify(ws, T, final)
    if code != NOT_FINITE:
        describe(ws, final, ws[NULL_INFO] != 0.0 and ws[CABLES] - ws[ROWS] == 1.0)
    return code


class Workspace:
    """The arrays of one problem shape ``(m, n)``, reused from tick to tick (an allocator runs one at a time).

    ``flat`` is the tick's workspace (:func:`layout`), the other arrays views
    of it or vectors the array door passes.  A back-end reads the
    :class:`~taut.allocation.qp_data.QPData` ``qp`` during its call only (its
    arrays are this workspace's, refilled next tick).

    Parameters
    ----------
    m, n : int
        Wrench rows and cables.
    capacity : int
        How many quadratic terms a tick may have.
    area : (k,) array, optional
        The initial content of a compiled method's area (:func:`method_area`), if its tick has one.
    """

    __slots__ = ("H", "capacity", "compiled", "constants", "cost", "door", "f", "fast", "figures",
                 "flat", "interval", "m", "mode", "n", "no_terms", "qp", "qr", "reference", "t_prev", "t_ref",
                 "term_views", "vector_shape", "warm", "weights", "work", "zeros")

    def __init__(self, m: int, n: int, capacity: int, area: FloatArray | None = None) -> None:
        self.m, self.n, self.capacity = m, n, capacity
        _, _, vectors0, qr0, lower0, upper0, H0, f0, work0, prev0, terms0 = layout(m, n)
        area0 = terms0 + capacity * (n + 2)
        self.flat = flat = np.zeros(area0 + (0 if area is None else area.shape[0]))
        if area is not None:
            flat[area0:] = area
        flat[ROWS], flat[CABLES], flat[TERM_CAPACITY] = m, n, capacity
        t_min, t_max = flat[vectors0:vectors0 + n], flat[vectors0 + n:vectors0 + 2 * n]
        self.weights, self.t_ref = flat[vectors0 + 2 * n:vectors0 + 3 * n], flat[vectors0 + 3 * n:qr0]
        self.weights[:] = 1.0
        self.cost = self.reference = None       # what weights and t_ref hold (None: the defaults)
        self.qr = flat[qr0:lower0].reshape(n + 2, m)
        self.H, self.f = flat[H0:f0].reshape(n, n), flat[f0:work0]
        self.work, self.t_prev = flat[work0:prev0].reshape(4, n), flat[prev0:terms0]
        self.term_views = [flat[terms0:terms0 + k * (n + 2)].reshape(k, n + 2) for k in range(capacity + 1)]
        self.figures = flat[RESIDUAL:M + 1]     # residual, violation, margin, objective, m_lo, m_hi, m
        # Writable vectors for the array door (numba passes a read-only array more slowly).
        self.zeros = np.zeros(n)
        self.constants: dict[float, FloatArray] = {}
        self.no_terms = np.zeros((0, n + 2))
        self.mode: tuple[Any, ...] = ()       # Allocator._tick's mode as written into flat
        self.compiled = self.fast = False       # the mode's: the whole tick compiled; a verified optimum is final
        self.warm = False                       # flat[HAVE_PREV] as a Python bool
        self.door = False
        self.interval = n - m == 1
        self.vector_shape = (n,)
        qp = self.qp = QPData.__new__(QPData)
        qp.m, qp.n, qp._qr, qp._H, qp._f = m, n, self.qr, None, None
        qp.t_lo, qp.t_hi = flat[lower0 + m:lower0 + m + n], flat[upper0 + m:upper0 + m + n]
        qp._lower_rows, qp._upper_rows = flat[lower0:upper0], flat[upper0:H0]
        qp.t_min, qp.t_max, qp.weights, qp.t_ref = t_min, t_max, self.weights, self.t_ref

    def terms(self, count: int) -> FloatArray:
        """The workspace's quadratic terms of a tick with ``count`` of them, a (count, n + 2) view.

        Parameters
        ----------
        count : int
            At most the capacity.
        """
        return self.term_views[count]

    def costs(self, weights: object, t_ref: object) -> bool:
        """Put the cost weights and reference into the workspace; False for what needs the checking conversion.

        None (or a problem's shared vector of 1 and 0) is the default, a float
        every cable's value, a float64 (n,) array its values (copied every
        tick: its owner may change it in place).

        Parameters
        ----------
        weights, t_ref : object
            As :meth:`Allocator.solve_arrays` takes them.
        """
        return self._cost(self.weights, "cost", weights, 1.0) and self._cost(self.t_ref, "reference", t_ref, 0.0)

    def _cost(self, target: FloatArray, name: str, value: object, default: float) -> bool:
        held = getattr(self, name)
        if value is None or (type(value) is np.ndarray and not value.flags.writeable
                             and is_constant_vector(value, default)):
            if held is not None:
                target[:] = default
                setattr(self, name, None)
            return True
        if type(value) is float or (type(value) is np.ndarray and value.dtype is FLOAT64
                                    and value.shape == self.vector_shape):
            target[:] = value
            setattr(self, name, value)
            return True
        return False

    def vector(self, value: object) -> FloatArray | None:
        """A bound of the array door as the kernels take it, or None (the checking conversion).

        Parameters
        ----------
        value : object
            A float (a writable vector of it, kept for the next ticks) or a
            float64 array of shape (n,) (itself).
        """
        if type(value) is float:
            vector = self.constants.get(value)
            if vector is None:
                if len(self.constants) > 64:        # a controller varying a scalar bound every tick
                    self.constants.clear()
                vector = self.constants[value] = np.full(self.n, value)
            return vector
        if type(value) is np.ndarray and value.dtype is FLOAT64 and value.shape == self.vector_shape:
            return self.writable(value)
        return None

    def writable(self, vector: FloatArray) -> FloatArray:
        """``vector``, or for a problem's shared read-only vector of one value this workspace's writable one.

        Parameters
        ----------
        vector : (n,) array
            A bound vector.
        """
        if vector.flags.writeable:
            return vector
        first = float(vector[0])
        return self.vector(first) if is_constant_vector(vector, first) else vector  # type: ignore[return-value]
