"""Headless PNG renders of a GraV with its object, hand, analysis layers and widgets.

The 3-D scene is drawn by the numpy rasteriser (:mod:`grav_design.viz.raster`); matplotlib
(Agg, no display) only adds the text: title, colour bar ("cost (deg)") or finger legend,
scale bar, axis triad and widget labels. The output is deterministic: the same inputs give
the same pixels, and :func:`render_camera` returns the camera a render uses, so
``camera.pixels(points)`` says where each point lands in the PNG.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from grav_design.errors import GravError, clip
from grav_design.hand.names import FINGERS
from grav_design.io.atomic import atomic_path
from grav_design.io.userfile import parse_json, read_text
from grav_design.viz import colors as C
from grav_design.viz.annotate import _compose, _geometry_for
from grav_design.viz.camera import STANDARD_VIEWS, Camera, camera_for_view
from grav_design.viz.raster import Canvas, draw_marker
from grav_design.viz.scene import Scene, build_scene, public_mode

BACKGROUND = (0.975, 0.975, 0.98)
COLOR_BY = ("cost", "finger")


def parse_size(size) -> tuple[int, int]:
    """``"1200x900"`` or ``(1200, 900)`` -> ``(width, height)`` pixels (16..8000 each)."""
    if isinstance(size, str):
        parts = size.lower().replace("×", "x").split("x")
        if len(parts) != 2:
            raise GravError(f"image size {size!r} must look like 1200x900 (width x height in pixels).")
        try:
            w, h = int(parts[0]), int(parts[1])
        except ValueError:
            raise GravError(f"image size {size!r} must look like 1200x900 (width x height in pixels).") from None
    else:
        try:
            w, h = (int(v) for v in size)
        except (TypeError, ValueError):
            raise GravError(f"image size {size!r} must be two integers (width, height) in pixels.") from None
    if not (16 <= w <= 8000 and 16 <= h <= 8000):
        raise GravError(f"image size {w}x{h} is outside 16..8000 pixels per side.")
    return w, h


#: Plausible ranges of the numbers in a designer camera (units in the key names).
CAMERA_RANGES: dict[str, tuple[float, float]] = {
    "azimuth_deg": (-360.0, 360.0),
    "elevation_deg": (-90.0, 90.0),
    "distance_mm": (1e-3, 100_000.0),
    "fov_deg": (1.0, 150.0),
    "target_mm": (-100_000.0, 100_000.0),
    "eye_mm": (-100_000.0, 100_000.0),
    "up": (-1000.0, 1000.0),
}


def _check_camera_numbers(d: dict) -> dict:
    """Every number of a designer camera dict finite and in :data:`CAMERA_RANGES` (one sentence)."""
    for key, (lo, hi) in CAMERA_RANGES.items():
        if key not in d:
            continue
        value = d[key]
        vec = key in ("target_mm", "eye_mm", "up")
        items = value if vec and isinstance(value, (list, tuple)) else [value]
        if vec and (not isinstance(value, (list, tuple)) or len(value) != 3):
            raise GravError(f"camera key {key!r} needs three numbers, got {clip(repr(value), 80)}.")
        for x in items:
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise GravError(
                    f"camera key {key!r} needs {'numbers' if vec else 'a number'}, got {clip(repr(value), 80)}."
                )
            if not math.isfinite(x) or not lo <= x <= hi:
                raise GravError(
                    f"camera key {key!r} must be finite and within {lo:g}..{hi:g}, got {clip(repr(value), 80)}."
                )
    if "up" in d and not any(d["up"]):
        raise GravError("camera key 'up' must not be the zero vector.")
    return d


def parse_view(view) -> str | dict | Camera:
    """A view name, a camera dict, a Camera, or a JSON text / file holding a camera dict.

    JSON is read with the user-file rules (:mod:`grav_design.io.userfile`: no NaN/Infinity,
    bounded size and nesting), and every number of a camera dict must be finite and within
    :data:`CAMERA_RANGES`; otherwise a :class:`GravError` sentence.
    """
    if isinstance(view, Camera):
        return view
    if isinstance(view, dict):
        return _check_camera_numbers(view)
    if isinstance(view, str):
        text = view.strip()
        if text.startswith("{"):
            d = parse_json(text, "the camera JSON")
            if not isinstance(d, dict):
                raise GravError('the camera JSON must be an object such as {"azimuth_deg": 30}.')
            return _check_camera_numbers(d)
        if text.lower().endswith(".json"):
            p = Path(text)
            if not p.is_file():
                raise GravError(f"camera file not found: {p}.")
            d = parse_json(read_text(p, "camera file"), str(p))
            if not isinstance(d, dict):
                raise GravError(f'the camera file {p} must hold an object such as {{"azimuth_deg": 30}}.')
            return _check_camera_numbers(d)
        return text
    raise GravError(f"a view must be a name, a camera dict or a Camera, not {type(view).__name__}.")


#: Candidate views of ``view="auto"``: the standard views, then azimuth x elevation steps.
AUTO_VIEWS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0),
    (180.0, 0.0),
    (90.0, 0.0),
    (-90.0, 0.0),
    (0.0, 90.0),
    (45.0, 30.0),
    *((float(az), float(el)) for el in (-30, 30) for az in range(0, 360, 45) if (az, el) != (45, 30)),
    (0.0, -90.0),
)


def _view_camera(az: float, el: float, fit: np.ndarray, size, viewport) -> Camera:
    from dataclasses import replace

    for name, (a, e) in STANDARD_VIEWS.items():
        if abs(a - az) < 1e-9 and abs(e - el) < 1e-9:
            return camera_for_view(name, fit, size, viewport=viewport)
    cam = camera_for_view(
        {"azimuth_deg": az, "elevation_deg": el, "projection": "orthographic"}, fit, size, viewport=viewport
    )
    return replace(cam, name=f"azimuth {az:g}°, elevation {el:g}°")


#: Points drawn per candidate view by ``view="auto"`` (a deterministic sample).
AUTO_SAMPLE = 40_000


def _auto_camera(scene: Scene, size: tuple[int, int], viewport) -> tuple[Camera, dict]:
    """The view that shows the most widgets unhidden and, among those, every free finger's
    points best (sum over fingers of log(1 + unhidden pixels), so that a small finger counts,
    plus the same term for the layers on the object surface: haptic patches, object boundaries).

    Each candidate of :data:`AUTO_VIEWS` is drawn at a quarter of the size (surfaces and a
    sample of :data:`AUTO_SAMPLE` points, no shading work); ties keep the earlier candidate.
    """
    from dataclasses import replace

    w, h = size
    k = 4 if min(w, h) >= 200 else 1
    small = (max(16, w // k), max(16, h // k))
    small_vp = tuple(int(v) // k for v in viewport)
    fit = scene.fit_points()
    n = len(scene.points)
    sample = np.linspace(0, n - 1, AUTO_SAMPLE).astype(np.int64) if n > AUTO_SAMPLE else None
    best: tuple[float, float] | None = None
    best_score: tuple[int, float] | None = None
    scores = []
    for az, el in AUTO_VIEWS:
        cam = _view_camera(az, el, fit, small, small_vp)
        vis = _visibility(scene, cam, radius_px=1.0, sample=sample)
        fingers = vis["finger_pixels"]
        score = (
            sum(vis["widgets"]),
            float(sum(np.log1p(v) for v in fingers.values()) + np.log1p(vis["overlay_pixels"])),
        )
        scores.append({"azimuth_deg": az, "elevation_deg": el, "widgets_visible": score[0], "finger_pixels": fingers})
        if (
            best_score is None
            or score[0] > best_score[0]
            or (score[0] == best_score[0] and score[1] > best_score[1] + 1e-9)
        ):
            best, best_score = (az, el), score
    assert best is not None  # AUTO_VIEWS is not empty and its first candidate is always taken
    cam = _view_camera(best[0], best[1], fit, size, viewport)
    return replace(cam, name=f"auto: {cam.name}"), {"candidates": scores}


def _camera_for_scene(scene: Scene, view, size: tuple[int, int], color_by: str = "cost") -> Camera:
    geo = _geometry_for(scene, color_by, size)
    v = parse_view(view)
    if isinstance(v, str) and v.strip().lower() == "auto":
        return _auto_camera(scene, size, geo["viewport"])[0]
    return camera_for_view(v, scene.fit_points(), size, viewport=geo["viewport"])


def render_camera(
    grav, obj=None, hand=None, layout=None, analysis=None, view="front", size=(1200, 900), color_by: str = "cost"
) -> Camera:
    """The camera :func:`render` uses for these inputs (same arguments).

    Returns
    -------
    Camera
        ``camera.pixels(points)`` gives (row, column) of object-frame points in the PNG.
    """
    scene = build_scene(grav, obj=obj, hand=hand, layout=layout, analysis=analysis)
    return _camera_for_scene(scene, view, parse_size(size), color_by)


def _point_colors(scene: Scene, color_by: str, cost_range_deg) -> tuple[np.ndarray, tuple[float, float]]:
    lo, hi = C.cost_range(scene.cost, *(cost_range_deg or (None, None)))
    if color_by == "finger":
        return C.finger_colors(scene.finger), (lo, hi)
    return C.cost_colors(scene.cost, lo, hi), (lo, hi)


def _overlay(layer) -> bool:
    """A layer lying on the object surface: drawn with a small pull towards the eye."""
    return layer.kind == "patch" or bool(layer.info.get("overlay"))


def _draw_surfaces(canvas, scene: Scene, shaded: bool = True) -> int:
    """Opaque meshes, then the layers on the object surface; returns the overlay pixels drawn.
    ``shaded=False``: flat base colours (depth and coverage are the same; for visibility)."""
    for layer in scene.meshes:
        if layer.alpha >= 1.0 and not _overlay(layer):
            canvas.draw_mesh(
                layer.vertices, layer.faces, np.asarray(layer.color) / 255.0, shaded=shaded, normals=layer.normals
            )
    shown = 0
    for layer in scene.meshes:
        if _overlay(layer):
            shown += canvas.draw_mesh(
                layer.vertices, layer.faces, np.asarray(layer.color) / 255.0, shaded=shaded, depth_bias=-0.0008
            )
    return shown


#: A widget counts as hidden when an opaque surface lies more than this in front of it.
WIDGET_DEPTH_TOLERANCE_M = 0.002


def _widgets_unhidden(canvas, scene: Scene) -> list[bool]:
    """Per widget: its centre is inside the viewport and no opaque surface (hand, object,
    patch, blocker) lies in front of it by more than :data:`WIDGET_DEPTH_TOLERANCE_M`.
    Call after the surfaces and before the points (points never hide a widget: markers are
    drawn over the cloud)."""
    if not scene.widgets:
        return []
    cam = canvas.camera
    pos = np.stack([w.position for w in scene.widgets])
    xy, key, depth = cam.project(pos)
    x0, y0, x1, y1 = canvas._clip
    out = []
    for k in range(len(pos)):
        if not np.all(np.isfinite(xy[k])) or (cam.projection == "perspective" and depth[k] <= 0):
            out.append(False)
            continue
        c, r = int(np.floor(xy[k, 0])), int(np.floor(xy[k, 1]))
        if not (x0 <= c < x1 and y0 <= r < y1):
            out.append(False)
            continue
        near = canvas._biased(np.array([key[k]]), -WIDGET_DEPTH_TOLERANCE_M)[0]
        out.append(bool(near <= canvas.depth[r, c]))
    return out


def _finger_pixels(canvas, scene: Scene, finger: np.ndarray | None = None) -> dict[str, int]:
    """Pixels owned by each finger's points (after :meth:`Canvas.draw_points` drew points
    whose fingers are ``finger``, default the scene's), for the fingers present."""
    finger = scene.finger if finger is None else finger
    own = canvas.owner[canvas.kind.reshape(-1) == 2]
    own = own[own >= 0]
    counts = np.bincount(finger[own], minlength=len(FINGERS)) if len(own) else np.zeros(len(FINGERS), int)
    present = set(int(f) for f in np.unique(scene.finger)) & set(range(len(FINGERS)))
    return {FINGERS[i]: int(counts[i]) for i in sorted(present)}


