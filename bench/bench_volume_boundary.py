"""Benchmark: boundary treatments of the GraV volume's cells, measured against the step.

The library's volume (docs/simulation.md "Volume") puts every face of a node's joint cell
half a step from the node (clipped to the range of motion) and reads the map's derivative from
the reachable neighbours. This script re-computes the same volume in numpy from the flood fill
of each finger (the ``half-way`` row must equal ``grav.volumes_cm3()``) and the variants of
issue 26, in one run, with the configuration checks they need and their CPU time:

- ``rom``: a face whose neighbour lies beyond the range of motion sits at the limit (up to one
  step), not at min(half a step, the limit);
- ``kin``: the derivative along every axis from the forward kinematics (central difference at
  +-1 step; the map is defined where the finger collides), ``kin-thin`` only along the axes
  where the node has no reachable neighbour on either side (a "thin" node);
- ``bisect-thin``: the faces of a thin node towards an unreachable in-range neighbour (a
  collision or a joint-space limit) bisected to the contact (``--iterations`` halvings of the
  step, the fast backend's per-configuration check and the joint limits), ``bisect-all``: every
  such face of every node.

    python bench/bench_volume_boundary.py [--steps 10,5,2.5] [--variants half-way,thin,...] [--objects knife,pitcher]

Voxels 2 mm, centre element, adult-male-50, fast backend, anatomical joints; the knife's
``index_finger_extension`` (thumb, index) and the pitcher's medium wrap on the handle (thumb),
the demo's grasp. Every value is printed, nothing asserted.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from grav_design import image_volume as iv
from grav_design.grasp import grasp_from_template
from grav_design.hand import DEFAULT_PRESET, get_hand
from grav_design.objects import get_object
from grav_design.simulate.problem import FingerProblem, Scene

CASES = (("knife", "index_finger_extension", None, ("thumb", "index")), ("pitcher", None, "handle", ("thumb",)))
#: variant name -> (rom faces at the limit, derivative: "lattice" | "kin" | "kin-thin", bisect: "" | "thin" | "all")
VARIANTS = {
    "half-way": (False, "lattice", ""),
    "rom": (True, "lattice", ""),
    "kin": (False, "kin", ""),
    "thin": (False, "kin-thin", "thin"),
    "kin+thin": (False, "kin", "thin"),
    "kin+all": (False, "kin", "all"),
    "rom+kin+all": (True, "kin", "all"),
}
VOXEL_M = 0.002


class Lattice:
    """One finger's flood fill with a dense membership table (one node of margin)."""

    def __init__(self, p: FingerProblem):
        self.p = p
        self.V = np.asarray(p.flood("fast").valid, np.int64)
        d = self.V.shape[1]
        lo = p.lower - 1
        dims = p.upper - p.lower + 3
        self.strides = np.ones(d, np.int64)
        for i in range(d - 2, -1, -1):
            self.strides[i] = self.strides[i + 1] * dims[i + 1]
        self.key = (self.V - lo) @ self.strides
        self.member = np.zeros(int(np.prod(dims)), bool)
        self.member[self.key] = True
        self.t_lo = (p.range_lo - p.q0) / p.step
        self.t_hi = (p.range_hi - p.q0) / p.step
        self.q = p.angles(self.V)
        self.P = self.tips(self.q)
        p.fast_valid_q(self.q[:1])  # warm-up: the per-configuration kernel is loaded before the timed checks

    def tips(self, q: np.ndarray) -> np.ndarray:
        T = self.p.scene.T
        return self.p.elements(q, ["centre"])["centre"] @ T[:3, :3].T + T[:3, 3]

    def has(self, i: int, sign: int) -> np.ndarray:
        return self.member[self.key + sign * self.strides[i]]

    def bisect(self, rows: np.ndarray, i: int, sign: int, iterations: int) -> tuple[np.ndarray, int]:
        """Distance (steps) from each node to the contact towards its invalid neighbour."""
        a = np.zeros(len(rows))
        b = np.ones(len(rows))
        for _ in range(iterations):
            m = 0.5 * (a + b)
            qq = self.q[rows].copy()
            qq[:, i] += sign * m * self.p.step
            ok = self.p.joint_limits.mask(qq) & self.p.fast_valid_q(qq)
            a = np.where(ok, m, a)
            b = np.where(ok, b, m)
        return 0.5 * (a + b), iterations * len(rows)


