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

This module runs the parts and writes the report; the sizes and the problems
are :mod:`taut_bench.service_settings`, part 1 :mod:`taut_bench.service_trips`,
parts 2 and 3 :mod:`taut_bench.service_load`.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from taut.atomic import atomic_write
from taut.io import dumps_json
from taut_bench.machine import load_average, machine_info
from taut_bench.service_load import paced, paced_echo, paced_in_process, throughput
from taut_bench.service_settings import BASELINE, ServiceBenchSettings, crane_problems
from taut_bench.service_trips import breakdown, round_trips, start_echo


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
        echo, echo_endpoint = start_echo(f"ipc://{root / 'echo.ipc'}", lifetime)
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
