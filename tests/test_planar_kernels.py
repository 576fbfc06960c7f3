"""The planar robot's, the ship's and the sliding-mode law's kernels against independent formulations.

Each reference here shares only the model's data with the library: cable lengths summed from the drawn
route polylines (``PlanarRobot.route_points``, plain numpy rotations), ``D`` written with rotation matrices
from the derivation in :mod:`taut.robots.robot`, eqs. 15, 19 and 21 written with numpy.  The kernels run
compiled here and as Python in ``test_kernels_as_python.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taut.control.disturbance import ShipMotionBounds, body_coordinates, computed_bound, gravity_bound
from taut.control.sliding_mode import SlidingModeLaw
from taut.jit import COMPILED
from taut.robots import PlanarRobot, ShipMotion, ShipState, dual_stage, load_robot
from taut.robots.ship import SinusoidSignal, SplineSignal
from taut.sim.plant import Plant

PULLEY_CHAIN = Path(__file__).parent / "data" / "pulley_chain.toml"
S = np.array([[0.0, -1.0], [1.0, 0.0]])


def rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def robots() -> list[tuple[str, PlanarRobot, np.ndarray, np.ndarray]]:
    """(label, robot, nominal pose, spread) for robots with pulleys, point masses and several bodies."""
    return [
        ("paper", dual_stage("paper"), np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0]),
         np.array([0.3, 0.15, 0.5, 0.3, 0.2, 0.5])),
        ("crane", dual_stage("crane"), np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0]),
         np.array([0.3, 0.15, 0.5, 0.3, 0.2, 0.5])),
        ("pulley_chain", load_robot(PULLEY_CHAIN), np.array([0.0, 0.5, 0.0, 0.8, 1.0, 0.0, 1.5, 0.0]),
         np.array([0.1, 0.1, 0.4, 0.1, 0.1, 0.1, 0.1, 0.4])),
        ("point_mass_4cable", load_robot("point_mass_4cable"), np.array([0.0, 1.0]), np.array([0.4, 0.4])),
        ("platform_3cable", load_robot("platform_3cable"), np.array([0.0, 1.0, 0.0]), np.array([0.4, 0.4, 0.6])),
    ]


ROBOTS = robots()
IDS = [label for label, *_ in ROBOTS]


def polyline_lengths(robot: PlanarRobot, x: np.ndarray) -> np.ndarray:
    """Cable lengths (m) summed over the drawn route of each cable: no routing table, no kernel."""
    return np.array([np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)) for points in robot.route_points(x)])


def reference_bias(robot: PlanarRobot, x: np.ndarray, xdot: np.ndarray, state: ShipState) -> np.ndarray:
    """``D`` of eq. 14 per body with rotation matrices: ``m (R_A^T (p_A'' - g) + psi'' S p - psi'^2 p
    + 2 psi' S p')`` on the position rows, ``I psi_A''`` on the angle rows."""
    D = np.zeros(robot.n_dof)
    frame = rot(state.angle).T @ (np.asarray(state.acceleration) - np.asarray(robot.gravity))
    w, a = state.angular_velocity, state.angular_acceleration
    for body, (y, z), psi in zip(robot.bodies, robot.layout.position_index, robot.layout.angle_index):
        p, pd = x[[y, z]], xdot[[y, z]]
        D[[y, z]] = body.mass * (frame + a * S @ p - w**2 * p + 2.0 * w * S @ pd)
        if psi is not None:
            D[psi] = body.inertia * a
    return D


def random_ship_state(rng: np.random.Generator) -> ShipState:
    return ShipState(rng.normal(size=2), rng.uniform(-0.3, 0.3), rng.normal(size=2), rng.normal(),
                     rng.normal(size=2) * 3.0, rng.normal())


@pytest.mark.parametrize("label, robot, nominal, spread", ROBOTS, ids=IDS)
def test_structure_matrix_is_minus_the_gradient_of_the_drawn_cable_lengths(label, robot, nominal, spread):
    """``W = -(dl/dx)^T`` with ``l`` from the route polylines, by central differences (error ~h^2)."""
    rng = np.random.default_rng(21)
    h = 1e-6
    for _ in range(15):
        x = nominal + spread * rng.uniform(-1, 1, robot.n_dof)
        gradient = np.array([(polyline_lengths(robot, x + h * e) - polyline_lengths(robot, x - h * e)) / (2 * h)
                             for e in np.eye(robot.n_dof)])
        W = robot.structure_matrix(x)
        np.testing.assert_allclose(W, -gradient, atol=2e-8)
        np.testing.assert_allclose(robot.lengths(x), polyline_lengths(robot, x), rtol=1e-13)
        assert np.max(np.abs(W)) > 0.5   # unit forces: the comparison is not between zeros


@pytest.mark.parametrize("label, robot, nominal, spread", ROBOTS, ids=IDS)
def test_accelerations_match_the_numpy_formulation_on_random_states(label, robot, nominal, spread):
    """``xdd = M^-1 (W T - D)`` with ``W`` from finite differences of the drawn lengths and ``D`` from
    rotation matrices, on random poses, velocities, tensions and frame-A motions; and exactly the pieces the
    public methods give (one kernel, not a second formula)."""
    rng = np.random.default_rng(22)
    h = 1e-6
    for _ in range(15):
        x = nominal + spread * rng.uniform(-1, 1, robot.n_dof)
        xdot = rng.normal(size=robot.n_dof)
        tensions = rng.uniform(10.0, 2000.0, robot.n_cables)
        state = random_ship_state(rng)
        gradient = np.array([(polyline_lengths(robot, x + h * e) - polyline_lengths(robot, x - h * e)) / (2 * h)
                             for e in np.eye(robot.n_dof)])
        D = reference_bias(robot, x, xdot, state)
        expected = (-gradient @ tensions - D) / robot.mass_diagonal
        xddot = robot.accelerations(x, xdot, tensions, state)
        scale = (np.abs(gradient) @ tensions + np.abs(D)) / robot.mass_diagonal
        assert np.all(np.abs(xddot - expected) <= 1e-7 * scale + 1e-12)
        np.testing.assert_allclose(robot.bias(x, xdot, state), D, rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(
            xddot, (robot.structure_matrix(x) @ tensions - robot.bias(x, xdot, state)) / robot.mass_diagonal)


def test_batched_bias_and_structure_matrix_are_the_single_state_ones():
    robot = dual_stage("crane")
    rng = np.random.default_rng(23)
    poses = np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0]) + 0.1 * rng.uniform(-1, 1, (4, 3, 6))
    velocities = rng.normal(size=(4, 3, 6))
    state = random_ship_state(rng)
    batch = robot.bias(poses, velocities, state)
    assert batch.shape == (4, 3, 6)
    np.testing.assert_array_equal(batch[2, 1], robot.bias(poses[2, 1], velocities[2, 1], state))
    np.testing.assert_array_equal(robot.bias(poses, np.zeros(6))[1], np.array([robot.bias(x, np.zeros(6))
                                                                               for x in poses[1]]))
    np.testing.assert_array_equal(robot.structure_matrix(poses)[3, 0], robot.structure_matrix(poses[3, 0]))
    assert robot.structure_matrix(np.empty((0, 6))).shape == (0, 6, 6)


@pytest.mark.parametrize("which, message", [("x", "x contains NaN"), ("xdot", "xdot contains NaN"),
                                            ("tensions", "tensions contains NaN")])
def test_a_non_finite_argument_is_named(which, message):
    robot = dual_stage("crane")
    arguments = {"x": np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0]), "xdot": np.zeros(6),
                 "tensions": np.full(6, 100.0)}
    arguments[which] = arguments[which].copy()
    arguments[which][3] = np.inf if which == "xdot" else np.nan
    with pytest.raises(ValueError, match=message):
        robot.accelerations(arguments["x"], arguments["xdot"], arguments["tensions"])
    if which != "tensions":
        with pytest.raises(ValueError, match=message):
            robot.bias(arguments["x"], arguments["xdot"])
    if which == "x":
        with pytest.raises(ValueError, match=message):
            robot.structure_matrix(np.stack([arguments["x"] + 0.01, arguments["x"]]))


def test_a_zero_length_segment_in_the_plant_names_its_cable():
    """B5 on the pulley C2: the plant refuses the pose, naming cable 5 (never a NaN acceleration)."""
    plant = Plant(dual_stage("paper"))
    x = np.array([0.0, 1.6, 0.0, 0.0, 1.6, 0.0])
    with pytest.raises(ValueError, match="cable '5'.*zero length"):
        plant.derivative(0.0, np.r_[x, np.zeros(6)], np.full(6, 100.0))
    with pytest.raises(ValueError, match="wrong|shape"):
        plant.robot.accelerations(x[:5], np.zeros(6), np.full(6, 100.0))


def test_the_ship_state_of_sums_of_sinusoids_is_each_axis_and_its_derivatives():
    """One kernel call for the three axes gives each axis's own signal, and velocity and acceleration are
    the time derivatives of position and velocity (central differences)."""
    ship = ShipMotion.sinusoids(y=[(0.3, 1.3, 0.2), (0.1, 0.4)], z=[], psi=[(0.15, 1.1, 0.5), (0.05, 2.9),
                                                                           (0.02, 5.0, 1.0)])
    assert all(isinstance(signal, SinusoidSignal) for signal in ship.signals.values())
    h = 1e-5
    for t in (0.0, 0.37, 12.9):
        state = ship.state(t)
        for axis, (value, rate, acceleration) in zip(("y", "z", "psi"), (
                (state.position[0], state.velocity[0], state.acceleration[0]),
                (state.position[1], state.velocity[1], state.acceleration[1]),
                (state.angle, state.angular_velocity, state.angular_acceleration))):
            assert (value, rate, acceleration) == ship.signals[axis].evaluate(t)
        before, after = ship.state(t - h), ship.state(t + h)
        np.testing.assert_allclose((after.position - before.position) / (2 * h), state.velocity, atol=1e-9)
        np.testing.assert_allclose((after.velocity - before.velocity) / (2 * h), state.acceleration, atol=1e-9)
        assert (after.angular_velocity - before.angular_velocity) / (2 * h) == pytest.approx(
            state.angular_acceleration, abs=1e-9)
    assert ship.state(0.37).position[1] == 0.0
    # a recorded axis among sinusoids: every axis still its own signal's
    times = np.linspace(0.0, 2.0, 41)
    mixed = ShipMotion(ship.signals["y"], SplineSignal(times, np.sin(times), "z"), ship.signals["psi"])
    state = mixed.state(0.8)
    assert state.position[1] == mixed.signals["z"].evaluate(0.8)[0]
    assert state.angle == ship.state(0.8).angle


def test_sliding_mode_law_is_eqs_15_19_21_with_a_full_mass_matrix():
    """A non-diagonal M (so every sum of eqs. 19 and 21 has several terms) and a random subset of states."""
    rng = np.random.default_rng(24)
    n = 5
    regimes: set[bool] = set()
    for _ in range(20):
        A = rng.normal(size=(n, n))
        M = A @ A.T + n * np.eye(n)
        controlled = np.sort(rng.choice(n, size=4, replace=False))
        lambda_, eta, phi = rng.uniform(0.5, 5.0, n), rng.uniform(0.0, 1.0, n), rng.uniform(0.01, 0.2, n)
        law = SlidingModeLaw(M, controlled, lambda_, eta, phi)
        x, xdot, x_d, xdot_d, xddot_d, bound = (rng.normal(size=n) for _ in range(6))
        bound = np.abs(bound) * 50.0
        out = law.evaluate(x, xdot, x_d, xdot_d, xddot_d, bound)
        c = controlled
        sliding = (xdot - xdot_d)[c] + lambda_[c] * (x - x_d)[c]
        gains = np.abs(np.linalg.inv(M))[c] @ bound + eta[c]
        acceleration = xddot_d[c] - lambda_[c] * (xdot - xdot_d)[c] - gains * np.clip(sliding / phi[c], -1, 1)
        np.testing.assert_allclose(out.sliding, sliding, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(out.gains, gains, rtol=1e-13)
        np.testing.assert_allclose(out.force, M[np.ix_(c, c)] @ acceleration, rtol=1e-12, atol=1e-12)
        regimes.update(np.abs(sliding / phi[c]) > 1)
    assert regimes == {True, False}   # both the saturated and the linear part of sat() were met


def test_computed_bound_bounds_the_disturbance_over_the_ship_motion():
    """``|D_i(x, xdot, X_A(t))| <= Dbar_i(x, xdot)`` sampled over the motion, and tight for the paper's
    in-phase sea (the bound is attained to within a few per cent somewhere on the sampled states)."""
    robot = dual_stage("crane")
    ship = ShipMotion.paper()
    bounds = ShipMotionBounds.from_components(ship.components)
    bodies = body_coordinates(robot.dof_names)
    masses = robot.mass_diagonal
    zero = np.zeros(6)
    gravity = gravity_bound(robot.bias(zero, zero), bodies, bounds.angle, compensated=False)
    rng = np.random.default_rng(25)
    times = np.linspace(0.0, 4.0, 401)
    states = [ship.state(t) for t in times]
    ratios = []
    for _ in range(20):
        x = np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0]) + rng.uniform(-0.3, 0.3, 6)
        xdot = rng.normal(size=6) * 0.3
        bound = computed_bound(x, xdot, bodies, masses, bounds, gravity)
        worst = np.max(np.abs([robot.bias(x, xdot, state) for state in states]), axis=0)
        assert np.all(worst <= bound * (1 + 1e-12))
        ratios.append(worst / bound)
    assert np.max(ratios) > 0.97


_EVALUATIONS = """
import sys
import numpy as np
from taut.control.disturbance import ShipMotionBounds, body_coordinates, computed_bound, gravity_bound
from taut.control.sliding_mode import SlidingModeLaw
from taut.jit import COMPILED
from taut.robots import ShipMotion, ShipState, dual_stage, load_robot

