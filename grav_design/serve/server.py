"""The HTTP side of the design server: standard-library ``ThreadingHTTPServer``, JSON in and out.

Routes (see ``docs/serve.md``)::

    GET  /                  the design page (one self-contained HTML file, no network)
    GET  /api/info          what can be chosen
    GET  /api/health        {"ok": true}
    POST /api/simulate      simulate a grasp (template on an object, grasp JSON, YCB-Affordance record)
    POST /api/widget        one widget at a position: cost, reachability, boundary, spacing
    POST /api/layout        the layout optimiser on a GraV in memory
    POST /api/export        CSV / PLY / OBJ / GLB / npz / layout JSON (the file's bytes)
    POST /api/upload        a mesh file (?name=FILE&units=mm), body = the file's bytes

Every error is a JSON object ``{"error": sentence, "status": code}`` with that HTTP status;
an unexpected failure is a 500 with a sentence, never a traceback page.
"""

from __future__ import annotations

import json
import socket
import sys
import threading
import time
import traceback
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlsplit

from grav_design.errors import GravError
from grav_design.serve.hosts import check_host, is_loopback  # noqa: F401 (is_loopback: its old home, kept importable)
from grav_design.serve.page import page_html
from grav_design.serve.session import MAX_UPLOAD_BYTES, RequestError, Session

#: Largest JSON request body, bytes (uploads have their own limit).
MAX_JSON_BYTES = 4 * 1024 * 1024
#: Seconds a connection may stay silent before it is closed (a stalled client holds no thread).
SOCKET_TIMEOUT_S = 30.0

_POST = {"/api/simulate": "simulate", "/api/widget": "widget", "/api/layout": "layout"}


class _Handler(BaseHTTPRequestHandler):
    server_version = "grav-design-serve/1"
    protocol_version = "HTTP/1.1"
    timeout = SOCKET_TIMEOUT_S

    # quiet by default; the server's ``log`` decides
    def log_message(self, fmt: str, *args: Any) -> None:
        log = getattr(self.server, "log", None)
        if log is not None:
            log(f"{self.address_string()} {fmt % args}")

    def _session(self) -> Session:
        server = self.server
        assert isinstance(server, DesignServer)  # the handler class of DesignServer only
        return server.session

    # ---------------------------------------------------------------- answers
    def _send(self, status: int, body: bytes, ctype: str, extra: dict[str, str] | None = None) -> None:
        self.send_response(status)
        if not getattr(self, "_consumed", True):  # a body left unread would be read as the next request
            self.send_header("Connection", "close")
            self.close_connection = True
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, status: int, obj: Any) -> None:
        try:
            body = json.dumps(obj, allow_nan=False, default=_default).encode()
        except ValueError:  # an infinite or NaN number somewhere (e.g. a solver bound): JSON null
            body = json.dumps(_finite(obj), allow_nan=False, default=_default).encode()
        self._send(status, body, "application/json")

    def _error(self, status: int, sentence: str) -> None:
        self._json(status, {"error": sentence, "status": int(status)})

    # ---------------------------------------------------------------- reading
    def _body(self, limit: int) -> bytes:
        if self.headers.get("Transfer-Encoding", "").lower() == "chunked":
            raise RequestError("chunked request bodies are not accepted; send Content-Length.", 411)
        raw = self.headers.get("Content-Length")
        if raw is None:
            raise RequestError("the request needs a Content-Length header.", 411)
        try:
            n = int(raw)
        except ValueError:
            raise RequestError("the Content-Length header is not a number.") from None
        if n < 0:
            raise RequestError("the Content-Length header is negative.")
        if n > limit:
            self.close_connection = True
            raise RequestError(f"the request body is larger than {limit // 2**20} MB.", 413)
        data = self.rfile.read(n)
        self._consumed = True
        if len(data) != n:
            self.close_connection = True
            raise RequestError("the request body ended before its Content-Length.")
        return data

    def _json_body(self) -> dict:
        data = self._body(MAX_JSON_BYTES)
        if not data.strip():
            return {}
        try:
            obj = json.loads(data.decode("utf-8"), parse_constant=_no_constant)
        except UnicodeDecodeError:
            raise RequestError("the request body is not UTF-8 text.") from None
        except json.JSONDecodeError as exc:
            raise RequestError(f"the request body is not valid JSON (line {exc.lineno}, column {exc.colno}).") from None
        except RecursionError:
            raise RequestError("the request body is nested too deeply.") from None
        if not isinstance(obj, dict):
            raise RequestError("the request body must be a JSON object.")
        return obj

    # ---------------------------------------------------------------- dispatch
    def do_HEAD(self) -> None:  # noqa: N802
        self.do_GET()

    def do_GET(self) -> None:  # noqa: N802
        self._run(self._get)

    def do_POST(self) -> None:  # noqa: N802
        self._run(self._post)

    def _refuse(self) -> None:
        self._run(self._not_allowed)

    def _not_allowed(self, path: str) -> None:
        raise RequestError(f"{self.command} is not supported; use GET or POST.", 405)

    do_PUT = do_DELETE = do_PATCH = do_OPTIONS = _refuse

    def _run(self, fn) -> None:
        t0 = time.perf_counter()
        length = self.headers.get("Content-Length")
        self._consumed = length is None or length.strip() == "0"
        path = urlsplit(self.path).path
        try:
            fn(path)
        except RequestError as exc:
            self._error(exc.status, str(exc))
        except GravError as exc:
            self._error(HTTPStatus.UNPROCESSABLE_ENTITY, str(exc))
        except (BrokenPipeError, ConnectionResetError, socket.timeout):
            self.close_connection = True
        except Exception as exc:  # a bug or an unforeseen input: a sentence, the details in the log only
            sentence = _sentence(exc)
            if sentence is not None:
                self._error(HTTPStatus.UNPROCESSABLE_ENTITY, sentence)
            else:
                log = getattr(self.server, "log", None) or (lambda s: print(s, file=sys.stderr))
                log("internal error on " + path + ":\n" + traceback.format_exc())
                try:
                    self._error(
                        HTTPStatus.INTERNAL_SERVER_ERROR,
                        f"the server could not answer this request ({type(exc).__name__}); the server log has the details.",
                    )
                except OSError:
                    self.close_connection = True
        finally:
            stats = getattr(self.server, "stats", None)
            if stats is not None:
                stats.append((path, time.perf_counter() - t0))
                del stats[:-1000]

    def _get(self, path: str) -> None:
        session = self._session()
        if path in ("/", "/index.html"):
            self._send(
                200,
                page_html().encode(),
                "text/html; charset=utf-8",
                {"Content-Security-Policy": "default-src 'self' 'unsafe-inline' 'unsafe-eval' blob: data:"},
            )
        elif path == "/api/info":
            self._json(200, session.info())
        elif path == "/api/health":
            self._json(
                200, {"ok": True, "gravs": len(session.gravs), "uptime_s": round(time.time() - session.started, 1)}
            )
        elif path.startswith("/api/"):
            if path in _POST or path in ("/api/export", "/api/upload"):
                raise RequestError(f"{path} needs POST with a JSON body.", 405)
            raise RequestError(f"there is no endpoint {path[:60]} (see docs/serve.md).", 404)
        else:
            raise RequestError(f"there is no page {path[:60]}; open / for the design page.", 404)

    def _post(self, path: str) -> None:
        session = self._session()
        if path == "/api/upload":
            q = parse_qs(urlsplit(self.path).query)
            data = self._body(MAX_UPLOAD_BYTES)
            units = q.get("units")
            self._json(200, session.upload(data, (q.get("name") or [""])[0], units[0] if units else None))
            return
        if path == "/api/export":
            body = self._json_body()
            data, ctype, name = session.export(body)
            self._send(200, data, ctype, {"Content-Disposition": f'attachment; filename="{name}"'})
            return
        method = _POST.get(path)
        if method is None:
            if path in ("/api/info", "/api/health", "/"):
                raise RequestError(f"{path} needs GET.", 405)
            raise RequestError(f"there is no endpoint {path[:60]} (see docs/serve.md).", 404)
        body = self._json_body()
        self._json(200, getattr(session, method)(body))


