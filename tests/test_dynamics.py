"""Moving-frame dynamics, ship motion, plant and integrators."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from taut.errors import ConfigError
from taut.robots import PlanarRobot, ShipMotion, ShipState, dual_stage, load_robot
from taut.sim.integrators import advance_rk4, integrate_reference, integrate_rk4, rk4_step
from taut.sim.plant import Plant

X0 = np.array([0.35, 0.55, 0.1, 0.05, 1.6, -0.1])


def rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


# ------------------------------------------------- independent inertial model
def inertial_derivative(robot: PlanarRobot, ship: ShipMotion, tensions, t: float, q: np.ndarray) -> np.ndarray:
    """Newton-Euler of every body written directly in N, anchors moving with the ship.

    ``q = [r_k (2), theta_k]`` per body (positions and absolute angles in N)
    followed by their rates.  Shares only the data (points, masses) with the
    library, none of its kinematics.
    """
    n_bodies = len(robot.bodies)
    pos, vel = q[: 3 * n_bodies].reshape(n_bodies, 3), q[3 * n_bodies :].reshape(n_bodies, 3)
    state = ship.state(t)
    names = [b.name for b in robot.bodies]
    force = np.zeros((n_bodies, 2))
    moment = np.zeros(n_bodies)

    def node(body: str | None, point) -> tuple[int | None, np.ndarray, np.ndarray]:
        if body is None:  # on the ship
            return None, state.position + rot(state.angle) @ np.asarray(point), np.zeros(2)
        k = names.index(body)
        arm = rot(pos[k, 2]) @ np.asarray(point)
        return k, pos[k, :2] + arm, arm

    tension = tensions(t)
    for j, cable in enumerate(robot.cables):
        nodes = [node(None, cable.anchor)] + [node(p.body, p.point) for p in cable.points]
        for (ka, pa, arm_a), (kb, pb, arm_b) in itertools.pairwise(nodes):
            pull = tension[j] * (pb - pa) / np.linalg.norm(pb - pa)   # on a, towards b
            for k, f, arm in ((ka, pull, arm_a), (kb, -pull, arm_b)):
                if k is not None:
                    force[k] += f
                    moment[k] += arm[0] * f[1] - arm[1] * f[0]
    acc = np.zeros((n_bodies, 3))
    for k, body in enumerate(robot.bodies):
        acc[k, :2] = force[k] / body.mass + np.asarray(robot.gravity)
        acc[k, 2] = moment[k] / body.inertia
    return np.concatenate([vel.ravel(), acc.ravel()])


def to_inertial(state: ShipState, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    R, S = rot(state.angle), np.array([[0.0, -1.0], [1.0, 0.0]])
    pos, vel = [], []
    for k in range(len(x) // 3):
        p, pd = x[3 * k : 3 * k + 2], xdot[3 * k : 3 * k + 2]
        pos += list(state.position + R @ p) + [state.angle + x[3 * k + 2]]
        vel += list(state.velocity + state.angular_velocity * R @ S @ p + R @ pd)
        vel += [state.angular_velocity + xdot[3 * k + 2]]
    return np.array(pos + vel)


def from_inertial(state: ShipState, q: np.ndarray) -> np.ndarray:
    R = rot(state.angle)
    n = len(q) // 2
    return np.concatenate(
        [np.r_[R.T @ (q[k : k + 2] - state.position), q[k + 2] - state.angle] for k in range(0, n, 3)]
    )


@pytest.mark.parametrize("scenario", ["paper", "crane"])
def test_frame_a_model_matches_inertial_model(scenario: str) -> None:
    robot = dual_stage(scenario)
    # a livelier sea than the paper's, with phases, so every frame-A term matters
    ship = ShipMotion.sinusoids(y=[(0.3, 1.3, 0.2)], z=[(0.2, 1.7, -0.4)], psi=[(0.15, 1.1, 0.5), (0.05, 2.9)])
    W0 = robot.structure_matrix(X0)
    base = np.linalg.lstsq(W0, robot.bias(X0, np.zeros(6)), rcond=None)[0]
    tensions = lambda t: base * (1.0 + 0.1 * np.sin(2.0 * t + np.arange(6)))
    plant = Plant(robot, ship)
    xdot0 = np.array([0.05, -0.02, 0.1, 0.03, 0.01, -0.05])
    times = np.linspace(0.0, 1.5, 7)
    _, frame_a = integrate_reference(
        lambda t, y: plant.derivative(t, y, tensions(t)), (0.0, 1.5), np.r_[X0, xdot0], t_eval=times
    )
    q0 = to_inertial(ship.state(0.0), X0, xdot0)
    inertial = solve_ivp(
        lambda t, q: inertial_derivative(robot, ship, tensions, t, q),
        (0.0, 1.5), q0, method="DOP853", t_eval=times, rtol=1e-11, atol=1e-12,
    )
    assert inertial.success
    back = np.array([from_inertial(ship.state(t), q) for t, q in zip(times, inertial.y.T)])
    assert np.max(np.abs(frame_a[-1, :6] - X0)) > 0.05  # the bodies do move
    np.testing.assert_allclose(frame_a[:, :6], back, atol=1e-7)


def test_bias_terms_one_by_one() -> None:
    """Each ship term of D against the derivation, the Coriolis term with its factor 2."""
    robot = dual_stage("paper", g=0.0)
    x, xdot = X0, np.array([0.2, -0.3, 0.0, 0.1, 0.4, 0.0])
    p_b, pd_b = x[:2], xdot[:2]
    S = np.array([[0.0, -1.0], [1.0, 0.0]])
    spin = ShipState(np.zeros(2), 0.0, np.zeros(2), 0.7, np.zeros(2), 0.0)
    D = robot.bias(x, xdot, spin)
    np.testing.assert_allclose(D[:2], 100 * (2 * 0.7 * S @ pd_b - 0.7**2 * p_b))
    np.testing.assert_allclose(robot.bias(x, np.zeros(6), spin)[:2], -100 * 0.7**2 * p_b)
    angular = ShipState(np.zeros(2), 0.3, np.zeros(2), 0.0, np.array([1.0, -2.0]), 0.5)
    D = robot.bias(x, np.zeros(6), angular)
    np.testing.assert_allclose(D[:2], 100 * (rot(0.3).T @ [1.0, -2.0] + 0.5 * S @ p_b))
    assert D[2] == pytest.approx(33.67 * 0.5) and D[5] == pytest.approx(1150 * 0.5)


@pytest.mark.parametrize("sign", [1, -1])
def test_gravity_along_z_of_n_rotated_into_a(sign: int) -> None:
    robot = dual_stage("paper", gravity_sign=sign, g=9.81)
    D = robot.bias(X0, np.zeros(6), ShipState.still())
    np.testing.assert_allclose(D, [0, -sign * 981.0, 0, 0, -sign * 4905.0, 0])
    tilted = ShipState(np.zeros(2), 0.2, np.zeros(2), 0.0, np.zeros(2), 0.0)
    D = robot.bias(X0, np.zeros(6), tilted)
    np.testing.assert_allclose(D[:2], -100 * sign * 9.81 * np.array([np.sin(0.2), np.cos(0.2)]))


# ---------------------------------------------------------------- energy
PULLEY_CHAIN = Path(__file__).parent / "data" / "pulley_chain.toml"


@pytest.mark.parametrize("name", ["point_mass_4cable", "platform_3cable", "paper", "pulley_chain"])
def test_constant_tensions_conserve_energy(name: str) -> None:
    """No gravity, frame A fixed: kinetic energy gained = -sum T_i (l_i(t) - l_i(0))."""
    if name == "paper":
        robot, x0 = dual_stage("paper", g=0.0), X0
    elif name == "pulley_chain":   # several pulleys per cable, one on a point mass
        robot, x0 = load_robot(PULLEY_CHAIN), np.array([0.0, 0.5, 0.1, 0.8, 1.0, 0.05, 1.5, -0.1])
    else:
        robot = load_robot(name)
        x0 = np.r_[0.1, 1.0, 0.2][: robot.n_dof]
    robot = PlanarRobot(robot.bodies, robot.cables, gravity=(0.0, 0.0))
    tensions = np.linspace(20.0, 60.0, robot.n_cables) * (10 if name == "paper" else 1)
    plant = Plant(robot)
    M = robot.mass_matrix()
    y0 = np.r_[x0, 0.1 * np.ones(robot.n_dof)]
    _, states = integrate_reference(lambda t, y: plant.derivative(t, y, tensions), (0.0, 1.0), y0,
                                        t_eval=np.linspace(0, 1, 11))
    n = robot.n_dof
    kinetic = 0.5 * np.einsum("ki,ij,kj->k", states[:, n:], M, states[:, n:])
    work = -(robot.lengths(states[:, :n]) - robot.lengths(x0)) @ tensions
    assert np.max(np.abs(kinetic - kinetic[0])) > 1.0  # the cables do work
    np.testing.assert_allclose(kinetic - kinetic[0], work, atol=1e-7 * max(1.0, np.max(np.abs(work))))


# ------------------------------------------------------------- integrators
def test_rk4_converges_at_fourth_order() -> None:
    robot = dual_stage("crane")
    plant = Plant(robot, ShipMotion.paper())
    y0 = np.r_[0.35, 0.55, 0.0, 0.0, 1.6, 0.0, np.zeros(6)]
    balance = np.linalg.solve(robot.structure_matrix(y0[:6]), robot.bias(y0[:6], np.zeros(6)))
    tensions = 1.02 * balance
    _, reference = integrate_reference(lambda t, y: plant.derivative(t, y, tensions), (0.0, 2.0), y0, t_eval=[2.0])
    errors = []
    for dt in (0.02, 0.01):
        _, states, _ = integrate_rk4(plant.derivative, lambda t, y: tensions, 0.0, y0, dt, round(2.0 / dt))
        errors.append(np.max(np.abs(states[-1] - reference[-1])))
    assert np.max(np.abs(reference[-1, :6] - y0[:6])) > 0.01
    assert 12.0 < errors[0] / errors[1] < 22.0


def test_substeps_equal_finer_periods_with_held_input() -> None:
    fun = lambda t, y, u: np.array([y[1], -y[0] + u[0] * np.cos(t)])
    u = np.array([0.3])
    fine = advance_rk4(fun, 0.0, [1.0, 0.0], u, 0.1, substeps=4)
    steps = np.array([1.0, 0.0])
    for k in range(4):
        steps = rk4_step(lambda t, y: fun(t, y, u), 0.025 * k, steps, 0.025)
    np.testing.assert_allclose(fine, steps, rtol=0, atol=1e-15)
    exact = solve_ivp(lambda t, y: fun(t, y, u), (0, 0.1), [1.0, 0.0], rtol=1e-12, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(fine, exact, atol=1e-9)


def test_plant_uses_the_ship_state_of_each_time_asked() -> None:
    """Plant remembers the last ship state: repeated, new and earlier times, and a replaced ship."""
    robot = dual_stage("crane")
    plant = Plant(robot, ShipMotion.paper())
    xdot = np.array([0.05, -0.02, 0.1, 0.03, 0.01, -0.05])
    tensions = np.linspace(300.0, 900.0, 6)
    for t in (0.3, 0.3, 0.7, 0.3, 0.7):
        expected = np.r_[xdot, robot.accelerations(X0, xdot, tensions, plant.ship.state(t))]
        np.testing.assert_array_equal(plant.derivative(t, np.r_[X0, xdot], tensions), expected)
    moving = plant.derivative(0.7, np.r_[X0, xdot], tensions)
    plant.ship = ShipMotion.still()
    still = plant.derivative(0.7, np.r_[X0, xdot], tensions)
    np.testing.assert_array_equal(still[6:], robot.accelerations(X0, xdot, tensions, ShipState.still()))
    assert np.max(np.abs(still - moving)) > 1e-3


def test_plant_and_integrator_bad_input() -> None:
    plant = Plant(dual_stage("paper"))
    with pytest.raises(ValueError, match="shape \\(12,\\)"):
        plant.derivative(0.0, np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match="tensions"):
        plant.derivative(0.0, np.r_[X0, np.zeros(6)], [1.0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ConfigError, match="period"):
        advance_rk4(lambda t, y, u: y, 0.0, [1.0], [0.0], 0.0)
    with pytest.raises(ConfigError, match="substeps"):
        advance_rk4(lambda t, y, u: y, 0.0, [1.0], [0.0], 0.1, substeps=0)
    with pytest.raises(FloatingPointError):
        advance_rk4(lambda t, y, u: np.array([np.inf]), 0.0, [1.0], [0.0], 0.1)


# ------------------------------------------------------------- ship motion
def numeric_derivatives(ship: ShipMotion, t: float, h: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    pose = lambda s: np.r_[ship.state(s).position, ship.state(s).angle]
    rate = lambda s: np.r_[ship.state(s).velocity, ship.state(s).angular_velocity]
    return (pose(t + h) - pose(t - h)) / (2 * h), (rate(t + h) - rate(t - h)) / (2 * h)


def test_paper_ship_motion_and_components() -> None:
    ship = ShipMotion.paper()
    state = ship.state(1.0)
    np.testing.assert_allclose(state.position, 0.05 * np.sin(0.5 * np.pi))
    assert ship.components == {axis: [(0.05, 0.5 * np.pi, 0.0)] for axis in ("y", "z", "psi")}
    velocity, acceleration = numeric_derivatives(ship, 0.37)
    s = ship.state(0.37)
    np.testing.assert_allclose(velocity, np.r_[s.velocity, s.angular_velocity], atol=1e-8)
    np.testing.assert_allclose(acceleration, np.r_[s.acceleration, s.angular_acceleration], atol=1e-7)
    still = ShipMotion.still().state(3.0)
    assert still.angle == still.angular_velocity == still.angular_acceleration == 0.0
    assert not np.any(np.r_[still.position, still.velocity, still.acceleration])


def test_recorded_ship_motion_from_csv(tmp_path) -> None:
    times = np.linspace(0.0, 10.0, 501)
    path = tmp_path / "ship.csv"
    rows = ["t,y,z,psi"] + [f"{t},{0.1 * np.sin(t)},{0.2 * np.cos(0.5 * t)},{0.03 * np.sin(2 * t)}" for t in times]
    path.write_text("\n".join(rows) + "\n")
    ship = ShipMotion.from_csv(path)
    state = ship.state(4.321)
    np.testing.assert_allclose(state.velocity, [0.1 * np.cos(4.321), -0.1 * np.sin(0.5 * 4.321)], atol=1e-5)
    np.testing.assert_allclose(state.acceleration, [-0.1 * np.sin(4.321), -0.05 * np.cos(0.5 * 4.321)], atol=1e-3)
    assert state.angular_acceleration == pytest.approx(-0.12 * np.sin(2 * 4.321), abs=1e-3)
    with pytest.raises(ConfigError, match="recorded series"):
        _ = ship.components
    with pytest.raises(ConfigError, match="outside the record"):
        ship.state(11.0)
    path.write_text("t,y,z\n0,0,0\n")
    with pytest.raises(ConfigError, match="missing column"):
        ShipMotion.from_csv(path)
