"""``Allocator.solve_into``, the array door into the caller's buffers, against ``Allocator.solve``.

The door and ``solve(AllocationProblem(...))`` run the same compiled tick and the same verdicts, so on one
machine they agree to the bit: every comparison here is exact.  The ticks are those a closed loop asks for:
the requests of the packaged ``crane-reduced`` run's first 0.2 s (its transient: 122 ticks that no tension
within the bounds satisfies, relaxed by the least-squares fallback, then optimal ones), replayed through two
allocators of the run's settings side by side, once as the run has them and once with a rate limit tight
enough that some ticks are infeasible only because of it.
"""

from __future__ import annotations

import numpy as np
import pytest

from taut.allocation import AllocationProblem, Allocator, QuadraticTerm
from taut.allocation.result import DETAIL_RATE_LIMIT, FIGURES, STATUSES, Status
from taut.config import load_config
from taut.errors import ProblemError, ProblemTypeError
from taut.sim.closed_loop import run_closed_loop
from taut.sim.scenario import build_scenario


@pytest.fixture(scope="module")
def crane_ticks():
    """The requests (W, w, term_a, term_b, rho) of the crane's first 200 ticks, and its bounds."""
    scenario = build_scenario(load_config("crane-reduced", {"simulation.duration": 0.2}))
    recorded = []
    door = scenario.allocator.solve_into

    def recording(tensions, figures, W, w, t_min, t_max, term_a, term_b, rho):
        recorded.append((W.copy(), w.copy(), term_a.copy(), term_b, rho))
        return door(tensions, figures, W, w, t_min, t_max, term_a, term_b, rho)

    scenario.allocator.solve_into = recording
    run_closed_loop(scenario)
    return recorded, scenario.t_min, scenario.t_max


def _figures(result):
    info = result.info
    m_lo, m_hi = info.get("m_interval", (np.nan, np.nan))
    return np.array([result.solve_time, result.wrench_residual, result.bound_violation, result.margin,
                     result.objective, m_lo, m_hi, info.get("m", np.nan), result.iterations or 0])


def _replay(ticks, t_min, t_max, **settings):
    """The ticks through ``solve`` and through ``solve_into`` (two allocators); the statuses and details."""
    by_problem, by_door = Allocator(**settings), Allocator(**settings)
    n = ticks[0][0].shape[1]
    tensions, figures = np.full(n, np.nan), np.full(len(FIGURES), np.nan)
    seen = []
    for W, w, a, b, rho in ticks:
        result = by_problem.solve(AllocationProblem(W, w, t_min, t_max, terms=[QuadraticTerm(a, b, rho)]))
        code = by_door.solve_into(tensions, figures, W, w, t_min, t_max, a, b, rho)
        assert STATUSES[code] is result.status
        assert np.array_equal(tensions, result.tensions)
        assert np.all(np.isfinite(tensions))
        expected = _figures(result)
        # solve_time is each call's own wall time; every other figure is the result's, to the bit
        assert np.array_equal(figures[1:], expected[1:], equal_nan=True), (figures, expected)
        assert 0.0 < figures[0] < 1.0
        assert np.array_equal(by_door.previous_tensions, by_problem.previous_tensions)
        seen.append((result.status, result.detail))
    return seen


def test_the_door_is_solve_to_the_bit_on_the_crane_transient(crane_ticks):
    """The run's own settings (``daqp``, least-squares fallback): the relaxed ticks go the result's way,
    the optimal ones the door's, and both give what ``solve`` gives."""
    ticks, t_min, t_max = crane_ticks
    seen = _replay(ticks, t_min, t_max, backend="daqp", fallback="least-squares")
    statuses = [status for status, _ in seen]
    assert statuses.count(Status.RELAXED) >= 100 and statuses.count(Status.OPTIMAL) >= 50


def test_the_door_is_solve_to_the_bit_with_a_rate_limit(crane_ticks):
    """A rate limit of 200 N per tick: ticks infeasible only within the rate-limited bounds (detail ``rate
    limit``) and optima on tightened bounds, the door's tensions within them as ``solve``'s."""
    ticks, t_min, t_max = crane_ticks
    seen = _replay(ticks, t_min, t_max, backend="daqp", fallback="least-squares", max_rate=200.0)
    assert (Status.RELAXED, DETAIL_RATE_LIMIT) in seen
    assert any(status is Status.OPTIMAL for status, _ in seen)


@pytest.mark.parametrize("settings", [
    {"backend": "closed-form"},                                  # a compiled method that is a kernel
    {"backend": "daqp", "null_space_info": False},               # the interval left to the caller: NaN
    {"backend": "qpsolvers:daqp"},                               # no compiled tick: the result's way
])
def test_other_back_ends_and_settings_through_the_door(crane_ticks, settings):
    """The closed form, the daqp tick without the null-space figures, and a back-end called from Python."""
    ticks, t_min, t_max = crane_ticks
    seen = _replay(ticks[90:160], t_min, t_max, fallback="least-squares", **settings)
    assert any(status is Status.OPTIMAL or status is Status.FEASIBLE for status, _ in seen)


def test_the_door_refuses_buffers_it_cannot_write_naming_them():
    """Buffers of the wrong type, dtype, shape or read-only are refused before the tick: the allocator's
    previous tensions stay as they were, and so does the caller's buffer."""
    W = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 2.0]])
    w = np.array([10.0, 3.0])
    allocator = Allocator("daqp")
    tensions, figures = np.empty(3), np.empty(len(FIGURES))
    assert allocator.solve_into(tensions, figures, W, w, 0.5, 8.0) == 0
    before = allocator.previous_tensions
    read_only = np.empty(3)
    read_only.flags.writeable = False
    bad = [("tensions", np.empty(3, dtype=np.float32), figures), ("tensions", np.empty(4), figures),
           ("tensions", read_only, figures), ("tensions", [0.0, 0.0, 0.0], figures),
           ("figures", tensions, np.empty(len(FIGURES) + 1)), ("figures", tensions, None)]
    for name, t_buffer, f_buffer in bad:
        with pytest.raises(ProblemTypeError, match=f"^{name}: "):
            allocator.solve_into(t_buffer, f_buffer, W, w + 1.0, 0.5, 8.0)
        # the checking conversion's way (a list W) refuses them too
        with pytest.raises(ProblemTypeError, match=f"^{name}: "):
            allocator.solve_into(t_buffer, f_buffer, W.tolist(), w + 1.0, 0.5, 8.0)
    assert np.array_equal(allocator.previous_tensions, before)


def test_bad_input_leaves_the_buffers_as_they_were():
    """A wrench with NaN is refused naming ``w``; the tensions buffer keeps the caller's values (no NaN
    written), and an infeasible tick's tensions are finite and within the bounds."""
    W = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 2.0]])
    allocator = Allocator("daqp", fallback="least-squares")
    tensions, figures = np.array([1.0, 2.0, 3.0]), np.empty(len(FIGURES))
    with pytest.raises(ProblemError, match="w"):
        allocator.solve_into(tensions, figures, W, np.array([np.nan, 3.0]), 0.5, 8.0)
    assert np.array_equal(tensions, [1.0, 2.0, 3.0])
    code = allocator.solve_into(tensions, figures, W, np.array([100.0, 3.0]), 0.5, 8.0)
    assert STATUSES[code] is Status.RELAXED
    assert np.all(np.isfinite(tensions)) and np.all(tensions >= 0.5) and np.all(tensions <= 8.0)
    assert figures[1] > 1.0            # the relaxed tensions' wrench residual, reported
