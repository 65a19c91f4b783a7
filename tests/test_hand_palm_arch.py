"""Issue 25: the palm arch (CMC IV / V flexion and rotation coupled to ring / little MCP flexion)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grav_design.hand import anthropometry as A
from grav_design.hand import get_hand, with_side
from grav_design.hand.names import DOFS, FINGER_DOFS, JOINTS

# half of El-Shennawy et al. 2001's CMC IV / V arcs [R46] (hand-reference §3.4), typed in
ARCS_DEG = {"ring": (20.0, 27.0), "little": (27.0, 22.0)}


def _pose(finger, mcp_deg):
    q = np.zeros(len(DOFS))
    q[DOFS.index(f"{finger}_MCP:flexion")] = math.radians(mcp_deg)
    return q


@pytest.mark.parametrize("finger", ["ring", "little"])
def test_arch_is_half_the_published_arcs_at_full_flexion(finger):
    h = get_hand("adult-male-50")
    fl, rot = A.PALM_ARCH_DEG[finger]
    # half of each arc; the ring's flexion is left at 0 (docs/hand.md "Palm arch")
    assert (fl, rot) == ((0.0 if finger == "ring" else ARCS_DEG[finger][0] / 2), ARCS_DEG[finger][1] / 2)
    # the metacarpal (CMC -> MCP) turns by the CMC flexion about the hand's X at 90° MCP flexion
    cmc = h.palm_arch[finger][0]
    j = JOINTS.index(f"{finger}_MCP")
    m0 = h.fk(np.zeros(len(DOFS)))[j] - cmc
    m1 = h.fk(_pose(finger, 90.0))[j] - cmc
    # flexion: the angle in the Y-Z plane (palmar positive); the axial rotation leaves m unchanged
    ang = math.degrees(math.atan2(-m1[1], m1[2]) - math.atan2(-m0[1], m0[2]))
    assert ang == pytest.approx(fl, abs=1e-6)
    assert np.linalg.norm(m1) == pytest.approx(np.linalg.norm(m0))
    # the whole metacarpal rotation is Rx(fl)·Rot(metacarpal axis, rot), rebuilt with scipy
    from scipy.spatial.transform import Rotation

    _, Rc = h.palm_arch_rotation(finger, math.radians(90.0))
    axis = h.base_position[finger] - cmc
    axis = axis / np.linalg.norm(axis)
    ref = Rotation.from_euler("x", fl, degrees=True) * Rotation.from_rotvec(math.radians(rot) * axis)
    assert np.allclose(Rc[0], ref.as_matrix(), atol=1e-12)
    # the CMC lies on the ray wrist -> MCP at the thumb CMC's level (0.073 HL)
    assert cmc[2] == pytest.approx(0.073 * h.hand_length_m)
    assert np.linalg.norm(np.cross(cmc, h.base_position[finger])) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("finger", ["ring", "little"])
def test_arch_cups_the_palm_and_turns_the_pad_towards_the_thumb(finger):
    for side in ("right", "left"):
        h = with_side(get_hand("adult-male-50"), side)
        radial = 1.0 if side == "right" else -1.0
        j = JOINTS.index(f"{finger}_MCP")
        sl = FINGER_DOFS[finger]
        flat = h.fk(_pose(finger, 15.0))  # the relaxed MCP flexion: no arch yet
        assert np.allclose(flat[j], h.joint_zero[j], atol=1e-12)
        cupped = h.fk(_pose(finger, 90.0))
        if finger == "little":
            assert cupped[j][1] < h.joint_zero[j][1] - 0.005  # the MCP head moves palmar (−Y) by > 5 mm
        else:  # the ring only rotates about its metacarpal's axis: the MCP head stays
            assert np.allclose(cupped[j], h.joint_zero[j], atol=1e-12)
        # pad normals with and without the arch at the same finger angles (MCP 60°, straight)
        q = _pose(finger, 60.0)[sl]
        _, n_arch, _, _ = h.finger_pads(finger, q)
        _, n_flat, _, _ = h.finger_pads("middle", q)  # the middle has no arch: the same angles, flat palm
        assert n_flat[0] == pytest.approx(0.0, abs=1e-12)
        assert radial * n_arch[0] > 0.03  # the pad turns radially, towards the thumb


def test_arch_is_monotone_and_off_below_the_relaxed_flexion():
    h = get_hand("adult-male-50")
    angles = []
    for m in (-20, 0, 15, 30, 60, 90, 95):
        _, Rc = h.palm_arch_rotation("little", math.radians(m))
        angles.append(math.degrees(math.acos(min(1.0, (np.trace(Rc[0]) - 1) / 2))))
    assert angles[0] == angles[1] == angles[2] == pytest.approx(0.0, abs=1e-6)
    assert angles[2] < angles[3] < angles[4] < angles[5] == pytest.approx(angles[6])


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("finger", ["ring", "little"])
def test_the_palm_slab_follows_the_arch(side, finger):
    """The slab's MCP vertices of ring / little move with the metacarpal head: their midpoint
    is the finger's MCP joint of the forward kinematics at every flexion, the two stay
    ``thickness`` apart, and the other vertices (and every vertex below the relaxed flexion)
    stay where the flat slab has them."""
    from grav_design.hand.palmarch import arched_palm_vertices

    h = get_hand("adult-male-50")
    if side == "left":
        h = with_side(h, "left")
    row = {"little": 2, "ring": 3}[finger]
    flat = np.asarray(h.palm.vertices)
    mcp = JOINTS.index(f"{finger}_MCP")
    for deg in (0.0, 10.0, 40.0, 90.0):
        q = _pose(finger, deg)
        v = arched_palm_vertices(h, q)
        assert np.allclose(0.5 * (v[row] + v[row + 6]), h.fk(q)[mcp], atol=1e-9)
        assert np.linalg.norm(v[row] - v[row + 6]) == pytest.approx(h.palm.thickness_m, abs=1e-9)
        others = [i for i in range(12) if i not in (row, row + 6)]
        assert np.array_equal(v[others], flat[others])
        if deg <= A.PALM_ARCH_START_DEG:
            assert np.array_equal(v, flat)
    if finger == "little":  # cupped: the head 13 mm palmar at 90 deg (the palmar side is -y)
        assert (v[row] - flat[row])[1] < -0.012


def test_the_skin_covers_the_cupped_palm_and_not_the_flat_corner():
    """At a fist the skin's solids contain the arched little corner and no longer the flat
    slab's dorsal corner, which the little metacarpal head has left (9 mm above it)."""
    from grav_design.hand.palmarch import arched_palm_vertices
    from grav_design.hand.skin import collision_distances

    h = get_hand("adult-male-50")
    q = h.relaxed_pose().copy()
    for f in ("index", "middle", "ring", "little"):
        q[FINGER_DOFS[f].start] = math.radians(90.0)
    arched = arched_palm_vertices(h, q)[[2, 8]]
    flat = np.asarray(h.palm.vertices)[[2, 8]]
    assert collision_distances(h, q, arched).min(axis=1).max() <= 1e-9
    assert collision_distances(h, q, flat[1:]).min() > 0.005


