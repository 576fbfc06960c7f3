"""Raw solver calls: each solver driven directly, without taut, on the same QP.

These are the denominators of the overhead ratios.  Each adapter takes the
:class:`~taut.allocation.qp_data.QPData` a back-end would see (built outside
the timed region) and does, inside it, only what a hand-written controller
calling that solver would have to do each tick: put ``H, f, W, w, t_lo, t_hi``
into the solver's native layout and call it.  Persistent adapters (osqp,
clarabel, cvxpy) set their workspace up on the first call of a shape and then
update it in place, exactly like the persistent back-ends they are compared
with; they warm start from their own previous solution.

An adapter returns the tensions or None (no solution); it never verifies.
Which raw calls go beside which back-end is the bench's data, not the
registry's: :func:`raw_solvers_for` reads the tables :data:`RAW_CALLS` (by
back-end name) and :data:`RAW_CALLS_BY_SOLVER` (the families whose variant
names a solver), and builds each adapter with the settings that back-end uses
by default (its module's ``DEFAULT_*`` table).

For the objectives other than the 2-norm the adapters of the solvers that
take them (``linprog``, ``clarabel``, ``cvxpy``) solve the programme of
:mod:`taut.allocation.backends.conic_forms` (cvxpy: the back-end's own DPP
problem), the formulation a user of that solver would write.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp

from taut.allocation.qp_data import QPData
from taut.optional import require

#: Value the sparse solvers take for "no bound" (OSQP's own infinity).
SOLVER_INF = 1e30


class RawSolver:
    """A solver called directly; ``solve`` is what gets timed.

    A subclass writes the call as ``_solve_qp(qp)``; each instance binds
    ``solve`` to it, so that the timed call goes straight to the solver's
    code, without a wrapper in between.

    Parameters
    ----------
    options : dict, optional
        The solver's own settings, passed to it on every call (or set once on its workspace).
    """

    name: str

    def __init__(self, options: dict[str, Any] | None = None) -> None:
        self.options = dict(options or {})
        self.solve = self._solve_qp  # type: ignore[method-assign]

    def solve(self, qp: QPData) -> np.ndarray | None:
        """Solve one problem as the solver's own users call it.

        Parameters
        ----------
        qp : QPData
            The problem (tensions in N).

        Returns
        -------
        ndarray or None
            The solver's tensions (n, N), unverified; None when it says it has none (the class says when).
        """
        return self._solve_qp(qp)

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget the state of earlier calls (workspaces, warm starts); nothing, for a solver that keeps none."""


class DaqpRaw(RawSolver):
    """``daqp.solve`` with the bounds as simple bounds and ``W T = w`` as equality rows; no tensions when
    DAQP's exit flag is below 1 (not solved).

    Parameters
    ----------
    options : dict, optional
        Keyword arguments of ``daqp.solve`` (DAQP's settings).
    """

    name = "daqp"

    def __init__(self, options: dict[str, Any] | None = None) -> None:
        import daqp

        super().__init__(options)
        self._solve = daqp.solve
        self._sense: dict[tuple[int, int], np.ndarray] = {}

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        m, n = qp.W.shape
        sense = self._sense.get((m, n))
        if sense is None:
            sense = self._sense[(m, n)] = np.concatenate([np.zeros(n), np.full(m, 5)]).astype(np.int32)
        upper = np.concatenate([np.minimum(qp.t_hi, SOLVER_INF), qp.w])
        lower = np.concatenate([np.maximum(qp.t_lo, -SOLVER_INF), qp.w])
        x, _, exitflag, _ = self._solve(qp.H, qp.f, qp.W, upper, lower, sense, **self.options)
        return np.asarray(x) if exitflag >= 1 else None


class QuadprogRaw(RawSolver):
    """``quadprog.solve_qp`` (Goldfarb-Idnani): ``C' T >= b`` with the first m rows equalities, upper bounds
    only where finite; no tensions when quadprog finds the constraints inconsistent.

    quadprog has no settings, so this adapter takes none.
    """

    name = "quadprog"

    def __init__(self) -> None:
        from taut.allocation.backends.qpsolvers_backend import SOLVER_EXTRAS

        super().__init__()
        self._solve = require("quadprog", SOLVER_EXTRAS["quadprog"], "the raw quadprog call of taut bench").solve_qp

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        n = qp.n
        finite = np.isfinite(qp.t_hi)
        eye = np.eye(n)
        C = np.hstack([qp.W.T, eye, -eye[:, finite]])
        b = np.concatenate([qp.w, qp.t_lo, -qp.t_hi[finite]])
        try:
            return self._solve(qp.H, -qp.f, C, b, qp.m)[0]
        except ValueError:  # quadprog's way of saying "constraints are inconsistent"
            return None


