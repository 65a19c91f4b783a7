#!/usr/bin/env bash
# Set up a fresh virtual environment and run the main job (the README's demo command).
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q -e .
grav-design demo --out "${1:-demo-out}"
