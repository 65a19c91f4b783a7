"""CLI: ``grav-design serve``, the design server and its page (see docs/serve.md).

Library imports sit inside the command bodies on purpose: ``grav-design --help`` and
``grav-design info`` must start in <= 0.5 s (tests/test_imports.py).
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Optional

import typer


def serve_cmd(
    port: int = typer.Option(8765, "--port", "-p", help="TCP port (0: any free port)."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to listen on; loopback only unless --allow-remote."),
    allow_remote: bool = typer.Option(
        False, "--allow-remote", help="Allow a non-loopback --host: anyone who reaches the port can run simulations."
    ),
    ycb: Optional[Path] = typer.Option(
        None, "--ycb", help="Folder of YCB scans (<id>.ply, metres) offered as objects ycb:<id>."
    ),
    ycb_affordance: Optional[Path] = typer.Option(
        None,
        "--ycb-affordance",
        help="YCB-Affordance data folder (holding ycb_affordance/ and ycb/): its records become grasps.",
    ),
    no_token: bool = typer.Option(
        False,
        "--no-token",
        help="UNSAFE: serve the API without the per-launch token (scripted tests on a private machine only).",
    ),
    verbose: bool = typer.Option(False, "--verbose", help="Log every request on stderr."),
) -> None:
    """Serve the design page and the JSON requests (simulate, widget, layout, export) until Ctrl-C."""
    from grav_design.serve.hosts import check_host

    check_host(host, allow_remote)  # a refused --host is said before the simulator loads (about 2 s)
    from grav_design.serve.server import make_server

    log = (lambda s: typer.echo(s, err=True)) if verbose else None
    server = make_server(
        host,
        port,
        allow_remote=allow_remote,
        log=log,
        token=not no_token,
        ycb_dir=ycb,
        ycb_affordance_dir=ycb_affordance,
    )
    if no_token:
        typer.echo(
            "grav-design serve: WARNING: --no-token: any program of any user on this machine can use the API.",
            err=True,
        )
    typer.echo(f"grav-design serve: open {server.page_url} (Ctrl-C stops the server).", err=True)

    def stop(signum, frame):  # SIGTERM as Ctrl-C: the finally below removes the upload folder
        raise KeyboardInterrupt

    # SIGINT too, explicitly: a process started in the background of a non-interactive shell
    # inherits SIGINT ignored, and Python then installs no Ctrl-C handler of its own
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        server.serve_forever(poll_interval=0.25)
    except KeyboardInterrupt:
        typer.echo("stopped.", err=True)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        server.server_close()
        server.session.close()


def register(app: typer.Typer) -> None:
    """Add ``serve`` to the app."""
    app.command("serve")(serve_cmd)
