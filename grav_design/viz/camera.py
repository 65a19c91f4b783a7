"""Cameras for the renders: standard views, a designer camera, and the projection to pixels.

Frames and units: scene points are in the GraV's object frame, metres. Image pixels: x to the
right, y down, pixel ``(row i, column j)`` covers ``[j, j+1) x [i, i+1)`` so its centre is at
``(j + 0.5, i + 0.5)``.

Standard views (object frame, +Z up):

========  =============================  ==========================
view      camera looks along             image right / image up
========  =============================  ==========================
front     +Y (camera on the -Y side)     +X / +Z
back      -Y                             -X / +Z
side      -X (camera on the +X side)     +Y / +Z
left      +X                             -Y / +Z
top       -Z (camera above)              +X / +Y
iso       from (+X, -Y, +Z)              oblique
========  =============================  ==========================

A designer camera is a dict with the keys ``azimuth_deg`` (0 = front, 90 = side, counted
counter-clockwise seen from above), ``elevation_deg`` (90 = top), ``distance_mm``,
``target_mm`` (3 values), or ``eye_mm`` + ``target_mm`` (+ ``up``), plus optional
``fov_deg`` (vertical field of view, default 35) and ``projection``
(``"perspective"``, the default for designer cameras, or ``"orthographic"``).
Standard views are orthographic, so the scale bar in the render is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from grav_design.errors import GravError

#: view name -> (azimuth_deg, elevation_deg)
STANDARD_VIEWS: dict[str, tuple[float, float]] = {
    "front": (0.0, 0.0),
    "back": (180.0, 0.0),
    "side": (90.0, 0.0),
    "left": (-90.0, 0.0),
    "top": (0.0, 90.0),
    "iso": (45.0, 30.0),
}

_CAMERA_KEYS = {
    "azimuth_deg",
    "elevation_deg",
    "distance_mm",
    "target_mm",
    "eye_mm",
    "up",
    "fov_deg",
    "projection",
}


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not n > 1e-12:
        raise GravError("the camera direction has zero length; give an eye_mm that differs from target_mm.")
    return np.asarray(v, dtype=float) / n


def direction_from_angles(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector from the target towards the eye for an azimuth / elevation in degrees.

    Azimuth 0 puts the eye on the -Y side (front view), 90 on the +X side (side view);
    elevation 90 puts it above (+Z, top view).
    """
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return np.array([math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)])


