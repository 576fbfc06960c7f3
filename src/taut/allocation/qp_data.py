"""The objectives and the QP data every back-end receives.

:class:`QPData` is what a back-end solves: ``min 1/2 T'HT + f'T, W T = w,
t_lo <= T <= t_hi`` for the default objective, or another of
:data:`OBJECTIVES` (docs/allocation.md defines each) on the same weights,
reference and bounds.  :class:`~taut.allocation.problem.AllocationProblem`
checks a user's problem and makes its QP data; the allocator makes the QP data
of a tick from its arrays.
"""

from __future__ import annotations

import numpy as np

from taut.allocation import kernels
from taut.allocation.qr import factorize
from taut.typing import FloatArray

#: The objectives a problem can carry (docs/allocation.md defines each), with their kernel codes.
OBJECTIVE_CODES: dict[str, int] = {"2-norm": kernels.TWO_NORM, "1-norm": kernels.ONE_NORM,
                                   "inf-norm": kernels.INF_NORM, "max-margin": kernels.MAX_MARGIN,
                                   "p-norm": kernels.P_NORM}
OBJECTIVES: tuple[str, ...] = tuple(OBJECTIVE_CODES)
#: The default objective: ``1/2 sum c_i (T_i - T_ref,i)^2 + 1/2 sum_k rho_k (a_k . T - b_k)^2``.
TWO_NORM = "2-norm"
#: Objectives that are maximised (their value is a margin, larger is better); the others are minimised.
MAXIMISED = frozenset({"max-margin"})


#: Read-only constant vectors (a scalar bound, unit weights) shared by the problems that use them.
CONSTANT_VECTORS: dict[tuple[int, float], FloatArray] = {}


def constant_vector(n: int, value: float) -> FloatArray:
    """The shared read-only ``(n,)`` vector of ``value`` (a scalar bound, unit weights, a zero reference).

    Parameters
    ----------
    n : int
        Its length.
    value : float
        Its entries.
    """
    key = (n, value)
    array = CONSTANT_VECTORS.get(key)
    if array is None:
        if len(CONSTANT_VECTORS) > 1024:               # a controller varying a scalar bound every tick
            CONSTANT_VECTORS.clear()
        array = np.full(n, value)
        array.flags.writeable = False
        CONSTANT_VECTORS[key] = array
    return array


def is_constant_vector(array: FloatArray, value: float) -> bool:
    """Whether ``array`` is the shared read-only vector of ``value`` (the problems' shared vectors of a scalar).

    Parameters
    ----------
    array : (n,) array
        A problem's vector.
    value : float
        Its first entry.
    """
    return CONSTANT_VECTORS.get((array.shape[0], value)) is array


_EMPTY_ROWS: dict[int, FloatArray] = {}


