"""grav_design.serve: the design server (``grav-design serve``), its page and a Python client.

    Session(ycb_dir=None, ycb_affordance_dir=None)   objects, hands, grasps, GraVs in memory (LRU)
    make_server(host="127.0.0.1", port=8765, allow_remote=False, ...) -> DesignServer
    serve_in_thread(server) -> Thread
    Client(url)                                      urllib client of the JSON requests

See ``docs/serve.md``. Nothing heavy is imported here.
"""

from grav_design.serve.client import Client, ServerError

__all__ = ["Client", "ServerError", "make_server", "serve_in_thread", "Session"]


def __getattr__(name: str):
    if name in ("make_server", "serve_in_thread"):
        from grav_design.serve import server  # lazy: PEP 562; a Client needs neither the server nor numba

        return getattr(server, name)
    if name == "Session":
        from grav_design.serve.session import Session  # lazy: PEP 562; a Client needs neither the server nor numba

        return Session
    raise AttributeError(name)
