"""Which addresses the design server may listen on (light: the CLI checks ``--host`` with it
before it loads the simulator, so a refusal is printed at once)."""

from __future__ import annotations

import ipaddress

from grav_design.errors import GravError


def is_loopback(host: str) -> bool:
    """True when ``host`` names only this machine (127.0.0.0/8, ::1, localhost)."""
    h = host.strip().strip("[]")
    if h.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def check_host(host: str, allow_remote: bool) -> None:
    """Refuse a non-loopback bind address unless ``allow_remote`` (one sentence)."""
    if not is_loopback(host) and not allow_remote:
        raise GravError(
            f"the design server listens on this machine only (127.0.0.1); binding to {host} would let "
            "other machines run simulations and read exports, so pass --allow-remote to do it on purpose."
        )
