"""Plant integrators: fixed-step RK4 for the control loop, ``solve_ivp`` as reference.

The control loop holds the tensions constant over each control period
(zero-order hold) and advances the plant by one period, optionally in finer
RK4 sub-steps; :func:`advance_rk4` is that one tick, so a caller can log as it
goes.  :func:`integrate_rk4` strings ticks together; :func:`integrate_reference`
runs scipy's DOP853 with tight tolerances on the same held-input problem.

A spatial platform's attitude lives on SO(3), where an update ``R + h K``
leaves the group.  :func:`rigid_body_rk4_step` is the fourth-order
commutator-free Lie group method of Celledoni, Marthinsen and Owren
(*Commutator-free Lie group methods*, Future Gener. Comput. Syst. 19, 2003):
classical RK4's stages, with every attitude update an exponential
``exp(h sum a_ij [omega_j]x) R`` (scipy's ``Rotation.from_rotvec``) and the
final one a product of two, so ``R`` stays a rotation to round-off.  On the
position and the twist it is classical RK4 (the exponential of a translation is
an addition).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from taut.errors import ConfigError, DivergenceError
from taut.robots.spatial_dynamics import POSITION, QUATERNION, STATE_SIZE, TWIST
from taut.typing import FloatArray

#: ``f(t, y) -> dy/dt``.
Derivative = Callable[[float, FloatArray], FloatArray]
#: ``f(t, y, u) -> dy/dt`` with a held input ``u``.
ControlledDerivative = Callable[[float, FloatArray, FloatArray], FloatArray]
#: ``u = control(t, y)``, evaluated once per control period.
Control = Callable[[float, FloatArray], FloatArray]
#: ``f(t, p, R, xi) -> xi'``: the twist rate (6,) of a rigid body at position p (3,), rotation matrix R (3, 3),
#: twist xi (6,).
RigidBodyAcceleration = Callable[[float, FloatArray, FloatArray, FloatArray], FloatArray]


def _check_step(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ConfigError(f"{name} must be a finite number > 0 s, got {value}")
    return value


def rk4_step(fun: Derivative, t: float, y: ArrayLike, h: float) -> FloatArray:
    """One classical fourth-order Runge-Kutta step of size ``h`` (s) from ``(t, y)``.

    Parameters
    ----------
    fun : callable
        ``fun(t, y)``.
    t : float
        Time, s.
    y : array_like
        The state.
    h : float
        Step, s.

    Returns
    -------
    ndarray
    """
    y = np.asarray(y, dtype=float)
    k1 = np.asarray(fun(t, y), dtype=float)
    k2 = np.asarray(fun(t + h / 2, y + h / 2 * k1), dtype=float)
    k3 = np.asarray(fun(t + h / 2, y + h / 2 * k2), dtype=float)
    k4 = np.asarray(fun(t + h, y + h * k3), dtype=float)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def advance_rk4(
    fun: ControlledDerivative, t: float, y: ArrayLike, u: ArrayLike, period: float, substeps: int = 1
) -> FloatArray:
    """Advance one control period with the input ``u`` held, in ``substeps`` RK4 steps.

    Parameters
    ----------
    fun : callable
        ``fun(t, y, u)``: the time derivative.
    t : float
        Start time, s.
    y : array_like
        The state.
    u : array_like
        The input, held over the period.
    period : float
        The control period, s.
    substeps : int
        Steps per period.

    Returns
    -------
    ndarray
        The state after ``period``.

    Raises
    ------
    FloatingPointError
        If the state stops being finite (the caller keeps what it logged).
    """
    period = _check_step("period", period)
    if not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ConfigError(f"substeps must be an integer >= 1, got {substeps!r}")
    u = np.asarray(u, dtype=float)
    h = period / substeps
    state = np.asarray(y, dtype=float)
    for k in range(substeps):
        state = rk4_step(lambda tau, s: fun(tau, s, u), t + k * h, state, h)
    if not np.all(np.isfinite(state)):
        raise FloatingPointError(f"state became non-finite between t = {t} s and t = {t + period} s")
    return state


def _exp(rotation_vector: FloatArray) -> FloatArray:
    """``exp([v]x)`` as a matrix (stacked for (K, 3) input): scipy's exponential map."""
    return Rotation.from_rotvec(rotation_vector).as_matrix()


