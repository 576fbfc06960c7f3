"""``clarabel``: the Clarabel API with a persistent solver updated in place.

Clarabel solves ``min 1/2 x'Px + q'x, A x + s = b, s in K``.  taut's QP maps onto it with

    A = [W; -I_lo; I_hi],   b = [w; -t_lo[lo]; t_hi[hi]],   K = {0}^m x R+^(|lo| + |hi|)

where ``lo``/``hi`` are the cables with a finite lower/upper bound (infinite
bounds are dropped: Clarabel has no infinite right-hand sides without its
presolve, and presolve forbids data updates).  The zero cone holds
``W T = w``.

Reuse: Clarabel 0.11 supports ``solver.update(P=, q=, A=, b=)`` with new
nonzero values for a fixed sparsity pattern when presolve is off and
structural zeros are kept (``presolve_enable = False``,
``input_sparse_dropzeros = False``, taut's defaults).  The solver object is
therefore built once per *structure* ``(m, n, which bounds are finite)``
with dense fixed patterns for P's upper triangle and W, and every later call
only overwrites values (no scipy.sparse construction per call).  Clarabel is
an interior-point method without warm start, so ``qp.t_warm`` is not used;
what is saved is the set-up (allocation, equilibration structure, symbolic
factorisation).

Cost normalisation: Clarabel gets ``P = H / c``, ``q = f / c`` with
``c = max(|H|, |f|)`` (:func:`taut.allocation.backends.scaling.cost_scale`);
the minimiser is the same, and without it Clarabel cycled to its iteration
limit on 17 of 150 recorded crane ticks (objectives ~1e7, see that module).

Multipliers: Clarabel's dual ``z`` satisfies ``P x + q + A'z = 0`` with
``z >= 0`` on the nonnegative cone, so ``c z[:m]`` is taut's ``y`` and a lower
bound row (``-T_i + s = -t_lo,i``) contributes ``-c z`` to ``z_i`` (negative at
an active lower bound, taut's convention), an upper bound row ``+c z``.

The other objectives (1-norm, inf-norm, max-margin as LPs in the
non-negative cone, the p-norm with one power cone per cable) are the conic
programmes of :mod:`taut.allocation.backends.conic_forms`, solved by a
solver built for the call (their structure changes with the objective; the
QP's in-place reuse is for the 2-norm, the control loop's objective).  Their
multipliers map back the same way (``ClarabelData.multipliers``); a
max-margin problem Clarabel finds dual infeasible (the margin has no upper
limit) is answered with the feasibility LP's point, ``feasible`` with
``detail = "unbounded"``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp

from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, Backend, SolverLimits
from taut.allocation.backends.conic_forms import clarabel_data, conic_form, unbounded_margin
from taut.allocation.backends.scaling import cost_scale
from taut.allocation.qp_data import TWO_NORM, QPData
from taut.allocation.result import BackendSolution, Status
from taut.errors import BackendOptionError
from taut.typing import FloatArray

#: Defaults: tolerances 1e-9 (Clarabel's own are 1e-8) so answers pass a ~1e-6
#: relative verification with margin; presolve off and structural zeros kept
#: so the solver's data can be updated in place.  User options override.
DEFAULT_SETTINGS: dict[str, Any] = {
    "tol_gap_abs": 1e-9,
    "tol_gap_rel": 1e-9,
    "tol_feas": 1e-9,
    "tol_ktratio": 1e-7,
    "presolve_enable": False,
    "input_sparse_dropzeros": False,
    "verbose": False,
}

#: Clarabel's time limit and its default iteration cap.
LIMITS = SolverLimits("time_limit", "max_iter", 200)

_STATUS = {
    "Solved": Status.OPTIMAL,
    "AlmostSolved": Status.INACCURATE,
    "PrimalInfeasible": Status.INFEASIBLE,
    "AlmostPrimalInfeasible": Status.INFEASIBLE,
    # Stopped early: the iterate is returned flagged, for the allocator to verify.
    "MaxIterations": Status.INACCURATE,
    "MaxTime": Status.INACCURATE,
    "InsufficientProgress": Status.INACCURATE,
}


class _Structure:
    """Fixed CSC patterns for one ``(m, n, finite lower, finite upper)`` structure."""

    def __init__(self, qp: QPData) -> None:
        m, n = qp.m, qp.n
        self.key = self.key_of(qp)
        self.lower = np.flatnonzero(np.isfinite(qp.t_lo))
        self.upper = np.flatnonzero(np.isfinite(qp.t_hi))
        self.m, self.n = m, n
        cols, rows = np.nonzero(np.tril(np.ones((n, n), dtype=bool)))   # column-major upper triangle
        self._p_flat = rows * n + cols
        self.Px = np.zeros(rows.size)
        self.P = sp.csc_matrix((self.Px.copy(), rows, np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])),
                               shape=(n, n))
        # A as a dense array with every structural entry marked, then its CSC
        # data order (column-major, rows sorted) gives where W's values go.
        n_lo, n_hi = self.lower.size, self.upper.size
        dense = np.zeros((m + n_lo + n_hi, n))
        dense[:m] = np.nan                                      # marks W's entries
        dense[m + np.arange(n_lo), self.lower] = -1.0
        dense[m + n_lo + np.arange(n_hi), self.upper] = 1.0
        structural = dense != 0.0
        col_of, row_of = np.nonzero(structural.T)              # column-major order
        self.Ax = dense[row_of, col_of]
        self._w_positions = np.flatnonzero(row_of < m)         # data slots of W, column-major
        self._w_flat = row_of[self._w_positions] * n + col_of[self._w_positions]
        indptr = np.concatenate([[0], np.cumsum(structural.sum(axis=0))])
        self.A = sp.csc_matrix((np.zeros(row_of.size), row_of, indptr), shape=dense.shape)
        self.b = np.empty(m + n_lo + n_hi)
        self.q = np.empty(n)
        self.cost_scale = 1.0
        # z_i = -(dual of its lower row) + (dual of its upper row), as one product.
        self._bound_signs = np.zeros((n, n_lo + n_hi))
        self._bound_signs[self.lower, np.arange(n_lo)] = -1.0
        self._bound_signs[self.upper, n_lo + np.arange(n_hi)] = 1.0
        self.cones = [self._zero_cone(m), self._nonnegative_cone(n_lo + n_hi)]

    @staticmethod
    def _zero_cone(size: int) -> Any:
        import clarabel

        return clarabel.ZeroConeT(size)

    @staticmethod
    def _nonnegative_cone(size: int) -> Any:
        import clarabel

        return clarabel.NonnegativeConeT(size)

    @staticmethod
    def key_of(qp: QPData) -> tuple[int, int, bytes, bytes]:
        return qp.m, qp.n, np.isfinite(qp.t_lo).tobytes(), np.isfinite(qp.t_hi).tobytes()

    def fill(self, qp: QPData) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(Px, q, Ax, b) of ``qp`` in this structure's order (reused buffers), cost normalised.

        The objective is divided by :func:`cost_scale` (kept in :attr:`cost_scale`
        to map the multipliers back); the minimiser is unchanged.
        """
        m, n_lo = self.m, self.lower.size
        self.cost_scale = scale = cost_scale(qp)
        np.take(qp.H, self._p_flat, out=self.Px)
        self.Px /= scale
        np.divide(qp.f, scale, out=self.q)
        self.Ax.put(self._w_positions, qp.W.take(self._w_flat))
        b = self.b
        b[:m] = qp.w
        np.negative(qp.t_lo.take(self.lower), out=b[m:m + n_lo])
        qp.t_hi.take(self.upper, out=b[m + n_lo:])
        return self.Px, self.q, self.Ax, b

    def eq_multipliers(self, z: FloatArray) -> FloatArray:
        """Clarabel's zero-cone duals as taut's ``y`` (length m), in the unscaled objective's units."""
        return z[:self.m] * self.cost_scale

    def bound_multipliers(self, z: FloatArray) -> FloatArray:
        """Clarabel's cone duals of the bound rows as taut's ``z`` (length n), unscaled."""
        return self._bound_signs @ z[self.m:] * self.cost_scale