class QPData:
    """What a back-end sees: the QP ``min 1/2 T'HT + f'T, W T = w, t_lo <= T <= t_hi``.

    For the default objective (``objective == "2-norm"``) the cost is
    ``J = 1/2 sum c_i (T_i - T_ref,i)^2 + 1/2 sum rho_k (a_k . T - b_k)^2`` up to a
    constant; QP back-ends read ``H`` and ``f`` (formed on first access),
    closed-form and rule-based back-ends the weights, the reference and the
    terms.  For the other objectives (``objective``, ``p``; docs/allocation.md)
    back-ends read the weights and the reference, and max-margin the problem's
    own bounds ``t_min``/``t_max`` (the margin is to them; ``t_lo``/``t_hi``
    may be tighter by a rate limit and are hard bounds).  ``t_warm`` is a
    warm-start guess (the previous tensions) or None.

    Parameters
    ----------
    W, w : arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Bounds, N (possibly rate-limited).
    terms : (k, n + 2) array, optional
        The quadratic terms, one row ``[a_k, b_k, rho_k]`` each (default: none).
    t_warm : (n,) array, optional
        Warm start, N.
    weights, t_ref : (n,) arrays, optional
        ``c`` and ``T_ref`` (default: unit weights, zero reference).
    qr : (n + 2, m) array, optional
        The column-pivoted QR of ``W'`` (:func:`taut.allocation.qr.factorize`;
        computed on first use when not given).
    objective : str
        One of :data:`OBJECTIVES` (default ``"2-norm"``).
    p : float, optional
        The exponent of ``"p-norm"``.
    t_min, t_max : (n,) arrays, optional
        The problem's own bounds, N (default: ``t_lo``, ``t_hi``).
    """

    __slots__ = ("W", "_H", "_f", "_lower_rows", "_qr", "_upper_rows", "m", "n", "objective", "p", "t_hi", "t_lo",
                 "t_max", "t_min", "t_ref", "t_warm", "terms", "w", "weights")

    def __init__(self, W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray,
                 terms: FloatArray | None = None, t_warm: FloatArray | None = None,
                 weights: FloatArray | None = None, t_ref: FloatArray | None = None,
                 qr: FloatArray | None = None, objective: str = TWO_NORM, p: float | None = None,
                 t_min: FloatArray | None = None, t_max: FloatArray | None = None) -> None:
        self.m, self.n = W.shape
        n = self.n
        self.W = W
        self.w = w
        self.t_lo = t_lo
        self.t_hi = t_hi
        self.terms = no_terms(n) if terms is None else terms
        self.t_warm = t_warm
        self.weights = constant_vector(n, 1.0) if weights is None else weights
        self.t_ref = constant_vector(n, 0.0) if t_ref is None else t_ref
        self._qr = qr
        self._H: FloatArray | None = None
        self._f: FloatArray | None = None
        self._lower_rows: FloatArray | None = None
        self._upper_rows: FloatArray | None = None
        self.objective = objective
        self.p = p
        self.t_min = t_lo if t_min is None else t_min
        self.t_max = t_hi if t_max is None else t_max

    @property
    def term_rows(self) -> FloatArray:
        """The rows ``a_k`` of the terms, (k, n)."""
        return self.terms[:, :-2]

    @property
    def term_targets(self) -> FloatArray:
        """The targets ``b_k``, (k,)."""
        return self.terms[:, -2]

    @property
    def term_weights(self) -> FloatArray:
        """The weights ``rho_k``, (k,)."""
        return self.terms[:, -1]

    @property
    def H(self) -> FloatArray:
        """``diag(c) + sum_k rho_k a_k a_k'``."""
        if self._H is None:
            self._form_quadratic()
        return self._H  # type: ignore[return-value]

    @property
    def f(self) -> FloatArray:
        """``-c T_ref - sum_k rho_k b_k a_k``."""
        if self._f is None:
            self._form_quadratic()
        return self._f  # type: ignore[return-value]

    def _form_quadratic(self) -> None:
        n = self.n
        self._H, self._f = np.empty((n, n)), np.empty(n)
        kernels.quadratic(self.weights, self.t_ref, self.terms, self._H, self._f)

    @property
    def lower_rows(self) -> FloatArray:
        """``[w; t_lo; w]``: the lower bounds of the rows ``[W; I; W]``.

        ``lower_rows[m:]`` is ``[t_lo; w]`` (simple bounds first, DAQP's
        layout) and ``lower_rows[:m + n]`` is ``[w; t_lo]`` (OSQP's), both
        views, without a copy when the allocator made the QP.
        """
        if self._lower_rows is None:
            self._lower_rows = np.concatenate((self.w, self.t_lo, self.w))
        return self._lower_rows

    @property
    def upper_rows(self) -> FloatArray:
        """``[w; t_hi; w]``: the upper bounds of the rows ``[W; I; W]`` (see :attr:`lower_rows`)."""
        if self._upper_rows is None:
            self._upper_rows = np.concatenate((self.w, self.t_hi, self.w))
        return self._upper_rows

    @property
    def qr(self) -> FloatArray:
        """The column-pivoted QR of ``W'`` (:func:`taut.allocation.qr.factorize`)."""
        if self._qr is None:
            self._qr = np.empty((self.W.shape[1] + 2, self.W.shape[0]))
            factorize(self.W, self._qr)
        return self._qr

    def quadratic_value(self, tensions: FloatArray) -> float:
        """Value of ``1/2 T'HT + f'T`` (the constant of J is dropped).

        Parameters
        ----------
        tensions : (n,) array
            N.
        """
        return float(0.5 * tensions @ (self.H @ tensions) + self.f @ tensions)


def no_terms(n: int) -> FloatArray:
    """The shared ``(0, n + 2)`` array of no quadratic terms.

    Parameters
    ----------
    n : int
        The number of cables.
    """
    # Writable although empty: numba passes read-only arrays more slowly (and there is nothing to write).
    rows = _EMPTY_ROWS.get(n)
    if rows is None:
        rows = _EMPTY_ROWS[n] = np.zeros((0, n + 2))
    return rows
