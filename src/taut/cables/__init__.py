"""Cable models: the ideal straight cable, the elastic straight cable and the sagging cable (Irvine's elastic
catenary), each giving, from a cable's two end points, the forces at its ends, its unstrained length, its
end stiffness and its energy (docs/cables.md).

This layer knows a cable by its two end points only: the robots attach them (:mod:`taut.robots`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from taut.lazy import lazy_exports

#: Public name -> the module that defines it.
_LAZY = {
    "CableModel": "taut.cables.base",
    "SaggingCable": "taut.cables.catenary",
    "CableProperties": "taut.cables.properties",
    "ElasticCable": "taut.cables.straight",
    "IdealCable": "taut.cables.straight",
}

if TYPE_CHECKING:
    from taut.cables.base import CableModel
    from taut.cables.catenary import SaggingCable
    from taut.cables.properties import CableProperties
    from taut.cables.straight import ElasticCable, IdealCable

__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())

__all__ = ["CableModel", "CableProperties", "ElasticCable", "IdealCable", "SaggingCable"]
