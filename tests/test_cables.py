"""Cable models: Irvine's elastic catenary against its limits (inextensible catenary, straight elastic cable) and
an independent shooting solve of the cable's ODE; forces, stiffness and structure matrix against finite
differences of the potential energy; sag limits; the fixed point of the sagging allocation; the elasto-geometric
statics of CoGiRo; the [cable] settings."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, root
from scipy.spatial.transform import Rotation

from taut.cables import CableProperties, ElasticCable, IdealCable, SaggingCable
from taut.errors import CableModelError, RobotModelError
from taut.io import packaged_path, read_toml
from taut.robots import Pose, SpatialRobot, load_robot
from taut.robots.elastostatics import deflection, platform_stiffness, potential_energy
from taut.robots.loader import robot_from_dict
from taut.tasks import STATICS_RTOL, statics_at

#: CoGiRo's cable: 0.1 kg/m under 9.81 m/s^2, EA = 1.2566e6 N (taut/data/cogiro.toml).
WEIGHT, EA = 0.981, 1.2566e6

#: Anchors and platform ends of cables of CoGiRo's size: rising, falling, steep, nearly horizontal.
ANCHORS = np.array([[7.2, 5.4, 5.4], [-7.4, 5.1, 5.4], [0.3, 0.2, 5.5], [-7.0, -5.0, 1.01]])
ENDS = np.array([[0.5, 0.3, 2.5], [0.2, -0.4, 4.9], [0.1, 0.0, 1.0], [0.4, 0.3, 1.0]])
TENSIONS = np.array([800.0, 300.0, 1500.0, 150.0])


def home() -> Pose:
    return Pose([0.0, 0.0, 2.5], np.eye(3))


def derivative(function, step: float) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Five-point central difference of ``function(t)`` at 0: truncation O(step^4), rounding ~1.5 eps |f| / step."""
    return (8.0 * (function(step) - function(-step)) - (function(2 * step) - function(-2 * step))) / (12.0 * step)


def shoot(a: np.ndarray, b: np.ndarray, length: float, weight: float, stiffness: float,
          guess: np.ndarray) -> np.ndarray:
    """The force on ``b`` (3,) found by shooting: integrate the cable's equilibrium ODE from ``b`` and match ``a``.

    The tension vector at unstrained arc length ``s`` is ``F_b + w s up`` (equilibrium of ``[0, s]``) and the
    tangent ``dr/ds = tau / |tau| (1 + |tau| / EA)``; scipy's DOP853 integrates ``r(s)`` and scipy.optimize.root
    finds the horizontal and vertical components of ``F_b`` that land ``r(L0)`` on ``a``.  No formula of
    taut.cables is used.  Error: the integrator's 1e-13 relative tolerance and the 1e-11 m landing error move
    the force by at most the cable's stiffness (~1e5 N/m) times 1e-11 m = 1e-6 N, 1e-9 of the 150-1500 N
    tensions.
    """
    span = a - b
    up = np.array([0.0, 0.0, 1.0])
    e_h = (span - span[2] * up) / np.linalg.norm(span - span[2] * up)

    def landing(components: np.ndarray) -> np.ndarray:
        H, V = components

        def tangent(s: float, r: np.ndarray) -> np.ndarray:
            tau = H * e_h + (V + weight * s) * up
            size = np.linalg.norm(tau)
            return tau / size * (1.0 + size / stiffness)

        end = solve_ivp(tangent, (0.0, length), np.zeros(3), method="DOP853", rtol=1e-13, atol=1e-15).y[:, -1]
        return np.array([end @ e_h, end[2]]) - np.array([span @ e_h, span[2]])

    solution = root(landing, guess, method="hybr", options={"xtol": 1e-13})
    assert np.abs(landing(solution.x)).max() <= 1e-11, solution.message    # lands on a within 1e-11 m
    return solution.x[0] * e_h + solution.x[1] * up


