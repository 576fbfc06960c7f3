"""The tension-allocation problem: its inputs checked, its objective, its QP data made on demand.

A cable robot with ``n`` cables and ``m`` controlled wrench components asks for
tensions ``T`` (N) with ``W T = w`` and ``t_min <= T <= t_max``.  Among the
feasible tensions taut picks the optimum of the problem's ``objective``
(:data:`OBJECTIVES`, defined in docs/allocation.md); the default ``"2-norm"``
is the minimiser of

    J(T) = 1/2 * sum_i c_i (T_i - T_ref,i)^2 + 1/2 * sum_k rho_k (a_k . T - b_k)^2

which is the QP ``minimise 1/2 T' H T + f' T`` with

    H = diag(c) + sum_k rho_k a_k a_k'        f = -c * T_ref - sum_k rho_k b_k a_k.

The factor 1/2 on the quadratic terms is chosen so that ``rho`` weighs a term
against the tension cost ``c`` one for one (the paper's reduced controller,
``min ||T||^2 + rho (w_psi . T - I_B psi_b_dd* - D_psi)^2``, has the same
minimiser).

A problem is built on every control tick, so its construction is lean: the
types and shapes are checked in Python (a handful of attribute look-ups), the
values (finite, bounds in order, weights positive) and the rank of W in one
compiled kernel (:func:`taut.allocation.kernels.check_inputs` and
:func:`~taut.allocation.qr.factorize`), whose QR of ``W'`` the closed
forms and the null-space figures reuse.  ``H`` and ``f`` are formed only when a
QP back-end asks for them.

The other objectives (``"1-norm"``, ``"inf-norm"``, ``"max-margin"``,
``"p-norm"``) take the same weights ``c`` and reference ``T_ref`` (not
max-margin, which has neither) and no quadratic terms: a term
``rho (a . T - b)^2`` is in N^2 and would be added to a cost in N, so a
problem with terms and another objective is refused rather than given a
meaning of taut's invention.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from taut.allocation import kernels
from taut.allocation.qp_data import (
    CONSTANT_VECTORS,
    OBJECTIVE_CODES,
    OBJECTIVES,
    TWO_NORM,
    QPData,
    constant_vector,
    no_terms,
)
from taut.allocation.verify import ProblemScale, tolerance_units
from taut.errors import ProblemError, ProblemTypeError, RankDeficientError
from taut.typing import FloatArray


def all_finite(array: FloatArray) -> bool:
    """True when every entry is finite.

    Parameters
    ----------
    array : array
        Any shape, float.
    """
    return bool(kernels.all_finite(array.ravel()))


def _real_array(name: str, value: object) -> FloatArray:
    """``value`` as a fresh float64 array, refusing what would be coerced silently.

    Complex numbers (numpy would drop the imaginary part with only a warning),
    text (``"5"`` would be parsed), booleans, masked arrays (their mask would be
    ignored), ``None`` and ragged nesting are ``ProblemTypeError``s naming the
    argument.  The copy makes the problem independent of the caller's buffers.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value.copy()                      # the common case of a control loop
    if value is None:
        raise ProblemTypeError(f"{name} must be a number or an array of numbers, got None")
    if isinstance(value, np.ma.MaskedArray):
        raise ProblemTypeError(f"{name} is a masked array: its mask would be ignored; pass the values to use "
                               f"(e.g. np.ma.filled) or leave the masked cables out")
    if isinstance(value, (str, bytes)):
        raise ProblemTypeError(f"{name} must be numbers, got text {value!r}")
    try:
        array = np.array(value)
    except (TypeError, ValueError) as error:  # ragged nesting
        raise ProblemTypeError(f"{name} must be a rectangular array of numbers ({error})") from None
    if array.dtype.kind not in "iuf":
        what = {"c": "complex numbers", "b": "booleans", "U": "text", "S": "text", "O": "objects"}.get(
            array.dtype.kind, f"dtype {array.dtype}")
        raise ProblemTypeError(f"{name} must hold real numbers, got {what}")
    return array.astype(float, copy=array.dtype != np.float64)


def _per_cable(name: str, value: object, n: int) -> FloatArray:
    """A bound, weight or reference: a scalar for every cable, or one value per cable."""
    if type(value) is float or type(value) is int:   # not bool: a subclass of int
        return constant_vector(n, float(value))
    array = _real_array(name, value)
    if array.ndim == 0:
        return constant_vector(n, float(array))
    if array.shape != (n,):
        raise ProblemError(f"{name} must be a scalar or have shape ({n},), got shape {array.shape}")
    return array


