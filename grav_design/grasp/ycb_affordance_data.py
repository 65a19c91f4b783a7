"""Reading the YCB-Affordance records and scans, and the sampled hand (part of
:mod:`grav_design.grasp.ycb_affordance`, whose names these are; docs/ycb-affordance.md).

The records are read in place from ``DIR/ycb_affordance/grasps.jsonl`` and the scans from
``DIR/ycb/<ycb_id>.ply``; nothing of them is stored in this package.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.mano import REST_FILE, ManoRest, read_mano_rest
from grav_design.grasp.mano import mano_hand as _mano_hand
from grav_design.grasp.taxonomy import TAXONOMY_NAMES
from grav_design.hand.names import FINGERS
from grav_design.objects import load_object

#: Node spacing and band of the object's signed distance grid used by the closing, metres.
GRID_SPACING_M = 0.0025
GRID_BAND_M = 0.025
#: Axis sampling step of the capsules, metres.
SAMPLE_STEP_M = 0.002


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
        # the capsule ends and the palm samples are moved into the object frame first (a few
        # points per pose), the capsule samples interpolated between the moved ends after
        Rt = np.swapaxes(poses[:, :3, :3], 1, 2)
        shift = poses[:, None, :3, 3]
        a = caps.a @ Rt + shift
        d = (caps.b - caps.a) @ Rt
        out = np.empty((len(poses), len(self.t) + len(self.palm), 3))
        m = len(self.t)
        out[:, :m] = a[:, self.capsule_of] + self.t[None, :, None] * d[:, self.capsule_of]
        out[:, m:] = self.palm @ Rt + shift
        return out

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
