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
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.core import Grasp, compute_contacts, deepest_penetration_m, digit_gaps_m
from grav_design.grasp.fit import fit_positions
from grav_design.grasp.mano import (
    FINGER_MANO,
    REST_FILE,
    ManoRest,
    mano_points,
    matrix_to_rotvec,
    projected_levenberg_marquardt,
    read_mano_rest,
    rotvec_to_matrix,
)
from grav_design.grasp.mano import mano_hand as _mano_hand
from grav_design.grasp.orders import to_hand_joints
from grav_design.grasp.taxonomy import TAXONOMY_NAMES, feix_type
from grav_design.grasp.templates import TEMPLATES
from grav_design.grasp.validity import (
    check_grasp,
    digit_pair_gaps,
    into_joint_band,
    joint_band_excess,
    named_part,
    validate,
)
from grav_design.hand import get_hand
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS, JOINTS
from grav_design.objects import load_object
from grav_design.objects.meshlock import MESH_QUERY_LOCK

#: Bumped whenever the import's numbers change (datasets keyed on it recompute).
IMPORT_VERSION = 3

#: A digit whose phalanges come within this distance of the object (exact) touches it, metres.
TOUCH_M = 0.005
#: Gap the closing aims at for the required digits (surface to surface), metres.
TARGET_GAP_M = 0.0005
#: Clearance the closing keeps for every sampled point of the hand, metres.
MARGIN_M = 0.0002
#: Exact penetration above which the closing runs again with a wider margin, metres.
PENETRATION_TOL_M = 0.001
#: After closing with the wrist fixed, the wrist moves too when a required digit is still
#: farther than this from the surface (or the hand is deeper than PENETRATION_TOL_M inside), metres.
WRIST_NEEDED_M = 0.002
#: Node spacing and band of the object's signed distance grid used by the closing, metres.
GRID_SPACING_M = 0.0025
GRID_BAND_M = 0.025
#: Axis sampling step of the capsules, metres.
SAMPLE_STEP_M = 0.002
#: Finger radius subtracted from a posed MANO joint centre when the annotation's own gaps are
#: measured (the issue's convention: a touching finger's joint centre lies one radius out), metres.
MANO_FINGER_RADIUS_M = 0.008

#: The 16 of our joints that MANO has too (all but the tips), by anatomy: wrist, finger
#: MCP/PIP/DIP, thumb CMC/MCP/IP.
MATCHED_JOINTS: tuple[str, ...] = tuple(j for j in JOINTS if not j.endswith("_tip"))
_MATCHED = np.array([JOINTS.index(j) for j in MATCHED_JOINTS])


class MeshMissing(GravError):
    """The record's object has no scan in ``DIR/ycb``: the record is skipped, not failed."""

    def __init__(self, record: "AffordanceRecord", path: Path):
        self.record = record
        self.path = path
        super().__init__(
            f"skipped record {record.index} ({record.file}): there is no scan of {record.ycb_id} ({path} is absent)."
        )


@dataclass(frozen=True)
class AffordanceRecord:
    """One annotated grasp (read in place, never stored)."""

    index: int
    file: str
    ycb_id: str
    taxonomy: int
    mano_pose: np.ndarray = field(repr=False)
    mano_trans: np.ndarray = field(repr=False)

    @property
    def taxonomy_name(self) -> str:
        return TAXONOMY_NAMES.get(self.taxonomy, f"type {self.taxonomy}")

    @property
    def label(self) -> str:
        return f"{self.ycb_id}_{self.taxonomy}"


# --- reading ---------------------------------------------------------------------------------------
def data_paths(data_dir) -> tuple[Path, Path]:
    """``(grasps.jsonl, scan folder)`` of a data folder.

    ``data_dir`` holds ``ycb_affordance/grasps.jsonl`` and ``ycb/``; the ``ycb_affordance``
    folder itself is accepted too (the scans are then its sibling ``ycb``).
    """
    d = Path(data_dir).expanduser()
    if not d.is_dir():
        raise GravError(f"the YCB-Affordance data folder {d} does not exist.")
    if (d / "grasps.jsonl").is_file():
        return d / "grasps.jsonl", d.parent / "ycb"
    g = d / "ycb_affordance" / "grasps.jsonl"
    if not g.is_file():
        raise GravError(f"{d} holds no ycb_affordance/grasps.jsonl (give the folder holding ycb_affordance/ and ycb/).")
    return g, d / "ycb"


_RECORDS: dict[tuple[str, float, int], list[AffordanceRecord]] = {}


def read_records(data_dir) -> list[AffordanceRecord]:
    """All records of ``grasps.jsonl`` in file order (0-based ``index`` = line number)."""
    path, _ = data_paths(data_dir)
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime, st.st_size)
    if key in _RECORDS:
        return _RECORDS[key]
    out = []
    with open(path, encoding="utf-8") as fh:
        for i, line in enumerate(fh):
            if not line.strip():
                continue
            try:
                d = json.loads(line)
                pose = np.asarray(d["mano_pose"], dtype=float)
                trans = np.asarray(d["mano_trans"], dtype=float)
                rec = AffordanceRecord(i, str(d["file"]), str(d["ycb_id"]), int(d["taxonomy"]), pose, trans)
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
                raise GravError(
                    f"line {i + 1} of {path} is not a YCB-Affordance record ({type(exc).__name__}: {exc})."
                ) from None
            if (
                pose.shape != (48,)
                or trans.shape != (3,)
                or not (np.all(np.isfinite(pose)) and np.all(np.isfinite(trans)))
            ):
                raise GravError(f"line {i + 1} of {path} needs 48 finite mano_pose values and 3 mano_trans values.")
            if not _YCB_ID.fullmatch(rec.ycb_id):
                # it names the scan file ycb/<ycb_id>.ply: no folders, no '..'
                raise GravError(
                    f"line {i + 1} of {path} has the ycb_id {rec.ycb_id!r}, which is not a YCB object name "
                    "(letters, digits, '_' and '-' only)."
                )
            out.append(rec)
    _RECORDS.clear()
    _RECORDS[key] = out
    return out


