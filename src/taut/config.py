"""Validated settings of one closed-loop scenario (TOML -> pydantic v2).

Every table forbids unknown keys and is strictly typed (:mod:`taut.settings`);
:func:`load_config` turns any validation problem into a
:class:`~taut.errors.ConfigError` whose one-line message names where the bad
value came from (the file, or the ``--set``/``--duration``/``--backend`` flag)
and the key path (``controller.lambda``).  Units are given per field.

The ``[allocation]`` table is the allocator's own settings model
(:class:`~taut.allocation.allocator_settings.AllocatorConfig`) plus the tension bounds;
the ``[controller]`` table is one of the laws of :mod:`taut.control.settings`,
picked by ``law`` (default ``"computed-torque"``; the paper's controller is
``law = "dual-stage"``), and ``[trajectory]`` one of the kinds of
:mod:`taut.control.trajectory_settings`, picked by ``kind`` (default
``"sinusoid"``); ``[ship]`` and ``[base]`` are :mod:`taut.robots.motion_settings`.

Only ``[robot]`` and ``[trajectory]`` are required: a robot (a packaged one by
``name``, a file, or the paper's ``scenario``), a trajectory, and the defaults
do the rest (start on the trajectory, a fixed base, computed torque, the
robot's own tension limits, 10 s at 1 kHz).  What depends on the robot (the
number of coordinates a per-coordinate setting must have, the workspace box
of a spatial robot) is checked when the scenario is built
(:func:`taut.sim.closed_loop.build_scenario`), with the same key paths.

A scenario may start from another one: ``extends = "crane-reduced"`` (a
packaged scenario) or ``extends = "base.toml"`` (a path relative to the file)
takes every table of that scenario and overrides only the keys the file names
(tables merge key by key, arrays and values replace; :mod:`taut.layering`, at
most :data:`~taut.layering.MAX_EXTENDS_DEPTH` files in a chain).  The base's
``name`` and ``description`` are not inherited.

Scenario files ship inside the package (``taut/data/configs``); a name without
a path (``crane-reduced``) refers to one of them, see :func:`scenario_path`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from taut.allocation.allocator_settings import AllocatorConfig
from taut.control.settings import ComputedTorqueConfig, ControllerSettings, PerState
from taut.control.trajectory_settings import TrajectoryConfig, TrajectorySettings, WaypointsConfig
from taut.errors import ConfigError
from taut.io import packaged_names, packaged_or_path, packaged_path, read_toml
from taut.layering import apply_overrides, resolve_extends, tables_created
from taut.layering import attribute as attribute_to_flags
from taut.robots.motion_settings import BaseConfig, ShipConfig
from taut.settings import SettingsTable, Vector3, format_validation_error

#: Scenario used by ``taut simulate`` without an argument.
DEFAULT_SCENARIO = "crane-reduced"

#: Keys whose value is a path relative to the file that names it (rebased when a scenario extends another).
PATH_KEYS = (("robot", "file"), ("ship", "csv"), ("ship", "rao"))


class SensingConfig(SettingsTable):
    """What the controller of a spatial robot sees: its winch encoders, a length observer and forward
    kinematics instead of the true state (:mod:`taut.sim.sensing`, docs/kinematics.md).  Without this table
    it sees the true state."""

    length_noise: float = Field(0.0, ge=0.0, description="standard deviation of each encoder's length error, "
                                                          "m (Gaussian, independent per cable and sample)")
    encoder_resolution: float = Field(0.0, ge=0.0, description="one encoder count, m: each measured length is "
                                                               "rounded to whole counts (0: not quantised)")
    sample_rate: float | None = Field(None, gt=0.0, description="encoder samples per second, Hz (default: the "
                                                                "control rate, which must be a whole multiple of it)")
    delay: float = Field(0.0, ge=0.0, description="age of a sample when the controller sees it, s (a whole "
                                                  "number of control periods)")
    filter_bandwidth: float = Field(20.0, gt=0.0, description="bandwidth of the length observer, Hz: its three "
                                                             "poles at exp(-2 pi f / sample_rate)")
    seed: int = Field(0, ge=0, description="seed of the encoders' noise")


class RobotConfig(SettingsTable):
    """Which robot: a packaged robot by name, a robot TOML file, or a built-in dual-stage scenario."""

    name: str | None = Field(None, description="a robot shipped with taut (cogiro, ipanema3, point_mass_4cable, ...)")
    file: str | None = Field(None, description="robot TOML file, relative to the scenario file")
    scenario: Literal["paper", "crane"] | None = Field(None, description="taut.robots.dual_stage scenario")

    @model_validator(mode="after")
    def _one_source(self) -> RobotConfig:
        if sum(value is not None for value in (self.name, self.file, self.scenario)) != 1:
            raise ConfigError("robot: give exactly one of 'name' (a packaged robot), 'file' or 'scenario' "
                             "(\"paper\" or \"crane\")")
        return self


class InitialConfig(SettingsTable):
    """Initial state (default: on the trajectory at t = 0, with its velocity).

    Planar robots: ``x`` and ``xdot`` per state (frame A).  Spatial robots: ``x`` the pose
    ``[x, y, z, a, b, c]`` (m, Euler XYZ rad) and ``xdot`` the twist ``[v, omega]`` (m/s of the reference
    point, rad/s; base frame).
    """

    x: list[float] | None = Field(None, description="m or rad per coordinate")
    xdot: PerState | None = Field(None, description="m/s or rad/s per coordinate")


class PayloadConfig(SettingsTable):
    """A point mass a spatial platform carries from ``pick`` to ``place``."""

    mass: float = Field(ge=0.0, description="kg")
    point: Vector3 | None = Field(None, description="platform frame, m (default: the centre of mass)")
    pick: float = Field(0.0, ge=0.0, description="s")
    place: float = Field(math.inf, allow_inf_nan=True, description="s (inf: never put down)")
    known: bool = Field(True, description="the controller's model carries the payload while it is carried "
                                          "(false: a disturbance it must reject)")

    @model_validator(mode="after")
    def _ordered(self) -> PayloadConfig:
        if not self.place > self.pick:
            raise ConfigError(f"payload.place: {self.place} s must be > payload.pick = {self.pick} s")
        return self


class AllocationConfig(AllocatorConfig):
    """The allocator's settings (:class:`~taut.allocation.allocator_settings.AllocatorConfig`), the tension bounds."""

    t_min: float | None = Field(None, lt=math.inf, allow_inf_nan=True,
                                description="N; -inf for the unbounded full-actuation solve; default: a spatial "
                                            "robot's own limits, 50 N for a planar robot (its file has none)")
    t_max: float | None = Field(None, gt=-math.inf, allow_inf_nan=True,
                                description="N; default: a spatial robot's own limits, inf for a planar robot")

    @model_validator(mode="after")
    def _ordered(self) -> AllocationConfig:
        if self.t_min is not None and self.t_max is not None and self.t_min > self.t_max:
            raise ConfigError(f"t_min ({self.t_min} N) must be <= t_max ({self.t_max} N)")
        return self

    def allocator_settings(self) -> AllocatorConfig:
        """The allocator's part of this table (what :meth:`Allocator.from_config` takes)."""
        return AllocatorConfig(**{name: getattr(self, name) for name in AllocatorConfig.model_fields})


