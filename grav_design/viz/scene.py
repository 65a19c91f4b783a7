"""Gather what a picture shows: GraV points, object, hand, analysis layers, widgets.

:func:`build_scene` turns the user's inputs (objects or file paths) into plain arrays in the
GraV's object frame (metres), so the PNG renderer and the HTML report draw the same scene.
Optional layers that cannot be found are left out and named in ``Scene.notes``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.core import angles_from_dict, pose_from_dict
from grav_design.grav import load_grav
from grav_design.hand.model import Hand
from grav_design.io.export import frame_matrix
from grav_design.io.userfile import read_json
from grav_design.names import FINGERS, N_DOFS
from grav_design.objects.api import get_object
from grav_design.objects.reload import object_from_metadata
from grav_design.viz import colors as C
from grav_design.viz.camera import bounds_of
from grav_design.viz.geometry import box_mesh, capsules_mesh
from grav_design.viz.handmesh import hand_mesh


@dataclass
class MeshLayer:
    """A triangle mesh of the scene.

    Attributes
    ----------
    name : str
    kind : "object" | "hand" | "boundary" | "patch" | "blocker"
    vertices : (n, 3) float, metres, object frame
    faces : (m, 3) int
    color : (3,) int 0..255
    alpha : float
        1 = opaque; below 1 drawn translucent (motion boundaries).
    finger : str or None
    info : dict
    normals : (n, 3) float or None
        Unit vertex normals of a smooth surface (the hand's skin): drawn with smooth shading.
    """

    name: str
    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[int, int, int]
    alpha: float = 1.0
    finger: str | None = None
    info: dict = field(default_factory=dict)
    normals: np.ndarray | None = None


@dataclass
class WidgetMark:
    """A placed widget.

    Attributes
    ----------
    name, finger : str
    position : (3,) float, metres, object frame
    normal : (3,) float, unit
    cost_deg : float or None
    radius_m : float
        Disc radius (or half the long side of a bar), metres.
    shape : "disc" | "bar" (sliders, and widgets whose ``size_mm`` is much longer than wide)
    info : dict
        Every key of the layout entry (mm / degrees, as in the JSON), for hover text.
    half_width_m : float
        Half the short side of a bar, metres.
    """

    name: str
    finger: str
    position: np.ndarray
    normal: np.ndarray
    cost_deg: float | None
    radius_m: float
    shape: str
    info: dict
    half_width_m: float = 0.003


@dataclass
class Scene:
    """Everything a render or report draws, object frame, metres."""

    points: np.ndarray
    cost: np.ndarray
    finger: np.ndarray
    meshes: list[MeshLayer]
    widgets: list[WidgetMark]
    metadata: dict
    analysis: dict
    notes: list[str]
    grav: Any = None
    layout: dict = field(default_factory=dict)

    def bounds(self, include_hand: bool = True) -> np.ndarray:
        """(2, 3) bounds (metres) of points, meshes and widgets."""
        sets = [self.points]
        for m in self.meshes:
            if m.kind == "hand" and not include_hand:
                continue
            sets.append(m.vertices)
        sets += [w.position[None] for w in self.widgets]
        return bounds_of(*sets)

    def fit_points(self, max_points: int = 20_000) -> np.ndarray:
        """(k, 3) points (metres) a camera must show: a deterministic sample of the GraV
        points, every mesh vertex (meshes with many vertices: a sample) and the widgets."""

        def sample(p: np.ndarray) -> np.ndarray:
            p = np.asarray(p, float).reshape(-1, 3)
            if len(p) <= max_points:
                return p
            return p[np.linspace(0, len(p) - 1, max_points).astype(np.int64)]

        sets = [sample(self.points)] + [sample(m.vertices) for m in self.meshes]
        sets += [w.position[None] for w in self.widgets]
        pts = np.concatenate([s for s in sets if len(s)]) if any(len(s) for s in sets) else np.zeros((0, 3))
        if len(pts) == 2:  # two points would be read as a (min, max) box
            pts = np.concatenate([pts, pts.mean(0, keepdims=True)])
        return pts

    @property
    def object_name(self) -> str:
        """The shown object's name (the GraV's object when none is drawn)."""
        for m in self.meshes:
            if m.kind == "object":
                return m.name
        return str((self.metadata.get("object") or {}).get("name") or "no object")

    @property
    def hand_name(self) -> str:
        hand = self.metadata.get("hand") or {}
        return str(hand.get("name") or "hand") if isinstance(hand, dict) else "hand"


# ----------------------------------------------------------------------------- inputs


def as_grav(grav):
    """A GraV from a GraV-like object or a ``.grav.npz`` path."""
    if isinstance(grav, (str, os.PathLike)):
        return load_grav(grav)
    for attr in ("points", "cost", "finger"):
        if not hasattr(grav, attr):
            raise GravError(f"expected a GraV (or a .grav.npz path), got {type(grav).__name__} without '{attr}'.")
    return grav


def _mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(mesh.vertices, dtype=float).reshape(-1, 3)
    f = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    return v, f


def _object_layer(obj, metadata: dict, notes: list[str]):
    """(MeshLayer | None, GraspObject-or-None)."""
    if obj is False:
        return None, None
    if obj is None:
        # the picture can be drawn without the object: a missing or changed object is a note
        try:
            obj = object_from_metadata(metadata)
        except GravError as exc:
            notes.append(f"object mesh not shown: {str(exc).rstrip('.')}")
            return None, None
        if obj is None:
            return None, None
    elif isinstance(obj, (str, os.PathLike)):
        # a mesh file is read in the unit the GraV was simulated in (e.g. a scan in mm)
        info = metadata.get("object") or {}
        units = info.get("units") if isinstance(info, dict) and Path(obj).is_file() else None
        obj = get_object(str(obj), units=units)
    mesh = getattr(obj, "mesh", obj)
    if not hasattr(mesh, "faces"):
        raise GravError(f"expected an object (name, mesh file or GraspObject), got {type(obj).__name__}.")
    v, f = _mesh_arrays(mesh)
    name = str(getattr(obj, "name", None) or (metadata.get("object") or {}).get("name") or "object")
    return MeshLayer(name, "object", v, f, C.OBJECT_COLOR), obj


def _pose_matrix(pose) -> np.ndarray | None:
    """(4, 4) from a 4x4 list or a wrist-pose dict (``position_mm`` + rotation); None if unreadable."""
    if pose is None:
        return None
    if isinstance(pose, dict):
        try:
            return np.asarray(pose_from_dict(pose), dtype=float)
        except GravError:
            return None
    try:
        return np.asarray(pose, dtype=float).reshape(4, 4)
    except (TypeError, ValueError):
        return None


def _angles_vector(value, factor: float) -> np.ndarray | None:
    """(21,) radians from a list (scaled by ``factor``) or a ``{DOF: degrees}`` dict."""
    if isinstance(value, dict):
        try:
            return np.asarray(angles_from_dict(value), dtype=float)
        except GravError:
            return None
    try:
        a = np.asarray(value, dtype=float).reshape(-1) * factor
    except (TypeError, ValueError):
        return None
    return a if a.size == N_DOFS else None


def _grasp_pose(metadata: dict, grav) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(angles (21,) rad, wrist_pose (4, 4)) from GraV metadata; None where unknown."""
    grasp = metadata.get("grasp") or {}
    wrist = _pose_matrix(metadata.get("wrist_pose"))
    if wrist is None and isinstance(grasp, dict):
        wrist = _pose_matrix(grasp.get("wrist_pose"))
    angles = None
    if isinstance(grasp, dict):
        for key, factor in (("angles_deg", np.pi / 180), ("angles", 1.0), ("angles_rad", 1.0), ("joint_angles", 1.0)):
            if key in grasp:
                angles = _angles_vector(grasp[key], factor)
                if angles is not None:
                    break
    if angles is None and grav is not None and len(getattr(grav, "cost", ())) and hasattr(grav, "joint_angles"):
        ja = np.asarray(grav.joint_angles)
        if ja.ndim == 2 and ja.shape[1] == N_DOFS:
            angles = ja[int(np.argmin(grav.cost))].astype(float)
    return angles, wrist


