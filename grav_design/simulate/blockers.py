"""Region blockers: places the GraV must leave out (``forbid``) or the finger cannot pass (``obstruct``).

All geometry is in the **object frame**. Text syntax (one blocker per ``--blocker``; lengths
in millimetres)::

    forbid:box:x0,y0,z0,x1,y1,z1          axis-aligned box between two corners
    obstruct:sphere:x,y,z,r               sphere (centre, radius)
    forbid:capsule:x0,y0,z0,x1,y1,z1,r    capsule (axis end points, radius)
    obstruct:mesh:PATH                    a closed mesh file (its inside), read like an object
    forbid:faces:GROUP[:margin]           within ``margin`` mm (default 10) of a face group
                                          of the object, e.g. ``forbid:faces:blade``

JSON: a list (or one object) of ``{"kind": "forbid"|"obstruct", "shape": ..., ...}`` with
``min_mm``/``max_mm`` (box), ``centre_mm``/``radius_mm`` (sphere), ``a_mm``/``b_mm``/
``radius_mm`` (capsule), ``path`` (mesh), ``group``/``margin_mm`` (faces).

- ``forbid`` removes the GraV points (interaction elements) inside the region after the flood
  fill; it does not change which configurations are reachable.
- ``obstruct`` adds the region as an obstacle for every capsule of the moving finger, so it
  cuts the flood fill like the object does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from grav_design.errors import GravError
from grav_design.io.userfile import read_json
from grav_design.objects.loader import load_object
from solvers import sdf as S

KINDS = ("forbid", "obstruct")
SHAPES = ("box", "sphere", "capsule", "mesh", "faces")
_N_NUMBERS = {"box": 6, "sphere": 4, "capsule": 7}
DEFAULT_FACES_MARGIN_MM = 10.0


@dataclass(frozen=True)
class Blocker:
    """One region blocker (object frame).

    Attributes
    ----------
    kind : {"forbid", "obstruct"}
    shape : {"box", "sphere", "capsule", "mesh", "faces"}
    values_m : tuple of float, metres
        box: (x0, y0, z0, x1, y1, z1) with x0 <= x1 ...; sphere: (x, y, z, r);
        capsule: (x0, y0, z0, x1, y1, z1, r); empty for mesh / faces.
    path : str or None
        Mesh file (shape "mesh").
    group : str or None
        Face-group name of the object (shape "faces").
    margin_m : float
        Distance from the faces that counts as inside (shape "faces"), metres.
    """

    kind: str
    shape: str
    values_m: tuple[float, ...] = ()
    path: str | None = None
    group: str | None = None
    margin_m: float = DEFAULT_FACES_MARGIN_MM / 1000.0
    _mesh: Any = field(default=None, compare=False, repr=False)
    _grids: Any = field(default=None, compare=False, repr=False)  # SDF grids of mesh / faces regions

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise GravError(f"blocker kind must be 'forbid' or 'obstruct', got '{self.kind}'.")
        if self.shape not in SHAPES:
            raise GravError(f"blocker shape must be one of {', '.join(SHAPES)}, got '{self.shape}'.")
        v = tuple(float(x) for x in self.values_m)
        object.__setattr__(self, "values_m", v)
        if self.shape in _N_NUMBERS:
            n = _N_NUMBERS[self.shape]
            if len(v) != n or not all(math.isfinite(x) for x in v):
                raise GravError(f"a {self.shape} blocker needs {n} finite numbers (mm), got {len(v)}.")
            if self.shape == "box":
                lo, hi = np.minimum(v[:3], v[3:]), np.maximum(v[:3], v[3:])
                object.__setattr__(self, "values_m", tuple(lo.tolist() + hi.tolist()))
            elif v[-1] <= 0:
                raise GravError(f"a {self.shape} blocker needs a positive radius, got {v[-1] * 1000:g} mm.")
        if self.shape == "mesh" and not self.path:
            raise GravError("a mesh blocker needs a file path (obstruct:mesh:PATH).")
        if self.shape == "faces":
            if not self.group:
                raise GravError("a faces blocker needs a face-group name (forbid:faces:GROUP).")
            if not (self.margin_m > 0 and math.isfinite(self.margin_m)):
                raise GravError(f"a faces blocker needs a positive margin, got {self.margin_m * 1000:g} mm.")

    # ------------------------------------------------------------------ description
    def to_dict(self) -> dict[str, Any]:
        """JSON form (mm), as accepted by :func:`blocker_from_dict`."""
        mm = [round(x * 1000.0, 6) for x in self.values_m]
        d: dict[str, Any] = {"kind": self.kind, "shape": self.shape}
        if self.shape == "box":
            d.update(min_mm=mm[:3], max_mm=mm[3:])
        elif self.shape == "sphere":
            d.update(centre_mm=mm[:3], radius_mm=mm[3])
        elif self.shape == "capsule":
            d.update(a_mm=mm[:3], b_mm=mm[3:6], radius_mm=mm[6])
        elif self.shape == "mesh":
            d.update(path=str(self.path))
        else:
            d.update(group=self.group, margin_mm=round(self.margin_m * 1000.0, 6))
        return d

    def to_text(self) -> str:
        """The ``--blocker`` string of this blocker."""
        mm = ",".join(f"{x * 1000.0:g}" for x in self.values_m)
        if self.shape == "mesh":
            return f"{self.kind}:mesh:{self.path}"
        if self.shape == "faces":
            return f"{self.kind}:faces:{self.group}:{self.margin_m * 1000.0:g}"
        return f"{self.kind}:{self.shape}:{mm}"

    # ------------------------------------------------------------------ geometry
    def triangles(self, obj) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (v, 3) m, faces (t, 3)) of a mesh / faces blocker, object frame."""
        if self.shape == "faces":
            if obj is None:
                raise GravError(f"the faces blocker '{self.group}' needs an object, but the grasp has none.")
            groups = getattr(obj, "face_groups", {}) or {}
            if self.group not in groups:
                have = ", ".join(groups) or "none"
                raise GravError(f"object '{obj.name}' has no face group '{self.group}'; it has: {have}.")
            idx = np.asarray(groups[self.group], dtype=np.int64)
            if len(idx) == 0:
                raise GravError(f"face group '{self.group}' of object '{obj.name}' is empty.")
            # a GraspObject's vertices / faces arrays, without building its Trimesh
            geom = obj if hasattr(obj, "faces") else obj.mesh
            return np.asarray(geom.vertices, dtype=np.float64), np.asarray(geom.faces, dtype=np.int64)[idx]
        if self.shape == "mesh":
            mesh = self._mesh
            if mesh is None:
                assert self.path, "__post_init__ checks that a mesh blocker has a path"
                mesh = load_object(self.path).mesh
                object.__setattr__(self, "_mesh", mesh)
            return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
        raise ValueError("analytic blockers have no triangles")

    def bounds(self, obj) -> np.ndarray:
        """(2, 3) bounding box of the region, metres, object frame."""
        v = np.asarray(self.values_m)
        if self.shape == "box":
            return np.array([v[:3], v[3:]])
        if self.shape == "sphere":
            return np.array([v[:3] - v[3], v[:3] + v[3]])
        if self.shape == "capsule":
            lo = np.minimum(v[:3], v[3:6]) - v[6]
            hi = np.maximum(v[:3], v[3:6]) + v[6]
            return np.array([lo, hi])
        verts, faces = self.triangles(obj)
        used = verts[np.unique(faces)]
        pad = self.margin_m if self.shape == "faces" else 0.0
        return np.array([used.min(axis=0) - pad, used.max(axis=0) + pad])

    def sdf(self, points: np.ndarray, obj, spacing: float = 0.002, band: float = 0.02) -> np.ndarray:
        """Signed distance (n,) of object-frame points to the region (negative inside), metres.

        Exact for box, sphere and capsule; mesh and faces use an SDF grid (``solvers.sdf``,
        spacing ``spacing``), values clamped at ``band``.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        v = np.asarray(self.values_m)
        if self.shape == "box":
            return S.box_sdf(p, v[:3], v[3:])
        if self.shape == "sphere":
            return S.sphere_sdf(p, v[:3], v[3])
        if self.shape == "capsule":
            return S.capsule_sdf(p, v[:3], v[3:6], v[6])
        return self._grid(obj, spacing, band).sample(p) - (self.margin_m if self.shape == "faces" else 0.0)

    def _grid(self, obj, spacing: float, band: float):
        """The SDF grid of a mesh / faces region, built once per object, spacing and band (the
        layout tests every widget footprint against the same region)."""
        if self._grids is None:
            object.__setattr__(self, "_grids", {})
        key = (
            id(obj) if self.shape == "faces" else None,
            getattr(obj, "content_hash", None) if self.shape == "faces" else None,
            float(spacing),
            float(band),
        )
        grid = self._grids.get(key)
        if grid is None:
            verts, faces = self.triangles(obj)
            if self.shape == "mesh":
                grid = S.mesh_sdf(verts, faces, spacing=spacing, band=band)
            else:
                grid = S.mesh_sdf(
                    verts, faces, spacing=spacing, band=max(band, self.margin_m + 2 * spacing), signed=False
                )
            if len(self._grids) >= 4:
                self._grids.clear()
            self._grids[key] = grid
        return grid

    def contains(self, points: np.ndarray, obj, spacing: float = 0.002) -> np.ndarray:
        """(n,) bool: points inside the region or on its boundary (``forbid`` removes these)."""
        return self.sdf(points, obj, spacing=spacing) <= 0.0

    def fcl_obstacle(self, obj):
        """The region for the exact backend: ("fcl", (geometry, transform)) or ("mesh", MeshObstacle)."""
        import fcl  # lazy: the exact backend's library, loaded only when that backend runs

        from solvers.collide import MeshObstacle, capsule_transform  # lazy: imports fcl

        v = np.asarray(self.values_m)
        if self.shape == "box":
            return "fcl", (fcl.Box(*(v[3:] - v[:3]).tolist()), fcl.Transform(np.eye(3), 0.5 * (v[:3] + v[3:])))
        if self.shape == "sphere":
            return "fcl", (fcl.Sphere(float(v[3])), fcl.Transform(np.eye(3), v[:3]))
        if self.shape == "capsule":
            return "fcl", (
                fcl.Capsule(float(v[6]), float(np.linalg.norm(v[3:6] - v[:3]))),
                capsule_transform(v[:3], v[3:6]),
            )
        verts, faces = self.triangles(obj)
        if self.shape == "mesh":
            return "mesh", MeshObstacle(verts, faces, solid=True)
        return "mesh", MeshObstacle(verts, faces, solid=False, margin=self.margin_m)


# ---------------------------------------------------------------------------- parsing
def parse_blocker(text: str) -> Blocker:
    """Parse one ``kind:shape:values`` string (mm); see the module docstring."""
    s = str(text).strip()
    parts = s.split(":", 2)
    if len(parts) < 3 or not parts[2]:
        raise GravError(
            f"cannot read blocker '{s}': use kind:shape:values, e.g. forbid:box:x0,y0,z0,x1,y1,z1 (mm) or forbid:faces:blade."
        )
    kind, shape, rest = parts[0].strip().lower(), parts[1].strip().lower(), parts[2].strip()
    if kind not in KINDS:
        raise GravError(f"cannot read blocker '{s}': the kind must be forbid or obstruct, not '{kind}'.")
    if shape not in SHAPES:
        raise GravError(f"cannot read blocker '{s}': the shape must be one of {', '.join(SHAPES)}, not '{shape}'.")
    if shape == "mesh":
        return Blocker(kind, shape, path=rest)
    if shape == "faces":
        group, _, margin = rest.partition(":")
        try:
            m = float(margin) if margin else DEFAULT_FACES_MARGIN_MM
        except ValueError:
            raise GravError(f"cannot read blocker '{s}': the margin '{margin}' is not a number (mm).") from None
        return Blocker(kind, shape, group=group.strip(), margin_m=m / 1000.0)
    try:
        nums = [float(x) for x in rest.split(",")]
    except ValueError:
        raise GravError(f"cannot read blocker '{s}': '{rest}' is not a comma-separated list of numbers (mm).") from None
    n = _N_NUMBERS[shape]
    if len(nums) != n:
        raise GravError(f"cannot read blocker '{s}': a {shape} needs {n} numbers (mm), got {len(nums)}.")
    return Blocker(kind, shape, values_m=tuple(x / 1000.0 for x in nums))


def _vec(d: dict, key: str, n: int, where: str) -> list[float]:
    """``n`` finite numbers (millimetres) under ``key`` (which ends in ``_mm``) of a JSON blocker."""
    if key not in d:
        base = key[: -len("_mm")]
        unitless = [k for k in (base, base + "_m") if k in d]
        if unitless:
            raise GravError(
                f"{where} gives '{unitless[0]}' without the _mm suffix; lengths of a JSON blocker are "
                f"millimetres, written '{key}'."
            )
        raise GravError(f"{where} needs '{key}' (millimetres).")
    v = d[key]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v]
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        raise GravError(f"{where}: '{key}' must be numbers (mm).") from None
    except OverflowError:  # an integer beyond float range
        raise GravError(f"{where}: '{key}' must be finite numbers (mm).") from None
    if len(out) != n:
        raise GravError(f"{where}: '{key}' must have {n} numbers (mm), got {len(out)}.")
    if not all(math.isfinite(x) for x in out):
        raise GravError(f"{where}: '{key}' must be finite numbers (mm).")
    return out


def blocker_from_dict(d: dict) -> Blocker:
    """One blocker from its JSON form (see the module docstring)."""
    if not isinstance(d, dict):
        raise GravError("a blocker in JSON must be an object with 'kind' and 'shape'.")
    kind, shape = str(d.get("kind", "")).lower(), str(d.get("shape", "")).lower()
    where = f"blocker {kind or '?'}:{shape or '?'}"
    if shape == "box":
        v = _vec(d, "min_mm", 3, where) + _vec(d, "max_mm", 3, where)
    elif shape == "sphere":
        v = _vec(d, "centre_mm", 3, where) + _vec(d, "radius_mm", 1, where)
    elif shape == "capsule":
        v = _vec(d, "a_mm", 3, where) + _vec(d, "b_mm", 3, where) + _vec(d, "radius_mm", 1, where)
    elif shape == "mesh":
        return Blocker(kind, shape, path=str(d.get("path", "")))
    elif shape == "faces":
        margin = _vec(d, "margin_mm", 1, where)[0] if "margin_mm" in d or "margin" in d else DEFAULT_FACES_MARGIN_MM
        return Blocker(kind, shape, group=str(d.get("group", "")), margin_m=margin / 1000.0)
    else:
        return Blocker(kind, shape)  # raises the shape sentence
    return Blocker(kind, shape, values_m=tuple(x / 1000.0 for x in v))


def load_blockers(path: str | Path) -> list[Blocker]:
    """Blockers from a JSON file (a list of blocker objects, or one)."""
    p = Path(path)
    data = read_json(p, "blocker file")
    if isinstance(data, dict):
        data = data.get("blockers", [data])
    if not isinstance(data, list):
        raise GravError(f"blocker file {p} must hold a list of blockers.")
    return [blocker_from_dict(d) for d in data]


def as_blockers(items: Iterable[Any]) -> list[Blocker]:
    """Blockers from a mix of Blocker objects, ``kind:shape:values`` strings, dicts and ``.json`` paths."""
    out: list[Blocker] = []
    for it in items or ():
        if isinstance(it, Blocker):
            out.append(it)
        elif isinstance(it, dict):
            out.append(blocker_from_dict(it))
        elif isinstance(it, (str, Path)):
            s = str(it)
            if s.lower().endswith(".json") and ":" not in s.split("/")[-1]:
                out.extend(load_blockers(s))
            else:
                out.append(parse_blocker(s))
        else:
            raise GravError(f"cannot use {type(it).__name__} as a blocker; give a Blocker, a string or a dict.")
    return out
