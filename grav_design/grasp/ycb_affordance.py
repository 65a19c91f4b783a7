"""Import the YCB-Affordance grasp annotations (Corona et al., CVPR 2020) as our Grasps.

The annotations are research-only: they are read in place from a folder the user gives
(``DIR/ycb_affordance/grasps.jsonl``, ``DIR/ycb_affordance/mano_rest_joints.json`` and the
scans ``DIR/ycb/<ycb_id>.ply``); nothing of them is stored in this package. Each record holds
MANO joint rotations (``mano_pose``, 48 axis-angle values) and a translation (``mano_trans``).

Pipeline per record (docs/ycb-affordance.md):

1. **Pose** MANO's 16 joints (:func:`grav_design.grasp.mano.pose_mano`, the README's forward
   kinematics on MANO's rest joints) and estimate the 5 fingertips along the posed distal bones.
2. **Fit** our hand to the 21 points (:func:`grav_design.grasp.fit.fit_positions`: wrist pose
   and 21 joint angles within the RoM). The default hand is :func:`mano_hand`: the default
   preset with MANO's segment lengths and base joints. ``hand=H`` retargets: H takes the same
   joint angles and wrist pose, and step 3 re-closes its fingers onto the surface.
3. **Close** the digits the record's Feix type requires (:mod:`grav_design.grasp.taxonomy`;
   hand-reference.md §6.2) onto the surface with the smallest joint changes within the RoM
   (a bounded least-squares problem on a signed distance grid of the scan), with the wrist
   fixed; only when a required digit still cannot reach, or the palm is inside the object,
   the wrist moves too (penalised; how much is reported).
4. **Resolve penetration** with the smallest change: every capsule and palm sample is kept
   outside the object in step 3; if the exact check (python-fcl) still finds a part deeper
   than :data:`PENETRATION_TOL_M`, step 3 runs again with a wider margin.
5. **Roles** from the taxonomy: required digits are ``"grasping"``, bracketed (optional) ones
   only when they touch, the others ``"free"``. The exact contacts confirm it: a required digit
   whose phalanges stay farther than :data:`TOUCH_M` from the object is kept grasping and
   reported, with the reason, in ``placement["unconfirmed"]`` and the grasp's notes.

The code lives in sibling modules, whose public names this module re-exports:
:mod:`~grav_design.grasp.ycb_affordance_data` (records, scans, the sampled hand),
:mod:`~grav_design.grasp.ycb_affordance_close` (closing onto the surface, until valid) and
:mod:`~grav_design.grasp.ycb_affordance_report` (summaries of a run); this one imports records.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.core import Grasp
from grav_design.grasp.fit import fit_positions
from grav_design.grasp.mano import FINGER_MANO, mano_points
from grav_design.grasp.orders import to_hand_joints
from grav_design.grasp.taxonomy import feix_type
from grav_design.grasp.validity import validate
from grav_design.grasp.ycb_affordance_close import (
    BAND_MARGIN_RAD,
    MARGIN_M,
    MAX_ROTATION_RAD,
    MAX_TRANSLATION_M,
    NEAR_DIGIT_M,
    OVERLAP_ALLOWED_M,
    PENETRATION_TOL_M,
    REPAIR_PALM_WITHIN_M,
    TARGET_GAP_M,
    TOUCH_M,
    W_ANGLE,
    W_BAND,
    W_GAP,
    W_JOINT,
    W_PENETRATION,
    W_ROTATION,
    W_TRANSLATION,
    WRIST_NEEDED_M,
    Closing,
    _close_until_valid,
    _close_without_penetration,
    _exact_contacts,
    _wrist_move_pays,
    close_digits,
    template_name,
)
from grav_design.grasp.ycb_affordance_data import (
    GRID_BAND_M,
    GRID_SPACING_M,
    OBJECT_CACHE,
    SAMPLE_STEP_M,
    AffordanceRecord,
    HandSamples,
    MeshMissing,
    data_paths,
    get_record,
    hand_samples,
    load_scan,
    mano_hand,
    mesh_path,
    read_records,
    read_rest,
    rest_path,
)
from grav_design.grasp.ycb_affordance_report import ImportResult, summarize
from grav_design.hand import get_hand
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS, JOINTS

__all__ = [
    "BAND_MARGIN_RAD",
    "GRID_BAND_M",
    "GRID_SPACING_M",
    "IMPORT_VERSION",
    "MANO_FINGER_RADIUS_M",
    "MARGIN_M",
    "MATCHED_JOINTS",
    "MAX_ROTATION_RAD",
    "MAX_TRANSLATION_M",
    "NEAR_DIGIT_M",
    "OBJECT_CACHE",
    "OVERLAP_ALLOWED_M",
    "PENETRATION_TOL_M",
    "REPAIR_PALM_WITHIN_M",
    "SAMPLE_STEP_M",
    "TARGET_GAP_M",
    "TOUCH_M",
    "W_ANGLE",
    "W_BAND",
    "W_GAP",
    "W_JOINT",
    "W_PENETRATION",
    "W_ROTATION",
    "W_TRANSLATION",
    "WRIST_NEEDED_M",
    "AffordanceRecord",
    "Closing",
    "GravError",
    "HandSamples",
    "ImportResult",
    "MeshMissing",
    "annotation_gaps",
    "close_digits",
    "data_paths",
    "get_record",
    "hand_samples",
    "import_all",
    "import_points",
    "load_scan",
    "load_ycb_affordance_record",
    "mano_hand",
    "mesh_path",
    "read_records",
    "read_rest",
    "rest_path",
    "summarize",
    "template_name",
    "ycb_affordance_grasp",
    "_close_until_valid",
    "_exact_contacts",
    "_point_distance",
    "_wrist_move_pays",
]

#: Bumped whenever the import's numbers change (datasets keyed on it recompute).
IMPORT_VERSION = 5

#: Finger radius subtracted from a posed MANO joint centre when the annotation's own gaps are
#: measured (the issue's convention: a touching finger's joint centre lies one radius out), metres.
MANO_FINGER_RADIUS_M = 0.008

#: The 16 of our joints that MANO has too (all but the tips), by anatomy: wrist, finger
#: MCP/PIP/DIP, thumb CMC/MCP/IP.
MATCHED_JOINTS: tuple[str, ...] = tuple(j for j in JOINTS if not j.endswith("_tip"))
_MATCHED = np.array([JOINTS.index(j) for j in MATCHED_JOINTS])


_TREES: dict[int, Any] = {}


def _vertex_tree(obj):
    """KD-tree of the scan's vertices (cached per object)."""
    key = id(obj.mesh)
    hit = _TREES.get(key)
    if hit is None or hit[0] is not obj.mesh:
        from scipy.spatial import cKDTree

        if len(_TREES) >= OBJECT_CACHE:
            _TREES.clear()
        hit = _TREES[key] = (obj.mesh, cKDTree(np.asarray(obj.mesh.vertices, dtype=float)))
    return hit[1]