def _finite(o: Any) -> Any:
    """``o`` with every non-finite float replaced by None (JSON has no inf or NaN)."""
    import math

    import numpy as np

    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(o) else None
    return o


def _no_constant(name: str):
    raise RequestError(f"the request body holds {name}, which is not JSON; send finite numbers.")


def _default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _sentence(exc: BaseException) -> str | None:
    """A sentence for validation errors that reach the server (pydantic, bad numbers)."""
    try:
        from pydantic import ValidationError
    except ImportError:  # pragma: no cover
        return None
    if isinstance(exc, ValidationError):
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ())) or "input"
        return f"invalid value for '{loc}': {err.get('msg', 'invalid')}."
    return None


class DesignServer(ThreadingHTTPServer):
    """A ThreadingHTTPServer holding a :class:`Session`; ``stats`` keeps (path, seconds) of
    the last 1000 requests."""

    daemon_threads = True
    allow_reuse_address = True
    request_queue_size = 16

    def __init__(self, address, session: Session, log=None):
        self.session = session
        self.log = log
        self.stats: list[tuple[str, float]] = []
        host = address[0]
        if ":" in host:
            self.address_family = socket.AF_INET6
        super().__init__(address, _Handler)

    @property
    def url(self) -> str:
        host, port = self.server_address[:2]
        if isinstance(host, bytes):  # typeshed's address type; an AF_INET(6) server holds a str
            host = host.decode()
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{port}"


def make_server(
    host: str = "127.0.0.1",
    port: int = 8765,
    allow_remote: bool = False,
    session: Session | None = None,
    log=None,
    **session_kwargs: Any,
) -> DesignServer:
    """A bound (not yet serving) design server; ``port=0`` picks a free port (``server.url``)."""
    check_host(host, allow_remote)
    if not 0 <= int(port) <= 65535:
        raise GravError(f"the port must be between 0 and 65535, got {port}.")
    try:
        return DesignServer((host, int(port)), session or Session(**session_kwargs), log=log)
    except OSError as exc:
        raise GravError(f"cannot listen on {host}:{port}: {exc.strerror or exc}.") from None


def serve_in_thread(server: DesignServer) -> threading.Thread:
    """Start ``server.serve_forever`` in a daemon thread (tests, notebooks); stop with
    ``server.shutdown(); server.server_close()``."""
    t = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True, name="grav-serve")
    t.start()
    return t
