#!/usr/bin/env python3
"""Reproduce the paper's simulations and the tip-load cases; write a results folder (see --help).

The logic lives in :mod:`softarm.experiments.paper` (``main(argv)``).
"""

import sys

from softarm.experiments.paper import main

if __name__ == "__main__":
    sys.exit(main())
