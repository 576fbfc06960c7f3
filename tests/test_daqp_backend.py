"""The direct ``daqp`` back-end: same answers as qpsolvers' daqp wrapper, flagged failures, option errors.

The cross-back-end suites (tests/test_backends_suite.py, tests/test_solver_backends.py) already hold it to
the exact optimum, KKT, the multiplier sign convention and LP-confirmed infeasibility; these tests cover
what is particular to calling ``daqp.solve`` directly.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
from pathlib import Path

import numpy as np
import pytest

from conftest import ProblemSpec, random_infeasible_problem, random_problem
from taut import AllocationProblem, Allocator, QuadraticTerm, Status
from taut.allocation.backends import daqp_backend
from taut.allocation.backends.daqp_backend import HEADER_VERSION, LIMITS, DaqpBackend
from taut.allocation.registry import make_backend
from taut.errors import BackendOptionError
from taut.jit import COMPILED

pytest.importorskip("daqp")
if COMPILED:
    from taut.allocation.backends import daqp_tick

SPECS = [(301, ProblemSpec(m=5, r=1, n_terms=1)), (302, ProblemSpec(m=5, r=1, finite_max=False)),
         (303, ProblemSpec(m=6, r=2, weighted=True, n_terms=2)), (304, ProblemSpec(m=4, r=3, scaled=True))]


@pytest.mark.parametrize("seed, spec", SPECS, ids=[str(seed) for seed, _ in SPECS])
def test_direct_call_equals_qpsolvers_wrapper(seed, spec):
    """Same solver, same data: tensions and multipliers agree with qpsolvers:daqp to rounding."""
    qp = random_problem(seed, spec).qp()
    direct = make_backend("daqp").solve(qp)
    wrapped = make_backend("qpsolvers:daqp").solve(qp)
    assert direct.status is Status.OPTIMAL and wrapped.status is Status.OPTIMAL
    scale = np.max(np.abs(wrapped.tensions))
    np.testing.assert_allclose(direct.tensions, wrapped.tensions, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(direct.eq_multipliers, wrapped.eq_multipliers, rtol=0,
                               atol=1e-9 * np.max(np.abs(wrapped.eq_multipliers)))
    np.testing.assert_allclose(direct.bound_multipliers, wrapped.bound_multipliers, rtol=0,
                               atol=1e-9 * max(np.max(np.abs(wrapped.bound_multipliers)), 1.0))


def test_warm_started_sequence_equals_cold_solves():
    """primal_start (the previous tensions, option warm_start) changes the path, not the answer."""
    allocator = Allocator("daqp", {"warm_start": True}, fallback="none")
    assert allocator.backend.warm_start
    cold = make_backend("daqp")
    for seed in range(310, 316):
        problem = random_problem(seed, ProblemSpec(m=5, r=1, n_terms=1))
        warm = allocator.solve(problem)
        reference = cold.solve(problem.qp())
        assert warm.status is Status.OPTIMAL, warm.message
        np.testing.assert_allclose(warm.tensions, reference.tensions, rtol=0,
                                   atol=1e-9 * np.max(np.abs(reference.tensions)))


def test_iteration_limit_is_never_optimal():
    solution = make_backend("daqp", {"iter_limit": 1}).solve(random_problem(320, ProblemSpec(m=5, r=2)).qp())
    assert solution.status is Status.FAILED and solution.tensions is None
    assert "iteration limit" in solution.message


def test_infeasible_claim_and_lp_confirmation():
    problem = random_infeasible_problem(321, 5, 1, True)
    assert make_backend("daqp").solve(problem.qp()).status is Status.INFEASIBLE
    assert Allocator("daqp", fallback="none").solve(problem).status is Status.INFEASIBLE


def test_option_with_a_wrong_value_is_rejected_at_construction():
    with pytest.raises(BackendOptionError, match="iter_limit"):
        make_backend("daqp", {"iter_limit": "many"})


# The compiled tick: DAQP's C solver called from inside the kernel (taut.allocation.backends.daqp_tick).

def _crane_ticks() -> list[AllocationProblem]:
    """The 49 recorded 5x6 crane ticks (tests/data/crane_reduced_ticks.npz; 5 infeasible, 44 feasible)."""
    data = np.load(Path(__file__).parent / "data" / "crane_reduced_ticks.npz")
    return [AllocationProblem(W=W, w=w, t_min=float(data["t_min"]), t_max=float(data["t_max"]),
                              terms=[QuadraticTerm(a, float(b), float(data["rho"]))])
            for W, w, a, b in zip(data["W"], data["w"], data["term_a"], data["term_b"])]


class PythonDaqp(DaqpBackend):
    """The same back-end with ``solve`` overridden: every tick calls ``daqp.solve`` from Python."""

    def solve(self, qp):
        return super().solve(qp)


def _compiled(options=None) -> Allocator:
    allocator = Allocator("daqp", options, fallback="none")
    assert allocator._compiled_tick is daqp_tick.daqp_tick, "the compiled tick is not in use"
    return allocator


def _assert_same(compiled, python, raw_x, raw_flag, raw_lam, n) -> None:
    """Two allocators' results and ``daqp.solve``'s answer on the tick's own H and f agree to the bit."""
    assert compiled.status is python.status, (compiled.message, python.message)
    assert compiled.message == python.message and compiled.iterations == python.iterations
    np.testing.assert_array_equal(compiled.tensions, python.tensions)
    if raw_flag == 1:
        assert compiled.status is Status.OPTIMAL
        # DAQP's own answer, before the verification's clip onto a bound it leaves by round-off.
        assert np.max(np.abs(compiled.tensions - raw_x)) <= 1e-9 * np.max(np.abs(raw_x))
        np.testing.assert_array_equal(compiled.bound_multipliers, raw_lam[:n])
        np.testing.assert_array_equal(compiled.eq_multipliers, raw_lam[n:])
        np.testing.assert_array_equal(compiled.eq_multipliers, python.eq_multipliers)
        active = np.flatnonzero(raw_lam[:n])  # DAQP's active bounds: exactly those with a multiplier
        np.testing.assert_array_equal(np.flatnonzero(compiled.bound_multipliers), active)
    else:
        assert compiled.status is Status.INFEASIBLE and raw_flag == -1


