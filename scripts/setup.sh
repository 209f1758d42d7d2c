#!/usr/bin/env bash
# Create .venv (Python 3.11) and install the package with every extra, torch pinned to the on-disk CPU build.
# Idempotent: a second run only checks that everything is installed.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if [ ! -x .venv/bin/python ]; then
    "$PYTHON" -m venv .venv
    .venv/bin/python -m pip install --quiet --upgrade pip
fi
# constraints.txt pins torch==2.13.0 (a CPU build); an open range would pull a multi-GB CUDA build.
.venv/bin/python -m pip install --quiet -c constraints.txt -e ".[dev]"
