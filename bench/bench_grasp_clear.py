"""Template grasps with the early-exit clearance test against the full distance, same run.

The back-off searches of ``grasp_from_template`` (``_back_off``: step out of the object, then
bisect to 0.05 mm) only ask "is the hand clear?". ``_hand_clear`` answers that with early
exits (the first touching capsule ends the question; no inside-test rays for a hand already
touching); the reference answers it as ``_hand_distance(...) > 0`` (every capsule's fcl
distance, the inside test of all, the palm). For each object and template the grasp is made
both ways, alternately, in one process with the grasp cache off, and compared bit for bit
(joint angles, wrist pose, or the refusal's sentence).

Printed table: per object, templates tried, grasps made, identical results, seconds with the
reference test, seconds with the early exits, ratio early/reference.

Run:  python bench/bench_grasp_clear.py [--objects knife,mug,path/to/scan.ply] [--templates a,b]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ["GRAV_DESIGN_CACHE"] = "off"  # every grasp computed, never read from the cache

import numpy as np  # noqa: E402

from grav_design.errors import GravError  # noqa: E402
from grav_design.grasp import auto  # noqa: E402
from grav_design.grasp.templates import TEMPLATES  # noqa: E402
from grav_design.hand import get_hand  # noqa: E402
from grav_design.objects import BUILTIN_OBJECTS, get_object  # noqa: E402


def reference_clear(hand, col, pose, angles, fingers=None) -> bool:
    return auto._hand_distance(hand, col, pose, angles, fingers=fingers) > 0


def one(hand, obj, template, clear):
    auto._hand_clear = clear
    t = time.perf_counter()
    try:
        g = auto.grasp_from_template(hand, obj, template)
        out = ("ok", np.asarray(g.angles).tobytes(), np.asarray(g.wrist_pose).tobytes())
    except GravError as exc:
        out = ("refused", str(exc))
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default=",".join(BUILTIN_OBJECTS))
    ap.add_argument("--templates", default=",".join(TEMPLATES))
    args = ap.parse_args()
    hand = get_hand("adult-male-50")
    early = auto._hand_clear
    try:
        objects = {name: get_object(name) for name in args.objects.split(",")}
    except GravError as exc:
        sys.exit(f"bench_grasp_clear: {exc}")
    print(f"{'object':<14}{'templates':>10}{'grasps':>8}{'identical':>11}{'reference s':>13}{'early s':>9}{'ratio':>7}")
    totals = np.zeros(2)
    for name in args.objects.split(","):
        obj = objects[name]
        auto.collider_for(obj)  # built once, outside the timings
        n = made = same = 0
        secs = np.zeros(2)
        for template in args.templates.split(","):
            r_ref, t_ref = one(hand, obj, template, reference_clear)
            r_new, t_new = one(hand, obj, template, early)
            n += 1
            made += r_new[0] == "ok"
            same += r_ref == r_new
            secs += (t_ref, t_new)
        totals += secs
        print(
            f"{Path(name).stem:<14}{n:>10}{made:>8}{same:>11}{secs[0]:>13.2f}{secs[1]:>9.2f}{secs[1] / secs[0]:>7.2f}"
        )
    auto._hand_clear = early
    print(f"{'all':<14}{'':>10}{'':>8}{'':>11}{totals[0]:>13.2f}{totals[1]:>9.2f}{totals[1] / totals[0]:>7.2f}")


if __name__ == "__main__":
    main()
