"""``qpsolvers:<solver>``: any QP solver that qpsolvers finds installed.

The QP of :class:`~taut.allocation.qp_data.QPData` maps one to one onto
``qpsolvers.Problem(P=H, q=f, A=W, b=w, lb=t_lo, ub=t_hi)``.  qpsolvers'
multipliers already follow taut's convention (checked numerically in
``tests/test_solver_backends.py``): its dual residual is
``P x + q + G'z + A'y + z_box`` with ``z_box < 0`` at an active lower bound,
the same as ``H T + f + W'y + z = 0``.

Per-solver choices
------------------
* Dense solvers get numpy arrays, solvers that only take sparse input get CSC
  matrices (``qpsolvers.dense_solvers`` decides; solvers in both lists get
  dense input, which is faster at taut's sizes of a few cables).
* Default tolerances (:data:`DEFAULT_OPTIONS`) are tight enough that answers
  pass the allocator's ~1e-6 relative verification; the user's options
  override them key by key.
* The objective is normalised (divided by its largest coefficient) for the
  interior-point solvers in :data:`COST_NORMALISED`, which stall on the crane's
  ~1e7 objectives otherwise; their multipliers are scaled back.
* ECOS rejects infinite bounds; for it the box is passed as inequality rows
  ``G T <= h`` holding only the finite bounds, and its multipliers of those
  rows are mapped back onto ``z``.
* Warm start (``qp.t_warm`` as ``initvals``) only for the solvers in
  :data:`WARM_START_SOLVERS`; cvxopt is solved cold (:data:`COLD_START_ONLY`).
* Solvers in :data:`EXCLUDED_SOLVERS` are not offered (see the reasons there).

qpsolvers does not tell an infeasible problem from a failed solve; the
solver's own words (its status in ``Solution.extras`` and the warnings it
raised) are kept in the message, and a status mentioning infeasibility is
reported INFEASIBLE, anything else FAILED.  The allocator confirms
infeasibility with its own LP.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from taut.allocation.backends.base import DEFAULT_TIME_LIMIT, NO_LIMITS, Backend, SolverLimits
from taut.allocation.backends.scaling import cost_scale
from taut.allocation.kernels import all_finite
from taut.allocation.problem import AllocationProblem
from taut.allocation.qp_data import QPData
from taut.allocation.result import BackendSolution, Status
from taut.errors import BackendError, BackendOptionError, BackendUnavailable, UnknownBackendError
from taut.typing import FloatArray

#: Solvers qpsolvers may list that taut does not offer, with the reason.
EXCLUDED_SOLVERS: dict[str, str] = {
    "jaxopt_osqp": "JAX JIT compilation on every call: ~0.7-1.9 s per 5x6 solve, and in float32 its "
                   "answers violate W T = w by ~2.5e-4 (relative 1e-5) at default settings",
    "qpax": "needs JAX's process-wide float64 switch (jax_enable_x64) to converge at all "
            "(in float32 it reports not found on well-posed 5x6 problems); with it ~0.6 s per 5x6 solve",
}

#: Default solver options, chosen so that answers pass a ~1e-6 relative
#: verification of objective, wrench residual and bounds on problems with
#: tensions of 1-1e4 N (measured on the test problems).  User options override.
DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "clarabel": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9, "tol_ktratio": 1e-7},
    "cvxopt": {"abstol": 1e-10, "reltol": 1e-10, "feastol": 1e-10},
    # 1e-10 ends in ECOS's "inaccurate offset" exit on simple problems; 1e-9 converges.
    "ecos": {"abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9},
    # highs: none. Its QP solver is an active-set method, exact at its defaults; tightening its
    # feasibility tolerances to 1e-9 makes it report "not found" on badly scaled problems.
    # daqp, quadprog, pyqpmad: none (exact active-set methods).
    # raise_error=False keeps osqp 1.x from warning about its future default.
    "osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "raise_error": False},
    "piqp": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
    "qpalm": {"eps_abs": 1e-10, "eps_rel": 1e-10},
    "qtqp": {"tol_feas": 1e-9, "tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9},
    "scs": {"eps_abs": 1e-9, "eps_rel": 1e-9},
    "sip": {"eps_abs": 1e-9, "eps_rel": 1e-9},
}

#: How taut bounds each solver's work (its own option names; the time limit is the allocator's
#: ``time_limit``).  Caps are the solver's default unless a measurement says otherwise.
LIMITS: dict[str, SolverLimits] = {
    "clarabel": SolverLimits("time_limit", "max_iter", 200),
    "cvxopt": SolverLimits(None, "maxiters", 100),
    "daqp": SolverLimits("time_limit", "iter_limit", 10000),
    "ecos": SolverLimits(None, "max_iters", 100),
    # HiGHS's QP iteration limit is 2^31 - 1 by default: on the paper's reduced W at its pulley
    # crossing (t = 2.857908 s, static wrench, unbounded tensions) it ran for minutes; with 10 000
    # it stops in ~5 ms.  Feasible 5x6 problems take a few dozen iterations.
    "highs": SolverLimits("time_limit", "qp_iteration_limit", 10000),
    # OSQP's default 4000 stops short of 1e-9 on badly scaled problems; 1e5 at ~1-2 us per
    # iteration on 5x6 problems stays within the time budget.
    "osqp": SolverLimits("time_limit", "max_iter", 100000),
    "piqp": SolverLimits(None, "max_iter", 250),
    # proxqp's own max_iter (10 000 outer iterations of up to 1 500 inner ones) lets a marginally
    # infeasible 5x6 problem run ~10-18 s before PROXQP_MAX_ITER_REACHED; its infeasibility test
    # (eps_primal_inf 1e-4) does not fire on those. Feasible problems take <= 11 iterations.
    "proxqp": SolverLimits(None, "max_iter", 100),
    # qpmad's own default (-1) means no limit.
    "pyqpmad": SolverLimits(None, "max_iter", 1000),
    "qpalm": SolverLimits("time_limit", "max_iter", 100000),
    "qtqp": SolverLimits(None, "max_iter", 100),
    # Goldfarb-Idnani: a finite active-set method with no option to bound it.
    "quadprog": SolverLimits(None),
    # 5000, not 1e5: feasible test and crane problems take <= 475 iterations, while a marginally
    # infeasible 5x6 problem ran all 1e5 (~120 ms) undetected.
    "scs": SolverLimits("time_limit_secs", "max_iters", 5000),
    "sip": SolverLimits("time_limit", None),
}

#: Active-set solvers: their optimum is exact to round-off, not to an iterative tolerance.
ACTIVE_SET_SOLVERS = frozenset({"daqp", "quadprog", "pyqpmad", "highs"})

#: Solvers whose qpsolvers 4.13 wrapper uses ``initvals`` as a primal warm start; ``qp.t_warm`` is
#: passed to them only.  The wrappers of clarabel, daqp, ecos, highs, piqp, qtqp and quadprog ignore
#: it (most with a warning per call); cvxopt would use it but is worse for it (:data:`COLD_START_ONLY`).
WARM_START_SOLVERS = frozenset({"osqp", "proxqp", "qpalm", "scs", "pyqpmad", "sip"})

#: Solvers that would take ``initvals`` but are solved cold, with the measured reason.
COLD_START_ONLY: dict[str, str] = {
    "cvxopt": "qpsolvers passes only x; cvxopt's coneqp then starts the slacks s and multipliers z at 1 "
              "instead of its own centred point, and an infinite t_max gives rows with h = inf: on 300 "
              "recorded crane ticks (t_max = inf) warm started from the previous tensions 299 ended at "
              "maxiters (status 'unknown'), 2 still with only the finite bounds passed; cold, 300 optimal",
}

#: Interior-point solvers given the objective divided by
#: :func:`~taut.allocation.backends.scaling.cost_scale` (multipliers scaled back).  On 600 recorded
#: crane ticks (objective ~1e7) unscaled: clarabel failed on 3, ecos ended inaccurate/failed on 590;
#: the other solvers were optimal on all 600 unscaled and are left as they are.
COST_NORMALISED = frozenset({"clarabel", "ecos"})

#: Solvers that reject infinite bounds.
FINITE_BOUNDS_ONLY = frozenset({"ecos"})

#: Solvers whose qpsolvers wrapper (4.13) warns only when verbose: their warnings are not
#: captured into the message (capturing them is a measurable part of a tick).
SILENT_SOLVERS = frozenset({"daqp", "proxqp"})

#: Solvers that reject a P with rounding-level asymmetry (``H = diag(c) + A' diag(rho) A``
#: carries some); they get ``(H + H')/2``, the others H as it is (one array operation less per call).
EXACT_SYMMETRY_ONLY = frozenset({"sip"})


def offered_solvers() -> list[str]:
    """qpsolvers' installed solvers minus :data:`EXCLUDED_SOLVERS`, sorted."""
    import qpsolvers

    return sorted(s for s in qpsolvers.available_solvers if s not in EXCLUDED_SOLVERS)


