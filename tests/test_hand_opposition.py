"""Issue 25: pads as contact surfaces, pad-to-pad opposition and the Kapandji score.

Every check re-computes from the reported joint angles and the hand's capsule radii with an
independent closest-point routine (dense sampling), not from the workspace's own numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from grav_design.grasp.orders import MEDIAPIPE_ORDER
from grav_design.hand import get_hand
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS

GAP_MM, OVERLAP_MM, FACING_DEG = 1.0, 0.5, 45.0  # the criteria, typed in


def _closest(a0, a1, b0, b1, n=801):
    """Closest points of two segments by dense sampling plus a local polish (independent)."""
    u = np.linspace(0.0, 1.0, n)
    pa = a0[None] + u[:, None] * (a1 - a0)[None]
    pb = b0[None] + u[:, None] * (b1 - b0)[None]
    d = np.linalg.norm(pa[:, None] - pb[None], axis=2)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    ui, uj = u[i], u[j]
    for _ in range(60):  # alternate projections from the sampled optimum
        p = a0 + ui * (a1 - a0)
        da, db = a1 - a0, b1 - b0
        uj = float(np.clip(np.dot(p - b0, db) / max(np.dot(db, db), 1e-30), 0, 1))
        q = b0 + uj * db
        ui = float(np.clip(np.dot(q - a0, da) / max(np.dot(da, da), 1e-30), 0, 1))
    return a0 + ui * (a1 - a0), b0 + uj * (b1 - b0)


def _check_row(hand, row):
    f = row["finger"]
    q = np.array([math.radians(row["angles_deg"][d]) for d in DOFS])
    # the reported joints are this hand's FK of the reported angles (hand frame, mm)
    pos = hand.fk(q) * 1000.0
    for name, p in zip(MEDIAPIPE_ORDER, pos):
        assert np.allclose(row["joints_mm"][name], p, atol=2e-3), name
    assert np.all(q >= hand.rom_min - 1e-6) and np.all(q <= hand.rom_max + 1e-6)
    ct = hand.finger_capsules("thumb", q[FINGER_DOFS["thumb"]])
    cf = hand.finger_capsules(f, q[FINGER_DOFS[f]])
    worst = math.inf
    for i in range(len(ct.radius)):
        for j in range(len(cf.radius)):
            p, r = _closest(ct.a[0, i], ct.b[0, i], cf.a[0, j], cf.b[0, j])
            worst = min(worst, (np.linalg.norm(p - r) - ct.radius[i] - cf.radius[j]) * 1000.0)
    p, r = _closest(ct.a[0, -1], ct.b[0, -1], cf.a[0, -1], cf.b[0, -1])
    gap = (np.linalg.norm(r - p) - ct.radius[-1] - cf.radius[-1]) * 1000.0
    u = (r - p) / np.linalg.norm(r - p)
    _, rot = hand.fk_frames(q)
    n_t = -rot[4][:, 1]  # THUMB_TIP frame = IP frame; the pad faces its −y
    n_f = -rot[4 * FINGERS.index(f) + 4][:, 1]
    facing = max(math.degrees(math.acos(np.clip(n_t @ u, -1, 1))), math.degrees(math.acos(np.clip(-n_f @ u, -1, 1))))
    return gap, max(0.0, -worst), facing


@pytest.fixture(scope="module", params=["adult-female-50", "adult-male-50"])
def workspace(request):
    from grav_design.simulate.workspace import hand_workspace

    h = get_hand(request.param)
    return h, hand_workspace(h, step_deg=5.0)


def test_every_finger_is_reached_pad_to_pad(workspace):
    hand, w = workspace
    rows = {o["finger"]: o for o in w["opposition"]}
    assert list(rows) == ["index", "middle", "ring", "little"]
    for f, row in rows.items():
        assert row["reached"], row
        gap, overlap, facing = _check_row(hand, row)
        assert gap <= GAP_MM + 1e-3, (f, gap)
        assert overlap <= OVERLAP_MM + 1e-3, (f, overlap)
        assert facing <= FACING_DEG + 1e-3, (f, facing)
        # the reported numbers agree with the independent ones
        assert row["gap_mm"] == pytest.approx(max(gap, 0.0), abs=0.01)
        assert row["overlap_mm"] == pytest.approx(overlap, abs=0.01)
        assert row["facing_deg"] == pytest.approx(facing, abs=0.05)


def test_kapandji_score_and_positions(workspace):
    hand, w = workspace
    ks, pos = w["kapandji_score"], w["kapandji"]
    assert [p["position"] for p in pos] == list(range(1, 11))
    assert ks == max([p["position"] for p in pos if p["reached"]], default=0)
    # positions 3-6 are the pad-to-pad oppositions with index..little
    for p, f in zip(pos[2:6], FINGERS[1:]):
        assert p["reached"] == next(o["reached"] for o in w["opposition"] if o["finger"] == f)
    assert ks >= 6


def test_rigid_pads_that_only_overlap_are_not_reached():
    """A pair whose tips interpenetrate deeper than 0.5 mm is not a contact (the old measure
    called that a 0 mm gap)."""
    from grav_design.simulate.pads import pad_contacts, reached_mask

    h = get_hand("adult-male-50")
    qt = np.radians([[20.0, 40.0, 0.0, 0.0, 0.0]])
    # the index bent until its pad meets the thumb: scan MCP flexion, keep the deepest overlap
    qs = np.array([[math.radians(m), 0.0, math.radians(30.0), math.radians(20.0)] for m in range(0, 91, 1)])
    m = pad_contacts(h, "index", np.repeat(qt, len(qs), axis=0), qs)
    k = int(np.argmin(m["gap_mm"]))
    if m["gap_mm"][k] < -OVERLAP_MM:
        assert not reached_mask({key: v[k : k + 1] for key, v in m.items()})[0]
    ok = reached_mask(m)
    assert np.all(m["gap_mm"][ok] <= GAP_MM) and np.all(m["overlap_mm"][ok] <= OVERLAP_MM)


def test_pad_point_and_normal_are_the_tip_spheres_palmar_pole():
    h = get_hand("adult-male-50")
    rng = np.random.default_rng(1)
    for f in FINGERS:
        sl = FINGER_DOFS[f]
        q = rng.uniform(h.rom_min[sl], h.rom_max[sl], size=(20, sl.stop - sl.start))
        point, normal, centre, r = h.finger_pads(f, q)
        el = h.finger_elements(f, q, ("pad", "centre"))
        assert np.allclose(point, el["pad"]) and np.allclose(centre, el["centre"])
        assert np.allclose(np.linalg.norm(normal, axis=1), 1.0)
        assert np.allclose(np.linalg.norm(point - centre, axis=1), r)
        _, rot = h.fk_finger(f, q)
        assert np.allclose(normal, -rot[:, -1, :, 1])


def test_circumduction_reports_both_frames(workspace):
    _, w = workspace
    c = w["fingers"][0]["circumduction_mm"]
    assert c["frame"] == "cmc_axes"
    assert set(c["hand_axes"]) == {"abduction_adduction", "flexion_extension"}


@pytest.mark.parametrize("finger", ["index", "middle", "ring", "little"])
def test_pinch_targets_and_a_pinch_widget_for_every_finger(finger):
    """Free hand, thumb and one finger free: thumb:F pinch targets exist and the layout puts a
    thumb+F widget on one of them."""
    from scipy.spatial import cKDTree

    from grav_design.layout.optimize import optimize_layout
    from grav_design.simulate import simulate
    from grav_design.simulate.workspace import free_hand_grasp

    h = get_hand("adult-male-50")
    pair = f"thumb:{finger}"
    g = simulate(free_hand_grasp(h), fingers=["thumb", finger], step_deg=5.0, elements=("pad",), opposition=[pair])
    mask = g.opposition_mask(pair)
    assert mask.sum() > 0
    lay = optimize_layout(
        g, [{"name": "pinch", "fingers": [f"{finger}+thumb"], "size_mm": 4}], rest_clearance_mm=0, time_limit_s=20
    ).to_dict()
    w = lay["widgets"][0]
    assert w["finger"] == f"thumb+{finger}"
    assert cKDTree(g.points[mask] * 1000).query(w["position_mm"])[0] < 1e-3


@pytest.mark.parametrize("finger", ["ring", "little"])
def test_knife_grip_with_the_finger_freed_has_pinch_targets(finger):
    """The knife's index-extension grip with the ring or little freed: thumb:F targets exist
    (thumb:index and thumb:middle cannot meet there: the index lies on the blade's spine, the
    middle round the handle)."""
    from grav_design.grasp.auto import grasp_from_template
    from grav_design.simulate import simulate

    g0 = grasp_from_template(get_hand("adult-male-50"), "knife", "index_finger_extension")
    g = g0.with_roles({**g0.roles, finger: "free"})
    gv = simulate(g, fingers=["thumb", finger], step_deg=5.0, elements=("pad",), opposition=[f"thumb:{finger}"])
    assert gv.opposition_mask(f"thumb:{finger}").sum() > 0


def _kapandji_skin(hand, k):
    """Kapandji position k (1, 2, 7, 8) re-derived from the relaxed pose's frames (independent):
    dense samples of the index middle / distal phalanx's radial side line, or of the little
    DIP / PIP crease arc (60 degrees either side of palmar)."""
    q = hand.relaxed_pose()
    pos, rot = hand.fk_frames(q)
    J = {n: i for i, n in enumerate(MEDIAPIPE_ORDER)}
    u = np.linspace(0, 1, 201)[:, None]
    if k in (1, 2):
        a, b, seg = (
            ("INDEX_FINGER_PIP", "INDEX_FINGER_DIP", "middle"),
            ("INDEX_FINGER_DIP", "INDEX_FINGER_TIP", "distal"),
        )[k - 1]
        r = hand.segment_radius[("index", seg)]
        return pos[J[a]] + u * (pos[J[b]] - pos[J[a]]) + r * rot[J[a]][:, 0]
    jn, seg = {7: ("PINKY_DIP", "distal"), 8: ("PINKY_PIP", "middle")}[k]
    t = np.radians(np.linspace(-60, 60, 201))[:, None]
    x, y = rot[J[jn]][:, 0], rot[J[jn]][:, 1]
    return pos[J[jn]] + hand.segment_radius[("little", seg)] * (-np.cos(t) * y + np.sin(t) * x)


def test_kapandji_reaches_8_and_the_touches_are_real(workspace):
    """The issue's target (Kapandji >= 8 for the adult presets), and every reported touch of
    positions 1-2 / 7-8 re-measured from the reported thumb angles: the thumb tip sphere (IP
    joint + (L - r) along the distal phalanx, from fk_frames) comes within 1 mm of the skin
    position with its tip/pad side, and the configuration is valid in the simulator."""
    from grav_design.simulate.pads import _Validity
    from grav_design.simulate.workspace import free_hand_grasp

    hand, w = workspace
    assert w["kapandji_score"] >= 8
    valid = _Validity(free_hand_grasp(hand), "thumb")
    L, r = hand.segment_length[("thumb", "distal")], hand.segment_radius[("thumb", "distal")]
    for p in w["kapandji"]:
        if p["position"] not in (1, 2, 7, 8):
            continue
        qt = np.array([math.radians(p["thumb_angles_deg"][d]) for d in DOFS[FINGER_DOFS["thumb"]]])
        q = hand.relaxed_pose().copy()
        q[FINGER_DOFS["thumb"]] = qt
        pos, rot = hand.fk_frames(q)
        centre = pos[3] + (L - r) * rot[3][:, 2]  # THUMB_IP frame, z along the distal phalanx
        skin = _kapandji_skin(hand, p["position"])
        d = skin - centre
        front = d @ (-rot[3][:, 1]) >= 0
        dist = (np.linalg.norm(d[front], axis=1).min() - r) * 1000.0
        assert dist == pytest.approx(p["distance_mm"], abs=0.05), p
        assert p["reached"] == (dist <= 1.0 + 1e-3)
        if p["reached"]:
            assert valid(qt[None])[0]


def test_the_thumb_proximal_phalanx_is_not_tested_against_the_static_thenar():
    """The thenar covers the first metacarpal and moves with it: the thumb's metacarpal and
    proximal phalanx are exempt from the static thenar capsule, its distal phalanx is not."""
    from grav_design.simulate.core import FingerProblem, Scene
    from grav_design.simulate.workspace import free_hand_grasp

    h = get_hand("adult-female-50")
    prob = FingerProblem(Scene(free_hand_grasp(h), [], 0.002, 0.0005), "thumb", math.radians(5.0))
    assert prob.cap_names[-1] == "palm thenar"
    assert list(prob._cap_skip[:, -1]) == [True, True, False]
    assert not prob._cap_skip[:, :-1].any()


def _pinch_check(hand, q, f):
    """Gap, deepest overlap and worst pad facing of thumb and ``f`` at the 21 angles ``q``,
    from the hand's capsules, re-computed with the dense closest-point routine above."""
    ct = hand.finger_capsules("thumb", q[FINGER_DOFS["thumb"]])
    cf = hand.finger_capsules(f, q[FINGER_DOFS[f]])
    tips = None
    deepest = 0.0
    for i in range(len(ct.radius)):
        for j in range(len(cf.radius)):
            p, r = _closest(ct.a[0, i], ct.b[0, i], cf.a[0, j], cf.b[0, j])
            d = (np.linalg.norm(p - r) - ct.radius[i] - cf.radius[j]) * 1000.0
            if i == len(ct.radius) - 1 and j == len(cf.radius) - 1:
                tips = (p, r, d)
            else:
                deepest = min(deepest, d)
    p, r, gap = tips
    u = (r - p) / np.linalg.norm(r - p)
    _, rot = hand.fk_frames(q)
    n_t, n_f = -rot[4][:, 1], -rot[4 * FINGERS.index(f) + 4][:, 1]
    facing = max(math.degrees(math.acos(np.clip(n_t @ u, -1, 1))), math.degrees(math.acos(np.clip(-n_f @ u, -1, 1))))
    return gap, -deepest, facing


