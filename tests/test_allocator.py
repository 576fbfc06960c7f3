"""The Allocator's own guarantees: verification, LP-confirmed status, fallback, rate limit, config errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from conftest import ProblemSpec, proves_infeasibility, random_infeasible_problem, random_problem
from taut import AllocationProblem, Allocator, QuadraticTerm, Status, allocate
from taut.allocation import BackendSolution, QPData
from taut.allocation.backends import closed_form
from taut.allocation.backends.closed_form import ClosedFormBackend
from taut.allocation.fallback import least_squares_tensions
from taut.allocation.verify import check_tensions
from taut.errors import BackendUnavailable, ConfigError, UnsupportedProblemError
from taut.jit import load


class LyingBackend:
    """Claims OPTIMAL for tensions that miss the wrench by ``error`` N."""

    name = "liar"

    def __init__(self, error: float) -> None:
        self.error = error
        # Its kernels loaded here, not at its first solve: on a fresh clone that load is a compile, which
        # inside solve counts against the allocator's time limit (the answer came back "time limit").
        load(closed_form)
        self.exact = ClosedFormBackend()

    def solve(self, qp: QPData) -> BackendSolution:
        exact = self.exact.solve(qp).tensions
        return BackendSolution(exact + self.error, Status.OPTIMAL, "solved (trust me)")

    def reset(self) -> None:
        pass


class HandingBackend(LyingBackend):
    """Returns the exact tensions in the form ``shape`` names: a read-only array, float32, a list or a
    writable array (the form the allocator checks in place)."""

    name = "hander"

    def __init__(self, shape: str) -> None:
        super().__init__(error=0.0)
        self.shape = shape

    def solve(self, qp: QPData) -> BackendSolution:
        exact = super().solve(qp).tensions
        assert exact is not None
        handed: object = exact
        if self.shape == "read-only":
            exact.flags.writeable = False
        elif self.shape == "float32":
            handed = exact.astype(np.float32)
        elif self.shape == "list":
            handed = exact.tolist()
        return BackendSolution(handed, Status.OPTIMAL, "solved")  # type: ignore[arg-type]


class RaisingBackend:
    name = "raiser"

    def solve(self, qp: QPData) -> BackendSolution:
        raise RuntimeError("segfault imminent")

    def reset(self) -> None:
        pass


class NaNBackend:
    name = "nan"

    def solve(self, qp: QPData) -> BackendSolution:
        return BackendSolution(np.full(qp.n, np.nan), Status.OPTIMAL, "solved")

    def reset(self) -> None:
        pass


class FalseInfeasibleBackend:
    name = "pessimist"

    def solve(self, qp: QPData) -> BackendSolution:
        return BackendSolution(None, Status.INFEASIBLE, "primal infeasible")

    def reset(self) -> None:
        pass


FEASIBLE = random_problem(3, ProblemSpec(m=5, r=1))
INFEASIBLE = random_infeasible_problem(3, m=5, r=1)


def test_verification_downgrades_a_lying_backend() -> None:
    result = allocate(FEASIBLE, backend=LyingBackend(error=0.5))
    assert result.status is Status.INACCURATE
    assert "claimed optimal" in result.message and "trust me" in result.message
    assert "wrench residual" in result.message
    assert result.wrench_residual > 1e-3
    assert np.all(np.isfinite(result.tensions))


def test_inaccurate_tensions_are_clipped_to_the_bounds() -> None:
    # The liar's tensions exceed t_max somewhere; the returned ones must not (the plant gets them).
    result = allocate(FEASIBLE, backend=LyingBackend(error=FEASIBLE.t_max.max()))
    assert result.status is Status.INACCURATE and "clipped" in result.message
    assert result.bound_violation == 0.0
    assert result.eq_multipliers is None  # the liar's multipliers (none here) never describe clipped tensions
    assert np.all(result.tensions <= FEASIBLE.t_max) and np.all(result.tensions >= FEASIBLE.t_min)
    assert result.wrench_residual == pytest.approx(np.abs(FEASIBLE.W @ result.tensions - FEASIBLE.w).max())


def test_tiny_rounding_is_not_downgraded() -> None:
    # An error of 1e-10 relative is within the 1e-6 tolerances.
    result = allocate(FEASIBLE, backend=LyingBackend(error=1e-10 * FEASIBLE.t_max.max()))
    assert result.status is Status.OPTIMAL


@pytest.mark.parametrize("t_max", [1e3, 1e6, 1e10])
def test_a_rating_far_above_the_tensions_does_not_widen_the_residual_tolerance(t_max) -> None:
    # Tensions 100-300 N, a wrench of about 460 N: a miss of 1 N is 2e-3 of it, far above the 1e-6 tolerance,
    # whatever t_max (a rating of 1e10 standing for "no limit" made the tolerance 1e4 N: this answer passed).
    W = np.array([[1.0, 0.5, -0.3], [0.2, 1.0, 0.8]])
    problem = AllocationProblem(W, W @ np.array([100.0, 200.0, 300.0]), 10.0, t_max)
    missed = allocate(problem, backend=LyingBackend(error=1.0))
    assert missed.status is Status.INACCURATE and "wrench residual" in missed.message
    accurate = allocate(problem, backend=LyingBackend(error=1e-9))     # rounding-sized: still optimal
    assert accurate.status is Status.OPTIMAL
    assert accurate.wrench_residual <= 1e-6 * np.abs(W).sum(axis=1).max() * np.abs(accurate.tensions).max()
    # the Python callers' check applies the same rule
    check = check_tensions(problem.W, problem.w, problem.t_min, problem.t_max, missed.tensions, problem.scale)
    assert not check.passed and check.residual_tol < 1e-3


@pytest.mark.parametrize("backend, words", [(RaisingBackend(), "segfault imminent"), (NaNBackend(), "non-finite"),
                                            (FalseInfeasibleBackend(), "primal infeasible")])
def test_failing_backend_on_a_feasible_problem_is_failed_with_finite_feasible_tensions(backend, words) -> None:
    result = allocate(FEASIBLE, backend=backend, fallback="least-squares")
    assert result.status is Status.FAILED
    assert words in result.message and "LP finds the problem feasible" in result.message
    assert np.all(np.isfinite(result.tensions))
    assert result.bound_violation == 0.0
    assert result.wrench_residual <= 1e-6 * np.abs(FEASIBLE.w).max()


@pytest.mark.parametrize("backend", [RaisingBackend(), NaNBackend(), FalseInfeasibleBackend(), ClosedFormBackend()])
def test_infeasible_problem_is_infeasible_whatever_the_backend_says(backend) -> None:
    result = allocate(INFEASIBLE, backend=backend, fallback="none")
    assert result.status is Status.INFEASIBLE
    assert proves_infeasibility(result.message)
    assert np.all(np.isfinite(result.tensions))
    assert result.bound_violation == 0.0  # the best effort stays within the bounds


def _independent_least_squares(problem: AllocationProblem) -> float:
    """min ||W T - w||^2 within the bounds by scipy's L-BFGS-B (independent of lsq_linear)."""
    W, w = problem.W, problem.w
    start = np.clip(np.linalg.lstsq(W, w, rcond=None)[0], problem.t_min, problem.t_max)
    outcome = minimize(lambda t: float(np.sum((W @ t - w) ** 2)), start, jac=lambda t: 2.0 * W.T @ (W @ t - w),
                       bounds=list(zip(problem.t_min, problem.t_max)), method="L-BFGS-B",
                       options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 10000})
    return float(np.sqrt(outcome.fun))