def _highs_has_option(key: str) -> bool:
    import highspy

    highs = highspy.Highs()
    highs.setOptionValue("output_flag", False)
    status, _ = highs.getOptionValue(key)
    return status == highspy.HighsStatus.kOk


def _settings_object(solver: str) -> Any:
    if solver == "piqp":
        import piqp

        return piqp.DenseSolver().settings
    if solver == "qpalm":
        import qpalm

        return qpalm.Settings()
    if solver == "pyqpmad":
        import pyqpmad

        return pyqpmad.SolverParameters()
    raise KeyError(solver)


def _sip_has_option(key: str) -> bool:
    import sip_qp_python as sip

    settings = sip.Settings()
    return hasattr(settings, key) or hasattr(settings.sip, key)


# Solvers whose qpsolvers wrapper silently ignores unknown option names (unless
# verbose); for them taut checks the names against the solver's settings.
_OPTION_NAME_CHECKS: dict[str, Callable[[str], bool]] = {
    "piqp": lambda key: hasattr(_settings_object("piqp"), key),
    "qpalm": lambda key: hasattr(_settings_object("qpalm"), key),
    "pyqpmad": lambda key: hasattr(_settings_object("pyqpmad"), key),
    "sip": lambda key: key in {"eps_abs", "eps_rel", "time_limit"} or _sip_has_option(key),
    "highs": _highs_has_option,
    # cvxopt.solvers.qp options (cvxopt documentation, "Algorithm Parameters"),
    # plus qpsolvers' own "solver" argument (e.g. "mosek").
    "cvxopt": lambda key: key in {"maxiters", "abstol", "reltol", "feastol", "refinement", "solver"},
}


