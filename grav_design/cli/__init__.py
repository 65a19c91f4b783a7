"""The ``grav-design`` command line: thin Typer commands over the public API.

Each command family lives in its own module (``hand_cmds``, ``grasp_cmds``, ...), which
exposes ``register(app)``. Heavy imports happen inside the command functions so that
``grav-design --help`` stays fast.
"""

from __future__ import annotations

import sys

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
from grav_design.cli._common import run_app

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
        False, "--no-cache", help="Do not read or write the on-disk cache of object distance grids "
        "(also GRAV_DESIGN_CACHE=off; GRAV_DESIGN_CACHE=FOLDER moves it)."
    ),
) -> None:
    """Grasp Interaction Volumes: what a hand holding a tool can still reach, and where to put the buttons."""
    if no_cache:
        from grav_design.cache import disable  # lazy: numpy; keeps grav-design --help fast

        disable()


for _module in (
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
    _module.register(app)


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the exit code."""
    return run_app(app, sys.argv[1:] if argv is None else argv)
