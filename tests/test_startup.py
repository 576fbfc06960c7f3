"""Start-up: what ``from taut import Allocator``, an allocator and a closed-loop run load, and when.

Each check runs in a fresh interpreter (the loads and imports of a process are
what is checked; this one has loaded everything by now).  The kernels come from
numba's cache when the suite has compiled them already, else they are compiled
there (slow, but the same sets).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from taut.jit import COMPILED

pytestmark = pytest.mark.skipif(not COMPILED, reason="what is loaded is numba's compiled kernels")

#: Modules a planar run must not load kernels from (and the spatial plant's period).
SPATIAL = ("taut.robots.spatial_kernels.", "taut.robots.spatial_dynamics.", "taut.robots.rotation_kernels.",
           "taut.sim.plant_kernels.spatial_period", "taut.control.tracking.spatial")
PLANAR = ("taut.robots.planar_kernels.", "taut.sim.plant_kernels.planar_period", "taut.control.controller.dual",
          "taut.control.tracking.planar")


def _run(code: str, *args: str) -> dict:
    run = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.splitlines()[-1])


#: Back-ends whose ticks are checked to load nothing (each method family once; 2 x 3 problems, r = 1).
BACKENDS = ("daqp", "closed-form", "closed-form:pott", "closed-form:improved", "interval", "osqp", "clarabel",
            "qpsolvers:daqp")


def test_an_allocator_loads_its_kernels_when_made_and_its_ticks_load_nothing() -> None:
    found = _run("""
import json, sys
import numpy as np
from taut import Allocator, AllocationProblem, jit
imported = {"scipy.optimize": "scipy.optimize" in sys.modules, "taut.sim": "taut.sim.closed_loop" in sys.modules,
            "taut.robots": any(m.startswith("taut.robots.") for m in sys.modules)}
after_import = [load.name for load in jit.loads()]
W = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]])
backends = {}
for name in sys.argv[1:]:
    allocator = Allocator(name)
    made = len(jit.loads())
    feasible = allocator.solve(AllocationProblem(W=W, w=np.array([3.0, 0.0]), t_min=0.1, t_max=10.0))
    optimize = "scipy.optimize" in sys.modules
    allocator.solve_arrays(W, np.array([3.0, 0.1]), 0.1, 10.0)
    infeasible = allocator.solve(AllocationProblem(W=W, w=np.array([100.0, 0.0]), t_min=0.1, t_max=10.0))
    allocator.solve_arrays(W, np.array([100.0, 0.1]), 0.1, 10.0)
    backends[name] = {"made": [load.name for load in jit.loads()[:made]],
                      "on_ticks": [load.name for load in jit.loads()[made:]], "optimize": optimize,
                      "statuses": [feasible.status.value, infeasible.status.value],
                      "sum": float(feasible.tensions.sum())}
print(json.dumps({"imported": imported, "after_import": after_import, "backends": backends}))
""", *BACKENDS)
    assert found["imported"] == {"scipy.optimize": False, "taut.sim": False, "taut.robots": False}
    assert found["after_import"] == []
    daqp = found["backends"]["daqp"]
    assert daqp["made"] and all(name.startswith("taut.allocation.") for name in daqp["made"]), daqp["made"]
    assert daqp["optimize"] is False                  # scipy.optimize waits for the first infeasible tick
    for name, backend in found["backends"].items():
        # ticks, feasible and infeasible, from a problem and from arrays, load nothing the allocator did not
        assert backend["on_ticks"] == [], (name, backend["on_ticks"])
        assert backend["statuses"][0] in ("optimal", "feasible") and backend["statuses"][1] not in ("optimal",
                                                                                                   "feasible")
        assert backend["sum"] == pytest.approx(3.0, abs=1e-6), name


_RUN = """
import json, sys
from taut import jit, load_config, run_closed_loop
config = load_config("{name}", overrides={{"simulation.duration": {duration}, {extra}}})
seen = {{}}

def stop():
    if not seen:
        seen["loads"], seen["modules"] = len(jit.loads()), set(sys.modules)
    return False

result = run_closed_loop(config, stop=stop)
print(json.dumps({{"loads": [load.name for load in jit.loads()], "before_first_tick": seen["loads"],
                  "imported_during_run": sorted(set(sys.modules) - seen["modules"]),
                  "ticks": len(result.log["t"]), "completed": result.completed}}))
"""


@pytest.mark.parametrize(("name", "extra", "absent", "present"), [
    ("crane-reduced", "", SPATIAL, "taut.sim.plant_kernels.planar_period"),
    ("cogiro-pick", "", PLANAR, "taut.sim.plant_kernels.spatial_period"),
    ("cogiro-pick", '"sensing.length_noise": 1e-4', PLANAR, "taut.robots.kinematics_kernels.solve_lengths"),
])
def test_a_run_loads_its_plant_kinds_kernels_only_and_all_before_its_first_tick(name: str, extra: str,
                                                                                 absent: tuple[str, ...],
                                                                                 present: str) -> None:
    duration = 0.05
    found = _run(_RUN.format(name=name, duration=duration, extra=extra))
    assert found["completed"] and found["ticks"] == round(duration * 1000)
    loaded = found["loads"]
    assert present in loaded
    assert not [kernel for kernel in loaded if kernel.startswith(absent)]
    # everything a tick calls was loaded before the first one, and no tick imported a module
    assert len(loaded) == found["before_first_tick"], loaded[found["before_first_tick"]:]
    assert found["imported_during_run"] == []


def test_a_kernel_called_before_its_load_loads_its_declared_version_only() -> None:
    found = _run("""
import json
import numpy as np
from taut import jit
from taut.robots.ship import sum_of_sinusoids
amplitude, omega, phase = np.array([0.3, 0.1]), np.array([0.5, 1.7]), np.array([0.2, -1.0])
try:
    sum_of_sinusoids(amplitude, omega, phase, "1.0")      # loads, then refuses what does not convert to a float
    refused = False
except TypeError:
    refused = True
compiled = sum_of_sinusoids(amplitude, np.repeat(omega, 2)[::2], phase, 1.25)    # a strided view: layout "A"
python = sum_of_sinusoids.py_func(amplitude, omega, phase, 1.25)
print(json.dumps({"refused": refused, "same": list(compiled) == list(python),
                  "signatures": len(sum_of_sinusoids.signatures), "loads": [load.name for load in jit.loads()]}))
""")
    assert found["refused"] and found["same"]
    assert found["signatures"] == 1
    assert found["loads"] == ["taut.robots.ship.sum_of_sinusoids"]
