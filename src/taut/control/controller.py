"""The outer loop: from the measured state to the allocation problem of one tick.

Two modes (paper sections 3.1 and 3.3):

``full``
    All states controlled; the wrench is eq. 21's ``u`` and the allocation
    problem is square (``W T = u``, r = 0): ``T = W^-1 u``.
``reduced``
    The states named in ``uncontrolled`` (psi_b in the paper) are dropped
    (eq. 30).  The allocator is asked for ``W_s T = u_s`` with ``W_s`` the rows
    of W of the controlled states, and the soft term
    ``rho (w_psi . T - b)^2`` with ``w_psi`` the dropped state's row of W and
    ``b = I_B psi_dd_b* + D_psi,b`` the moment that gives the PD target
    ``psi_dd_b* = -k_p psi_b - k_d psi_d_b`` of eq. 35.

What the controller knows of D: by default nothing (eq. 32 has no D; the
switching term covers it).  With ``gravity_compensation`` the nominal gravity
``D_0 = D(x, 0, ship at rest)`` is added to the wrench (``u_s + D_0,s``) and to
``b`` (``D_0,psi`` = 0: gravity acts at the centre of mass), and the
disturbance bound shrinks to what the ship's roll changes of gravity.
``D_psi,b = I_B psi_dd_A`` itself is unknown to the controller and is left
out of ``b``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from taut.allocation import AllocationProblem, QuadraticTerm
from taut.control.disturbance import (
    ShipMotionBounds,
    body_coordinates,
    body_table,
    computed_bound_into,
    eq29_bound,
    gravity_bound,
    printed_bound,
)
from taut.control.settings import ControllerConfig, per_state
from taut.control.sliding_mode import SlidingModeLaw, sliding_mode_force
from taut.errors import ConfigError, ProblemError, RobotModelError
from taut.jit import kernel, load
from taut.robots.gravity import G
from taut.robots.planar_kernels import BAD_X, OK, pose_structure_matrix
from taut.typing import FloatArray, IntArray

if TYPE_CHECKING:
    from taut.robots import PlanarRobot


@dataclass(frozen=True)
class AllocationRequest:
    """What the controller asks the allocator for at one tick, and why.

    Parameters
    ----------
    W : (m, n) array
        Structure matrix rows of the controlled states.
    w : (m,) array
        Requested generalised force (N, N m).
    term_a : (n,) array or None
        Row of the soft term (reduced mode), N m per N.
    term_b : float
        Target of ``term_a . T`` (N m); 0 without a term.
    rho : float
        Weight of the term (0 without a term).
    sliding : (m,) array
        Sliding variable s (eq. 15).
    gains : (m,) array
        Switching gains k (eq. 19).
    disturbance_bound : (n_dof,) array
        Dbar at this state.
    psi_target : float
        ``psi_dd*`` of eq. 35 (rad/s^2); NaN in full mode.
    """

    W: FloatArray
    w: FloatArray
    term_a: FloatArray | None
    term_b: float
    rho: float
    sliding: FloatArray
    gains: FloatArray
    disturbance_bound: FloatArray
    psi_target: float

    def problem(self, t_min: float | FloatArray, t_max: float | FloatArray) -> AllocationProblem:
        """The :class:`~taut.allocation.AllocationProblem` of this request.

        Parameters
        ----------
        t_min, t_max : float or ndarray
            Tension bounds, N (one for all cables or one per cable).

        Returns
        -------
        AllocationProblem

        Raises
        ------
        ProblemError
            From the problem's own checks (a ValueError); a rank-deficient W (a
            singular pose) raises its subclass RankDeficientError.
        """
        terms = () if self.term_a is None else (QuadraticTerm(self.term_a, self.term_b, self.rho),)
        return AllocationProblem(W=self.W, w=self.w, t_min=t_min, t_max=t_max, terms=terms)


@kernel("i i i")
def request_offsets(rows: int, cables: int, states: int) -> tuple[int, int, int, int, int, int, int, int, int, int,
                                                                    int]:
    """Where each part of a packed allocation request starts (:class:`RequestLayout`).

    Parameters
    ----------
    rows, cables, states : int
        ``m`` (rows of W), ``n`` (cables) and the robot's states.

    Returns
    -------
    tuple of int
        The offsets of W (m x n, row-major), w (m), term_a (n), term_b, rho, whether there is a term (1.0 or
        0.0), sliding (m), gains (m), disturbance_bound (states), psi_target, and the packed size.
    """
    W0 = 0
    w0 = W0 + rows * cables
    a0 = w0 + rows
    b0 = a0 + cables
    sliding0 = b0 + 3
    gains0 = sliding0 + rows
    bound0 = gains0 + rows
    target0 = bound0 + states
    return W0, w0, a0, b0, b0 + 1, b0 + 2, sliding0, gains0, bound0, target0, target0 + 1


@kernel("f2 f1 f1 f1 f1 w1")
def write_request(W: FloatArray, wrench: FloatArray, sliding: FloatArray, gains: FloatArray, bound: FloatArray,
                  out: FloatArray) -> bool:
    """A request without a soft term (``psi_target`` NaN) into the packed ``out``; whether W and w are finite.

    Parameters
    ----------
    W : (m, n) array
        Structure matrix rows.
    wrench, sliding, gains : (m,) arrays
        w (N, N m), s and k of the law (NaN where it has none).
    bound : array
        The disturbance bound (NaN where the law has none).
    out : array
        The packed request (:class:`RequestLayout`), overwritten.
    """
    m, n = W.shape
    W0, w0, a0, b0, rho0, has0, s0, k0, d0, p0, _ = request_offsets(m, n, bound.shape[0])
    finite = True
    for i in range(m):
        for j in range(n):
            out[W0 + i * n + j] = W[i, j]
            finite = finite and math.isfinite(W[i, j])
        out[w0 + i] = wrench[i]
        finite = finite and math.isfinite(wrench[i])
        out[s0 + i] = sliding[i]
        out[k0 + i] = gains[i]
    for j in range(n):
        out[a0 + j] = 0.0
    out[b0], out[rho0], out[has0], out[p0] = 0.0, 0.0, 0.0, math.nan
    for i in range(bound.shape[0]):
        out[d0 + i] = bound[i]
    return finite


class RequestLayout:
    """An :class:`AllocationRequest` packed into one float vector: what a compiled controller writes and the
    closed loop's tick row holds (:func:`request_offsets` gives the order).

    Parameters
    ----------
    rows, cables, states : int
        ``m`` (rows of W), ``n`` (cables) and the robot's states.
    """

    def __init__(self, rows: int, cables: int, states: int) -> None:
        self.rows, self.cables, self.states = rows, cables, states
        self.offsets = request_offsets(rows, cables, states)
        self.size = self.offsets[-1]

    def views(self, packed: FloatArray) -> dict[str, FloatArray]:
        """The parts of ``packed`` as views, by field name (``W`` (m, n), ``w``, ``term_a``, ``sliding``,
        ``gains``, ``disturbance_bound``; the scalars ``term_b``, ``rho``, ``has_term``, ``psi_target`` as
        one-element views).

        Parameters
        ----------
        packed : (size,) array
            A packed request.

        Returns
        -------
        dict of str to ndarray
        """
        m, n = self.rows, self.cables
        W0, w0, a0, b0, rho0, has0, s0, k0, d0, p0, end = self.offsets
        return {"W": packed[W0:w0].reshape(m, n), "w": packed[w0:a0], "term_a": packed[a0:b0],
                "term_b": packed[b0:rho0], "rho": packed[rho0:has0], "has_term": packed[has0:s0],
                "sliding": packed[s0:k0], "gains": packed[k0:d0], "disturbance_bound": packed[d0:p0],
                "psi_target": packed[p0:end]}

    def pack(self, request: AllocationRequest, packed: FloatArray) -> None:
        """Write ``request`` into ``packed``.

        Parameters
        ----------
        request : AllocationRequest
            Of this layout's shape.
        packed : (size,) array
            Overwritten.

        Raises
        ------
        ProblemError
            A part whose shape is not the layout's (naming it): numpy would broadcast a scalar or a
            length-1 part over the layout's instead of refusing it.
        """
        views = self.views(packed)
        has_term = request.term_a is not None
        for name, part in (("W", request.W), ("w", request.w), ("term_a", request.term_a if has_term else None),
                           ("sliding", request.sliding), ("gains", request.gains),
                           ("disturbance_bound", request.disturbance_bound)):
            if part is not None and np.shape(part) != views[name].shape:
                raise ProblemError(f"request {name}: shape {np.shape(part)}, the layout's is {views[name].shape}")
        views["W"][...] = request.W
        views["w"][...] = request.w
        views["term_a"][...] = request.term_a if has_term else 0.0
        views["term_b"][0] = request.term_b
        views["rho"][0] = request.rho
        views["has_term"][0] = 1.0 if has_term else 0.0
        views["sliding"][...] = request.sliding
        views["gains"][...] = request.gains
        views["disturbance_bound"][...] = request.disturbance_bound
        views["psi_target"][0] = request.psi_target

    def unpack(self, packed: FloatArray) -> AllocationRequest:
        """The request ``packed`` holds (its arrays copies).

        Parameters
        ----------
        packed : (size,) array
            A packed request.

        Returns
        -------
        AllocationRequest
        """
        views = self.views(packed)
        return AllocationRequest(
            W=views["W"].copy(), w=views["w"].copy(),
            term_a=views["term_a"].copy() if views["has_term"][0] else None, term_b=float(views["term_b"][0]),
            rho=float(views["rho"][0]), sliding=views["sliding"].copy(), gains=views["gains"].copy(),
            disturbance_bound=views["disturbance_bound"].copy(), psi_target=float(views["psi_target"][0]))


#: Entries of :func:`dual_stage_request`'s ``scalars``.
TRANSLATION, ANGULAR_ACCELERATION, ANGULAR_VELOCITY, UNCONTROLLED, PSI_KP, PSI_KD, PSI_INERTIA, RHO, \
    GRAVITY_COMPENSATION, COMPUTE_BOUND, CABLES = range(11)

#: Status of a compiled controller whose request is not finite (the planar kernels' codes otherwise).
REQUEST_NOT_FINITE = -1


@kernel("f1 f1 f1 i2 f1 f1 i1 f2 f2 f2 i2 f2 f1 w1")
def dual_stage_request(state: FloatArray, reference: FloatArray, scalars: FloatArray, bodies: IntArray,
                       masses: FloatArray, gravity_bound: FloatArray, controlled: IntArray, abs_inverse: FloatArray,
                       mass: FloatArray, settings: FloatArray, ends: IntArray, end_geometry: FloatArray,
                       nominal_gravity: FloatArray, out: FloatArray) -> int:
    """The allocation request of one tick (eqs. 19-21, 32 and 35) into the packed ``out`` (:class:`RequestLayout`).

    Parameters
    ----------
    state : (2 n,) array
        ``[x, xdot]``: m, rad, m/s, rad/s, frame A.
    reference : (3 n,) array
        ``[x_d, xdot_d, xddot_d]``.
    scalars : array
        The entries named :data:`TRANSLATION` ... :data:`CABLES`: the computed bound's ship figures
        (m/s^2, rad/s^2, rad/s), the dropped state's index (-1 in full mode), ``psi_kp`` (1/s^2),
        ``psi_kd`` (1/s), its inertia (kg m^2), ``rho``, gravity compensation (1 or 0), whether to compute
        the bound (1; 0: ``out`` holds it already) and the number of cables.
    bodies, masses, gravity_bound : arrays
        The computed bound's tables (:func:`~taut.control.disturbance.computed_bound_into`).
    controlled, abs_inverse, mass, settings : arrays
        The sliding-mode law's (:func:`~taut.control.sliding_mode.sliding_mode_force`).
    ends, end_geometry : arrays
        The robot's routing tables (:mod:`taut.robots.planar_kernels`).
    nominal_gravity : (n,) array
        ``D_0``, N and N m.
    out : array
        The packed request, overwritten (its disturbance bound read when not computed).

    Returns
    -------
    int
        :data:`~taut.robots.planar_kernels.OK`, :data:`~taut.robots.planar_kernels.BAD_X` for a pose that
        is not finite, the structure matrix's code, or :data:`REQUEST_NOT_FINITE`.
    """
    n = masses.shape[0]
    m = controlled.shape[0]
    c = int(scalars[CABLES])
    x, xdot = state[:n], state[n:2 * n]
    for i in range(n):
        if not math.isfinite(x[i]):
            return BAD_X
    W0, w0, a0, b0, rho0, has0, s0, k0, d0, p0, _ = request_offsets(m, c, n)
    bound = out[d0:p0]
    if scalars[COMPUTE_BOUND] != 0.0:
        computed_bound_into(x, xdot, bodies, masses, scalars[TRANSLATION], scalars[ANGULAR_ACCELERATION],
                            scalars[ANGULAR_VELOCITY], gravity_bound, bound)
    law = np.empty((3, m))
    sliding_mode_force(x, xdot, reference[:n], reference[n:2 * n], reference[2 * n:3 * n], bound, controlled,
                       abs_inverse, mass, settings, law)
    W = np.empty((n, c))
    code = pose_structure_matrix(x, ends, end_geometry, W)
    if code != OK:
        return code
    compensated = scalars[GRAVITY_COMPENSATION] != 0.0
    finite = True
    for i in range(m):
        row = controlled[i]
        # eq. 32's u_s, plus D_0,s with gravity compensation (+ 0.0 without, as the law's u + 0.0)
        out[w0 + i] = law[0, i] + (nominal_gravity[row] if compensated else 0.0)
        out[s0 + i] = law[1, i]
        out[k0 + i] = law[2, i]
        finite = finite and math.isfinite(out[w0 + i])
        for j in range(c):
            out[W0 + i * c + j] = W[row, j]
            finite = finite and math.isfinite(W[row, j])
    j = int(scalars[UNCONTROLLED])
    if j >= 0:
        for cable in range(c):
            out[a0 + cable] = W[j, cable]
        target = -scalars[PSI_KP] * x[j] - scalars[PSI_KD] * xdot[j]       # eq. 35's psi_dd*
        b = scalars[PSI_INERTIA] * target
        if compensated:
            b += nominal_gravity[j]
        out[b0], out[rho0], out[has0], out[p0] = b, scalars[RHO], 1.0, target
    else:
        for cable in range(c):
            out[a0 + cable] = 0.0
        out[b0], out[rho0], out[has0], out[p0] = 0.0, 0.0, 0.0, math.nan
    return OK if finite else REQUEST_NOT_FINITE


class CableController:
    """Sliding-mode outer loop of the paper for a robot of ``taut.robots``.

    Parameters
    ----------
    robot
        Object with ``dof_names``, ``mass_matrix()``, ``structure_matrix(x)``
        and ``bias(x, xdot, ship_state)``.
    ship_bounds : ShipMotionBounds
        Bounds of the frame-A motion (used by the computed bound).
    settings : ControllerConfig
        Validated settings; per-state values are expanded to the robot's states.
    ship_axes : three (amplitude, omega) pairs, optional
        Sinusoidal ship motion per axis; needed by ``bound = "eq29"``.
    g : float
        Gravitational acceleration for ``bound = "eq29"``, m/s^2.
    """

    def __init__(self, robot: PlanarRobot, ship_bounds: ShipMotionBounds, settings: ControllerConfig,
                 ship_axes: Sequence[tuple[float, float]] | None = None, g: float = G) -> None:
        from taut.robots.ship import ShipState

        self.robot = robot
        self.settings = settings
        self.ship_bounds = ship_bounds
        names = list(robot.dof_names)
        n = len(names)
        unknown = [name for name in settings.uncontrolled if name not in names]
        if settings.mode == "reduced":
            if unknown:
                raise ConfigError(f"controller.uncontrolled: state(s) {unknown} not among the robot's states {names}")
            if len(settings.uncontrolled) != 1:
                raise ConfigError(f"controller.uncontrolled: the reduced controller drops exactly one state (one soft "
                                 f"term), got {list(settings.uncontrolled)}")
            self.uncontrolled: int | None = names.index(settings.uncontrolled[0])
            controlled = [i for i in range(n) if i != self.uncontrolled]
        elif settings.mode == "full":
            self.uncontrolled = None
            controlled = list(range(n))
        else:
            raise ConfigError(f"controller.mode must be 'full' or 'reduced', got {settings.mode!r}")
        if settings.bound in ("printed", "eq29") and n != 6:
            raise ConfigError(f"controller.bound: {settings.bound!r} is the paper's 6-DOF formula, use 'computed'")
        if settings.bound == "eq29" and ship_axes is None:
            raise ConfigError("controller.bound: 'eq29' needs a sinusoidal ship motion (amplitude, omega per axis)")
        self.controlled = np.array(controlled)
        self.mass_matrix = np.asarray(robot.mass_matrix(), dtype=float)
        self.masses = np.diag(self.mass_matrix).copy()
        self.lambda_ = per_state(settings.lambda_, n, "controller.lambda")
        self.eta = per_state(settings.eta, n, "controller.eta")
        self.boundary_layer = per_state(settings.boundary_layer, n, "controller.boundary_layer")
        self.law = SlidingModeLaw(self.mass_matrix, self.controlled, self.lambda_, self.eta, self.boundary_layer)
        self.bodies = body_coordinates(names)
        # The computed bound's constant inputs, in the kernel's form.
        self._body_table = body_table(self.bodies)
        self._translation_bound = math.hypot(ship_bounds.accel_y, ship_bounds.accel_z)
        zero = np.zeros(n)
        #: Gravity part of D with the ship at rest (N, N m); D has no other part then.
        self.nominal_gravity = np.asarray(robot.bias(zero, zero, ShipState.still()), dtype=float)
        self._gravity_bound = gravity_bound(self.nominal_gravity, self.bodies, ship_bounds.angle,
                                            settings.gravity_compensation)
        self.ship_axes = ship_axes
        self.g = g
        self.layout = RequestLayout(len(controlled), robot.n_cables, n)
        j = -1 if self.uncontrolled is None else self.uncontrolled
        scalars = np.zeros(CABLES + 1)
        scalars[TRANSLATION] = self._translation_bound
        scalars[ANGULAR_ACCELERATION] = ship_bounds.angular_acceleration
        scalars[ANGULAR_VELOCITY] = ship_bounds.angular_velocity
        scalars[UNCONTROLLED] = j
        scalars[PSI_KP], scalars[PSI_KD] = settings.psi_kp, settings.psi_kd
        scalars[PSI_INERTIA] = self.mass_matrix[j, j] if j >= 0 else 0.0
        scalars[RHO] = settings.rho
        scalars[GRAVITY_COMPENSATION] = 1.0 if settings.gravity_compensation else 0.0
        scalars[COMPUTE_BOUND] = 1.0 if settings.bound == "computed" else 0.0
        scalars[CABLES] = robot.n_cables
        law = self.law
        # The request kernel's arguments after the state and the reference, in its order.
        self._tables = (scalars, self._body_table, self.masses, self._gravity_bound, law.controlled,
                        law._abs_inverse_s, law._mass_s, law._settings, robot.routing.ends,
                        robot.routing.end_geometry, self.nominal_gravity)
        load(dual_stage_request)  # the law of request_into loaded now, not at the first tick of a run

    def disturbance_bound(self, x: FloatArray, xdot: FloatArray) -> FloatArray:
        """Dbar(x, xdot) of the configured kind (N, N m).

        Parameters
        ----------
        x : ndarray
            The pose ``(n_dof,)``: m, rad, frame A.
        xdot : ndarray
            Its rates ``(n_dof,)``: m/s, rad/s.

        Returns
        -------
        ndarray
            ``(n_dof,)``.
        """
        kind = self.settings.bound
        if kind == "computed":
            out = np.empty(self.masses.size)
            ship = self.ship_bounds
            computed_bound_into(x, xdot, self._body_table, self.masses, self._translation_bound,
                                ship.angular_acceleration, ship.angular_velocity, self._gravity_bound, out)
            return out
        if kind == "printed":
            return printed_bound(x, self.masses)
        assert self.ship_axes is not None  # checked at construction for bound = "eq29"
        return eq29_bound(x, self.masses, self.ship_axes, self.g)

    def request_for_state(self, state: FloatArray,
                          reference: tuple[FloatArray, FloatArray, FloatArray]) -> AllocationRequest:
        """:meth:`request` for the plant state ``[x, xdot]`` and the reference ``(x_d, xdot_d, xddot_d)``
        (the call the closed loop makes on every controller).

        Parameters
        ----------
        state : ndarray
            ``[x, xdot]`` (2 n_dof,).
        reference : tuple of ndarray
            ``(x_d, xdot_d, xddot_d)``.

        Returns
        -------
        AllocationRequest
        """
        n = self.masses.size
        return self.request(state[:n], state[n:], *reference)

    def request(self, x: FloatArray, xdot: FloatArray, x_d: FloatArray, xdot_d: FloatArray,
                xddot_d: FloatArray) -> AllocationRequest:
        """The allocation request of one tick (eqs. 21, 32 and 35).

        Parameters
        ----------
        x : ndarray
            The pose ``(n_dof,)``: m, rad, frame A.
        xdot : ndarray
            Its rates ``(n_dof,)``: m/s, rad/s.
        x_d, xdot_d, xddot_d : ndarray
            The desired pose and its first two time derivatives ``(n_dof,)`` each.

        Returns
        -------
        AllocationRequest
        """
        n = self.masses.size
        state = np.concatenate([np.asarray(x, dtype=float), np.asarray(xdot, dtype=float)])
        reference = np.concatenate([np.asarray(v, dtype=float) for v in (x_d, xdot_d, xddot_d)])
        if state.shape != (2 * n,) or reference.shape != (3 * n,):
            raise RobotModelError(f"x, xdot, x_d, xdot_d and xddot_d must have {n} values each")
        packed = np.empty(self.layout.size)
        self.request_into(0.0, state, reference, packed)
        return self.layout.unpack(packed)

    def compiled_law(self) -> tuple[Callable[..., int], tuple[Any, ...]] | None:
        """The compiled call :meth:`request_into` makes and its arguments between the reference and the packed
        request, when that call is all of it (the computed disturbance bound); None otherwise.

        Returns
        -------
        (kernel, tuple) or None
            :func:`dual_stage_request` and its tables: ``kernel(state, reference, *tables, packed)`` is
            :meth:`request_into`'s code for a finite pose (a positive code is a pose it refuses).
        """
        return (dual_stage_request, self._tables) if self.settings.bound == "computed" else None

    def request_into(self, t: float, state: FloatArray, reference: FloatArray, packed: FloatArray) -> int:
        """:meth:`request` of the plant state ``[x, xdot]`` and the packed reference ``[x_d, xdot_d, xddot_d]``
        into the packed request ``packed`` (:attr:`layout`): one compiled call (the computed bound inside it).

        Parameters
        ----------
        t : float
            The tick's time, s (the law does not depend on it).
        state : (2 n_dof,) float array
            ``[x, xdot]``.
        reference : (3 n_dof,) float array
            ``[x_d, xdot_d, xddot_d]``.
        packed : float array
            Overwritten.

        Returns
        -------
        int
            0, or :data:`REQUEST_NOT_FINITE` when W or the wrench is not finite.

        Raises
        ------
        RobotModelError
            A non-finite state, or a pose that puts a segment at zero length (naming the cable).
        """
        n = self.masses.size
        if self.settings.bound != "computed":
            self.layout.views(packed)["disturbance_bound"][...] = self.disturbance_bound(state[:n], state[n:])
        code = dual_stage_request(state, reference, *self._tables, packed)
        if code > OK:
            self.robot.routing.raise_for(code, state[:n])
        return 0 if code == OK else code
