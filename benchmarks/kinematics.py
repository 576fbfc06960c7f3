"""Forward kinematics: a warm-started solve in a 1 kHz loop beside one DAQP tick, and cold solves from the
lengths alone over each packaged spatial robot's workspace.

Warm (``warm``): CoGiRo (8 cables) follows cogiro-pick's reference path sampled at 1 kHz; each tick times
:meth:`taut.robots.forward_kinematics.PoseTracker.update` on the path's lengths (exact, then with 0.1 mm noise) and,
interleaved with it, the allocation of that pose's static problem by an ``Allocator("daqp")`` (the loop's
tick: problem, DAQP, verification; the back-end call alone beside it).  Then the batched form: one call of
``robot.forward_kinematics`` on all the ticks' lengths, each started from the previous tick's true pose
(wall and process time per solve: on a shared machine a batch's wall time takes in every time slice given to
other processes, which the median of single calls leaves out).  Per-call times summarised by
:func:`taut_bench.metrics.time_summary` (µs).  Cold solves are timed per batch likewise (wall and process).

Cold (``cold``): per packaged spatial robot (without and with 50 mm swivel pulleys), 10^4 poses drawn
uniformly from the frame anchors' box down to the floor, turned by rotation vectors uniform in a ball of
0.5 rad, kept when wrench feasible at rest within the robot's limits (taut.workspace.wrench_feasible):
the robot's workspace.  A solve counts as correct when it converged to the drawn pose within 1e-9 m and
1e-9 rad; every failure is listed.  Beside taut's cold solve, one Levenberg-Marquardt solve from each of
three single starts at the identity: WireX's pose estimators as their code does them (the centre of the
intersection of the boxes ``|p - a_i|_inf <= l_i + |b_i|``; the linear least squares of the sphere equations
differenced against cable 1, ``c_i = a_i - b_i``) and taut's :func:`estimate_pose`.

Printed as one JSON line, with the load average.  Usage: ``python benchmarks/kinematics.py [warm|cold|all]``.
"""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from taut.allocation import Allocator
from taut.config import load_config
from taut.robots import Pose, SpatialRobot, load_robot
from taut.robots import forward_kinematics as kin
from taut.sim.scenario import build_scenario
from taut.tasks import problem_at
from taut.workspace import wrench_feasible
from taut.workspace.grid import default_bounds
from taut_bench.machine import load_average
from taut_bench.metrics import time_summary

SPATIAL = ("cogiro", "ipanema3", "caroca", "cable_robot_simulator")


