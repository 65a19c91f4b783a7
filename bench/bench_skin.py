"""Benchmark of the hand's skin mesh (grav_design.hand.skin): time per mesh and closeness.

For a few hands and poses and grid spacings: milliseconds per skin mesh (the in-memory cache
cleared before every call; best of 3 after one warm-up), vertices, faces, watertight, and the
distance of the skin vertices to the collision geometry (p50 / p95 / max, mm; ``inside`` = the
deepest vertex inside the solids). Last column: the capsule-and-palm mesh the renders drew
before the skin, for the ratio. Prints the machine load first (the machine may be shared).
Run: ``python bench/bench_skin.py``.
"""

from __future__ import annotations

import os
import time

import numpy as np

from grav_design.hand import amputate, get_hand, mirror
from grav_design.hand import skin as S
from grav_design.viz.handmesh import REPORT_VOXEL_MM, hand_mesh


def _grip(hand) -> np.ndarray:
    """45 % of every DOF's range from its minimum, symmetric (abduction) ranges at 0."""
    a = hand.rom_min + 0.45 * (hand.rom_max - hand.rom_min)
    sym = (hand.rom_min < 0) & (hand.rom_max > 0) & (np.abs(hand.rom_min + hand.rom_max) < 0.6)
    a[sym] = 0.0
    return a


def _best(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        S._CACHE.clear()
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    load = os.getloadavg()
    print(f"hand skin benchmark; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs")
    male = get_hand("adult-male-50")
    cases = [
        ("adult-male-50, zero pose", male, np.zeros(21)),
        ("adult-male-50, grip", male, _grip(male)),
        ("adult-female-50 left, grip", mirror(get_hand("adult-female-50")), _grip(get_hand("adult-female-50"))),
        ("child-10, grip", get_hand("child-10"), _grip(get_hand("child-10"))),
        ("index amputated at PIP, grip", amputate(male, "index", "PIP"), _grip(male)),
    ]
    S.skin_mesh(male, np.zeros(21))  # warm-up: imports, numba kernels
    hdr = (
        f"{'hand, pose':<30} {'voxel mm':>8} {'ms/mesh':>8} {'verts':>7} {'faces':>7} {'closed':>6} "
        f"{'p50 mm':>7} {'p95 mm':>7} {'max mm':>7} {'inside':>7} {'capsules ms':>11}"
    )
    print(hdr)
    print("-" * len(hdr))
    for name, hand, q in cases:
        t_caps = _best(lambda: hand_mesh(hand, q, style="capsules"))
        for voxel in (1.0, S.DEFAULT_VOXEL_MM, REPORT_VOXEL_MM):
            t = _best(lambda: S.skin_mesh(hand, q, voxel_mm=voxel))
            skin = S.skin_mesh(hand, q, voxel_mm=voxel)
            dev = S.skin_deviation(hand, q, skin.vertices)
            closed = skin.to_trimesh().is_watertight
            print(
                f"{name:<30} {skin.voxel_m * 1000:8.2f} {t * 1000:8.0f} {len(skin.vertices):7d} {len(skin.faces):7d} "
                f"{'yes' if closed else 'NO':>6} {dev['p50_mm']:7.2f} {dev['p95_mm']:7.2f} {dev['max_mm']:7.2f} "
                f"{dev['inside_max_mm']:7.2f} {t_caps * 1000:11.1f}"
            )
    print(
        f"default voxel {S.DEFAULT_VOXEL_MM} mm (renders, GLB), report {REPORT_VOXEL_MM} mm; "
        f"blend {S.DEFAULT_BLEND_MM} mm (bulge <= {S.DEFAULT_BLEND_MM / 4:.1f} mm)"
    )


if __name__ == "__main__":
    main()
