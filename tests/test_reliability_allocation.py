"""What the allocation layer guarantees under hostile input, hard problems, time limits and threads.

Reproducers are committed in ``tests/data/reliability/`` (W, w and the bounds of
each case; the paper's printed geometry at its pulley crossings, and a crane
tick whose margin is made marginal).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from conftest import proves_infeasibility
from taut import AllocationProblem, Allocator, QuadraticTerm, Status, allocate, available_backends
from taut.allocation.backends.base import BackendSolution
from taut.allocation.feasibility import feasible_tensions
from taut.allocation.registry import capabilities
from taut.errors import BackendOptionError, ConfigError, ProblemError, ProblemTypeError, SolverError, TautError

DATA = Path(__file__).parent / "data" / "reliability"
W0 = np.array([[1.0, -1.0, 0.6, -0.6], [0.8, 0.8, 0.8, 0.8]])   # the README's example
w0 = np.array([10.0, 981.0])


def _case(name: str) -> AllocationProblem:
    data = np.load(DATA / f"{name}.npz")
    return AllocationProblem(data["W"], data["w"], float(data["t_min"]), float(data["t_max"]))


def _solvable(name: str, problem: AllocationProblem) -> bool:
    return capabilities(name).takes(problem)


# --- verification cannot be passed by huge tensions ------------------------------------------------------

def test_a_near_singular_pose_is_not_answered_optimal_by_huge_tensions() -> None:
    """Paper geometry, full 6x6 W at t = 2.857907983936 s (sigma ratio 2.8e-10), w = -D at rest, T >= 50 N.

    Before: closed-form said 'optimal' with tensions up to 4.7e11 N and a residual of 4.45e4 N (nine
    times the wrench), because the residual tolerance grew with ||W|| ||T||; the LP says infeasible.
    """
    problem = _case("crossing_full")
    assert not feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max).feasible
    for name in available_backends():
        if not _solvable(name, problem):
            continue
        result = Allocator(name, fallback="none").solve(problem)
        assert result.status is Status.INFEASIBLE, (name, result.status, result.message)
        assert np.abs(result.tensions).max() < 1e6, name


def test_the_tolerances_come_from_the_problem_not_the_answer() -> None:
    from taut.allocation.verify import ProblemScale, check_tensions

    W = np.array([[1.0, -1.0]])
    scale = ProblemScale.of(W, np.array([10.0]), np.array([0.0, 0.0]), np.array([np.inf, np.inf]))
    assert scale.tension == pytest.approx(5.0)          # |w| / ||W_1||_1: no exact solution is smaller
    honest = check_tensions(W, np.array([10.0]), np.zeros(2), np.full(2, np.inf), np.array([10.0, 0.0]), scale)
    # 1e12 N in both cables with a residual of 1 N: the ||W|| ||T|| scale would allow 2e6 N.
    huge = check_tensions(W, np.array([10.0]), np.zeros(2), np.full(2, np.inf), np.array([1e12, 1e12 - 9.0]),
                          scale)
    assert honest.passed and not huge.passed
    assert huge.residual == pytest.approx(1.0, abs=2e-4) and huge.residual_tol == pytest.approx(1e-5)


# --- a model error is no proof of infeasibility ------------------------------------------------------------

def test_a_wrench_beyond_highs_infinity_is_not_called_infeasible() -> None:
    """1e19 w0: feasible (T = 1e19 T0); unscaled, HiGHS stopped with 'Model error' and every back-end
    reported 'infeasible (confirmed by LP ...)'."""
    problem = AllocationProblem(W0, 1e19 * w0, 0.0, np.inf)
    verdict = feasible_tensions(problem.W, problem.w, problem.t_min, problem.t_max)
    assert verdict.feasible and np.allclose(W0 @ verdict.tensions, 1e19 * w0, rtol=1e-9)
    for name in ("daqp", "qpsolvers:daqp", "osqp", "clarabel", "qpsolvers:quadprog"):
        result = allocate(problem, backend=name, fallback="none")
        assert result.status is not Status.INFEASIBLE, (name, result.message)
        assert "Model error" not in result.message


def test_an_lp_that_gives_no_verdict_is_reported_as_such(monkeypatch: pytest.MonkeyPatch) -> None:
    from types import SimpleNamespace

    import taut.allocation.feasibility as feasibility

    # feasibility imports linprog when it runs an LP, so scipy's own name is the one to replace
    monkeypatch.setattr("scipy.optimize.linprog", lambda *a, **k: SimpleNamespace(
        status=2, message="The problem is infeasible. (HiGHS Status 2: Model error)", x=None))
    with pytest.raises(SolverError, match="no verdict"):
        feasibility.feasible_tensions(W0, w0, 0.0, np.inf)
    result = Allocator(_Silent(), fallback="none").solve(AllocationProblem(W0, w0, 0.0, np.inf))
    assert result.status is Status.FAILED and "no verdict" in result.message


class _Silent:
    """A back-end that returns nothing (forces the LP)."""

    name = "silent"

    def solve(self, qp):
        return BackendSolution(None, Status.FAILED, "nothing")

    def reset(self) -> None:
        pass


# --- no hang: iteration caps and a time budget ------------------------------------------------------------

def test_the_highs_hang_at_the_pulley_crossing_ends_within_the_budget() -> None:
    """Paper geometry, reduced 5x6 W at t = 2.857908183936 s, static wrench, unbounded tensions: HiGHS's
    QP iteration limit (2^31 - 1 by default) let it run for minutes."""
    problem = _case("crossing_reduced")
    for name in [n for n in available_backends() if "highs" in n.lower()] + ["daqp", "osqp", "clarabel"]:
        allocator = Allocator(name, fallback="none", time_limit=0.5)
        start = time.perf_counter()
        result = allocator.solve(problem)
        elapsed = time.perf_counter() - start
        assert elapsed < 5.0, (name, elapsed)      # a hang guard, not a speed figure: minutes before
        assert np.all(np.isfinite(result.tensions))


#: Back-end families that do a fixed amount of work per call (closed forms and rules: no iterations to cap).
FIXED_WORK = ("interval", "closed-form", "puncture", "barycentric")


@pytest.mark.parametrize("name", [name for name in available_backends() if name.partition(":")[0] not in FIXED_WORK])
def test_every_backend_gets_an_iteration_cap_and_the_time_budget(name: str) -> None:
    """Every solver's work is bounded through its own options (the closed forms and rules do a fixed amount)."""
    from taut.allocation.backends import cvxpy_backend, qpsolvers_backend

    backend = Allocator(name, time_limit=0.25).backend
    family, _, variant = name.partition(":")
    if family == "qpsolvers":
        limits = qpsolvers_backend.LIMITS[variant]          # a KeyError here: a solver without limits
        options = backend.options
    elif family == "cvxpy":
        limits = cvxpy_backend.LIMITS[backend.solver]
        options = backend.options
    elif family in ("osqp", "clarabel", "linprog"):
        module = {"osqp": "osqp_backend", "clarabel": "clarabel_backend", "linprog": "linprog_backend"}[family]
        limits = __import__(f"taut.allocation.backends.{module}", fromlist=["LIMITS"]).LIMITS
        options = backend.options if family == "linprog" else backend.settings
    else:
        from taut.allocation.backends.daqp_backend import LIMITS as limits
        options = backend.options
    if limits.time_option is not None:
        assert options[limits.time_option] == 0.25
    if limits.iteration_option is not None:
        assert options[limits.iteration_option] == limits.iteration_cap
    assert limits.time_option is not None or limits.iteration_option is not None or variant == "quadprog"