def test_catenary_forces_match_an_independent_shooting_solve_to_1e_9() -> None:
    cable = SaggingCable(WEIGHT, EA)
    lengths = cable.unstrained_length(ANCHORS, ENDS, TENSIONS)
    forces = cable.end_forces(ANCHORS, ENDS, lengths)[0]
    for a, b, length, force in zip(ANCHORS, ENDS, lengths, forces):
        span = a - b
        horizontal = np.linalg.norm(span[:2])
        guess = np.array([force[:2] @ span[:2] / horizontal, force[2]]) * 1.01   # a start 1 % off
        shot = shoot(a, b, length, WEIGHT, EA, guess)
        assert np.abs(shot - force).max() <= 1e-9 * np.linalg.norm(force)
    # and the tension asked for is the tension found
    np.testing.assert_allclose(np.linalg.norm(forces, axis=1), TENSIONS, rtol=1e-10)


def test_inextensible_limit_is_the_classical_catenary() -> None:
    """Level supports X apart: a catenary of horizontal force H has length (2H/w) sinh(wX/2H) and sag
    (H/w)(cosh(wX/2H) - 1) at mid-span.  With EA = 1e18 N the stretch H L0 / EA is 2.4e-14 m, 3e-10 of the
    smallest slack here (L0 - X = 7e-5 m for H = 2000 N), so H agrees to 1e-8."""
    w, X = 2.0, 12.0
    a, b = np.array([X, 0.0, 3.0]), np.array([0.0, 0.0, 3.0])
    cable = SaggingCable(w, 1e18)
    for H in (50.0, 200.0, 2000.0):
        length = 2.0 * H / w * np.sinh(w * X / (2.0 * H))
        force = cable.end_forces(a, b, length)[0]
        np.testing.assert_allclose(force[0], H, rtol=1e-8)
        np.testing.assert_allclose(force[2], -w * length / 2.0, rtol=1e-8)     # half the weight, downwards at b
        tension = np.linalg.norm(force)
        np.testing.assert_allclose(cable.sag(a, b, tension), H / w * (np.cosh(w * X / (2.0 * H)) - 1.0),
                                   rtol=1e-7)


def test_irvine_converges_to_the_inextensible_catenary_like_one_over_ea() -> None:
    """At a given tension the unstrained length falls short of the inextensible one by int T ds / EA and the
    direction at b moves with it: both first order in 1/EA."""
    rigid = SaggingCable(WEIGHT, 1e18)
    length, direction = rigid.unstrained_length(ANCHORS, ENDS, TENSIONS), rigid.direction(ANCHORS, ENDS, TENSIONS)
    shortfall, turn = [], []
    for stiffness in (1e7, 1e8):
        cable = SaggingCable(WEIGHT, stiffness)
        shortfall.append(length - cable.unstrained_length(ANCHORS, ENDS, TENSIONS))
        turn.append(np.abs(cable.direction(ANCHORS, ENDS, TENSIONS) - direction).max())
    np.testing.assert_allclose(shortfall[0] / shortfall[1], 10.0, rtol=0.01)
    assert np.all(shortfall[1] > 0.0)
    assert 9.0 < turn[0] / turn[1] < 11.0
    # and the shortfall is the cable's mean tension times its length over EA
    np.testing.assert_allclose(shortfall[1], TENSIONS * length / 1e8, rtol=0.1)


def test_weightless_limit_is_the_straight_elastic_cable() -> None:
    straight = ElasticCable(EA)
    lengths = straight.unstrained_length(ANCHORS, ENDS, TENSIONS)
    expected = straight.end_forces(ANCHORS, ENDS, lengths)[0]
    # Hooke's law along the chord: l = L0 (1 + T / EA), the force T (a - b) / l
    chord = np.linalg.norm(ANCHORS - ENDS, axis=1)
    np.testing.assert_allclose(lengths, chord / (1.0 + TENSIONS / EA), rtol=1e-14)
    np.testing.assert_allclose(expected, TENSIONS[:, None] * (ANCHORS - ENDS) / chord[:, None], rtol=1e-12)
    errors = []
    for weight in (1e-2, 1e-4, 1e-12):
        forces = SaggingCable(weight, EA).end_forces(ANCHORS, ENDS, lengths)[0]
        errors.append(np.abs(forces - expected).max())
    assert 80.0 < errors[0] / errors[1] < 120.0         # first order in w
    assert errors[2] <= 1e-9 * TENSIONS.max()            # no cancellation as w -> 0
    np.testing.assert_allclose(SaggingCable(1e-12, EA).end_stiffness(ANCHORS, ENDS, lengths),
                               straight.end_stiffness(ANCHORS, ENDS, lengths), rtol=1e-8, atol=1e-6)