def _hand_layers(
    hand, metadata: dict, grav, notes: list[str], sectors: int = 12, style: str = "skin", voxel_mm: float | None = None
) -> list[MeshLayer]:
    """The grasping hand (its skin, or its capsules and palm), object frame."""
    if hand is False:
        return []
    angles, wrist = _grasp_pose(metadata, grav)
    from_metadata = hand is None
    if hand is not None and hasattr(hand, "hand") and hasattr(hand, "wrist_pose"):  # a Grasp
        angles = np.asarray(hand.angles, float)
        wrist = np.asarray(hand.wrist_pose, float).reshape(4, 4)
        hand = hand.hand
    if hand is None or isinstance(hand, dict):
        spec = hand if isinstance(hand, dict) else metadata.get("hand")
        if not spec:
            return []
        try:
            hand = Hand.from_dict(spec)
        except GravError as exc:
            notes.append(f"hand not shown: {exc}")
            return []
    if angles is None or wrist is None:
        notes.append("hand not shown: the GraV metadata has no grasp angles or wrist pose")
        return []
    parts = hand_mesh(hand, angles, style=style, voxel_mm=voxel_mm, sectors=sectors)
    R, t = wrist[:3, :3], wrist[:3, 3]
    # a GraV scaled about the wrist (GraV.scale) keeps the unscaled hand spec in its metadata:
    # scale the drawn hand the same way so that it meets its fingertip points
    k, pivot = 1.0, t
    if from_metadata:
        try:
            k = float(metadata.get("scale", 1.0))
        except (TypeError, ValueError):
            k = 1.0
        if not (np.isfinite(k) and k > 0):
            k = 1.0
        sw = metadata.get("scaled_about_wrist_m")
        if sw is not None and np.shape(sw) == (3,):
            pivot = np.asarray(sw, float)

    def place(p):
        return pivot + k * (p @ R.T + t - pivot)

    info = {"style": style, "segments": int(len(hand.capsules(angles).radius))}
    layers = [
        MeshLayer(
            name,
            "hand",
            place(v),
            f,
            C.HAND_COLOR,
            info=dict(info) if name == "hand" else {},
            normals=None if n is None else n @ R.T,
        )
        for name, v, f, n in parts
    ]
    return layers


