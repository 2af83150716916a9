"""The `finrocket-sim` command line, on top of every other layer (nothing imports it).

The entry point, the list of commands and the exit codes are in `finrocket_sim.cli.entry`;
each sub-command is a module of this package.
"""

from finrocket_sim.cli.entry import main

__all__ = ["main"]