#: A workspace box limit may be infinite (no limit on that coordinate); NaN fails the lo < hi check.
_BoxLimit = Annotated[float, Field(allow_inf_nan=True)]


class RunConfig(SettingsTable):
    """Time base, integrator and the workspace box that stops a diverging run."""

    duration: float = Field(10.0, gt=0.0, description="s")
    control_rate: float = Field(1000.0, gt=0.0, description="Hz; tensions held between samples")
    substeps: int = Field(1, ge=1, description="RK4 steps per control period")
    integrator: Literal["rk4", "continuous"] = Field(
        "rk4", description="rk4: sampled controller; continuous: controller evaluated inside solve_ivp")
    transient: float = Field(0.5, ge=0.0, description="s excluded from the tracking and tension statistics")
    workspace_min: list[_BoxLimit] | None = Field(
        None, description="lower corner of the box the state must stay in, m or rad per state of a planar robot, "
                          "x y z (m) of a spatial one; default: no box (planar), the frame anchors' box down to "
                          "the floor z = 0 (spatial)")
    workspace_max: list[_BoxLimit] | None = Field(None, description="upper corner, as workspace_min")
    log_flush_every: int = Field(1000, ge=1, description="ticks per log chunk written to disk")
    allow_infeasible: bool = Field(
        False, description="run a trajectory that leaves the wrench-feasible workspace anyway (checked before the "
                           "run, every 10 ms: the wrench of its accelerations within the tension limits)")


