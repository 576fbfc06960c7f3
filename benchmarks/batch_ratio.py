"""``allocate_batch`` of two source trees side by side: CPU per problem, interleaved run by run.

Each run is a fresh interpreter with ``PYTHONPATH`` selecting a tree's ``src``; it loads the batch's kernels,
calls it once, then times ``ROUNDS`` calls with ``time.thread_time`` (CPU of the calling thread, so a
descheduled moment does not count) and prints the median per problem.  The trees alternate, the order
swapped each round.  Problems: the crane's 5x6 static grid with the psi_b term (the bench's batch set,
``taut_bench.sets.static_grid``) and random 6x7 ones with one quadratic term (r = 1 at m = 6).

Usage: ``python benchmarks/batch_ratio.py BEFORE_SRC AFTER_SRC [ROUNDS_OF_RUNS]``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

import numpy as np

SIZE = 10_000
ROUNDS = 15


def problems(shape: str) -> dict[str, np.ndarray | float]:
    """The batch's arguments for ``shape`` ``"5x6"`` (the crane's grid) or ``"6x7"`` (random, seeded)."""
    if shape == "5x6":
        from taut_bench.sets.static_grid import grid_arrays

        side = math.ceil(math.sqrt(SIZE))
        grid = grid_arrays(side, side)
        return {"W": grid.W[:SIZE], "w": grid.w[:SIZE], "t_min": grid.t_min, "t_max": grid.t_max,
                "term_a": grid.a[:SIZE], "term_b": grid.b[:SIZE], "rho": grid.rho}
    rng = np.random.default_rng(6)
    W = rng.normal(size=(SIZE, 6, 7))
    tensions = rng.uniform(30.0, 350.0, size=(SIZE, 7))
    return {"W": W, "w": np.einsum("kij,kj->ki", W, tensions), "t_min": 10.0, "t_max": 400.0,
            "term_a": rng.normal(size=(SIZE, 7)), "term_b": rng.normal(size=SIZE) * 100.0, "rho": 0.5}


def child() -> None:
    """Time the batch of the tree on ``sys.path`` and print JSON: µs of CPU per problem, compile seconds."""
    import taut.jit
    from taut.allocation import allocate_batch

    out: dict[str, object] = {}
    for shape in ("5x6", "6x7"):
        arguments = problems(shape)
        first = allocate_batch(**arguments)  # type: ignore[arg-type]
        times = []
        for _ in range(ROUNDS):
            start = time.thread_time()
            allocate_batch(**arguments)  # type: ignore[arg-type]
            times.append((time.thread_time() - start) / SIZE * 1e6)
        out[shape] = {"us": float(np.median(times)), "optimal": int(np.sum(first.status == 0)),
                      "statuses": np.bincount(first.status, minlength=4).tolist()}
    out["loads"] = [(load.name, load.compiled, round(load.seconds, 2)) for load in taut.jit.loads()]
    print(json.dumps(out))


def main(before: str, after: str, rounds: int) -> None:
    """Alternate the two trees ``rounds`` times and print each run and the medians."""
    runs: dict[str, list[dict]] = {"before": [], "after": []}
    for index in range(rounds):
        order = [("before", before), ("after", after)]
        for label, src in order if index % 2 == 0 else order[::-1]:
            environment = {**os.environ, "PYTHONPATH": src}
            done = subprocess.run([sys.executable, __file__, "--child"], env=environment, capture_output=True,
                                  text=True, check=True)
            result = json.loads(done.stdout.splitlines()[-1])
            runs[label].append(result)
            print(label, {shape: result[shape] for shape in ("5x6", "6x7")}, flush=True)
    with open("/proc/loadavg") as handle:
        print("load", handle.read().strip())
    for shape in ("5x6", "6x7"):
        medians = {label: float(np.median([run[shape]["us"] for run in results])) for label, results in runs.items()}
        print(f"{shape}: before {medians['before']:.3f} us, after {medians['after']:.3f} us per problem, "
              f"ratio {medians['after'] / medians['before']:.2f}")
    print("after, loads of its last run:", runs["after"][-1]["loads"])


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        child()
    else:
        main(sys.argv[1], sys.argv[2], int(sys.argv[3]) if len(sys.argv) > 3 else 3)
