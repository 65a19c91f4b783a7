"""Benchmark of the hand's forward kinematics (the simulator's hot path).

Prints a table of milliseconds per call for N joint configurations (best of 5).
Run: ``python bench/bench_hand_fk.py [N]``.
"""

from __future__ import annotations

import sys
import timeit

import numpy as np

from grav_design.hand import FINGER_DOFS, get_hand


def main(n: int = 100_000) -> None:
    hand = get_hand("adult-male-50")
    rng = np.random.default_rng(0)
    q_index = rng.uniform(-1, 1, size=(n, 4))
    q_thumb = rng.uniform(-1, 1, size=(n, 5))
    full = rng.uniform(-1, 1, size=(n, 21))
    cases = [
        ("fk_finger index (positions + rotations)", lambda: hand.fk_finger("index", q_index)),
        ("fk_finger index (positions only)", lambda: hand.fk_finger("index", q_index, with_rotations=False)),
        ("fk_finger thumb (positions + rotations)", lambda: hand.fk_finger("thumb", q_thumb)),
        ("finger_elements index (centre, pad, nail)", lambda: hand.finger_elements("index", q_index)),
        ("finger_capsules index", lambda: hand.finger_capsules("index", q_index)),
        (
            "finger_geometry index (capsules + 3 elements)",
            lambda: hand.finger_geometry("index", q_index, ("centre", "pad", "nail")),
        ),
        ("fk whole hand (21 joints)", lambda: hand.fk(full)),
        ("fk_frames whole hand", lambda: hand.fk_frames(full)),
        ("capsules whole hand", lambda: hand.capsules(full)),
    ]
    print(f"hand FK benchmark, N = {n:,} configurations, {hand.name}")
    print(f"{'operation':<45} {'ms/call':>9} {'ns/config':>10}")
    for name, fn in cases:
        fn()
        t = min(timeit.repeat(fn, number=1, repeat=5))
        print(f"{name:<45} {t * 1000:9.2f} {t / n * 1e9:10.1f}")
    assert FINGER_DOFS["index"].stop - FINGER_DOFS["index"].start == 4


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
