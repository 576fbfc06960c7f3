"""Sea states: the spectra against their closed forms and DNV's normalisation, realisations against the
requested H_s and T_p (from the time series, not from the bookkeeping), seeds, RAO mapping, scenario keys."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch

from taut.config import load_config
from taut.errors import ConfigError
from taut.robots.sea_state import (
    GRAVITY,
    RAO_COLUMNS,
    ResponseTable,
    SeaState,
    WaveSpectrum,
    discretise,
    sea_state_motion,
)
from taut.sim.closed_loop import build_scenario, run_closed_loop

SEA = {"ship.spectrum": "jonswap", "ship.hs": 1.5, "ship.tp": 7.0}


def test_pierson_moskowitz_is_the_closed_form_and_its_cumulative_energy_too():
    spectrum = WaveSpectrum.pierson_moskowitz(hs=2.5, tp=9.0)
    wp = spectrum.omega_peak
    omega = np.linspace(0.2, 5.0, 400)
    closed = 5.0 / 16.0 * 2.5**2 * wp**4 * omega**-5 * np.exp(-1.25 * (wp / omega) ** 4)
    np.testing.assert_allclose(spectrum.density(omega), closed, rtol=1e-10)
    # int_0^w S = m0 exp(-5/4 (wp/w)^4) for Pierson-Moskowitz
    np.testing.assert_allclose(spectrum.cumulative(omega), np.exp(-1.25 * (wp / omega) ** 4), atol=2e-6)


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 5.0, 7.0])
def test_jonswap_integrates_to_hs_and_agrees_with_the_dnv_normalisation(gamma):
    spectrum = WaveSpectrum(hs=3.0, tp=10.0, gamma=gamma)
    m0 = sum(quad(lambda w: float(spectrum.density(np.array([w]))[0]), a, b, limit=400)[0]
             for a, b in ((0.0, spectrum.omega_peak), (spectrum.omega_peak, 60.0)))
    assert 4.0 * math.sqrt(m0) == pytest.approx(3.0, rel=1e-6)
    # DNV-RP-C205 eq. 3.5.5.4: S_J = (1 - 0.287 ln gamma) S_PM gamma^r, an approximate normalisation
    wp = spectrum.omega_peak
    omega = np.array([0.7 * wp, wp, 1.6 * wp])
    sigma = np.where(omega <= wp, 0.07, 0.09)
    dnv = ((1.0 - 0.287 * math.log(gamma)) * 5.0 / 16.0 * 9.0 * wp**4 * omega**-5
           * np.exp(-1.25 * (wp / omega) ** 4) * gamma ** np.exp(-((omega - wp) ** 2) / (2 * sigma**2 * wp**2)))
    np.testing.assert_allclose(spectrum.density(omega), dnv, rtol=0.003 if gamma <= 5 else 0.02)


def _welch_peak_period(eta: np.ndarray, dt: float, tp: float) -> float:
    """Peak period of a record by Welch (segments of 12.5 T_p: resolution 8 % of omega_p), the peak
    interpolated by a parabola through the largest estimate and its neighbours."""
    f, power = welch(eta, fs=1.0 / dt, nperseg=round(12.5 * tp / dt))
    k = int(np.argmax(power))
    y0, y1, y2 = power[k - 1:k + 2]
    f_peak = f[k] + 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2) * (f[1] - f[0])
    return 1.0 / f_peak


@pytest.mark.parametrize(("gamma", "tp", "n", "bins"), [
    (1.0, 5.0, 32, "equal-energy"), (3.3, 9.0, 32, "equal-energy"), (7.0, 14.0, 64, "equal-energy"),
    (3.3, 9.0, 32, "equal-spacing"), (1.0, 12.0, 128, "equal-spacing"),
])
def test_realised_record_has_the_requested_hs_and_tp(gamma, tp, n, bins):
    # Tolerances: H_s = 4 std(eta) within 1 % (equal-spacing leaves 2 x 0.5 % of m0 out, -0.5 % in H_s; a
    # record of 4000 T_p adds beats of ~0.3 %); T_p within 3 % (the Welch estimate resolves 8 % of omega_p,
    # its interpolated peak lands within 2 % over gamma 1-7, T_p 4-14 s, 32-128 components and 5 seeds).
    sea = SeaState(WaveSpectrum(hs=2.0, tp=tp, gamma=gamma), n, bins, seed=11)
    dt = tp / 16.0
    eta = sea.elevation(np.arange(0.0, 4000.0 * tp, dt))
    assert 4.0 * eta.std() == pytest.approx(2.0, rel=0.01)
    assert _welch_peak_period(eta, dt, tp) == pytest.approx(tp, rel=0.03)


@pytest.mark.parametrize("gamma", [1.0, 3.3])
def test_realised_zero_crossing_period_follows_dnv(gamma):
    # DNV-RP-C205 eq. 3.5.5.7: T_z / T_p = 0.6673 + 0.05037 g - 0.006230 g^2 + 0.0003341 g^3 for the full
    # spectrum; 64 equal-energy components miss part of the omega^-5 tail that m2 weighs (about 2 %).
    sea = SeaState(WaveSpectrum(hs=2.0, tp=8.0, gamma=gamma), 64, "equal-energy", seed=5)
    dt = 0.25
    t = np.arange(0.0, 4000.0 * 8.0, dt)
    eta = sea.elevation(t)
    up_crossings = np.count_nonzero((eta[:-1] < 0.0) & (eta[1:] >= 0.0))
    tz = len(t) * dt / up_crossings
    expected = 8.0 * (0.6673 + 0.05037 * gamma - 0.006230 * gamma**2 + 0.0003341 * gamma**3)
    assert tz == pytest.approx(expected, rel=0.05)


def test_equal_energy_components_carry_equal_shares_and_sum_to_m0():
    spectrum = WaveSpectrum(hs=2.0, tp=8.0)
    omega, amplitude = discretise(spectrum, 40, "equal-energy")
    assert np.all(np.diff(omega) > 0)
    assert np.sum(amplitude**2) / 2.0 == pytest.approx(spectrum.m0, rel=1e-12)
    # component i sits where the cumulative energy is (i + 1/2) / n
    np.testing.assert_allclose(spectrum.cumulative(omega), (np.arange(40) + 0.5) / 40, atol=1e-6)


def test_same_seed_same_motion_other_seed_other_motion():
    spectrum = WaveSpectrum(hs=2.0, tp=8.0)
    times = np.linspace(0.0, 30.0, 61)

    def record(seed: int) -> np.ndarray:
        motion = SeaState(spectrum, 32, seed=seed).ship_motion()
        return np.array([[*s.position, s.angle, *s.acceleration] for s in map(motion.state, times)])

    np.testing.assert_array_equal(record(4), record(4))
    assert np.max(np.abs(record(4) - record(5))) > 0.05 * np.max(np.abs(record(4)))
    # through a scenario: the config's seed is the realisation's seed
    first = build_scenario(load_config("crane-reduced", {**SEA, "ship.seed": 4})).plant.ship
    again = build_scenario(load_config("crane-reduced", {**SEA, "ship.seed": 4})).plant.ship
    other = build_scenario(load_config("crane-reduced", {**SEA, "ship.seed": 5})).plant.ship
    assert first.components == again.components != other.components


def _unit_table(axis_column: str, gain: float, phase_deg: float) -> ResponseTable:
    omega = np.array([0.05, 20.0])
    amplitude = {"y": np.zeros(2), "z": np.zeros(2), "psi": np.zeros(2)}
    phase = {"y": np.zeros(2), "z": np.zeros(2), "psi": np.zeros(2)}
    axis = {"sway": "y", "heave": "z", "roll": "psi"}[axis_column]
    amplitude[axis] = np.full(2, gain)
    phase[axis] = np.full(2, math.radians(phase_deg))
    return ResponseTable.from_arrays(omega, amplitude, phase)


def test_rao_maps_each_component_with_its_gain_and_phase_lead():
    sea = SeaState(WaveSpectrum(hs=2.0, tp=8.0), 24, seed=2)
    t = np.linspace(0.0, 40.0, 81)
    eta = sea.elevation(t)
    heave = sea.ship_motion(_unit_table("heave", 1.0, 0.0))
    np.testing.assert_allclose([heave.state(v).position[1] for v in t], eta, atol=1e-12)
    # a 90 degree lead and gain 0.5 on roll: 0.5 sum a cos(w t + phi + pi/2) = -0.5 sum a sin(w t + phi)
    omega, amplitude, phase = sea.components
    roll = sea.ship_motion(_unit_table("roll", 0.5, 90.0))
    expected = -0.5 * np.sin(np.multiply.outer(t, omega) + phase) @ amplitude
    np.testing.assert_allclose([roll.state(v).angle for v in t], expected, atol=1e-12)
    assert all(roll.state(v).position[1] == 0.0 for v in t[:5])


def test_default_rao_table_follows_its_documented_model():
    # docs/sweep.md: deep water, attenuation exp(-k d), d = 3 m; sway follows the surface particle; heave and
    # roll are 1-DOF oscillators (T = 7 s, zeta = 0.4; T = 11 s, zeta = 0.1) driven by the elevation and slope.
    table = ResponseTable.default()
    omega = table.omega
    k = omega**2 / GRAVITY
    decay = np.exp(-3.0 * k)

    def oscillator(period: float, zeta: float) -> np.ndarray:
        r = omega * period / (2.0 * math.pi)
        return 1.0 / (1.0 - r**2 + 2j * zeta * r)

    model = {"y": decay * np.exp(-0.5j * math.pi), "z": -decay * oscillator(7.0, 0.40),
             "psi": 1j * k * decay * oscillator(11.0, 0.10)}
    for axis, response in model.items():
        np.testing.assert_allclose(table.amplitude[axis], np.abs(response), rtol=1e-5, atol=1e-12)
        lead = np.angle(np.exp(1j * table.phase[axis]) / response)
        assert np.max(np.abs(lead)) < 1e-5, axis
    # long waves: the ship rides the surface (heave down = -eta, sway = the particle's, roll = -slope)
    assert table.amplitude["z"][0] == pytest.approx(1.0, abs=0.01)
    assert table.omega[0] <= 0.1 and table.omega[-1] >= 6.0


def test_rao_table_from_csv_and_its_errors(tmp_path):
    good = tmp_path / "rao.csv"
    good.write_text("# my ship\n" + ",".join(RAO_COLUMNS) + "\n0.1,1,-90,1,180,0.1,90\n3.0,0.2,-90,0.1,30,0.5,0\n")
    table = ResponseTable.from_csv(good)
    assert table.amplitude["psi"][1] == pytest.approx(math.radians(0.5))
    missing = tmp_path / "missing.csv"
    missing.write_text("omega_rad_s,sway_m_per_m\n0.1,1\n0.2,1\n")
    with pytest.raises(ConfigError, match=r"missing.csv: missing column\(s\) sway_phase_deg"):
        ResponseTable.from_csv(missing)
    text = tmp_path / "text.csv"
    text.write_text(",".join(RAO_COLUMNS) + "\n0.1,1,-90,1,180,x,90\n0.2,1,-90,1,180,0.1,90\n")
    with pytest.raises(ConfigError, match="text.csv: data row 1"):
        ResponseTable.from_csv(text)
    with pytest.raises(ConfigError, match=r"covers 0.1 to 3 rad/s"):
        sea_state_motion("jonswap", 1.0, 3.0, rao=good)   # T_p = 3 s puts components above 3 rad/s


def test_scenario_keys_of_a_sea_state():
    config = load_config("crane-reduced", SEA)
    assert config.ship.y == config.ship.z == config.ship.psi == []   # the sea state replaces the sinusoids
    with pytest.raises(ConfigError, match=r"--set ship.hs: ship.hs: a sea-state setting needs ship.spectrum"):
        load_config("crane-reduced", {"ship.hs": 2.0}, labels={"ship.hs": "--set ship.hs"})
    with pytest.raises(ConfigError, match=r"ship.tp: required with ship.spectrum = 'jonswap'"):
        load_config("crane-reduced", {"ship.spectrum": "jonswap", "ship.hs": 2.0})
    with pytest.raises(ConfigError, match=r"ship.spectrum: a sea state and a recorded motion"):
        load_config("crane-reduced", {**SEA, "ship.csv": "ship.csv"})
    with pytest.raises(ConfigError, match=r"ship.gamma: the Pierson-Moskowitz spectrum has gamma = 1"):
        load_config("crane-reduced", {**SEA, "ship.spectrum": "pierson-moskowitz", "ship.gamma": 3.3})
    with pytest.raises(ConfigError, match=r"ship.components: must be >= 1"):
        load_config("crane-reduced", {**SEA, "ship.components": 0})


def test_rao_outside_the_sea_state_is_named_at_build(tmp_path):
    short = tmp_path / "short.csv"
    short.write_text(",".join(RAO_COLUMNS) + "\n0.5,1,-90,1,180,0.1,90\n1.0,1,-90,1,180,0.1,90\n")
    config = load_config("crane-reduced", {**SEA, "ship.rao": str(short)})
    with pytest.raises(ConfigError, match=r"^ship.rao: .*short.csv covers 0.5 to 1 rad/s"):
        build_scenario(config)


def test_closed_loop_in_a_sea_state_uses_the_computed_bound_of_its_components():
    config = load_config("crane-reduced", {**SEA, "simulation.duration": 0.2})
    scenario = build_scenario(config)
    components = scenario.plant.ship.components
    assert [len(components[a]) for a in ("y", "z", "psi")] == [32, 32, 32]
    # the computed bound (triangle inequality over the components) is what the controller got
    bound = scenario.controller.ship_bounds
    assert bound.accel_z == pytest.approx(sum(a * w**2 for a, w, _ in components["z"]))
    result = run_closed_loop(scenario)
    assert result.completed and result.summary["ticks_below_t_min_after_transient"] == 0
