"""The two object types: :class:`GraspObject` (a mesh in metres with grasp frames) and
:class:`GraspFrame` (where and how a hand holds one part of it).

Frame convention (right hand; see ``docs/objects.md``)
------------------------------------------------------
A grasp frame says how a hand is placed on a part:

* ``origin`` (3,) m — for wraps the point on the part's centre line where the middle of the
  palm goes; for pinches the point to pinch.
* ``axis`` (3,) unit — the long axis of the part, pointing from the little-finger side to the
  index side of a right hand holding it. The hand's +X (radial) runs along it.
* ``approach`` (3,) unit, perpendicular to ``axis`` — from the part towards the palm. The
  palmar normal of the hand (−Y of the hand frame) is ``−approach``, so the hand's +Y
  (dorsal) is ``approach`` and its +Z (distal) is ``axis × approach``.
* ``width_m`` — thickness of the part at ``origin`` measured along ``approach`` (the span
  between palm and the far side that the fingers close over; for pinches the thickness
  between the pads).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from grav_design.errors import GravError

FRAME_KINDS: tuple[str, ...] = ("handle", "stem", "rim", "body", "tip")

#: Feix GRASP taxonomy templates a frame may suggest (Feix et al. 2016, IEEE THMS; numbers in comments).
TEMPLATE_NAMES: tuple[str, ...] = (
    "large_diameter",
    "small_diameter",
    "medium_wrap",
    "adducted_thumb",
    "light_tool",  # Feix 1-5
    "prismatic_4_finger",
    "prismatic_3_finger",
    "prismatic_2_finger",
    "palmar_pinch",  # 6-9
    "power_disk",
    "power_sphere",
    "precision_disk",
    "precision_sphere",
    "tripod",  # 10-14
    "hook",
    "lateral",
    "index_finger_extension",
    "extension_type",
    "distal_type",  # 15 ("fixed hook")-19
    "writing_tripod",
    "tripod_variation",
    "parallel_extension",
    "adduction_grip",
    "tip_pinch",  # 20-24
    "lateral_tripod",
    "sphere_4_finger",
    "quadpod",
    "sphere_3_finger",
    "stick",  # 25-29
    "palmar",
    "ring",
    "ventral",
    "inferior_pincer",  # 30-33
)


def _unit(v: Any, what: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise GravError(f"grasp frame {what} must be 3 finite numbers, got {v!r}.")
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise GravError(f"grasp frame {what} must not be the zero vector.")
    return a / n


@dataclass(frozen=True, eq=False)
class GraspFrame:
    """Where and how a right hand holds one part of an object (object frame, metres).

    Parameters
    ----------
    name : str
        Frame name, unique within its object (e.g. ``"handle"``).
    kind : str
        One of ``FRAME_KINDS``: ``"handle"`` (a bar to wrap), ``"stem"`` (a thin shaft),
        ``"rim"`` (the edge of a vessel), ``"body"`` (the main bulk), ``"tip"`` (a thin
        extremity to pinch).
    origin : (3,) float, metres
        Centre-line point of the wrap, or the point to pinch.
    axis : (3,) float
        Long axis of the part, little-finger side → index side; normalised on creation.
    approach : (3,) float
        From the part towards the palm; made perpendicular to ``axis`` and normalised.
    width_m : float
        Thickness of the part at ``origin`` along ``approach``, metres.
    templates : tuple of str
        Grasp template names that suit this part, best first.
    description : str
        What the frame is and, for automatic frames, how it was chosen.
    """

    name: str
    kind: str
    origin: np.ndarray
    axis: np.ndarray
    approach: np.ndarray
    width_m: float
    templates: tuple[str, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if self.kind not in FRAME_KINDS:
            raise GravError(f"grasp frame '{self.name}' has kind '{self.kind}'; use one of {', '.join(FRAME_KINDS)}.")
        origin = np.asarray(self.origin, dtype=np.float64).reshape(-1)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise GravError(f"grasp frame '{self.name}' origin must be 3 finite numbers (metres).")
        axis = _unit(self.axis, f"'{self.name}' axis")
        approach = np.asarray(self.approach, dtype=np.float64).reshape(-1)
        approach = _unit(approach, f"'{self.name}' approach")
        approach = approach - axis * float(axis @ approach)
        if np.linalg.norm(approach) < 1e-6:
            raise GravError(f"grasp frame '{self.name}' approach is parallel to its axis.")
        approach = approach / np.linalg.norm(approach)
        width = float(self.width_m)
        if not np.isfinite(width) or width <= 0:
            raise GravError(
                f"grasp frame '{self.name}' width_m must be a positive number of metres, got {self.width_m!r}."
            )
        unknown = [t for t in self.templates if t not in TEMPLATE_NAMES]
        if unknown:
            raise GravError(
                f"grasp frame '{self.name}' names unknown template '{unknown[0]}'; known: {', '.join(TEMPLATE_NAMES)}."
            )
        for key, value in (("origin", origin), ("axis", axis), ("approach", approach)):
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        object.__setattr__(self, "width_m", width)
        object.__setattr__(self, "templates", tuple(self.templates))

    @classmethod
    def restore(cls, name, kind, origin, axis, approach, width_m, templates, description) -> "GraspFrame":
        """A frame from values a frame already holds (a cache entry), bit for bit: the axis and
        approach are taken as stored, not normalised again (which could move their last bits).
        The kind and templates are still checked."""
        if kind not in FRAME_KINDS or any(t not in TEMPLATE_NAMES for t in templates):
            raise GravError(f"grasp frame '{name}' has an unknown kind or template.")
        frame = object.__new__(cls)
        for key, value in (("origin", origin), ("axis", axis), ("approach", approach)):
            a = np.array(value, dtype=np.float64).reshape(3)
            a.setflags(write=False)
            object.__setattr__(frame, key, a)
        for key, value in (
            ("name", str(name)),
            ("kind", str(kind)),
            ("width_m", float(width_m)),
            ("templates", tuple(str(t) for t in templates)),
            ("description", str(description)),
        ):
            object.__setattr__(frame, key, value)
        return frame

    @property
    def normal(self) -> np.ndarray:
        """(3,) unit ``axis × approach``: the hand's distal (+Z) direction for this frame."""
        return np.cross(self.axis, self.approach)

    def rotation(self) -> np.ndarray:
        """(3, 3) rotation whose columns are the hand's X, Y, Z axes in the object frame.

        X = ``axis`` (radial), Y = ``approach`` (dorsal; the palmar normal −Y faces the part),
        Z = ``axis × approach`` (distal).
        """
        return np.column_stack([self.axis, self.approach, self.normal])

    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous transform: this frame (hand orientation at ``origin``) → object frame."""
        m = np.eye(4)
        m[:3, :3] = self.rotation()
        m[:3, 3] = self.origin
        return m

    def transformed(self, matrix: np.ndarray) -> "GraspFrame":
        """The same frame after a rigid (4, 4) transform of the object (scale must be uniform)."""
        t = np.asarray(matrix, dtype=np.float64)
        r = t[:3, :3]
        s = float(np.cbrt(abs(np.linalg.det(r))))
        return GraspFrame(
            name=self.name,
            kind=self.kind,
            origin=r @ self.origin + t[:3, 3],
            axis=r @ self.axis,
            approach=r @ self.approach,
            width_m=self.width_m * s,
            templates=self.templates,
            description=self.description,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (lengths in mm, labelled)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "origin_mm": [round(float(v) * 1000.0, 4) for v in self.origin],
            "axis": [round(float(v), 6) for v in self.axis],
            "approach": [round(float(v), 6) for v in self.approach],
            "width_mm": round(self.width_m * 1000.0, 3),
            "templates": list(self.templates),
            "description": self.description,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "GraspFrame":
        """Inverse of :meth:`to_dict` (accepts ``origin_mm``/``width_mm`` or ``origin``/``width_m`` in metres)."""
        try:
            origin = np.asarray(d["origin_mm"], float) / 1000.0 if "origin_mm" in d else np.asarray(d["origin"], float)
            width = float(d["width_mm"]) / 1000.0 if "width_mm" in d else float(d["width_m"])
            return cls(
                name=str(d["name"]),
                kind=str(d["kind"]),
                origin=origin,
                axis=d["axis"],
                approach=d["approach"],
                width_m=width,
                templates=tuple(d.get("templates", ())),
                description=str(d.get("description", "")),
            )
        except KeyError as exc:
            raise GravError(f"grasp frame is missing the key {exc.args[0]!r}.") from None


class GraspObject:
    """A graspable object: a triangle mesh in metres (object frame) plus named grasp frames.

    The mesh is held as two plain arrays (``vertices``, ``faces``); the ``trimesh.Trimesh`` of
    :attr:`mesh` is built from them on first access, so that code which needs only the arrays,
    the bounds or the hash (a simulation whose grasp and grids come from the disk cache) never
    imports trimesh. Once built, the Trimesh is the object's geometry: ``vertices``, ``faces``
    and the bounds read it, so an in-place edit of ``obj.mesh`` shows everywhere (the content
    hash stays the one computed at creation, as before).

    Parameters
    ----------
    name : str
    mesh : trimesh.Trimesh, optional
        Vertices in metres, object frame; duplicate vertices merged, normals outward. Give
        either ``mesh`` or ``vertices`` and ``faces``.
    frames : dict[str, GraspFrame]
        Named grasp frames (built-in ones, or proposed by :func:`auto_frames` for files).
    content_hash : str
        Hash of the vertex and face bytes (``grav_design.io.content_hash``).
    watertight : bool
        True when the mesh is a closed 2-manifold (inside tests are exact).
    source : str
        File path, or ``"builtin:<name>"``.
    units_in : str
        The unit the source was read in (``"m"``, ``"cm"``, ``"mm"``).
    face_groups : dict[str, (k,) int]
        Named sets of face indices (e.g. ``"blade"``, ``"handle"``), usable as blockers.
    description : str
    params : dict
        Parameters of a parametric built-in (``radius_mm``, ...); empty otherwise.
    vertices : (n, 3) float, metres; faces : (m, 3) int, optional
        The mesh as arrays (keyword only), instead of ``mesh``; the Trimesh is built from them
        (``process=False``: exactly these arrays) when :attr:`mesh` is first read.
    """

    def __init__(
        self,
        name: str,
        mesh: Any = None,
        frames: dict[str, GraspFrame] | None = None,
        content_hash: str = "",
        watertight: bool = False,
        source: str = "",
        units_in: str = "m",
        face_groups: dict[str, np.ndarray] | None = None,
        description: str = "",
        params: dict[str, float] | None = None,
        *,
        vertices: np.ndarray | None = None,
        faces: np.ndarray | None = None,
    ):
        if mesh is None:
            if vertices is None or faces is None:
                raise GravError(f"object '{name}' needs a mesh, or its vertices and faces.")
            v = np.array(vertices, dtype=np.float64).reshape(-1, 3)
            f = np.array(faces, dtype=np.int64).reshape(-1, 3)
            v.setflags(write=False)  # edit the geometry through obj.mesh (then it is the truth)
            f.setflags(write=False)
            self._vertices: np.ndarray | None = v
            self._faces: np.ndarray | None = f
        elif vertices is not None or faces is not None:
            raise GravError(f"object '{name}': give a mesh or vertices and faces, not both.")
        else:
            self._vertices = self._faces = None
        self._mesh = mesh
        self.name = name
        self.frames = frames if frames is not None else {}
        self.content_hash = content_hash
        self.watertight = watertight
        self.source = source
        self.units_in = units_in
        self.face_groups = face_groups if face_groups is not None else {}
        self.description = description
        self.params = params if params is not None else {}

    @property
    def mesh(self):
        """The ``trimesh.Trimesh`` (metres, object frame), built on first access from the arrays."""
        if self._mesh is None:
            import trimesh  # lazy: trimesh is not on the warm simulate path

            assert self._vertices is not None and self._faces is not None  # __init__ keeps one form
            self._mesh = trimesh.Trimesh(
                vertices=self._vertices.copy(), faces=self._faces.copy(), process=False, validate=False
            )
            self._vertices = self._faces = None  # from now on the Trimesh is the geometry
        return self._mesh

    @mesh.setter
    def mesh(self, value) -> None:
        self._mesh = value
        self._vertices = self._faces = None

    @property
    def mesh_built(self) -> bool:
        """True once :attr:`mesh` has been read (or the object was made from a Trimesh)."""
        return self._mesh is not None

    @property
    def vertices(self) -> np.ndarray:
        """(n, 3) float64 vertices, metres (the Trimesh's once it exists; read-only before)."""
        if self._mesh is not None:
            return np.asarray(self._mesh.vertices, dtype=np.float64)
        assert self._vertices is not None
        return self._vertices

    @property
    def faces(self) -> np.ndarray:
        """(m, 3) int64 vertex indices of the triangles."""
        if self._mesh is not None:
            return np.asarray(self._mesh.faces, dtype=np.int64)
        assert self._faces is not None
        return self._faces

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounding box [min, max] of the vertices the faces use, metres
        (what ``trimesh.Trimesh.bounds`` gives, without building the Trimesh)."""
        if self._mesh is not None:
            return np.asarray(self._mesh.bounds, dtype=np.float64)
        v, f = self.vertices, self.faces
        used = np.zeros(len(v), dtype=bool)
        used[f.reshape(-1)] = True
        inside = v[used]
        if len(inside) == 0:
            return np.full((2, 3), np.nan)
        return np.array([inside.min(axis=0), inside.max(axis=0)])

    @property
    def size_mm(self) -> np.ndarray:
        """(3,) bounding-box extents along x, y, z, millimetres."""
        return np.ptp(self.bounds, axis=0) * 1000.0

    def frame(self, name: str | None = None) -> GraspFrame:
        """The frame called ``name`` (default: the first one); unknown names give a sentence."""
        if not self.frames:
            raise GravError(f"object '{self.name}' has no grasp frames; give a wrist pose instead.")
        if name is None:
            return next(iter(self.frames.values()))
        if name not in self.frames:
            raise GravError(f"object '{self.name}' has no grasp frame '{name}'; it has: {', '.join(self.frames)}.")
        return self.frames[name]

    def face_group(self, name: str) -> np.ndarray:
        """(k,) int face indices of the named group; unknown names give a sentence."""
        if name not in self.face_groups:
            have = ", ".join(self.face_groups) or "none"
            raise GravError(f"object '{self.name}' has no face group '{name}'; it has: {have}.")
        return self.face_groups[name]

    def submesh(self, group: str):
        """The faces of one face group as a new ``trimesh.Trimesh`` (metres)."""
        faces = self.face_group(group)
        return self.mesh.submesh([faces], append=True, repair=False)

    def summary(self) -> dict[str, Any]:
        """JSON-friendly description (lengths in mm)."""
        bounds = self.bounds * 1000.0
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "units_in": self.units_in,
            "size_mm": [round(float(v), 3) for v in self.size_mm],
            "bbox_min_mm": [round(float(v), 3) for v in bounds[0]],
            "bbox_max_mm": [round(float(v), 3) for v in bounds[1]],
            "vertices": int(len(self.vertices)),
            "faces": int(len(self.faces)),
            "watertight": bool(self.watertight),
            "volume_cm3": round(float(self.mesh.volume) * 1e6, 3) if self.watertight else None,
            "hash": self.content_hash,
            "frames": [f.to_dict() for f in self.frames.values()],
            "face_groups": {k: int(len(v)) for k, v in self.face_groups.items()},
        }
        if self.params:
            out["params"] = dict(self.params)
        return out

    def __repr__(self) -> str:
        size = "×".join(f"{v:.0f}" for v in self.size_mm)
        return f"GraspObject({self.name!r}, {size} mm, {len(self.faces)} faces, frames={list(self.frames)})"