class _Slow:
    """A back-end that answers correctly, late."""

    name = "slow"

    def __init__(self, delay: float) -> None:
        self.delay = delay

    def solve(self, qp):
        time.sleep(self.delay)
        return BackendSolution(np.linalg.lstsq(qp.W, qp.w, rcond=None)[0] + 0.0, Status.OPTIMAL, "late")

    def reset(self) -> None:
        pass


def test_a_call_over_the_time_budget_is_failed_with_the_reason() -> None:
    problem = AllocationProblem(np.eye(2), np.array([3.0, 4.0]), 0.0, np.inf)
    late = Allocator(_Slow(0.2), time_limit=0.05).solve(problem)
    assert late.status is Status.FAILED and late.detail == "time limit"
    assert "over the time budget" in late.message and late.solve_time >= 0.2
    assert np.allclose(late.tensions, [3.0, 4.0])   # finite, within bounds: still the best to hand
    on_time = Allocator(_Slow(0.0), time_limit=0.05).solve(problem)
    assert on_time.status is Status.OPTIMAL and on_time.detail == ""
    with pytest.raises(ConfigError, match="time_limit"):
        Allocator("daqp", time_limit=0.0)


# --- threads ------------------------------------------------------------------------------------------------

THREADS_SCRIPT = textwrap.dedent("""
    import sys, threading
    import numpy as np
    from taut import Allocator, AllocationProblem

    name = sys.argv[1]
    d = np.load(sys.argv[2])
    problems = [AllocationProblem(d["W"][k], d["w"][k], 50.0, np.inf) for k in range(len(d["W"]))]
    reference = [Allocator(name, fallback="none").solve(p) for p in problems]
    shared = Allocator(name, fallback="none")
    bad, errors = [], []

    def work(offset):
        try:
            for repeat in range(6):
                for k in range(len(problems)):
                    j = (k + offset) % len(problems)
                    result = shared.solve(problems[j])
                    want = reference[j]
                    if str(result.status) != str(want.status):
                        bad.append((j, str(result.status), str(want.status)))
                    elif str(want.status) == "optimal" and abs(result.objective - want.objective) > 1e-6 * abs(
                            want.objective):
                        bad.append((j, result.objective, want.objective))
        except Exception as error:  # noqa: BLE001 - reported to the parent
            errors.append(repr(error))

    threads = [threading.Thread(target=work, args=(7 * i,)) for i in range(4)]
    [t.start() for t in threads]
    [t.join() for t in threads]
    print(len(bad), len(errors), bad[:3], errors[:3])
    sys.exit(0 if not bad and not errors else 3)
""")


