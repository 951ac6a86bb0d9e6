#!/usr/bin/env python3
"""Hardware-in-the-loop tracking experiment on the rig, or on its emulator.

    python scripts/hil_experiment.py --pressure-port P --tracker-port T \
        --controller {observer,adaptive} --reference {sine,step} \
        [--config rig.toml] [--duration S] [--rate HZ] [--out DIR] [--json]
    python scripts/hil_experiment.py --emulator --controller observer --reference sine

Exit codes: 0 completed, 2 bad usage/configuration (no port opened), 3 rig
fault, 130 SIGINT/SIGTERM; the chambers are vented in every case. The logic
is in ``softarm.experiments.hil``; see docs/hil.md.
"""

import sys

from softarm.experiments.hil import main

if __name__ == "__main__":
    sys.exit(main())
