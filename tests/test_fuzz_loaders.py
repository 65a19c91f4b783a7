"""Fuzzing every loader through the CLI (issue 12): meshes, GraV files, hand specs, widget
files, batch specs and grasp files get random bytes, truncations of a valid file, headers
declaring huge sizes, NaN / infinity / out-of-range numbers and hostile strings (markup, HTML,
path separators, very long) in every value of a valid document.

Each example runs the real command in this process and asserts: exit code 2 (0 only where a
mutated document is still valid) with exactly one ``error:`` line on stderr and no
traceback, bounded time and memory (tracemalloc peak), and no file written or deleted
anywhere but ``--out``. The default run tries a bounded number of examples per loader;
``-m slow`` runs many more.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import struct
import time
import tracemalloc
import zipfile
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
import pytest
import typer.main
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grav_design.cli import app
from grav_design.cli._common import run_app

#: Bounds each example must stay within (generous for a shared, loaded machine; the measured
#: numbers of the crafted bombs are in bench/bench_bombs.py).
MAX_SECONDS = 30.0
MAX_PEAK_MB = 300.0
FAST = settings(
    max_examples=10,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
)
SLOW = settings(
    max_examples=300,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large],
)

HOSTILE = [
    "[bold]x[/bold]",
    "[/x]",
    ":smile:",
    "<!--<script>",
    "</script><b>",
    "a&b<c>",
    "../../etc/passwd",
    "/abs/x",
    "C:\\x\\y",
    "\x00nul",
    "\u202eevil",
    "\u2028",
    "x" * 5000,
    "",
    " ",
    "%s%n{0}",
    "'\"",
    "\n\nline",
]
HOSTILE_NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320, 0, -1, 2**63, -(2**63) - 1, 10**400, True]


# ----------------------------------------------------------------------------- running a command


def _snapshot(root: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            p = Path(dirpath) / f
            with contextlib.suppress(FileNotFoundError):
                st_ = p.stat()
                out[str(p.relative_to(root))] = (st_.st_size, st_.st_mtime_ns)
    return out


_REAL_GET_COMMAND = typer.main.get_command
_COMMANDS: dict[int, Any] = {}


def _get_command_once(typer_app):
    """``typer.main.get_command``, built once per app: run_app rebuilds the click command tree
    for every command line (about 0.1 s, under tracemalloc here), and this module runs ~150 of
    them in one process. The tree is stateless between invocations; run_app still runs whole."""
    key = id(typer_app)
    if key not in _COMMANDS:
        _COMMANDS[key] = _REAL_GET_COMMAND(typer_app)
    return _COMMANDS[key]


def run_cli(sandbox: Path, argv: list[str], out: str | None) -> tuple[int, str, float, float]:
    """Run ``grav-design argv`` in ``sandbox`` (the cwd); returns (code, stderr, seconds, peak MB)
    after checking that nothing outside ``out`` (a path relative to the sandbox) changed."""
    before = _snapshot(sandbox)
    err, std = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(sandbox)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with (
            contextlib.redirect_stderr(err),
            contextlib.redirect_stdout(std),
            mock.patch.object(typer.main, "get_command", _get_command_once),
        ):
            code = run_app(app, argv)
    finally:
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
        os.chdir(cwd)
    after = _snapshot(sandbox)

    def inside(k: str) -> bool:
        return out is not None and (k == out or k.startswith(out.rstrip("/") + "/"))

    changed = {k for k in set(before) | set(after) if before.get(k) != after.get(k) and not inside(k)}
    assert not changed, f"files written or deleted outside --out: {sorted(changed)[:5]}"
    return code, err.getvalue(), seconds, peak


def check_refused(sandbox: Path, argv: list[str], out: str | None = None, may_succeed: bool = False) -> None:
    code, err, seconds, peak = run_cli(sandbox, argv, out)
    assert seconds < MAX_SECONDS, f"{argv}: {seconds:.1f} s"
    assert peak < MAX_PEAK_MB, f"{argv}: {peak:.0f} MB"
    assert "Traceback" not in err
    if code == 0 and may_succeed:
        return
    assert code == 2, (code, err[-500:])
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1 and lines[0].startswith("error: "), err[-800:]
    assert len(lines[0]) <= 1100, len(lines[0])


# ----------------------------------------------------------------------------- valid seeds


def _mesh_bytes(suffix: str) -> bytes:
    import trimesh

    data = trimesh.creation.box(extents=(0.03, 0.04, 0.12)).export(file_type=suffix.lstrip("."))
    return data.encode() if isinstance(data, str) else data


def _tiny_grav():
    from grav_design.grav import GraV

    rng = np.random.default_rng(1)
    n = 40
    return GraV(
        points=rng.normal(size=(n, 3)) * 0.02,
        cost=rng.uniform(0, 60, n),
        finger=rng.integers(0, 5, n),
        element=np.zeros(n),
        joint_angles=rng.normal(size=(n, 21)) * 0.1,
        metadata={"step_deg": 5.0, "wrist_pose": np.eye(4).tolist(), "object": {"name": "box"}},
    )


@pytest.fixture(scope="module")
def seeds(tmp_path_factory) -> dict[str, Any]:
    d = tmp_path_factory.mktemp("seeds")
    grav_path = _tiny_grav().save(d / "g.grav.npz")
    from grav_design.hand import get_hand

    hand = json.loads(get_hand().to_json())
    from grav_design.grasp import grasp_from_template
    from grav_design.objects import get_object

    grasp = grasp_from_template(get_hand(), get_object("knife"), "medium_wrap", allow_invalid=True).to_dict()
    return {
        "grav": grav_path.read_bytes(),
        "hand": hand,
        "grasp": json.loads(json.dumps(grasp, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))),
        "widgets": {
            "widgets": [
                {"name": "next", "size_mm": 12, "priority": 2, "fingers": ["index"]},
                {"name": "back", "kind": "slider", "size_mm": [30, 10]},
            ],
            "order": [{"before": "back", "after": "next", "axis": [1, 0, 0], "gap_mm": 0}],
        },
        "batch": {
            "objects": ["knife"],
            "grasps": ["medium_wrap"],
            "hands": ["adult-male-50"],
            "step_deg": 30,
            "jobs_extra": None,
        },
        "meshes": {s: _mesh_bytes(s) for s in (".stl", ".ply", ".obj", ".off", ".glb")},
    }


@pytest.fixture
def sandbox(tmp_path) -> Path:
    (tmp_path / "keep.txt").write_text("a file that must survive")
    return tmp_path


# ----------------------------------------------------------------------------- mutations


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


def _replace(doc: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    doc = json.loads(json.dumps(doc))
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return doc


def _dump_json(doc: Any) -> bytes:
    try:
        return json.dumps(doc, allow_nan=True).encode()
    except (OverflowError, ValueError):  # 10**400 etc. as text
        return json.dumps(doc, default=str).encode()


hostile_value = st.one_of(
    st.sampled_from(HOSTILE),
    st.sampled_from(HOSTILE_NUMBERS),
    st.text(max_size=300),
    st.lists(st.sampled_from(HOSTILE), max_size=3),
    st.dictionaries(st.sampled_from(HOSTILE), st.sampled_from(HOSTILE_NUMBERS), max_size=2),
    st.none(),
)


@st.composite
def mutated_doc(draw, doc: Any) -> bytes:
    """A valid document with one value (anywhere) replaced by a hostile one, or with a
    non-finite number written the way JSON and YAML users would (NaN, Infinity, 1e999)."""
    paths = _paths(doc)
    path = draw(st.sampled_from(paths))
    value = draw(hostile_value)
    text = _dump_json(_replace(doc, path, value))
    if draw(st.booleans()) and b"NaN" not in text:
        text = text.replace(b"0,", draw(st.sampled_from([b"1e999,", b"-Infinity,", b"NaN,"])), 1)
    return text


@st.composite
def broken_bytes(draw, valid: bytes) -> bytes:
    """Random bytes, a truncation of the valid file, or the valid file with bytes flipped."""
    kind = draw(st.sampled_from(["random", "truncate", "flip"]))
    if kind == "random":
        return draw(st.binary(max_size=4096))
    if kind == "truncate":
        return valid[: draw(st.integers(0, max(len(valid) - 1, 0)))]
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 8))):
        i = draw(st.integers(0, len(data) - 1))
        data[i] = draw(st.integers(0, 255))
    return bytes(data)


# ----------------------------------------------------------------------------- huge declared sizes


def stl_claiming(n: int) -> bytes:
    return b"\0" * 80 + struct.pack("<I", n) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0)


def ply_claiming(n: int, binary: bool) -> bytes:
    fmt = "binary_little_endian" if binary else "ascii"
    return (
        f"ply\nformat {fmt} 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode() + b"0 0 0\n" * 3


def off_claiming(n: int) -> bytes:
    return f"OFF\n{n} {n} 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".encode()


def npz_claiming(rows: int, compressed: bool = True, member: str = "points") -> bytes:
    """A GraV-looking .npz whose ``member`` header declares ``rows`` rows but holds few bytes
    (the zip's own size fields are made to agree, as a crafted file would)."""
    from numpy.lib import format as npformat

    buf = io.BytesIO()
    mode = zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED
    tails = {"points": (3,), "cost": (), "finger": (), "element": (), "joint_angles": (21,)}
    dtypes = {"points": "<f8", "cost": "<f8", "finger": "|i1", "element": "|i1", "joint_angles": "<f4"}
    with zipfile.ZipFile(buf, "w", mode) as z:
        for name, tail in tails.items():
            n = rows if name == member else 2
            header = io.BytesIO()
            npformat.write_array_header_1_0(
                header, {"descr": dtypes[name], "fortran_order": False, "shape": (n, *tail)}
            )
            z.writestr(f"{name}.npy", header.getvalue() + b"\0" * (8 * 2 * int(np.prod(tail or (1,)))))
        for name, text in (("format", "grav_design.grav/1"), ("metadata", "{}")):
            b = io.BytesIO()
            np.save(b, np.array(text))
            z.writestr(f"{name}.npy", b.getvalue())
    return buf.getvalue()


def npz_zeros(n_points: int) -> bytes:
    """A real, consistent GraV of ``n_points`` zero points: compresses about 1000:1."""
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        points=np.zeros((n_points, 3)),
        cost=np.zeros(n_points),
        finger=np.zeros(n_points, np.int8),
        element=np.zeros(n_points, np.int8),
        joint_angles=np.zeros((n_points, 21), np.float32),
        format=np.array("grav_design.grav/1"),
        metadata=np.array("{}"),
    )
    return buf.getvalue()


