"""The `finrocket-sim` command line, on top of every other layer (nothing imports it)."""

from finrocket_sim.cli.main import main

__all__ = ["main"]