@pytest.mark.parametrize("seed", range(8))
def test_least_squares_fallback_is_relaxed_with_minimal_residual(seed: int) -> None:
    problem = random_infeasible_problem(seed, m=4 + seed % 3, r=seed % 3, finite_max=seed % 2 == 0)
    result = allocate(problem, backend="closed-form" if problem.redundancy <= 1 else LyingBackend(1.0),
                      fallback="least-squares")
    assert result.status is Status.RELAXED
    assert np.all(np.isfinite(result.tensions))
    assert np.all(result.tensions >= problem.t_min) and np.all(result.tensions <= problem.t_max)
    error = float(np.linalg.norm(problem.W @ result.tensions - problem.w))
    reference = _independent_least_squares(problem)
    assert error <= reference * (1.0 + 1e-6) + 1e-9
    assert error >= reference * (1.0 - 1e-3)  # the reference is a local method: only a sanity floor
    assert result.wrench_residual == pytest.approx(np.abs(problem.W @ result.tensions - problem.w).max())


def test_fallback_none_is_flagged_infeasible_with_the_same_best_effort() -> None:
    r0 = random_infeasible_problem(9, m=4, r=0)
    # closed-form returns W^-1 w (and multipliers) when infeasible
    replaced = allocate(r0, backend="closed-form", fallback="none")
    assert replaced.status is Status.INFEASIBLE
    assert replaced.eq_multipliers is None and replaced.bound_multipliers is None
    none = allocate(INFEASIBLE, backend="closed-form", fallback="none")
    relaxed = allocate(INFEASIBLE, backend="closed-form", fallback="least-squares")
    assert none.status is Status.INFEASIBLE and not none.ok
    assert relaxed.status is Status.RELAXED
    assert np.allclose(none.tensions, relaxed.tensions)


