"""The closed loop's compiled stages against the Python code they stand for, and a user's own parts in the loop.

A built-in plant advances a control period in one compiled call, a built-in controller writes its request in
one compiled call; the Python path each replaces — :func:`taut.sim.integrators.advance_rk4` on
``Plant.derivative``, :func:`~taut.sim.integrators.advance_rigid_body` with scipy's rotations, a tracking
law composed from ``model.point`` — is still there, and is what a user's own plant or controller runs.  The
two do the same floating-point operations in the same order (the products by the same BLAS, scipy's
rotation formulas written out), so on one machine they agree to the bit: every comparison here is exact.
A run whose every part is the user's (plant, controller, trajectory and back-end, all in Python) gives the
log of the compiled run bit for bit.  ``test_kernels_as_python.py`` runs this file again with the kernels as
Python.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taut.allocation import Allocator
from taut.allocation.backends.daqp_backend import DaqpBackend
from taut.config import load_config, parse_config
from taut.errors import ProblemError
from taut.jit import COMPILED
from taut.robots import ShipMotion, dual_stage, load_robot
from taut.robots.base_motion import BaseMotion
from taut.robots.pose import RigidMotion
from taut.robots.spatial_dynamics import Payload
from taut.sim import closed_loop
from taut.sim.closed_loop import build_scenario, run_closed_loop
from taut.sim.integrators import advance_rigid_body, advance_rk4
from taut.sim.plant import Plant, SpatialPlant

PULLEY_CHAIN = Path(__file__).parent / "data" / "pulley_chain.toml"
#: Fields that hold wall-clock times, not results.
TIMINGS = {"solve_time", "allocation_time"}


def _python_rigid_body(plant: SpatialPlant, t: float, state: np.ndarray, tensions: np.ndarray, period: float,
                       substeps: int) -> np.ndarray:
    """The spatial plant's period in Python: the Lie-group RK4 with scipy's rotations on the Newton-Euler model."""
    dynamics = plant.schedule.at(t)

    def acceleration(tau, position, rotation, twist):
        return dynamics.accelerations(position, rotation, twist, dynamics.cable_wrench(position, rotation, tensions),
                                      plant.base_state(tau))

    return advance_rigid_body(acceleration, t, state, period, substeps)


@pytest.mark.parametrize("label, robot, nominal", [
    ("crane", dual_stage("crane"), np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0])),
    ("pulley_chain", load_robot(PULLEY_CHAIN), np.array([0.0, 0.5, 0.0, 0.8, 1.0, 0.0, 1.5, 0.0])),
    ("point_mass_4cable", load_robot("point_mass_4cable"), np.array([0.0, 1.0])),
])
@pytest.mark.parametrize("ship_kind", ["sinusoids", "recorded"])
def test_the_planar_period_is_rk4_on_the_derivative_to_the_bit(label, robot, nominal, ship_kind):
    """One compiled call per period against ``advance_rk4(plant.derivative, ...)``, on random states,
    tensions and times, 1 to 3 substeps, a ship of sinusoids (evaluated inside the kernel) and a recorded
    one (its spline evaluated in Python at the stage instants)."""
    rng = np.random.default_rng(7)
    if ship_kind == "sinusoids":
        ship = ShipMotion.sinusoids(y=[(0.3, 1.3, 0.2)], z=[(0.2, 1.7)], psi=[(0.15, 1.1, 0.5), (0.05, 2.9)])
    else:
        times = np.linspace(0.0, 30.0, 601)
        ship = ShipMotion.from_samples(times, 0.1 * np.sin(times), 0.05 * np.cos(1.3 * times),
                                       0.05 * np.sin(0.7 * times))
    plant = Plant(robot, ship)
    n = robot.n_dof
    for k in range(60):
        state = np.concatenate([nominal + 0.05 * rng.uniform(-1, 1, n), rng.normal(size=n)])
        tensions = rng.uniform(10.0, 2000.0, robot.n_cables)
        t, substeps = float(rng.uniform(0.0, 25.0)), 1 + k % 3
        compiled = plant.advance(t, state, tensions, 1e-3, substeps)
        python = advance_rk4(plant.derivative, t, state, tensions, 1e-3, substeps)
        np.testing.assert_array_equal(compiled, python, err_msg=f"{label}, tick {k}")


@pytest.mark.parametrize("name", ["cogiro", "ipanema3"])
@pytest.mark.parametrize("base", ["still", "moving"])
def test_the_spatial_period_is_the_lie_group_rk4_to_the_bit(name, base):
    """One compiled call per period against :func:`advance_rigid_body` with scipy's exponentials, on random
    states (the rotation anywhere on SO(3)), tensions, 1 to 3 substeps, a fixed and a moving base, with and
    without a payload carried."""
    rng = np.random.default_rng(11)
    robot = load_robot(name)
    motion = BaseMotion.still() if base == "still" else BaseMotion.sinusoids(x=[[0.02, 1.0, 0.1]],
                                                                              roll=[[0.01, 0.7]], yaw=[[0.02, 0.4]])
    plant = SpatialPlant(robot, motion, Payload(80.0, np.array([0.0, 0.1, -0.2]), 1.0, 2.0))
    for k in range(60):
        state = np.concatenate([rng.uniform(-0.5, 0.5, 3) + [0.0, 0.0, 1.5], Rotation.random(random_state=k).as_quat(),
                                rng.normal(size=6)])
        tensions = rng.uniform(100.0, 3000.0, robot.n_cables)
        t, substeps = float(rng.uniform(0.0, 3.0)), 1 + k % 3
        compiled = plant.advance(t, state, tensions, 1e-3, substeps)
        python = _python_rigid_body(plant, t, state, tensions, 1e-3, substeps)
        np.testing.assert_array_equal(compiled, python, err_msg=f"tick {k}")


def test_the_rotation_kernels_are_scipys_conversions():
    """The exponential map, a quaternion's matrix (normalised), a matrix's quaternion and the log map, written
    for kernels, give scipy's numbers to the bit, across the small-angle series' switch (1e-3 rad), near pi,
    and for each branch of the matrix-to-quaternion choice."""
    from taut.robots.rotation_kernels import (
        matrix_quaternion,
        quaternion_rotation_vector,
        rotation_vector_matrix,
        unit_quaternion_matrix,
    )

    rng = np.random.default_rng(3)
    count = 3000
    vectors = rng.normal(size=(count, 3)) * np.exp(rng.uniform(-9.0, 1.14, (count, 1)))   # up to ~pi
    quaternions = rng.normal(size=(count, 4)) * rng.uniform(0.1, 10.0, (count, 1))
    matrices = Rotation.from_rotvec(vectors).as_matrix()
    out3, out4, outv = np.empty((3, 3)), np.empty(4), np.empty(3)
    for k in range(count):
        rotation_vector_matrix(*vectors[k], out3)
        np.testing.assert_array_equal(out3, matrices[k])
        assert unit_quaternion_matrix(quaternions[k], out3)
        np.testing.assert_array_equal(out3, Rotation.from_quat(quaternions[k]).as_matrix())
        matrix_quaternion(matrices[k], out4)
        scipy = Rotation.from_matrix(matrices[k], assume_valid=True)
        np.testing.assert_array_equal(out4, scipy.as_quat())
        quaternion_rotation_vector(out4, outv)
        np.testing.assert_array_equal(outv, scipy.as_rotvec())
    assert not unit_quaternion_matrix(np.zeros(4), out3)


_PLANAR_TRACKING = """
[robot]
name = "{robot}"
[trajectory]
kind = "waypoints"
times = [0.1, 1.1]
points = {points}
[controller]
law = "{law}"
{settings}
"""


def _config(name: str, duration: float | None = None):
    """A packaged scenario, or a planar robot under a tracking law (``planar-<law>``)."""
    overrides = {} if duration is None else {"simulation.duration": duration}
    if name == "planar-sliding-mode":
        text = _PLANAR_TRACKING.format(robot="platform_3cable", points=[[0.2, 0.8, -0.3], [0.2, 0.65, -0.3]],
                                       law="sliding-mode", settings="lambda = 10.0\neta = 1.0\nboundary_layer = 0.05\n"
                                                                    "disturbance_bound = 50.0")
    elif name == "planar-computed-torque":
        text = _PLANAR_TRACKING.format(robot="point_mass_4cable", points=[[0.0, 1.0], [0.3, 0.8]],
                                       law="computed-torque", settings="")
    else:
        return load_config(name, {**overrides, **({"payload.known": True} if name == "cogiro-pick" else {})})
    return parse_config(tomllib.loads(text), "tracking.toml", overrides)


@pytest.mark.parametrize("name", ["cogiro-pick", "ipanema3-helix", "crane-reduced", "planar-sliding-mode",
                                  "planar-computed-torque"])
def test_a_compiled_tracking_or_paper_law_is_its_python_composition_to_the_bit(name):
    """The controller's compiled request (``request_into`` on the packed reference) against
    ``request_for_state`` — for the tracking laws ``model.point`` (the errors and the feed-forward), the law and
    the model's inverse dynamics called from Python — on random states about the reference (the payload known
    and carried after 3 s for CoGiRo's sliding mode; computed torque for IPAnema 3's helix; the paper's reduced
    law on the crane; both laws on planar robots)."""
    scenario = build_scenario(_config(name))
    controller, layout = scenario.controller, scenario.request_layout
    rng = np.random.default_rng(5)
    for k in range(80):
        t = float(rng.uniform(0.0, 14.0))
        reference = scenario.trajectory(t)
        packed_reference = np.empty(scenario.record.reference_size)
        scenario.record.pack(reference, packed_reference)
        state = scenario.initial_state.copy()
        if isinstance(reference, RigidMotion):
            turn = Rotation.from_rotvec(rng.normal(0.0, 0.1, 3)) * Rotation.from_matrix(reference.rotation)
            state[:3], state[3:7] = reference.position + rng.normal(0.0, 0.02, 3), turn.as_quat()
            state[7:] = rng.normal(0.0, 0.2, 6)
        else:
            state += rng.normal(0.0, 0.02, state.shape)
        packed = np.empty(layout.size)
        assert controller.request_into(t, state, packed_reference, packed) == 0
        compiled, python = layout.unpack(packed), controller.request_for_state(state, reference)
        for field in ("W", "w", "sliding", "gains", "disturbance_bound", "term_a"):
            a, b = getattr(compiled, field), getattr(python, field)
            if a is None or b is None:
                assert a is None and b is None, field
                continue
            np.testing.assert_array_equal(a, b, err_msg=f"{field}, tick {k}")
        assert (compiled.term_b, compiled.rho) == (python.term_b, python.rho)


def test_a_request_packed_is_unpacked_unchanged_and_a_part_numpy_would_broadcast_is_refused():
    """``RequestLayout.pack`` then ``unpack`` gives the controller's request back to the bit; a wrench of one
    row, or a term of one cable, which numpy would broadcast over the layout's rows or cables, is refused
    naming the part, and nothing of the request is written."""
    scenario = build_scenario(_config("crane-reduced"))
    layout = scenario.request_layout
    request = scenario.controller.request_for_state(scenario.initial_state, scenario.trajectory(0.5))
    packed = np.empty(layout.size)
    layout.pack(request, packed)
    back = layout.unpack(packed)
    for field in ("W", "w", "sliding", "gains", "disturbance_bound"):
        np.testing.assert_array_equal(getattr(back, field), getattr(request, field), err_msg=field)
    assert (back.term_b, back.rho, back.psi_target) == (request.term_b, request.rho, request.psi_target)
    wrong_term = request.term_a if request.term_a is not None else np.ones(layout.cables)
    for field, bad in (("w", request.w[:1]), ("W", request.W[:, :1]), ("term_a", wrong_term[:1])):
        before = packed.copy()
        with pytest.raises(ProblemError, match=f"request {field}: shape"):
            layout.pack(replace(request, **{field: bad}), packed)
        np.testing.assert_array_equal(packed, before)


class UserPlanarPlant:
    """A user's plant in Python: the generic RK4 on the built-in plant's derivative."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant

    def derivative(self, t, state, tensions):
        return self.plant.derivative(t, state, tensions)

    def advance(self, t, state, tensions, period, substeps):
        return advance_rk4(self.derivative, t, state, tensions, period, substeps)


