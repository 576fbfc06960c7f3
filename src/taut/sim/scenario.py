"""From a validated scenario to the objects of a closed-loop run: robot, plant, trajectory, controller, allocator.

:func:`build_scenario` loads the robot and checks everything that depends on
it, naming the key: the number of values of every per-coordinate setting, a
spatial robot's inertia (dynamics need it), a trajectory or an initial state
outside the workspace box, a law or a trajectory kind that does not fit the
robot.  A planar robot gets :class:`~taut.sim.plant.Plant` (frame A on the
ship), a spatial one :class:`~taut.sim.plant.SpatialPlant` (base motion,
payload); the paper's controller (``law = "dual-stage"``) or a tracking law of
:mod:`taut.control.tracking`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from taut.config import ScenarioConfig, check_length
from taut.control import CableController, ShipMotionBounds, SinusoidTrajectory
from taut.control.controller import RequestLayout
from taut.control.settings import ControllerConfig
from taut.control.tracking import PlanarModel, SpatialModel, TrackingController
from taut.control.trajectory import CoordinateWaypoints, Helix, PoseWaypoints
from taut.control.trajectory_settings import HelixConfig, TrajectoryConfig, WaypointsConfig
from taut.errors import ConfigError, RobotModelError
from taut.robots.spatial import SPATIAL_COORDINATES
from taut.sim.plant import Plant, SpatialPlant
from taut.sim.records import PlanarRecord, Record, SpatialRecord
from taut.sim.sensing import LengthSensor
from taut.typing import FloatArray

if TYPE_CHECKING:
    from taut.allocation import Allocator
    from taut.robots import PlanarRobot, ShipMotion
    from taut.robots.spatial import SpatialRobot


#: A trajectory: time (s) -> the reference the controller tracks.
Trajectory = Callable[[float], Any]

#: Display coordinates of a spatial platform's pose in the log (``x``, ``x_d``): position, Euler XYZ angles.
SPATIAL_POSE_NAMES = ["x", "y", "z", "a", "b", "c"]
SPATIAL_POSE_UNITS = ["m", "m", "m", "rad", "rad", "rad"]
#: Tracking-error coordinates of a spatial run: position error and the orientation error angle |log(R R_d^T)|.
SPATIAL_TRACKING_NAMES = ["x", "y", "z", "orientation"]
SPATIAL_TRACKING_UNITS = ["m", "m", "m", "rad"]


@dataclass
class Scenario:
    """The objects a closed-loop run is made of (built from a config by :func:`build_scenario`).

    Parameters
    ----------
    robot : PlanarRobot or SpatialRobot
        The robot.
    plant : Plant or SpatialPlant
        Its dynamics under the base motion.
    trajectory : Trajectory
        The desired trajectory.
    controller : CableController or TrackingController
        The control law.
    allocator : Allocator
        The tension allocator.
    initial_state : ndarray
        The plant's state at t = 0.
    t_min, t_max : float or ndarray
        Tension bounds, N (one for all cables or one per cable).
    duration : float
        Simulated time, s.
    control_rate : float
        Control ticks per s, Hz.
    substeps : int
        RK4 steps per control period.
    integrator : {"rk4", "continuous"}
        ``rk4``: sampled controller; ``continuous``: evaluated inside ``solve_ivp``.
    workspace_min, workspace_max : ndarray
        The box the state's ``box`` coordinates must stay within (m, rad); a run
        that leaves it stops as diverged.
    box : slice
        The coordinates of the state the box applies to.
    box_names : list of str
        Their names, for messages.
    record : Record
        What the log holds of the state and the reference, and how a reference
        is packed into a tick's row (:mod:`taut.sim.records`).
    psi_index : int or None
        The state index of the paper's psi_b (None for other robots).
    transient : float
        The time excluded from the tracking and tension statistics, s.
    flush_every : int
        Ticks per log chunk.
    backend : str
        The allocator's back-end name.
    request_layout : RequestLayout
        The shape of the controller's requests, packed (rows of W, cables, states).
    metadata : dict
        The run description stored with its log.
    allow_infeasible : bool
        Run even if the trajectory leaves the wrench-feasible workspace (:mod:`taut.sim.trajectory_check`).
    sensor : LengthSensor or None
        What the controller sees (:mod:`taut.sim.sensing`); None: the true state.
    """

    robot: PlanarRobot | SpatialRobot
    plant: Plant | SpatialPlant
    trajectory: Trajectory
    controller: CableController | TrackingController
    allocator: Allocator
    initial_state: FloatArray
    t_min: float | FloatArray
    t_max: float | FloatArray
    duration: float
    control_rate: float
    substeps: int
    integrator: str
    workspace_min: FloatArray
    workspace_max: FloatArray
    box: slice
    box_names: list[str]
    record: Record
    psi_index: int | None
    transient: float
    flush_every: int
    backend: str
    request_layout: RequestLayout
    metadata: dict[str, Any] = field(default_factory=dict)
    allow_infeasible: bool = False
    sensor: LengthSensor | None = None


def _ship_from_config(config: ScenarioConfig) -> ShipMotion:
    from taut.robots import ShipMotion
    from taut.robots.sea_state import sea_state_motion

    ship = config.ship
    if ship.csv is not None:
        path = _existing_file("ship.csv", config.resolve(ship.csv))
        try:
            return ShipMotion.from_csv(path)
        except (ValueError, OSError) as error:
            raise ConfigError(f"ship.csv: {error}") from None
    if ship.spectrum is not None:
        assert ship.hs is not None and ship.tp is not None  # ShipConfig requires them with a spectrum
        rao = None if ship.rao is None else _existing_file("ship.rao", config.resolve(ship.rao))
        try:
            return sea_state_motion(ship.spectrum, ship.hs, ship.tp, gamma=ship.gamma, seed=ship.seed,
                                    components=ship.components, bins=ship.bins, rao=rao)
        except ValueError as error:
            # every other sea-state setting was validated with the config: what is left is the RAO table
            raise ConfigError(f"ship.rao: {error}") from None
    return ShipMotion.sinusoids(y=ship.y, z=ship.z, psi=ship.psi)


def _robot_key(config: ScenarioConfig) -> str:
    return "robot.name" if config.robot.name is not None else "robot.file" if config.robot.file else "robot.scenario"


def _robot_from_config(config: ScenarioConfig) -> PlanarRobot | SpatialRobot:
    from taut.robots import dual_stage, load_robot

    if config.robot.scenario is not None:
        return dual_stage(config.robot.scenario)
    try:
        if config.robot.name is not None:
            return load_robot(config.robot.name)
        assert config.robot.file is not None  # RobotConfig holds exactly one of name, file and scenario
        return load_robot(_existing_file("robot.file", config.resolve(config.robot.file)))
    except (RobotModelError, FileNotFoundError) as error:
        raise ConfigError(f"{_robot_key(config)}: {error}") from None


def _existing_file(key: str, path: Path) -> Path:
    """``path`` if it is a file; else a ValueError naming the config key (not an OSError traceback)."""
    if not path.is_file():
        raise ConfigError(f"{key}: no such file {str(path)!r}")
    return path


def _check_lengths(config: ScenarioConfig, n: int, names: list[str], box_size: int,
                   elsewhere: tuple[str, ...] = ("trajectory.",)) -> None:
    """Every per-coordinate setting has ``n`` values (the workspace box ``box_size``), but for the keys
    starting with ``elsewhere`` (checked by the caller with their own coordinates)."""
    what = f"one per coordinate {', '.join(names)}"
    for key, value in config.per_state_settings().items():
        if key.startswith("simulation.workspace_"):
            check_length(key, value, box_size, "the box's coordinates")
        elif not key.startswith(elsewhere):
            check_length(key, value, n, what)


def _box(config: ScenarioConfig, default: tuple[FloatArray, FloatArray]) -> tuple[FloatArray, FloatArray]:
    s = config.simulation
    if s.workspace_min is None or s.workspace_max is None:
        return default
    return np.array(s.workspace_min, float), np.array(s.workspace_max, float)


def _inside(key: str, point: FloatArray, low: FloatArray, high: FloatArray, names: list[str],
            what: str = "") -> None:
    """``point`` within ``[low, high]``; else a ConfigError naming ``key[i]`` (the coordinate's index in that
    list of the file), the coordinate, and ``what`` the value is when it is not the key's own."""
    outside = np.flatnonzero((point < low) | (point > high))
    if outside.size:
        i = int(outside[0])
        raise ConfigError(f"{key}[{i}]: {names[i]} = {point[i]:.6g}{f' ({what})' if what else ''} lies outside the "
                          f"workspace box [{low[i]:.6g}, {high[i]:.6g}] (simulation.workspace_min, "
                          f"simulation.workspace_max)")


