"""Benchmark of the grasp search: valid or refused, seconds, score; and against the annotations.

    python bench/bench_grasp_search.py DATA [--pairs | --matrix | --cold | --shapes] [--scans N|NAME,...]
                                            [--templates NAME,...] [--full] [--grav] [--step DEG]
                                            [--json OUT]

``DATA`` holds ``ycb/`` and ``ycb_affordance/`` (read in place, never copied).

``--pairs`` (default): every (scan, Feix type) pair that YCB-Affordance annotates on a scan of
``DATA/ycb``: the search for that type's template on that scan (``grasp_search(hand, scan,
template)``, default hand, cold in-memory state per scan, disk cache off), and beside it the
annotated records of the same type on the same scan, imported
(``load_ycb_affordance_record(..., allow_invalid=True)``): palm gap (the palm proper, mm, the
check's ``palm`` value; palm types only), opposing digits (share of the type's digits within the
check's 2 mm), and with ``--grav`` the free-finger GraV volume ratio search / annotation
(simulated at ``--step`` degrees, fast backend).

``--matrix``: every template x every scan (``--scans`` limits them; ``--full`` takes all 74
scans) and every built-in object: valid or refused, seconds, score. The full matrix is about
2,800 searches (hours on the 2-core machine); the default is the first 6 scans.

``--cold``: seconds per grasp in a fresh process with a cold disk cache (a named template and
the default type search on the 150x60x40 mm box, the 30x120 mm cylinder, the 70 mm ball and
``--scans``, default the mug and the mustard bottle); ``--shapes``: the default search and named
types on shapes made with trimesh (bench/grasp_cold_shapes.py).

Prints one row per search and a summary (valid share, median/p90 seconds, both wall and CPU).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _pct(v, q):
    if not v:
        return math.nan
    v = sorted(v)
    return v[min(len(v) - 1, int(round(q / 100 * (len(v) - 1))))]


def _touch_share(g) -> float | None:
    v = g.validity
    if v is None:
        return None
    t = [c for n, c in v.checks.items() if n.startswith("touch_")]
    return None if not t else sum(c.ok for c in t) / len(t)


def _palm(g) -> float | None:
    v = g.validity
    if v is None or "palm" not in v.checks:
        return None
    return float(v.checks["palm"].value)


def _volume(g, step: float) -> float:
    from grav_design.simulate import simulate

    if not g.free_fingers:
        return 0.0
    return float(simulate(g, fingers=list(g.free_fingers), step_deg=step).volume_cm3())


def search_one(hand, obj, template) -> dict:
    from grav_design.errors import GravError
    from grav_design.grasp.search import _grasp_search, make_controls

    t, c = time.perf_counter(), time.process_time()
    row: dict = {"object": obj.name, "template": template}
    try:
        g = _grasp_search(hand, obj, template, None, 0.001, None, make_controls(), None, None, False)
        row.update(valid=True, score=g.placement["search"]["score"], grasp=g)
    except GravError as exc:
        row.update(valid=False, score=None, reason=str(exc), grasp=None)
    row["seconds"] = time.perf_counter() - t
    row["cpu_s"] = time.process_time() - c
    return row


def run_pairs(data: Path, scans: list[str] | None, grav: bool, step: float) -> list[dict]:
    from grav_design.grasp.ycb_affordance import load_ycb_affordance_record, read_records, template_name
    from grav_design.hand import get_hand
    from grav_design.objects import load_object

    hand = get_hand("adult-male-50")
    have = {p.stem for p in (data / "ycb").glob("*.ply")}
    recs = [r for r in read_records(data) if r.ycb_id in have]
    pairs = sorted({(r.ycb_id, r.taxonomy) for r in recs})
    if scans:
        pairs = [p for p in pairs if p[0] in scans]
    rows = []
    for i, (scan, feix) in enumerate(pairs):
        tpl = template_name(feix)
        obj = load_object(data / "ycb" / f"{scan}.ply", units="m")
        row = search_one(hand, obj, tpl)
        row["feix"] = feix
        ann = []
        for r in recs:
            if r.ycb_id == scan and r.taxonomy == feix:
                try:
                    ann.append(load_ycb_affordance_record(data, r.index, hand=hand, allow_invalid=True))
                except Exception as exc:  # noqa: BLE001 (a record that does not import is counted, not fatal)
                    print(f"  record {r.index}: {exc}", file=sys.stderr)
        g = row["grasp"]
        row["records"] = len(ann)
        row["ann_valid"] = sum(bool(a.validity is not None and a.validity.ok) for a in ann)
        row["palm_mm"] = None if g is None else _palm(g)
        pa = [p for p in (_palm(a) for a in ann) if p is not None]
        row["ann_palm_mm"] = statistics.median(pa) if pa else None
        row["touch"] = None if g is None else _touch_share(g)
        ta = [t for t in (_touch_share(a) for a in ann) if t is not None]
        row["ann_touch"] = statistics.mean(ta) if ta else None
        if grav and g is not None and ann:
            vs = _volume(g, step)
            va = [_volume(a, step) for a in ann]
            va = [v for v in va if v > 0]
            row["grav_ratio"] = vs / statistics.median(va) if va else None
        rows.append(row)
        _print_row(i + 1, len(pairs), row)
    return rows


def run_matrix(data: Path, scans: list[str] | None, full: bool, templates: list[str] | None) -> list[dict]:
    from grav_design.grasp import TEMPLATES
    from grav_design.hand import get_hand
    from grav_design.objects import BUILTIN_OBJECTS, get_object, load_object

    hand = get_hand("adult-male-50")
    paths = sorted((data / "ycb").glob("*.ply"))
    if scans:
        paths = [p for p in paths if p.stem in scans]
    elif not full:
        paths = paths[:6]
    objs = [load_object(p, units="m") for p in paths] + [get_object(n) for n in BUILTIN_OBJECTS]
    names = templates or list(TEMPLATES)
    rows = []
    n = len(objs) * len(names)
    for obj in objs:
        for tpl in names:
            row = search_one(hand, obj, tpl)
            rows.append(row)
            _print_row(len(rows), n, row)
    return rows


def _fmt(v, spec=".2f"):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def _print_row(i, n, r) -> None:
    extra = ""
    if "records" in r:
        extra = (
            f" | ann {r['ann_valid']}/{r['records']} valid, palm {_fmt(r['palm_mm'], '.1f')} vs "
            f"{_fmt(r['ann_palm_mm'], '.1f')} mm, digits {_fmt(r['touch'])} vs {_fmt(r['ann_touch'])}"
            + (f", GraV ratio {_fmt(r.get('grav_ratio'))}" if "grav_ratio" in r else "")
        )
    why = "" if r["valid"] else " | " + r.get("reason", "")[:140]
    print(
        f"[{i}/{n}] {r['object']:28s} {r['template']:22s} {'valid' if r['valid'] else 'REFUSED':7s} "
        f"{r['seconds']:6.2f} s ({r['cpu_s']:5.2f} cpu) score {_fmt(r['score'], '.3f')}{extra}{why}",
        flush=True,
    )


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["valid"]]
    out = {
        "searches": len(rows),
        "valid": len(ok),
        "valid_share": len(ok) / len(rows) if rows else math.nan,
        "seconds_median": _pct([r["seconds"] for r in rows], 50),
        "seconds_p90": _pct([r["seconds"] for r in rows], 90),
        "seconds_max": max((r["seconds"] for r in rows), default=math.nan),
        "cpu_median": _pct([r["cpu_s"] for r in rows], 50),
        "cpu_p90": _pct([r["cpu_s"] for r in rows], 90),
        "cpu_max": max((r["cpu_s"] for r in rows), default=math.nan),
    }
    if rows and "records" in rows[0]:
        pr = [r["ann_valid"] / r["records"] for r in rows if r["records"]]
        out["annotation_valid_share"] = statistics.mean(pr) if pr else math.nan
        pal = [
            (r["palm_mm"], r["ann_palm_mm"]) for r in rows if r["palm_mm"] is not None and r["ann_palm_mm"] is not None
        ]
        out["palm_mm_median_search_vs_annotation"] = (
            statistics.median(p for p, _ in pal) if pal else None,
            statistics.median(a for _, a in pal) if pal else None,
        )
        tt = [(r["touch"], r["ann_touch"]) for r in rows if r["touch"] is not None and r["ann_touch"] is not None]
        out["digits_touching_mean_search_vs_annotation"] = (
            statistics.mean(t for t, _ in tt) if tt else None,
            statistics.mean(a for _, a in tt) if tt else None,
        )
        gr = [r["grav_ratio"] for r in rows if r.get("grav_ratio") is not None]
        if gr:
            out["grav_ratio_median_q1_q3"] = (_pct(gr, 50), _pct(gr, 25), _pct(gr, 75))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("data", type=Path)
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--pairs", action="store_true", help="the annotated (scan, Feix type) pairs (default)")
    mode.add_argument("--matrix", action="store_true", help="every template x every scan and built-in")
    mode.add_argument("--cold", action="store_true", help="seconds per grasp, fresh process, cold cache")
    mode.add_argument("--shapes", action="store_true", help="shapes made here (L drill, mug, plate, rod)")
    ap.add_argument("--scans", default=None, help="a number (the first N scans) or comma-separated scan names")
    ap.add_argument("--templates", default=None, help="comma-separated template names (--matrix)")
    ap.add_argument("--full", action="store_true", help="--matrix over all scans (hours)")
    ap.add_argument("--grav", action="store_true", help="also the free-finger GraV volume ratio (--pairs)")
    ap.add_argument("--step", type=float, default=15.0, help="GraV step, degrees (--grav)")
    ap.add_argument("--json", type=Path, default=None, help="write the rows and the summary here")
    a = ap.parse_args(argv)
    os.environ.setdefault("GRAV_DESIGN_CACHE", "off")
    scans = None
    if a.scans:
        if a.scans.isdigit():
            scans = [p.stem for p in sorted((a.data / "ycb").glob("*.ply"))][: int(a.scans)]
        else:
            scans = [s.strip() for s in a.scans.split(",") if s.strip()]
    t0 = time.perf_counter()
    if a.cold or a.shapes:
        from bench import grasp_cold_shapes as cs

        if a.cold:
            rows = cs.cold_rows(a.data, scans or ["025_mug", "006_mustard_bottle"])
            s = cs.summarise_cold(rows)
        else:
            rows = cs.shape_rows()
            s = cs.summarise_shapes(rows)
        s["load_average"] = os.getloadavg()
        print(json.dumps(s, indent=1, default=str))
        return 0
    if a.matrix:
        rows = run_matrix(a.data, scans, a.full, a.templates.split(",") if a.templates else None)
    else:
        rows = run_pairs(a.data, scans, a.grav, a.step)
    s = summarise(rows)
    s["wall_s"] = time.perf_counter() - t0
    s["load_average"] = os.getloadavg()
    print(json.dumps(s, indent=1, default=str))
    if a.json:
        from grav_design.io.atomic import atomic_write_text

        keep = [{k: v for k, v in r.items() if k != "grasp"} for r in rows]
        atomic_write_text(a.json, json.dumps({"rows": keep, "summary": s}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
