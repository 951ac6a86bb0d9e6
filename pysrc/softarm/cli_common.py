"""Command-line helpers shared by the scripts: one-line errors, exit codes, NAME=VALUE pairs."""

import argparse
import sys
from typing import Dict, List, Optional, Sequence

EXIT_OK = 0
"""The run completed."""
EXIT_RUN_FAILED = 1
"""The run started but stopped early (plant or controller failure); results so far were written."""
EXIT_USAGE = 2
"""Bad command line, configuration or FMU; nothing was run."""
EXIT_INTERRUPTED = 130
"""Ctrl-C (SIGINT) stopped the run; results so far were written."""


class UsageError(Exception):
    """Bad input: printed as one line on stderr, exit code 2."""


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr (no usage dump), exit code 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see --help)\n")


def parse_pairs(pairs: Optional[Sequence[str]], what: str) -> Dict[str, str]:
    """``["A=0.1", "n=2"]`` -> ``{"A": "0.1", "n": "2"}``; values stay strings.

    Raises :class:`UsageError` listing every malformed pair and repeated name.
    """
    result: Dict[str, str] = {}
    problems: List[str] = []
    for pair in pairs or ():
        name, sep, value = pair.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name or not value:
            problems.append(f"malformed {what} {pair!r} (expected NAME=VALUE)")
        elif name in result:
            problems.append(f"{what} {name!r} given twice")
        else:
            result[name] = value
    if problems:
        raise UsageError("; ".join(problems))
    return result


def number_or_text(text: str):
    """``"80"`` -> 80.0, ``"1,2,3"`` -> [1.0, 2.0, 3.0], anything else stays text."""
    try:
        return float(text)
    except ValueError:
        pass
    if "," in text:
        try:
            return [float(v) for v in text.split(",")]
        except ValueError:
            pass
    return text


def fail(prog: str, message: str, code: int = EXIT_USAGE) -> int:
    """Print ``prog: error: message`` as one line on stderr; return ``code``."""
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    return code
