"""Compare freshly built FMUs and reference files with committed ones.

FMUs are compared entry by entry, byte for byte. When the binaries were
built with other compiler versions than the committed ones (the versions are
recorded in ``documentation/index.html``), binaries and that page cannot be
byte-identical, so they are left out and the comparison says so. Reference
CSVs are compared as numbers (the C library's ``pow``/``sin`` may differ in
the last bit between machines).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .packaging import read_fmu
from .reference_results import read_csv

__all__ = ["compare_csv", "compare_fmu", "compare_trees", "CSV_ATOL", "CSV_RTOL"]

CSV_ATOL = 1e-9
CSV_RTOL = 1e-9

_DOC = "documentation/index.html"


def _toolchain_lines(page: bytes) -> list[bytes]:
    return [line for line in page.splitlines() if line.startswith(b"<li>Binaries")]


def compare_fmu(built: Path, committed: Path) -> tuple[list[str], list[str]]:
    """Differences between two FMUs.

    Returns
    -------
    problems : list of str
        Entries that differ, are missing or are extra (``"<fmu>: <entry> ..."``).
    notes : list of str
        What was not compared and why.
    """
    new, old = read_fmu(built), read_fmu(committed)
    problems, notes = [], []
    same_tools = _toolchain_lines(new.get(_DOC, b"")) == _toolchain_lines(old.get(_DOC, b""))
    if not same_tools:
        notes.append(f"{committed.name}: compilers differ from the committed build; "
                     "binaries and documentation not compared byte for byte")
    for name in sorted(set(new) | set(old)):
        if not same_tools and (name.startswith("binaries/") or name == _DOC):
            if name not in new or name not in old:
                problems.append(f"{committed.name}: {name} only in "
                                f"{'the new build' if name in new else 'the committed FMU'}")
            continue
        if name not in old:
            problems.append(f"{committed.name}: {name} missing from the committed FMU")
        elif name not in new:
            problems.append(f"{committed.name}: {name} is no longer built")
        elif new[name] != old[name]:
            problems.append(f"{committed.name}: {name} differs")
    return problems, notes


def compare_csv(built: Path, committed: Path) -> list[str]:
    """Differences between two reference CSVs beyond the tolerances."""
    new_names, new = read_csv(built.read_bytes())
    old_names, old = read_csv(committed.read_bytes())
    if new_names != old_names or new.shape != old.shape:
        return [f"{committed.name}: columns or rows differ"]
    if not np.allclose(new, old, rtol=CSV_RTOL, atol=CSV_ATOL):
        worst = float(np.max(np.abs(new - old)))
        return [f"{committed.name}: values differ (max {worst:.3g})"]
    return []


def compare_trees(built_dir: Path, committed_dir: Path,
                  subfolders: list[str] | None = None) -> tuple[list[str], list[str]]:
    """Compare every file of a fresh build folder with the committed folder.

    Parameters
    ----------
    built_dir, committed_dir : path-like
        The new build and ``fmus/``.
    subfolders : list of str, optional
        Only these subfolders (e.g. ``["fmi2"]``); default all of the build.

    Returns
    -------
    problems, notes : list of str
    """
    built_dir, committed_dir = Path(built_dir), Path(committed_dir)
    problems, notes = [], []
    folders = subfolders or sorted(p.name for p in built_dir.iterdir() if p.is_dir())
    for folder in folders:
        new_files = {p.name for p in (built_dir / folder).iterdir() if p.is_file()}
        old_path = committed_dir / folder
        old_files = {p.name for p in old_path.iterdir() if p.is_file()} if old_path.is_dir() else set()
        for name in sorted(old_files - new_files):
            problems.append(f"{folder}/{name}: committed but no longer built")
        for name in sorted(new_files):
            new, old = built_dir / folder / name, old_path / name
            if name not in old_files:
                problems.append(f"{folder}/{name}: missing (not committed)")
            elif name.endswith(".fmu"):
                p, n = compare_fmu(new, old)
                problems += [f"{folder}/{x}" for x in p]
                notes += [f"{folder}/{x}" for x in n]
            elif name.endswith("_ref.csv"):
                problems += [f"{folder}/{x}" for x in compare_csv(new, old)]
            elif new.read_bytes() != old.read_bytes():
                problems.append(f"{folder}/{name}: differs")
    return problems, notes