def warm(ticks: int = 15_000) -> dict[str, Any]:
    """Per-tick FK and DAQP allocation times along cogiro-pick's reference, interleaved."""
    scenario = build_scenario(load_config("cogiro-pick"))
    robot = scenario.robot
    assert isinstance(robot, SpatialRobot)
    motions = [scenario.trajectory(k * 1e-3) for k in range(ticks)]
    poses = Pose(np.array([m.position for m in motions]), np.array([m.rotation for m in motions]))
    exact = robot.lengths(poses)
    noisy = exact + np.random.default_rng(0).normal(scale=1e-4, size=exact.shape)
    allocator = Allocator("daqp")
    problems = [problem_at(robot, poses[k]) for k in range(0, ticks, 10)]
    out: dict[str, Any] = {}
    for label, lengths in (("exact", exact), ("noise_1e-4", noisy)):
        tracker = kin.PoseTracker(robot, poses[0])
        fk, tick, backend, steps, statuses = [], [], [], [], []
        allocator.reset()
        for k in range(ticks):
            row = np.ascontiguousarray(lengths[k])
            start = time.perf_counter()
            statuses.append(tracker.update(row))
            fk.append(time.perf_counter() - start)
            steps.append(tracker.iterations)
            if k % 10 == 0:
                start = time.perf_counter()
                result = allocator.solve(problems[k // 10])
                tick.append(time.perf_counter() - start)
                backend.append(result.solve_time)
        micro = {name: np.array(values) * 1e6 for name, values in (("fk", fk), ("daqp_tick", tick),
                                                                    ("daqp_call", backend))}
        start, cpu = time.perf_counter(), time.process_time()
        batched = robot.forward_kinematics(lengths[1:], guess=poses[:-1])
        batched_wall, batched_cpu = time.perf_counter() - start, time.process_time() - cpu
        out[label] = {**{name: time_summary(v) for name, v in micro.items()},
                      "fk_over_daqp_tick": float(np.median(micro["fk"]) / np.median(micro["daqp_tick"])),
                      "steps_median": float(np.median(steps)), "steps_max": int(np.max(steps)),
                      "converged": float(np.mean(np.array(statuses) == "converged")),
                      "batched_us_per_solve": batched_wall / (ticks - 1) * 1e6,
                      "batched_cpu_us_per_solve": batched_cpu / (ticks - 1) * 1e6,
                      "batched_converged": float(np.mean(batched.status == "converged"))}
    return out


def workspace_poses(robot: SpatialRobot, count: int, rng: np.random.Generator, max_angle: float = 0.5) -> Pose:
    """``count`` wrench-feasible poses (module docstring)."""
    lower, upper = default_bounds(robot)
    kept_p, kept_r, found = [], [], 0
    while found < count:
        positions = rng.uniform(lower, upper, (2 * count, 3))
        axes = rng.normal(size=(2 * count, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        angles = max_angle * rng.uniform(0.0, 1.0, (2 * count, 1)) ** (1.0 / 3.0)   # uniform in the ball
        rotations = Rotation.from_rotvec(axes * angles).as_matrix()
        feasible = wrench_feasible(robot, Pose(positions, rotations)).feasible
        kept_p.append(positions[feasible])
        kept_r.append(rotations[feasible])
        found += int(feasible.sum())
    return Pose(np.concatenate(kept_p)[:count], np.concatenate(kept_r)[:count])


def wirex_box(robot: SpatialRobot, lengths: np.ndarray) -> np.ndarray:
    """WireX's basic estimate: the centre of the intersection of the boxes around each exit."""
    reach = lengths + np.linalg.norm(robot.platform_anchors, axis=1)
    lower = np.max(robot.frame_anchors[None] - reach[:, :, None], axis=1)
    upper = np.min(robot.frame_anchors[None] + reach[:, :, None], axis=1)
    return 0.5 * (lower + upper)


def wirex_intersection(robot: SpatialRobot, lengths: np.ndarray) -> np.ndarray:
    """WireX's intersection estimate: sphere equations differenced against the first cable, R = I."""
    centres = robot.frame_anchors - robot.platform_anchors
    matrix = 2.0 * (centres[1:] - centres[0])
    squared = np.einsum("ij,ij->i", centres, centres)
    rhs = (squared[1:] - squared[0])[None, :] - (lengths[:, 1:] ** 2 - lengths[:, :1] ** 2)
    return np.linalg.lstsq(matrix, rhs.T, rcond=None)[0].T


def correct(truth: Pose, position: np.ndarray, rotation: np.ndarray, status: np.ndarray) -> np.ndarray:
    """Which solves converged (status code 0 or name) to the drawn poses within 1e-9 m and 1e-9 rad."""
    angle = Rotation.from_matrix(rotation @ np.swapaxes(truth.rotation, 1, 2)).magnitude()
    error = np.linalg.norm(position - truth.position, axis=1)
    return np.asarray((status == 0) | (status == "converged")) & (error <= 1e-9) & (angle <= 1e-9)


def cold(count: int = 10_000) -> dict[str, Any]:
    """Cold-solve success per robot and the single-start success of each estimator."""
    out: dict[str, Any] = {}
    for name in SPATIAL:
        straight = load_robot(name, kind="spatial")
        heights = straight.frame_anchors[:, 2]
        up = heights >= 0.5 * (heights.min() + heights.max())
        with_pulleys = straight.with_pulleys(np.where(up[:, None], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]), 0.05)
        poses = workspace_poses(straight, count, np.random.default_rng(1))
        for label, robot in ((name, straight), (f"{name}+pulleys", with_pulleys)):
            lengths = robot.lengths(poses)
            start, cpu = time.perf_counter(), time.process_time()
            result = robot.forward_kinematics(lengths)
            wall, cpu = time.perf_counter() - start, time.process_time() - cpu

            good = correct(poses, result.pose.position, result.pose.rotation, result.status)
            single: dict[str, float] = {}
            identity = np.broadcast_to(np.eye(3), (count, 3, 3))
            for estimator, starts in (("wirex_box", wirex_box(robot, lengths)),
                                      ("wirex_intersection", wirex_intersection(robot, lengths)),
                                      ("taut_estimate", kin.estimate_pose(robot, lengths).position)):
                solved = kin._solve_spatial(robot, lengths, starts, identity, kin.STEP_TOLERANCE,
                                            kin.MAX_ITERATIONS)
                single[estimator] = float(np.mean(correct(poses, solved[0], solved[1], solved[4])))
            failures = [{"pose": int(k), "position": poses.position[k].round(4).tolist(),
                         "rotation_vector": Rotation.from_matrix(poses.rotation[k]).as_rotvec().round(4).tolist(),
                         "status": str(result.status[k]), "max_residual_m": float(result.max_residual[k])}
                        for k in np.flatnonzero(~good)]
            out[label] = {"poses": count, "correct": float(good.mean()), "failures": failures,
                          "single_start_correct": single, "steps_median": float(np.median(result.iterations)),
                          "wall_s": wall, "us_per_solve": wall / count * 1e6,
                          "cpu_us_per_solve": cpu / count * 1e6}
    return out


if __name__ == "__main__":
    part = sys.argv[1] if len(sys.argv) > 1 else "all"
    report: dict[str, Any] = {"load_average_before": load_average()}
    if part in ("warm", "all"):
        report["warm"] = warm()
    if part in ("cold", "all"):
        report["cold"] = cold()
    report["load_average_after"] = load_average()
    print(json.dumps(report))
