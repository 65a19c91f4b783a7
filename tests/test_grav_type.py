"""The GraV data type: validation, voxel field, scaling, and the native file round trip."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.grav import GraV, concatenate, load_grav, voxelize


def make_grav(n: int = 500, seed: int = 0) -> GraV:
    rng = np.random.default_rng(seed)
    pose = np.eye(4)
    pose[:3, 3] = [0.01, 0.02, 0.03]
    return GraV(
        points=rng.uniform(-0.05, 0.05, (n, 3)),
        cost=rng.uniform(0, 90, n),
        finger=rng.integers(0, 5, n),
        element=np.zeros(n),
        joint_angles=rng.uniform(-1, 1, (n, 21)),
        costs={"weighted_deg": rng.uniform(0, 100, n)},
        metadata={"step_deg": 5.0, "backend": "fast", "wrist_pose": pose.tolist(), "object": {"name": "box"}},
    )


def test_round_trip_is_exact(tmp_path):
    g = make_grav()
    path = g.save(tmp_path / "a.grav.npz")
    h = load_grav(path)
    assert g.equals(h)
    assert h.costs.keys() == {"total_rotation_deg", "weighted_deg"}
    assert h.joint_angles.dtype == np.float32


def test_truncated_and_foreign_files_give_a_sentence(tmp_path):
    path = make_grav().save(tmp_path / "a.grav.npz")
    data = path.read_bytes()
    bad = tmp_path / "cut.grav.npz"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(GravError, match="truncated or corrupt"):
        load_grav(bad)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(GravError, match="not a GraV file"):
        load_grav(other)
    with pytest.raises(GravError, match="not found"):
        load_grav(tmp_path / "missing.grav.npz")


def test_corrupt_metadata_and_nan_points_give_a_sentence(tmp_path):
    path = make_grav().save(tmp_path / "a.grav.npz")
    for name, change in (("list", {"metadata": np.array("[1, 2]")}), ("nan", {"metadata": np.array("NaN")})):
        data = dict(np.load(path))
        data.update(change)
        bad = tmp_path / f"{name}.grav.npz"
        np.savez(bad, **data)
        with pytest.raises(GravError, match="corrupt GraV metadata"):
            load_grav(bad)
    data = dict(np.load(path))
    data["points"][3, 1] = np.nan
    np.savez(tmp_path / "p.grav.npz", **data)
    with pytest.raises(GravError, match="NaN or infinite"):
        load_grav(tmp_path / "p.grav.npz")


def test_metadata_of_the_wrong_type_gives_a_sentence():
    g = make_grav()
    g.metadata["wrist_pose"] = "abc"
    with pytest.raises(GravError, match="'wrist_pose' is not a 4x4 matrix"):
        g.scale(1.1)
    g.metadata["step_deg"] = "abc"
    with pytest.raises(GravError, match="'step_deg' is not a number"):
        _ = g.step_deg


def test_voxel_volume_of_a_known_set_is_exact():
    # 3 x 4 x 5 block of 2 mm voxels, 8 points per voxel
    v = 0.002
    idx = np.stack(np.meshgrid(np.arange(3), np.arange(4), np.arange(5), indexing="ij"), -1).reshape(-1, 3)
    offsets = np.stack(np.meshgrid([0.25, 0.75], [0.25, 0.75], [0.25, 0.75], indexing="ij"), -1).reshape(-1, 3)
    pts = ((idx[:, None, :] + offsets[None]) * v).reshape(-1, 3)
    field = voxelize(pts, np.arange(len(pts), dtype=float), v)
    assert len(field.index) == 60
    assert field.volume_cm3 == pytest.approx(60 * 0.2**3)
    assert np.all(field.count == 8)
    assert field.min_cost.min() == 0


def test_select_scale_and_concatenate():
    g = make_grav()
    idx = g.select(finger="index")
    assert np.all(idx.finger == 1) and len(idx) == int((g.finger == 1).sum())
    s = g.scale(2.0)
    wrist = np.array([0.01, 0.02, 0.03])
    assert np.allclose(s.points - wrist, 2 * (g.points - wrist))
    assert s.metadata["scale"] == 2.0 and np.array_equal(s.cost, g.cost)
    both = concatenate([g.select(finger="thumb"), g.select(finger="index")])
    assert len(both) == int(np.isin(g.finger, [0, 1]).sum())
    with pytest.raises(GravError):
        g.scale(-1)


def test_bad_shapes_are_refused():
    with pytest.raises(GravError, match="rows"):
        GraV(
            points=np.zeros((3, 3)),
            cost=np.zeros(2),
            finger=np.zeros(3),
            element=np.zeros(3),
            joint_angles=np.zeros((3, 21)),
        )
    with pytest.raises(GravError, match="finger"):
        GraV(points=np.zeros((1, 3)), cost=np.zeros(1), finger=[7], element=[0], joint_angles=np.zeros((1, 21)))


def test_summary_keys():
    s = make_grav().summary()
    for k in ("points", "step_deg", "backend", "seconds", "object", "grasp", "fingers", "metadata"):
        assert k in s
    for f in s["fingers"]:
        assert set(f) >= {
            "finger",
            "points",
            "configurations_evaluated",
            "configurations_reachable",
            "cost_min_deg",
            "cost_max_deg",
            "volume_cm3",
            "bbox_mm",
        }
