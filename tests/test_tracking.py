"""The generic tracking laws (computed torque, sliding mode) on planar and spatial robots, in closed loop, and
the paper's controller on its four scenarios against their recorded logs
(tests/data/paper_scenarios_250_ticks.npz)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taut.config import load_config, parse_config
from taut.robots import Pose, load_robot
from taut.robots.pose import RigidMotion
from taut.robots.spatial_dynamics import SpatialDynamics
from taut.sim.closed_loop import build_scenario, run_closed_loop

DATA = Path(__file__).parent / "data"


PAPER_SCENARIOS = ["crane-reduced", "crane-full", "paper-full", "paper-reduced"]

#: Largest relative difference |a - b| / max(1, |b|) of x, xdot and tensions accepted against the recorded logs.
LOG_RTOL = 1e-9

#: The deviation (same measure) that per-tick relative noise of 1e-14 on every state component may cause over the
#: 250 recorded ticks: the loop's measured amplification (test_the_loop_amplifies_state_noise_as_log_rtol_assumes).
STATE_NOISE = 1e-14
STATE_NOISE_DEVIATION = 3e-9


def _recorded(name: str) -> dict[str, np.ndarray]:
    recorded = np.load(DATA / "paper_scenarios_250_ticks.npz")
    return {field: recorded[f"{name}/{field}"] for field in ("x", "xdot", "tensions", "status")}


def _paper_scenario(name: str, ticks: int = 250):
    """The scenario as recorded: its first ``ticks`` ticks, with the back-end the recording used (qpsolvers' DAQP
    for the reduced controller, the closed form for the full one)."""
    backend = "qpsolvers:daqp" if name.endswith("reduced") else "closed-form"
    return build_scenario(load_config(name, {"simulation.duration": ticks / 1000.0, "allocation.backend": backend}))


def _deviation(log, reference) -> float:
    """Largest |a - b| / max(1, |b|) over x, xdot and tensions (m, rad, their rates, N)."""
    return max(float(np.max(np.abs(log[field] - reference[field]) / np.maximum(1.0, np.abs(reference[field]))))
               for field in ("x", "xdot", "tensions"))


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_paper_scenarios_give_their_recorded_logs(name):
    """The first 250 ticks of the paper's four scenarios against their recorded logs, within ``LOG_RTOL`` = 1e-9.

    Error analysis.  The log is a deterministic function of the scenario, but another CPU or other builds of
    BLAS, libm and the solver round differently: the same tick's arithmetic can end a few ulps (u = 2.2e-16
    relative) apart, and the feedback loop carries every such difference into the ticks after it.  A
    pessimistic model of that: every tick, every state component is off by k_x ulps (RK4's stages: a few
    reductions and the ship's sin/cos, each correctly rounded to within an ulp or two: k_x = 4) and every tension
    by k_T ulps (a backward-stable solve is accurate to kappa(W) u; kappa(W) <= 5.5e3 over these ticks on the
    printed geometry, 23 on the crane: k_T = 5.5e3), with independent signs.  How far that carries was measured
    by injecting exactly such noise into these runs (8 seeds each, deviation measured as in the assertion):

    ==================  =====================  =====================  ======================
    scenario            state noise 1e-14      tension noise 1e-13    1 ulp state noise
    ==================  =====================  =====================  ======================
    crane-reduced       2.8e-10                2.0e-11                9.1e-12
    crane-full          1.7e-9                 5.7e-12                5.0e-11
    paper-full          8.3e-10                8.1e-11                2.5e-11
    paper-reduced       3.4e-10                5.6e-12                1.0e-11
    ==================  =====================  =====================  ======================

    The deviation grows linearly with the noise (10x the noise, 10x the deviation, from 1e-14 on), so the model's
    k_x = 4 ulps (8.8e-16) give at most 1.7e-9 x 0.088 = 1.5e-10 and k_T u = 6.1e-13 at most
    8.1e-11 x 6.1 = 4.9e-10: together 6.4e-10 below ``LOG_RTOL``, which is 1.6x that bound of a difference
    on every component of every tick, and 150x what a fresh machine measured (3.3e-12 on crane-reduced,
    6.5e-12 on paper-reduced; 0 here).  A real change of the model is far above it: a mass changed by 1e-6
    relative moves the log by 4.6e-7 or more (test_a_small_model_change_exceeds_log_rtol), and the statuses of
    every tick must match exactly.  A bit-identical check is for two runs on one machine
    (test_two_runs_in_one_session_give_identical_logs), not for a file recorded on another.
    """
    recorded = _recorded(name)
    log = run_closed_loop(_paper_scenario(name)).log
    assert len(log) == len(recorded["status"])
    assert np.array_equal(log["status"], recorded["status"])
    assert _deviation(log, recorded) <= LOG_RTOL


@pytest.mark.slow
@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_the_loop_amplifies_state_noise_as_log_rtol_assumes(name):
    """The error analysis of ``LOG_RTOL`` rests on the loop's measured amplification: relative noise of 1e-14
    with random signs on every state component after every tick moves the 250-tick log by at most 1.7e-9 (the
    docstring above).  Measured again here (one seed), within ``STATE_NOISE_DEVIATION`` = 3e-9, so that a loop
    that became more sensitive is seen and the tolerance derived again; and the noise must show (> 1e-12), or
    the measurement measures nothing."""
    clean = run_closed_loop(_paper_scenario(name)).log
    scenario = _paper_scenario(name)
    rng = np.random.default_rng(0)
    advance = scenario.plant.advance

    def noisy_advance(*args):
        state = advance(*args)
        return state * (1.0 + STATE_NOISE * rng.choice([-1.0, 1.0], size=state.shape))

    scenario.plant.advance = noisy_advance
    deviation = _deviation(run_closed_loop(scenario).log, clean)
    assert 1e-12 < deviation <= STATE_NOISE_DEVIATION


@pytest.mark.parametrize("name, body", [("crane-reduced", "C"), ("paper-full", "B")])
def test_a_small_model_change_exceeds_log_rtol(name, body):
    """A regression the recorded logs must catch: the plant's body mass changed by 1e-6 relative moves the log
    far beyond ``LOG_RTOL`` (4.6e-7 and more on every scenario and body)."""
    import dataclasses

    from taut.sim.plant import Plant

    scenario = _paper_scenario(name)
    robot = scenario.robot
    bodies = tuple(dataclasses.replace(b, mass=b.mass * (1.0 + 1e-6)) if b.name == body else b for b in robot.bodies)
    scenario.plant = Plant(dataclasses.replace(robot, bodies=bodies), scenario.plant.ship)
    assert _deviation(run_closed_loop(scenario).log, _recorded(name)) > 100 * LOG_RTOL


def test_two_runs_in_one_session_give_identical_logs():
    """On one machine the loop is deterministic to the last bit: the same scenario twice, every field equal."""
    first, second = (run_closed_loop(_paper_scenario("crane-reduced", 100)).log for _ in range(2))
    assert np.array_equal(first["status"], second["status"])
    for field in ("x", "xdot", "tensions", "wrench", "m_interval"):
        assert np.array_equal(first[field], second[field], equal_nan=True), field


def _short(text: str, **overrides):
    return parse_config(tomllib.loads(text), "short.toml", overrides)


@pytest.mark.parametrize("robot, points", [
    ("point_mass_4cable", [[0.0, 1.0], [0.3, 0.8]]),                                 # 2 states, 4 cables
    ("platform_3cable", [[0.2, 0.8, -0.3], [0.2, 0.65, -0.3]]),                      # 3 states, 3 cables
    ("ipanema3", [[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.5, -0.3, 1.4, 0.1, 0.0, 0.2]]),  # 6 coordinates, 8 cables
])
@pytest.mark.slow
def test_a_short_toml_runs_any_robot_with_the_defaults(robot, points):
    """Six lines: a robot and two waypoints.  Computed torque (the default law), the robot's limits (planar: 50 N
    and up), a fixed base, start on the trajectory: it tracks, and every tension is within its limits.  The model
    is exact, so what error there is comes from holding the wrench over a 1 ms period (it halves at 2 kHz):
    below 1e-3 (m, rad) on moves of 0.15-0.6 m and up to 0.2 rad in 1 s."""
    config = _short(f"""