def yaml_alias_bomb(levels: int = 9) -> bytes:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    lines.append(f"objects: *a{levels - 1}")
    lines.append("grasps: [medium_wrap]")
    return ("\n".join(lines) + "\n").encode()


# ----------------------------------------------------------------------------- per loader


def _mesh_case(sandbox: Path, suffix: str, data: bytes) -> None:
    p = sandbox / f"in{suffix}"
    p.write_bytes(data)
    check_refused(sandbox, ["objects", "show", p.name], may_succeed=True)


def _grav_case(sandbox: Path, data: bytes, may_succeed: bool = True) -> None:
    (sandbox / "in.grav.npz").write_bytes(data)  # a flipped byte in a zip's spare fields may leave it valid
    check_refused(sandbox, ["info", "in.grav.npz"], may_succeed=may_succeed)


def _hand_case(sandbox: Path, data: bytes, may_succeed: bool = True) -> None:
    (sandbox / "hand.json").write_bytes(data)
    check_refused(sandbox, ["hand", "show", "hand.json"], may_succeed=may_succeed)


def _widget_case(sandbox: Path, data: bytes, grav: bytes, suffix: str = ".json", may_succeed: bool = True) -> None:
    (sandbox / "g.grav.npz").write_bytes(grav)
    (sandbox / f"w{suffix}").write_bytes(data)
    check_refused(
        sandbox,
        [
            "layout",
            "g.grav.npz",
            "-w",
            f"w{suffix}",
            "--out",
            "out.json",
            "--time-limit",
            "2",
            "--max-candidates",
            "60",
        ],
        out="out.json",
        may_succeed=may_succeed,
    )