@pytest.mark.parametrize("finger", ["index", "middle"])
def test_knife_hook_with_the_finger_freed_has_pinch_targets(finger):
    """Item 5 of issue 25 for index and middle: the knife's hook grip with that finger freed
    (the template's roles option, as ``grasp --template hook --free F``) gives thumb:F pinch
    targets, each re-checked from its joints and the capsule radii: tip surfaces within 1 mm,
    tips overlapping at most 0.5 mm, every other pair at most the 0.5 mm contact tolerance,
    both pads within 45 deg of the contact direction. (On the index-extension grip they cannot
    meet: the index lies on the spine and cannot flex its MCP past 7 deg; docs/hand.md.)"""
    from grav_design.grasp.auto import grasp_from_template
    from grav_design.simulate import simulate

    h = get_hand("adult-male-50")
    g = grasp_from_template(h, "knife", "hook", roles={finger: "free"})
    assert g.roles["thumb"] == g.roles[finger] == "free"
    pair = f"thumb:{finger}"
    gv = simulate(g, fingers=["thumb", finger], step_deg=5.0, elements=("pad",), opposition=[pair])
    ks = np.flatnonzero(gv.opposition_mask(pair))
    assert len(ks) > 0
    for k in ks[:: max(1, len(ks) // 8)]:
        q = gv.joint_angles[k].astype(float)
        gap, overlap, facing = _pinch_check(h, q, finger)
        assert -OVERLAP_MM - 1e-3 <= gap <= GAP_MM + 1e-3
        assert overlap <= OVERLAP_MM + 1e-3
        assert facing <= FACING_DEG + 0.5


def test_knife_medium_wrap_with_the_middle_released_has_pinch_targets():
    """Thumb:middle on a knife grasp that frees the middle: the medium wrap the grasp search
    finds (thumb free) with the middle released in place gives tens of targets (44 measured,
    docs/hand.md "Pads"), each re-checked from its joints and the capsule radii."""
    from grav_design import grasp_from_template
    from grav_design.simulate import simulate

    h = get_hand("adult-male-50")
    g = grasp_from_template(h, "knife", "medium_wrap")
    assert g.roles["thumb"] == "free" and g.roles["middle"] == "grasping"
    g = g.with_roles({"middle": "free"})
    gv = simulate(g, fingers=["thumb", "middle"], step_deg=5.0, elements=("pad",), opposition=["thumb:middle"])
    ks = np.flatnonzero(gv.opposition_mask("thumb:middle"))
    assert len(ks) >= 20
    for k in ks[:: max(1, len(ks) // 8)]:
        gap, overlap, facing = _pinch_check(h, gv.joint_angles[k].astype(float), "middle")
        assert -OVERLAP_MM - 1e-3 <= gap <= GAP_MM + 1e-3
        assert overlap <= OVERLAP_MM + 1e-3
        assert facing <= FACING_DEG + 0.5


def test_on_the_knife_hook_the_handle_not_the_hand_stops_thumb_middle():
    """The hook's handle lies under the freed, straight middle finger and stops its MCP at
    25-30 deg; the same start pose with the knife removed reaches many thumb:middle pinches
    (docs/hand.md "Pads": 1 target with the knife, 256 without)."""
    from grav_design.grasp.auto import grasp_from_template
    from grav_design.grasp.core import Grasp
    from grav_design.simulate import simulate

    h = get_hand("adult-male-50")
    g = grasp_from_template(h, "knife", "hook", roles={"middle": "free"})
    kw = dict(fingers=["thumb", "middle"], step_deg=5.0, elements=("pad",), opposition=["thumb:middle"])
    on = simulate(g, **kw)
    mcp = on.joint_angles[on.finger_mask("middle"), DOFS.index("middle_MCP:flexion")]
    assert math.degrees(float(mcp.max())) <= 30.0 + 1e-6
    off = simulate(Grasp(h, None, np.eye(4), g.angles, {f: "free" for f in FINGERS}, template="hook"), **kw)
    n_on, n_off = (int(v.opposition_mask("thumb:middle").sum()) for v in (on, off))
    assert n_on < 10 and n_off >= 100, (n_on, n_off)
