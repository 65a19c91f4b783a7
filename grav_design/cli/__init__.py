"""The ``grav-design`` command line: thin Typer commands over the public API.

Each command family lives in its own module (``hand_cmds``, ``grasp_cmds``, ...), which
exposes ``register(app)``. Heavy imports happen inside the command functions so that
``grav-design --help`` stays fast; the app itself is built on first use (``grav_design.cli.app``),
and ``grav-design info FILE`` is answered without it (:mod:`grav_design.cli.info_fast`).
"""

from __future__ import annotations

import sys
from typing import Any

_APP = None


def _build_app():
    """The Typer app with every command family registered (built on first use)."""
    import typer

    from grav_design.cli import (
        analysis_cmds,
        batch_cmds,
        dataset_cmds,
        demo_cmd,
        grasp_cmds,
        grav_cmds,
        hand_cmds,
        layout_cmds,
        objects_cmds,
        serve_cmds,
        simulate_cmds,
        stability_cmds,
        viz_cmds,
    )

    app = typer.Typer(
        name="grav-design",
        help="Grasp Interaction Volumes: what a hand holding a tool can still reach, and where to put the buttons.",
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
    )

    @app.callback()
    def _root(
        no_cache: bool = typer.Option(
            False,
            "--no-cache",
            help="Do not read or write the on-disk cache (object distance grids, built-in objects, "
            "template grasps; also GRAV_DESIGN_CACHE=off; GRAV_DESIGN_CACHE=FOLDER moves it).",
        ),
    ) -> None:
        """Grasp Interaction Volumes: what a hand holding a tool can still reach, and where to put the buttons."""
        if no_cache:
            from grav_design.cache import disable  # lazy: numpy; keeps grav-design --help fast

            disable()

    for module in (
        demo_cmd,
        hand_cmds,
        objects_cmds,
        grasp_cmds,
        simulate_cmds,
        stability_cmds,
        grav_cmds,
        analysis_cmds,
        layout_cmds,
        viz_cmds,
        batch_cmds,
        dataset_cmds,
        serve_cmds,
    ):
        module.register(app)
    return app


def __getattr__(name: str) -> Any:
    """``grav_design.cli.app``: the Typer app, built on first access (PEP 562)."""
    global _APP
    if name == "app":
        if _APP is None:
            _APP = _build_app()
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
    from grav_design.cli._common import run_app

    return run_app(__getattr__("app"), args)