@pytest.mark.parametrize("cable", [SaggingCable(WEIGHT, EA), ElasticCable(EA)], ids=["sagging", "elastic"])
def test_forces_and_stiffness_are_derivatives_of_the_potential_energy(cable: SaggingCable | ElasticCable) -> None:
    """Five-point differences of the energy, step h = 3e-5 m.  Rounding: the energy's closed form cancels terms
    of size T L0 / 2, so it carries ~10 eps T L0 ~ 3e-11 J (T = 1500 N, L0 = 9 m) and the difference
    ~1.5 x 3e-11 / h ~ 2e-6 N at worst; truncation h^4 U^(5) / 30 is below 1e-7 N here (the sagging cable's
    stiffness varies on the scale T / K ~ 1-5 mm, which is why the step stays small).  The check is atol = 1e-8
    of the largest tension, 1.5e-5 N, seven times the worst rounding.  The stiffness from
    differences of the forces (same stencil and step): rounding 1.5 eps |f| / h ~ 1e-8 N/m, truncation well
    below 1e-7 of |K| ~ 1e5 N/m."""
    lengths = cable.unstrained_length(ANCHORS, ENDS, TENSIONS)
    force_on_b, force_on_a = cable.end_forces(ANCHORS, ENDS, lengths)
    stiffness = cable.end_stiffness(ANCHORS, ENDS, lengths)
    h = 3e-5
    for k, e in enumerate(np.eye(3)):
        on_b = derivative(lambda t, e=e: cable.potential_energy(ANCHORS, ENDS + t * e, lengths), h)
        np.testing.assert_allclose(-on_b, force_on_b[:, k], rtol=0, atol=1e-8 * TENSIONS.max())
        on_a = derivative(lambda t, e=e: cable.potential_energy(ANCHORS + t * e, ENDS, lengths), h)
        np.testing.assert_allclose(-on_a, force_on_a[:, k], rtol=0, atol=1e-8 * TENSIONS.max())
        column = -derivative(lambda t, e=e: cable.end_forces(ANCHORS, ENDS + t * e, lengths)[0], h)
        np.testing.assert_allclose(stiffness[:, :, k], column, rtol=0, atol=1e-7 * np.abs(stiffness).max())
    # the cable is in equilibrium: the ends' forces balance its weight
    np.testing.assert_allclose(force_on_b + force_on_a, -cable.weight_per_length * lengths[:, None] * cable.up,
                               atol=1e-9)


def test_sagging_structure_matrix_is_the_gradient_of_each_cables_energy() -> None:
    """W's force rows at tensions T are -grad_b U_i / |grad_b U_i| with the unstrained lengths that give T;
    its moment rows the lever's cross product (five-point differences, h = 3e-5 m; error analysis of the previous
    test: below 2e-6 N on 250-900 N, so 1e-8 relative holds)."""
    robot = load_robot("cogiro").with_cable_model("sagging")
    pose = Pose([1.0, -0.5, 2.0], Rotation.from_rotvec([0.05, -0.1, 0.2]).as_matrix())
    tensions = np.array([400.0, 250.0, 900.0, 500.0, 300.0, 700.0, 450.0, 600.0])
    W = robot.structure_matrix(pose, tensions)
    ends = robot.anchor_points(pose)
    model = robot.cable_model
    lengths = model.unstrained_length(robot.frame_anchors, ends, tensions)
    gradient = np.stack([derivative(lambda t, e=e: model.potential_energy(robot.frame_anchors, ends + t * e,
                                                                          lengths), 3e-5) for e in np.eye(3)], axis=1)
    np.testing.assert_allclose(np.linalg.norm(gradient, axis=1), tensions, rtol=1e-8)
    unit = -gradient / np.linalg.norm(gradient, axis=1)[:, None]
    np.testing.assert_allclose(W[:3].T, unit, atol=1e-8)
    np.testing.assert_allclose(W[3:].T, np.cross(ends - pose.position, unit), atol=1e-8)
    # the direction leaves the chord, below it, by about half the cable's weight over its tension
    chord = robot.structure_matrix(pose)
    drop = chord[2] - W[2]
    assert np.all(drop > 0.0)
    weights = WEIGHT * robot.lengths(pose)
    np.testing.assert_allclose(drop, 0.5 * weights / tensions * np.hypot(chord[0], chord[1]) ** 2, rtol=0.05)
    # a cable without tension keeps its chord (its column multiplies zero); the others do not move
    slack = tensions.copy()
    slack[3] = 0.0
    mixed = robot.structure_matrix(pose, slack)
    np.testing.assert_array_equal(mixed[:, 3], chord[:, 3])
    np.testing.assert_array_equal(np.delete(mixed, 3, axis=1), np.delete(W, 3, axis=1))


