"""Result assembly of a simulation: the flood fills' lattice nodes turned into the GraV's points,
costs and joint angles (chunked, into preallocated arrays), its opposition points and metadata."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from grav_design.errors import GravError
from grav_design.grav import OPPOSITION, GraV
from grav_design.hand.names import DOFS, ELEMENTS, FINGERS
from grav_design.simulate.cost import finger_costs
from grav_design.simulate.opposition import (
    opposition_points,
)
from grav_design.simulate.problem import FingerProblem, _transform


@dataclass
class _Fill:
    """One finger's flood fill inside :func:`simulate`: the lattice nodes it reached (compact
    ints; None once written, unless opposition points need them again) and what it cost."""

    problem: FingerProblem
    valid: np.ndarray | None
    n_evaluated: int
    seconds: float
    cpu_seconds: float


def _object_meta(obj) -> dict[str, Any] | None:
    if obj is None:
        return None
    return {
        "name": getattr(obj, "name", None),
        "hash": getattr(obj, "content_hash", None),
        "units": getattr(obj, "units_in", None),
        "source": getattr(obj, "source", None),
        "watertight": bool(getattr(obj, "watertight", False)),
    }


def _grasp_meta(grasp) -> Any:
    if hasattr(grasp, "to_dict"):
        try:
            return grasp.to_dict()
        except Exception:  # noqa: BLE001 - metadata must not break a finished simulation
            pass
    return {
        "template": getattr(grasp, "template", None),
        "angles_deg": np.degrees(np.asarray(grasp.angles, dtype=float)).round(6).tolist(),
        "roles": dict(getattr(grasp, "roles", {}) or {}),
    }


#: rows per pass when the points are written: the temporaries (angles, tips, costs) stay near 15 MB at any step
CHUNK = 65_536


def finger_stats(fill: _Fill, n_points: int, seconds: float, cpu_seconds: float) -> dict[str, Any]:
    """``metadata["fingers"][f]`` of one finger's fill (its lattice, what it cost, its points)."""
    p = fill.problem
    assert fill.valid is not None
    return {
        "configurations_evaluated": int(fill.n_evaluated),
        "configurations_reachable": int(len(fill.valid)),
        "seconds": round(fill.seconds + seconds, 6),
        "cpu_seconds": round(fill.cpu_seconds + cpu_seconds, 6),
        "points": n_points,
        "lattice_size": p.lattice_size,
        "lattice_lower": p.lower.tolist(),
        "lattice_upper": p.upper.tolist(),
        "lattice_range_deg": [np.degrees(p.range_lo).tolist(), np.degrees(p.range_hi).tolist()],
        "dofs": list(p.dof_names),
    }


