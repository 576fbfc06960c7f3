"""``cvxpy`` / ``cvxpy:<SOLVER>``: a parameterised (DPP) cvxpy problem compiled once per structure.

The QP is written with parameters only where the data change from call to call,

    minimise    1/2 ||R T||^2 + f'T
    subject to  W T = w,   T[lo] >= t_lo[lo],   T[hi] <= t_hi[hi]

with ``R`` the upper Cholesky factor of ``H`` (``H = R'R``; H is positive
definite because the cost weights are), ``lo``/``hi`` the cables with a
finite lower/upper bound.  ``R @ T`` (parameter times variable) keeps the
problem DPP, which a parameter ``H`` inside ``quad_form`` would not.  One
``cvxpy.Problem`` is built per structure ``(m, n, which bounds are finite)``;
cvxpy compiles it on its first solve and afterwards only maps new parameter
values through the cached compilation (no rebuild per call).  The quadratic
terms need no structure of their own: they are inside ``H`` and ``f``.

The other objectives are written with cvxpy's atoms (:func:`build_problem`):
``sum(c * abs(d))``, ``max(c * abs(d))``, ``pnorm(c^(1/p) * d, p)`` with
``d = T - T_ref`` an auxiliary variable, and ``maximise s`` subject to the
margins for max-margin; cvxpy reformulates them for the solver (LPs for the
QP solvers, second-order cones for the p-norm).  Which solver takes which
objective is :data:`OBJECTIVES_BY_SOLVER`, measured.

Multipliers: cvxpy's ``dual_value`` of ``W T == w`` is ``y`` of the
Lagrangian ``J + y'(W T - w)`` and that of an inequality ``g(T) <= 0`` is
``>= 0``; so taut's ``y`` is the equality dual and ``z_i`` is minus the dual of
``T_i >= t_lo,i`` plus the dual of ``T_i <= t_hi,i`` (checked numerically in
the tests).
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, NO_LIMITS, Backend, SolverLimits
from taut.allocation.backends.conic_forms import unbounded_margin
from taut.allocation.problem import AllocationProblem
from taut.allocation.qp_data import QPData
from taut.allocation.result import BackendSolution, Status
from taut.errors import BackendError, BackendOptionError, SolverError, UnknownBackendError
from taut.typing import FloatArray

#: Solver of plain ``cvxpy``.
DEFAULT_SOLVER = "CLARABEL"

#: Installed cvxpy solvers that can take a QP but that taut does not offer.
EXCLUDED_SOLVERS: dict[str, str] = {
    "ECOS_BB": "ECOS's branch-and-bound wrapper for mixed-integer problems; on a continuous QP it is "
               "ECOS itself (offered as cvxpy:ECOS)",
    "ECOS": "through cvxpy's conic path ECOS ended 'optimal_inaccurate' on 3-4 of the 8 well-scaled "
            "test problems at any tolerance from 1e-8 to 1e-9, claimed 'optimal' with objective errors up "
            "to 7e-7 relative and multipliers off by up to 1e-3 relative on the others, and failed on both "
            "badly scaled ones (qpsolvers:ecos remains offered)",
    "CVXOPT": "through cvxpy's conic path (the quadratic objective as a second-order cone) CVXOPT "
              "raised 'Solver CVXOPT failed' on 6 of the 10 test problems at its default tolerances and "
              "on all 10 at 1e-9 (cvxpy 1.9.1, cvxopt 1.3.3); qpsolvers:cvxopt solves them all",
}

#: Compiled problems one back-end keeps (one per structure: shape, finite bounds, objective, p); beyond
#: it the least recently used is dropped and compiled again if it comes back.  Each one holds cvxpy's
#: compiled form (a few hundred kB), so a caller cycling through bound patterns or exponents would
#: otherwise grow without limit.
MAX_COMPILED = 16

#: Default solver options (cvxpy passes them to the solver), tight enough that
#: answers pass a ~1e-6 relative verification; user options override.
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "CLARABEL": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9},
    "OSQP": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True},
    "PIQP": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "PROXQP": {"eps_abs": 1e-9, "eps_rel": 0.0},
    # 1e-10 (enough through qpsolvers) hits max_iter on badly scaled problems through cvxpy.
    "QPALM": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "SCS": {"eps_abs": 1e-9, "eps_rel": 1e-9},
}

#: How taut bounds each solver's work through cvxpy (the solver's own option names, which cvxpy
#: passes on; the time limit is the allocator's ``time_limit``).
LIMITS: dict[str, SolverLimits] = {
    "CLARABEL": SolverLimits("time_limit", "max_iter", 200),
    "DAQP": SolverLimits(None, "iter_limit", 10000),   # cvxpy passes no time limit to DAQP
    "HIGHS": SolverLimits("time_limit", "qp_iteration_limit", 10000),
    "OSQP": SolverLimits("time_limit", "max_iter", 100000),
    "PIQP": SolverLimits(None, "max_iter", 250),
    # cvxpy passes no max_iter of its own to PROXQP: proxsuite's 10 000 outer iterations of up
    # to 1 500 inner ones ran 4 s, and once 235 s (11.2 M iterations), on feasible problems with a
    # small margin.  Feasible problems take <= 11 iterations (as through qpsolvers).
    "PROXQP": SolverLimits(None, "max_iter", 100),
    "QPALM": SolverLimits("time_limit", "max_iter", 100000),
    # 100 000 iterations of SCS are ~0.1 s on 5x6 problems; the time limit bounds the rest.
    "SCS": SolverLimits("time_limit_secs", "max_iters", 100000),
}

_LP = frozenset({"2-norm", "1-norm", "inf-norm", "max-margin"})

#: The objectives each solver takes through cvxpy (the others: the 2-norm only).  Measured on 8
#: random 5x7 / 4x6 problems per objective (finite and infinite t_max, weights, references) against the
#: ``clarabel`` back-end, every answer certified by its duality gap: CLARABEL and SCS solve all four
#: (the p-norm through second-order cones); DAQP, HIGHS, PIQP and QPALM the three LPs.  Left out:
#: OSQP for the LPs (ADMM: max-margin 'optimal_inaccurate' 3 % from the optimum on 1 of 8), PROXQP for
#: the LPs ('infeasible' on 14 of 24 feasible LPs), every QP solver for the p-norm (no cones).
OBJECTIVES_BY_SOLVER: dict[str, frozenset[str]] = {
    "CLARABEL": frozenset({*_LP, "p-norm"}), "SCS": frozenset({*_LP, "p-norm"}),
    "DAQP": _LP, "HIGHS": _LP, "PIQP": _LP, "QPALM": _LP,
}

#: Solvers re-solved without cvxpy's warm start, with the reason.
COLD_START_ONLY: dict[str, str] = {
    "PROXQP": "cvxpy 1.9.1's PROXQP warm path passes the changed inequality bound to proxsuite's "
              "QP.update as 'ub' (proxsuite calls it 'u'): a TypeError whenever the bounds change",
    "QPALM": "cvxpy 1.9.1's QPALM warm path updates the cached solver in place (update_Q_A, "
             "update_q, update_bounds, previous x and y): warm, 428 of 600 recorded crane ticks ended "
             "at max_iter 1e5 ('user_limit', ~126 ms each) and 77 of the 178 feasible ticks of a "
             "closed loop; cold, all of them optimal in ~20 iterations",
}

# Option names cvxpy's interface reads for solvers whose interface silently
# drops unknown names (cvxpy 1.9.1 daqp_qpif.ALLOWED_SOLVER_OPTS, proxqp_qpif).
_KNOWN_OPTION_NAMES: dict[str, frozenset[str]] = {
    "PROXQP": frozenset({"backend", "eps_abs", "eps_rel", "max_iter", "rho", "mu_eq", "mu_in"}),
}


def _known_option_names(solver: str) -> frozenset[str] | None:
    if solver == "DAQP":
        from cvxpy.reductions.solvers.qp_solvers.daqp_qpif import DAQP

        return frozenset(DAQP.ALLOWED_SOLVER_OPTS)
    return _KNOWN_OPTION_NAMES.get(solver)


_STATUS = {
    "optimal": Status.OPTIMAL,
    "optimal_inaccurate": Status.INACCURATE,
    "infeasible": Status.INFEASIBLE,
    "infeasible_inaccurate": Status.INFEASIBLE,
    # Iteration or time limit: the iterate (if any) is returned flagged.
    "user_limit": Status.INACCURATE,
}


def qp_capable_solvers() -> list[str]:
    """Installed cvxpy solvers that solve a continuous QP: QP solvers and conic solvers with SOC.

    LP-only solvers (GLPK, GLPK_MI, SCIPY: no quadratic objective) and
    :data:`EXCLUDED_SOLVERS` are left out.
    """
    import cvxpy
    from cvxpy.reductions.solvers import defines

    offered = []
    for name in cvxpy.installed_solvers():
        conic = defines.SOLVER_MAP_CONIC.get(name)
        takes_socp = conic is not None and any(c.__name__ == "SOC" for c in conic.SUPPORTED_CONSTRAINTS)
        if (name in defines.SOLVER_MAP_QP or takes_socp) and name not in EXCLUDED_SOLVERS:
            offered.append(name)
    return sorted(offered)


@dataclass
class ProblemHandles:
    """One compiled-once cvxpy problem, its parameters (in the order of :func:`parameter_values`) and constraints.

    Parameters
    ----------
    problem : cvxpy.Problem
        The DPP problem.
    tensions : cvxpy.Variable
        The tensions T (n), N.
    parameters : list of cvxpy.Parameter
        Every parameter, in the order :func:`parameter_values` fills them.
    objective : str
        The problem's objective (``"2-norm"``, ``"1-norm"``, ...).
    lower_index, upper_index : ndarray of int
        The cables whose lower, upper bound is finite (constrained); the others
        have no bound constraint.
    margin_lower, margin_upper : ndarray of int
        For max-margin, the cables with a finite ``t_min``, ``t_max`` (the margin
        constraints); empty otherwise.
    equality : cvxpy.Constraint
        ``W T == w``, whose dual is taut's ``y``.
    lower_constraint, upper_constraint : cvxpy.Constraint or None
        The bound constraints over ``lower_index``, ``upper_index`` (None when
        no bound of that side is finite), whose duals give taut's ``z``.
    """

    problem: Any
    tensions: Any
    parameters: list[Any]
    objective: str
    lower_index: np.ndarray
    upper_index: np.ndarray
    margin_lower: np.ndarray
    margin_upper: np.ndarray
    equality: Any
    lower_constraint: Any | None
    upper_constraint: Any | None


def structure_key(qp: QPData) -> tuple[Any, ...]:
    """What fixes a problem's compiled form: shape, finite bounds, objective (and p, and the margin's bounds).

    Parameters
    ----------
    qp : QPData
        The problem.

    Returns
    -------
    tuple
        Equal for two problems exactly when one compiled problem serves both.
    """
    margin = (np.isfinite(qp.t_min).tobytes(), np.isfinite(qp.t_max).tobytes()) \
        if qp.objective == "max-margin" else ()
    return (qp.m, qp.n, np.isfinite(qp.t_lo).tobytes(), np.isfinite(qp.t_hi).tobytes(), qp.objective, qp.p, *margin)


def build_problem(qp: QPData) -> ProblemHandles:
    """The DPP problem of ``qp``'s structure (:func:`structure_key`); the parameters get values per call.

    ``2-norm``: ``1/2 ||R T||^2 + f'T`` (module docstring).  The others with
    ``d = T - T_ref`` (an auxiliary variable, so that the weights multiply a
    parameter-free expression, as DPP requires): ``sum(c * |d|)``,
    ``max(c * |d|)``, ``pnorm(c^(1/p) * d, p)``, and for max-margin
    ``maximise s`` with ``T - s >= t_min``, ``T + s <= t_max`` over the finite
    bounds.

    Parameters
    ----------
    qp : QPData
        A problem of the structure to build (its values are not used).

    Returns
    -------
    ProblemHandles
        The problem, its parameters and constraints.
    """
    import cvxpy as cp

    m, n = qp.m, qp.n
    lower_index = np.flatnonzero(np.isfinite(qp.t_lo))
    upper_index = np.flatnonzero(np.isfinite(qp.t_hi))
    T = cp.Variable(n)
    W = cp.Parameter((m, n), name="structure_matrix")
    w = cp.Parameter(m, name="wrench")
    equality = W @ T == w
    constraints = [equality]
    parameters = [W, w]
    lower_constraint = upper_constraint = None
    if lower_index.size:
        lower = cp.Parameter(lower_index.size, name="t_lo")
        lower_constraint = T[lower_index] >= lower
        constraints.append(lower_constraint)
        parameters.append(lower)
    if upper_index.size:
        upper = cp.Parameter(upper_index.size, name="t_hi")
        upper_constraint = T[upper_index] <= upper
        constraints.append(upper_constraint)
        parameters.append(upper)
    margin_lower = margin_upper = np.zeros(0, dtype=int)
    objective: Any
    if qp.objective == "2-norm":
        R = cp.Parameter((n, n), name="cholesky_factor")
        f = cp.Parameter(n, name="linear_cost")
        parameters += [R, f]
        objective = cp.Minimize(0.5 * cp.sum_squares(R @ T) + f @ T)
    elif qp.objective == "max-margin":
        s = cp.Variable()
        margin_lower = np.flatnonzero(np.isfinite(qp.t_min))
        margin_upper = np.flatnonzero(np.isfinite(qp.t_max))
        if margin_lower.size:
            low = cp.Parameter(margin_lower.size, name="t_min")
            constraints.append(T[margin_lower] - s >= low)
            parameters.append(low)
        if margin_upper.size:
            high = cp.Parameter(margin_upper.size, name="t_max")
            constraints.append(T[margin_upper] + s <= high)
            parameters.append(high)
        objective = cp.Maximize(s)
    else:
        weights = cp.Parameter(n, nonneg=True, name="weights")
        reference = cp.Parameter(n, name="t_ref")
        parameters += [weights, reference]
        deviation = cp.Variable(n)
        constraints.append(deviation == T - reference)
        if qp.objective == "1-norm":
            objective = cp.Minimize(cp.sum(cp.multiply(weights, cp.abs(deviation))))
        elif qp.objective == "inf-norm":
            objective = cp.Minimize(cp.max(cp.multiply(weights, cp.abs(deviation))))
        else:
            exponent: Any = qp.p         # cvxpy takes any p >= 1 (its stub says int or str)
            objective = cp.Minimize(cp.pnorm(cp.multiply(weights, deviation), exponent))
    problem = cp.Problem(objective, constraints)
    if not problem.is_dpp():
        raise SolverError("the allocation problem is not DPP: cvxpy would recompile it on every call")
    return ProblemHandles(problem, T, parameters, qp.objective, lower_index, upper_index, margin_lower, margin_upper,
                          equality, lower_constraint, upper_constraint)


def parameter_values(handles: ProblemHandles, qp: QPData) -> list[FloatArray]:
    """The values of ``handles.parameters`` for ``qp`` (``R`` the upper Cholesky factor of ``H`` for the 2-norm;
    ``c^(1/p)`` as the p-norm's weights).

    Parameters
    ----------
    handles : ProblemHandles
        The compiled problem of ``qp``'s structure.
    qp : QPData
        The problem whose values to set.

    Returns
    -------
    list of ndarray
        One value per parameter, in the order of ``handles.parameters``.
    """
    values = [qp.W, qp.w]
    if handles.lower_index.size:
        values.append(qp.t_lo[handles.lower_index])
    if handles.upper_index.size:
        values.append(qp.t_hi[handles.upper_index])
    if handles.objective == "2-norm":
        values += [np.asarray(np.linalg.cholesky(qp.H).T, dtype=np.float64), qp.f]
    elif handles.objective == "max-margin":
        if handles.margin_lower.size:
            values.append(qp.t_min[handles.margin_lower])
        if handles.margin_upper.size:
            values.append(qp.t_max[handles.margin_upper])
    else:
        weights = qp.weights ** (1.0 / qp.p) if handles.objective == "p-norm" and qp.p else qp.weights
        values += [weights, qp.t_ref]
    return values


def assign_and_solve(handles: ProblemHandles, values: list[FloatArray], solver: str, options: dict[str, Any]) -> Any:
    """cvxpy's own re-solve: set the parameters, ``problem.solve`` (warm start on except
    for :data:`COLD_START_ONLY` solvers).

    Parameters
    ----------
    handles : ProblemHandles
    values : list of arrays
        From :func:`parameter_values`.
    solver : str
        cvxpy solver name.
    options : dict
        Passed to ``problem.solve``.

    Returns
    -------
    The optimal value ``problem.solve`` returns.
    """
    for parameter, value in zip(handles.parameters, values):
        parameter.value = value
    return handles.problem.solve(solver=solver, warm_start=solver not in COLD_START_ONLY, **options)


class CvxpyBackend(Backend):
    """A cvxpy solver behind one DPP problem per structure.

    Parameters
    ----------
    solver : str
        cvxpy's solver name (``"CLARABEL"``, ``"OSQP"``, ...).
    options : dict
        Options passed to ``problem.solve``; they override taut's defaults and
        the time limit.
    time_limit : float
        Wall-time budget of one solve, s (through the solver's own option, where
        it has one).

    Attributes
    ----------
    name : str
        ``"cvxpy:<SOLVER>"``.
    solver : str
    options : dict
        Solver options passed to ``problem.solve`` (defaults merged with the user's).
    build_count : int
        How many cvxpy problems were built (one per structure, again after eviction).
    max_compiled : int
        How many compiled problems are kept, least recently used dropped first
        (default :data:`MAX_COMPILED`; settable).
    """

    def __init__(self, solver: str, options: dict[str, Any], time_limit: float = DEFAULT_TIME_LIMIT) -> None:
        self.solver = solver
        self.name = f"cvxpy:{solver}"
        self.options: dict[str, Any] = LIMITS.get(solver, NO_LIMITS).settings(time_limit, options,
                                                                              DEFAULT_OPTIONS.get(solver))
        self.build_count = 0
        self.max_compiled = MAX_COMPILED
        self._problems: OrderedDict[tuple[Any, ...], ProblemHandles] = OrderedDict()
        self._check_options()

    def _check_options(self) -> None:
        """A probe solve of a 1x2 problem with the options: the solver's own error becomes the message."""
        import cvxpy

        known = _known_option_names(self.solver)
        unknown = sorted(set(self.options) - known - {"verbose"}) if known is not None else []
        if known is not None and unknown:
            raise BackendOptionError(f"unknown option(s) {unknown} for back-end {self.name!r}; "
                                     f"cvxpy passes only {sorted(known)} to {self.solver}")
        probe = AllocationProblem(np.ones((1, 2)), np.ones(1), 0.0, 2.0).qp()
        handles = build_problem(probe)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")     # only errors matter here, not accuracy
                assign_and_solve(handles, parameter_values(handles, probe), self.solver, self.options)
        except (TypeError, ValueError, AttributeError, KeyError, OverflowError, cvxpy.error.SolverError) as error:
            raise BackendOptionError(
                f"options {sorted(self.options)} rejected by {self.name}: {type(error).__name__}: {error}"
            ) from error

    def handles_for(self, qp: QPData) -> ProblemHandles:
        """The problem for ``qp``'s structure (:func:`structure_key`), built on first use.

        Parameters
        ----------
        qp : QPData
            The problem.

        Returns
        -------
        ProblemHandles
            The compiled problem of ``qp``'s structure.
        """
        key = structure_key(qp)
        handles = self._problems.get(key)
        if handles is None:
            handles = build_problem(qp)
            self._problems[key] = handles
            self.build_count += 1
            while len(self._problems) > self.max_compiled:
                self._problems.popitem(last=False)
        else:
            self._problems.move_to_end(key)
        return handles

    @property
    def compiled(self) -> int:
        """How many compiled problems it holds now (at most :attr:`max_compiled`)."""
        return len(self._problems)

    def solve(self, qp: QPData) -> BackendSolution:
        handles = self.handles_for(qp)
        if qp.t_warm is not None and handles.tensions.value is None:
            handles.tensions.value = qp.t_warm
        # cvxpy warns "Solution may be inaccurate" per call; the words go into the message.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assign_and_solve(handles, parameter_values(handles, qp), self.solver, self.options)
        problem = handles.problem
        status = _STATUS.get(problem.status, Status.FAILED)
        message = "; ".join([str(problem.status)] + [str(w.message) for w in caught])
        iterations = problem.solver_stats.num_iters if problem.solver_stats is not None else None
        if problem.status in ("unbounded", "unbounded_inaccurate") and qp.objective == "max-margin":
            return unbounded_margin(qp, f"{problem.status}: the margin grows without limit")
        T = handles.tensions.value
        if status in (Status.OPTIMAL, Status.INACCURATE) and T is not None and np.all(np.isfinite(T)):
            eq_multipliers = _dual(handles.equality, qp.m)
            bound_multipliers = self._bound_multipliers(handles, qp.n)
            if np.all(np.isfinite(eq_multipliers)) and np.all(np.isfinite(bound_multipliers)):
                return BackendSolution(np.array(T, dtype=float), status, message, eq_multipliers=eq_multipliers,
                                       bound_multipliers=bound_multipliers, iterations=iterations)
            # A solver at the edge of its options may give infinite duals on both sides of a bound, and one
            # may give none for a constraint: no multipliers at all rather than NaN or made-up zero ones
            # passed on (nothing certifies an optimum with them).
            return BackendSolution(np.array(T, dtype=float), status,
                                   message + "; the solver's multipliers are missing or not finite: none reported",
                                   iterations=iterations)
        if status in (Status.OPTIMAL, Status.INACCURATE):
            status, message = Status.FAILED, message + "; no finite solution"
        return BackendSolution(None, status, message, iterations=iterations)

    @staticmethod
    def _bound_multipliers(handles: ProblemHandles, n: int) -> FloatArray:
        z = np.zeros(n)
        with np.errstate(invalid="ignore"):     # inf - inf: non-finite multipliers, refused by the caller
            if handles.lower_constraint is not None:
                z[handles.lower_index] -= _dual(handles.lower_constraint, handles.lower_index.size)
            if handles.upper_constraint is not None:
                z[handles.upper_index] += _dual(handles.upper_constraint, handles.upper_index.size)
        return z

    def reset(self) -> None:
        """Forget the warm start (the compiled problems are kept)."""
        for handles in self._problems.values():
            handles.tensions.value = None


def _dual(constraint: Any, size: int) -> FloatArray:
    # A missing dual is NaN, never zero: zero would be a wrong multiplier that every check accepts.
    value = constraint.dual_value
    return np.full(size, np.nan) if value is None else np.asarray(value, dtype=float).reshape(size)


def variant_error(variant: str) -> BackendError:
    """Why ``cvxpy:<variant>`` is not offered here: excluded by taut, LP-only, or not installed.

    Parameters
    ----------
    variant : str
        The name after ``cvxpy:``.

    Returns
    -------
    BackendError
        The error to raise, naming the reason and the variants offered.
    """
    solver = variant.upper()
    if solver in EXCLUDED_SOLVERS:
        return UnknownBackendError(f"cvxpy solver {solver!r} is not offered by taut: {EXCLUDED_SOLVERS[solver]}")
    return UnknownBackendError(f"cvxpy solver {solver!r} is not installed or cannot solve QPs; "
                               f"usable here: {qp_capable_solvers()}")


def make_backend(variant: str | None, options: dict[str, Any],
                 time_limit: float = DEFAULT_TIME_LIMIT) -> CvxpyBackend:
    """Build ``cvxpy`` (solver CLARABEL) or ``cvxpy:<SOLVER>`` (checked by the registry).

    Parameters
    ----------
    variant : str or None
        The cvxpy solver name (None: CLARABEL).
    options : dict
        Options cvxpy passes to the solver, over taut's defaults and :data:`LIMITS`.
    time_limit : float
        Wall-time budget of one solve, s, where the solver takes one.

    Raises
    ------
    BackendOptionError
        Options the solver rejects (its own message).
    """
    return CvxpyBackend(DEFAULT_SOLVER if variant is None else variant.upper(), options, time_limit)
