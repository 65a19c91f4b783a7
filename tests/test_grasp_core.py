"""Grasp data type: JSON round trip and validation, angles/pose formats, penetration refusal,
exact distances against an analytic case."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from grav_design.errors import GravError
from grav_design.grasp import (
    TEMPLATES,
    angles_from_dict,
    angles_to_dict,
    get_template,
    grasp_from_angles,
    load_grasp,
    pose_from_dict,
    pose_to_dict,
)
from grav_design.grasp.contact import ObjectCollider
from grav_design.hand import DOFS, FINGERS, get_hand


@pytest.fixture(scope="module")
def hand():
    return get_hand("adult-male-50")


def _pose(t=(0.0, 0.0, 0.0)):
    m = np.eye(4)
    m[:3, 3] = t
    return m


def test_capsule_distance_analytic():
    """A capsule above a box: gap = height - radius; fully inside: depth = radius + depth of axis."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))  # z from -0.05 to 0.05
    col = ObjectCollider(box)
    a = np.array([[-0.02, 0.0, 0.08]])
    b = np.array([[0.02, 0.0, 0.08]])
    d = col.capsule_distances(a, b, [0.01])
    assert d[0] == pytest.approx(0.08 - 0.05 - 0.01, abs=1e-7)
    # axis 3 mm below the top face, radius 10 mm -> penetration 13 mm
    d = col.capsule_distances(a - [0, 0, 0.033], b - [0, 0, 0.033], [0.01])
    assert d[0] == pytest.approx(-0.013, abs=6e-4)
    # wholly inside: fcl sees no surface contact, the inside test catches it
    d = col.capsule_distances(np.array([[-0.01, 0, 0]]), np.array([[0.01, 0, 0]]), [0.005])
    assert d[0] == pytest.approx(-(0.05 + 0.005), abs=6e-4)
    # palm slab above the box
    slab = np.array([[x, y, z] for x in (-0.02, 0.02) for y in (-0.02, 0.02) for z in (0.0, 0.01)])
    assert col.palm_distance(slab, _pose((0, 0, 0.07))) == pytest.approx(0.02, abs=1e-7)
    assert col.palm_distance(slab, _pose((0, 0, 0.045))) < 0


def test_angles_dict_round_trip_and_errors():
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 1.0, 21)
    np.testing.assert_allclose(angles_from_dict(angles_to_dict(q)), q, atol=1e-10)
    assert angles_from_dict({"index_PIP:flexion": 90})[DOFS.index("index_PIP:flexion")] == pytest.approx(math.pi / 2)
    with pytest.raises(GravError, match="unknown degree of freedom 'index_PIP:abduction'"):
        angles_from_dict({"index_PIP:abduction": 5})
    with pytest.raises(GravError, match="must be a number"):
        angles_from_dict({"index_PIP:flexion": "a lot"})


def test_pose_formats():
    rot = {"rotation": [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}
    m = pose_from_dict({"position_mm": [10, 20, 30], **rot})
    np.testing.assert_allclose(m[:3, 3], [0.01, 0.02, 0.03])
    q = pose_from_dict(
        {"position_mm": [10, 20, 30], "quaternion_wxyz": [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]}
    )
    e = pose_from_dict({"position_mm": [10, 20, 30], "euler_xyz_deg": [0, 0, 90]})
    np.testing.assert_allclose(q, m, atol=1e-12)
    np.testing.assert_allclose(e, m, atol=1e-12)
    np.testing.assert_allclose(pose_from_dict(pose_to_dict(m)), m, atol=1e-12)
    with pytest.raises(GravError, match="not a proper rotation"):
        pose_from_dict({"position_mm": [0, 0, 0], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]})
    with pytest.raises(GravError, match="unknown key 'scale'"):
        pose_from_dict({"position_mm": [0, 0, 0], "rotation": np.eye(3).tolist(), "scale": 2})
    with pytest.raises(GravError, match="missing 'position_mm'"):
        pose_from_dict({"rotation": np.eye(3).tolist()})