class UserSpatialPlant:
    """A user's spatial plant in Python: the Lie-group RK4 with scipy's rotations."""

    def __init__(self, plant: SpatialPlant) -> None:
        self.plant = plant

    def derivative(self, t, state, tensions):
        return self.plant.derivative(t, state, tensions)

    def advance(self, t, state, tensions, period, substeps):
        return _python_rigid_body(self.plant, t, state, np.array(tensions), period, substeps)


class UserController:
    """A user's controller: any object with ``request_for_state`` (here the built-in law, called from Python)."""

    def __init__(self, controller) -> None:
        self.controller = controller

    def request_for_state(self, state, reference):
        return self.controller.request_for_state(state, reference)


class UserBackend(DaqpBackend):
    """A user's back-end: its own ``solve`` (here DAQP's adapter, called through a Python override)."""

    def solve(self, qp):
        return super().solve(qp)


@pytest.mark.parametrize("name", ["crane-reduced", "cogiro-pick", "ipanema3-helix", "planar-sliding-mode"])
def test_a_users_own_plant_controller_trajectory_and_backend_run_in_the_same_loop(name):
    """The loop takes a plant, a controller, a trajectory and a back-end of the user's, written in Python,
    at Python speed: with every part replaced by a Python one that computes what the built-in computes
    (the generic integrators, the law composed in Python, a trajectory called tick by tick, a back-end
    subclass with its own ``solve``), the 0.3 s log equals the compiled run's bit for bit, field by field
    (the wall-clock timings aside)."""
    compiled, user = build_scenario(_config(name, 0.3)), build_scenario(_config(name, 0.3))
    built_in_plant = user.plant
    user.plant = UserPlanarPlant(built_in_plant) if isinstance(built_in_plant, Plant) \
        else UserSpatialPlant(built_in_plant)  # type: ignore[assignment]
    user.controller = UserController(user.controller)  # type: ignore[assignment]
    trajectory = user.trajectory
    user.trajectory = lambda t: trajectory(t)
    user.allocator = Allocator(UserBackend({}))
    # (the pre-run trajectory check reads the built-in plant's model, which a user's plant need not have)
    first = run_closed_loop(compiled, allow_infeasible=True).log
    second = run_closed_loop(user, allow_infeasible=True).log
    assert len(first) == len(second) == 300
    assert list(first.arrays) == list(second.arrays)
    for field in first.arrays:
        if field not in TIMINGS:
            np.testing.assert_array_equal(first[field], second[field], err_msg=field)