def _batch_case(sandbox: Path, data: bytes, may_succeed: bool = True) -> None:
    (sandbox / "spec.yaml").write_bytes(data)
    check_refused(sandbox, ["batch", "spec.yaml", "--out", "out", "--dry-run"], out="out", may_succeed=may_succeed)


def _grasp_case(sandbox: Path, data: bytes, may_succeed: bool = True) -> None:
    (sandbox / "grasp.json").write_bytes(data)
    check_refused(
        sandbox,
        ["simulate", "-g", "grasp.json", "--step", "45", "--out", "out.grav.npz"],
        out="out.grav.npz",
        may_succeed=may_succeed,
    )


def _batch_doc(seed: dict) -> dict:
    return {k: v for k, v in seed.items() if v is not None and k != "jobs_extra"}


def _yaml(doc: Any) -> bytes:
    import yaml

    return yaml.safe_dump(json.loads(_dump_json(doc).decode().replace("NaN", '".nan"')), allow_unicode=True).encode()


# Default run: a bounded number of examples for every loader.


@pytest.mark.parametrize("suffix", [".stl", ".ply", ".obj", ".off", ".glb"])
@FAST
@given(data=st.data())
def test_fuzz_meshes(seeds, sandbox, suffix, data):
    _mesh_case(sandbox, suffix, data.draw(broken_bytes(seeds["meshes"][suffix])))