def _real_number(name: str, value: object) -> float:
    """A real scalar as a float; complex, text, booleans and None are ``ProblemTypeError``s."""
    if type(value) is float or type(value) is int:
        return float(value)
    array = _real_array(name, value)
    if array.ndim != 0:
        raise ProblemError(f"{name} must be a number, got shape {array.shape}")
    return float(array)


class QuadraticTerm:
    """A soft objective term ``1/2 * rho * (a . T - b)^2``.

    Parameters
    ----------
    a : (n,) array
        Row acting on the tensions, e.g. the psi_b row of the full structure
        matrix (N m per N of tension).
    b : float
        Target of ``a . T`` in the units of ``a . T`` (e.g. N m).
    rho : float
        Non-negative weight relative to the tension cost weights ``c``.

    Raises
    ------
    ProblemTypeError
        An argument that is not real numbers.
    ProblemError
        ``a`` not 1-D or not finite, ``b`` or ``rho`` not finite, ``rho < 0``.

    Notes
    -----
    The term is stored as one row ``[a, b, rho]`` (``packed``, shape (1, n + 2)),
    the layout the kernels read the terms in.
    """

    __slots__ = ("packed",)

    packed: FloatArray

    def __init__(self, a: ArrayLike, b: float, rho: float) -> None:
        row = a if type(a) is np.ndarray and a.dtype == np.float64 else _real_array("QuadraticTerm.a", a)
        if row.ndim != 1:
            raise ProblemError(f"QuadraticTerm.a must be 1-D, got shape {row.shape}")
        target = b if type(b) is float else _real_number("QuadraticTerm.b", b)
        weight = rho if type(rho) is float else _real_number("QuadraticTerm.rho", rho)
        n = row.shape[0]
        packed = np.empty((1, n + 2))
        packed[0, :n] = row
        packed[0, n] = target
        packed[0, n + 1] = weight
        if not kernels.all_finite(packed[0]):
            if not math.isfinite(target):
                raise ProblemError("QuadraticTerm.b must be finite")
            if not math.isfinite(weight):
                raise ProblemError(f"QuadraticTerm.rho must be finite and >= 0, got {weight}")
            raise ProblemError("QuadraticTerm.a contains NaN or inf")
        if weight < 0.0:
            raise ProblemError(f"QuadraticTerm.rho must be finite and >= 0, got {weight}")
        object.__setattr__(self, "packed", packed)

    @property
    def a(self) -> FloatArray:
        """The row ``a`` (n,)."""
        return self.packed[0, :-2]

    @property
    def b(self) -> float:
        """The target ``b``."""
        return float(self.packed[0, -2])

    @property
    def rho(self) -> float:
        """The weight ``rho``."""
        return float(self.packed[0, -1])

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("a QuadraticTerm is immutable: make a new one")

    def __repr__(self) -> str:
        return f"QuadraticTerm(a={self.a!r}, b={self.b!r}, rho={self.rho!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, QuadraticTerm) and np.array_equal(self.packed, other.packed)

    __hash__ = None  # type: ignore[assignment]


_CHECK_MESSAGES = {
    kernels.BAD_W: "W contains NaN or inf",
    kernels.BAD_WRENCH: "w contains NaN or inf",
    kernels.NAN_T_MIN: "t_min contains NaN",
    kernels.NAN_T_MAX: "t_max contains NaN",
    kernels.INF_T_MIN: "t_min must be < inf",
    kernels.NEG_INF_T_MAX: "t_max must be > -inf",
    kernels.BAD_WEIGHTS: "weights must be finite and > 0",
    kernels.BAD_T_REF: "t_ref must be finite",
    kernels.BAD_TERM_ROW: "QuadraticTerm.a contains NaN or inf",
    kernels.BAD_TERM_TARGET: "QuadraticTerm.b must be finite",
}


