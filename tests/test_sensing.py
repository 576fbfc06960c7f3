"""Estimation in the closed loop: the controller of a spatial robot sees its encoders through a length observer
and forward kinematics; the noise's share of the tracking error stays within the bound derived for it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from taut.config import load_config
from taut.errors import ConfigError
from taut.sim.closed_loop import build_scenario, run_closed_loop
from taut.sim.sensing import LengthObserver, noise_response, observer_gains, tracking_noise

DATA = Path(__file__).parent / "data"


def errors(log: dict) -> np.ndarray:
    """Per tick: the position error (m) and the rotation vector of ``R R_d^T`` (rad), base frame."""
    turned = Rotation.from_quat(log["quaternion"]) * Rotation.from_quat(log["quaternion_d"]).inv()
    return np.concatenate([log["tracking_error"][:, :3], turned.as_rotvec()], axis=1)


def test_without_sensing_the_loop_is_unchanged() -> None:
    """No ``[sensing]``: the first 250 ticks of cogiro-pick are those recorded before the sensing stage existed
    (tests/data/cogiro_pick_250_ticks.npz).  The arithmetic is the same; another machine's summation order
    (BLAS, FMA contraction) changes a result by ~1e-16 relative per operation, and the loop is stable, so it
    does not grow: 1e-12 leaves three orders of magnitude.  (Here the difference is 0.)"""
    before = np.load(DATA / "cogiro_pick_250_ticks.npz")
    scenario = build_scenario(load_config("cogiro-pick", {"simulation.duration": 0.25}))
    assert scenario.sensor is None
    log = run_closed_loop(scenario).log
    assert np.array_equal(log["status"], before["status"])
    assert "x_estimated" not in log
    for field in ("x", "xdot", "tensions", "tracking_error"):
        reference = before[field]
        assert np.max(np.abs(log[field] - reference) / np.maximum(1.0, np.abs(reference))) <= 1e-12, field


def test_observer_gains_put_three_poles_at_theta() -> None:
    """The error transition ``(I - K H) F`` of the observer has characteristic polynomial ``(z - theta)^3``."""
    for bandwidth, period in ((20.0, 1e-3), (5.0, 4e-3), (100.0, 1e-3)):
        g, h, k = observer_gains(bandwidth, period)
        T = period
        F = np.array([[1.0, T, T * T / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
        gain = np.array([[g], [h / T], [2 * k / T**2]])
        transition = (np.eye(3) - gain @ np.array([[1.0, 0.0, 0.0]])) @ F
        theta = np.exp(-2 * np.pi * bandwidth * period)
        np.testing.assert_allclose(np.poly(transition), np.poly([theta] * 3), atol=1e-12)


def test_observer_learns_an_unmodelled_constant_acceleration() -> None:
    """Lengths accelerating at 3 m/s^2 that the model does not know (its input is zero): the bias state
    learns the 3 m/s^2 and the lengths and rates settle on the truth (no lag left: the observer is of type 3)."""
    period = 1e-3
    observer = LengthObserver(observer_gains(20.0, period), period, np.array([2.0]))
    for tick in range(1, 3000):
        observer.predict(np.zeros(1), period)
        t = tick * period
        observer.correct(np.array([2.0 + 1.5 * t * t]))
    t = 2999 * period
    np.testing.assert_allclose(observer.bias, 3.0, rtol=1e-9)
    np.testing.assert_allclose(observer.rates, 3.0 * t, rtol=1e-9)
    np.testing.assert_allclose(observer.lengths, 2.0 + 1.5 * t * t, rtol=1e-12)


def linear_loop(stiffness: float, damping: float, gains: tuple[float, float, float], period: float, every: int,
                delay: int, sample_errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The linearised loop of one coordinate (docs/kinematics.md, *The bound*) written out again: the tracking
    error ``e`` and its rate per tick, driven by ``sample_errors`` (samples, realisations), one row per sample."""
    g, h, k = gains
    count = sample_errors.shape[1]
    e, v = np.zeros(count), np.zeros(count)
    x_error, v_error, b_error = np.zeros(count), np.zeros(count), np.zeros(count)
    Ts, ahead = every * period, delay * period
    samples_e, samples_v = [], []
    for tick in range(every * len(sample_errors)):
        if tick % every == 0:
            innovation = sample_errors[tick // every] - x_error
            x_error, v_error = x_error + g * innovation, v_error + h / Ts * innovation
            b_error = b_error + 2 * k / Ts**2 * innovation
        samples_e.append(e.copy())
        samples_v.append(v.copy())
        u = -stiffness * (e + x_error + ahead * v_error + 0.5 * ahead**2 * b_error) - damping * (
            v + v_error + ahead * b_error)
        e, v = e + period * v + 0.5 * period**2 * u, v + period * u
        x_error, v_error = x_error + period * v_error + 0.5 * period**2 * b_error, v_error + period * b_error
    return np.array(samples_e), np.array(samples_v)


def test_noise_response_matches_a_simulation_of_the_linear_loop() -> None:
    """The impulse sums of :func:`noise_response` against 4000 realisations of the same linear loop driven by
    white unit noise, with samples every 2 periods and a 3-period delay: variances agree within 5 standard
    errors of a sample variance (sqrt(2 / N)).  The error gain is the worst case of errors bounded by 1: no
    realisation of 4000 uniform ones exceeds it, and the errors of the signs of the loop's own impulse
    response (simulated here) reach it to 1e-9."""
    stiffness, damping, period, every, delay = 900.0, 120.0, 1e-3, 2, 3
    gains = observer_gains(15.0, every * period)
    variance, rate_variance, error_gain, settled = noise_response(np.array([stiffness]), np.array([damping]), gains,
                                                                  period, every, delay, 4000)
    assert settled
    rng = np.random.default_rng(3)
    count = 4000
    loop = (stiffness, damping, gains, period, every, delay)
    samples_e, samples_v = (history[2000:] for history in linear_loop(*loop, rng.standard_normal((1500, count))))
    # the variance at the worst phase of the sampling
    simulated = max(np.var(samples_e[phase::every]) for phase in range(every))
    simulated_rate = max(np.var(samples_v[phase::every]) for phase in range(every))
    assert abs(simulated / variance[0] - 1) <= 5 * np.sqrt(2 / count)
    assert abs(simulated_rate / rate_variance[0] - 1) <= 5 * np.sqrt(2 / count)

    bounded = linear_loop(*loop, rng.uniform(-1.0, 1.0, (1500, count)))[0]
    assert np.abs(bounded).max() <= error_gain[0]
    impulse = np.zeros((2000, 1))
    impulse[0] = 1.0
    response = linear_loop(*loop, impulse)[0][:, 0]
    for phase in range(every):
        # the error at tick 2 * 1999 + phase sees the sample of tick 2 j through response[2 (1999 - j) + phase]
        signs = np.sign(response[phase::every][:2000][::-1]).reshape(-1, 1)
        worst = linear_loop(*loop, signs)[0][every * (len(signs) - 1) + phase, 0]
        assert abs(worst) <= error_gain[0] * (1 + 1e-9)
        if phase == int(np.argmax([np.abs(response[q::every]).sum() for q in range(every)])):
            np.testing.assert_allclose(abs(worst), error_gain[0], rtol=1e-9)


@pytest.mark.slow
def test_cogiro_pick_with_noisy_encoders_tracks_within_the_bound() -> None:
    """cogiro-pick with 0.1 mm encoder noise (``--set sensing.length_noise=1e-4``) against the same loop with
    exact lengths, for its first 6 s (the unknown 100 kg payload is picked at 3 s): the noise's share of the
    tracking error, per coordinate, stays within the bound :func:`tracking_noise` derives from the noise
    (the linearised loop's deviation times Rice's factor); its measured deviation is within 40 % of the
    predicted one (the prediction takes the worst pose of the path) and at least half of it; the estimate
    with exact lengths is within 0.2 mm / 0.2 mrad of the truth, every solve converged.  The whole 15 s run
    is in docs/kinematics.md."""
    duration = 6.0
    noisy = build_scenario(load_config("cogiro-pick", {"sensing.length_noise": 1e-4, "simulation.duration": duration}))
    bound = tracking_noise(noisy)
    assert bound["stable"]
    noisy_log = run_closed_loop(noisy).log
    exact_log = run_closed_loop(load_config("cogiro-pick", {"sensing.length_noise": 0.0,
                                                            "simulation.duration": duration})).log
    assert len(noisy_log) == len(exact_log) == 6000
    kept = noisy_log["t"] >= 0.5
    share = (errors(noisy_log) - errors(exact_log))[kept]
    assert np.all(np.abs(share[:, :3]).max(axis=0) <= bound["bound"][:3])
    assert np.max(np.linalg.norm(share[:, 3:], axis=1)) <= bound["bound"][3]
    measured = share.std(axis=0)
    assert np.all(measured <= 1.4 * bound["sigma"]) and np.all(measured >= 0.5 * bound["sigma"])
    assert np.all(noisy_log["fk_status"] == "converged") and np.all(exact_log["fk_status"] == "converged")
    estimate_error = np.abs(exact_log["estimation_error"][kept]).max(axis=0)
    assert np.all(estimate_error[:3] <= 2e-4) and estimate_error[3] <= 2e-4
    # the log keeps the truth and the estimate side by side
    np.testing.assert_allclose(noisy_log["x_estimated"][:, :3] - noisy_log["x"][:, :3],
                               noisy_log["estimation_error"][:, :3], atol=1e-15)


@pytest.mark.slow
def test_a_slower_delayed_encoder_still_matches_its_predicted_noise() -> None:
    """Samples at 500 Hz seen 4 ms late: the measured noise share over 2 s is within [0.5, 1.4] of the
    predicted deviation, and within its bound."""
    settings = {"sensing.length_noise": 1e-4, "sensing.sample_rate": 500.0, "sensing.delay": 0.004,
                "simulation.duration": 2.0}
    noisy = build_scenario(load_config("cogiro-pick", settings))
    bound = tracking_noise(noisy)
    share = errors(run_closed_loop(noisy).log) - errors(run_closed_loop(load_config(
        "cogiro-pick", {**settings, "sensing.length_noise": 0.0})).log)
    share = share[500:]
    measured = share.std(axis=0)
    assert np.all(measured <= 1.4 * bound["sigma"]) and np.all(measured >= 0.5 * bound["sigma"])
    assert np.all(np.abs(share[:, :3]).max(axis=0) <= bound["bound"][:3])


@pytest.mark.slow
def test_rounding_encoders_stay_within_the_worst_case_bound() -> None:
    """Encoders of one 0.35 mm count (sqrt(12) x 0.1 mm: the rounding's variance is that of 0.1 mm white noise)
    and no noise, for 3 s: rounding is not white (while a length moves less than a count between samples its
    error hardly changes), so its share of the tracking error leaves the white-noise model's band (above 1.4
    times that model's deviation in some coordinate); it stays within the worst-case bound of
    :func:`tracking_noise` (every length off by at most half a count), and fills a tenth of it at least."""
    resolution = np.sqrt(12.0) * 1e-4
    settings = {"sensing.encoder_resolution": resolution, "simulation.duration": 3.0}
    rounded = build_scenario(load_config("cogiro-pick", settings))
    bound = tracking_noise(rounded)
    share = errors(run_closed_loop(rounded).log) - errors(run_closed_loop(load_config(
        "cogiro-pick", {**settings, "sensing.encoder_resolution": 0.0})).log)
    share = share[500:]
    largest = np.concatenate([np.abs(share[:, :3]).max(axis=0), [np.linalg.norm(share[:, 3:], axis=1).max()]])
    assert np.all(largest <= bound["bound"]) and np.all(largest >= 0.1 * bound["bound"])
    white = tracking_noise(build_scenario(load_config("cogiro-pick", {
        "sensing.length_noise": resolution / np.sqrt(12.0), "simulation.duration": 3.0})))
    assert np.max(share.std(axis=0) / white["sigma"]) > 1.4


@pytest.mark.parametrize(("overrides", "message"), [
    ({"sensing.length_noise": -1.0}, "sensing.length_noise"),
    ({"sensing.noise": 1e-4}, "sensing.noise"),
    ({"sensing.delay": 0.0015}, "sensing.delay: 0.0015 s is not a whole number of control periods"),
    ({"sensing.sample_rate": 300.0}, "sensing.sample_rate"),
    ({"sensing.sample_rate": 2000.0}, "sensing.sample_rate: 2000 Hz is above the control rate"),
    ({"sensing.length_noise": 1e-4, "simulation.integrator": "continuous"}, "sensing: encoder samples need"),
])
def test_bad_sensing_settings_are_refused_naming_the_key(overrides: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        build_scenario(load_config("cogiro-pick", {"simulation.duration": 0.01, **overrides}))


def test_a_planar_robot_refuses_sensing() -> None:
    with pytest.raises(ConfigError, match="sensing: estimation from cable lengths runs in a spatial robot's loop"):
        build_scenario(load_config("crane-reduced", {"sensing.length_noise": 1e-4}))


def test_the_sensing_table_in_docs_kinematics_is_the_settings() -> None:
    """docs/kinematics.md's ``[sensing]`` table names every key of SensingConfig and its default."""
    from taut.config import SensingConfig

    text = (Path(__file__).resolve().parents[1] / "docs" / "kinematics.md").read_text()
    rows = [line.strip("|").split("|") for line in text.splitlines() if line.startswith("| `")]
    documented = {cells[0].strip().strip("`"): cells[1].strip() for cells in rows}
    assert set(documented) == set(SensingConfig.model_fields)
    for key, value in SensingConfig().model_dump().items():
        assert documented[key] == ("the control rate" if value is None else f"{value:g}"), key


@pytest.mark.integration
def test_the_command_line_setting_reaches_the_encoders_and_stays_within_the_bound(tmp_path: Path) -> None:
    """``taut simulate cogiro-pick --set sensing.length_noise=1e-4`` for 1.5 s against the same command with
    exact lengths: the log the command writes holds the estimate beside the truth, the noise's share of its
    tracking error stays within :func:`tracking_noise`'s bound for that setting, and its deviation is within
    [0.5, 1.4] of the predicted one (as the 6 s run above) -- so the flag sets the encoders' noise, not
    something else."""
    from taut.cli import main
    from taut.sim.log import load_log

    logs = {}
    for noise in ("1e-4", "0.0"):
        out = tmp_path / noise
        main(["simulate", "cogiro-pick", "--set", f"sensing.length_noise={noise}", "--duration", "1.5",
              "--no-plots", "--quiet", "--out", str(out)])
        logs[noise] = load_log(out)
    bound = tracking_noise(build_scenario(load_config("cogiro-pick", {"sensing.length_noise": 1e-4,
                                                                      "simulation.duration": 1.5})))
    kept = logs["1e-4"]["t"] >= 0.5
    share = (errors(logs["1e-4"]) - errors(logs["0.0"]))[kept]
    assert np.all(np.abs(share[:, :3]).max(axis=0) <= bound["bound"][:3])
    assert np.max(np.linalg.norm(share[:, 3:], axis=1)) <= bound["bound"][3]
    measured = share.std(axis=0)
    assert np.all(measured <= 1.4 * bound["sigma"]) and np.all(measured >= 0.5 * bound["sigma"])
    assert np.abs(logs["1e-4"]["estimation_error"][kept, :3]).max() > 1e-5      # the estimate saw the noise