_RUNS = """
import sys
import numpy as np
from taut.config import load_config, parse_config
from taut.sim.closed_loop import run_closed_loop

out = {}
for name in ("crane-reduced", "cogiro-pick"):
    log = run_closed_loop(load_config(name, {"simulation.duration": 0.1})).log
    for field in log.arrays:
        if field not in ("solve_time", "allocation_time"):
            out[f"{name}/{field}"] = log[field]
np.savez(sys.argv[1], **out)
"""


@pytest.mark.skipif(not COMPILED, reason="compares the compiled loop with itself run as Python")
def test_the_compiled_loop_and_the_loop_as_python_give_one_log(tmp_path):
    """The crane's and CoGiRo's first 100 ticks with every kernel compiled and with every kernel run as Python
    (a subprocess with NUMBA_DISABLE_JIT=1): one log, bit for bit."""
    script = tmp_path / "runs.py"
    script.write_text(_RUNS)
    results = {}
    for mode, switch in (("compiled", "0"), ("python", "1")):
        target = tmp_path / f"{mode}.npz"
        done = subprocess.run([sys.executable, str(script), str(target)],
                              env={**os.environ, "NUMBA_DISABLE_JIT": switch}, capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        results[mode] = np.load(target)
    assert len(results["compiled"].files) > 40
    for key in results["compiled"].files:
        np.testing.assert_array_equal(results["compiled"][key], results["python"][key], err_msg=key)


@pytest.mark.parametrize("case", ["diverges", "stopped"])
def test_the_compiled_call_between_allocations_is_the_loops_stages_to_the_bit(monkeypatch, case):
    """The crane's run with the stages between two allocations as one compiled call (taut.sim.between) and
    with the loop's compiled stages called one by one: one log, bit for bit, field by field (the wall-clock
    timings aside), and one stop reason, through the transient's relaxed ticks and either a state leaving
    the workspace box (psi_b, within +-0.01 rad, at about 0.1 s; the compiled call leaves that tick to the
    stages, which raise) or a stop asked for before tick 137."""
    overrides = {"simulation.duration": 0.2}
    if case == "diverges":
        overrides.update({"simulation.workspace_min": [-3.0, -1.0, -0.01, -3.0, -1.0, -1.5],
                          "simulation.workspace_max": [3.0, 5.0, 0.01, 3.0, 5.0, 1.5]})
    calls = []
    fused = closed_loop._between

    def counted(*args):
        between = fused(*args)
        assert between is not None, "the crane's stages are all built in"
        return lambda k, t: calls.append(k) or between(k, t)

    results = []
    for between in (counted, lambda *args: None):
        monkeypatch.setattr(closed_loop, "_between", between)
        stop = (lambda ticks=iter(range(10**6)): next(ticks) == 137) if case == "stopped" else None
        results.append(run_closed_loop(load_config("crane-reduced", overrides), stop=stop, allow_infeasible=True))
    first, second = results
    assert first.message == second.message and not first.completed
    assert ("psi_b = " in first.message) if case == "diverges" else first.interrupted
    assert len(first.log) == len(second.log) == (137 if case == "stopped" else len(calls)) and len(calls) > 50
    for field in first.log.arrays:
        if field not in TIMINGS:
            np.testing.assert_array_equal(first.log[field], second.log[field], err_msg=field)
