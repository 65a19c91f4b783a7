"""Fitting tracked joint positions (MANO, MediaPipe, OpenXR orders) recovers the pose."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grav_design.errors import GravError
from grav_design.grasp import ORDERS, from_hand_joints, to_hand_joints
from grav_design.grasp.fit import fit_positions, grasp_from_positions, model_fk
from grav_design.grasp.orders import MANO_ORDER, OPENXR_ORDER, ORDER_TO_JOINTS
from grav_design.hand import JOINTS, Hand, get_hand, scale, with_side
from grav_design.hand.names import FINGER_DOFS


@pytest.fixture(scope="module")
def hand():
    return get_hand("adult-male-50")


def _random_pose(hand, rng):
    """A random valid pose away from the RoM limits (15-85 % of each range), where every DOF
    is well determined by the points (no MCP at 90° flexion with straight distal joints)."""
    q = hand.rom_min + (hand.rom_max - hand.rom_min) * rng.uniform(0.15, 0.85, 21)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
    pose[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return q, pose


def test_orders_map_every_joint_once():
    for order, names in ORDER_TO_JOINTS.items():
        mapped = [n for n in names if n is not None]
        assert sorted(mapped) == sorted(JOINTS), order
    assert len(ORDERS["openxr"]) == 26 and len(ORDERS["mano"]) == 21
    # spot checks against the published orders
    assert ORDER_TO_JOINTS["mano"][MANO_ORDER.index("pinky1")] == "little_MCP"
    assert ORDER_TO_JOINTS["mano"][16] == "thumb_tip" and ORDER_TO_JOINTS["mano"][13] == "thumb_CMC"
    assert ORDER_TO_JOINTS["openxr"][OPENXR_ORDER.index("INDEX_PROXIMAL")] == "index_MCP"
    assert ORDER_TO_JOINTS["openxr"][OPENXR_ORDER.index("THUMB_METACARPAL")] == "thumb_CMC"
    assert ORDER_TO_JOINTS["openxr"][0] is None and ORDER_TO_JOINTS["openxr"][1] == "wrist"


def test_order_round_trip():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(21, 3))
    for order in ORDERS:
        np.testing.assert_array_equal(to_hand_joints(from_hand_joints(p, order), order), p)


def test_model_fk_equals_hand_fk(hand):
    rng = np.random.default_rng(1)
    for h in (hand, with_side(hand, "left")):
        q = h.rom_min + (h.rom_max - h.rom_min) * rng.uniform(0, 1, 21)
        np.testing.assert_allclose(model_fk(h, q), h.fk(q), atol=1e-12)


@pytest.mark.parametrize("order", ["mano", "mediapipe", "openxr"])
def test_fit_recovers_angles(hand, order):
    rng = np.random.default_rng({"mano": 11, "mediapipe": 12, "openxr": 13}[order])
    for _ in range(5):
        q, pose = _random_pose(hand, rng)
        pts = hand.fk(q) @ pose[:3, :3].T + pose[:3, 3]
        fit = fit_positions(hand, from_hand_joints(pts, order), order)
        assert np.degrees(np.abs(fit["angles"] - q)).max() < 0.5
        assert max(fit["residual_mm"].values()) < 0.01
        np.testing.assert_allclose(fit["wrist_pose"], pose, atol=1e-6)


def test_fit_from_perturbed_start_converges(hand):
    """The least-squares step itself (not just the initialisation) finds the pose."""
    rng = np.random.default_rng(5)
    q, pose = _random_pose(hand, rng)
    pts = hand.fk(q) @ pose[:3, :3].T + pose[:3, 3]
    # data in millimetres exercises the units path as well
    fit = fit_positions(hand, pts * 1000.0, "mediapipe", units="mm")
    assert np.degrees(np.abs(fit["angles"] - q)).max() < 0.5


def test_fit_lengths_recovers_a_scaled_hand(hand):
    rng = np.random.default_rng(7)
    small = scale(hand, 0.88)
    for order in ("mano", "openxr"):
        q, pose = _random_pose(hand, rng)
        pts = small.fk(q) @ pose[:3, :3].T + pose[:3, 3]
        plain = fit_positions(hand, from_hand_joints(pts, order), order)
        fit = fit_positions(hand, from_hand_joints(pts, order), order, fit_lengths=True)
        assert max(plain["residual_mm"].values()) > 2.0  # the wrong size cannot fit
        assert max(fit["residual_mm"].values()) < 0.01
        assert np.degrees(np.abs(fit["angles"] - q)).max() < 0.5
        assert fit["palm_scale"] == pytest.approx(0.88, abs=1e-6)
        for key, L in fit["lengths_m"].items():
            f, s = key.split(":")
            assert L == pytest.approx(small.segment_length[(f, s)], abs=1e-7)
        np.testing.assert_allclose(fit["hand"].fk(fit["angles"]), small.fk(q), atol=1e-6)


def _cupped_pose(hand, rng):
    """A random pose with the ring and little MCPs well inside the palm arch (60-85°)."""
    q, pose = _random_pose(hand, rng)
    for f in ("ring", "little"):
        q[FINGER_DOFS[f].start] = np.radians(rng.uniform(60.0, 85.0))
    return q, pose


def test_fit_arch_finds_a_flat_palm_and_a_cupped_one(hand):
    """``fit_arch``: joints from a rigid palm (arch scale 0, as MANO's) give a flat palm and an
    exact fit where the fixed arch cannot fit them; joints from the arched hand keep the arch."""
    flat = Hand(hand.spec.updated(palm_arch_scale=0.0))
    rng = np.random.default_rng(21)
    for _ in range(3):
        q, pose = _cupped_pose(hand, rng)
        pts = flat.fk(q) @ pose[:3, :3].T + pose[:3, 3]
        fixed = fit_positions(hand, pts, "mediapipe")
        free = fit_positions(hand, pts, "mediapipe", fit_arch=True)
        assert max(fixed["residual_mm"].values()) > 1.0  # the arched hand cannot follow a rigid palm
        assert free["palm_arch_scale"] < 0.01 and free["hand"].palm_arch_scale == free["palm_arch_scale"]
        assert max(free["residual_mm"].values()) < 0.05
        assert np.degrees(np.abs(free["angles"] - q)).max() < 0.5
        # the reported residuals are those of the returned hand's own forward kinematics
        p = free["hand"].fk(free["angles"]) @ free["wrist_pose"][:3, :3].T + free["wrist_pose"][:3, 3]
        res = np.linalg.norm(p - pts, axis=1) * 1000.0
        np.testing.assert_allclose([free["residual_mm"][j] for j in JOINTS], res, atol=1e-3)
        arched = hand.fk(q) @ pose[:3, :3].T + pose[:3, 3]
        keep = fit_positions(flat, arched, "mediapipe", fit_arch=True)  # from a flat hand's start
        assert keep["palm_arch_scale"] > 0.9
        assert max(keep["residual_mm"].values()) < 0.5


def test_noisy_positions_give_residuals(hand):
    rng = np.random.default_rng(9)
    q, pose = _random_pose(hand, rng)
    pts = hand.fk(q) @ pose[:3, :3].T + pose[:3, 3] + rng.normal(0, 0.002, (21, 3))
    fit = fit_positions(hand, pts, "mediapipe")
    res = np.array(list(fit["residual_mm"].values()))
    assert 0.2 < res.mean() < 4.0  # noise of 2 mm per axis
    hand.check_rom(fit["angles"], tol=1e-9)


def test_bad_inputs_give_one_sentence(hand):
    with pytest.raises(GravError, match="order needs 26 points"):
        fit_positions(hand, np.zeros((21, 3)), "openxr")
    with pytest.raises(GravError, match="unknown joint order"):
        fit_positions(hand, np.zeros((21, 3)), "kinect")
    pts = hand.fk(np.zeros(21)) * 1000.0
    with pytest.raises(GravError, match="millimetres"):
        fit_positions(hand, pts, "mediapipe")
    bad = hand.fk(np.zeros(21)).copy()
    bad[3, 0] = np.nan
    with pytest.raises(GravError, match="NaN"):
        fit_positions(hand, bad, "mediapipe")


def test_grasp_from_positions_reports_residuals(hand, tmp_path):
    rng = np.random.default_rng(21)
    q = np.radians(np.r_[0, 40, 20, 0, 20, [10, 0, 20, 13] * 4])
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 0.3, 0.0]  # far from the knife: no contact
    pts = hand.fk(q) @ pose[:3, :3].T + pose[:3, 3]
    g = grasp_from_positions(hand, "knife", from_hand_joints(pts, "openxr"), "openxr", allow_invalid=True)
    assert set(g.fit_residual_mm) == set(JOINTS)
    assert max(g.fit_residual_mm.values()) < 0.01
    assert g.free_fingers == tuple(["thumb", "index", "middle", "ring", "little"])
    d = json.loads(json.dumps(g.summary()))
    assert d["fit_residual_mm"]["wrist"] < 0.01
    del rng