class ScenarioConfig(SettingsTable):
    """One closed-loop scenario (the whole TOML file)."""

    name: str = Field("", description="the scenario's name, in logs and summaries (default: the file's stem)")
    description: str = Field("", description="one line on what the scenario shows")
    robot: RobotConfig = Field(description="which robot")
    ship: ShipConfig = Field(default_factory=ShipConfig, description="motion of a planar robot's frame A")
    base: BaseConfig = Field(default_factory=BaseConfig, description="motion of a spatial robot's base frame")
    trajectory: TrajectorySettings = Field(description="the desired trajectory (sinusoid, waypoints or helix)")
    initial: InitialConfig = Field(default_factory=InitialConfig, description="initial state")
    payload: PayloadConfig | None = Field(None, description="a payload a spatial platform picks and places")
    controller: ControllerSettings = Field(default_factory=ComputedTorqueConfig,
                                           description="the control law and its gains")
    allocation: AllocationConfig = Field(default_factory=AllocationConfig,
                                         description="the allocator's settings and the tension bounds")
    simulation: RunConfig = Field(default_factory=RunConfig, description="time base, integrator, workspace box")
    sensing: SensingConfig | None = Field(None, description="what a spatial robot's controller sees: encoder "
                                                            "lengths, a filter and forward kinematics (default: "
                                                            "the true state)")
    source: str | None = Field(None, exclude=True, description="path the file was read from (set by load_config)")

    @model_validator(mode="after")
    def _per_state_lengths(self) -> ScenarioConfig:
        box = self.simulation.workspace_min, self.simulation.workspace_max
        if (box[0] is None) != (box[1] is None):
            raise ConfigError("simulation.workspace_min: give both simulation.workspace_min and "
                             "simulation.workspace_max, or neither")
        if box[0] is not None and box[1] is not None:
            check_length("simulation.workspace_max", box[1], len(box[0]), "as simulation.workspace_min")
            for i, (lo, hi) in enumerate(zip(box[0], box[1])):
                if not lo < hi:
                    raise ConfigError(f"simulation.workspace_min[{i}]: {lo} must be < simulation.workspace_max[{i}] "
                                     f"= {hi}")
        if isinstance(self.trajectory, TrajectoryConfig):
            # A sinusoid names its states: per-state settings are checked here, before the robot is loaded.
            n = len(self.trajectory.offset)
            for key, value in self.per_state_settings().items():
                check_length(key, value, n, "one per state, as trajectory.offset")
        if self.simulation.integrator == "continuous" and self.sensing is not None:
            raise ConfigError("sensing: encoder samples need simulation.integrator = \"rk4\" (the continuous "
                             "reference has no ticks)")
        if self.simulation.integrator == "continuous" and self.allocation.max_rate is not None:
            # solve_ivp evaluates the right-hand side at trial and rejected steps, so a stateful rate
            # limit (T_prev of the last evaluation) would not be the one of the sampled loop.
            raise ConfigError("allocation.max_rate: a rate limit needs simulation.integrator = \"rk4\" "
                             "(the continuous reference has no ticks)")
        return self

    @model_validator(mode="after")
    def _has_a_tick(self) -> ScenarioConfig:
        ticks = self.simulation.duration * self.simulation.control_rate
        if not ticks >= 1.0:
            raise ConfigError(f"simulation.control_rate: {self.simulation.control_rate:g} Hz over simulation.duration "
                             f"= {self.simulation.duration:g} s is {ticks:.3g} control periods, and a run needs at "
                             f"least one (duration x control_rate >= 1)")
        return self

    def per_state(self, value: PerState) -> list[float]:
        """A scalar-or-list setting as one value per coordinate of the trajectory.

        The coordinates are a sinusoid's states, a waypoint's values, or a helix's
        pose x, y, z, a, b, c.

        Parameters
        ----------
        value : float or list of float
            The setting: a list is returned as it is, a scalar repeated once per
            coordinate.

        Returns
        -------
        list of float
        """
        t = self.trajectory
        n = len(t.offset) if isinstance(t, TrajectoryConfig) else len(t.points[0]) if isinstance(
            t, WaypointsConfig) else 6
        return list(value) if isinstance(value, list) else [float(value)] * n

    def per_state_settings(self) -> dict[str, Any]:
        """Key path -> value of every setting with one value per state of a planar robot (a list, a scalar
        for all, or None when not given).  Per-coordinate settings of the tracking laws count too: on a
        planar robot the coordinates are its states."""
        out: dict[str, Any] = {}
        if isinstance(self.trajectory, TrajectoryConfig):
            out.update({"trajectory.amplitude": self.trajectory.amplitude, "trajectory.omega": self.trajectory.omega,
                        "trajectory.phase": self.trajectory.phase})
        out.update({"initial.x": self.initial.x, "initial.xdot": self.initial.xdot})
        out.update(self.controller_gains())
        out.update({"simulation.workspace_min": self.simulation.workspace_min,
                    "simulation.workspace_max": self.simulation.workspace_max})
        return out

    def controller_gains(self) -> dict[str, Any]:
        """Key path -> value of the controller's per-coordinate settings (its law's)."""
        names = {"lambda_": "lambda"}
        fields = [name for name in ("lambda_", "eta", "boundary_layer", "kp", "kd", "disturbance_bound")
                  if name in type(self.controller).model_fields]
        return {f"controller.{names.get(name, name)}": getattr(self.controller, name) for name in fields}

    def resolve(self, relative: str) -> Path:
        """A path from the file, relative to the file's folder.

        Parameters
        ----------
        relative : str
            A path from the file (absolute paths are returned as they are; so is
            every path of a config not read from a file).

        Returns
        -------
        Path
        """
        path = Path(relative)
        if path.is_absolute() or self.source is None:
            return path
        return Path(self.source).parent / path


