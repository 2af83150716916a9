"""Rig parameters in SI units: the schema, the shipped presets, the paper's published
numbers and the identification of the paper preset from them."""
