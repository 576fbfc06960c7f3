"""The bench's metric code on problems whose answers are known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from taut.allocation.problem import AllocationProblem
from taut.allocation.result import AllocationResult, Status
from taut.bench.metrics import (
    Tolerances,
    largest_step,
    outcome_counts,
    primal_residuals,
    score,
    shifted_geometric_mean,
)
from taut.bench.problems import ProblemSet, bench_problem, lp_feasible
from taut.bench.reference import ReferenceSolver
from taut.bench.runner import run_set

# Two cables pulling a unit load along one axis: W = [1 1], w = 10.
# min 1/2 ||T||^2 -> T = (5, 5), J* = 25; with t_max = 4 no T exists (at most 8 N).
KNOWN = AllocationProblem(W=np.array([[1.0, 1.0]]), w=np.array([10.0]), t_min=0.0, t_max=100.0)
INFEASIBLE = AllocationProblem(W=np.array([[1.0, 1.0]]), w=np.array([10.0]), t_min=0.0, t_max=4.0)


def test_lp_verdicts_of_hand_made_problems():
    assert lp_feasible(KNOWN.W, KNOWN.w, KNOWN.t_min, KNOWN.t_max)
    assert not lp_feasible(INFEASIBLE.W, INFEASIBLE.w, INFEASIBLE.t_min, INFEASIBLE.t_max)


def test_reference_finds_the_known_optimum():
    reference = ReferenceSolver()(KNOWN, lp_feasible=True)
    assert reference.objective == pytest.approx(25.0, rel=1e-12)
    np.testing.assert_allclose(reference.tensions, [5.0, 5.0], rtol=1e-12)
    assert reference.spread < 1e-12


def test_score_of_the_optimum_a_feasible_suboptimal_point_and_a_wrong_one():
    assert score(KNOWN, True, "optimal", np.array([5.0, 5.0]), 25.0).outcome == "optimal"
    feasible_not_optimal = score(KNOWN, True, "optimal", np.array([2.0, 8.0]), 25.0)
    assert feasible_not_optimal.outcome == "suboptimal"
    assert feasible_not_optimal.gap == pytest.approx((34.0 - 25.0) / 25.0)
    wrong = score(KNOWN, True, "optimal", np.array([5.0, 4.0]), 25.0)   # W T = 9, not 10
    assert wrong.outcome == "false-solved"
    assert wrong.residual == pytest.approx(1.0 / 10.0)


def test_claiming_optimal_on_an_infeasible_problem_is_false_solved():
    assert score(INFEASIBLE, False, "optimal", np.array([4.0, 4.0]), None).outcome == "false-solved"
    assert score(INFEASIBLE, False, "infeasible", np.array([4.0, 4.0]), None).outcome == "infeasible"
    assert score(INFEASIBLE, False, "failed", np.array([4.0, 4.0]), None).outcome == "failed"
    assert score(KNOWN, True, "infeasible", np.array([4.0, 4.0]), 25.0).outcome == "missed"
    assert score(KNOWN, True, "inaccurate", np.array([5.0, 4.0]), 25.0).outcome == "flagged"


def test_bound_violation_is_relative_to_the_tension_size():
    residual, violation = primal_residuals(INFEASIBLE, np.array([5.0, 5.0]))
    assert residual == 0.0
    assert violation == pytest.approx(1.0 / 5.0)


class LyingStub:
    """Claims 'optimal' for everything and returns T = (5, 5) - right for KNOWN only."""

    name = "liar"

    def solve(self, problem: AllocationProblem) -> AllocationResult:
        tensions = np.full(problem.n, 5.0)
        return AllocationResult(tensions=tensions, status=Status.OPTIMAL, wrench_residual=0.0,
                                bound_violation=0.0, margin=0.0, objective=problem.objective(tensions),
                                solve_time=0.0, backend=self.name)

    def reset(self) -> None:
        pass


def test_a_stub_that_lies_about_success_is_counted_as_false_solved():
    lying_on = AllocationProblem(W=np.array([[1.0, 1.0]]), w=np.array([12.0]), t_min=0.0, t_max=100.0)
    items = (bench_problem(KNOWN, "g", 0), bench_problem(INFEASIBLE, "g", 1), bench_problem(lying_on, "g", 2))
    problem_set = ProblemSet("hand-made", "known answers", items, seed=0)
    reference = ReferenceSolver()
    references = {item.index: reference(item.problem, item.lp_feasible) for item in items}
    run = run_set(problem_set, LyingStub(), [], references, repeats=2, mode="cold")
    assert run.outcome == ["optimal", "false-solved", "false-solved"]
    counts = outcome_counts(run.outcome)
    assert counts["optimal"] == 1 and counts["false-solved"] == 2
    assert all(t > 0.0 for t in run.time_us)


def test_shifted_geometric_mean_on_known_numbers():
    # (10 + 10)(40 + 10) = 1000 -> sqrt = 31.62..., minus the shift 10
    assert shifted_geometric_mean([10.0, 40.0]) == pytest.approx(np.sqrt(1000.0) - 10.0)
    assert shifted_geometric_mean([5.0, 5.0, 5.0]) == pytest.approx(5.0)
    assert shifted_geometric_mean([0.0, 90.0], shift=10.0) == pytest.approx(np.sqrt(10.0 * 100.0) - 10.0)
    with pytest.raises(ValueError):
        shifted_geometric_mean([])


def test_largest_step_of_a_sequence():
    sequence = np.array([[1.0, 2.0], [1.5, 2.0], [1.5, -1.0]])
    assert largest_step(sequence) == pytest.approx(3.0)
    assert largest_step(sequence[:1]) == 0.0


def test_tolerances_decide_between_optimal_and_suboptimal():
    close = np.array([5.0 + 1e-4, 5.0 - 1e-4])   # J - J* = 1e-8
    assert score(KNOWN, True, "optimal", close, 25.0, Tolerances(gap=1e-6)).outcome == "optimal"
    assert score(KNOWN, True, "optimal", close, 25.0, Tolerances(gap=1e-12)).outcome == "suboptimal"