def test_sag_limit_tension_gives_the_limit_and_more_tension_less_sag() -> None:
    cable = SaggingCable(WEIGHT, EA)
    limits = np.array([0.005, 0.02, 0.002, 0.01])
    tensions = cable.minimum_tension(ANCHORS, ENDS, limits)
    np.testing.assert_allclose(cable.sag(ANCHORS, ENDS, tensions), limits, rtol=1e-9)
    assert np.all(cable.sag(ANCHORS, ENDS, tensions * 1.1) < limits)
    # the parabola: sag ~ w X^2 / (8 H) while the sag is small against the span
    span = ANCHORS - ENDS
    X = np.linalg.norm(span[:, :2], axis=1)
    H = tensions * X / np.linalg.norm(span, axis=1)
    np.testing.assert_allclose(limits, WEIGHT * X ** 2 / (8.0 * H), rtol=0.05)
    # one cable alone (the scalar secant) agrees with the batch
    np.testing.assert_allclose(cable.minimum_tension(ANCHORS[1], ENDS[1], limits[1]), tensions[1], rtol=1e-10)


def test_vertical_cable_is_solved_in_closed_form() -> None:
    cable = SaggingCable(WEIGHT, EA)
    a, b = np.array([1.0, 2.0, 5.0]), np.array([1.0, 2.0, 1.0])
    length = cable.unstrained_length(a, b, 600.0)
    # a vertical cable stretches by (T_b L0 + w L0^2 / 2) / EA
    np.testing.assert_allclose(length + (600.0 * length + 0.5 * WEIGHT * length ** 2) / EA, 4.0, rtol=1e-14)
    np.testing.assert_allclose(cable.end_forces(a, b, length)[0], [0.0, 0.0, 600.0], rtol=1e-12)
    assert cable.sag(a, b, 600.0) == 0.0


def test_statics_of_sagging_cogiro_is_a_consistent_fixed_point() -> None:
    robot = load_robot("cogiro").with_cable_model("sagging")
    pose = home()
    statics = statics_at(robot, pose)
    assert statics.allocation.usable and statics.converged and 2 <= statics.iterations <= 20
    wrench = robot.static_wrench(pose)
    assert statics.residual <= 1e-6
    # independent of the directions: the cables of those unstrained lengths, by their end forces, hold the platform
    ends = robot.anchor_points(pose)
    forces = robot.cable_model.end_forces(robot.frame_anchors, ends, statics.unstrained_lengths)[0]
    held = np.concatenate([forces.sum(axis=0), np.cross(ends - pose.position, forces).sum(axis=0)])
    np.testing.assert_allclose(held, wrench, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(forces, axis=1), statics.tensions, rtol=1e-9)
    assert np.all(statics.tensions >= robot.t_min - 1e-9)
    # straight cables: one allocation, the chords
    ideal = statics_at(load_robot("cogiro"), pose)
    assert ideal.iterations == 1 and ideal.converged
    assert np.all(statics.tensions > ideal.tensions)     # the cables carry part of their own weight too
    assert STATICS_RTOL > 0


def test_sag_limit_raises_the_lower_limits_to_keep_the_sag() -> None:
    data = read_toml(packaged_path("data", "cogiro.toml"))
    data["cable"] |= {"model": "sagging", "sag_limit": 0.025}
    robot = robot_from_dict(data)
    statics = statics_at(robot, home())
    assert statics.allocation.usable and statics.converged
    assert np.all(statics.sag <= 0.025 * (1 + 1e-6))
    assert np.any(statics.t_min > robot.t_min)
    free = statics_at(robot.with_cable_model("sagging"), home())   # with_model keeps sag_limit for "sagging"
    assert np.allclose(free.t_min, statics.t_min)
    # a limit the suspended platform cannot afford: every cable above 450 N leaves no feasible tensions
    data["cable"]["sag_limit"] = 0.015
    strict = statics_at(robot_from_dict(data), home())
    assert not strict.allocation.usable and np.all(strict.t_min > 450.0)