class AllocationProblem:
    """One tension-allocation problem ``W T = w, t_min <= T <= t_max``.

    Parameters
    ----------
    W : (m, n) array
        Structure matrix: column i is the generalised force (N, N m) of a unit
        tension in cable i, in the frame the wrench ``w`` is expressed in.
    w : (m,) array
        Wrench (generalised force) the controller asks for, same frame.
    t_min, t_max : float or (n,) array
        Tension bounds in N; ``t_max`` may be ``inf``, ``t_min`` may be
        ``-inf`` (an unconstrained, fully actuated solve).
    weights : float or (n,) array, optional
        Cost weights ``c`` (> 0) of ``1/2 sum c_i (T_i - T_ref,i)^2`` (and of the
        1-, inf- and p-norm objectives); default 1.
    t_ref : float or (n,) array, optional
        Reference tensions ``T_ref`` in N; default 0 (minimum 2-norm).
    terms : sequence of QuadraticTerm, optional
        Extra soft terms ``1/2 rho (a . T - b)^2`` (None: none); 2-norm only.
    objective : str
        What is optimised among the feasible tensions, one of
        :data:`OBJECTIVES` (docs/allocation.md defines each): ``"2-norm"``
        (default, the QP above), ``"1-norm"`` (``sum c_i |T_i - T_ref,i|``),
        ``"inf-norm"`` (``max_i c_i |T_i - T_ref,i|``), ``"max-margin"``
        (the largest ``s`` with ``t_min + s <= T <= t_max - s``, a bound that
        is infinite imposing nothing) or ``"p-norm"``
        (``(sum c_i |T_i - T_ref,i|^p)^(1/p)``).
    p : float, optional
        The exponent of ``"p-norm"``: a finite number > 1 (required there,
        refused with any other objective).

    Raises
    ------
    ProblemTypeError
        An argument that is not real numbers (complex, text, booleans, a
        masked array, None where numbers belong); also a ``TypeError``.
    ProblemError
        Wrong shapes, NaN or inf in ``W``/``w``, ``t_min > t_max``,
        non-positive weights, an unknown objective, a bad or misplaced ``p``,
        quadratic terms with an objective other than the 2-norm, weights or
        a reference with max-margin; also a ``ValueError``.
    RankDeficientError
        ``W`` has rank < m (a singular pose); a ``ProblemError``.

    Notes
    -----
    The problem holds its own copies of the arrays (a caller may reuse its
    buffers for the next tick) and is immutable.
    """

    __slots__ = ("W", "_bounded", "_packed_terms", "_qr", "_scale", "_scales", "m", "n", "objective", "p",
                 "redundancy", "t_max", "t_min", "t_ref", "terms", "tolerance_units", "w", "weights")

    W: FloatArray
    w: FloatArray
    t_min: FloatArray
    t_max: FloatArray
    weights: FloatArray
    t_ref: FloatArray
    terms: tuple[QuadraticTerm, ...]
    #: One of :data:`OBJECTIVES`.
    objective: str
    #: The exponent of ``"p-norm"`` (None for the other objectives).
    p: float | None
    #: Number of cables.
    n: int
    #: Number of wrench rows.
    m: int
    #: ``r = n - m``.
    redundancy: int
    #: ``(max(||w||, ||W|| tau), tau)``: the verification's tolerances are ``rtol`` times these
    #: (:mod:`taut.allocation.verify`).
    tolerance_units: tuple[float, float]
    _bounded: bool
    _packed_terms: FloatArray
    _qr: FloatArray
    _scales: tuple[float, float, float]
    _scale: Any

    def __init__(self, W: ArrayLike, w: ArrayLike, t_min: ArrayLike = 0.0, t_max: ArrayLike = math.inf,
                 weights: ArrayLike | None = None, t_ref: ArrayLike | None = None,
                 terms: Sequence[QuadraticTerm] | None = (), objective: str = TWO_NORM,
                 p: float | None = None) -> None:
        W = W.copy() if type(W) is np.ndarray and W.dtype == np.float64 else _real_array("W", W)
        if W.ndim != 2:
            raise ProblemError(f"W must be 2-D, got shape {W.shape}")
        m, n = W.shape
        if m == 0 or n == 0:
            raise ProblemError(f"W must have at least one row and one column, got shape {W.shape}")
        if n < m:
            raise ProblemError(f"W has more rows than cables (shape {W.shape}): no redundancy can make it square")
        w = w.copy() if type(w) is np.ndarray and w.dtype == np.float64 else _real_array("w", w)
        if w.shape != (m,):
            if w.ndim != 1:
                raise ProblemError(f"w must be 1-D, got shape {w.shape}")
            raise ProblemError(f"w must have shape ({m},) to match W {W.shape}, got {w.shape}")
        # A scalar bound is the common case of a control loop: look its constant vector up directly.
        lower = CONSTANT_VECTORS.get((n, t_min)) if type(t_min) is float else None
        if lower is None:
            lower = _per_cable("t_min", t_min, n)
        upper = CONSTANT_VECTORS.get((n, t_max)) if type(t_max) is float else None
        if upper is None:
            upper = _per_cable("t_max", t_max, n)
        cost = constant_vector(n, 1.0) if weights is None else _per_cable("weights", weights, n)
        reference = constant_vector(n, 0.0) if t_ref is None else _per_cable("t_ref", t_ref, n)
        terms_tuple, packed = _terms(terms, n)
        if objective != TWO_NORM or p is not None:    # the default needs no check (a control loop's tick)
            p = _checked_objective(objective, p, terms_tuple, cost, reference)
        qr = np.empty((n + 2, m))
        code, index, value, wrench, matrix, tension = kernels.prepare(W, w, lower, upper, cost, reference, packed,
                                                                      qr, np.empty(4))
        if code:
            raise input_error(code, index, value, lower, upper)
        setter = object.__setattr__
        setter(self, "n", n)
        setter(self, "m", m)
        setter(self, "redundancy", n - m)
        setter(self, "W", W)
        setter(self, "w", w)
        setter(self, "t_min", lower)
        setter(self, "t_max", upper)
        setter(self, "weights", cost)
        setter(self, "t_ref", reference)
        setter(self, "terms", terms_tuple)
        setter(self, "objective", objective)
        setter(self, "p", p)
        setter(self, "_packed_terms", packed)
        setter(self, "_qr", qr)
        setter(self, "_scales", (wrench, matrix, tension))
        setter(self, "tolerance_units", tolerance_units(wrench, matrix, tension))
        setter(self, "_scale", None)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("an AllocationProblem is immutable: make a new one")

    def __repr__(self) -> str:
        tail = "" if self.objective == TWO_NORM else f", objective={self.objective!r}" + (
            f", p={self.p!r}" if self.p is not None else "")
        return (f"AllocationProblem(W={self.W!r}, w={self.w!r}, t_min={self.t_min!r}, t_max={self.t_max!r}, "
                f"weights={self.weights!r}, t_ref={self.t_ref!r}, terms={self.terms!r}{tail})")

    @property
    def bounded(self) -> bool:
        """Whether every bound is finite (``t_min > -inf`` and ``t_max < inf`` for every cable)."""
        try:
            return self._bounded
        except AttributeError:     # first read (left unset at construction: a control loop's tick never asks)
            bounded = bool(np.all(np.isfinite(self.t_min)) and np.all(np.isfinite(self.t_max)))
            object.__setattr__(self, "_bounded", bounded)
            return bounded

    @property
    def qr(self) -> FloatArray:
        """The column-pivoted QR of ``W'`` made when the problem was checked (:mod:`taut.allocation.kernels`)."""
        return self._qr

    def tolerances(self, rtol_residual: float, rtol_bound: float) -> tuple[float, float]:
        """``(residual_tol, bound_tol)`` of :mod:`taut.allocation.verify` for this problem.

        Parameters
        ----------
        rtol_residual, rtol_bound : float
            Relative tolerances.
        """
        residual_unit, bound_unit = self.tolerance_units
        return rtol_residual * residual_unit, rtol_bound * bound_unit

    def qp(self, t_lo: FloatArray | None = None, t_hi: FloatArray | None = None,
           t_warm: FloatArray | None = None) -> QPData:
        """The QP data of this problem, with bounds optionally tightened.

        Parameters
        ----------
        t_lo, t_hi : (n,) arrays, optional
            Bounds to use instead of ``t_min``/``t_max`` (the allocator passes
            the rate-limited bounds here).
        t_warm : (n,) array, optional
            Warm-start tensions.
        """
        qp = QPData.__new__(QPData)       # the fields are this problem's: no defaults to fill, on every tick
        qp.m, qp.n, qp.W, qp.w = self.m, self.n, self.W, self.w
        qp.t_lo = self.t_min if t_lo is None else t_lo
        qp.t_hi = self.t_max if t_hi is None else t_hi
        qp.terms, qp.t_warm, qp.weights = self._packed_terms, t_warm, self.weights
        qp.t_ref, qp._qr = self.t_ref, self._qr
        qp._H = qp._f = qp._lower_rows = qp._upper_rows = None
        qp.objective, qp.p, qp.t_min, qp.t_max = self.objective, self.p, self.t_min, self.t_max
        return qp

    @property
    def packed_terms(self) -> FloatArray:
        """The terms as the kernels read them, one row ``[a_k, b_k, rho_k]`` each, (k, n + 2)."""
        return self._packed_terms

    @property
    def objective_constant(self) -> float:
        """``J(T) - (1/2 T'HT + f'T)`` in N^2: the part of the 2-norm J that does not depend on T."""
        packed = self._packed_terms
        return 0.5 * float(self.weights @ self.t_ref ** 2) + 0.5 * float(packed[:, -1] @ packed[:, -2] ** 2)

    @property
    def scale(self) -> ProblemScale:
        """Magnitudes the allocator's tolerances are relative to (:class:`taut.allocation.verify.ProblemScale`)."""
        if self._scale is None:
            object.__setattr__(self, "_scale", ProblemScale(*self._scales))
        return self._scale

    def objective_value(self, tensions: ArrayLike) -> float:
        """The problem's objective at ``tensions``, for reporting and comparisons.

        ``"2-norm"``: J(T) in N^2 (with its constant); ``"1-norm"``,
        ``"inf-norm"``, ``"p-norm"``: the weighted norm of ``T - T_ref`` in N
        (times the weights' unit); ``"max-margin"``: the margin
        ``min_i min(T_i - t_min,i, t_max,i - T_i)`` over the finite bounds, N
        (maximised: larger is better; inf when no bound is finite).

        Parameters
        ----------
        tensions : (n,) array
            N.
        """
        tensions = np.asarray(tensions, dtype=float)
        if self.objective == TWO_NORM:
            return float(kernels.objective(tensions, self.weights, self.t_ref, self._packed_terms))
        return float(kernels.norm_objective(OBJECTIVE_CODES[self.objective], self.p or 0.0, tensions,
                                            self.weights, self.t_ref, self.t_min, self.t_max))