def rigid_body_rk4_step(acceleration: RigidBodyAcceleration, t: float, position: FloatArray, rotation: FloatArray,
                        twist: FloatArray, h: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One fourth-order commutator-free Lie group step (module docstring) of ``p' = v``,
    ``R' = [omega]x R``, ``xi' = acceleration(t, p, R, xi)`` with ``xi = (v, omega)`` (base frame).

    Stages ``Y_i = (p_i, R_i, xi_i)`` with ``K_i = (v_i, omega_i, xi'_i)``::

        Y_2 = (p + h/2 v_1,  exp(h/2 omega_1) R,               xi + h/2 xi'_1)
        Y_3 = (p + h/2 v_2,  exp(h/2 omega_2) R,               xi + h/2 xi'_2)
        Y_4 = (p + h v_3,    exp(h omega_3 - h/2 omega_1) R_2, xi + h xi'_3)
        R_new = exp(h/12 (-omega_1 + 2 omega_2 + 2 omega_3 + 3 omega_4))
                exp(h/12 (3 omega_1 + 2 omega_2 + 2 omega_3 - omega_4)) R

    and classical RK4's weights for ``p`` and ``xi``.  ``rotation`` is a (3, 3) matrix; the
    exponentials are scipy's, their products matrix products (each a rotation to round-off).

    Parameters
    ----------
    acceleration : callable
        ``acceleration(t, p, R, xi)``: ``(a, alpha)`` (6,).
    t : float
        Time, s.
    position : ndarray
        (3,) ``p``, m.
    rotation : ndarray
        (3, 3) ``R``, base <- platform.
    twist : ndarray
        (6,) ``xi = (v, omega)``, m/s and rad/s.
    h : float
        Step, s.

    Returns
    -------
    (position, rotation, twist) after the step.
    """
    a1 = acceleration(t, position, rotation, twist)
    xi2 = twist + h / 2 * a1
    p2 = position + h / 2 * twist[:3]
    r2 = _exp(h / 2 * twist[3:]) @ rotation
    a2 = acceleration(t + h / 2, p2, r2, xi2)
    xi3 = twist + h / 2 * a2
    p3 = position + h / 2 * xi2[:3]
    r3 = _exp(h / 2 * xi2[3:]) @ rotation
    a3 = acceleration(t + h / 2, p3, r3, xi3)
    xi4 = twist + h * a3
    p4 = position + h * xi3[:3]
    r4 = _exp(h * xi3[3:] - h / 2 * twist[3:]) @ r2
    a4 = acceleration(t + h, p4, r4, xi4)
    omegas = (twist[3:], xi2[3:], xi3[3:], xi4[3:])
    first = h / 12 * (3 * omegas[0] + 2 * omegas[1] + 2 * omegas[2] - omegas[3])
    second = h / 12 * (-omegas[0] + 2 * omegas[1] + 2 * omegas[2] + 3 * omegas[3])
    turns = _exp(np.stack([first, second]))
    new_position = position + h / 6 * (twist[:3] + 2 * xi2[:3] + 2 * xi3[:3] + xi4[:3])
    new_twist = twist + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return new_position, turns[1] @ (turns[0] @ rotation), new_twist


def advance_rigid_body(acceleration: RigidBodyAcceleration, t: float, state: ArrayLike, period: float,
                       substeps: int = 1) -> FloatArray:
    """Advance ``state = [p, q, v, omega]`` (13,) by one control period in ``substeps`` steps of
    :func:`rigid_body_rk4_step` (inputs held by the caller inside ``acceleration``).

    Parameters
    ----------
    acceleration : callable
        ``acceleration(t, p, R, xi)``: ``(a, alpha)`` (6,), inputs held.
    state : array_like
        (13,) ``[p, q, v, omega]``: m, unit quaternion (scalar last), m/s, rad/s.
    t, period, substeps
        As for :func:`advance_rk4`.

    Returns
    -------
    ndarray
        (13,), ``period`` later.

    Raises
    ------
    FloatingPointError
        If the state stops being finite.
    """
    period = _check_step("period", period)
    if not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ConfigError(f"substeps must be an integer >= 1, got {substeps!r}")
    state = np.asarray(state, dtype=float)
    if state.shape != (STATE_SIZE,):
        raise ConfigError(f"state must be [p, q, v, omega] of shape ({STATE_SIZE},), got {state.shape}")
    h = period / substeps
    position, twist = state[POSITION], state[TWIST]
    rotation = Rotation.from_quat(state[QUATERNION]).as_matrix()
    for k in range(substeps):
        position, rotation, twist = rigid_body_rk4_step(acceleration, t + k * h, position, rotation, twist, h)
    # A product of scipy's exponentials is a rotation to round-off (assume_valid skips scipy's projection);
    # the next step's from_quat normalises the quaternion again, so no error accumulates in its norm.
    out = np.concatenate([position, Rotation.from_matrix(rotation, assume_valid=True).as_quat(), twist])
    if not np.all(np.isfinite(out)):
        raise FloatingPointError(f"state became non-finite between t = {t} s and t = {t + period} s")
    return out


def integrate_rk4(
    fun: ControlledDerivative,
    control: Control,
    t0: float,
    y0: ArrayLike,
    period: float,
    n_periods: int,
    substeps: int = 1,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Run ``n_periods`` control periods of RK4 with a zero-order-hold input.

    Parameters
    ----------
    fun : callable
        ``fun(t, y, u)``: the time derivative.
    control : callable
        ``control(t, y)``: the input of the period starting at ``(t, y)``.
    t0 : float
        Start time, s.
    y0 : array_like
        The state at ``t0``.
    period : float
        The control period, s.
    n_periods : int
        How many periods.
    substeps : int
        RK4 steps per period.

    Returns
    -------
    (times, states, inputs)
        ``times`` ``(n_periods + 1,)`` s, ``states`` ``(n_periods + 1, n)``,
        ``inputs`` ``(n_periods, m)`` (the input held over each period).
    """
    period = _check_step("period", period)
    if not isinstance(n_periods, (int, np.integer)) or n_periods < 0:
        raise ConfigError(f"n_periods must be an integer >= 0, got {n_periods!r}")
    state = np.asarray(y0, dtype=float)
    times = t0 + period * np.arange(n_periods + 1)
    states = [state]
    inputs = []
    for k in range(n_periods):
        u = np.asarray(control(times[k], state), dtype=float)
        state = advance_rk4(fun, times[k], state, u, period, substeps)
        states.append(state)
        inputs.append(u)
    return (np.asarray(times, dtype=np.float64), np.asarray(states, dtype=np.float64),
            np.asarray(inputs, dtype=np.float64))


def integrate_reference(
    fun: Derivative,
    t_span: tuple[float, float],
    y0: ArrayLike,
    t_eval: ArrayLike | None = None,
    rtol: float = 1e-11,
    atol: float = 1e-12,
) -> tuple[FloatArray, FloatArray]:
    """Accurate reference solution of ``y' = fun(t, y)`` by ``solve_ivp`` (DOP853).

    Parameters
    ----------
    fun : callable
        ``fun(t, y)``.
    t_span : tuple of float
        ``(t0, t1)``, s.
    y0 : array_like
        The state at ``t0``.
    t_eval : array_like, optional
        Times to report (default: the solver's steps).
    rtol, atol : float
        The solver's tolerances.

    Returns
    -------
    (times, states)
        ``states`` has shape ``(len(times), n)``.

    Raises
    ------
    DivergenceError
        If the integrator does not reach the end of ``t_span``.
    """
    solution = solve_ivp(fun, t_span, np.asarray(y0, dtype=float), method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
    if not solution.success:
        raise DivergenceError(f"solve_ivp (DOP853) failed: {solution.message}")
    return solution.t, solution.y.T
