#!/usr/bin/env bash
# Sets SoftArm up from this checkout on a fresh Debian/Ubuntu machine, in two steps:
#   1. system packages, with apt, only those missing: gcc, g++ and make (FMU and firmware builds,
#      tests), the win64 cross-compiler (rebuilding FMUs), valgrind (memory tests), python3-venv;
#   2. a project virtual environment, .venv/, holding the package (editable) and its test extra.
# Nothing is installed into the system Python, so an externally managed one (PEP 668) is fine.
# The commands then run from .venv/bin (softarm-compare, python -m pytest ...) without activating it.
#
# Environment: PYTHON   interpreter to build .venv from (default: python3 on PATH)
#              SOFTARM_VENV   where to put it (default: .venv in the checkout)
# Re-running is cheap: an existing .venv is reused and only updated.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
VENV=${SOFTARM_VENV:-.venv}

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if command -v apt-get >/dev/null 2>&1; then
    missing=""
    command -v gcc >/dev/null 2>&1 || missing="$missing gcc"
    command -v g++ >/dev/null 2>&1 || missing="$missing g++"      # the firmware's Arduino sketch, built against a stub board
    command -v make >/dev/null 2>&1 || missing="$missing make"    # the firmware's Makefile
    command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || missing="$missing gcc-mingw-w64-x86-64"
    command -v valgrind >/dev/null 2>&1 || missing="$missing valgrind"
    # Debian's Python has no ensurepip (so no venv) without python3-venv.
    if [ ! -x "$VENV/bin/python" ] && ! "$PYTHON" -c "import ensurepip, venv" >/dev/null 2>&1; then
        missing="$missing python3-venv"
    fi
    if [ -n "$missing" ]; then
        echo "setup: installing system packages:$missing" >&2
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
    fi
fi

if [ ! -x "$VENV/bin/python" ]; then
    echo "setup: creating the virtual environment $VENV from $("$PYTHON" -c 'import sys; print(sys.executable, sys.version.split()[0])')" >&2
    "$PYTHON" -m venv "$VENV"
fi
echo "setup: installing softarm and its test extra into $VENV (the first time takes a minute or two)" >&2
"$VENV/bin/python" -m pip install -q --disable-pip-version-check -e ".[test]"
