"""Where the grasp search puts the hand: the designer's controls and the candidate grasp frames
over the whole object (object frames, principal axes, the largest surface regions, slides
along the long axis), in the order they are tried. Part of :mod:`grav_design.grasp.search`
(which re-exports every name here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.auto import _frame_suits, _frames_for
from grav_design.grasp.templates import GraspTemplate
from grav_design.objects.types import GraspFrame

#: Parts ``near_part`` may name: a digit (its pad) or the palm (the palm proper's centre).
NEAR_PARTS = ("thumb", "index", "middle", "ring", "little", "palm")


@dataclass(frozen=True)
class Controls:
    """What the designer asks of the grasp (object frame, metres / degrees)."""

    near_m: np.ndarray | None = None
    near_part: str = "thumb"
    approach: np.ndarray | None = None
    roll_deg: float | None = None
    slide_mm: float | None = None

    @property
    def any(self) -> bool:
        return (
            self.near_m is not None
            or self.approach is not None
            or self.roll_deg is not None
            or self.slide_mm is not None
        )


def make_controls(near_mm=None, near_part=None, approach=None, roll_deg=None, slide_mm=None) -> Controls:
    """Validated :class:`Controls` from what a person typed (mm, degrees); one sentence on error."""

    def vec(v, what):
        a = np.asarray(v, dtype=float).reshape(-1)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise GravError(f"{what} needs three finite numbers X,Y,Z (got {v!r}).")
        return a

    near = None if near_mm is None else vec(near_mm, "--near") / 1000.0
    part = "thumb" if near_part is None else str(near_part).strip().lower()
    if part not in NEAR_PARTS:
        raise GravError(f"--near-part must be one of {', '.join(NEAR_PARTS)} (got '{near_part}').")
    if near_part is not None and near is None:
        raise GravError("--near-part names the hand part that goes to --near X,Y,Z; give --near too.")
    app = None
    if approach is not None:
        app = vec(approach, "--approach")
        n = float(np.linalg.norm(app))
        if n < 1e-9:
            raise GravError("--approach must be a direction, not the zero vector.")
        app = app / n
    for val, what in ((roll_deg, "--roll-deg"), (slide_mm, "--slide-mm")):
        if val is not None and not math.isfinite(float(val)):
            raise GravError(f"{what} must be a finite number (got {val!r}).")
    return Controls(
        near,
        part,
        app,
        None if roll_deg is None else float(roll_deg),
        None if slide_mm is None else float(slide_mm),
    )


# --- the object's principal frame -------------------------------------------------------------
def principal_frame(obj) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centre (3,), axes (3, 3) columns longest first, extents (3,)) of the object's oriented
    bounding box; axis signs made deterministic (largest component positive)."""
    obb = obj.mesh.bounding_box_oriented
    T = np.asarray(obb.primitive.transform, float)
    ext = np.asarray(obb.primitive.extents, float)
    order = np.argsort(-ext, kind="stable")
    axes = T[:3, :3][:, order]
    for k in range(3):
        a = axes[:, k]
        axes[:, k] = a * (1.0 if a[np.argmax(np.abs(a))] >= 0 else -1.0)
    axes[:, 2] = np.cross(axes[:, 0], axes[:, 1])
    return T[:3, 3].copy(), axes, ext[order]


def _rot_about(v: np.ndarray, k: np.ndarray, deg: float) -> np.ndarray:
    """``v`` rotated about the unit ``k`` by ``deg`` (Rodrigues)."""
    a = math.radians(deg)
    return v * math.cos(a) + np.cross(k, v) * math.sin(a) + k * float(k @ v) * (1 - math.cos(a))


def _perp(v: np.ndarray, n: np.ndarray) -> np.ndarray | None:
    w = v - n * float(v @ n)
    s = float(np.linalg.norm(w))
    return None if s < 1e-6 else w / s


def reference_axis(obj, approach: np.ndarray) -> np.ndarray:
    """The roll-0 direction for a given approach: the longest principal axis made
    perpendicular to it (the next one when the approach runs along it)."""
    _, axes, _ = principal_frame(obj)
    for k in range(3):
        w = _perp(axes[:, k], approach)
        if w is not None and abs(float(axes[:, k] @ approach)) < 0.95:
            return w
    raise AssertionError("three orthonormal axes cannot all be parallel to one direction")


@dataclass
class CandidateFrame:
    frame: GraspFrame
    source: str  # "object frame", "principal", "surface", "designer"
    roll_deg: float


