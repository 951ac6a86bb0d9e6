"""Helpers shared by the tests: reference transcriptions, harnesses, fixtures."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The checkout the tests run from (scripts, docs and configs live there)."""
