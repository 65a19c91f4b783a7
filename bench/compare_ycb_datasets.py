"""Compare two YCB-Affordance datasets per Feix type: free fingers and GraV volumes.

    python bench/compare_ycb_datasets.py OLD_DIR NEW_DIR

Both folders are outputs of ``grav-design dataset ycb-affordance`` (their ``manifest.csv``, or
for a run stopped before the end its ``batch.csv`` and GraV files); records are matched by
their stem, and only records finished in both are compared. Printed per Feix type: records in both, how many changed
their free fingers (and which digit changes most often: ``+index`` = newly free, ``-index`` =
no longer free), records that have a GraV in only one of the two, and the total free-finger
volume (the manifest's ``volume_cm3``): median old, median new, median ratio new/old over the
records with a GraV in both, and that ratio over those whose free fingers did not change (the
volume change of the same fingers from the new pose alone). Aggregates only.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path as _P

sys.path.insert(0, str(_P(__file__).resolve().parents[1]))
from collections import Counter
from pathlib import Path


def _rows(folder) -> dict[str, dict]:
    """The dataset's manifest rows by stem; for a stopped run (no manifest.csv yet) the finished
    records of the batch's ``batch.csv`` with their free fingers and volumes from the GraV files."""
    folder = Path(folder)
    if (folder / "manifest.csv").is_file():
        with open(folder / "manifest.csv", newline="", encoding="utf-8") as fh:
            return {r["stem"]: r for r in csv.DictReader(fh)}
    from grav_design.grasp.taxonomy import TAXONOMY_NAMES
    from grav_design.grav import load_grav

    out = {}
    with open(folder / "batch.csv", newline="", encoding="utf-8") as fh:
        for b in csv.DictReader(fh):
            if b["status"] not in ("ok", "skipped", "failed"):
                continue  # not run yet
            tax = int(b["job_id"].rsplit("_", 2)[-2])
            row = {
                "stem": b["job_id"],
                "status": b["status"],
                "taxonomy": tax,
                "taxonomy_name": TAXONOMY_NAMES[tax],
                "free_fingers": "",
                "volume_cm3": "",
            }
            if b["status"] == "ok":
                g = load_grav(folder / b["output"])
                row.update(free_fingers=";".join(g.fingers), volume_cm3=g.volume_cm3())
            out[b["job_id"]] = row
    return out


def _free(r) -> frozenset:
    return frozenset(f for f in r["free_fingers"].split(";") if f) if r["status"] == "ok" else frozenset()


def compare(old: dict[str, dict], new: dict[str, dict]) -> list[dict]:
    """Per taxonomy (and 'all'): counts and volume medians (see the module doc)."""
    import numpy as np

    both = sorted(set(old) & set(new))
    groups: dict[str, list[str]] = {}
    for s in both:
        groups.setdefault(int(new[s]["taxonomy"]), []).append(s)
    out = []
    for key, stems in sorted(groups.items()) + [("all", both)]:
        changed = [s for s in stems if _free(old[s]) != _free(new[s])]
        moves = Counter()
        for s in changed:
            moves.update(f"+{f}" for f in _free(new[s]) - _free(old[s]))
            moves.update(f"-{f}" for f in _free(old[s]) - _free(new[s]))
        ok = [s for s in stems if old[s]["status"] == "ok" and new[s]["status"] == "ok"]
        vo = np.array([float(old[s]["volume_cm3"]) for s in ok])
        vn = np.array([float(new[s]["volume_cm3"]) for s in ok])
        out.append(
            {
                "taxonomy": key,
                "name": (new[stems[0]]["taxonomy_name"] if key != "all" else "all records"),
                "records": len(stems),
                "changed_free": len(changed),
                "moves": moves.most_common(3),
                "only_old": sum(old[s]["status"] == "ok" and new[s]["status"] != "ok" for s in stems),
                "only_new": sum(new[s]["status"] == "ok" and old[s]["status"] != "ok" for s in stems),
                "both": len(ok),
                "volume_old_cm3": float(np.median(vo)) if len(ok) else None,
                "volume_new_cm3": float(np.median(vn)) if len(ok) else None,
                "ratio": float(np.median(vn / np.maximum(vo, 1e-9))) if len(ok) else None,
                "ratio_same": (
                    float(
                        np.median([float(new[s]["volume_cm3"]) / max(float(old[s]["volume_cm3"]), 1e-9) for s in same])
                    )
                    if (same := [s for s in ok if s not in changed])
                    else None
                ),
                "same": len(same),
            }
        )
    return out


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print(__doc__.splitlines()[2].strip(), file=sys.stderr)
        return 2
    rows = compare(_rows(args[0]), _rows(args[1]))
    f = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    print(
        "| Feix type | records | free fingers changed (most common) | GraV only old / only new | "
        "volume cm³, median old → new | median ratio new/old | the same, records with unchanged free fingers |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        moves = ", ".join(f"{m} {n}" for m, n in r["moves"])
        label = "all records" if r["taxonomy"] == "all" else f"{r['taxonomy']} {r['name']}"
        print(
            f"| {label} | {r['records']} | {r['changed_free']}"
            + (f" ({moves})" if moves else "")
            + f" | {r['only_old']} / {r['only_new']} | {f(r['volume_old_cm3'])} → {f(r['volume_new_cm3'])} | "
            + ("-" if r["ratio"] is None else f"{r['ratio']:.2f}")
            + " | "
            + ("-" if r["ratio_same"] is None else f"{r['ratio_same']:.2f} ({r['same']})")
            + " |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
