"""Cable models: the ideal straight cable, the elastic straight cable and the sagging cable (Irvine's elastic
catenary), each giving, from a cable's two end points, the forces at its ends, its unstrained length, its
end stiffness and its energy (docs/cables.md).

This layer knows a cable by its two end points only: the robots attach them (:mod:`taut.robots`).
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
