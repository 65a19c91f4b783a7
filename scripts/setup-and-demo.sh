#!/usr/bin/env bash
# Set up a fresh virtual environment and run the main job (the README's demo command).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/_venv.sh
venv_install .   # make .venv, activate, install -e . (with uv; python3 -m venv + pip where uv cannot be had)
# compile the simulation kernels ahead of their first use (about 20 s once; "up to date" after)
python -m solvers.kernels build || echo "(numba will compile the kernels on first use instead)"
grav-design demo --out "${1:-demo-out}"