def _state_values(value: float | list[float] | None, n: int, default: FloatArray) -> FloatArray:
    if value is None:
        return np.asarray(default, dtype=float)
    return np.array(value, dtype=float) if isinstance(value, list) else np.full(n, float(value))


def build_scenario(config: ScenarioConfig) -> Scenario:
    """Robot, plant, trajectory, controller and allocator of a scenario.

    Parameters
    ----------
    config : ScenarioConfig
        A validated scenario (pick another back-end with the override
        ``{"allocation.backend": name}`` of :func:`taut.config.load_config`).

    Raises
    ------
    ConfigError
        Naming the key: a setting with the wrong number of values for the
        robot, a trajectory or initial state outside the workspace box, a
        spatial robot without inertia, a law or a trajectory kind the robot
        cannot have, an unknown back-end or a bad option, a robot file or a
        ship CSV that cannot be read or does not exist (``robot.file: ...``,
        ``ship.csv: ...``).
    UnsupportedProblemError
        The back-end cannot solve the redundancy the controller asks for
        (``interval`` needs r = 1), does not solve the loop's 2-norm QP
        (``linprog``), or needs finite bounds the scenario does not give
        (``closed-form:pott`` with ``t_max = inf``).
    """
    from taut.robots.spatial import SpatialRobot

    robot = _robot_from_config(config)
    if isinstance(robot, SpatialRobot):
        return _spatial_scenario(config, robot)
    return _planar_scenario(config, robot)


