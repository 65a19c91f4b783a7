"""Summaries of a batch's manifest rows: failures by kind, success per grasp."""

from __future__ import annotations

import re
from collections import Counter
from typing import Any, Iterable, Mapping

from grav_design.hand.names import FINGERS

_FINGER_LIST = "(" + "|".join(FINGERS) + ")(, (" + "|".join(FINGERS) + "))*"


def reason_kind(sentence: str) -> str:
    """A failure sentence with names, numbers and finger lists taken out, to count by kind.

    >>> reason_kind("no placement works on '003_cracker_box': index (45.2 mm), little (53.6 mm).")
    'no placement works on <name>: <fingers>.'
    """
    text = re.sub(r"'[^']*'", "<name>", sentence)
    text = re.sub(r"\s*\([^)]*\d[^)]*\)", "", text)
    text = re.sub(r"-?\d+(\.\d+)?", "#", text)
    text = re.sub(_FINGER_LIST, "<fingers>", text)
    return " ".join(text.split())


def failure_kinds(rows: Iterable[Mapping[str, Any]]) -> Counter:
    """Counter of :func:`reason_kind` over the failed and skipped rows."""
    return Counter(reason_kind(str(r["error"])) for r in rows if r["status"] in ("failed", "skipped"))


def failure_groups(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The failed and skipped rows grouped by :func:`reason_kind`, most frequent first.

    Each group holds ``count``, ``example`` (the first row's own sentence, with its real
    names and numbers: what a person reads) and ``jobs`` (the job ids of the group, in
    manifest order).
    """
    groups: dict[str, dict[str, Any]] = {}
    for r in rows:
        if r["status"] not in ("failed", "skipped"):
            continue
        sentence = str(r["error"])
        g = groups.setdefault(reason_kind(sentence), {"count": 0, "example": sentence, "jobs": []})
        g["count"] += 1
        g["jobs"].append(str(r.get("job_id", "")))
    return sorted(groups.values(), key=lambda g: -g["count"])


def failure_lines(rows: Iterable[Mapping[str, Any]], limit: int = 10) -> list[str]:
    """What ``grav-design batch`` prints about failures: one real sentence per kind, with
    the count and the other jobs of that kind (never a template with placeholders)."""
    groups = failure_groups(rows)
    if not groups:
        return []
    lines = ["reasons (one sentence per kind of failure; every job's own is in the manifest's error column):"]
    for g in groups[:limit]:
        others = [j for j in g["jobs"][1:] if j]
        more = ""
        if others:
            more = f" ({len(others)} more like it: {', '.join(others[:5])}{', ...' if len(others) > 5 else ''})"
        lines.append(f"  {g['count']} x {g['example']}{more}")
    if len(groups) > limit:
        lines.append(f"  ... and {len(groups) - limit} more kinds")
    return lines


def per_grasp(rows: Iterable[Mapping[str, Any]]) -> dict[str, tuple[int, int]]:
    """grasp label -> (ok jobs, finished jobs), in first-seen order."""
    out: dict[str, list[int]] = {}
    for r in rows:
        if r["status"] == "pending":
            continue
        ok_total = out.setdefault(str(r["grasp"]), [0, 0])
        ok_total[0] += r["status"] == "ok"
        ok_total[1] += 1
    return {k: (v[0], v[1]) for k, v in out.items()}


def rerun_reasons(rows: Iterable[Mapping[str, Any]]) -> str:
    """Why finished jobs of an earlier run were computed again, as text for the "N computed"
    line (empty when none were): e.g. ``" (99 recomputed (code changed))"``."""
    runs = Counter(str(r.get("run", "")) for r in rows)
    parts = [f"{n} {run}" for run, n in sorted(runs.items()) if run.startswith(("recomputed", "retried"))]
    return f" ({', '.join(parts)})" if parts else ""
