"""Robots as data: a TOML file (or a dict of the same shape) -> :class:`PlanarRobot` or :class:`SpatialRobot`.

Planar schema (all lengths in m, masses in kg, inertias in kg m^2, frame A, z down)::

    name = "point_mass_4cable"
    gravity = [0.0, 9.81]            # in frame N, m/s^2 (optional, default [0, 9.81])

    [[bodies]]
    name = "P"
    mass = 10.0
    inertia = 0.5                     # omit for a point mass (no psi coordinate)

    [[cables]]
    name = "1"
    anchor = [0.0, 0.0]               # on frame A
    pulleys = [{ body = "C", point = [0.8, 0.0] }]   # optional, in route order
    end = { body = "P", point = [0.0, 0.0] }          # point in the body frame

Spatial schema (``kind = "spatial"``; base frame, m, kg, kg m^2, N; docs/spatial.md)::

    kind = "spatial"
    name = "cogiro"
    gravity = [0.0, 0.0, -9.81]       # base frame, m/s^2 (optional, default as shown)
    t_min = 100.0                     # default limits of every cable, N (optional: 0 and inf)
    t_max = 5000.0

    [platform]
    mass = 91.058
    center_of_mass = [-0.034, -0.013, 0.264]          # platform frame (optional, default origin)
    inertia = [[36.6, 0.45, -3.0], [...], [...]]     # about the centre of mass (optional)

    [[cables]]
    name = "1"
    frame_anchor = [-7.1775, -5.4361, 5.3911]        # base frame
    platform_anchor = [0.5032, -0.4928, 0.0]         # platform frame
    t_max = 4000.0                                   # optional per-cable limits
    pulley = { axis = [0.0, 0.0, 1.0], radius = 0.045 }  # optional swivel pulley entered at frame_anchor

    [cable]                                          # optional: the cables' model and data
    model = "sagging"                                # "ideal" (default) | "elastic" | "sagging"
    mass_per_length = 0.1                            # kg/m
    axial_stiffness = 1.26e6                         # EA, N
    source = "where the numbers come from"
    clearance = 0.004                                # m (interference), sag_limit = 0.05 m (optional)

(:class:`taut.cables.CableProperties` has the rules of ``[cable]``.)  The tables
are taut's strict settings tables (:class:`taut.settings.SettingsTable`):
unknown keys (with the closest known one), a text or a boolean where a number
belongs, and a list of the wrong length are errors that name their key path
(``cogiro.toml: cables[0].frame_anchor: expected 3 numbers, got 2``).  A file holds
at most :data:`taut.robots.cable_checks.MAX_CABLES` cables (10 000), and no cable
twice, planar or spatial.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal, overload

import numpy as np
from pydantic import Field

from taut.cables.properties import CableProperties
from taut.errors import RobotModelError, did_you_mean
from taut.io import packaged_or_path, read_toml
from taut.robots.bodies import RigidBody
from taut.robots.cable_checks import check_cable_count
from taut.robots.gravity import PLANAR_GRAVITY, SPATIAL_GRAVITY
from taut.robots.pulleys import SwivelPulleys
from taut.robots.robot import PlanarRobot
from taut.robots.routing import BodyPoint, CableRoute
from taut.robots.spatial import SpatialRobot
from taut.settings import SettingsTable, Vector2, Vector3, validate_table

#: The schemas a robot file's ``kind`` picks.
KINDS = ("planar", "spatial")


class BodyPointSpec(SettingsTable):
    """A point of a cable's route on a body (planar schema)."""

    body: str = Field(description="the body's name")
    point: Vector2 = Field(default_factory=lambda: [0.0, 0.0], description="(y, z) in the body's own frame, m")


class BodySpec(SettingsTable):
    """One ``[[bodies]]`` entry of a planar robot."""

    name: str = Field(description="the body's name (its coordinates: y_<name>, z_<name>, psi_<name>, lower case)")
    mass: float = Field(gt=0.0, description="kg")
    inertia: float | None = Field(None, gt=0.0, description="about the centre, kg m^2; omit for a point mass "
                                                             "(no psi)")


class CableSpec(SettingsTable):
    """One ``[[cables]]`` entry of a planar robot: anchor on frame A, pulleys in route order, end."""

    name: str = Field(description="the cable's name")
    anchor: Vector2 = Field(description="(y, z) of its exit on frame A, m")
    end: BodyPointSpec = Field(description="where it is attached")
    pulleys: list[BodyPointSpec] = Field(default_factory=list, description="pulleys it runs over, in route order")