@FAST
@given(data=st.data())
def test_fuzz_grav_files(seeds, sandbox, data):
    _grav_case(sandbox, data.draw(broken_bytes(seeds["grav"])))
    _grav_case(sandbox, seeds["grav"][: data.draw(st.integers(0, len(seeds["grav"]) - 1))], may_succeed=False)


@FAST
@given(data=st.data())
def test_fuzz_hand_specs(seeds, sandbox, data):
    if data.draw(st.booleans()):
        _hand_case(sandbox, data.draw(mutated_doc(seeds["hand"])))
    else:
        _hand_case(sandbox, data.draw(broken_bytes(json.dumps(seeds["hand"]).encode())), may_succeed=False)


@FAST
@given(data=st.data())
def test_fuzz_widget_files(seeds, sandbox, data):
    doc = seeds["widgets"]
    if data.draw(st.booleans()):
        _widget_case(sandbox, data.draw(mutated_doc(doc)), seeds["grav"])
    else:
        _widget_case(sandbox, data.draw(broken_bytes(json.dumps(doc).encode())), seeds["grav"])


@FAST
@given(data=st.data())
def test_fuzz_batch_specs(seeds, sandbox, data):
    doc = _batch_doc(seeds["batch"])
    if data.draw(st.booleans()):
        _batch_case(sandbox, data.draw(mutated_doc(doc)))
    else:
        _batch_case(sandbox, data.draw(broken_bytes(_yaml(doc))))


@FAST
@given(data=st.data())
def test_fuzz_grasp_files(seeds, sandbox, data):
    doc = seeds["grasp"]
    if data.draw(st.booleans()):
        _grasp_case(sandbox, data.draw(mutated_doc(doc)))
    else:
        _grasp_case(sandbox, data.draw(broken_bytes(json.dumps(doc).encode())))


# The crafted cases every run checks (one each, no sampling).


@pytest.mark.parametrize(
    "name, make",
    [
        ("binary STL claiming 2^31 triangles", lambda: ("in.stl", stl_claiming(2**31))),
        ("binary STL claiming 2^32-1 triangles", lambda: ("in.stl", stl_claiming(2**32 - 1))),
        ("binary PLY claiming 10^12 vertices", lambda: ("in.ply", ply_claiming(10**12, True))),
        ("ASCII PLY claiming 10^9 vertices", lambda: ("in.ply", ply_claiming(10**9, False))),
        ("OFF claiming 10^10 vertices", lambda: ("in.off", off_claiming(10**10))),
        (
            "OBJ with 1e300 coordinates",
            lambda: ("in.obj", b"v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"),
        ),
        ("OBJ with inf coordinates", lambda: ("in.obj", b"v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n")),
    ],
)
def test_crafted_meshes_are_refused_with_the_real_reason(sandbox, name, make):
    fname, data = make()
    (sandbox / fname).write_bytes(data)
    code, err, _s, _m = run_cli(sandbox, ["objects", "show", fname], None)
    assert code == 2 and err.count("\n") == 1, err
    assert "contains no triangles" not in err and "degenerate" not in err, err
    assert any(w in err for w in ("truncated or corrupt", "declares", "coordinates", "NaN or infinite")), err