def _raw(allocator: Allocator, problem: AllocationProblem, options=None):
    """``daqp.solve`` on the H, f the tick formed (the allocator's workspace) and the problem's bounds."""
    import daqp

    m, n = problem.m, problem.n
    workspace = allocator._workspaces[(m, n)]
    sense = np.array([0] * n + [5] * m, dtype=np.intc)
    x, _, flag, info = daqp.solve(workspace.H.copy(), workspace.f.copy(), problem.W,
                                  np.concatenate([problem.t_max, problem.w]),
                                  np.concatenate([problem.t_min, problem.w]), sense,
                                  **LIMITS.settings(1.0, options or {}))
    return x, flag, info["lam"]


def test_compiled_tick_equals_daqp_solve_on_the_recorded_crane_ticks():
    """Tick by tick over the crane's recorded ticks (44 feasible, 5 infeasible): the compiled tick, the same
    back-end calling ``daqp.solve`` from Python, and ``daqp.solve`` itself on the tick's H and f give the same
    exit flag and status, iterations, tensions, multipliers and active set, to the bit: it is the same C
    function on the same bytes, so any difference is a wrong structure layout or setting, not round-off."""
    compiled, python = _compiled(), Allocator(PythonDaqp(LIMITS.settings(1.0, {})), fallback="none")
    flags = []
    for problem in _crane_ticks():
        first, second = compiled.solve(problem), python.solve(problem)
        x, flag, lam = _raw(compiled, problem)
        flags.append(flag)
        _assert_same(first, second, x, flag, lam, problem.n)
    assert flags.count(1) == 44 and flags.count(-1) == 5


SPECS_COMPILED = [(401, ProblemSpec(m=5, r=1, n_terms=1)), (402, ProblemSpec(m=3, r=2, finite_max=False)),
                  (403, ProblemSpec(m=6, r=2, weighted=True, n_terms=2)), (404, ProblemSpec(m=4, r=3, scaled=True)),
                  (405, ProblemSpec(m=6, r=0)), (406, ProblemSpec(m=2, r=6, n_terms=1))]


@pytest.mark.parametrize("seed, spec", SPECS_COMPILED, ids=[str(seed) for seed, _ in SPECS_COMPILED])
def test_compiled_tick_equals_daqp_solve_on_random_problems(seed, spec):
    """As on the crane's ticks, for r = 0 to 6, weights, terms, scaled columns and t_max = inf, each problem
    through ``solve`` and its arrays through ``solve_arrays`` (the door's checked way), ten perturbed
    wrenches in a row (the previous tensions carried as in a control loop), and one infeasible problem."""
    compiled, python = _compiled(), Allocator(PythonDaqp(LIMITS.settings(1.0, {})), fallback="none")
    problem = random_problem(seed, spec)
    rng = np.random.default_rng(seed)
    for k in range(10):
        w = problem.w * (1.0 + 0.05 * rng.normal(size=problem.m)) if k else problem.w
        tick = AllocationProblem(problem.W, w, problem.t_min, problem.t_max, problem.weights, problem.t_ref,
                                 terms=problem.terms)
        first = compiled.solve(tick) if k % 2 else compiled.solve_arrays(
            tick.W, tick.w, tick.t_min, tick.t_max, weights=tick.weights, t_ref=tick.t_ref,
            term_a=np.array([t.a for t in tick.terms]) if tick.terms else None,
            term_b=np.array([t.b for t in tick.terms]) if tick.terms else None,
            rho=np.array([t.rho for t in tick.terms]) if tick.terms else 1.0)
        x, flag, lam = _raw(compiled, tick)
        _assert_same(first, python.solve(tick), x, flag, lam, tick.n)
    infeasible = random_infeasible_problem(seed, spec.m, max(spec.r, 1), spec.finite_max)
    first = compiled.solve(infeasible)
    x, flag, lam = _raw(compiled, infeasible)
    _assert_same(first, python.solve(infeasible), x, flag, lam, infeasible.n)


