#!/usr/bin/env bash
# Installs everything lumifolia needs on a fresh Debian 12 (bookworm) machine:
# Mesa's EGL/OpenGL (llvmpipe when there is no GPU), libLLVM 19 for Mitsuba 3's
# LLVM variants (Debian's 15/16 crash it), Xvfb for the viewer tests, then the
# package with its test tools into a virtual environment in .venv (Debian's own
# Python refuses system-wide pip installs, PEP 668).
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends \
    python3 python3-venv python3-pip \
    libegl1 libgl1 libgl1-mesa-dri libegl-mesa0 libgles2 libllvm19 \
    xvfb xauth > /dev/null
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[dev]"
.venv/bin/python -m lumifolia.cli --help > /dev/null
echo "lumifolia installed in .venv (run: .venv/bin/lumifolia, or 'source .venv/bin/activate')"