def _terms(terms: Sequence[QuadraticTerm] | None, n: int) -> tuple[tuple[QuadraticTerm, ...], FloatArray]:
    """The terms as a tuple and packed into one (k, n + 2) array."""
    if terms is None or (type(terms) is tuple and not terms):
        return (), no_terms(n)
    if type(terms) is list and len(terms) == 1 and type(terms[0]) is QuadraticTerm \
            and terms[0].packed.shape[1] == n + 2:
        return (terms[0],), terms[0].packed       # one term, the common case of a control loop
    if isinstance(terms, QuadraticTerm):
        raise ProblemTypeError("terms must be a sequence of QuadraticTerm: wrap a single term, terms=[term]")
    try:
        checked = tuple(terms)
    except TypeError:
        raise ProblemTypeError(f"terms must be a sequence of QuadraticTerm, got {type(terms).__name__}") from None
    for k, term in enumerate(checked):
        if type(term) is not QuadraticTerm:
            raise ProblemTypeError(f"terms[{k}] must be a QuadraticTerm, got {type(term).__name__}")
        if term.packed.shape[1] != n + 2:
            raise ProblemError(f"terms[{k}].a must have shape ({n},), got ({term.packed.shape[1] - 2},)")
    if not checked:
        return (), no_terms(n)
    if len(checked) == 1:
        return checked, checked[0].packed
    return checked, np.concatenate([term.packed for term in checked])