rng = np.random.default_rng(26)
out = {}
ship = ShipMotion.sinusoids(y=[(0.3, 1.3, 0.2)], z=[(0.2, 1.7)], psi=[(0.15, 1.1, 0.5), (0.05, 2.9)])
for label, robot, nominal in (("crane", dual_stage("crane"), np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0])),
                              ("chain", load_robot(sys.argv[2]), np.array([0.0, 0.5, 0.0, 0.8, 1.0, 0.0, 1.5, 0.0]))):
    poses = nominal + 0.1 * rng.uniform(-1, 1, (40, robot.n_dof))
    velocities = rng.normal(size=(40, robot.n_dof))
    tensions = rng.uniform(10.0, 2000.0, (40, robot.n_cables))
    states = [ship.state(t) for t in rng.uniform(0.0, 20.0, 40)]
    out[label + "_W"] = robot.structure_matrix(poses)
    out[label + "_lengths"] = robot.lengths(poses)
    out[label + "_bias"] = np.array([robot.bias(x, v, s) for x, v, s in zip(poses, velocities, states)])
    out[label + "_xddot"] = np.array([robot.accelerations(x, v, t, s)
                                      for x, v, t, s in zip(poses, velocities, tensions, states)])
    out[label + "_ship"] = np.array([np.r_[s.position, s.velocity, s.acceleration, s.angle, s.angular_velocity,
                                           s.angular_acceleration] for s in states])
