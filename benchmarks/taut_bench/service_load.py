"""Parts 2 and 3 of ``taut bench --service`` (:mod:`taut_bench.service`): client processes solving as fast as
they can (throughput) and at a fixed rate (paced), and the paced floors (the echo, the in-process solve)."""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from taut.allocation.allocator import Allocator
from taut.allocation.problem import AllocationProblem
from taut_bench.machine import load_average
from taut_bench.service_settings import LATE_S, ServiceBenchSettings, fresh_copy, summary_us


def _drive(call: Callable[[int], bool], seconds: float, rate_hz: float | None,
           prepare: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Call ``call(k)`` back to back (``rate_hz`` None) or on a ``rate_hz`` schedule for ``seconds``.

    ``call`` returns whether its answer was a verified optimum; ``prepare(k)``,
    if given, runs before tick ``k`` outside the timed part.  Returns the
    latencies in s, the wall time, how many ticks could not start on time (the
    previous reply came more than a period late), how many answers were not optimal and, paced, how many
    ticks were never sent because the ``seconds`` were over (a server slower than the rate: each of them
    counts as a reply later than 1 ms).
    """
    latencies: list[float] = []
    late_start = 0
    not_optimal = 0
    unsent = 0
    start = time.perf_counter()
    if rate_hz is None:
        stop = start + seconds
        while time.perf_counter() < stop:
            sent = time.perf_counter()
            ok = call(len(latencies))
            latencies.append(time.perf_counter() - sent)
            not_optimal += not ok
    else:
        period = 1.0 / rate_hz
        planned = round(seconds * rate_hz)
        for k in range(planned):
            if time.perf_counter() - start > seconds:
                unsent = planned - k
                break
            if prepare is not None:
                prepare(k)
            tick = start + k * period
            wait = tick - time.perf_counter()
            if wait > 0.0:
                time.sleep(wait)
            sent = time.perf_counter()
            late_start += sent - tick > period
            ok = call(k)
            latencies.append(time.perf_counter() - sent)
            not_optimal += not ok
    return {"latencies": latencies, "wall_s": time.perf_counter() - start, "late_start": late_start,
            "not_optimal": not_optimal, "unsent": unsent}


def _client_process(endpoint: str, backend: str, encoded: list[dict[str, Any]], ready: Any, go: Any,
                    seconds: float, rate_hz: float | None, results: Any) -> None:
    """One client process: as fast as it can (``rate_hz`` None) or paced, for ``seconds``.

    The problems come as their solve request fields (the protocol's own encoding: plain data that
    pickles), and are rebuilt here.
    """
    from taut.service import Client
    from taut.service.config import LimitsConfig
    from taut.service.solve_request import solve_problem

    problems = [solve_problem(fields, LimitsConfig()) for fields in encoded]

    with Client(endpoint, timeout=5.0) as client:
        session = client.open_session(backend=backend, reply=())
        session.solve(problems[0])
        ready.wait()
        go.wait()
        server_times: list[float] = []

        def call(k: int) -> bool:
            ok = session.solve(problems[k % len(problems)]).ok
            assert session.server_time is not None, "every solve reply carries server_time"
            server_times.append(session.server_time)
            return ok

        outcome = _drive(call, seconds, rate_hz)
        session.close()
    results.put({**outcome, "server_times": server_times})


def paced_echo(echo_endpoint: str, problems: list[AllocationProblem], settings: ServiceBenchSettings) -> dict:
    """The paced run's floor: the same schedule against the bare echo server (one client, this process).

    Parameters
    ----------
    echo_endpoint : str
        The echo server's endpoint.
    problems : list of AllocationProblem
        The crane problems (:func:`~taut_bench.service_settings.crane_problems`).
    settings : ServiceBenchSettings
        The run's sizes.

    Returns
    -------
    dict
        The row of the paced table.
    """
    import zmq

    from taut.service.protocol import pack, request
    from taut.service.solve_request import problem_fields

    payloads = [pack(request("solve", 1, session="0" * 32, **problem_fields(p))) for p in problems]
    socket: zmq.Socket[bytes] = zmq.Context.instance().socket(zmq.DEALER)
    socket.setsockopt(zmq.LINGER, 0)
    socket.connect(echo_endpoint)

    def call(k: int) -> bool:
        socket.send(payloads[k % len(payloads)])
        socket.recv()
        return True

    load_before = load_average()
    outcome = _drive(call, settings.paced_s, settings.rate_hz)
    socket.close()
    return _paced_row("zmq echo (ipc), the floor", 1, [outcome], settings, load_before)


def paced_in_process(problems: list[AllocationProblem], settings: ServiceBenchSettings) -> dict:
    """The same schedule calling ``Allocator.solve`` in this process: what the machine gives a paced solve.

    Parameters
    ----------
    problems, settings
        As for :func:`paced_echo`.

    Returns
    -------
    dict
        The row of the paced table.
    """
    local = Allocator(settings.backend)
    current: list[AllocationProblem] = []

    def prepare(k: int) -> None:
        current[:] = [fresh_copy(problems[k % len(problems)])]

    load_before = load_average()
    outcome = _drive(lambda k: local.solve(current[0]).ok, settings.paced_s, settings.rate_hz, prepare)
    return _paced_row(f"in-process Allocator.solve, {settings.backend}", 1, [outcome], settings, load_before)


def _paced_row(name: str, count: int, collected: list[dict[str, Any]], settings: ServiceBenchSettings,
               load_before: list[float] | None) -> dict[str, Any]:
    latencies = np.concatenate([np.asarray(item["latencies"]) for item in collected])
    unsent = sum(item["unsent"] for item in collected)
    late = int(np.sum(latencies > LATE_S)) + unsent
    ticks = int(latencies.size) + unsent
    server = [value for item in collected for value in item.get("server_times", [])]
    return {"name": name, "clients": count, "rate_hz": settings.rate_hz, "seconds": settings.paced_s,
            "server_time": summary_us(server) if server else None, "unsent": unsent,
            "ticks": ticks, "late_replies": late, "late_fraction": late / ticks,
            "ticks_started_late": sum(item["late_start"] for item in collected),
            "not_optimal": sum(item["not_optimal"] for item in collected),
            "latency": summary_us(latencies), "load_before": load_before, "load_after": load_average()}


def _run_clients(endpoint: str, settings: ServiceBenchSettings, problems: list[AllocationProblem], count: int,
                 seconds: float, rate_hz: float | None) -> list[dict[str, Any]]:
    context = multiprocessing.get_context("spawn")
    ready, go, results = context.Barrier(count + 1), context.Event(), context.Queue()
    from taut.service.solve_request import problem_fields

    encoded = [problem_fields(problem) for problem in problems]
    workers = [context.Process(target=_client_process, args=(endpoint, settings.backend, encoded, ready, go,
                                                             seconds, rate_hz, results), daemon=True)
               for _ in range(count)]
    for worker in workers:
        worker.start()
    ready.wait(timeout=120)
    go.set()
    collected = [results.get(timeout=seconds + 120) for _ in workers]
    for worker in workers:
        worker.join(30)
    return collected


def _per_client_count(endpoint: str, settings: ServiceBenchSettings, problems: list[AllocationProblem],
                      counts: tuple[int, ...], seconds: float, rate_hz: float | None,
                      row: Callable[[int, list[dict[str, Any]], list[float] | None], dict[str, Any]]) -> list[dict]:
    """One run of ``count`` clients per count, each summarised by ``row(count, collected, load_before)``."""
    rows = []
    for count in counts:
        load_before = load_average()
        rows.append(row(count, _run_clients(endpoint, settings, problems, count, seconds, rate_hz), load_before))
    return rows


def throughput(endpoint: str, settings: ServiceBenchSettings, problems: list[AllocationProblem]) -> list[dict]:
    """Part 2: replies per second with 1, 4, 16 client processes solving back to back.

    Parameters
    ----------
    endpoint : str
        The server's endpoint.
    settings : ServiceBenchSettings
        The run's sizes.
    problems : list of AllocationProblem
        The crane problems (:func:`~taut_bench.service_settings.crane_problems`).

    Returns
    -------
    list of dict
        One row per client count.
    """
    def row(count: int, collected: list[dict[str, Any]], load_before: list[float] | None) -> dict[str, Any]:
        latencies = np.concatenate([np.asarray(item["latencies"]) for item in collected])
        total = sum(len(item["latencies"]) for item in collected)
        server = [value for item in collected for value in item["server_times"]]
        return {"clients": count, "replies": total, "server_time": summary_us(server),
                "replies_per_s": total / max(item["wall_s"] for item in collected),
                "latency": summary_us(latencies), "not_optimal": sum(item["not_optimal"] for item in collected),
                "load_before": load_before, "load_after": load_average()}

    return _per_client_count(endpoint, settings, problems, settings.client_counts, settings.throughput_s, None, row)


def paced(endpoint: str, settings: ServiceBenchSettings, problems: list[AllocationProblem]) -> list[dict]:
    """Part 3: client processes paced at ``rate_hz``; replies later than 1 ms counted per run.

    Parameters
    ----------
    endpoint, settings, problems
        As for :func:`throughput`.

    Returns
    -------
    list of dict
        One row per client count.
    """
    name = f"taut serve (ipc), {settings.backend}"
    return _per_client_count(endpoint, settings, problems, settings.paced_clients, settings.paced_s, settings.rate_hz,
                             lambda count, collected, load_before: _paced_row(name, count, collected, settings,
                                                                              load_before))