def _checked_objective(objective: object, p: object, terms: tuple[QuadraticTerm, ...], weights: FloatArray,
                       t_ref: FloatArray) -> float | None:
    """``p`` as a float (or None) after checking that ``objective`` and ``p`` fit each other and the problem."""
    if not isinstance(objective, str) or objective not in OBJECTIVE_CODES:
        raise ProblemError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    if objective == "p-norm":
        if p is None:
            raise ProblemError("p: the p-norm objective needs its exponent p (a finite number > 1)")
        exponent = _real_number("p", p)
        if not (math.isfinite(exponent) and exponent > 1.0):
            raise ProblemError(f"p must be a finite number > 1 (p = 1 is objective '1-norm', p = inf "
                               f"'inf-norm'), got {exponent!r}")
    elif p is not None:
        raise ProblemError(f"p is the exponent of objective 'p-norm' only; objective is {objective!r}")
    else:
        exponent = None
    if terms and objective != TWO_NORM:
        raise ProblemError(f"terms: quadratic terms (N^2) belong to the 2-norm objective; objective {objective!r} "
                           f"is in N and taut does not add the two (drop the terms or use objective='2-norm')")
    if objective == "max-margin":
        if not np.all(weights == 1.0):
            raise ProblemError("weights: the max-margin objective has no cost weights (it maximises the smallest "
                               "distance of any tension to its bounds)")
        if np.any(t_ref != 0.0):
            raise ProblemError("t_ref: the max-margin objective has no reference tensions (it maximises the "
                               "smallest distance of any tension to its bounds)")
    return exponent


