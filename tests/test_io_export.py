"""Exports of GraVs and meshes: round trips through trimesh / open3d, headers, colours, frames."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import trimesh

from grav_design.errors import GravError
from grav_design.grav import GraV
from grav_design.hand.names import DOFS, ELEMENTS, FINGERS
from grav_design.io.export import (
    FINGER_COLORS,
    UNITY_FROM_OBJECT,
    cost_colors,
    csv_columns,
    export_grav,
    export_mesh,
    export_points,
    frame_matrix,
    grav_colors,
)


def make_grav(n: int = 60, seed: int = 0) -> GraV:
    rng = np.random.default_rng(seed)
    cost = np.linspace(0.0, 90.0, n)
    return GraV(
        points=rng.normal(size=(n, 3)) * 0.03 + [0.01, 0.02, 0.05],
        cost=cost,
        finger=np.arange(n) % 5,
        element=np.arange(n) % 3,
        joint_angles=rng.normal(size=(n, 21)) * 0.4,
        costs={"weighted_deg": cost * 0.5, "max_joint_deg": cost / 3},
        metadata={
            "step_deg": 5.0,
            "backend": "fast",
            "object": {"name": "knife", "hash": "abc123"},
            "wrist_pose": np.eye(4).tolist(),
        },
    )


def _geometry(loaded):
    if isinstance(loaded, trimesh.Scene):
        (geom,) = loaded.geometry.values()
        return geom
    return loaded


def _colors(geom) -> np.ndarray:
    if isinstance(geom, trimesh.PointCloud):
        return np.asarray(geom.colors)[:, :3]
    return np.asarray(geom.visual.vertex_colors)[:, :3]


def _ply_header(path) -> list[str]:
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len("end_header\n")
    return data[:end].decode("ascii").splitlines()


# ----------------------------------------------------------------------------- colours


def test_cost_ramp_endpoints_and_midpoint():
    colors = cost_colors(np.array([0.0, 45.0, 90.0, 200.0, -5.0]), 0.0, 90.0)
    assert colors[0].tolist() == [0, 255, 0]  # green = low cost
    assert colors[1].tolist() == [255, 255, 0]  # yellow halfway
    assert colors[2].tolist() == [255, 0, 0]  # red = high cost
    assert colors[3].tolist() == [255, 0, 0] and colors[4].tolist() == [0, 255, 0]  # clipped
    g = make_grav()
    g.cost[:] = np.linspace(0.0, 40.0, len(g.cost))
    default, info = grav_colors(g)
    assert (
        info["cost_range_deg"] == [0.0, 40.0]
        and default[0].tolist() == [0, 255, 0]
        and default[-1].tolist() == [255, 0, 0]
    )
    for bad in ((5.0, 5.0), (10.0, 0.0), (0.0, float("nan")), ("a", 1)):
        with pytest.raises(GravError, match="cost colour range must be two"):
            grav_colors(g, "cost", bad)


# ----------------------------------------------------------------------------- PLY


def test_ply_binary_header_properties_and_round_trip(tmp_path):
    g = make_grav()
    path = export_grav(g, tmp_path / "g.ply")
    header = _ply_header(path)
    assert header[0] == "ply" and header[1] == "format binary_little_endian 1.0"  # what Pcx requires
    props = [line.split()[1:] for line in header if line.startswith("property")]
    assert props == [
        ["float", "x"],
        ["float", "y"],
        ["float", "z"],
        ["uchar", "red"],
        ["uchar", "green"],
        ["uchar", "blue"],
        ["float", "cost"],
        ["uchar", "finger"],
        ["uchar", "element"],
    ]
    assert f"element vertex {len(g)}" in header
    assert any("range_deg 0 90" in line for line in header)
    assert all(all(32 <= ord(c) < 127 for c in line) for line in header)

    pc = _geometry(trimesh.load(path))
    assert isinstance(pc, trimesh.PointCloud)
    np.testing.assert_allclose(pc.vertices, g.points, atol=1e-7)  # float32 storage
    cols = _colors(pc)
    assert cols[0].tolist() == [0, 255, 0] and cols[-1].tolist() == [255, 0, 0]
    raw = pc.metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_allclose(raw["cost"], g.cost, atol=1e-4)
    np.testing.assert_array_equal(raw["finger"], g.finger)
    np.testing.assert_array_equal(raw["element"], g.element)

    # exact byte layout: 3 floats + 3 uchar + float + 2 uchar = 21 bytes per vertex
    body = path.read_bytes()[len("\n".join(header)) + 1 :]
    assert len(body) == 21 * len(g)
    x0, y0, z0, r0, g0, b0, c0, f0, e0 = struct.unpack("<fffBBBfBB", body[:21])
    assert (r0, g0, b0) == (0, 255, 0) and c0 == 0.0 and f0 == g.finger[0] and e0 == g.element[0]
    assert x0 == pytest.approx(g.points[0, 0], abs=1e-7)


def test_ply_reads_in_open3d(tmp_path):
    try:
        import open3d as o3d
    except Exception as exc:  # noqa: BLE001 - optional dependency
        pytest.skip(f"open3d does not import here ({type(exc).__name__}: {exc})")
    g = make_grav()
    path = export_grav(g, tmp_path / "g.ply", frame="unity")
    pc = o3d.io.read_point_cloud(str(path))
    assert len(pc.points) == len(g)
    np.testing.assert_allclose(np.asarray(pc.points), g.points @ UNITY_FROM_OBJECT.T, atol=1e-6)
    cols = np.asarray(pc.colors)
    np.testing.assert_allclose(cols[0], [0, 1, 0])
    np.testing.assert_allclose(cols[-1], [1, 0, 0])


# ----------------------------------------------------------------------------- OBJ, GLB


def test_obj_round_trip(tmp_path):
    g = make_grav()
    path = export_grav(g, tmp_path / "g.obj")
    lines = path.read_text().splitlines()
    vlines = [ln for ln in lines if ln.startswith("v ")]
    assert len(vlines) == len(g) and len(vlines[0].split()) == 7  # v x y z r g b
    pc = _geometry(trimesh.load(path))
    np.testing.assert_allclose(pc.vertices, g.points, atol=1e-6)
    cols = _colors(pc)
    assert cols[0].tolist() == [0, 255, 0] and cols[-1].tolist() == [255, 0, 0]


def test_glb_points_primitive_round_trip(tmp_path):
    g = make_grav()
    path = export_grav(g, tmp_path / "g.glb")
    data = path.read_bytes()
    magic, version, total = struct.unpack("<4sII", data[:12])
    assert magic == b"glTF" and version == 2 and total == len(data)
    jlen, jtype = struct.unpack("<I4s", data[12:20])
    doc = json.loads(data[20 : 20 + jlen])
    prim = doc["meshes"][0]["primitives"][0]
    assert prim["mode"] == 0 and {"POSITION", "COLOR_0", "_COST"} <= set(prim["attributes"])
    assert doc["asset"]["version"] == "2.0"
    assert doc["asset"]["extras"]["cost_range_deg"] == [0.0, 90.0]
    assert doc["asset"]["extras"]["metadata"]["object"]["hash"] == "abc123"
    pc = _geometry(trimesh.load(path))
    assert isinstance(pc, trimesh.PointCloud)
    np.testing.assert_allclose(pc.vertices, g.points, atol=1e-7)
    cols = _colors(pc)  # pure ramp endpoints are unchanged by the sRGB -> linear conversion
    assert cols[0].tolist() == [0, 255, 0] and cols[-1].tolist() == [255, 0, 0]


def test_glb_reads_in_open3d(tmp_path):
    try:
        import open3d as o3d
    except Exception as exc:  # noqa: BLE001 - optional dependency
        pytest.skip(f"open3d does not import here ({type(exc).__name__}: {exc})")
    g = make_grav()
    # open3d's glTF reader skips POINTS primitives, so it gets the octahedron splats
    path = export_grav(g, tmp_path / "g.glb", splat_mm=1.0)
    mesh = o3d.io.read_triangle_mesh(str(path))
    assert len(mesh.vertices) == 6 * len(g) and len(mesh.triangles) == 8 * len(g)
    assert mesh.has_vertex_colors()
    centres = np.asarray(mesh.vertices).reshape(len(g), 6, 3).mean(axis=1)
    np.testing.assert_allclose(centres, g.points, atol=1e-6)
    # the splats are closed and outward: total volume = N * (4/3) r^3
    tm = trimesh.load(path, force="mesh")
    assert tm.volume == pytest.approx(len(g) * 4.0 / 3.0 * 1e-9, rel=1e-3)


# ----------------------------------------------------------------------------- CSV


def test_csv_header_and_rows(tmp_path):
    g = make_grav(n=37)
    path = export_grav(g, tmp_path / "g.csv")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# grav_design")
    header = lines[1].split(",")
    assert header[:6] == ["x_mm", "y_mm", "z_mm", "cost_deg", "finger", "element"]
    assert header == csv_columns(g)
    assert "weighted_deg" in header and "max_joint_deg" in header
    assert header[-21:] == [f"{d}_deg" for d in DOFS]
    rows = [ln.split(",") for ln in lines[2:]]
    assert len(rows) == len(g) and all(len(r) == len(header) for r in rows)
    k = 11
    assert float(rows[k][0]) == pytest.approx(g.points[k, 0] * 1000, abs=1e-4)
    assert float(rows[k][3]) == pytest.approx(g.cost[k], abs=1e-4)
    assert rows[k][4] == FINGERS[g.finger[k]] and rows[k][5] == ELEMENTS[g.element[k]]
    j = header.index("index_PIP:flexion_deg")
    assert float(rows[k][j]) == pytest.approx(np.degrees(g.joint_angles[k, DOFS.index("index_PIP:flexion")]), abs=1e-3)
    data = np.genfromtxt(path, delimiter=",", skip_header=2, usecols=(0, 1, 2))
    assert data.shape == (len(g), 3)


def test_empty_grav_csv_and_ply(tmp_path):
    g = make_grav().select(np.zeros(60, dtype=bool))
    assert len(export_grav(g, tmp_path / "e.csv").read_text().splitlines()) == 2
    assert "element vertex 0" in _ply_header(export_grav(g, tmp_path / "e.ply"))
    with pytest.raises(GravError):
        export_grav(g, tmp_path / "e.glb")
    assert not (tmp_path / "e.glb").exists()


# ----------------------------------------------------------------------------- frames


def test_unity_frame_maps_a_known_point():
    # object frame: right-handed, Z up. Unity: left-handed, Y up, metres: (x, y, z) -> (-x, z, -y)
    p = np.array([0.1, 0.2, 0.3])
    m, axes = frame_matrix("unity", "ply")
    np.testing.assert_allclose(m @ p, [-0.1, 0.3, -0.2])
    assert np.linalg.det(m) == pytest.approx(-1.0)  # a handedness flip
    assert "(-x, z, -y)" in axes
    # object 'up' (+Z) becomes Unity up (+Y)
    np.testing.assert_allclose(m @ [0, 0, 1], [0, 1, 0])
    # OBJ / GLB store right-handed Y-up coordinates; a Unity importer's x mirror then gives m @ p
    m_glb, _ = frame_matrix("unity", "glb")
    assert np.linalg.det(m_glb) == pytest.approx(1.0)
    np.testing.assert_allclose(np.diag([-1, 1, 1]) @ (m_glb @ p), m @ p)


def test_unity_frame_in_files(tmp_path):
    g = make_grav()
    expected = g.points @ UNITY_FROM_OBJECT.T
    ply = export_grav(g, tmp_path / "u.ply", frame="unity")
    assert any("frame unity" in line and "(-x, z, -y)" in line for line in _ply_header(ply))
    np.testing.assert_allclose(_geometry(trimesh.load(ply)).vertices, expected, atol=1e-7)
    csv = export_grav(g, tmp_path / "u.csv", frame="unity")
    assert "frame unity" in csv.read_text().splitlines()[0]
    xyz = np.genfromtxt(csv, delimiter=",", skip_header=2, usecols=(0, 1, 2))
    np.testing.assert_allclose(xyz / 1000.0, expected, atol=1e-6)
    glb = export_grav(g, tmp_path / "u.glb", frame="unity")
    stored = _geometry(trimesh.load(glb)).vertices
    np.testing.assert_allclose(stored * [-1, 1, 1], expected, atol=1e-7)


def test_finger_colouring_and_bad_options(tmp_path):
    g = make_grav()
    pc = _geometry(trimesh.load(export_grav(g, tmp_path / "f.ply", color_by="finger")))
    np.testing.assert_array_equal(_colors(pc), FINGER_COLORS[g.finger])
    with pytest.raises(GravError, match="frame"):
        export_grav(g, tmp_path / "x.ply", frame="blender")
    with pytest.raises(GravError, match="colouring"):
        export_grav(g, tmp_path / "x.ply", color_by="nope")
    with pytest.raises(GravError, match=r"\.csv"):
        export_grav(g, tmp_path / "x.stl")
    assert not list(tmp_path.glob("x*"))


# ----------------------------------------------------------------------------- meshes


@pytest.mark.parametrize("suffix", ["ply", "obj", "glb"])
def test_export_mesh_round_trip(tmp_path, suffix):
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    colors = np.tile(np.array([[10, 200, 30]], dtype=np.uint8), (len(box.vertices), 1))
    path = export_mesh(box, tmp_path / f"box.{suffix}", vertex_colors=colors)
    back = trimesh.load(path, force="mesh", process=False)
    assert len(back.vertices) == 8 and len(back.faces) == 12
    np.testing.assert_allclose(back.vertices, box.vertices, atol=1e-7)
    assert back.volume == pytest.approx(0.006, rel=1e-5)  # winding kept (outward)
    if suffix != "glb":  # GLB colours are stored linear
        np.testing.assert_array_equal(np.asarray(back.visual.vertex_colors)[:, :3], colors)
    if suffix == "ply":
        assert _ply_header(path)[1] == "format binary_little_endian 1.0"
    uni = trimesh.load(export_mesh(box, tmp_path / f"u.{suffix}", frame="unity"), force="mesh", process=False)
    np.testing.assert_allclose(uni.extents, [0.1, 0.3, 0.2], atol=1e-7)  # object z (0.3 m) is Unity's up (y)


def test_mesh_reads_in_open3d(tmp_path):
    try:
        import open3d as o3d
    except Exception as exc:  # noqa: BLE001 - optional dependency
        pytest.skip(f"open3d does not import here ({type(exc).__name__}: {exc})")
    box = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    for suffix in ("ply", "glb"):
        path = export_mesh(box, tmp_path / f"s.{suffix}", vertex_colors=np.full((len(box.vertices), 3), 128, np.uint8))
        mesh = o3d.io.read_triangle_mesh(str(path))
        assert len(mesh.vertices) == len(box.vertices) and len(mesh.triangles) == len(box.faces)


def test_export_points_plain(tmp_path):
    pts = np.array([[0.0, 0.0, 0.0], [0.01, 0.02, 0.03]])
    path = export_points(
        pts,
        tmp_path / "p.ply",
        colors=np.array([[1, 2, 3], [4, 5, 6]], np.uint8),
        extra=[("cost", "float", np.array([1.5, 2.5]))],
    )
    pc = _geometry(trimesh.load(path))
    np.testing.assert_allclose(pc.vertices, pts, atol=1e-7)
    assert _colors(pc).tolist() == [[1, 2, 3], [4, 5, 6]]
    with pytest.raises(GravError):
        export_points(pts, tmp_path / "p2.ply", colors=np.zeros((3, 3), np.uint8))


def test_exports_are_readable_by_others(tmp_path):
    import os
    import stat

    mask = os.umask(0)
    os.umask(mask)
    for suffix in ("csv", "ply", "obj", "glb"):
        path = export_grav(make_grav(), tmp_path / f"m.{suffix}")
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
