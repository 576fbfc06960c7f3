"""Motion of the ship frame A in the inertial frame N: ``X_A(t) = (y_A, z_A, psi_A)``.

A :class:`ShipMotion` holds one signal per axis and returns the full
:class:`ShipState` (position, velocity, acceleration) at any time.  Signals
are sums of sinusoids (the paper's ``0.05 sin(0.5 pi t)`` on every axis by
default, section 4, or the realisation of a wave spectrum,
:mod:`taut.robots.sea_state`), or a recorded time series interpolated by a
cubic spline so that velocity and acceleration exist.  Units: m, rad, s; frame
N with ``z`` down, like frame A.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from taut.errors import ConfigError, RobotModelError
from taut.jit import kernel
from taut.typing import FloatArray, IntArray

AXES = ("y", "z", "psi")


@dataclass(frozen=True)
class ShipState:
    """Kinematic state of frame A relative to N at one instant.

    Parameters
    ----------
    position : ndarray
        ``(y_A, z_A)`` of the origin of A in N, m.
    angle : float
        ``psi_A``, rad.
    velocity : ndarray
        Time derivative of ``position`` in N, m/s.
    angular_velocity : float
        ``dpsi_A/dt``, rad/s.
    acceleration : ndarray
        Second time derivative of ``position`` in N, m/s^2.
    angular_acceleration : float
        ``d2psi_A/dt2``, rad/s^2.
    """

    position: FloatArray
    angle: float
    velocity: FloatArray
    angular_velocity: float
    acceleration: FloatArray
    angular_acceleration: float

    @classmethod
    def still(cls) -> ShipState:
        """Frame A coincident with N and at rest."""
        zero = np.zeros(2)
        return cls(zero, 0.0, zero, 0.0, zero, 0.0)


class AxisSignal(Protocol):
    """One axis of the ship motion: value and first two derivatives at time ``t``.

    The signals taut builds (:class:`SinusoidSignal`, :class:`SplineSignal`) derive from it; the first takes
    the documentation of ``evaluate`` from here, the second adds the error it raises outside its record. Any
    object with such a method is one.
    """

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """Value and first two time derivatives at time ``t``.

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        value, rate, acceleration : float
            m, m/s, m/s^2 (rad, rad/s, rad/s^2 for ``psi``).
        """
        ...


@dataclass(frozen=True)
class Sinusoid:
    """``amplitude * sin(omega * t + phase)``.

    Parameters
    ----------
    amplitude : float
        m or rad.
    omega : float
        rad/s.
    phase : float
        rad.

    Raises
    ------
    ConfigError
        A value that is not a finite number.
    """

    amplitude: float
    omega: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"sinusoid {name} must be a finite number, got {value!r}")


@kernel("f1 f1 f1 f")
def sum_of_sinusoids(amplitude: FloatArray, omega: FloatArray, phase: FloatArray,
                     t: float) -> tuple[float, float, float]:
    """Value and first two time derivatives of ``sum_j amplitude_j sin(omega_j t + phase_j)`` at ``t``.

    A compiled kernel: a sea state is tens of sinusoids per axis, evaluated
    at every Runge-Kutta stage of every tick.

    Parameters
    ----------
    amplitude : ndarray
        (J,) m or rad.
    omega : ndarray
        (J,) rad/s.
    phase : ndarray
        (J,) rad.
    t : float
        s.

    Returns
    -------
    value, rate, acceleration : float
    """
    value = velocity = acceleration = 0.0
    for j in range(amplitude.shape[0]):
        angle = omega[j] * t + phase[j]
        sine = math.sin(angle)
        value += amplitude[j] * sine
        velocity += amplitude[j] * omega[j] * math.cos(angle)
        acceleration -= amplitude[j] * omega[j] ** 2 * sine
    return value, velocity, acceleration


@kernel("f1 f1 f1 i1 f w2")
def sums_of_sinusoids(amplitude: FloatArray, omega: FloatArray, phase: FloatArray, starts: IntArray,
                      t: float, out: FloatArray) -> None:
    """:func:`sum_of_sinusoids` of several axes at once into ``out`` (3, n_axes): rows value, rate, acceleration.

    Axis ``a`` is the sum over the components ``starts[a]`` to ``starts[a + 1] - 1``
    of the concatenated ``amplitude``, ``omega``, ``phase``.

    Parameters
    ----------
    amplitude, omega, phase : (n_components,) arrays
        Of every axis's sinusoids, axis after axis (m or rad, rad/s, rad).
    starts : (n_axes + 1,) integer array
        Where each axis's components start, and their total.
    t : float
        s.
    out : (3, n_axes) array
        Overwritten.
    """
    for a in range(starts.shape[0] - 1):
        first, last = starts[a], starts[a + 1]
        out[0, a], out[1, a], out[2, a] = sum_of_sinusoids(amplitude[first:last], omega[first:last],
                                                            phase[first:last], t)


@dataclass(frozen=True)
class SinusoidSignal(AxisSignal):
    """A sum of sinusoids (an empty sum is a motionless axis).

    Parameters
    ----------
    components : tuple of Sinusoid
        The terms.
    """

    components: tuple[Sinusoid, ...] = ()
    #: The components as the kernel's arrays (amplitudes, omegas, phases), built once.
    columns: tuple[FloatArray, FloatArray, FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        table = np.array([(s.amplitude, s.omega, s.phase) for s in self.components], dtype=float).reshape(-1, 3)
        amplitude, omega, phase = (np.ascontiguousarray(table[:, k]) for k in range(3))
        object.__setattr__(self, "columns", (amplitude, omega, phase))

    def evaluate(self, t: float) -> tuple[float, float, float]:
        amplitude, omega, phase = self.columns
        return sum_of_sinusoids(amplitude, omega, phase, float(t))


def sinusoid_signal(name: str, parts: Sequence[Sequence[float]]) -> SinusoidSignal:
    """The sum of the sinusoids ``parts``, each ``(amplitude, omega[, phase])``; errors name ``name``.

    Parameters
    ----------
    name : str
        The axis' name, for messages.
    parts : sequence of sequence of float
        ``(amplitude, omega[, phase])`` each: m or rad, rad/s, rad.

    Returns
    -------
    SinusoidSignal

    Raises
    ------
    ConfigError
        A part of another length, or a value that is not finite.
    """
    components = []
    for part in parts:
        if len(part) not in (2, 3):
            raise ConfigError(f"{name}: each sinusoid is (amplitude, omega[, phase]), got {part!r}")
        components.append(Sinusoid(*(float(v) for v in part)))
    return SinusoidSignal(tuple(components))


class SplineSignal(AxisSignal):
    """A recorded axis, interpolated by a C2 cubic spline (natural ends); outside the record it errs.

    Parameters
    ----------
    times : array_like
        (K,) s, strictly increasing, K >= 4.
    values : array_like
        (K,) m or rad.
    name : str
        The axis' name, for messages.

    Raises
    ------
    ConfigError
        Shapes that do not match, fewer than 4 samples, non-finite values, or
        times not strictly increasing.
    """

    def __init__(self, times: ArrayLike, values: ArrayLike, name: str = "signal") -> None:
        times = np.asarray(times, dtype=float)
        values = np.asarray(values, dtype=float)
        if times.ndim != 1 or times.shape != values.shape or times.size < 4:
            raise ConfigError(f"{name}: need matching 1-D times and values with at least 4 samples")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(values))):
            raise ConfigError(f"{name}: times and values must be finite")
        if np.any(np.diff(times) <= 0):
            raise ConfigError(f"{name}: times must be strictly increasing")
        self.name = name
        self.t_start, self.t_end = float(times[0]), float(times[-1])
        self._spline = CubicSpline(times, values, bc_type="natural")

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """The spline and its first two time derivatives at time ``t``.

        Parameters
        ----------
        t : float
            s, within the record.

        Returns
        -------
        value, rate, acceleration : float
            m, m/s, m/s^2 (rad, rad/s, rad/s^2 for ``psi``).

        Raises
        ------
        ConfigError
            ``t`` outside the record (the message names the axis and the record's span).
        """
        if not self.t_start <= t <= self.t_end:
            raise ConfigError(f"{self.name}: t = {t} s is outside the record [{self.t_start}, {self.t_end}] s")
        return float(self._spline(t)), float(self._spline(t, 1)), float(self._spline(t, 2))


class ShipMotion:
    """The motion ``X_A(t)`` of the ship frame, one signal per axis ``y``, ``z``, ``psi``.

    Use the constructors: :meth:`paper`, :meth:`sinusoids`, :meth:`from_csv`,
    :meth:`from_samples`, :meth:`still`.

    Parameters
    ----------
    y, z : AxisSignal
        Position of the origin of A in N, m.
    psi : AxisSignal
        Orientation of A, rad.
    """

    def __init__(self, y: AxisSignal, z: AxisSignal, psi: AxisSignal) -> None:
        self.signals = {"y": y, "z": z, "psi": psi}
        # When every axis is a sum of sinusoids, their components concatenated for one kernel call per instant
        # (the plant asks for the state at every Runge-Kutta stage).
        self._sinusoids: tuple[FloatArray, FloatArray, FloatArray, IntArray] | None = None
        sinusoids = [signal for signal in (y, z, psi) if isinstance(signal, SinusoidSignal)]
        if len(sinusoids) == len(AXES):
            amplitude, omega, phase = (np.concatenate([signal.columns[k] for signal in sinusoids]) for k in range(3))
            starts = np.cumsum([0, *(len(signal.components) for signal in sinusoids)]).astype(np.int64)
            self._sinusoids = (amplitude, omega, phase, starts)

    @classmethod
    def still(cls) -> ShipMotion:
        """Frame A fixed in N."""
        return cls(SinusoidSignal(), SinusoidSignal(), SinusoidSignal())

    @classmethod
    def paper(cls, amplitude: float = 0.05, omega: float = 0.5 * math.pi) -> ShipMotion:
        """The paper's ``X_A = 0.05 sin(0.5 pi t) [1, 1, 1]`` (m, m, rad), section 4.

        Parameters
        ----------
        amplitude : float
            m on ``y`` and ``z``, rad on ``psi``.
        omega : float
            rad/s.

        Returns
        -------
        ShipMotion
        """
        return cls.sinusoids(y=[(amplitude, omega)], z=[(amplitude, omega)], psi=[(amplitude, omega)])

    @classmethod
    def sinusoids(
        cls,
        y: Sequence[Sequence[float]] = (),
        z: Sequence[Sequence[float]] = (),
        psi: Sequence[Sequence[float]] = (),
    ) -> ShipMotion:
        """Sums of sinusoids per axis, each ``(amplitude, omega[, phase])`` (m or rad, rad/s, rad).

        Parameters
        ----------
        y, z, psi : sequence of sequence of float
            The sinusoids of each axis.

        Returns
        -------
        ShipMotion
        """
        return cls(*(sinusoid_signal(f"ship axis {axis}", parts) for axis, parts in zip(AXES, (y, z, psi))))

    @classmethod
    def from_samples(cls, times: ArrayLike, y: ArrayLike, z: ArrayLike, psi: ArrayLike) -> ShipMotion:
        """A recorded motion (s; m, m, rad), interpolated by cubic splines.

        Parameters
        ----------
        times : array_like
            (K,) s.
        y, z : array_like
            (K,) m.
        psi : array_like
            (K,) rad.

        Returns
        -------
        ShipMotion
        """
        return cls(*(SplineSignal(times, values, f"ship axis {axis}") for axis, values in zip(AXES, (y, z, psi))))

    @classmethod
    def from_csv(cls, path: str | Path) -> ShipMotion:
        """A recorded motion from a CSV file with header ``t,y,z,psi`` (s; m, m, rad), UTF-8.

        Parameters
        ----------
        path : str or Path
            The file.

        Returns
        -------
        ShipMotion

        Raises
        ------
        ConfigError
            Naming the file (and the line): not UTF-8, a column missing, a row
            with more or fewer fields than the header, a non-numeric entry, or
            samples the spline refuses (fewer than 4, non-finite, times not increasing).
        OSError
            The file cannot be read.
        """
        path = Path(path)
        columns = ("t", *AXES)
        rows: list[list[float]] = []
        with path.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            try:
                missing = set(columns) - set(reader.fieldnames or ())
                if missing:
                    raise ConfigError(f"{path}: missing column(s) {sorted(missing)}; expected header t,y,z,psi")
                for row in reader:
                    # DictReader files surplus fields under the key None and fills missing ones with None.
                    if None in row or None in row.values():
                        given = sum(value is not None for key, value in row.items() if key is not None)
                        given += len(row.get(None) or ())
                        raise ConfigError(f"{path}: line {reader.line_num}: {given} fields, the header has "
                                          f"{len(reader.fieldnames or ())}")
                    try:
                        rows.append([float(row[key]) for key in columns])
                    except ValueError as error:
                        raise ConfigError(f"{path}: line {reader.line_num}: non-numeric entry ({error})") from None
            except UnicodeDecodeError as error:
                raise ConfigError(f"{path}: not UTF-8 text ({error.reason} at byte {error.start})") from None
            except csv.Error as error:
                raise ConfigError(f"{path}: line {reader.line_num}: {error}") from None
        data = np.array(rows, dtype=float).reshape(-1, 4)
        return cls.from_samples(data[:, 0], data[:, 1], data[:, 2], data[:, 3])

    @property
    def components(self) -> dict[str, list[tuple[float, float, float]]]:
        """Per axis, the ``(amplitude, omega, phase)`` of each sinusoid (for the eq. 29 bound).

        Raises
        ------
        ConfigError
            If an axis is a recorded series (it has no sinusoid components).
        """
        out: dict[str, list[tuple[float, float, float]]] = {}
        for axis, signal in self.signals.items():
            if not isinstance(signal, SinusoidSignal):
                raise ConfigError(f"ship axis {axis} is a recorded series, it has no sinusoid components")
            out[axis] = [(s.amplitude, s.omega, s.phase) for s in signal.components]
        return out

    def state(self, t: float) -> ShipState:
        """Position, velocity and acceleration of frame A at time ``t`` (s).

        Parameters
        ----------
        t : float
            s.

        Returns
        -------
        ShipState

        Raises
        ------
        RobotModelError
            ``t`` is not finite.
        ConfigError
            ``t`` is outside a recorded signal.
        """
        t = float(t)
        if not math.isfinite(t):
            raise RobotModelError(f"t must be a finite time in s, got {t}")
        # rows value, rate, acceleration; columns y, z, psi
        if self._sinusoids is None:
            values = np.array([self.signals[axis].evaluate(t) for axis in AXES]).T.copy()
        else:
            values = np.empty((3, 3))
            sums_of_sinusoids(*self._sinusoids, t, values)
        return ShipState(
            position=values[0, :2],
            angle=float(values[0, 2]),
            velocity=values[1, :2],
            angular_velocity=float(values[1, 2]),
            acceleration=values[2, :2],
            angular_acceleration=float(values[2, 2]),
        )
