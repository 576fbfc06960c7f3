"""Estimation in the closed loop: the controller sees the pose its winch encoders give, not the true state.

A ``[sensing]`` table (:class:`~taut.config.SensingConfig`) puts a stage between the plant
and the controller of a spatial robot's loop (docs/kinematics.md, *Estimation
in the loop*)::

    true state -> cable lengths -> encoders (noise, counts, sample rate, delay) -> length observer
               -> forward kinematics (pose) and least-squares twist -> controller -> allocator
                                       ^ the tensions applied, through the controller's model -'

1. **measurement**: every ``1 / sample_rate`` the encoders read the lengths of
   the pose ``delay`` seconds earlier, with independent Gaussian errors of
   standard deviation ``length_noise``, rounded to whole counts of
   ``encoder_resolution``;
2. **observer**: per cable a fixed-gain Kalman-type observer of the length
   ``l``, its rate ``l'`` and an acceleration bias ``b`` (what the model does
   not know: an unknown payload, friction).  Every control period it
   predicts with the length acceleration ``l''_model`` of the tensions the
   allocator applied, through the controller's own dynamics model
   (:meth:`~taut.robots.spatial_dynamics.SpatialDynamics.accelerations`, then
   :func:`~taut.robots.kinematics.length_accelerations`):
   ``l += T l' + T^2/2 (l''_model + b)``, ``l' += T (l''_model + b)``; at a sample
   it corrects with the innovation ``r = y - l``: ``l += g r``,
   ``l' += (h / T_s) r``, ``b += (2 k / T_s^2) r``.  The gains are the
   critically damped (fading-memory) triple of ``filter_bandwidth`` ``f``:
   ``theta = exp(-2 pi f T_s)``, ``g = 1 - theta^3``, ``h = 1.5 (1 - theta)^2 (1 +
   theta)``, ``k = (1 - theta)^3 / 2`` (all three poles of the error dynamics
   at ``theta``).  Because the prediction uses the input the plant receives,
   the estimation error does not depend on the control (the separation
   principle): the observer can be slower than the control loop, which keeps
   the velocity it gives quiet.  A delayed sample corrects the observer at its
   own time; the controller sees it predicted forward over the delay with the
   inputs since;
3. **estimate**: the pose is the warm-started forward kinematics of the
   observed lengths (:class:`~taut.robots.forward_kinematics.PoseTracker`), the twist
   the least-squares solution of ``l' = -W^T t`` at that pose.

The log keeps the true state (``x``, ``tracking_error``) and the estimate
(``x_estimated``, ``xdot_estimated``, ``estimation_error``), the measured
lengths and each solve's status, residual and steps.  :func:`tracking_noise`
bounds what the noise adds to the tracking error (docs/kinematics.md).
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from taut.config import SensingConfig
from taut.errors import ConfigError
from taut.jit import load
from taut.robots.kinematics import length_accelerations
from taut.typing import FloatArray

if TYPE_CHECKING:
    from collections.abc import Callable

    from taut.robots.spatial import SpatialRobot
    from taut.robots.spatial_dynamics import SpatialDynamics
    from taut.sim.scenario import Scenario

#: Relative tolerance of "a whole number of control periods" (delay, sample period).
WHOLE_TOL = 1e-9


def observer_gains(bandwidth: float, period: float) -> tuple[float, float, float]:
    """The critically damped (fading-memory) gains ``g, h, k`` of a bandwidth: ``theta = exp(-2 pi f T)``,
    ``g = 1 - theta^3``, ``h = 1.5 (1 - theta)^2 (1 + theta)``, ``k = (1 - theta)^3 / 2`` (the three poles of
    the observer's error dynamics at ``theta``).

    Parameters
    ----------
    bandwidth : float
        ``f``, Hz.
    period : float
        ``T``, the sample period, s.

    Returns
    -------
    g, h, k : float
    """
    theta = math.exp(-2.0 * math.pi * bandwidth * period)
    return 1.0 - theta**3, 1.5 * (1.0 - theta) ** 2 * (1.0 + theta), 0.5 * (1.0 - theta) ** 3


def whole_periods(key: str, value: float, period: float) -> int:
    """``value / period`` as a whole number, or a ConfigError naming ``key``.

    Parameters
    ----------
    key : str
        The setting, for the message.
    value : float
        s.
    period : float
        The control period, s.

    Returns
    -------
    int
    """
    count = round(value / period)
    if abs(count * period - value) > WHOLE_TOL * max(value, period):
        raise ConfigError(f"{key}: {value:g} s is not a whole number of control periods "
                          f"({period:g} s at the control rate)")
    return int(count)


class LengthObserver:
    """Every cable's length, rate and acceleration bias, predicted with a known acceleration and corrected
    by samples (module docstring, step 2).

    Parameters
    ----------
    gains : tuple of float
        ``(g, h, k)`` (:func:`observer_gains`).
    sample_period : float
        ``T_s``, s.
    lengths : ndarray
        (n,) the first measurement, m: the observer starts there, at rest, without bias.
    """

    def __init__(self, gains: tuple[float, float, float], sample_period: float, lengths: FloatArray) -> None:
        self.gains, self.sample_period = gains, sample_period
        #: Lengths (m), their rates (m/s) and the acceleration bias (m/s^2), at the observer's time.
        self.lengths = np.array(lengths, dtype=float)
        self.rates = np.zeros_like(self.lengths)
        self.bias = np.zeros_like(self.lengths)

    def predict(self, acceleration: FloatArray, period: float) -> None:
        """Move the observer one control period on.

        Parameters
        ----------
        acceleration : ndarray
            (n,) the model's length accelerations over the period, m/s^2.
        period : float
            s.
        """
        total = acceleration + self.bias
        self.lengths = self.lengths + period * self.rates + 0.5 * period * period * total
        self.rates = self.rates + period * total

    def correct(self, measured: FloatArray) -> None:
        """Correct with a sample of the lengths at the observer's time.

        Parameters
        ----------
        measured : ndarray
            (n,) m.
        """
        g, h, k = self.gains
        T = self.sample_period
        innovation = measured - self.lengths
        self.lengths = self.lengths + g * innovation
        self.rates = self.rates + (h / T) * innovation
        self.bias = self.bias + (2.0 * k / (T * T)) * innovation

    def ahead(self, accelerations: list[FloatArray], period: float) -> tuple[FloatArray, FloatArray]:
        """The lengths and rates predicted over the control periods of ``accelerations`` (the observer is
        left where it is).

        Parameters
        ----------
        accelerations : list of ndarray
            (n,) each, m/s^2, oldest first.
        period : float
            s.

        Returns
        -------
        lengths, rates : ndarray
        """
        lengths, rates = self.lengths, self.rates
        for acceleration in accelerations:
            total = acceleration + self.bias
            lengths = lengths + period * rates + 0.5 * period * period * total
            rates = rates + period * total
        return lengths, rates


class LengthSensor:
    """The sensing stage of a spatial robot's loop: measurement -> observer -> estimate (module docstring).

    Each control period the loop calls :meth:`observe` (what the controller sees) and, once the allocator
    has given the tensions, :meth:`apply` (the observer's prediction over the period).

    Parameters
    ----------
    robot : SpatialRobot
        The robot as the controller knows it (its geometry, its pulleys).
    config : SensingConfig
    control_rate : float
        Hz.
    initial_state : ndarray
        ``[p, q, v, omega]`` (13,) at t = 0; the robot is taken to have been there before.
    model_at : callable
        ``t -> SpatialDynamics``: the controller's model of the body at time t.

    Raises
    ------
    ConfigError
        ``sensing.delay`` or the sample period not a whole number of control periods.
    """

    def __init__(self, robot: SpatialRobot, config: SensingConfig, control_rate: float, initial_state: FloatArray,
                 model_at: Callable[[float], SpatialDynamics]) -> None:
        from taut.robots.forward_kinematics import PoseTracker
        from taut.robots.pose import Pose
        from taut.robots.spatial_dynamics import forward_dynamics

        period = 1.0 / control_rate
        sample_rate = control_rate if config.sample_rate is None else config.sample_rate
        if sample_rate > control_rate * (1.0 + WHOLE_TOL):
            raise ConfigError(f"sensing.sample_rate: {sample_rate:g} Hz is above the control rate "
                              f"({control_rate:g} Hz)")
        self.ticks_per_sample = whole_periods("sensing.sample_rate", 1.0 / sample_rate, period)
        self.delay_ticks = whole_periods("sensing.delay", config.delay, period)
        self.robot, self.config, self.model_at, self.period = robot, config, model_at, period
        self.gains = observer_gains(config.filter_bandwidth, self.ticks_per_sample * period)
        self._rng = np.random.default_rng(config.seed)
        initial = robot.lengths_at(initial_state[0:3], Rotation.from_quat(initial_state[3:7]).as_matrix())
        # the true lengths of the last delay + 1 periods, oldest first
        self._history: deque[FloatArray] = deque([initial] * (self.delay_ticks + 1), maxlen=self.delay_ticks + 1)
        # the model's length accelerations of the periods the observer has not reached yet (the delay)
        self._pending: deque[FloatArray] = deque()
        self.measured = self._measure(initial)
        self.observer = LengthObserver(self.gains, self.ticks_per_sample * period, self.measured)
        # the loop starts from what the encoders say, found from the lengths alone
        cold = robot.forward_kinematics(self.measured)
        pose = cold.pose
        assert isinstance(pose, Pose)  # a spatial robot's
        self.tracker = PoseTracker(robot, pose)
        self.status = str(cold.status)
        load(forward_dynamics)  # the prediction's (SpatialDynamics.accelerations) now, not at the first tick
        #: The state the controller sees, ``[p, q, v, omega]`` (13,).
        self.estimate: FloatArray = np.concatenate([pose.position, Rotation.from_matrix(pose.rotation).as_quat(),
                                                    np.zeros(6)])

    def _measure(self, lengths: FloatArray) -> FloatArray:
        config = self.config
        measured = lengths + config.length_noise * self._rng.standard_normal(lengths.shape)
        if config.encoder_resolution > 0.0:
            measured = np.round(measured / config.encoder_resolution) * config.encoder_resolution
        return measured

    def observe(self, tick: int, state: FloatArray) -> FloatArray:
        """The state the controller sees at ``tick``: ``[p, q, v, omega]`` (13,) estimated.

        Parameters
        ----------
        tick : int
            The control period's index (t = tick / control_rate).
        state : ndarray
            The true state ``[p, q, v, omega]`` (13,).

        Returns
        -------
        ndarray
            (13,) the estimate.
        """
        self._history.append(self.robot.lengths_at(state[0:3], Rotation.from_quat(state[3:7]).as_matrix()))
        if tick > 0 and tick % self.ticks_per_sample == 0:
            self.measured = self._measure(self._history[0])
            self.observer.correct(self.measured)
        lengths, rates = self.observer.ahead(list(self._pending), self.period)
        self.status = self.tracker.update(lengths)
        position, rotation = self.tracker.position, self.tracker.rotation
        W = self.robot.structure_matrix_at(position, rotation)
        twist = -np.linalg.solve(W @ W.T, W @ rates)
        self.estimate = np.concatenate([position, Rotation.from_matrix(rotation).as_quat(), twist])
        return np.asarray(self.estimate, dtype=float)

    def apply(self, tick: int, tensions: FloatArray) -> None:
        """The tensions of ``tick``'s period: the observer's prediction over it, through the controller's model.

        Parameters
        ----------
        tick : int
            The control period's index.
        tensions : ndarray
            (n,) N, held over the period.
        """
        from taut.robots.pose import Pose

        position, rotation, twist = self.tracker.position, self.tracker.rotation, self.estimate[7:13]
        wrench = self.robot.structure_matrix_at(position, rotation) @ tensions
        rate = self.model_at(tick * self.period).accelerations(position, rotation, twist, wrench)
        self._pending.append(length_accelerations(self.robot, Pose(position, rotation), twist, rate))
        if len(self._pending) > self.delay_ticks:
            self.observer.predict(self._pending.popleft(), self.period)

    def record(self, state: FloatArray) -> dict[str, Any]:
        """The log fields of the last estimate against the true ``state`` (13,).

        Parameters
        ----------
        state : ndarray
            ``[p, q, v, omega]``.

        Returns
        -------
        dict
            ``x_estimated`` (6,) ``[p, Euler XYZ]``, ``xdot_estimated`` (6,), ``estimation_error`` (4,)
            ``[p_hat - p, |log(R_hat R^T)|]``, ``lengths_measured`` (n,) (the last sample), ``fk_status``,
            ``fk_residual`` (largest ``|l(pose) - l_observed|``, m), ``fk_iterations``.
        """
        estimate = self.estimate
        rotations = Rotation.from_quat(np.stack([estimate[3:7], state[3:7]]))
        error = np.empty(4)
        error[:3] = estimate[:3] - state[:3]
        error[3] = (rotations[0] * rotations[1].inv()).magnitude()
        return {"x_estimated": np.concatenate([estimate[:3], rotations[0].as_euler("XYZ")]),
                "xdot_estimated": estimate[7:13].copy(), "estimation_error": error,
                "lengths_measured": self.measured.copy(), "fk_status": self.status,
                "fk_residual": float(np.max(np.abs(self.tracker.residual))), "fk_iterations": self.tracker.iterations}


def noise_response(stiffness: FloatArray, damping: FloatArray, gains: tuple[float, float, float], period: float,
                   ticks_per_sample: int, delay_ticks: int,
                   horizon: int) -> tuple[FloatArray, FloatArray, FloatArray, bool]:
    """Steady-state variance of the linearised loop's tracking error per unit variance of measurement noise,
    and its largest value per unit bound on a measurement error of any correlation.

    One coordinate, linearised: the observer's error ``(x~, v~, b~)`` (estimate
    minus truth, at the observer's time) does not depend on the control (its
    prediction has the plant's input): between samples ``x~ += T v~ + T^2/2 b~``,
    ``v~ += T b~``; at a sample with error ``n``, ``x~ += g (n - x~)``,
    ``v~ += (h / T_s) (n - x~)``, ``b~ += (2 k / T_s^2) (n - x~)``.  The controller
    sees it predicted over the delay ``d`` periods (``x~ + d T v~ + (d T)^2/2 b~``,
    ``v~ + d T b~``) and commands ``u = -K_p (e + x~_seen) - K_d (e' + v~_seen)``
    (computed torque: ``K_p = kp``, ``K_d = kd``; sliding mode inside its
    boundary layer: ``K_p = Lambda k / Phi``, ``K_d = Lambda + k / Phi``); the
    error ``e`` is a double integrator over the period (zero-order hold).  The
    response ``r`` of ``e`` (and ``e'``) to one unit error at a sample is run for
    ``horizon`` periods; the error's variance at a phase ``phi`` of the sampling
    is ``sum_q r(phi + q m)^2`` (one term per earlier sample), the largest over
    the phases is returned.  A measurement error bounded by 1 but not white (an
    encoder's rounding while the length barely moves between samples) moves
    ``e`` by at most ``sum_q |r(phi + q m)|`` (reached by errors of the signs of
    ``r``), likewise the largest over the phases.

    Parameters
    ----------
    stiffness, damping : ndarray
        ``K_p`` (1/s^2) and ``K_d`` (1/s), any shape (one loop each).
    gains : tuple of float
        The observer's ``(g, h, k)``.
    period : float
        ``T``, s.
    ticks_per_sample : int
        ``m``: ``T_s = m T``.
    delay_ticks : int
        ``d``.
    horizon : int
        Periods simulated.

    Returns
    -------
    error_variance, rate_variance : ndarray
        Per loop, per unit noise variance: of ``e`` and of ``e'``.
    error_gain : ndarray
        Per loop, the largest ``|e|`` per unit bound on the measurement error.
    settled : bool
        Whether every response decayed below 1e-9 of its peak within the horizon (the loop is stable).
    """
    g, h, k = gains
    stiffness, damping = np.asarray(stiffness, dtype=float), np.asarray(damping, dtype=float)
    T, sample_period, ahead = period, ticks_per_sample * period, delay_ticks * period
    e, v = np.zeros(stiffness.shape), np.zeros(stiffness.shape)
    x_error, v_error, b_error = 0.0, 0.0, 0.0
    errors, rates = np.empty((horizon,) + stiffness.shape), np.empty((horizon,) + stiffness.shape)
    for tick in range(horizon):
        if tick % ticks_per_sample == 0:
            innovation = (1.0 if tick == 0 else 0.0) - x_error
            x_error += g * innovation
            v_error += (h / sample_period) * innovation
            b_error += (2.0 * k / sample_period**2) * innovation
        errors[tick], rates[tick] = e, v
        seen_x = x_error + ahead * v_error + 0.5 * ahead * ahead * b_error
        seen_v = v_error + ahead * b_error
        u = -stiffness * (e + seen_x) - damping * (v + seen_v)
        e, v = e + T * v + 0.5 * T * T * u, v + T * u
        x_error, v_error = x_error + T * v_error + 0.5 * T * T * b_error, v_error + T * b_error
    peak = np.max(np.abs(errors), axis=0)
    settled = bool(np.all(np.abs(errors[-ticks_per_sample:]).max(axis=0) <= 1e-9 * np.maximum(peak, 1e-300)))
    phases = [np.sum(errors[phase::ticks_per_sample] ** 2, axis=0) for phase in range(ticks_per_sample)]
    rate_phases = [np.sum(rates[phase::ticks_per_sample] ** 2, axis=0) for phase in range(ticks_per_sample)]
    gains_l1 = [np.sum(np.abs(errors[phase::ticks_per_sample]), axis=0) for phase in range(ticks_per_sample)]
    return np.max(phases, axis=0), np.max(rate_phases, axis=0), np.max(gains_l1, axis=0), settled


def tracking_noise(scenario: Scenario, times: FloatArray | None = None) -> dict[str, Any]:
    """The tracking error the encoders' noise adds to a spatial scenario's loop, from the linearised loop
    (:func:`noise_response`; docs/kinematics.md, *The bound*).

    The filtered lengths' noise maps to the pose through forward kinematics'
    ``G = -(W W^T)^-1 W``, so coordinate ``j`` sees a measurement noise of
    variance ``s^2 [(W W^T)^-1]_jj`` with ``s = length_noise``; the loop is one loop per coordinate
    (the laws invert the model's dynamics), so the error's standard deviation
    is ``sigma_j = s sqrt([(W W^T)^-1]_jj V_j)``, ``V_j`` from
    :func:`noise_response` with that coordinate's gains.  Both vary along the
    path: the largest over the reference's poses (every 10 ms) is taken.  The
    bound on the noise's share of the error over a run of duration ``D`` is
    ``c sigma_j`` with ``c`` from Rice's formula: a stationary Gaussian error
    crosses ``+-c sigma`` about ``(D / pi) (sigma' / sigma) exp(-c^2 / 2)``
    times, ``sigma'`` its rate's deviation; ``c`` makes that 0.01.  An encoder's
    rounding is not white noise (while a length moves less than a count
    between samples its error is nearly constant), so it is bounded as a worst
    case instead: each length is off by at most ``q = resolution / 2``, coordinate
    ``j`` by at most ``q |G_j|_1`` and its tracking error by ``q |G_j|_1 E_j``
    (``E_j`` the error gain of :func:`noise_response`), the largest along the
    path, added to ``c sigma_j``.

    Parameters
    ----------
    scenario : Scenario
        A spatial scenario with a sensor (``[sensing]``).
    times : ndarray, optional
        The reference's times to evaluate, s (default: every 10 ms of the run).

    Returns
    -------
    dict
        ``sigma`` (6,) per coordinate ``x, y, z, rx, ry, rz`` (m, rad), ``rate_sigma`` (6,) (m/s,
        rad/s), ``factor`` ``c``, ``rounding`` (6,) the rounding's worst case per coordinate (m, rad),
        ``bound`` (4,): ``c sigma + rounding`` for x, y, z and ``c |sigma_rx,ry,rz| + |rounding_rx,ry,rz|``
        for the orientation error angle, ``stable`` (whether the linearised loop settles at every pose).

    Raises
    ------
    ConfigError
        The scenario has no sensor.
    """
    from taut.control.sliding_mode import switching_gains
    from taut.control.tracking import SpatialModel, TrackingController
    from taut.robots.spatial import SpatialRobot

    sensor, controller, robot = scenario.sensor, scenario.controller, scenario.robot
    if sensor is None or not isinstance(controller, TrackingController) or not isinstance(robot, SpatialRobot):
        raise ConfigError("sensing: the scenario has no [sensing] table")
    model = controller.model
    assert isinstance(model, SpatialModel)  # a spatial robot's tracking controller has one
    noise = sensor.config.length_noise
    times = np.arange(0.0, scenario.duration, 0.01) if times is None else np.asarray(times, dtype=float)
    stiffness, damping, spread, reach = [], [], [], []
    for t in times:
        reference = scenario.trajectory(float(t))
        W = robot.structure_matrix_at(reference.position, reference.rotation)
        inverse = np.linalg.inv(W @ W.T)
        spread.append(np.diag(inverse))
        reach.append(np.abs(inverse @ W).sum(axis=1))
        if controller.boundary_layer is None:
            stiffness.append(controller.kp)
            damping.append(controller.kd)
        else:
            mass = model.schedule.at(float(t)).mass_matrix(reference.rotation)
            corner = switching_gains(mass, controller.disturbance_bound, controller.eta) / controller.boundary_layer
            stiffness.append(controller.lambda_ * corner)
            damping.append(controller.lambda_ + corner)
    # the slowest of the loop's poles is K_p / K_d (Lambda for sliding mode), the observer's -ln(theta) / T_s
    slowest = min(float(np.min(np.array(stiffness) / np.array(damping))),
                  2.0 * math.pi * sensor.config.filter_bandwidth)
    horizon = int(40.0 / (slowest * sensor.period)) + 10 * sensor.ticks_per_sample + sensor.delay_ticks
    error, rate, error_gain, stable = noise_response(np.array(stiffness), np.array(damping), sensor.gains,
                                                     sensor.period, sensor.ticks_per_sample, sensor.delay_ticks,
                                                     min(horizon, 200_000))
    sigma = noise * np.sqrt(np.max(np.array(spread) * error, axis=0))
    rate_sigma = noise * np.sqrt(np.max(np.array(spread) * rate, axis=0))
    crossings = scenario.duration / math.pi * float(np.max(rate_sigma / np.maximum(sigma, 1e-300)))
    factor = math.sqrt(2.0 * math.log(max(crossings / 0.01, 1.0)))
    rounding = 0.5 * sensor.config.encoder_resolution * np.max(np.array(reach) * error_gain, axis=0)
    bound = np.concatenate([factor * sigma[:3] + rounding[:3],
                            [factor * np.linalg.norm(sigma[3:]) + np.linalg.norm(rounding[3:])]])
    return {"sigma": sigma, "rate_sigma": rate_sigma, "factor": factor, "rounding": rounding,
            "bound": bound if stable else np.full(4, np.inf), "stable": stable}