def _allocator(config: ScenarioConfig, redundancy: int, t_min: float | FloatArray,
               t_max: float | FloatArray) -> Allocator:
    from taut.allocation.allocator import Allocator

    allocator = Allocator.from_config(config.allocation.allocator_settings(), path="allocation")
    # the loop's problems: the 2-norm QP (with its terms) within the scenario's bounds
    bounded = bool(np.all(np.isfinite(t_min)) and np.all(np.isfinite(t_max)))
    allocator.require(redundancy, key="allocation.backend", bounded=bounded)
    return allocator


def _metadata(config: ScenarioConfig, **fields: Any) -> dict[str, Any]:
    s = config.simulation
    return {"scenario": config.name, "source": config.source, **fields, "backend": config.allocation.backend,
            "control_rate": s.control_rate, "substeps": s.substeps, "integrator": s.integrator,
            "transient": s.transient, "config": config.model_dump(mode="json", by_alias=True)}


def _planar_scenario(config: ScenarioConfig, robot: PlanarRobot) -> Scenario:
    n = robot.n_dof
    if config.payload is not None:
        raise ConfigError("payload: a payload is carried by a spatial robot's platform; this robot is planar")
    if config.sensing is not None:
        raise ConfigError("sensing: estimation from cable lengths runs in a spatial robot's loop; a planar "
                          "robot's controller sees its true state")
    if any(getattr(config.base, axis) for axis in type(config.base).model_fields):
        raise ConfigError("base: a planar robot's frame A moves by the [ship] table (y, z, psi)")
    if isinstance(config.trajectory, TrajectoryConfig) and len(config.trajectory.offset) != n:
        raise ConfigError(f"trajectory.offset: the robot has {n} states {robot.dof_names}, "
                         f"the scenario gives {len(config.trajectory.offset)}")
    _check_lengths(config, n, robot.dof_names, n)
    low, high = _box(config, (np.full(n, -np.inf), np.full(n, np.inf)))
    trajectory = _planar_trajectory(config, n, robot.dof_names, (low, high))
    ship = _ship_from_config(config)
    s, a = config.simulation, config.allocation
    controller: CableController | TrackingController
    if isinstance(config.controller, ControllerConfig):
        c = config.controller
        paper = _paper_controller(c, robot, ship)
        law = {"mode": c.mode, "rho": float(c.rho) if c.mode == "reduced" else 0.0,
               "controlled": paper.controlled.tolist(),
               "boundary_layer": paper.boundary_layer[paper.controlled].tolist(),
               "tracking_bound": {robot.dof_names[i]: float(paper.boundary_layer[i] / paper.lambda_[i])
                                  for i in paper.controlled}}
        controller, redundancy = paper, robot.n_cables - len(paper.controlled)
    else:
        tracking = TrackingController(PlanarModel(robot), config.controller)
        law = _tracking_metadata(tracking, n)
        controller, redundancy = tracking, robot.n_cables - n
    desired, rate, _ = trajectory(0.0)
    x0 = _state_values(config.initial.x, n, desired)
    xdot0 = _state_values(config.initial.xdot, n, rate)
    _inside("initial.x", x0, low, high, robot.dof_names)
    t_min = 50.0 if a.t_min is None else a.t_min
    t_max = np.inf if a.t_max is None else a.t_max
    metadata = _metadata(config, robot_kind="planar", dof_names=robot.dof_names, dof_units=robot.dof_units,
                         cable_names=robot.cable_names, t_min=t_min, t_max=t_max, **law)
    names = robot.dof_names
    layout = controller.layout if isinstance(controller, CableController) else RequestLayout(n, robot.n_cables, n)
    return Scenario(
        robot=robot, plant=Plant(robot, ship), trajectory=trajectory, controller=controller,
        allocator=_allocator(config, redundancy, t_min, t_max), initial_state=np.concatenate([x0, xdot0]),
        t_min=t_min, t_max=t_max, duration=s.duration, control_rate=s.control_rate, substeps=s.substeps,
        integrator=s.integrator, workspace_min=low, workspace_max=high, box=slice(0, n), box_names=names,
        record=PlanarRecord(n), psi_index=names.index("psi_b") if "psi_b" in names else None, transient=s.transient,
        flush_every=s.log_flush_every, backend=config.allocation.backend, request_layout=layout, metadata=metadata,
        allow_infeasible=s.allow_infeasible)