def _visibility(scene: Scene, cam: Camera, radius_px: float, sample: np.ndarray | None = None) -> dict[str, Any]:
    """Unhidden widgets and per-finger point pixels of a view (points: the ``sample``
    indices, default all), without shading or text."""
    canvas = Canvas(cam, BACKGROUND)
    overlay_px = _draw_surfaces(canvas, scene, shaded=False)  # colours are not looked at
    widgets = _widgets_unhidden(canvas, scene)
    pts = scene.points if sample is None else scene.points[sample]
    fing = scene.finger if sample is None else scene.finger[sample]
    canvas.draw_points(pts, np.zeros((len(pts), 3), np.uint8), radius_px=radius_px)
    return {"widgets": widgets, "finger_pixels": _finger_pixels(canvas, scene, fing), "overlay_pixels": overlay_px}


def _widget_marker_geometry(w, cam: Camera) -> tuple[np.ndarray, np.ndarray, float]:
    """Screen segment (a, b) and radius (pixels) of a widget's marker: a disc of the widget's
    size (at least a readable minimum), a bar along its axis for sliders."""
    ppm = cam.pixels_per_metre
    floor = max(5.0, 0.009 * min(cam.width, cam.height))
    cap = max(floor, 0.05 * min(cam.width, cam.height))
    if w.shape == "bar":
        axis = np.asarray(w.info.get("axis") or np.cross(w.normal, [0.0, 0.0, 1.0]), float)
        if np.linalg.norm(axis) < 1e-9:
            axis = np.cross(w.normal, [1.0, 0.0, 0.0])
        axis = axis / np.linalg.norm(axis)
        half = max(w.radius_m - w.half_width_m, 0.0)
        ends = np.stack([w.position - axis * half, w.position + axis * half])
        xy, _, _ = cam.project(ends)
        return xy[0], xy[1], float(np.clip(w.half_width_m * ppm, floor * 0.8, cap))
    xy, _, _ = cam.project(w.position[None])
    return xy[0], xy[0], float(np.clip(w.radius_m * ppm, floor, cap))