def get_record(data_dir, record) -> AffordanceRecord:
    """A record by its ``file`` value (or its file name) or its 0-based line number."""
    records = read_records(data_dir)
    if isinstance(record, AffordanceRecord):
        return record
    text = str(record).strip()
    if text.lstrip("-").isdigit() and not text.endswith(".pickle"):
        i = int(text)
        if not 0 <= i < len(records):
            raise GravError(
                f"record {i} is out of range (the file has {len(records)} records, 0 to {len(records) - 1})."
            )
        return records[i]
    for r in records:
        if r.file == text or Path(r.file).name == text or Path(r.file).stem == text:
            return r
    raise GravError(
        f"no YCB-Affordance record has file '{text}' (use a 'file' value such as {records[0].file} or a line number)."
    )


#: A YCB object name such as ``063-b_marbles``: it becomes a file name, so no separators or dots.
_YCB_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")


def mesh_path(data_dir, ycb_id: str) -> Path:
    """Path of the scan of ``ycb_id`` (may not exist)."""
    _, mesh_dir = data_paths(data_dir)
    return mesh_dir / f"{ycb_id}.ply"


# --- the object and its distance grid -----------------------------------------------------------------
# --- the object and its distance grid -----------------------------------------------------------------
#: How many scans (object + distance grid) stay in memory.
OBJECT_CACHE = 64
_OBJECTS: dict[str, tuple[Any, Any]] = {}


def load_scan(data_dir, record: AffordanceRecord):
    """(GraspObject, SDFGrid) of the record's scan (cached per path); MeshMissing when absent."""
    p = mesh_path(data_dir, record.ycb_id)
    if not p.is_file():
        raise MeshMissing(record, p)
    key = str(p.resolve())
    hit = _OBJECTS.get(key)
    if hit is not None:
        return hit
    from solvers.sdf import mesh_sdf  # lazy: numba kernels; keeps grav_design.grasp numba-free

    obj = load_object(p, units="m")
    grid = mesh_sdf(
        np.asarray(obj.mesh.vertices, dtype=np.float64),
        np.asarray(obj.mesh.faces, dtype=np.int64),
        spacing=GRID_SPACING_M,
        band=GRID_BAND_M,
    )
    if len(_OBJECTS) >= OBJECT_CACHE:
        _OBJECTS.pop(next(iter(_OBJECTS)))
    _OBJECTS[key] = (obj, grid)
    return obj, grid


