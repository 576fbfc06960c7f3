"""The sweep file: what to run (a scenario, or a spatial robot's workspace), what to fix, what to vary.

A sweep file is TOML, validated like a scenario (unknown keys are errors, types
are strict, every message names the key path)::

    scenario = "crane-reduced"          # packaged name, or a path relative to this file
    [set]                               # fixed settings: dotted scenario keys, as taut simulate --set
    "simulation.duration" = 10.0
    "ship.spectrum" = "jonswap"
    [grid]                              # axes: dotted key -> list of values (every combination)
    "ship.hs" = [0.5, 1.0, 2.0]
    "ship.seed" = [0, 1, 2]
    [random]                            # and/or a sample of N points (crossed with the grid)
    samples = 16
    method = "latin-hypercube"          # or "uniform"
    seed = 0
    [random.axes]
    "allocation.t_min" = { low = 10.0, high = 100.0 }
    "controller.rho" = { low = 1.0, high = 1e4, scale = "log" }
    [[plots]]
    kind = "heatmap"
    figure = "psi_b_range_deg"
    reduce = "absmax"
    x = "ship.hs"
    y = "ship.tp"
    statistic = "max"

Keys in ``[set]`` and ``[grid]`` may be quoted (``"ship.hs" = ...``) or TOML
dotted keys (``ship.hs = ...``): both mean the scenario key ``ship.hs``.  A
relative path given for ``robot.file``, ``ship.csv`` or ``ship.rao`` is taken
relative to the sweep file.

``kind = "workspace"`` sweeps a spatial robot's wrench-feasible workspace
instead: the ``[workspace]`` table holds the base settings
(:class:`WorkspaceSettings`), the axes are its keys (``payload``, ``t_min``,
``rotation``), and every parameter point's grid of positions is cut into cells
of ``chunk`` poses.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from taut.config import PATH_KEYS
from taut.errors import ConfigError
from taut.io import packaged_or_path, read_toml
from taut.settings import SettingsTable, validate_table


class RandomAxis(SettingsTable):
    """One sampled axis: ``low``..``high`` (linear or log scale, optionally integers), or a list of ``choices``."""

    low: float | None = Field(None, description="lower end (inclusive)")
    high: float | None = Field(None, description="upper end (exclusive; inclusive for integers)")
    scale: Literal["linear", "log"] = Field("linear", description="log: uniform in log(value), needs low > 0")
    integer: bool = Field(False, description="whole numbers low..high, both included")
    choices: list[Any] | None = Field(None, description="values drawn with equal probability")

    @model_validator(mode="after")
    def _range(self) -> RandomAxis:
        if self.choices is not None:
            if self.low is not None or self.high is not None or self.integer or self.scale != "linear":
                raise ConfigError("give either choices or low/high (with scale and integer), not both")
            if not self.choices:
                raise ConfigError("choices: an axis needs at least one value")
            return self
        if self.low is None or self.high is None:
            raise ConfigError("a sampled axis needs low and high (or choices)")
        if not self.low < self.high:
            raise ConfigError(f"low ({self.low:g}) must be < high ({self.high:g})")
        if self.scale == "log" and self.low <= 0:
            raise ConfigError(f"scale = \"log\" needs low > 0, got {self.low:g}")
        if self.integer and not (float(self.low).is_integer() and float(self.high).is_integer()):
            raise ConfigError(f"integer = true needs whole-number low and high, got {self.low:g} and {self.high:g}")
        return self

    def value(self, u: float) -> Any:
        """The axis value at ``u`` in [0, 1) (a quantile of the axis' distribution).

        Parameters
        ----------
        u : float
            In [0, 1).

        Returns
        -------
        Any
            A choice, an int, or a float in ``[low, high]``.
        """
        if self.choices is not None:
            return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]
        assert self.low is not None and self.high is not None  # checked by _range
        if self.integer:
            low, high = int(self.low), int(self.high)
            return min(low + int(u * (high - low + 1)), high)
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))


class RandomTable(SettingsTable):
    """``samples`` points drawn over ``axes`` by Latin hypercube (scipy.stats.qmc) or plain uniform sampling."""

    samples: int = Field(ge=1, description="points in the sample")
    method: Literal["latin-hypercube", "uniform"] = Field(
        "latin-hypercube", description="latin-hypercube (scipy.stats.qmc, stratified) or uniform (independent draws)")
    seed: int = Field(0, ge=0, description="seed of the sample (the same seed gives the same points)")
    axes: dict[str, RandomAxis] = Field(description="dotted key -> range or choices")

    @field_validator("axes")
    @classmethod
    def _some(cls, value: dict[str, RandomAxis]) -> dict[str, RandomAxis]:
        if not value:
            raise ConfigError("a sample needs at least one axis")
        return value


class PlotSpec(SettingsTable):
    """A figure of one summary figure over two axes, PNG beside the table."""

    kind: Literal["heatmap", "quantiles"] = Field(
        description="heatmap: a statistic per (x, y) square; quantiles: bands over x, one per y value")
    figure: str = Field(description="a column of the table (a summary.json name), or a list figure's name with "
                                    "reduce")
    reduce: Literal["min", "max", "absmax"] | None = Field(
        None, description="how a list figure (per cable, [min, max]) becomes one number per cell")
    x: str = Field(description="axis along x (a dotted key of the sweep)")
    y: str = Field(description="second axis (heatmap: along y; quantiles: one band per value)")
    statistic: Literal["min", "max", "mean", "median", "sum"] = Field(
        "median", description="heatmap: over the cells of a square (e.g. the seeds)")
    quantiles: list[float] = Field(default_factory=lambda: [0.1, 0.5, 0.9],
                                   description="quantiles: lower band edge, line, upper band edge")
    bins: int = Field(8, ge=2, description="bins of an axis with more distinct values than 24 (a random sample)")
    file: str | None = Field(None, description="PNG name (default: from kind, figure and axes)")

    @field_validator("quantiles")
    @classmethod
    def _quantiles(cls, value: list[float]) -> list[float]:
        if len(value) != 3 or not 0.0 <= value[0] < value[1] < value[2] <= 1.0:
            raise ConfigError(f"three increasing quantiles in [0, 1] (band low, line, band high), got {value}")
        return value

    @model_validator(mode="after")
    def _two_axes(self) -> PlotSpec:
        if self.x == self.y:
            raise ConfigError(f"x and y must be two different axes, got {self.x!r} twice")
        return self


class WorkspaceSettings(SettingsTable):
    """A wrench-feasible workspace on a grid (the options of ``taut workspace``, as a table)."""

    robot: str = Field(description="packaged spatial robot, a robot TOML file, or a CASPR *_bodies.xml")
    cables: str | None = Field(None, description="CASPR *_cables.xml (with a bodies file)")
    cable_set: str | None = Field(None, description="CASPR cable set id")
    bounds: list[float] | None = Field(None, description="[xmin, xmax, ymin, ymax, zmin, zmax], m (default: "
                                                          "the anchors' box down to z = 0)")
    step: float | None = Field(None, gt=0.0, description="grid step, m (default: about 1e5 cells)")
    rotation: list[float] | list[list[float]] = Field(
        default_factory=lambda: [0.0, 0.0, 0.0],
        description="Euler XYZ angles, deg, or a list of them (every orientation must be feasible)")
    payload: float = Field(0.0, ge=0.0, description="point mass at the centre of mass, kg")
    wrench: list[float] = Field(default_factory=lambda: [0.0] * 6, description="extra wrench, N and N m")
    wrench_box: list[float] | None = Field(None, description="half-widths of a wrench box, N and N m")
    t_min: float | None = Field(None, description="lower tension limit of every cable, N (default: the robot's)")
    t_max: float | None = Field(None, description="upper tension limit, N (default: the robot's)")
    method: Literal["auto", "exact", "lp"] = Field(
        "auto", description="exact (the compiled kernel, r <= 2), lp (HiGHS per pose), or auto: exact where it applies")

    @field_validator("bounds")
    @classmethod
    def _bounds(cls, value: list[float] | None) -> list[float] | None:
        if value is not None:
            if len(value) != 6:
                raise ConfigError(f"expected 6 numbers (xmin, xmax, ymin, ymax, zmin, zmax), got {len(value)}")
            for axis, low, high in zip("xyz", value[0::2], value[1::2]):
                if not low < high:
                    raise ConfigError(f"{axis}min ({low:g}) must be < {axis}max ({high:g})")
        return value

    @field_validator("rotation")
    @classmethod
    def _rotation(cls, value: list[float] | list[list[float]]) -> list[float] | list[list[float]]:
        angles = value if value and isinstance(value[0], list) else [value]
        if not angles or any(len(triple) != 3 for triple in angles):
            raise ConfigError("Euler XYZ angles are 3 numbers (deg), or a non-empty list of such triples")
        return value

    @field_validator("wrench", "wrench_box")
    @classmethod
    def _six(cls, value: list[float] | None, info: ValidationInfo) -> list[float] | None:
        if value is not None:
            if len(value) != 6:
                raise ConfigError(f"expected 6 numbers (N, N, N, N m, N m, N m), got {len(value)}")
            if info.field_name == "wrench_box" and min(value) < 0:
                raise ConfigError("half-widths must be >= 0")
        return value

    @model_validator(mode="after")
    def _limits(self) -> WorkspaceSettings:
        if self.t_min is not None and self.t_max is not None and not self.t_min < self.t_max:
            raise ConfigError(f"t_min ({self.t_min:g} N) must be < t_max ({self.t_max:g} N)")
        if (self.cables is None) != (not self.robot.endswith(".xml")):
            raise ConfigError("a CASPR bodies file (robot ending in .xml) needs cables, and only it takes them")
        return self


class SweepFile(SettingsTable):
    """The whole sweep file (module docstring)."""

    name: str = Field("", description="default: the file's stem")
    description: str = Field("", description="one line on what the sweep studies")
    kind: Literal["closed-loop", "workspace"] = Field("closed-loop",
                                                       description="closed-loop runs, or workspace chunks")
    scenario: str | None = Field(None, description="closed-loop: packaged scenario or scenario file")
    workspace: dict[str, Any] | None = Field(None, description="workspace: the base WorkspaceSettings")
    chunk: int = Field(50_000, ge=1, description="workspace: poses per cell")
    fixed: dict[str, Any] = Field(default_factory=dict, alias="set", description="dotted key -> fixed value")
    grid: dict[str, list[Any]] = Field(default_factory=dict, description="dotted key -> values")
    random: RandomTable | None = Field(None, description="a random sample of axes, crossed with the grid")
    plots: list[PlotSpec] = Field(default_factory=list, description="figures drawn from the table")
    source: str = Field("<sweep>", exclude=True, description="the file it was read from")

    @model_validator(mode="before")
    @classmethod
    def _dotted_keys(cls, data: Any) -> Any:
        if not isinstance(data, Mapping):
            return data
        data = dict(data)
        for table, leaf_is_list in (("set", False), ("grid", True)):
            if isinstance(data.get(table), Mapping):
                data[table] = _flatten(data[table], table, leaf_is_list)
        return data

    @model_validator(mode="after")
    def _consistent(self) -> SweepFile:
        if self.kind == "closed-loop":
            if self.scenario is None:
                raise ConfigError("scenario: required for kind = \"closed-loop\" (e.g. \"crane-reduced\")")
            if self.workspace is not None:
                raise ConfigError("workspace: only for kind = \"workspace\"")
        else:
            if self.workspace is None:
                raise ConfigError("workspace: kind = \"workspace\" needs a [workspace] table (robot = ...)")
            if self.scenario is not None:
                raise ConfigError("scenario: only for kind = \"closed-loop\" (a workspace sweep names its robot "
                                  "in [workspace])")
        sampled = list(self.random.axes) if self.random is not None else []
        if not self.grid and not sampled:
            raise ConfigError("grid: a sweep needs axes, in [grid] or [random.axes]")
        for key in self.grid:
            if key in self.fixed:
                raise ConfigError(f"grid.{key}: also fixed in [set]; a key is either fixed or an axis")
            if key in sampled:
                raise ConfigError(f"grid.{key}: also in [random.axes]; an axis is either a grid or a sample")
        for key in sampled:
            if key in self.fixed:
                raise ConfigError(f"random.axes.{key}: also fixed in [set]")
        axes = self.axes
        for number, plot in enumerate(self.plots):
            for which in ("x", "y"):
                if getattr(plot, which) not in axes:
                    raise ConfigError(f"plots[{number}].{which}: {getattr(plot, which)!r} is not an axis of this "
                                      f"sweep ({', '.join(axes)})")
        return self

    @property
    def axes(self) -> list[str]:
        """The axes' dotted keys: the grid's in file order, then the sample's."""
        return [*self.grid, *(self.random.axes if self.random is not None else {})]

    @property
    def label(self) -> str:
        """The sweep's name, or its file's stem."""
        return self.name or Path(self.source).stem

    def base_folder(self) -> Path:
        """The folder relative paths of this sweep file are taken from."""
        return Path(self.source).parent if self.source != "<sweep>" else Path(".")

    def absolute(self, key: str, value: Any) -> Any:
        """``value`` of ``key`` with a relative path made relative to the sweep file (path keys only).

        Parameters
        ----------
        key : str
            The dotted key (path keys: ``robot.file``, ``ship.csv``, ``ship.rao`` of a closed-loop sweep;
            ``robot``, ``cables`` of a workspace sweep, made relative only where that file exists).
        value : Any
            Its value.

        Returns
        -------
        Any
        """
        if self.kind == "closed-loop":
            path_keys = {".".join(parts) for parts in PATH_KEYS}
        else:
            path_keys = {"robot", "cables"}
        if key in path_keys and isinstance(value, str) and not Path(value).is_absolute():
            candidate = self.base_folder() / value
            if self.kind == "closed-loop" or candidate.exists():
                return str(candidate)
        return value


def _flatten(table: Mapping[str, Any], prefix: str, leaf_is_list: bool) -> dict[str, Any]:
    """``{"ship": {"hs": [1, 2]}}`` -> ``{"ship.hs": [1, 2]}``: TOML dotted keys as the scenario's dotted keys.

    In ``[set]`` every nested table is opened (a table value sets its keys one by one, which is what a
    scenario override of a table does); in ``[grid]`` the walk stops at the first list.
    """
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping) and (leaf_is_list or value):
            for inner, item in _flatten(value, f"{prefix}.{key}", leaf_is_list).items():
                out[f"{key}.{inner}"] = item
        elif leaf_is_list and not isinstance(value, list):
            raise ConfigError(f"{prefix}.{key}: an axis is a list of values, got {value!r}")
        elif leaf_is_list:
            if not value:
                raise ConfigError(f"{prefix}.{key}: an axis needs at least one value, got []")
            repeated = _repeated(value)
            if repeated is not None:
                raise ConfigError(f"{prefix}.{key}: the value {repeated!r} is given twice")
            out[key] = value
        else:
            out[key] = value
    return out


