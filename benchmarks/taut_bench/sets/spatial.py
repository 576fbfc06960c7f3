"""The ``spatial-8`` set: the packaged spatial 8-cable robots (6x8, r = 2) along a path, as sequences.

Robots (the packaged data ``taut/data/<name>.toml``, each citing its sources): CoGiRo (suspended, 91 kg,
100-5000 N), CAROCA (150 kg, 0-1000 N) and the cable robot simulator (100 kg, 1000-14000 N); IPAnema 3 is
the ``n+2`` set's.  Each platform keeps its home orientation and its reference point runs around a
horizontal circle centred over its frame (radius a quarter of the frame's half-extents, at a fraction of the
frame's height where the wrench-feasible margin is at least 120 N everywhere on the circle; chosen with the
margin LP), one turn in :data:`PERIOD` s, sampled every 10 ms, carrying a payload of half its mass at its
centre of mass.  The wrench is the platform's inverse dynamics
(:meth:`taut.robots.spatial_dynamics.SpatialDynamics.wrench`; for a platform that translates it is
``[M (a - g); (R c) x M (a - g)]`` about the reference point, ``M`` platform and payload, ``c`` their centre
of mass), so the centripetal acceleration (4.6 m/s^2 on CoGiRo) moves the tensions tick by tick.
"""

from __future__ import annotations

import numpy as np

from taut.allocation.problem import AllocationProblem
from taut.robots.loader import load_robot
from taut.robots.pose import Pose
from taut.robots.spatial_dynamics import MassProperties, SpatialDynamics
from taut_bench.problems import BenchProblem, ProblemSet, bench_problem

TICK = 0.01  # s
#: One turn of the circle, s.
PERIOD = 4.0

#: Robot -> the circle's height as a fraction of the frame's (suspended CoGiRo and CAROCA: of the anchors'
#: height above the ground; the others: between their lowest and highest anchors).
HEIGHTS = {"cogiro": 0.35, "caroca": 0.35, "cable_robot_simulator": 0.35}


def _path(name: str, ticks: int, start: int) -> list[BenchProblem]:
    robot = load_robot(name, kind="spatial")
    anchors = robot.frame_anchors
    low, high = anchors.min(axis=0), anchors.max(axis=0)
    centre = 0.5 * (low + high)
    suspended = high[2] - low[2] < 1.0
    height = HEIGHTS[name] * high[2] if suspended else low[2] + HEIGHTS[name] * (high[2] - low[2])
    radius = 0.25 * 0.5 * (high[:2] - low[:2])
    omega = 2.0 * np.pi / PERIOD
    # the platform carrying half its mass at its centre of mass: the wrench is its inverse dynamics
    dynamics = SpatialDynamics(robot, MassProperties.of(robot).with_point_mass(0.5 * robot.mass))
    items: list[BenchProblem] = []
    for k in range(ticks):
        phase = omega * k * TICK
        position = np.array([centre[0] + radius[0] * np.cos(phase), centre[1] + radius[1] * np.sin(phase), height])
        velocity = omega * np.array([-radius[0] * np.sin(phase), radius[1] * np.cos(phase), 0.0])
        acceleration = -omega ** 2 * np.array([radius[0] * np.cos(phase), radius[1] * np.sin(phase), 0.0])
        pose = Pose(position, np.eye(3))
        wrench = dynamics.wrench(position, pose.rotation, np.concatenate([velocity, np.zeros(3)]),
                                 np.concatenate([acceleration, np.zeros(3)]))
        problem = AllocationProblem(W=robot.structure_matrix(pose), w=wrench, t_min=robot.t_min, t_max=robot.t_max)
        items.append(bench_problem(problem, f"{name}-path", start + len(items), t=k * TICK,
                                   position=position.tolist()))
    return items


def build(ticks: int, seed: int) -> ProblemSet:
    """``ticks`` consecutive ticks of each robot's circle.

    Parameters
    ----------
    ticks : int
        Ticks per robot.
    seed : int
        The suite's seed (recorded; the paths are deterministic).
    """
    items: list[BenchProblem] = []
    for name in HEIGHTS:
        items += _path(name, ticks, len(items))
    return ProblemSet(
        name="spatial-8",
        description=("spatial 8-cable robots (6x8, r = 2): CoGiRo, CAROCA and the cable robot simulator "
                     f"(taut/data), a horizontal circle at home orientation, one turn in {PERIOD:g} s, payload half "
                     "the platform's mass, 10 ms ticks (sequences)"),
        problems=tuple(items), seed=seed, sequence_groups=tuple(f"{name}-path" for name in HEIGHTS))
