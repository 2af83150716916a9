"""`python -m finrocket_sim`: the same command line as `finrocket-sim`."""

import sys

from finrocket_sim.cli import main

sys.exit(main())
