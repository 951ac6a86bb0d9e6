#!/usr/bin/env python3
"""Rig emulator on two pseudo-terminals (pressure controller + NDI Aurora, FMU physics).

    python scripts/rig_emulator.py --json [--config rig.toml] [--noise-rad RAD] [fault flags]

The first stdout line names the ports; it serves until SIGINT/SIGTERM. See
``--help`` and docs/hil.md; the logic is in ``softarm.emulator.rig``.
"""

import sys

from softarm.emulator.rig import main

if __name__ == "__main__":
    sys.exit(main())
