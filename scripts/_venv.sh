# Sourced by setup-and-demo.sh and setup-and-test.sh: make .venv, activate it and install the
# package editable with the given pip requirement (". " or ".[dev]").
# The installer is uv (https://docs.astral.sh/uv/, bootstrapped into the venv from PyPI):
# it installs the same releases as pip in about 15 s instead of about a minute (it unpacks
# wheels in parallel from its cache, ~/.cache/uv). --compile-bytecode writes the .pyc files
# as pip does (uv's default skips them; with PYTHONDONTWRITEBYTECODE set, as on some
# machines, every process would then compile every module it imports).
# Where uv cannot be had, pip does it.
venv_install() {
  python3 -m venv .venv
  . .venv/bin/activate
  if python -m pip install -q uv 2>/dev/null && python -m uv pip install -q --compile-bytecode -e "$1"; then
    return 0
  fi
  echo "(uv is not available here; installing with pip, about a minute)"
  python -m pip install -q --upgrade pip
  python -m pip install -q -e "$1"
}
