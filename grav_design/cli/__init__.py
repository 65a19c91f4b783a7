"""The ``grav-design`` command line: thin Typer commands over the public API.

Each command family lives in its own module (``hand_cmds``, ``grasp_cmds``, ...), which
exposes ``register(app)``. Heavy imports happen inside the command functions so that
``grav-design --help`` stays fast; the whole app is built on first use (``grav_design.cli.app``).
The console script runs a root that imports only the invoked command's module
(:func:`grav_design.cli._app.lazy_app`), and ``grav-design info FILE`` is answered without
Typer (:mod:`grav_design.cli.info_fast`).
"""

from __future__ import annotations

import sys
from typing import Any

_APP = None


def __getattr__(name: str) -> Any:
    """``grav_design.cli.app``: the Typer app, built on first access (PEP 562)."""
    global _APP
    if name == "app":
        if _APP is None:
            from grav_design.cli._app import build_app  # lazy: typer and every command module

            _APP = build_app()
        return _APP
    raise AttributeError(f"module 'grav_design.cli' has no attribute '{name}'")


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the exit code.

    ``info FILE [--json]`` is answered without building the Typer app (no typer or pydantic
    import: it starts in a fraction of the time); every other command line goes through the app.
    """
    args = sys.argv[1:] if argv is None else list(argv)
    from grav_design.cli.info_fast import fast_main

    rc = fast_main(args)
    if rc is not None:
        return rc
    from grav_design.cli._app import run  # lazy: typer; then only the invoked command's module

    return run(args)