def _solver_words(extras: dict[str, Any], caught: Sequence[warnings.WarningMessage]) -> str:
    """The solver's own status words, from qpsolvers' extras and warnings."""
    if not extras and not caught:
        return ""
    words = [str(w.message) for w in caught]
    for key in ("status", "infostring", "exitFlag"):
        if key in extras:
            words.append(f"{key}={extras[key]}")
    info = extras.get("info")
    if info is not None and hasattr(info, "status"):
        words.append(f"status={info.status}")
    return "; ".join(dict.fromkeys(words))


def _iterations(extras: dict[str, Any]) -> int | None:
    if not extras:
        return None
    for key in ("iter", "iterations"):
        if isinstance(extras.get(key), (int, np.integer)):
            return int(extras[key])
    info = extras.get("info")
    for attr in ("iter", "iter_ext"):
        value = getattr(info, attr, None)
        if isinstance(value, (int, np.integer)):
            return int(value)
    return None


def _box_multipliers(z: FloatArray | None, box_rows: FloatArray, n: int) -> FloatArray:
    """The bounds' multipliers ``z_box`` (n,) from the multipliers ``z`` of the bound rows ``G T <= h`` of a
    finite-bounds-only solver (``box_rows``: their cables and signs)."""
    z_box = np.zeros(n)
    if box_rows.shape[1] and z is not None:
        # Row -T_i <= -lo_i with multiplier z >= 0 contributes -z to z_i.
        np.add.at(z_box, box_rows[0].astype(int), box_rows[1] * np.asarray(z, dtype=float))
    return z_box