# --- sampled hand geometry ------------------------------------------------------------------------------
class HandSamples:
    """Points on the hand for fast clearance checks against a distance grid.

    Every capsule axis is sampled every :data:`SAMPLE_STEP_M` (a sample's clearance is the grid
    distance minus the capsule radius) and the palm slab's surface on a regular grid
    (clearance = grid distance).

    Attributes
    ----------
    capsule_t : list of (k,) float — axis fractions per capsule
    radius : (M_c,) float, metres — per capsule sample
    capsule_of : (M_c,) int — capsule index of each sample
    finger_of : (M_c,) str
    distal : dict finger -> (k,) int — sample indices of the finger's last present segment
    palm : (M_p, 3) float, metres, hand frame
    """

    def __init__(self, hand):
        self.hand = hand
        caps = hand.capsules(np.zeros(len(hand.rom_min)))
        self.n_caps = len(caps.radius)
        t_list, rad, owner = [], [], []
        for s in range(self.n_caps):
            length = float(np.linalg.norm(caps.b[0, s] - caps.a[0, s]))
            k = max(2, int(math.ceil(length / SAMPLE_STEP_M)) + 1)
            t = np.linspace(0.0, 1.0, k)
            t_list.append(t)
            rad.append(np.full(k, caps.radius[s]))
            owner.append(np.full(k, s))
        self.t = np.concatenate(t_list)
        self.radius = np.concatenate(rad)
        self.capsule_of = np.concatenate(owner)
        self.finger_of = caps.finger[self.capsule_of]
        self.segment_of = caps.segment[self.capsule_of]
        self.distal: dict[str, np.ndarray] = {}
        for f in FINGERS:
            segs = np.flatnonzero(caps.finger == f)
            if len(segs):
                self.distal[f] = np.flatnonzero(self.capsule_of == segs[-1])
        #: per finger, the sample indices of its phalanges (the thumb metacarpal lies in the
        #: thenar eminence: its touching is the palm's, not the thumb's)
        self.phalanges: dict[str, np.ndarray] = {
            f: np.flatnonzero(
                (self.finger_of == f) & ~((self.finger_of == "thumb") & (self.segment_of == "metacarpal"))
            )
            for f in FINGERS
        }
        self.phalanges = {f: v for f, v in self.phalanges.items() if len(v)}
        self.palm = _palm_samples(hand.palm.vertices)

    def points(self, angles: np.ndarray, poses: np.ndarray, caps=None) -> np.ndarray:
        """(N, M_c + M_p, 3) sample points in the object frame for (N, 21) angles, (N, 4, 4) poses;
        ``caps``: ``hand.capsules(angles)`` when the caller has it."""
        caps = self.hand.capsules(angles) if caps is None else caps
        a = caps.a[:, self.capsule_of]
        b = caps.b[:, self.capsule_of]
        pts = a + self.t[None, :, None] * (b - a)
        pts = np.concatenate([pts, np.broadcast_to(self.palm, (len(pts),) + self.palm.shape)], axis=1)
        R = poses[:, None, :3, :3]
        return (
            pts[..., 0:1] * R[..., :, 0]
            + pts[..., 1:2] * R[..., :, 1]
            + pts[..., 2:3] * R[..., :, 2]
            + poses[:, None, :3, 3]
        )

    def clearance(self, grid, angles: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """(N, M) signed clearance of every sample (metres; negative = inside the object)."""
        pts = self.points(angles, poses)
        n, m = pts.shape[:2]
        sd = grid.sample(pts.reshape(-1, 3)).reshape(n, m)
        sd[:, : len(self.radius)] -= self.radius
        return sd

    def tip_gaps(self, clearance: np.ndarray) -> dict[str, np.ndarray]:
        """Per finger (N,) the smallest clearance of its distal segment's samples."""
        return {f: clearance[:, idx].min(axis=1) for f, idx in self.distal.items()}


def _palm_samples(vertices: np.ndarray, step: float = 0.01) -> np.ndarray:
    """Points on the palm slab's palmar and dorsal faces and its rim (hand frame)."""
    v = np.asarray(vertices, dtype=float)
    n = len(v) // 2
    out: list[np.ndarray] = []
    for face in (v[:n], v[n:]):
        centre = face.mean(axis=0)
        out.extend(face)
        for i in range(n):  # fan triangles (the outline is convex)
            p, q = face[i], face[(i + 1) % n]
            k = max(1, int(math.ceil(max(np.linalg.norm(p - centre), np.linalg.norm(q - centre)) / step)))
            for a in range(k + 1):
                for b in range(k + 1 - a):
                    out.append(centre + (p - centre) * a / k + (q - centre) * b / k)
    lo, hi = v[:n], v[n:]
    for i in range(n):  # rim: edges between the faces
        for j in (i, (i + 1) % n):
            for s in np.linspace(0, 1, 4):
                out.append(lo[j] + s * (hi[j] - lo[j]))
        p, q = 0.5 * (lo[i] + hi[i]), 0.5 * (lo[(i + 1) % n] + hi[(i + 1) % n])
        k = max(1, int(math.ceil(np.linalg.norm(q - p) / step)))
        for s in np.linspace(0, 1, k + 1):
            out.append(p + s * (q - p))
    pts = np.unique(np.round(np.asarray(out), 9), axis=0)
    return pts


_SAMPLES: dict[int, HandSamples] = {}


def hand_samples(hand) -> HandSamples:
    key = hash(hand)
    s = _SAMPLES.get(key)
    if s is None or s.hand != hand:
        s = HandSamples(hand)
        if len(_SAMPLES) > 8:
            _SAMPLES.clear()
        _SAMPLES[key] = s
    return s


# --- MANO's rest joints and the MANO-sized hand ----------------------------------------------------------
_RESTS: dict[tuple[str, float, int], ManoRest] = {}


def rest_path(data_dir) -> Path:
    """Path of ``mano_rest_joints.json`` beside ``grasps.jsonl``."""
    g, _ = data_paths(data_dir)
    return g.parent / REST_FILE


def read_rest(data_dir) -> ManoRest:
    """MANO's 16 rest joints from the data folder (cached per file)."""
    p = rest_path(data_dir)
    if not p.is_file():
        raise GravError(
            f"{p} is absent: the import by joint positions needs MANO's rest joints "
            "(mano_rest_joints.json beside grasps.jsonl)."
        )
    st = p.stat()
    key = (str(p.resolve()), st.st_mtime, st.st_size)
    if key not in _RESTS:
        _RESTS.clear()
        _RESTS[key] = read_mano_rest(p)
    return _RESTS[key]


def mano_hand(data_dir, base=None):
    """Our hand fitted to the annotations' MANO hand (:func:`grav_design.grasp.mano.mano_hand`
    on the data folder's rest joints): the default hand of the import and of the dataset."""
    return _mano_hand(read_rest(data_dir), base)


# --- closing the required digits onto the surface --------------------------------------------------------
#: Weights of the closing's residuals (all residuals are in metres): required-digit gap,
#: penetration of a sample below the margin, and the moves away from the fitted pose (per
#: radian of joint angle, per metre of wrist translation, per radian of wrist rotation).
W_GAP = 1.0
W_PENETRATION = 4.0
#: Weight of a joint's excess beyond the joint model's bands (per radian) in the repair closings.
W_BAND = 0.2
#: The repair closings aim this far inside the joint bands, radians (0.5 degree).
BAND_MARGIN_RAD = math.radians(0.5)
#: Overlap between two digits the repair closings allow (the check's limit is 2 mm), metres.
OVERLAP_ALLOWED_M = 0.001
W_ANGLE = 0.003
W_TRANSLATION = 0.1
W_ROTATION = 0.02
#: With the wrist free: weight of every joint's displacement from the start (per metre), so that
#: the hand pivots about its contacts rather than sliding off the annotated pose.
W_JOINT = 0.05
#: Bounds of the wrist adjustment: rotation (radians) and translation (metres) per axis.
MAX_ROTATION_RAD = 0.35
MAX_TRANSLATION_M = 0.04


@dataclass
class Closing:
    """Result of :func:`close_digits` (SI units; ``summary()`` gives mm / degrees)."""

    angles: np.ndarray
    wrist_pose: np.ndarray
    required: tuple[str, ...]
    wrist_used: bool
    moved_m: float
    rotated_rad: float
    max_angle_change_rad: float
    gap_grid: dict[str, float]
    min_clearance_grid: float
    evaluations: int
    #: (translation m, rotation rad) of a wrist move that was tried and not kept (it would not
    #: have brought the required digits onto the object), else None
    wrist_tried: tuple[float, float] | None = None

    def summary(self) -> dict[str, Any]:
        return {
            "wrist_moved": self.wrist_used,
            "wrist_moved_mm": round(self.moved_m * 1000.0, 3),
            "wrist_rotated_deg": round(math.degrees(self.rotated_rad), 3),
            "max_angle_change_deg": round(math.degrees(self.max_angle_change_rad), 3),
            "evaluations": self.evaluations,
            "wrist_move_tried_mm": None if self.wrist_tried is None else round(self.wrist_tried[0] * 1000.0, 3),
        }


def _poses(pose0: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(N, 4, 4): rotate the wrist pose by X[:, :3] (about the wrist) and translate by X[:, 3:6]."""
    n = len(X)
    out = np.zeros((n, 4, 4))
    out[:, :3, :3] = rotvec_to_matrix(X[:, :3]) @ pose0[:3, :3]
    out[:, :3, 3] = pose0[:3, 3] + X[:, 3:6]
    out[:, 3, 3] = 1.0
    return out


def _anchors(S: "HandSamples", obj, angles, pose, fingers, parts=None) -> dict[str, tuple[int, np.ndarray]]:
    """Per finger (or part, ``parts``: name -> sample indices), its sample nearest to the surface
    and the surface point nearest to it (exact)."""
    import trimesh

    pts = S.points(angles[None], pose[None])[0]
    rad = np.r_[S.radius, np.zeros(len(S.palm))]
    out = {}
    for f in fingers:
        idx = np.asarray((parts or {}).get(f, S.phalanges.get(f)), dtype=int)
        with MESH_QUERY_LOCK:  # the mesh's rtree is not safe to query from two threads
            closest, dist, _ = trimesh.proximity.closest_point(obj.mesh, pts[idx])
        k = int(np.argmin(np.asarray(dist) - rad[idx]))
        out[f] = (int(idx[k]), np.asarray(closest[k], dtype=float))
    return out


def close_digits(
    hand,
    grid,
    obj,
    angles,
    wrist_pose,
    required: Iterable[str],
    margin_m: float = MARGIN_M,
    allow_wrist: bool | None = None,
    max_iter: int = 40,
    parts: dict[str, np.ndarray] | None = None,
    within: dict[str, float] | None = None,
    band: bool = False,
) -> Closing:
    """Bring the required digits onto the surface with the smallest joint changes, nothing inside.

    A bounded least-squares problem (:func:`~grav_design.grasp.mano.projected_levenberg_marquardt`)
    over the 21 joint angles (within the RoM) and, in a second stage, the wrist pose. Residuals
    (metres): each required digit's gap (its phalanges' closest sample clearance) minus
    :data:`TARGET_GAP_M`; every capsule and palm sample below ``margin_m`` clearance; the moves
    away from the start (:data:`W_ANGLE` per radian, :data:`W_TRANSLATION` per metre,
    :data:`W_ROTATION` per radian). Distances come from the scan's signed distance grid; where
    it is clamped (farther than 80 % of its band) a digit's gap is measured to the surface point
    nearest to it at the start.

    Stage 1 keeps the wrist fixed. Stage 2 (only when ``allow_wrist`` is None and a required
    digit is still farther than :data:`WRIST_NEEDED_M` or the hand is deeper than
    :data:`PENETRATION_TOL_M` inside, or ``allow_wrist`` is True) frees the wrist (rotation about
    the wrist up to :data:`MAX_ROTATION_RAD` per axis, translation up to :data:`MAX_TRANSLATION_M`),
    with every joint's displacement from the start penalised too (:data:`W_JOINT`), from up to
    three starts (the stage-1 result, the fitted pose, and the wrist shifted so that the farthest
    required digit lands on its nearest surface point); the lowest cost wins.

    Parameters
    ----------
    hand : Hand
    grid : SDFGrid of the object (object frame, metres)
    obj : GraspObject (for the exact nearest surface points)
    angles : (21,) float, radians — start
    wrist_pose : (4, 4) float — start, hand -> object frame
    required : fingers to close onto the surface
    margin_m : float — clearance every sample keeps
    allow_wrist : bool or None — None: only if needed (see above)
    parts : dict name -> sample indices, optional
        Which samples a required name closes (default its phalanges): e.g. a digit's distal
        segment only (its pad), or ``"palm"`` with the palm slab's palmar-face samples (issue 24:
        the validity check's named parts).
    within : dict name -> metres, optional
        One-sided targets: the name's gap is pulled only while above this (default: two-sided,
        to :data:`TARGET_GAP_M`).
    band : bool
        Also keep the joints inside the anatomical joint model's bands
        (:func:`grav_design.grasp.validity.joint_band_excess`, weighted like a penetration).

    Returns
    -------
    Closing
    """
    S = hand_samples(hand)
    part_map = dict(parts or {})
    within = dict(within or {})
    names = FINGERS + tuple(k for k in part_map if k not in FINGERS)
    req = tuple(f for f in names if f in set(required) and (f in part_map or f in S.phalanges))
    idx_of: dict[str, np.ndarray] = {f: np.asarray(part_map.get(f, S.phalanges.get(f)), dtype=int) for f in req}
    rad_all = np.r_[S.radius, np.zeros(len(S.palm))]
    target = np.array([TARGET_GAP_M if f not in within else within[f] for f in req])
    one_sided = np.array([f in within for f in req], dtype=bool)
    q0 = np.clip(np.asarray(angles, dtype=float), hand.rom_min, hand.rom_max)
    pose0 = np.asarray(wrist_pose, dtype=float)
    nq = len(q0)
    anchors = {}
    c_start = None
    if req:  # exact nearest surface points, needed only where the grid is clamped
        c0 = S.clearance(grid, q0[None], pose0[None])[0]
        c_start = c0
        far = [f for f in req if c0[idx_of[f]].min() > 0.5 * grid.band]
        anchors = _anchors(S, obj, q0, pose0, far, idx_of)
        pts0 = S.points(q0[None], pose0[None])[0]
        for f in req:
            if f not in anchors:
                k = int(idx_of[f][np.argmin(c0[idx_of[f]])])
                anchors[f] = (k, pts0[k])  # unused: the grid value is exact there
    anchor_idx = np.array([anchors[f][0] for f in req], dtype=int)
    anchor_pts = np.array([anchors[f][1] for f in req], dtype=float).reshape(-1, 3)
    anchor_rad = rad_all[anchor_idx] if len(anchor_idx) else np.zeros(0)
    phal = [idx_of[f] for f in req]
    count = [0]

    def gaps_of(clear, pts):
        g = np.stack([clear[:, i].min(axis=1) for i in phal], axis=1)
        far = np.linalg.norm(pts[:, anchor_idx] - anchor_pts[None], axis=2) - anchor_rad[None]
        return np.where(g > 0.8 * grid.band, np.maximum(far, g), g)

    def batch(X):
        count[0] += len(X)
        poses = _poses(pose0, X)
        pts = S.points(X[:, 6:], poses)
        n, m = pts.shape[:2]
        clear = grid.sample(pts.reshape(-1, 3)).reshape(n, m)
        clear[:, : len(S.radius)] -= S.radius
        parts = []
        if req:
            dg = gaps_of(clear, pts) - target[None]
            parts.append(W_GAP * np.where(one_sided[None], np.maximum(dg, 0.0), dg))
        parts.append(W_PENETRATION * np.minimum(clear - margin_m, 0.0))
        parts.append(W_ROTATION * X[:, :3])
        parts.append(W_TRANSLATION * X[:, 3:6])
        parts.append(W_ANGLE * (X[:, 6:] - q0))
        if band:  # the validity check's joint bands and digit overlaps (issue 24)
            parts.append(W_BAND * joint_band_excess(hand, X[:, 6:], margin_rad=BAND_MARGIN_RAD))
            parts.append(W_PENETRATION * np.minimum(digit_pair_gaps(hand, X[:, 6:])[0] + OVERLAP_ALLOWED_M, 0.0))
        if wrist_stage[0]:  # with the wrist free, the joints themselves should move least
            J = np.einsum("nij,nkj->nki", poses[:, :3, :3], hand.fk(X[:, 6:])) + poses[:, None, :3, 3]
            parts.append(W_JOINT * (J - joints0[None]).reshape(len(X), -1))
        return np.concatenate(parts, axis=1)

    def state(x):
        poses = _poses(pose0, x[None])
        pts = S.points(x[None, 6:], poses)
        clear = grid.sample(pts.reshape(-1, 3)).reshape(1, -1)
        clear[:, : len(S.radius)] -= S.radius
        g = gaps_of(clear, pts)[0] if req else np.zeros(0)
        return g, float(clear.min())

    joints0 = hand.fk(q0) @ pose0[:3, :3].T + pose0[:3, 3]
    wrist_stage = [False]
    x = np.concatenate([np.zeros(6), q0])
    lo = np.concatenate([np.zeros(6), hand.rom_min])
    hi = np.concatenate([np.zeros(6), hand.rom_max])
    wrist = bool(allow_wrist)
    tried = None
    if allow_wrist is not True:
        x = projected_levenberg_marquardt(batch, x, lo, hi, max_iter=max_iter)
        g, mc = state(x)
        wrist = allow_wrist is None and (bool(len(g) and g.max() > WRIST_NEEDED_M) or mc < -PENETRATION_TOL_M)
    if wrist:
        wrist_stage[0] = True
        lo[:3], hi[:3] = -MAX_ROTATION_RAD, MAX_ROTATION_RAD
        lo[3:6], hi[3:6] = -MAX_TRANSLATION_M, MAX_TRANSLATION_M
        # up to three starts: the stage-1 result, the fitted pose (stage 1 may have curled a
        # finger past a thin object) and a shifted wrist (below); the lowest cost wins
        starts = [x, np.concatenate([np.zeros(6), q0])]
        g, _ = state(x)
        if len(g) and g.max() > WRIST_NEEDED_M:
            # third start: the wrist shifted so that the farthest required digit's nearest
            # sample lands on the surface point nearest to it (the others follow rigidly)
            k = int(np.argmax(g))
            assert c_start is not None  # g is non-empty, so req is too and c_start was set
            pts = S.points(x[None, 6:], _poses(pose0, x[None]))[0]
            if req[k] not in anchors or float(np.min(c_start[idx_of[req[k]]])) <= 0.5 * grid.band:
                anchors[req[k]] = _anchors(S, obj, x[6:], _poses(pose0, x[None])[0], [req[k]], idx_of)[req[k]]
            i, a_pt = anchors[req[k]]
            v = a_pt - pts[i]
            dist = float(np.linalg.norm(v))
            if dist > 1e-9:
                shift = v * max(dist - rad_all[i] - target[k], 0.0) / dist
                x3 = x.copy()
                x3[3:6] = np.clip(x[3:6] + shift, lo[3:6], hi[3:6])
                starts.append(x3)
        best: tuple[np.ndarray, float] | None = None
        for start in starts:
            xs = projected_levenberg_marquardt(batch, start, lo, hi, max_iter=2 * max_iter)
            r = batch(xs[None])[0]
            c = float(r @ r)
            if best is None or c < best[1]:
                best = (xs, c)
        assert best is not None  # starts is never empty
        x_wrist = best[0]
        if allow_wrist is None and not _wrist_move_pays(state(x), state(x_wrist)):
            # moving the hand would not bring the digits onto the object either (an annotated
            # digit past the end of the part): keep the fingers-only result, the smallest change
            tried = (float(np.linalg.norm(x_wrist[3:6])), float(np.linalg.norm(x_wrist[:3])))
            wrist = False
        else:
            x = x_wrist
    q = np.clip(x[6:], hand.rom_min, hand.rom_max)
    x[6:] = q
    g, mc = state(x)
    pose = _poses(pose0, x[None])[0]
    return Closing(
        q,
        pose,
        req,
        wrist,
        float(np.linalg.norm(x[3:6])),
        float(np.linalg.norm(x[:3])),
        float(np.abs(q - q0).max()) if nq else 0.0,
        dict(zip(req, (float(v) for v in g))),
        mc,
        count[0],
        wrist_tried=tried,
    )


def _wrist_move_pays(stage1: tuple[np.ndarray, float], stage2: tuple[np.ndarray, float]) -> bool:
    """Whether the wrist move of stage 2 buys what it was made for (grid gaps and clearances).

    It pays when it resolves a penetration that stage 1 left, or when every required digit
    then touches (within :data:`TOUCH_M`). Otherwise (a digit stays off the object however far
    the hand moved, e.g. an annotated little finger curled in the air past the end of a handle)
    the move would shift every joint away from the annotation without making the grasp the
    Feix type's, so the fingers-only result of stage 1 is kept and the digit reported.
    """
    g1, mc1 = stage1
    g2, mc2 = stage2
    if mc1 < -PENETRATION_TOL_M and mc2 > mc1 + 1e-4:
        return True
    return bool(np.all(g2 <= TOUCH_M))


# --- import -----------------------------------------------------------------------------------------------
def template_name(taxonomy: int) -> str:
    """Our template name of a Feix grasp type (``1`` -> ``"large_diameter"``)."""
    for name, t in TEMPLATES.items():
        if t.feix_number == taxonomy:
            return name
    return TAXONOMY_NAMES.get(taxonomy, f"type {taxonomy}").lower().replace(" ", "_")


def _exact_contacts(hand, obj, wrist_pose, angles):
    """Exact contacts and palm contact (:func:`grav_design.grasp.core.compute_contacts`, the one
    place they are computed), the deepest penetration and per digit its phalanges' gap, metres."""
    contacts, palm_c = compute_contacts(hand, obj, wrist_pose, angles)
    return contacts, palm_c, deepest_penetration_m(contacts, palm_c), digit_gaps_m(contacts)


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