def test_platform_stiffness_is_the_hessian_of_the_potential_energy_at_equilibrium() -> None:
    """At the equilibrium of gravity (the allocated tensions), K is symmetric and equals the Hessian of U in
    (dp, dtheta), R = exp([dtheta]) R0.  Central second differences with h = 3e-5, extrapolated (4 D(h) -
    D(2h)) / 3 to truncation O(h^4): the sagging cables' stiffness varies on a scale of millimetres (T / K), so
    plain differences need h below 1e-5 and then meet rounding; here rounding is eps |U| / h^2 ~ 2e-16 x 2.3e3 J
    / 1e-9 ~ 5e-4 N/m and the truncation measured below 1e-8 of |K| ~ 6e5 N/m; 1e-7 of max |K| holds both."""
    for model in ("elastic", "sagging"):
        robot = load_robot("cogiro").with_cable_model(model)
        pose = Pose([0.8, -0.6, 2.2], Rotation.from_rotvec([0.0, 0.05, 0.1]).as_matrix())
        statics = statics_at(robot, pose)
        stiffness = platform_stiffness(robot, pose, statics.tensions)
        K = stiffness.matrix
        assert np.abs(K - K.T).max() <= 1e-8 * np.abs(K).max()
        np.testing.assert_allclose(stiffness.elastic + stiffness.geometric, K)
        extrapolated = (4.0 * energy_hessian(robot, pose, statics.unstrained_lengths, 3e-5)
                        - energy_hessian(robot, pose, statics.unstrained_lengths, 6e-5)) / 3.0
        np.testing.assert_allclose(extrapolated, K, rtol=0, atol=1e-7 * np.abs(K).max())
        assert stiffness.smallest > 0 and abs(np.linalg.norm(stiffness.smallest_direction) - 1) < 1e-12


def energy_hessian(robot: SpatialRobot, pose: Pose, lengths: np.ndarray, h: float) -> np.ndarray:
    """Central second differences of the potential energy in (dp, dtheta), R = exp([dtheta]) R0."""
    def energy(x: np.ndarray) -> float:
        moved = Pose(pose.position + x[:3], (Rotation.from_rotvec(x[3:]) * Rotation.from_matrix(
            pose.rotation)).as_matrix())
        return potential_energy(robot, moved, lengths)

    eye = np.eye(6)
    return np.array([[(energy(h * (eye[i] + eye[j])) - energy(h * (eye[i] - eye[j]))
                       - energy(h * (eye[j] - eye[i])) + energy(-h * (eye[i] + eye[j]))) / (4 * h * h)
                      for j in range(6)] for i in range(6)])


@pytest.mark.parametrize("model", ["elastic", "sagging"])
def test_deflection_under_a_load_is_an_equilibrium_and_first_order_is_k_inverse(model: str) -> None:
    robot = load_robot("cogiro").with_cable_model(model)
    pose = home()
    statics = statics_at(robot, pose)
    load = np.array([30.0, -20.0, -98.1])
    moved = deflection(robot, pose, statics.tensions, load, [0.1, 0.0, 0.5])
    # the loaded pose is stationary for the potential energy with the load (central differences, h = 1e-6:
    # rounding 2e-16 x 1e3 J / 1e-6 ~ 2e-7 N against a 105 N load)
    lengths = moved.unstrained_lengths
    base = Rotation.from_matrix(moved.loaded.rotation)
    for k in range(6):
        x = np.zeros(6)
        x[k] = 1e-6
        energies = [potential_energy(robot, Pose(moved.loaded.position + s * x[:3],
                                                 (Rotation.from_rotvec(s * x[3:]) * base).as_matrix()),
                                     lengths, load=load, load_point=[0.1, 0.0, 0.5]) for s in (1, -1)]
        assert abs(energies[0] - energies[1]) / 2e-6 <= 1e-5 * np.linalg.norm(load)
    # small loads move the platform by K^-1 times the load's wrench (the error is second order in the load)
    np.testing.assert_allclose(np.concatenate([moved.displacement, moved.rotation]), moved.linear,
                               atol=0.02 * np.abs(moved.linear).max())
    assert moved.displacement[2] < 0.0


