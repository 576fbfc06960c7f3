"""What a fresh process pays before its first tick: each step of a warm start, and a first-ever compile.

A warm start (the kernels cached) is timed step by step in fresh interpreters: importing numpy, importing
numba, numba's target tables (``target_context.refresh()``, which numba's first cached load runs: the typing
and lowering tables every kernel needs, which import ``numba.np.linalg`` and scipy.linalg), ``from taut
import Allocator``, ``Allocator(BACKEND)`` (loading its kernels) and the first solve of a 5x6 problem; each
step's wall time (``time.perf_counter``) and the process's CPU time, the median over the runs. A first
compile is the same process with an empty ``NUMBA_CACHE_DIR`` of its own: the wall and CPU time of
``Allocator(BACKEND)`` and a solve, and the kernels numba compiled (``taut.jit.loads()``).

Usage: ``python benchmarks/startup.py [warm RUNS | cold RUNS] [BACKEND]`` (default ``warm 5 daqp``).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile

from taut.machine import load_average

#: Run in a fresh interpreter: times each step, prints one JSON line.
CHILD = r"""
import json, sys, time
steps, start = {}, time.perf_counter()
def mark(name):
    global start
    now = time.perf_counter()
    steps[name] = now - start
    start = now
import numpy as np
mark("numpy")
import numba
mark("import numba")
from numba.core.registry import cpu_target
cpu_target.target_context.refresh()
mark("numba's target tables")
from taut import AllocationProblem, Allocator
mark("from taut import Allocator")
allocator = Allocator(sys.argv[1])
mark("Allocator(...)")
W = np.array([[1.0, 0.5, 0.0, -0.5, -1.0, 0.2], [0.3, 1.0, 1.0, 1.0, 0.3, 0.1], [0.2, -0.1, 0.0, 0.1, -0.2, 0.3],
              [0.0, 0.4, -0.4, 0.2, 0.1, -0.3], [0.5, 0.0, 0.3, -0.2, 0.1, 0.4]])
result = allocator.solve(AllocationProblem(W, W @ np.full(6, 200.0), 50.0, 1000.0))
mark("first solve")
if result.status.name != "OPTIMAL":
    raise SystemExit(f"first solve: {result.status.name}")
from taut import jit
print(json.dumps({"steps": steps, "cpu_s": time.process_time(),
                  "compiled": sum(1 for load in jit.loads() if load.compiled)}))
"""


def run_child(backend: str, cache_dir: str | None) -> dict:
    """One fresh interpreter's steps; ``cache_dir`` an empty numba cache for a first compile."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    done = subprocess.run([sys.executable, "-c", CHILD, backend], env=env, capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(mode: str, runs: int, backend: str) -> None:
    """Print each step's median over ``runs`` fresh processes, with the load average before and after."""
    print(f"load average {load_average()}")
    if mode == "warm":
        run_child(backend, None)  # the kernels compiled and cached, if they were not
    records = []
    for _ in range(runs):
        if mode == "cold":
            with tempfile.TemporaryDirectory() as cache_dir:
                records.append(run_child(backend, cache_dir))
        else:
            records.append(run_child(backend, None))
    for step in records[0]["steps"]:
        values = [record["steps"][step] for record in records]
        print(f"{step:28s} median {statistics.median(values):7.3f} s   ({min(values):.3f}-{max(values):.3f})")
    total = [sum(record["steps"].values()) for record in records]
    cpu = [record["cpu_s"] for record in records]
    print(f"{'total, wall':28s} median {statistics.median(total):7.3f} s   ({min(total):.3f}-{max(total):.3f})")
    print(f"{'total, CPU':28s} median {statistics.median(cpu):7.3f} s   ({min(cpu):.3f}-{max(cpu):.3f})")
    print(f"kernels compiled: {sorted({record['compiled'] for record in records})}")
    print(f"load average {load_average()}")


if __name__ == "__main__":
    arguments = sys.argv[1:]
    main(arguments[0] if arguments else "warm", int(arguments[1]) if len(arguments) > 1 else 5,
         arguments[2] if len(arguments) > 2 else "daqp")