@pytest.mark.parametrize(
    "name, data, words",
    [
        ("points declaring 2.4 TB", lambda: npz_claiming(10**11), "declares|inconsistent|corrupt"),
        (
            "joint angles declaring 10^9 rows",
            lambda: npz_claiming(10**9, member="joint_angles"),
            "declares|inconsistent|corrupt",
        ),
        (
            "stored (uncompressed) header declaring 10^10 rows",
            lambda: npz_claiming(10**10, compressed=False),
            "declares|inconsistent|corrupt",
        ),
        ("consistent zeros, 40 MB in 60 kB", lambda: npz_zeros(300_000), "compression ratio"),
    ],
)
def test_crafted_grav_files_are_refused_before_reading_data(sandbox, name, data, words):
    import re

    (sandbox / "in.grav.npz").write_bytes(data())
    code, err, _s, peak = run_cli(sandbox, ["info", "in.grav.npz"], None)
    assert code == 2 and err.count("\n") == 1, err
    assert re.search(words, err), err
    assert peak < 50, f"{name}: {peak:.0f} MB traced before the refusal"


def test_yaml_alias_bombs_are_refused_in_every_yaml_loader(sandbox, seeds):
    bomb = yaml_alias_bomb(9)  # 9^9 = 387 million strings when expanded, 500 bytes on disk
    assert len(bomb) < 600
    (sandbox / "spec.yaml").write_bytes(bomb)
    code, err, _s, peak = run_cli(sandbox, ["batch", "spec.yaml", "--out", "out", "--dry-run"], "out")
    assert code == 2 and "expands to more than" in err and err.count("\n") == 1, err
    assert peak < 50
    widgets = bomb.replace(b"objects:", b"widgets:").replace(b"grasps: [medium_wrap]\n", b"")
    (sandbox / "g.grav.npz").write_bytes(seeds["grav"])
    (sandbox / "w.yaml").write_bytes(widgets)
    code, err, _s, peak = run_cli(sandbox, ["layout", "g.grav.npz", "-w", "w.yaml", "--out", "o.json"], "o.json")
    assert code == 2 and "expands to more than" in err, err


def test_messages_quote_at_most_200_characters_of_a_value(sandbox):
    long = "y" * 100_000
    (sandbox / "spec.yaml").write_text(json.dumps({"objects": ["knife"], "grasps": [{"k": long}]}))
    code, err, _s, _m = run_cli(sandbox, ["batch", "spec.yaml", "--out", "out", "--dry-run"], "out")
    assert code == 2
    assert max(len(run) for run in err.replace("'", " ").split()) <= 200, err[:300]
    assert len(err) < 1100


def test_non_finite_and_out_of_range_numbers_are_refused_in_every_user_file(sandbox, seeds):
    cases = [
        (
            _widget_case,
            lambda d: d.replace(b'"priority": 2', b'"priority": Infinity'),
            json.dumps(seeds["widgets"]).encode(),
        ),
        (
            _widget_case,
            lambda d: d.replace(b'"priority": 2', b'"priority": "Infinity"'),
            json.dumps(seeds["widgets"]).encode(),
        ),
        (
            _widget_case,
            lambda d: d.replace(b'"priority": 2', b'"priority": 1e300'),
            json.dumps(seeds["widgets"]).encode(),
        ),
        (
            _widget_case,
            lambda d: d.replace(b'"size_mm": 12', b'"size_mm": 1e308'),
            json.dumps(seeds["widgets"]).encode(),
        ),
        (_widget_case, lambda d: d.replace(b'"gap_mm": 0', b'"gap_mm": NaN'), json.dumps(seeds["widgets"]).encode()),
    ]
    for case, change, doc in cases:
        data = change(doc)
        assert data != doc
        case(sandbox, data, seeds["grav"], may_succeed=False)
    (sandbox / "w.yaml").write_text("widgets:\n  - {name: a, priority: .inf}\n")
    check_refused(sandbox, ["layout", "g.grav.npz", "-w", "w.yaml", "--out", "o.json"], out="o.json")
    hand = dict(seeds["hand"])
    for key, value in (
        ("hand_length_m", 1e308),
        ("segment_lengths_m", {"index:distal": 1e308}),
        ("joint_positions_m", {"index_MCP": [1e308, 0, 0]}),
        ("palm_thickness_m", 5.0),
        ("thumb_cmc_palmar_offset_m", -3.0),
        ("segment_thickness_m", {"index:distal": 0.5}),
    ):
        _hand_case(sandbox, _dump_json({**hand, key: value}), may_succeed=False)
    _hand_case(
        sandbox,
        json.dumps(hand).replace('"hand_breadth_m": ', '"hand_breadth_m": NaN, "x": ').encode(),
        may_succeed=False,
    )
    for key, value in (
        ("step_deg", math.inf),
        ("step_deg", "nan"),
        ("rom_tolerance_deg", math.nan),
        ("max_configurations", -5),
        ("hands", [{"preset": "adult-male-50", "scale": "inf"}]),
    ):
        _batch_case(sandbox, _yaml({**_batch_doc(seeds["batch"]), key: value}), may_succeed=False)
    grasp = seeds["grasp"]
    for path, value in (
        (("wrist_pose", "position_mm"), [1e300, 0, 0]),
        (("wrist_pose", "position_mm"), [math.nan, 0, 0]),
        (("angles_deg", "index_PIP:flexion"), math.inf),
        (("angles_deg", "index_PIP:flexion"), "Infinity"),
    ):
        _grasp_case(sandbox, _dump_json(_replace(grasp, path, value)), may_succeed=False)


