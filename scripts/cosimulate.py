#!/usr/bin/env python3
"""Co-simulate one closed-loop scenario against the plant FMU (see --help).

The logic lives in :mod:`softarm.experiments.cosim`.
"""

import sys

from softarm.experiments.cosim import main

if __name__ == "__main__":
    sys.exit(main())
