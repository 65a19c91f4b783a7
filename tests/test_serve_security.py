"""The design server against a hostile page in the user's browser and other local users (issue 27).

One test per attack of the audit; each would fail on the server before the fix. Every server
listens on loopback (127.0.0.1 / ::1) on an ephemeral port; every loop is bounded.
"""

from __future__ import annotations

import http.client
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from grav_design.serve import Client, ServerError
from grav_design.serve import server as server_mod
from grav_design.serve.server import (
    MAX_CONNECTIONS,
    REQUEST_DEADLINE_S,
    WATCHDOG_INTERVAL_S,
    make_server,
    serve_in_thread,
)
from grav_design.serve.session import NO_FILE_BLOCKERS
from grav_design.serve.uploads import MAX_UPLOAD_VERTICES, UploadStore, check_counts, read_obj

REPO = Path(__file__).resolve().parents[1]
KNIFE = {"object": "knife", "template": "index_finger_extension", "frame": "handle", "fingers": ["index"]}


@pytest.fixture(scope="module")
def server():
    srv = make_server("127.0.0.1", 0)
    serve_in_thread(srv)
    yield srv
    srv.shutdown()
    srv.server_close()
    srv.session.close()


@pytest.fixture(scope="module")
def grav_id(server):
    return Client(server.url, token=server.token, timeout_s=240).simulate(**KNIFE, step_deg=15, scene=False)["grav_id"]


def request(server, method, path, body=None, headers=None, auth=True, timeout=60):
    """One request over http.client; ``headers`` may override or (value None) drop the defaults."""
    host, port = server.server_address[:2]
    h = {"Host": f"{host}:{port}"}
    if auth and server.token:
        h["Authorization"] = f"Bearer {server.token}"
    if body is not None:
        h["Content-Type"] = "application/json"
    h.update(headers or {})
    h = {k: v for k, v in h.items() if v is not None}
    conn = http.client.HTTPConnection(host, port, timeout=timeout)
    try:
        conn.request(method, path, body=body, headers=h)
        r = conn.getresponse()
        return r.status, r.read(), {k.lower(): v for k, v in r.getheaders()}
    finally:
        conn.close()


def json_error(status, data, headers, want):
    assert status == want, (status, data[:300])
    assert headers["content-type"] == "application/json"
    err = json.loads(data)
    assert err["status"] == want and isinstance(err["error"], str) and err["error"].endswith((".", ")"))
    return err["error"]


def exchange(server, payload: bytes, timeout=30) -> bytes:
    host, port = server.server_address[:2]
    with socket.create_connection((host, port), timeout=timeout) as s:
        s.sendall(payload)
        try:
            s.shutdown(socket.SHUT_WR)
        except OSError:
            pass
        out = b""
        while True:
            try:
                chunk = s.recv(65536)
            except ConnectionResetError:
                return out
            if not chunk:
                return out
            out += chunk


def parse_raw(answer: bytes):
    head, _, body = answer.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {k.lower(): v.strip() for k, _, v in (ln.partition(":") for ln in lines[1:])}
    return status, body, headers


# ------------------------------------------------------------------------------ 1. DNS rebinding
def test_host_header_must_name_this_server(server):
    """A page on evil.example.com whose name was re-pointed at 127.0.0.1 sends its own Host: refused."""
    port = server.server_address[1]
    for path in ("/", "/api/info", "/api/health"):
        for host in ("evil.example.com", f"evil.example.com:{port}", "127.0.0.1", f"127.0.0.1:{port + 1}", ""):
            msg = json_error(*request(server, "GET", path, headers={"Host": host}), 403)
            assert "Host" in msg
        for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"[::1]:{port}", f"LOCALHOST:{port}"):
            st, _, _ = request(server, "GET", path, headers={"Host": host})
            assert st == 200, (path, host)
    # no Host header at all (HTTP/1.0)
    st, body, h = parse_raw(exchange(server, b"GET /api/health HTTP/1.0\r\n\r\n"))
    json_error(st, body, h, 403)


def test_ipv6_loopback_server_takes_its_own_host():
    if not socket.has_ipv6:
        pytest.skip("no IPv6 on this machine")
    try:
        srv = make_server("::1", 0)
    except Exception as exc:  # noqa: BLE001 - a container without ::1
        pytest.skip(f"cannot listen on ::1 ({exc})")
    serve_in_thread(srv)
    try:
        port = srv.server_address[1]
        assert srv.url == f"http://[::1]:{port}"
        assert Client(srv.page_url).health()["ok"]
        st, _, _ = request(srv, "GET", "/api/health", headers={"Host": "evil.example"})
        assert st == 403
    finally:
        srv.shutdown()
        srv.server_close()
        srv.session.close()