robot = dual_stage("crane")
bounds = ShipMotionBounds.from_components(ship.components)
bodies = body_coordinates(robot.dof_names)
gravity = gravity_bound(robot.bias(np.zeros(6), np.zeros(6)), bodies, bounds.angle, compensated=False)
law = SlidingModeLaw(np.diag(robot.mass_diagonal), [0, 1, 3, 4, 5], 2.0, 0.5, 0.05)
for k in range(20):
    x, xdot, x_d, xdot_d, xddot_d = (rng.normal(size=6) for _ in range(5))
    out[f"bound_{k}"] = computed_bound(x, xdot, bodies, robot.mass_diagonal, bounds, gravity)
    result = law.evaluate(x, xdot, x_d, xdot_d, xddot_d, out[f"bound_{k}"])
    out[f"law_{k}"] = np.concatenate([result.force, result.sliding, result.gains])
np.savez(sys.argv[1], **out)
"""


@pytest.mark.integration
@pytest.mark.skipif(not COMPILED, reason="compares the compiled kernels with themselves run as Python")
def test_compiled_and_python_kernels_agree_to_the_bit(tmp_path):
    """The same inputs through the compiled kernels and through the same code as Python (a subprocess with
    NUMBA_DISABLE_JIT=1): W, lengths, D, accelerations, the ship's state, the computed bound and eq. 21 are
    equal bit for bit (the C library's hypot and cos, BLAS's W T, in both)."""
    script = tmp_path / "evaluate.py"
    script.write_text(_EVALUATIONS)
    results = {}
    for mode, switch in (("compiled", "0"), ("python", "1")):
        target = tmp_path / f"{mode}.npz"
        done = subprocess.run([sys.executable, str(script), str(target), str(PULLEY_CHAIN)],
                              env={**os.environ, "NUMBA_DISABLE_JIT": switch}, capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        results[mode] = np.load(target)
    assert len(results["compiled"].files) == 50
    for key in results["compiled"].files:
        np.testing.assert_array_equal(results["compiled"][key], results["python"][key], err_msg=key)