def _point_distance(obj, grid, pts: np.ndarray) -> np.ndarray:
    """Signed distance (metres) of points to the scan: the grid (exact up to its band, 2.5 mm
    nodes) near the surface; farther out the distance to the nearest scan vertex (an upper bound,
    at most half an edge too long)."""
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    d = grid.sample(pts)
    far = d > 0.8 * grid.band
    if np.any(far):
        d[far] = _vertex_tree(obj).query(pts[far])[0]
    return d


def _polygon_samples(corners: np.ndarray, step: float = 0.004) -> np.ndarray:
    """Points on the fan triangulation of a (convex-ish) polygon given by its corners."""
    c = corners.mean(axis=0)
    out = [corners]
    for i in range(len(corners)):
        p, q = corners[i], corners[(i + 1) % len(corners)]
        k = max(1, int(math.ceil(max(np.linalg.norm(p - c), np.linalg.norm(q - c)) / step)))
        for a in range(k + 1):
            for b in range(k + 1 - a):
                out.append((c + (p - c) * a / k + (q - c) * b / k)[None])
    return np.concatenate(out)


def annotation_gaps(points21: np.ndarray, obj, grid, palm_thickness_m: float) -> tuple[dict[str, float], float]:
    """The annotation's own gaps (metres) from its posed MANO joints (MANO order, 21 points).

    Per digit: its closest joint centre or estimated tip (the thumb's CMC excluded, as for our
    hand) minus :data:`MANO_FINGER_RADIUS_M`. Palm: the polygon through the posed wrist and the
    four finger base joints, minus half our palm's thickness (our palm slab is that polygon's
    outline, widened at the wrist, with that thickness).
    """
    d = _point_distance(obj, grid, points21)
    gaps = {}
    for f, ((a, b, c), tip) in FINGER_MANO.items():
        idx = [b, c, 16 + tip] if f == "thumb" else [a, b, c, 16 + tip]
        gaps[f] = float(d[idx].min()) - MANO_FINGER_RADIUS_M
    corners = points21[[0, 1, 4, 10, 7]]  # wrist, index, middle, ring, little base joints
    palm = float(_point_distance(obj, grid, _polygon_samples(corners)).min()) - palm_thickness_m / 2.0
    return gaps, palm


