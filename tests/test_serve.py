"""The design server: round trips on an ephemeral loopback port, bad and hostile input, loopback rule.

One server per module (shut down at the end); every request loop is bounded.
"""

from __future__ import annotations

import json
import random
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.serve import Client, ServerError
from grav_design.serve.hosts import is_loopback
from grav_design.serve.server import make_server, serve_in_thread
from grav_design.serve.session import LRU

KNIFE = {
    "object": "knife",
    "template": "index_finger_extension",
    "frame": "handle",
    "fingers": ["thumb"],
    "step_deg": 5,
    "allow_invalid": True,  # this template fails the validity check (a DIP-PIP band); the server is tested here
}


@pytest.fixture(scope="module")
def server():
    srv = make_server("127.0.0.1", 0)
    serve_in_thread(srv)
    yield srv
    srv.shutdown()
    srv.server_close()
    srv.session.close()


@pytest.fixture(scope="module")
def client(server):
    return Client(server.url, timeout_s=240, token=server.token)


@pytest.fixture(scope="module")
def sim(client):
    return client.simulate(**KNIFE)


def raw(server, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
    """A request with the token and a JSON body type unless ``headers`` say otherwise."""
    h = {"Authorization": f"Bearer {server.token}", "Content-Type": "application/json", **(headers or {})}
    req = urllib.request.Request(server.url + path, data=body, method=method, headers=h)
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, r.read(), dict(r.headers)
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read(), dict(exc.headers)


def entry(server, sim):
    return server.session.gravs.get(sim["grav_id"])


# ------------------------------------------------------------------------------ round trips
def test_simulate_matches_the_library_and_is_kept_in_memory(server, client, sim):
    from grav_design.simulate import simulate

    e = entry(server, sim)
    direct = simulate(e.grasp, fingers=["thumb"], step_deg=5)
    assert sim["points"] == len(direct) > 1000
    np.testing.assert_allclose(np.sort(e.grav.cost), np.sort(direct.cost))
    np.testing.assert_allclose(np.sort(e.grav.points, axis=0), np.sort(direct.points, axis=0))
    assert [f["finger"] for f in sim["fingers"]] == ["thumb"]
    sc = sim["scene"]
    assert len(sc["points_mm"]) == len(sc["cost_deg"]) == len(sc["finger"]) == min(sim["points"], 40_000)
    assert {m["kind"] for m in sc["meshes"]} >= {"object", "hand"}
    again = client.simulate(**KNIFE, scene=False)
    assert again["cached"] and again["grav_id"] == sim["grav_id"] and "scene" not in again


def test_resimulating_one_finger_keeps_the_other_fingers(server, client, sim):
    thumb = client.simulate(base_grav_id=sim["grav_id"], fingers=["index"], step_deg=10, scene=False)
    g = server.session.gravs.get(thumb["grav_id"]).grav
    base = entry(server, sim).grav
    assert sorted(g.fingers) == ["index", "thumb"]
    assert int(np.sum(g.finger_mask("thumb"))) == len(base)
    assert thumb["points"] == len(g) > len(base)


def test_widget_answer_is_the_layout_checks(server, client, sim):
    from grav_design.layout.candidates import all_rest_fingertips

    e = entry(server, sim)
    g = e.grav
    lay = client.layout(sim["grav_id"], [{"name": "a", "size_mm": 10}, {"name": "b", "size_mm": 10}], time_limit_s=20)
    assert [w["name"] for w in lay["widgets"]] == ["a", "b"]
    pa, pb = (np.array(w["position_mm"]) for w in lay["widgets"])
    w = client.widget(
        sim["grav_id"],
        {"kind": "button", "size_mm": 10},
        pa,
        others=[{"name": "b", "size_mm": 10, "position_mm": list(pb)}],
    )
    placed = lay["widgets"][0]
    assert w["reachable"] and w["finger"] == "thumb" and w["spacing_ok"] and w["rest_clear"] and w["ok"]
    assert w["to_boundary_mm"] == pytest.approx(placed["to_boundary_mm"], abs=1e-6)  # same code, same grid
    # both rounded to 0.001 mm, from positions rounded to 0.0001 mm: they may differ by one unit
    assert w["to_nearest_widget_mm"] == pytest.approx(placed["to_nearest_widget_mm"], abs=2e-3)
    assert w["to_rest_mm"] == pytest.approx(placed["to_rest_mm"], abs=1e-3)
    # cost: the lowest cost of a GraV point within the field tolerance (brute force)
    ff = e.fields["thumb"]
    d = np.linalg.norm(g.points - pa / 1000.0, axis=1)
    assert w["cost_deg"] == pytest.approx(float(g.cost[d <= ff.tolerance * (1 + 1e-9)].min()), abs=1e-4)
    assert w["cost_deg"] <= placed["cost_deg"] + 1e-6
    row = w["spacing"][0]
    assert row["distance_mm"] == pytest.approx(float(np.linalg.norm(pa - pb)), abs=1e-3)
    assert row["required_mm"] == pytest.approx(15 + 5 + 5)
    rests, _ = all_rest_fingertips(g)
    assert w["to_rest_mm"] == pytest.approx(min(np.linalg.norm(r * 1000 - pa) for r in rests.values()), abs=1e-3)
    # far outside: not reachable, no boundary distance, the distance to the GraV said
    far = client.widget(sim["grav_id"], {"kind": "button"}, pa + np.array([0.0, 0.0, 300.0]))
    assert not far["reachable"] and not far["centre_reachable"] and far["to_boundary_mm"] == 0
    assert far["to_grav_mm"] == pytest.approx(
        float(np.min(np.linalg.norm(g.points * 1000 - (pa + [0, 0, 300]), axis=1))), abs=1e-3
    )
    # two widgets too close: the spacing rule fails
    close = client.widget(
        sim["grav_id"],
        {"kind": "button", "size_mm": 10},
        pa,
        others=[{"name": "b", "size_mm": 10, "position_mm": list(pa + [5.0, 0, 0])}],
    )
    assert not close["spacing_ok"] and not close["ok"]
    # the layout is exportable as JSON
    assert json.loads(client.export(sim["grav_id"], "json"))["widgets"][0]["name"] == "a"


def test_exports_are_the_library_exports(server, client, sim, tmp_path):
    from grav_design.grav import load_grav
    from grav_design.io.export import export_grav

    g = entry(server, sim).grav
    for fmt in ("ply", "csv", "obj", "glb"):
        got = client.export(sim["grav_id"], fmt, tmp_path / f"a.{fmt}")
        want = export_grav(g, tmp_path / f"b.{fmt}").read_bytes()
        if fmt == "glb":
            assert got[:4] == b"glTF" and len(got) == len(want)
        else:  # the header comments hold the time of writing
            strip = lambda b: [ln for ln in b.splitlines() if not ln.startswith((b"#", b"comment"))]  # noqa: E731
            assert strip(got) == strip(want)
        assert (tmp_path / f"a.{fmt}").read_bytes() == got
    client.export(sim["grav_id"], "npz", tmp_path / "x.grav.npz")
    back = load_grav(tmp_path / "x.grav.npz")
    np.testing.assert_array_equal(back.points, g.points)
    import io

    from PIL import Image

    from grav_design.serve.session import GIF_FRAMES, GIF_SIZE

    gif = Image.open(io.BytesIO(client.export(sim["grav_id"], "gif")))
    assert gif.n_frames == GIF_FRAMES and gif.size == GIF_SIZE
    coloured = []
    for k in (0, GIF_FRAMES - 1):  # the fill grows: more cost-coloured (green..red) pixels at the end
        gif.seek(k)
        a = np.asarray(gif.convert("RGB")).astype(int)[:, :400]  # left of the colour bar
        coloured.append(int(np.sum(np.abs(a[..., 1] - a[..., 2]) > 80)))
    assert coloured[1] > coloured[0]
    unity = client.export(sim["grav_id"], "csv", frame="unity")
    assert unity != client.export(sim["grav_id"], "csv")


def test_page_and_info(server, client):
    st, body, headers = raw(server, "GET", "/")
    assert st == 200 and headers["Content-Type"].startswith("text/html")
    text = body.decode()
    assert "Plotly" in text and "/api/simulate" in text
    assert "https://" not in text.split("<script>", 2)[2][:200000] or "cdn" not in text.lower()[:2000]
    assert "<script src=" not in text  # nothing fetched from elsewhere
    info = client.info()
    assert "knife" in info["objects"]["builtin"] and "index_finger_extension" in info["templates"]
    assert info["cache"]["sizes"]["gravs"] == 8


def test_upload_mesh_becomes_an_object(server, client, tmp_path):
    import trimesh

    box = trimesh.creation.box((30.0, 30.0, 120.0))
    p = tmp_path / "brick.stl"
    box.export(p)
    res = client.upload(p, units="mm")
    assert res["object"].startswith("upload:") and res["faces"] == 12
    assert res["object"] in client.info()["objects"]["uploads"]
    obj = server.session.get_object(res["object"])
    assert np.allclose(np.ptp(obj.mesh.vertices, axis=0), [0.03, 0.03, 0.12])
    with pytest.raises(ServerError) as exc:
        client._request("/api/upload", raw=b"MZ", query={"name": "evil.exe"})
    assert exc.value.status == 400 and "file name" in str(exc.value)
    with pytest.raises(ServerError) as exc:  # only the base name is used: nothing is written outside the upload folder
        client._request("/api/upload", raw=b"solid x\nendsolid x\n", query={"name": "../../evil.stl"})
    assert exc.value.status == 400 and "evil.stl holds no faces" in str(exc.value) and "/tmp" not in str(exc.value)
    with pytest.raises(ServerError) as exc:
        client._request("/api/upload", raw=b"not a mesh at all", query={"name": "junk.ply"})
    assert exc.value.status == 400


# ------------------------------------------------------------------------------- bad input
BAD = [
    ("POST", "/api/simulate", b"{not json", 400, "not valid JSON"),
    ("POST", "/api/simulate", b"[1, 2]", 400, "JSON object"),
    ("POST", "/api/simulate", b'{"object": "knife", "template": "medium_wrap", "step_deg": NaN}', 400, "NaN"),
    ("POST", "/api/simulate", b"\xff\xfe\x00", 400, "UTF-8"),
    ("POST", "/api/simulate", b'{"object": "knife", "template": "medium_wrap", "step_deg": 0}', 400, "step_deg"),
    ("POST", "/api/simulate", b'{"object": "knife", "template": "medium_wrap", "step_deg": "5"}', 400, "number"),
    ("POST", "/api/simulate", b'{"object": "/etc/passwd", "template": "medium_wrap"}', 404, "unknown object"),
    ("POST", "/api/simulate", b'{"object": "ycb:003_cracker_box", "template": "medium_wrap"}', 404, "--ycb"),
    ("POST", "/api/simulate", b'{"object": "knife", "template": "no_such_template"}', 422, "template"),
    (
        "POST",
        "/api/simulate",
        # the knife's medium_wrap placement is refused but the search finds a valid one; a 3 mm fork
        # handle has no valid large diameter grasp at all: the search's one sentence
        b'{"object": "fork", "template": "large_diameter", "fingers": ["thumb"], "step_deg": 30}',
        422,
        "no valid grasp of 'large_diameter' on 'fork': the part is 3 mm thick there",
    ),
    ("POST", "/api/simulate", b'{"object": "knife", "template": "medium_wrap", "mass_g": -1}', 400, "'mass_g'"),
    (
        "POST",
        "/api/simulate",
        b'{"object": "knife", "template": "medium_wrap", "allow_invalid": 1}',
        400,
        "allow_invalid",
    ),
    (
        "POST",
        "/api/simulate",
        b'{"object": "knife", "template": "medium_wrap", "fingers": ["toe"]}',
        400,
        "unknown finger",
    ),
    ("POST", "/api/simulate", b'{"object": "knife", "template": "medium_wrap", "hand": "giant"}', 400, "hand preset"),
    (
        "POST",
        "/api/simulate",
        b'{"object": "knife", "template": "medium_wrap", "variant": [{"op": "explode"}]}',
        400,
        "variant op",
    ),
    (
        "POST",
        "/api/simulate",
        b'{"object": "knife", "template": "medium_wrap", "variant": [{"op": "amputate"}]}',
        400,
        "needs 'finger'",
    ),
    ("POST", "/api/simulate", b'{"affordance_record": 3}', 404, "--ycb-affordance"),
    ("POST", "/api/simulate", b'{"grasp": {"format": "x"}, "object": "knife"}', 422, "format"),
    ("POST", "/api/simulate", b"{}", 400, "needs 'template'"),
    ("POST", "/api/widget", b'{"grav_id": "nope", "widget": {}, "position_mm": [0, 0, 0]}', 404, "no GraV"),
    ("POST", "/api/widget", b'{"widget": {}, "position_mm": [0, 0, 0]}', 400, "grav_id"),
    ("POST", "/api/layout", b'{"grav_id": 5}', 400, "grav_id"),
    ("POST", "/api/export", b'{"grav_id": "nope", "format": "ply"}', 404, "no GraV"),
    ("POST", "/api/nothing", b"{}", 404, "no endpoint"),
    ("GET", "/api/simulate", None, 405, "POST"),
    ("POST", "/api/info", b"{}", 405, "GET"),
    ("PUT", "/api/simulate", b"{}", 405, "not supported"),
    ("DELETE", "/", None, 405, "not supported"),
    ("GET", "/../../etc/passwd", None, 404, "no page"),
]


@pytest.mark.parametrize("method,path,body,status,phrase", BAD, ids=[f"{b[1]}-{i}" for i, b in enumerate(BAD)])
def test_bad_requests_get_a_json_sentence(server, method, path, body, status, phrase):
    st, data, headers = raw(server, method, path, body, {"Content-Type": "application/json"})
    assert st == status
    assert headers["Content-Type"] == "application/json"
    err = json.loads(data)
    assert phrase in err["error"] and err["status"] == status
    assert "Traceback" not in err["error"] and err["error"].endswith((".", ")"))


def test_bad_widget_and_layout_bodies(server, sim):
    gid = sim["grav_id"]
    cases = [
        ({"grav_id": gid, "widget": {"kind": "button"}, "position_mm": [1, 2]}, 400, "three finite numbers"),
        ({"grav_id": gid, "widget": {"kind": "button"}, "position_mm": [1, 2, "x"]}, 400, "three finite numbers"),
        ({"grav_id": gid, "widget": {"kind": "lever"}, "position_mm": [1, 2, 3]}, 422, "kind"),
        ({"grav_id": gid, "widget": {"kind": "button", "size_mm": -3}, "position_mm": [1, 2, 3]}, 422, "size_mm"),
        (
            {"grav_id": gid, "widget": {"kind": "button", "fingers": ["little"]}, "position_mm": [1, 2, 3]},
            400,
            "no points",
        ),
        ({"grav_id": gid, "widget": {"kind": "button"}, "position_mm": [1, 2, 3], "others": [5]}, 400, "others[0]"),
        ({"grav_id": gid, "widget": "button", "position_mm": [1, 2, 3]}, 400, "'widget' must be a JSON object"),
        ({"grav_id": gid, "widget": {}, "position_mm": [1, 2, 3], "min_spacing_mm": -1}, 400, ">= 0"),
    ]
    for body, status, phrase in cases:
        st, data, _ = raw(server, "POST", "/api/widget", json.dumps(body).encode())
        assert (st, phrase in json.loads(data)["error"]) == (status, True), (body, data)
    for body, status, phrase in [
        ({"grav_id": gid, "widgets": "all"}, 400, "widget list"),
        ({"grav_id": gid, "widgets": [{"name": "a"}], "constraints": {"time_limit_s": 1e9}}, 400, "time_limit_s"),
        (
            {"grav_id": gid, "widgets": [{"name": "a"}], "constraints": {"bogus": 1}},
            400,
            "unknown layout constraint 'bogus'",
        ),
        # the largest limit the server takes: the footprint sentence comes long before it, but a
        # loaded machine must not turn it into the time-limit sentence (this checks bodies, not speed)
        (
            {"grav_id": gid, "widgets": [{"name": "a", "size_mm": 500}], "constraints": {"time_limit_s": 120}},
            422,
            "footprint",
        ),
    ]:
        st, data, _ = raw(server, "POST", "/api/layout", json.dumps(body).encode())
        assert (st, phrase in json.loads(data)["error"]) == (status, True), (body, data)
    st, data, _ = raw(server, "POST", "/api/export", json.dumps({"grav_id": gid, "format": "exe"}).encode())
    assert st == 400 and "unknown export format" in json.loads(data)["error"]
    st, data, _ = raw(
        server, "POST", "/api/export", json.dumps({"grav_id": gid, "format": "ply", "frame": "mars"}).encode()
    )
    assert st == 400 and "frame" in json.loads(data)["error"]


def test_layout_takes_only_the_documented_constraint_keys(server, sim):
    """The optimiser's other keywords (mesh, progress, ...) and the old names without units are
    refused with a 400 naming the key, before anything runs (they used to reach
    optimize_layout: a TypeError / 500, or a DeprecationWarning in the server's log)."""
    import inspect
    import warnings

    from grav_design.layout.optimize import DEFAULTS, optimize_layout
    from grav_design.serve.session import RequestError

    gid = sim["grav_id"]
    for key, value, phrase in [
        ("mesh", 1, "the constraints are "),
        ("progress", 1, "the constraints are "),
        ("patches", {}, "the constraints are "),
        ("deadline", 0.0, "the constraints are "),
        ("time_limit", 5, "use 'time_limit_s'"),
        ("min_spacing", 12, "use 'min_spacing_mm'"),
        ("rest_clearance", 5, "use 'rest_clearance_mm'"),
    ]:
        body = {"grav_id": gid, "widgets": [{"name": "a"}], "constraints": {key: value}}
        st, data, _ = raw(server, "POST", "/api/layout", json.dumps(body).encode())
        err = json.loads(data)
        assert st == 400 and err["status"] == 400, (key, data)
        assert err["error"].startswith(f"unknown layout constraint '{key}'; ") and phrase in err["error"], err
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no DeprecationWarning, no layout run
            with pytest.raises(RequestError, match=f"'{key}'"):
                server.session.layout(body)
    # the keys accepted are the optimiser's constraint keywords, and docs/serve.md lists each
    params = inspect.signature(optimize_layout).parameters
    keywords = {n for n, p in params.items() if p.kind is p.KEYWORD_ONLY} - {"mesh", "patches", "progress", "deadline"}
    assert set(DEFAULTS) == keywords
    doc = (Path(__file__).resolve().parents[1] / "docs" / "serve.md").read_text()
    assert all(f"`{k}`" in doc for k in DEFAULTS)
    # a documented key still works
    lay = server.session.layout(
        {
            "grav_id": gid,
            "widgets": [{"name": "a"}],
            "constraints": {"min_spacing_mm": 12, "max_candidates": 300, "time_limit_s": 20},
        }
    )
    assert lay["constraints"]["min_spacing_mm"] == 12.0 and lay["constraints"]["max_candidates"] == 300
    assert [w["name"] for w in lay["widgets"]] == ["a"]


def _socket_exchange(server, payload: bytes) -> bytes:
    """``payload`` sent as it is, with ``Host: x`` replaced by the server's own and its token."""
    host, port = server.server_address[:2]
    payload = payload.replace(
        b"Host: x\r\n",
        f"Host: {host}:{port}\r\nAuthorization: Bearer {server.token}\r\nContent-Type: application/json\r\n".encode(),
    )
    with socket.create_connection((host, port), timeout=30) as s:
        s.sendall(payload)
        s.shutdown(socket.SHUT_WR)
        out = b""
        while True:
            chunk = s.recv(65536)
            if not chunk:
                return out
            out += chunk


def test_hostile_bodies_never_crash_the_server(server, client):
    # too large, no length, chunked, truncated, deeply nested: each a JSON sentence
    big = _socket_exchange(server, b"POST /api/simulate HTTP/1.1\r\nHost: x\r\nContent-Length: 999999999\r\n\r\n{}")
    assert b" 413 " in big.split(b"\r\n")[0] and b"larger than" in big
    nolen = _socket_exchange(server, b"POST /api/simulate HTTP/1.1\r\nHost: x\r\n\r\n")
    assert b" 411 " in nolen.split(b"\r\n")[0] and b"Content-Length" in nolen
    chunked = _socket_exchange(
        server, b"POST /api/simulate HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n2\r\n{}\r\n0\r\n\r\n"
    )
    assert b" 411 " in chunked.split(b"\r\n")[0]
    short = _socket_exchange(server, b'POST /api/simulate HTTP/1.1\r\nHost: x\r\nContent-Length: 50\r\n\r\n{"a":')
    assert b" 400 " in short.split(b"\r\n")[0] and b"ended before" in short
    neg = _socket_exchange(server, b"POST /api/widget HTTP/1.1\r\nHost: x\r\nContent-Length: -5\r\n\r\n")
    assert b" 400 " in neg.split(b"\r\n")[0]
    garbage = _socket_exchange(server, b"\x00\x01\x02 nonsense\r\n\r\n")
    assert garbage == b"" or b" 400 " in garbage.split(b"\r\n")[0]
    st, data, _ = raw(server, "POST", "/api/widget", b"[" * 100_000 + b"]" * 100_000)
    assert st == 400 and "error" in json.loads(data)
    # random bodies (bounded): always a JSON error, never a 500
    rng = random.Random(18)
    for _ in range(40):
        n = rng.randrange(0, 300)
        body = (
            bytes(rng.randrange(256) for _ in range(n))
            if rng.random() < 0.5
            else json.dumps(
                {
                    rng.choice(
                        ["grav_id", "widget", "position_mm", "object", "template", "step_deg", "others"]
                    ): rng.choice([None, 1, -1e308, "x" * 50, [], {}, [1, 2, 3], True])
                    for _ in range(rng.randrange(1, 5))
                }
            ).encode()
        )
        st, data, _ = raw(
            server, "POST", rng.choice(["/api/widget", "/api/layout", "/api/export", "/api/simulate"]), body
        )
        assert 400 <= st < 500, (st, body[:80], data[:200])
        assert "error" in json.loads(data)
    assert client.health()["ok"]


def test_client_errors():
    with pytest.raises(GravError, match="cannot reach the design server"):
        Client("http://127.0.0.1:9", timeout_s=5).info()


# ------------------------------------------------------------------------------ the loopback rule
def test_non_loopback_is_refused_unless_asked():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.8.0.1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4") and not is_loopback("example.org")
    with pytest.raises(GravError, match="--allow-remote"):
        make_server("0.0.0.0", 0)
    srv = make_server("0.0.0.0", 0, allow_remote=True)
    try:
        assert srv.server_address[1] > 0
    finally:
        srv.server_close()
        srv.session.close()


def test_cli_refuses_a_remote_host_with_one_sentence():
    exe = Path(sys.executable).with_name("grav-design")
    r = subprocess.run(
        [str(exe), "serve", "--host", "0.0.0.0", "--port", "0"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "--allow-remote" in lines[0] and "Traceback" not in r.stderr
    # said before the simulator is loaded: the refusal does not wait for the server's imports
    probe = (
        "import sys\nfrom grav_design.cli import main\ntry:\n    code = main(['serve', '--host', '0.0.0.0'])\n"
        "except SystemExit as exc:\n    code = exc.code\n"
        "print(code, 'grav_design.serve.session' in sys.modules, 'numpy' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["2", "False", "False"], (r.stdout, r.stderr[-500:])


def test_lru_is_bounded():
    c = LRU(3)
    for k in "abcd":
        c.put(k, k.upper())
    assert c.keys() == ["b", "c", "d"] and c.get("a") is None
    c.get("b")
    c.put("e", "E")
    assert c.keys() == ["d", "b", "e"]


def test_ycb_scans_and_records_are_offered(ycb_dir, ycb_affordance_dir):
    from grav_design.serve.session import RequestError, Session

    s = Session(ycb_dir=ycb_dir, ycb_affordance_dir=ycb_affordance_dir)
    try:
        info = s.info()
        assert "ycb:003_cracker_box" in info["objects"]["ycb"]
        assert len(info["affordance_records"]) >= 300
        obj = s.get_object("ycb:003_cracker_box")
        assert obj.name == "003_cracker_box" and len(obj.mesh.faces) > 100
        with pytest.raises(RequestError, match="no YCB scan"):
            s.get_object("ycb:../ycb/003_cracker_box")
        rec = info["affordance_records"][0]
        _, g = s.get_grasp({"affordance_record": rec["index"]})
        assert g.object.name == rec["ycb_id"] and g.placement  # the record's own grasp on its scan
        with pytest.raises(GravError, match="out of range"):
            s.get_grasp({"affordance_record": 10**6})
    finally:
        s.close()


def test_unread_body_closes_the_connection_and_the_next_request_is_clean(server):
    import http.client

    host, port = server.server_address[:2]
    conn = http.client.HTTPConnection(host, port, timeout=30)
    try:
        auth = {"Authorization": f"Bearer {server.token}"}
        conn.request(
            "POST",
            "/api/nothing",
            body=b'{"GET / HTTP/1.1": 1}',
            headers={"Content-Type": "application/json", **auth},
        )
        r = conn.getresponse()
        assert r.status == 404 and r.getheader("Connection") == "close"
        r.read()
        conn.close()
        conn.request("GET", "/api/health", headers=auth)  # reconnects
        r = conn.getresponse()
        assert r.status == 200 and json.loads(r.read())["ok"]
        conn.request("GET", "/api/health", headers=auth)  # a read body keeps the connection alive
        r = conn.getresponse()
        assert r.status == 200 and r.getheader("Connection") != "close"
        r.read()
    finally:
        conn.close()


def test_non_finite_numbers_in_an_answer_become_null():
    from grav_design.serve.server import _finite

    assert _finite({"a": [1.0, float("inf"), np.float64("nan")], "b": np.array([2.0, -np.inf])}) == {
        "a": [1.0, None, None],
        "b": [2.0, None],
    }


def test_resimulating_one_grasp_checks_its_penetration_once_and_a_changed_mesh_again(monkeypatch, tmp_path):
    """The re-simulation path remembers the whole-hand penetration check per hand, object, mesh
    content, pose and tolerance (grav_design.simulate.checks._grasp_penetration), never across a
    changed mesh."""
    import grav_design.grasp.core as gcore
    from grav_design.grasp import grasp_from_template
    from grav_design.hand import get_hand
    from grav_design.objects import get_object
    from grav_design.simulate import simulate

    # a cache folder of its own: a check another test stored on disk must not answer for this one
    monkeypatch.setenv("GRAV_DESIGN_CACHE", str(tmp_path / "cache"))
    calls = []
    real = gcore.penetration_error
    monkeypatch.setattr(gcore, "penetration_error", lambda *a, **k: calls.append(1) or real(*a, **k))
    obj = get_object("knife")
    g = grasp_from_template(get_hand(), obj, "index_finger_extension", frame="handle", allow_invalid=True)
    first = simulate(g, fingers=["index"], step_deg=15)
    n = len(calls)
    again = simulate(g, fingers=["index"], step_deg=15, rom_tolerance_deg=1.0)
    assert len(calls) == n and len(again) >= len(first) > 0  # same grasp: not checked again
    simulate(g, fingers=["index"], step_deg=15, max_start_penetration_mm=1.0)
    assert len(calls) == n + 1  # another tolerance: checked
    # the same object scaled in place by 1.5 about its centroid: the hand now sits inside it
    v = np.asarray(obj.mesh.vertices).copy()
    centre = v.mean(axis=0)
    obj.mesh.vertices = centre + (v - centre) * 1.5
    with pytest.raises(GravError, match="penetrates"):
        simulate(g, fingers=["index"], step_deg=15)
    assert len(calls) == n + 2
