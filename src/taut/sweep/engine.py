"""The Dask side of a sweep: the cluster it runs on, its cells as tasks, results recorded as they arrive.

By default taut starts a ``dask.distributed.LocalCluster`` on this machine:
one worker process per core (``--workers N`` for another count), one thread
each, all on 127.0.0.1, no dashboard.  ``--scheduler tcp://HOST:8786``
connects to a running cluster instead (``dask scheduler`` and ``dask worker``,
docs/sweep.md); its workers need the same taut (checked) and, for a scenario
that names files (``robot.file``, ``ship.csv``, ``ship.rao``), the same paths.

Each cell is one task (:func:`taut.sweep.run.run_cell`), submitted with
``pure=False``; at most a window of twice the workers' threads is in flight,
so a sweep of a million cells holds a few futures at a time, and
``distributed.as_completed`` hands back each result as soon as its cell ends.
The client records it at once (one part file, :class:`taut.sweep.table.SweepStore`),
so whatever stops the sweep, what has been received is on disk.  A worker
that dies mid-cell (killed, out of memory, its machine gone) is Dask's to
handle: the scheduler runs the cell again on another worker; a cell that
has killed ``distributed.scheduler.allowed-failures`` + 1 workers (3 + 1 by
default) comes back as lost, is reported and has no row (a later
``--resume`` runs it again).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from distributed import WorkerPlugin

from taut.errors import ClusterError
from taut.sweep.cells import Cell, Plan, workspace_settings
from taut.sweep.run import ClosedLoopTask, WorkspaceTask, run_cell
from taut.sweep.table import SweepStore

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

    from taut.sweep.run import CellOutcome

#: Tasks in flight per worker thread: enough to keep every worker busy while results travel.
WINDOW_PER_THREAD = 2

#: Seconds to wait for the first worker of an existing cluster.
WORKER_WAIT = 120.0


@dataclass
class SweepRun:
    """What one call of :func:`run_sweep` did.

    Parameters
    ----------
    total : int
        Cells of the sweep.
    done_before : int
        Cells recorded before this call (``--resume``).
    computed : int
        Cells recorded by this call.
    failed : int
        Of those, the ones with status ``failed``.
    lost : list of int
        Cells that came back without a result (their workers died too often); not recorded.
    seconds : float
        Wall time from the first submission to the last result.
    workers : int
        Worker threads of the cluster when the sweep started.
    rerun : list of int
        Cells recorded before that were run again, as an input file of theirs changed.
    changed_inputs : list of str
        Those files.
    """

    total: int
    done_before: int
    computed: int = 0
    failed: int = 0
    lost: list[int] = field(default_factory=list)
    seconds: float = 0.0
    workers: int = 0
    rerun: list[int] = field(default_factory=list)
    changed_inputs: list[str] = field(default_factory=list)


def task_of(plan: Plan, cell: Cell) -> ClosedLoopTask | WorkspaceTask:
    """What a worker needs to run ``cell``: plain data, no file it has to find (but those the scenario names).

    Parameters
    ----------
    plan : Plan
        The sweep's plan.
    cell : Cell
        The cell.

    Returns
    -------
    ClosedLoopTask or WorkspaceTask
    """
    if plan.sweep.kind == "closed-loop":
        return ClosedLoopTask(cell.index, plan.document, plan.source, cell.overrides)
    assert plan.sweep.workspace is not None  # SweepFile requires it for workspace sweeps
    base = {key: plan.sweep.absolute(key, value) for key, value in plan.sweep.workspace.items()}
    settings = workspace_settings(base, cell.overrides, plan.sweep.source)
    return WorkspaceTask(cell.index, settings.model_dump(mode="json"), cell.poses)


class _IgnoreInterrupts(WorkerPlugin):
    """A worker plugin of taut's own local cluster: its workers ignore SIGINT (Ctrl-C is the client's to handle).

    A terminal sends Ctrl-C to every process of its group, the local workers included; without this each
    would print a traceback while the client cancels the cells in flight and closes the cluster.
    """

    name = "taut-ignore-sigint"

    def setup(self, worker: Any) -> None:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _taut_version() -> str:
    from taut import __version__

    return __version__


def start_client(workers: int | None = None, scheduler: str | None = None) -> tuple[Client, LocalCluster | None]:
    """A Dask client: on a new local cluster (``workers`` processes, default one per core) or on ``scheduler``.

    Parameters
    ----------
    workers : int, optional
        Worker processes of a local cluster (default: one per core).
    scheduler : str, optional
        The address of a running scheduler instead of a local cluster.

    Returns
    -------
    client : distributed.Client
    cluster : distributed.LocalCluster or None
        The local cluster, to close with the client (None with ``scheduler``).

    Raises
    ------
    ClusterError
        The local cluster does not start, the scheduler cannot be reached, has no workers within
        :data:`WORKER_WAIT` s, or its workers do not run this version of taut; ``workers`` is not >= 1.
    """
    from distributed import Client, LocalCluster

    from taut import __version__

    if scheduler is None:
        count = workers if workers is not None else len(os.sched_getaffinity(0))
        if count < 1:
            raise ClusterError(f"--workers: expected a count >= 1, got {count}")
        # CRITICAL: a worker that dies or a heartbeat racing the shutdown is reported by taut (lost cells), not
        # as tracebacks from every process.
        try:
            cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, silence_logs=logging.CRITICAL,
                                   plugins={_IgnoreInterrupts()})
        except (RuntimeError, OSError) as error:
            raise ClusterError(f"--workers {count}: the local Dask cluster did not start ({error})") from None
        return Client(cluster), cluster
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as error:
        raise ClusterError(f"--scheduler {scheduler}: cannot connect ({error})") from None
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT)
        versions = client.run(_taut_version)
    except TimeoutError:
        client.close()
        raise ClusterError(f"--scheduler {scheduler}: no worker joined within {WORKER_WAIT:g} s") from None
    except Exception as error:
        client.close()
        raise ClusterError(f"--scheduler {scheduler}: its workers cannot run taut ({type(error).__name__}: "
                          f"{error}); install taut[sweep] on every worker") from None
    wrong = {address: version for address, version in versions.items() if version != __version__}
    if wrong:
        client.close()
        address, version = next(iter(wrong.items()))
        raise ClusterError(f"--scheduler {scheduler}: worker {address} runs taut {version}, this is taut "
                          f"{__version__} ({len(wrong)} of {len(versions)} workers differ)")
    return client, None


def run_cells(plan: Plan, store: SweepStore, done: set[int], client: Client, *,
              on_outcome: Callable[[CellOutcome], None] | None = None, timeout: float | None = None) -> SweepRun:
    """Run every cell of ``plan`` not in ``done`` on ``client`` and record each as it arrives.

    Parameters
    ----------
    plan : Plan
    store : SweepStore
        Where each finished cell is written.
    done : set of int
        Cells already recorded (not run again).
    client : distributed.Client
    on_outcome : callable, optional
        Called with each recorded outcome, after its part file is on disk (a progress bar, a test).
    timeout : float, optional
        Seconds the whole sweep may take.

    Returns
    -------
    SweepRun

    Raises
    ------
    KeyboardInterrupt
        Passed on after the cells in flight are cancelled; every cell received is recorded.
    TimeoutError
        After ``timeout`` s, the cells in flight cancelled; every cell received is recorded.
    """
    from distributed import as_completed

    todo: Iterator[Cell] = (cell for cell in plan.cells if cell.index not in done)
    threads = sum(client.nthreads().values())
    run = SweepRun(total=len(plan.cells), done_before=len(done), workers=threads)
    token = uuid.uuid4().hex[:8]
    in_flight: dict[str, Cell] = {}

    def submit() -> Any:
        cell = next(todo, None)
        if cell is None:
            return None
        future = client.submit(run_cell, task_of(plan, cell), key=f"taut-cell-{cell.index}-{token}", pure=False)
        in_flight[str(future.key)] = cell
        return future

    started = time.perf_counter()
    first = [future for future in (submit() for _ in range(max(2, WINDOW_PER_THREAD * threads)))
             if future is not None]
    results = as_completed(first, timeout=timeout)
    try:
        for future in results:
            cell = in_flight.pop(str(future.key))
            if future.status == "finished":
                outcome: CellOutcome = future.result()
                store.record(cell, outcome)
                run.computed += 1
                run.failed += outcome.status != "completed"
                if on_outcome is not None:
                    on_outcome(outcome)
            else:
                run.lost.append(cell.index)
            future.release()
            following = submit()
            if following is not None:
                results.add(following)
    except (KeyboardInterrupt, TimeoutError):
        client.cancel(list(results.futures))
        raise
    finally:
        run.seconds = time.perf_counter() - started
    return run


def run_sweep(plan: Plan, out: str | Path, *, resume: bool = False, workers: int | None = None,
              scheduler: str | None = None, client: Client | None = None,
              on_outcome: Callable[[CellOutcome], None] | None = None, timeout: float | None = None) -> SweepRun:
    """Run a validated sweep into the folder ``out`` and consolidate its table.

    Parameters
    ----------
    plan : Plan
        From :func:`taut.sweep.cells.plan`.
    out : path
        The sweep folder (:mod:`taut.sweep.table`).
    resume : bool
        Continue the sweep in ``out``: run only the cells without a part file.
    workers : int, optional
        Worker processes of the local cluster (default: one per core).
    scheduler : str, optional
        Address of an existing Dask scheduler instead of a local cluster.
    client : distributed.Client, optional
        An existing client to use (neither a cluster is started nor the client closed).
    on_outcome, timeout
        See :func:`run_cells`.

    Raises
    ------
    ConfigError
        ``out`` holds another sweep.
    ClusterError
        The cluster is unusable (see :func:`start_client`).
    KeyboardInterrupt, TimeoutError
        After recording what arrived and writing the table.
    """
    store = SweepStore(out)
    done = store.open(plan, resume)
    if len(done) == len(plan.cells):
        store.consolidate()
        return SweepRun(total=len(plan.cells), done_before=len(done), rerun=store.rerun,
                        changed_inputs=store.changed_inputs)
    own_cluster = None
    if client is None:
        client, own_cluster = start_client(workers, scheduler)
        own_client = True
    else:
        own_client = False
    try:
        run = run_cells(plan, store, done, client, on_outcome=on_outcome, timeout=timeout)
        return dataclasses.replace(run, rerun=store.rerun, changed_inputs=store.changed_inputs)
    finally:
        if own_client:
            client.close()
        if own_cluster is not None:
            own_cluster.close()
        store.consolidate()
