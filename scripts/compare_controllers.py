#!/usr/bin/env python3
"""The paper's sine (eq. 37) with both controllers: RMSE table against Table 1, and the plot.

The logic lives in :mod:`softarm.experiments.compare` (``main(argv)``).
"""

import sys

from softarm.experiments.compare import main

if __name__ == "__main__":
    sys.exit(main())