def test_the_simulators_palm_is_cupped_by_the_grasping_ring_and_little_only():
    """The scene's palm at the grasp pose: the grasping little's corner follows its arch, a
    freed little's corner stays flat (it moves, so its own arch un-bends)."""
    from grav_design.grasp.auto import grasp_from_template
    from grav_design.simulate.core import Scene

    h = get_hand("adult-male-50")
    g = grasp_from_template(h, "knife", "index_finger_extension")
    little_mcp = float(np.degrees(g.angles[FINGER_DOFS["little"].start]))
    assert little_mcp > 30.0  # the grip flexes it: the arch is on
    held = Scene(g, [], 0.002, 0.0005).palm_vertices
    freed = Scene(g.with_roles({**g.roles, "little": "free"}), [], 0.002, 0.0005).palm_vertices
    flat = np.asarray(h.palm.vertices)
    assert np.linalg.norm(held[2] - flat[2]) > 0.005
    assert np.array_equal(freed[2], flat[2]) and np.array_equal(freed[8], flat[8])


def test_arch_scale_multiplies_both_arch_angles_and_zero_is_the_rigid_palm():
    """``HandSpec.palm_arch_scale`` (the joint fit's free arch): the metacarpal's flexion at 90°
    MCP flexion is scale × the arch's (measured from the FK, not from ``palm_arch``); 0 gives the
    joints of a rigid palm (the MCP does not move, the finger flexes in its flat-palm plane)."""
    from grav_design.hand import Hand

    h = get_hand("adult-male-50")
    assert h.palm_arch_scale == 1.0 and "palm_arch_scale" not in h.to_json()  # default: bytes unchanged
    j = JOINTS.index("little_MCP")
    cmc = h.palm_arch["little"][0]
    m0 = h.fk(np.zeros(len(DOFS)))[j] - cmc
    for k in (0.0, 0.25, 0.5):
        hk = Hand(h.spec.updated(palm_arch_scale=k))
        m1 = hk.fk(_pose("little", 90.0))[j] - cmc
        ang = math.degrees(math.atan2(-m1[1], m1[2]) - math.atan2(-m0[1], m0[2]))
        assert ang == pytest.approx(k * A.PALM_ARCH_DEG["little"][0], abs=1e-6)
        assert '"palm_arch_scale"' in hk.to_json()
    flat = Hand(h.spec.updated(palm_arch_scale=0.0))
    assert dict(flat.palm_arch) == {}
    # the rigid palm: the ring and little chains are the planar chains of the flat palm
    # (base joints fixed; every segment in the plane of the metacarpal axis and the MCP's x axis)
    q = _pose("ring", 80.0)
    q[DOFS.index("ring_PIP:flexion")] = math.radians(60.0)
    p = flat.fk(q)
    b = [JOINTS.index(n) for n in ("ring_MCP", "ring_PIP", "ring_DIP", "ring_tip")]
    np.testing.assert_allclose(p[b[0]], h.fk(np.zeros(len(DOFS)))[b[0]], atol=1e-12)
    normal = np.cross(p[b[1]] - p[b[0]], p[b[2]] - p[b[0]])
    assert abs(normal[1]) < 1e-9 and abs(normal[2]) < 1e-9  # flexion about the hand's X only
    full_normal = np.cross(*(h.fk(q)[b[k]] - h.fk(q)[b[0]] for k in (1, 2)))
    assert math.degrees(math.atan2(np.linalg.norm(full_normal[1:]), abs(full_normal[0]))) > 5.0  # the arch turns it


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_bad_arch_scale_is_one_sentence(bad):
    from grav_design.errors import GravError

    h = get_hand("adult-male-50")
    with pytest.raises(GravError) as e:
        h.spec.updated(palm_arch_scale=bad)
    assert "palm arch scale" in str(e.value) or "palm_arch_scale" in str(e.value)
    assert "\n" not in str(e.value).strip()