class QpsolversRaw(RawSolver):
    """``qpsolvers.solve_qp(P, q, A=W, b=w, lb, ub, solver=...)``: one-shot, as qpsolvers users call it; no
    tensions when qpsolvers found no solution.

    Parameters
    ----------
    solver : str
        The qpsolvers solver name.
    options : dict, optional
        The solver's own options, passed to ``solve_qp``.
    """

    def __init__(self, solver: str, options: dict[str, Any] | None = None) -> None:
        import qpsolvers

        super().__init__(options)
        self.name = f"qpsolvers.solve_qp:{solver}"
        self._solver = solver
        self._solve = qpsolvers.solve_qp

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        return self._solve(qp.H, qp.f, A=qp.W, b=qp.w, lb=qp.t_lo, ub=qp.t_hi, solver=self._solver,
                           **self.options)


def _upper_triangle_csc(H: np.ndarray) -> tuple[sp.csc_matrix, tuple[np.ndarray, np.ndarray]]:
    """Upper triangle of H as CSC with every entry stored, and the (row, col) of its data.

    Storing structural zeros keeps the sparsity pattern fixed, so later
    ``update(Px=H[index])`` calls stay valid whatever the values.
    """
    n = H.shape[0]
    cols = np.repeat(np.arange(n), np.arange(1, n + 1))
    rows = np.concatenate([np.arange(j + 1) for j in range(n)])
    index = (rows, cols)
    matrix = sp.csc_matrix((H[index] + 0.0, rows, np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])),
                           shape=(n, n))
    return matrix, index


def _stacked_csc(W: np.ndarray) -> sp.csc_matrix:
    """``[W; I]`` as CSC with every entry of W stored (fixed pattern, column j: W[:, j] then 1)."""
    m, n = W.shape
    indices = np.concatenate([np.concatenate([np.arange(m), [m + j]]) for j in range(n)])
    return sp.csc_matrix((_stacked_data(W), indices, np.arange(0, (m + 1) * (n + 1), m + 1)),
                         shape=(m + n, n))


def _stacked_data(W: np.ndarray) -> np.ndarray:
    """CSC data of :func:`_stacked_csc` for new values of W."""
    return np.vstack([W, np.ones(W.shape[1])]).T.ravel()


class OsqpRaw(RawSolver):
    """A persistent ``osqp.OSQP`` workspace: ``setup`` once per shape, then ``update`` + ``solve``.

    ``A = [W; I]``, ``l = [w; t_lo]``, ``u = [w; t_hi]``; pass the settings the
    taut ``osqp`` back-end uses so that both do the same work.  No tensions when
    OSQP did not solve the problem (status neither solved nor solved inaccurate).

    Parameters
    ----------
    options : dict, optional
        OSQP settings (``verbose`` is False unless given).
    """

    name = "osqp"

    def __init__(self, options: dict[str, Any] | None = None) -> None:
        import osqp

        super().__init__({"verbose": False, **(options or {})})
        self._osqp = osqp
        self._workspace: Any = None
        self._shape: tuple[int, int] | None = None
        self._p_index: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        """Forget the warm start; keep the workspace and its factorisation (as the back-end does)."""
        if self._workspace is not None and self._shape is not None:
            m, n = self._shape
            self._workspace.warm_start(x=np.zeros(n), y=np.zeros(m + n))

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        lower = np.concatenate([qp.w, np.maximum(qp.t_lo, -SOLVER_INF)])
        upper = np.concatenate([qp.w, np.minimum(qp.t_hi, SOLVER_INF)])
        if self._workspace is None or self._shape != qp.W.shape:
            P, self._p_index = _upper_triangle_csc(qp.H)
            self._workspace = self._osqp.OSQP()
            self._workspace.setup(P=P, q=qp.f, A=_stacked_csc(qp.W), l=lower, u=upper, **self.options)
            self._shape = qp.W.shape
        else:
            self._workspace.update(q=qp.f, l=lower, u=upper, Px=qp.H[self._p_index], Ax=_stacked_data(qp.W))
        result = self._workspace.solve()
        return result.x if result.info.status_val in (1, 2) else None


