"""Before a run: does the desired trajectory stay in the robot's wrench-feasible workspace?

At every sampled instant ``t_k`` (every :data:`CHECK_PERIOD` of the run, and its last tick) the wrench the
cables must supply to follow the reference exactly is the plant's inverse dynamics at the reference:

* planar robot: ``w = M xdd_d + D(x_d, xdot_d, X_A(t_k))`` (eq. 14, the ship's motion at ``t_k`` included);
* spatial platform: ``w = M(R_d) xi'_d + b(p_d, R_d, xi_d, X_B(t_k))`` (Newton-Euler on the moving base), with
  the payload while it is carried.

The rows are those the controller allocates (the paper's reduced controller drops ``psi_b``'s).  The instant is
feasible when some tensions within the robot's limits give that wrench: a capacity margin ``>= 0``
(:func:`taut.workspace.wrench_feasible`, the certified margin behind ``taut workspace``; the exact kernel for
redundancy <= 2 with numba, one HiGHS LP per instant otherwise).  A trajectory with an instant without tensions
is refused by :func:`taut.sim.closed_loop.run_closed_loop` and ``taut simulate`` (exit 2), naming the first
time and pose, unless ``simulation.allow_infeasible`` (``--allow-infeasible``) is set.

Without finite tension limits (``t_min = -inf``, ``t_max = inf``: the paper's unbounded runs) any wrench is
feasible at a pose where ``W`` has full rank, and the loop flags the singular ones itself; limits that let a
cable push (``t_min < 0``) are not a cable robot's workspace: in both cases nothing is checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from taut.errors import InfeasibleTrajectoryError
from taut.typing import FloatArray

if TYPE_CHECKING:
    from taut.sim.scenario import Scenario

#: Time between two checked instants of the trajectory, s (at most; every tick at a lower control rate).
CHECK_PERIOD = 0.01


@dataclass(frozen=True)
class TrajectoryCheck:
    """The verdict of :func:`check_trajectory`.

    Parameters
    ----------
    times : (K,) array
        The instants checked, s (empty when nothing was checked).
    margin : (K,) array
        The capacity margin at each, N (``< 0``: no tensions within the limits give the wrench).
    pose_names : list of str
        The coordinates of ``poses``.
    pose_units : list of str
        Their units.
    poses : (K, d) array
        The reference pose at each instant (planar: the state's coordinates; spatial: x, y, z, then the
        Euler XYZ angles a, b, c).
    limits : str
        The tension limits checked against, for messages.
    """

    times: FloatArray
    margin: FloatArray
    pose_names: list[str]
    pose_units: list[str]
    poses: FloatArray
    limits: str

    @property
    def feasible(self) -> bool:
        """Whether every instant checked has tensions within the limits."""
        return bool(np.all(self.margin >= 0.0))

    @property
    def first_infeasible(self) -> int | None:
        """Index of the first instant without tensions, None when there is none."""
        bad = np.flatnonzero(~(self.margin >= 0.0))
        return int(bad[0]) if bad.size else None

    @property
    def message(self) -> str:
        """One line naming the first infeasible instant and pose ("" when feasible)."""
        k = self.first_infeasible
        if k is None:
            return ""
        pose = ", ".join(f"{name} = {value + 0.0:.4g} {unit}".rstrip()      # + 0.0: no "-0"
                         for name, value, unit in zip(self.pose_names, self.poses[k], self.pose_units))
        share = np.count_nonzero(~(self.margin >= 0.0)) / self.margin.size
        return (f"the trajectory leaves the wrench-feasible workspace: at t = {self.times[k]:.3f} s, pose {pose}, "
                f"no tensions within {self.limits} give the wrench it needs (margin {self.margin[k]:.4g} N; "
                f"{share:.1%} of the {self.margin.size} instants checked, every {CHECK_PERIOD * 1e3:g} ms)")

    def raise_if_infeasible(self) -> None:
        """Raise :class:`~taut.errors.InfeasibleTrajectoryError` with :attr:`message` if an instant has no tensions.

        Raises
        ------
        InfeasibleTrajectoryError
        """
        if not self.feasible:
            raise InfeasibleTrajectoryError(self.message)


def checked_instants(duration: float, control_rate: float) -> FloatArray:
    """The ticks checked: every :data:`CHECK_PERIOD` (or every tick, if they are further apart) and the last.

    Parameters
    ----------
    duration : float
        The run's length, s.
    control_rate : float
        Its ticks per second, Hz.

    Returns
    -------
    ndarray
        Times of ticks, s.
    """
    ticks = round(duration * control_rate)
    stride = max(1, round(CHECK_PERIOD * control_rate))
    index = np.unique(np.append(np.arange(0, ticks, stride), ticks - 1)) if ticks else np.zeros(0, dtype=int)
    return index / control_rate


def _limits_text(t_min: FloatArray, t_max: FloatArray) -> str:
    low, high = float(np.min(t_min)), float(np.max(t_max))
    same = np.all(t_min == t_min.flat[0]) and np.all(t_max == t_max.flat[0])
    text = f"{low:g}-{high:g} N" if math.isfinite(high) else f"T >= {low:g} N"
    return text if same else f"the cables' limits ({text} over all cables)"


def check_trajectory(scenario: Scenario) -> TrajectoryCheck:
    """Check the scenario's trajectory against the robot's limits (module docstring).

    Parameters
    ----------
    scenario : Scenario
        From :func:`taut.sim.scenario.build_scenario`.

    Returns
    -------
    TrajectoryCheck
    """
    from taut.robots.pose import Pose
    from taut.robots.spatial import SpatialRobot
    from taut.workspace.feasibility import wrench_feasible

    robot = scenario.robot
    n = robot.n_cables
    t_min = np.broadcast_to(np.asarray(scenario.t_min, dtype=float), (n,))
    t_max = np.broadcast_to(np.asarray(scenario.t_max, dtype=float), (n,))
    times = checked_instants(scenario.duration, scenario.control_rate)
    if not (np.all(t_min >= 0.0) and (np.any(t_min > 0.0) or np.any(np.isfinite(t_max)))):
        empty = np.zeros(0)
        return TrajectoryCheck(empty, empty, [], [], np.zeros((0, 0)), "no limits")
    controlled = set(scenario.metadata["controlled"])
    drop = [name for i, name in enumerate(robot.dof_names) if i not in controlled]
    if isinstance(robot, SpatialRobot):
        motions = [scenario.trajectory(t) for t in times]
        positions = np.array([motion.position for motion in motions])
        rotations = np.array([motion.rotation for motion in motions])
        plant = scenario.plant
        wrenches = np.array([plant.schedule.at(t).wrench(motion.position, motion.rotation, motion.twist,  # type: ignore[union-attr]
                                                         motion.twist_rate, plant.base_state(t))  # type: ignore[union-attr]
                             for t, motion in zip(times, motions)])
        result = wrench_feasible(robot, Pose(positions, rotations), wrenches, t_min, t_max, drop=drop)
        poses = np.hstack([positions, Rotation.from_matrix(rotations, assume_valid=True).as_euler("XYZ")])
        names, units = ["x", "y", "z", "a", "b", "c"], ["m", "m", "m", "rad", "rad", "rad"]
    else:
        from taut.analysis.feasibility import required_wrench

        references = [scenario.trajectory(t) for t in times]
        poses, velocities, accelerations = (np.array([reference[k] for reference in references]) for k in range(3))
        ship = scenario.plant.ship  # type: ignore[union-attr]
        wrenches = required_wrench(robot, poses, velocities, accelerations, [ship.state(t) for t in times])
        result = wrench_feasible(robot, poses, wrenches, t_min, t_max, drop=drop)
        names, units = robot.dof_names, robot.dof_units
    return TrajectoryCheck(times, result.margin, list(names), list(units), poses, _limits_text(t_min, t_max))
