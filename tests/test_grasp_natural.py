"""The default search's preference for the grasps people make (grav_design.grasp.natural): the
geometric rule on meshes made here (no object names), and the default grasp it leads to."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from grav_design.grasp import natural
from grav_design.grasp.search import NAMED_EXTRA_CLOSINGS, grip_centre, search
from grav_design.hand import get_hand
from grav_design.objects import load_object


def _load(tmp_path, name, mesh):
    p = tmp_path / f"{name}.stl"
    mesh.export(p)
    return load_object(p, units="mm")


def _fork_like(tmp_path):
    """A 120 x 10 x 3 mm handle with a 60 x 26 x 3 mm head at its +x end (190 mm long)."""
    handle = trimesh.creation.box((130.0, 10.0, 3.0))
    handle.apply_translation((-30.0, 0.0, 0.0))
    head = trimesh.creation.box((60.0, 26.0, 3.0))
    head.apply_translation((65.0, 0.0, 0.0))
    return _load(tmp_path, "fork_like", trimesh.boolean.union([handle, head]))


def test_rule_on_plain_shapes(tmp_path):
    # a 60 mm x 190 mm cylinder: a bottle-size body, the medium wrap first (60 mm <= 70 mm)
    bottle = _load(tmp_path, "bottle", trimesh.creation.cylinder(radius=30.0, height=190.0, sections=64))
    p = natural.preference(bottle)
    assert p is not None and p.rule == "bottle-size body" and p.types == natural.BOTTLE_TYPES_NARROW
    # 96 x 58 mm cross-section: the large diameter first
    wide = _load(tmp_path, "wide", trimesh.creation.box((96.0, 58.0, 190.0)))
    p = natural.preference(wide)
    assert p is not None and p.types[0] == "large_diameter"
    # a ball and a short squat box: no preference (the search's own ranking)
    assert natural.preference(_load(tmp_path, "ball", trimesh.creation.icosphere(subdivisions=3, radius=35.0))) is None
    assert natural.preference(_load(tmp_path, "squat", trimesh.creation.box((100.0, 90.0, 80.0)))) is None
    # a uniform thin rod: slender, no head told apart
    rod = _load(tmp_path, "rod", trimesh.creation.box((200.0, 12.0, 8.0)))
    p = natural.preference(rod)
    assert p is not None and p.rule == "slender tool" and p.head == 0
    assert p.on_handle(np.array([0.09, 0.0, 0.0])) and p.on_handle(np.array([-0.09, 0.0, 0.0]))


def test_head_of_a_fork_like_tool(tmp_path):
    obj = _fork_like(tmp_path)
    p = natural.preference(obj)
    assert p is not None and p.rule == "slender tool"
    # the wide end is the head: +x in the mesh's frame
    head_dir = p.axis * p.head
    assert head_dir[0] > 0.9
    assert p.on_handle(np.array([-0.06, 0.0, 0.0])) and not p.on_handle(np.array([0.07, 0.0, 0.0]))
    # a preferred type on the handle outranks every preferred one on the head; others rank 0
    first, last = natural.SLENDER_TYPES[0], natural.SLENDER_TYPES[-1]
    on = p.rank(last, np.array([-0.06, 0.0, 0.0]))
    off = p.rank(first, np.array([0.07, 0.0, 0.0]))
    assert on[0] > off[0] > 0 and on[1] and not off[1]
    assert p.rank("large_diameter", np.zeros(3)) == (0, True)


@pytest.mark.slow
def test_default_grasp_of_a_fork_like_tool_is_a_precision_grip_on_the_handle(tmp_path):
    hand = get_hand("adult-male-50")
    obj = _fork_like(tmp_path)
    res = search(hand, obj, None)
    best = res.best
    assert best is not None and best.grasp is not None
    assert best.template in natural.SLENDER_TYPES
    p = natural.preference(obj)
    assert p is not None and p.on_handle(grip_centre(best.grasp))
    assert res.preference == p.to_dict()


def test_named_search_is_bounded_by_counts(tmp_path, monkeypatch):
    """A named search closes at most NAMED_EXTRA_CLOSINGS candidates after its first valid one
    (fewer when a second valid one comes first), whatever the clock says."""
    import grav_design.grasp.search as gs

    seen: list[bool] = []
    real = gs._evaluate

    def recording(*a, **k):
        c = real(*a, **k)
        if c.grasp is not None:
            seen.append(c.ok)
        return c

    monkeypatch.setattr(gs, "_evaluate", recording)
    hand = get_hand("adult-male-50")
    obj = _load(tmp_path, "cyl", trimesh.creation.cylinder(radius=15.0, height=120.0, sections=48))
    res = search(hand, obj, ["medium_wrap"])
    assert res.best is not None and True in seen
    first = seen.index(True)
    after = seen[first + 1 :]
    assert len(after) <= NAMED_EXTRA_CLOSINGS
    assert all(not ok for ok in after[:-1])  # it stops at a second valid one
    # the same counts, the same candidates: nothing depends on time
    again = search(hand, obj, ["medium_wrap"])
    assert [c.label for c in again.candidates] == [c.label for c in res.candidates]