def _up_for(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    if abs(elevation_deg) > 89.0:
        az = math.radians(azimuth_deg)
        s = 1.0 if elevation_deg > 0 else -1.0
        return s * np.array([-math.sin(az), math.cos(az), 0.0])
    return np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Camera:
    """A pinhole or orthographic camera and its image.

    Attributes
    ----------
    eye, target, up : (3,) float, metres, object frame
    width, height : int
        Image size in pixels.
    viewport : (x0, y0, w, h) int
        Pixel rectangle of the image the scene is drawn into (the rest holds the colour bar).
    projection : "orthographic" | "perspective"
    fov_deg : float
        Vertical field of view (perspective).
    ortho_height_m : float
        World height shown by the viewport (orthographic), metres.
    name : str
        The view's name, for captions.
    """

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    width: int
    height: int
    viewport: tuple[int, int, int, int]
    projection: str = "orthographic"
    fov_deg: float = 35.0
    ortho_height_m: float = 0.3
    name: str = "custom"
    _basis: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.projection not in ("orthographic", "perspective"):
            raise GravError(f"unknown camera projection {self.projection!r}; use 'orthographic' or 'perspective'.")
        fwd = _unit(np.asarray(self.target, float) - np.asarray(self.eye, float))
        up = np.asarray(self.up, float)
        right = np.cross(fwd, up)
        if np.linalg.norm(right) < 1e-9:  # up parallel to the view direction
            alt = np.array([0.0, 1.0, 0.0]) if abs(fwd[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
            right = np.cross(fwd, alt)
        right = _unit(right)
        true_up = np.cross(right, fwd)
        object.__setattr__(self, "_basis", np.stack([right, true_up, fwd]))

    # -- geometry ---------------------------------------------------------------------
    @property
    def right(self) -> np.ndarray:
        """(3,) unit vector that points to the right of the image."""
        return self._basis[0]

    @property
    def image_up(self) -> np.ndarray:
        """(3,) unit vector that points up in the image."""
        return self._basis[1]

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit view direction (eye -> target)."""
        return self._basis[2]

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (perspective)."""
        return 0.5 * self.viewport[3] / math.tan(math.radians(self.fov_deg) / 2.0)

    @property
    def pixels_per_metre(self) -> float:
        """Scale of an orthographic view: pixels per metre (perspective: at the target)."""
        if self.projection == "orthographic":
            return self.viewport[3] / self.ortho_height_m
        dist = float(np.linalg.norm(np.asarray(self.target) - np.asarray(self.eye)))
        return self.focal_px / max(dist, 1e-9)

    def to_camera_coords(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) object-frame metres -> (n, 3) camera coordinates (right, up, depth), metres."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        return (p - np.asarray(self.eye, float)) @ self._basis.T

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project object-frame points to image pixels.

        Parameters
        ----------
        points : (n, 3) float, metres, object frame

        Returns
        -------
        xy : (n, 2) float
            Pixel coordinates in the final image (x right, y down; pixel centres at +0.5).
        key : (n,) float
            Depth key that is linear in screen space (interpolated across triangles);
            smaller is nearer.
        depth : (n,) float, metres
            Distance along the view direction from the eye; points with ``depth <= 0`` are
            behind a perspective camera.
        """
        c = self.to_camera_coords(points)
        x0, y0, vw, vh = self.viewport
        cx, cy = x0 + vw / 2.0, y0 + vh / 2.0
        depth = c[:, 2]
        if self.projection == "orthographic":
            s = self.pixels_per_metre
            xy = np.stack([cx + s * c[:, 0], cy - s * c[:, 1]], axis=1)
            key = depth.copy()
        else:
            f = self.focal_px
            with np.errstate(divide="ignore", invalid="ignore"):
                z = np.where(depth > 1e-9, depth, np.nan)
                xy = np.stack([cx + f * c[:, 0] / z, cy - f * c[:, 1] / z], axis=1)
                key = -1.0 / z
        return xy, key, depth

    def pixels(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) metres -> (n, 2) int pixel indices ``(row, column)`` of the projected points.

        Points outside the image or behind the camera get ``(-1, -1)``.
        """
        xy, _, depth = self.project(points)
        with np.errstate(invalid="ignore"):
            col = np.floor(xy[:, 0])
            row = np.floor(xy[:, 1])
        ok = np.isfinite(col) & np.isfinite(row) & (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)
        if self.projection == "perspective":
            ok &= depth > 0
        out = np.full((len(xy), 2), -1, dtype=np.int64)
        out[ok, 0] = row[ok].astype(np.int64)
        out[ok, 1] = col[ok].astype(np.int64)
        return out

    def to_dict(self) -> dict:
        """JSON-friendly description (mm and degrees)."""
        return {
            "name": self.name,
            "eye_mm": [round(float(v) * 1000, 3) for v in self.eye],
            "target_mm": [round(float(v) * 1000, 3) for v in self.target],
            "up": [round(float(v), 6) for v in self.up],
            "projection": self.projection,
            "fov_deg": self.fov_deg,
            "ortho_height_mm": round(self.ortho_height_m * 1000, 3),
            "size": [self.width, self.height],
            "viewport": list(self.viewport),
        }


def bounds_of(*point_sets: np.ndarray) -> np.ndarray:
    """(2, 3) axis-aligned bounds (metres) of all finite points in the given (n, 3) arrays.

    Empty input gives a 10 cm box around the origin.
    """
    pts = [np.asarray(p, float).reshape(-1, 3) for p in point_sets if p is not None and np.size(p)]
    allp = np.concatenate(pts) if pts else np.zeros((0, 3))
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if not len(allp):
        return np.array([[-0.05, -0.05, -0.05], [0.05, 0.05, 0.05]])
    return np.stack([allp.min(0), allp.max(0)])


def camera_for_view(
    view: str | dict | Camera,
    bounds: np.ndarray,
    size: tuple[int, int] = (1200, 900),
    viewport: tuple[int, int, int, int] | None = None,
    margin: float = 0.06,
) -> Camera:
    """A camera that shows ``bounds`` in ``viewport``.

    Parameters
    ----------
    view : str, dict or Camera
        A standard view name (see :data:`STANDARD_VIEWS`), a designer camera dict (module
        docstring; mm and degrees) or a ready Camera (returned with the size and viewport
        replaced).
    bounds : (2, 3) or (n, 3) float, metres
        Box that must be visible (min corner, max corner), or points that must be visible
        (tighter framing: the view is centred on their projected extent).
    size : (width, height) int, pixels
    viewport : (x0, y0, w, h), optional
        Defaults to the whole image.
    margin : float
        Empty border as a fraction of the viewport.

    Returns
    -------
    Camera
    """
    width, height = int(size[0]), int(size[1])
    if width < 16 or height < 16:
        raise GravError(f"image size {width}x{height} is too small; use at least 16x16 pixels.")
    x0, y0, vw, vh = (int(v) for v in (viewport or (0, 0, width, height)))
    vp = (x0, y0, vw, vh)
    pts = np.asarray(bounds, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        pts = np.array([[-0.05, -0.05, -0.05], [0.05, 0.05, 0.05]])
    box = np.stack([pts.min(0), pts.max(0)])
    centre = box.mean(axis=0)
    if len(pts) == 2:  # a (min, max) box: fit its eight corners
        corners = np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    else:  # a point set: fit the points themselves (tighter framing)
        corners = pts
    radius = max(float(np.linalg.norm(box[1] - box[0])) / 2.0, 1e-3)

    if isinstance(view, Camera):
        return Camera(
            view.eye,
            view.target,
            view.up,
            width,
            height,
            vp,
            view.projection,
            view.fov_deg,
            view.ortho_height_m,
            view.name,
        )

    projection = "orthographic"
    fov = 35.0
    distance = None
    target = centre
    target_given = False
    if isinstance(view, str):
        key = view.strip().lower()
        if key not in STANDARD_VIEWS:
            raise GravError(f"unknown view {view!r}; use one of {', '.join(STANDARD_VIEWS)} or a camera dict.")
        az, el = STANDARD_VIEWS[key]
        direction = direction_from_angles(az, el)
        up = _up_for(az, el)
        name = key
    elif isinstance(view, dict):
        unknown = set(view) - _CAMERA_KEYS
        if unknown:
            raise GravError(f"unknown camera key {sorted(unknown)[0]!r}; use {', '.join(sorted(_CAMERA_KEYS))}.")
        projection = str(view.get("projection", "perspective"))
        if projection not in ("perspective", "orthographic"):
            raise GravError(f"camera projection {projection!r} is unknown; use 'perspective' or 'orthographic'.")
        fov = _num(view, "fov_deg", 35.0)
        if not 1.0 <= fov <= 150.0:
            raise GravError(f"fov_deg {fov} is outside 1..150 degrees.")
        if "target_mm" in view:
            target = _vec3(view["target_mm"], "target_mm") / 1000.0
            target_given = True
        if "eye_mm" in view:
            eye = _vec3(view["eye_mm"], "eye_mm") / 1000.0
            direction = _unit(eye - target)
            distance = float(np.linalg.norm(eye - target))
            up = _vec3(view["up"], "up") if "up" in view else np.array([0.0, 0.0, 1.0])
        else:
            az = _num(view, "azimuth_deg", 0.0)
            el = _num(view, "elevation_deg", 0.0)
            direction = direction_from_angles(az, el)
            up = _vec3(view["up"], "up") if "up" in view else _up_for(az, el)
            if "distance_mm" in view:
                distance = _num(view, "distance_mm", 0.0) / 1000.0
                if not distance > 0:
                    raise GravError(f"distance_mm must be positive, got {view['distance_mm']}.")
        name = "designer"
    else:
        raise GravError(f"a view must be a name or a camera dict, not {type(view).__name__}.")

    if projection == "orthographic":
        dist = distance if distance is not None else 4.0 * radius + 0.1
        cam = Camera(target + direction * dist, target, up, width, height, vp, "orthographic", fov, 1.0, name)
        c = cam.to_camera_coords(corners)
        if not target_given:  # centre the projected extent
            mid_x = 0.5 * (c[:, 0].min() + c[:, 0].max())
            mid_y = 0.5 * (c[:, 1].min() + c[:, 1].max())
            target = target + cam.right * mid_x + cam.image_up * mid_y
            cam = Camera(target + direction * dist, target, up, width, height, vp, "orthographic", fov, 1.0, name)
            c = cam.to_camera_coords(corners)
        span_y = 2.0 * float(np.max(np.abs(c[:, 1])))
        span_x = 2.0 * float(np.max(np.abs(c[:, 0])))
        h = max(span_y, span_x * vp[3] / vp[2], 1e-3) / (1.0 - 2.0 * margin)
        return Camera(cam.eye, target, up, width, height, vp, "orthographic", fov, h, name)

    if distance is None:
        # smallest distance at which every bounds corner projects inside the margins
        probe = Camera(target + direction, target, up, width, height, vp, "perspective", fov, 1.0, name)
        c = (corners - target) @ probe._basis.T  # (right, up, forward) about the target
        f = probe.focal_px
        need = [
            np.abs(c[:, 0]) * f / (vp[2] / 2.0 * (1.0 - 2.0 * margin)) - c[:, 2],
            np.abs(c[:, 1]) * f / (vp[3] / 2.0 * (1.0 - 2.0 * margin)) - c[:, 2],
        ]
        distance = max(float(np.max(need)), float(np.max(-c[:, 2])) + 0.01, 0.05 * radius)
    return Camera(target + direction * distance, target, up, width, height, vp, "perspective", fov, 1.0, name)


def _num(view: dict, name: str, default: float) -> float:
    """A finite number from a camera dict, or a GravError sentence naming the key."""
    value = view.get(name, default)
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GravError(f"camera key {name!r} needs a number, got {value!r}.") from None
    if not np.isfinite(v):
        raise GravError(f"camera key {name!r} has a non-finite value: {value!r}.")
    return v


def _vec3(value, name: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise GravError(f"camera key {name!r} needs three numbers, got {value!r}.") from None
    if not np.all(np.isfinite(v)):
        raise GravError(f"camera key {name!r} has a non-finite value: {value!r}.")
    return v