def _palmar_samples(S: "HandSamples", hand) -> np.ndarray:
    """Indices (into the sample points) of the palm slab's palmar-face samples."""
    y = float(hand.palm.vertices[0, 1])
    return len(S.radius) + np.flatnonzero(np.abs(S.palm[:, 1] - y) < 1e-6)


def _rank(v) -> tuple:
    """Order of validities, best first: valid, then fewer failed checks, then a larger load factor."""
    return (0 if v.ok else 1, len(v.failed()), -min(v.load_factor, 1.0))


#: Repair passes of the closing towards a valid grasp (issue 24), and the palm targets of each
#: pass (one-sided: the palm proper pulled until this close, metres).
REPAIR_PALM_WITHIN_M = (0.003, 0.001)
#: In the last repair pass, free digits this close to the object (metres) close onto it too.
NEAR_DIGIT_M = 0.015


def _close_until_valid(hand, grid, obj, taxonomy, required, cl, exact, roles_of, W_fit, q_fit, mass_g):
    """Close onto the surface until the record passes the validity check (issue 24).

    The imported grasp is checked (:func:`grav_design.grasp.validity.check_grasp`); when it fails,
    up to two more closings start from it (the smallest joint change, the wrist moved only when
    needed, as in :func:`close_digits`): each required digit closes the part its Feix type names
    (the pad of pad types), the palm proper joins for palm types whose palm or hold fails, and
    DIP angles outside the DIP-PIP band move the least into it. A closing is kept when its
    validity ranks better (:func:`_rank`).

    Returns (closing, exact contacts, validity, repair record for ``placement["import"]``).
    """
    tname = template_name(taxonomy)
    tpl = TEMPLATES.get(tname)

    def check(c, ex):
        g = Grasp(hand, obj, c.wrist_pose, c.angles, roles_of(ex[3]), tname, ex[0], palm_contact=ex[1])
        return check_grasp(g, mass_g=mass_g)

    v = check(cl, exact)
    rec: dict[str, Any] = {"valid_before": v.ok, "failed_before": [c.name for c in v.failed()], "passes": 0}
    if v.ok:
        return cl, exact, v, rec
    S = hand_samples(hand)
    best = (cl, exact, v)
    for within_palm in REPAIR_PALM_WITHIN_M:
        failed = {c.name for c in best[2].failed()}
        q = best[0].angles
        if "joint_band" in failed:
            q = into_joint_band(hand, q)
        names = list(required)
        parts: dict[str, np.ndarray] = {}
        within: dict[str, float] = {}
        for f in required:
            if named_part(tpl, f) == "pad" and f in S.distal:
                parts[f] = S.distal[f]
        if tpl is not None and tpl.opposition == "palm" and failed & {"palm", "holds"}:
            names.append("palm")
            parts["palm"] = _palmar_samples(S, hand)
            within["palm"] = within_palm
        if "holds" in failed and within_palm == REPAIR_PALM_WITHIN_M[-1]:
            # the last pass: digits the type leaves free but that lie within NEAR_DIGIT_M of the
            # object close onto it too (one-sided), adding contacts that may hold it
            touch = best[1][3]
            if tpl is not None and tpl.opposition == "palm":  # wrap: the tips close round the part too
                for f in required:
                    if f != "thumb" and f in S.distal:
                        names.append(f"{f}_tip")
                        parts[f"{f}_tip"] = S.distal[f]
                        within[f"{f}_tip"] = TARGET_GAP_M
            for f in FINGERS:
                if f not in names and f in S.phalanges and touch.get(f, math.inf) <= NEAR_DIGIT_M:
                    names.append(f)
                    within[f] = TARGET_GAP_M
        cl2 = close_digits(hand, grid, obj, q, best[0].wrist_pose, names, parts=parts, within=within, band=True)
        cl2.moved_m = float(np.linalg.norm(cl2.wrist_pose[:3, 3] - W_fit[:3, 3]))
        cl2.rotated_rad = float(np.linalg.norm(matrix_to_rotvec(cl2.wrist_pose[:3, :3] @ W_fit[:3, :3].T)))
        cl2.max_angle_change_rad = float(np.abs(cl2.angles - q_fit).max())
        cl2.wrist_used = cl2.wrist_used or best[0].wrist_used
        ex2 = _exact_contacts(hand, obj, cl2.wrist_pose, cl2.angles)
        v2 = check(cl2, ex2)
        rec["passes"] += 1
        if _rank(v2) < _rank(best[2]):
            best = (cl2, ex2, v2)
        if best[2].ok:
            break
    rec.update(valid_after=best[2].ok, failed_after=[c.name for c in best[2].failed()])
    return best[0], best[1], best[2], rec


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
    margin = MARGIN_M
    cl = close_digits(hand, grid, obj, q_fit, W_fit, required, margin_m=margin)
    contacts, palm_c, worst, touch = _exact_contacts(hand, obj, cl.wrist_pose, cl.angles)
    passes = 1
    while worst > PENETRATION_TOL_M and passes < 3:
        margin += worst
        cl2 = close_digits(
            hand,
            grid,
            obj,
            cl.angles,
            cl.wrist_pose,
            required,
            margin_m=margin,
            allow_wrist=True if cl.wrist_used else None,
        )
        c2 = _exact_contacts(hand, obj, cl2.wrist_pose, cl2.angles)
        passes += 1
        if c2[2] < worst:
            # the moves are measured from the fitted pose, not from the previous pass
            cl2.moved_m = float(np.linalg.norm(cl2.wrist_pose[:3, 3] - W_fit[:3, 3]))

            cl2.rotated_rad = float(np.linalg.norm(matrix_to_rotvec(cl2.wrist_pose[:3, :3] @ W_fit[:3, :3].T)))
            cl2.max_angle_change_rad = float(np.abs(cl2.angles - q_fit).max())
            cl2.wrist_used = cl2.wrist_used or cl.wrist_used
            cl, (contacts, palm_c, worst, touch) = cl2, c2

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
    if worst > PENETRATION_TOL_M:
        notes.append(f"the hand still penetrates the scan by {worst * 1000:.2f} mm after the closing.")
    req_gap = {f: touch.get(f, math.inf) for f in required}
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
        "seconds": round(time.perf_counter() - t0, 4),
    }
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


