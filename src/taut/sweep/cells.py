"""The cells of a sweep: every point of the grid (crossed with the random sample), each validated up front.

A closed-loop cell is the base scenario with the ``[set]`` keys and the
cell's axis values as overrides, validated by
:func:`taut.config.parse_config` exactly as ``taut simulate --set`` would; a
workspace cell is one chunk of the grid of positions of one parameter point.
:func:`plan` validates every cell before any work starts and raises one
:class:`~taut.errors.ConfigError` naming the sweep file, the table and the key.

Grid points are every combination of the ``[grid]`` axes in file order (the
last axis varies fastest); with a ``[random]`` table each grid point is
crossed with every sample point.  A Latin-hypercube sample
(``scipy.stats.qmc.LatinHypercube``, scrambled) puts exactly one point in each
of ``samples`` equal-probability strata of every axis; ``uniform`` draws
independent points (numpy ``default_rng``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from taut.budget import Estimate
from taut.config import PATH_KEYS, ScenarioConfig, attribute, parse_config, read_scenario
from taut.errors import ConfigError, TautError
from taut.settings import format_validation_error
from taut.sweep.spec import RandomTable, SweepFile, WorkspaceSettings


@dataclass(frozen=True)
class Cell:
    """One cell: its index in the sweep, its axis values, and (workspace) the poses it covers.

    Parameters
    ----------
    index : int
        Position in the sweep's cell list (the part file ``cell-<index>.parquet``).
    values : dict
        Axis dotted key -> value.
    overrides : dict
        Everything set on the base: the ``[set]`` keys and ``values``.
    chunk : int or None
        Workspace cells: the chunk number within the parameter point's grid.
    poses : (start, stop)
        Workspace cells: the flat indices of the grid cells in this chunk.
    inputs : tuple of str
        The files the cell reads (a robot file, a ship CSV, an RAO table, CASPR files), as paths it opens.
    """

    index: int
    values: dict[str, Any]
    overrides: dict[str, Any]
    chunk: int | None = None
    poses: tuple[int, int] = (0, 0)
    inputs: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class Plan:
    """A validated sweep: its cells and what every worker needs to run them.

    Parameters
    ----------
    sweep : SweepFile
    cells : list of Cell
    document : dict
        Closed loop: the base scenario with its ``extends`` resolved (plain data).
    source : str
        Closed loop: the scenario file it came from (relative paths in it are from there).
    """

    sweep: SweepFile
    cells: list[Cell]
    document: dict[str, Any] = field(default_factory=dict)
    source: str = ""


def sample(table: RandomTable) -> list[dict[str, Any]]:
    """The sample's points, axis key -> value, in the order drawn (same seed, same points).

    Parameters
    ----------
    table : RandomTable
        The ``[random]`` table.

    Returns
    -------
    list of dict
    """
    keys = list(table.axes)
    if table.method == "latin-hypercube":
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(keys), rng=np.random.default_rng(table.seed)).random(table.samples)
    else:
        unit = np.random.default_rng(table.seed).random((table.samples, len(keys)))
    return [{key: table.axes[key].value(float(u)) for key, u in zip(keys, row)} for row in unit]


def parameter_points(sweep: SweepFile) -> list[dict[str, Any]]:
    """Axis values of every parameter point: the grid's combinations, each crossed with the sample.

    Parameters
    ----------
    sweep : SweepFile
        The validated sweep file.

    Returns
    -------
    list of dict
        Dotted key -> value, one map per point.
    """
    grid = [dict(zip(sweep.grid, combination)) for combination in itertools.product(*sweep.grid.values())]
    if sweep.random is None:
        return grid
    drawn = sample(sweep.random)
    return [{**point, **extra} for point in grid for extra in drawn]


def _labels(sweep: SweepFile) -> dict[str, str]:
    """Per key, where the sweep file gave it, for messages."""
    labels = {key: f"{sweep.source} [set]" for key in sweep.fixed}
    labels.update({key: f"{sweep.source} [grid]" for key in sweep.grid})
    if sweep.random is not None:
        labels.update({key: f"{sweep.source} [random.axes]" for key in sweep.random.axes})
    return labels


def _describe(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{key} = {value!r}" for key, value in values.items())


def scenario_location(sweep: SweepFile) -> str:
    """The base scenario: a file next to the sweep file, else what :func:`taut.config.scenario_path` finds.

    Parameters
    ----------
    sweep : SweepFile
        The validated sweep file.

    Returns
    -------
    str
    """
    assert sweep.scenario is not None  # SweepFile requires it for closed-loop sweeps
    beside = sweep.base_folder() / sweep.scenario
    return str(beside) if beside.is_file() else sweep.scenario


def cell_config(plan: Plan, cell: Cell, labels: Mapping[str, str] | None = None) -> ScenarioConfig:
    """The validated scenario of a closed-loop cell (what ``taut simulate --set`` would run).

    Parameters
    ----------
    plan : Plan
        The sweep's plan (its base scenario).
    cell : Cell
        The cell.
    labels : Mapping, optional
        Dotted key -> where it was set (``<file> [grid]``, ...), for messages.

    Returns
    -------
    ScenarioConfig

    Raises
    ------
    ConfigError
        Naming the key, and where it came from (``labels``).
    """
    return parse_config(plan.document, plan.source, cell.overrides, labels)


#: Memory of the plan per cell (the cell, its overrides, measured 8 kB on a closed-loop sweep of 2000 cells).
PLAN_CELL_BYTES = 8e3
#: Validating one closed-loop cell before the run (parse_config: measured 2.6 ms at a load average of 9.7).
VALIDATE_SECONDS = 3e-3
#: Memory of the client (the interpreter, numpy, scipy, dask) and of each worker process.
PROCESS_BYTES = 400e6
#: Ticks of the first cell's run that a time estimate times.
PROBE_TICKS = 200


def point_count(sweep: SweepFile) -> int:
    """Parameter points of the sweep (the grid's combinations times the sample's size), without making them.

    Parameters
    ----------
    sweep : SweepFile
        The validated sweep file.

    Returns
    -------
    int
    """
    return math.prod(len(values) for values in sweep.grid.values()) * (sweep.random.samples if sweep.random else 1)


def _first_point(sweep: SweepFile) -> dict[str, Any]:
    point = {key: values[0] for key, values in sweep.grid.items()}
    if sweep.random is not None:
        point.update(sample(sweep.random.model_copy(update={"samples": 1}))[0])
    return point


def sweep_estimate(sweep: SweepFile, workers: int) -> Estimate:
    """Memory and time a sweep is estimated to take (:mod:`taut.budget`), before its cells are made.

    Memory: the client and ``workers`` worker processes (:data:`PROCESS_BYTES` each), the plan
    (:data:`PLAN_CELL_BYTES` per cell) and the sample's unit points (8 B per axis and point, three copies).
    Time: the validation of every closed-loop cell (:data:`VALIDATE_SECONDS`) and the cells' runs on
    ``workers`` workers, from the first parameter point: its first :data:`PROBE_TICKS` ticks timed and
    extrapolated to its ticks (closed loop), or its grid's estimate (workspace,
    :func:`taut.workspace.grid.workspace_estimate`), times the points.  A plan beyond the memory budget is
    not probed (time NaN).

    Parameters
    ----------
    sweep : SweepFile
        The validated sweep file.
    workers : int
        Worker processes that run the cells.

    Returns
    -------
    Estimate

    Raises
    ------
    ConfigError
        The first point's settings are refused (as :func:`plan` would).
    """
    from taut.budget import MEMORY_SHARE, available_memory

    points = point_count(sweep)
    sample_bytes = 3 * 8.0 * (sweep.random.samples * len(sweep.random.axes) if sweep.random else 0)
    first = _first_point(sweep)
    if sweep.kind == "workspace":
        from taut.sweep.run import euler_rotations, workspace_grid
        from taut.workspace.grid import workspace_estimate

        assert sweep.workspace is not None  # SweepFile requires it for workspace sweeps
        base = {key: sweep.absolute(key, value) for key, value in sweep.workspace.items()}
        settings = workspace_settings(base, _overrides(sweep, first), sweep.source, _labels(sweep))
        try:
            robot, grid = workspace_grid(settings)
        except (TautError, ValueError, OSError) as error:
            raise ConfigError(f"{sweep.source}: workspace: {error} (in the cell {_describe(first)})") from None
        cells = points * math.ceil(grid.size / sweep.chunk)
        what = f"{cells:,} workspace cells ({points:,} points of {grid.size:,} poses)"
        memory = PROCESS_BYTES * (1 + workers) + cells * PLAN_CELL_BYTES + sample_bytes
        if not memory <= MEMORY_SHARE * available_memory():
            return Estimate(what, memory, math.nan)
        half = None if settings.wrench_box is None else np.array(settings.wrench_box)
        one = workspace_estimate(robot, grid, euler_rotations(settings.rotation), payload=settings.payload,
                                 wrench=settings.wrench, wrench_box=None if half is None else (-half, half),
                                 t_min=settings.t_min, t_max=settings.t_max, method=settings.method)
        return Estimate(what, memory, points * one.seconds / workers)
    what = f"{points:,} closed-loop cells"
    memory = PROCESS_BYTES * (1 + workers) + points * PLAN_CELL_BYTES + sample_bytes
    if not memory <= MEMORY_SHARE * available_memory():
        return Estimate(what, memory, math.nan)
    import time

    from taut.sim.closed_loop import run_closed_loop

    document, source = read_scenario(scenario_location(sweep))
    config = cell_config(Plan(sweep, [], document, source), Cell(0, first, _overrides(sweep, first)), _labels(sweep))
    ticks = round(config.simulation.duration * config.simulation.control_rate)
    probe = min(ticks, PROBE_TICKS)
    for count in (min(probe, 10), probe):        # the first run loads the compiled kernels: not timed
        started = time.perf_counter()
        run_closed_loop(config.model_copy(update={"simulation": config.simulation.model_copy(
            update={"duration": count / config.simulation.control_rate})}), allow_infeasible=True)
    seconds = (time.perf_counter() - started) * ticks / max(probe, 1)
    return Estimate(what, memory, points * (VALIDATE_SECONDS + seconds / workers))


def input_files(config: ScenarioConfig) -> tuple[str, ...]:
    """The files a closed-loop cell reads: its ``robot.file``, ``ship.csv`` and ``ship.rao``, as paths.

    Parameters
    ----------
    config : ScenarioConfig
        The cell's scenario.

    Returns
    -------
    tuple of str
    """
    named = (getattr(getattr(config, table), key) for table, key in PATH_KEYS)
    return tuple(str(config.resolve(value)) for value in named if value)


def plan(sweep: SweepFile) -> Plan:
    """Every cell of ``sweep``, each one's settings validated.

    Parameters
    ----------
    sweep : SweepFile
        The validated sweep file.

    Returns
    -------
    Plan

    Raises
    ------
    ConfigError
        The first cell whose settings are refused: the message names the
        sweep file, the table that gave the key ([set], [grid], [random.axes])
        or the scenario file, the key path, and the cell's axis values.
    """
    points = parameter_points(sweep)
    labels = _labels(sweep)
    if sweep.kind == "closed-loop":
        document, source = read_scenario(scenario_location(sweep))
        built = Plan(sweep, [], document, source)
        cells = []
        for index, values in enumerate(points):
            cell = Cell(index, values, _overrides(sweep, values))
            try:
                config = cell_config(built, cell, labels)
            except ConfigError as error:
                raise ConfigError(f"{error} (in the cell {_describe(values)})") from None
            cells.append(replace(cell, inputs=input_files(config)))
        return Plan(sweep, cells, document, source)
    return Plan(sweep, _workspace_cells(sweep, points, labels))


def _overrides(sweep: SweepFile, values: Mapping[str, Any]) -> dict[str, Any]:
    merged = {**sweep.fixed, **values}
    return {key: sweep.absolute(key, value) for key, value in merged.items()}


def workspace_settings(base: Mapping[str, Any], overrides: Mapping[str, Any], source: str = "<sweep>",
                       labels: Mapping[str, str] | None = None) -> WorkspaceSettings:
    """The ``[workspace]`` table with a cell's overrides, validated.

    Parameters
    ----------
    base : Mapping
        The sweep's ``[workspace]`` table.
    overrides : Mapping
        The cell's keys (top-level keys of ``[workspace]`` only).
    source : str
        The sweep file, for messages.
    labels : Mapping, optional
        Dotted key -> where it was set (``<file> [grid]``, ...), for messages.

    Returns
    -------
    WorkspaceSettings

    Raises
    ------
    ConfigError
        Naming the key and where it came from.
    """
    data = dict(base)
    for key, value in overrides.items():
        if "." in key:
            raise ConfigError(f"{(labels or {}).get(key, source)}: {key}: unknown key (the keys of a workspace "
                              "sweep are those of [workspace]: robot, step, payload, t_min, ...)")
        data[key] = value
    try:
        return WorkspaceSettings.model_validate(data)
    except ValidationError as error:
        message = format_validation_error(error, schema=WorkspaceSettings)
        raise ConfigError(attribute(message, f"{source} [workspace]", labels or {})) from None


def _workspace_cells(sweep: SweepFile, points: list[dict[str, Any]], labels: Mapping[str, str]) -> list[Cell]:
    from taut.sweep.run import workspace_grid

    assert sweep.workspace is not None  # SweepFile requires it for workspace sweeps
    base = {key: sweep.absolute(key, value) for key, value in sweep.workspace.items()}
    cells: list[Cell] = []
    for values in points:
        overrides = _overrides(sweep, values)
        settings = workspace_settings(base, overrides, sweep.source, labels)
        try:
            _, grid = workspace_grid(settings)
        except (TautError, ValueError, OSError) as error:
            raise ConfigError(f"{sweep.source}: workspace: {error} (in the cell {_describe(values)})") from None
        inputs = tuple(str(path) for path in (settings.robot, settings.cables)
                       if path is not None and Path(path).is_file())
        for chunk in range(math.ceil(grid.size / sweep.chunk)):
            span = (chunk * sweep.chunk, min(grid.size, (chunk + 1) * sweep.chunk))
            cells.append(Cell(len(cells), values, overrides, chunk, span, inputs))
    return cells

