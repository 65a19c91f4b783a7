"""Numerical engines (arrays, grids, constraints only; imports nothing from grav_design)."""
