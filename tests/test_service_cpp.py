"""The C++ example client (clients/cpp), built with CMake and run against a live ``taut serve``.

Its tensions along a short trajectory must equal the in-process Allocator's
on the very problems it sent (it prints W, w and T in full precision), and its
geometry must be the physics it claims: W's columns are unit vectors towards
the anchors and W T = m (a - g) holds.  The build needs cmake, g++, pkg-config,
cppzmq-dev and libmsgpack-cxx-dev: skipped without them, failed without them
when TAUT_REQUIRE_SYSTEM_PACKAGES=1 (tests/system_packages.py).
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from system_packages import CPP_CLIENT, require
from taut import AllocationProblem, Allocator, Status
from taut.service.process import ServerProcess

pytestmark = pytest.mark.integration

SOURCE = Path(__file__).resolve().parents[1] / "clients" / "cpp"
TICKS = 40


@pytest.fixture(scope="module")
def client_binary(tmp_path_factory) -> Path:
    require(CPP_CLIENT, "the C++ client of taut serve (clients/cpp)")
    build = tmp_path_factory.mktemp("cpp-build")
    for command in (["cmake", "-S", str(SOURCE), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release"],
                    ["cmake", "--build", str(build)]):
        done = subprocess.run(command, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, f"{' '.join(command)} failed:\n{done.stdout}\n{done.stderr}"
    return build / "taut_client"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cpp-serve")
    process = ServerProcess(folder, f"ipc://{folder / 'cpp.ipc'}").start()
    yield process
    assert process.stop() == 0


def parse(line: str) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    words = line.split()
    assert words[0] == "tick"
    status = words[2]
    t_at, W_at, w_at, r_at = (words.index(key) for key in ("T", "W", "w", "residual"))
    tensions = np.array(words[t_at + 1:W_at], dtype=float)
    W = np.array(words[W_at + 1:w_at], dtype=float).reshape(2, -1)
    w = np.array(words[w_at + 1:r_at], dtype=float)
    return status, tensions, W, w


@pytest.mark.parametrize("backend, max_rate", [("qpsolvers:daqp", 20.0), ("osqp", 0.0)])
def test_cpp_client_tensions_equal_the_in_process_allocator(client_binary, server, backend, max_rate):
    run = subprocess.run([str(client_binary), server.endpoint, backend, str(TICKS), str(max_rate)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == TICKS
    local = Allocator(backend, max_rate=max_rate or None)
    anchors = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]).T
    for k, line in enumerate(lines):
        status, tensions, W, w = parse(line)
        # The example's physics, recomputed here: unit vectors to the anchors, Newton on a circle.
        t = k * 1e-3
        position = 0.3 * np.array([math.cos(2 * math.pi * t), math.sin(2 * math.pi * t)])
        towards = anchors - position[:, None]
        np.testing.assert_allclose(W, towards / np.linalg.norm(towards, axis=0), rtol=0, atol=1e-14)
        acceleration = -(2 * math.pi) ** 2 * position
        np.testing.assert_allclose(w, 10.0 * (acceleration + [0.0, 9.81]), rtol=1e-14, atol=1e-12)
        expected = local.solve(AllocationProblem(W=W, w=w, t_min=5.0, t_max=500.0))
        assert status == expected.status.value == Status.OPTIMAL.value, (k, expected.message)
        np.testing.assert_allclose(tensions, expected.tensions, rtol=0, atol=1e-9, err_msg=f"tick {k}")
        assert np.max(np.abs(W @ tensions - w)) <= 1e-7 * np.max(np.abs(w))
        assert np.all(tensions >= 5.0 - 1e-9) and np.all(tensions <= 500.0 + 1e-9)
    assert "closed by its client after 40 solves" in server.log()


def test_cpp_client_reports_a_refused_request_and_exits_one(client_binary, server):
    run = subprocess.run([str(client_binary), server.endpoint, "qpsolvers:nosuch", "3"], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 1 and run.stdout == ""
    assert "bad-settings: open.settings.backend:" in run.stderr