def _blocker_layers(obj, metadata: dict, notes: list[str]) -> list[MeshLayer]:
    """Meshes of the simulation's blockers (``metadata["blockers"]``, their JSON form, mm).

    ``obstruct`` regions are obstacles and drawn opaque; ``forbid`` regions (left out of the
    GraV) translucent red; ``faces`` blockers as a red overlay on the object's face group.
    """
    out = []
    for i, blk in enumerate(metadata.get("blockers") or []):
        if isinstance(blk, str):
            blk = {"kind": "forbid", "shape": "faces", "group": blk}
        if not isinstance(blk, dict):
            continue
        kind, shape = str(blk.get("kind", "forbid")), str(blk.get("shape", ""))
        name = f"{kind} {shape} {i + 1}"
        try:
            if shape == "box":
                lo = np.asarray(blk["min_mm"], float) / 1000.0
                hi = np.asarray(blk["max_mm"], float) / 1000.0
                v, f = box_mesh((lo + hi) / 2.0, np.eye(3), np.abs(hi - lo) / 2.0)
            elif shape in ("sphere", "capsule"):
                a = np.asarray(blk.get("a_mm", blk.get("centre_mm")), float) / 1000.0
                b = np.asarray(blk.get("b_mm", blk.get("centre_mm")), float) / 1000.0
                v, f = capsules_mesh(a[None], b[None], np.array([float(blk["radius_mm"]) / 1000.0]), 20, 6)
            elif shape == "mesh":
                import trimesh

                m = trimesh.load(str(blk["path"]), force="mesh", process=False)
                v, f = _mesh_arrays(m)
            elif shape == "faces":
                group = str(blk.get("group", ""))
                if obj is None or group not in (getattr(obj, "face_groups", None) or {}):
                    continue
                v, f = _mesh_arrays(obj.submesh(group))
                out.append(
                    MeshLayer(f"{kind} faces {group}", "blocker", v, f, (215, 70, 60), info={"overlay": True, **blk})
                )
                continue
            else:
                continue
        except (KeyError, TypeError, ValueError, OSError):
            notes.append(f"blocker {i + 1} ({kind}:{shape}) not shown: its geometry could not be read")
            continue
        if kind == "obstruct":
            out.append(MeshLayer(name, "blocker", v, f, C.BLOCKER_COLOR, info=dict(blk)))
        else:
            out.append(MeshLayer(name, "blocker", v, f, (215, 70, 60), alpha=0.25, info=dict(blk)))
    return out


