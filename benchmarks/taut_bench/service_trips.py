"""Part 1 of ``taut bench --service`` (:mod:`taut_bench.service`): round trips of one solve over each path,
interleaved, the bare ZeroMQ echo beside them, and the breakdown of one round trip."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

from taut.allocation.allocator import Allocator
from taut.allocation.problem import AllocationProblem
from taut_bench.service_settings import BASELINE, ServiceBenchSettings, fresh_copy, summary_us


def echo_server(endpoint: str, lifetime: float) -> None:
    """A bare ROUTER that sends every message back (the transport's floor); stops after ``lifetime`` s.

    Parameters
    ----------
    endpoint : str
        Where to bind (``ipc://`` or loopback ``tcp://``); the bound endpoint is
        printed on the first line.
    lifetime : float
        How long it serves, s.
    """
    import zmq

    socket: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.ROUTER)
    socket.setsockopt(zmq.RCVTIMEO, 100)
    socket.setsockopt(zmq.LINGER, 0)
    socket.bind(endpoint)
    print(socket.get_string(zmq.LAST_ENDPOINT), flush=True)
    deadline = time.monotonic() + lifetime
    while time.monotonic() < deadline:
        try:
            socket.send_multipart(socket.recv_multipart())
        except zmq.Again:
            pass
    socket.close()


def start_echo(endpoint: str, lifetime: float) -> tuple[subprocess.Popen[str], str]:
    """:func:`echo_server` in a subprocess.

    Parameters
    ----------
    endpoint, lifetime
        As for :func:`echo_server`.

    Returns
    -------
    process : subprocess.Popen
        The server (the caller stops it).
    bound : str
        The endpoint it bound.
    """
    process = subprocess.Popen([sys.executable, "-c", f"from taut_bench.service_trips import echo_server; "
                                                      f"echo_server({endpoint!r}, {lifetime!r})"],
                               stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    return process, process.stdout.readline().strip()


def _build_and_solve(allocator: Allocator, problem: AllocationProblem) -> Any:
    return allocator.solve(fresh_copy(problem))


def _array_door(allocator: Allocator, problem: AllocationProblem) -> Any:
    """``Allocator.solve_arrays`` on the problem's arrays, as a session calls it (one term, scalar bounds)."""
    term = problem.terms[0] if problem.terms else None
    return allocator.solve_arrays(problem.W, problem.w, float(problem.t_min[0]), float(problem.t_max[0]),
                                  None if term is None else term.a, None if term is None else term.b,
                                  1.0 if term is None else term.rho)


def round_trips(problems: list[AllocationProblem], endpoints: dict[str, str], echo_endpoint: str,
                settings: ServiceBenchSettings, burst: int = 1) -> dict[str, Any]:
    """Part 1: interleaved round trips (in-process, each endpoint, the echo), with a correctness check.

    The ticks are taken ``burst`` at a time: each path solves the block's ticks back to back, the paths in
    rotating order from block to block.  ``burst = 1`` interleaves tick by tick (every call finds the code
    cold: the other paths ran in between); a larger ``burst`` is each path's hot loop, still side by side
    with the others in the same run.

    Parameters
    ----------
    problems : list of AllocationProblem
        The crane problems (:func:`~taut_bench.service_settings.crane_problems`).
    endpoints : dict
        Transport name (``ipc``, ``tcp``) -> a ``taut serve`` endpoint.
    echo_endpoint : str
        The echo server's endpoint.
    settings : ServiceBenchSettings
        The run's sizes.
    burst : int
        Consecutive ticks a path solves before the next path's turn.

    Returns
    -------
    dict
        Per path, the round-trip summary (:func:`~taut_bench.metrics.time_summary`, us) and the overhead.
    """
    import zmq

    from taut.service import Client
    from taut.service.protocol import PROTOCOL_VERSION, pack, request
    from taut.service.solve_request import packed_problem

    local = Allocator(settings.backend)
    built = Allocator(settings.backend)
    door = Allocator(settings.backend)
    # The baseline's server may speak protocol version 1 only; this tree's sessions reply with what a control loop
    # reads (no multipliers, no info: the optional fields of version 2).
    clients = {name: Client(endpoint, timeout=5.0, protocol=1 if name == BASELINE else PROTOCOL_VERSION)
               for name, endpoint in endpoints.items()}
    sessions = {name: client.open_session(backend=settings.backend, reply=()) for name, client in clients.items()}
    echo: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.DEALER)
    echo.setsockopt(zmq.LINGER, 0)
    echo.connect(echo_endpoint)
    payloads = [pack(request("solve", 1, session="0" * 32, problem=packed_problem(p))) for p in problems]
    echo.send(payloads[0])
    echo.recv()

    def echo_call(k: int) -> Any:
        echo.send(payloads[k])
        return echo.recv()

    paths = ["in-process", "in-process incl. building the problem", "in-process Allocator.solve_arrays", *endpoints,
             "zmq echo (ipc)"]
    samples: dict[str, list[float]] = {path: [] for path in paths}
    server_times: dict[str, list[float]] = {name: [] for name in sessions}
    # The back-end call alone (the result's solve_time) where each path ran it: the same compiled call, so what
    # differs is how warm the process that ran it was.
    solve_times: dict[str, list[float]] = {}
    worst_difference = 0.0
    status_mismatches = 0
    position = 0
    ticks = [k for _ in range(settings.rounds) for k in range(len(problems))]
    for first in range(0, len(ticks), burst):
        block = ticks[first:first + burst]
        calls: dict[str, list[Callable[[], Any]]] = {path: [] for path in paths}
        for k in block:
            problem = problems[k]
            calls["in-process"].append(partial(local.solve, fresh_copy(problem)))
            calls["in-process incl. building the problem"].append(partial(_build_and_solve, built, problem))
            calls["in-process Allocator.solve_arrays"].append(partial(_array_door, door, problem))
            calls["zmq echo (ipc)"].append(partial(echo_call, k))
            for name, session in sessions.items():
                calls[name].append(partial(session.solve, fresh_copy(problem)))
        results: dict[str, list[Any]] = {path: [] for path in paths}
        order = paths[position % len(paths):] + paths[:position % len(paths)]
        position += 1
        for path in order:
            for call in calls[path]:
                start = time.perf_counter()
                results[path].append(call())
                samples[path].append(time.perf_counter() - start)
                if path in sessions:
                    server_time = sessions[path].server_time
                    assert server_time is not None, "every solve reply carries server_time"
                    server_times[path].append(server_time)
        for name in (*sessions, "in-process", "in-process Allocator.solve_arrays"):
            solve_times.setdefault(name, []).extend(result.solve_time for result in results[name])
        for name in (*sessions, "in-process Allocator.solve_arrays"):
            for remote, local_result in zip(results[name], results["in-process"], strict=True):
                worst_difference = max(worst_difference, float(np.max(np.abs(
                    remote.tensions - local_result.tensions))))
                status_mismatches += remote.status is not local_result.status
    for client in clients.values():
        client.close()
    echo.close()
    table = {path: summary_us(values) for path, values in samples.items()}
    solve = np.asarray(samples["in-process"])
    overhead = {}
    for name in endpoints:
        trips = np.asarray(samples[name])
        overhead[name] = {
            "median_us": table[name]["median"] - table["in-process"]["median"],
            "p99_us": table[name]["p99"] - table["in-process"]["p99"],
            "paired_median_us": float(np.median(trips - solve) * 1e6),
            "paired_p99_us": float(np.percentile(trips - solve, 99) * 1e6),
        }
    return {"burst": burst, "table": table, "overhead": overhead,
            "server_time": {name: summary_us(values) for name, values in server_times.items()},
            "solve_time": {name: summary_us(values) for name, values in solve_times.items()},
            "max_tension_difference_N": worst_difference,
            "status_mismatches": status_mismatches, "samples_per_path": len(solve)}


def breakdown(problems: list[AllocationProblem], backend: str, repeats: int = 2000) -> dict[str, float]:
    """Median µs of each step of one round trip, timed alone in this process (no transport).

    Parameters
    ----------
    problems : list of AllocationProblem
        The crane problems (:func:`~taut_bench.service_settings.crane_problems`).
    backend : str
        The back-end.
    repeats : int
        Timed repetitions of each step.

    Returns
    -------
    dict
        Step name -> median, us.
    """
    from taut.service.config import LimitsConfig
    from taut.service.dispatch import Dispatcher
    from taut.service.protocol import pack, request, unpack
    from taut.service.solve_reply import ReplyEncoder, result_from_reply
    from taut.service.solve_request import SolveDecoder, packed_problem

    dispatcher = Dispatcher(LimitsConfig())
    opened = dispatcher.handle(pack(request("open", 1, settings={"backend": backend}, reply=[])))
    assert opened is not None, "a dispatcher without a worker pool answers every request itself"
    session = unpack(opened, 1 << 20)["session"]
    local = Allocator(backend)
    problem = problems[len(problems) // 2]
    payload = pack(request("solve", 2, session=session, problem=packed_problem(problem)))
    message = unpack(payload, 1 << 20)
    decoder, encoder = SolveDecoder(dispatcher.limits), ReplyEncoder()
    fields = decoder.decode(message)
    result = local.solve(fresh_copy(problem))
    answer = encoder.solve_reply(2, result, time.perf_counter(), 2)
    door = Allocator(backend)
    steps: dict[str, Callable[[], Any]] = {
        "client: encode the problem (packed_problem + msgpack)":
            lambda: pack(request("solve", 2, session=session, problem=packed_problem(problem))),
        "server: msgpack decode": lambda: unpack(payload, 1 << 20),
        "server: decode the fields into the session's arrays": lambda: decoder.decode(message),
        "server: Allocator.solve_arrays on them (what a session calls)":
            lambda: door.solve_arrays(*fields.door_arguments()),
        "in-process Allocator.solve on a fresh problem (the reference)": lambda: local.solve(fresh_copy(problem)),
        "server: encode the reply": lambda: encoder.solve_reply(2, result, 0.0, 2),
        "server: the whole request (dispatcher: decode, solve, encode)": lambda: dispatcher.handle(payload),
        "server: the CPU clock read once per request, after its reply left (time.thread_time)": time.thread_time,
        "client: decode the result": lambda: result_from_reply(unpack(answer, 1 << 20)),
        "(building a fresh problem, not in a round trip's server part)": lambda: fresh_copy(problem),
    }
    medians = {}
    for name, step in steps.items():
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            step()
            times.append(time.perf_counter() - start)
        medians[name] = float(np.median(times) * 1e6)
    return medians
