"""The task-oriented top level: problem_at against the problem written by hand, and what ``import taut`` offers."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import taut
from taut import errors
from taut.allocation import AllocationProblem, allocate
from taut.errors import ProblemError, RobotModelError
from taut.robots import Pose, dual_stage, load_robot
from taut.robots.spatial_dynamics import MassProperties, SpatialDynamics

PLANAR = [("point_mass_4cable", [0.2, 0.9]), ("platform_3cable", [-0.17, 0.45, 0.23])]


def _same_problem(built: AllocationProblem, by_hand: AllocationProblem) -> None:
    for name in ("W", "w", "t_min", "t_max"):
        np.testing.assert_array_equal(getattr(built, name), getattr(by_hand, name), err_msg=name)


@pytest.mark.parametrize("name, x", PLANAR)
def test_problem_at_a_planar_pose_is_the_hand_built_one_and_its_tensions_hold_the_robot_still(name, x) -> None:
    robot = load_robot(name, kind="planar")
    built = taut.problem_at(robot, x, t_min=5.0, t_max=1000.0)
    by_hand = AllocationProblem(robot.structure_matrix(x), robot.static_wrench(x), 5.0, 1000.0)
    _same_problem(built, by_hand)
    result = allocate(built, "daqp")
    assert result.status == "optimal"
    np.testing.assert_array_equal(result.tensions, allocate(by_hand, "daqp").tensions)
    # the tensions hold it: with frame A at rest nothing accelerates
    acceleration = robot.accelerations(x, np.zeros(robot.n_dof), result.tensions)
    assert np.max(np.abs(acceleration)) < 1e-9 * 9.81
    assert np.all(result.tensions >= 5.0 - 1e-9) and np.all(result.tensions <= 1000.0 + 1e-9)


def test_problem_at_the_dual_stage_robot_uses_no_limits_of_its_own_and_passes_options_on() -> None:
    robot = dual_stage("crane")
    x = np.array([0.35, 0.55, 0.0, 0.0, 1.6, 0.0])
    built = taut.problem_at(robot, x, weights=np.arange(1.0, 7.0))
    _same_problem(built, AllocationProblem(robot.structure_matrix(x), robot.static_wrench(x), 0.0, np.inf))
    np.testing.assert_array_equal(built.weights, np.arange(1.0, 7.0))
    wrench = robot.static_wrench(x) + np.array([10.0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(taut.problem_at(robot, x, wrench).w, wrench)


def test_problem_at_a_spatial_pose_with_a_payload_is_the_hand_built_one_and_holds_platform_and_payload() -> None:
    robot = taut.load_robot("cogiro")
    pose = Pose.from_euler_xyz(0.5, -0.2, 2.0, 0.05, 0.0, 0.1)
    built = taut.problem_at(robot, pose, payload=20.0)
    by_hand = AllocationProblem(robot.structure_matrix(pose), robot.static_wrench(pose, payload=20.0), robot.t_min,
                                robot.t_max)
    _same_problem(built, by_hand)
    result = allocate(built, "daqp")
    assert result.status == "optimal"
    # Newton-Euler of the platform carrying 20 kg at its centre of mass: at rest under these tensions
    loaded = SpatialDynamics(robot, MassProperties.of(robot).with_point_mass(20.0))
    acceleration = loaded.accelerations(pose.position, pose.rotation, np.zeros(6),
                                        robot.structure_matrix(pose) @ result.tensions)
    assert np.max(np.abs(acceleration)) < 1e-9
    tighter = taut.problem_at(robot, pose, t_min=200.0, t_max=3000.0)
    np.testing.assert_array_equal(tighter.t_min, np.full(robot.n_cables, 200.0))


def test_problem_at_refuses_what_it_cannot_turn_into_one_problem() -> None:
    spatial, planar = taut.load_robot("cogiro"), load_robot("point_mass_4cable")
    batch = Pose(np.zeros((2, 3)) + [0.0, 0.0, 2.0], np.eye(3))
    with pytest.raises(RobotModelError, match="pose: problem_at takes one taut.robots.Pose"):
        taut.problem_at(spatial, batch)
    with pytest.raises(RobotModelError, match="pose: problem_at takes one state of shape \\(2,\\)"):
        taut.problem_at(planar, [[0.0, 1.0], [0.1, 1.0]])
    with pytest.raises(RobotModelError, match="not a taut.robots.Pose"):
        taut.problem_at(planar, batch[0])
    with pytest.raises(RobotModelError, match="payload: it only enters the default static wrench"):
        taut.problem_at(planar, [0.0, 1.0], np.zeros(2), payload=1.0)
    with pytest.raises(RobotModelError, match="robot must be a PlanarRobot or a SpatialRobot"):
        taut.problem_at("cogiro", batch[0])  # type: ignore[arg-type]
    with pytest.raises(ProblemError):
        taut.problem_at(planar, [0.0, 1.0], np.zeros(3))


def test_the_top_level_lists_the_tasks_and_resolves_every_error_class_without_listing_it() -> None:
    listed = set(dir(taut))
    assert {"load_robot", "from_caspr", "Pose", "problem_at", "wrench_feasible", "run_closed_loop",
            "TautError", "errors"} <= listed
    assert not listed & (set(errors.__all__) - {"TautError"})
    for name in taut.__all__:
        assert getattr(taut, name) is not None
    for name in errors.__all__:
        assert getattr(taut, name) is getattr(errors, name)
    with pytest.raises(AttributeError, match="CableRobot"):
        taut.CableRobot  # noqa: B018


def test_importing_taut_and_its_packages_loads_no_numerical_library() -> None:
    code = ("import sys, taut, taut.robots, taut.control, taut.allocation, taut.sim, taut.analysis, "
            "taut.workspace, taut.sweep; from taut import ConfigError; "
            "print(sorted(m for m in ('numpy', 'scipy', 'numba', 'pydantic') if m in sys.modules))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert run.stdout.strip() == "[]"


def test_no_lazily_exported_name_is_also_a_submodule_of_its_package() -> None:
    """Importing a submodule sets the package attribute of its name, which would then shadow a lazy export
    of the same name (``from taut.robots import dual_stage`` giving the module)."""
    import importlib
    import inspect
    import pkgutil

    packages = [taut] + [importlib.import_module(info.name) for info in pkgutil.walk_packages(taut.__path__, "taut.")
                         if info.ispkg]
    checked = 0
    for package in packages:
        exported = {name for name in getattr(package, "__all__", ()) if not inspect.ismodule(getattr(package, name))}
        submodules = {info.name for info in pkgutil.iter_modules(package.__path__)}
        assert not exported & submodules, package.__name__
        checked += bool(exported)
    assert checked >= 10
