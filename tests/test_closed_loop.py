"""Closed-loop behaviour on short horizons: boundary layer, positive tensions, back-end agreement, divergence."""

from __future__ import annotations

import numpy as np
import pytest

from taut.config import load_config
from taut.control import SinusoidTrajectory
from taut.sim.closed_loop import run_closed_loop
from taut.sim.log import load_log

X_D0, XDOT_D0, _ = SinusoidTrajectory.paper()(0.0)


def test_full_controller_reaches_and_stays_in_the_boundary_layer():
    """Eq. 19: outside the layer d|s_i|/dt <= -eta_i, so |s_i| <= Phi from t <= |s_i(0)|/eta_i on, and
    never leaves it, under a ship motion stronger than the paper's (crane pose, well conditioned)."""
    eta, phi, dt = 2.0, 0.2, 1e-3
    offset = np.array([0.02, -0.03, 0.02, 0.03, 0.02, -0.005])
    strong = [[0.2, 2.0, 0.0]]
    config = load_config("crane-full", {
        "simulation.duration": 1.0, "initial.x": (X_D0 + offset).tolist(), "controller.eta": eta,
        "ship.y": strong, "ship.z": strong, "ship.psi": [[0.1, 2.0, 0.0]],
    })
    result = run_closed_loop(config)
    assert result.completed
    sliding, t = result.log["sliding"], result.log["t"]
    assert np.all(np.abs(sliding[0, :5]) > phi), "the test must start outside the layer"
    for i in range(6):
        inside = np.abs(sliding[:, i]) <= phi
        first = int(np.argmax(inside))
        assert inside[first], f"state {i} never entered the boundary layer"
        assert t[first] <= abs(sliding[0, i]) / eta + dt, (i, t[first])
        assert np.all(inside[first:]), f"state {i} left the boundary layer at t = {t[first:][~inside[first:]][0]}"
    # Full actuation is unconstrained: the tensions really solve W T = u.
    residual = np.einsum("kij,kj->ki", result.log["alloc_W"], result.log["tensions"]) - result.log["alloc_w"]
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(result.log["alloc_w"]))


def test_reduced_controller_keeps_tensions_above_t_min_on_the_crane():
    """Crane, reduced controller, default QP back-end, T_min = 50 N, 2 s: after the reaching transient every
    tick is optimal (no fallback) with T >= T_min and W_s T = u_s, and psi_b stays within +-20 deg."""
    config = load_config("crane-reduced", {"simulation.duration": 2.0})
    assert config.allocation.backend == "daqp" and config.allocation.t_min == 50.0
    result = run_closed_loop(config)
    assert result.completed
    log = result.log
    after = log["t"] >= 0.2
    assert np.all(log["status"][after] == "optimal")
    assert np.min(log["tensions"]) >= 50.0 - 1e-6          # the fallback keeps the bounds too
    residual = np.einsum("kij,kj->ki", log["alloc_W"], log["tensions"]) - log["alloc_w"]
    assert np.max(np.abs(residual[after])) < 1e-6 * np.max(np.abs(log["alloc_w"]))
    assert np.max(np.abs(np.degrees(log["psi_b"]))) < 20.0
    # and it tracks: the controlled states settle within a few mm (the steady error of uncompensated
    # gravity inside the boundary layer is Phi g / (Lambda k) = 3.3 mm)
    settled = log["t"] >= 0.5
    error = np.abs(log["x"] - log["x_d"])[settled][:, [0, 1, 3, 4, 5]]
    assert np.max(error) < 5e-3
    # the tick's allocation time contains its back-end call, and the summary reports both
    assert np.all(log["allocation_time"] >= log["solve_time"])
    assert result.summary["allocation_time_median_s"] >= result.summary["solver_time_median_s"] > 0.0


def test_interval_rule_and_qp_agree_when_rho_is_large():
    """With T = T_bar + n m the QP term rho (a.T - b)^2 moves the unconstrained minimiser to
    m = m* rho alpha^2 / (1 + rho alpha^2) (alpha = a.n, m* the rule's target), so the QP and the
    interval rule differ by |m*| / (rho alpha^2) per tick: with rho = 1e9, |m*| < 1e4 N and
    alpha^2 > 2e-3 m^2 that is < 5e-3 N on tensions of ~1e3 N.  Over 1 s of a stable loop this moves
    the states by far less than 1e-6 m or rad, the tolerance used."""
    # Start on the trajectory: no reaching transient, so (but for the first ticks, where the uncompensated
    # controller asks for less than gravity and both use the same fallback) the comparison is about the
    # selection of m alone.
    common = {"simulation.duration": 1.0, "controller.rho": 1e9, "initial.x": X_D0.tolist(),
              "initial.xdot": XDOT_D0.tolist()}
    runs = {name: run_closed_loop(load_config("crane-reduced", {**common, "allocation.backend": name}))
            for name in ("interval", "qpsolvers:daqp", "closed-form")}
    rule = runs["interval"].log
    alpha = np.einsum("kj,kj->k", rule["alloc_term_a"], _null_directions(rule))
    assert np.min(alpha ** 2) > 2e-3 and np.max(np.abs(rule["m"])) < 1e4   # the premises of the tolerance
    # the rule is not an optimiser: its verified answers are "feasible" where the QP's are "optimal"
    assert not np.any(rule["status"] == "optimal")
    rule_status = np.where(rule["status"] == "feasible", "optimal", rule["status"])
    for name, run in runs.items():
        assert run.completed
        assert np.array_equal(run.log["status"] if name != "interval" else rule_status, rule_status), name
        assert np.mean(np.isin(run.log["status"], ("optimal", "feasible"))) > 0.95, name
        assert np.max(np.abs(run.log["x"] - rule["x"])) < 1e-6, name
        assert np.max(np.abs(run.log["tensions"] - rule["tensions"])) < 1e-2, name
    # the rule is really active: m is clipped to its interval on some ticks, free on others
    clipped = np.isclose(rule["m"], rule["m_interval"][:, 0]) | np.isclose(rule["m"], rule["m_interval"][:, 1])
    assert 0 < np.sum(clipped) < len(rule)


