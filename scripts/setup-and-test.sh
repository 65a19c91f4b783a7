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
python3 -m venv .venv
. .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q -e ".[dev]"
python -m ruff check .          # lint, configured in pyproject.toml [tool.ruff]
python -m ruff format --check . # formatting (run `ruff format .` to apply)
python -m mypy                  # type check, configured in pyproject.toml [tool.mypy]; a type error stops here
python -m solvers.kernels build  # the ahead-of-time kernel module (about 20 s once; "up to date" after)
python -m pytest -n auto "$@"   # pytest-xdist: one worker per core; long real-data sweeps are marked slow (-m slow)
