"""The statics of CoGiRo with ideal, elastic and sagging cables, timed side by side pose by pose.

``taut.tasks.statics_at`` allocates once for straight cables and iterates allocations on the sagging cables'
directions until the tensions settle (docs/cables.md).  This script times the three cable models on the same
poses (home, then ``POSES`` random feasible ones in the frame), the models' order turned by one at every pose
and every pass, and prints the median wall time per call, the median number of allocations and the ratio to the
ideal robot's single allocation, with the machine's load before and after (it is shared).

Usage: ``python benchmarks/cable_statics.py [PASSES] [POSES]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from taut.robots import Pose, load_robot
from taut.tasks import statics_at
from taut.workspace.grid import default_bounds
from taut_bench.machine import load_average

MODELS = ("ideal", "elastic", "sagging")


def poses(count: int) -> list[Pose]:
    """Home (0, 0, 2.5) m and ``count`` random positions in the middle of the frame's box, identity orientation."""
    robot = load_robot("cogiro")
    lower, upper = default_bounds(robot)
    centre, half = (lower + upper) / 2, (upper - lower) / 2
    rng = np.random.default_rng(0)
    positions = centre + rng.uniform(-0.6, 0.6, (count, 3)) * half
    positions[:, 2] = rng.uniform(0.5, 4.0, count)
    return [Pose([0.0, 0.0, 2.5], np.eye(3)), *(Pose(p, np.eye(3)) for p in positions)]


def main(passes: int, count: int) -> None:
    """Print per model and pose set the median seconds per statics call, its allocations and the ratio to ideal."""
    robots = {model: load_robot("cogiro").with_cable_model(model) if model != "ideal" else load_robot("cogiro")
              for model in MODELS}
    every = poses(count)
    for robot in robots.values():          # the compiled kernels and the back-end load outside the timing
        statics_at(robot, every[0])
    seconds = {model: np.full((passes, len(every)), np.nan) for model in MODELS}
    allocations = {model: np.zeros(len(every), dtype=int) for model in MODELS}
    usable = np.ones(len(every), dtype=bool)
    print(f"load average before {load_average()}")
    for k in range(passes):
        for j, pose in enumerate(every):
            turn = (k + j) % len(MODELS)
            for model in MODELS[turn:] + MODELS[:turn]:
                started = time.perf_counter()
                statics = statics_at(robots[model], pose)
                seconds[model][k, j] = time.perf_counter() - started
                allocations[model][j] = statics.iterations
                usable[j] &= bool(statics.allocation.usable and statics.converged)
    print(f"load average after  {load_average()}")
    per_pose = {model: np.median(values, axis=0) for model, values in seconds.items()}
    kept = np.flatnonzero(usable[1:]) + 1
    print(f"{len(kept)} of {count} random poses feasible and converged for every model; medians of {passes} passes")
    for label, index in (("home", np.array([0])), ("random poses", kept)):
        ideal = float(np.median(per_pose["ideal"][index]))
        for model in MODELS:
            median = float(np.median(per_pose[model][index]))
            taken = allocations[model][index]
            print(f"{label:13s} {model:8s} {1e3 * median:8.2f} ms  allocations median {np.median(taken):4.0f} "
                  f"(range {taken.min()}-{taken.max()})  x{median / ideal:6.1f} the ideal robot")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5, int(sys.argv[2]) if len(sys.argv) > 2 else 60)
