"""Suite definitions: which sets, sizes, back-ends and repeats a ``taut bench`` run uses.

Suites are TOML files: the packaged ones are package data,
``taut_bench/suites/quick.toml`` and ``full.toml`` (so an installed bench runs
them from any folder); any other suite is a path.  They are taut's strict
settings tables (:class:`taut.settings.SettingsTable`), read by
:func:`taut.io.read_toml`: unknown keys and wrong types are errors
(:class:`~taut.errors.ConfigError`) that name the file and the key path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator

from taut.errors import ConfigError
from taut.io import packaged_names, packaged_or_path, read_toml
from taut.settings import SettingsTable, validate_table

SET_NAMES = ("crane-trajectory", "paper-trajectory", "static-grid", "n+2", "random-dense", "spatial-8")


class RandomDenseSize(SettingsTable):
    """Size of the ``random-dense`` set."""

    per_shape: int = Field(ge=1, description="problems per (m, n) shape")


class RedundancyTwoSize(SettingsTable):
    """Size of the ``n+2`` set (redundancy two)."""

    per_group: int = Field(ge=2, description="problems per group (trajectory ticks / random poses)")


#: What a ``t_max`` key of a crane set says (the scenarios' cables have no rated maximum).
_RATING = ("finite rating (N) replacing the scenario's t_max = inf, so that the methods built on the middle "
           "of the bounds apply; none: the scenario's")


class TrajectorySize(SettingsTable):
    """Size of a recorded closed-loop set (``crane-trajectory``, ``paper-trajectory``)."""

    ticks: int = Field(ge=2, description="consecutive control ticks recorded")
    skip: float = Field(0.0, ge=0.0, description="s of closed loop run before recording starts")
    t_max: float | None = Field(None, gt=0.0, description=_RATING)


class StaticGridSize(SettingsTable):
    """Size of the ``static-grid`` set: the reduced static problems over a grid of C positions."""

    grid: Annotated[list[int], Field(min_length=2, max_length=2)] = Field(
        description="C positions along y_c and z_c (per-call set)")
    t_max: float | None = Field(None, gt=0.0, description=_RATING)


class SpatialSize(SettingsTable):
    """Size of the ``spatial-8`` set (the 8-cable spatial robots along their paths)."""

    ticks: int = Field(ge=2, description="consecutive 10 ms ticks per robot along its path")


class SetSizes(SettingsTable):
    """The ``[sets]`` table: the size of every problem set (keys are the sets' names)."""

    random_dense: RandomDenseSize = Field(alias="random-dense", description="random dense problems per shape")
    n_plus_2: RedundancyTwoSize = Field(alias="n+2", description="redundancy-two problems")
    crane_trajectory: TrajectorySize = Field(alias="crane-trajectory", description="ticks of the crane's closed loop")
    paper_trajectory: TrajectorySize = Field(alias="paper-trajectory", description="ticks of the paper robot's loop")
    static_grid: StaticGridSize = Field(alias="static-grid", description="static problems over a grid of poses")
    spatial_8: SpatialSize = Field(alias="spatial-8", description="ticks of the 8-cable spatial robots")


class FastPath(SettingsTable):
    """The ``[fast_path]`` table: the allocator's per-call overhead and ``allocate_batch``."""

    repeats: int = Field(ge=1, description="passes over the trajectory set for the fast-path ratios")
    batch_size: int = Field(ge=1, description="problems per allocate_batch call")
    batch_repeats: int = Field(ge=1, description="timed allocate_batch calls (median reported)")
    profile: bool = Field(True, description="also profile the fast path with cProfile (where the time goes)")


class ClosedLoop(SettingsTable):
    """The ``[closed_loop]`` table: whole closed-loop runs per back-end."""

    scenario: str = Field(description="packaged scenario name, e.g. crane-reduced")
    duration: float = Field(gt=0.0, description="simulated s per back-end")
    backends: list[str] = Field(min_length=1, description="back-ends run in the loop (those chosen for the run)")


class Suite(SettingsTable):
    """One suite file: the sets, their sizes, the back-ends and objectives, repeats and budgets."""

    name: str = Field(description="the suite's name (quick, full, ...), in the results")
    description: str = Field(description="one line on what the suite is for")
    seed: int = Field(description="seed of every generated set, so that a run is reproducible")
    repeats: int = Field(ge=1, description="passes per problem (median time kept)")
    backends: list[str] | Literal["all"] = Field(description='back-end names, or "all" those installed')
    exclude: dict[str, str] = Field(default_factory=dict, description="back-end -> reason (with 'all')")
    repeats_override: dict[str, int] = Field(default_factory=dict, description="fewer passes for slow back-ends")
    backend_timeout_s: float = Field(gt=0.0, description="wall-time budget of one back-end over all sets, s")
    objectives: list[str] = Field(default_factory=lambda: ["2-norm"], min_length=1,
                                  description="objectives each optimiser runs (those it declares); the sets' "
                                              "problems carry the 2-norm and are converted")
    p: float = Field(4.0, gt=1.0, description="exponent of the p-norm objective")
    sets: SetSizes = Field(description="the problem sets and their sizes")
    fast_path: FastPath = Field(description="the fast-path measurements")
    closed_loop: ClosedLoop = Field(description="the closed-loop runs")

    @field_validator("objectives")
    @classmethod
    def _known_objectives(cls, value: list[str]) -> list[str]:
        from taut.allocation.qp_data import OBJECTIVES

        unknown = [name for name in value if name not in OBJECTIVES]
        if unknown:
            raise ValueError(f"unknown objective(s) {unknown}; known: {list(OBJECTIVES)}")
        if "2-norm" not in value:
            raise ValueError("the 2-norm (the sets' own objective, and the only one of the methods that do not "
                             "optimise) must be among them")
        return value


def packaged_suites() -> list[str]:
    """Names of the suites shipped with taut (``quick``, ``full``)."""
    return packaged_names("suites", package="taut_bench")


def suite_path(name_or_path: str | Path) -> Path:
    """The file of a suite: a packaged suite's name (``quick``, ``full``), or a path to a ``.toml`` file.

    Parameters
    ----------
    name_or_path : str or Path
        A suite file, or a packaged suite's name.

    Raises
    ------
    ConfigError
        Neither a file nor a packaged suite (the message names the closest).
    """
    return packaged_or_path(name_or_path, "suites", "suite", package="taut_bench", error=ConfigError)


def load_suite(name_or_path: str | Path) -> Suite:
    """Read and validate a suite file.

    Parameters
    ----------
    name_or_path : str or Path
        As :func:`suite_path`.

    Raises
    ------
    ConfigError
        Unknown name, missing file, bad TOML, or an invalid key (named with its path).
    """
    path = suite_path(name_or_path)
    return validate_table(Suite, read_toml(path), str(path))