def test_job_names_and_ids_given_as_lists_or_mappings(sandbox):
    for entry in (
        {"objects": ["knife"], "grasps": ["medium_wrap"], "hands": [{"preset": "adult-male-50", "name": ["a"]}]},
        {"objects": [{"builtin": "knife", "name": {"a": 1}}], "grasps": ["medium_wrap"]},
        {"jobs": [{"object": "knife", "grasp": "medium_wrap", "id": ["x"]}]},
        {"jobs": [{"object": ["knife"], "grasp": "medium_wrap"}]},
        {"jobs": [{"object": "knife", "grasp": ["medium_wrap"]}]},
        {"jobs": [{"object": "knife", "grasp": "medium_wrap", "hand": [1, 2]}]},
    ):
        _batch_case(sandbox, _yaml(entry), may_succeed=False)


def test_every_command_names_the_kind_of_a_wrong_file(sandbox, seeds):
    (sandbox / "grasp.json").write_text(json.dumps(seeds["grasp"]))
    (sandbox / "hand.json").write_text(json.dumps(seeds["hand"]))
    (sandbox / "g.grav.npz").write_bytes(seeds["grav"])
    (sandbox / "w.json").write_text(json.dumps(seeds["widgets"]))
    (sandbox / "spec.yaml").write_bytes(_yaml(_batch_doc(seeds["batch"])))
    (sandbox / "grasp.stl").write_text(json.dumps(seeds["grasp"]))
    cases = [
        (["render", "grasp.json", "--out", "x.png"], "x.png", "is a grasp file, not a GraV file"),
        (["info", "hand.json"], None, "is a hand spec, not a GraV file"),
        (["analyze", "w.json", "--out", "an"], "an", "is a widget file, not a GraV file"),
        (["hand", "show", "g.grav.npz"], None, "is a GraV file, not a hand file"),
        (["hand", "show", "grasp.json"], None, "is a grasp file, not a hand spec"),
        (["layout", "g.grav.npz", "-w", "grasp.json"], None, "is a grasp file, not a widget file"),
        (["layout", "g.grav.npz", "-w", "g.grav.npz"], None, "is a GraV file, not a widget file"),
        (["batch", "grasp.json", "--out", "out", "--dry-run"], "out", "is a grasp file, not a batch spec"),
        (["simulate", "-g", "hand.json", "--out", "s.grav.npz"], "s.grav.npz", "is a hand spec, not a grasp file"),
        (
            ["simulate", "-g", "g.grav.npz", "--object", "knife", "--out", "s.grav.npz"],
            "s.grav.npz",
            "is a GraV file, not a grasp file",
        ),
        (["objects", "show", "grasp.json"], None, "is a grasp file, not a mesh"),
        (["objects", "show", "grasp.stl"], None, "is a grasp file, not a mesh"),
        (
            ["simulate", "--object", "g.grav.npz", "-g", "medium_wrap", "--out", "s.grav.npz"],
            "s.grav.npz",
            "not a mesh",
        ),
    ]
    for argv, out, words in cases:
        code, err, _s, _m = run_cli(sandbox, argv, out)
        assert code == 2 and words in err and err.count("\n") == 1, (argv, err)