def check_length(key: str, value: Any, n: int, what: str) -> None:
    """A list setting must have ``n`` values (a scalar or None passes).

    Parameters
    ----------
    key : str
        The setting's key path, for the message.
    value : Any
        The setting.
    n : int
        How many values a list must have.
    what : str
        What the values are per, for the message.

    Raises
    ------
    ConfigError
        ``"<key>: expected <n> values (<what>), got <len>"`` (a ValueError, so pydantic reports it too).
    """
    if isinstance(value, list) and len(value) != n:
        raise ConfigError(f"{key}: expected {n} values ({what}), got {len(value)}")


def scenario_path(name_or_path: str | Path | None) -> Path:
    """A scenario file: a path, or the name of a packaged scenario (``crane-reduced``).

    Parameters
    ----------
    name_or_path : str or Path or None
        A path, or a packaged scenario's name (None: ``crane-reduced``).

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        If neither a file of that path nor a packaged scenario of that name exists.
    """
    return packaged_or_path(DEFAULT_SCENARIO if name_or_path is None else name_or_path, "data/configs", "scenario")


def packaged_scenarios() -> list[Path]:
    """The scenario files shipped with the package."""
    return [packaged_path("data", "configs", f"{name}.toml") for name in packaged_names("data/configs")]


def _locate_base(name: str, folder: Path) -> Path:
    """The scenario a file in ``folder`` extends by ``name``: a path (relative to the file) or a packaged one."""
    candidate = Path(name) if Path(name).is_absolute() else folder / name
    return candidate if candidate.is_file() else scenario_path(name)


def _inherited(base: dict[str, Any], folder: Path) -> dict[str, Any]:
    """What a scenario inherits of a base read from ``folder``: all but its name and description, its
    relative paths made relative to the base's folder."""
    out = {key: value for key, value in base.items() if key not in ("name", "description")}
    for table, name in PATH_KEYS:
        value = out.get(table, {}).get(name) if isinstance(out.get(table), Mapping) else None
        if isinstance(value, str) and not Path(value).is_absolute():
            out[table] = {**out[table], name: str(folder / value)}
    return out


def _with_base(data: Mapping[str, Any], source: str) -> dict[str, Any]:
    """``data`` merged over the scenarios it ``extends``, without the ``extends`` key."""
    return resolve_extends(data, source, _locate_base, _inherited)


