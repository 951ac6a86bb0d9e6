"""The CSV writer process behind :class:`~softarm.simulation.recorder.StreamedRecorder`.

``python -m softarm.simulation.csv_writer PATH NCOLS HEADER`` reads rows of
``NCOLS`` little-endian float64 values from standard input, in blocks, and
appends them to the CSV file ``PATH`` (``HEADER`` first), flushing after every
block, so the file always ends on a complete row. At end of input it
``fsync``-s the file and exits 0.

Why a process: turning floats into their shortest decimal text costs about
5 us per row of eight, as much as a whole closed-loop step; in a thread it
would still hold the interpreter lock and slow the loop by as much. In its
own process it runs on another core, and the loop only hands over the raw
bytes (about 0.5 us per row).

It ignores SIGINT and SIGTERM: a Ctrl-C reaches the whole process group, and
the writer must outlive the interrupted loop to write what it was given; it
ends when its input closes (also when the parent dies).
"""

import os
import signal
import sys
from array import array

__all__ = ["main", "write_stream"]

_BLOCK_ROWS = 4096


def write_stream(source, path: str, ncols: int, header: str) -> int:
    """Copy rows from the binary stream ``source`` to the CSV ``path``; return the row count."""
    row_bytes = 8 * ncols
    line = ",".join(["%r"] * ncols) + "\n"
    rows = 0
    pending = b""
    with open(path, "w", encoding="utf-8", newline="") as out:
        out.write(header)
        out.flush()
        while True:
            chunk = source.read(row_bytes * _BLOCK_ROWS)
            if not chunk:
                break
            pending += chunk
            whole = len(pending) - len(pending) % row_bytes
            if whole:
                values = array("d")
                values.frombytes(pending[:whole])
                if sys.byteorder != "little":
                    values.byteswap()
                n = whole // row_bytes
                out.write((line * n) % tuple(values))
                out.flush()
                rows += n
                pending = pending[whole:]
        out.flush()
        os.fsync(out.fileno())
    return rows


def main(argv=None) -> int:
    """Entry point of the writer process."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    path, ncols, header = (argv if argv is not None else sys.argv[1:])[:3]
    write_stream(sys.stdin.buffer, path, int(ncols), header + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
