"""The bench's parts on small hand-made inputs: raw adapters, fast path, closed loop, result files, set building."""

from __future__ import annotations

import sys

import jsonschema
import numpy as np
import pytest

from taut import available_backends
from taut.allocation import Allocator
from taut.allocation.problem import AllocationProblem, QuadraticTerm
from taut.allocation.registry import capabilities
from taut.errors import MissingDependencyError
from taut_bench import fastpath, raw
from taut_bench.closedloop import measure as closed_loop
from taut_bench.contenders import make_contender, objectives_of
from taut_bench.engine import build_sets
from taut_bench.problems import ProblemSet, bench_problem, for_objective, set_for_objective
from taut_bench.raw import raw_solvers_for
from taut_bench.reference import ReferenceSolver
from taut_bench.results import schema
from taut_bench.runner import run_set
from taut_bench.suite import ClosedLoop, load_suite
from taut_bench.summary import rounded, run_to_json

QUICK = load_suite("quick")

# osqp >= 1.0 announces a future change of a default the bench does not rely on
pytestmark = pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")


def _section(name: str) -> dict:
    """The schema of one top-level section, with the shared definitions (to validate a section alone)."""
    full = schema()
    return {**full["properties"][name], "$defs": full["$defs"]}


def _sequence(count: int = 6) -> ProblemSet:
    """r = 1 ticks: three cables hold a 2-D wrench that turns slowly (W of rank 2, bounds 10..500 N)."""
    W = np.array([[1.0, -1.0, 0.2], [0.6, 0.7, 1.0]])
    items = []
    for k in range(count):
        angle = 0.05 * k
        w = np.array([20.0 * np.sin(angle), 300.0 + 10.0 * np.cos(angle)])
        items.append(bench_problem(AllocationProblem(W=W, w=w, t_min=10.0, t_max=500.0), "trajectory", k))
    return ProblemSet("hand-made", "turning wrench", tuple(items), seed=0, sequence_groups=("trajectory",))


@pytest.mark.parametrize("backend", available_backends())
def test_every_backend_here_is_timed_beside_a_raw_call(backend):
    assert raw_solvers_for(backend), backend


def test_a_raw_call_takes_the_solver_and_settings_of_its_backends_variant():
    from taut.allocation.backends import cvxpy_backend, osqp_backend, qpsolvers_backend

    assert [solver.name for solver in raw_solvers_for("qpsolvers:daqp")] == ["daqp", "qpsolvers.solve_qp:daqp"]
    (through_qpsolvers,) = raw_solvers_for("qpsolvers:osqp")
    assert through_qpsolvers.name == "qpsolvers.solve_qp:osqp"
    assert through_qpsolvers.options == qpsolvers_backend.DEFAULT_OPTIONS["osqp"]
    (resolve,) = raw_solvers_for("cvxpy:OSQP")
    assert resolve.name == "cvxpy-resolve:OSQP" and resolve.options == cvxpy_backend.DEFAULT_OPTIONS["OSQP"]
    assert [solver.name for solver in raw_solvers_for("cvxpy")] == [f"cvxpy-resolve:{cvxpy_backend.DEFAULT_SOLVER}"]
    (workspace,) = raw_solvers_for("osqp")
    assert workspace.options == osqp_backend.DEFAULT_SETTINGS


def _hand_problem(cables: int) -> AllocationProblem:
    """3 wrench rows, weights, reference tensions and a term: H and f are not the identity and zero."""
    rng = np.random.default_rng(5)
    W = rng.normal(size=(3, cables))
    return AllocationProblem(W=W, w=W @ rng.uniform(20.0, 80.0, size=cables), t_min=5.0, t_max=200.0,
                             weights=rng.uniform(0.5, 2.0, size=cables), t_ref=np.full(cables, 30.0),
                             terms=(QuadraticTerm(rng.normal(size=cables), 10.0, 0.5),))


@pytest.mark.parametrize("backend, objective", [(backend, objective) for backend in QUICK.backends
                                                for objective in objectives_of(backend, QUICK.objectives)])
def test_the_raw_calls_solve_the_same_problem_as_their_backend(backend, objective):
    found = capabilities(backend)
    problem = for_objective(_hand_problem(4 if found.supports_redundancy(1) else 5), objective, QUICK.p)
    result = Allocator(backend, fallback="none").solve(problem)
    assert str(result.status) == ("optimal" if found.optimizer else "feasible"), result.message
    solvers = raw_solvers_for(backend)
    assert solvers
    for solver in solvers:
        tensions = solver.solve(problem.qp())
        assert tensions is not None, solver.name
        if not found.optimizer:
            continue   # the method picks its own point; the raw solver (the yardstick) the 2-norm optimum
        # the same optimum: the same tensions where it is unique (2-norm, p-norm), the same value for the LPs
        if objective in ("1-norm", "inf-norm", "max-margin"):
            assert problem.objective_value(tensions) == pytest.approx(result.objective, rel=1e-7), solver.name
        else:
            scale = max(1.0, float(np.max(np.abs(result.tensions))))
            assert np.max(np.abs(tensions - result.tensions)) / scale <= 1e-6, solver.name