[robot]
name = "{robot}"
[trajectory]
kind = "waypoints"
times = [0.1, 1.1]
points = {points}
""", **{"simulation.duration": 1.3})
    assert config.controller.law == "computed-torque" and not config.ship.y
    result = run_closed_loop(config)
    summary = result.summary
    assert result.completed and summary["fraction_optimal"] == 1.0
    assert max(summary["tracking_max"].values()) < 1e-3
    assert summary["ticks_below_t_min_after_transient"] == 0 and summary["ticks_above_t_max_after_transient"] == 0
    assert np.all(result.log["tensions"] >= np.asarray(result.log.metadata["t_min"]) - 1e-6)


@pytest.mark.slow
def test_computed_torque_tracks_the_cogiro_path_within_its_tension_limits():
    """cogiro-pick with computed torque and the payload known to the model, 3.4 s (descent, dwell, pick at 3 s):
    the error stays at the sampling's level and every tension of every tick within 100-5000 N."""
    config = load_config("cogiro-pick", {"simulation.duration": 3.4, "controller": {"law": "computed-torque"},
                                         "payload.known": True})
    result = run_closed_loop(config)
    log, summary = result.log, result.summary
    assert result.completed and summary["fraction_optimal"] == 1.0
    robot = load_robot("cogiro")
    assert np.all(log["tensions"] >= robot.t_min - 1e-6) and np.all(log["tensions"] <= robot.t_max + 1e-6)
    assert max(summary["tracking_max"][k] for k in "xyz") < 1e-4
    assert summary["tracking_max"]["orientation"] < 1e-4
    assert summary["tracking_units"] == {"x": "m", "y": "m", "z": "m", "orientation": "rad"}
    # the payload shows: the cables hold its 981 N more (their vertical components, the pose still)
    t, W = log["t"], log["alloc_W"]
    lift = np.einsum("kc,kc->k", W[:, 2, :], log["tensions"])
    assert np.isclose(lift[t > 3.2].mean() - lift[(t > 2.6) & (t < 2.95)].mean(), 981.0, rtol=1e-3)


