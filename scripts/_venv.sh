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
# Bytecode: the install compiles every installed module to .pyc (uv pip install
# --compile-bytecode, as pip does by default) and the repository's own packages (compileall into
# their __pycache__ folders, ignored by git), so that the user's later commands start from
# bytecode also where the machine sets PYTHONDONTWRITEBYTECODE: without it every grav-design
# process compiles each module it imports from source (a warm README simulate 0.94 s CPU instead
# of 0.65 s at load 13; bench/bench_startup.py). This costs about 25 s of CPU once (8,200 files
# for ". "; uv spreads it over the cores). These scripts also let Python write .pyc files for what
# it imports later in them (tests' own modules); otherwise every one of the test suite's processes
# would compile every module it imports.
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
    && "$uv" pip install -q --compile-bytecode -e "$1"; then
    compile_repository
    return 0
  fi
  echo "(uv is not available here; installing with python3 -m venv and pip, about a minute)"
  python3 -m venv .venv
  . .venv/bin/activate
  python -m pip install -q --upgrade pip
  python -m pip install -q -e "$1" # pip compiles what it installs to bytecode by default
  compile_repository
}

compile_repository() {
  # the editable install's own packages (not in site-packages, so no installer compiles them)
  python -m compileall -q -j 0 grav_design solvers >/dev/null || echo "(could not compile grav_design to bytecode; it compiles on import instead)"
}