class RobotSpec(SettingsTable):
    """A planar robot file (module docstring)."""

    kind: Literal["planar"] = Field("planar", description="the schema (this one: planar)")
    name: str = Field("robot", description="the robot's name")
    description: str = Field("", description="one line on the robot and its source")
    gravity: Vector2 = Field(default_factory=lambda: list(PLANAR_GRAVITY),
                             description="(g_y, g_z) in frame N, m/s^2 (z down)")
    bodies: list[BodySpec] = Field(description="the moving bodies")
    cables: list[CableSpec] = Field(description="the cables")


class PlatformSpec(SettingsTable):
    """The ``[platform]`` table of a spatial robot."""

    mass: float = Field(gt=0.0, description="kg")
    center_of_mass: Vector3 = Field(default_factory=lambda: [0.0, 0.0, 0.0], description="platform frame, m")
    inertia: Annotated[list[Vector3], Field(min_length=3, max_length=3)] | None = Field(
        None, description="3x3 about the centre of mass, platform axes, kg m^2 (needed for dynamics)")


class PulleySpec(SettingsTable):
    """A swivel pulley at a spatial cable's exit (:mod:`taut.robots.pulleys`): the cable arrives at its
    ``frame_anchor`` (the pulley's entry point, on the swivel axis) travelling along ``axis``."""

    axis: Vector3 = Field(description="the swivel axis: the direction in which the cable arrives at its frame "
                                      "anchor, base frame (normalised)")
    radius: float = Field(gt=0.0, description="the pulley's radius, m")


class SpatialCableSpec(SettingsTable):
    """One ``[[cables]]`` entry of a spatial robot."""

    name: str = Field(description="the cable's name")
    frame_anchor: Vector3 = Field(description="its exit point a_i (with a pulley: the entry point), base frame, m")
    platform_anchor: Vector3 = Field(description="its attachment b_i, platform frame, m")
    t_min: float | None = Field(None, ge=0.0, description="its lower tension limit, N (default: the robot's)")
    t_max: float | None = Field(None, gt=0.0, allow_inf_nan=True,
                                description="its upper tension limit, N (default: the robot's)")
    pulley: PulleySpec | None = Field(None, description="a swivel pulley at its exit (default: none, the cable "
                                                        "runs straight from frame_anchor)")


class SpatialRobotSpec(SettingsTable):
    """A spatial robot file (module docstring)."""

    kind: Literal["spatial"] = Field(description="the schema (this one: spatial)")
    name: str = Field("robot", description="the robot's name")
    description: str = Field("", description="one line on the robot and its source")
    gravity: Vector3 = Field(default_factory=lambda: list(SPATIAL_GRAVITY), description="base frame, m/s^2")
    t_min: float = Field(0.0, ge=0.0, description="lower tension limit of every cable, N")
    t_max: float = Field(float("inf"), gt=0.0, allow_inf_nan=True,
                         description="upper tension limit of every cable, N")
    platform: PlatformSpec = Field(description="the platform's mass properties")
    cables: list[SpatialCableSpec] = Field(description="the cables")
    cable: CableProperties = Field(default_factory=CableProperties,
                                   description="the cables' model and data (taut.cables.CableProperties)")


def robot_from_dict(data: dict[str, Any], source: str = "robot") -> PlanarRobot | SpatialRobot:
    """Build a robot from a dict with one of the TOML schemas above (``kind`` picks it).

    Parameters
    ----------
    data : dict
        The document.
    source : str
        Where it came from, for messages.

    Returns
    -------
    PlanarRobot or SpatialRobot

    Raises
    ------
    RobotModelError
        With the key path of the offending field, or the body/cable named, on
        bad data (unknown key, a text or a boolean where a number belongs,
        unknown body, non-positive mass, coincident anchors, an inertia that
        is not a rigid body's, ...).
    """
    if isinstance(data, dict) and isinstance(data.get("cables"), list):
        check_cable_count(source, len(data["cables"]))
    kind = data.get("kind", "planar") if isinstance(data, dict) else "planar"
    if kind not in KINDS:
        hint = did_you_mean(kind, KINDS) if isinstance(kind, str) else ""
        raise RobotModelError(f"{source}: kind: expected 'planar' or 'spatial' (got {kind!r}){hint}")
    if kind == "spatial":
        return _spatial_from_dict(data, source)
    spec = validate_table(RobotSpec, data, source, error=RobotModelError)
    try:
        bodies = tuple(RigidBody(b.name, b.mass, b.inertia) for b in spec.bodies)
        cables = tuple(
            CableRoute(
                name=c.name,
                anchor=(c.anchor[0], c.anchor[1]),
                end=BodyPoint(c.end.body, (c.end.point[0], c.end.point[1])),
                pulleys=tuple(BodyPoint(p.body, (p.point[0], p.point[1])) for p in c.pulleys),
            )
            for c in spec.cables
        )
        return PlanarRobot(bodies=bodies, cables=cables, gravity=(spec.gravity[0], spec.gravity[1]), name=spec.name)
    except ValueError as error:
        raise RobotModelError(f"{source}: {error}") from None


