"""Summaries of an import run (part of :mod:`grav_design.grasp.ycb_affordance`, whose names
these are): the Targets' distributions over the imported records (docs/ycb-affordance.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from grav_design.grasp.ycb_affordance_data import AffordanceRecord


@dataclass
class ImportResult:
    """Outcome of one record in :func:`import_all`: status "ok", "skipped" or "failed"."""

    record: AffordanceRecord
    status: str
    reason: str | None = None
    grasp: Any = None
    metrics: dict | None = None


def _dist(v, ps=(5, 50, 95, 100)) -> dict[str, float | None]:
    names = {5: "p5", 50: "median", 90: "p90", 95: "p95", 100: "max"}
    v = np.asarray(v, dtype=float)
    return {names.get(p, f"p{p}"): (round(float(np.percentile(v, p)), 3) if len(v) else None) for p in ps}


def summarize(results: list[ImportResult]) -> dict[str, Any]:
    """The Targets' distributions over the imported records (aggregates only, mm).

    ``joint_error_*_mm``: our 16 matched joints vs the posed MANO joints, pooled over records,
    before and after the closing; ``all_required_grasping`` / ``all_required_within_3mm``: share
    of records where every required digit is within :data:`TOUCH_M` / 3 mm of the object;
    ``max_penetration_mm`` per record; ``palm_gap_mm`` vs ``annotation_palm_gap_mm`` over the
    palm-opposition records; ``valid`` / ``valid_share``: records that pass the validity check,
    ``failed_first`` / ``failed_any``: per check, the records where it is the worst failed one /
    fails at all; ``joint_error_record_median_mm``: the distribution of each record's median
    joint error; ``annotation_*``: the same digits on the posed MANO joints
    (joint centre minus 8 mm); ``wrist``: records whose wrist moved and by how much.
    """
    ok = [r for r in results if r.status == "ok"]
    m: list[dict] = []
    for r in ok:
        assert r.metrics is not None  # import_all stores the metrics of every "ok" record
        m.append(r.metrics)
    n = max(len(m), 1)
    before = [e for x in m for e in x["joint_error_before_mm"]]
    after = [e for x in m for e in x["joint_error_after_mm"]]
    palm = [x for x in m if x["palm_opposition"]]
    moved = [x for x in m if x["wrist_moved"]]
    reasons: dict[str, int] = {}
    for x in m:
        for text in x["unconfirmed"].values():
            key = text.rsplit("): ", 1)[-1].split(" (")[0]  # the reason, without the numbers
            reasons[key] = reasons.get(key, 0) + 1
    ann_worst = [max(x["annotation_required_gap_mm"].values()) for x in m if x["annotation_required_gap_mm"]]
    missed: dict[str, int] = {}
    for x in m:
        for f in x["unconfirmed"]:
            missed[f] = missed.get(f, 0) + 1
    first: dict[str, int] = {}
    anyf: dict[str, int] = {}
    for x in m:
        fc = x.get("failed_checks") or []
        if fc:
            first[fc[0]] = first.get(fc[0], 0) + 1
        for c in fc:
            anyf[c] = anyf.get(c, 0) + 1
    per_record = [float(np.median(x["joint_error_after_mm"])) for x in m if x["joint_error_after_mm"]]
    return {
        "records": len(results),
        "ok": len(ok),
        "skipped": sum(r.status == "skipped" for r in results),
        "failed": sum(r.status == "failed" for r in results),
        "valid": sum(bool(x.get("valid")) for x in m),
        "valid_share": round(sum(bool(x.get("valid")) for x in m) / n, 4),
        "failed_first": dict(sorted(first.items(), key=lambda kv: -kv[1])),
        "failed_any": dict(sorted(anyf.items(), key=lambda kv: -kv[1])),
        "joint_error_record_median_mm": _dist(per_record, (50, 95)),
        "joint_error_before_mm": _dist(before, (50, 95, 100)),
        "joint_error_after_mm": _dist(after, (50, 95, 100)),
        "all_required_grasping": round(sum(x["all_grasping"] for x in m) / n, 4),
        "all_required_within_3mm": round(sum(x["all_within_3mm"] for x in m) / n, 4),
        "required_gap_mm": _dist([g for x in m for g in x["required_gap_mm"].values()], (50, 95, 100)),
        "unconfirmed_digits": missed,
        "unconfirmed_reasons": reasons,
        "max_penetration_mm": _dist([x["max_penetration_mm"] for x in m], (50, 95, 100)),
        "palm_records": len(palm),
        "palm_gap_mm": _dist([x["palm_gap_mm"] for x in palm], (50, 95)),
        "annotation_palm_gap_mm": _dist([x["annotation_palm_gap_mm"] for x in palm], (50, 95)),
        "annotation_all_required_within_5mm": round(sum(w <= 5.0 for w in ann_worst) / max(len(ann_worst), 1), 4),
        "annotation_worst_required_gap_mm": _dist(ann_worst, (50, 90)),
        "wrist_moved_records": len(moved),
        "wrist_moved_mm": _dist([x["wrist_moved_mm"] for x in moved], (50, 95, 100)),
        "wrist_rotated_deg": _dist([x["wrist_rotated_deg"] for x in moved], (50, 95, 100)),
        "max_angle_change_deg": _dist([x["max_angle_change_deg"] for x in m], (50, 95, 100)),
        "seconds_per_record": _dist([x["seconds"] for x in m], (50, 95)),
    }
