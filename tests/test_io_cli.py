"""``grav-design info / convert / scale`` on synthetic GraV files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from grav_design.cli import main
from grav_design.grav import GraV, load_grav

INFO_KEYS = {"points", "step_deg", "backend", "seconds", "object", "grasp", "fingers", "metadata"}
FINGER_KEYS = {
    "finger",
    "points",
    "configurations_evaluated",
    "configurations_reachable",
    "cost_min_deg",
    "cost_max_deg",
    "volume_cm3",
    "bbox_mm",
}


@pytest.fixture()
def grav_file(tmp_path):
    # index: points on a 2 mm lattice line (10 voxels); thumb: 4 points in one voxel
    index_pts = np.column_stack([np.arange(10) * 0.002 + 0.0005, np.full(10, 0.0005), np.full(10, 0.0005)])
    thumb_pts = np.full((4, 3), 0.0105) + np.arange(4)[:, None] * 1e-4
    pts = np.vstack([index_pts, thumb_pts])
    finger = np.array([1] * 10 + [0] * 4)
    cost = np.concatenate([np.linspace(0, 45, 10), [0, 5, 10, 15]])
    wrist = np.eye(4)
    wrist[:3, 3] = [0.0, -0.1, 0.0]
    g = GraV(
        points=pts,
        cost=cost,
        finger=finger,
        element=np.zeros(14),
        joint_angles=np.zeros((14, 21)),
        costs={"weighted_deg": cost, "max_joint_deg": cost / 2},
        metadata={
            "step_deg": 5.0,
            "backend": "fast",
            "seconds": 0.25,
            "object": {"name": "knife", "hash": "h1", "units": "m", "source": "builtin:knife"},
            "grasp": {"template": "power"},
            "wrist_pose": wrist.tolist(),
            "fingers": {
                "thumb": {"configurations_evaluated": 20, "configurations_reachable": 4, "seconds": 0.1},
                "index": {"configurations_evaluated": 30, "configurations_reachable": 10, "seconds": 0.15},
            },
        },
    )
    path = tmp_path / "g.grav.npz"
    g.save(path)
    return path, g


def test_info_json_keys_and_numbers(grav_file, capsys):
    path, g = grav_file
    assert main(["info", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert INFO_KEYS <= set(doc)
    assert doc["points"] == 14 and doc["step_deg"] == 5.0 and doc["backend"] == "fast" and doc["seconds"] == 0.25
    assert doc["object"]["name"] == "knife"
    rows = {r["finger"]: r for r in doc["fingers"]}
    assert set(rows) == {"thumb", "index"}
    for r in rows.values():
        assert FINGER_KEYS <= set(r)
    idx = rows["index"]
    assert idx["points"] == 10 and idx["configurations_evaluated"] == 30 and idx["configurations_reachable"] == 10
    assert idx["cost_min_deg"] == 0.0 and idx["cost_max_deg"] == 45.0
    assert idx["volume_cm3"] == pytest.approx(10 * 0.2**3)  # ten 2 mm voxels
    assert rows["thumb"]["volume_cm3"] == pytest.approx(0.2**3)
    assert idx["bbox_mm"][0] == pytest.approx([0.5, 0.5, 0.5]) and idx["bbox_mm"][1] == pytest.approx([18.5, 0.5, 0.5])


def test_info_table(grav_file, capsys):
    path, _ = grav_file
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "index" in out and "thumb" in out and "knife" in out


@pytest.mark.parametrize("cut", [0.5, 0.95])
def test_truncated_file_is_one_sentence(grav_file, tmp_path, capsys, cut):
    path, _ = grav_file
    data = path.read_bytes()
    bad = tmp_path / "bad.grav.npz"
    bad.write_bytes(data[: int(len(data) * cut)])
    for argv in (
        ["info", str(bad)],
        ["convert", str(bad), "--to", str(tmp_path / "o.ply")],
        ["scale", str(bad), "--factor", "2", "--out", str(tmp_path / "s.grav.npz")],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and "bad.grav.npz" in err and len(err.splitlines()) == 1
        assert "Traceback" not in err
    assert not (tmp_path / "o.ply").exists() and not (tmp_path / "s.grav.npz").exists()


def test_foreign_and_missing_files(tmp_path, capsys):
    other = tmp_path / "x.grav.npz"
    np.savez(other, a=np.zeros(3))
    assert main(["info", str(other)]) == 2
    assert "not a GraV file" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "missing.grav.npz")]) == 2
    assert "not found" in capsys.readouterr().err


@pytest.mark.parametrize("suffix", ["csv", "ply", "obj", "glb"])
def test_convert_every_format(grav_file, tmp_path, suffix, capsys):
    path, g = grav_file
    out = tmp_path / f"o.{suffix}"
    assert main(["convert", str(path), "--to", str(out), "--frame", "unity"]) == 0
    assert out.exists()
    if suffix == "csv":
        assert len(out.read_text().splitlines()) == 2 + len(g)
    else:
        loaded = trimesh.load(out)
        geom = next(iter(loaded.geometry.values())) if isinstance(loaded, trimesh.Scene) else loaded
        assert len(geom.vertices) == len(g)


def test_convert_bad_suffix_and_frame(grav_file, tmp_path, capsys):
    path, _ = grav_file
    assert main(["convert", str(path), "--to", str(tmp_path / "o.stl")]) == 2
    assert ".ply" in capsys.readouterr().err
    assert main(["convert", str(path), "--to", str(tmp_path / "o.ply"), "--frame", "maya"]) == 2
    assert "frame" in capsys.readouterr().err


def test_scale_about_wrist_recorded(grav_file, tmp_path, capsys):
    path, g = grav_file
    out = tmp_path / "s.grav.npz"
    assert main(["scale", str(path), "--factor", "1.5", "--out", str(out)]) == 0
    s = load_grav(out)
    wrist = np.array([0.0, -0.1, 0.0])
    np.testing.assert_allclose(s.points, wrist + (g.points - wrist) * 1.5)
    np.testing.assert_array_equal(s.cost, g.cost)
    assert s.metadata["scale"] == 1.5
    assert main(["scale", str(path), "--factor", "-1", "--out", str(out)]) == 2
    assert "positive" in capsys.readouterr().err


def test_convert_with_object_out_lines_up(grav_file, tmp_path, capsys):
    from grav_design.io.export import UNITY_FROM_OBJECT, Y_UP_FROM_OBJECT
    from grav_design.objects import builtin_object

    path, g = grav_file
    knife = builtin_object("knife")
    g.metadata["object"] = {"name": "knife", "hash": knife.content_hash, "units": "m", "source": "builtin:knife"}
    good = tmp_path / "k.grav.npz"
    g.save(good)
    assert (
        main(
            [
                "convert",
                str(good),
                "--to",
                str(tmp_path / "k.ply"),
                "--frame",
                "unity",
                "--object-out",
                str(tmp_path / "knife.ply"),
            ]
        )
        == 0
    )
    mesh = trimesh.load(tmp_path / "knife.ply", force="mesh", process=False)
    np.testing.assert_allclose(mesh.vertices, knife.mesh.vertices @ UNITY_FROM_OBJECT.T, atol=1e-6)
    assert (
        main(
            [
                "convert",
                str(good),
                "--to",
                str(tmp_path / "k.glb"),
                "--frame",
                "unity",
                "--object-out",
                str(tmp_path / "knife.glb"),
            ]
        )
        == 0
    )
    mesh = trimesh.load(tmp_path / "knife.glb", force="mesh", process=False)
    np.testing.assert_allclose(mesh.vertices, knife.mesh.vertices @ Y_UP_FROM_OBJECT.T, atol=1e-6)
    capsys.readouterr()
    # the recorded object changed since the GraV was made: refused, nothing written
    g.metadata["object"]["hash"] = "0000000000000000"
    stale = tmp_path / "stale.grav.npz"
    g.save(stale)
    assert (
        main(["convert", str(stale), "--to", str(tmp_path / "s.ply"), "--object-out", str(tmp_path / "s_obj.ply")]) == 2
    )
    assert "has changed since the GraV was simulated" in capsys.readouterr().err
    assert not (tmp_path / "s.ply").exists() and not (tmp_path / "s_obj.ply").exists()
    # a GraV that does not say where its object came from
    del g.metadata["object"]["source"]
    nosource = tmp_path / "nosource.grav.npz"
    g.save(nosource)
    assert (
        main(["convert", str(nosource), "--to", str(tmp_path / "n.ply"), "--object-out", str(tmp_path / "n_obj.ply")])
        == 2
    )
    assert "does not record its object's source" in capsys.readouterr().err


@pytest.mark.parametrize(
    "object_out, words",
    [
        ("o.csv", "--object-out must end in .ply, .obj or .glb"),
        ("o.xyz", "--object-out must end in .ply, .obj or .glb"),
        ("c.ply", "are the same file"),
    ],
)
def test_convert_bad_object_out_writes_nothing(grav_file, tmp_path, capsys, object_out, words):
    path, g = grav_file
    g.metadata["object"] = {"name": "knife", "units": "m", "source": "builtin:knife"}
    good = tmp_path / "k.grav.npz"
    g.save(good)
    assert (
        main(["convert", str(good), "--to", str(tmp_path / "c.ply"), "--object-out", str(tmp_path / object_out)]) == 2
    )
    err = capsys.readouterr().err
    assert words in err and err.strip().count("\n") == 0
    assert not (tmp_path / "c.ply").exists() and not (tmp_path / object_out).exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (
            ["simulate", "--object", "knife", "--grasp", "medium_wrap", "--step", "abc", "--out", "x.grav.npz"],
            "'--step'",
        ),
        (["simulat"], "No such command 'simulat'"),
        (["info"], "Missing argument"),
        (["layout", "--bogus", "1"], "No such option: --bogus"),
    ],
)
def test_usage_errors_are_one_sentence_exit_2(tmp_path, capsys, monkeypatch, argv, words):
    """Click's own usage errors (bad option value, unknown command or option, missing argument)
    are one line naming the problem and the help to read, like every other bad input."""
    from grav_design.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and words in err and "--help'" in err
    assert len(err.strip().splitlines()) == 1 and "Usage:" not in err
    assert not list(tmp_path.iterdir())