#: Feix et al. 2016 [R37] as tabulated in hand-reference.md §6.2: number -> (type, opposition,
#: thumb, VF2, VF3), written out here independently of the templates module.
FEIX_TABLE = {
    1: ("power", "palm", "abducted", "2-5", "-"),
    2: ("power", "palm", "abducted", "2-5", "-"),
    3: ("power", "palm", "abducted", "2-5", "-"),
    4: ("power", "palm", "adducted", "2-5", "1"),
    5: ("power", "palm", "adducted", "2-5", "(1)"),
    6: ("precision", "pad", "abducted", "2-5", "-"),
    7: ("precision", "pad", "abducted", "2-4", "-"),
    8: ("precision", "pad", "abducted", "2-3", "-"),
    9: ("precision", "pad", "abducted", "2", "-"),
    10: ("power", "palm", "abducted", "2-5", "-"),
    11: ("power", "palm", "abducted", "2-5", "-"),
    12: ("precision", "pad", "abducted", "2-5", "-"),
    13: ("precision", "pad", "abducted", "2-5", "-"),
    14: ("precision", "pad", "abducted", "2-3", "-"),
    15: ("power", "palm", "adducted", "2-5", "-"),
    16: ("intermediate", "side", "adducted", "2", "-"),
    17: ("power", "palm", "adducted", "3-5", "2"),
    18: ("power", "pad", "abducted", "2-5", "-"),
    19: ("power", "pad", "abducted", "2-5", "-"),
    20: ("precision", "side", "abducted", "3", "(2)"),
    21: ("intermediate", "side", "abducted", "3-4", "-"),
    22: ("precision", "pad", "adducted", "2-5", "-"),
    23: ("intermediate", "side", "abducted", "2", "-"),
    24: ("precision", "pad", "abducted", "2", "-"),
    25: ("intermediate", "side", "adducted", "3", "-"),
    26: ("power", "pad", "abducted", "2-4", "-"),
    27: ("precision", "pad", "abducted", "2-4", "-"),
    28: ("power", "pad", "abducted", "2-3", "-"),
    29: ("intermediate", "side", "adducted", "2", "-"),
    30: ("power", "palm", "adducted", "2-5", "-"),
    31: ("power", "pad", "abducted", "2", "-"),
    32: ("intermediate", "side", "adducted", "2", "-"),
    33: ("precision", "pad", "abducted", "2", "-"),
}
DIGITS = dict(zip("12345", FINGERS))


def _vf_digits(col: str) -> set[str]:
    col = col.strip("()")
    if col == "-":
        return set()
    a, _, b = col.partition("-")
    return {DIGITS[str(d)] for d in range(int(a), int(b or a) + 1)}


def test_templates_table():
    old = {
        "large_diameter": 1,
        "small_diameter": 2,
        "medium_wrap": 3,
        "index_finger_extension": 17,
        "tip_pinch": 24,
        "palmar_pinch": 9,
        "tripod": 14,
        "writing_tripod": 20,
        "lateral": 16,
        "hook": 15,
    }
    for name, num in old.items():  # the ten names of earlier versions keep their meaning
        assert TEMPLATES[name].feix_number == num and get_template(str(num)).name == name
    assert len(TEMPLATES) == 33 and sorted(t.feix_number for t in TEMPLATES.values()) == list(range(1, 34))
    assert get_template("22").name == "parallel_extension" and get_template("31").name == "ring"
    for t in TEMPLATES.values():
        gtype, opp, thumb, vf2, vf3 = FEIX_TABLE[t.feix_number]
        assert (t.grasp_type, t.opposition, t.thumb, t.vf2, t.vf3) == (gtype, opp, thumb, vf2, vf3), t.name
        # roles from the VF columns: VF2 grasps; VF1 = thumb for pad/side (except 23); VF3 supports,
        # with the documented exceptions (17: the extended index is free; 5: optional thumb free)
        want = _vf_digits(vf2) | _vf_digits(vf3)
        if opp != "palm" and t.feix_number != 23:
            want.add("thumb")
        if t.feix_number == 23:
            want = {"index", "middle"}
        if t.feix_number == 17:
            want.discard("index")
        if t.feix_number == 5:
            want.discard("thumb")
        assert set(t.grasping_fingers) == want, t.name
    assert get_template("fixed_hook").name == "hook" and get_template("17").name == "index_finger_extension"
    assert TEMPLATES["index_finger_extension"].roles["index"] == "free"
    assert TEMPLATES["tip_pinch"].grasping_fingers == ("thumb", "index")
    assert TEMPLATES["tripod"].grasping_fingers == ("thumb", "index", "middle")
    for t in TEMPLATES.values():
        assert set(t.roles) == set(FINGERS)
        # distal coupling DIP = 2/3 PIP wherever a template gives both without a hand-set DIP
        for f in FINGERS[1:]:
            for table in (t.open_deg, t.closed_deg, t.rest_deg):
                pip, dip = table.get(f"{f}_PIP:flexion"), table.get(f"{f}_DIP:flexion")
                if pip is not None and dip is not None and t.kind in ("wrap", "hook"):
                    assert dip == pytest.approx(2.0 / 3.0 * pip)
    with pytest.raises(GravError, match="unknown grasp template"):
        get_template("spider_grip")


