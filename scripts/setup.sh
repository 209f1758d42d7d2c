#!/usr/bin/env bash
# Create a virtual environment (Python 3.11) and install the package into it, torch pinned to the on-disk CPU build.
#   bash scripts/setup.sh          .venv: the package with every extra (what the README and CI use)
#   bash scripts/setup.sh rllib    .venv-rllib: the package + Ray RLlib/Tune (ray[rllib] pins gymnasium==1.2.2,
#                                  so it lives in its own environment; scripts/train_rllib.py, scripts/tune_ppo.py)
# Idempotent: a second run only checks that everything is installed.
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
    "") VENV=.venv; SPEC=".[dev]" ;;
    rllib) VENV=.venv-rllib; SPEC=".[rllib]" ;;
    *) echo "usage: bash scripts/setup.sh [rllib]" >&2; exit 2 ;;
esac
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --upgrade pip
fi
# constraints.txt pins torch==2.13.0 (a CPU build); an open range would pull a multi-GB CUDA build.
"$VENV/bin/python" -m pip install --quiet -c constraints.txt -e "$SPEC"
