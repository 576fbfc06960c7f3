"""Analyses of the paper's dual-stage robot: required wrenches and feasibility along trajectories and over
grids, the crane's anchors, the singular poses (``python -m taut.analysis.report``, ``.figures``)."""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
