"""YCB-Affordance import without the real data: MANO posing and its inverse, the fit by joint
positions (synthetic round trip), the taxonomy's role rule on hand-written records, and the
whole importer / dataset command on a synthetic data folder (a built-in cylinder scan, MANO
rest joints made from our own hand, and records made from our own grasps)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.grasp import ycb_affordance as Y
from grav_design.grasp.mano import (
    MANO_J0,
    MANO_JOINTS,
    TIP_FACTOR,
    ManoRest,
    mano_hand,
    mano_points,
    matrix_to_rotvec,
    pose_mano,
    positions_to_mano,
    projected_levenberg_marquardt,
    rotvec_to_matrix,
)
from grav_design.grasp.orders import ORDER_INDEX
from grav_design.grasp.taxonomy import FEIX, optional_digits, required_digits
from grav_design.hand import get_hand
from grav_design.hand.names import FINGER_DOFS, JOINTS


def _synthetic_rest(hand=None) -> ManoRest:
    """A MANO-like rest hand made from our flat hand: its joints in a turned frame about J0."""
    hand = get_hand(hand)
    R = rotvec_to_matrix(np.array([0.3, -1.4, 0.2]))
    ours = hand.joint_zero[
        [
            JOINTS.index(j)
            for j in (
                "wrist",
                "index_MCP",
                "index_PIP",
                "index_DIP",
                "middle_MCP",
                "middle_PIP",
                "middle_DIP",
                "little_MCP",
                "little_PIP",
                "little_DIP",
                "ring_MCP",
                "ring_PIP",
                "ring_DIP",
                "thumb_CMC",
                "thumb_MCP",
                "thumb_IP",
            )
        ]
    ]
    return ManoRest(MANO_J0 + ours @ R.T)


REST = _synthetic_rest()


def _random_pose(rng):
    w = np.eye(4)
    w[:3, :3] = rotvec_to_matrix(rng.normal(size=3))
    w[:3, 3] = rng.normal(size=3) * 0.1
    return w


def _mano_palm_max(hand) -> np.ndarray:
    """``hand.rom_max`` with the MCP flexion of each finger whose palm arch flexes its CMC (CMC V)
    capped at the arch's start: MANO's palm is rigid, so such a flexed MCP leaves MANO's palm shape."""
    hi = hand.rom_max.copy()
    for f, (_, flexion, _, _) in hand.palm_arch.items():
        if flexion:
            hi[FINGER_DOFS[f].start] = min(hi[FINGER_DOFS[f].start], hand.palm_arch_start)
    return hi


def _mano_order(points_ours: np.ndarray) -> np.ndarray:
    """Our 21 joints (JOINTS order) -> MANO order."""
    out = np.empty_like(points_ours)
    out[ORDER_INDEX["mano"]] = points_ours
    return out


def test_rodrigues_matches_scipy_and_inverts():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    rv = rng.normal(size=(50, 3)) * 1.5
    rv[0] = 0.0
    R = rotvec_to_matrix(rv)
    assert np.allclose(R, Rotation.from_rotvec(rv).as_matrix(), atol=1e-12)
    assert np.allclose(rotvec_to_matrix(matrix_to_rotvec(R)), R, atol=1e-10)


def test_zero_pose_is_the_rest_hand_shifted_by_trans():
    trans = np.array([0.01, -0.02, 0.3])
    P, A = pose_mano(REST, np.zeros(48), trans)
    assert np.allclose(P, REST.joints + trans, atol=1e-12)
    assert np.allclose(A, np.eye(3), atol=1e-12)
    assert MANO_JOINTS[13:] == ("thumb1", "thumb2", "thumb3")