@pytest.mark.slow
@pytest.mark.parametrize("name", ["osqp", "clarabel", "cvxpy:OSQP", "daqp"])
def test_threads_sharing_one_allocator_get_correct_answers(name: str, tmp_path: Path) -> None:
    """Before: with osqp the process segfaulted or aborted ('double free'), cvxpy:OSQP segfaulted and gave
    36 'optimal' answers up to 51 % worse, clarabel 6.  In a subprocess, so a crash fails this test."""
    if name not in available_backends():
        pytest.skip(f"{name} is not installed")
    script = tmp_path / "threads.py"
    script.write_text(THREADS_SCRIPT)
    done = subprocess.run([sys.executable, str(script), name, str(Path(__file__).parent / "data" /
                                                                  "crane_reduced_ticks.npz")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, (done.returncode, done.stdout, done.stderr[-2000:])


# --- no silent coercion -------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, expected", [
    ({"W": W0 + 0j}, "W must hold real numbers, got complex numbers"),
    ({"w": w0 + 1j}, "w must hold real numbers, got complex numbers"),
    ({"w": ["10", "981"]}, "w must hold real numbers, got text"),
    ({"t_min": "5"}, "t_min must be numbers, got text '5'"),
    ({"t_max": 5000 + 0j}, "t_max must hold real numbers, got complex numbers"),
    ({"weights": np.ones(4) + 1j}, "weights must hold real numbers"),
    ({"t_ref": np.array([1, 2, 3, 4], dtype=object)}, "t_ref must hold real numbers, got objects"),
    ({"W": np.ma.masked_array(W0, mask=W0 < 0)}, "W is a masked array: its mask would be ignored"),
    ({"t_min": None}, "t_min must be a number or an array of numbers, got None"),
    ({"t_min": True}, "t_min must hold real numbers, got booleans"),
    ({"W": W0 > 0}, "W must hold real numbers, got booleans"),
    ({"terms": QuadraticTerm(np.ones(4), 1.0, 1.0)}, "wrap a single term"),
    ({"terms": [1.0]}, r"terms\[0\] must be a QuadraticTerm"),
])
def test_inputs_that_numpy_would_coerce_are_refused_naming_the_argument(kwargs: dict, expected: str) -> None:
    arguments = {"W": W0, "w": w0, "t_min": 10.0, "t_max": 5000.0, **kwargs}
    with pytest.raises(ProblemTypeError, match=expected):
        AllocationProblem(**arguments)


