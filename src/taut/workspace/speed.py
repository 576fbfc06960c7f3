"""Workspace speed: poses per second of the exact method vs one HiGHS LP per pose, measured side by side.

``python -m taut.workspace.speed [--robot cogiro] [--poses 100000] [--lp-poses 2000] [--rounds 5]
[--order grid|random] [--lp-all] [--conditions] [--out FILE.json]``

``--conditions`` times every workspace condition of :mod:`taut.workspace.conditions`
instead (``dynamic-feasible`` on the 8 vertices of a +-1 m/s^2 box of
translational accelerations), each on all the poses, against one LP per pose
timed in the same rounds, and wrench closure also against its own LP.

Both methods run end to end through :func:`taut.workspace.wrench_feasible`
(structure matrices, margins, certificate checks) on the same poses: a grid of
``--poses`` positions over the frame (``--order grid``, the order a workspace
sweep has) or the same positions shuffled (``random``), the home orientation,
the static wrench.  The LP is timed on ``--lp-poses`` of them spread over the
set (it is far slower per pose); ``--lp-all`` also runs it once over all poses.
Rounds alternate which method goes first; medians are reported with the
machine's load (it is shared), and the verdicts of the two methods are compared
on every pose the LP solved.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from taut.io import write_json
from taut.machine import load_average
from taut.robots.loader import load_robot
from taut.robots.pose import Pose
from taut.robots.spatial import SpatialRobot
from taut.workspace.feasibility import wrench_feasible
from taut.workspace.grid import PositionGrid, default_bounds


def _positions(robot: SpatialRobot, count: int, order: str) -> np.ndarray:
    lower, upper = default_bounds(robot)
    step = (float(np.prod(upper - lower)) / count) ** (1.0 / 3.0)
    positions = PositionGrid.covering(lower, upper, step).positions()
    if order == "random":
        positions = positions[np.random.default_rng(0).permutation(len(positions))]
    return positions[:count]


def measure(robot: SpatialRobot, positions: np.ndarray, lp_count: int, rounds: int, lp_all: bool) -> dict[str, Any]:
    """Interleaved timings and verdict agreement (module docstring).

    Parameters
    ----------
    robot : SpatialRobot
        The robot.
    positions : ndarray
        (N, 3) positions of the platform, m (base frame).
    lp_count : int
        Poses the LP is timed on per round.
    rounds : int
        Rounds (they alternate which method goes first).
    lp_all : bool
        Also one LP pass over every pose.

    Returns
    -------
    dict
        Timings (s, poses per second) and the verdicts' agreement.
    """
    poses = Pose(positions, np.eye(3))
    wrench = robot.static_wrench(poses)
    subset = np.linspace(0, len(positions) - 1, lp_count).round().astype(int)
    wrench_feasible(robot, poses[:64], wrench[:64], method="exact")   # compile / load the kernel
    wrench_feasible(robot, poses[:8], wrench[:8], method="lp")
    exact_s, lp_s, mismatches, fallbacks = [], [], 0, 0
    exact = None
    for k in range(rounds):
        for method in (("exact", "lp") if k % 2 == 0 else ("lp", "exact")):
            started = time.perf_counter()
            if method == "exact":
                exact = wrench_feasible(robot, poses, wrench, method="exact")
                exact_s.append(time.perf_counter() - started)
                fallbacks = exact.n_lp
            else:
                lp = wrench_feasible(robot, poses[subset], wrench[subset], method="lp")
                lp_s.append(time.perf_counter() - started)
        assert exact is not None
        mismatches += int(np.count_nonzero(exact.feasible[subset] != lp.feasible))
    result: dict[str, Any] = {
        "poses": len(positions), "lp_poses_per_round": lp_count, "rounds": rounds,
        "exact_median_s": float(np.median(exact_s)), "exact_s": exact_s,
        "exact_poses_per_second": len(positions) / float(np.median(exact_s)),
        "lp_per_pose_median_s": float(np.median(lp_s)) / lp_count, "lp_s": lp_s,
        "lp_poses_per_second": lp_count / float(np.median(lp_s)),
        "verdict_mismatches_on_lp_poses": mismatches, "exact_lp_fallbacks": fallbacks,
        "fraction_feasible": float(np.mean(exact.feasible)) if exact is not None else None,
    }
    result["speedup"] = result["exact_poses_per_second"] / result["lp_poses_per_second"]
    if lp_all and exact is not None:
        started = time.perf_counter()
        every = wrench_feasible(robot, poses, wrench, method="lp")
        result["lp_all_s"] = time.perf_counter() - started
        result["lp_all_verdict_mismatches"] = int(np.count_nonzero(every.feasible != exact.feasible))
        result["lp_all_margin_max_abs_difference_N"] = float(np.max(np.abs(
            np.where(np.isfinite(every.margin), every.margin - exact.margin, 0.0))))
    return result


#: The acceleration set of dynamic-feasible in the measurement: +-1 m/s^2 along x, y and z (8 vertices).
ACCELERATIONS = (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)


def measure_conditions(robot: SpatialRobot, positions: np.ndarray, lp_count: int, rounds: int) -> dict[str, Any]:
    """Interleaved timings of every condition on all poses and of one LP per pose on ``lp_count`` of them.

    Parameters
    ----------
    rounds : int
        Rounds (each runs the conditions and the LPs in an order turned by one from the last).
    robot, positions, lp_count
        As for :func:`measure` (``lp_count`` poses for the LPs).

    Returns
    -------
    dict
        Per condition: median seconds for all poses, poses per second, the ratio to one LP per pose.
    """
    from taut.workspace.conditions import CONDITIONS, evaluate_conditions, wrench_closure

    poses = Pose(positions, np.eye(3))
    subset = poses[np.linspace(0, len(positions) - 1, lp_count).round().astype(int)]
    settings: dict[str, Any] = {"accelerations": ACCELERATIONS}
    evaluate_conditions(robot, poses[:64], CONDITIONS, **settings)       # compile / load the kernels
    def condition(name: str) -> Callable[[], object]:
        return lambda: evaluate_conditions(robot, poses, (name,), **settings)

    jobs = {name: condition(name) for name in CONDITIONS}
    jobs["lp"] = lambda: wrench_feasible(robot, subset, method="lp")
    jobs["wrench-closure lp"] = lambda: wrench_closure(robot, subset, method="lp")
    times: dict[str, list[float]] = {name: [] for name in jobs}
    order = list(jobs)
    for k in range(rounds):
        for name in order[k % len(order):] + order[:k % len(order)]:
            started = time.perf_counter()
            jobs[name]()
            times[name].append(time.perf_counter() - started)
    lp_per_pose = float(np.median(times["lp"])) / lp_count
    closure_lp_per_pose = float(np.median(times["wrench-closure lp"])) / lp_count
    result: dict[str, Any] = {"poses": len(positions), "lp_poses_per_round": lp_count, "rounds": rounds,
                              "lp_per_pose_median_s": lp_per_pose,
                              "wrench_closure_lp_per_pose_median_s": closure_lp_per_pose, "conditions": {}}
    for name in CONDITIONS:
        median = float(np.median(times[name]))
        result["conditions"][name] = {"median_s": median, "times_s": times[name],
                                      "poses_per_second": len(positions) / median,
                                      "ratio_to_one_lp_per_pose": lp_per_pose * len(positions) / median}
    closure = result["conditions"]["wrench-closure"]
    closure["ratio_to_its_lp"] = closure_lp_per_pose * len(positions) / closure["median_s"]
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the measurement with the options of the module docstring, print a summary, and write the JSON to ``--out``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code, 0.
    """
    parser = argparse.ArgumentParser(prog="python -m taut.workspace.speed", description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="cogiro")
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--lp-poses", type=int, default=2000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--order", choices=("grid", "random"), default="grid")
    parser.add_argument("--lp-all", action="store_true", help="also one LP pass over every pose (minutes)")
    parser.add_argument("--conditions", action="store_true", help="time every workspace condition instead")
    parser.add_argument("--out", type=Path, default=None, help="write the result as JSON")
    args = parser.parse_args(argv)
    robot = load_robot(args.robot, kind="spatial")
    positions = _positions(robot, args.poses, args.order)
    load_before = load_average()
    if args.conditions:
        result = measure_conditions(robot, positions, min(args.lp_poses, len(positions)), args.rounds)
        result |= {"robot": robot.name, "order": args.order, "load_average_before": load_before,
                   "load_average_after": load_average(), "cpus": os.cpu_count()}
        print(f"{robot.name}, {result['poses']} poses ({args.order} order), {args.rounds} interleaved rounds, "
              f"load average {load_before} -> {result['load_average_after']}")
        print(f"  one LP per pose: {result['lp_per_pose_median_s'] * 1e3:.2f} ms median")
        for name, figures in result["conditions"].items():
            print(f"  {name:18s} {figures['median_s']:7.2f} s = {figures['poses_per_second']:9,.0f} poses/s, "
                  f"{figures['ratio_to_one_lp_per_pose']:6.0f}x one LP per pose")
        closure = result["conditions"]["wrench-closure"]
        print(f"  wrench closure against its own LP: {closure['ratio_to_its_lp']:.0f}x")
        if args.out is not None:
            write_json(args.out, result)
        return 0
    result = measure(robot, positions, min(args.lp_poses, len(positions)), args.rounds, args.lp_all)
    result |= {"robot": robot.name, "order": args.order, "load_average_before": load_before,
               "load_average_after": load_average(), "cpus": os.cpu_count(), "python": platform.python_version(),
               "machine": platform.machine(), "command": "python -m taut.workspace.speed " + " ".join(
                   sys.argv[1:] if argv is None else argv)}
    print(f"{robot.name}, {result['poses']} poses ({args.order} order), {args.rounds} interleaved rounds, "
          f"load average {load_before} -> {result['load_average_after']} on {os.cpu_count()} CPUs")
    print(f"  exact: {result['exact_median_s']:.2f} s median for all poses = "
          f"{result['exact_poses_per_second']:,.0f} poses/s ({result['exact_lp_fallbacks']} LP fallbacks)")
    print(f"  LP:    {result['lp_per_pose_median_s'] * 1e3:.2f} ms per pose median = "
          f"{result['lp_poses_per_second']:,.0f} poses/s (on {result['lp_poses_per_round']} poses per round)")
    print(f"  speed-up {result['speedup']:.0f}x; verdict mismatches on the LP's poses: "
          f"{result['verdict_mismatches_on_lp_poses']}")
    if "lp_all_s" in result:
        print(f"  LP over all poses: {result['lp_all_s']:.1f} s, verdict mismatches "
              f"{result['lp_all_verdict_mismatches']}, largest margin difference "
              f"{result['lp_all_margin_max_abs_difference_N']:.2e} N")
    if args.out is not None:
        write_json(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
