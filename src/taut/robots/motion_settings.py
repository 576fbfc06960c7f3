"""The ``[ship]`` and ``[base]`` tables of a scenario (:mod:`taut.config`): how a planar robot's frame A
(:class:`~taut.robots.ship.ShipMotion`) or a spatial robot's base frame
(:class:`~taut.robots.base_motion.BaseMotion`) moves in N.  Units are given per field."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from taut.errors import ConfigError
from taut.settings import SettingsTable

#: One sinusoid of a table: ``[amplitude, omega]`` or ``[amplitude, omega, phase]``.
SinusoidEntry = list[float]


def _check_sinusoids(value: list[SinusoidEntry]) -> list[SinusoidEntry]:
    for part in value:
        if len(part) not in (2, 3) or not all(math.isfinite(v) for v in part):
            raise ConfigError(f"each sinusoid is [amplitude, omega] or [amplitude, omega, phase] "
                             f"of finite numbers, got {part}")
    return value


#: Keys of the ``[ship]`` table that describe a sea state (they need ``spectrum``).
SEA_STATE_KEYS = ("hs", "tp", "gamma", "seed", "components", "bins", "rao")


class ShipConfig(SettingsTable):
    """Motion of a planar robot's frame A: sums of sinusoids per axis (none: still), a recorded CSV
    (t,y,z,psi), or a sea state.

    The paper's ship is ``[[0.05, 1.5707963267948966]]`` on each axis (section 4).  A sea state
    (``spectrum`` with ``hs`` and ``tp``, :mod:`taut.robots.sea_state`) replaces the sinusoids ``y``,
    ``z``, ``psi`` (they are emptied, whether the file or its base gave them); it excludes ``csv``.  A
    sea-state key without ``spectrum`` is an error, so that a sweep over ``ship.hs`` can never leave the
    motion silently unchanged.
    """

    y: list[SinusoidEntry] = Field(default_factory=list,
                                   description="[amplitude m, omega rad/s, phase rad] per sinusoid")
    z: list[SinusoidEntry] = Field(default_factory=list,
                                   description="[amplitude m, omega rad/s, phase rad] per sinusoid")
    psi: list[SinusoidEntry] = Field(default_factory=list, description="[amplitude rad, omega rad/s, phase rad]")
    csv: str | None = Field(None, description="recorded motion, relative to the scenario file")
    spectrum: Literal["jonswap", "pierson-moskowitz"] | None = Field(
        None, description="wave spectrum of an irregular sea, realised as a sum of sinusoids")
    hs: float | None = Field(None, gt=0.0, validate_default=True, description="significant wave height, m")
    tp: float | None = Field(None, gt=0.0, validate_default=True, description="peak period, s")
    gamma: float | None = Field(None, ge=1.0, validate_default=True,
                                description="JONSWAP peak enhancement (default 3.3)")
    seed: int | None = Field(None, ge=0, validate_default=True, description="seed of the random phases (default 0)")
    components: int | None = Field(None, ge=1, validate_default=True,
                                   description="sinusoids of the realisation (default 32)")
    bins: Literal["equal-energy", "equal-spacing"] | None = Field(
        None, validate_default=True, description="frequency discretisation (default equal-energy)")
    rao: str | None = Field(None, validate_default=True,
                            description="RAO table CSV, relative to the scenario file (default: the packaged "
                                        "illustrative ship)")

    @model_validator(mode="before")
    @classmethod
    def _sea_state_replaces_sinusoids(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and data.get("spectrum") is not None:
            data = {**data, "y": [], "z": [], "psi": []}
        return data

    _sinusoids = field_validator("y", "z", "psi")(_check_sinusoids)

    @field_validator("spectrum")
    @classmethod
    def _not_with_a_record(cls, value: str | None, info: ValidationInfo) -> str | None:
        if value is not None and info.data.get("csv") is not None:
            raise ConfigError("a sea state and a recorded motion (ship.csv) exclude each other, give one")
        return value

    @field_validator(*SEA_STATE_KEYS)
    @classmethod
    def _needs_a_spectrum(cls, value: Any, info: ValidationInfo) -> Any:
        spectrum = info.data.get("spectrum")
        if "spectrum" not in info.data:
            return value     # spectrum itself was refused; that error is reported
        if spectrum is None and value is not None:
            raise ConfigError('a sea-state setting needs ship.spectrum ("jonswap" or "pierson-moskowitz")')
        if spectrum is not None and value is None and info.field_name in ("hs", "tp"):
            raise ConfigError(f"required with ship.spectrum = {spectrum!r} (got no value)")
        if spectrum == "pierson-moskowitz" and info.field_name == "gamma" and value not in (None, 1.0):
            raise ConfigError('the Pierson-Moskowitz spectrum has gamma = 1 (use spectrum = "jonswap")')
        return value


class BaseConfig(SettingsTable):
    """Motion of a spatial robot's base frame in N: sums of sinusoids per axis (none: still).

    Rotation ``Rx(roll) Ry(pitch) Rz(yaw)`` (Euler XYZ, as poses).
    """

    x: list[SinusoidEntry] = Field(default_factory=list,
                                   description="[amplitude m, omega rad/s, phase rad] per sinusoid")
    y: list[SinusoidEntry] = Field(default_factory=list,
                                   description="[amplitude m, omega rad/s, phase rad] per sinusoid")
    z: list[SinusoidEntry] = Field(default_factory=list,
                                   description="[amplitude m, omega rad/s, phase rad] per sinusoid")
    roll: list[SinusoidEntry] = Field(default_factory=list, description="[amplitude rad, omega rad/s, phase rad]")
    pitch: list[SinusoidEntry] = Field(default_factory=list, description="[amplitude rad, omega rad/s, phase rad]")
    yaw: list[SinusoidEntry] = Field(default_factory=list, description="[amplitude rad, omega rad/s, phase rad]")

    _sinusoids = field_validator("x", "y", "z", "roll", "pitch", "yaw")(_check_sinusoids)