#: The top-level keys of a scenario (a problem may start with one alone: ``trajectory: required key is missing``).
TOP_LEVEL_KEYS = frozenset(info.alias or name for name, info in ScenarioConfig.model_fields.items())


def parse_config(data: dict[str, Any], source: str = "<config>", overrides: Mapping[str, Any] | None = None,
                 labels: Mapping[str, str] | None = None) -> ScenarioConfig:
    """Validate a parsed TOML document (plus ``{"dotted.key": value}`` overrides).

    Parameters
    ----------
    data : dict
        The document; ``extends`` is resolved relative to ``source``.
    source : str
        Where ``data`` came from (a path), for messages and relative paths.
    overrides : mapping, optional
        ``{"allocation.backend": "interval"}``, applied over the file.  A new
        ``allocation.backend`` drops the file's ``allocation.options`` (they
        belong to the file's back-end) unless ``allocation.options`` or one of
        its keys is overridden too.
    labels : mapping, optional
        For each override key, how the user gave it (``--set simulation.duration=-1``);
        an error at that key names the label instead of the file.

    Raises
    ------
    ConfigError
        Naming the source and the key path of every problem.
    """
    data = _with_base(data, source)
    overrides = dict(overrides or {})
    new_backend = overrides.get("allocation.backend")
    allocation = data.get("allocation")
    file_backend = allocation.get("backend") if isinstance(allocation, Mapping) else None
    if new_backend is not None and new_backend != file_backend and not any(
            key == "allocation.options" or key.startswith("allocation.options.") for key in overrides):
        overrides["allocation.options"] = {}
    labels = {**tables_created(data, overrides, labels or {}), **(labels or {})}
    try:
        apply_overrides(data, overrides)
    except ConfigError as error:
        raise ConfigError(attribute(str(error), source, labels)) from None
    if "source" in data:
        # The field holds where the file was read from; a value given for it would be silently replaced.
        raise ConfigError(attribute("source: unknown key", source, labels))
    data["source"] = source
    try:
        return ScenarioConfig.model_validate(data)
    except ValidationError as error:
        message = format_validation_error(error, schema=ScenarioConfig)
        raise ConfigError(attribute(message, source, labels)) from None


def attribute(message: str, source: str, labels: Mapping[str, str]) -> str:
    """Prefix each ``key.path: problem`` part of ``message`` with the flag that set that key, else ``source``
    (:func:`taut.layering.attribute` over the keys of a scenario).

    Parameters
    ----------
    message, labels
        As for :func:`taut.layering.attribute`.
    source : str
        The scenario file.

    Returns
    -------
    str
    """
    return attribute_to_flags(message, source, labels, TOP_LEVEL_KEYS)


def load_config(name_or_path: str | Path | None = None, overrides: Mapping[str, Any] | None = None,
                labels: Mapping[str, str] | None = None) -> ScenarioConfig:
    """Read and validate a scenario file (default: the packaged default scenario).

    Parameters
    ----------
    name_or_path : str or Path, optional
        A TOML file or the name of a packaged scenario.
    overrides : mapping, optional
        ``{"allocation.backend": "interval", "simulation.duration": 2.0}``.
    labels : mapping, optional
        How each override was given, for messages (see :func:`parse_config`).

    Raises
    ------
    ConfigError
        Missing file, TOML syntax error, not UTF-8, or invalid settings (key path named).
    """
    document, source = read_scenario(name_or_path)
    return parse_config(document, source, overrides, labels)


def read_scenario(name_or_path: str | Path | None = None) -> tuple[dict[str, Any], str]:
    """A scenario file as a document with its ``extends`` chain resolved, and the path it was read from.

    ``parse_config(*read_scenario(name))`` is :func:`load_config`; the document
    is plain data (paths of its bases made absolute), so a sweep can send it to
    workers that need not see the file.

    Parameters
    ----------
    name_or_path : str or Path, optional
        A scenario file or a packaged scenario's name (default: ``crane-reduced``).

    Returns
    -------
    document : dict
        The merged document.
    source : str
        The path of the file read.

    Raises
    ------
    ConfigError
        As :func:`load_config`, for the file and its bases.
    """
    path = scenario_path(name_or_path)
    return _with_base(read_toml(path), str(path)), str(path)