def write_points(
    fills: list[_Fill], names: Sequence[str], scene, hand, angles: np.ndarray, forbid: list, keep_nodes: bool
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Points, costs and joint angles of every fill, written once into preallocated arrays
    (chunked), and the per-finger metadata. The fills' lattice nodes are released once written
    unless ``keep_nodes`` (opposition points need them again)."""
    cap = sum(len(fl.valid) for fl in fills if fl.valid is not None) * len(names)
    out: dict[str, np.ndarray] = {
        "points": np.empty((cap, 3)),
        "cost": np.empty(cap),
        "w": np.empty(cap),
        "m": np.empty(cap),
        "finger": np.empty(cap, np.int8),
        "element": np.empty(cap, np.int8),
        "joints": np.empty((cap, len(DOFS)), np.float32),
    }
    R, t = scene.T[:3, :3], scene.T[:3, 3]
    angles32 = angles.astype(np.float32)
    pos = 0
    fmeta: dict[str, Any] = {}
    for fill in fills:
        p, valid = fill.problem, fill.valid
        assert valid is not None  # set to None only below, after its points are written
        t0, c0 = time.perf_counter(), time.process_time()
        n_points = 0
        for e in names:
            for s0 in range(0, len(valid), CHUNK):
                q = p.angles(valid[s0 : s0 + CHUNK])
                pts = _transform(p.elements(q, (e,))[e], R, t)
                costs = finger_costs(p.finger, q, p.q0, hand.stiffness)
                if forbid:
                    keep = np.ones(len(pts), dtype=bool)
                    for b in forbid:
                        keep &= ~b.contains(pts, scene.object, spacing=scene.spacing)
                    pts, q = pts[keep], q[keep]
                    costs = {k: v[keep] for k, v in costs.items()}
                n = len(pts)
                sl = slice(pos, pos + n)
                out["points"][sl] = pts
                out["cost"][sl] = costs["total_rotation_deg"]
                out["w"][sl] = costs["weighted_deg"]
                out["m"][sl] = costs["max_joint_deg"]
                out["finger"][sl] = FINGERS.index(p.finger)
                out["element"][sl] = ELEMENTS.index(e)
                out["joints"][sl] = angles32
                out["joints"][sl, p.dof_slice] = q
                pos += n
                n_points += n
        fmeta[p.finger] = finger_stats(fill, n_points, time.perf_counter() - t0, time.process_time() - c0)
        if not keep_nodes:  # written: the lattice nodes are needed again only for opposition points
            fill.valid = None
            del valid
    if pos < cap:
        out = {k: v[:pos].copy() for k, v in out.items()}  # forbid removed points: release the rest
    return out, fmeta


def add_opposition(
    out: dict[str, np.ndarray],
    fills: list[_Fill],
    pairs,
    hand,
    angles: np.ndarray,
    scene,
    opp_tol: float,
    contact_tolerance_mm: float,
    forbid: list,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """``out`` with the opposition points of every thumb-finger pair appended, and their metadata."""
    R, t = scene.T[:3, :3], scene.T[:3, 3]
    by_finger: dict[str, tuple[FingerProblem, np.ndarray]] = {}
    for fill in fills:
        assert fill.valid is not None  # kept for the opposition points (pairs is not empty)
        by_finger[fill.problem.finger] = (fill.problem, fill.valid)
    extra = []
    opp_meta: dict[str, Any] = {}
    for t_name, f_name in pairs:
        if t_name not in by_finger or f_name not in by_finger:
            missing = t_name if t_name not in by_finger else f_name
            raise GravError(
                f"the opposition pair {t_name}:{f_name} needs the {missing}, which has no segments left to move."
            )
        (pt, vt), (pf, vf) = by_finger[t_name], by_finger[f_name]
        opp = opposition_points(
            pt,
            pf,
            vt,
            vf,
            hand,
            angles,
            (R, t),
            tolerance_mm=opp_tol,
            contact_tolerance_m=contact_tolerance_mm / 1000.0,
            forbid=forbid,
            scene=scene,
        )
        n = len(opp["points"])
        extra.append(
            {
                "points": opp["points"],
                "cost": opp["cost"],
                "w": opp["weighted"],
                "m": opp["max_joint"],
                "finger": np.full(n, FINGERS.index(f_name), np.int8),
                "element": np.full(n, OPPOSITION, np.int8),
                "joints": opp["joints"],
            }
        )
        opp_meta[f"{t_name}:{f_name}"] = {
            "points": n,
            "pad_pairs_checked": opp["pairs_checked"],
            "pad_pairs_touching": opp["pairs_touching"],
            "tolerance_mm": opp_tol,
            "pulp_overlap_mm": opp["pulp_overlap_mm"],
            "seconds": round(opp["seconds"], 6),
            "cpu_seconds": round(opp["cpu_seconds"], 6),
        }
    out = {k: np.concatenate([out[k]] + [e[k] for e in extra]) for k in out}
    return out, opp_meta


def make_grav(out: dict[str, np.ndarray], meta: dict[str, Any]) -> GraV:
    """The GraV of the assembled arrays and metadata."""
    return GraV(
        points=out["points"],
        cost=out["cost"],
        finger=out["finger"],
        element=out["element"],
        joint_angles=out["joints"],
        costs={"weighted_deg": out["w"], "max_joint_deg": out["m"]},
        metadata=meta,
    )


def run_metadata(
    hand, scene, grasp, step: float, backend: str, blk, names, fmeta, settings: dict[str, Any]
) -> dict[str, Any]:
    """The GraV's metadata (hand, joint model, object, grasp, wrist pose, step, backend,
    blockers, elements, per-finger statistics, then ``settings`` in order)."""
    meta = {
        "hand": hand.to_dict() if hasattr(hand, "to_dict") else None,
        "joint_model": hand.joint_model_parameters(),
        "object": _object_meta(scene.object),
        "grasp": _grasp_meta(grasp),
        "wrist_pose": scene.T.tolist(),
        "step_deg": step,
        "backend": backend,
        "blockers": [b.to_dict() for b in blk],
        "elements": list(names),
        "fingers": fmeta,
    }
    meta.update(settings)
    return meta
