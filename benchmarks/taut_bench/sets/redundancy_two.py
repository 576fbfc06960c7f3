"""The ``n+2`` set: redundancy-2 robots along a trajectory and at random poses.

Groups (the planar robot is in :mod:`taut_bench.sets.geometry`; IPAnema 3 is the
packaged ``taut/data/ipanema3.toml``, where its sources are cited):

* ``2x4-trajectory``: planar 4-cable point mass with a 10 kg payload on a
  circle of radius 0.8 m, period 4 s, ticks of 10 ms (a sequence);
* ``2x4-random``: static poses uniform in the frame, payload 0-20 kg;
* ``6x8-trajectory``: IPAnema 3 (its 30 kg platform, 50 kg payload) on a
  Lissajous path with a 0.05 rad yaw oscillation, ticks of 10 ms (a sequence);
* ``6x8-random``: static poses uniform in a box of the workspace with
  roll/pitch/yaw within +-5 deg and payload 0-100 kg (the orientation
  workspace of IPAnema 3 is narrow).

Orientations are roll/pitch/yaw, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.  The
trajectory wrench is the platform's inverse dynamics
(:meth:`taut.robots.spatial_dynamics.SpatialDynamics.wrench`, the payload a point
mass at the centre of mass, which is the reference point of the packaged
IPAnema 3: ``[M (a - g); I alpha + omega x I omega]`` with ``I = R I_c R^T``).

Random poses are not filtered: poses outside the wrench-feasible workspace are
infeasible problems, scored against the LP's verdict like the others.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from taut.allocation.problem import AllocationProblem
from taut.robots.loader import load_robot
from taut.robots.pose import Pose
from taut.robots.spatial_dynamics import MassProperties, SpatialDynamics
from taut_bench.problems import BenchProblem, ProblemSet, bench_problem
from taut_bench.sets.geometry import planar_four_cable

TICK = 0.01  # s

#: Box of the IPAnema 3 random poses (base frame, m).
SPATIAL_BOX = (np.array([-5.0, -4.0, -0.3]), np.array([5.0, 4.0, 2.9]))


def _planar(count: int, rng: np.random.Generator, start: int) -> list[BenchProblem]:
    robot = planar_four_cable()
    centre, radius, omega = np.array([2.0, 1.5]), 0.8, 2.0 * np.pi / 4.0
    items: list[BenchProblem] = []
    for k in range(count):
        phase = omega * k * TICK
        offset = radius * np.array([np.cos(phase), np.sin(phase)])
        problem = AllocationProblem(W=robot.structure_matrix(centre + offset),
                                    w=robot.wrench(-omega ** 2 * offset, payload=10.0),
                                    t_min=robot.t_min, t_max=robot.t_max)
        items.append(bench_problem(problem, "2x4-trajectory", start + len(items), t=k * TICK))
    for _ in range(count):
        position = rng.uniform([0.3, 0.3], [3.7, 2.7])
        payload = rng.uniform(0.0, 20.0)
        problem = AllocationProblem(W=robot.structure_matrix(position), w=robot.wrench(np.zeros(2), payload),
                                    t_min=robot.t_min, t_max=robot.t_max)
        items.append(bench_problem(problem, "2x4-random", start + len(items),
                                   position=position.tolist(), payload=payload))
    return items


def _rotation_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (base <- platform)."""
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()


def _spatial(count: int, rng: np.random.Generator, start: int) -> list[BenchProblem]:
    robot = load_robot("ipanema3", kind="spatial")
    t_min, t_max = robot.t_min, robot.t_max
    omega, yaw_amplitude = 2.0 * np.pi / 10.0, 0.05
    amplitude, centre = np.array([2.0, 1.5, 0.4]), np.array([0.0, 0.0, 1.0])
    frequency = np.array([1.0, 2.0, 1.0])
    # the platform carrying 50 kg at its centre of mass: the wrench is its inverse dynamics
    dynamics = SpatialDynamics(robot, MassProperties.of(robot).with_point_mass(50.0))
    items: list[BenchProblem] = []
    for k in range(count):
        t = k * TICK
        position = centre + amplitude * np.sin(frequency * omega * t)
        velocity = amplitude * frequency * omega * np.cos(frequency * omega * t)
        acceleration = -amplitude * (frequency * omega) ** 2 * np.sin(frequency * omega * t)
        yaw = yaw_amplitude * np.sin(omega * t)
        angular_velocity = np.array([0.0, 0.0, yaw_amplitude * omega * np.cos(omega * t)])
        angular_acceleration = np.array([0.0, 0.0, -yaw_amplitude * omega ** 2 * np.sin(omega * t)])
        rotation = _rotation_rpy(0.0, 0.0, yaw)
        wrench = dynamics.wrench(position, rotation, np.concatenate([velocity, angular_velocity]),
                                 np.concatenate([acceleration, angular_acceleration]))
        problem = AllocationProblem(W=robot.structure_matrix(Pose(position, rotation)), w=wrench,
                                    t_min=t_min, t_max=t_max)
        items.append(bench_problem(problem, "6x8-trajectory", start + len(items), t=t))
    for _ in range(count):
        position = rng.uniform(*SPATIAL_BOX)
        angles = rng.uniform(-np.radians(5.0), np.radians(5.0), size=3)
        payload = rng.uniform(0.0, 100.0)
        pose = Pose(position, _rotation_rpy(*angles))
        problem = AllocationProblem(W=robot.structure_matrix(pose), w=robot.static_wrench(pose, payload),
                                    t_min=t_min, t_max=t_max)
        items.append(bench_problem(problem, "6x8-random", start + len(items), position=position.tolist(),
                                   rpy=angles.tolist(), payload=payload))
    return items


def build(per_group: int, seed: int) -> ProblemSet:
    """``per_group`` problems in each of the four groups, reproducible from ``seed``.

    Parameters
    ----------
    per_group : int
        Problems per group.
    seed : int
        Seed of the generator.

    Returns
    -------
    ProblemSet
    """
    rng = np.random.default_rng(seed)
    planar = _planar(per_group, rng, 0)
    spatial = _spatial(per_group, rng, len(planar))
    return ProblemSet(
        name="n+2",
        description=("redundancy 2: planar 4-cable point mass (2x4) and IPAnema 3 (6x8, taut/data/ipanema3.toml), "
                     "along a trajectory (sequences, 10 ms ticks) and at random static poses"),
        problems=tuple(planar + spatial), seed=seed,
        sequence_groups=("2x4-trajectory", "6x8-trajectory"),
    )