def test_global_rotation_acts_about_j0_and_bones_keep_their_lengths():
    rng = np.random.default_rng(3)
    pose = rng.normal(size=48) * 0.6
    trans = np.array([0.05, 0.0, -0.1])
    P, A = pose_mano(REST, pose, trans)
    # the wrist stays at J0 + trans whatever the rotations
    assert np.allclose(P[0], MANO_J0 + trans, atol=1e-12)
    J = REST.joints
    for k, par in enumerate(REST.parents):
        if par >= 0:
            assert np.linalg.norm(P[k] - P[par]) == pytest.approx(np.linalg.norm(J[k] - J[par]), abs=1e-12)
    # the README's forward kinematics: G_k = G_parent (R_k, J_k - J_parent); index3 by hand
    R = rotvec_to_matrix(pose.reshape(16, 3))
    g1 = R[0] @ R[1]
    expect = J[0] + R[0] @ (J[1] - J[0]) + g1 @ (J[2] - J[1]) + g1 @ R[2] @ (J[3] - J[2]) + trans
    assert np.allclose(P[3], expect, atol=1e-12)
    # only the global rotation: a rigid turn about J0
    p0 = np.zeros(48)
    p0[:3] = [0.4, -1.1, 2.0]
    P0, _ = pose_mano(REST, p0, trans)
    assert np.allclose(P0, (J - MANO_J0) @ rotvec_to_matrix(p0[:3]).T + MANO_J0 + trans, atol=1e-12)


def test_tips_lie_along_the_posed_distal_bone():
    rng = np.random.default_rng(4)
    pose = rng.normal(size=48) * 0.5
    pts = mano_points(REST, pose, np.zeros(3))
    P, A = pose_mano(REST, pose, np.zeros(3))
    J = REST.joints
    # index tip: from index3 along G_3 (J3 - J2), 0.9 x the middle-phalanx length
    assert np.allclose(pts[17], P[3] + TIP_FACTOR * A[3] @ (J[3] - J[2]), atol=1e-12)
    assert np.linalg.norm(pts[17] - P[3]) == pytest.approx(TIP_FACTOR * np.linalg.norm(J[3] - J[2]), abs=1e-12)
    # thumb tip from thumb3 (index 16 of the MANO order is the thumb tip)
    assert np.allclose(pts[16], P[15] + TIP_FACTOR * A[15] @ (J[15] - J[14]), atol=1e-12)


def test_mano_hand_has_manos_size():
    hand = mano_hand(REST)
    J = REST.joints
    assert hand.segment_length[("index", "proximal")] == pytest.approx(np.linalg.norm(J[2] - J[1]), abs=1e-12)
    assert hand.segment_length[("thumb", "metacarpal")] == pytest.approx(np.linalg.norm(J[14] - J[13]), abs=1e-12)
    assert hand.segment_length[("little", "distal")] == pytest.approx(
        TIP_FACTOR * np.linalg.norm(J[9] - J[8]), abs=1e-12
    )
    # its flat hand's palm is MANO's rest palm (same distances between wrist and base joints)
    z = hand.joint_zero
    for ours, k in (("index_MCP", 1), ("little_MCP", 7), ("thumb_CMC", 13)):
        assert np.linalg.norm(z[JOINTS.index(ours)]) == pytest.approx(np.linalg.norm(J[k] - J[0]), abs=1e-12)
    with pytest.raises(GravError, match="right hand"):
        from grav_design.hand import with_side

        mano_hand(REST, with_side(get_hand(None), "left"))


