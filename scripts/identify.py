#!/usr/bin/env python3
"""Identify the plant parameters from logs; see docs/identification.md and ``--help``."""

import sys

from softarm.identification.cli import main

if __name__ == "__main__":
    sys.exit(main())
