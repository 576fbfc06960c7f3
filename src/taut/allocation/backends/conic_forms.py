"""The objectives other than the 2-norm as linear and conic programmes, for the ``linprog`` and ``clarabel`` back-ends.

Variables ``x = [T / u, aux]`` with ``u`` the problem's tension scale tau
(:func:`taut.allocation.verify.tension_scale`; the solver sees numbers of
order one whatever the units, as the feasibility LP does).  With ``c`` the
weights, ``r = T_ref / u`` and ``T' = T / u``:

``1-norm``  ``sum c_i |T_i - T_ref,i|``
    aux ``e`` (n): minimise ``sum e_i`` with ``c_i (T'_i - r_i) <= e_i`` and
    ``-c_i (T'_i - r_i) <= e_i``, ``e >= 0``.
``inf-norm``  ``max_i c_i |T_i - T_ref,i|``
    aux ``t``: minimise ``t`` with ``c_i (T'_i - r_i) <= t``,
    ``-c_i (T'_i - r_i) <= t``, ``t >= 0``.
``max-margin``  the largest ``s`` with ``t_min + s <= T <= t_max - s``
    aux ``s`` (free): minimise ``-s`` with ``s - T'_i <= -t_min,i / u`` for
    each finite ``t_min,i`` and ``s + T'_i <= t_max,i / u`` for each finite
    ``t_max,i`` (an infinite bound imposes nothing; without any finite bound
    the margin has no optimum, ``unbounded``).
``p-norm``  ``(sum c_i |T_i - T_ref,i|^p)^(1/p)``
    aux ``rho`` (n) and ``t``: minimise ``t`` with ``sum rho_i = t`` and, per
    cable, ``(rho_i, t, c_i^(1/p) (T'_i - r_i))`` in the power cone
    ``{(a, b, v): a^(1/p) b^(1 - 1/p) >= |v|, a, b >= 0}``, which says
    ``|v_i|^p <= rho_i t^(p-1)``; summed, ``sum |v_i|^p <= t^p``.

The constraints of every form are ``W T' = w / u`` and the (rate-limited)
hard bounds ``t_lo / u <= T' <= t_hi / u``; the objective value is the
objective divided by u (all four are positively homogeneous of degree one in
the tensions), so the multipliers of ``W T = w`` and of the bounds are the
same in both units and map to taut's ``y`` and ``z`` directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from taut.allocation.feasibility import feasible_tensions
from taut.allocation.qp_data import QPData
from taut.allocation.result import DETAIL_UNBOUNDED, BackendSolution, Status
from taut.allocation.verify import tension_scale
from taut.errors import ProblemError, UnsupportedProblemError
from taut.typing import FloatArray


@dataclass(frozen=True)
class ConicForm:
    """``minimise cost'x`` with ``A_eq x = b_eq``, ``A_ub x <= b_ub``, ``lower <= x <= upper`` and power cones.

    Parameters
    ----------
    n, m : int
        Cables and wrench rows; ``x[:n]`` are the tensions divided by ``unit``.
    unit : float
        u, N.
    cost, A_eq, b_eq, A_ub, b_ub, lower, upper : arrays
        The linear part (infinite entries of ``lower``/``upper``: no bound).
    cone_rows, cone_b : arrays
        Three rows per power cone, ``s = cone_b - cone_rows x`` in the cone (p-norm only; empty otherwise).
    alpha : float or None
        The power cones' exponent ``1/p``.
    unbounded : bool
        max-margin without a finite bound: no optimum exists.
    """

    n: int
    m: int
    unit: float
    cost: FloatArray
    A_eq: FloatArray
    b_eq: FloatArray
    A_ub: FloatArray
    b_ub: FloatArray
    lower: FloatArray
    upper: FloatArray
    cone_rows: FloatArray
    cone_b: FloatArray
    alpha: float | None
    unbounded: bool

    def tensions(self, x: Any) -> FloatArray:
        """The tensions (N) of a solution ``x``.

        Parameters
        ----------
        x : array_like
            A solution of the programme, ``x[:n]`` the tensions divided by ``unit``.

        Returns
        -------
        ndarray
            ``unit * x[:n]``, N.
        """
        return self.unit * np.asarray(x, dtype=float)[:self.n]


def conic_form(qp: QPData) -> ConicForm:
    """The programme of ``qp``'s objective (the module docstring gives each).

    Parameters
    ----------
    qp : QPData
        A problem whose objective is ``1-norm``, ``inf-norm``, ``max-margin`` or ``p-norm``.

    Raises
    ------
    UnsupportedProblemError
        For the 2-norm (a QP, not a conic form of this module).
    ProblemError
        A p-norm problem without its exponent p.
    """
    m, n = qp.m, qp.n
    unit = tension_scale(qp.W, qp.w, qp.t_min, qp.t_max)
    unit = unit if 0.0 < unit < np.inf else 1.0
    c = qp.weights
    reference = qp.t_ref / unit
    eye = np.eye(n)
    cone_rows = cone_b = np.zeros((0, 0))
    alpha = None
    unbounded = False
    if qp.objective == "1-norm":
        aux = n
        A_ub = np.block([[eye * c, -eye], [-eye * c, -eye]])
        b_ub = np.concatenate([c * reference, -c * reference])
        cost = np.concatenate([np.zeros(n), np.ones(n)])
        aux_lower, aux_upper = np.zeros(n), np.full(n, np.inf)
    elif qp.objective == "inf-norm":
        aux = 1
        A_ub = np.block([[eye * c, -np.ones((n, 1))], [-eye * c, -np.ones((n, 1))]])
        b_ub = np.concatenate([c * reference, -c * reference])
        cost = np.concatenate([np.zeros(n), [1.0]])
        aux_lower, aux_upper = np.zeros(1), np.full(1, np.inf)
    elif qp.objective == "max-margin":
        aux = 1
        low = np.flatnonzero(np.isfinite(qp.t_min))
        high = np.flatnonzero(np.isfinite(qp.t_max))
        A_ub = np.vstack([np.hstack([-eye[low], np.ones((low.size, 1))]),
                          np.hstack([eye[high], np.ones((high.size, 1))])])
        b_ub = np.concatenate([-qp.t_min[low] / unit, qp.t_max[high] / unit])
        cost = np.concatenate([np.zeros(n), [-1.0]])
        aux_lower, aux_upper = np.full(1, -np.inf), np.full(1, np.inf)
        unbounded = low.size + high.size == 0
    elif qp.objective == "p-norm":
        if qp.p is None:
            raise ProblemError("a p-norm problem without its exponent p")
        aux = n + 1
        A_ub, b_ub = np.zeros((0, 2 * n + 1)), np.zeros(0)
        cost = np.concatenate([np.zeros(2 * n), [1.0]])
        aux_lower, aux_upper = np.full(n + 1, -np.inf), np.full(n + 1, np.inf)
        alpha = 1.0 / qp.p
        scaled = c ** alpha
        cone_rows = np.zeros((3 * n, 2 * n + 1))
        cone_b = np.zeros(3 * n)
        for i in range(n):
            cone_rows[3 * i, n + i] = -1.0          # s = rho_i
            cone_rows[3 * i + 1, 2 * n] = -1.0      # s = t
            cone_rows[3 * i + 2, i] = -scaled[i]    # s = c_i^(1/p) (T'_i - r_i)
            cone_b[3 * i + 2] = -scaled[i] * reference[i]
    else:
        raise UnsupportedProblemError(f"objective {qp.objective!r} has no conic form here (the 2-norm is a QP)")
    A_eq = np.hstack([qp.W, np.zeros((m, aux))])
    b_eq = qp.w / unit
    if qp.objective == "p-norm":
        A_eq = np.vstack([A_eq, np.concatenate([np.zeros(n), np.ones(n), [-1.0]])])
        b_eq = np.concatenate([b_eq, [0.0]])
    return ConicForm(n=n, m=m, unit=unit, cost=cost, A_eq=A_eq, b_eq=b_eq, A_ub=A_ub, b_ub=b_ub,
                     lower=np.concatenate([qp.t_lo / unit, aux_lower]),
                     upper=np.concatenate([qp.t_hi / unit, aux_upper]),
                     cone_rows=cone_rows, cone_b=cone_b, alpha=alpha, unbounded=unbounded)


@dataclass(frozen=True)
class ClarabelData:
    """A :class:`ConicForm` in Clarabel's form ``min q'x, A x + s = b, s in K`` (``P = 0``).

    Rows: the equalities (zero cone; the first m are ``W T = w``), then the
    inequalities and the finite variable bounds (non-negative cone), then the
    power cones.

    Parameters
    ----------
    P : scipy.sparse.csc_matrix
        The zero quadratic cost (all four objectives are linear in ``x``).
    q : ndarray
        The linear cost, ``ConicForm.cost``.
    A : scipy.sparse.csc_matrix
        The constraint rows, in the order above.
    b : ndarray
        Their right-hand sides.
    cones : list
        Clarabel's cones: one zero cone, one non-negative cone (if any such
        row), then one power cone per cable for the p-norm.
    bound_offset : int
        Index of the first variable-bound row (after the equalities and
        inequalities).
    lower_index, upper_index : ndarray of int
        The variables (indices into ``x``) whose finite lower, then upper,
        bound rows follow ``bound_offset``, in order; those below n are
        tensions, so that the duals map back to taut's ``z``.
    """

    P: Any
    q: FloatArray
    A: Any
    b: FloatArray
    cones: list[Any]
    bound_offset: int
    lower_index: np.ndarray
    upper_index: np.ndarray

    def multipliers(self, z: FloatArray, m: int, n: int) -> tuple[FloatArray, FloatArray]:
        """``(y, z)`` in taut's convention from Clarabel's duals ``z`` (``q + A'z = 0``).

        A lower-bound row ``-T_i + s = -t_lo,i`` contributes ``-z`` to ``z_i``, an upper one ``+z``.

        Parameters
        ----------
        z : ndarray
            Clarabel's dual vector, one entry per row of ``A``.
        m : int
            Wrench rows (the first m equalities are ``W T = w``).
        n : int
            Cables.

        Returns
        -------
        y : ndarray
            Multipliers of ``W T = w`` (m).
        z : ndarray
            Bound multipliers per cable (n): positive at an active upper bound,
            negative at an active lower one.
        """
        bounds = np.zeros(n)
        start = self.bound_offset
        k_lo = self.lower_index.size
        lower = self.lower_index < n
        np.add.at(bounds, self.lower_index[lower], -z[start:start + k_lo][lower])
        upper = self.upper_index < n
        np.add.at(bounds, self.upper_index[upper], z[start + k_lo:start + k_lo + self.upper_index.size][upper])
        return np.array(z[:m], dtype=float), bounds


def clarabel_data(form: ConicForm) -> ClarabelData:
    """Clarabel's data for ``form`` (dense rows as CSC; Clarabel is imported here, not at module import).

    Parameters
    ----------
    form : ConicForm
        From :func:`conic_form`.
    """
    import clarabel
    import scipy.sparse as sp

    size = form.cost.size
    eye = np.eye(size)
    lower_index = np.flatnonzero(np.isfinite(form.lower))
    upper_index = np.flatnonzero(np.isfinite(form.upper))
    blocks = [form.A_eq, form.A_ub, -eye[lower_index], eye[upper_index]]
    rights = [form.b_eq, form.b_ub, -form.lower[lower_index], form.upper[upper_index]]
    cones = [clarabel.ZeroConeT(form.b_eq.size)]
    nonnegative = form.b_ub.size + lower_index.size + upper_index.size
    if nonnegative:
        cones.append(clarabel.NonnegativeConeT(nonnegative))
    if form.alpha is not None:
        blocks.append(form.cone_rows)
        rights.append(form.cone_b)
        cones.extend(clarabel.PowerConeT(form.alpha) for _ in range(form.cone_b.size // 3))
    return ClarabelData(P=sp.csc_matrix((size, size)), q=form.cost, A=sp.csc_matrix(np.vstack(blocks)),
                        b=np.concatenate(rights), cones=cones, bound_offset=form.b_eq.size + form.b_ub.size,
                        lower_index=lower_index, upper_index=upper_index)


def unbounded_margin(qp: QPData, reason: str) -> BackendSolution:
    """The answer to a max-margin problem without an optimum: a feasible point (the feasibility LP's),
    ``feasible`` with ``detail = "unbounded"``, or the LP's verdict that there is none.

    Parameters
    ----------
    qp : QPData
        The problem.
    reason : str
        The solver's words, for the message.
    """
    verdict = feasible_tensions(qp.W, qp.w, qp.t_lo, qp.t_hi)
    if verdict.tensions is None:
        return BackendSolution(None, Status.INFEASIBLE, f"{reason}; feasibility LP: {verdict.message}")
    return BackendSolution(verdict.tensions, Status.FEASIBLE, f"{reason}; a feasible point is returned",
                           detail=DETAIL_UNBOUNDED)
