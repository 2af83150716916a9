"""Comparison of trajectories: alignment, metrics, frequency response, Table-1 style tables."""