class ClarabelBackend(Backend):
    """Clarabel with one solver per problem structure, data updated in place.

    Parameters
    ----------
    options : dict
        Clarabel settings (``DefaultSettings`` attribute names); they override
        taut's defaults and the time limit.
    time_limit : float
        Wall-time budget of one solve, s (Clarabel's ``time_limit``).

    Attributes
    ----------
    name : str
        ``"clarabel"``.
    settings : dict
        The Clarabel settings used (defaults merged with the user's options).
    build_count : int
        How many solver objects were built (one per structure change).
    solver : clarabel.DefaultSolver or None
        The current solver.
    """

    name = "clarabel"

    def __init__(self, options: dict[str, Any], time_limit: float = DEFAULT_TIME_LIMIT) -> None:
        import clarabel

        self._clarabel = clarabel
        self.settings = LIMITS.settings(time_limit, options, DEFAULT_SETTINGS)
        self._settings_object = self._make_settings()
        self.build_count = 0
        self.solver: Any = None
        self._structure: _Structure | None = None
        self._status_names: dict[Any, tuple[str, Status]] = {}   # clarabel's status -> its name and taut's

    def _make_settings(self) -> Any:
        settings = self._clarabel.DefaultSettings()
        for key, value in self.settings.items():
            if not hasattr(settings, key):
                raise BackendOptionError(f"unknown option {key!r} for back-end 'clarabel' "
                                         f"(not a clarabel.DefaultSettings field)")
            try:
                setattr(settings, key, value)
            except (TypeError, ValueError, OverflowError) as error:
                raise BackendOptionError(f"clarabel option {key!r} = {value!r} rejected: {error}") from error
        return settings

    def _build(self, qp: QPData) -> None:
        structure = _Structure(qp)
        Px, q, Ax, b = structure.fill(qp)
        P = structure.P.copy()
        P.data[:] = Px
        A = structure.A.copy()
        A.data[:] = Ax
        self.solver = self._clarabel.DefaultSolver(P, q, A, b, structure.cones, self._settings_object)
        self._structure = structure
        self.build_count += 1

    def solve(self, qp: QPData) -> BackendSolution:
        if qp.objective != TWO_NORM:
            return self._solve_conic(qp)
        try:
            if self._structure is None or self._structure.key != _Structure.key_of(qp):
                self._build(qp)
            structure = self._structure
            assert structure is not None
            Px, q, Ax, b = structure.fill(qp)
            self.solver.update(P=Px, q=q, A=Ax, b=b)
            solution = self.solver.solve()
        except Exception:
            self.solver, self._structure = None, None       # a half-updated solver is rebuilt next time
            raise
        named = self._status_names.get(solution.status)
        if named is None:
            name = str(solution.status)
            named = self._status_names[solution.status] = (name, _STATUS.get(name, Status.FAILED))
        status_name, status = named
        iterations = solution.iterations
        if status is Status.OPTIMAL or status is Status.INACCURATE:
            x = np.array(solution.x, dtype=float)
            z = np.array(solution.z, dtype=float)
            if math.isfinite(x @ x + z @ z):      # a NaN or inf anywhere propagates into the sum
                return BackendSolution(x, status, status_name, eq_multipliers=structure.eq_multipliers(z),
                                       bound_multipliers=structure.bound_multipliers(z),
                                       iterations=iterations)
            status, status_name = Status.FAILED, status_name + "; non-finite solution"
        return BackendSolution(None, status, status_name, iterations=iterations)

    def _solve_conic(self, qp: QPData) -> BackendSolution:
        """The conic programme of a 1-norm, inf-norm, max-margin or p-norm problem, with a solver of its own."""
        form = conic_form(qp)
        if form.unbounded:
            return unbounded_margin(qp, "no finite bound: the margin is unbounded")
        data = clarabel_data(form)
        solution = self._clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones,
                                                self._settings_object).solve()
        status_name = str(solution.status)
        iterations = int(solution.iterations)
        if status_name in ("DualInfeasible", "AlmostDualInfeasible") and qp.objective == "max-margin":
            return unbounded_margin(qp, f"{status_name}: the margin grows without limit")
        status = _STATUS.get(status_name, Status.FAILED)
        if status is Status.OPTIMAL or status is Status.INACCURATE:
            x = np.array(solution.x, dtype=float)
            z = np.array(solution.z, dtype=float)
            if math.isfinite(x @ x + z @ z):
                y, bounds = data.multipliers(z, qp.m, qp.n)
                return BackendSolution(form.tensions(x), status, status_name, eq_multipliers=y,
                                       bound_multipliers=bounds, iterations=iterations)
            status, status_name = Status.FAILED, status_name + "; non-finite solution"
        return BackendSolution(None, status, status_name, iterations=iterations)

    def reset(self) -> None:
        """Nothing to forget: Clarabel does not warm start; the built solver is kept."""


def make_backend(variant: str | None, options: dict[str, Any],
                 time_limit: float = DEFAULT_TIME_LIMIT) -> ClarabelBackend:
    """Build the ``clarabel`` back-end.

    Parameters
    ----------
    variant : None
        ``clarabel`` has no variants (the registry refuses one).
    options : dict
        ``clarabel.DefaultSettings`` fields, over taut's defaults and limits.
    time_limit : float
        Wall-time budget of one solve, s (Clarabel's ``time_limit``).

    Raises
    ------
    BackendOptionError
        An unknown settings field or a bad value.
    """
    return ClarabelBackend(options, time_limit)