def _planar_trajectory(config: ScenarioConfig, n: int, names: list[str],
                       box: tuple[FloatArray, FloatArray]) -> Trajectory:
    t = config.trajectory
    if isinstance(t, HelixConfig):
        raise ConfigError("trajectory.kind: a helix is a path of a spatial robot's platform; a planar robot takes "
                          "'sinusoid' or 'waypoints'")
    if isinstance(t, WaypointsConfig):
        check_length("trajectory.points", t.points[0], n, f"one per state {', '.join(names)}")
        path = CoordinateWaypoints(np.array(t.times), np.array(t.points))
        for k, point in enumerate(path.points):
            _inside(f"trajectory.points[{k}]", point, *box, names)
        return path
    phase = t.phase if isinstance(t.phase, list) else [float(t.phase)] * n
    sinusoid = SinusoidTrajectory.from_arrays(t.offset, t.amplitude, t.omega, phase)
    reach = np.abs(sinusoid.amplitude)
    for label, corner in (("offset - |amplitude|", sinusoid.offset - reach),
                          ("offset + |amplitude|", sinusoid.offset + reach)):
        _inside("trajectory.offset", corner, *box, names, f"the trajectory's {label}")
    return sinusoid


def _paper_controller(c: ControllerConfig, robot: PlanarRobot, ship: ShipMotion) -> CableController:
    if c.bound == "computed" or c.bound == "eq29":
        try:
            components = ship.components
        except ValueError as error:
            raise ConfigError(f"controller.bound = {c.bound!r} needs a sinusoidal ship motion "
                             f"({error}); use bound = \"printed\" with a recorded motion") from None
        ship_bounds = ShipMotionBounds.from_components(components)
        axes = (components["y"], components["z"], components["psi"])
        if c.bound == "eq29" and any(len(parts) > 1 for parts in axes):
            # Eq. 29 is written for one sinusoid per axis; keeping only the first would under-bound D.
            raise ConfigError("controller.bound = \"eq29\" is the paper's formula for one sinusoid per ship "
                             "axis; this ship motion has more (use bound = \"computed\")")
        ship_axes = [(parts[0][0], parts[0][1]) if parts else (0.0, 0.0) for parts in axes]
    else:
        ship_bounds, ship_axes = ShipMotionBounds(0.0, 0.0, 0.0, 0.0, 0.0), None
    return CableController(robot, ship_bounds, c, ship_axes=ship_axes, g=float(np.hypot(*robot.gravity)))