@pytest.mark.parametrize("backend", ["closed-form", "daqp"])
def test_settings_changed_after_construction_act_on_the_next_solve(backend: str) -> None:
    """An allocator's settings are attributes a caller may change between ticks: the fallback, the rate
    limit and the verification's tolerance each change the next result as a new allocator with them would."""
    allocator = Allocator(backend, fallback="none")
    assert allocator.solve(INFEASIBLE).status is Status.INFEASIBLE
    allocator.fallback = "least-squares"
    assert allocator.solve(INFEASIBLE).status is Status.RELAXED

    allocator = Allocator(backend)
    first = allocator.solve(FEASIBLE)
    allocator.max_rate = 1.0
    moved = allocator.solve(AllocationProblem(W=FEASIBLE.W, w=1.5 * FEASIBLE.w, t_min=FEASIBLE.t_min,
                                              t_max=FEASIBLE.t_max))
    assert np.max(np.abs(moved.tensions - first.tensions)) <= 1.0 * (1.0 + 1e-9)
    assert moved.status is not Status.OPTIMAL    # 1 N per tick cannot reach 1.5 times the wrench

    liar = Allocator(LyingBackend(error=1e-7 * FEASIBLE.t_max.max()))
    assert liar.solve(FEASIBLE).status is Status.OPTIMAL          # within the default 1e-6
    liar.rtol_residual = 1e-9
    assert liar.solve(FEASIBLE).status is Status.INACCURATE


@pytest.mark.parametrize("name, value, words", [
    ("max_rate", -5.0, "max_rate: must be > 0"), ("max_rate", float("nan"), "max_rate: expected a finite number"),
    ("rtol_residual", float("nan"), "rtol_residual: expected a finite number"),
    ("rtol_bound", -1.0, "rtol_bound: must be > 0"), ("rtol_gap", 0.0, "rtol_gap: must be > 0"),
    ("time_limit", 0.0, "time_limit: must be > 0"), ("null_space_info", 1, "null_space_info: expected true or false"),
    ("fallback", "least_squares", "did you mean 'least-squares'")])
def test_a_setting_changed_after_construction_is_checked_as_at_construction(name: str, value: object,
                                                                            words: str) -> None:
    """A refused value names the setting, and the allocator keeps solving with the value it had (a NaN rate
    limit would otherwise switch the limit off silently, a NaN tolerance make every optimum inaccurate)."""
    allocator = Allocator("closed-form", max_rate=50.0)
    before = getattr(allocator, name)
    with pytest.raises(ConfigError, match=words):
        setattr(allocator, name, value)
    assert getattr(allocator, name) == before
    assert allocator.solve(FEASIBLE).status is Status.OPTIMAL


def test_least_squares_pins_cables_with_equal_bounds() -> None:
    W = np.array([[1.0, 1.0, 1.0]])
    best = least_squares_tensions(W, np.array([100.0]), np.array([5.0, 0.0, 0.0]), np.array([5.0, 10.0, 10.0]))
    assert best.ok and np.allclose(best.tensions, [5.0, 10.0, 10.0])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), max_rate=st.floats(1.0, 50.0), steps=st.integers(2, 12),
       backend=st.sampled_from(["closed-form", "interval", "qpsolvers:daqp"]))
