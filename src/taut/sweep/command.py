"""``taut sweep``: run a sweep file's cells on Dask into a Parquet table, then its figures.

Called by :mod:`taut.cli` through :func:`add_arguments` and :func:`main`.  Exit
codes: 0 every cell recorded (failed cells are results too), 1 some cells were
lost (their workers kept dying; ``--resume`` runs them again), 2 bad input
(one line naming the file and key), 130 interrupted (every cell received is
recorded; ``--resume`` continues).  Like the rest of the command line it
imports numpy and dask inside :func:`main` only.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from taut.command_line import (
    EXIT_INTERRUPTED,
    EXIT_RUN_FAILED,
    missing_extra,
    missing_figures,
    output_folder,
    usage_error,
)
from taut.errors import TautError

if TYPE_CHECKING:
    from taut.sweep.cells import Plan
    from taut.sweep.run import CellOutcome
    from taut.sweep.spec import SweepFile

#: Some cells were lost (their workers kept dying).
EXIT_LOST = EXIT_RUN_FAILED


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expects a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expects a count >= 1, got {value}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``taut sweep``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``sweep`` sub-command's parser.
    """
    parser.add_argument("sweep", help="sweep file (TOML), or a packaged sweep: sea-states")
    parser.add_argument("--out", type=output_folder, default=None,
                        help="sweep folder: part files, sweep.parquet, figures (default: runs/<sweep name>)")
    parser.add_argument("--workers", type=_count, default=None,
                        help="worker processes of the local Dask cluster (default: one per core)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run on an existing Dask cluster, e.g. tcp://HOST:8786 (instead of a local one)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the sweep in --out: run only the cells without a result")
    parser.add_argument("--dry-run", action="store_true", help="validate every cell, print the plan, run nothing")
    parser.add_argument("--allow-large", action="store_true",
                        help="run a sweep estimated to need more than half the available memory or more than an "
                             "hour (taut.budget)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def main(args: argparse.Namespace) -> int:
    """Run the sweep.

    Parameters
    ----------
    args : argparse.Namespace
        The options of :func:`add_arguments`.

    Returns
    -------
    int
        0 every cell recorded, 1 some lost, 2 bad input, 130 interrupted (the module docstring says when).
    """
    def fail(message: str) -> int:
        return usage_error("taut sweep", message)

    for problem in (missing_extra("distributed", "sweep", "taut sweep"),
                    missing_extra("pyarrow", "sweep", "taut sweep"), missing_figures("taut sweep", args.no_plots)):
        if problem is not None:
            return fail(problem)
    if args.workers is not None and args.scheduler is not None:
        return fail("--workers is for the local cluster; an existing cluster (--scheduler) has its own")

    import os

    from taut.budget import check_budget
    from taut.sweep.cells import plan, sweep_estimate
    from taut.sweep.spec import load_sweep

    try:
        sweep = load_sweep(args.sweep)
        # the time is that of a local cluster (an existing one may have more workers: --allow-large)
        estimate = sweep_estimate(sweep, args.workers or len(os.sched_getaffinity(0)))
        check_budget(estimate, args.allow_large)
        cells = plan(sweep)
    except (TautError, ValueError) as error:
        return fail(str(error))
    axes = ", ".join(f"{key} ({len(set(map(repr, (c.values[key] for c in cells.cells))))} values)"
                     for key in sweep.axes)
    out = Path(args.out) if args.out is not None else Path("runs") / sweep.label
    print(f"taut sweep: {sweep.label}: {len(cells.cells)} {sweep.kind} cells over {axes}, {estimate.amounts()} "
          f"-> {out}", file=sys.stderr)
    if args.dry_run:
        return 0
    return _run(args, sweep, cells, out, fail)


def _run(args: argparse.Namespace, sweep: SweepFile, cells: Plan, out: Path, fail: Callable[[str], int]) -> int:
    from tqdm import tqdm

    from taut.sweep.engine import run_sweep
    from taut.sweep.table import TABLE, SweepStore

    store = SweepStore(out)
    done_before = len(store.finished() - set(store.stale(cells)[1])) if args.resume else 0
    bar = tqdm(total=len(cells.cells), initial=done_before, unit="cell", disable=args.quiet, file=sys.stderr,
               mininterval=0.5, dynamic_ncols=True)
    failed = 0

    def advance(outcome: CellOutcome) -> None:
        nonlocal failed
        failed += outcome.status != "completed"
        bar.set_postfix(failed=failed, refresh=False)
        bar.update(1)

    try:
        run = run_sweep(cells, out, resume=args.resume, workers=args.workers, scheduler=args.scheduler,
                        on_outcome=advance)
    except KeyboardInterrupt:
        bar.close()
        print(f"taut sweep: interrupted; {len(store.finished())} of {len(cells.cells)} cells recorded in {out} "
              f"(taut sweep {args.sweep} --out {out} --resume continues)", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (TautError, ValueError) as error:
        bar.close()
        return fail(str(error))
    finally:
        bar.close()
    table = store.read()
    figures: list[Path] = []
    if not args.no_plots and sweep.plots:
        from taut.sweep.plots import plot_sweep

        try:
            figures = plot_sweep(table, sweep, out)
        except TautError as error:
            return fail(str(error))
    if run.rerun:
        print(f"taut sweep: {len(run.rerun)} cells recorded before were run again: they read "
              f"{', '.join(run.changed_inputs)}, changed since", file=sys.stderr)
    statuses = table.column("status").to_pylist() if table.num_rows else []
    print(f"cells: {run.total} ({run.done_before} done before, {run.computed} computed now"
          f"{f' in {run.seconds:.1f} s on {run.workers} workers' if run.computed else ''}); "
          f"completed {statuses.count('completed')}, failed {statuses.count('failed')}"
          + (f", lost {len(run.lost)}" if run.lost else ""))
    print(f"wrote {out / TABLE}" + (f" and {', '.join(p.name for p in figures)}" if figures else ""))
    if run.lost:
        print(f"taut sweep: {len(run.lost)} cells lost with their workers (first: {run.lost[0]}); --resume "
              "runs them again", file=sys.stderr)
        return EXIT_LOST
    return 0
