#!/usr/bin/env bash
# Create a virtual environment (Python 3.11) and install the package into it, torch pinned to the on-disk CPU build.
#   bash scripts/setup.sh          .venv: the package with every extra (what the README and CI use)
#   bash scripts/setup.sh rllib    .venv-rllib: the package + Ray RLlib/Tune (ray[rllib] pins gymnasium==1.2.2,
#                                  so it lives in its own environment; scripts/train_rllib.py, scripts/tune_ppo.py)
#   bash scripts/setup.sh docs     .venv as above (its dev extra holds the docs extra: Sphinx, MyST, Furo); then
#                                  .venv/bin/sphinx-build -W -n -b html docs/site docs/_build
#   bash scripts/setup.sh wheel    .venv as above, then dist/redundant_avoid-*.whl built with the numba cache in it
#                                  (package data: a fresh install of the wheel starts without compiling)
# Idempotent: a second run only checks that everything is installed.
# Then it compiles the numba kernels into the package's cache (redundant_avoid_env/_numba_cache/, never committed:
# see .gitignore), so the first gym.make + reset + step loads them (~1-2 s) instead of compiling them (~20-60 s).
# REDUNDANT_AVOID_NO_WARM=1 skips that step (the kernels then compile on first use).
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
    "") VENV=.venv; SPEC=".[dev]" ;;
    rllib) VENV=.venv-rllib; SPEC=".[rllib]" ;;
    wheel) VENV=.venv; SPEC=".[dev]" ;;
    docs) VENV=.venv; SPEC=".[dev]" ;;
    *) echo "usage: bash scripts/setup.sh [rllib|wheel|docs]" >&2; exit 2 ;;
esac
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --upgrade pip
fi
# constraints.txt pins torch==2.13.0 (a CPU build); an open range would pull a multi-GB CUDA build.
"$VENV/bin/python" -m pip install --quiet -c constraints.txt -e "$SPEC"
if [ -z "${REDUNDANT_AVOID_NO_WARM:-}" ]; then
    # A second run only loads the cache (a few seconds); after a source change it recompiles what changed.
    # Not fatal: without the cache everything still works, the kernels compile on first use instead.
    "$VENV/bin/python" -m redundant_avoid_env.warm \
        || echo "setup.sh: warning: the numba warm-up failed; the kernels will compile on first use" >&2
fi
if [ "${1:-}" = wheel ]; then
    # Built in .venv without isolation: the cache just made (same numba, same sources) goes in as package data;
    # build/ removed first, so no file of an earlier build slips in.
    rm -rf build
    "$VENV/bin/python" -m pip wheel --quiet --no-deps --no-build-isolation -w dist .
    ls dist/redundant_avoid-*.whl
fi