def public_mode(path: Path) -> None:
    """Give a freshly written temporary file the usual permissions (0666 minus the umask).

    The atomic writer's temporary files are private (0600); a picture or report is meant to
    be shared like any other file the user writes.
    """
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def load_layout(layout) -> dict:
    """A layout dict (``{"widgets": [...], ...}``) from a Layout, dict, list or JSON path."""
    if layout is None:
        return {}
    if hasattr(layout, "to_dict"):
        layout = layout.to_dict()
    if isinstance(layout, (str, os.PathLike)):
        layout = read_json(layout, "layout file")
    if isinstance(layout, list):
        layout = {"widgets": layout}
    if not isinstance(layout, dict) or not isinstance(layout.get("widgets"), list):
        # a file without 'widgets' (e.g. an analysis.json given by mistake) is refused, not drawn empty
        raise GravError("a layout must be a JSON object with a 'widgets' list.")
    return layout


def _widget_marks(layout: dict) -> list[WidgetMark]:
    marks = []
    for i, w in enumerate(layout.get("widgets", [])):
        if not isinstance(w, dict):
            raise GravError(f"layout widget {i} is not an object.")
        name = str(w.get("name", f"widget {i + 1}"))
        if "position_mm" not in w:
            raise GravError(f"layout widget '{name}' has no 'position_mm'.")
        try:
            pos = np.asarray(w["position_mm"], dtype=float).reshape(3) / 1000.0
        except (TypeError, ValueError):
            raise GravError(f"layout widget '{name}' needs three numbers in 'position_mm'.") from None
        normal = np.asarray(w.get("normal") or (0.0, 0.0, 1.0), dtype=float).reshape(3)
        nn = np.linalg.norm(normal)
        normal = normal / nn if nn > 1e-12 else np.array([0.0, 0.0, 1.0])
        size: Any = w.get("size_mm", w.get("diameter_mm"))  # the user's JSON: checked below
        kind = str(w.get("kind") or w.get("shape") or "").lower()
        try:
            if isinstance(size, (list, tuple)) and len(size) >= 2:
                length, width = float(size[0]) / 1000.0, float(size[1]) / 1000.0
            elif size is not None:
                length = width = float(size) / 1000.0
            else:
                length, width = (0.040, 0.012) if kind in ("slider", "bar") else (0.012, 0.012)
        except (TypeError, ValueError):
            raise GravError(
                f"layout widget '{name}' has a 'size_mm' that is not a number or [length, width]."
            ) from None
        shape = "bar" if kind in ("slider", "bar") or length > 1.8 * width else "disc"
        radius = max(length, width) / 2.0
        cost = w.get("cost_deg")
        marks.append(
            WidgetMark(
                name,
                str(w.get("finger", "")),
                pos,
                normal,
                None if cost is None else float(cost),
                max(radius, 0.002),
                shape,
                dict(w),
                max(min(length, width) / 2.0, 0.001),
            )
        )
    return marks


