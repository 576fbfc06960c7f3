"""The compiled kernels also run as plain Python (``NUMBA_DISABLE_JIT=1``), where a debugger can step through them.

The allocation layer's tests (with the conformance suite of every
back-end, whose answers the tick's verification checks), the spatial
dynamics' (whose Newton-Euler kernels the plant and the tracking laws
call), the planar robot's, ship's
and sliding-mode law's (structure matrix, D, accelerations, the ship's axes,
the computed bound, eq. 21) and the closed loop's compiled periods, laws and
rotation conversions run again in a subprocess with numba's switch
off: the same checks must hold for the same code run by the interpreter (a
difference between the two, such as ``math.sqrt`` raising where compiled code
returns NaN, fails here).  The tests marked slow are left out there: they are
long runs (energy over many periods, thread storms, fuzzing) of kernels the
quick tests of the same files already run once each.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).parent
SUBSET = ["test_problem.py", "test_closed_forms.py", "test_batch.py", "test_allocator.py", "test_backends_suite.py",
          "test_reliability_allocation.py", "test_spatial_dynamics.py", "test_robots.py", "test_dynamics.py",
          "test_control.py", "test_planar_kernels.py", "test_loop_kernels.py"]


@pytest.mark.integration
def test_the_kernel_tests_pass_with_the_kernels_run_as_python() -> None:
    environment = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    probe = subprocess.run([sys.executable, "-c", "import taut.jit; print(taut.jit.COMPILED)"], env=environment,
                           capture_output=True, text=True, timeout=120)
    assert probe.stdout.strip() == "False", probe.stderr
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow",
                           *[str(TESTS / name) for name in SUBSET]], env=environment, capture_output=True, text=True,
                          timeout=900, cwd=TESTS.parent)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
