"""Irregular seas: a wave spectrum realised as a sum of sinusoids, mapped to the ship's motion by RAOs.

The sea at frame A's origin is long-crested (beam seas, waves travelling
along +y of frame A) and described by its one-sided spectrum ``S(omega)``
(m^2 s/rad):

JONSWAP (DNV-RP-C205, sec. 3.5.5)
    ``S(omega) = C omega^-5 exp(-5/4 (omega_p / omega)^4) gamma^r``,
    ``r = exp(-(omega - omega_p)^2 / (2 sigma^2 omega_p^2))``, ``sigma = 0.07``
    for ``omega <= omega_p`` and 0.09 above, ``omega_p = 2 pi / T_p``;
Pierson-Moskowitz
    the same with ``gamma = 1``.

``C`` is fixed by ``4 sqrt(m0) = H_s`` exactly (``m0`` the integral of ``S``,
computed here), where DNV's ``C = 5/16 H_s^2 omega_p^4 (1 - 0.287 ln gamma)``
is an approximation of the same normalisation (within 0.3 % for
``1 <= gamma <= 5``, 1.8 % at ``gamma = 7``; the tests compare them).

**Realisation** (:class:`SeaState`): ``eta(t) = sum_i a_i cos(omega_i t + phi_i)``
with phases ``phi_i`` drawn uniformly in ``[0, 2 pi)`` from a seed (numpy's
``default_rng``) and deterministic amplitudes, on ``n`` frequencies chosen by

``"equal-energy"`` (default)
    bins of equal energy ``m0 / n`` cover ``(0, inf)``; component ``i`` sits at
    the frequency where the cumulative energy is ``(i + 1/2) / n`` of ``m0``
    and has ``a_i = sqrt(2 m0 / n)``, so the realised ``m0 = sum a_i^2 / 2``
    is exact.  The frequencies are not commensurate: the record does not repeat.
``"equal-spacing"``
    ``n`` bins of width ``d_omega`` between the frequencies below and above
    which ``EQUAL_SPACING_TAIL`` of the energy lies; ``omega_i`` at the bin
    centres, ``a_i = sqrt(2 S(omega_i) d_omega)``.  The record repeats after
    ``2 pi / d_omega`` s.

**Ship response** (:class:`ResponseTable`): each wave component drives sway
``y``, heave ``z`` and roll ``psi`` of frame A through the response amplitude
operator of that axis, ``x(t) = sum_i |H(omega_i)| a_i cos(omega_i t + phi_i +
arg H(omega_i))``: linear, frequency by frequency, amplitude and phase
interpolated linearly between the table's rows.  Axes and signs are frame A's
(y starboard, z down, psi about the forward axis, starboard down positive);
phases lead the wave elevation at frame A's origin.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import cumulative_simpson, quad

from taut.errors import ConfigError
from taut.io import packaged_path
from taut.robots.ship import AXES, ShipMotion
from taut.typing import FloatArray

#: Standard gravity, m/s^2 (deep-water dispersion omega^2 = g k).
GRAVITY = 9.80665

SPECTRA = ("jonswap", "pierson-moskowitz")
BINS = ("equal-energy", "equal-spacing")

#: JONSWAP's default peak enhancement (DNV-RP-C205; the North Sea mean of the JONSWAP experiment).
DEFAULT_GAMMA = 3.3

#: Sinusoids of a realised sea state unless asked otherwise.
DEFAULT_COMPONENTS = 32

#: Share of m0 left out below and above the frequency range of equal-spacing bins (each side).
EQUAL_SPACING_TAIL = 0.005

#: The packaged illustrative RAO table (docs/sweep.md, "The default RAO table").
DEFAULT_RAO = "rao_illustrative_beam_seas.csv"

#: Columns of an RAO table: frequency, then amplitude and phase per axis of frame A.
RAO_COLUMNS = ("omega_rad_s", "sway_m_per_m", "sway_phase_deg", "heave_m_per_m", "heave_phase_deg",
               "roll_deg_per_m", "roll_phase_deg")

#: Each RAO axis: (column of its amplitude, its phase, factor to SI units per m of wave amplitude).
_RAO_AXES = {"y": ("sway_m_per_m", "sway_phase_deg", 1.0), "z": ("heave_m_per_m", "heave_phase_deg", 1.0),
             "psi": ("roll_deg_per_m", "roll_phase_deg", math.pi / 180.0)}

# The spectrum is tabulated on omega_p * [_TABLE_LOW, _TABLE_HIGH]: below, S < 1e-130 of its peak; above, the
# omega^-5 tail holds about 1e-6 of m0 and is added in closed form.
_TABLE_LOW, _TABLE_HIGH, _TABLE_POINTS = 0.25, 30.0, 6001


def _finite_positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class WaveSpectrum:
    """A JONSWAP spectrum (``gamma = 1``: Pierson-Moskowitz) of significant height ``hs`` and peak period ``tp``.

    Parameters
    ----------
    hs : float
        Significant wave height ``H_s = 4 sqrt(m0)``, m.
    tp : float
        Peak period, s.
    gamma : float
        Peak enhancement factor, >= 1 (DNV-RP-C205 gives 1 to 7 as its range).

    Raises
    ------
    ConfigError
        If a parameter is not finite, ``hs`` or ``tp`` is not > 0, or ``gamma < 1``.
    """

    hs: float
    tp: float
    gamma: float = DEFAULT_GAMMA

    def __post_init__(self) -> None:
        object.__setattr__(self, "hs", _finite_positive("hs", self.hs))
        object.__setattr__(self, "tp", _finite_positive("tp", self.tp))
        if not (isinstance(self.gamma, (int, float)) and math.isfinite(self.gamma) and self.gamma >= 1.0):
            raise ConfigError(f"gamma must be a finite number >= 1, got {self.gamma!r}")
        object.__setattr__(self, "gamma", float(self.gamma))

    @classmethod
    def pierson_moskowitz(cls, hs: float, tp: float) -> WaveSpectrum:
        """The Pierson-Moskowitz spectrum (fully developed sea), JONSWAP with ``gamma = 1``.

        Parameters
        ----------
        hs : float
            Significant wave height, m.
        tp : float
            Peak period, s.

        Returns
        -------
        WaveSpectrum
        """
        return cls(hs, tp, 1.0)

    @property
    def omega_peak(self) -> float:
        """``2 pi / T_p``, rad/s."""
        return 2.0 * math.pi / self.tp

    @property
    def m0(self) -> float:
        """Zeroth moment (variance of the elevation), ``(H_s / 4)^2``, m^2."""
        return (self.hs / 4.0) ** 2

    def _shape(self, omega: FloatArray) -> FloatArray:
        """The spectrum up to its constant, ``omega^-5 exp(-5/4 (omega_p/omega)^4) gamma^r`` (0 at omega <= 0)."""
        omega = np.asarray(omega, dtype=float)
        wp = self.omega_peak
        out = np.zeros_like(omega)
        positive = omega > 0
        w = omega[positive]
        sigma = np.where(w <= wp, 0.07, 0.09)
        r = np.exp(-((w - wp) ** 2) / (2.0 * sigma**2 * wp**2))
        # in log form: omega^-5 overflows where exp(-5/4 (wp/w)^4) underflows, at small omega
        out[positive] = np.exp(-5.0 * np.log(w) - 1.25 * (wp / w) ** 4 + r * math.log(self.gamma))
        return out

    @cached_property
    def _integral_of_shape(self) -> float:
        wp = self.omega_peak
        parts = [quad(lambda w: float(self._shape(np.array([w]))[0]), a, b, limit=200, epsabs=0.0, epsrel=1e-12)[0]
                 for a, b in ((0.0, wp), (wp, 3.0 * wp))]
        # Above 3 omega_p the peak factor is 1 to 1e-160 and the tail is omega^-5 exp(-5/4 (wp/w)^4), in closed form:
        # the integral from x to inf of w^-5 exp(-c w^-4) dw is (1 - exp(-c x^-4)) / (4 c), c = 5/4 wp^4.
        c = 1.25 * wp**4
        return float(sum(parts) + (1.0 - math.exp(-c * (3.0 * wp) ** -4)) / (4.0 * c))

    def density(self, omega: ArrayLike) -> FloatArray:
        """``S(omega)``, m^2 s/rad, normalised so that its integral is ``(H_s / 4)^2`` exactly.

        Parameters
        ----------
        omega : array_like
            Wave frequencies, rad/s.

        Returns
        -------
        ndarray
        """
        return self.m0 * self._shape(np.asarray(omega, dtype=float)) / self._integral_of_shape

    @cached_property
    def _cumulative_table(self) -> tuple[FloatArray, FloatArray]:
        wp = self.omega_peak
        omega = wp * np.geomspace(_TABLE_LOW, _TABLE_HIGH, _TABLE_POINTS)
        energy = cumulative_simpson(self._shape(omega), x=omega, initial=0.0)
        c = 1.25 * wp**4
        tail = (1.0 - math.exp(-c * omega[-1] ** -4)) / (4.0 * c)
        return omega, energy / (energy[-1] + tail)

    def cumulative(self, omega: ArrayLike) -> FloatArray:
        """Share of ``m0`` below ``omega`` (0 to 1).

        Parameters
        ----------
        omega : array_like
            Wave frequencies, rad/s.

        Returns
        -------
        ndarray
        """
        table_omega, table_share = self._cumulative_table
        return np.interp(np.asarray(omega, dtype=float), table_omega, table_share, left=0.0, right=1.0)

    def quantile(self, share: ArrayLike) -> FloatArray:
        """The frequency (rad/s) below which ``share`` of ``m0`` lies, for ``0 < share < 1``.

        Parameters
        ----------
        share : array_like
            Shares of ``m0``, in (0, 1).

        Returns
        -------
        ndarray
        """
        share = np.asarray(share, dtype=float)
        if np.any((share <= 0.0) | (share >= 1.0)):
            raise ConfigError("share: energy shares must lie strictly between 0 and 1")
        table_omega, table_share = self._cumulative_table
        if np.any(share >= table_share[-1]):
            raise ConfigError(f"energy share above {table_share[-1]:.7f} is beyond the tabulated range "
                              f"({_TABLE_HIGH:g} omega_p)")
        return np.interp(share, table_share, table_omega)


def discretise(spectrum: WaveSpectrum, n_components: int,
               bins: Literal["equal-energy", "equal-spacing"] = "equal-energy") -> tuple[FloatArray, FloatArray]:
    """Frequencies (rad/s) and amplitudes (m) of ``n_components`` sinusoids standing for ``spectrum``.

    See the module docstring for the two binnings.

    Parameters
    ----------
    spectrum : WaveSpectrum
        The spectrum.
    n_components : int
        Sinusoids, >= 1.
    bins : {"equal-energy", "equal-spacing"}
        The binning.

    Returns
    -------
    omega, amplitude : ndarray
        (n_components,) each, rad/s and m.

    Raises
    ------
    ConfigError
        If ``n_components < 1`` or ``bins`` is unknown.
    """
    if isinstance(n_components, bool) or not isinstance(n_components, int) or n_components < 1:
        raise ConfigError(f"n_components must be an integer >= 1, got {n_components!r}")
    if bins == "equal-energy":
        omega = spectrum.quantile((np.arange(n_components) + 0.5) / n_components)
        return omega, np.full(n_components, math.sqrt(2.0 * spectrum.m0 / n_components))
    if bins == "equal-spacing":
        low, high = spectrum.quantile([EQUAL_SPACING_TAIL, 1.0 - EQUAL_SPACING_TAIL])
        width = (high - low) / n_components
        omega = low + (np.arange(n_components) + 0.5) * width
        return omega, np.sqrt(2.0 * spectrum.density(omega) * width)
    raise ConfigError(f"bins must be one of {', '.join(BINS)}, got {bins!r}")


@dataclass(frozen=True, eq=False)
class ResponseTable:
    """Response amplitude operators of frame A's sway, heave and roll, per unit wave amplitude.

    Parameters
    ----------
    omega : (K,) array
        Wave frequencies, rad/s, strictly increasing.
    amplitude : dict axis -> (K,) array
        ``|H|`` per axis of :data:`~taut.robots.ship.AXES`: m/m for ``y`` and ``z``, rad/m for ``psi``.
    phase : dict axis -> (K,) array
        ``arg H``, rad, unwrapped along ``omega`` (lead on the elevation, cosine convention).
    source : str
        Where the table came from, for messages.
    """

    omega: FloatArray
    amplitude: dict[str, FloatArray]
    phase: dict[str, FloatArray]
    source: str = "RAO table"

    @classmethod
    def default(cls) -> ResponseTable:
        """The packaged table of an illustrative ship in beam seas (not a measured one; docs/sweep.md)."""
        return cls.from_csv(packaged_path("data", DEFAULT_RAO))

    @classmethod
    def from_csv(cls, path: str | Path) -> ResponseTable:
        """A table with the header :data:`RAO_COLUMNS` (any order; lines starting with ``#`` are comments).

        Parameters
        ----------
        path : str or Path
            The CSV file (degrees and per-m amplitudes, as the column names say).

        Returns
        -------
        ResponseTable

        Raises
        ------
        ConfigError
            Missing columns, a non-numeric or non-finite entry, fewer than 2 rows, frequencies not
            strictly increasing and > 0, or negative amplitudes; the message names the file.
        """
        path = Path(path)
        try:
            lines = [line for line in path.read_text(encoding="utf-8").splitlines()
                     if line.strip() and not line.lstrip().startswith("#")]
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not UTF-8 text") from None
        except OSError as error:
            raise ConfigError(f"{path}: cannot read: {error.strerror}") from None
        reader = csv.DictReader(lines)
        missing = [name for name in RAO_COLUMNS if name not in (reader.fieldnames or ())]
        if missing:
            raise ConfigError(f"{path}: missing column(s) {', '.join(missing)}; expected {','.join(RAO_COLUMNS)}")
        rows = []
        for number, row in enumerate(reader, start=2):
            try:
                values = [float(row[name]) for name in RAO_COLUMNS]
            except (TypeError, ValueError):
                raise ConfigError(f"{path}: data row {number - 1}: expected numbers in every column") from None
            if not all(math.isfinite(v) for v in values):
                raise ConfigError(f"{path}: data row {number - 1}: entries must be finite")
            rows.append(values)
        data = np.array(rows, dtype=float).reshape(-1, len(RAO_COLUMNS))
        return cls.from_arrays(data[:, 0], {axis: data[:, RAO_COLUMNS.index(amp)] * scale
                                            for axis, (amp, _, scale) in _RAO_AXES.items()},
                               {axis: np.radians(data[:, RAO_COLUMNS.index(ph)])
                                for axis, (_, ph, _) in _RAO_AXES.items()}, source=str(path))

    @classmethod
    def from_arrays(cls, omega: ArrayLike, amplitude: dict[str, ArrayLike], phase: dict[str, ArrayLike],
                    source: str = "RAO table") -> ResponseTable:
        """A table from arrays in SI units (rad/s; m/m, m/m, rad/m; phases in rad).

        Parameters
        ----------
        omega : array_like
            (K,) frequencies, rad/s, strictly increasing and > 0.
        amplitude : dict
            Axis (``y``, ``z``, ``psi``) -> (K,) ``|H|``, m/m or rad/m.
        phase : dict
            Axis -> (K,) ``arg H``, rad.
        source : str
            Where the table came from, for messages.

        Returns
        -------
        ResponseTable

        Raises
        ------
        ConfigError
            As :meth:`from_csv`.
        """
        omega = np.asarray(omega, dtype=float)
        if omega.ndim != 1 or omega.size < 2:
            raise ConfigError(f"{source}: needs at least 2 frequencies")
        if not (np.all(np.isfinite(omega)) and omega[0] > 0 and np.all(np.diff(omega) > 0)):
            raise ConfigError(f"{source}: frequencies must be finite, > 0 and strictly increasing")
        amplitudes, phases = {}, {}
        for axis in AXES:
            amp = np.asarray(amplitude[axis], dtype=float)
            ph = np.asarray(phase[axis], dtype=float)
            if amp.shape != omega.shape or ph.shape != omega.shape:
                raise ConfigError(f"{source}: axis {axis}: need one amplitude and one phase per frequency")
            if not (np.all(np.isfinite(amp)) and np.all(np.isfinite(ph))):
                raise ConfigError(f"{source}: axis {axis}: entries must be finite")
            if np.any(amp < 0):
                raise ConfigError(f"{source}: axis {axis}: amplitudes must be >= 0")
            amplitudes[axis], phases[axis] = amp, np.unwrap(ph)
        return cls(omega, amplitudes, phases, source)

    def response(self, omega: ArrayLike) -> dict[str, tuple[FloatArray, FloatArray]]:
        """``(|H|, arg H)`` per axis at ``omega`` (rad/s), interpolated linearly.

        Parameters
        ----------
        omega : array_like
            Wave frequencies, rad/s.

        Returns
        -------
        dict
            Axis -> ``(amplitude, phase)``, m/m or rad/m and rad.

        Raises
        ------
        ConfigError
            If a frequency lies outside the table (no extrapolation).
        """
        omega = np.asarray(omega, dtype=float)
        low, high = float(self.omega[0]), float(self.omega[-1])
        if omega.size and (omega.min() < low or omega.max() > high):
            raise ConfigError(f"{self.source} covers {low:g} to {high:g} rad/s; the sea state has components "
                              f"from {omega.min():.4g} to {omega.max():.4g} rad/s")
        return {axis: (np.interp(omega, self.omega, self.amplitude[axis]),
                       np.interp(omega, self.omega, self.phase[axis])) for axis in AXES}


@dataclass(frozen=True)
class SeaState:
    """One realisation of a spectrum: ``n_components`` sinusoids with phases from ``seed``.

    Parameters
    ----------
    spectrum : WaveSpectrum
    n_components : int
        Sinusoids of the realisation.
    bins : {"equal-energy", "equal-spacing"}
        The frequency discretisation (module docstring).
    seed : int
        Seed of the phases (numpy ``default_rng``): the same seed gives the same motion.
    """

    spectrum: WaveSpectrum
    n_components: int = DEFAULT_COMPONENTS
    bins: Literal["equal-energy", "equal-spacing"] = "equal-energy"
    seed: int = 0
    _components: tuple[FloatArray, FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be an integer >= 0, got {self.seed!r}")
        omega, amplitude = discretise(self.spectrum, self.n_components, self.bins)
        phase = np.random.default_rng(self.seed).uniform(0.0, 2.0 * math.pi, self.n_components)
        object.__setattr__(self, "_components", (omega, amplitude, phase))

    @property
    def components(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(omega rad/s, amplitude m, phase rad)`` of ``eta(t) = sum a cos(omega t + phase)`` (copies)."""
        omega, amplitude, phase = self._components
        return omega.copy(), amplitude.copy(), phase.copy()

    def elevation(self, t: ArrayLike) -> FloatArray:
        """Wave elevation at frame A's origin (m, up) at the times ``t`` (s).

        Parameters
        ----------
        t : array_like
            Times, s.

        Returns
        -------
        ndarray
        """
        t = np.asarray(t, dtype=float)
        omega, amplitude, phase = self._components
        return np.cos(np.multiply.outer(t, omega) + phase) @ amplitude

    def ship_motion(self, rao: ResponseTable | None = None) -> ShipMotion:
        """Frame A's motion: every wave component through the RAO of each axis (default: the packaged table).

        Parameters
        ----------
        rao : ResponseTable, optional
            The ship's response (default: the packaged illustrative beam-seas table).

        Returns
        -------
        ShipMotion

        Raises
        ------
        ConfigError
            If a component's frequency lies outside the RAO table.
        """
        rao = ResponseTable.default() if rao is None else rao
        omega, amplitude, phase = self._components
        response = rao.response(omega)
        per_axis = {}
        for axis, (gain, lead) in response.items():
            # a |H| cos(w t + phi + arg H) = a |H| sin(w t + phi + arg H + pi/2), the sine form of ShipMotion.
            sine_phase = np.mod(phase + lead + 0.5 * math.pi, 2.0 * math.pi)
            per_axis[axis] = [(float(a), float(w), float(p)) for a, w, p in zip(amplitude * gain, omega, sine_phase)]
        return ShipMotion.sinusoids(**per_axis)


def sea_state_motion(spectrum: Literal["jonswap", "pierson-moskowitz"], hs: float, tp: float, *,
                     gamma: float | None = None, seed: int | None = None, components: int | None = None,
                     bins: Literal["equal-energy", "equal-spacing"] | None = None,
                     rao: str | Path | None = None) -> ShipMotion:
    """Frame A's motion in a sea state: the settings of a scenario's ``[ship]`` table, None for the defaults.

    Parameters
    ----------
    spectrum : {"jonswap", "pierson-moskowitz"}
    hs : float
        Significant wave height, m.
    tp : float
        Peak period, s.
    gamma : float, optional
        JONSWAP peak enhancement (default :data:`DEFAULT_GAMMA`; 1 for Pierson-Moskowitz).
    seed : int, optional
        Seed of the phases (default 0).
    components : int, optional
        Sinusoids (default :data:`DEFAULT_COMPONENTS`).
    bins : {"equal-energy", "equal-spacing"}, optional
        Frequency discretisation (default equal-energy).
    rao : path, optional
        An RAO table CSV (:meth:`ResponseTable.from_csv`); default: the packaged illustrative ship.

    Raises
    ------
    ConfigError
        A bad setting, an unreadable RAO table, or sea-state frequencies outside the table.
    """
    if spectrum not in SPECTRA:
        raise ConfigError(f"spectrum must be one of {', '.join(SPECTRA)}, got {spectrum!r}")
    if spectrum == "pierson-moskowitz":
        if gamma not in (None, 1.0):
            raise ConfigError(f"the Pierson-Moskowitz spectrum has gamma = 1, got {gamma!r}")
        gamma = 1.0
    sea = SeaState(WaveSpectrum(hs, tp, DEFAULT_GAMMA if gamma is None else gamma),
                   DEFAULT_COMPONENTS if components is None else components,
                   "equal-energy" if bins is None else bins, 0 if seed is None else seed)
    return sea.ship_motion(None if rao is None else ResponseTable.from_csv(rao))