def test_compiled_tick_honours_daqp_settings():
    """An iteration cap of 1 (DAQP needs more on this r = 2 problem) fails the same way in both paths, after
    the same iterations; a looser primal tolerance gives both the same answer; with ``warm_start`` the tick
    calls ``daqp.solve`` (its ``primal_start`` path)."""
    problem = random_problem(320, ProblemSpec(m=5, r=2))
    for options in ({"iter_limit": 1}, {"primal_tol": 1e-4, "iter_limit": 50}):
        compiled = _compiled(options)
        python = Allocator(PythonDaqp(LIMITS.settings(1.0, options)), fallback="none")
        first, second = compiled.solve(problem), python.solve(problem)
        assert first.status is second.status and first.message == second.message, (first.message, second.message)
        assert first.iterations == second.iterations
        np.testing.assert_array_equal(first.tensions, second.tensions)
    assert "iteration limit" in Allocator("daqp", {"iter_limit": 1}).solve(problem).message
    assert Allocator("daqp", {"warm_start": True})._compiled_tick is None


def test_self_check_fails_on_settings_that_are_not_the_options():
    """The construction's self-check compares the compiled call with ``daqp.solve``: given a settings
    structure that is not the options' (an iteration cap of 1 against DAQP's default), it reports the
    difference; the structures' declared layout reproduces DAQP's own defaults field by field."""
    assert daqp_tick.default_settings_agree()
    options = LIMITS.settings(1.0, {})
    assert daqp_tick.self_check(daqp_tick.settings_of(options), options) == ""
    why = daqp_tick.self_check(daqp_tick.settings_of({**options, "iter_limit": 1}), options)
    assert "exit flag -4" in why


def test_a_settings_structure_grown_at_its_end_is_refused_without_writing_past_the_declared_one(monkeypatch):
    """A DAQP release whose settings structure grew at its end writes its defaults past the declared
    structure: into the zeroed guard after it, which the check finds written, so the layout is refused."""
    library = daqp_tick._LIBRARY
    size = ctypes.sizeof(daqp_tick.Settings)

    class Grown:
        def daqp_default_settings(self, buffer: ctypes.Array) -> None:
            library.daqp_default_settings(buffer)
            buffer[size] = b"\x01"       # one more field, written where the declared structure ends

    assert daqp_tick.default_settings_agree()
    monkeypatch.setattr(daqp_tick, "_LIBRARY", Grown())
    assert not daqp_tick.default_settings_agree()


def test_a_failed_self_check_or_another_version_falls_back_to_daqp_solve(monkeypatch):
    """A self-check that fails, or a daqp release other than the one whose C declarations taut carries,
    gives one warning naming the installed version and a back-end that calls ``daqp.solve``, with the same
    answers as the compiled tick."""
    problem = _crane_ticks()[20]
    expected = _compiled().solve(problem)
    version = importlib.metadata.version("daqp")
    monkeypatch.setattr(daqp_tick, "self_check", lambda settings, options: "tensions differ (a test)")
    with pytest.warns(RuntimeWarning, match=rf"daqp {version}: tensions differ \(a test\); the daqp back-end "
                                            r"calls daqp.solve"):
        allocator = Allocator("daqp", fallback="none")
    assert allocator._compiled_tick is None
    fallback = allocator.solve(problem)
    assert fallback.status is expected.status and fallback.message == expected.message
    np.testing.assert_array_equal(fallback.tensions, expected.tensions)
    monkeypatch.undo()
    monkeypatch.setattr(daqp_backend, "installed_version", lambda: "0.12.0")
    with pytest.warns(RuntimeWarning, match=r"daqp 0.12.0: taut carries the C declarations of daqp 0.11.x"):
        assert Allocator("daqp")._compiled_tick is None


def test_the_declared_dependency_is_the_release_of_the_c_declarations():
    """pyproject.toml's daqp range is the release whose structures daqp_tick.py lays out (HEADER_VERSION)."""
    import tomllib

    pyproject = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())
    (requirement,) = [d for d in pyproject["project"]["dependencies"] if d.startswith("daqp")]
    major, minor = HEADER_VERSION
    assert requirement == f"daqp>={major}.{minor},<{major}.{minor + 1}"
