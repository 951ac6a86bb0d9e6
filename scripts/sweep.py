#!/usr/bin/env python3
"""Run a study file: a sweep or Monte Carlo of co-simulations (see --help, docs/sweeps.md).

The logic lives in :mod:`softarm.experiments.sweep_cli`.
"""

import sys

from softarm.experiments.sweep_cli import main

if __name__ == "__main__":
    sys.exit(main())
