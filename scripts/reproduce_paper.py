#!/usr/bin/env python3
"""Reproduce the paper's simulations and the tip-load cases; write a results folder (see --help).

The logic lives in :mod:`softarm.simulation.paper` (``main(argv)``).
"""

import sys

from softarm.simulation.paper import main

if __name__ == "__main__":
    sys.exit(main())