def test_ideal_cables_have_no_length_law_and_bad_input_names_the_argument() -> None:
    with pytest.raises(CableModelError, match="inextensible"):
        IdealCable().end_forces(ANCHORS, ENDS, 5.0)
    with pytest.raises(CableModelError, match="ideal cables are rigid"):
        platform_stiffness(load_robot("cogiro"), home(), np.full(8, 400.0))
    with pytest.raises(CableModelError, match="coincide"):
        SaggingCable(WEIGHT, EA).end_forces(ENDS, ENDS, 1.0)
    with pytest.raises(CableModelError, match="tension_at_b must be > 0"):
        SaggingCable(WEIGHT, EA).unstrained_length(ANCHORS, ENDS, 0.0)
    with pytest.raises(CableModelError, match="weight_per_length"):
        SaggingCable(-1.0, EA)
    with pytest.raises(RobotModelError, match="tensions must have shape"):
        load_robot("cogiro").with_cable_model("sagging").structure_matrix(home(), np.ones(3))


@pytest.mark.parametrize(("table", "message"), [
    ({"model": "sagging", "axial_stiffness": 1e6, "source": "x"}, "needs mass_per_length"),
    ({"model": "elastic", "axial_stiffness": 1e6}, "source"),
    ({"model": "elastic", "axial_stiffness": "1e6", "source": "x"}, "cable.axial_stiffness"),
    ({"model": "elastic", "axial_stiffness": -1.0, "source": "x"}, "cable.axial_stiffness"),
    ({"model": "elastic", "axial_stiffness": 1e6, "source": "x", "diameter": 4}, "cable.diameter"),
    ({"model": "elastic", "axial_stiffness": 1e6, "source": "x", "sag_limit": 0.1}, "sag_limit applies"),
    ({"model": "stiff"}, "cable.model"),
])
def test_cable_table_is_strict_and_names_the_key(table: dict, message: str) -> None:
    data = read_toml(packaged_path("data", "cogiro.toml"))
    data["cable"] = table
    with pytest.raises(RobotModelError, match=message):
        robot_from_dict(data)
    with pytest.raises(CableModelError, match="needs axial_stiffness"):
        CableProperties().with_model("elastic")


def test_cogiro_elastic_and_sagging_at_home_reproduce_the_documented_figures() -> None:
    """docs/cables.md quotes these at home (0, 0, 2.5) m with CoGiRo's cable data: the sag of every cable
    (parabola check within 2 %) and the deflection under a 10 kg payload at the centre of mass (first order in
    the load: within 2 % of K^-1 w)."""
    elastic = load_robot("cogiro").with_cable_model("elastic")
    sagging = load_robot("cogiro").with_cable_model("sagging")
    pose = home()
    for robot in (elastic, sagging):
        statics = statics_at(robot, pose)
        moved = deflection(robot, pose, statics.tensions, 10.0 * robot.gravity)
        assert 1.0e-3 < -moved.displacement[2] < 2.0e-3        # about 1.4-1.5 mm down
        np.testing.assert_allclose(moved.displacement, moved.linear[:3], atol=0.02 * abs(moved.linear[2]))
    statics = statics_at(sagging, pose)
    span = sagging.frame_anchors - sagging.anchor_points(pose)
    X = np.linalg.norm(span[:, :2], axis=1)
    H = statics.tensions * X / np.linalg.norm(span, axis=1)
    np.testing.assert_allclose(statics.sag, WEIGHT * X ** 2 / (8 * H), rtol=0.02)
    assert np.all((0.015 < statics.sag) & (statics.sag < 0.03))   # 2-3 cm


def test_brentq_agrees_with_the_secant_for_one_cable() -> None:
    """The sag-limit tension from an independent bracketing root finder on the sag."""
    cable = SaggingCable(WEIGHT, EA)
    a, b = ANCHORS[0], ENDS[0]
    tension = brentq(lambda t: float(cable.sag(a, b, t)) - 0.01, 50.0, 5000.0, xtol=1e-12, rtol=1e-14)
    np.testing.assert_allclose(cable.minimum_tension(a, b, 0.01), tension, rtol=1e-10)


