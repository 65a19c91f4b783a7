#!/usr/bin/env bash
# Set up a fresh virtual environment, type-check the package and run the test suite (the README's test command).
# System packages the tests need are installed when missing (Debian names):
#   libusb-1.0-0  open3d imports only with it
#   mono-mcs      Mono's C# compiler and runtime, for the Unity importer's compile check
#   chromium      headless browser for the page tests (HTML report, design page)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
missing=()
ldconfig -p 2>/dev/null | grep -q "libusb-1.0.so.0" || missing+=(libusb-1.0-0)
{ command -v mcs >/dev/null && command -v mono >/dev/null; } || missing+=(mono-mcs mono-runtime)
{ command -v chromium >/dev/null || command -v chromium-browser >/dev/null; } || missing+=(chromium)
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing system packages: ${missing[*]}"
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
. scripts/_venv.sh
venv_install ".[dev]"           # make .venv, activate, install -e ".[dev]" with uv (python3 -m venv + pip where uv is missing)
python -m ruff check .          # lint, configured in pyproject.toml [tool.ruff]
python -m ruff format --check . # formatting (run `ruff format .` to apply)
# the type check and the ahead-of-time kernel build each use one core: run them side by side
python -m solvers.kernels build & kernels=$!  # the kernel module (about 20 s once; "up to date" or taken from ~/.cache after)
# type check ([tool.mypy] in pyproject.toml); a type error stops here. mypy's incremental cache is
# kept per user, not per clone (it re-checks every file whose content changed), so a fresh
# clone of unchanged sources is checked in about a second instead of about 25 s
python -m mypy --cache-dir "${XDG_CACHE_HOME:-$HOME/.cache}/mypy/grav_design" || { kill "$kernels" 2>/dev/null; exit 1; }
wait "$kernels"                 # a failed kernel build stops here too
python -m pytest -n auto "$@"   # pytest-xdist: one worker per core; long real-data sweeps are marked slow (-m slow)