def cells(lat: Lattice, variant: tuple[bool, str, str], iterations: int) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Centres, half-generators, configuration checks and their CPU seconds of one variant."""
    rom_exact, deriv, bisect = variant
    p, V, P = lat.p, lat.V, lat.P
    n, d = V.shape
    ext = {-1: np.zeros((n, d)), 1: np.zeros((n, d))}
    D = np.zeros((n, d, 3))
    tests, cpu = 0, 0.0
    for i in range(d):
        if lat.t_hi[i] - lat.t_lo[i] <= 1e-9:
            continue  # a locked joint: no width
        has = {s: lat.has(i, s) for s in (-1, 1)}
        thin = ~has[-1] & ~has[1]
        for s in (-1, 1):
            inside = (V[:, i] + s >= p.lower[i]) & (V[:, i] + s <= p.upper[i])
            limit = lat.t_hi[i] - V[:, i] if s > 0 else V[:, i] - lat.t_lo[i]
            e = np.minimum(0.5, limit)
            if rom_exact:
                beyond = ~has[s] & ~inside
                e[beyond] = np.minimum(limit[beyond], 1.0)
            want = (~has[s] & inside) & (thin if bisect == "thin" else np.ones(n, bool)) if bisect else None
            if want is not None and want.any():
                rows = np.flatnonzero(want)
                c0 = time.process_time()
                e[rows], k = lat.bisect(rows, i, s, iterations)
                cpu += time.process_time() - c0
                tests += k
            ext[s][:, i] = e
        qp = lat.q.copy()
        qp[:, i] += p.step
        qm = lat.q.copy()
        qm[:, i] -= p.step
        up = np.nan_to_num(np.where(has[1][:, None], lat.tips(qp), np.nan))
        dn = np.nan_to_num(np.where(has[-1][:, None], lat.tips(qm), np.nan))
        both, only_up, only_dn = has[1] & has[-1], has[1] & ~has[-1], has[-1] & ~has[1]
        Di = np.zeros((n, 3))
        Di[both] = 0.5 * (up[both] - dn[both])
        Di[only_up] = up[only_up] - P[only_up]
        Di[only_dn] = P[only_dn] - dn[only_dn]
        kin = np.ones(n, bool) if deriv == "kin" else (thin if deriv == "kin-thin" else np.zeros(n, bool))
        if kin.any():
            Di[kin] = 0.5 * (lat.tips(qp[kin]) - lat.tips(qm[kin]))
        D[:, i] = Di
    a, b = -ext[-1], ext[1]
    centres = P + np.einsum("nd,ndc->nc", 0.5 * (a + b), D)
    return centres, D * (0.5 * (b - a))[:, :, None], tests, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="10,5,2.5")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--objects", default="knife,pitcher")
    args = ap.parse_args()
    steps = [float(s) for s in args.steps.split(",")]
    names = args.variants.split(",")
    hand = get_hand(DEFAULT_PRESET)
    print(f"# GraV volume by boundary treatment (cm³, voxel {VOXEL_M * 1000:g} mm); checks = configuration tests")
    print("| GraV | step° | variant | hand | per finger | checks | checks CPU s |")
    print("|---|---:|---|---:|---|---:|---:|")
    for obj, template, frame, fingers in CASES:
        if obj not in args.objects.split(","):
            continue
        grasp = grasp_from_template(hand, get_object(obj), template, frame=frame)
        scene = Scene(grasp, [], 0.002, 0.0005)
        for step in steps:
            lats = [Lattice(FingerProblem(scene, f, math.radians(step))) for f in fingers]
            for name in names:
                grids, per, tests, cpu = [], [], 0, 0.0
                for f, lat in zip(fingers, lats):
                    c, g, k, t = cells(lat, VARIANTS[name], args.iterations)
                    grid = iv.rasterise(c, g, np.zeros(len(c)), VOXEL_M)
                    grids.append(grid)
                    per.append(f"{f} {grid.volume_cm3:.1f}")
                    tests += k
                    cpu += t
                hand_v = iv.union_count(grids) * (VOXEL_M * 100) ** 3
                print(
                    f"| {obj} | {step:g} | {name} | {hand_v:.1f} | {', '.join(per)} | {tests:,} | {cpu:.3f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
