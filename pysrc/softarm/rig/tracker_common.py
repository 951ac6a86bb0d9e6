"""What the tracker backends and the ndicapi worker process share: the error, the tool request, SROM chunks."""

from __future__ import annotations

from pathlib import Path
from typing import List, Tuple

__all__ = ["BackendError", "TOOL_REQUEST", "rom_chunks"]

TOOL_REQUEST = "*********1****"
"""PHRQ wildcard arguments: any hardware device, system type, port; a wired tool."""


class BackendError(RuntimeError):
    """A backend failure; ``kind`` says what kind (see the module docstring)."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def rom_chunks(path: Path) -> List[Tuple[int, str]]:
    """A tool definition file as PVWR chunks: (address, 128 hex digits), zero padded, at most 1 kB."""
    data = path.read_bytes()[:1024]
    data += bytes(-len(data) % 64)
    return [(address, data[address:address + 64].hex().upper()) for address in range(0, len(data), 64)]
