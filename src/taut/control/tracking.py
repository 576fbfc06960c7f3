"""Tracking laws for any cable robot, planar or spatial: computed torque and sliding mode.

Both laws work on one tracking error ``e`` with rate ``e'`` and a feed-forward
acceleration, supplied by a model of the robot (:class:`PlanarModel`,
:class:`SpatialModel`), and ask the allocator for the wrench of the robot's
inverse dynamics at the commanded acceleration (``W T = M xi'* + b``):

computed torque
    ``xi'* = xi'_ff - K_d e' - K_p e``: with a perfect model the error obeys
    ``e'' + K_d e' + K_p e = 0`` (in the linear coordinates; see below for the
    orientation);
sliding mode
    ``s = e' + Lambda e``, ``xi'* = xi'_ff - Lambda e' - k sat(s / Phi)`` with
    ``k = |M^-1| Dbar + eta`` (the paper's eqs. 15-21 with the model's wrench
    added): ``|s| <= Phi`` is reached and kept against any model error whose
    wrench stays within ``Dbar``.

Errors.  A planar robot's coordinates form a vector space: ``e = x - x_d``,
``e' = xdot - xdot_d``, feed-forward ``xddot_d``.  A spatial platform's
position error is ``p - p_d`` (base frame) and its orientation error the
rotation ``E = R R_d^T`` (base frame), through the SO(3) log map
``phi = log(E)`` (scipy's rotation vector, ``|phi|`` the error angle).  ``E``
turns with ``omega_e = omega - E omega_d``, so the error rate is
``(v - v_d, omega_e)`` and the feed-forward is ``(a_d, d/dt (E omega_d))`` =
``(a_d, E alpha_d + omega_e x E omega_d)``: then ``omega_e' = alpha - that``
exactly, and the laws act on ``(phi, omega_e)``.  Since
``phi' = J_l(phi)^-1 omega_e`` with the left Jacobian of SO(3), ``J_l -> 1`` as
``phi -> 0``, the closed loop is the linear one near the reference and
stays stable for every error angle below pi (the log map is defined there).

The wrench goes to the allocator unchanged; nothing here knows which back-end
solves it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from taut.control.controller import REQUEST_NOT_FINITE, AllocationRequest, RequestLayout, write_request
from taut.control.settings import ComputedTorqueConfig, SlidingModeConfig, per_state
from taut.control.sliding_mode import sliding_mode_into, switching_gains_into
from taut.control.trajectory import PACKED_MOTION, motion_at, pack_motion
from taut.errors import RobotModelError
from taut.jit import kernel, load
from taut.products import matrix_product, matrix_vector
from taut.robots.newton_euler_kernels import cross, inverse_dynamics, spatial_inertia
from taut.robots.planar_kernels import BAD_X, BAD_XDOT, OK, pose_bias
from taut.robots.planar_kernels import pose_structure_matrix as planar_structure_matrix
from taut.robots.pose import RigidMotion
from taut.robots.rotation_kernels import matrix_quaternion, quaternion_rotation_vector, unit_quaternion_matrix
from taut.robots.spatial import SPATIAL_COORDINATES
from taut.robots.spatial_dynamics import PayloadSchedule
from taut.robots.spatial_kernels import pose_structure_matrix
from taut.typing import FloatArray, IntArray

if TYPE_CHECKING:
    from taut.robots import PlanarRobot
    from taut.robots.spatial_dynamics import Payload, SpatialDynamics




@dataclass(frozen=True)
class TrackingPoint:
    """The robot at one tick as a tracking law sees it.

    Parameters
    ----------
    error, error_rate, feedforward : (n,) arrays
        ``e`` (m, rad), ``e'`` (m/s, rad/s), the feed-forward acceleration (m/s^2, rad/s^2).
    structure_matrix : (n, c) array
        ``W`` at the measured pose.
    mass_matrix : callable
        ``() -> M`` (n, n) at the measured pose.
    wrench : callable
        ``acceleration -> M acceleration + b``: the model's inverse dynamics at the measured state.
    """

    error: FloatArray
    error_rate: FloatArray
    feedforward: FloatArray
    structure_matrix: FloatArray
    mass_matrix: Callable[[], FloatArray]
    wrench: Callable[[FloatArray], FloatArray]


#: Rows of a tracking law's settings table (one column per coordinate): computed torque's ``K_p`` (1/s^2) and
#: ``K_d`` (1/s); sliding mode's ``Lambda`` (1/s), ``eta`` (m/s^2, rad/s^2), ``Phi`` (m/s, rad/s) and ``Dbar``
#: (N, N m).
KP, KD = 0, 1
LAMBDA, ETA, BOUNDARY_LAYER, DISTURBANCE_BOUND = 0, 1, 2, 3

#: Status of a spatial tracking kernel for a zero quaternion; a short cable's is ``SHORT_CABLE + i``.
ZERO_QUATERNION, SHORT_CABLE = -2, 1


@kernel("f1 f1 f1 f2 f2 b w1 w1 w1")
def commanded_acceleration(error: FloatArray, error_rate: FloatArray, feedforward: FloatArray,
                           mass_matrix: FloatArray, settings: FloatArray, sliding_mode: bool, acceleration: FloatArray,
                           sliding: FloatArray, gains: FloatArray) -> None:
    """The commanded acceleration of the law (module docstring) into ``acceleration``, with ``s`` and ``k``.

    Parameters
    ----------
    error, error_rate, feedforward : (n,) arrays
        ``e``, ``e'`` and the feed-forward acceleration.
    mass_matrix : (n, n) array
        M at the measured pose (read by sliding mode only).
    settings : (4, n) array
        The law's settings (rows :data:`KP`, :data:`KD`, or :data:`LAMBDA` ... :data:`DISTURBANCE_BOUND`).
    sliding_mode : bool
        Sliding mode (else computed torque).
    acceleration, sliding, gains : (n,) arrays
        Overwritten (``s`` and ``k`` NaN for computed torque).
    """
    if sliding_mode:
        switching_gains_into(mass_matrix, settings[DISTURBANCE_BOUND], settings[ETA], gains)
        sliding_mode_into(error, error_rate, feedforward, settings[LAMBDA], gains, settings[BOUNDARY_LAYER],
                          acceleration, sliding)
        return
    for i in range(error.shape[0]):
        acceleration[i] = feedforward[i] - settings[KD, i] * error_rate[i] - settings[KP, i] * error[i]
        sliding[i] = gains[i] = math.nan


@kernel("f1 f1 w2 w1 w1 w1 w1")
def spatial_errors(state: FloatArray, reference: FloatArray, rotation: FloatArray, error: FloatArray,
                   error_rate: FloatArray, feedforward: FloatArray, carried: FloatArray) -> bool:
    """``R``, the errors and the feed-forward of a platform's state against its reference (module docstring).

    scipy's conversions as :mod:`taut.robots.rotation_kernels` writes them and
    the products by BLAS, as the same formulas with scipy and numpy's ``@``.

    Parameters
    ----------
    state : (13,) array
        ``[p, q, v, omega]``: m, unit quaternion base <- platform (scalar last), m/s, rad/s.
    reference : (24,) array
        The packed reference (:func:`taut.control.trajectory.pack_motion`).
    rotation : (3, 3) array
        Overwritten with ``R``.
    error, error_rate, feedforward : (6,) arrays
        Overwritten: ``(p - p_d, log(E))``, ``(v - v_d, omega_e)``, ``(a_d, E alpha_d + omega_e x E omega_d)``.
    carried : (3,) array
        Overwritten with ``E omega_d``.

    Returns
    -------
    bool
        False for a zero quaternion.
    """
    if not unit_quaternion_matrix(state[3:7], rotation):
        return False
    desired = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            desired[j, i] = reference[3 + 3 * i + j]          # R_d^T
    E = matrix_product(np.ascontiguousarray(rotation), desired)     # E = R R_d^T
    rate = matrix_vector(E, np.ascontiguousarray(reference[15:18]))
    quaternion, log = np.empty(4), np.empty(3)
    matrix_quaternion(E, quaternion)
    quaternion_rotation_vector(quaternion, log)
    omega_error = np.empty(3)
    for i in range(3):
        carried[i] = rate[i]
        omega_error[i] = state[10 + i] - rate[i]
    turned = matrix_vector(E, np.ascontiguousarray(reference[21:24])) + cross(omega_error, rate)
    for i in range(3):
        error[i] = state[i] - reference[i]
        error[3 + i] = log[i]
        error_rate[i] = state[7 + i] - reference[12 + i]
        error_rate[3 + i] = omega_error[i]
        feedforward[i] = reference[18 + i]
        feedforward[3 + i] = turned[i]
    return True


@kernel("f1 f1 f1 f2 f1 f2 b f2 f2 w1")
def spatial_tracking_request(state: FloatArray, reference: FloatArray, body: FloatArray, inertia: FloatArray,
                             gravity: FloatArray, settings: FloatArray, sliding_mode: bool, frame_anchors: FloatArray,
                             platform_columns: FloatArray, out: FloatArray) -> int:
    """The tracking law's request for a platform (:meth:`TrackingController.request_for_state` with a
    :class:`SpatialModel`) into the packed ``out``.

    Parameters
    ----------
    state, reference : arrays
        As :func:`spatial_errors`.
    body : (4,) array
        The model's mass (kg) and centre of mass (platform frame, m).
    inertia : (3, 3) array
        Its ``I_G``, platform axes.
    gravity : (3,) array
        ``g``, base frame (the model's base is fixed).
    settings, sliding_mode : array, bool
        As :func:`commanded_acceleration`.
    frame_anchors, platform_columns : arrays
        The robot's anchors (:func:`taut.robots.spatial_kernels.pose_cables`).
    out : array
        The packed request (:class:`~taut.control.controller.RequestLayout`), overwritten.

    Returns
    -------
    int
        0, :data:`ZERO_QUATERNION`, ``SHORT_CABLE + i`` for cable i too short, or
        :data:`~taut.control.controller.REQUEST_NOT_FINITE`.
    """
    rotation, error, error_rate, feedforward, carried = np.empty((3, 3)), np.empty(6), np.empty(6), np.empty(6), \
        np.empty(3)
    if not spatial_errors(state, reference, rotation, error, error_rate, feedforward, carried):
        return ZERO_QUATERNION
    mass_matrix = np.empty((6, 6))
    if sliding_mode:
        spatial_inertia(rotation, body[0], body[1:4], inertia, mass_matrix)
    acceleration, sliding, gains = np.empty(6), np.empty(6), np.empty(6)
    commanded_acceleration(error, error_rate, feedforward, mass_matrix, settings, sliding_mode, acceleration, sliding,
                           gains)
    W = np.empty((6, frame_anchors.shape[0]))
    short = pose_structure_matrix(state[0:3], rotation, frame_anchors, platform_columns, W)
    if short >= 0:
        return SHORT_CABLE + short
    wrench, zero = np.empty(6), np.zeros(3)
    inverse_dynamics(state[0:3], rotation, state[7:13], acceleration, body[0], body[1:4], inertia, gravity, zero, zero,
                     zero, wrench)
    bound = settings[DISTURBANCE_BOUND] if sliding_mode else np.full(6, math.nan)
    return 0 if write_request(W, wrench, sliding, gains, bound, out) else REQUEST_NOT_FINITE


@kernel("f1 f1 f2 f2 b i2 f2 f f i2 f2 i w1")
def planar_tracking_request(state: FloatArray, reference: FloatArray, mass_matrix: FloatArray, settings: FloatArray,
                            sliding_mode: bool, bodies: IntArray, body_mass: FloatArray, gravity_y: float,
                            gravity_z: float, ends: IntArray, end_geometry: FloatArray, cables: int,
                            out: FloatArray) -> int:
    """The tracking law's request for a planar robot (:meth:`TrackingController.request_for_state` with a
    :class:`PlanarModel`) into the packed ``out``.

    Parameters
    ----------
    state : (2 n,) array
        ``[x, xdot]``, frame A.
    reference : (3 n,) array
        ``[x_d, xdot_d, xddot_d]``.
    mass_matrix : (n, n) array
        M.
    settings, sliding_mode : array, bool
        As :func:`commanded_acceleration`.
    bodies, body_mass : arrays
        The robot's body tables (:mod:`taut.robots.planar_kernels`).
    gravity_y, gravity_z : float
        ``g_N``, m/s^2 (frame A at rest).
    ends, end_geometry : arrays
        The robot's routing tables.
    cables : int
        The robot's cables.
    out : array
        The packed request, overwritten.

    Returns
    -------
    int
        0, :data:`~taut.robots.planar_kernels.BAD_X` / ``BAD_XDOT`` for a state that is not finite, a short
        segment's code, or :data:`~taut.control.controller.REQUEST_NOT_FINITE`.
    """
    n = mass_matrix.shape[0]
    x, xdot = state[:n], state[n:2 * n]
    for i in range(n):
        if not math.isfinite(x[i]):
            return BAD_X
        if not math.isfinite(xdot[i]):
            return BAD_XDOT
    error, error_rate, feedforward = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        error[i] = x[i] - reference[i]
        error_rate[i] = xdot[i] - reference[n + i]
        feedforward[i] = reference[2 * n + i]
    acceleration, sliding, gains = np.empty(n), np.empty(n), np.empty(n)
    commanded_acceleration(error, error_rate, feedforward, mass_matrix, settings, sliding_mode, acceleration, sliding,
                           gains)
    W = np.empty((n, cables))
    code = planar_structure_matrix(x, ends, end_geometry, W)
    if code != OK:
        return code
    bias = np.empty(n)
    pose_bias(x, xdot, bodies, body_mass, 0.0, 0.0, 0.0, 0.0, 0.0, gravity_y, gravity_z, bias)
    # M a + D by BLAS, as numpy's M @ a + D
    wrench = matrix_vector(np.ascontiguousarray(mass_matrix), acceleration) + bias
    bound = settings[DISTURBANCE_BOUND] if sliding_mode else np.full(n, math.nan)
    return 0 if write_request(W, wrench, sliding, gains, bound, out) else REQUEST_NOT_FINITE


class PlanarModel:
    """A :class:`~taut.robots.PlanarRobot` for the tracking laws: state ``[x, xdot]``, reference
    ``(x_d, xdot_d, xddot_d)``, inverse dynamics ``M xdd + D(x, xdot)`` with frame A at rest (the
    ship's motion is not known to the controller).

    Parameters
    ----------
    robot : PlanarRobot
        The planar robot.
    """

    def __init__(self, robot: PlanarRobot) -> None:
        self.robot = robot
        self.n_dof = robot.n_dof
        self.n_cables = robot.n_cables
        self.coordinates = tuple(robot.dof_names)
        self._mass = robot.mass_matrix()

    def point(self, state: FloatArray, reference: tuple[FloatArray, FloatArray, FloatArray]) -> TrackingPoint:
        """The :class:`TrackingPoint` of ``state`` (2 n,) against ``reference``.

        Parameters
        ----------
        state : ndarray
            ``[x, xdot]`` (2 n_dof,): m, rad, m/s, rad/s in frame A.
        reference : tuple of ndarray
            ``(x_d, xdot_d, xddot_d)``, (n_dof,) each.

        Returns
        -------
        TrackingPoint
        """
        n = self.n_dof
        x, xdot = state[:n], state[n:]
        x_d, xdot_d, xddot_d = reference
        bias = self.robot.bias(x, xdot)
        return TrackingPoint(x - x_d, xdot - xdot_d, np.asarray(xddot_d, dtype=float), self.robot.structure_matrix(x),
                             lambda: self._mass, lambda acceleration: self._mass @ acceleration + bias)


class SpatialModel:
    """A spatial platform for the tracking laws: state ``[p, q, v, omega]``, reference a
    :class:`~taut.robots.pose.RigidMotion`, errors as in the module docstring, inverse dynamics
    of :class:`~taut.robots.spatial_dynamics.SpatialDynamics` on a fixed base.

    Parameters
    ----------
    dynamics : SpatialDynamics
        The model the controller has of the platform.
    payload : Payload, optional
        A payload the controller knows it carries (its model includes it while it is carried).
    """

    def __init__(self, dynamics: SpatialDynamics, payload: Payload | None = None) -> None:
        self.dynamics = dynamics
        #: The controller's model at each instant: with the payload while it is carried and known.
        self.schedule = PayloadSchedule(dynamics, payload)
        self.n_dof = 6
        self.n_cables = dynamics.robot.n_cables
        self.coordinates = SPATIAL_COORDINATES

    def point(self, state: FloatArray, reference: RigidMotion) -> TrackingPoint:
        """The :class:`TrackingPoint` of ``state`` (13,) against ``reference``.

        Parameters
        ----------
        state : ndarray
            ``[p, q, v, omega]`` (13,): m, unit quaternion base <- platform (scalar
            last), m/s, rad/s.
        reference : RigidMotion
            The desired motion of the platform's reference point (base frame).

        Returns
        -------
        TrackingPoint
        """
        packed = np.empty(PACKED_MOTION)
        pack_motion(reference, packed)
        rotation, error, error_rate, feedforward, carried = np.empty((3, 3)), np.empty(6), np.empty(6), np.empty(6), \
            np.empty(3)
        state = np.asarray(state, dtype=float)
        if not spatial_errors(state, packed, rotation, error, error_rate, feedforward, carried):
            raise RobotModelError("state: the quaternion is zero")
        position, twist = state[0:3], state[7:13]
        model = self.schedule.at(reference.time)
        return TrackingPoint(error, error_rate, feedforward, model.robot.structure_matrix_at(position, rotation),
                             lambda: model.mass_matrix(rotation),
                             lambda acceleration: model.wrench(position, rotation, twist, acceleration))


class TrackingController:
    """Computed torque or sliding mode (module docstring) on a :class:`PlanarModel` or :class:`SpatialModel`.

    Parameters
    ----------
    model : PlanarModel or SpatialModel
    settings : ComputedTorqueConfig or SlidingModeConfig
        Per-coordinate values are expanded to the model's ``n_dof`` coordinates.

    Raises
    ------
    ConfigError
        A per-coordinate setting with the wrong number of values, naming its key
        (``controller.kp: expected 6 values (one per coordinate x, y, z, rx, ry, rz), got 3``).
    """

    def __init__(self, model: PlanarModel | SpatialModel, settings: ComputedTorqueConfig | SlidingModeConfig) -> None:
        self.model = model
        self.settings = settings
        n, names = model.n_dof, model.coordinates

        def expand(key: str, value: float | list[float]) -> FloatArray:
            return per_state(value, n, f"controller.{key}", names)

        #: The law's settings, one column per coordinate (rows :data:`KP`, :data:`KD`, or :data:`LAMBDA` ...
        #: :data:`DISTURBANCE_BOUND`).
        self.settings_table = np.zeros((4, n))
        if isinstance(settings, ComputedTorqueConfig):
            self.kp, self.kd = expand("kp", settings.kp), expand("kd", settings.kd)
            self.boundary_layer: FloatArray | None = None
            self.settings_table[KP], self.settings_table[KD] = self.kp, self.kd
        else:
            self.lambda_, self.eta = expand("lambda", settings.lambda_), expand("eta", settings.eta)
            self.boundary_layer = expand("boundary_layer", settings.boundary_layer)
            self.disturbance_bound = expand("disturbance_bound", settings.disturbance_bound)
            self.settings_table[:] = self.lambda_, self.eta, self.boundary_layer, self.disturbance_bound
        self._sliding_mode = self.boundary_layer is not None
        #: The packed form of this controller's requests (rows of W: the model's coordinates).
        self.layout = RequestLayout(n, model.n_cables, n)
        # the compiled law of request_into loaded now, not at the first tick of a run
        if type(model) is SpatialModel and model.dynamics.robot.pulleys is None:
            load(spatial_tracking_request)
        elif type(model) is PlanarModel:
            load(planar_tracking_request)

    @property
    def law(self) -> str:
        """The law's name: ``"computed-torque"`` or ``"sliding-mode"``."""
        return self.settings.law

    def request_for_state(self, state: FloatArray, reference: tuple[FloatArray, FloatArray, FloatArray]
                          | RigidMotion) -> AllocationRequest:
        """The allocation request of one tick.

        The wrench ``W T`` must produce (r = n - n_dof redundancy left to the
        allocator), the sliding variable and gains (NaN for computed torque).

        Parameters
        ----------
        state : ndarray
            The plant's state (planar ``[x, xdot]``, spatial ``[p, q, v, omega]``).
        reference : tuple of ndarray or RigidMotion
            The trajectory's value at this tick, as :meth:`PlanarModel.point` or
            :meth:`SpatialModel.point` takes it.

        Returns
        -------
        AllocationRequest
        """
        point = self.model.point(state, reference)  # type: ignore[arg-type]
        n = point.error.shape[0]
        mass_matrix = point.mass_matrix() if self._sliding_mode else np.zeros((n, n))
        acceleration, sliding, gains = np.empty(n), np.empty(n), np.empty(n)
        commanded_acceleration(point.error, point.error_rate, point.feedforward, np.asarray(mass_matrix, dtype=float),
                               self.settings_table, self._sliding_mode, acceleration, sliding, gains)
        bound = self.settings_table[DISTURBANCE_BOUND].copy() if self._sliding_mode else np.full(n, np.nan)
        return AllocationRequest(W=point.structure_matrix, w=point.wrench(acceleration), term_a=None, term_b=0.0,
                                 rho=0.0, sliding=sliding, gains=gains, disturbance_bound=bound,
                                 psi_target=float("nan"))

    def request_into(self, t: float, state: FloatArray, reference: FloatArray, packed: FloatArray) -> int:
        """:meth:`request_for_state` at time ``t`` of the plant state and the packed reference
        (:mod:`taut.sim.records`) into the packed request ``packed`` (:attr:`layout`): one compiled call
        for the built-in models, :meth:`request_for_state` packed for any other.

        Parameters
        ----------
        t : float
            The tick's time, s (a spatial model carries its payload from it on).
        state : float array
            The plant's state.
        reference : float array
            The packed reference.
        packed : float array
            Overwritten.

        Returns
        -------
        int
            0, or :data:`~taut.control.controller.REQUEST_NOT_FINITE` when W or the wrench is not finite.

        Raises
        ------
        RobotModelError
            A state the model refuses (not finite, a zero quaternion, a segment or a cable at zero length).
        """
        model = self.model
        code: int | None
        if type(model) is SpatialModel and model.dynamics.robot.pulleys is None:
            # the compiled law knows straight cables only: a robot with pulleys is its own point(), below
            dynamics = model.schedule.at(t)
            spatial = dynamics.robot
            code = spatial_tracking_request(state, reference, dynamics.body_table, dynamics.body.inertia,
                                            spatial.gravity, self.settings_table, self._sliding_mode,
                                            spatial.frame_anchors, spatial._platform_columns, packed)
        elif type(model) is PlanarModel:
            planar = model.robot
            code = planar_tracking_request(state, reference, model._mass, self.settings_table, self._sliding_mode,
                                           planar._body_index, planar._body_mass, planar.gravity[0], planar.gravity[1],
                                           planar.routing.ends, planar.routing.end_geometry, planar.n_cables, packed)
        else:
            code = None                             # not a built-in model: its own point(), below
        if code == 0 or code == REQUEST_NOT_FINITE:
            return code
        # a built-in model's error (a state it refuses), or another model: the law in Python says which
        unpacked = self._reference(t, reference)
        request = self.request_for_state(state, unpacked)
        self.layout.pack(request, packed)
        return 0 if np.isfinite(request.w).all() and np.isfinite(request.W).all() else REQUEST_NOT_FINITE

    def _reference(self, t: float, packed: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray] | RigidMotion:
        """The trajectory's value a packed reference holds (for a model's own ``point``)."""
        if isinstance(self.model, SpatialModel):
            return motion_at(packed, t)
        n = self.model.n_dof
        return packed[:n].copy(), packed[n:2 * n].copy(), packed[2 * n:3 * n].copy()
