"""The direct ``daqp`` back-end: same answers as qpsolvers' daqp wrapper, flagged failures, option errors.

The cross-back-end suites (tests/test_backends_suite.py, tests/test_solver_backends.py) already hold it to
the exact optimum, KKT, the multiplier sign convention and LP-confirmed infeasibility; these tests cover
what is particular to calling ``daqp.solve`` directly.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ProblemSpec, random_infeasible_problem, random_problem
from taut import Allocator, Status
from taut.allocation.registry import make_backend
from taut.errors import BackendOptionError

pytest.importorskip("daqp")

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
