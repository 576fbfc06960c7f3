"""``osqp``: the OSQP 1.x API with a persistent workspace.

OSQP solves ``min 1/2 x'Px + q'x, l <= A x <= u``.  taut's QP maps onto it with

    P = upper triangle of H,   A = [W; I],   l = [w; t_lo],   u = [w; t_hi]

(infinite bounds are clipped by osqp to its ``OSQP_INFTY``).  Both matrices are
stored with a *dense* fixed pattern (every upper-triangle entry of P, every
entry of W, the identity), so the workspace depends only on ``(m, n)``: it is
set up once per shape and then only its values are updated
(``update(Px=, Ax=, q=, l=, u=)``), which keeps OSQP's symbolic factorisation
and needs no scipy.sparse construction per call.

Warm start: OSQP's ``warm_starting`` (on by default) starts every solve from
the workspace's previous ``x, y``.  When there is no valid previous solution
(first solve of a workspace, after :meth:`OsqpBackend.reset` or after a failed
solve), ``qp.t_warm`` is used as the primal guess if given.

Multipliers: OSQP's KKT system is ``P x + q + A'y = 0`` with ``y_i > 0`` at an
active upper bound and ``< 0`` at an active lower bound, so ``y[:m]`` are
taut's ``W T = w`` multipliers and ``y[m:]`` the bound multipliers ``z`` in the
convention ``H T + f + W'y + z = 0``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.sparse as sp

from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, Backend, SolverLimits
from taut.allocation.qp_data import QPData
from taut.allocation.result import BackendSolution, Status
from taut.errors import BackendOptionError
from taut.typing import FloatArray

#: Defaults: ADMM tolerances tight enough that, with polishing, answers pass a
#: ~1e-6 relative verification (osqp's own defaults, 1e-3, violate W T = w by
#: newtons on 5x6 problems).  User options override key by key.
DEFAULT_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-9,
    "eps_rel": 1e-9,
    "polishing": True,
    "verbose": False,
}

#: OSQP's time limit and an iteration cap of 1e5 (its default 4000 stops short of 1e-9 on badly
#: scaled problems; at ~1-2 us per iteration on 5x6 problems 1e5 stays within the time budget).
LIMITS = SolverLimits("time_limit", "max_iter", 100000)


class _DensePattern:
    """Fixed CSC patterns of P (upper triangle of n x n) and A = [W; I] ((m+n) x n)."""

    def __init__(self, m: int, n: int) -> None:
        self.m, self.n = m, n
        cols, rows = np.nonzero(np.tril(np.ones((n, n), dtype=bool)))   # column-major upper triangle
        self._p_flat = rows * n + cols          # positions of P's values in H.ravel()
        self.Px = np.zeros(rows.size)
        p_indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
        self.P = sp.csc_matrix((np.ones(rows.size), rows, p_indptr), shape=(n, n))
        # Column j of A holds W[:, j] in rows 0..m-1 and a 1 in row m + j.
        a_indices = np.concatenate([np.append(np.arange(m), m + j) for j in range(n)])
        a_indptr = np.arange(n + 1) * (m + 1)
        self.Ax = np.zeros(n * (m + 1))
        self._Ax_columns = self.Ax.reshape(n, m + 1)
        self._Ax_columns[:, m] = 1.0
        self._Ax_W = self._Ax_columns[:, :m]
        self.A = sp.csc_matrix((self.Ax.copy(), a_indices, a_indptr), shape=(m + n, n))
        self._rows: tuple[Any, ...] = (None, None, None, None)

    def fill(self, qp: QPData) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """(Px, Ax, q, l, u) of ``qp`` in this pattern's order (reused buffers).

        ``l = [w; t_lo]`` and ``u = [w; t_hi]`` are views of the QP's rows
        (:attr:`~taut.allocation.qp_data.QPData.lower_rows`), kept while the
        rows are the same arrays (an allocator's, tick after tick).
        """
        np.take(qp.H, self._p_flat, out=self.Px)
        self._Ax_W[...] = qp.W.T
        lower, upper = qp.lower_rows, qp.upper_rows
        if lower is not self._rows[0] or upper is not self._rows[1]:
            size = self.m + self.n
            self._rows = (lower, upper, lower[:size], upper[:size])
        return self.Px, self.Ax, qp.f, self._rows[2], self._rows[3]


_STATUS = {
    "OSQP_SOLVED": Status.OPTIMAL,
    "OSQP_SOLVED_INACCURATE": Status.INACCURATE,
    "OSQP_PRIMAL_INFEASIBLE": Status.INFEASIBLE,
    "OSQP_PRIMAL_INFEASIBLE_INACCURATE": Status.INFEASIBLE,
    # Stopped early: the iterate is returned flagged, for the allocator to verify.
    "OSQP_MAX_ITER_REACHED": Status.INACCURATE,
    "OSQP_TIME_LIMIT_REACHED": Status.INACCURATE,
}


class OsqpBackend(Backend):
    """OSQP with one persistent workspace per problem shape ``(m, n)``.

    Parameters
    ----------
    options : dict
        OSQP settings; they override taut's defaults and the time limit.
    time_limit : float
        Wall-time budget of one solve, s (OSQP's ``time_limit``).

    Attributes
    ----------
    name : str
        ``"osqp"``.
    settings : dict
        The OSQP settings used (defaults merged with the user's options).
    setup_count : int
        How many workspaces were set up (one per shape change), for tests and
        benchmarks.
    solver : osqp.OSQP or None
        The current workspace.
    """

    name = "osqp"

    def __init__(self, options: dict[str, Any], time_limit: float = DEFAULT_TIME_LIMIT) -> None:
        import osqp

        self._osqp = osqp
        self.settings = LIMITS.settings(time_limit, options, DEFAULT_SETTINGS)
        self.setup_count = 0
        self.solver: Any = None
        self._pattern: _DensePattern | None = None
        self._has_solution = False
        self._status = {int(getattr(osqp.SolverStatus, key)): value for key, value in _STATUS.items()}
        self._words: dict[tuple[Any, Any], str] = {}
        self._check_settings()

    def _check_settings(self) -> None:
        """Set up a throw-away 1x1 workspace so bad option names or values fail here."""
        probe = self._osqp.OSQP()
        try:
            probe.setup(sp.csc_matrix(np.ones((1, 1))), np.zeros(1), sp.csc_matrix(np.ones((1, 1))),
                        np.zeros(1), np.ones(1), **self.settings)
        except (ValueError, TypeError, AttributeError, AssertionError, OverflowError,
                self._osqp.OSQPException) as error:
            raise BackendOptionError(f"osqp rejected options {self.settings}: {type(error).__name__}: {error}") \
                from error

    def _setup(self, qp: QPData) -> None:
        pattern = _DensePattern(qp.m, qp.n)
        Px, Ax, q, l, u = pattern.fill(qp)
        P = pattern.P.copy()
        P.data[:] = Px
        A = pattern.A.copy()
        A.data[:] = Ax
        solver = self._osqp.OSQP()
        solver.setup(P, q, A, l, u, **self.settings)
        self.solver, self._pattern = solver, pattern
        self.setup_count += 1
        self._has_solution = False

    def solve(self, qp: QPData) -> BackendSolution:
        try:
            if self._pattern is None or (self._pattern.m, self._pattern.n) != (qp.m, qp.n):
                self._setup(qp)
            assert self._pattern is not None
            Px, Ax, q, l, u = self._pattern.fill(qp)
            if not self._has_solution and qp.t_warm is not None:
                self.solver.warm_start(x=qp.t_warm)
            self.solver.update(Px=Px, Ax=Ax, q=q, l=l, u=u)
            result = self.solver.solve(raise_error=False)
        except Exception:
            self.reset()         # no warm start from a workspace in an unknown state
            raise
        info = result.info
        key = (info.status_val, info.status_polish)
        message = self._words.get(key)
        if message is None:
            message = self._words[key] = f"{info.status} (polish status {info.status_polish})"
        status = self._status.get(key[0], Status.FAILED)
        iterations = info.iter
        if status is Status.OPTIMAL or status is Status.INACCURATE:
            x, y = result.x, result.y             # fresh arrays of this solve
            if math.isfinite(x @ x + y @ y):      # a NaN or inf anywhere propagates into the sum
                self._has_solution = True
                m = qp.m
                return BackendSolution(x, status, message, y[:m], y[m:], iterations)
            status = Status.FAILED
            message += "; non-finite solution"
        # An infeasibility certificate or a diverged iterate is no start for the next problem.
        self._forget_iterates(qp.n, qp.m)
        return BackendSolution(None, status, message, iterations=iterations)

    def _forget_iterates(self, n: int, m: int) -> None:
        if self.solver is not None:
            self.solver.warm_start(x=np.zeros(n), y=np.zeros(m + n))
        self._has_solution = False

    def reset(self) -> None:
        """Forget the warm start (the workspace and its factorisation are kept)."""
        if self._pattern is not None:
            self._forget_iterates(self._pattern.n, self._pattern.m)


def make_backend(variant: str | None, options: dict[str, Any],
                 time_limit: float = DEFAULT_TIME_LIMIT) -> OsqpBackend:
    """Build the ``osqp`` back-end.

    Parameters
    ----------
    variant : None
        ``osqp`` has no variants (the registry refuses one).
    options : dict
        OSQP settings (e.g. ``eps_abs``), over taut's defaults and limits.
    time_limit : float
        Wall-time budget of one solve, s (OSQP's ``time_limit``).

    Raises
    ------
    BackendOptionError
        An unknown OSQP setting or a bad value (osqp's own message).
    """
    return OsqpBackend(options, time_limit)
