"""Presentation: plots of every layer below and offscreen video."""
