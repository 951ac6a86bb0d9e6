"""``python -m softarm.emulator``: the emulated rig (see :mod:`softarm.emulator.rig`)."""

import sys

from softarm.emulator.rig import main

sys.exit(main())
