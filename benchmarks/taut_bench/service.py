"""``taut bench --service``: what ``taut serve`` costs a controller, measured beside the in-process Allocator.

Three parts, all on the 5x6 crane problems of the ``crane-trajectory`` set
(ticks of the closed loop, psi_b term) and one back-end (default ``daqp``):

1. **Round trips**, interleaved in one loop: per tick, in rotating order, the
   same problem (a fresh object each, built outside the timed region) goes to
   ``Allocator.solve`` in-process, to a session over ``ipc://`` and one over
   ``tcp://127.0.0.1``, and its bytes to a bare ZeroMQ echo server (the
   transport's own floor in Python).  Overhead = round trip minus in-process
   solve.  Then the same again as each path's hot loop (``hot_burst`` ticks
   back to back per path, the paths rotated from block to block), and the
   targets: the server's part within 15 us of the in-process solve, the ipc
   round trip within 40 us of the echo (medians).  A breakdown times each step
   of a round trip on its own.
2. **Throughput** with 1, 4 and 16 client processes solving as fast as they can.
3. **Paced clients**: 1 and 4 client processes at 1 kHz for ``paced_s``
   each, counting replies later than 1 ms.

Every server is a ``taut serve`` subprocess on loopback or ipc with a bounded
lifetime; the machine's load average is recorded before and after each part.
"""

from __future__ import annotations

import multiprocessing
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from taut.allocation.allocator import Allocator
from taut.allocation.problem import AllocationProblem
from taut.atomic import atomic_write
from taut.io import dumps_json
from taut.settings import SettingsTable
from taut_bench.machine import load_average, machine_info
from taut_bench.metrics import time_summary

#: A reply later than this after its request is late for a 1 kHz loop, s.
LATE_S = 1e-3


class ServiceBenchSettings(SettingsTable):
    """Sizes of one ``taut bench --service`` run (``--quick`` shrinks them)."""

    backend: str = Field("daqp", description="the back-end every session and the in-process allocator use")
    ticks: int = Field(150, ge=1, description="crane problems taken from the closed loop")
    rounds: int = Field(40, ge=1, description="passes over the ticks in the interleaved round trips (part 1)")
    hot_burst: int = Field(50, ge=2, description="ticks each path solves back to back in the hot loop of part 1")
    throughput_s: float = Field(5.0, gt=0.0, description="duration of each throughput run (part 2), s")
    client_counts: tuple[int, ...] = Field((1, 4, 16), min_length=1,
                                           description="client processes of the throughput runs")
    paced_s: float = Field(60.0, gt=0.0, description="duration of each paced run (part 3), s")
    paced_clients: tuple[int, ...] = Field((1, 4), min_length=1, description="client processes of the paced runs")
    rate_hz: float = Field(1000.0, gt=0.0, description="request rate of each paced client, Hz")
    baseline: str | None = Field(None, description="another tree's src folder: its taut serve is measured over ipc "
                                                   "in the same loops as this one's (path 'ipc (baseline)')")

    @classmethod
    def quick(cls, backend: str = "daqp") -> ServiceBenchSettings:
        """The ``--quick`` sizes: 40 ticks, 5 rounds, 1 s throughput runs of 1 and 4 clients, one 2 s paced client.

        Parameters
        ----------
        backend : str
            The back-end.

        Returns
        -------
        ServiceBenchSettings
        """
        return cls(backend=backend, ticks=40, rounds=5, hot_burst=20, throughput_s=1.0, client_counts=(1, 4),
                   paced_s=2.0, paced_clients=(1,))

#: The round-trip path of the server started from ``ServiceBenchSettings.baseline``.
BASELINE = "ipc (baseline)"


def crane_problems(ticks: int) -> list[AllocationProblem]:
    """``ticks`` consecutive 5x6 problems of the crane closed loop from t = 0.5 s (the bench set).

    Parameters
    ----------
    ticks : int
        How many.

    Returns
    -------
    list of AllocationProblem

    Raises
    ------
    RuntimeError
        The set holds no problem (its closed loop logged no tick).
    """
    from taut_bench.sets.trajectory import build

    problems = [item.problem for item in build("crane-trajectory", ticks, 0.5, 0).problems]
    if not problems:
        raise RuntimeError("the crane-trajectory set built no problems (its closed loop logged no tick)")
    return problems


def fresh_copy(problem: AllocationProblem) -> AllocationProblem:
    """The same problem as a new object: nothing cached from an earlier solve.

    Parameters
    ----------
    problem : AllocationProblem
        The problem to copy.

    Returns
    -------
    AllocationProblem
    """
    return AllocationProblem(W=problem.W, w=problem.w, t_min=problem.t_min, t_max=problem.t_max,
                             weights=problem.weights, t_ref=problem.t_ref, terms=problem.terms)


