"""Newton-Euler dynamics of spatial platforms and the Lie group RK4 that integrates them.

Every check is against physics or an independent formulation: the momentum balance of the rigid body
(dL/dt = F, dH_O/dt = tau_O, momenta from their definitions), the power balance, energy conservation under
constant tensions, an inertial-frame simulation of a moving base, solve_ivp, and the static wrench of
SpatialRobot (a separate implementation).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taut.errors import RobotModelError
from taut.robots import Pose, load_robot
from taut.robots.base_motion import BaseMotion
from taut.robots.pose import euler_xyz_motion
from taut.robots.spatial import SpatialRobot
from taut.robots.spatial_dynamics import MassProperties, Payload, SpatialDynamics
from taut.sim.integrators import integrate_reference, rk4_step
from taut.sim.plant import SpatialPlant

ROBOTS = ("cogiro", "ipanema3", "caroca")


def _without_gravity(robot: SpatialRobot) -> SpatialRobot:
    return SpatialRobot(robot.frame_anchors, robot.platform_anchors, robot.mass, robot.center_of_mass,
                        robot.inertia, robot.t_min, robot.t_max, gravity=(0.0, 0.0, 0.0), name=robot.name)


def _random_state(rng: np.random.Generator, centre=(0.0, 0.0, 2.0)) -> np.ndarray:
    position = np.asarray(centre) + rng.uniform(-0.5, 0.5, 3)
    quaternion = Rotation.from_rotvec(rng.uniform(-0.4, 0.4, 3)).as_quat()
    return np.concatenate([position, quaternion, rng.normal(0.0, 0.5, 3), rng.normal(0.0, 1.0, 3)])


def _momenta(body: MassProperties, position, rotation, twist) -> np.ndarray:
    """Linear momentum m v_G and angular momentum about the base origin, from their definitions."""
    lever = rotation @ body.center_of_mass
    velocity = twist[:3] + np.cross(twist[3:], lever)
    spin = rotation @ body.inertia @ rotation.T @ twist[3:]
    return np.concatenate([body.mass * velocity, np.cross(position + lever, body.mass * velocity) + spin])


def _kinetic_energy(body: MassProperties, rotation, twist) -> float:
    lever = rotation @ body.center_of_mass
    velocity = twist[:3] + np.cross(twist[3:], lever)
    return 0.5 * body.mass * velocity @ velocity + 0.5 * twist[3:] @ (rotation @ body.inertia @ rotation.T) @ twist[3:]


def _along(position, rotation, twist, acceleration, dt):
    """The state a time dt later to second order in dt (exact kinematics: p'' = a, R'' = [alpha]x R + [omega]x^2 R)."""
    return (position + dt * twist[:3] + 0.5 * dt**2 * acceleration[:3],
            Rotation.from_rotvec(dt * twist[3:] + 0.5 * dt**2 * acceleration[3:]).as_matrix() @ rotation,
            twist + dt * acceleration)


def _rate(quantity, position, rotation, twist, acceleration, h=2e-4):
    """d/dt of ``quantity(position, rotation, twist)`` along the motion: central differences at h and h/2,
    Richardson-extrapolated (both the difference and the second-order propagation err in even powers of h)."""
    def central(step):
        return (quantity(*_along(position, rotation, twist, acceleration, step))
                - quantity(*_along(position, rotation, twist, acceleration, -step))) / (2 * step)
    return (4 * central(h / 2) - central(h)) / 3


@pytest.mark.parametrize("name", ROBOTS)
def test_newton_euler_gives_the_rates_of_momentum_the_external_wrench_asks(name):
    """dL/dt = F + M g and dH_O/dt = tau_O (moments about the fixed base origin) at random states and tensions,
    by central differences of the momenta along the motion the model predicts."""
    robot = load_robot(name)
    dynamics = SpatialDynamics(robot)
    body, g = dynamics.body, robot.gravity
    rng = np.random.default_rng(7)
    for _ in range(5):
        state = _random_state(rng)
        position, rotation, twist = state[:3], Rotation.from_quat(state[3:7]).as_matrix(), state[7:]
        tensions = rng.uniform(100.0, 3000.0, robot.n_cables)
        wrench = robot.structure_matrix(Pose(position, rotation)) @ tensions
        acceleration = dynamics.accelerations(position, rotation, twist, wrench)
        rate = _rate(lambda *x: _momenta(body, *x), position, rotation, twist, acceleration)
        force = wrench[:3] + body.mass * g
        moment = wrench[3:] + np.cross(position, wrench[:3]) + np.cross(position + rotation @ body.center_of_mass,
                                                                         body.mass * g)
        expected = np.concatenate([force, moment])
        assert np.max(np.abs(rate - expected)) < 1e-8 * np.max(np.abs(expected))


@pytest.mark.parametrize("name", ROBOTS)
def test_kinetic_energy_changes_by_the_power_of_cable_and_gravity_wrenches(name):
    """dKE/dt = (W T) . xi + m g . v_G (the cable wrench about P does work on the twist of P)."""
    robot = load_robot(name)
    dynamics = SpatialDynamics(robot)
    body = dynamics.body
    rng = np.random.default_rng(11)
    for _ in range(5):
        state = _random_state(rng)
        position, rotation, twist = state[:3], Rotation.from_quat(state[3:7]).as_matrix(), state[7:]
        wrench = robot.structure_matrix(Pose(position, rotation)) @ rng.uniform(100.0, 3000.0, robot.n_cables)
        acceleration = dynamics.accelerations(position, rotation, twist, wrench)
        rate = _rate(lambda p, r, xi: _kinetic_energy(body, r, xi), position, rotation, twist, acceleration)
        velocity_g = twist[:3] + np.cross(twist[3:], rotation @ body.center_of_mass)
        power = wrench @ twist + body.mass * robot.gravity @ velocity_g
        assert abs(rate - power) < 1e-8 * (abs(wrench) @ abs(twist) + abs(power))


def test_forward_and_inverse_dynamics_are_one_model():
    """M (M^-1 (W T - b)) + b = W T, M symmetric positive definite, and b at rest with a payload is
    SpatialRobot.static_wrench (written separately, checked there against the potential energy)."""
    robot = load_robot("cogiro")
    dynamics = SpatialDynamics(robot)
    rng = np.random.default_rng(3)
    state = _random_state(rng)
    position, rotation, twist = state[:3], Rotation.from_quat(state[3:7]).as_matrix(), state[7:]
    wrench = rng.normal(0.0, 500.0, 6)
    acceleration = dynamics.accelerations(position, rotation, twist, wrench)
    assert np.allclose(dynamics.wrench(position, rotation, twist, acceleration), wrench, rtol=0, atol=1e-9)
    matrix = dynamics.mass_matrix(rotation)
    assert np.allclose(matrix @ acceleration + dynamics.bias(position, rotation, twist), wrench, rtol=0, atol=1e-9)
    assert np.allclose(matrix, matrix.T) and np.linalg.eigvalsh(matrix).min() > 0
    point = np.array([0.1, -0.2, -0.3])
    loaded = dynamics.with_body(Payload(40.0, point).body(dynamics.body))
    at_rest = loaded.bias(position, rotation, np.zeros(6))
    assert np.allclose(at_rest, robot.static_wrench(Pose(position, rotation), 40.0, point), rtol=1e-12, atol=1e-9)


def test_a_point_mass_adds_by_the_parallel_axis_theorem():
    """Platform plus payload = the inertia of their point masses about the joint centre of mass."""
    rng = np.random.default_rng(5)
    points = rng.normal(0.0, 0.5, (6, 3))          # a rigid body made of six point masses
    masses = rng.uniform(1.0, 5.0, 6)
    com = masses @ points / masses.sum()
    def inertia_about(centre, m, x):
        d = x - centre
        return sum(mi * (di @ di * np.eye(3) - np.outer(di, di)) for mi, di in zip(m, d))
    body = MassProperties(masses[:5].sum(), masses[:5] @ points[:5] / masses[:5].sum(),
                          inertia_about(masses[:5] @ points[:5] / masses[:5].sum(), masses[:5], points[:5]))
    combined = body.with_point_mass(masses[5], points[5])
    assert np.isclose(combined.mass, masses.sum())
    assert np.allclose(combined.center_of_mass, com)
    assert np.allclose(combined.inertia, inertia_about(com, masses, points), atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["cogiro", "ipanema3"])
def test_constant_tensions_without_gravity_conserve_kinetic_plus_cable_energy(name):
    """With T held and no gravity the cables are springs of constant force: KE + sum T_i l_i is conserved,
    i.e. KE(t) - KE(0) = -sum T_i (l_i(t) - l_i(0)), to the integrator's error (2 s at 1 ms steps)."""
    robot = _without_gravity(load_robot(name))
    plant = SpatialPlant(robot)
    rng = np.random.default_rng(2)
    state = _random_state(rng, centre=(0.0, 0.0, 1.5))
    tensions = rng.uniform(200.0, 800.0, robot.n_cables)
    body = plant.dynamics.body

    def energy(y):
        rotation = Rotation.from_quat(y[3:7]).as_matrix()
        return _kinetic_energy(body, rotation, y[7:]), tensions @ robot.lengths(Pose(y[:3], rotation))

    kinetic0, cable0 = energy(state)
    y = state
    for k in range(2000):
        y = plant.advance(k * 1e-3, y, tensions, 1e-3, 1)
    kinetic, cable = energy(y)
    assert abs(kinetic - kinetic0) > 1.0                       # the platform did move and gain energy
    assert abs((kinetic - kinetic0) + (cable - cable0)) < 1e-9 * cable0


