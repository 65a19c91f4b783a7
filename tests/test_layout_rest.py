"""Rest clearance from EVERY finger's rest fingertip (hand model from the GraV metadata), issue 5."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.grav import GraV
from grav_design.hand.names import DOFS, FINGERS, N_DOFS
from grav_design.hand.presets import preset_hand
from grav_design.layout.candidates import all_rest_fingertips
from grav_design.layout.optimize import optimize_layout


def _pose(angle_deg: float = 30.0, t=(0.02, -0.01, 0.05)) -> np.ndarray:
    a = np.radians(angle_deg)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = t
    return T


def _angles_deg() -> dict[str, float]:
    # a gentle curl of every finger: flexion 20 degrees on each flexion DOF
    return {d: (20.0 if d.endswith(":flexion") else 0.0) for d in DOFS}


def _expected_tips(hand, T) -> np.ndarray:
    """Independent of the layout code: FK of the hand, then the 4x4 hand -> object transform by hand."""
    q = np.radians([_angles_deg()[d] for d in DOFS])
    tips = hand.elements(q, ("centre",))["centre"]
    return np.array([T[:3, :3] @ p + T[:3, 3] for p in tips])


def _index_cloud(hand, T, lure: np.ndarray) -> GraV:
    """A GraV of the index finger only: its rest point plus a 2 mm lattice box around ``lure``,
    with cost growing with the distance to ``lure`` (so the cheapest spot is at ``lure``)."""
    tips = _expected_tips(hand, T)
    rest = tips[FINGERS.index("index")]
    g = np.arange(-0.02, 0.0201, 0.002)
    box = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3) + lure
    pts = np.vstack([rest[None], box])
    cost = np.concatenate([[0.0], 1.0 + 100.0 * np.linalg.norm(box - lure, axis=1)])
    meta = {
        "hand": hand.to_dict(),
        "grasp": {
            "template": "test",
            "angles_deg": _angles_deg(),
            "roles": {f: "free" if f == "index" else "grasping" for f in FINGERS},
        },
        "wrist_pose": T.tolist(),
        "elements": ["centre"],
        "blockers": [],
    }
    n = len(pts)
    return GraV(
        points=pts,
        cost=cost,
        finger=np.full(n, FINGERS.index("index"), np.int8),
        element=np.zeros(n, np.int8),
        joint_angles=np.zeros((n, N_DOFS), np.float32),
        metadata=meta,
    )


@pytest.fixture(scope="module")
def hand():
    return preset_hand("adult-male-50")


def test_all_five_rest_fingertips_come_from_the_hand_model(hand):
    T = _pose()
    tips = _expected_tips(hand, T)
    grav = _index_cloud(hand, T, lure=tips[FINGERS.index("middle")])
    rests, note = all_rest_fingertips(grav)
    assert note is None
    assert list(rests) == list(FINGERS)
    for i, f in enumerate(FINGERS):
        assert np.allclose(rests[f], tips[i], atol=1e-9), f
    # the grasping fingers' tips are real, distinct places (a few cm apart), not copies of the index
    assert np.linalg.norm(rests["thumb"] - rests["index"]) > 0.02


def test_missing_or_inconsistent_metadata_falls_back_to_the_present_fingers_with_a_note(hand):
    T = _pose()
    tips = _expected_tips(hand, T)
    grav = _index_cloud(hand, T, lure=tips[FINGERS.index("middle")])
    bare = GraV(
        points=grav.points,
        cost=grav.cost,
        finger=grav.finger,
        element=grav.element,
        joint_angles=grav.joint_angles,
        metadata={k: v for k, v in grav.metadata.items() if k != "hand"},
    )
    rests, note = all_rest_fingertips(bare)
    assert list(rests) == ["index"] and "only the fingers present" in note
    # a cloud moved 5 cm away from where the metadata puts the hand: the model is not used
    moved = GraV(
        points=grav.points + [0.05, 0.0, 0.0],
        cost=grav.cost,
        finger=grav.finger,
        element=grav.element,
        joint_angles=grav.joint_angles,
        metadata=dict(grav.metadata),
    )
    rests, note = all_rest_fingertips(moved)
    assert list(rests) == ["index"] and "does not match" in note


def test_layout_keeps_clear_of_a_grasping_fingers_rest_tip(hand):
    # the index's cheapest reachable spot is exactly the middle finger's rest fingertip (the
    # middle finger grasps, so the GraV has no middle points): the widget must move away
    T = _pose()
    tips = _expected_tips(hand, T)
    middle = tips[FINGERS.index("middle")]
    grav = _index_cloud(hand, T, lure=middle)
    spec = [{"name": "b", "kind": "button", "size_mm": 8, "fingers": ["index"]}]
    lay = optimize_layout(grav, spec, rest_clearance_mm=10, max_candidates=600, time_limit_s=10).to_dict()
    p = np.asarray(lay["widgets"][0]["position_mm"]) / 1000
    need = (10 + 4) / 1000
    for i, f in enumerate(FINGERS):  # independent check against the FK tips
        assert np.linalg.norm(p - tips[i]) >= need - 1e-9, f
    assert lay["widgets"][0]["to_rest_mm"] == pytest.approx(min(np.linalg.norm(p - t) for t in tips) * 1000, abs=1e-2)
    assert set(lay["constraints"]["rest_fingertips_mm"]) == set(FINGERS)
    # without the hand metadata only the index rest is known, and the widget sits on the middle tip
    bare = GraV(
        points=grav.points,
        cost=grav.cost,
        finger=grav.finger,
        element=grav.element,
        joint_angles=grav.joint_angles,
        metadata={k: v for k, v in grav.metadata.items() if k != "hand"},
    )
    lay2 = optimize_layout(bare, spec, rest_clearance_mm=10, max_candidates=600, time_limit_s=10).to_dict()
    p2 = np.asarray(lay2["widgets"][0]["position_mm"]) / 1000
    assert np.linalg.norm(p2 - middle) < need
    assert any("only the fingers present" in n for n in lay2["notes"])