def test_rate_limit_holds_on_every_tick(seed: int, max_rate: float, steps: int, backend: str) -> None:
    rng = np.random.default_rng(seed)
    problem = random_problem(seed, ProblemSpec(m=4, r=1, finite_max=True, n_terms=1))
    allocator = Allocator(backend, max_rate=max_rate, fallback="least-squares")
    previous = allocator.solve(problem).tensions
    W0 = problem.W
    for _ in range(steps):
        # A drifting pose and a jumping wrench: feasible or not, no tension may move more than max_rate.
        W0 = W0 + 0.05 * rng.normal(size=W0.shape)
        wrench = W0 @ rng.uniform(20.0, 390.0, size=problem.n) * rng.uniform(0.5, 1.5)
        tick = AllocationProblem(W=W0, w=wrench, t_min=problem.t_min, t_max=problem.t_max,
                                 terms=[QuadraticTerm(problem.terms[0].a, problem.terms[0].b * 0.5, 1.0)])
        result = allocator.solve(tick)
        assert np.all(np.isfinite(result.tensions))
        assert np.max(np.abs(result.tensions - previous)) <= max_rate * (1.0 + 1e-9)
        assert np.all(result.tensions >= tick.t_min - 1e-9) and np.all(result.tensions <= tick.t_max + 1e-9)
        if result.status in (Status.OPTIMAL, Status.FEASIBLE):   # feasible: the interval rule's verified answer
            assert result.wrench_residual <= 1e-6 * max(np.abs(wrench).max(), 1.0) * 10
            assert (result.status is Status.FEASIBLE) == (backend == "interval")
        else:
            assert result.status in (Status.RELAXED, Status.INACCURATE)
        previous = result.tensions


def test_rate_limit_is_the_only_reason_for_relaxation() -> None:
    # The unconstrained optimum moves by far more than max_rate: the allocator must step towards it.
    allocator = Allocator("closed-form", max_rate=5.0)
    first = allocator.solve(FEASIBLE)
    target = AllocationProblem(W=FEASIBLE.W, w=2.0 * FEASIBLE.w, t_min=FEASIBLE.t_min, t_max=4 * FEASIBLE.t_max)
    result = allocator.solve(target)
    assert np.max(np.abs(result.tensions - first.tensions)) <= 5.0 + 1e-9
    assert result.status is Status.RELAXED
    allocator.reset()
    assert allocator.previous_tensions is None
    assert allocator.solve(target).status is Status.OPTIMAL


def test_warm_start_is_passed_and_reset_forgets_it() -> None:
    seen: list = []

    class Recorder(ClosedFormBackend):
        name = "recorder"

        def solve(self, qp: QPData) -> BackendSolution:
            seen.append(None if qp.t_warm is None else qp.t_warm.copy())
            return super().solve(qp)

    allocator = Allocator(Recorder())
    first = allocator.solve(FEASIBLE)
    allocator.solve(FEASIBLE)
    allocator.reset()
    allocator.solve(FEASIBLE)
    assert seen[0] is None and np.array_equal(seen[1], first.tensions) and seen[2] is None


def test_r1_results_carry_the_m_interval_for_any_backend() -> None:
    results = [allocate(FEASIBLE, backend=name) for name in ("closed-form", "qpsolvers:daqp")]
    lo, hi = results[0].info["m_interval"]
    for result in results:
        assert result.status is Status.OPTIMAL
        assert result.info["m_interval"] == pytest.approx((lo, hi), rel=1e-12)
        assert lo <= result.info["m"] <= hi
        assert result.info["m"] == pytest.approx(results[0].info["m"], rel=1e-7)


def test_objective_is_the_problems_j() -> None:
    result = allocate(random_problem(1, ProblemSpec(m=5, r=1, n_terms=2, weighted=True)), backend="closed-form")
    problem = random_problem(1, ProblemSpec(m=5, r=1, n_terms=2, weighted=True))
    assert result.objective == pytest.approx(problem.objective_value(result.tensions), rel=1e-10)