def test_a_method_and_an_lp_objective_are_scored_for_what_they_are(tmp_path):
    """A classic method is scored on feasibility (no success rate), an LP on its own objective's optimum; both
    runs carry the continuity figures and validate against the schema."""
    problem_set = _sequence(8)
    reference = ReferenceSolver()
    lp_set = set_for_objective(problem_set, "max-margin")
    for backend, objective, chosen in (("closed-form:pott", "2-norm", problem_set), ("linprog", "max-margin", lp_set)):
        references = {item.index: reference(item.problem, item.lp_feasible) for item in chosen.problems}
        contender, _ = make_contender(backend)
        run = run_to_json(run_set(chosen, contender, raw_solvers_for(backend), references, 2, "warm"))
        jsonschema.validate(run, {**schema()["properties"]["runs"]["items"], "$defs": schema()["$defs"]})
        summary = run["summary"]
        assert run["objective"] == objective and summary["feasibility_rate"] == 1.0
        if backend == "linprog":   # the largest margin, checked against the reference LPs (simplex, IPM, Clarabel)
            assert summary["success_rate"] == 1.0 and set(run["problems"]["status"]) == {"optimal"}
        else:
            assert summary["success_rate"] is None and set(run["problems"]["outcome"]) == {"feasible"}
        # recomputed from the answers (results.json keeps 5 significant digits)
        tensions = np.array([contender.solve(item.problem).tensions for item in chosen.problems])
        steps = np.diff(tensions, axis=0)
        assert summary["max_step"]["trajectory"] == pytest.approx(np.max(np.abs(steps)), rel=1e-4)
        assert summary["total_variation_per_tick"]["trajectory"] == pytest.approx(
            np.sum(np.abs(steps)) / len(steps), rel=1e-4)


def test_the_fast_path_follows_capabilities_and_records_a_crashing_raw_call(monkeypatch):
    problem_set = _sequence()
    reference = ReferenceSolver()
    references = {item.index: reference(item.problem, item.lp_feasible) for item in problem_set.problems}

    def crash(self, qp):
        raise RuntimeError("daqp went away")

    monkeypatch.setattr(raw.DaqpRaw, "_solve_qp", crash)
    out = rounded(fastpath.measure(problem_set, ["interval", "closed-form", "osqp"], references, repeats=2))
    jsonschema.validate(out, _section("fast_path"))   # no NaN, no schema failure after the run
    # closed-form is exact (beside the raw daqp call), osqp persistent (beside its own workspace); the
    # interval rule is neither and is not a fast-path candidate
    assert [entry["backend"] for entry in out["exact"]] == ["closed-form"]
    assert [entry["backend"] for entry in out["persistent"]] == ["osqp"]
    exact, persistent = out["exact"][0], out["persistent"][0]
    assert exact["raw"] == "daqp" and persistent["raw"] == "osqp"
    assert exact["ratio"] is None and exact["raw_median_us"] is None
    assert exact["raw_failures"] == len(problem_set.problems) and exact["raw_error"] == "RuntimeError: daqp went away"
    assert persistent["raw_failures"] == 0 and persistent["ratio"] is not None
    # taut's answers are still scored by the bench against the exact references
    assert exact["optimal"] == persistent["optimal"] == len(problem_set.problems)
    assert out["fastest_exact"] == "closed-form" and out["lean"]["settings"] == {"null_space_info": False}
    budgets = {profile["backend"]: profile for profile in out["profiles"]}
    assert set(budgets) == {"closed-form", "osqp"}
    assert budgets["closed-form"]["median_us"]["the solver called directly (raw call)"] is None
    assert budgets["osqp"]["median_us"]["the solver called directly (raw call)"] is not None


def test_the_closed_loop_runs_the_suites_backends_that_were_chosen_and_says_why_not_the_others():
    settings = ClosedLoop(scenario="crane-reduced", duration=0.05, backends=["closed-form", "osqp", "cvxpy"])
    out = rounded(closed_loop(settings, ["closed-form", "daqp"], {"cvxpy": "not available on this machine"}))
    jsonschema.validate(out, _section("closed_loop"))
    assert [run["backend"] for run in out["runs"]] == ["closed-form"]
    assert out["left_out"] == {"osqp": "not among the back-ends of this run", "cvxpy": "not available on this machine"}
    run = out["runs"][0]
    assert run["completed"] and run["ticks"] == 50
    assert 0.0 <= run["fraction_feasible"] <= 1.0 and set(run["tracking_rms"]) >= {"y_c", "z_c"}


def test_a_set_that_needs_a_missing_package_is_left_out_with_its_reason(monkeypatch):
    from taut_bench import engine

    real = engine.build_set

    def build(name, sizes, seed):
        if name == "static-grid":
            raise MissingDependencyError('the grid needs a package: pip install "taut[something]"')
        return real(name, sizes, seed)

    monkeypatch.setattr(engine, "build_set", build)
    built, unavailable = build_sets(["random-dense", "static-grid"], QUICK)
    assert list(built) == ["random-dense"] and built["random-dense"].problems
    reason = 'MissingDependencyError: the grid needs a package: pip install "taut[something]"'
    assert unavailable == {"static-grid": reason}


def test_without_quadprog_the_reference_comes_from_daqp_and_the_closed_form_and_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "quadprog", None)   # import quadprog now fails, as without the extra
    reference_solver = ReferenceSolver()
    assert reference_solver.sources == ["daqp", "closed-form"]
    assert 'pip install "taut[quadprog]"' in reference_solver.left_out["quadprog"]
    # W = [1 1], w = 10: min 1/2 |T|^2 at T = (5, 5), J* = 25 (r = 1: the closed form also answers)
    problem = AllocationProblem(W=np.array([[1.0, 1.0]]), w=np.array([10.0]), t_min=0.0, t_max=100.0)
    reference = reference_solver(problem, lp_feasible=True)
    assert reference.objective == pytest.approx(25.0, rel=1e-12) and reference.source in ("daqp", "closed-form")