def _tracking_metadata(controller: TrackingController, n: int) -> dict[str, Any]:
    """The law's description in the log; ``tracking_bound`` per tracking name (sliding mode: |e| <= Phi / lambda
    once |s| <= Phi, the boundary layer's guarantee; a spatial orientation error angle within the norm of its
    three coordinates' bounds; computed torque has none)."""
    out: dict[str, Any] = {"mode": controller.law, "rho": 0.0, "controlled": list(range(n)), "tracking_bound": {}}
    if controller.boundary_layer is not None:
        out["boundary_layer"] = controller.boundary_layer.tolist()
        bound = controller.boundary_layer / controller.lambda_
        names = controller.model.coordinates
        if names == SPATIAL_COORDINATES:
            out["tracking_bound"] = {**dict(zip(SPATIAL_TRACKING_NAMES[:3], bound[:3].tolist())),
                                     "orientation": float(np.linalg.norm(bound[3:]))}
        else:
            out["tracking_bound"] = dict(zip(names, bound.tolist()))
    return out


def _spatial_scenario(config: ScenarioConfig, robot: SpatialRobot) -> Scenario:
    from taut.robots.base_motion import BaseMotion
    from taut.robots.spatial_dynamics import MassProperties, Payload, SpatialDynamics
    from taut.workspace.grid import default_bounds

    key = _robot_key(config)
    try:
        MassProperties.of(robot)
    except RobotModelError as error:
        raise ConfigError(f"{key}: {error} (a spatial robot in a dynamic simulation needs its inertia)") from None
    if isinstance(config.controller, ControllerConfig):
        raise ConfigError("controller.law: 'dual-stage' is the paper's controller of its planar two-stage robot; "
                          "a spatial robot takes 'computed-torque' or 'sliding-mode'")
    ship = config.ship
    if ship.y or ship.z or ship.psi or ship.csv is not None:
        raise ConfigError("ship: a spatial robot's base moves by the [base] table (x, y, z, roll, pitch, yaw)")
    _check_lengths(config, 6, list(SPATIAL_COORDINATES), 3, elsewhere=("trajectory.", "initial."))
    for key_name, value in (("initial.x", config.initial.x), ("initial.xdot", config.initial.xdot)):
        check_length(key_name, value, 6, "x, y, z (m) and a, b, c (rad)" if key_name == "initial.x"
                     else "v (m/s) and omega (rad/s), base frame")
    low, high = _box(config, default_bounds(robot))
    box_names = SPATIAL_POSE_NAMES[:3]
    trajectory = _spatial_trajectory(config, low, high)
    payload = None
    if config.payload is not None:
        p = config.payload
        payload = Payload(p.mass, None if p.point is None else np.array(p.point, float), p.pick, p.place)
    base = BaseMotion.sinusoids(**{axis: getattr(config.base, axis) for axis in type(config.base).model_fields})
    known = payload if config.payload is not None and config.payload.known else None
    model = SpatialModel(SpatialDynamics(robot), known)
    controller = TrackingController(model, config.controller)
    start = trajectory(0.0)
    if config.initial.x is None:
        position, quaternion = start.position, Rotation.from_matrix(start.rotation, assume_valid=True).as_quat()
    else:
        position = np.array(config.initial.x[:3], float)
        quaternion = Rotation.from_euler("XYZ", config.initial.x[3:]).as_quat()
    _inside("initial.x", position, low, high, box_names)
    twist = _state_values(config.initial.xdot, 6, start.twist)
    a, s = config.allocation, config.simulation
    t_min = robot.t_min if a.t_min is None else np.full(robot.n_cables, a.t_min)
    t_max = robot.t_max if a.t_max is None else np.full(robot.n_cables, a.t_max)
    metadata = _metadata(
        config, robot_kind="spatial", dof_names=SPATIAL_POSE_NAMES, dof_units=SPATIAL_POSE_UNITS,
        tracking_names=SPATIAL_TRACKING_NAMES, tracking_units=SPATIAL_TRACKING_UNITS,
        cable_names=list(robot.cable_names), t_min=t_min.tolist(), t_max=t_max.tolist(),
        frame_anchors=robot.frame_anchors.tolist(), platform_anchors=robot.platform_anchors.tolist(),
        payload=None if config.payload is None else config.payload.model_dump(mode="json"),
        **_tracking_metadata(controller, 6))
    initial_state = np.concatenate([position, quaternion, twist])
    sensor = None if config.sensing is None else LengthSensor(robot, config.sensing, s.control_rate, initial_state,
                                                              model.schedule.at)
    return Scenario(
        robot=robot, plant=SpatialPlant(robot, base, payload), trajectory=trajectory, controller=controller,
        allocator=_allocator(config, robot.n_cables - 6, t_min, t_max),
        initial_state=initial_state, t_min=t_min, t_max=t_max,
        duration=s.duration, control_rate=s.control_rate, substeps=s.substeps, integrator=s.integrator,
        workspace_min=low, workspace_max=high, box=slice(0, 3), box_names=box_names, record=SpatialRecord(),
        psi_index=None, transient=s.transient, flush_every=s.log_flush_every, backend=config.allocation.backend,
        request_layout=RequestLayout(6, robot.n_cables, 6), metadata=metadata, allow_infeasible=s.allow_infeasible,
        sensor=sensor)


def _spatial_trajectory(config: ScenarioConfig, low: FloatArray, high: FloatArray) -> Trajectory:
    t = config.trajectory
    names = SPATIAL_POSE_NAMES[:3]
    if isinstance(t, TrajectoryConfig):
        raise ConfigError("trajectory.kind: a spatial robot takes 'waypoints' (poses [x, y, z, a, b, c]) or "
                          "'helix'; 'sinusoid' is the planar robots' per-state trajectory")
    if isinstance(t, WaypointsConfig):
        check_length("trajectory.points", t.points[0], 6, "a pose x, y, z (m), a, b, c (rad)")
        for k, point in enumerate(t.points):
            _inside(f"trajectory.points[{k}]", np.array(point[:3]), low, high, names)
        return PoseWaypoints.from_euler_xyz(t.times, t.points)
    helix = Helix(np.array(t.center, float), t.radius, t.rise, t.turns, t.start, t.duration,
                  Rotation.from_euler("XYZ", t.orientation).as_matrix(), t.phase)
    lowest, highest = helix.bounds()
    for label, corner in (("lowest", lowest), ("highest", highest)):
        _inside("trajectory.center", corner, low, high, names, f"the helix's {label} point along the axis")
    return helix
