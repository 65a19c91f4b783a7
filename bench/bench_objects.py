"""Objects benchmark: time to build each built-in, to load the YCB scans, and auto_frames.

Run: python bench/bench_objects.py   (YCB rows need ../shared/data/ycb; set GRAV_SHARED)
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from grav_design.objects import BUILTIN_OBJECTS, auto_frames, builtin_object, load_object
from grav_design.objects.builtin import _build

SHARED = Path(os.environ.get("GRAV_SHARED", Path(__file__).resolve().parents[2] / "shared"))


def main() -> None:
    # an empty disk cache of this run: "build" is the manifold3d + trimesh construction (it
    # writes the objects/ entry), "disk" the next process's read of that entry, "copy" the
    # in-memory copy every later builtin_object call makes
    os.environ["GRAV_DESIGN_CACHE"] = tempfile.mkdtemp(prefix="grav-bench-objects-")
    builtin_object("box", x_mm=10, y_mm=10, z_mm=10)  # warm-up: imports trimesh, manifold3d
    print(f"{'object':<14}{'faces':>8}{'build ms':>10}{'disk ms':>9}{'copy ms':>9}")
    for name in BUILTIN_OBJECTS:
        _build.cache_clear()
        t = time.perf_counter()
        obj = builtin_object(name)
        build = (time.perf_counter() - t) * 1000
        _build.cache_clear()
        t = time.perf_counter()
        builtin_object(name)
        disk = (time.perf_counter() - t) * 1000
        t = time.perf_counter()
        builtin_object(name)
        copy = (time.perf_counter() - t) * 1000
        print(f"{name:<14}{len(obj.faces):>8}{build:>10.1f}{disk:>9.2f}{copy:>9.2f}")
    shutil.rmtree(os.environ["GRAV_DESIGN_CACHE"], ignore_errors=True)

    ycb = sorted((SHARED / "data" / "ycb").glob("*.ply"))
    if not ycb:
        print(f"\nYCB scans not found under {SHARED}; skipped")
        return
    load_ms, frame_ms = [], []
    for p in ycb:
        t = time.perf_counter()
        obj = load_object(p, auto=False)
        load_ms.append((time.perf_counter() - t) * 1000)
        t = time.perf_counter()
        auto_frames(obj.mesh)
        frame_ms.append((time.perf_counter() - t) * 1000)
    load_ms, frame_ms = np.array(load_ms), np.array(frame_ms)
    print(f"\nYCB scans: {len(ycb)}")
    print(f"{'step':<22}{'mean ms':>9}{'max ms':>9}{'total s':>9}")
    for label, arr in (("load + clean", load_ms), ("auto_frames", frame_ms)):
        print(f"{label:<22}{arr.mean():>9.1f}{arr.max():>9.1f}{arr.sum() / 1000:>9.2f}")


if __name__ == "__main__":
    main()
