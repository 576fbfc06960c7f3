"""Start-up: what ``from taut import Allocator``, an allocator and a closed-loop run load, and when.

One fresh interpreter (the loads and imports of a process are what is checked;
this one has loaded everything by now) does, in order: ``from taut import
Allocator``; allocators of nine back-ends, each with feasible and infeasible
ticks from a problem and from arrays; a kernel called from Python before its
load; a planar run, a spatial run and a spatial run with the sensing stage,
50 ticks each, noting the loads and the imported modules before each run's first
tick (the ``stop`` callable is called before every tick).  The kernels come
from numba's cache when the suite has compiled them already, else they are
compiled there (slow, but the same sets).
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import pytest

from taut.jit import COMPILED

pytestmark = pytest.mark.skipif(not COMPILED, reason="what is loaded is numba's compiled kernels")

#: Kernels a planar run must not load (the spatial robots', the spatial plant's and the spatial laws).
SPATIAL = ("taut.robots.spatial_kernels.", "taut.robots.spatial_dynamics.", "taut.robots.rotation_kernels.",
           "taut.sim.plant_kernels.spatial_period", "taut.control.tracking.spatial")
#: Back-ends whose ticks are checked to load nothing (each method family once; 2 x 3 problems, r = 1); the
#: puncture method before the closed forms whose kernels it calls.
BACKENDS = ("daqp", "puncture", "closed-form", "closed-form:pott", "closed-form:improved", "interval", "osqp",
            "clarabel", "qpsolvers:daqp")

#: (scenario, overrides) of the runs, the planar one first: no spatial kernel is loaded before it.
RUNS = (("crane-reduced", {}), ("cogiro-pick", {}), ("cogiro-pick", {"sensing.length_noise": 1e-4}))

_SCRIPT = """
import json, sys
import numpy as np
from taut import Allocator, AllocationProblem, jit

def names(start=0):
    return [load.name for load in jit.loads()[start:]]

found = {"imported": {"scipy.optimize": "scipy.optimize" in sys.modules,
                      "taut.sim": "taut.sim.closed_loop" in sys.modules,
                      "taut.robots": any(m.startswith("taut.robots.") for m in sys.modules)},
         "after_import": names(), "backends": {}, "runs": []}
W = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]])
backends, runs = json.loads(sys.argv[1]), json.loads(sys.argv[2])
for name in backends:
    before = len(jit.loads())
    allocator = Allocator(name)
    made = len(jit.loads())
    feasible = allocator.solve(AllocationProblem(W=W, w=np.array([3.0, 0.0]), t_min=0.1, t_max=10.0))
    optimize = "scipy.optimize" in sys.modules
    allocator.solve_arrays(W, np.array([3.0, 0.1]), 0.1, 10.0)
    infeasible = allocator.solve(AllocationProblem(W=W, w=np.array([100.0, 0.0]), t_min=0.1, t_max=10.0))
    allocator.solve_arrays(W, np.array([100.0, 0.1]), 0.1, 10.0)
    found["backends"][name] = {"made": names(before)[:made - before], "on_ticks": names(made),
                               "optimize": optimize, "statuses": [feasible.status.value, infeasible.status.value],
                               "sum": float(feasible.tensions.sum())}

from taut.robots.ship import sum_of_sinusoids
before = len(jit.loads())
amplitude, omega, phase = np.array([0.3, 0.1]), np.array([0.5, 1.7]), np.array([0.2, -1.0])
try:
    sum_of_sinusoids(amplitude, omega, phase, "1.0")      # loads, then refuses what does not convert to a float
    refused = False
except TypeError:
    refused = True
compiled = sum_of_sinusoids(amplitude, np.repeat(omega, 2)[::2], phase, 1.25)    # a strided view: layout "A"
found["declared"] = {"refused": refused, "same": list(compiled) == list(sum_of_sinusoids.py_func(
    amplitude, omega, phase, 1.25)), "signatures": len(sum_of_sinusoids.signatures), "loads": names(before)}

