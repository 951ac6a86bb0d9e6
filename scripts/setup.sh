#!/usr/bin/env bash
# Installs everything SoftArm needs on a fresh Debian/Ubuntu machine:
# the win64 cross-compiler (to rebuild FMUs), valgrind (memory tests), and the
# Python package with its test extra, editable from this checkout.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
if command -v apt-get >/dev/null 2>&1; then
    missing=""
    command -v x86_64-w64-mingw32-gcc >/dev/null 2>&1 || missing="$missing gcc-mingw-w64-x86-64"
    command -v valgrind >/dev/null 2>&1 || missing="$missing valgrind"
    command -v gcc >/dev/null 2>&1 || missing="$missing gcc"
    if [ -n "$missing" ]; then
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing
    fi
fi
python3 -m pip install -q --disable-pip-version-check -e ".[test]"