def test_positions_to_mano_inverts_the_posing():
    hand = mano_hand(REST)
    rng = np.random.default_rng(5)
    for _ in range(10):
        # exact only for MANO's palm shape: the palm arch's CMC V flexion moves the little MCP (issue 25)
        a = rng.uniform(hand.rom_min, _mano_palm_max(hand))
        w = _random_pose(rng)
        pts = _mano_order(hand.fk(a) @ w[:3, :3].T + w[:3, 3])
        pose, trans = positions_to_mano(REST, pts)
        assert np.allclose(mano_points(REST, pose, trans), pts, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_synthetic_round_trip(seed):
    """Joint positions made from a known pose of our hand re-import to it within 1 mm."""
    from grav_design.grasp.fit import fit_positions

    hand = mano_hand(REST)
    rng = np.random.default_rng(seed)
    for _ in range(6):
        # a pose a MANO record can hold: no CMC V flexion of the palm arch, which MANO's palm lacks
        a = rng.uniform(
            hand.rom_min + 0.1 * (hand.rom_max - hand.rom_min),
            np.minimum(hand.rom_max - 0.1 * (hand.rom_max - hand.rom_min), _mano_palm_max(hand)),
        )
        w = _random_pose(rng)
        truth = hand.fk(a) @ w[:3, :3].T + w[:3, 3]
        pose, trans = positions_to_mano(REST, _mano_order(truth))  # what a record would hold
        fit = fit_positions(hand, mano_points(REST, pose, trans), "mano")
        back = hand.fk(fit["angles"]) @ fit["wrist_pose"][:3, :3].T + fit["wrist_pose"][:3, 3]
        assert np.linalg.norm(back - truth, axis=1).max() < 1e-3
        assert np.allclose(fit["wrist_pose"], w, atol=1e-4)


def test_projected_lm_finds_box_constrained_minimum():
    # min |x - c|^2 over the box [0, 1]^3 with c outside: the projection of c
    c = np.array([2.0, -1.0, 0.3])
    x = projected_levenberg_marquardt(lambda X: X - c, np.full(3, 0.5), np.zeros(3), np.ones(3))
    assert np.allclose(x, [1.0, 0.0, 0.3], atol=1e-8)


# --- roles from the taxonomy -------------------------------------------------------------------------------
def test_required_digits_follow_the_feix_table():
    assert len(FEIX) == 33 and FEIX[22].name == "Parallel Extension" and FEIX[31].name == "Ring"
    assert required_digits(1) == ("index", "middle", "ring", "little")  # palm opposition: VF1 = palm
    assert required_digits(4) == ("thumb", "index", "middle", "ring", "little")  # VF3 = 1
    assert required_digits(5) == ("index", "middle", "ring", "little") and optional_digits(5) == ("thumb",)
    assert required_digits(9) == ("thumb", "index")  # pad: VF1 = thumb
    assert required_digits(14) == ("thumb", "index", "middle")
    assert required_digits(16) == ("thumb", "index")  # side
    assert required_digits(17) == ("index", "middle", "ring", "little")  # VF2 3-5, VF3 2
    assert required_digits(20) == ("thumb", "middle") and optional_digits(20) == ("index",)
    assert required_digits(23) == ("index", "middle")  # adduction grip: no thumb
    with pytest.raises(GravError, match="from 1 to 33"):
        required_digits(34)
    assert sum(t.palm_opposition for t in FEIX.values()) == 10


# --- a synthetic data folder -------------------------------------------------------------------------------
def _write_rest(folder, rest: ManoRest):
    (folder / "mano_rest_joints.json").write_text(
        json.dumps(
            {
                "order": [
                    "wrist",
                    "index1",
                    "index2",
                    "index3",
                    "middle1",
                    "middle2",
                    "middle3",
                    "little1",
                    "little2",
                    "little3",
                    "ring1",
                    "ring2",
                    "ring3",
                    "thumb1",
                    "thumb2",
                    "thumb3",
                ],
                "parents": list(rest.parents),
                "joints_m": rest.joints.tolist(),
            }
        )
    )


@pytest.fixture(scope="module")
def synthetic_data(tmp_path_factory):
    """DIR/ycb_affordance/{grasps.jsonl, mano_rest_joints.json} + DIR/ycb/.

    Records: 0, 1 = our MANO-sized hand's template grasps on a scanned cylinder (medium wrap,
    lateral), 2 = a record without scan, 3 = hand-written: a flat hand 60 mm away from the
    cylinder labelled palmar pinch (thumb + index required, out of reach), 4 = hand-written:
    record 0's pose labelled writing tripod (thumb + middle required, index optional)."""
    from grav_design.grasp import grasp_from_template
    from grav_design.objects import get_object

    root = tmp_path_factory.mktemp("ycbaff")
    (root / "ycb").mkdir()
    (root / "ycb_affordance").mkdir()
    _write_rest(root / "ycb_affordance", REST)
    hand = mano_hand(REST)
    obj = get_object("cylinder:radius_mm=20,height_mm=120")
    obj.mesh.export(root / "ycb" / "900_cylinder.ply")
    # the sources of the synthetic records (the import is what is tested: allow_invalid)
    grasps = [
        grasp_from_template(hand, obj, "medium_wrap", allow_invalid=True),
        grasp_from_template(hand, obj, "lateral", allow_invalid=True),
    ]
    lines = []
    for k, (g, tax) in enumerate(zip(grasps, (3, 16))):
        pose, trans = positions_to_mano(REST, _mano_order(g.joint_positions("object")))
        lines.append(
            {
                "file": f"data/grasps/obj_90_grasp_{k}.pickle",
                "ycb_id": "900_cylinder",
                "taxonomy": tax,
                "mano_pose": pose.tolist(),
                "mano_trans": trans.tolist(),
            }
        )
    lines.append(
        {
            "file": "data/grasps/obj_91_grasp_0.pickle",
            "ycb_id": "901_absent",
            "taxonomy": 1,
            "mano_pose": [0.0] * 48,
            "mano_trans": [0.0, 0.0, 0.0],
        }
    )
    far = np.array([0.5, 0.0, 0.0]) - REST.joints[0]  # the wrist 500 mm from the cylinder: nothing reaches
    lines.append(
        {
            "file": "data/grasps/obj_90_grasp_9.pickle",
            "ycb_id": "900_cylinder",
            "taxonomy": 9,
            "mano_pose": [0.0] * 48,
            "mano_trans": far.tolist(),
        }
    )
    lines.append(dict(lines[0], file="data/grasps/obj_90_grasp_8.pickle", taxonomy=20))
    (root / "ycb_affordance" / "grasps.jsonl").write_text("".join(json.dumps(d) + "\n" for d in lines))
    return root, grasps


def test_records_by_file_or_line(synthetic_data):
    root, _ = synthetic_data
    recs = Y.read_records(root)
    assert [r.index for r in recs] == [0, 1, 2, 3, 4]
    assert Y.get_record(root, "data/grasps/obj_90_grasp_1.pickle").index == 1
    assert Y.get_record(root, "obj_90_grasp_1.pickle").index == 1
    assert Y.get_record(root, 2).ycb_id == "901_absent"
    assert Y.get_record(root / "ycb_affordance", "1").taxonomy == 16  # the annotation folder itself works too
    assert recs[0].label == "900_cylinder_3" and recs[0].taxonomy_name == "Medium Wrap"
    with pytest.raises(GravError, match="out of range"):
        Y.get_record(root, 5)
    with pytest.raises(GravError, match="no YCB-Affordance record"):
        Y.get_record(root, "obj_7_grasp_7.pickle")


def test_bad_annotation_files_are_refused(tmp_path):
    with pytest.raises(GravError, match="does not exist"):
        Y.read_records(tmp_path / "nope")
    with pytest.raises(GravError, match="holds no ycb_affordance"):
        Y.read_records(tmp_path)
    (tmp_path / "ycb_affordance").mkdir()
    (tmp_path / "ycb_affordance" / "grasps.jsonl").write_text(
        '{"file": "a", "ycb_id": "x", "taxonomy": 1, "mano_pose": [0, 1], "mano_trans": [0, 0, 0]}\n'
    )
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
        g, m = Y.ycb_affordance_grasp(None, root, k)
        assert g.object.name == "900_cylinder" and g.hand == g0.hand
        # the fit recovers the pose the record was made from, as far as MANO holds it: the
        # palm arch's CMC V flexion (issue 25, the lateral's curled little finger) is lost in the record
        src = _mano_order(g0.joint_positions("object"))
        held = 1000 * np.linalg.norm(mano_points(REST, *positions_to_mano(REST, src)) - src, axis=1).max()
        assert max(m["joint_error_before_mm"]) < max(1.0, held)
        assert m["max_penetration_mm"] <= 1.0
        # roles are the taxonomy's: medium wrap = the four fingers, lateral = thumb + index
        assert g.grasping_fingers == (("index", "middle", "ring", "little"), ("thumb", "index"))[k]
        assert m["all_grasping"] and not m["unconfirmed"]
        assert max(m["required_gap_mm"].values()) <= 3.0
        rep = g.placement["import"]["validity_repair"]
        if g0.validity.ok:  # a valid template grasp already touches: the closing only polishes it
            assert not g.notes and not m["wrist_moved"] and rep["passes"] == 0
        else:  # issue 24: an invalid source is closed until it passes; a wrist move is reported
            assert rep["failed_before"] and rep["passes"] >= 1
            assert not m["wrist_moved"] or any(n.startswith("the wrist moved") for n in g.notes)
        # a repaired source moves more (the lateral's index and middle overlapped by 5 mm)
        assert (max if g0.validity.ok else np.median)(m["joint_error_after_mm"]) < (10.0 if g0.validity.ok else 6.0)
        assert g.placement["taxonomy"] == (3, 16)[k] and g.placement["required"] == list(g.grasping_fingers)
        assert set(g.fit_residual_mm) == set(JOINTS)
    s = Y.summarize([Y.ImportResult(None, "ok", None, None, m)])
    assert s["all_required_grasping"] == 1.0 and s["joint_error_before_mm"]["max"] < max(1.0, held)


def test_role_rule_on_hand_written_records(synthetic_data):
    from grav_design.grasp.core import hand_clearance

    root, _ = synthetic_data
    # record 3: a palmar pinch whose hand is far from the object: thumb and index stay
    # grasping (the taxonomy says so) and are reported with the reason, never silently freed
    g, m = Y.ycb_affordance_grasp(None, root, 3)
    assert g.roles == {"thumb": "grasping", "index": "grasping", "middle": "free", "ring": "free", "little": "free"}
    assert set(m["unconfirmed"]) == {"thumb", "index"} and not m["all_grasping"]
    assert all(r.startswith(f"the {f} stays ") and "mm from the object" in r for f, r in m["unconfirmed"].items())
    assert set(g.placement["unconfirmed"]) == {"thumb", "index"}
    assert sum("stays" in n for n in g.notes) == 2
    # a wrist move was tried (up to 40 mm per axis) but reaches neither digit: it is not kept,
    # the hand stays where the annotation put it and the reason says so
    assert not m["wrist_moved"] and m["wrist_moved_mm"] == 0.0 and not any("wrist moved" in n for n in g.notes)
    tried = g.placement["import"]["wrist_move_tried_mm"]
    assert 0.0 < tried <= math.sqrt(3) * Y.MAX_TRANSLATION_M * 1000 + 1e-6
    assert all(
        "moving the wrist would not bring it onto the object either" in r and f"{tried:.1f} mm" in r
        for r in m["unconfirmed"].values()
    )

    # record 4: record 0's wrap labelled writing tripod: thumb + middle required, the index
    # optional (grasping only if it touches), ring and little free although they touch
    g4, m4 = Y.ycb_affordance_grasp(None, root, 4)
    dist, caps, _ = hand_clearance(g4.hand, g4.object, g4.wrist_pose, g4.angles)
    touch = {
        f: float(dist[(caps.finger == f) & ~((caps.finger == "thumb") & (caps.segment == "metacarpal"))].min())
        for f in g4.roles
    }
    assert g4.roles["thumb"] == g4.roles["middle"] == "grasping"
    assert g4.roles["index"] == ("grasping" if touch["index"] <= Y.TOUCH_M else "free")
    assert g4.roles["ring"] == g4.roles["little"] == "free"
    assert m4["required"] == ["thumb", "middle"]
    assert set(m4["unconfirmed"]) == {f for f in ("thumb", "middle") if touch[f] > Y.TOUCH_M}


def test_a_wrist_move_is_kept_only_when_it_pays():
    """Stage 2 of the closing keeps its wrist move only when it takes the hand out of the object
    or brings every required digit onto it; a move that leaves a digit off is dropped."""
    g = np.array
    assert Y._wrist_move_pays((g([0.0005, 0.030]), 0.0), (g([0.0005, 0.004]), 0.0))  # all touch now
    assert not Y._wrist_move_pays((g([0.0005, 0.030]), 0.0), (g([0.0005, 0.012]), 0.0))  # still off
    assert not Y._wrist_move_pays((g([0.010, 0.030]), 0.0), (g([0.0005, 0.020]), 0.0))  # one of two is not enough
    assert Y._wrist_move_pays((g([0.0005, 0.030]), -0.003), (g([0.0005, 0.030]), -0.0005))  # out of the object


def test_retarget_to_another_hand(synthetic_data):
    root, _ = synthetic_data
    g0, m0 = Y.ycb_affordance_grasp(None, root, 0)
    g, m = Y.ycb_affordance_grasp("adult-female-5", root, 0)
    assert g.hand.name == "adult-female-5" and g.placement["import"]["retargeted"]
    assert not g0.placement["import"]["retargeted"]
    # the same taxonomy roles, re-closed onto the surface of the same scan
    assert g.roles == g0.roles and m["all_grasping"] and m["max_penetration_mm"] <= 1.0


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
    results = Y.import_all(root, limit=3)
    assert [r.status for r in results] == ["ok", "ok", "skipped"]
    s = Y.summarize(results)
    assert s["ok"] == 2 and s["skipped"] == 1 and s["failed"] == 0
    assert s["max_penetration_mm"]["max"] <= 1.0
    # per check: every invalid record counted once by its worst check, every failed check once
    ok = [r.metrics for r in results if r.status == "ok"]
    assert s["valid"] + sum(s["failed_first"].values()) == s["ok"]
    assert sum(s["failed_any"].values()) == sum(len(m["failed_checks"]) for m in ok)
    assert s["joint_error_record_median_mm"]["median"] == pytest.approx(
        float(np.median([np.median(m["joint_error_after_mm"]) for m in ok])), abs=1e-3
    )


def test_missing_rest_joints_is_one_sentence(synthetic_data, tmp_path):
    import shutil

    root, _ = synthetic_data
    shutil.copytree(root, tmp_path / "d")
    (tmp_path / "d" / "ycb_affordance" / "mano_rest_joints.json").unlink()
    with pytest.raises(GravError, match="mano_rest_joints.json is absent"):
        Y.load_ycb_affordance_record(tmp_path / "d", 0)
    (tmp_path / "d" / "ycb_affordance" / "mano_rest_joints.json").write_text(
        '{"parents": [0], "joints_m": [[0, 0, 0]]}'
    )
    with pytest.raises(GravError, match="16 finite"):
        Y.load_ycb_affordance_record(tmp_path / "d", 0)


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
    assert printed["hand"] == "mano-adult-male-50"  # the default: our hand at MANO's size
    assert (
        main(
            [
                "grasp",
                "--ycb-affordance",
                "0",
                "--data",
                str(root),
                "--hand",
                "adult-female-5",
                "--out",
                str(tmp_path / "r.json"),
                "--json",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["hand"] == "adult-female-5"  # retargeted
    assert main(["grasp", "--ycb-affordance", "2", "--data", str(root), "--out", str(tmp_path / "x.json")]) == 2
    assert "skipped record 2" in capsys.readouterr().err


def test_dataset_command_and_resume(synthetic_data, tmp_path):
    import csv

    from grav_design.cli import main
    from grav_design.grav import load_grav

    root, _ = synthetic_data
    out = tmp_path / "ds"
    args = [
        "dataset",
        "ycb-affordance",
        "--data",
        str(root),
        "--out",
        str(out),
        "--step",
        "15",
        "--limit",
        "3",
        "--json",
    ]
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
        # the manifest holds the GraV's volume; at 15 degrees a region one node thick along an
        # axis (the second record's fingers in abduction) has no thickness there: 0 cm3
        assert float(r["volume_cm3"]) == pytest.approx(grav.volume_cm3(), abs=1e-3)
    assert float(rows[0]["volume_cm3"]) > 0
    first = (out / rows[0]["grav"]).stat().st_mtime_ns
    from grav_design.batch.ycb_dataset import build_ycb_affordance_dataset

    rep = build_ycb_affordance_dataset(root, out, step_deg=15, limit=3)
    # the batch machinery records the skipped record too (its input hash covers the absent scan,
    # so the record is recomputed once the scan appears): nothing is recomputed
    assert rep["summary"]["reused"] == 3 and rep["summary"]["computed"] == 0
    assert [r["run"] for r in rep["rows"]] == ["reused"] * 3
    assert [r["status"] for r in rep["rows"]] == ["ok", "ok", "skipped"]
    assert rep["rows"][0]["free_fingers"] == rows[0]["free_fingers"] and rep["rows"][0]["volume_cm3"] == float(
        rows[0]["volume_cm3"]
    )
    assert (out / rows[0]["grav"]).stat().st_mtime_ns == first
    # another step is another dataset: recomputed
    assert (
        main(["dataset", "ycb-affordance", "--data", str(root), "--out", str(out), "--step", "20", "--limit", "1"]) == 0
    )


def test_dataset_command_bad_input(tmp_path, capsys):
    from grav_design.cli import main

    assert main(["dataset", "ycb-affordance", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_dataset_command_bad_scheduler_leaves_no_folder(synthetic_data, tmp_path, capsys):
    pytest.importorskip("distributed")
    from grav_design.cli import main

    out = tmp_path / "o"
    assert (
        main(
            ["dataset", "ycb-affordance", "--data", str(synthetic_data), "--out", str(out), "--scheduler", "localhost"]
        )
        == 2
    )
    assert "must look like tcp://host:8786" in capsys.readouterr().err
    assert not out.exists()


# --- issue 24: the larger repairs of the import (palm first, thumb opposite the fingers) ----------
def _palm_over_box(hand, height_m):
    """A wrist pose whose palm faces down (the hand's -Y along -z), its palmar face ``height_m``
    above the top face (z = 30 mm) of a 120 x 120 x 60 mm box, centred over it."""
    ymin = float(hand.palm.vertices[:, 1].min())
    c = hand.palm.vertices.mean(axis=0)
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # columns: X=x, Y=z, Z=-y
    pose[:3, 3] = [-c[0], c[2], 0.03 + height_m - ymin]
    return pose


def test_palm_onto_surface_slides_the_palm_onto_a_box():
    from grav_design.grasp.contact import collider_for
    from grav_design.grasp.ycb_affordance_close import palm_onto_surface
    from grav_design.objects import builtin_object

    hand = get_hand("adult-male-50")
    box = builtin_object("box", x_mm=120, y_mm=120, z_mm=60)
    col = collider_for(box)
    start = _palm_over_box(hand, 0.020)
    assert col.palm_distance(hand.palm.vertices, start) == pytest.approx(0.020, abs=2e-4)
    pose = palm_onto_surface(hand, box, start, target_m=0.001)
    assert pose is not None
    gap = col.palm_distance(hand.palm.vertices, pose)
    assert 0.0 < gap <= 0.001
    # a pure slide along the palm normal (-z here): no rotation, no sideways move
    np.testing.assert_allclose(pose[:3, :3], start[:3, :3])
    np.testing.assert_allclose(pose[:2, 3], start[:2, 3], atol=1e-12)
    assert start[2, 3] - pose[2, 3] == pytest.approx(0.020 - gap, abs=1e-9)
    # already touching, or facing away from the box (palm up): nothing to slide
    assert palm_onto_surface(hand, box, _palm_over_box(hand, 0.0005), target_m=0.001) is None
    up = start.copy()
    up[:3, 1] *= -1.0
    up[:3, 2] *= -1.0
    up[2, 3] += 0.03
    assert palm_onto_surface(hand, box, up, target_m=0.001) is None


def test_opposite_point_is_across_the_object_from_the_finger_pads():
    from types import SimpleNamespace

    from grav_design.grasp.ycb_affordance_close import _opposite_point
    from grav_design.objects import builtin_object

    box = builtin_object("box", x_mm=60, y_mm=40, z_mm=80)
    contacts = [
        {"part": "index distal", "point_mm": [-30.0, 10.0, 5.0], "normal": [1.0, 0.0, 0.0]},
        {"part": "middle distal", "point_mm": [-30.0, -6.0, 1.0], "normal": [1.0, 0.0, 0.0]},
        {"part": "thumb distal", "point_mm": [10.0, 20.0, 0.0], "normal": [0.0, -1.0, 0.0]},  # not a finger
    ]
    v = SimpleNamespace(contacts=contacts)
    p = _opposite_point(box, v, ("thumb", "index", "middle"))
    np.testing.assert_allclose(p, [0.030, 0.002, 0.003], atol=1e-9)
    # only the required fingers count; none of them touching: no point
    assert _opposite_point(box, v, ("thumb", "ring")) is None