@pytest.mark.slow
def test_attitude_stays_on_so3_over_a_long_run_where_rk4_in_r4_drifts():
    """5000 steps of a tumbling platform (about 9 turns): the Lie group RK4 keeps R^T R = I and det R = 1 to
    1e-12; classical RK4 on the quaternion as a vector in R^4 leaves the unit sphere by two orders of magnitude more."""
    robot = _without_gravity(load_robot("ipanema3"))
    plant = SpatialPlant(robot)
    state = np.concatenate([[0.0, 0.0, 1.0], Rotation.from_rotvec([0.2, -0.1, 0.3]).as_quat(),
                            [0.0, 0.0, 0.0], [4.0, -6.0, 8.0]])
    tensions = np.zeros(robot.n_cables)          # free tumbling: the gyroscopic term alone turns the axis
    lie, vector = state.copy(), state.copy()
    worst_orthogonality = worst_determinant = 0.0
    h = 2e-3
    for k in range(5000):
        lie = plant.advance(k * h, lie, tensions, h, 1)
        vector = rk4_step(lambda t, y: plant.derivative(t, y, tensions), k * h, vector, h)
        rotation = Rotation.from_quat(lie[3:7]).as_matrix()
        worst_orthogonality = max(worst_orthogonality, float(np.abs(rotation.T @ rotation - np.eye(3)).max()))
        worst_determinant = max(worst_determinant, abs(float(np.linalg.det(rotation)) - 1.0))
    turns = np.linalg.norm(state[10:]) * 5000 * h / (2 * np.pi)
    assert turns > 8
    assert worst_orthogonality < 1e-12 and worst_determinant < 1e-12
    assert abs(np.linalg.norm(lie[3:7]) - 1.0) < 1e-12
    assert abs(np.linalg.norm(vector[3:7]) - 1.0) > 1e-10


