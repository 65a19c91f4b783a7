"""YCB-Affordance import on the real annotations and scans (read in place; skipped when absent).

Nothing of the data is copied: the tests read ``../shared/data`` through the conftest
fixtures and check aggregate numbers only.
"""

from __future__ import annotations

import numpy as np
import pytest

from grav_design.grasp import ycb_affordance as Y

pytestmark = pytest.mark.shared


def test_records_parse(shared_data_dir):
    recs = Y.read_records(shared_data_dir)
    assert len(recs) == 367
    assert all(1 <= r.taxonomy <= 33 and r.mano_pose.shape == (48,) for r in recs)
    assert Y.get_record(shared_data_dir, recs[5].file).index == 5


def test_object_without_scan_is_skipped(shared_data_dir):
    recs = [r for r in Y.read_records(shared_data_dir) if r.ycb_id == "027_skillet"]
    assert len(recs) == 8
    with pytest.raises(Y.MeshMissing, match="027_skillet"):
        Y.load_ycb_affordance_record(shared_data_dir, recs[0].file)
    res = Y.import_all(shared_data_dir, records=[r.file for r in recs])
    assert [r.status for r in res] == ["skipped"] * 8 and all("027_skillet" in r.reason for r in res)


def _sample(data_dir, n):
    recs = [r for r in Y.read_records(data_dir) if Y.mesh_path(data_dir, r.ycb_id).is_file()]
    idx = np.linspace(0, len(recs) - 1, n).round().astype(int)
    return [recs[i] for i in idx]


def test_sample_of_records_within_targets(shared_data_dir):
    results = []
    for rec in _sample(shared_data_dir, 10):
        g, m = Y.ycb_affordance_grasp(None, shared_data_dir, rec)
        assert g.object.name == rec.ycb_id and g.placement["record"] == rec.index
        assert set(g.roles.values()) <= {"grasping", "free"}
        results.append(Y.ImportResult(rec, "ok", None, g, m))
    s = Y.summarize(results)
    assert s["within_targets"] >= 9, s
    assert s["tip_gap_mm"]["median"] <= 3.0 and s["max_penetration_mm"]["max"] <= 1.0, s


@pytest.mark.slow
def test_all_records_within_targets(shared_data_dir):
    results = Y.import_all(shared_data_dir)
    s = Y.summarize(results)
    assert s["failed"] == 0, [r.reason for r in results if r.status == "failed"][:3]
    assert s["skipped"] == sum(1 for r in results if not Y.mesh_path(shared_data_dir, r.record.ycb_id).is_file())
    assert s["within_targets"] >= 0.95 * s["ok"], s
    assert s["tip_gap_mm"]["median"] <= 3.0 and s["tip_gap_mm"]["p95"] <= 8.0, s
    assert s["max_penetration_mm"]["max"] <= 1.0, s