def _surface_directions(obj, k: int = 6) -> list[tuple[np.ndarray, np.ndarray]]:
    """(point, outward normal) of the ``k`` largest groups of faces with similar normals
    (area-weighted; normals within 25 degrees), largest area first."""
    mesh = obj.mesh
    n = np.asarray(mesh.face_normals, float)
    area = np.asarray(mesh.area_faces, float)
    c = np.asarray(mesh.triangles_center, float)
    left = np.ones(len(n), bool)
    out = []
    cos = math.cos(math.radians(25.0))
    for _ in range(k):
        if not left.any():
            break
        idx = np.flatnonzero(left)
        # the direction with the most area within the cone, among the remaining face normals
        cand = idx[np.argsort(-area[idx], kind="stable")[:64]]
        scores = [(float(area[idx][(n[idx] @ n[i]) > cos].sum()), int(i)) for i in cand]
        best_area, i = max(scores)
        if best_area <= 0:
            break
        sel = idx[(n[idx] @ n[i]) > cos]
        d = (area[sel, None] * n[sel]).sum(axis=0)
        d /= np.linalg.norm(d)
        p = (area[sel, None] * c[sel]).sum(axis=0) / area[sel].sum()
        out.append((p, d))
        left[sel] = False
    return out


def candidate_frames(
    hand, obj, template: GraspTemplate, controls: Controls = Controls(), frame=None
) -> list[CandidateFrame]:
    """Candidate grasp frames for ``template`` over the whole object, most promising first.

    With a named ``frame`` only that frame (and its roll). Designer controls restrict the
    candidates (see :class:`Controls`).
    """
    centre, axes, ext = principal_frame(obj)
    out: list[CandidateFrame] = []
    kind = "handle" if template.opposition == "palm" else "body"

    def add(origin, axis, approach, source, roll):
        axis = _perp(np.asarray(axis, float), approach)
        if axis is None:
            return
        fr = GraspFrame(
            name=f"search_{len(out)}",
            kind=kind,
            origin=np.asarray(origin, float),
            axis=axis,
            approach=approach,
            width_m=0.01,  # re-measured on the mesh when the candidate is placed
            description=f"search candidate ({source}, roll {roll:g} deg)",
        )
        out.append(CandidateFrame(fr, source, roll))

    if frame is not None:
        frames, _ = _frames_for(obj, frame)
        for fr in frames:
            out.append(CandidateFrame(fr, "named frame", 0.0))
            add(fr.origin, fr.normal, fr.approach, "named frame", 90.0)
        return out

    if controls.any:
        approaches = (
            [controls.approach]
            if controls.approach is not None
            else [s * axes[:, k] for k in (2, 1, 0) for s in (1.0, -1.0)]
        )
        rolls = [controls.roll_deg] if controls.roll_deg is not None else [0.0, 90.0, 180.0, 270.0]
        rows = []
        for ia, app in enumerate(approaches):
            ref = reference_axis(obj, app)
            for ir, roll in enumerate(rolls):
                axis = _rot_about(ref, app, roll)
                if controls.near_m is not None:
                    # the part lands near the point when the grip is centred on it or a
                    # finger's width either way along the axis
                    nm = np.asarray(controls.near_m, float)
                    origins = [nm, nm + 0.015 * axis, nm - 0.015 * axis]
                else:
                    slide = 0.0 if controls.slide_mm is None else controls.slide_mm / 1000.0
                    origins = [centre + slide * ref]
                for io, o in enumerate(origins):
                    rows.append(((io, ir, ia), o, axis, app, roll))
        # the approach varies fastest, then the roll, then the origin: the first candidates
        # cover the object's sides
        for _, o, axis, app, roll in sorted(rows, key=lambda r: r[0]):
            add(o, axis, app, "designer", roll)
        return out

    own, _ = _frames_for(obj, None)
    for fr in own:
        if _frame_suits(fr, template, False):
            out.append(CandidateFrame(fr, "object frame", 0.0))
    # principal axes: the part's axis along each, the palm from each other direction
    for i in range(3):
        for j in range(3):
            if i == j:
                continue
            for s in (1.0, -1.0):
                app = s * axes[:, j]
                add(centre, axes[:, i], app, "principal", 0.0 if i == 0 else 90.0)
    # surface: the largest flat or gently curved regions, palm on them
    for p, nrm in _surface_directions(obj):
        ref = reference_axis(obj, nrm)
        add(p, ref, nrm, "surface", 0.0)
        add(p, np.cross(nrm, ref), nrm, "surface", 90.0)
    # slides along the long axis (a handle, a bar): a quarter of the length either way
    for s in (0.25, -0.25):
        for j in (1, 2):
            add(centre + s * ext[0] * axes[:, 0], axes[:, 0], axes[:, j], "principal slide", 0.0)
    return out


def _interleave(frames: list[CandidateFrame], own_first: bool = False) -> list[CandidateFrame]:
    """Object frames, principal frames and surface frames taken in turn (each source's own
    order kept), so that the first few candidates cover different sides of the object. With
    ``own_first`` (an object whose parts are named: a built-in, a scene with named nodes) the
    object's frames all come first: they say where the object is meant to be held."""
    if own_first:
        own = [cf for cf in frames if cf.source == "object frame"]
        return own + _interleave([cf for cf in frames if cf.source != "object frame"])
    by: dict[str, list[CandidateFrame]] = {}
    for cf in frames:
        by.setdefault(cf.source.split()[0], []).append(cf)
    out: list[CandidateFrame] = []
    lists = list(by.values())
    i = 0
    while any(i < len(v) for v in lists):
        out += [v[i] for v in lists if i < len(v)]
        i += 1
    return out
