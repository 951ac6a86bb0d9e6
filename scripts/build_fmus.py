#!/usr/bin/env python3
"""Regenerate fmus/ from modelica/ (see softarm.exporter.cli, or run with --help)."""

import sys

from softarm.exporter.cli import main

if __name__ == "__main__":
    sys.exit(main())
