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
  such face of every node;
- ``phi`` (clearance): every face towards an unreachable in-range node at the crossing of the
  signed clearance interpolated linearly between the node and that neighbour (``clearance``:
  every fast-backend test's value minus its threshold, one evaluation per configuration, no
  search), derivatives from the kinematics; ``+rom``: a face towards a node beyond the range of
  motion at the limit, or at the crossing before it; ``-orth``: a cell with a crossing face is
  split at its node into its 2^d orthants, each clipped on its crossing faces by the
  clearance's piecewise-linear model (from the node's and its neighbours' clearances) at the
  orthant's centre, so a boundary that is tilted against the lattice cuts the cell's corners.
  The "checks" column then counts clearance evaluations (numpy, not a kernel).

    python bench/bench_volume_boundary.py [--steps 10,5,2.5] [--variants half-way,thin,...] [--objects knife,pitcher]

Voxels 2 mm, centre element, adult-male-50, fast backend, anatomical joints; the knife's
``index_finger_extension`` (thumb, index) and the pitcher's medium wrap on the handle (thumb),
the demo's grasp. Every value is printed, nothing asserted.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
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
#: clearance variants: name -> (rom faces at the limit or the crossing before it, orthants)
PHI_VARIANTS = {
    "phi": (False, False, False),
    "phi+rom": (True, False, False),
    "phi-orth": (False, True, False),
    "phi-orth+rom": (True, True, False),
    "phi-orth+rom+fk": (True, True, True),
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
        self.row = np.full(self.member.size, -1, np.int64)
        self.row[self.key] = np.arange(len(self.key))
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


@numba.njit(cache=True)
def _segments_min(pts, a, b, thr):
    """Per configuration c, min over samples k and segments o of |pts[c, k] - segment o| - thr[o]
    (pts (n, m, 3); a, b (n or 1, O, 3): segment ends per configuration, or shared; thr (O,),
    -inf: no test)."""
    n, m = pts.shape[0], pts.shape[1]
    out = np.full(n, np.inf)
    for c in range(n):
        r = c if a.shape[0] > 1 else 0
        best = np.inf
        for o in range(a.shape[1]):
            if not thr[o] > -np.inf:
                continue
            ax, ay, az = a[r, o, 0], a[r, o, 1], a[r, o, 2]
            dx, dy, dz = b[r, o, 0] - ax, b[r, o, 1] - ay, b[r, o, 2] - az
            ll = max(dx * dx + dy * dy + dz * dz, 1e-30)
            for k in range(m):
                px, py, pz = pts[c, k, 0] - ax, pts[c, k, 1] - ay, pts[c, k, 2] - az
                t = min(max((px * dx + py * dy + pz * dz) / ll, 0.0), 1.0)
                ex, ey, ez = px - t * dx, py - t * dy, pz - t * dz
                v = np.sqrt(ex * ex + ey * ey + ez * ez) - thr[o]
                if v < best:
                    best = v
        out[c] = best
    return out


def clearance(p: FingerProblem, q: np.ndarray) -> np.ndarray:
    """Signed clearance (metres, n,) of configurations q: the smallest of every fast-backend
    test's value minus its threshold (object and blocker grids, palm, frozen capsules, own
    segment pairs; capsule axes sampled as the kernel samples them; segment distances from the
    samples). Negative: the configuration collides. Joint-space limits are not in it."""
    t = p.fast_tests
    sc = p.scene
    a, b = p.capsule_axes(q)
    n, S = a.shape[:2]
    out = np.full(n, np.inf)
    samples = []
    for s in range(S):
        u = np.linspace(0.0, 1.0, int(p.nsamp[s]))
        pts = a[:, s, None, :] + u[None, :, None] * (b[:, s] - a[:, s])[:, None, :]  # (n, m, 3)
        samples.append(pts)
        flat = pts.reshape(-1, 3)
        obj = flat @ sc.T[:3, :3].T + sc.T[:3, 3]
        for grid, thr in (
            (sc.object_grid if sc.object is not None else None, t.obj_thr[s]),
            (sc.blocker_grid, t.blk_thr[s]),
        ):
            if grid is not None and np.isfinite(thr):
                out = np.minimum(out, grid.sample(obj).reshape(n, -1).min(axis=1) - thr)
        if np.isfinite(t.palm_thr[s]):
            out = np.minimum(out, sc.palm.sdf(flat).reshape(n, -1).min(axis=1) - t.palm_thr[s])
        cap_thr = np.ascontiguousarray(t.cap_thr.reshape(S, -1)[s])
        if len(cap_thr):
            out = np.minimum(out, _segments_min(pts, p.cap_a[None], p.cap_b[None], cap_thr))
    for (i, j), thr in zip(p.self_pairs, t.self_thr):
        if np.isfinite(thr):
            aj = np.ascontiguousarray(a[:, j, None, :])
            bj = np.ascontiguousarray(b[:, j, None, :])
            out = np.minimum(out, _segments_min(samples[i], aj, bj, np.array([thr])))
    return out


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


def phi_cells(
    lat: Lattice, rom_exact: bool, orthants: bool, fk: bool = False
) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Centres, half-generators, clearance evaluations and their CPU seconds of the clearance
    variants: every face towards an unreachable in-range node at the linear-interpolation
    crossing of the signed clearance (node and neighbour, ``clearance``), derivatives from the
    kinematics; ``rom_exact``: a face towards a node beyond the range of motion at the limit (or
    the crossing before it); ``orthants``: a cell with a crossing face split at its node into
    its 2^d orthants, each clipped on its crossing faces by the clearance's piecewise-linear
    model at the orthant's centre (a tilted boundary cuts the cell's corners); ``fk``: the cells
    with a face beyond half a step (at the range of motion) are split too, and every orthant's
    image is linearised at its own centre (its centre's tip and chords across it from the
    kinematics) instead of at the node."""
    p, V, P = lat.p, lat.V, lat.P
    n, d = V.shape
    c0 = time.process_time()
    phi0 = clearance(p, lat.q)
    evals = n
    cpu = time.process_time() - c0
    ext = {s: np.zeros((n, d)) for s in (-1, 1)}
    grad = {s: np.zeros((n, d)) for s in (-1, 1)}
    crossing = {s: np.zeros((n, d), bool) for s in (-1, 1)}
    D = np.zeros((n, d, 3))
    for i in range(d):
        if lat.t_hi[i] - lat.t_lo[i] <= 1e-9:
            continue
        for s in (-1, 1):
            nb = lat.row[lat.key + s * lat.strides[i]]
            has = nb >= 0
            inside = (V[:, i] + s >= p.lower[i]) & (V[:, i] + s <= p.upper[i])
            limit = lat.t_hi[i] - V[:, i] if s > 0 else V[:, i] - lat.t_lo[i]
            e = np.minimum(0.5, limit)
            g = np.zeros(n)
            g[has] = phi0[nb[has]] - phi0[has]
            miss = np.flatnonzero(~has & inside)
            if rom_exact:
                miss = np.flatnonzero(~has)
            if len(miss):
                dist = np.where(inside[miss], 1.0, np.minimum(limit[miss], 1.0))
                qn = lat.q[miss].copy()
                qn[:, i] += s * dist * p.step
                c0 = time.process_time()
                phin = clearance(p, qn)
                cpu += time.process_time() - c0
                evals += len(miss)
                g[miss] = (phin - phi0[miss]) / np.maximum(dist, 1e-9)
                cross = (phin < 0) & (phi0[miss] > 0)
                em = np.where(inside[miss], 0.5, dist)  # no crossing: half-way, or the limit
                em[cross] = phi0[miss][cross] / (phi0[miss][cross] - phin[cross]) * dist[cross]
                e[miss] = np.minimum(em, np.where(inside[miss], 1.0, dist))
                crossing[s][miss[cross], i] = True
            ext[s][:, i] = e
            grad[s][:, i] = g
        qp = lat.q.copy()
        qp[:, i] += p.step
        qm = lat.q.copy()
        qm[:, i] -= p.step
        D[:, i] = 0.5 * (lat.tips(qp) - lat.tips(qm))
    a, b = -ext[-1], ext[1]
    if not orthants:
        centres = P + np.einsum("nd,ndc->nc", 0.5 * (a + b), D)
        return centres, D * (0.5 * (b - a))[:, :, None], evals, cpu
    split = crossing[-1] | crossing[1]
    if fk:
        split |= (ext[-1] > 0.5 + 1e-9) | (ext[1] > 0.5 + 1e-9)
    cut = np.flatnonzero(split.any(axis=1))
    keep = np.ones(n, bool)
    keep[cut] = False
    cs = [P[keep] + np.einsum("nd,ndc->nc", 0.5 * (a + b)[keep], D[keep])]
    gs = [D[keep] * (0.5 * (b - a))[keep][:, :, None]]
    unlocked = [i for i in range(d) if lat.t_hi[i] - lat.t_lo[i] > 1e-9]
    for signs in np.array(np.meshgrid(*[[-1, 1]] * len(unlocked), indexing="ij")).reshape(len(unlocked), -1).T:
        sg = np.zeros(d, int)
        sg[unlocked] = signs
        e = np.stack([ext[sg[i]][cut, i] if sg[i] else np.zeros(len(cut)) for i in range(d)], axis=1)
        gr = np.stack([grad[sg[i]][cut, i] if sg[i] else np.zeros(len(cut)) for i in range(d)], axis=1)
        cr = np.stack([crossing[sg[i]][cut, i] if sg[i] else np.zeros(len(cut), bool) for i in range(d)], axis=1)
        base = phi0[cut] + (gr * 0.5 * e).sum(axis=1)  # the model at the orthant's centre
        eo = e.copy()
        for i in unlocked:
            m = cr[:, i] & (gr[:, i] < 0)
            # the crossing on axis i at the orthant's centre in the other axes
            t = (base - gr[:, i] * 0.5 * e[:, i]) / np.maximum(-gr[:, i], 1e-30)
            eo[m, i] = np.clip(t[m], 0.0, e[m, i])
        ok = (eo[:, unlocked] > 1e-9).all(axis=1)
        lo_ = np.where(sg < 0, -eo, 0.0)
        hi_ = np.where(sg > 0, eo, 0.0)
        if not fk:
            cs.append(P[cut][ok] + np.einsum("nd,ndc->nc", 0.5 * (lo_ + hi_)[ok], D[cut][ok]))
            gs.append(D[cut][ok] * (0.5 * (hi_ - lo_))[ok][:, :, None])
            continue
        qc = lat.q[cut][ok] + p.step * 0.5 * (lo_ + hi_)[ok]
        half = 0.5 * (hi_ - lo_)[ok]
        g = np.zeros((len(qc), d, 3))
        for i in unlocked:
            dq = np.zeros_like(qc)
            dq[:, i] = half[:, i] * p.step
            g[:, i] = 0.5 * (lat.tips(qc + dq) - lat.tips(qc - dq))
        cs.append(lat.tips(qc))
        gs.append(g)
    return np.concatenate(cs), np.concatenate(gs), evals, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="10,5,2.5")
    ap.add_argument("--variants", default=",".join([*VARIANTS, *PHI_VARIANTS]))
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
                    if name in PHI_VARIANTS:
                        c, g, k, t = phi_cells(lat, *PHI_VARIANTS[name])
                    else:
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