@pytest.mark.parametrize("moving", [False, True])
def test_lie_group_rk4_converges_at_fourth_order_to_solve_ivp(moving):
    """Errors of the spatial plant's RK4 against DOP853 (rtol 1e-12) at h and h/2: ratio about 2^4 = 16,
    with gravity, a centre-of-mass offset, held tensions, and (moving) a 6-DOF base motion."""
    robot = load_robot("cogiro")
    base = BaseMotion.sinusoids(x=[(0.2, 1.1)], z=[(0.1, 1.7)], roll=[(0.1, 0.9)], yaw=[(0.2, 1.3, 0.5)]) \
        if moving else None
    plant = SpatialPlant(robot, base)
    rng = np.random.default_rng(4)
    state = _random_state(rng)
    tensions = rng.uniform(200.0, 1500.0, robot.n_cables)
    end = 0.5
    _, reference = integrate_reference(lambda t, y: plant.derivative(t, y, tensions), (0.0, end), state,
                                       t_eval=[end], rtol=1e-12, atol=1e-13)
    reference = reference[-1]

    def error(steps):
        h, y = end / steps, state
        for k in range(steps):
            y = plant.advance(k * h, y, tensions, h, 1)
        turn = (Rotation.from_quat(y[3:7]) * Rotation.from_quat(reference[3:7]).inv()).magnitude()
        return np.linalg.norm(y[:3] - reference[:3]) + turn + np.linalg.norm(y[7:] - reference[7:])

    coarse, fine = error(25), error(50)
    assert coarse > 1e-9                          # far above the reference's own error
    assert 14.0 < coarse / fine < 18.0