class ClarabelRaw(RawSolver):
    """A persistent ``clarabel.DefaultSolver``, data updated in place where clarabel allows it.

    Cones: ``W T + s = w, s in {0}^m``; ``-T + s = -t_lo`` and ``T + s = t_hi``
    (finite rows only) in the non-negative cone.  A new solver is built when
    the shape or the set of finite upper bounds changes, or when clarabel
    refuses the update (``is_data_update_allowed`` false, e.g. with presolve).
    The objectives other than the 2-norm are solved as the ``clarabel``
    back-end's conic form, with a solver built for it.  No tensions unless
    Clarabel says solved or almost solved.  An interior-point method starts each
    solve afresh: there is nothing to reset.

    Parameters
    ----------
    options : dict, optional
        Clarabel settings (``DefaultSettings`` attributes; ``verbose`` is False
        unless given).
    """

    name = "clarabel"

    def __init__(self, options: dict[str, Any] | None = None) -> None:
        import clarabel

        super().__init__({"verbose": False, **(options or {})})
        self._clarabel = clarabel
        self._settings = clarabel.DefaultSettings()
        for key, value in self.options.items():
            setattr(self._settings, key, value)
        self._solver: Any = None
        self._key: tuple | None = None
        self._p_index: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def _constraints(qp: QPData, finite: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        eye = np.eye(qp.n)
        return np.vstack([qp.W, -eye, eye[finite]]), np.concatenate([qp.w, -qp.t_lo, qp.t_hi[finite]])

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        if qp.objective != "2-norm":
            return self._solve_conic(qp)
        finite = np.isfinite(qp.t_hi)
        key = (qp.W.shape, tuple(finite))
        A, b = self._constraints(qp, finite)
        if self._solver is not None and self._key == key and self._solver.is_data_update_allowed():
            # new values in the fixed (dense) patterns: P's upper triangle and A column by column
            self._solver.update(P=qp.H[self._p_index], q=qp.f, A=A.ravel(order="F"), b=b)
        else:
            P, self._p_index = _upper_triangle_csc(qp.H)
            rows, cols = np.nonzero(np.ones_like(A))
            order = np.lexsort((rows, cols))
            A_csc = sp.csc_matrix((A[rows[order], cols[order]], (rows[order], cols[order])), shape=A.shape)
            cones = [self._clarabel.ZeroConeT(qp.m), self._clarabel.NonnegativeConeT(qp.n + int(finite.sum()))]
            self._solver = self._clarabel.DefaultSolver(P, qp.f, A_csc, b, cones, self._settings)
            self._key = key
        solution = self._solver.solve()
        return np.asarray(solution.x) if str(solution.status) in ("Solved", "AlmostSolved") else None

    def _solve_conic(self, qp: QPData) -> np.ndarray | None:
        """The conic programme of an objective other than the 2-norm, with a solver built for it."""
        from taut.allocation.backends.conic_forms import clarabel_data, conic_form

        form = conic_form(qp)
        data = clarabel_data(form)
        solution = self._clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones, self._settings).solve()
        return form.tensions(solution.x) if str(solution.status) in ("Solved", "AlmostSolved") else None


class LinprogRaw(RawSolver):
    """``scipy.optimize.linprog`` (HiGHS) on the LP of a 1-norm, inf-norm or max-margin problem (the
    ``linprog`` back-end's form); no tensions unless HiGHS ends optimal.

    Parameters
    ----------
    method : str
        ``linprog``'s method (``"highs-ds"``, ``"highs-ipm"``, ``"highs"``).
    options : dict, optional
        ``linprog``'s ``options`` (HiGHS's settings).
    """

    def __init__(self, method: str = "highs-ds", options: dict[str, Any] | None = None) -> None:
        super().__init__(options)
        self.name = f"linprog:{method}"
        self._method = method

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        from taut.allocation.backends.conic_forms import conic_form
        from taut.allocation.backends.linprog_backend import solve_form

        form = conic_form(qp)
        outcome = solve_form(form, self._method, self.options)
        return form.tensions(outcome.x) if outcome.status == 0 else None


class CvxpyRaw(RawSolver):
    """cvxpy re-solving its own DPP-parameterised problem (compiled once per structure).

    The problem is the ``cvxpy`` back-end's (:func:`taut.allocation.backends.cvxpy_backend.build_problem`,
    one per objective and structure), so a new problem only sets parameter values and calls
    ``problem.solve`` (cvxpy's own fast path for parameterised problems): what a cvxpy user writes.
    The solver's own warm start, which cvxpy keeps per problem, is not reset.  No tensions unless cvxpy's
    status is optimal or optimal_inaccurate.

    Parameters
    ----------
    solver : str
        cvxpy's solver name (any case).
    options : dict, optional
        Options passed to ``problem.solve``.
    """

    def __init__(self, solver: str, options: dict[str, Any] | None = None) -> None:
        super().__init__(options)
        self._solver = solver.upper()
        self.name = f"cvxpy-resolve:{self._solver}"
        self._problems: dict[tuple, Any] = {}

    def _solve_qp(self, qp: QPData) -> np.ndarray | None:
        from taut.allocation.backends.cvxpy_backend import (
            assign_and_solve,
            build_problem,
            parameter_values,
            structure_key,
        )

        key = structure_key(qp)
        handles = self._problems.get(key)
        if handles is None:
            handles = self._problems[key] = build_problem(qp)
        assign_and_solve(handles, parameter_values(handles, qp), self._solver, self.options)
        value = handles.tensions.value
        return value if handles.problem.status in ("optimal", "optimal_inaccurate") else None


