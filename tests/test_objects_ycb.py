"""Every real YCB scan (../shared/data/ycb, decimated PLY in metres) loads without error."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from grav_design.objects import load_object
from tests.conftest import ycb_meshes

SCANS = ycb_meshes()


def _manifest(ycb_dir):
    with open(ycb_dir / "MANIFEST.csv", newline="") as fh:
        return {row["ycb_id"]: row for row in csv.DictReader(fh)}


def test_all_scans_present(ycb_dir):
    paths = sorted(ycb_dir.glob("*.ply"))
    assert len(paths) == len(_manifest(ycb_dir)) == 74


@pytest.mark.parametrize("path", SCANS, ids=[p.stem for p in SCANS])
def test_scan_loads(ycb_dir, path):
    row = _manifest(ycb_dir)[path.stem]
    obj = load_object(path)
    assert obj.units_in == "m" and obj.name == path.stem
    # extents as listed in the manifest (metres), within 1 mm
    listed = [float(v) for v in row["bbox_extent_m"].split(";")]
    np.testing.assert_allclose(obj.mesh.extents, listed, atol=1e-3)
    assert obj.watertight == (row["watertight"] == "True")
    assert len(obj.mesh.faces) <= int(row["faces"])
    assert len(obj.content_hash) == 16
    # proposed frames: at least the body frame, inside the bounding box, unit axes
    assert "body" in obj.frames
    lo, hi = obj.mesh.bounds
    for f in obj.frames.values():
        assert np.all(f.origin >= lo - 1e-9) and np.all(f.origin <= hi + 1e-9)
        assert np.isclose(np.linalg.norm(f.axis), 1) and abs(f.axis @ f.approach) < 1e-9
        assert f.description.startswith("automatic:")
        assert f.templates


def test_tools_get_a_handle_frame_along_the_handle(ycb_dir):
    """Long tools get a wrap frame whose width is a plausible handle thickness."""
    for stem in (
        "032_knife",
        "043_phillips_screwdriver",
        "044_flat_screwdriver",
        "048_hammer",
        "033_spatula",
        "040_large_marker",
    ):
        obj = load_object(ycb_dir / f"{stem}.ply")
        assert "handle" in obj.frames, stem
        h = obj.frames["handle"]
        assert 0.010 <= h.width_m <= 0.040, (stem, h.width_m)
        # the handle axis is (close to) the object's longest direction
        _, _, vt = np.linalg.svd(obj.mesh.vertices - obj.mesh.vertices.mean(0), full_matrices=False)
        assert abs(h.axis @ vt[0]) > 0.95, stem
        assert obj.mesh.contains(h.origin[None])[0], stem


def test_hammer_handle_points_to_the_head(ycb_dir):
    obj = load_object(ycb_dir / "048_hammer.ply")
    h = obj.frames["handle"]
    t = (obj.mesh.vertices - h.origin) @ h.axis
    # the heavy end (head) lies on the +axis side: more volume of bounding-box breadth there
    far = obj.mesh.vertices[t > 0.08]
    near = obj.mesh.vertices[t < -0.08]
    assert np.ptp(far @ np.cross(h.axis, [0, 0, 1]), axis=0) > np.ptp(near @ np.cross(h.axis, [0, 0, 1]), axis=0)
