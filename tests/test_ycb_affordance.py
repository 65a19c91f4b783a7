"""YCB-Affordance import without the real data: MANO-style kinematics on our hand, the
synthetic round trip, and the whole importer / dataset command on a synthetic data folder
(a built-in cylinder scan and records made from our own grasps)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.grasp.mano import (
    MANO_J0,
    MANO_JOINTS,
    MANO_TO_JOINT,
    ManoCalibration,
    fit_hand_angles,
    hand_to_mano,
    mano_joint_positions,
    mano_rest_joints,
    mano_to_hand,
    matrix_to_rotvec,
    projected_levenberg_marquardt,
    rotvec_to_matrix,
)
from grav_design.grasp import ycb_affordance as Y
from grav_design.hand import get_hand
from grav_design.hand.names import DOFS, JOINTS

CAL = Y.DEFAULT_CALIBRATION


def _random_pose(rng):
    w = np.eye(4)
    w[:3, :3] = rotvec_to_matrix(rng.normal(size=3))
    w[:3, 3] = rng.normal(size=3) * 0.1
    return w


def test_rodrigues_matches_scipy_and_inverts():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    rv = rng.normal(size=(50, 3)) * 1.5
    rv[0] = 0.0
    R = rotvec_to_matrix(rv)
    assert np.allclose(R, Rotation.from_rotvec(rv).as_matrix(), atol=1e-12)
    assert np.allclose(rotvec_to_matrix(matrix_to_rotvec(R)), R, atol=1e-10)


def test_tree_names_follow_mano_order():
    assert MANO_JOINTS[1:4] == ("index1", "index2", "index3") and MANO_JOINTS[13:] == ("thumb1", "thumb2", "thumb3")
    assert MANO_TO_JOINT[7:10] == ("little_MCP", "little_PIP", "little_DIP")
    assert MANO_TO_JOINT[10:13] == ("ring_MCP", "ring_PIP", "ring_DIP")
    assert MANO_TO_JOINT[13:] == ("thumb_CMC", "thumb_MCP", "thumb_IP")


def test_zero_pose_is_the_rest_hand_shifted_by_trans():
    hand = get_hand(None)
    trans = np.array([0.01, -0.02, 0.3])
    P, W = mano_joint_positions(hand, np.zeros(48), trans, CAL)
    assert np.allclose(P, mano_rest_joints(hand, CAL) + trans, atol=1e-12)
    # the wrist pose maps our zero-pose joints onto them
    assert np.allclose(hand.joint_zero @ W[:3, :3].T + W[:3, 3], P, atol=1e-12)


def test_global_rotation_acts_about_j0():
    hand = get_hand(None)
    cal = ManoCalibration(rest_rotvec=CAL.rest_rotvec, offset_m=(0.0, 0.0, 0.0))
    trans = np.array([0.05, 0.0, -0.1])
    pose = np.zeros(48)
    pose[:3] = [0.4, -1.1, 2.0]
    P, W = mano_joint_positions(hand, pose, trans, cal)
    # our wrist sits on J0 (no offset), so it stays at J0 + trans whatever the rotation
    assert np.allclose(P[0], MANO_J0 + trans, atol=1e-12)
    rest = mano_rest_joints(hand, cal)
    A = rotvec_to_matrix(pose[:3])
    assert np.allclose(P, (rest - MANO_J0) @ A.T + MANO_J0 + trans, atol=1e-12)


def test_one_world_aligned_rotation_is_one_flexion():
    """index1 rotated by θ about our hand's X axis (expressed in MANO's rest frame) = MCP flexion θ."""
    hand = get_hand(None)
    theta = math.radians(35.0)
    pose = np.zeros(48)
    k = MANO_JOINTS.index("index1")
    pose[3 * k : 3 * k + 3] = CAL.rotation[:, 0] * theta
    angles, W, res, _ = mano_to_hand(hand, pose, np.zeros(3), CAL)
    expect = np.zeros(len(DOFS))
    expect[DOFS.index("index_MCP:flexion")] = theta
    assert np.allclose(angles, expect, atol=1e-7)
    assert res.max() < 1e-8
    # the same rotation at the PIP (index2) flexes the PIP only: rotations are world-aligned
    pose2 = np.zeros(48)
    pose2[3 * (k + 1) : 3 * (k + 1) + 3] = CAL.rotation[:, 0] * theta
    angles2, *_ = mano_to_hand(hand, pose2, np.zeros(3), CAL)
    expect2 = np.zeros(len(DOFS))
    expect2[DOFS.index("index_PIP:flexion")] = theta
    assert np.allclose(angles2, expect2, atol=1e-7)


@pytest.mark.parametrize("preset", ["adult-male-50", "child-10", "adult-female-5"])
def test_synthetic_round_trip(preset):
    """Axis-angles generated from a known pose of our hand re-import to the same joint angles."""
    hand = get_hand(preset)
    rng = np.random.default_rng(abs(hash(preset)) % 2**32)
    cals = [CAL, ManoCalibration(rest_rotvec=tuple(rng.normal(size=3)), offset_m=tuple(rng.normal(size=3) * 0.01))]
    for cal in cals:
        for _ in range(12):
            a = rng.uniform(hand.rom_min, hand.rom_max)
            w = _random_pose(rng)
            pose, trans = hand_to_mano(hand, a, w, cal)
            P, W = mano_joint_positions(hand, pose, trans, cal)
            assert np.allclose(P, hand.fk(a) @ w[:3, :3].T + w[:3, 3], atol=1e-10)
            assert np.allclose(W, w, atol=1e-10)
            angles, W2, res, _ = mano_to_hand(hand, pose, trans, cal)
            assert np.degrees(np.abs(angles - a)).max() < 1e-3
            assert res.max() < 1e-7


def test_fit_stays_in_rom_and_is_least_squares():
    hand = get_hand(None)
    a = np.clip(np.radians(np.full(21, 30.0)), hand.rom_min, hand.rom_max)
    target = hand.fk(a)
    # push the index tip far beyond reach: the fit must stay within the RoM
    target[JOINTS.index("index_tip")] += [0.0, -0.2, 0.0]
    angles, res = fit_hand_angles(hand, target)
    assert np.all(angles >= hand.rom_min - 1e-12) and np.all(angles <= hand.rom_max + 1e-12)
    assert res[JOINTS.index("middle_tip")] < 1e-8  # other digits untouched
    assert res[JOINTS.index("index_tip")] > 0.05


def test_projected_lm_finds_box_constrained_minimum():
    # min |x - c|^2 over the box [0, 1]^3 with c outside: the projection of c
    c = np.array([2.0, -1.0, 0.3])
    x = projected_levenberg_marquardt(lambda X: X - c, np.full(3, 0.5), np.zeros(3), np.ones(3))
    assert np.allclose(x, [1.0, 0.0, 0.3], atol=1e-8)


# --- a synthetic data folder -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def synthetic_data(tmp_path_factory):
    """DIR/ycb_affordance/grasps.jsonl with 3 records (2 on a scanned cylinder, 1 without scan) + DIR/ycb/."""
    from grav_design.grasp import grasp_from_template
    from grav_design.objects import get_object

    root = tmp_path_factory.mktemp("ycbaff")
    (root / "ycb").mkdir()
    (root / "ycb_affordance").mkdir()
    hand = get_hand(None)
    obj = get_object("cylinder:radius_mm=20,height_mm=120")
    obj.mesh.export(root / "ycb" / "900_cylinder.ply")
    grasps = [grasp_from_template(hand, obj, "medium_wrap"), grasp_from_template(hand, obj, "lateral")]
    lines = []
    for k, (g, tax) in enumerate(zip(grasps, (3, 16))):
        pose, trans = hand_to_mano(hand, g.angles, g.wrist_pose, CAL)
        lines.append({"file": f"data/grasps/obj_90_grasp_{k}.pickle", "ycb_id": "900_cylinder", "taxonomy": tax,
                      "mano_pose": pose.tolist(), "mano_trans": trans.tolist()})
    lines.append({"file": "data/grasps/obj_91_grasp_0.pickle", "ycb_id": "901_absent", "taxonomy": 1,
                  "mano_pose": [0.0] * 48, "mano_trans": [0.0, 0.0, 0.0]})
    (root / "ycb_affordance" / "grasps.jsonl").write_text("".join(json.dumps(d) + "\n" for d in lines))
    return root, grasps


def test_records_by_file_or_line(synthetic_data):
    root, _ = synthetic_data
    recs = Y.read_records(root)
    assert [r.index for r in recs] == [0, 1, 2]
    assert Y.get_record(root, "data/grasps/obj_90_grasp_1.pickle").index == 1
    assert Y.get_record(root, "obj_90_grasp_1.pickle").index == 1
    assert Y.get_record(root, 2).ycb_id == "901_absent"
    assert Y.get_record(root / "ycb_affordance", "1").taxonomy == 16  # the annotation folder itself works too
    assert recs[0].label == "900_cylinder_3" and recs[0].taxonomy_name == "Medium Wrap"
    with pytest.raises(GravError, match="out of range"):
        Y.get_record(root, 3)
    with pytest.raises(GravError, match="no YCB-Affordance record"):
        Y.get_record(root, "obj_7_grasp_7.pickle")


def test_bad_annotation_files_are_refused(tmp_path):
    with pytest.raises(GravError, match="does not exist"):
        Y.read_records(tmp_path / "nope")
    with pytest.raises(GravError, match="holds no ycb_affordance"):
        Y.read_records(tmp_path)
    (tmp_path / "ycb_affordance").mkdir()
    (tmp_path / "ycb_affordance" / "grasps.jsonl").write_text('{"file": "a", "ycb_id": "x", "taxonomy": 1, "mano_pose": [0, 1], "mano_trans": [0, 0, 0]}\n')
    with pytest.raises(GravError, match="48 finite mano_pose"):
        Y.read_records(tmp_path)
    (tmp_path / "ycb_affordance" / "grasps.jsonl").write_text("not json\n")
    with pytest.raises(GravError, match="line 1 .* is not a YCB-Affordance record"):
        Y.read_records(tmp_path)
    # a ycb_id names the scan file ycb/<ycb_id>.ply: a path in it is refused, not followed
    bad = {"file": "a", "ycb_id": "../../etc/passwd", "taxonomy": 1, "mano_pose": [0.0] * 48, "mano_trans": [0, 0, 0]}
    (tmp_path / "ycb_affordance" / "grasps.jsonl").write_text(json.dumps(bad) + "\n")
    with pytest.raises(GravError, match="line 1 .* has the ycb_id '../../etc/passwd', which is not a YCB object name"):
        Y.read_records(tmp_path)


def test_import_reproduces_our_own_grasps(synthetic_data):
    root, grasps = synthetic_data
    for k, g0 in enumerate(grasps):
        raw = Y.load_ycb_affordance_record(root, k, refine=False)
        assert np.degrees(np.abs(raw.angles - g0.angles)).max() < 1e-3
        assert np.allclose(raw.wrist_pose, g0.wrist_pose, atol=1e-9)
        g, m = Y.ycb_affordance_grasp(None, root, k)
        assert g.object.name == "900_cylinder"
        assert m["max_penetration_mm"] <= 1.0
        # the template grasps already touch: the refinement only polishes them
        assert np.median(np.abs(m["tip_gap_mm"])) <= 3.0
        assert np.degrees(np.abs(g.angles - g0.angles)).max() < 20.0
        # roles come from the contacts: a digit whose phalanges are within 5 mm touches
        from grav_design.grasp.core import hand_clearance

        for grasp in (raw, g):
            dist, caps, _ = hand_clearance(grasp.hand, grasp.object, grasp.wrist_pose, grasp.angles)
            for f in grasp.roles:
                phal = (caps.finger == f) & ~((caps.finger == "thumb") & (caps.segment == "metacarpal"))
                assert grasp.roles[f] == ("grasping" if dist[phal].min() <= Y.TOUCH_M else "free")
        reached = [f for f, d in zip(m["targets"], m["tip_gap_mm"]) if d <= Y.TOUCH_M * 1000]
        assert set(reached) <= set(g.grasping_fingers)
        assert g.placement["taxonomy"] == (3, 16)[k]
        assert set(g.fit_residual_mm) == set(JOINTS) and max(g.fit_residual_mm.values()) < 1e-3
    assert Y.within_targets(m)


def test_grasp_file_round_trip(synthetic_data, tmp_path):
    from grav_design.grasp import load_grasp

    root, _ = synthetic_data
    g = Y.load_ycb_affordance_record(root, "obj_90_grasp_0.pickle")
    g.save(tmp_path / "grasp.json")
    back = load_grasp(tmp_path / "grasp.json")
    assert np.allclose(back.angles, g.angles, atol=1e-9) and back.roles == g.roles


def test_record_without_scan_is_skipped(synthetic_data):
    root, _ = synthetic_data
    with pytest.raises(Y.MeshMissing, match="skipped record 2 .*901_absent"):
        Y.load_ycb_affordance_record(root, 2)
    assert issubclass(Y.MeshMissing, GravError)
    results = Y.import_all(root)
    assert [r.status for r in results] == ["ok", "ok", "skipped"]
    s = Y.summarize(results)
    assert s["ok"] == 2 and s["skipped"] == 1 and s["failed"] == 0
    assert s["max_penetration_mm"]["max"] <= 1.0


def test_grasp_command_json(synthetic_data, tmp_path, capsys):
    from grav_design.cli import main

    root, _ = synthetic_data
    out = tmp_path / "g.json"
    assert main(["grasp", "--ycb-affordance", "0", "--data", str(root), "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["template"] == "medium_wrap"
    assert {f["finger"] for f in printed["fingers"]} == {"thumb", "index", "middle", "ring", "little"}
    assert all({"role", "contact_mm", "penetration_mm"} <= set(f) for f in printed["fingers"])
    assert "fit_residual_mm" in printed and out.is_file()
    assert main(["grasp", "--ycb-affordance", "2", "--data", str(root), "--out", str(tmp_path / "x.json")]) == 2
    assert "skipped record 2" in capsys.readouterr().err


def test_dataset_command_and_resume(synthetic_data, tmp_path):
    import csv

    from grav_design.cli import main
    from grav_design.grav import load_grav

    root, _ = synthetic_data
    out = tmp_path / "ds"
    args = ["dataset", "ycb-affordance", "--data", str(root), "--out", str(out), "--step", "15", "--json"]
    assert main(args) == 0
    rows = list(csv.DictReader(open(out / "manifest.csv")))
    assert [r["status"] for r in rows] == ["ok", "ok", "skipped"]
    assert rows[0]["label"] == "900_cylinder_3" and rows[0]["taxonomy_name"] == "Medium Wrap"
    assert "901_absent" in rows[2]["reason"]
    for r in rows[:2]:
        grav = load_grav(out / r["grav"])
        assert grav.n_points == int(r["points"]) > 0
        assert grav.metadata["label"] == r["label"]
        assert set(grav.fingers) == set(r["free_fingers"].split(";"))
        assert (out / r["ply"]).read_bytes().startswith(b"ply")
        assert float(r["volume_cm3"]) > 0
    first = (out / rows[0]["grav"]).stat().st_mtime_ns
    from grav_design.cli.dataset_cmds import build_ycb_affordance_dataset

    rep = build_ycb_affordance_dataset(root, out, step_deg=15)
    # the batch machinery records the skipped record too (its input hash covers the absent scan,
    # so the record is recomputed once the scan appears): nothing is recomputed
    assert rep["summary"]["reused"] == 3 and rep["summary"]["computed"] == 0
    assert [r["run"] for r in rep["rows"]] == ["reused"] * 3
    assert [r["status"] for r in rep["rows"]] == ["ok", "ok", "skipped"]
    assert rep["rows"][0]["free_fingers"] == rows[0]["free_fingers"] and rep["rows"][0]["volume_cm3"] == float(rows[0]["volume_cm3"])
    assert (out / rows[0]["grav"]).stat().st_mtime_ns == first
    # another step is another dataset: recomputed
    assert main(["dataset", "ycb-affordance", "--data", str(root), "--out", str(out), "--step", "20", "--limit", "1"]) == 0


def test_dataset_command_bad_input(tmp_path, capsys):
    from grav_design.cli import main

    assert main(["dataset", "ycb-affordance", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_dataset_command_bad_scheduler_leaves_no_folder(synthetic_data, tmp_path, capsys):
    pytest.importorskip("distributed")
    from grav_design.cli import main

    out = tmp_path / "o"
    assert main(["dataset", "ycb-affordance", "--data", str(synthetic_data), "--out", str(out), "--scheduler", "localhost"]) == 2
    assert "must look like tcp://host:8786" in capsys.readouterr().err
    assert not out.exists()
