"""Co-moved fingertips of layout candidates ("accidental activation", see docs/comovement.md).

For a candidate (a configuration of the widget's digit, or of a pinch pair) the other free
fingers move along by the hand's co-movement model (:mod:`grav_design.hand.comovement`), at
the candidate's configuration and along the straight joint-space path from the grasp pose to
it. Their fingertip centres there are the candidate's *shadows*: the layout keeps every other
widget at least ``min_spacing_mm`` plus its radius away from them.

A co-moved configuration is clipped by the neighbour's range of motion and by its own
collisions: when the neighbour's GraV (same lattice) does not contain the co-moved lattice node,
the co-movement is shortened (3/4, 1/2, 1/4 of it) until it does, or dropped (the contact holds
the finger). A neighbour without points in the GraV (free but not simulated) is clipped by its
range of motion only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from grav_design.grav import GraV
from grav_design.hand.comovement import FLEXION_DOFS, THRESHOLD_DEG, comoved_angles
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS
from grav_design.layout.candidates import GraspContext

#: At most this many samples of the straight joint-space path per candidate.
MAX_PATH_SAMPLES = 6
_SHRINK = (1.0, 0.75, 0.5, 0.25)


def _keys(k: np.ndarray) -> np.ndarray:
    """One int64 per integer lattice node (rows of up to 5 entries in [-512, 511])."""
    k = np.clip(np.asarray(k, dtype=np.int64), -512, 511) + 512
    out = np.zeros(len(k), dtype=np.int64)
    for c in range(k.shape[1]):
        out = out * 1024 + k[:, c]
    return out


@dataclass
class CoMovement:
    """The co-movement of one GraV's hand (built by :func:`from_grav`)."""

    E: np.ndarray
    ctx: GraspContext
    free: tuple[str, ...]
    step: float | None  # radians (None: no lattice check)
    valid: dict[str, np.ndarray] = field(default_factory=dict)  # finger -> sorted lattice keys
    notes: list[str] = field(default_factory=list)

    def _collision_clip(self, g: str, a: np.ndarray, moved: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if g not in self.valid or self.step is None:
            return a, moved
        sl = FINGER_DOFS[g]
        q0 = self.ctx.angles[sl]
        d = a[:, sl] - q0
        done = ~moved
        out = a.copy()
        for t in _SHRINK:
            if done.all():
                break
            k = _keys(np.round(t * d / self.step))
            v = self.valid[g]  # sorted, unique
            at = np.minimum(np.searchsorted(v, k), len(v) - 1)
            ok = (v[at] == k) & ~done
            if t < 1.0:
                out[ok, sl] = q0 + t * d[ok]
            done |= ok
        blocked = ~done
        out[blocked] = self.ctx.angles
        moved = moved & ~blocked
        # a shortened co-movement may fall below the enslaving threshold
        gd = list(FLEXION_DOFS[g])
        small = np.degrees(np.abs(out[:, gd] - self.ctx.angles[gd]).sum(axis=1)) <= THRESHOLD_DEG
        out[small] = self.ctx.angles
        return out, moved & ~small

    def tips(self, q: np.ndarray, moving: tuple[str, ...]) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Co-moved neighbours of configurations ``q`` (N, 21) in which ``moving`` move on purpose.

        Returns dict g -> (tip centres (N, 3) object frame m, moved (N,) bool, angles (N, 21) rad).
        """
        hand = self.ctx.hand
        res = comoved_angles(self.E, self.ctx.angles, q, hand.rom_min, hand.rom_max, self.free, moving)
        out = {}
        gi = {f: i for i, f in enumerate(FINGERS)}
        for g, (a, moved) in res.items():
            if not moved.any():
                continue
            a, moved = self._collision_clip(g, a, moved)
            if not moved.any():
                continue
            tip = np.zeros((len(a), 3))
            sel = np.flatnonzero(moved)
            cen = np.asarray(hand.elements(a[sel], ("centre",))["centre"], dtype=np.float64).reshape(len(sel), 5, 3)
            tip[sel] = self.ctx.to_object(cen[:, gi[g]])
            out[g] = (tip, moved, a)
        return out

    def shadows(self, q: np.ndarray, moving: list[tuple[str, ...]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Shadows of candidates: configurations ``q`` (C, 21), the moving digits of each.

        Samples the straight path ``q0 + t (q - q0)`` at ``t = k/m``, ``k = 1..m``, with
        ``m = ceil(largest joint change / lattice step)`` (at most :data:`MAX_PATH_SAMPLES`).

        Returns points (S, 3) object frame m, owner (S,) candidate row, finger (S,) FINGERS index.
        """
        q = np.asarray(q, dtype=np.float64).reshape(-1, len(DOFS))
        q0 = self.ctx.angles
        step = self.step if self.step else math.radians(5.0)
        m = np.clip(np.ceil(np.abs(q - q0).max(axis=1, initial=0.0) / step - 1e-9), 1, MAX_PATH_SAMPLES).astype(int)
        pts, own, fin = [], [], []
        for mv in sorted(set(moving)):
            rows = np.flatnonzero(np.array([x == mv for x in moving], dtype=bool))
            # every (candidate, path sample) of this group at once
            reps = m[rows]
            cand = np.repeat(rows, reps)
            t = np.concatenate([np.arange(1, r + 1) / r for r in reps]) if len(reps) else np.zeros(0)
            qq = q0 + t[:, None] * (q[cand] - q0)
            for g, (tip, moved, _) in self.tips(qq, mv).items():
                pts.append(tip[moved])
                own.append(cand[moved])
                fin.append(np.full(int(moved.sum()), FINGERS.index(g), np.int64))
        if not pts:
            return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(pts), np.concatenate(own).astype(np.int64), np.concatenate(fin)


def from_grav(grav: GraV, E: np.ndarray, ctx: GraspContext) -> CoMovement:
    """The co-movement of a GraV: free fingers from the grasp roles, lattices from the GraV."""
    roles = ctx.roles or {}
    notes = []
    if roles:
        free = tuple(f for f in FINGERS if roles.get(f) == "free")
    else:
        free = tuple(grav.fingers)
        notes.append("the GraV's grasp has no roles, so only its simulated fingers were taken as free")
    step = grav.step_deg
    step_r = math.radians(step) if step else None
    valid = {}
    for g in free:
        if not E[:, FINGERS.index(g)].any():
            continue  # nothing moves it along
        m = grav.finger_mask(g)
        if not m.any() or step_r is None:
            notes.append(
                f"the {g} is free but has no points in the GraV, so its co-movement is clipped by its "
                "range of motion only"
            )
            continue
        sl = FINGER_DOFS[g]
        k = np.round((grav.joint_angles[m][:, sl].astype(np.float64) - ctx.angles[sl]) / step_r)
        keys = np.sort(_keys(k))  # sorted unique (np.unique's hashing is slower here)
        valid[g] = keys[np.concatenate([[True], keys[1:] != keys[:-1]])] if len(keys) else keys
    return CoMovement(np.asarray(E, dtype=np.float64), ctx, free, step_r, valid, notes)