class QpsolversBackend(Backend):
    """One qpsolvers solver behind taut's :class:`~taut.allocation.backends.base.Backend` interface.

    Each solve is one ``qpsolvers.solve_problem`` call on one
    ``qpsolvers.Problem`` whose fields it refills (one call at a time, as an
    allocator makes them); nothing of a call is kept for the next: qpsolvers
    builds the solver's data on every call (it has no persistent workspace).
    ``qp.t_warm`` is passed as ``initvals`` to the solvers in
    :data:`WARM_START_SOLVERS` only.

    Parameters
    ----------
    solver : str
        The qpsolvers solver name (``"daqp"``, ``"quadprog"``, ...).
    options : dict
        The solver's own options; they override taut's defaults and the time
        limit.
    time_limit : float
        Wall-time budget of one solve, s (through the solver's own option, see
        :data:`LIMITS`).
    """

    def __init__(self, solver: str, options: dict[str, Any], time_limit: float = DEFAULT_TIME_LIMIT) -> None:
        import qpsolvers

        self._solve_qpsolvers_problem = qpsolvers.solve_problem
        # One Problem whose fields each call replaces (:meth:`_problem`), made here with placeholders.
        self._prepared = qpsolvers.Problem(np.zeros((1, 1)), np.zeros(1))
        self.solver = solver
        self.name = f"qpsolvers:{solver}"
        self.options: dict[str, Any] = LIMITS.get(solver, NO_LIMITS).settings(time_limit, options,
                                                                              DEFAULT_OPTIONS.get(solver))
        self._sparse = solver not in qpsolvers.dense_solvers
        self._finite_bounds_only = solver in FINITE_BOUNDS_ONLY
        self._exact_symmetry = solver in EXACT_SYMMETRY_ONLY
        self._silent = solver in SILENT_SOLVERS and not options.get("verbose", False)
        self._warm_start = solver in WARM_START_SOLVERS
        self._normalise_cost = solver in COST_NORMALISED
        self._check_options(options)

    def _check_options(self, options: dict[str, Any]) -> None:
        """Reject unknown option names before the first real solve.

        Name checks for the solvers whose wrapper ignores unknown names, then a
        probe solve of a 1x2 QP with the options for the solvers that raise on
        them (the solver's own error becomes the message).
        """
        check = _OPTION_NAME_CHECKS.get(self.solver)
        if check is not None:
            unknown = sorted(key for key in options if key not in {"verbose"} and not check(key))
            if unknown:
                raise BackendOptionError(f"unknown option(s) {unknown} for back-end {self.name!r}")
        from qpsolvers.exceptions import ParamError, SolverError

        probe = AllocationProblem(np.ones((1, 2)), np.ones(1), 0.0, 2.0).qp()
        try:
            self.solve(probe)
        # ParamError: proxqp's wrapper on an unknown value (backend = "x"); SolverError: cvxopt's on
        # one it refuses (refinement = -1).  On a 1x2 probe neither can be the problem's fault.
        except (TypeError, ValueError, AttributeError, KeyError, ParamError, SolverError) as error:
            raise BackendOptionError(
                f"options {sorted(options)} rejected by {self.name}: {type(error).__name__}: {error}"
            ) from error

    def _problem(self, qp: QPData, scale: float) -> tuple[Any, FloatArray | None]:
        """The back-end's qpsolvers Problem holding ``qp`` (objective divided by ``scale``) and, for
        finite-bounds-only solvers, the bound rows' signs.

        The Problem is filled in place, not made anew: its constructor only reshapes a one-row matrix
        given flat and flattens a vector given as a column, and QPData's matrices are 2-D and its
        vectors flat already; qpsolvers reads the fields during ``solve_problem`` only.
        """
        problem = self._prepared
        H = 0.5 * (qp.H + qp.H.T) if self._exact_symmetry else qp.H
        f = qp.f
        if scale != 1.0:
            H, f = H / scale, f / scale
        H, W = (sp.csc_matrix(H), sp.csc_matrix(qp.W)) if self._sparse else (H, qp.W)
        problem.P, problem.q, problem.A, problem.b = H, f, W, qp.w
        if not self._finite_bounds_only:
            problem.lb, problem.ub = qp.t_lo, qp.t_hi
            return problem, None
        lower = np.flatnonzero(np.isfinite(qp.t_lo))
        upper = np.flatnonzero(np.isfinite(qp.t_hi))
        rows = np.concatenate([lower, upper])
        signs = np.concatenate([-np.ones(lower.size), np.ones(upper.size)])
        G = np.zeros((rows.size, qp.n))
        G[np.arange(rows.size), rows] = signs
        h = np.concatenate([-qp.t_lo[lower], qp.t_hi[upper]])
        if self._sparse:
            G = sp.csc_matrix(G)
        problem.G, problem.h = (G, h) if rows.size else (None, None)
        return problem, np.stack([rows.astype(float), signs]) if rows.size else np.zeros((2, 0))

    def solve(self, qp: QPData) -> BackendSolution:
        scale = cost_scale(qp) if self._normalise_cost else 1.0
        solve_problem = self._solve_qpsolvers_problem
        problem, box_rows = self._problem(qp, scale)
        initvals = qp.t_warm if self._warm_start else None
        caught: list[warnings.WarningMessage] | tuple[()] = ()
        if self._silent:
            solution = solve_problem(problem, solver=self.solver, initvals=initvals, **self.options)
        else:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                solution = solve_problem(problem, solver=self.solver, initvals=initvals, **self.options)
        extras = solution.extras
        words = _solver_words(extras, caught) if extras or caught else ""
        iterations = _iterations(extras) if extras else None
        x = solution.x
        has_x = x is not None and all_finite(x)
        if not solution.found:
            lowered = words.lower()
            if "infeas" in lowered:
                status = Status.INFEASIBLE
            elif has_x and "inacc" in lowered:
                # ECOS's "inaccurate" exits and the like: an answer, flagged.
                return BackendSolution(x, Status.INACCURATE,
                                       words or "not found", iterations=iterations)
            else:
                status = Status.FAILED
            return BackendSolution(None, status, words or f"{self.name}: solution not found",
                                   iterations=iterations)
        if not has_x:
            return BackendSolution(None, Status.FAILED, f"found but non-finite x; {words}", iterations=iterations)
        y, z_box = solution.y, solution.z_box
        if box_rows is not None:
            z_box = _box_multipliers(solution.z, box_rows, qp.n)
        if y is not None:
            y = np.asarray(y, dtype=float)
        if z_box is not None:
            z_box = np.asarray(z_box, dtype=float)
        if scale != 1.0:
            y = None if y is None else y * scale
            z_box = None if z_box is None else z_box * scale
        return BackendSolution(x, Status.OPTIMAL, words or "found", y, z_box, iterations)

    def reset(self) -> None:
        """Nothing to forget: qpsolvers keeps no state between calls."""