def test_from_config_builds_and_names_bad_keys() -> None:
    allocator = Allocator.from_config({"backend": "interval", "options": {"rule": "center"}, "fallback": "none",
                                       "max_rate": 200.0})
    assert allocator.backend_name == "interval" and allocator.backend.rule == "center"
    assert allocator.max_rate == 200.0 and allocator.fallback == "none"
    cases = [
        ({"backend": "closed-form", "max_rat": 3.0}, "allocator.max_rat"),
        ({"backend": "closed-form", "max_rate": -3.0}, "allocator.max_rate"),
        ({"backend": "closed-form", "max_rate": float("inf")}, "allocator.max_rate"),
        ({"backend": "closed-form", "rtol_bound": "tight"}, "allocator.rtol_bound"),
        ({"backend": "closed-form", "options": 3}, "allocator.options"),
        ({"backend": "closed-form", "fallback": "retry"}, "allocator.fallback"),
        ({"backend": "interval", "options": {"rul": "center"}}, "allocator.options"),
        ({"backend": "interval", "options": {"rule": 3}}, "allocator.options"),
        ({"backend": "gurobi"}, "allocator.backend"),
        ({"backend": 3}, "allocator.backend"),
    ]
    for table, path in cases:
        with pytest.raises(ConfigError, match=path.replace(".", r"\.")):
            Allocator.from_config(table)
    with pytest.raises(ConfigError, match=r"control\.allocator\.max_rat"):
        Allocator.from_config({"max_rat": 1.0}, path="control.allocator")


def test_from_config_missing_package(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a, **k: None if name == "clarabel" else real_find_spec(name, *a, **k))
    with pytest.raises(BackendUnavailable, match="clarabel"):
        Allocator.from_config({"backend": "clarabel"})


def test_margin_lp_known_answers() -> None:
    from taut.allocation.feasibility import feasible_tensions, tension_margin

    W = np.array([[1.0, 1.0]])
    # T1 + T2 = 10 within [0, 10]: the middle (5, 5) keeps 5 N from every bound.
    both = tension_margin(W, [10.0], 0.0, 10.0)
    assert both.margin == pytest.approx(5.0) and np.allclose(both.tensions, [5.0, 5.0])
    # Lower bounds only (T >= t_min + s, the robots' feasibility margin): the same 5 N.
    assert tension_margin(W, [10.0], 0.0, upper="ignore").margin == pytest.approx(5.0)
    # A negative wrench cannot be pulled: the margin is the relaxation needed, -5 N.
    assert tension_margin(W, [-10.0], 0.0).margin == pytest.approx(-5.0)
    assert not feasible_tensions(W, [-10.0], 0.0, np.inf).feasible
    # Antagonistic cables (T1 - T2 = 0) can be tightened without end.
    assert tension_margin(np.array([[1.0, -1.0]]), [0.0], 0.0).margin == np.inf
    # W T = w itself unsolvable (two rows asking T1 = 1 and T1 = 2): no margin at all, not an exception.
    unsolvable = tension_margin(np.array([[1.0, 0.0], [1.0, 0.0]]), [1.0, 2.0], 0.0)
    assert unsolvable.margin == -np.inf and unsolvable.tensions is None
    # Agreement with the closed form: for r = 1 the margin LP's s is the best min-distance along the interval.
    problem = random_problem(5, ProblemSpec(m=3, r=1))
    margin = tension_margin(problem.W, problem.w, problem.t_min, problem.t_max)
    assert margin.margin > 0.0
    assert np.allclose(problem.W @ margin.tensions, problem.w, atol=1e-7 * np.abs(problem.w).max())
    assert np.min(np.minimum(margin.tensions - problem.t_min, problem.t_max - margin.tensions)) == pytest.approx(
        margin.margin, rel=1e-7)


def test_lp_without_verdict_does_not_escape(monkeypatch: pytest.MonkeyPatch) -> None:
    from taut.allocation import feasibility

    def broken(*args, **kwargs):
        raise RuntimeError("feasibility LP ended with status 4: numerical difficulties")

    monkeypatch.setattr(feasibility, "feasible_tensions", broken)
    result = allocate(FEASIBLE, backend=RaisingBackend(), fallback="least-squares")
    assert result.status is Status.FAILED
    assert "segfault imminent" in result.message and "numerical difficulties" in result.message
    assert np.all(np.isfinite(result.tensions)) and result.bound_violation == 0.0


def test_unbounded_problem_fallback_is_finite() -> None:
    # t_min = -inf, t_max = inf: least squares without bounds still returns finite tensions.
    W = np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 1.0]])
    best = least_squares_tensions(W, np.array([3.0, 4.0]), np.full(3, -np.inf), np.full(3, np.inf))
    assert best.ok and np.allclose(W @ best.tensions, [3.0, 4.0], atol=1e-6)