def input_error(code: int, index: int, value: float, lower: FloatArray, upper: FloatArray) -> ProblemError:
    """The error of a failed value check of :func:`taut.allocation.kernels.prepare`, naming the argument.

    Parameters
    ----------
    code : int
        The ``BAD_*`` code of :mod:`taut.allocation.kernels`.
    index, value : int, float
        The entry that failed and its value (for ``BAD_W_RANK``, the rank estimate; for ``FORCES_OVERFLOW``,
        ``||W||_inf tau``).
    lower, upper : (n,) arrays
        The problem's bounds, N (for the message).

    Returns
    -------
    ProblemError
        A :class:`~taut.errors.RankDeficientError` for a rank-deficient W.
    """
    if code == kernels.BAD_W_RANK and not value >= 0.0:
        # The QR's column norms overflowed: W's size, not its rank, is what is wrong.
        return ProblemError("W has entries too large for float64 arithmetic (their squares overflow in the "
                            "pivoted QR of W'): scale W and w to other units")
    if code == kernels.BAD_W_RANK:
        return RankDeficientError(f"W is rank deficient (smallest/largest singular value about {value:.2e}, "
                                  f"estimated by the pivoted QR of W'): the wrench cannot be allocated")
    if code == kernels.T_MIN_ABOVE_T_MAX:
        return ProblemError(f"t_min > t_max for cable {index}: {lower[index]} > {upper[index]}")
    if code == kernels.FORCES_OVERFLOW:
        return ProblemError(f"W and the bounds set cable forces too large for float64 arithmetic (||W||_inf times "
                            f"the tension scale is {value:.3g}, above {kernels.LARGEST_FORCE:.3g}, whose square "
                            f"overflows): scale W, w and the bounds to other units")
    if code == kernels.BAD_TERM_WEIGHT:
        return ProblemError(f"QuadraticTerm.rho must be finite and >= 0, got {value}")
    return ProblemError(_CHECK_MESSAGES[code])


def quadratic_terms(term_a: ArrayLike | None, term_b: ArrayLike | None,
                    rho: ArrayLike = 1.0) -> list[QuadraticTerm] | None:
    """Quadratic terms from arrays: rows ``term_a`` (n,) or (q, n), targets ``term_b``, weights ``rho``.

    Parameters
    ----------
    term_a : (n,) or (q, n) array, or None
        The rows ``a_k``.
    term_b : float or (q,) array, or None
        The targets ``b_k`` (required with ``term_a``).
    rho : float or (q,) array
        The weights ``rho_k``.

    Returns
    -------
    list of QuadraticTerm or None
        None without ``term_a``.

    Raises
    ------
    ProblemError
        ``term_b`` without ``term_a`` or the other way round, or shapes that do not match.
    """
    if term_a is None:
        if term_b is not None:
            raise ProblemError("term_b given without term_a")
        return None
    if term_b is None:
        raise ProblemError("term_a given without term_b")
    rows = _real_array("term_a", term_a)
    rows = rows[None, :] if rows.ndim == 1 else rows
    if rows.ndim != 2:
        raise ProblemError(f"term_a must have shape (n,) or (q, n), got {np.shape(term_a)}")
    count = rows.shape[0]
    targets = np.broadcast_to(_real_array("term_b", term_b), (count,)) if np.ndim(term_b) <= 1 else None
    weights = np.broadcast_to(_real_array("rho", rho), (count,)) if np.ndim(rho) <= 1 else None
    if targets is None or weights is None or np.shape(term_b) not in ((), (count,)) \
            or np.shape(rho) not in ((), (count,)):
        raise ProblemError(f"term_b and rho must be numbers or have shape ({count},) to match term_a "
                           f"{rows.shape}, got {np.shape(term_b)} and {np.shape(rho)}")
    return [QuadraticTerm(rows[k], float(targets[k]), float(weights[k])) for k in range(count)]