@pytest.mark.slow
def test_sliding_mode_keeps_an_unknown_payload_within_its_boundary_layer():
    """cogiro-pick as packaged (the payload unknown to the model, its wrench within Dbar): after the pick's
    reaching phase |s| <= Phi on every coordinate, so |e| <= Phi / lambda, and every tension within limits."""
    config = load_config("cogiro-pick", {"simulation.duration": 4.0})
    result = run_closed_loop(config)
    log = result.log
    assert result.completed
    settled = log["t"] > 3.3
    phi, lambda_ = config.controller.boundary_layer, config.controller.lambda_
    assert np.all(np.abs(log["sliding"][settled]) <= phi)
    error = np.abs(log["tracking_error"][settled, :3])
    assert error.max() <= phi / lambda_ and error[:, 2].max() > 1e-3      # bounded, and the payload does show
    robot = load_robot("cogiro")
    assert np.all(log["tensions"] >= robot.t_min - 1e-6) and np.all(log["tensions"] <= robot.t_max + 1e-6)


@pytest.mark.slow
def test_computed_torque_settles_where_its_model_error_predicts():
    """Holding still, an unknown 100 kg payload is a constant wrench error dw the model misses: computed torque
    settles at e = -M^-1 dw / k_p (M the model's spatial inertia), position and orientation.  (The loop's modes
    are those of M_true^-1 M_model K: with a 191 kg body and a 91 kg model, k_p = 400 and k_d = 40 have it at
    rest, |xi| < 1e-5, 1.4 s after the pick.)"""
    config = load_config("cogiro-pick", {
        "simulation.duration": 1.6, "controller": {"law": "computed-torque", "kp": 400.0, "kd": 40.0},
        "trajectory.times": [0.0, 1.0], "trajectory.points": [[0.5, 0.5, 2.0, 0.0, 0.0, 0.0]] * 2,
        "payload.pick": 0.2, "payload.place": 10.0})
    log = run_closed_loop(config).log
    robot = load_robot("cogiro")
    # At rest M_t 0 + b_t(pose) = W T = M_m (-k_p e) + b_m(pose): the missed wrench is the payload's static wrench
    # at the pose reached (its lever turns with the platform), M_m the model's spatial inertia there.
    rotation = Rotation.from_quat(log["quaternion"][-1]).as_matrix()
    pose = Pose(log["x"][-1, :3], rotation)
    missed = robot.static_wrench(pose, 100.0, [0.0, 0.0, -0.2]) - robot.static_wrench(pose)
    predicted = -np.linalg.solve(SpatialDynamics(robot).mass_matrix(rotation), missed) / 400.0
    final = log["tracking_error"][-1]
    assert np.abs(log["xdot"][-1]).max() < 1e-5                # settled
    assert np.abs(predicted[:3]).max() > 0.02                  # a real error, 2.7 cm
    assert np.allclose(final[:3], predicted[:3], rtol=1e-3, atol=1e-7)
    assert np.isclose(final[3], np.linalg.norm(predicted[3:]), rtol=1e-3)


