#!/usr/bin/env python3
"""Regenerate fmus/ from modelica/ (see softarm.exporter.cli, or run with --help)."""

import sys
from pathlib import Path

# Always build this checkout's FMUs with this checkout's exporter, even when
# another checkout of the package is the one installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pysrc"))

from softarm.exporter.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
