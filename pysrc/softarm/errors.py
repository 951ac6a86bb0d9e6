"""The one error model: located problems, the problem-list exception, exit codes, fault kinds.

- :class:`Problem` is one thing wrong with an input, with where it is
  (``"limits.p_max"``, ``"study.toml: vary.plant.A"``, ``"line 12"``).
- :class:`ProblemsError` carries every problem found, not only the first
  (FMPy's validators return lists the same way). The configuration, the
  scenario, the plant settings, reference files and study files raise
  subclasses of it, so one ``except ProblemsError`` catches bad input of any
  kind and prints all of it.
- :data:`EXIT_CODES` is the one exit-code table of every command;
  :func:`exit_codes_epilog` puts it into ``--help``.
- :class:`FaultKind` names every way a rig run can fail; the rig's adapters
  raise errors carrying one, and :mod:`softarm.rig.safety` maps each kind to
  its fault type once.
"""

from __future__ import annotations

import enum
from typing import Iterable, List, NamedTuple, Optional, Sequence, Union

__all__ = [
    "EXIT_CODES", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_RIG_FAULT", "EXIT_RUN_FAILED", "EXIT_USAGE",
    "FaultKind", "Problem", "ProblemsError", "UsageError", "exit_codes_epilog",
]

EXIT_OK = 0
"""The run completed (on the rig: and the chambers were vented on the way out)."""
EXIT_RUN_FAILED = 1
"""The run started but stopped early (plant or controller failure); results so far were written."""
EXIT_USAGE = 2
"""Bad command line, configuration, study or FMU; nothing was run and no port was opened."""
EXIT_RIG_FAULT = 3
"""A rig fault stopped the run; the chambers were vented first."""
EXIT_INTERRUPTED = 130
"""SIGINT (Ctrl-C) or SIGTERM stopped the run; what was done is saved (on the rig: vented first)."""

EXIT_CODES = {
    EXIT_OK: "completed",
    EXIT_RUN_FAILED: "the run stopped early (plant or controller failure); results so far written",
    EXIT_USAGE: "bad usage, configuration or input; nothing run",
    EXIT_RIG_FAULT: "rig fault; chambers vented",
    EXIT_INTERRUPTED: "interrupted by SIGINT/SIGTERM; results so far written",
}
"""Every exit code any SoftArm command returns, with its meaning."""


def exit_codes_epilog(codes: Sequence[int] = tuple(EXIT_CODES)) -> str:
    """``"Exit codes: 0 completed, 2 ..."`` for an argparse epilog (the codes a command uses)."""
    return "Exit codes: " + ", ".join(f"{code} {EXIT_CODES[code]}" for code in codes) + "."


class Problem(NamedTuple):
    """One thing wrong with an input."""

    location: str
    """Where: a dotted key (``"limits.p_max"``), a file and line, or ``""`` for the whole input."""
    message: str
    """What is wrong and what to write instead."""

    def __str__(self) -> str:
        return f"{self.location}: {self.message}" if self.location else self.message


ProblemLike = Union[Problem, str]


class ProblemsError(ValueError):
    """Bad input; ``problems`` lists every problem found, each with its location.

    Parameters
    ----------
    problems : iterable of Problem or str, or one str
        A plain string is a problem without a location.
    source : str, optional
        What was checked (``"rig configuration rig.toml"``); it heads a
        multi-line message.
    shown : int, optional
        How many problems the message spells out (all are kept in
        ``problems``).
    """

    def __init__(self, problems: Union[Iterable[ProblemLike], str], source: str = "", shown: Optional[int] = None):
        if isinstance(problems, (str, Problem)):
            problems = [problems]
        self.problems: List[Problem] = [p if isinstance(p, Problem) else Problem("", str(p)) for p in problems]
        self.source = source
        listed = self.problems if shown is None else self.problems[:shown]
        more = len(self.problems) - len(listed)
        tail = [f"... and {more} more"] if more else []
        if source:
            lines = "\n".join(f"  - {p}" for p in listed + tail)
            text = f"{source} has {len(self.problems)} problem(s):\n{lines}"
        else:
            text = "; ".join([str(p) for p in listed] + tail)
        super().__init__(text)

    @property
    def messages(self) -> List[str]:
        """Each problem as one line."""
        return [str(p) for p in self.problems]


class UsageError(ProblemsError):
    """Bad command-line usage: printed as one line on stderr, exit code 2."""


class FaultKind(str, enum.Enum):
    """Every way a rig run can fail, as recorded in logs and metadata."""

    STALE_FRAME = "stale_frame"
    MISSING_FRAME = "missing_frame"
    OUT_OF_VOLUME = "out_of_volume"
    ANGLE_LIMIT = "angle_limit"
    NON_FINITE = "non_finite"
    SERIAL_ERROR = "serial_error"
    PORT_VANISHED = "port_vanished"
    HEARTBEAT_ACK = "heartbeat_ack"
    INTERRUPTED = "interrupted"
    REST_POSE = "rest_pose"
    PRESSURE_MISMATCH = "pressure_mismatch"

    def __str__(self) -> str:
        return self.value