def _draw_scene(
    scene: Scene, cam: Camera, color_by: str, cost_range_deg, point_radius_px
) -> tuple[np.ndarray, tuple[float, float], dict[str, Any]]:
    canvas = Canvas(cam, BACKGROUND)
    _draw_surfaces(canvas, scene)
    canvas.outline_edges()
    unhidden = _widgets_unhidden(canvas, scene)
    colors, rng = _point_colors(scene, color_by, cost_range_deg)
    if point_radius_px is None:
        point_radius_px = _default_radius(cam)
    canvas.draw_points(scene.points, colors, radius_px=point_radius_px, outline=0.15)
    finger_px = _finger_pixels(canvas, scene)
    for layer in scene.meshes:
        if layer.alpha < 1.0 and not layer.info.get("hidden"):
            canvas.draw_translucent(layer.vertices, layer.faces, np.asarray(layer.color) / 255.0, alpha=layer.alpha)
    # widgets last, over everything, with a ring and a halo; a hidden one as a dashed outline
    for w, seen in zip(scene.widgets, unhidden):
        a, b, r = _widget_marker_geometry(w, cam)
        fc = np.asarray(C.FINGER_COLORS.get(w.finger, C.WIDGET_COLOR), float) / 255.0
        fill = np.asarray(C.WIDGET_COLOR) / 255.0 * 0.8 + fc * 0.2
        draw_marker(canvas, a, b, r, fill, ring=fc * 0.55, hollow=not seen)
    info = {
        "widgets_total": len(scene.widgets),
        "widgets_visible": int(sum(unhidden)),
        "widgets_hidden": [w.name for w, s in zip(scene.widgets, unhidden) if not s],
        "finger_pixels": finger_px,
        "point_radius_px": float(point_radius_px),
        "_unhidden": unhidden,
    }
    return canvas.image(), rng, info


