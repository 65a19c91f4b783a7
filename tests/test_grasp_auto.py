"""Automatic grasps: no penetration, grasping digits within the clearance (exact distances)."""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.grasp import Grasp, grasp_from_template, load_grasp
from grav_design.grasp.contact import collider_for
from grav_design.hand import get_hand
from grav_design.objects import BUILTIN_OBJECTS, get_object

CLEARANCE_M = 0.001


@pytest.fixture(scope="module")
def hand():
    return get_hand("adult-male-50")


def _independent_check(g: Grasp, clearance_m: float = CLEARANCE_M) -> None:
    """Re-measure with dense capsule-axis samples against the object's signed distance."""
    col = collider_for(g.object)
    caps = g.hand.capsules(g.angles)
    R, t = g.wrist_pose[:3, :3], g.wrist_pose[:3, 3]
    for s in range(caps.a.shape[1]):
        a = caps.a[0, s] @ R.T + t
        b = caps.b[0, s] @ R.T + t
        pts = a + np.linspace(0, 1, 200)[:, None] * (b - a)
        sd = col.signed_distance(pts) - caps.radius[s]
        assert sd.min() > -1e-6, f"{caps.finger[s]} {caps.segment[s]} penetrates by {-sd.min() * 1000:.3f} mm"
    for f in g.grasping_fingers:
        sel = caps.finger == f
        best = np.inf
        for s in np.flatnonzero(sel):
            a = caps.a[0, s] @ R.T + t
            b = caps.b[0, s] @ R.T + t
            pts = a + np.linspace(0, 1, 400)[:, None] * (b - a)
            best = min(best, float((col.signed_distance(pts) - caps.radius[s]).min()))
        # sampled distance is an upper bound of the exact one (+ half the sample spacing)
        assert best <= clearance_m + 0.001, f"{f} is {best * 1000:.2f} mm from the surface"
        assert g.contacts[f]["contact_mm"] <= clearance_m * 1000 + 1e-6


def test_knife_power_grip(hand):
    knife = get_object("knife")
    g = grasp_from_template(hand, knife, "medium_wrap", frame="handle")
    assert g.template == "medium_wrap"
    assert g.free_fingers == ("thumb",)
    assert set(g.grasping_fingers) == {"index", "middle", "ring", "little"}
    for f in g.grasping_fingers:
        assert 0.0 < g.contacts[f]["contact_mm"] <= 1.0
        assert g.contacts[f]["penetration_mm"] == 0.0
    assert g.palm_contact["penetration_mm"] == 0.0
    hand.check_rom(g.angles, tol=1e-9)
    _independent_check(g)


def test_knife_default_template_and_round_trip(hand, tmp_path):
    g = grasp_from_template(hand, "knife")
    assert g.placement["frame"] == "handle"
    p = g.save(tmp_path / "grasp.json")
    g2 = load_grasp(p)
    assert g2.template == g.template and g2.roles == g.roles
    np.testing.assert_allclose(g2.angles, g.angles, atol=1e-9)
    np.testing.assert_allclose(g2.wrist_pose, g.wrist_pose, atol=1e-9)
    assert g2.object.content_hash == g.object.content_hash


@pytest.mark.parametrize("name", BUILTIN_OBJECTS)
def test_builtin_objects_wrap_and_pinch(hand, name):
    obj = get_object(name)
    done = 0
    for template in ("medium_wrap", "small_diameter", "large_diameter", "palmar_pinch", "tip_pinch"):
        try:
            g = grasp_from_template(hand, obj, template)
        except GravError:
            continue
        _independent_check(g)
        done += 1
    assert done >= 2
    _independent_check(grasp_from_template(hand, obj))