@dataclass
class ImportResult:
    """Outcome of one record in :func:`import_all`: status "ok", "skipped" or "failed"."""

    record: AffordanceRecord
    status: str
    reason: str | None = None
    grasp: Any = None
    metrics: dict | None = None


def import_all(
    data_dir,
    hand=None,
    limit: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    records: Iterable | None = None,
) -> list[ImportResult]:
    """Import every record (or the first ``limit``, or the given ``records``: files or line
    numbers); absent scans are "skipped", errors "failed" with the reason."""
    if records is not None:
        records = [get_record(data_dir, r) for r in records]
    else:
        records = read_records(data_dir)
    if limit is not None:
        records = records[: max(0, int(limit))]
    out = []
    for i, rec in enumerate(records):
        try:
            g, m = ycb_affordance_grasp(hand, data_dir, rec)
            out.append(ImportResult(rec, "ok", None, g, m))
        except MeshMissing as exc:
            out.append(ImportResult(rec, "skipped", str(exc)))
        except GravError as exc:
            out.append(ImportResult(rec, "failed", str(exc)))
        if progress:
            progress(i + 1, len(records))
    return out


def _dist(v, ps=(5, 50, 95, 100)) -> dict[str, float | None]:
    names = {5: "p5", 50: "median", 90: "p90", 95: "p95", 100: "max"}
    v = np.asarray(v, dtype=float)
    return {names.get(p, f"p{p}"): (round(float(np.percentile(v, p)), 3) if len(v) else None) for p in ps}