def test_orientation_error_rate_and_feedforward_follow_the_so3_log_map():
    """For R(t), R_d(t): the error is log(R R_d^T), its rate omega_e the angular velocity of E = R R_d^T (by
    central differences of E), and alpha - feedforward = d omega_e / dt (by differences of omega_e)."""
    from taut.control.tracking import SpatialModel

    model = SpatialModel(SpatialDynamics(load_robot("cogiro")))
    a, b = np.array([0.4, -0.3, 0.9]), np.array([-0.2, 0.5, 0.3])

    def motion(t):
        rotation = Rotation.from_rotvec(a * t + 0.3 * b * t * t).as_matrix()      # some R(t)
        desired = Rotation.from_rotvec(b * np.sin(t)).as_matrix() @ Rotation.from_rotvec([0.1, 0.2, 0]).as_matrix()
        return rotation, desired

    def angular(t, h=1e-5):
        (r1, d1), (r0, d0) = motion(t + h), motion(t - h)
        rotation, desired = motion(t)
        spin = (r1 - r0) / (2 * h) @ rotation.T
        desired_spin = (d1 - d0) / (2 * h) @ desired.T
        vee = lambda m: np.array([m[2, 1], m[0, 2], m[1, 0]])
        return vee(spin), vee(desired_spin)

    def point(t, h=1e-4):
        rotation, desired = motion(t)
        omega, omega_d = angular(t)
        alpha = (angular(t + h)[0] - angular(t - h)[0]) / (2 * h)
        alpha_d = (angular(t + h)[1] - angular(t - h)[1]) / (2 * h)
        state = np.concatenate([[0.0, 0.0, 2.0], Rotation.from_matrix(rotation).as_quat(), np.zeros(3), omega])
        reference = RigidMotion(t, np.array([0.0, 0.0, 2.0]), desired, np.zeros(3), omega_d, np.zeros(3), alpha_d)
        return model.point(state, reference), rotation @ desired.T, alpha

    t, h = 0.6, 1e-4
    here, error_rotation, alpha = point(t)
    assert np.allclose(Rotation.from_rotvec(here.error[3:]).as_matrix(), error_rotation, atol=1e-12)
    after, before = point(t + h)[1], point(t - h)[1]
    spin = (after - before) / (2 * h) @ error_rotation.T
    assert np.allclose(here.error_rate[3:], [spin[2, 1], spin[0, 2], spin[1, 0]], atol=1e-7)
    rate_of_error_rate = (point(t + h)[0].error_rate[3:] - point(t - h)[0].error_rate[3:]) / (2 * h)
    assert np.allclose(alpha - here.feedforward[3:], rate_of_error_rate, atol=1e-5)


