"""Command-line helpers shared by the commands: one-line errors, NAME=VALUE pairs, typed values.

The exit codes and the error model are :mod:`softarm.errors`'s; this module
only turns them into what a terminal shows.
"""

import argparse
import sys
from typing import Dict, List, Optional, Sequence

from softarm.errors import (EXIT_INTERRUPTED, EXIT_OK, EXIT_RIG_FAULT, EXIT_RUN_FAILED, EXIT_USAGE,  # noqa: F401
                            UsageError, exit_codes_epilog)

__all__ = ["fail", "number_or_text", "OneLineParser", "parse_pairs"]


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line on stderr (no usage dump), exit code 2.

    ``exit_codes`` (the codes the command returns) become the epilog of ``--help``.
    """

    def __init__(self, *args, exit_codes: Sequence[int] = (EXIT_OK, EXIT_USAGE), **kwargs):
        kwargs.setdefault("epilog", exit_codes_epilog(exit_codes))
        super().__init__(*args, **kwargs)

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
        raise UsageError(problems)
    return result


def number_or_text(text: str):
    """``"80"`` -> 80.0, ``"1,2,3"`` -> [1.0, 2.0, 3.0], ``"true"``/``"false"`` -> bool, else text."""
    if text.strip().lower() in ("true", "false"):
        return text.strip().lower() == "true"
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
