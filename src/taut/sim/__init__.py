"""Simulation: the plant, its integrators, the closed loop and its logs."""
