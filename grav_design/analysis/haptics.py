"""Opportunistic surface haptics: object-surface patches a fingertip can touch while grasping.

Paper ("Opportunistic Surface Haptics"): the part of the object surface reachable by the
finger's interaction element offers passive haptic feedback. Method (``docs/analysis.md``):

1. **Contacts.** A GraV point of element ``e`` touches the surface when its distance to the
   mesh is at most ``clearance(e) + tolerance`` (clearance: fingertip radius for ``centre``,
   0 for ``pad``/``nail``; tolerance default 1.5 mm). Every GraV point is a valid (collision
   free) configuration, so these are the configurations resting on the surface. The contact's
   foot is its closest point on the surface.
2. **Footprint.** The object mesh is subdivided so that no edge exceeds ``max_edge_mm``
   (default 2 mm). A face is touchable when its centroid lies within the *spread* of a foot:
   ``max(tolerance, gap / 2)`` where ``gap`` is the 95th percentile of nearest-neighbour
   distances between that finger's feet (the fingertip slides between neighbouring sampled
   contacts, so their discs join), at most 5 mm — unless its normal is turned more than 120°
   from the foot's own face (the far side of a thin wall or blade).
3. **Forbid.** Faces inside ``forbid`` blockers, or in forbidden face groups (e.g. a knife's
   blade), are removed, with the contacts whose foot lies on them.
4. **Patches.** Connected components of the touchable faces over shared edges, per finger;
   only components that hold at least one contact's foot.

Each patch reports area (mm^2), centroid (mm), area-weighted mean normal, the minimum and
median cost of its contacts, and which element touches it (the most frequent; counts in
``elements``). For a GraV of the ``centre`` element, each contact is attributed to the side of
the fingertip that faces the surface: ``pad`` (palmar) or ``nail`` (dorsal).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any, Mapping, Sequence

import numpy as np

from grav_design.analysis.boundaries import clearances_m, refine_mesh
from grav_design.errors import GravError
from grav_design.hand.model import Hand
from grav_design.hand.names import ELEMENTS, FINGER_DOFS, FINGERS

DEFAULT_TOLERANCE_MM = 1.5
MAX_SPREAD_MM = 5.0
OPPOSITE_SIDE_COS = -0.5  # cos(120 deg): faces turned further from the foot's face are the far side


@dataclass
class HapticPatch:
    """A connected object-surface region one finger can touch.

    Attributes
    ----------
    id : int
        Running number over all patches of an analysis (largest first within a finger).
    finger : str
    faces : (k,) int
        Face indices into the subdivided object mesh (:attr:`HapticSurfaces.mesh`).
    mesh : trimesh.Trimesh
        The patch as its own mesh, metres, object frame.
    points : (k, 3) float, metres
        Face centroids: candidate positions on the surface (e.g. for surface widgets).
    normals : (k, 3) float
        Outward unit face normals at ``points``.
    cost : (k,) float, degrees
        Minimum cost of a contact within the spread of each point.
    area_mm2 : float
    centroid_mm : (3,) float
    mean_normal : (3,) float, unit
    cost_min_deg, cost_median_deg : float
        Over the patch's contacts.
    element : str
        Element that touches most often ("pad", "nail" or "centre").
    elements : dict str -> int
        Contacts per element.
    contacts : int
        Number of touching configurations (GraV points) with their foot on the patch.
    contact_points : (c, 3) float, metres
        Feet of those contacts on the surface.
    """

    id: int
    finger: str
    faces: np.ndarray
    mesh: Any
    points: np.ndarray
    normals: np.ndarray
    cost: np.ndarray
    area_mm2: float
    centroid_mm: np.ndarray
    mean_normal: np.ndarray
    cost_min_deg: float
    cost_median_deg: float
    element: str
    elements: dict[str, int] = dc_field(default_factory=dict)
    contacts: int = 0
    contact_points: np.ndarray = dc_field(default_factory=lambda: np.zeros((0, 3)))

    def to_dict(self) -> dict[str, Any]:
        """JSON entry (keys documented in docs/analysis.md)."""
        return {
            "id": int(self.id),
            "finger": self.finger,
            "area_mm2": round(float(self.area_mm2), 4),
            "centroid_mm": np.round(self.centroid_mm, 4).tolist(),
            "mean_normal": np.round(self.mean_normal, 6).tolist(),
            "cost_min_deg": round(float(self.cost_min_deg), 4),
            "cost_median_deg": round(float(self.cost_median_deg), 4),
            "element": self.element,
            "elements": {k: int(v) for k, v in self.elements.items()},
            "contacts": int(self.contacts),
            "faces": int(len(self.faces)),
        }


@dataclass
class HapticSurfaces:
    """All haptic patches of a GraV on one object.

    Attributes
    ----------
    patches : list of HapticPatch
    mesh : trimesh.Trimesh
        The subdivided object mesh the patches' ``faces`` index.
    tolerance_mm : float
    spread_mm : dict finger -> float
    forbidden_faces : (k,) int
        Faces of ``mesh`` removed by ``forbid`` blockers / face groups.
    parent_faces : (F',) int
        For each face of ``mesh``, its face in the original object mesh (face groups such as
        ``obj.face_groups["blade"]`` index the original mesh).
    """

    patches: list[HapticPatch]
    mesh: Any
    tolerance_mm: float
    spread_mm: dict[str, float]
    forbidden_faces: np.ndarray
    parent_faces: np.ndarray = dc_field(default_factory=lambda: np.zeros(0, np.int64))

    def area_mm2(self, finger: str | None = None) -> float:
        return float(sum(p.area_mm2 for p in self.patches if finger is None or p.finger == finger))

    def summary(self) -> dict[str, Any]:
        fingers = [f for f in FINGERS if any(p.finger == f for p in self.patches) or f in self.spread_mm]
        return {
            "tolerance_mm": self.tolerance_mm,
            "forbidden_faces": int(len(self.forbidden_faces)),
            "fingers": [
                {
                    "finger": f,
                    "patches": sum(p.finger == f for p in self.patches),
                    "area_mm2": round(self.area_mm2(f), 4),
                    "spread_mm": round(self.spread_mm.get(f, 0.0), 4),
                }
                for f in fingers
            ],
            "patches": [p.to_dict() for p in self.patches],
        }


def _object_mesh(obj):
    mesh = getattr(obj, "mesh", obj)
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        raise GravError("the object has no surface faces to find haptic patches on.")
    return mesh


def surface_distance(mesh, points: np.ndarray, limit_m: float, tree=None, centroids=None):
    """Exact distance to a mesh for points within ``limit_m``; others get ``inf``.

    Meant for finely tessellated meshes (:func:`grav_design.analysis.boundaries.refine_mesh`):
    the candidate faces of a point are those whose centroid lies within the distance plus the
    largest centroid-to-corner radius of the mesh, so long sliver triangles make it slow.

    A KD-tree over the face centroids of a fine mesh prunes the points far from the surface
    (a centroid is within one edge length of every point of its face); for the rest, every
    face whose centroid could belong to the closest face is tested exactly
    (``trimesh.triangles.closest_point``).

    Returns
    -------
    dist : (n,) float, metres
    foot : (n, 3) float, metres (NaN where not computed)
    face : (n,) int (-1 where not computed)
    """
    import trimesh
    from scipy.spatial import cKDTree

    points = np.asarray(points, float).reshape(-1, 3)
    dist = np.full(len(points), np.inf)
    foot = np.full((len(points), 3), np.nan)
    face = np.full(len(points), -1, np.int64)
    if len(points) == 0:
        return dist, foot, face
    if centroids is None:
        centroids = np.asarray(mesh.triangles_center)
    if tree is None:
        tree = cKDTree(centroids)
    edge = float(np.max(mesh.edges_unique_length)) if len(mesh.edges_unique_length) else 0.0
    lo, hi = np.asarray(mesh.bounds) + np.array([[-1.0], [1.0]]) * (limit_m + edge)
    near_box = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
    d0 = np.full(len(points), np.inf)
    if len(near_box):
        d0[near_box] = tree.query(points[near_box], k=1, distance_upper_bound=limit_m + edge + 1e-9)[0]
    cand = np.flatnonzero(np.isfinite(d0))
    if len(cand):
        # the closest face's centroid is within (true distance <= d0) + (centroid-to-corner
        # radius) of the point, so this ball holds every face that can be the closest one
        tris = np.asarray(mesh.triangles)
        reach = float(np.max(np.linalg.norm(tris - centroids[:, None, :], axis=2)))
        chunk = 512  # bounds the memory of the candidate (point, face) pairs
        for start in range(0, len(cand), chunk):
            c = cand[start : start + chunk]
            lists = tree.query_ball_point(points[c], r=d0[c] + reach + 1e-12)
            counts = np.fromiter((len(x) for x in lists), np.int64, len(lists))
            owner = np.repeat(np.arange(len(c)), counts)
            tri_ids = np.fromiter(itertools.chain.from_iterable(lists), np.int64, int(counts.sum()))
            cp = trimesh.triangles.closest_point(tris[tri_ids], points[c][owner])
            dd = np.linalg.norm(cp - points[c][owner], axis=1)
            order = np.lexsort((dd, owner))
            first = order[np.r_[0, np.flatnonzero(np.diff(owner[order])) + 1]]
            dist[c[owner[first]]] = dd[first]
            foot[c[owner[first]]] = cp[first]
            face[c[owner[first]]] = tri_ids[first]
    return dist, foot, face


def _touching_side(grav, finger: str, idx: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """Element index per contact; a ``centre`` contact becomes the side that faces the surface.

    The centre of the fingertip sphere touches with its pad (palmar side) when the contact lies
    on the pad's side of the distal segment, else with its nail: the sign of
    ``(foot - centre) . (pad - centre)``, with the pad direction from the hand's forward
    kinematics (``Hand.finger_elements``) at the contact's joint angles. Without a hand spec
    and wrist pose in the metadata, ``centre`` stays ``centre``.
    """
    elem = grav.element[idx].astype(np.int8).copy()
    centre = elem == ELEMENTS.index("centre")
    pose = grav.metadata.get("wrist_pose")
    spec = grav.metadata.get("hand")
    if not centre.any() or pose is None or not spec:
        return elem
    try:
        hand = Hand.from_dict(spec, source="GraV metadata")
    except GravError:
        return elem
    q = np.asarray(grav.joint_angles[idx[centre]][:, FINGER_DOFS[finger]], np.float64)
    el = hand.finger_elements(finger, q, names=("centre", "pad"))
    rot = np.asarray(pose, np.float64).reshape(4, 4)[:3, :3]
    pad_dir = (el["pad"] - el["centre"]) @ rot.T
    to_foot = feet[centre] - grav.points[idx[centre]]
    on_pad = np.einsum("ij,ij->i", to_foot, pad_dir) >= 0.0
    elem[np.flatnonzero(centre)] = np.where(on_pad, ELEMENTS.index("pad"), ELEMENTS.index("nail"))
    return elem


def haptic_surfaces(
    grav,
    obj,
    tolerance_mm: float = DEFAULT_TOLERANCE_MM,
    fingers: Sequence[str] | None = None,
    forbid=None,
    clearance_mm: float | Mapping[str, float] | None = None,
    max_edge_mm: float = 2.0,
    min_area_mm2: float = 0.0,
    refined=None,
) -> HapticSurfaces:
    """Opportunistic haptic patches of a GraV on its object, with the refined mesh.

    Parameters
    ----------
    grav : GraV
        Points in the object frame.
    obj : GraspObject or trimesh.Trimesh
        The grasped object (metres, object frame).
    tolerance_mm : float
        Extra distance beyond the element clearance that still counts as touching (default 1.5).
    fingers : list of str, optional
        Default: every finger of the GraV.
    forbid : callable or None
        ``forbid(refined_mesh, centroids (F, 3) m, parent (F,) int) -> (F,) bool`` marking
        forbidden faces of the refined mesh; ``parent`` maps each refined face to its face in
        the original mesh, so face groups can be honoured (see
        :func:`grav_design.analysis.blockers.forbid_for`). The GraV's own ``forbid``
        blockers are not applied automatically here; :func:`grav_design.analysis.analyze` does.
    clearance_mm : float or dict element -> mm, optional
        Override of the element clearance (default from the hand spec).
    max_edge_mm : float
        Mesh resolution for the footprint (default 2 mm).
    min_area_mm2 : float
        Drop patches smaller than this.
    refined : (trimesh.Trimesh, (F',) int), optional
        Precomputed :func:`grav_design.analysis.boundaries.refine_mesh` of the object mesh.

    Returns
    -------
    HapticSurfaces
    """
    if not tolerance_mm >= 0:
        raise GravError(f"the touch tolerance must be zero or positive, got {tolerance_mm:g} mm.")
    if not max_edge_mm > 0:
        raise GravError(f"the mesh resolution must be positive, got {max_edge_mm:g} mm.")
    if grav.metadata.get("frame", "object") != "object":
        raise GravError(
            f"haptic patches need a GraV in the object frame, this one is in the '{grav.metadata.get('frame')}' frame."
        )
    mesh = _object_mesh(obj)
    if refined is None:
        refined = refine_mesh(mesh, max_edge_mm / 1000.0)
    surf = _Surface(refined, forbid)
    tol = tolerance_mm / 1000.0
    clear = clearances_m(grav, clearance_mm)
    names = list(grav.fingers) if fingers is None else list(fingers)
    patches: list[HapticPatch] = []
    spreads: dict[str, float] = {}
    for f in names:
        if f not in FINGERS:
            raise GravError(f"unknown finger '{f}'; fingers are {', '.join(FINGERS)}.")
        idx, feet, own = _finger_contacts(grav, f, surf, clear, tol)
        if len(idx) == 0:
            spreads[f] = 0.0
            continue
        cost = grav.cost[idx]
        elem = _touching_side(grav, f, idx, feet)
        spread = _spread_m(feet, tol)
        spreads[f] = spread * 1000.0
        face_cost = _face_costs(surf, feet, own, cost, spread)
        patches.extend(_finger_patches(surf, f, face_cost, own, cost, elem, feet, min_area_mm2))
    for i, p in enumerate(patches):
        p.id = i
    return HapticSurfaces(
        patches, surf.rmesh, float(tolerance_mm), spreads, np.flatnonzero(surf.forbidden), np.asarray(refined[1])
    )


class _Surface:
    """The refined object mesh of :func:`haptic_surfaces`: face centroids, normals, areas, the
    forbidden faces, a KD-tree of the centroids and the face adjacency."""

    def __init__(self, refined, forbid):
        from scipy.spatial import cKDTree  # lazy: scipy.spatial stays out of the package import

        rmesh = refined[0]
        self.rmesh = rmesh
        self.centroids = np.asarray(rmesh.triangles_center)
        self.normals = np.asarray(rmesh.face_normals)
        self.areas = np.asarray(rmesh.area_faces)
        self.nf = nf = len(self.centroids)
        self.forbidden = np.zeros(nf, bool)
        if forbid is not None:
            self.forbidden = np.asarray(forbid(rmesh, self.centroids, refined[1]), bool).reshape(-1)
            if len(self.forbidden) != nf:
                raise GravError("the forbid selection does not match the object mesh.")
        self.tree = cKDTree(self.centroids)
        self.adj = rmesh.face_adjacency


def _finger_contacts(grav, f: str, surf: _Surface, clear, tol: float):
    """(GraV indices, surface feet, their faces) of finger ``f``'s points that touch an allowed face."""
    m = np.flatnonzero(grav.finger_mask(f))
    if len(m) == 0:
        return m, np.zeros((0, 3)), np.zeros(0, np.int64)
    per_element = np.array([clear.get((f, e), 0.0) for e in ELEMENTS])
    limit = per_element[grav.element[m]] + tol
    dist, foot, face = surface_distance(
        surf.rmesh, grav.points[m], float(limit.max()), tree=surf.tree, centroids=surf.centroids
    )
    touch = dist <= limit + 1e-12
    touch[touch] &= ~surf.forbidden[face[touch]]
    return m[touch], foot[touch], face[touch]


def _spread_m(feet: np.ndarray, tol: float) -> float:
    """How far round a foot the finger's pad counts as touching, m: half the 95th-percentile gap
    between neighbouring feet, within [tolerance, MAX_SPREAD_MM]."""
    from scipy.spatial import cKDTree  # lazy: scipy.spatial stays out of the package import

    ufeet = np.unique(np.round(feet, 9), axis=0)
    if len(ufeet) >= 2:
        d, _ = cKDTree(ufeet).query(ufeet, k=2)
        gap = float(np.percentile(d[:, 1], 95))
    else:
        gap = 0.0
    spread = (
        float(np.clip(gap / 2.0, tol, MAX_SPREAD_MM / 1000.0))
        if tol > 0
        else float(min(gap / 2.0, MAX_SPREAD_MM / 1000.0))
    )
    return max(spread, 1e-6)


def _face_costs(surf: _Surface, feet, own, cost, spread: float) -> np.ndarray:
    """(F,) lowest cost of a foot within ``spread`` of each face (NaN: none).

    Faces within the spread of a foot, not on the far side of a thin wall (normals more than
    120 degrees apart); a fingertip on a box edge still touches both faces."""
    normals = surf.normals
    lists = surf.tree.query_ball_point(feet, r=spread)
    counts = np.fromiter((len(x) for x in lists), np.int64, len(lists))
    pair_foot = np.repeat(np.arange(len(feet)), counts)
    pair_face = np.fromiter((t for x in lists for t in x), np.int64, int(counts.sum()))
    ok = np.einsum("ij,ij->i", normals[pair_face], normals[own[pair_foot]]) > OPPOSITE_SIDE_COS
    pair_foot, pair_face = np.r_[pair_foot[ok], np.arange(len(feet))], np.r_[pair_face[ok], own]
    face_cost = np.full(surf.nf, np.inf)
    np.minimum.at(face_cost, pair_face, cost[pair_foot])
    return face_cost


def _finger_patches(surf: _Surface, f, face_cost, own, cost, elem, feet, min_area_mm2) -> list[HapticPatch]:
    """One finger's patches, largest first: connected components of its selected faces over
    shared edges, those holding a foot (``face_cost``: its inf entries become NaN)."""
    from scipy.sparse import coo_matrix  # lazy: scipy.sparse stays out of the package import
    from scipy.sparse.csgraph import connected_components

    nf, adj, areas, centroids, normals = surf.nf, surf.adj, surf.areas, surf.centroids, surf.normals
    sel = np.isfinite(face_cost) & ~surf.forbidden
    face_cost[~np.isfinite(face_cost)] = np.nan
    keep = sel[adj[:, 0]] & sel[adj[:, 1]]
    e = adj[keep]
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(nf, nf))
    _, labels = connected_components(g, directed=False)
    foot_label = labels[own]
    found = []
    for lab in np.unique(foot_label):
        faces = np.flatnonzero(sel & (labels == lab))
        area = float(areas[faces].sum()) * 1e6
        if area < min_area_mm2:
            continue
        in_patch = foot_label == lab
        c_here, el_here = cost[in_patch], elem[in_patch]
        w = areas[faces]
        centroid = (centroids[faces] * w[:, None]).sum(axis=0) / w.sum()
        nsum = (normals[faces] * w[:, None]).sum(axis=0)
        nn = np.linalg.norm(nsum)
        mean_normal = nsum / nn if nn > 0 else nsum
        counts_el = {ELEMENTS[k]: int(np.sum(el_here == k)) for k in np.unique(el_here).tolist()}
        found.append(
            HapticPatch(
                id=-1,
                finger=f,
                faces=faces,
                mesh=surf.rmesh.submesh([faces], append=True, repair=False),
                points=centroids[faces],
                normals=normals[faces],
                cost=face_cost[faces],
                area_mm2=area,
                centroid_mm=centroid * 1000.0,
                mean_normal=mean_normal,
                cost_min_deg=float(np.min(c_here)),
                cost_median_deg=float(np.median(c_here)),
                element=max(counts_el, key=counts_el.__getitem__),
                elements=counts_el,
                contacts=int(in_patch.sum()),
                contact_points=feet[in_patch],
            )
        )
    found.sort(key=lambda p: -p.area_mm2)
    return found


def haptic_patches(grav, obj, tolerance_mm: float = DEFAULT_TOLERANCE_MM, **kwargs) -> list[HapticPatch]:
    """Opportunistic haptic patches of a GraV on its object (see :func:`haptic_surfaces`).

    Parameters
    ----------
    grav : GraV
    obj : GraspObject or trimesh.Trimesh
    tolerance_mm : float
        Touch tolerance beyond the element clearance, mm (default 1.5).
    **kwargs
        ``fingers``, ``forbid``, ``clearance_mm``, ``max_edge_mm``, ``min_area_mm2``.

    Returns
    -------
    list of HapticPatch, per finger in FINGERS order, largest first.
    """
    return haptic_surfaces(grav, obj, tolerance_mm=tolerance_mm, **kwargs).patches
