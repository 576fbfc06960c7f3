"""Analyses of robot models: wrench feasibility along trajectories and over grids."""
