"""Throughput of ``taut sweep``: cells per minute with 1 and 2 local workers, side by side, and the efficiency.

``python -m taut.sweep.speed [--cells 64] [--duration 5] [--order 1,2,2,1] [--out DIR]`` runs one
crane-reduced sweep (a JONSWAP sea state, H_s 1 m, T_p 8 s, one seed per cell, so every cell costs about the
same) once per entry of ``--order`` on a fresh local cluster of that many workers; the default order
1, 2, 2, 1 interleaves the two counts so that a change of the machine's load during the benchmark weighs on
both.  Per run it records the wall time from the first submission to the last result (cluster start-up
excluded, the workers' first imports included), the cells per minute, the load average before and after
(:func:`taut.machine.load_average`), and per cell the time a worker spends outside the closed loop (parsing the config,
building the scenario, summarising: what a worker-local cache of built scenarios could save), the share
of the workers' time spent in cells (the engine's overhead is the rest) and the share of that time the
cells had a core (``time.process_time`` over wall time: the rest went to other processes).  Parallel
efficiency = rate(2) / (2 rate(1)), from the medians.  Writes ``speed.json`` and prints a table.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from taut.io import write_json
from taut.machine import load_average

SWEEP = """
scenario = "crane-reduced"
[set]
"simulation.duration" = {duration}
"ship.spectrum" = "jonswap"
"ship.hs" = 1.0
"ship.tp" = 8.0
[grid]
"ship.seed" = {seeds}
"""


def measure(workers: int, cells: int, duration: float, folder: Path) -> dict[str, Any]:
    """One sweep of ``cells`` cells of ``duration`` s on a new local cluster of ``workers`` processes.

    Parameters
    ----------
    workers : int
        Worker processes.
    cells : int
        Closed-loop cells.
    duration : float
        Simulated time per cell, s.
    folder : Path
        Where to write the sweep file and its output.

    Returns
    -------
    dict
        Wall time, cells per minute, simulated s per wall s, failed cells, load and the
        workers' busy shares.
    """
    from taut.sweep.cells import plan
    from taut.sweep.engine import run_sweep, start_client
    from taut.sweep.spec import load_sweep
    from taut.sweep.table import read_table

    path = folder / f"speed-{workers}.toml"
    path.write_text(SWEEP.format(duration=duration, seeds=list(range(cells))))
    built = plan(load_sweep(path))
    out = folder / f"out-{workers}-{time.monotonic_ns()}"
    client, cluster = start_client(workers)
    try:
        client.wait_for_workers(workers, timeout=120)
        load_before = load_average()
        run = run_sweep(built, out, client=client)
        load_after = load_average()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    rows = read_table(out).to_pylist()
    overhead = [row["cell_wall_s"] - row["wall_time_s"] for row in rows]
    busy = sum(row["cell_wall_s"] for row in rows)
    return {"workers": workers, "cells": cells, "duration_s": duration, "wall_s": run.seconds,
            "cells_per_minute": 60.0 * cells / run.seconds,
            "simulated_s_per_wall_s": cells * duration / run.seconds,
            "failed": run.failed, "load_before": load_before, "load_after": load_after,
            # the share of the workers' time spent inside cells (the rest: waiting for the scheduler, results
            # travelling), and the share of that time the cells had a core (the rest: other processes ran)
            "busy_fraction": busy / (workers * run.seconds),
            "cpu_share": sum(row["cell_cpu_s"] for row in rows) / busy,
            "cpu_s_per_cell_median": statistics.median(row["cell_cpu_s"] for row in rows),
            "outside_loop_median_s": statistics.median(overhead),
            "outside_loop_share": statistics.median(o / row["cell_wall_s"] for o, row in zip(overhead, rows))}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; see the module docstring.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code.
    """
    parser = argparse.ArgumentParser(prog="python -m taut.sweep.speed", description=__doc__.split("\n\n")[0])
    parser.add_argument("--cells", type=int, default=64)
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds per cell")
    parser.add_argument("--order", default="1,2,2,1", help="worker counts, in the order run")
    parser.add_argument("--out", type=Path, default=None, help="folder for speed.json (default: a temporary one)")
    args = parser.parse_args(argv)
    order = [int(part) for part in args.order.split(",")]
    with tempfile.TemporaryDirectory() as scratch:
        runs = []
        for workers in order:
            runs.append(measure(workers, args.cells, args.duration, Path(scratch)))
            last = runs[-1]
            print(f"{workers} worker(s): {last['wall_s']:.1f} s, {last['cells_per_minute']:.2f} cells/min, "
                  f"workers busy {100 * last['busy_fraction']:.1f} %, cells on a core {100 * last['cpu_share']:.1f} %, "
                  f"CPU per cell {last['cpu_s_per_cell_median']:.2f} s, load {last['load_before']} -> "
                  f"{last['load_after']}", flush=True)
    rate = {count: statistics.median(r["cells_per_minute"] for r in runs if r["workers"] == count)
            for count in sorted(set(order))}
    result: dict[str, Any] = {"runs": runs, "median_cells_per_minute": rate, "cpu_count": os.cpu_count()}
    if 1 in rate and 2 in rate:
        result["parallel_efficiency_2"] = rate[2] / (2.0 * rate[1])
        print(f"median cells/min: 1 worker {rate[1]:.2f}, 2 workers {rate[2]:.2f}; parallel efficiency "
              f"{100 * result['parallel_efficiency_2']:.1f} %")
    print(f"time outside the closed loop per cell (parse, build, summarise): median "
          f"{1e3 * statistics.median(r['outside_loop_median_s'] for r in runs):.1f} ms, "
          f"{100 * statistics.median(r['outside_loop_share'] for r in runs):.2f} % of a cell")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_json(args.out / "speed.json", result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