def _scaled(cam: Camera, k: int) -> Camera:
    """The same view at ``k`` times the pixel resolution."""
    x0, y0, vw, vh = cam.viewport
    return Camera(
        cam.eye,
        cam.target,
        cam.up,
        cam.width * k,
        cam.height * k,
        (x0 * k, y0 * k, vw * k, vh * k),
        cam.projection,
        cam.fov_deg,
        cam.ortho_height_m,
        cam.name,
    )


def _default_radius(cam: Camera) -> float:
    return max(1.0, 2.0 * min(cam.width / 1200.0, cam.height / 900.0) ** 0.5)


def render_image_info(
    grav,
    obj=None,
    hand=None,
    layout=None,
    analysis=None,
    view="front",
    size=(1200, 900),
    color_by: str = "cost",
    cost_range_deg=None,
    point_radius_px: float | None = None,
    title: str | None = None,
    annotate: bool = True,
    supersample: int = 1,
    scale_note: str | None = None,
) -> tuple[np.ndarray, Camera, dict[str, Any]]:
    """Render to an array and say what the picture shows; see :func:`render` for the parameters.

    Returns
    -------
    image : (height, width, 3) uint8 RGB
    camera : Camera used
    info : dict
        ``widgets_total``, ``widgets_visible`` (widgets no opaque surface hides; every widget
        is drawn on top either way, a hidden one as a dashed outline labelled "hidden"),
        ``widgets_hidden`` (names), ``cost_range_deg`` ([lo, hi] of the colour scale),
        ``finger_pixels`` (pixels each finger's points own in the picture), ``view``.
    """
    if color_by not in COLOR_BY:
        raise GravError(f"unknown colouring {color_by!r}; use 'cost' or 'finger'.")
    if supersample not in (1, 2, 3, 4):
        raise GravError(f"supersample must be 1, 2, 3 or 4, got {supersample!r}.")
    size = parse_size(size)
    scene = build_scene(grav, obj=obj, hand=hand, layout=layout, analysis=analysis)
    cam = _camera_for_scene(scene, view, size, color_by)
    radius = _default_radius(cam) if point_radius_px is None else float(point_radius_px)
    if supersample == 1:
        image, rng, info = _draw_scene(scene, cam, color_by, cost_range_deg, radius)
    else:  # draw k times larger, then average k x k blocks (anti-aliasing)
        k = supersample
        big, rng, info = _draw_scene(scene, _scaled(cam, k), color_by, cost_range_deg, radius * k)
        image = big.reshape(cam.height, k, cam.width, k, 3).astype(np.float32).mean(axis=(1, 3))
        image = np.rint(image).astype(np.uint8)
        info["point_radius_px"] = radius
    if annotate:
        image = _compose(image, scene, cam, color_by, rng, title, info, scale_note)
    info.pop("_unhidden", None)
    info["cost_range_deg"] = [round(float(rng[0]), 3), round(float(rng[1]), 3)]
    info["view"] = cam.name
    return image, cam, info


