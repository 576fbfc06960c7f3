"""The C++ example client (clients/cpp), built with CMake and run against a live ``taut serve``.

Its tensions must equal the in-process Allocator's on the very problems it sent
(it prints W, w and T in full precision), and its geometry must be the physics
it claims: for the planar point mass, W's columns are unit vectors towards the
anchors; for the 8-cable spatial platform, W is taut's own structure matrix of
the packaged robot at the same pose; in both W T = m (a - g).  Replaying the
recorded 5x6 crane ticks, it must answer as the in-process Allocator tick by
tick.  Its latency line must be a consistent summary of its solves.

The build needs cmake, g++, pkg-config, cppzmq-dev and libmsgpack-cxx-dev:
skipped without them, failed without them when TAUT_REQUIRE_SYSTEM_PACKAGES=1
(tests/system_packages.py).
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from service_server import crane_ticks
from system_packages import CPP_CLIENT, require
from taut import AllocationProblem, Allocator, Status
from taut.robots.loader import load_robot
from taut.robots.pose import Pose
from taut.service.process import ServerProcess

pytestmark = pytest.mark.integration

SOURCE = Path(__file__).resolve().parents[1] / "clients" / "cpp"
ROBOT = Path(__file__).resolve().parents[1] / "src" / "taut" / "data" / "cable_robot_simulator.toml"
TICKS = 40
LATENCY = re.compile(r"round trip us: median (\S+) p99 (\S+) max (\S+) over (\d+) solves; server_time us: median (\S+)")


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
    process = ServerProcess(folder, f"ipc://{folder / 'cpp.ipc'}", "[limits]\ndeadline = 5.0\ntime_limit = 1.0\n")
    yield process.start()
    assert process.stop() == 0


def run_client(binary: Path, endpoint: str, *arguments: str) -> tuple[list[tuple], tuple[float, ...]]:
    """Run the client; its parsed tick lines (status, T, W, w) and its latency summary."""
    run = subprocess.run([str(binary), endpoint, *arguments], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    summary = LATENCY.fullmatch(lines[-1])
    assert summary, lines[-1]
    ticks = []
    for line in lines[:-1]:
        words = line.split()
        assert words[0] == "tick"
        t_at, W_at, w_at, r_at = (words.index(key) for key in ("T", "W", "w", "residual"))
        tensions = np.array(words[t_at + 1:W_at], dtype=float)
        w = np.array(words[w_at + 1:r_at], dtype=float)
        W = np.array(words[W_at + 1:w_at], dtype=float).reshape(w.size, tensions.size)
        ticks.append((words[2], tensions, W, w))
    return ticks, tuple(float(value) for value in summary.groups())


def check_latency(summary: tuple[float, ...], solves: int) -> None:
    median, p99, largest, count, server_median = summary
    assert count == solves and 0.0 < median <= p99 <= largest
    assert 0.0 < server_median < largest


@pytest.mark.parametrize("backend, max_rate", [("qpsolvers:daqp", 20.0), ("osqp", 0.0)])
def test_planar_client_tensions_equal_the_in_process_allocator(client_binary, server, backend, max_rate):
    ticks, summary = run_client(client_binary, server.endpoint, "--backend", backend, "--ticks", str(TICKS),
                                "--max-rate", str(max_rate))
    assert len(ticks) == TICKS
    check_latency(summary, TICKS)
    local = Allocator(backend, max_rate=max_rate or None)
    anchors = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]).T
    for k, (status, tensions, W, w) in enumerate(ticks):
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
    assert f"closed by its client after {TICKS} solves" in server.log()


def test_spatial_client_sends_taut_structure_matrix_of_the_8_cable_robot(client_binary, server):
    """6x8: the C++ W is taut's SpatialRobot.structure_matrix of the packaged CableRobot Simulator at the
    same pose (anchors typed into the C++ source must match the file), w = [m (a - g); 0] at the centre of
    mass, and the tensions are the in-process Allocator's."""
    ticks, summary = run_client(client_binary, server.endpoint, "--robot", "spatial", "--backend", "daqp",
                                "--ticks", str(TICKS))
    assert len(ticks) == TICKS
    check_latency(summary, TICKS)
    robot = load_robot(ROBOT, kind="spatial")
    local = Allocator("daqp")
    for k, (status, tensions, W, w) in enumerate(ticks):
        t = k * 1e-3
        offset = 0.3 * np.array([math.cos(math.pi * t), math.sin(math.pi * t), 0.0])
        pose = Pose([5.9, 7.5, 4.3] + offset, np.eye(3))
        assert W.shape == (6, 8)
        np.testing.assert_allclose(W, robot.structure_matrix(pose), rtol=0, atol=1e-14)
        acceleration = -math.pi ** 2 * offset
        np.testing.assert_allclose(w[:3], robot.mass * (acceleration - robot.gravity), rtol=1e-14, atol=1e-10)
        np.testing.assert_allclose(w[3:], -robot.static_wrench(pose)[3:], atol=1e-12)
        expected = local.solve(AllocationProblem(W=W, w=w, t_min=robot.t_min, t_max=robot.t_max))
        assert status == expected.status.value == Status.OPTIMAL.value, (k, expected.message)
        np.testing.assert_allclose(tensions, expected.tensions, rtol=0, atol=1e-9 * np.max(tensions))
        assert np.max(np.abs(W @ tensions - w)) <= 1e-6 * np.max(np.abs(w))


def test_replayed_crane_ticks_are_answered_as_in_process(client_binary, server, tmp_path):
    """The 5x6 crane ticks (the benchmark's problems, with their psi_b term) written to a file and replayed."""
    problems = crane_ticks()
    lines = [str(len(problems))]
    for problem in problems:
        values = [problem.m, problem.n, len(problem.terms), *problem.W.ravel(), *problem.w, *problem.t_min,
                  *problem.t_max]
        for term in problem.terms:
            values += [*term.a, term.b, term.rho]
        lines.append(" ".join(repr(float(value)) if isinstance(value, float) else str(value) for value in values))
    replay = tmp_path / "crane.txt"
    replay.write_text("\n".join(lines) + "\n")
    ticks, summary = run_client(client_binary, server.endpoint, "--replay", str(replay), "--backend", "daqp",
                                "--ticks", str(len(problems)))
    check_latency(summary, len(problems))
    local = Allocator("daqp")
    for k, (problem, (status, tensions, W, w)) in enumerate(zip(problems, ticks)):
        assert np.array_equal(W, problem.W) and np.array_equal(w, problem.w)
        expected = local.solve(problem)
        assert status == expected.status.value, (k, expected.message)
        np.testing.assert_allclose(tensions, expected.tensions, rtol=0, atol=1e-9 * np.max(expected.tensions))
    assert sum(status == "relaxed" for status, *_ in ticks) == 5   # the five infeasible recorded ticks


def test_cpp_client_reports_a_refused_request_and_exits_one(client_binary, server):
    run = subprocess.run([str(client_binary), server.endpoint, "--backend", "qpsolvers:nosuch", "--ticks", "3"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1 and run.stdout == ""
    assert "bad-settings: open.settings.backend:" in run.stderr
    run = subprocess.run([str(client_binary), server.endpoint, "--robot", "lunar"], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 2 and "usage:" in run.stderr
