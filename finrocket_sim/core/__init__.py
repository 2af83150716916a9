"""Shared names, units, errors and the trajectory type: the bottom layer, imported by all."""