def test_markup_in_user_names_is_printed_literally(sandbox, seeds):
    names = ["[/x]", "[bold]b[/bold]", ":smile:"]
    (sandbox / "g.grav.npz").write_bytes(seeds["grav"])
    hand = dict(seeds["hand"], name="[/x][bold]hand")
    (sandbox / "[bold]h.json").write_text(json.dumps(hand))
    std = io.StringIO()
    cwd = os.getcwd()
    os.chdir(sandbox)
    try:
        with contextlib.redirect_stdout(std), contextlib.redirect_stderr(io.StringIO()):
            assert run_app(app, ["hand", "show", "[bold]h.json"]) == 0
            assert run_app(app, ["compare", "g.grav.npz", "g.grav.npz", "--names", "[/x],[bold]y"]) == 0
            (sandbox / "w.json").write_text(json.dumps({"widgets": [{"name": n, "size_mm": 5} for n in names]}))
            code = run_app(
                app,
                [
                    "layout",
                    "g.grav.npz",
                    "-w",
                    "w.json",
                    "--out",
                    "[x]/o.json",
                    "--time-limit",
                    "5",
                    "--min-spacing",
                    "0",
                    "--rest-clearance",
                    "0",
                ],
            )
    finally:
        os.chdir(cwd)
    text = std.getvalue()
    assert "[/x][bold]hand" in text
    assert "[/x]" in text and "[bold]y" in text
    assert code in (0, 2)
    assert "\U0001f604" not in text  # ':smile:' is not an emoji code either
    if code == 0:  # the table may fold long names; the short ones and the path are there verbatim
        assert "│ [/x]" in text and ":smil" in text and "[x]/o.json" in text


# More examples under the slow marker.


@pytest.fixture
def slow_only(request):
    if "slow" not in (request.config.getoption("-m") or ""):
        pytest.skip("hundreds of examples per loader: run with -m slow")


@pytest.mark.slow
@pytest.mark.parametrize("loader", ["mesh", "grav", "hand", "widgets", "batch", "grasp"])
@SLOW
@given(data=st.data())
def test_fuzz_many(slow_only, seeds, sandbox, loader, data):
    if loader == "mesh":
        suffix = data.draw(st.sampled_from(sorted(seeds["meshes"])))
        _mesh_case(sandbox, suffix, data.draw(broken_bytes(seeds["meshes"][suffix])))
    elif loader == "grav":
        _grav_case(sandbox, data.draw(broken_bytes(seeds["grav"])))
    elif loader == "hand":
        _hand_case(sandbox, data.draw(mutated_doc(seeds["hand"])))
    elif loader == "widgets":
        _widget_case(sandbox, data.draw(mutated_doc(seeds["widgets"])), seeds["grav"])
    elif loader == "batch":
        _batch_case(sandbox, data.draw(mutated_doc(_batch_doc(seeds["batch"]))))
    else:
        _grasp_case(sandbox, data.draw(mutated_doc(seeds["grasp"])))


# Regressions: the minimal failing examples the slow run found (issue 12), kept in the default run.


def _refused_naming(sandbox: Path, argv: list[str], out: str | None, words: str) -> None:
    code, err, _s, _m = run_cli(sandbox, argv, out)
    assert "Traceback" not in err
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: "), (code, err[-800:])
    assert words in err, err


@pytest.mark.parametrize("key", ["objects", "grasps", "hands"])
def test_batch_entries_too_long_for_a_path_are_refused_naming_the_field(sandbox, seeds, key):
    # 'x' * 5000 as an entry: os.stat raised OSError (ENAMETOOLONG) through Path.exists()/is_file()
    (sandbox / "spec.yaml").write_bytes(_yaml({**_batch_doc(seeds["batch"]), key: ["x" * 5000]}))
    words = f"the {key} entry 'xxx"
    _refused_naming(sandbox, ["batch", "spec.yaml", "--out", "out", "--dry-run"], "out", words)
    _refused_naming(sandbox, ["batch", "spec.yaml", "--out", "out", "--dry-run"], "out", "(file name too long).")