_MESH_SUFFIXES = (".ply", ".obj", ".stl", ".glb", ".gltf", ".off")


def load_analysis(analysis) -> dict:
    """Read an analysis folder (or dict) into ``{"summary": dict, "boundaries": [...], "patches": [...]}``.

    The folder holds a JSON summary (``summary.json``, ``analysis.json`` or the only
    ``*.json``) and meshes (PLY/OBJ/STL/GLB). A mesh counts as a motion boundary when the
    summary lists it under a key containing ``boundar`` or its file name contains
    ``boundary``; as a surface layer on the object for ``patch`` / ``haptic`` and for object
    boundaries (entry ``"kind": "object"`` or ``object`` and ``boundary`` in the file name). The finger of a boundary is the
    finger name in its entry or file name. Point-cloud files are skipped.

    Returns
    -------
    dict with ``summary`` (the JSON, or {}), ``boundaries`` and ``patches``: lists of
    ``{"name", "finger", "vertices" (n, 3) m, "faces" (m, 3), "info"}``.
    """
    if analysis is None:
        return {"summary": {}, "boundaries": [], "patches": []}
    if isinstance(analysis, dict) and ("boundaries" in analysis or "patches" in analysis) and "summary" in analysis:
        return analysis
    if isinstance(analysis, dict):
        return {"summary": analysis, "boundaries": [], "patches": []}
    folder = Path(analysis)
    if not folder.is_dir():
        raise GravError(f"the analysis folder {folder} does not exist.")
    jsons = sorted(folder.glob("*.json"))
    summary_path = None
    for cand in ("summary.json", "analysis.json", "analysis_summary.json"):
        if (folder / cand).is_file():
            summary_path = folder / cand
            break
    if summary_path is None and len(jsons) == 1:
        summary_path = jsons[0]
    summary: dict = {}
    if summary_path is not None:
        summary = read_json(summary_path, "analysis summary")
        if not isinstance(summary, dict):
            summary = {"summary": summary}
        mesh_frame = summary.get("mesh_frame", "object")
        if mesh_frame != "object":
            # meshes exported for Unity/Blender would be drawn mirrored and rotated in the object frame
            raise GravError(
                f"the analysis folder {folder} holds meshes in the '{mesh_frame}' frame; write one in the object "
                "frame (grav-design analyze without --frame) to draw it."
            )
    # which files does the summary name, and as what?
    listed: dict[str, tuple[str | None, dict]] = {}

    def walk(node, kind_hint: str | None, info: dict | None):
        if isinstance(node, dict):
            for k, v in node.items():
                kl = str(k).lower()
                hint = kind_hint
                if "boundar" in kl:
                    hint = "boundary"
                elif "patch" in kl or "haptic" in kl:
                    hint = "patch"
                if isinstance(v, str) and v.lower().endswith(_MESH_SUFFIXES):
                    kind = hint or _kind_from_name(v)
                    if kind == "boundary" and str(node.get("kind", "")).lower() == "object":
                        kind = "surface"
                    listed[v] = (kind, node)
                else:
                    walk(v, hint, node)
        elif isinstance(node, list):
            for v in node:
                if isinstance(v, str) and v.lower().endswith(_MESH_SUFFIXES):
                    listed[v] = (kind_hint or _kind_from_name(v), info or {})
                else:
                    walk(v, kind_hint, info)

    walk(summary, None, None)
    candidates: dict[Path, tuple[str | None, dict]] = {}
    for rel, (kind, info) in listed.items():
        p = (folder / rel) if not Path(rel).is_absolute() else Path(rel)
        if p.is_file():
            candidates[p.resolve()] = (kind, info)
    for p in sorted(folder.rglob("*")):
        if p.suffix.lower() in _MESH_SUFFIXES and p.resolve() not in candidates:
            candidates[p.resolve()] = (_kind_from_name(p.name), {})
    # one file per mesh: the same stem is often written as PLY, OBJ and GLB
    by_stem: dict[Path, Path] = {}
    for p in sorted(candidates):
        key = p.with_suffix("")
        if key not in by_stem or _PREFERRED.index(p.suffix.lower()) < _PREFERRED.index(by_stem[key].suffix.lower()):
            by_stem[key] = p
    chosen = sorted(by_stem.values())
    per_finger_patches = any(_kind_from_name(p.name) == "patch" and not p.stem.endswith("_all") for p in chosen)
    out: dict[str, Any] = {"summary": summary, "boundaries": [], "patches": [], "folder": str(folder)}
    import trimesh

    for p in chosen:
        kind, info = candidates[p]
        if kind not in ("boundary", "patch", "surface"):
            continue
        if kind == "patch" and p.stem.endswith("_all") and per_finger_patches:
            continue  # the union of the per-finger patch files
        try:
            mesh = trimesh.load(p, force="mesh", process=False)
        except Exception:  # noqa: BLE001 - an unreadable optional layer is skipped, not fatal
            continue
        if not hasattr(mesh, "faces") or not len(getattr(mesh, "faces", ())):
            continue
        v, f = _mesh_arrays(mesh)
        v = _to_object_frame(v, p)
        finger = None
        for src in (str(info.get("finger", "")) if isinstance(info, dict) else "", p.stem.lower()):
            for name in FINGERS:
                if name in src.lower():
                    finger = name
                    break
            if finger:
                break
        entry: dict[str, Any] = {
            "name": p.stem,
            "finger": finger,
            "vertices": v,
            "faces": f,
            "info": {k: val for k, val in (info or {}).items() if not isinstance(val, (list, dict))},
        }
        if kind == "surface":
            entry["info"].setdefault("kind", "object")
        entry["union"] = finger is None and (p.stem.endswith("_hand") or p.stem.endswith("_all"))
        out["boundaries" if kind == "boundary" else "patches"].append(entry)
    # a whole-hand union is drawn only when there is no per-finger layer of that kind
    for layer in ("boundaries", "patches"):
        if any(not e["union"] for e in out[layer]):
            for e in out[layer]:
                e["hidden"] = e["union"]
    return out