@pytest.mark.parametrize("field, value, expected", [
    ("a", np.ones(4) + 1j, "QuadraticTerm.a must hold real numbers"),
    ("b", "1", "QuadraticTerm.b must be numbers, got text"),
    ("b", 1j, "QuadraticTerm.b must hold real numbers"),
    ("rho", True, "QuadraticTerm.rho must hold real numbers, got booleans"),
])
def test_term_inputs_are_refused_naming_the_field(field: str, value: object, expected: str) -> None:
    arguments: dict[str, object] = {"a": np.ones(4), "b": 1.0, "rho": 1.0, field: value}
    with pytest.raises(ProblemTypeError, match=expected):
        QuadraticTerm(**arguments)


def test_no_terms_may_be_given_as_none() -> None:
    assert AllocationProblem(W0, w0, 10.0, 5000.0, terms=None).terms == ()


# --- aliasing -----------------------------------------------------------------------------------------------

def test_editing_a_result_does_not_move_the_next_ticks_bounds() -> None:
    """Before: result.tensions was the allocator's rate-limit state: a 750 N edit moved the next bounds."""
    problem = AllocationProblem(W0, w0, 10.0, 5000.0)
    edited, clean = Allocator("daqp", max_rate=10.0), Allocator("daqp", max_rate=10.0)
    first = edited.solve(problem)
    clean.solve(problem)
    first.tensions += 750.0
    assert np.array_equal(edited.solve(problem).tensions, clean.solve(problem).tensions)
    previous = edited.previous_tensions
    previous += 1.0
    assert not np.array_equal(previous, edited.previous_tensions)


def test_the_problem_keeps_its_own_copies_and_read_only_inputs_solve() -> None:
    W, w = W0.copy(), w0.copy()
    problem = AllocationProblem(W, w, 10.0, 5000.0)
    W[0, 0], w[1] = 99.0, -5.0                       # the caller reuses its buffers for the next tick
    assert problem.W[0, 0] == 1.0 and problem.w[1] == 981.0
    read_only_W, read_only_w = W0.copy(), w0.copy()
    read_only_W.flags.writeable = read_only_w.flags.writeable = False
    frozen = AllocationProblem(read_only_W, read_only_w, 10.0, 5000.0)
    for name in ("daqp", "qpsolvers:daqp"):
        assert allocate(frozen, backend=name).ok, name


# --- options and settings -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name, options, expected", [
    ("osqp", {"eps_abs": -1.0}, "tolerance: a number >= 0"),
    ("osqp", {"max_iter": 0}, "counts iterations: a whole number >= 1"),
    ("clarabel", {"max_iter": -1}, "counts iterations"),
    ("cvxpy", {"max_iter": -1}, "counts iterations"),
    ("daqp", {"iter_limit": -5}, "counts iterations"),
    ("daqp", {"primal_tol": float("nan")}, "must be finite"),
    ("qpsolvers:daqp", {"iter_limit": 2.5}, "counts iterations"),
    ("osqp", {"time_limit": 0.0}, "time limit in s: a number > 0"),
    ("osqp", {"eps_rel": True}, "must be a number, got True"),
    ("osqp", {"no_such_setting": 1}, "Unrecognized settings"),
    # proxqp's ParamError and cvxopt's SolverError on an option value are option errors (a server answers
    # bad-settings), not failures.
    ("qpsolvers:proxqp", {"backend": "nosuch"}, "ParamError"),
    ("qpsolvers:cvxopt", {"refinement": -1}, "SolverError"),
])
def test_bad_option_values_are_refused_at_construction(name: str, options: dict, expected: str) -> None:
    if name not in available_backends():
        pytest.skip(f"{name} is not installed")
    with pytest.raises(BackendOptionError, match=expected):
        Allocator(name, options=options)
    with pytest.raises(ConfigError, match=f"allocator.options: .*{expected}"):
        Allocator.from_config({"backend": name, "options": options})


