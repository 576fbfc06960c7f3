"""The bench's metric code on problems whose answers are known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from taut.allocation.problem import AllocationProblem
from taut.allocation.registry import Capabilities
from taut.allocation.result import AllocationResult, Status
from taut_bench.metrics import (
    Tolerances,
    largest_step,
    outcome_counts,
    primal_residuals,
    score,
    shifted_geometric_mean,
)
from taut_bench.problems import ProblemSet, bench_problem
from taut_bench.reference import Reference, ReferenceSolver
from taut_bench.runner import Run, run_group, run_set
from taut_bench.summary import summarize_run

# Two cables pulling a unit load along one axis: W = [1 1], w = 10.
# min 1/2 ||T||^2 -> T = (5, 5), J* = 25; with t_max = 4 no T exists (at most 8 N).
KNOWN = AllocationProblem(W=np.array([[1.0, 1.0]]), w=np.array([10.0]), t_min=0.0, t_max=100.0)
INFEASIBLE = AllocationProblem(W=np.array([[1.0, 1.0]]), w=np.array([10.0]), t_min=0.0, t_max=4.0)


def test_lp_verdicts_of_hand_made_problems():
    assert bench_problem(KNOWN, "hand-made", 0).lp_feasible
    assert not bench_problem(INFEASIBLE, "hand-made", 1).lp_feasible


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
    capabilities = Capabilities()

    def solve(self, problem: AllocationProblem) -> AllocationResult:
        tensions = np.full(problem.n, 5.0)
        return AllocationResult(tensions=tensions, status=Status.OPTIMAL, wrench_residual=0.0,
                                bound_violation=0.0, margin=0.0, objective=problem.objective_value(tensions),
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


def test_an_answer_a_hair_below_the_reference_is_optimal_and_far_above_it_suboptimal():
    # T = (5 - d, 5 - d): W T = 10 - 2d is within the residual tolerance (2d / 10 = 8e-7 <= 1e-6), and
    # J = (5 - d)^2 lies 10 d / 25 = 1.6e-6 relative *below* J* = 25: not worse than the optimum.
    below = score(KNOWN, True, "optimal", np.full(2, 5.0 - 4e-6), 25.0)
    assert below.residual == pytest.approx(8e-7)
    assert below.gap == pytest.approx(-1.6e-6, rel=1e-3)
    assert below.outcome == "optimal"
    # the same distance above J* is suboptimal: T = (5 + d, 5 - d) keeps W T = w, J - J* = d^2
    above = score(KNOWN, True, "optimal", np.array([5.0 + 0.02, 5.0 - 0.02]), 25.0)
    assert above.gap == pytest.approx(0.02 ** 2 / 25.0) and above.outcome == "suboptimal"


def test_a_claimed_optimum_without_a_reference_optimum_is_unverified_not_a_success():
    verdict = score(KNOWN, True, "optimal", np.array([5.0, 5.0]), None)
    assert verdict.outcome == "unverified" and verdict.gap is None
    # it still has to be feasible: without a reference a wrong answer remains false-solved
    assert score(KNOWN, True, "optimal", np.array([5.0, 4.0]), None).outcome == "false-solved"
    items = (bench_problem(KNOWN, "g", 0),)
    no_reference = {0: Reference(None, None, "none", float("nan"))}
    run = run_set(ProblemSet("hand-made", "no reference", items, seed=0), LyingStub(), [], no_reference,
                  repeats=1, mode="cold")
    summary = summarize_run(run)
    assert run.outcome == ["unverified"]
    assert summary["success_rate"] == 0.0 and summary["agreement_rate"] == 1.0


class _Crashing:
    """A raw solver that raises on every call."""

    name = "crashing"

    def solve(self, qp):
        raise RuntimeError("solver exploded")

    def reset(self) -> None:
        pass


def test_a_raw_call_that_raises_is_recorded_with_its_reason_and_leaves_no_nan():
    items = tuple(bench_problem(KNOWN, "g", k) for k in range(3))
    reference = ReferenceSolver()
    references = {item.index: reference(item.problem, item.lp_feasible) for item in items}
    run = run_set(ProblemSet("hand-made", "known answers", items, seed=0), LyingStub(), [_Crashing()], references,
                  repeats=2, mode="cold")
    assert run.outcome == ["optimal"] * 3   # taut's side is scored as usual
    assert run.raw_time_us["crashing"] == [None, None, None]
    summary = summarize_run(run)["raw"]["crashing"]
    assert summary["failures"] == 3 and summary["error"] == "RuntimeError: solver exploded"
    assert summary["ratio"] is None


def test_groups_outside_the_contenders_capabilities_are_skipped_whatever_its_name():
    class Narrow(LyingStub):
        name = "daqp"   # a name that solves any r: the capabilities decide, not the name
        capabilities = Capabilities(max_redundancy=0)

    square = AllocationProblem(W=np.array([[1.0, 0.0], [0.0, 1.0]]), w=np.array([5.0, 5.0]), t_min=0.0, t_max=100.0)
    items = (bench_problem(KNOWN, "r1", 0), bench_problem(square, "r0", 1))
    reference = ReferenceSolver()
    references = {item.index: reference(item.problem, item.lp_feasible) for item in items}
    run = run_set(ProblemSet("hand-made", "two redundancies", items, seed=0), Narrow(), [], references,
                  repeats=1, mode="cold")
    assert run.skipped_groups == ["r1"] and run.group == ["r0"]


class _Recorder:
    """A contender or raw solver that logs its calls in a shared list (returns the stub's answer)."""

    def __init__(self, name: str, calls: list[str]) -> None:
        self.name, self.calls, self.stub = name, calls, LyingStub()

    def solve(self, problem_or_qp):
        self.calls.append(self.name)
        if self.name == "taut":
            return self.stub.solve(problem_or_qp)
        return None

    def reset(self) -> None:
        self.calls.append(f"reset-{self.name}")


def test_taut_and_raw_calls_are_interleaved_with_the_order_flipping_per_tick_and_pass():
    calls: list[str] = []
    items = [bench_problem(KNOWN, "g", k) for k in range(3)]
    timing = run_group(items, _Recorder("taut", calls), [_Recorder("raw", calls)], warm=True, repeats=2)
    results, taut_us, raw_us, answers = timing.results, timing.taut_us, timing.raw_us, timing.raw_answers
    solves = [call for call in calls if not call.startswith("reset")]
    pairs = [tuple(solves[k:k + 2]) for k in range(0, len(solves), 2)]
    first, second = ("taut", "raw"), ("raw", "taut")
    assert pairs == [first, second, first, second, first, second]   # pass 0: t r | r t | t r; pass 1 flipped
    assert calls.count("reset-taut") == 2 and calls.count("reset-raw") == 2   # warm: a reset per pass only
    assert taut_us.shape == (2, 3) and raw_us.shape == (2, 1, 3) and len(results) == 3
    assert answers == [[None, None, None]]
    assert timing.raw_failures == [0] and timing.raw_errors == [None]


def test_summary_rates_and_the_raw_ratio_on_known_columns():
    run = Run("hand-made", "liar", "cold", ["raw"])
    # four problems: two feasible (one optimal, one suboptimal), one infeasible said so, one false "solved"
    run.index, run.group = [0, 1, 2, 3], ["g"] * 4
    run.lp_feasible = [True, True, False, False]
    run.status = ["optimal", "optimal", "infeasible", "optimal"]
    run.outcome = ["optimal", "suboptimal", "infeasible", "false-solved"]
    run.time_us = [10.0, 20.0, 30.0, 1000.0]
    run.raw_time_us["raw"] = [5.0, 5.0, None, 2.0]   # no raw time on problem 2: left out of the ratio
    run.raw_difference["raw"] = [0.0, 1e-9, None, None]
    run.residual, run.bound_violation = [0.0] * 4, [0.0] * 4
    run.gap, run.step = [0.0, 0.5, None, None], [None] * 4
    summary = summarize_run(run)
    assert summary["success_rate"] == pytest.approx(1 / 2)
    assert summary["agreement_rate"] == pytest.approx(3 / 4)
    assert summary["false_solved"] == 1
    assert summary["gap_max"] == pytest.approx(0.5)
    # median taut time over problems 0, 1, 3 (20 us) / median raw (5 us), not a median of per-problem ratios
    assert summary["raw"]["raw"]["ratio"] == pytest.approx(20.0 / 5.0)
    assert summary["time_us"]["p99"] == pytest.approx(30.0 + 0.97 * 970.0)   # linear between the two largest
    assert summary["time_us"]["sgm"] == pytest.approx(np.exp(np.mean(np.log(np.array(run.time_us) + 10.0))) - 10.0)