def _unconfirmed_reason(hand, angles, finger: str, gap_m: float, closing: Closing, annotation_gap_m: float) -> str:
    """Why a required digit does not touch after the closing (one clause, no final period)."""
    sl = FINGER_DOFS[finger]
    at_max = [
        DOFS[i]
        for i in range(sl.start, sl.stop)
        if DOFS[i].endswith(":flex") and angles[i] >= hand.rom_max[i] - math.radians(1.0)
    ]
    if at_max:
        why = f"its flexion is at the end of its range of motion ({', '.join(at_max)})"
    elif closing.wrist_used:
        why = (
            f"reaching it would push another part of the hand into the object or lift the other contacts "
            f"(the wrist moved {closing.moved_m * 1000:.1f} mm, {math.degrees(closing.rotated_rad):.1f} deg)"
        )
    elif closing.wrist_tried is not None:
        why = (
            f"moving the wrist would not bring it onto the object either, so the wrist stays where the "
            f"annotation put it (a move of {closing.wrist_tried[0] * 1000:.1f} mm, "
            f"{math.degrees(closing.wrist_tried[1]):.1f} deg was tried)"
        )
    else:
        why = "reaching it would push another part of the hand into the object"
    return (
        f"the {finger} stays {gap_m * 1000:.1f} mm from the object (the annotation's own: "
        f"{annotation_gap_m * 1000:.1f} mm): {why}"
    )


def _records(fit_hand, retarget, fit, ft, cl, passes, repair, palm_c, roles, g) -> tuple[dict, dict]:
    """``(placement, metrics)`` of :func:`import_points` (JSON-friendly, mm) without ``seconds``."""
    err_before, err_after, worst = g["err_before"], g["err_after"], g["worst"]
    ann_gaps, ann_palm, taxonomy = g["ann_gaps"], g["ann_palm"], g["taxonomy"]
    required, optional, unconfirmed, req_gap = g["required"], g["optional"], g["unconfirmed"], g["req_gap"]
    imp = {
        "method": "joint positions",
        "fit_hand": fit_hand.name,
        "retargeted": bool(retarget),
        "fit_rms_mm": round(float(fit["rms_mm"]), 4),
        "joint_error_before_mm": {
            "median": round(float(np.median(err_before[_MATCHED])) * 1000, 3),
            "max": round(float(err_before[_MATCHED].max()) * 1000, 3),
        },
        "joint_error_mm": {
            "median": round(float(np.median(err_after[_MATCHED])) * 1000, 3),
            "max": round(float(err_after[_MATCHED].max()) * 1000, 3),
        },
        "passes": passes,
        "validity_repair": repair,
        **cl.summary(),
    }
    placement = {
        "source": "ycb-affordance",
        "taxonomy": int(taxonomy),
        "taxonomy_name": ft.name,
        "required": list(required),
        "optional": list(optional),
        "unconfirmed": unconfirmed,
        "import": imp,
        "required_gap_mm": {f: round(v * 1000.0, 3) for f, v in req_gap.items()},
        "palm_gap_mm": round(palm_c["distance_mm"], 3),
        "annotation_palm_gap_mm": round(ann_palm * 1000.0, 3),
        "annotation_gap_mm": {f: round(v * 1000.0, 3) for f, v in ann_gaps.items()},
    }
    metrics = {
        "taxonomy": int(taxonomy),
        "palm_opposition": ft.palm_opposition,
        "required": list(required),
        "required_gap_mm": {f: round(v * 1000.0, 4) for f, v in req_gap.items()},
        "tip_gap_mm": [round(v * 1000.0, 4) for v in req_gap.values()],
        "all_grasping": all(v <= TOUCH_M for v in req_gap.values()),
        "all_within_3mm": all(v <= 0.003 for v in req_gap.values()),
        "unconfirmed": unconfirmed,
        "max_penetration_mm": round(worst * 1000.0, 4),
        "joint_error_before_mm": [round(float(v) * 1000.0, 4) for v in err_before[_MATCHED]],
        "joint_error_after_mm": [round(float(v) * 1000.0, 4) for v in err_after[_MATCHED]],
        "palm_gap_mm": round(palm_c["distance_mm"], 4),
        "annotation_palm_gap_mm": round(ann_palm * 1000.0, 4),
        "annotation_required_gap_mm": {f: round(ann_gaps[f] * 1000.0, 4) for f in required},
        "wrist_moved": cl.wrist_used,
        "wrist_moved_mm": round(cl.moved_m * 1000.0, 4),
        "wrist_rotated_deg": round(math.degrees(cl.rotated_rad), 4),
        "max_angle_change_deg": round(math.degrees(cl.max_angle_change_rad), 4),
        "free_fingers": [f for f in FINGERS if roles[f] == "free"],
    }
    return placement, metrics


