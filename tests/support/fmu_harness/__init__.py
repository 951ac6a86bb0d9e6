"""Helpers for the FMU verification tests (test_fmu_*.py).

``cosim`` drives the committed plant FMUs through FMPy's low-level API with the
FMU's log messages captured; ``reference`` integrates the independent docs/model.md
transcription (tests/support/spec_reference.py) with the FMU's zero-order hold on the
inputs. The C files are small harnesses compiled by the tests.
"""
