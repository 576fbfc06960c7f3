"""The outer loop: the paper's sliding-mode law (eqs. 15-21), disturbance bound (eqs. 22-29) and reduced
redundant system with the psi_b soft term (eqs. 30-35); tracking laws for any robot (computed torque, sliding
mode) and their trajectories."""

import lazy_loader

__getattr__, __dir__, __all__ = lazy_loader.attach_stub(__name__, __file__)
