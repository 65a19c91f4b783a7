# Sourced by setup-and-demo.sh and setup-and-test.sh: make .venv, activate it and install the
# package editable with the given requirement (". " or ".[dev]").
#
# The installer is uv (https://docs.astral.sh/uv/): it makes the venv in a fraction of a second
# (python3 -m venv spends about 7 s installing pip) and installs the same releases as pip in
# about 4 s instead of about a minute (it unpacks wheels in parallel from its cache, ~/.cache/uv).
# A uv on PATH is used; otherwise uv is fetched once from PyPI into the per-user folder
# ~/.cache/grav_design/uv (pip install --target) and reused by every later clone. The venv is
# made from this machine's python3 (never a downloaded one) and seeded with pip, so `pip` works
# in it as in one python3 -m venv made. Where uv cannot be had, python3 -m venv and pip do it.
#
# Bytecode: these scripts let Python write .pyc files for what it imports (into .venv and the
# repository's __pycache__ folders, both ignored by git), also where the machine sets
# PYTHONDONTWRITEBYTECODE; otherwise every one of the test suite's processes would compile every
# module it imports (about 6 s each for the scientific stack). pip writes them at install time
# anyway; writing them on first import compiles only the modules that are used.
unset PYTHONDONTWRITEBYTECODE

uv_command() {
  # print the uv to use (on PATH, else the per-user copy, fetched on first use); fail where there is none
  if command -v uv >/dev/null 2>&1; then
    command -v uv
    return 0
  fi
  local home="${XDG_CACHE_HOME:-$HOME/.cache}/grav_design/uv"
  if [ ! -x "$home/bin/uv" ]; then
    rm -rf "$home.tmp"
    python3 -m pip install -q --disable-pip-version-check --target "$home.tmp" uv >/dev/null 2>&1 || return 1
    rm -rf "$home" && mv "$home.tmp" "$home" || return 1 # whole or not at all
  fi
  echo "$home/bin/uv"
}

venv_install() {
  local uv
  if uv=$(uv_command) \
    && UV_PYTHON_DOWNLOADS=never "$uv" venv -q --allow-existing --seed --python "$(command -v python3)" .venv \
    && . .venv/bin/activate \
    && "$uv" pip install -q -e "$1"; then
    return 0
  fi
  echo "(uv is not available here; installing with python3 -m venv and pip, about a minute)"
  python3 -m venv .venv
  . .venv/bin/activate
  python -m pip install -q --upgrade pip
  python -m pip install -q -e "$1"
}
