"""Workspaces: per-pose verdict and capacity margin of planar and spatial robots (wrench feasibility); the other
conditions of spatial robots (static, dynamic-feasible, wrench-closure, interference-free), orientation
workspaces and metrics; grids, volumes and connectivity.

The public names are imported on first use (``lazy_loader``, the names in ``__init__.pyi``), so that the command
line starts without loading numpy or scipy.
"""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