def test_the_request_is_the_inverse_dynamics_of_the_commanded_acceleration():
    """W of the measured pose and w = M xi'* + b with xi'* = feedforward - K_d e' - K_p e (per-coordinate gains)."""
    config = load_config("ipanema3-helix", {"controller.kp": [100.0, 90.0, 80.0, 70.0, 60.0, 50.0]})
    scenario = build_scenario(config)
    reference = scenario.trajectory(6.0)
    state = scenario.initial_state.copy()
    state[:3] = reference.position + [0.01, -0.02, 0.005]
    state[7:] = np.concatenate([reference.velocity, [0.01, 0.0, -0.02]])
    request = scenario.controller.request_for_state(state, reference)
    point = scenario.controller.model.point(state, reference)
    kp = np.array([100.0, 90.0, 80.0, 70.0, 60.0, 50.0])
    commanded = point.feedforward - 20.0 * point.error_rate - kp * point.error
    rotation = Rotation.from_quat(state[3:7]).as_matrix()
    dynamics = SpatialDynamics(scenario.robot)
    expected = dynamics.mass_matrix(rotation) @ commanded + dynamics.bias(state[:3], rotation, state[7:])
    assert np.allclose(request.w, expected, rtol=1e-12, atol=1e-9)
    assert np.allclose(request.W, scenario.robot.structure_matrix(Pose(state[:3], rotation)), atol=1e-15)
    assert np.all(np.isnan(request.sliding))                   # computed torque has no sliding variable


_IPANEMA_MOVE = """
[robot]
name = "ipanema3"
[trajectory]
kind = "waypoints"
times = [0.0, 0.5]
points = [[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.3, -0.2, 1.2, 0.1, 0.0, 0.2]]
"""


@pytest.mark.slow
def test_the_sampled_loop_converges_at_first_order_to_the_continuous_one_which_tracks_exactly():
    """Computed torque on the exact model: with the controller inside solve_ivp's right-hand side the error stays
    at round-off; sampled at 500, 1000, 2000 Hz it halves with each doubling (the zero-order hold's first order)."""
    def error(**overrides):
        config = _short(_IPANEMA_MOVE, **{"simulation.duration": 0.2, "controller.kp": 400.0,
                                          "controller.kd": 40.0, **overrides})
        return np.abs(run_closed_loop(config).log["tracking_error"][-1]).max()

    assert error(**{"simulation.integrator": "continuous"}) < 1e-12
    sampled = [error(**{"simulation.control_rate": rate}) for rate in (500.0, 1000.0, 2000.0)]
    assert sampled[-1] > 1e-6
    assert 1.8 < sampled[0] / sampled[1] < 2.2 and 1.8 < sampled[1] / sampled[2] < 2.2


@pytest.mark.slow
def test_sliding_mode_keeps_a_moving_base_within_its_boundary_layer():
    """IPAnema 3 on a heaving, rolling base ([base] table), which the model does not know: with Dbar above the
    base's fictitious and gravity wrenches |s| <= Phi once reached, so |e| <= Phi / lambda."""
    config = _short(_IPANEMA_MOVE + """
[base]
z = [[0.05, 3.14]]
roll = [[0.02, 3.14]]
[controller]
law = "sliding-mode"
disturbance_bound = [60.0, 60.0, 60.0, 20.0, 20.0, 20.0]
""", **{"simulation.duration": 1.5})
    result = run_closed_loop(config)
    log = result.log
    reached = log["t"] > 0.3
    assert result.completed
    assert np.all(np.abs(log["sliding"][reached]) <= 0.05)
    assert np.abs(log["tracking_error"][reached, :3]).max() <= 0.05 / 10.0
    # the base is felt: after the move the error of the same law on a still base has decayed, this one has not
    still = run_closed_loop(parse_config(config.model_dump(by_alias=True, exclude={"base"}), "still.toml")).log
    after = log["t"] > 0.8
    assert np.abs(log["tracking_error"][after, 2]).max() > 100 * np.abs(still["tracking_error"][after, 2]).max()