def import_points(
    points21, obj, grid, taxonomy: int, hand=None, fit_hand=None, mass_g: float | None = None
) -> dict[str, Any]:
    """Import one annotated hand given as 21 points (MANO order: 16 joints + 5 tips, object frame).

    Parameters
    ----------
    points21 : (21, 3) float, metres — posed MANO joints and estimated tips
    obj : GraspObject (the scan), grid : its SDFGrid
    taxonomy : Feix type (1-33): which digits are required
    hand : Hand, optional — the hand of the grasp (default ``fit_hand``); another hand takes the
        fitted joint angles and wrist pose and is re-closed onto the surface
    fit_hand : Hand — the hand fitted to the points (the MANO-sized hand for the annotations)
    mass_g : float, optional — the object's mass for the validity check the closing aims at

    Returns
    -------
    dict with ``hand``, ``angles``, ``wrist_pose``, ``roles``, ``contacts``, ``palm_contact``,
    ``notes``, ``placement`` (JSON-friendly) and ``metrics`` (per-record numbers, mm).
    """
    t0 = time.perf_counter()
    ft = feix_type(taxonomy)
    fit_hand = hand if fit_hand is None else fit_hand
    if fit_hand is None:
        raise GravError("import_points needs the hand to fit (fit_hand).")
    hand = fit_hand if hand is None else hand
    retarget = hand != fit_hand
    P = np.asarray(points21, dtype=float)
    target = to_hand_joints(P, "mano")  # our JOINTS order
    fit = fit_positions(fit_hand, P, "mano")
    q_fit = np.clip(fit["angles"], hand.rom_min, hand.rom_max)
    W_fit = fit["wrist_pose"]

    def joint_err(q, W):
        pos = hand.fk(q) @ W[:3, :3].T + W[:3, 3]
        return np.linalg.norm(pos - target, axis=1)

    err_before = joint_err(q_fit, W_fit)
    S = hand_samples(hand)
    required = tuple(f for f in ft.required if f in S.phalanges)
    optional = tuple(f for f in ft.optional if f in S.phalanges)
    cl, (contacts, palm_c, worst, touch), passes = _close_without_penetration(hand, grid, obj, q_fit, W_fit, required)

    def roles_of(touch):
        return {
            f: ("grasping" if f in required or (f in optional and touch.get(f, math.inf) <= TOUCH_M) else "free")
            for f in FINGERS
        }

    roles = roles_of(touch)
    cl, (contacts, palm_c, worst, touch), validity, repair = _close_until_valid(
        hand, grid, obj, taxonomy, required, cl, (contacts, palm_c, worst, touch), roles_of, W_fit, q_fit, mass_g
    )
    roles = roles_of(touch)
    angles, pose = cl.angles, cl.wrist_pose
    err_after = joint_err(angles, pose)
    ann_gaps, ann_palm = annotation_gaps(P, obj, grid, fit_hand.palm.thickness_m)
    unconfirmed = {
        f: _unconfirmed_reason(hand, angles, f, touch[f], cl, ann_gaps[f])
        for f in required
        if touch.get(f, math.inf) > TOUCH_M
    }
    notes = [s + "." for s in unconfirmed.values()]
    if cl.wrist_used:
        notes.append(
            f"the wrist moved {cl.moved_m * 1000:.1f} mm and turned {math.degrees(cl.rotated_rad):.1f} deg "
            "to bring the required digits onto the object."
        )
    if repair.get("palm_first_kept"):
        notes.append(
            f"the hand slid {repair['palm_first_mm']:.1f} mm along its palm normal onto the object and the digits "
            "re-closed, so that the palm proper touches and the grip holds."
        )
    if repair.get("squeeze_kept"):
        notes.append(
            "the grip did not hold as annotated: every segment of the digits near the object closed onto it "
            "(larger joint changes), so that the grip holds."
        )
    if repair.get("thumb_opposed_kept"):
        notes.append(
            f"the thumb pad moved {repair['thumb_moved_mm']:.1f} mm onto the point across the object from the "
            "fingers' pads, so that the grip holds (the annotated thumb did not oppose them)."
        )
    if worst > PENETRATION_TOL_M:
        notes.append(f"the hand still penetrates the scan by {worst * 1000:.2f} mm after the closing.")
    req_gap = {f: touch.get(f, math.inf) for f in required}
    g = dict(err_before=err_before, err_after=err_after, ann_gaps=ann_gaps, ann_palm=ann_palm, worst=worst)
    g.update(taxonomy=taxonomy, required=required, optional=optional, unconfirmed=unconfirmed, req_gap=req_gap)
    placement, metrics = _records(fit_hand, retarget, fit, ft, cl, passes, repair, palm_c, roles, g)
    metrics["seconds"] = round(time.perf_counter() - t0, 4)
    fit_res = {j: round(float(r) * 1000.0, 4) for j, r in zip(JOINTS, err_after)}
    return {
        "hand": hand,
        "angles": angles,
        "wrist_pose": pose,
        "roles": roles,
        "contacts": contacts,
        "palm_contact": palm_c,
        "notes": notes,
        "placement": placement,
        "metrics": metrics,
        "fit_residual_mm": fit_res,
        "validity": validity,
    }