# ------------------------------------------------------------------------------ 2. cross-site requests
def test_cross_site_requests_are_refused_before_any_work(server, grav_id, monkeypatch):
    calls = []
    for name in ("simulate", "export", "widget", "layout", "upload_from"):
        real = getattr(server.session, name)
        monkeypatch.setattr(server.session, name, lambda *a, _r=real, _n=name, **k: calls.append(_n) or _r(*a, **k))
    body = json.dumps(KNIFE).encode()
    evil = "https://evil.example"
    # the audit's "simple" request: text/plain, no preflight, cross-site Origin (with or without a token)
    for auth in (False, True):
        msg = json_error(
            *request(server, "POST", "/api/simulate", body, {"Origin": evil, "Content-Type": "text/plain"}, auth=auth),
            403,
        )
        assert "evil.example" in msg
    exp = json.dumps({"grav_id": grav_id, "format": "csv"}).encode()
    json_error(*request(server, "POST", "/api/export", exp, {"Origin": evil}), 403)
    json_error(*request(server, "POST", "/api/export", exp, {"Origin": "null"}), 403)
    port = server.server_address[1]
    json_error(*request(server, "POST", "/api/export", exp, {"Origin": f"http://127.0.0.1:{port + 1}"}), 403)
    json_error(*request(server, "POST", "/api/export", exp, {"Sec-Fetch-Site": "cross-site"}), 403)
    json_error(*request(server, "GET", "/api/info", None, {"Origin": evil}), 403)
    # the server's own page: a form or text/plain body is still refused (415), before any work
    own = f"http://127.0.0.1:{port}"
    for ctype in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", None):
        msg = json_error(*request(server, "POST", "/api/export", exp, {"Origin": own, "Content-Type": ctype}), 415)
        assert "application/json" in msg
    json_error(
        *request(server, "POST", "/api/upload?name=a.stl", b"solid", {"Content-Type": "text/plain", "Origin": own}),
        415,
    )
    assert calls == []
    # the same request from the server's own page with JSON and the token works
    st, data, _ = request(server, "POST", "/api/export", exp, {"Origin": own, "Sec-Fetch-Site": "same-origin"})
    assert st == 200 and b"," in data[:2000]
    assert calls == ["export"]


# ------------------------------------------------------------------------------ 3. the token
API = [
    ("GET", "/api/info", None),
    ("GET", "/api/health", None),
    ("POST", "/api/simulate", b"{}"),
    ("POST", "/api/widget", b"{}"),
    ("POST", "/api/layout", b"{}"),
    ("POST", "/api/export", b"{}"),
    ("POST", "/api/nothing", b"{}"),
    ("GET", "/api/nothing", None),
]


def test_every_api_request_needs_the_token(server, monkeypatch):
    compared = []
    real = server_mod.hmac.compare_digest
    monkeypatch.setattr(server_mod.hmac, "compare_digest", lambda a, b: compared.append(1) or real(a, b))
    wrong = "x" * len(server.token)
    for method, path, body in API:
        for auth in (None, f"Bearer {wrong}", f"Basic {server.token}", server.token, "Bearer"):
            st, data, h = request(server, method, path, body, {"Authorization": auth}, auth=False)
            msg = json_error(st, data, h, 401)
            assert "token" in msg and h.get("www-authenticate") == "Bearer"
    st, _, _ = request(
        server, "POST", "/api/upload?name=a.stl", b"x", {"Content-Type": "application/octet-stream"}, auth=False
    )
    assert st == 401
    assert compared  # the token is compared in constant time (hmac.compare_digest)
    for method, path, body in API[:2]:
        assert request(server, method, path, body)[0] == 200
    # the page itself needs no token and holds none; it reads it from its address
    st, page, h = request(server, "GET", "/", auth=False)
    assert st == 200 and server.token.encode() not in page
    assert b"Authorization" in page and b"sessionStorage" in page and b"replaceState" in page
    assert h["x-frame-options"] == "DENY" and "frame-ancestors 'none'" in h["content-security-policy"]
    # a new random token per launch, long enough to be unguessable
    other = make_server("127.0.0.1", 0)
    try:
        assert other.token != server.token and len(server.token) >= 43
        assert re.fullmatch(r"[A-Za-z0-9_-]+", server.token)
        assert other.page_url == f"{other.url}/?token={other.token}"
    finally:
        other.server_close()
        other.session.close()


def test_client_takes_the_token_from_the_printed_address(server):
    assert Client(server.page_url).health()["ok"]
    assert Client(server.url, token=server.token).info()["format"] == "grav-design-serve/1"
    with pytest.raises(ServerError) as exc:
        Client(server.url).health()
    assert exc.value.status == 401 and "token" in str(exc.value)