def test_models_broadcast_over_poses_and_cables_as_one_call_per_cable() -> None:
    """One call on (poses, cables) arrays gives each cable's own scalar solve (no index mixed up in a batch)."""
    rng = np.random.default_rng(9)
    ends = ENDS[None] + rng.normal(scale=0.3, size=(5, 4, 3))
    tensions = TENSIONS * rng.uniform(0.5, 1.5, (5, 4))
    for cable in (SaggingCable(WEIGHT, EA), ElasticCable(EA)):
        lengths = cable.unstrained_length(ANCHORS, ends, tensions)
        on_b, on_a = cable.end_forces(ANCHORS, ends, lengths)
        stiffness = cable.end_stiffness(ANCHORS, ends, lengths)
        assert lengths.shape == (5, 4) and on_b.shape == (5, 4, 3) and stiffness.shape == (5, 4, 3, 3)
        np.testing.assert_allclose(np.linalg.norm(on_b, axis=-1), tensions, rtol=1e-10)
        for p in range(5):
            for i in range(4):
                length = cable.unstrained_length(ANCHORS[i], ends[p, i], tensions[p, i])
                np.testing.assert_allclose(lengths[p, i], length, rtol=1e-13)
                single_b, single_a = cable.end_forces(ANCHORS[i], ends[p, i], length)
                np.testing.assert_allclose(on_b[p, i], single_b, rtol=1e-11, atol=1e-9)
                np.testing.assert_allclose(on_a[p, i], single_a, rtol=1e-11, atol=1e-9)
                np.testing.assert_allclose(stiffness[p, i], cable.end_stiffness(ANCHORS[i], ends[p, i], length),
                                           rtol=1e-10, atol=1e-6)


@pytest.mark.parametrize(("model", "size"), [("elastic", 5.0), ("sagging", 0.05)])
def test_smallest_stiffness_is_the_weakest_direction_of_the_loaded_equilibrium(model: str, size: float) -> None:
    """A force ``f`` at the reference point with the rotation free moves it by ``S^-1 f`` to first order, ``S``
    the translational stiffness with the rotation free; so the compliance ``d . u / |f|`` along a unit
    direction ``d`` is largest, ``1 / smallest``, along :attr:`smallest_direction`, and there ``u`` is parallel
    to ``d``.  Checked on the nonlinear equilibrium (:func:`deflection`), independent of ``K``'s formula.  The
    error is second order in the load: measured 4e-5 of the first-order term for the elastic cables (5 N, 70 um)
    and 7e-6 for the sagging ones (0.05 N, 0.8 um; 7e-5 at 0.5 N, so it scales with the load as a second-order
    term does).  The equilibrium solve accepts a wrench residual of 1e-8 of the platform's weight (~1e-5 N),
    at most 2e-4 of the 0.05 N load.  1e-3 is asserted."""
    robot = load_robot("cogiro").with_cable_model(model)
    pose = home()
    statics = statics_at(robot, pose)
    stiffness = platform_stiffness(robot, pose, statics.tensions)
    symmetric = 0.5 * (stiffness.matrix + stiffness.matrix.T)
    np.testing.assert_allclose(symmetric @ stiffness.eigenvectors, stiffness.eigenvectors * stiffness.eigenvalues,
                               rtol=0, atol=1e-9 * np.abs(symmetric).max())
    weakest = stiffness.smallest_direction
    rng = np.random.default_rng(4)
    others = rng.normal(size=(6, 3))
    compliance = []
    for direction in (weakest, *(others / np.linalg.norm(others, axis=1)[:, None])):
        moved = deflection(robot, pose, statics.tensions, size * direction, [0.0, 0.0, 0.0])
        compliance.append(moved.displacement @ direction / size)
        if direction is weakest:
            along = moved.displacement @ direction
            assert np.linalg.norm(moved.displacement - along * direction) <= 1e-3 * abs(along)
    np.testing.assert_allclose(compliance[0], 1.0 / stiffness.smallest, rtol=1e-3)
    assert max(compliance[1:]) < compliance[0]
    assert 1e3 < stiffness.smallest < stiffness.translational[-1]