def test_grasp_from_angles_refuses_penetration(hand):
    knife = __import__("grav_design.objects", fromlist=["get_object"]).get_object("knife")
    # the wrist inside the handle: the palm and the index penetrate
    pose = _pose((-0.1, 0.0, 0.0))
    with pytest.raises(GravError, match=r"penetrates the object 'knife' by \d+\.\d\d mm"):
        grasp_from_angles(hand, knife, np.zeros(21), pose)
    g = grasp_from_angles(hand, knife, np.zeros(21), pose, back_off=True)
    assert g.placement["back_off_mm"] > 0
    assert all(c["penetration_mm"] == 0 for c in g.contacts.values())
    assert g.palm_contact["penetration_mm"] == 0
    # backed off along the hand's dorsal axis (+Y of the hand = +Y of the object here)
    np.testing.assert_allclose(g.wrist_pose[:3, 3] - pose[:3, 3], [0, g.placement["back_off_mm"] / 1000, 0], atol=1e-6)


def test_grasp_from_angles_checks_rom_and_names(hand):
    with pytest.raises(GravError, match="index_PIP flexion is 150.0°"):
        grasp_from_angles(hand, None, {"index_PIP:flexion": 150}, np.eye(4))
    g = grasp_from_angles(hand, None, {"index_PIP:flexion": 30}, np.eye(4))
    assert g.contacts == {} and g.free_fingers == FINGERS
    with pytest.raises(GravError, match="unknown finger 'pinky'"):
        grasp_from_angles(hand, None, np.zeros(21), np.eye(4), roles={"pinky": "free"})


def test_grasp_json_round_trip_and_validation(hand, tmp_path):
    knife = __import__("grav_design.objects", fromlist=["get_object"]).get_object("knife")
    pose = _pose((0.0, 0.1, 0.0))
    g = grasp_from_angles(
        hand, knife, {"index_MCP:flexion": 30, "thumb_CMC:abduction": 40}, pose, roles={f: "free" for f in FINGERS}
    )
    g = g.with_roles({"index": "grasping"})
    assert g.roles["index"] == "grasping" and "index" not in g.free_fingers
    path = g.save(tmp_path / "grasp.json")
    d = json.loads(path.read_text())
    assert d["angles_deg"]["index_MCP:flexion"] == pytest.approx(30)
    assert d["wrist_pose"]["position_mm"] == pytest.approx([0, 100, 0])
    assert d["object"]["source"] == "builtin:knife" and d["object"]["content_hash"] == knife.content_hash
    g2 = load_grasp(path)
    np.testing.assert_allclose(g2.angles, g.angles, atol=1e-12)
    assert g2.roles == g.roles and g2.hand == g.hand
    # validation: unknown keys, DOF names, fingers, changed object
    for change, match in (
        ({"colour": "red"}, "unknown key 'colour'"),
        ({"angles_deg": {"index_MCP:twist": 3}}, "unknown degree of freedom 'index_MCP:twist'"),
        ({"roles": {**d["roles"], "index": "holding"}}, "must be 'grasping' or 'free'"),
        ({"object": {**d["object"], "content_hash": "0" * 16}}, "has changed since the grasp was saved"),
        ({"format": "other/9"}, "has format 'other/9'"),
    ):
        bad = dict(d, **change)
        p = tmp_path / "bad.json"
        p.write_text(json.dumps(bad))
        with pytest.raises(GravError, match=match):
            load_grasp(p)
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(GravError, match="not valid JSON"):
        load_grasp(tmp_path / "broken.json")
    # hand referenced by preset name instead of embedded
    ref = dict(d, hand="adult-male-50")
    (tmp_path / "ref.json").write_text(json.dumps(ref))
    assert load_grasp(tmp_path / "ref.json").hand == hand


def test_contacts_match_independent_sampling(hand):
    knife = __import__("grav_design.objects", fromlist=["get_object"]).get_object("knife")
    pose = _pose((0.0, 0.03, 0.0))
    g = grasp_from_angles(hand, knife, np.zeros(21), pose, roles={f: "free" for f in FINGERS})
    caps = hand.capsules(g.angles)
    col = ObjectCollider(knife.mesh)
    for f in FINGERS:
        best = np.inf
        for s in np.flatnonzero(caps.finger == f):
            a, b = caps.a[0, s] + pose[:3, 3], caps.b[0, s] + pose[:3, 3]
            pts = a + np.linspace(0, 1, 300)[:, None] * (b - a)
            best = min(best, float((col.signed_distance(pts) - caps.radius[s]).min()))
        # the exact (fcl) distance is at most the sampled one, and within half a sample step of it
        assert g.contacts[f]["contact_mm"] <= best * 1000 + 1e-3
        assert g.contacts[f]["contact_mm"] >= best * 1000 - 0.5