#: qpsolvers' solvers beyond the core install (daqp, osqp, clarabel) and the extra of taut that
#: installs each: ``pip install "taut[quadprog]"``.
SOLVER_EXTRAS = {"quadprog": "quadprog", "proxqp": "proxqp", "piqp": "piqp", "highs": "highs", "scs": "scs",
                 "ecos": "ecos", "cvxopt": "cvxopt", "qpalm": "qpalm", "qtqp": "qtqp", "pyqpmad": "qpmad",
                 "sip": "sip"}


def variant_error(variant: str) -> BackendError:
    """Why ``qpsolvers:<variant>`` is not offered here: excluded by taut, not installed, or unknown.

    Parameters
    ----------
    variant : str
        The name after ``qpsolvers:``.

    Returns
    -------
    BackendError
        The error to raise, naming the reason and the solvers offered.
    """
    solver = variant.lower()
    if solver != variant and solver in offered_solvers():
        return UnknownBackendError(f"qpsolvers solver names are lower case, as qpsolvers spells them: "
                                   f"'qpsolvers:{solver}', not 'qpsolvers:{variant}'")
    if solver in EXCLUDED_SOLVERS:
        return UnknownBackendError(f"qpsolvers solver {solver!r} is not offered by taut: {EXCLUDED_SOLVERS[solver]}")
    if solver in SOLVER_EXTRAS:
        return BackendUnavailable(f"qpsolvers solver {solver!r} is not installed: "
                                  f"pip install \"taut[{SOLVER_EXTRAS[solver]}]\"")
    return UnknownBackendError(f"qpsolvers solver {solver!r} is not one taut knows; installed here: "
                               f"{offered_solvers()}")


def make_backend(variant: str | None, options: dict[str, Any],
                 time_limit: float = DEFAULT_TIME_LIMIT) -> QpsolversBackend:
    """Build ``qpsolvers:<variant>`` (the registry has checked that the solver is offered).

    Parameters
    ----------
    variant : str
        The qpsolvers solver name.
    options : dict
        The solver's options, over taut's defaults and :data:`LIMITS`.
    time_limit : float
        Wall-time budget of one solve, s, where the solver takes one.

    Raises
    ------
    BackendOptionError
        An option the solver does not know.
    """
    assert variant is not None  # the registry refuses a bare "qpsolvers"
    return QpsolversBackend(variant.lower(), options, time_limit)
