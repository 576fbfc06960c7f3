"""Settings of the outer loop, used by scenario files and by the API alike: one model per law.

The ``[controller]`` table of a scenario picks its law by ``law``:
``"computed-torque"`` (the default) and ``"sliding-mode"`` are the generic
tracking laws of :mod:`taut.control.tracking` for any robot, planar or
spatial; ``"dual-stage"`` is the paper's controller (:class:`ControllerConfig`,
its full and reduced modes).  Per-coordinate settings take one value for every
coordinate or one value per coordinate of the tracking error (a planar robot's
states; a spatial platform's x, y, z and the rotation vector's three
components, base frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import Field

from taut.errors import ConfigError
from taut.settings import SettingsTable, tagged_union
from taut.typing import FloatArray

#: A per-state setting: one value for every state, or one value per state.
PerState = float | list[float]
_Positive = Annotated[float, Field(gt=0.0)]
_NonNegative = Annotated[float, Field(ge=0.0)]
#: Per-coordinate settings that must be > 0 (or >= 0).
PerCoordinatePositive = _Positive | list[_Positive]
PerCoordinateNonNegative = _NonNegative | list[_NonNegative]


def per_state(value: PerState, n: int, key: str, names: Sequence[str] | None = None) -> FloatArray:
    """``value`` as ``n`` values (a scalar repeated).

    Parameters
    ----------
    value : float or list of float
        The setting.
    n : int
        Coordinates.
    key : str
        The setting's key path, for messages.
    names : sequence of str, optional
        The coordinates' names, for messages.

    Returns
    -------
    ndarray

    Raises
    ------
    ConfigError
        A list whose length is not ``n`` (the message names ``key``, and the coordinates ``names`` if given).
    """
    if isinstance(value, list):
        if len(value) != n:
            what = f"one per coordinate {', '.join(names)}" if names else "one per state"
            raise ConfigError(f"{key}: expected {n} values ({what}), got {len(value)}")
        return np.array(value, dtype=float)
    return np.full(n, float(value))


class ControllerConfig(SettingsTable):
    """The paper's dual-stage controller: sliding-mode law (eqs. 15-21) and the reduced system's psi_b term (eq. 35).

    Units per state: m or rad.  Per-state settings take one value for all
    states or a list with one value per state of the robot.
    """

    law: Literal["dual-stage"] = Field("dual-stage", description="the paper's controller")
    mode: Literal["full", "reduced"] = Field("reduced", description="full: eq. 21, r = 0; reduced: eqs. 30-35")
    # lambda > 0 makes the sliding surface stable, Phi > 0 is divided by (eq. 20), eta >= 0 keeps k >= Dbar.
    lambda_: PerCoordinatePositive = Field(20.0, alias="lambda", description="diagonal of Lambda (eq. 15), 1/s")
    eta: PerCoordinateNonNegative = Field(20.0, description="reaching margin eta of eq. 19, m/s^2 or rad/s^2")
    boundary_layer: PerCoordinatePositive = Field(0.2, description="Phi of eq. 20, m/s or rad/s")
    bound: Literal["computed", "printed", "eq29"] = Field(
        "computed", description="the disturbance bound Dbar of eq. 19: derived, the section-4 constants, eq. 29")
    gravity_compensation: bool = Field(False, description="add the nominal gravity to the wrench")
    uncontrolled: list[str] = Field(default_factory=lambda: ["psi_b"],
                                    description="states dropped in reduced mode (the paper: psi_b)")
    psi_kp: float = Field(25.0, ge=0.0, description="k_p of psi_dd* = -k_p psi - k_d psi_d, 1/s^2")
    psi_kd: float = Field(10.0, ge=0.0, description="k_d, 1/s")
    rho: float = Field(100.0, ge=0.0, description="weight of the psi_b term, 1/m^2 (tension cost weight 1)")


class ComputedTorqueConfig(SettingsTable):
    """Computed torque: ``xi'* = xi'_d - K_d e' - K_p e`` through the robot's inverse dynamics
    (:class:`taut.control.tracking.TrackingController`)."""

    law: Literal["computed-torque"] = Field("computed-torque", description="the control law (this table's tag)")
    kp: PerCoordinatePositive = Field(100.0, description="K_p, 1/s^2 (100: 10 rad/s, with kd = 20 critically damped)")
    kd: PerCoordinatePositive = Field(20.0, description="K_d, 1/s")


class SlidingModeConfig(SettingsTable):
    """Sliding mode with a boundary layer on the same error: ``s = e' + Lambda e``,
    ``xi'* = xi'_d - Lambda e' - k sat(s / Phi)``, ``k = |M^-1| Dbar + eta`` (eq. 19 of the paper)."""

    law: Literal["sliding-mode"] = Field("sliding-mode", description="the control law (this table's tag)")
    lambda_: PerCoordinatePositive = Field(10.0, alias="lambda", description="Lambda, 1/s")
    eta: PerCoordinateNonNegative = Field(1.0, description="reaching margin, m/s^2 or rad/s^2")
    boundary_layer: PerCoordinatePositive = Field(0.05, description="Phi, m/s or rad/s")
    disturbance_bound: PerCoordinateNonNegative = Field(
        0.0, description="Dbar: bound of the wrench the model misses (payload, base motion), N or N m")


if TYPE_CHECKING:
    ControllerSettings = ComputedTorqueConfig | SlidingModeConfig | ControllerConfig
else:
    #: The ``[controller]`` table: a law and its settings (``law`` absent: computed torque).
    ControllerSettings = tagged_union("law", "computed-torque", ComputedTorqueConfig, SlidingModeConfig,
                                      ControllerConfig)