def test_settings_that_are_not_a_table_are_a_config_error() -> None:
    with pytest.raises(ConfigError, match="allocator: must be a table, got str"):
        Allocator.from_config("osqp")                   # type: ignore[arg-type]


# --- fuzz: a clear error or a verified answer -----------------------------------------------------------------

_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
_junk = st.one_of(_floats, st.none(), st.text(max_size=3), st.booleans(), st.complex_numbers(),
                  hnp.arrays(np.float64, st.integers(1, 6), elements=_floats))


@st.composite
def _inputs(draw):
    """Mostly well-formed problems (so that many are solved), with hostile parts mixed in."""
    m = draw(st.integers(1, 4))
    n = m + draw(st.integers(0, 3)) if draw(st.integers(0, 9)) else draw(st.integers(0, 6))
    numbers = st.floats(-1e3, 1e3) if draw(st.integers(0, 4)) else _floats
    W = draw(hnp.arrays(np.float64, (m, n), elements=numbers))
    w = draw(hnp.arrays(np.float64, m if draw(st.integers(0, 9)) else draw(st.integers(0, 5)),
                        elements=st.floats(-1e4, 1e4)))
    low = draw(st.floats(-1e3, 1e3) | st.just(0.0) | st.just(-np.inf)) if draw(st.integers(0, 5)) else draw(_junk)
    high = (low + draw(st.floats(0.0, 1e4) | st.just(np.inf)) if isinstance(low, float) and draw(st.integers(0, 5))
            else draw(_junk))
    return W, w, low, high


@pytest.mark.parametrize("W, t_min", [(np.array([[771.0]]), 2.3316383072144174e305),   # found by the test below
                                        (np.array([[1.0, 2.0], [3.0, -1.0]]), 1e154)])
def test_bounds_whose_cable_forces_overflow_are_refused_by_name(W, t_min) -> None:
    # ||W|| t is finite (1.8e308, 4e154) but its square is not: the least-squares fallback returned T = 0,
    # outside the bounds, for the first one, labelled infeasible.
    w = np.zeros(W.shape[0])
    with pytest.raises(ProblemError, match="cable forces too large for float64 arithmetic"):
        AllocationProblem(W, w, t_min, t_min)
    with pytest.raises(ProblemError, match="cable forces too large for float64 arithmetic"):
        Allocator("daqp").solve_arrays(W, w, t_min, t_min)
    fine = AllocationProblem(W, w, 1e140, 1e140)     # forces of 1e141: allocated, and verified
    assert Allocator("daqp", fallback="none").solve(fine).status is Status.INFEASIBLE


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(inputs=_inputs(), backend=st.sampled_from(["daqp", "closed-form", "osqp"]))
def test_any_input_gives_a_clear_error_or_a_verified_answer(inputs, backend) -> None:
    W, w, t_min, t_max = inputs
    try:
        problem = AllocationProblem(W, w, t_min, t_max)
    except (ProblemError, ProblemTypeError) as error:
        assert str(error)                       # a clear error, never another exception type
        event("refused")
        return
    event(f"built, r = {problem.redundancy}")
    try:
        result = Allocator(backend, fallback="none").solve(problem)
    except TautError as error:                  # e.g. closed-form refusing r = 2
        assert "back-end 'closed-form' solves r <= 1" in str(error)
        return
    assert np.all(np.isfinite(result.tensions)) and result.tensions.shape == (problem.n,)
    assert np.all(result.tensions >= problem.t_min) and np.all(result.tensions <= problem.t_max)
    event(f"answered {result.status.value}")
    if result.status is Status.OPTIMAL:
        residual = np.abs(problem.W @ result.tensions - problem.w).max()
        scale = problem.scale
        assert residual <= 1e-6 * max(scale.wrench, scale.matrix * scale.tension, np.finfo(float).tiny)
    elif result.status is Status.INFEASIBLE:
        assert proves_infeasibility(result.message)
