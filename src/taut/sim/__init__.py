"""Simulation: the plant, its integrators, the closed loop and its logs."""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