def ycb_affordance_grasp(hand, data_dir, record, mass_g=None):
    """Import one record: (Grasp, metrics dict), the grasp's ``validity`` recorded (not
    enforced; ``metrics["valid"]``). See :func:`load_ycb_affordance_record`."""
    t0 = time.perf_counter()
    rec = get_record(data_dir, record)
    obj, grid = load_scan(data_dir, rec)
    rest = read_rest(data_dir)
    fit_hand = mano_hand(data_dir)
    target = fit_hand if hand is None else get_hand(hand)
    P = mano_points(rest, rec.mano_pose, rec.mano_trans)
    out = import_points(P, obj, grid, rec.taxonomy, hand=target, fit_hand=fit_hand, mass_g=mass_g)
    placement = {
        "source": "ycb-affordance",
        "record": rec.index,
        "file": rec.file,
        "ycb_id": rec.ycb_id,
        "label": rec.label,
        **out["placement"],
    }
    grasp = Grasp(
        out["hand"],
        obj,
        out["wrist_pose"],
        out["angles"],
        out["roles"],
        template=template_name(rec.taxonomy),
        contacts=out["contacts"],
        fit_residual_mm=out["fit_residual_mm"],
        placement=placement,
        notes=out["notes"],
        palm_contact=out["palm_contact"],
    )
    grasp.validity = v = out["validity"]  # the check the closing aimed at (same pose, roles, mass)
    metrics = {
        "record": rec.index,
        "label": rec.label,
        **out["metrics"],
        "valid": v.ok,
        "failed_checks": [c.name for c in v.failed()],
        "validity_sentence": v.sentence(),
        "load_factor": round(v.load_factor, 4),
        "seconds": round(time.perf_counter() - t0, 4),
    }
    return grasp, metrics


