#!/usr/bin/env python3
"""Co-simulate one closed-loop scenario against the plant FMU (see --help).

The logic lives in :mod:`softarm.simulation.cli`.
"""

import sys

from softarm.simulation.cli import main

if __name__ == "__main__":
    sys.exit(main())