def test_no_token_mode_is_explicit_and_still_checks_host_and_origin():
    srv = make_server("127.0.0.1", 0, token=False)
    serve_in_thread(srv)
    try:
        assert srv.token is None and srv.page_url == srv.url + "/"
        assert Client(srv.url).health()["ok"]
        assert request(srv, "GET", "/api/health", headers={"Host": "evil.example"})[0] == 403
        assert request(srv, "GET", "/api/health", headers={"Origin": "https://evil.example"})[0] == 403
    finally:
        srv.shutdown()
        srv.server_close()
        srv.session.close()
    with pytest.raises(Exception, match="16 characters"):
        make_server("127.0.0.1", 0, token="short")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_cli_prints_the_token_address_and_a_signal_removes_the_uploads(tmp_path, sig):
    """The start line is http://127.0.0.1:PORT/?token=T; SIGTERM and SIGINT both remove the
    upload folder and end the process (within the 10 s wait; about 0.3 s on a quiet machine,
    measured by hand in issue 27; not a timed assertion, as the interpreter's exit alone can
    take seconds on a loaded machine)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp), "PYTHONPATH": str(REPO)}
    exe = Path(sys.executable).with_name("grav-design")
    proc = subprocess.Popen(
        [str(exe), "serve", "--port", "0"], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env, text=True
    )
    try:
        line = ""
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if "open http" in line or not line:
                break
        m = re.search(r"open (http://127\.0\.0\.1:(\d+)/\?token=([A-Za-z0-9_-]{43,})) ", line)
        assert m, line
        c = Client(m.group(1), timeout_s=120)
        assert c.health()["ok"]
        obj = tmp_path / "cube.obj"
        obj.write_text(_cube_obj(20.0))
        assert c.upload(obj, units="mm")["faces"] == 12
        folders = list(tmp.glob("grav-serve-*"))
        assert len(folders) == 1 and list(folders[0].rglob("cube.obj"))
        proc.send_signal(sig)
        proc.wait(timeout=10)
        assert not list(tmp.glob("grav-serve-*")), "the upload folder outlived the server"
        rest = proc.stderr.read()
        assert "Traceback" not in rest and "stopped." in rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# ------------------------------------------------------------------------------ 4. no file reads
_PROBE = "grav-probe-7f3a"


def _cube_obj(size_mm: float, origin=(0.0, 0.0, 0.0)) -> str:
    s, (ox, oy, oz) = size_mm, origin
    v = [(x * s + ox, y * s + oy, z * s + oz) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    f = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    return "".join(f"v {a:g} {b:g} {c:g}\n" for a, b, c in v) + "".join(f"f {' '.join(map(str, q))}\n" for q in f)


#: Every field of every request that could name a file, with PATH where the path goes. The
#: inventory test below checks that every key the session reads from a body is listed here.
FIELD_CASES = {
    "simulate.object": ("/api/simulate", {**KNIFE, "object": "PATH"}),
    "simulate.object_ycb": ("/api/simulate", {**KNIFE, "object": "ycb:PATH"}),
    "simulate.object_upload": ("/api/simulate", {**KNIFE, "object": "upload:PATH"}),
    "simulate.template": ("/api/simulate", {**KNIFE, "template": "PATH"}),
    "simulate.frame": ("/api/simulate", {**KNIFE, "frame": "PATH"}),
    "simulate.hand": ("/api/simulate", {**KNIFE, "hand": "PATH"}),
    "simulate.hand_spec": ("/api/simulate", {**KNIFE, "hand": {"format": "PATH", "name": "PATH"}}),
    "simulate.variant": ("/api/simulate", {**KNIFE, "variant": [{"op": "PATH", "finger": "PATH"}]}),
    "simulate.fingers": ("/api/simulate", {**KNIFE, "fingers": ["PATH"]}),
    "simulate.elements": ("/api/simulate", {**KNIFE, "elements": ["PATH"]}),
    "simulate.grasp_object": (
        "/api/simulate",
        {
            "grasp": {
                "hand": "adult-male-50",
                "wrist_pose": {},
                "angles_deg": {},
                "roles": {},
                "object": {"source": "PATH"},
            }
        },
    ),
    "simulate.grasp_hand": (
        "/api/simulate",
        {"grasp": {"hand": "PATH", "wrist_pose": {}, "angles_deg": {}, "roles": {}}},
    ),
    "simulate.affordance_record": ("/api/simulate", {"affordance_record": "PATH"}),
    "simulate.base_grav_id": ("/api/simulate", {"base_grav_id": "PATH", "fingers": ["index"]}),
    "simulate.joint_model": ("/api/simulate", {**KNIFE, "joint_model": "PATH"}),
    "widget.grav_id": ("/api/widget", {"grav_id": "PATH", "widget": {}, "position_mm": [0, 0, 0]}),
    "widget.widget": (
        "/api/widget",
        {"grav_id": "GID", "widget": {"name": "PATH", "kind": "PATH"}, "position_mm": [0, 0, 0]},
    ),
    "widget.others": ("/api/widget", {"grav_id": "GID", "widget": {}, "position_mm": [0, 0, 0], "others": ["PATH"]}),
    "layout.grav_id": ("/api/layout", {"grav_id": "PATH", "widgets": []}),
    "layout.widgets": ("/api/layout", {"grav_id": "GID", "widgets": "PATH"}),
    "layout.widget_file": ("/api/layout", {"grav_id": "GID", "widgets": {"widgets": "PATH"}}),
    "layout.forbid_json": (
        "/api/layout",
        {"grav_id": "GID", "widgets": [{"name": "a"}], "constraints": {"forbid": ["PATH"]}},
    ),
    "layout.forbid_mesh": (
        "/api/layout",
        {"grav_id": "GID", "widgets": [{"name": "a"}], "constraints": {"forbid": ["forbid:mesh:PATH"]}},
    ),
    "layout.forbid_obstruct_mesh": (
        "/api/layout",
        {"grav_id": "GID", "widgets": [{"name": "a"}], "constraints": {"forbid": ["obstruct:mesh:PATH"]}},
    ),
    "layout.forbid_dict_mesh": (
        "/api/layout",
        {
            "grav_id": "GID",
            "widgets": [{"name": "a"}],
            "constraints": {"forbid": [{"kind": "forbid", "shape": "mesh", "path": "PATH"}]},
        },
    ),
    "layout.forbid_dict_path": (
        "/api/layout",
        {
            "grav_id": "GID",
            "widgets": [{"name": "a"}],
            "constraints": {"forbid": [{"kind": "forbid", "shape": "sphere", "path": "PATH"}]},
        },
    ),
    "layout.forbid_single": (
        "/api/layout",
        {"grav_id": "GID", "widgets": [{"name": "a"}], "constraints": {"forbid": "PATH"}},
    ),
    "layout.comovement": (
        "/api/layout",
        {"grav_id": "GID", "widgets": [{"name": "a"}], "constraints": {"comovement": "PATH"}},
    ),
    "export.grav_id": ("/api/export", {"grav_id": "PATH", "format": "csv"}),
    "export.format": ("/api/export", {"grav_id": "GID", "format": "PATH"}),
    "export.frame": ("/api/export", {"grav_id": "GID", "format": "csv", "frame": "PATH"}),
    "export.view": ("/api/export", {"grav_id": "GID", "format": "gif", "view": "PATH"}),
}

_SESSION_KEYS = {
    # key the session reads from a request body -> the FIELD_CASES that probe it
    "object": "simulate.object",
    "template": "simulate.template",
    "frame": "simulate.frame",
    "hand": "simulate.hand",
    "variant": "simulate.variant",
    "fingers": "simulate.fingers",
    "elements": "simulate.elements",
    "grasp": "simulate.grasp_object",
    "affordance_record": "simulate.affordance_record",
    "base_grav_id": "simulate.base_grav_id",
    "joint_model": "simulate.joint_model",
    "grav_id": "widget.grav_id",
    "widget": "widget.widget",
    "others": "widget.others",
    "position_mm": None,  # numbers only
    "min_spacing_mm": None,
    "rest_clearance_mm": None,
    "step_deg": None,
    "rom_tolerance_deg": None,
    "other_fingers_block": None,  # true / false
    "scene": None,
    "volume": None,
    # the grasp request's search and check options: numbers, booleans and a digit name only
    "search": None,
    "allow_invalid": None,
    "mass_g": None,
    "near_mm": None,
    "near_part": None,
    "approach": None,
    "roll_deg": None,
    "slide_mm": None,
    "widgets": "layout.widgets",
    "constraints": "layout.forbid_json",
    "format": "export.format",
    "view": "export.view",
}


def test_the_field_inventory_covers_every_key_the_session_reads():
    src = (REPO / "grav_design" / "serve" / "session.py").read_text()
    keys = set(re.findall(r'_get\(body, "(\w+)"', src)) | set(re.findall(r'body\.get\("(\w+)"', src))
    keys |= set(re.findall(r'body\["(\w+)"\]', src))
    assert keys and keys <= set(_SESSION_KEYS), sorted(keys - set(_SESSION_KEYS))
    assert all(v is None or v in FIELD_CASES for v in _SESSION_KEYS.values())
    # every layout constraint is a number (or a pair of numbers) except the two probed above: a
    # new constraint fails here until it is probed too
    from grav_design.layout.optimize import DEFAULTS

    numbers = {"min_spacing_mm", "rest_clearance_mm", "time_limit_s", "max_candidates", "voxel_mm"}
    numbers |= {"reach_tolerance_mm", "guarded_band", "max_cost_deg", "contact_tolerance_mm"}
    assert set(DEFAULTS) == numbers | {"forbid", "comovement"}


_WATCH: dict = {"on": False, "seen": []}


def _audit(event, args):
    if _WATCH["on"] and event in ("open", "os.listdir", "os.scandir", "glob.glob", "shutil.copyfile"):
        if _PROBE in str(args[0] if args else ""):
            _WATCH["seen"].append((event, str(args[0])))


sys.addaudithook(_audit)


def test_no_request_field_reads_or_probes_a_file(server, grav_id, tmp_path, monkeypatch):
    """Each field gets a path to a file that exists and to one that does not: the answers are
    the same 4xx sentence, and no open(), stat() or listing touched either path."""
    probe = tmp_path / _PROBE
    probe.mkdir()
    (probe / "b.json").write_text(
        json.dumps([{"kind": "forbid", "shape": "sphere", "centre_mm": [0, 0, 0], "radius_mm": 5}])
    )
    (probe / "b.obj").write_text(_cube_obj(20.0))
    stats = []
    real_stat, real_lstat = os.stat, os.lstat

    def stat(p, *a, **k):
        if _PROBE in str(p):
            stats.append(str(p))
        return real_stat(p, *a, **k)

    def lstat(p, *a, **k):
        if _PROBE in str(p):
            stats.append(str(p))
        return real_lstat(p, *a, **k)

    monkeypatch.setattr(os, "stat", stat)
    monkeypatch.setattr(os, "lstat", lstat)
    _WATCH["on"] = True
    try:
        for name, (path, body) in FIELD_CASES.items():
            for ext in ("json", "obj"):
                for form in ("{}", "../../../..{}"):
                    answers = set()
                    for stem in ("b", "m"):  # b exists, m does not; same length
                        target = form.format(probe / f"{stem}.{ext}")
                        text = json.dumps(body).replace("GID", grav_id).replace("PATH", target)
                        st, data, h = request(server, "POST", path, text.encode())
                        assert 400 <= st < 500, (name, target, st, data[:300])
                        msg = json.loads(data)["error"]
                        answers.add((st, re.sub(_PROBE + r"/[bm]", "<N>", msg)))
                    assert len(answers) == 1, (name, answers)
                    if name.startswith("layout.forbid"):
                        assert answers == {(422, NO_FILE_BLOCKERS)}, (name, answers)
    finally:
        _WATCH["on"] = False
    assert not _WATCH["seen"], _WATCH["seen"][:5]
    assert not stats, stats[:5]


def test_inline_and_uploaded_blockers_still_work(server, grav_id, tmp_path):
    c = Client(server.page_url, timeout_s=240)
    lay = c.layout(grav_id, [{"name": "a", "size_mm": 8}], time_limit_s=20)
    p = np.array(lay["widgets"][0]["position_mm"])
    box = f"forbid:box:{p[0] - 15:g},{p[1] - 15:g},{p[2] - 15:g},{p[0] + 15:g},{p[1] + 15:g},{p[2] + 15:g}"
    moved = c.layout(grav_id, [{"name": "a", "size_mm": 8}], time_limit_s=20, forbid=[box])
    q = np.array(moved["widgets"][0]["position_mm"])
    assert np.max(np.abs(q - p)) > 15 - 1e-6  # the widget left the forbidden box
    # an uploaded mesh as a blocker, by its upload id: a cube of 30 mm around the first position
    obj = tmp_path / "blk.obj"
    obj.write_text(_cube_obj(30.0, origin=p - 15.0))
    up = c.upload(obj, units="mm")["object"]
    for form in (f"forbid:mesh:{up}", {"kind": "forbid", "shape": "mesh", "upload": up}):
        viam = c.layout(grav_id, [{"name": "a", "size_mm": 8}], time_limit_s=20, forbid=[form])
        r = np.array(viam["widgets"][0]["position_mm"])
        assert np.max(np.abs(r - p)) > 15 - 1e-6, form


# ------------------------------------------------------------------------------ 5. uploads
def _post_upload(server, name: str, data: bytes | None = None, fileobj=None, length=None):
    host, port = server.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=120)
    try:
        conn.putrequest("POST", f"/api/upload?name={name}&units=mm")
        conn.putheader("Authorization", f"Bearer {server.token}")
        conn.putheader("Content-Type", "application/octet-stream")
        conn.putheader("Content-Length", str(len(data) if data is not None else length))
        conn.endheaders()
        if data is not None:
            conn.send(data)
        else:
            for block in iter(lambda: fileobj.read(1 << 20), b""):
                conn.send(block)
        r = conn.getresponse()
        return r.status, json.loads(r.read())
    finally:
        conn.close()


def test_refused_and_evicted_uploads_are_deleted_at_once(server):
    store = server.session.uploads
    before = set(store.files_on_disk())
    for name, data in [
        ("junk.ply", b"not a mesh at all"),
        ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        ("bad.obj", b"v 0 0 0\nf 1 2 9\n"),
        ("noface.stl", b"solid x\nendsolid x\n"),
    ]:
        st, err = _post_upload(server, name, data)
        assert st == 400 and err["status"] == 400, (name, err)
        assert "/" not in err["error"].split(":", 1)[1], err  # base names only
        assert set(store.files_on_disk()) == before, name
    ids = []
    for k in range(10):
        st, res = _post_upload(server, f"cube{k}.obj", _cube_obj(20.0 + k).encode())
        assert st == 200 and res["faces"] == 12, res
        ids.append(res["object"])
    files = store.files_on_disk()
    assert len(files) == store.keep == 8 and {f.name for f in files} == {f"cube{k}.obj" for k in range(2, 10)}
    info = Client(server.page_url).info()["objects"]["uploads"]
    assert info == ids[2:]
    with pytest.raises(ServerError) as exc:  # the evicted ones are gone, also from the object cache
        Client(server.page_url).simulate(object=ids[0], template="medium_wrap", scene=False)
    assert exc.value.status == 404


def test_one_upload_is_parsed_at_a_time(server, monkeypatch):
    active, peak = [0], [0]
    lock = threading.Lock()
    real = UploadStore._read

    def slow(path, name, units):
        with lock:
            active[0] += 1
            peak[0] = max(peak[0], active[0])
        time.sleep(0.3)
        try:
            return real(path, name, units)
        finally:
            with lock:
                active[0] -= 1

    monkeypatch.setattr(UploadStore, "_read", staticmethod(slow))
    results = []
    threads = [
        threading.Thread(
            target=lambda k=k: results.append(_post_upload(server, f"par{k}.obj", _cube_obj(30 + k).encode()))
        )
        for k in range(3)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert [r[0] for r in results] == [200, 200, 200] and peak[0] == 1


def test_obj_reader_matches_trimesh_within_three_times_the_file_size(tmp_path):
    import tracemalloc

    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=5, radius=40.0)  # 10,242 vertices, 20,480 faces
    quads = tmp_path / "sphere.obj"
    mesh.export(quads)
    size = quads.stat().st_size
    tracemalloc.start()
    v, f = read_obj(quads, "sphere.obj")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    ref = trimesh.load(quads, file_type="obj", process=False)
    np.testing.assert_allclose(v, ref.vertices, atol=1e-6)
    np.testing.assert_array_equal(f, ref.faces)
    assert peak <= 3 * size, (peak, size)
    # polygons, v/vt/vn and negative indices
    poly = tmp_path / "quad.obj"
    poly.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -2 -1\n")
    v, f = read_obj(poly, "quad.obj")
    assert f.tolist() == [[0, 1, 2], [0, 2, 3], [0, 2, 3]]


def _quad_ply(binary: bool) -> bytes:
    """Two quads (a unit square, twice) with normals and colours: a layout beyond plain triangles."""
    import struct

    head = (
        "ply\nformat {} 1.0\ncomment made by a test\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nproperty float nx\nproperty uchar red\nelement face 2\n"
        "property uchar flags\nproperty list uchar int vertex_indices\nproperty float quality\nend_header\n"
    ).format("binary_little_endian" if binary else "ascii")
    pts = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    if not binary:
        body = "".join(f"{x} {y} {z} 0.5 200\n" for x, y, z in pts) + "7 4 0 1 2 3 1.5\n7 4 0 1 2 3 1.5\n"
        return (head + body).encode()
    body = b"".join(struct.pack("<ffffB", x, y, z, 0.5, 200) for x, y, z in pts)
    body += struct.pack("<BBiiiif", 7, 4, 0, 1, 2, 3, 1.5) * 2
    return head.encode() + body


@pytest.mark.parametrize("fmt", ["ascii.ply", "binary.ply", "binary.stl", "ascii.stl", "ascii.off"])
def test_the_other_streaming_readers_match_trimesh_within_three_times_the_file_size(tmp_path, fmt):
    import tracemalloc

    import trimesh

    from grav_design.serve.uploads import READERS

    mesh = trimesh.creation.icosphere(subdivisions=5, radius=40.0)
    enc, suffix = fmt.split(".")
    p = tmp_path / f"m.{suffix}"
    if suffix == "ply":
        p.write_bytes(trimesh.exchange.ply.export_ply(mesh, encoding=enc))
    elif suffix == "stl":
        p.write_bytes(
            trimesh.exchange.stl.export_stl(mesh)
            if enc == "binary"
            else trimesh.exchange.stl.export_stl_ascii(mesh).encode()
        )
    else:
        p.write_text(trimesh.exchange.off.export_off(mesh))
    reader = READERS[f".{suffix}"]
    tracemalloc.start()
    v, f = reader(p, p.name)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    ref = trimesh.load(p, process=False)
    np.testing.assert_allclose(v, ref.vertices, atol=1e-5)
    np.testing.assert_array_equal(f, ref.faces)
    assert peak <= 3 * p.stat().st_size, (peak, p.stat().st_size)
    if suffix == "ply":  # polygons, extra vertex and face properties: fan triangles of the quads
        q = tmp_path / "q.ply"
        q.write_bytes(_quad_ply(enc == "binary"))
        v, f = reader(q, q.name)
        assert v.tolist() == [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
        assert f.tolist() == [[0, 1, 2], [0, 2, 3]] * 2


def test_a_vertex_count_over_the_cap_is_refused_before_any_array(tmp_path):
    import tracemalloc

    p = tmp_path / "many.obj"
    with open(p, "wb") as fh:
        line = b"v 0.123456 0.234567 0.345678\n"  # 29 bytes: an 18 MB file
        block = line * 100_000
        n = 0
        while n <= MAX_UPLOAD_VERTICES:
            fh.write(block)
            n += 100_000
        fh.write(b"f 1 2 3\n")
    tracemalloc.start()
    with pytest.raises(Exception, match=f"{MAX_UPLOAD_VERTICES:,} vertices"):
        check_counts(p, "many.obj")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 3 * 2**20 < p.stat().st_size / 5, peak  # blocks of 1 MB, never the file


_SERVER_SCRIPT = """
import sys
from grav_design.serve.server import make_server
srv = make_server("127.0.0.1", 0)
print(srv.server_address[1], srv.token, flush=True)
srv.serve_forever(poll_interval=0.1)
"""


def _hwm_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc to read the server's peak memory")
def test_a_32_mb_upload_without_faces_raises_peak_memory_by_at_most_100_mb(tmp_path):
    obj = tmp_path / "vonly.obj"
    line = b"v 0.123456 0.234567 0.345678\n"
    with open(obj, "wb") as fh:
        fh.write(line * (32 * 2**20 // len(line)))
    env = {**os.environ, "PYTHONPATH": str(REPO), "TMPDIR": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-c", _SERVER_SCRIPT], stdout=subprocess.PIPE, env=env, text=True)
    try:
        port, token = proc.stdout.readline().split()

        class S:
            server_address = ("127.0.0.1", int(port))

        S.token = token
        c = Client(f"http://127.0.0.1:{port}/?token={token}")
        c.health()
        base = _hwm_mb(proc.pid)
        with open(obj, "rb") as fh:
            st, err = _post_upload(S, "vonly.obj", fileobj=fh, length=obj.stat().st_size)
        assert st == 400 and "no faces" in err["error"]
        rise = _hwm_mb(proc.pid) - base
        assert rise <= 100, f"peak memory rose by {rise:.0f} MB"
        assert not [p for p in tmp_path.glob("grav-serve-*/**/*") if p.is_file()]  # refused: deleted
    finally:
        proc.terminate()
        proc.wait(timeout=10)


# ------------------------------------------------------------------------------ 6. slow clients
def test_deadline_and_cap_defaults():
    assert REQUEST_DEADLINE_S + WATCHDOG_INTERVAL_S <= 45  # a slow client is gone within 45 s
    assert MAX_CONNECTIONS > 60  # 60 slow clients leave room for /api/health
    srv = make_server("127.0.0.1", 0)
    try:
        assert srv.request_deadline_s == REQUEST_DEADLINE_S and srv.max_connections == MAX_CONNECTIONS
    finally:
        srv.server_close()
        srv.session.close()


def test_slow_clients_are_dropped_at_the_deadline_and_health_keeps_answering():
    deadline = 2.0
    srv = make_server("127.0.0.1", 0, request_deadline_s=deadline)
    serve_in_thread(srv)
    socks: list[socket.socket] = []
    try:
        host, port = srv.server_address[:2]
        payload = f"GET /api/health HTTP/1.1\r\nHost: {host}:{port}\r\nX-Pad: {'a' * 200}\r\n\r\n".encode()
        for _ in range(60):
            s = socket.create_connection((host, port), timeout=10)
            s.setblocking(False)
            socks.append(s)
        t0 = time.monotonic()
        sent, worst, closed_at = 0, 0.0, {}
        c = Client(srv.page_url, timeout_s=10)
        while time.monotonic() - t0 < deadline + 2.0 and len(closed_at) < len(socks):  # bounded
            for k, s in enumerate(socks):  # one byte each, round robin: a slow-loris drip
                if k in closed_at:
                    continue
                try:
                    if sent < len(payload) - 4:
                        s.send(payload[sent : sent + 1])
                    data = s.recv(4096)
                    if data == b"" or b"408" in data:
                        closed_at[k] = time.monotonic() - t0
                except BlockingIOError:
                    pass
                except OSError:
                    closed_at[k] = time.monotonic() - t0
            sent += 1
            h0 = time.monotonic()
            assert c.health()["ok"]
            worst = max(worst, time.monotonic() - h0)
            time.sleep(0.05)
        assert worst <= 1.0, worst
        assert len(closed_at) == 60, f"{60 - len(closed_at)} slow clients still connected"
        assert max(closed_at.values()) <= deadline + 1.0, max(closed_at.values())
        assert sent < len(payload) - 4  # they were still sending when dropped
        for _ in range(40):  # the threads are gone too
            if srv.active <= 1:
                break
            time.sleep(0.05)
        assert srv.active <= 1
        # a body that stalls half way: 408 in the documented form
        with socket.create_connection((host, port), timeout=10) as s:
            s.sendall(
                f"POST /api/widget HTTP/1.1\r\nHost: {host}:{port}\r\nAuthorization: Bearer {srv.token}\r\n"
                'Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{"grav'.encode()
            )
            t1 = time.monotonic()
            out = b""
            while True:
                chunk = s.recv(4096)
                if not chunk:
                    break
                out += chunk
            assert time.monotonic() - t1 <= deadline + 1.0
        st, body, h = parse_raw(out)
        assert "arrive within" in json_error(st, body, h, 408)
    finally:
        for s in socks:
            s.close()
        srv.shutdown()
        srv.server_close()
        srv.session.close()


def _read_all(s: socket.socket) -> bytes:
    out = b""
    while True:
        chunk = s.recv(4096)
        if not chunk:
            return out
        out += chunk


def test_connections_beyond_the_cap_get_a_503_json_and_health_still_answers():
    from grav_design.serve.server import HEALTH_OVERFLOW

    srv = make_server("127.0.0.1", 0, max_connections=4, request_deadline_s=5.0)
    serve_in_thread(srv)
    idle = []
    try:
        host, port = srv.server_address[:2]
        head = f"Host: {host}:{port}\r\nAuthorization: Bearer {srv.token}\r\n"
        for _ in range(4):
            idle.append(socket.create_connection((host, port), timeout=10))
        for _ in range(40):
            if srv.active == 4:
                break
            time.sleep(0.05)
        assert srv.active == 4
        # beyond the cap: /api/health still answers, anything else is a 503 in the documented form
        t0 = time.monotonic()
        assert Client(srv.page_url, timeout_s=10).health()["ok"]
        assert time.monotonic() - t0 <= 1.0
        with socket.create_connection((host, port), timeout=10) as s:
            s.sendall(f"GET /api/info HTTP/1.1\r\n{head}\r\n".encode())
            st, body, h = parse_raw(_read_all(s))
        assert "connections open" in json_error(st, body, h, 503)
        # and once the few health slots are taken too, the accepting thread answers 503 at once
        for _ in range(HEALTH_OVERFLOW):
            idle.append(socket.create_connection((host, port), timeout=10))
        for _ in range(100):  # until the accepting thread has taken them all (a loaded machine is slow)
            if len(srv._overflow) >= HEALTH_OVERFLOW:
                break
            time.sleep(0.05)
        assert len(srv._overflow) == HEALTH_OVERFLOW
        with socket.create_connection((host, port), timeout=10) as s:
            s.sendall(f"GET /api/health HTTP/1.1\r\n{head}\r\n".encode())
            st, body, h = parse_raw(_read_all(s))
        assert "connections open" in json_error(st, body, h, 503) and srv.refused_busy >= 1
        for s in idle:
            s.close()
        for _ in range(60):
            if srv.active == 0:
                break
            time.sleep(0.05)
        assert srv.active == 0 and Client(srv.page_url).health()["ok"]
    finally:
        for s in idle:
            s.close()
        srv.shutdown()
        srv.server_close()
        srv.session.close()


# ------------------------------------------------------------------------------ 7. every error is JSON
def test_the_standard_librarys_own_refusals_are_json(server):
    host, port = server.server_address[:2]
    hh = f"Host: {host}:{port}\r\nAuthorization: Bearer {server.token}\r\n"
    cases = [
        (f"FOO / HTTP/1.1\r\n{hh}\r\n".encode(), 405, "not supported"),
        (f"TRACE / HTTP/1.1\r\n{hh}\r\n".encode(), 405, "not supported"),
        (f"CONNECT {host}:{port} HTTP/1.1\r\n{hh}\r\n".encode(), 405, "not supported"),
        (f"OPTIONS /api/simulate HTTP/1.1\r\n{hh}\r\n".encode(), 405, "not supported"),
        (b"\x00\x01\x02 nonsense\r\n\r\n", 400, "malformed"),
        (b"GET / HTTP/9.9\r\n\r\n", 505, "HTTP/1.1"),
        (b"GET / HTTP/1.x\r\n\r\n", 400, "malformed"),
        (b"GET /" + b"a" * 70_000 + b" HTTP/1.1\r\n\r\n", 414, "64 KB"),
        (f"GET / HTTP/1.1\r\n{hh}X-Long: {'b' * 70_000}\r\n\r\n".encode(), 431, "headers"),
        (
            f"GET / HTTP/1.1\r\n{hh}".encode() + b"".join(b"X-%d: 1\r\n" % k for k in range(120)) + b"\r\n",
            431,
            "headers",
        ),
    ]
    digits = b'{"step_deg": ' + b"9" * 4_000_000 + b"}"
    cases.append(
        (
            f"POST /api/simulate HTTP/1.1\r\n{hh}Content-Type: application/json\r\nContent-Length: {len(digits)}\r\n\r\n".encode()
            + digits,
            400,
            "digits",
        )
    )
    for payload, status, phrase in cases:
        st, body, h = parse_raw(exchange(server, payload))
        assert phrase in json_error(st, body, h, status), payload[:40]
    assert Client(server.page_url).health()["ok"]


def test_obj_line_counts_match_a_plain_count_at_every_block_boundary(tmp_path, monkeypatch):
    """The pre-parse count reads 1 MB blocks; with tiny blocks every pattern crosses a boundary
    somewhere, and the count must still equal a plain count of the lines (brute force)."""
    import random

    import grav_design.serve.uploads as U

    rng = random.Random(27)
    kinds = [b"v 1 2 3", b"f 1 2 3", b"vt 0 0", b"vn 1 0 0", b"# v x", b"fo", b"v\t1 2 3", b"f\t1", b"", b"v", b"f "]
    p = tmp_path / "c.obj"
    for _ in range(500):
        data = b"\n".join(rng.choice(kinds) for _ in range(rng.randrange(1, 40))) + rng.choice([b"", b"\n"])
        p.write_bytes(data)
        monkeypatch.setattr(U, "_BLOCK", rng.randrange(1, 12))
        lines = data.split(b"\n")
        want = (sum(ln[:2] in (b"v ", b"v\t") for ln in lines), sum(ln[:2] in (b"f ", b"f\t") for ln in lines))
        assert U._count_obj(p) == want, data


def test_cli_no_token_says_it_is_unsafe(tmp_path):
    exe = Path(sys.executable).with_name("grav-design")
    env = {**os.environ, "TMPDIR": str(tmp_path), "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [str(exe), "serve", "--port", "0", "--no-token"],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        env=env,
        text=True,
    )
    try:
        lines = []
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any("open http" in ln for ln in lines):
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line)
        assert any("WARNING: --no-token" in ln for ln in lines), lines
        url = re.search(r"open (http://127\.0\.0\.1:\d+/) ", lines[-1]).group(1)
        assert "token" not in url and Client(url).health()["ok"]
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)


def test_an_upload_in_metres_of_60_m_says_which_units_fix_it(server, tmp_path):
    obj = tmp_path / "cube60.obj"
    obj.write_text(_cube_obj(60.0))  # a 60 mm cube written in millimetres
    res = Client(server.page_url, timeout_s=120).upload(obj, units="m")
    assert res["faces"] == 12 and len(res["warnings"]) == 1
    assert "60 m across" in res["warnings"][0] and "--units mm" in res["warnings"][0]
    assert Client(server.page_url).upload(obj, units="mm")["warnings"] == []
