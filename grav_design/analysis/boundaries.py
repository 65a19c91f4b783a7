"""The paper's two boundaries: the motion boundary and the object boundary.

* **Motion boundary** (paper, "Object and Motion Boundaries"): the outer surface of a finger's
  reachable volume, its farthest unobstructed reach. Here: the iso-surface at 0.5 of the
  finger's reach field (:mod:`grav_design.analysis.reach`) extracted with marching cubes
  (``skimage.measure.marching_cubes``, Lewiner) on the field padded with one empty voxel on
  every side, so the surface is closed; ``obstruct`` blockers and the object's interior are
  removed from the field first, which shrinks the boundary where they cut into the reach.
* **Object boundary**: the part of the object's surface that lies inside the *free hand's*
  reach (the same simulation without the object: RoM and self-collision only) — where the
  object cuts into the finger's motion space. A face belongs to it when its centroid lies
  within ``max(element clearance, one voxel)`` of the free hand's reach field of that finger:
  the element clearance (fingertip radius for the ``centre`` element, 0 for ``pad`` and
  ``nail``) is the flesh between the element point and the skin, and one voxel absorbs the
  half-voxel discretisation of the field's edge. The mesh is first subdivided so that no edge
  is longer than the voxel, so large flat faces are classified piece by piece.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from grav_design.analysis import field as vf
from grav_design.analysis.reach import Reach, compute_reach
from grav_design.errors import GravError
from grav_design.grasp.core import Grasp
from grav_design.hand.model import Hand
from grav_design.hand.names import ELEMENTS, FINGERS, SEGMENTS
from grav_design.simulate import simulate


def field_mesh(field: vf.DenseField):
    """Closed triangle mesh of a voxel field (marching cubes at level 0.5).

    Parameters
    ----------
    field : DenseField

    Returns
    -------
    trimesh.Trimesh
        Metres, outward-facing winding; watertight for any non-empty field: the field is
        made well-composed (:func:`grav_design.analysis.field.well_composed`, a no-op for
        reach fields, which already are) and padded with one empty voxel so every surface
        closes. Empty mesh for an empty field.
    """
    import trimesh
    from skimage.measure import marching_cubes

    if field.count == 0:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    f = vf.repad(vf.well_composed(field), 1)
    s = f.voxel_m
    verts, faces, _normals, _values = marching_cubes(
        f.occupied.astype(np.float32), level=0.5, spacing=(s, s, s), allow_degenerate=True
    )
    verts = verts + (f.origin + 0.5) * s
    mesh = trimesh.Trimesh(verts, faces, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


@dataclass
class BoundaryMesh:
    """A boundary surface of one finger (or ``"hand"``).

    Attributes
    ----------
    finger : str
    kind : str
        ``"motion"`` or ``"object"``.
    mesh : trimesh.Trimesh
        Metres, object frame.
    volume_cm3 : float or None
        Motion boundary: volume of the reach field it encloses (voxel count x voxel volume).
    faces : (k,) int or None
        Object boundary: indices of the faces of the (subdivided) object mesh it consists of.
    """

    finger: str
    kind: str
    mesh: Any
    volume_cm3: float | None = None
    faces: np.ndarray | None = None

    @property
    def area_cm2(self) -> float:
        return float(self.mesh.area) * 1e4 if len(self.mesh.faces) else 0.0

    @property
    def watertight(self) -> bool:
        return bool(len(self.mesh.faces)) and bool(self.mesh.is_watertight)

    def summary(self) -> dict[str, Any]:
        """JSON summary: finger, kind, area_cm2, faces, vertices (+ motion: volume_cm3,
        mesh_volume_cm3, watertight)."""
        out: dict[str, Any] = {
            "finger": self.finger,
            "kind": self.kind,
            "area_cm2": round(self.area_cm2, 4),
            "faces": int(len(self.mesh.faces)),
            "vertices": int(len(self.mesh.vertices)),
        }
        if self.kind == "motion":
            out["volume_cm3"] = round(float(self.volume_cm3 or 0.0), 4)
            out["mesh_volume_cm3"] = round(float(self.mesh.volume) * 1e6, 4) if self.watertight else None
            out["watertight"] = self.watertight
        return out


def motion_boundaries(
    grav,
    voxel_mm: float = vf.DEFAULT_VOXEL_MM,
    closing_mm=None,
    keep_out=None,
    reach: Reach | None = None,
    fingers: Sequence[str] | None = None,
) -> dict[str, BoundaryMesh]:
    """Motion boundary of every finger (and ``"hand"``, the surface of the union).

    Parameters
    ----------
    grav : GraV
    voxel_mm, closing_mm, keep_out :
        See :func:`grav_design.analysis.reach.compute_reach` (ignored when ``reach`` is given).
        Pass :func:`grav_design.analysis.blockers.keep_out_for` (``obstruct`` blockers, object
        interior) as ``keep_out`` to shrink the boundary by them.
    reach : Reach, optional
        Precomputed reach fields.
    fingers : list of str, optional

    Returns
    -------
    dict finger -> BoundaryMesh (kind ``"motion"``), plus key ``"hand"``.
    """
    if reach is None:
        reach = compute_reach(grav, voxel_mm, closing_mm, keep_out, fingers=fingers)
    out = {}
    for f, fr in reach.fingers.items():
        if fingers is not None and f not in fingers:
            continue
        out[f] = BoundaryMesh(f, "motion", field_mesh(fr.field), volume_cm3=fr.field.volume_cm3)
    out["hand"] = BoundaryMesh("hand", "motion", field_mesh(reach.hand), volume_cm3=reach.hand.volume_cm3)
    return out


def refine_mesh(mesh, max_edge_m: float):
    """Subdivide a mesh until no edge is longer than ``max_edge_m``.

    Returns
    -------
    (trimesh.Trimesh, (F',) int)
        The refined mesh and, for each of its faces, the index of the original face it came from.
    """
    import trimesh

    faces = np.asarray(mesh.faces)
    if len(faces) == 0:
        return mesh, np.zeros(0, np.int64)
    edges = np.asarray(mesh.edges_unique_length)
    if len(edges) == 0 or edges.max() <= max_edge_m:
        return mesh, np.arange(len(faces))
    est = float(np.sum(np.asarray(mesh.area_faces)) / (0.433 * max_edge_m**2 / 4.0))
    if est > 6e6:
        raise GravError(
            f"the object surface ({mesh.area * 1e4:.0f} cm2) is too large to resolve at {max_edge_m * 1000:g} mm; use a larger voxel size."
        )
    v, f, idx = trimesh.remesh.subdivide_to_size(
        np.asarray(mesh.vertices), faces, max_edge=max_edge_m, max_iter=20, return_index=True
    )
    return trimesh.Trimesh(v, f, process=False), np.asarray(idx, np.int64)


def element_clearance_m(grav, finger: str, element: str, hand=None) -> float:
    """Distance from an element point to the skin: fingertip radius for ``centre``, else 0.

    ``pad`` and ``nail`` points lie on the skin of the distal segment (``docs/hand.md``); the
    ``centre`` is the centre of the distal tip sphere, one capsule radius inside. The radius is
    that of the finger's last present segment in the GraV's hand spec (metadata ``hand``).

    Parameters
    ----------
    grav : GraV
    finger, element : str
    hand : Hand, optional
        Use this hand instead of rebuilding it from the metadata.

    Returns
    -------
    float, metres.
    """
    if element != "centre":
        return 0.0
    if hand is None:
        spec = grav.metadata.get("hand")
        if not spec:
            raise GravError(
                "this GraV's metadata has no hand spec, so the fingertip radius is unknown; pass clearance_mm."
            )
        hand = Hand.from_dict(spec, source="GraV metadata")
    present = [s for s in SEGMENTS[finger] if hand.present[(finger, s)]]
    if not present:
        return 0.0
    return float(hand.segment_radius[(finger, present[-1])]) * float(grav.metadata.get("scale", 1.0))


def clearances_m(grav, clearance_mm: float | Mapping[str, float] | None = None) -> dict[tuple[str, str], float]:
    """Element clearance per (finger, element) present in the GraV, metres.

    ``clearance_mm``: one number for every element, or a dict element -> mm, overriding
    :func:`element_clearance_m`.
    """
    hand = None
    out = {}
    for _fi, f in enumerate(FINGERS):
        m = grav.finger_mask(f)
        if not m.any():
            continue
        for ei in np.unique(grav.element[m]).tolist():
            e = ELEMENTS[ei]
            if isinstance(clearance_mm, Mapping) and e in clearance_mm:
                out[(f, e)] = float(clearance_mm[e]) / 1000.0
            elif clearance_mm is not None and not isinstance(clearance_mm, Mapping):
                out[(f, e)] = float(clearance_mm) / 1000.0
            else:
                if hand is None and e == "centre":
                    spec = grav.metadata.get("hand")
                    if not spec:
                        raise GravError(
                            "this GraV's metadata has no hand spec, so the fingertip radius is unknown; pass clearance_mm."
                        )
                    hand = Hand.from_dict(spec, source="GraV metadata")
                out[(f, e)] = element_clearance_m(grav, f, e, hand=hand)
    return out


def object_boundaries(
    free_grav,
    mesh,
    voxel_mm: float = vf.DEFAULT_VOXEL_MM,
    closing_mm=None,
    clearance_mm: float | Mapping[str, float] | None = None,
    reach: Reach | None = None,
    refined=None,
) -> dict[str, BoundaryMesh]:
    """Object boundary per finger and for the hand (``"hand"``: union of the fingers' faces).

    Parameters
    ----------
    free_grav : GraV
        The free-hand GraV (same grasp, no object), e.g. from :func:`free_hand_reach`.
    mesh : trimesh.Trimesh
        Object surface, metres, object frame (``GraspObject.mesh``).
    voxel_mm, closing_mm :
        Reach-field parameters for the free hand (see :func:`compute_reach`).
    clearance_mm : float or dict element -> mm, optional
        Override of the element clearance.
    reach : Reach, optional
        Precomputed free-hand reach fields.
    refined : (trimesh.Trimesh, (F',) int), optional
        Precomputed :func:`refine_mesh` result.

    Returns
    -------
    dict finger -> BoundaryMesh (kind ``"object"``, ``faces`` index the refined mesh).
    """
    voxel_m = voxel_mm / 1000.0
    if reach is None:
        reach = compute_reach(free_grav, voxel_mm, closing_mm)
    if refined is None:
        refined = refine_mesh(mesh, voxel_m)
    rmesh = refined[0]
    centroids = np.asarray(rmesh.triangles_center)
    clear = clearances_m(free_grav, clearance_mm)
    out: dict[str, BoundaryMesh] = {}
    union = np.zeros(len(centroids), bool)
    for f, fr in reach.fingers.items():
        c = max([v for (ff, _e), v in clear.items() if ff == f] or [0.0])
        limit = max(c, voxel_m) + 1e-9
        dist = _distance_to_field(fr.field, centroids, limit)
        sel = dist <= limit
        union |= sel
        out[f] = BoundaryMesh(f, "object", _submesh(rmesh, np.flatnonzero(sel)), faces=np.flatnonzero(sel))
    out["hand"] = BoundaryMesh("hand", "object", _submesh(rmesh, np.flatnonzero(union)), faces=np.flatnonzero(union))
    return out


def _distance_to_field(field: vf.DenseField, points: np.ndarray, limit_m: float) -> np.ndarray:
    """Distance (m) from points to the nearest set voxel centre, exact below ``limit_m``.

    Points farther than ``limit_m`` plus the field's extent get ``inf`` (only the comparison
    with the limit matters to the callers).
    """
    if field.count == 0 or len(points) == 0:
        return np.full(len(points), np.inf)
    from scipy.spatial import cKDTree

    centres = field.centres()
    # a voxel-centre distance; points inside a set voxel are within half a diagonal
    d, _ = cKDTree(centres).query(points, k=1, distance_upper_bound=limit_m + field.voxel_m)
    inside = field.lookup(points)
    d = np.where(inside, 0.0, d)
    return d


def _submesh(mesh, faces: np.ndarray):
    import trimesh

    if len(faces) == 0:
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    sub = mesh.submesh([faces], append=True, repair=False)
    return sub


def free_hand_grasp(grav):
    """The GraV's grasp without its object (same hand, wrist pose, joint angles and roles).

    Parameters
    ----------
    grav : GraV
        Metadata must hold ``hand`` and ``grasp`` (as written by ``simulate``).

    Returns
    -------
    grav_design.grasp.Grasp with ``object=None``.
    """
    meta = grav.metadata
    if not meta.get("hand") or not isinstance(meta.get("grasp"), Mapping) or "roles" not in meta["grasp"]:
        raise GravError("this GraV's metadata has no complete hand and grasp, so its free hand cannot be simulated.")
    hand = Hand.from_dict(meta["hand"], source="GraV metadata")
    d = dict(meta["grasp"])
    d["object"] = None
    d["contacts"] = None
    d["palm_contact"] = None
    return Grasp.from_dict(d, hand=hand, obj=None, source="grasp in the GraV metadata")


def free_hand_reach(grav, progress=None):
    """Simulate the free hand: the GraV's grasp and settings without the object.

    The paper's free-hand state: RoM and self-collision only. Same hand, wrist pose, joint
    angles, fingers, step, backend, elements, RoM tolerance and whether the other fingers
    block; no object and no blockers. A GraV scaled about the wrist is scaled the same way.

    Parameters
    ----------
    grav : GraV
        A GraV written by :func:`grav_design.simulate.simulate`.
    progress : callable(done, total), optional

    Returns
    -------
    GraV, points in the GraV's object frame.
    """
    meta = grav.metadata
    grasp = free_hand_grasp(grav)
    fingers = [f for f in FINGERS if f in (meta.get("fingers") or {})] or list(grav.fingers)
    if not fingers:
        raise GravError("the GraV has no moving finger, so there is no free-hand reach to simulate.")
    kwargs = {}
    if meta.get("contact_tolerance_mm") is not None:
        kwargs["contact_tolerance_mm"] = float(meta["contact_tolerance_mm"])
    if meta.get("sdf_spacing_mm") is not None:
        kwargs["sdf_spacing_mm"] = float(meta["sdf_spacing_mm"])
    free = simulate(
        grasp,
        fingers=fingers,
        step_deg=float(meta.get("step_deg") or 5.0),
        backend=str(meta.get("backend") or "fast"),
        elements=tuple(meta.get("elements") or ("centre",)),
        blockers=(),
        other_fingers_block=bool(meta.get("other_fingers_block", True)),
        rom_tolerance_deg=float(meta.get("rom_tolerance_deg", 0.0) or 0.0),
        progress=progress,
        **kwargs,
    )
    scale = float(meta.get("scale", 1.0))
    if abs(scale - 1.0) > 1e-12:
        free = free.scale(scale)
    free.metadata["free_hand_of"] = {"object": meta.get("object"), "created_utc": meta.get("created_utc")}
    return free