@pytest.mark.parametrize(
    "key, value, words",
    [
        # OverflowError: int too large to convert to float (the slow run's third failure)
        ("step_deg", 10**400, "step_deg must be a number of degrees in (0, 45]"),
        ("rom_tolerance_deg", 10**400, "rom_tolerance_deg must be a number of degrees >= 0"),
        ("blockers", [{"kind": "obstruct", "shape": "sphere", "centre_mm": [0, 0, 0], "radius_mm": 10**400}], "finite"),
    ],
    ids=["step_deg", "rom_tolerance_deg", "blocker"],
)
def test_batch_integers_beyond_float_range_are_refused(sandbox, seeds, key, value, words):
    (sandbox / "spec.yaml").write_bytes(_dump_json({**_batch_doc(seeds["batch"]), key: value}))
    _refused_naming(sandbox, ["batch", "spec.yaml", "--out", "out", "--dry-run"], "out", words)


@pytest.mark.parametrize(
    "path, value, words",
    [
        # OverflowError: int too large to convert to float
        (("wrist_pose", "position_mm"), [10**400, 0, 0], "'position_mm' must be 3 numbers"),
        (("angles_deg", "index_PIP:flexion"), 10**400, "the angle of 'index_PIP:flexion' must be a number"),
        # ValueError: could not convert string to float
        (("validity", "mu"), "[bold]x[/bold]", "'validity.mu' must be a finite number, got '[bold]x[/bold]'"),
        (("validity", "max_force_n"), [1], "'validity.max_force_n' must be a finite number"),
        (("validity", "load_factor_by_direction", "+x"), "[bold]x[/bold]", "'validity.load_factor_by_direction.+x'"),
        # AttributeError: 'str' object has no attribute 'items'
        (("validity", "load_factor_by_direction"), "[bold]x[/bold]", "must be an object of numbers"),
        # TypeError: 'int' object is not iterable
        (("validity", "directions"), -1, "'validity.directions' must be a list of strings, got -1"),
        (("validity", "contacts"), True, "'validity.contacts' must be a list of objects"),
        (("notes",), 1e308, "'notes' must be a list of strings"),
        # silently read before: any non-empty string was a passed check
        (("validity", "checks", "joints", "ok"), "[bold]x[/bold]", "'validity.checks.joints.ok' must be true or false"),
        (("validity", "checks", "holds", "value"), 10**400, "'validity.checks.holds.value' must be a finite number"),
        (("placement",), "x", "'placement' must be an object"),
        # OSError: [Errno 36] File name too long
        (("hand",), "x" * 5000, "the hand 'xxx"),
        (("object", "source"), "x" * 5000, "the object 'xxx"),
    ],
    ids=lambda p: ".".join(p) if isinstance(p, tuple) else "",
)
def test_grasp_file_fields_of_the_wrong_type_are_refused_naming_the_field(sandbox, seeds, path, value, words):
    (sandbox / "grasp.json").write_bytes(_dump_json(_replace(seeds["grasp"], path, value)))
    _refused_naming(
        sandbox, ["simulate", "-g", "grasp.json", "--step", "45", "--out", "o.grav.npz"], "o.grav.npz", words
    )


def test_a_path_the_system_refuses_is_one_sentence(tmp_path):
    from grav_design.errors import GravError
    from grav_design.io.userfile import is_user_file, path_kind, user_path_exists

    (tmp_path / "f.txt").write_text("x")
    assert path_kind(tmp_path / "f.txt", "file") == "file"
    assert path_kind(tmp_path, "folder") == "dir"
    assert path_kind(tmp_path / "missing", "file") is None
    assert path_kind(tmp_path / "f.txt" / "below", "file") is None  # ENOTDIR
    assert not is_user_file("a\x00b", "file") and not user_path_exists("a\x00b", "file")
    with pytest.raises(GravError, match=r"^the hands entry 'yyy.*' cannot be used as a path \(file name too long\)\.$"):
        user_path_exists("y" * 5000, "hands entry")


@pytest.mark.parametrize("value", [1e308, {"next": 1}, "next"], ids=["number", "mapping", "string"])
def test_a_widgets_key_that_is_not_a_list_is_refused(sandbox, seeds, value):
    # TypeError: 'float' object is not iterable; a mapping or a string was read as widget names
    (sandbox / "g.grav.npz").write_bytes(seeds["grav"])
    (sandbox / "w.json").write_bytes(_dump_json({**seeds["widgets"], "widgets": value}))
    _refused_naming(sandbox, ["layout", "g.grav.npz", "-w", "w.json"], None, "'widgets' must be a list of widgets")