def _repeated(values: list[Any]) -> Any:
    """The first value equal to an earlier one (None if there is none), in one pass: numbers and strings by
    value (1 and 1.0 are one value), lists and tables by their JSON text."""
    import json

    seen: set[Any] = set()
    for item in values:
        key = json.dumps(item, sort_keys=True) if isinstance(item, (list, dict)) else item
        if key in seen:
            return item
        seen.add(key)
    return None


def sweep_path(name_or_path: str | Path) -> Path:
    """A sweep file: a path, or the name of a packaged sweep (``sea-states``).

    Parameters
    ----------
    name_or_path : str or Path
        A path or a packaged sweep's name.

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        If neither exists.
    """
    return packaged_or_path(name_or_path, "data/sweeps", "sweep")


def load_sweep(name_or_path: str | Path) -> SweepFile:
    """Read and validate a sweep file (its cells are validated by :func:`taut.sweep.cells.plan`).

    Parameters
    ----------
    name_or_path : str or Path
        A sweep file, or a packaged sweep's name.

    Returns
    -------
    SweepFile

    Raises
    ------
    ConfigError
        Naming the file and the key path of every problem.
    """
    path = sweep_path(name_or_path)
    data = read_toml(path)
    if "source" in data:
        raise ConfigError(f"{path}: source: unknown key")
    return validate_table(SweepFile, {**data, "source": str(path)}, source=str(path))