def _spatial_from_dict(data: dict[str, Any], source: str) -> SpatialRobot:
    spec = validate_table(SpatialRobotSpec, data, source, error=RobotModelError)
    cables = spec.cables
    try:
        pulleys = None if all(c.pulley is None for c in cables) else SwivelPulleys(
            [(0.0, 0.0, 1.0) if c.pulley is None else c.pulley.axis for c in cables],
            [0.0 if c.pulley is None else c.pulley.radius for c in cables], [c.name for c in cables])
        return SpatialRobot(
            frame_anchors=np.array([c.frame_anchor for c in cables], dtype=float).reshape(-1, 3),
            platform_anchors=np.array([c.platform_anchor for c in cables], dtype=float).reshape(-1, 3),
            mass=spec.platform.mass, center_of_mass=spec.platform.center_of_mass, inertia=spec.platform.inertia,
            t_min=[spec.t_min if c.t_min is None else c.t_min for c in cables],
            t_max=[spec.t_max if c.t_max is None else c.t_max for c in cables],
            gravity=spec.gravity, name=spec.name, cable_names=[c.name for c in cables], pulleys=pulleys,
            cable=spec.cable)
    except RobotModelError as error:
        raise RobotModelError(f"{source}: {error}") from None


@overload
def load_robot(path: str | Path, kind: Literal["planar"]) -> PlanarRobot: ...
@overload
def load_robot(path: str | Path, kind: Literal["spatial"]) -> SpatialRobot: ...
@overload
def load_robot(path: str | Path, kind: None = None) -> PlanarRobot | SpatialRobot: ...
def load_robot(path: str | Path, kind: Literal["planar", "spatial"] | None = None) -> PlanarRobot | SpatialRobot:
    """Load a robot from a TOML file, or a file shipped in ``taut/data`` by its stem
    (planar: ``"paper"``, ``"crane"``, ``"point_mass_4cable"``, ``"platform_3cable"``;
    spatial: ``"cogiro"``, ``"ipanema3"``, ``"caroca"``, ``"cable_robot_simulator"``).

    ``kind`` (``"planar"`` or ``"spatial"``) requires that kind of robot.

    Parameters
    ----------
    path : str or Path
        A TOML file, or the stem of a shipped one.
    kind : {"planar", "spatial"}, optional
        The kind required (None: either).

    Returns
    -------
    PlanarRobot or SpatialRobot

    Raises
    ------
    RobotModelError
        If the file cannot be read, is not UTF-8 text or not valid TOML (the
        file is named), its data are inconsistent (naming the key), or it is
        not of the required ``kind``.
    FileNotFoundError
        If there is no such file, listing the shipped ones (and the closest).
    """
    path = packaged_or_path(path, "data", "robot", error=FileNotFoundError)
    robot = robot_from_dict(read_toml(path, error=RobotModelError), source=str(path))
    found = "spatial" if isinstance(robot, SpatialRobot) else "planar"
    if kind is not None and kind != found:
        raise RobotModelError(f"{path} describes a {found} robot, a {kind} one is needed here")
    return robot


def load_spatial_robot(robot: str | Path, cables: str | Path | None = None,
                       cable_set: str | None = None) -> SpatialRobot:
    """A spatial robot by name, from a robot TOML file, or from CASPR's bodies and cables XML files.

    Parameters
    ----------
    robot : str or Path
        A packaged spatial robot (``"cogiro"``), a robot TOML file, or a CASPR ``*_bodies.xml``.
    cables : str or Path, optional
        CASPR ``*_cables.xml``, required with (and only with) a bodies file.
    cable_set : str, optional
        CASPR cable set id (default: the file's default set).

    Raises
    ------
    RobotModelError
        An inconsistent robot, a CASPR file without its pair, or a planar robot.
    FileNotFoundError
        No such file or packaged robot.
    """
    if str(robot).endswith(".xml"):
        if cables is None:
            raise RobotModelError("a CASPR bodies file needs its cables file (*_cables.xml)")
        from taut.robots.caspr import from_caspr

        return from_caspr(robot, cables, cable_set)
    if cables is not None or cable_set is not None:
        raise RobotModelError("a cables file and a cable set go with a CASPR bodies file (a robot ending in .xml)")
    return load_robot(robot, kind="spatial")
