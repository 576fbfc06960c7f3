"""A robot's cable data and the model it chooses: the ``[cable]`` table of a spatial robot file.

::

    [cable]
    model = "sagging"              # "ideal" (default) | "elastic" | "sagging"
    mass_per_length = 0.1          # kg per m of unstrained cable (sagging)
    axial_stiffness = 1.26e6       # EA, N (elastic, sagging)
    source = "..."                 # where the two numbers come from (required with either)
    clearance = 0.004              # m: the distance cables keep from each other and the platform
    sag_limit = 0.05               # m: the sag tolerated (sagging): a pose-dependent t_min

Every key but ``model`` is optional; a model needs its numbers (``elastic``:
``axial_stiffness``; ``sagging``: both) and numbers need their ``source``.
The table is strict (:class:`taut.settings.SettingsTable`): unknown keys,
wrong types, NaN and non-positive numbers are errors naming the key.  The
data can be given with ``model = "ideal"`` too, so that an analysis can switch
models (:meth:`CableProperties.with_model`) without editing the file.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from taut.cables.base import CableModel
from taut.errors import CableModelError
from taut.settings import SettingsTable
from taut.typing import FloatArray

CableModelName = Literal["ideal", "elastic", "sagging"]


class CableProperties(SettingsTable):
    """The ``[cable]`` table (module docstring): the model, the data it needs, and the limits of the analyses."""

    model: CableModelName = Field("ideal", description="the cable model: ideal, elastic or sagging")
    mass_per_length: float | None = Field(None, gt=0.0, description="kg per m of unstrained cable (sagging)")
    axial_stiffness: float | None = Field(None, gt=0.0, description="EA, N: force per unit strain (elastic, sagging)")
    source: str = Field("", description="where mass_per_length and axial_stiffness come from")
    clearance: float = Field(0.0, ge=0.0, description="m: the distance cables keep from each other and the platform")
    sag_limit: float | None = Field(None, gt=0.0, description="m: the sag tolerated (sagging model): a pose-dependent "
                                                              "t_min")

    @model_validator(mode="after")
    def _needs(self) -> CableProperties:
        required = {"ideal": (), "elastic": ("axial_stiffness",), "sagging": ("axial_stiffness", "mass_per_length")}
        missing = [key for key in required[self.model] if getattr(self, key) is None]
        if missing:
            raise CableModelError(f"model = {self.model!r} needs {' and '.join(missing)}")
        if (self.mass_per_length is not None or self.axial_stiffness is not None) and not self.source.strip():
            raise CableModelError("source: say where mass_per_length and axial_stiffness come from")
        if self.sag_limit is not None and self.model != "sagging":
            raise CableModelError(f"sag_limit applies to the sagging model, not to model = {self.model!r}")
        return self

    def with_model(self, model: CableModelName) -> CableProperties:
        """The same data with another model (its numbers must be there).

        Parameters
        ----------
        model : {"ideal", "elastic", "sagging"}
            The model.

        Returns
        -------
        CableProperties

        Raises
        ------
        CableModelError
            Naming what the model lacks.
        """
        data = self.model_dump() | {"model": model}
        if model != "sagging":
            data["sag_limit"] = None
        try:
            return CableProperties.model_validate(data)
        except ValueError as error:
            raise CableModelError(f"cable: {error}") from None

    def cable_model(self, gravity: FloatArray) -> CableModel:
        """The model object, for a robot whose gravity is ``gravity``.

        Parameters
        ----------
        gravity : ndarray
            (3,) m/s^2, base frame: its magnitude turns the mass per length into a weight, its direction is down.

        Returns
        -------
        CableModel

        Raises
        ------
        CableModelError
            A sagging model without gravity.
        """
        # imported here: a robot that never asks for its cables' mechanics does not compile the catenary
        from taut.cables.catenary import SaggingCable
        from taut.cables.straight import ElasticCable, IdealCable

        g = float(np.linalg.norm(gravity))
        up = -np.asarray(gravity, dtype=float) / g if g > 0.0 else np.array([0.0, 0.0, 1.0])
        if self.model == "elastic":
            assert self.axial_stiffness is not None
            return ElasticCable(self.axial_stiffness, up)
        if self.model == "sagging":
            assert self.axial_stiffness is not None and self.mass_per_length is not None
            if g == 0.0:
                raise CableModelError("cable: a sagging cable needs gravity (the robot's gravity is zero)")
            return SaggingCable(self.mass_per_length * g, self.axial_stiffness, up)
        return IdealCable(up)
