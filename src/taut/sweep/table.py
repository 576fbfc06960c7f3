"""The sweep's table on disk: one Parquet part file per finished cell, written atomically; resume; consolidation.

Layout of a sweep folder ``DIR``:

``DIR/sweep.json``
    the manifest: what was asked (the sweep file's settings, a digest of the
    base scenario, the number of cells, the taut version), so that
    ``--resume`` refuses to mix two different sweeps in one table, and the
    SHA-256 of every file the cells read (robot files, ship CSVs, RAO tables,
    CASPR files): ``--resume`` runs again every finished cell that reads a
    file whose digest has changed (or that has appeared or gone), so that no
    table mixes rows of two versions of a file;
``DIR/cells/cell-NNNNNN.parquet``
    one row per finished cell (completed or failed), the authoritative record;
    each is written by :func:`taut.atomic.atomic_write` (a temporary name,
    flushed to disk, renamed into place), so a file under its final name is
    always whole;
``DIR/poses/cell-NNNNNN.parquet``
    workspace cells: one row per pose of the chunk;
``DIR/sweep.parquet``
    all rows in one file, sorted by cell, rewritten (atomically) at the end of
    every run of ``taut sweep``.

Columns: ``cell``, one per axis (its dotted key; list or table values as JSON
text), ``chunk`` (workspace), ``status`` and ``reason``, then the figures,
then ``cell_wall_s``, ``cell_cpu_s`` and ``worker``.  :data:`TIMING_COLUMNS` vary from run to
run; every other column is a function of the cell's settings.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from taut.atomic import atomic_write, temporary_glob
from taut.errors import ConfigError
from taut.io import dumps_json, read_json, write_json

if TYPE_CHECKING:
    import pyarrow as pa

    from taut.sweep.cells import Cell, Plan
    from taut.sweep.run import CellOutcome

MANIFEST = "sweep.json"
CELLS = "cells"
POSES = "poses"
TABLE = "sweep.parquet"
FORMAT = 1

#: Columns that measure time (they differ between two runs of one cell); everything else is reproducible.
TIMING_COLUMNS = frozenset({"allocation_time_median_s", "allocation_time_p99_s", "solver_time_median_s",
                            "solver_time_p99_s", "wall_time_s", "realtime_factor", "cell_wall_s", "cell_cpu_s",
                            "worker"})

_PART = re.compile(r"^cell-(\d{6,})\.parquet$")


def part_name(index: int) -> str:
    """File name of a cell's part file.

    Parameters
    ----------
    index : int
        The cell's index.

    Returns
    -------
    str
    """
    return f"cell-{index:06d}.parquet"


def _column_value(value: Any) -> Any:
    """An axis value as a table entry: scalars as they are, lists and tables as JSON text."""
    if isinstance(value, (list, dict)):
        return dumps_json(value)
    return value


def row(cell: Cell, outcome: CellOutcome) -> dict[str, Any]:
    """The table row of a cell (module docstring for the columns).

    Parameters
    ----------
    cell : Cell
        The cell.
    outcome : CellOutcome
        What its run gave.

    Returns
    -------
    dict
    """
    out: dict[str, Any] = {"cell": cell.index}
    out.update({key: _column_value(value) for key, value in cell.values.items()})
    if cell.chunk is not None:
        out["chunk"] = cell.chunk
    out.update(status=outcome.status, reason=outcome.reason)
    out.update({key: value for key, value in outcome.figures.items() if key not in out})
    out.update(cell_wall_s=outcome.wall_time, cell_cpu_s=outcome.cpu_time, worker=outcome.worker)
    return out


def identity(plan: Plan) -> dict[str, Any]:
    """What makes a sweep the same sweep for ``--resume`` (plots, name and description may change).

    Parameters
    ----------
    plan : Plan
        The sweep.

    Returns
    -------
    dict
    """
    from taut import __version__

    settings = plan.sweep.model_dump(mode="json", by_alias=True, exclude={"plots", "name", "description"})
    digest = hashlib.sha256(json.dumps(plan.document, sort_keys=True, default=str).encode()).hexdigest()
    return {"format": FORMAT, "taut": __version__, "kind": plan.sweep.kind, "settings": settings,
            "scenario_sha256": digest if plan.sweep.kind == "closed-loop" else None, "cells": len(plan.cells),
            "axes": plan.sweep.axes}


def file_digests(paths: Iterable[str]) -> dict[str, str]:
    """SHA-256 of each file's bytes (``"unreadable"`` for one that cannot be read: its cells fail, and run again
    once it can).

    Parameters
    ----------
    paths : iterable of str
        Files.

    Returns
    -------
    dict
        Path -> hex digest.
    """
    digests = {}
    for path in sorted(set(paths)):
        try:
            digests[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError:
            digests[path] = "unreadable"
    return digests


class SweepStore:
    """A sweep folder (module docstring): open it for a plan, record cells, read the table back.

    Parameters
    ----------
    folder : path
        ``DIR``.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.cells = self.folder / CELLS
        self.poses = self.folder / POSES
        #: Files whose digest changed since the cells recorded were run (set by :meth:`open`).
        self.changed_inputs: list[str] = []
        #: Finished cells :meth:`open` dropped to run again, as they read one of those files.
        self.rerun: list[int] = []

    def finished(self) -> set[int]:
        """Indices of the cells with a part file."""
        if not self.cells.is_dir():
            return set()
        return {int(match.group(1)) for name in os.listdir(self.cells) if (match := _PART.match(name))}

    def open(self, plan: Plan, resume: bool) -> set[int]:
        """Prepare the folder for ``plan`` and return the cells already done (empty unless ``resume``).

        A folder whose sweep recorded no cell yet is taken as empty.  The finished cells that read a file
        whose digest differs from the manifest's (:meth:`stale`) are dropped (their part files removed) and
        listed in :attr:`rerun`, the files in :attr:`changed_inputs`.

        Parameters
        ----------
        plan : Plan
            The sweep to run.
        resume : bool
            ``--resume``: keep the cells already done.

        Returns
        -------
        set of int

        Raises
        ------
        ConfigError
            ``DIR`` holds a sweep but ``resume`` is False, or it holds another sweep than ``plan``
            (naming what differs), or it cannot be created.
        """
        manifest = self.folder / MANIFEST
        wanted = identity(plan)
        if manifest.is_file() and not self.finished():
            manifest.unlink()       # a sweep that never recorded a cell (its cluster did not start): start afresh
        if manifest.is_file():
            if not resume:
                raise ConfigError(f"--out {self.folder}: holds a sweep already ({len(self.finished())} of "
                                  f"{_read_json(manifest).get('cells', '?')} cells done); --resume continues it, "
                                  "or choose another --out")
            found = _read_json(manifest)
            different = [key for key in wanted if found.get(key) != wanted[key]]
            if different:
                detail = _first_difference(found.get("settings", {}), wanted["settings"]) if "settings" in \
                    different else ""
                raise ConfigError(f"--resume: {self.folder} holds another sweep (differs in "
                                  f"{', '.join(different)}{detail}); choose another --out")
        elif self.finished():
            raise ConfigError(f"--out {self.folder}: has cell files but no {MANIFEST}; not a taut sweep folder")
        try:
            self.cells.mkdir(parents=True, exist_ok=True)
            if plan.sweep.kind == "workspace":
                self.poses.mkdir(exist_ok=True)
        except OSError as error:
            raise ConfigError(f"--out {self.folder}: cannot create the folder: {error.strerror}") from None
        for folder in (self.cells, self.poses):
            for stale in folder.glob(temporary_glob("cell-*.parquet")):
                stale.unlink(missing_ok=True)      # a writer stopped before its rename: that cell is not done
        digests = file_digests(path for cell in plan.cells for path in cell.inputs)
        self.changed_inputs, self.rerun = self.stale(plan, digests)
        # Their rows go before the manifest takes the new digests: stopped in between, the next open drops no
        # more than these again.
        for index in self.rerun:
            for folder in (self.poses, self.cells):
                (folder / part_name(index)).unlink(missing_ok=True)
        if not manifest.is_file() or self.changed_inputs:
            write_json(manifest, {**wanted, "input_files": digests})
        done = self.finished()
        beyond = sorted(index for index in done if index >= len(plan.cells))
        if beyond:
            raise ConfigError(f"--resume: {self.folder} has cell {beyond[0]}, the sweep has {len(plan.cells)}")
        return done

    def stale(self, plan: Plan, digests: dict[str, str] | None = None) -> tuple[list[str], list[int]]:
        """The input files that changed since the manifest was written, and the finished cells that read them.

        Parameters
        ----------
        plan : Plan
            The sweep.
        digests : dict, optional
            The files' digests now (:func:`file_digests`; computed when not given).

        Returns
        -------
        changed : list of str
            Files whose digest differs from the manifest's, or that only one of the two has (none without a
            manifest).
        cells : list of int
            The finished cells that read one of them.
        """
        manifest = self.folder / MANIFEST
        if not manifest.is_file():
            return [], []
        if digests is None:
            digests = file_digests(path for cell in plan.cells for path in cell.inputs)
        recorded = _read_json(manifest).get("input_files", {})
        changed = sorted(path for path in set(digests) | set(recorded) if digests.get(path) != recorded.get(path))
        finished, touched = self.finished(), set(changed)
        return changed, [cell.index for cell in plan.cells
                         if cell.index in finished and touched.intersection(cell.inputs)]

    def record(self, cell: Cell, outcome: CellOutcome) -> Path:
        """Write a finished cell's row (and its poses), each file atomically; the row last.

        Parameters
        ----------
        cell, outcome
            As for :func:`row`.

        Returns
        -------
        Path
            The row's part file.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        if outcome.poses is not None:
            with atomic_write(self.poses / part_name(cell.index)) as handle:
                pq.write_table(pa.table(outcome.poses), handle)
        path = self.cells / part_name(cell.index)
        with atomic_write(path) as handle:
            pq.write_table(pa.Table.from_pylist([row(cell, outcome)]), handle)
        return path

    def read(self) -> pa.Table:
        """Every recorded row, sorted by cell (columns of all part files; missing entries are null)."""
        return concatenate(self.cells / part_name(index) for index in sorted(self.finished()))

    def consolidate(self) -> Path:
        """Write ``DIR/sweep.parquet`` with every recorded row (atomically) and return its path."""
        import pyarrow.parquet as pq

        path = self.folder / TABLE
        with atomic_write(path) as handle:
            pq.write_table(self.read(), handle)
        return path


def concatenate(paths: Iterable[Path]) -> pa.Table:
    """Part files as one table; a column missing from a file is null there, integers meet floats as floats.

    Parameters
    ----------
    paths : iterable of Path
        Parquet part files.

    Returns
    -------
    pyarrow.Table
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(path) for path in paths]
    if not tables:
        return pa.table({"cell": pa.array([], pa.int64())})
    return pa.concat_tables(tables, promote_options="permissive")


def read_table(folder: str | Path) -> pa.Table:
    """The table of a sweep folder, from its part files (complete for an interrupted sweep too).

    Parameters
    ----------
    folder : str or Path
        A sweep's output folder.

    Returns
    -------
    pyarrow.Table
    """
    return SweepStore(folder).read()


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = read_json(path)
    except (OSError, ValueError) as error:
        raise ConfigError(f"{path}: unreadable sweep manifest ({error})") from None
    return data if isinstance(data, dict) else {}


def _first_difference(found: Any, wanted: Any, path: str = "") -> str:
    """`` (at key: was X, now Y)`` for the first key where two settings documents differ."""
    if isinstance(found, dict) and isinstance(wanted, dict):
        for key in sorted(set(found) | set(wanted), key=str):
            if found.get(key) != wanted.get(key):
                return _first_difference(found.get(key), wanted.get(key), f"{path}.{key}" if path else str(key))
        return ""
    return f": at {path or 'the top'}, was {found!r}, now {wanted!r}"