from taut import load_config, run_closed_loop
for scenario, overrides in runs:
    config = load_config(scenario, overrides={"simulation.duration": 0.05, **overrides})
    seen = {}

    def stop():
        if not seen:
            seen["loads"], seen["modules"] = len(jit.loads()), set(sys.modules)
        return False

    before = len(jit.loads())
    result = run_closed_loop(config, stop=stop)
    found["runs"].append({"before_first_tick": names(before)[:seen["loads"] - before],
                          "during": names(seen["loads"]), "imported_during": sorted(set(sys.modules) - seen["modules"]),
                          "ticks": len(result.log["t"]), "completed": result.completed})
print(json.dumps(found))
"""


@pytest.fixture(scope="module")
def found() -> dict[str, Any]:
    run = subprocess.run([sys.executable, "-c", _SCRIPT, json.dumps(BACKENDS), json.dumps(RUNS)],
                         capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.splitlines()[-1])


def test_importing_the_allocator_loads_no_kernel_and_imports_no_solver_or_robot(found: dict[str, Any]) -> None:
    assert found["imported"] == {"scipy.optimize": False, "taut.sim": False, "taut.robots": False}
    assert found["after_import"] == []


@pytest.mark.parametrize("backend", BACKENDS)
def test_an_allocator_loads_its_kernels_when_made_and_its_ticks_load_nothing(found: dict[str, Any],
                                                                              backend: str) -> None:
    result = found["backends"][backend]
    # ticks, feasible and infeasible, from a problem and from arrays, load nothing the allocator did not
    assert result["on_ticks"] == []
    assert result["statuses"][0] in ("optimal", "feasible")
    assert result["statuses"][1] not in ("optimal", "feasible")
    assert result["sum"] == pytest.approx(3.0, abs=1e-6)
    if backend == "daqp":                       # the first: it loads the shared kernels, and only allocation's
        assert result["made"] and all(name.startswith("taut.allocation.") for name in result["made"])
        assert result["optimize"] is False      # scipy.optimize waits for the first infeasible tick


def test_a_kernel_called_before_its_load_loads_its_declared_version_only(found: dict[str, Any]) -> None:
    declared = found["declared"]
    assert declared["refused"] and declared["same"]
    assert declared["signatures"] == 1
    assert declared["loads"] == ["taut.robots.ship.sum_of_sinusoids"]


def test_a_planar_run_loads_no_spatial_kernel(found: dict[str, Any]) -> None:
    loaded = found["runs"][0]["before_first_tick"]
    assert "taut.sim.plant_kernels.planar_period" in loaded
    assert not [kernel for kernel in loaded if kernel.startswith(SPATIAL)]


@pytest.mark.parametrize(("index", "present"), [
    (0, "taut.sim.plant_kernels.planar_period"),
    (1, "taut.sim.plant_kernels.spatial_period"),
    (2, "taut.robots.kinematics_kernels.solve_lengths"),
])
def test_a_run_loads_everything_before_its_first_tick(found: dict[str, Any], index: int, present: str) -> None:
    run = found["runs"][index]
    assert run["completed"] and run["ticks"] == 50
    assert present in run["before_first_tick"]
    # everything a tick calls was loaded before the first one, and no tick imported a module
    assert run["during"] == []
    assert run["imported_during"] == []


_THREADS = """
import threading
from taut import Allocator, jit

barrier, errors, allocators = threading.Barrier(4), [], []

def make():
    barrier.wait()
    try:
        allocators.append(Allocator("closed-form"))
    except Exception as error:
        errors.append(repr(error))

threads = [threading.Thread(target=make) for _ in range(4)]
for thread in threads:
    thread.start()
for thread in threads:
    thread.join()
names = [load.name for load in jit.loads()]
print(len(allocators), errors[:1], len(names) == len(set(names)))
"""


def test_threads_making_allocators_at_once_load_each_kernel_once() -> None:
    """Four threads make their first allocators at the same moment in a fresh interpreter: each kernel is loaded
    once, by one of them, and every thread gets its allocator (before, the first thread's load disabled numba's
    compiling while the others were inside it: 'compilation disabled' in three of four)."""
    run = subprocess.run([sys.executable, "-c", _THREADS], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["4", "[]", "True"], run.stdout
