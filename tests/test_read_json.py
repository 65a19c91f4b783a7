"""One read-JSON helper for user files (issue 13): grav_design.io.userfile.read_json, used by
the blocker, grasp, layout, widget, joint-position and picture loaders."""

from __future__ import annotations

import pytest

from grav_design.errors import GravError
from grav_design.grasp.core import load_grasp, load_pose
from grav_design.io.userfile import read_json
from grav_design.layout.optimize import load_layout_dict
from grav_design.layout.widgets import load_widgets
from grav_design.simulate.blockers import load_blockers
from grav_design.viz.scene import load_layout

LOADERS = [
    (load_blockers, "blocker file"),
    (load_grasp, "grasp file"),
    (load_pose, "wrist pose file"),
    (load_layout_dict, "layout file"),
    (load_widgets, "widget file"),
    (load_layout, "layout file"),
]


def test_read_json_parses_and_names_the_file(tmp_path):
    p = tmp_path / "a.json"
    p.write_text('{"widgets": [{"name": "a", "size_mm": 12.5}]}')
    assert read_json(p, "widget file") == {"widgets": [{"name": "a", "size_mm": 12.5}]}
    with pytest.raises(GravError, match=r"^widget file not found: .*missing\.json\.$"):
        read_json(tmp_path / "missing.json", "widget file")
    p.write_text('{"a": [1, 2,]}')
    with pytest.raises(GravError, match=r"widget file .*a\.json is not valid JSON \(.* at line 1, column \d+\)\.$"):
        read_json(p, "widget file")


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
@pytest.mark.parametrize("loader, what", LOADERS, ids=[w + ":" + f.__name__ for f, w in LOADERS])
def test_every_loader_refuses_non_finite_numbers_with_one_sentence(tmp_path, loader, what, constant):
    p = tmp_path / "user.json"
    p.write_text(
        '{"kind": "forbid", "shape": "sphere", "centre_mm": [0, 0, 0], "radius_mm": %s, '
        '"widgets": [], "format": "x"}' % constant
    )
    with pytest.raises(GravError) as exc:
        loader(p)
    msg = str(exc.value)
    assert msg == f"{what} {p} holds {constant}; every number must be finite.", msg