def _null_directions(log) -> np.ndarray:
    directions = []
    for W in log["alloc_W"]:
        n = np.linalg.svd(W)[2][-1]
        directions.append(n if n[np.argmax(np.abs(n))] > 0 else -n)
    return np.array(directions)


@pytest.mark.parametrize("overrides, reason", [
    # The trajectory and x0 lie in the box (checked when the scenario is built); psi_b, left to itself by
    # the reduced controller, swings out of its +-0.01 rad.
    ({"simulation.workspace_min": [-3.0, -1.0, -0.01, -3.0, -1.0, -1.5],
      "simulation.workspace_max": [3.0, 5.0, 0.01, 3.0, 5.0, 1.5]}, "psi_b = "),
    ({"controller.lambda": 5000.0, "controller.mode": "full", "allocation.backend": "closed-form",
      "allocation.t_min": float("-inf")}, "diverged"),
    ({"controller.lambda": 1e7, "controller.eta": 1e9, "controller.mode": "full", "allocation.backend": "closed-form",
      "allocation.t_min": float("-inf"), "simulation.workspace_min": [-1e300] * 6,
      "simulation.workspace_max": [1e300] * 6}, "not finite"),
])
def test_divergence_stops_cleanly_and_keeps_the_log(tmp_path, overrides, reason):
    """A state leaving the box (or an absurd gain) stops the run with a message; log.npz holds every tick."""
    config = load_config("crane-reduced", {"simulation.duration": 2.0, "simulation.log_flush_every": 50,
                                           **overrides})
    result = run_closed_loop(config, tmp_path)
    assert not result.completed
    assert reason in result.message
    assert not result.summary["completed"]
    stored = load_log(tmp_path)
    assert 0 < len(stored) < 2000
    assert len(stored) == len(result.log)
    assert np.array_equal(stored["tensions"], result.log["tensions"])
    assert stored.metadata["stop_reason"] == result.message


def test_interrupted_run_keeps_its_log(tmp_path):
    """Ctrl-C in the middle of a run: the finally block still writes log.npz with the ticks done."""
    config = load_config("crane-reduced", {"simulation.duration": 1.0, "simulation.log_flush_every": 64})
    ticks = 0

    def progress(count: int) -> None:
        nonlocal ticks
        ticks += count
        if ticks == 300:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_closed_loop(config, tmp_path, progress=progress)
    stored = load_log(tmp_path)
    assert len(stored) == 300
    assert np.all(np.diff(stored["t"]) > 0)


def test_sampled_loop_converges_to_the_continuous_reference_at_first_order():
    """Zero-order hold of the tensions is a first-order approximation of the continuous loop
    (controller and allocator inside solve_ivp): halving the control period halves the state error."""
    start = (X_D0 + np.array([0.01, -0.01, 0.0, 0.005, 0.01, 0.0])).tolist()
    common = {"simulation.duration": 0.06, "initial.x": start}
    reference = run_closed_loop(load_config("crane-full", {**common, "simulation.integrator": "continuous"}))
    assert reference.completed
    at = 0.05

    def error(rate: float) -> float:
        run = run_closed_loop(load_config("crane-full", {**common, "simulation.control_rate": rate}))
        k_run = int(np.argmin(np.abs(run.log["t"] - at)))
        k_ref = int(np.argmin(np.abs(reference.log["t"] - at)))
        return float(np.max(np.abs(run.log["x"][k_run] - reference.log["x"][k_ref])))

    coarse, fine = error(1000.0), error(2000.0)
    assert coarse < 1e-4
    assert 0.4 < fine / coarse < 0.6


def test_log_chunks_survive_a_hard_kill(tmp_path):
    """Without close() (the process killed), the chunks already flushed are still readable."""
    from taut.sim.log import LogWriter

    writer = LogWriter(tmp_path, flush_every=10, metadata={"run": "killed"})
    for k in range(25):
        writer.append(t=k * 1e-3, x=np.full(3, float(k)))
    stored = load_log(tmp_path)            # 2 chunks of 10 on disk, 5 ticks still in memory
    assert len(stored) == 20 and stored.metadata["run"] == "killed"
    assert np.array_equal(stored["x"][:, 0], np.arange(20.0))
    assert len(writer.close()) == 25 and len(load_log(tmp_path)) == 25