_PREFERRED = (".ply", ".obj", ".glb", ".gltf", ".stl", ".off")


def _to_object_frame(vertices: np.ndarray, path: Path) -> np.ndarray:
    """Undo the axis map of a PLY exported with ``frame="unity"`` / ``"y_up"`` (header comment)."""
    if path.suffix.lower() != ".ply":
        return vertices
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096).split(b"end_header")[0].decode("ascii", "replace")
    except OSError:
        return vertices
    for line in head.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] == "comment" and parts[1] == "frame":
            frame = parts[2].rstrip(":")
            if frame in ("unity", "y_up"):
                m, _ = frame_matrix(frame, "ply")
                return vertices @ np.linalg.inv(m).T
    return vertices


def _halfway_to_white(rgb: tuple[int, int, int]) -> tuple[int, int, int]:
    r, g, b = (int(0.5 * c + 0.5 * 255) for c in rgb)
    return r, g, b


def _kind_from_name(name: str) -> str | None:
    n = name.lower()
    if "boundar" in n and "object" in n:
        return "surface"
    if "boundar" in n:
        return "boundary"
    if "patch" in n or "haptic" in n:
        return "patch"
    return None


def build_scene(
    grav,
    obj=None,
    hand=None,
    layout=None,
    analysis=None,
    hand_sectors: int = 12,
    hand_style: str = "skin",
    hand_voxel_mm: float | None = None,
) -> Scene:
    """Collect every layer of a picture in the GraV's object frame.

    Parameters
    ----------
    grav : GraV or path to a ``.grav.npz``
    obj : None, False, str, path, GraspObject or trimesh.Trimesh
        None: the object named in the GraV metadata (left out with a note when it cannot
        be loaded); False: no object.
    hand : None, False, Hand, Grasp or hand-spec dict
        None: the hand in the GraV metadata, posed with the grasp angles and wrist pose;
        False: no hand.
    layout : None, Layout, dict, list of widget dicts, or JSON path
    analysis : None, folder path or dict (see :func:`load_analysis`)
    hand_sectors : int
        Vertices around each capsule (``hand_style="capsules"``).
    hand_style : "skin" | "capsules"
        The smooth skin (:mod:`grav_design.hand.skin`) or the collision capsules and palm.
    hand_voxel_mm : float, optional
        Skin grid spacing, mm (default :data:`grav_design.hand.skin.DEFAULT_VOXEL_MM`).

    Returns
    -------
    Scene
    """
    g = as_grav(grav)
    metadata = dict(getattr(g, "metadata", {}) or {})
    notes: list[str] = []
    points = np.asarray(g.points, dtype=float).reshape(-1, 3)
    cost = np.asarray(g.cost, dtype=float).reshape(-1)
    finger = np.asarray(g.finger).astype(np.int64).reshape(-1)
    if not (len(points) == len(cost) == len(finger)):
        raise GravError("the GraV's points, cost and finger arrays differ in length.")
    meshes: list[MeshLayer] = []
    obj_layer, obj_ref = _object_layer(obj, metadata, notes)
    if obj_layer is not None:
        meshes.append(obj_layer)
    meshes += _blocker_layers(obj_ref, metadata, notes)
    meshes += _hand_layers(hand, metadata, g, notes, sectors=hand_sectors, style=hand_style, voxel_mm=hand_voxel_mm)
    an = load_analysis(analysis)
    for p in an["patches"]:
        if p.get("hidden"):
            continue
        col = C.PATCH_COLOR
        if p["info"].get("kind") == "object" and p["finger"]:
            col = _halfway_to_white(C.FINGER_COLORS[p["finger"]])
        meshes.append(MeshLayer(p["name"], "patch", p["vertices"], p["faces"], col, finger=p["finger"], info=p["info"]))
    for b in an["boundaries"]:
        col = C.FINGER_COLORS.get(b["finger"], C.BOUNDARY_COLOR) if b["finger"] else C.BOUNDARY_COLOR
        meshes.append(
            MeshLayer(
                b["name"],
                "boundary",
                b["vertices"],
                b["faces"],
                col,
                alpha=0.22,
                finger=b["finger"],
                info={**b["info"], "hidden": bool(b.get("hidden"))},
            )
        )
    lay = load_layout(layout)
    widgets = _widget_marks(lay)
    return Scene(points, cost, finger, meshes, widgets, metadata, an, notes, grav=g, layout=lay)


def layer_label(layer: MeshLayer) -> str:
    """What a mesh layer is, in words, for keys and legends (never a file name).

    ``object: knife``, ``hand``, ``motion boundary (thumb)``, ``object boundary (thumb)``
    (where the object stops the finger), ``haptic patch (thumb)`` (object surface the
    fingertip can touch), ``blocker: forbid box 1``.
    """
    who = f" ({layer.finger})" if layer.finger else ""
    if layer.kind == "object":
        return f"object: {layer.name}"
    if layer.kind == "hand":
        return "hand"
    if layer.kind == "boundary":
        return f"motion boundary{who or ' (whole hand)'}"
    if layer.kind == "patch":
        if str(layer.info.get("kind", "")) == "object":
            return f"object boundary{who}"
        return f"haptic patch{who}"
    if layer.kind == "blocker":
        return f"blocker: {layer.name}"
    return layer.name