def _summary(seconds: list[float] | np.ndarray) -> dict[str, float]:
    """:func:`~taut_bench.metrics.time_summary` of durations given in s (the summary is in us)."""
    return time_summary(np.asarray(seconds, dtype=float) * 1e6)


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


def _start_echo(endpoint: str, lifetime: float) -> tuple[subprocess.Popen[str], str]:
    process = subprocess.Popen([sys.executable, "-c", f"from taut_bench.service import echo_server; "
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
        The crane problems (:func:`crane_problems`).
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
    table = {path: _summary(values) for path, values in samples.items()}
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
            "server_time": {name: _summary(values) for name, values in server_times.items()},
            "solve_time": {name: _summary(values) for name, values in solve_times.items()},
            "max_tension_difference_N": worst_difference,
            "status_mismatches": status_mismatches, "samples_per_path": len(solve)}


def breakdown(problems: list[AllocationProblem], backend: str, repeats: int = 2000) -> dict[str, float]:
    """Median µs of each step of one round trip, timed alone in this process (no transport).

    Parameters
    ----------
    problems : list of AllocationProblem
        The crane problems (:func:`crane_problems`).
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
        The crane problems (:func:`crane_problems`).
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
    problems : list of AllocationProblem
        The crane problems (:func:`crane_problems`).
    settings : ServiceBenchSettings
        The run's sizes.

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
            "server_time": _summary(server) if server else None, "unsent": unsent,
            "ticks": ticks, "late_replies": late, "late_fraction": late / ticks,
            "ticks_started_late": sum(item["late_start"] for item in collected),
            "not_optimal": sum(item["not_optimal"] for item in collected),
            "latency": _summary(latencies), "load_before": load_before, "load_after": load_average()}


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


def throughput(endpoint: str, settings: ServiceBenchSettings, problems: list[AllocationProblem]) -> list[dict]:
    """Part 2: replies per second with 1, 4, 16 client processes solving back to back.

    Parameters
    ----------
    endpoint : str
        The server's endpoint.
    settings : ServiceBenchSettings
        The run's sizes.
    problems : list of AllocationProblem
        The crane problems (:func:`crane_problems`).

    Returns
    -------
    list of dict
        One row per client count.
    """
    rows = []
    for count in settings.client_counts:
        load_before = load_average()
        collected = _run_clients(endpoint, settings, problems, count, settings.throughput_s, None)
        latencies = np.concatenate([np.asarray(item["latencies"]) for item in collected])
        total = sum(len(item["latencies"]) for item in collected)
        server = [value for item in collected for value in item["server_times"]]
        rows.append({"clients": count, "replies": total, "server_time": _summary(server),
                     "replies_per_s": total / max(item["wall_s"] for item in collected),
                     "latency": _summary(latencies), "not_optimal": sum(item["not_optimal"] for item in collected),
                     "load_before": load_before, "load_after": load_average()})
    return rows


def paced(endpoint: str, settings: ServiceBenchSettings, problems: list[AllocationProblem]) -> list[dict]:
    """Part 3: client processes paced at ``rate_hz``; replies later than 1 ms counted per run.

    Parameters
    ----------
    endpoint : str
        The server's endpoint.
    settings : ServiceBenchSettings
        The run's sizes.
    problems : list of AllocationProblem
        The crane problems (:func:`crane_problems`).

    Returns
    -------
    list of dict
        One row per client count.
    """
    rows = []
    for count in settings.paced_clients:
        load_before = load_average()
        collected = _run_clients(endpoint, settings, problems, count, settings.paced_s, settings.rate_hz)
        rows.append(_paced_row(f"taut serve (ipc), {settings.backend}", count, collected, settings, load_before))
    return rows


def targets(results: dict[str, Any]) -> list[dict[str, Any]]:
    """The latency targets of ``taut serve`` against this run's medians (ipc), cold and hot.

    The server's own part (``server_time``) may exceed the in-process ``Allocator.solve`` by 15 us, the ipc
    round trip the bare ZeroMQ echo by 40 us (medians, measured side by side in the same loop).

    Parameters
    ----------
    results : dict
        What :func:`run` collected (``round_trips`` and ``hot_round_trips``).

    Returns
    -------
    list of dict
        One row per target and loop: the two medians, their difference, the allowance and whether it holds.
    """
    rows = []
    for part, loop in (("round_trips", "interleaved tick by tick"), ("hot_round_trips", "hot loop")):
        if part not in results:
            continue
        trips = results[part]
        for server in ("ipc", BASELINE):
            if server not in trips["table"]:
                continue
            label = "" if server == "ipc" else " (baseline)"
            pairs = ((f"server's part (server_time) − in-process Allocator.solve{label}",
                      trips["server_time"][server]["median"], trips["table"]["in-process"]["median"], 15.0),
                     (f"ipc round trip − bare ZeroMQ echo{label}", trips["table"][server]["median"],
                      trips["table"]["zmq echo (ipc)"]["median"], 40.0))
            for name, measured, floor, allowance in pairs:
                rows.append({"target": name, "loop": loop, "median_us": measured, "floor_median_us": floor,
                             "difference_us": measured - floor, "allowance_us": allowance,
                             "met": measured - floor <= allowance})
    return rows


def run(settings: ServiceBenchSettings, log: Callable[[str], None] = print) -> dict[str, Any]:
    """All three parts; returns the results (JSON-serialisable).

    Parameters
    ----------
    settings : ServiceBenchSettings
        The run's sizes.
    log : callable
        Gets one line of progress at a time.

    Returns
    -------
    dict
    """
    from taut.service.process import ServerProcess

    problems = crane_problems(settings.ticks)
    started = time.time()
    lifetime = 600.0 + settings.paced_s * len(settings.paced_clients) * 2
    with tempfile.TemporaryDirectory(prefix="taut-bench-service-") as folder:
        root = Path(folder)
        (root / "ipc").mkdir()
        (root / "tcp").mkdir()
        servers = {"ipc": ServerProcess(root / "ipc", f"ipc://{root / 'ipc' / 'taut.ipc'}", lifetime=lifetime),
                   "tcp": ServerProcess(root / "tcp", "tcp://127.0.0.1:*", lifetime=lifetime)}
        if settings.baseline is not None:
            (root / "baseline").mkdir()
            servers[BASELINE] = ServerProcess(root / "baseline", f"ipc://{root / 'baseline' / 'taut.ipc'}",
                                              lifetime=lifetime, environment={"PYTHONPATH": settings.baseline})
        echo, echo_endpoint = _start_echo(f"ipc://{root / 'echo.ipc'}", lifetime)
        try:
            endpoints = {name: server.start(timeout=120.0).endpoint for name, server in servers.items()}
            results: dict[str, Any] = {"machine": machine_info(), "backend": settings.backend,
                                       "problems": f"{len(problems)} ticks of crane-trajectory (5x6, psi_b term)",
                                       "endpoints": endpoints, "baseline": settings.baseline}
            for part, burst in (("round_trips", 1), ("hot_round_trips", settings.hot_burst)):
                log(f"round trips: {settings.rounds} rounds x {len(problems)} ticks, {burst} at a time per path")
                load_before = load_average()
                results[part] = round_trips(problems, endpoints, echo_endpoint, settings, burst)
                results[part].update(load_before=load_before, load_after=load_average())
            results["targets"] = targets(results)
            log("breakdown of one round trip")
            results["breakdown_us"] = breakdown(problems, settings.backend)
            log(f"throughput with {settings.client_counts} clients over ipc")
            results["throughput"] = throughput(endpoints["ipc"], settings, problems)
            log(f"paced clients {settings.paced_clients} at {settings.rate_hz:g} Hz for {settings.paced_s:g} s")
            results["paced"] = [paced_echo(echo_endpoint, problems, settings), paced_in_process(problems, settings),
                                *paced(endpoints["ipc"], settings, problems)]
        finally:
            for server in servers.values():
                if server.process is not None:
                    server.stop()
            echo.kill()
            echo.wait(10)
    results["wall_time_s"] = time.time() - started
    return results


def _round_trip_lines(trips: dict[str, Any], title: str) -> list[str]:
    """One round-trip part of the report: per path, then the overhead and the server's part."""
    lines = [f"## {title}", "", f"Load average {trips['load_before']} before, {trips['load_after']} after.", "",
             "| path | median µs | p99 µs | p99.9 µs | max µs |", "| --- | ---: | ---: | ---: | ---: |"]
    for path, row in trips["table"].items():
        lines.append(f"| {path} | {row['median']:.1f} | {row['p99']:.1f} | {row['p999']:.1f} | "
                     f"{row['max']:.0f} |")
    lines += ["", f"{trips['samples_per_path']} samples per path; service and solve_arrays tensions vs in-process: "
                  f"max |ΔT| = {trips['max_tension_difference_N']:.3g} N, "
                  f"{trips['status_mismatches']} status mismatches.", "",
              "| overhead (round trip − in-process solve) | median µs | p99 µs | paired median µs | paired p99 µs "
              "| server's part median µs | p99 µs |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for name, row in trips["overhead"].items():
        server = trips["server_time"][name]
        lines.append(f"| {name} | {row['median_us']:.1f} | {row['p99_us']:.1f} | {row['paired_median_us']:.1f} | "
                     f"{row['paired_p99_us']:.1f} | {server['median']:.1f} | {server['p99']:.1f} |")
    if "solve_time" in trips:
        calls = ", ".join(f"{name} {row['median']:.1f}" for name, row in trips["solve_time"].items())
        lines += ["", f"The back-end call alone (the results' `solve_time`, the same compiled call on every path), "
                      f"median µs: {calls}."]
    return lines + [""]


def report(results: dict[str, Any]) -> str:
    """The results as Markdown tables.

    Parameters
    ----------
    results : dict
        What :func:`run` returned.

    Returns
    -------
    str
    """
    baseline = results.get("baseline")
    lines = [f"# taut serve benchmark ({results['backend']}, {results['problems']})", "",
             f"Machine: {results['machine']['cpu']}, {results['machine']['cores']} cores.", "",
             *([f"Path `{BASELINE}`: the taut serve of {baseline}, in the same loops.", ""] if baseline else []),
             *_round_trip_lines(results["round_trips"], "Round trip of one solve, interleaved tick by tick"),
             *_round_trip_lines(results["hot_round_trips"],
                                f"Round trip of one solve, hot loop ({results['hot_round_trips']['burst']} ticks "
                                "per path back to back, paths rotated)"),
             "The server's part: its reply's server_time, from the request's arrival in the server's thread "
             "to the reply's encoding; the rest of a round trip is the transport and the client.", "",
             "## Targets (ipc, medians side by side)", "",
             "| target | loop | measured µs | floor µs | difference µs | allowed µs | met |",
             "| --- | --- | ---: | ---: | ---: | ---: | --- |"]
    lines += [f"| {row['target']} | {row['loop']} | {row['median_us']:.1f} | {row['floor_median_us']:.1f} | "
              f"{row['difference_us']:.1f} | {row['allowance_us']:.0f} | {'yes' if row['met'] else 'no'} |"
              for row in results["targets"]]
    lines += ["", "## Where a round trip's time goes (each step alone, median µs)", "", "| step | µs |",
              "| --- | ---: |"]
    lines += [f"| {name} | {value:.1f} |" for name, value in results["breakdown_us"].items()]
    lines += ["", "## Throughput over ipc (client processes solving back to back)", "",
              "| clients | replies/s | median µs | p99 µs | server's part median µs | load before → after |",
              "| ---: | ---: | ---: | ---: | ---: | --- |"]
    for row in results["throughput"]:
        lines.append(f"| {row['clients']} | {row['replies_per_s']:.0f} | {row['latency']['median']:.0f} | "
                     f"{row['latency']['p99']:.0f} | {row['server_time']['median']:.0f} | "
                     f"{row['load_before']} → {row['load_after']} |")
    lines += ["", "## Paced clients over ipc", "",
              "| server | clients × rate | ticks | replies > 1 ms (or never sent) | share | ticks started late | "
              "median µs | p99 µs | p99.9 µs | max µs | server's part median µs | load before → after |",
              "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |"]
    for row in results["paced"]:
        lat = row["latency"]
        lines.append(f"| {row['name']} | {row['clients']} × {row['rate_hz']:g} Hz, {row['seconds']:g} s | "
                     f"{row['ticks']} | "
                     f"{row['late_replies']} | {100 * row['late_fraction']:.3f} % | {row['ticks_started_late']} | "
                     f"{lat['median']:.0f} | {lat['p99']:.0f} | {lat['p999']:.0f} | {lat['max']:.0f} | "
                     f"{'-' if row['server_time'] is None else format(row['server_time']['median'], '.0f')} | "
                     f"{row['load_before']} → {row['load_after']} |")
    return "\n".join(lines) + "\n"


def main(out: Path, settings: ServiceBenchSettings) -> int:
    """Run, print the report, write ``service.json`` and ``service.md`` into ``out``.

    Parameters
    ----------
    out : Path
        The folder to write into.
    settings : ServiceBenchSettings
        The run's sizes.

    Returns
    -------
    int
        The exit status, 0.
    """
    results = run(settings, log=lambda text: print(f"taut bench --service: {text}", file=sys.stderr))
    text = report(results)
    out.mkdir(parents=True, exist_ok=True)
    for name, content in (("service.json", dumps_json(results, indent=1) + "\n"), ("service.md", text)):
        with atomic_write(out / name, "w") as handle:
            handle.write(content)
    print(text)
    print(f"taut bench --service: wrote {out / 'service.json'} and {out / 'service.md'} "
          f"({results['wall_time_s']:.0f} s)", file=sys.stderr)
    return 0