def _osqp_raw() -> OsqpRaw:
    from taut.allocation.backends.osqp_backend import DEFAULT_SETTINGS

    return OsqpRaw(DEFAULT_SETTINGS)


def clarabel_raw() -> ClarabelRaw:
    """Clarabel with the ``clarabel`` back-end's default settings (tolerances), driven directly.

    Returns
    -------
    ClarabelRaw
    """
    from taut.allocation.backends.clarabel_backend import DEFAULT_SETTINGS

    return ClarabelRaw(DEFAULT_SETTINGS)


def cvxpy_raw(solver: str) -> CvxpyRaw:
    """cvxpy's re-solve with ``solver`` and the options the ``cvxpy:<solver>`` back-end gives it.

    Parameters
    ----------
    solver : str
        cvxpy's solver name (any case).

    Returns
    -------
    CvxpyRaw
    """
    from taut.allocation.backends.cvxpy_backend import DEFAULT_OPTIONS

    return CvxpyRaw(solver, DEFAULT_OPTIONS.get(solver.upper(), {}))


def _qpsolvers(solver: str) -> list[RawSolver]:
    """``qpsolvers.solve_qp`` with ``solver`` and the back-end's options, after the solver's own API where
    the bench drives it directly (daqp, quadprog)."""
    from taut.allocation.backends.qpsolvers_backend import DEFAULT_OPTIONS

    own: dict[str, Callable[[], RawSolver]] = {"daqp": lambda: DaqpRaw(DEFAULT_OPTIONS.get("daqp")),
                                               "quadprog": QuadprogRaw}
    direct = [own[solver]()] if solver in own else []
    return [*direct, QpsolversRaw(solver, DEFAULT_OPTIONS.get(solver, {}))]


#: Back-end name -> its raw calls, each built with the settings that back-end uses by default.  The
#: methods that do not call a solver (the closed forms, the rules) are timed beside ``daqp.solve``, the
#: fastest exact solver a hand-written controller would call on the same problem.
RAW_CALLS: dict[str, Callable[[], list[RawSolver]]] = {
    "interval": lambda: [DaqpRaw()],
    "closed-form": lambda: [DaqpRaw()],
    "closed-form:pott": lambda: [DaqpRaw()],
    "closed-form:improved": lambda: [DaqpRaw()],
    "puncture": lambda: [DaqpRaw()],
    "barycentric": lambda: [DaqpRaw()],
    "daqp": lambda: [DaqpRaw()],
    "linprog": lambda: [LinprogRaw()],
    "osqp": lambda: [_osqp_raw()],
    "clarabel": lambda: [clarabel_raw()],
}

#: Families whose variant names a solver (``qpsolvers:<solver>``, ``cvxpy:<SOLVER>``) -> the raw calls of
#: that solver.
RAW_CALLS_BY_SOLVER: dict[str, Callable[[str], list[RawSolver]]] = {
    "qpsolvers": _qpsolvers,
    "cvxpy": lambda solver: [cvxpy_raw(solver)],
}


def raw_solvers_for(backend: str) -> list[RawSolver]:
    """The raw calls timed beside ``backend`` (:data:`RAW_CALLS`, :data:`RAW_CALLS_BY_SOLVER`); none for a
    back-end the tables do not name.

    Each adapter takes the back-end's default settings (e.g. ``qpsolvers.solve_qp``
    with the solver and options of ``qpsolvers:<solver>``; cvxpy's re-solve with
    the solver of ``cvxpy`` or ``cvxpy:<SOLVER>``), so that both sides do the same work.

    Parameters
    ----------
    backend : str
        An available back-end name.

    Returns
    -------
    list of RawSolver
    """
    from taut.allocation.registry import spec_of

    if backend in RAW_CALLS:
        return RAW_CALLS[backend]()
    family, _, variant = backend.partition(":")
    solver = variant or spec_of(backend).default_variant
    if family in RAW_CALLS_BY_SOLVER and solver:
        return RAW_CALLS_BY_SOLVER[family](solver)
    return []
