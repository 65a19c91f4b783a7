"""Automatic grasps on every YCB scan (../shared/data/ycb, read in place).

For each scan: the default grasp places, or (only when no type's size range holds any of the
scan's thicknesses) refuses with a sentence giving them; a power wrap (medium_wrap) and a pinch
(palmar_pinch) are tried, and a pair that is infeasible must raise GravError with a reason. A
scan on which both are refused must be thicker everywhere than both types hold (the can, the
wood blocks: Feix's size ranges, measured here from the scan's own principal axes). Every grasp
that is returned has no penetration and every grasping digit within clearance + 1 mm of the
surface (re-measured without fcl).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.grasp import TEMPLATES, grasp_from_template
from grav_design.hand import get_hand
from grav_design.objects import get_object
from tests.conftest import ycb_meshes
from tests.test_grasp_auto import _independent_check

SCANS = ycb_meshes()


@pytest.fixture(scope="module")
def hand():
    return get_hand("adult-male-50")


def _pca_extents_mm(obj) -> np.ndarray:
    """The scan's extents along the principal axes of its vertices (mm), an independent measure
    of the thicknesses the size ranges are about (the library uses the oriented bounding box)."""
    v = np.asarray(obj.mesh.vertices, float)
    v = v - v.mean(axis=0)
    _, _, axes = np.linalg.svd(v, full_matrices=False)
    p = v @ axes.T
    return np.sort(np.ptp(p, axis=0)) * 1000


@pytest.mark.slow
@pytest.mark.parametrize("path", SCANS, ids=[p.stem for p in SCANS])
def test_ycb_scan(ycb_dir, hand, path):
    obj = get_object(path)
    ext = _pca_extents_mm(obj)
    try:
        g = grasp_from_template(hand, obj, allow_invalid=True)
    except GravError as exc:  # refused only when no type holds any of its thicknesses
        text = str(exc)
        assert text.startswith("no grasp type's size range fits") and text.endswith("."), text
        widest = max(t.size_mm[1] for t in TEMPLATES.values())
        assert ext.min() > widest + 5, (ext, text)
        said = [float(x) for x in re.findall(r"\d+", text.split(": ", 1)[1].split(" mm thick along")[0])]
        assert len(said) == 3 and min(said) > widest, text  # the sentence gives its thicknesses
    else:
        _independent_check(g)
    infeasible = []
    for template in ("medium_wrap", "palmar_pinch"):
        try:
            g = grasp_from_template(hand, obj, template, allow_invalid=True)
        except GravError as exc:
            assert str(exc).endswith(".") and len(str(exc)) > 20
            infeasible.append(template)
            continue
        _independent_check(g)
    if len(infeasible) == 2:  # right only when the scan is too thick for both types' hands
        for template in infeasible:
            assert ext.min() > TEMPLATES[template].size_mm[1], (path.stem, template, ext)