def test_all_finite_is_not_fooled_by_an_overflowing_sum() -> None:
    """The allocator's check on a back-end's tensions: finite entries whose sum overflows are finite."""
    from taut.allocation.problem import all_finite

    assert all_finite(np.array([1e308, 1e308]))
    assert not all_finite(np.array([1.0, np.nan])) and not all_finite(np.array([np.inf, -np.inf]))


def test_a_problem_outside_the_backends_redundancy_is_refused_not_failed() -> None:
    r2 = random_problem(3, ProblemSpec(m=4, r=2))
    for name in ("closed-form", "interval"):
        expected = f"back-end '{name}' solves r (<=|=) 1, this problem has r = 2"
        with pytest.raises(UnsupportedProblemError, match=expected):
            Allocator(name).solve(r2)
    with pytest.raises(UnsupportedProblemError, match="allocation.backend: back-end 'interval' solves r = 1"):
        Allocator("interval").require(0, key="allocation.backend")
    Allocator("closed-form").require(1)  # within its range: no error


def test_infeasible_only_by_the_rate_limit_says_so() -> None:
    W = np.array([[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]])
    allocator = Allocator("qpsolvers:daqp", max_rate=5.0)
    assert allocator.solve(AllocationProblem(W, np.array([10.0, 981.0]), 10.0, 5000.0)).ok
    jump = allocator.solve(AllocationProblem(W, np.array([10.0, 1500.0]), 10.0, 5000.0))
    assert jump.status is Status.RELAXED and jump.detail == "rate limit" and "rate limit" in jump.message
    physical = Allocator("qpsolvers:daqp").solve(AllocationProblem(W, np.array([10.0, 1e6]), 10.0, 5000.0))
    assert physical.status is Status.RELAXED and physical.detail == ""


def test_a_change_of_cable_count_restarts_the_history_and_says_so_once() -> None:
    W = np.array([[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]])
    allocator = Allocator("qpsolvers:daqp", max_rate=5.0)
    allocator.solve(AllocationProblem(W, np.array([10.0, 981.0]), 10.0, 5000.0))
    fewer = AllocationProblem(W[:, :3], np.array([10.0, 981.0]), 10.0, 5000.0)
    first, second = allocator.solve(fewer), allocator.solve(fewer)
    assert first.ok and "previous tensions were for 4 cables, this problem has 3" in first.message
    assert second.ok and "previous tensions" not in second.message


@pytest.mark.parametrize("settings, key", [({"max_rate": True}, "max_rate"), ({"rtol_bound": "1e-6"}, "rtol_bound"),
                                           ({"null_space_info": 1}, "null_space_info"),
                                           ({"fallback": "retry"}, "fallback")])
def test_settings_of_the_wrong_type_are_refused_naming_the_key(settings: dict, key: str) -> None:
    with pytest.raises(ConfigError, match=f"^{key}: "):
        Allocator("closed-form", **settings)
    with pytest.raises(ConfigError, match=f"^allocation.{key}: "):
        Allocator.from_config({"backend": "closed-form", **settings}, path="allocation")


@pytest.mark.parametrize("shape", ["writable", "read-only", "float32", "list"])
def test_tensions_a_back_end_hands_back_in_any_form_are_verified_the_same(shape: str) -> None:
    """Whatever array a back-end returns, the allocator verifies it: a writable float64 vector in place, any
    other form (read-only, float32, a list) the general way, with the compiled kernels and as Python
    alike.  Float32 rounding (relative 6e-8 of the tensions) stays within the default tolerances
    (1e-6), so every form is OPTIMAL with the exact answer's wrench residual, and a read-only answer is
    left unwritten."""
    reference = allocate(FEASIBLE, backend="closed-form")
    result = Allocator(HandingBackend(shape)).solve(FEASIBLE)
    assert result.status is Status.OPTIMAL, result.message
    scale = float(np.max(np.abs(reference.tensions)))
    assert np.max(np.abs(result.tensions - reference.tensions)) <= 1e-7 * scale
    assert np.max(np.abs(FEASIBLE.W @ result.tensions - FEASIBLE.w)) <= 1e-6 * np.max(np.abs(FEASIBLE.W)) * scale