def summarize(results: list[ImportResult]) -> dict[str, Any]:
    """The Targets' distributions over the imported records (aggregates only, mm).

    ``joint_error_*_mm``: our 16 matched joints vs the posed MANO joints, pooled over records,
    before and after the closing; ``all_required_grasping`` / ``all_required_within_3mm``: share
    of records where every required digit is within :data:`TOUCH_M` / 3 mm of the object;
    ``max_penetration_mm`` per record; ``palm_gap_mm`` vs ``annotation_palm_gap_mm`` over the
    palm-opposition records; ``annotation_*``: the same digits on the posed MANO joints
    (joint centre minus 8 mm); ``wrist``: records whose wrist moved and by how much.
    """
    ok = [r for r in results if r.status == "ok"]
    m: list[dict] = []
    for r in ok:
        assert r.metrics is not None  # import_all stores the metrics of every "ok" record
        m.append(r.metrics)
    n = max(len(m), 1)
    before = [e for x in m for e in x["joint_error_before_mm"]]
    after = [e for x in m for e in x["joint_error_after_mm"]]
    palm = [x for x in m if x["palm_opposition"]]
    moved = [x for x in m if x["wrist_moved"]]
    reasons: dict[str, int] = {}
    for x in m:
        for text in x["unconfirmed"].values():
            key = text.rsplit("): ", 1)[-1].split(" (")[0]  # the reason, without the numbers
            reasons[key] = reasons.get(key, 0) + 1
    ann_worst = [max(x["annotation_required_gap_mm"].values()) for x in m if x["annotation_required_gap_mm"]]
    missed: dict[str, int] = {}
    for x in m:
        for f in x["unconfirmed"]:
            missed[f] = missed.get(f, 0) + 1
    return {
        "records": len(results),
        "ok": len(ok),
        "skipped": sum(r.status == "skipped" for r in results),
        "failed": sum(r.status == "failed" for r in results),
        "valid": sum(bool(x.get("valid")) for x in m),
        "valid_share": round(sum(bool(x.get("valid")) for x in m) / n, 4),
        "joint_error_before_mm": _dist(before, (50, 95, 100)),
        "joint_error_after_mm": _dist(after, (50, 95, 100)),
        "all_required_grasping": round(sum(x["all_grasping"] for x in m) / n, 4),
        "all_required_within_3mm": round(sum(x["all_within_3mm"] for x in m) / n, 4),
        "required_gap_mm": _dist([g for x in m for g in x["required_gap_mm"].values()], (50, 95, 100)),
        "unconfirmed_digits": missed,
        "unconfirmed_reasons": reasons,
        "max_penetration_mm": _dist([x["max_penetration_mm"] for x in m], (50, 95, 100)),
        "palm_records": len(palm),
        "palm_gap_mm": _dist([x["palm_gap_mm"] for x in palm], (50, 95)),
        "annotation_palm_gap_mm": _dist([x["annotation_palm_gap_mm"] for x in palm], (50, 95)),
        "annotation_all_required_within_5mm": round(sum(w <= 5.0 for w in ann_worst) / max(len(ann_worst), 1), 4),
        "annotation_worst_required_gap_mm": _dist(ann_worst, (50, 90)),
        "wrist_moved_records": len(moved),
        "wrist_moved_mm": _dist([x["wrist_moved_mm"] for x in moved], (50, 95, 100)),
        "wrist_rotated_deg": _dist([x["wrist_rotated_deg"] for x in moved], (50, 95, 100)),
        "max_angle_change_deg": _dist([x["max_angle_change_deg"] for x in m], (50, 95, 100)),
        "seconds_per_record": _dist([x["seconds"] for x in m], (50, 95)),
    }