@pytest.mark.slow
def test_moving_base_model_matches_an_inertial_frame_simulation():
    """The base-frame model on a 6-DOF moving base (fictitious forces, rotated gravity) against the platform
    integrated in the inertial frame with the frame anchors carried by the base: same pose after 1 s."""
    robot = load_robot("ipanema3")
    base = BaseMotion.sinusoids(x=[(0.3, 1.1)], y=[(0.2, 0.7, 0.3)], z=[(0.25, 1.3)], roll=[(0.2, 0.9)],
                                pitch=[(0.15, 1.4, 1.0)], yaw=[(0.3, 0.6)])
    plant = SpatialPlant(robot, base)
    rng = np.random.default_rng(9)
    state = _random_state(rng, centre=(0.0, 0.0, 1.0))
    tensions = rng.uniform(200.0, 600.0, robot.n_cables)
    end = 1.0
    _, relative = integrate_reference(lambda t, y: plant.derivative(t, y, tensions), (0.0, end), state,
                                      t_eval=[end], rtol=1e-12, atol=1e-13)

    def inertial(t, y):
        b = base.state(t)
        carried = SpatialRobot(b.position + robot.frame_anchors @ b.rotation.T, robot.platform_anchors, robot.mass,
                               robot.center_of_mass, robot.inertia, gravity=robot.gravity)
        return SpatialDynamics(carried).state_derivative(y, tensions)

    b0 = base.state(0.0)
    position = b0.position + b0.rotation @ state[:3]
    rotation = b0.rotation @ Rotation.from_quat(state[3:7]).as_matrix()
    velocity = b0.velocity + np.cross(b0.angular_velocity, b0.rotation @ state[:3]) + b0.rotation @ state[7:10]
    omega = b0.angular_velocity + b0.rotation @ state[10:13]
    start = np.concatenate([position, Rotation.from_matrix(rotation).as_quat(), velocity, omega])
    _, absolute = integrate_reference(inertial, (0.0, end), start, t_eval=[end], rtol=1e-12, atol=1e-13)
    b1 = base.state(end)
    assert np.linalg.norm(relative[-1, :3] - state[:3]) > 0.2          # it moved
    assert np.allclose(b1.rotation.T @ (absolute[-1, :3] - b1.position), relative[-1, :3], rtol=0, atol=1e-9)
    back = Rotation.from_matrix(b1.rotation.T @ Rotation.from_quat(absolute[-1, 3:7]).as_matrix())
    assert (back * Rotation.from_quat(relative[-1, 3:7]).inv()).magnitude() < 1e-9


def test_euler_xyz_rates_give_the_angular_velocity_and_acceleration():
    """omega = vee(R' R^T) and omega' by central differences of R(t) = Rx(a(t)) Ry(b(t)) Rz(c(t))."""
    def angles(t):
        return (np.array([0.3 * np.sin(t), 0.5 * np.cos(0.7 * t), 0.2 * t * t]),
                np.array([0.3 * np.cos(t), -0.35 * np.sin(0.7 * t), 0.4 * t]),
                np.array([-0.3 * np.sin(t), -0.245 * np.cos(0.7 * t), 0.4]))
    t, h = 0.7, 1e-5
    rotation, omega, omega_dot = euler_xyz_motion(*angles(t))
    after, before = euler_xyz_motion(*angles(t + h)), euler_xyz_motion(*angles(t - h))
    spin = (after[0] - before[0]) / (2 * h) @ rotation.T
    assert np.allclose([spin[2, 1], spin[0, 2], spin[1, 0]], omega, atol=1e-9)
    assert np.allclose((after[1] - before[1]) / (2 * h), omega_dot, atol=1e-8)


def test_dynamics_refuse_a_robot_without_inertia():
    robot = load_robot("cogiro")
    bare = SpatialRobot(robot.frame_anchors, robot.platform_anchors, robot.mass, name="bare")
    with pytest.raises(RobotModelError, match="robot 'bare' has no inertia"):
        SpatialDynamics(bare)
    with pytest.raises(RobotModelError, match="mass must be >= 0 kg"):
        MassProperties.of(robot).with_point_mass(-1.0)
