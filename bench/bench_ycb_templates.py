"""Benchmark: how close does an automatic template grasp come to a human-annotated one?

    python bench/bench_ycb_templates.py DIR [--workers N] [--sample N | --limit N] [--step DEG]

For every YCB-Affordance record with a scan (or an evenly spread sample of them), the record is
imported (docs/ycb-affordance.md) and the template grasp of the same Feix type is made on the
same scan with the same hand (the MANO-sized hand of the import), by
``grasp_from_template(hand, scan, template)``: whatever template of that Feix number the
templates registry holds (``grav_design.grasp.templates.TEMPLATES``). Both grasps' free fingers
are simulated (fast backend, ``--step`` degrees) and compared. Printed, per Feix type and over
all records:

* records, and how many got a template grasp (no template of that type / refused, with the
  most common refusal sentence);
* the free-finger GraV volume ratio template / annotated (median and quartiles);
* the contact digits (phalanges within 5 mm of the scan): share of records with the same set,
  and the mean Jaccard index of the two sets;
* the share of records with the same free fingers, and the palm gap of both (median, mm).

Nothing per record is printed. CPU-heavy: two simulations per record; use ``--sample`` first.
"""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TOUCH_MM = 5.0


def template_for(feix: int):
    """Name of the registry's first template of this Feix number, or None."""
    from grav_design.grasp.templates import TEMPLATES

    return next((name for name, t in TEMPLATES.items() if t.feix_number == feix), None)


def _contacts(grasp) -> frozenset:
    from grav_design.grasp.core import compute_contacts, digit_gaps_m

    touch = digit_gaps_m(compute_contacts(grasp.hand, grasp.object, grasp.wrist_pose, grasp.angles)[0])
    return frozenset(f for f, d in touch.items() if d * 1000.0 <= TOUCH_MM)


def _volume(grasp, step: float) -> float:
    from grav_design.simulate import simulate

    if not grasp.free_fingers:
        return 0.0
    return float(simulate(grasp, fingers=list(grasp.free_fingers), step_deg=step).volume_cm3())


def compare_record(data_dir, rec, step: float) -> dict:
    """One record: the annotated and the template grasp side by side (aggregatable values)."""
    from grav_design.errors import GravError
    from grav_design.grasp import grasp_from_template
    from grav_design.grasp import ycb_affordance as Y

    g, _ = Y.ycb_affordance_grasp(None, data_dir, rec)
    row = {"taxonomy": rec.taxonomy, "template": template_for(rec.taxonomy), "status": "ok", "reason": ""}
    if row["template"] is None:
        row.update(status="no template")
        return row
    try:
        t = grasp_from_template(g.hand, g.object, row["template"])
    except GravError as exc:
        row.update(status="refused", reason=str(exc))
        return row
    ca, ct = _contacts(g), _contacts(t)
    va, vt = _volume(g, step), _volume(t, step)
    row.update(
        volume_annotated_cm3=va,
        volume_template_cm3=vt,
        ratio=(vt / va if va > 0 else None),
        same_contacts=ca == ct,
        jaccard=(len(ca & ct) / len(ca | ct) if ca | ct else 1.0),
        same_free=set(g.free_fingers) == set(t.free_fingers),
        palm_annotated_mm=float(g.palm_contact["distance_mm"]),
        palm_template_mm=float(t.palm_contact["distance_mm"]),
    )
    return row


def _object_job(args):
    data_dir, indices, step = args
    from grav_design.errors import GravError
    from grav_design.grasp import ycb_affordance as Y

    recs = Y.read_records(data_dir)
    out = []
    for i in indices:
        try:
            out.append(compare_record(data_dir, recs[i], step))
        except Y.MeshMissing:
            continue
        except GravError as exc:
            out.append(
                {
                    "taxonomy": recs[i].taxonomy,
                    "template": template_for(recs[i].taxonomy),
                    "status": "import failed",
                    "reason": str(exc),
                }
            )
    return out


def table(rows: list[dict]) -> str:
    import numpy as np

    from grav_design.grasp.taxonomy import TAXONOMY_NAMES

    def line(label, rs):
        ok = [r for r in rs if r["status"] == "ok"]
        ratios = [r["ratio"] for r in ok if r["ratio"] is not None]
        q = np.percentile(ratios, [25, 50, 75]) if ratios else None
        refusals = Counter(r["reason"] for r in rs if r["status"] == "refused")
        tpl = {r["template"] for r in rs if r["template"]}
        status = f"{len(ok)}" if tpl else "no template"
        if refusals:
            status += f" ({sum(refusals.values())} refused)"
        med = lambda k: f"{np.median([r[k] for r in ok]):.1f}" if ok else "-"  # noqa: E731
        return (
            f"| {label} | {', '.join(sorted(tpl)) or '-'} | {len(rs)} | {status} | "
            + (f"{q[1]:.2f} ({q[0]:.2f}-{q[2]:.2f})" if q is not None else "-")
            + " | "
            + (
                f"{100 * np.mean([r['same_contacts'] for r in ok]):.0f} % / {np.mean([r['jaccard'] for r in ok]):.2f}"
                if ok
                else "-"
            )
            + " | "
            + (f"{100 * np.mean([r['same_free'] for r in ok]):.0f} %" if ok else "-")
            + f" | {med('palm_annotated_mm')} / {med('palm_template_mm')} |"
        )

    out = [
        "| Feix type | template | records | template grasps | free-finger volume ratio template/annotated: median (quartiles) "
        "| same contact digits / mean Jaccard | same free fingers | palm gap annotated / template, mm |",
        "|---|---|---|---|---|---|---|---|",
    ]
    by = {}
    for r in rows:
        by.setdefault(r["taxonomy"], []).append(r)
    for k in sorted(by):
        out.append(line(f"{k} {TAXONOMY_NAMES[k]}", by[k]))
    out.append(line("all", rows))
    refusals = Counter(r["reason"] for r in rows if r["status"] in ("refused", "import failed"))
    for text, n in refusals.most_common(5):
        out.append(f"\n{n} x refused: {text}")
    return "\n".join(out)


def main() -> int:
    from bench_ycb_import import by_object, parser, pool_map, select

    ap = parser(__doc__)
    ap.add_argument("--step", type=float, default=10.0, help="simulation lattice step, degrees")
    a = ap.parse_args()
    groups = by_object(select(a.data, a.sample, a.limit))
    t0 = time.perf_counter()
    parts = pool_map(_object_job, [(a.data, v, a.step) for v in groups], a.workers)
    rows = [r for p in parts for r in p]
    print(table(rows))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"\n{len(rows)} records, step {a.step:g} deg, {time.perf_counter() - t0:.0f} s wall on {a.workers} worker(s), load {load:.1f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
