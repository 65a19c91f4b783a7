"""A synthetic, GraV-like cloud for tests, benchmarks and the docs (not a simulation).

Five planar three-link "fingers" (proximal flexion + coupled distal flexion + abduction) sweep
their joint grids on a 5 degree lattice around a rest pose; the cost is the total joint rotation
from the rest pose in degrees, exactly as the GraV metric is defined. A box under the hand plays
the object: configurations whose fingertip centre is inside the box or closer than the fingertip
radius to it are removed, so the clouds end on the box top like real GraVs end on an object. It
needs no hand model, which keeps the layout tests independent of the simulation.
"""

from __future__ import annotations

import numpy as np

from grav_design.grav import GraV
from grav_design.hand.names import FINGER_DOFS, FINGERS, N_DOFS

# finger base (m), segment lengths (m), rest angles (deg): plausible adult proportions
_BASES = {
    "thumb": (0.035, -0.045, -0.005),
    "index": (0.022, 0.0, 0.0),
    "middle": (0.0, 0.005, 0.0),
    "ring": (-0.020, 0.0, 0.0),
    "little": (-0.038, -0.010, 0.0),
}
_LENGTHS = {
    "thumb": (0.035, 0.030),
    "index": (0.045, 0.045),
    "middle": (0.050, 0.048),
    "ring": (0.047, 0.045),
    "little": (0.037, 0.037),
}
_YAW = {"thumb": 35.0, "index": 5.0, "middle": 0.0, "ring": -5.0, "little": -10.0}
REST_DEG = (25.0, 35.0, 0.0)  # proximal flexion, distal flexion, abduction
TIP_RADIUS_M = 0.008
BOX_TOP_Z = -0.075
BOX_HALF = (0.08, 0.10, 0.03)


def synthetic_box():
    """The synthetic object: a box (trimesh) whose top face is at ``BOX_TOP_Z`` (m)."""
    import trimesh

    box = trimesh.creation.box(extents=[2 * h for h in BOX_HALF])
    box.apply_translation([0.0, 0.04, BOX_TOP_Z - BOX_HALF[2]])
    return box


def synthetic_grav(
    fingers: tuple[str, ...] = FINGERS,
    step_deg: float = 5.0,
    flex_range_deg: tuple[float, float] = (-20.0, 95.0),
    distal_range_deg: tuple[float, float] = (0.0, 110.0),
    abd_range_deg: tuple[float, float] = (-20.0, 20.0),
    with_box: bool = True,
) -> GraV:
    """A GraV-like cloud (object frame, metres; cost in degrees) for the given fingers.

    Parameters
    ----------
    fingers : names of the free fingers to sweep
    step_deg : joint lattice step, degrees (rest angles lie on the lattice)
    flex_range_deg, distal_range_deg, abd_range_deg : joint ranges, degrees
    with_box : remove configurations that hit the synthetic box (see :func:`synthetic_box`)
    """
    pts_all, cost_all, fing_all, ang_all = [], [], [], []
    r1, r2, r3 = REST_DEG
    for name in fingers:
        f = FINGERS.index(name)
        a1 = _lattice(flex_range_deg, r1, step_deg)
        a2 = _lattice(distal_range_deg, r2, step_deg)
        a3 = _lattice(abd_range_deg, r3, step_deg)
        g1, g2, g3 = (g.ravel() for g in np.meshgrid(a1, a2, a3, indexing="ij"))
        L1, L2 = _LENGTHS[name]
        t1, t12 = np.radians(g1), np.radians(g1 + g2)
        # finger plane: distal +y, palmar -z; abduction + yaw rotate about z
        y = L1 * np.cos(t1) + L2 * np.cos(t12)
        z = -(L1 * np.sin(t1) + L2 * np.sin(t12))
        yaw = np.radians(g3 + _YAW[name])
        p = np.stack([-y * np.sin(yaw), y * np.cos(yaw), z], axis=1) + np.asarray(_BASES[name])
        c = np.abs(g1 - r1) + np.abs(g2 - r2) + np.abs(g3 - r3)
        ang = np.zeros((len(p), N_DOFS), np.float32)
        s = FINGER_DOFS[name]
        ang[:, s.start] = np.radians(g1)
        ang[:, s.start + 1] = np.radians(g3)
        ang[:, s.start + 2] = np.radians(g2)
        keep = np.ones(len(p), dtype=bool)
        if with_box:
            keep = p[:, 2] > BOX_TOP_Z + TIP_RADIUS_M - 1e-12
        pts_all.append(p[keep])
        cost_all.append(c[keep])
        fing_all.append(np.full(int(keep.sum()), f, np.int8))
        ang_all.append(ang[keep])
    meta = {
        "object": {
            "name": "synthetic-box" if with_box else "none",
            "hash": "synthetic",
            "units": "m",
            "source": "builtin:synthetic",
        },
        "grasp": {"template": "synthetic", "roles": {f: ("free" if f in fingers else "grasping") for f in FINGERS}},
        "step_deg": float(step_deg),
        "backend": "synthetic",
        "blockers": [],
        "elements": ["centre"],
        "wrist_pose": np.eye(4).tolist(),
    }
    return GraV(
        points=np.concatenate(pts_all),
        cost=np.concatenate(cost_all),
        finger=np.concatenate(fing_all),
        element=np.zeros(sum(len(p) for p in pts_all), np.int8),
        joint_angles=np.concatenate(ang_all),
        metadata=meta,
    )


def _lattice(rng: tuple[float, float], rest: float, step: float) -> np.ndarray:
    lo = rest - step * np.floor((rest - rng[0]) / step + 1e-9)
    hi = rest + step * np.floor((rng[1] - rest) / step + 1e-9)
    return np.arange(lo, hi + step / 2, step)