def load_ycb_affordance_record(data_dir, record, hand=None, allow_invalid=False, mass_g=None):
    """Our Grasp for one YCB-Affordance record.

    Parameters
    ----------
    data_dir : path
        Folder holding ``ycb_affordance/grasps.jsonl`` (and ``mano_rest_joints.json``) and
        ``ycb/`` (read in place).
    record : str or int
        The record's ``file`` value (``data/grasps/obj_0_grasp_0.pickle``; its file name or stem
        also work) or its 0-based line number.
    hand : Hand, preset name or path, optional
        Default: :func:`mano_hand` (our hand with the annotations' MANO segment lengths). Another
        hand retargets the grasp: the same joint angles and wrist pose, fingers re-closed onto
        the surface.

    Returns
    -------
    Grasp
        ``object`` = the scan ``ycb/<ycb_id>.ply``; ``template`` = our name of the Feix type;
        ``placement`` records the source record, the taxonomy, the required digits, the
        unconfirmed ones with the reason, the palm gaps and the import's moves.

    allow_invalid : bool
        Return a record that fails its validity check (:mod:`grav_design.grasp.validity`)
        instead of refusing it with the sentence of its failed check.
    mass_g : float, optional
        The object's mass for the check (default: the scan's published YCB mass).

    Raises
    ------
    MeshMissing
        (a GravError) when the record's object has no scan: the record is skipped.
    GravError
        when the imported grasp fails its validity check (unless ``allow_invalid``).
    """
    g = ycb_affordance_grasp(hand, data_dir, record, mass_g=mass_g)[0]
    label = f"the imported record '{Path(str(g.placement.get('file', record))).stem}'"
    return validate(g, allow_invalid=allow_invalid, mass_g=mass_g, what=label)


def _import_one(hand, data_dir, rec, keep_grasp: bool = True) -> ImportResult:
    """One record's :class:`ImportResult` ("skipped" without a scan, "failed" with the reason)."""
    try:
        g, m = ycb_affordance_grasp(hand, data_dir, rec)
        return ImportResult(rec, "ok", None, g if keep_grasp else None, m)
    except MeshMissing as exc:
        return ImportResult(rec, "skipped", str(exc))
    except GravError as exc:
        return ImportResult(rec, "failed", str(exc))


def _import_object_job(args) -> list[ImportResult]:
    """A worker's share (one object's records, so each scan is read once per process); the
    grasps stay behind (the metrics carry what a summary needs)."""
    hand, data_dir, recs = args
    return [_import_one(hand, data_dir, rec, keep_grasp=False) for rec in recs]


def import_all(
    data_dir,
    hand=None,
    limit: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    records: Iterable | None = None,
    workers: int = 1,
) -> list[ImportResult]:
    """Import every record (or the first ``limit``, or the given ``records``: files or line
    numbers); absent scans are "skipped", errors "failed" with the reason.

    ``workers`` > 1: the records of one object per task on that many spawned processes (the
    results, in record order, then carry the metrics but not the grasps)."""
    if records is not None:
        records = [get_record(data_dir, r) for r in records]
    else:
        records = read_records(data_dir)
    if limit is not None:
        records = records[: max(0, int(limit))]
    if int(workers) > 1 and len(records) > 1:
        return _import_parallel(hand, data_dir, records, int(workers), progress)
    out = []
    for i, rec in enumerate(records):
        out.append(_import_one(hand, data_dir, rec))
        if progress:
            progress(i + 1, len(records))
    return out


def _import_parallel(hand, data_dir, records, workers: int, progress) -> list[ImportResult]:
    # lazy: process pools only for a parallel run (spawned, so numba/fcl state is never forked)
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    groups: dict[str, list] = {}
    for rec in records:
        groups.setdefault(rec.ycb_id, []).append(rec)
    tasks = sorted(groups.values(), key=len, reverse=True)  # the largest first: balanced workers
    out: list[ImportResult] = []
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(_import_object_job, (hand, data_dir, t)) for t in tasks]
        for fut in as_completed(futures):
            out += fut.result()
            if progress:
                progress(len(out), len(records))
    position = {r.index: i for i, r in enumerate(records)}  # the file's line numbers, unique
    return sorted(out, key=lambda r: position[r.record.index])