def render_image(
    grav,
    obj=None,
    hand=None,
    layout=None,
    analysis=None,
    view="front",
    size=(1200, 900),
    color_by: str = "cost",
    cost_range_deg=None,
    point_radius_px: float | None = None,
    title: str | None = None,
    annotate: bool = True,
    supersample: int = 1,
) -> tuple[np.ndarray, Camera]:
    """Render to an array; see :func:`render` for the parameters.

    Returns
    -------
    image : (height, width, 3) uint8 RGB
    camera : Camera used
    """
    image, cam, _ = render_image_info(
        grav,
        obj,
        hand,
        layout,
        analysis,
        view,
        size,
        color_by,
        cost_range_deg,
        point_radius_px,
        title,
        annotate,
        supersample,
    )
    return image, cam


def render(
    grav,
    obj=None,
    hand=None,
    layout=None,
    analysis=None,
    view="front",
    size=(1200, 900),
    color_by: str = "cost",
    out: str | os.PathLike = "render.png",
    cost_range_deg=None,
    point_radius_px: float | None = None,
    title: str | None = None,
    supersample: int = 1,
    scale_note: str | None = None,
) -> Path:
    """Render a GraV to a PNG, headless.

    Parameters
    ----------
    grav : GraV or path to a ``.grav.npz``
    obj : None (the GraV's object, from its metadata), False (none), name, mesh path, GraspObject or trimesh
    hand : None (the GraV's hand in its grasp pose), False (none), Hand, Grasp or hand-spec dict
    layout : None, Layout, layout dict (``{"widgets": [...]}``), widget list, or layout JSON path
    analysis : None, analysis folder or dict (motion boundaries drawn translucent, haptic patches on the object)
    view : "front" | "back" | "side" | "left" | "top" | "iso" | "auto", a camera dict (``azimuth_deg``,
        ``elevation_deg``, ``distance_mm``, ``target_mm``, ``eye_mm``, ``up``, ``fov_deg``,
        ``projection``), a JSON text/file of one, or a Camera. ``auto`` tries
        :data:`AUTO_VIEWS` and keeps the one where surfaces hide the fewest widgets and every
        free finger's points show best.
    size : (width, height) pixels, or "1200x900"
    color_by : "cost" (green low -> red high, colour bar in degrees) or "finger"
    out : path of the PNG (written atomically)
    cost_range_deg : (lo, hi), optional; default 0 .. max cost. Pictures that are compared
        must share one range (:func:`grav_design.viz.colors.shared_cost_range`).
    point_radius_px : float, optional; splat radius (default 2 px at 1200x900)
    title : str, optional; replaces the automatic title
    supersample : 1..4
        Draw the scene k times larger and average k x k pixel blocks: smooth edges, k^2 times
        the work. With 1 (the default) every point pixel has exactly its cost colour.
    scale_note : str, optional
        Text under the colour bar saying where its range comes from (default: "0 to this
        GraV's highest cost", or "set to lo–hi°" when ``cost_range_deg`` is given).

    Returns
    -------
    Path of the PNG. Its text chunks: ``grav_design.camera`` (the camera as JSON) and
    ``grav_design.render`` (the ``info`` of :func:`render_image_info` as JSON).

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from PIL import Image
    >>> import grav_design as gd
    >>> grasp = gd.grasp_from_template("adult-male-50", "knife", "medium_wrap")
    >>> grav = gd.simulate(grasp, fingers="thumb", step_deg=15)
    >>> png = gd.render(grav, view="front", size=(400, 300), out=Path(tempfile.mkdtemp()) / "thumb.png")
    >>> png.name
    'thumb.png'
    >>> with Image.open(png) as im:
    ...     size, camera, info = im.size, json.loads(im.text["grav_design.camera"]), json.loads(im.text["grav_design.render"])
    >>> size, camera["name"], camera["projection"]
    ((400, 300), 'front', 'orthographic')
    >>> info["finger_pixels"]["thumb"] > 0  # the thumb's points are drawn
    True
    """
    from PIL import Image
    from PIL.PngImagePlugin import PngInfo

    out = Path(out)
    if out.suffix.lower() != ".png":
        raise GravError(f"render writes PNG files; give an output name ending in .png, not {out.name!r}.")
    if scale_note is None and cost_range_deg is not None:
        scale_note = f"scale set to {float(cost_range_deg[0]):g}–{float(cost_range_deg[1]):g}°"
    image, cam, meta = render_image_info(
        grav,
        obj,
        hand,
        layout,
        analysis,
        view,
        size,
        color_by,
        cost_range_deg,
        point_radius_px,
        title,
        supersample=supersample,
        scale_note=scale_note,
    )
    info = PngInfo()
    info.add_text("Software", "grav_design")
    info.add_text("grav_design.camera", json.dumps(cam.to_dict()))
    info.add_text("grav_design.render", json.dumps(meta))
    with atomic_path(out, suffix=".png") as tmp:
        Image.fromarray(image, "RGB").save(tmp, format="PNG", pnginfo=info, optimize=False)
        public_mode(tmp)
    return out


def render_info(path: str | os.PathLike) -> dict[str, Any]:
    """The ``grav_design.render`` record of a PNG :func:`render` wrote (``{}`` if absent)."""
    return png_json(path, "grav_design.render")


def png_json(path: str | os.PathLike, key: str) -> dict[str, Any]:
    """The JSON object in the PNG text chunk ``key`` (``{}`` if absent).

    The chunks are the metadata :func:`render` writes, but the PNG may be any file a user
    gives, so the text is read as user input: NaN/Infinity and oversized or deeply nested
    values are refused with one sentence (:func:`grav_design.io.userfile.parse_json`), and so
    is a chunk that holds no JSON object.
    """
    source = f"the {key} text of the PNG {clip(Path(path).name)}"
    data = parse_json(png_text(path).get(key, "{}"), source)
    if not isinstance(data, dict):
        raise GravError(f"{source} must hold a JSON object, got {type(data).__name__}.")
    return data


def png_text(path: str | os.PathLike) -> dict[str, str]:
    """The text chunks of a PNG file (``{}`` for an image without any)."""
    from PIL import Image, PngImagePlugin

    with Image.open(path) as im:
        return dict(im.text) if isinstance(im, PngImagePlugin.PngImageFile) else {}
