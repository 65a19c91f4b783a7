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
