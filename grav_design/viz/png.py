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
from grav_design.viz.camera import STANDARD_VIEWS, Camera, camera_for_view
from grav_design.viz.raster import Canvas, draw_marker
from grav_design.viz.scene import Scene, build_scene, layer_label, public_mode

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


def _frame_geometry(size: tuple[int, int]) -> dict[str, Any]:
    """Pixel layout of the image: scene viewport, key strip (colour bar, per-finger cost
    histograms), key band at the bottom (what each layer is), title band, font size."""
    w, h = size
    strip = int(min(max(0.22 * w, 90), 320)) if w >= 240 else 0
    title = int(max(0.055 * h, 14)) if h >= 120 else 0
    font_px = max(8.0, 15.0 * min(w / 1200.0, h / 900.0) ** 0.7)
    key = int(max(2.4 * font_px, 0.07 * h)) if h >= 200 else 0
    return {
        "viewport": (0, title, w - strip, h - title - key),
        "strip": strip,
        "title": title,
        "key": key,
        "font_px": font_px,
    }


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


def _key_entries(scene: Scene, color_by: str, hidden_widgets: bool) -> list[tuple[str, dict]]:
    """(label, style) of every layer the picture shows, for the key band."""
    entries: list[tuple[str, dict]] = []
    if len(scene.points):
        label = "GraV points: reachable fingertip positions (colour: " + (
            "cost, see the bar)" if color_by == "cost" else "finger)"
        )
        entries.append((label, {"kind": "points"}))
    seen = set()
    for layer in scene.meshes:
        if layer.info.get("hidden"):
            continue
        label = layer_label(layer)
        if label in seen:
            continue
        seen.add(label)
        entries.append((label, {"kind": "mesh", "color": layer.color, "alpha": layer.alpha}))
    if scene.widgets:
        entries.append(("widget (label: name, cost)", {"kind": "widget"}))
        if hidden_widgets:
            entries.append(("widget hidden behind a surface", {"kind": "widget-hidden"}))
    return entries


def _entry_width_px(label: str, font_px: float) -> float:
    return (0.56 * len(label) + 3.2) * font_px


def _key_rows(entries, width: int, font_px: float) -> int:
    rows, used = 1, 0.0
    for label, _ in entries:
        wpx = _entry_width_px(label, font_px)
        if used and used + wpx > width - 20:
            rows, used = rows + 1, 0.0
        used += wpx
    return rows


def _geometry_for(scene: Scene, color_by: str, size: tuple[int, int]) -> dict[str, Any]:
    """:func:`_frame_geometry` with a key band tall enough for this scene's key."""
    geo = _frame_geometry(size)
    if geo["key"]:
        w, h = size
        rows = _key_rows(_key_entries(scene, color_by, bool(scene.widgets)), w, geo["font_px"] * 0.85)
        key = int(max((1.0 + 1.45 * rows) * geo["font_px"] * 0.85 + 6, geo["key"]))
        key = min(key, h // 4)
        x, y, vw, vh = geo["viewport"]
        geo["viewport"] = (x, y, vw, h - geo["title"] - key)
        geo["key"] = key
        geo["key_rows"] = rows
    return geo


def _nice_length_mm(target_mm: float) -> float:
    if target_mm <= 0:
        return 10.0
    exp = 10 ** math.floor(math.log10(target_mm))
    for m in (5, 2, 1):
        if m * exp <= target_mm:
            return float(m * exp)
    return float(exp)


def _label_box(px: float, py: float, text: str, font_px: float, placed: list, viewport) -> tuple:
    """A label rectangle (x0, y0, x1, y1), pixels, near ``(px, py)`` that overlaps no ``placed`` one.

    Tries offsets around the anchor, nearest first; falls back to the first one.
    """
    w = 0.62 * font_px * len(text) + 10.0
    h = 1.7 * font_px + 4.0
    vx, vy, vw, vh = viewport
    cands = []
    for d in (24.0, 48.0, 80.0):
        for sx, sy in ((1, -1), (1, 1), (-1, -1), (-1, 1), (1, 0), (-1, 0)):
            x0 = px + sx * d if sx > 0 else px + sx * d - w
            y0 = py + sy * d - h / 2.0
            cands.append((x0, y0, x0 + w, y0 + h))

    def free(b) -> bool:
        inside = b[0] >= vx and b[2] <= vx + vw and b[1] >= vy and b[3] <= vy + vh
        return inside and all(b[2] < q[0] or b[0] > q[2] or b[3] < q[1] or b[1] > q[3] for q in placed)

    for b in cands:
        if free(b):
            return b
    return cands[0]


def _compose(
    image: np.ndarray,
    scene: Scene,
    cam: Camera,
    color_by: str,
    rng: tuple[float, float],
    title: str | None,
    info: dict[str, Any] | None = None,
    scale_note: str | None = None,
) -> np.ndarray:
    """Add text, colour bar with per-finger cost histograms, key, scale bar, triad and widget
    labels; returns (h, w, 3) uint8."""
    from matplotlib import patheffects
    from matplotlib.artist import Artist
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colorbar import ColorbarBase
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    info = info or {}
    w, h = cam.width, cam.height
    geo = _geometry_for(scene, color_by, (w, h))
    dpi = 100.0
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)  # also fig.canvas
    fig.figimage(image, xo=0, yo=0, origin="upper", resize=False, zorder=-10)
    fpx = geo["font_px"]
    fs = fpx * 72.0 / dpi  # points
    halo = [patheffects.withStroke(linewidth=max(2.0, fs / 4), foreground="white")]

    def fx(x: float) -> float:
        return x / w

    def fy(y: float) -> float:  # image y (down) -> figure fraction (up)
        return 1.0 - y / h

    if geo["title"]:
        text = title or (f"{scene.object_name} · {scene.hand_name} · {len(scene.points):,} points · {cam.name} view")
        fig.text(fx(10), fy(geo["title"] / 2), text, fontsize=fs * 1.1, va="center", ha="left", color="#222222")
    # right strip: the cost colour bar with one cost histogram per finger beside it, or the finger legend
    if geo["strip"]:
        x0 = w - geo["strip"]
        top = geo["title"] + 2.2 * fpx
        bar_h = 0.62 * geo["viewport"][3]
        if color_by == "cost":
            bar_x = x0 + 1.9 * fpx
            bar_w = max(10.0, 0.9 * fpx)
            cax = fig.add_axes((fx(bar_x), fy(top + bar_h), bar_w / w, bar_h / h))
            cb = ColorbarBase(cax, cmap=C.cost_colormap(), norm=Normalize(rng[0], rng[1]), orientation="vertical")
            cb.set_label(C.COST_LABEL, fontsize=fs * 0.9)
            cb.ax.yaxis.set_label_position("left")
            cb.ax.tick_params(labelsize=fs * 0.8)
            # cost distribution per finger, on the bar's scale (share of that finger's points per bin)
            present = sorted(set(int(f) for f in np.unique(scene.finger)) & set(range(len(FINGERS))))
            hx0 = bar_x + bar_w + 3.3 * fpx
            hx1 = w - 6
            if present and hx1 - hx0 > 12 * len(present):
                gap = 4.0
                cw = (hx1 - hx0 - gap * (len(present) - 1)) / len(present)
                edges = np.linspace(rng[0], rng[1], 25)
                mids = 0.5 * (edges[:-1] + edges[1:])
                bin_cols = C.cost_colors(mids, rng[0], rng[1]) / 255.0
                for j, fi in enumerate(present):
                    c = scene.cost[(scene.finger == fi) & np.isfinite(scene.cost)]
                    ax = fig.add_axes((fx(hx0 + j * (cw + gap)), fy(top + bar_h), cw / w, bar_h / h))
                    counts, _ = np.histogram(np.clip(c, rng[0], rng[1]), bins=edges)
                    share = counts / max(len(c), 1)
                    ax.barh(mids, share, height=edges[1] - edges[0], color=bin_cols, edgecolor="none")
                    if len(c):
                        ax.axhline(float(np.median(c)), color=C.hex_color(C.FINGER_COLORS[FINGERS[fi]]), linewidth=1.6)
                    ax.set_ylim(rng[0], rng[1])
                    ax.set_xlim(0, max(float(share.max()), 1e-9) * 1.05)
                    ax.set_xticks([])
                    ax.set_yticks([])
                    for side in ("top", "right", "left", "bottom"):
                        ax.spines[side].set_color("#bbbbbb")
                    ax.set_title(
                        FINGERS[fi], fontsize=fs * 0.78, color=C.hex_color(C.FINGER_COLORS[FINGERS[fi]]), pad=2
                    )
                note_hist = "beside it: each finger's cost distribution (share of its points; line = median)"
            else:
                note_hist = None
            lines = [scale_note or f"scale {rng[0]:g}–{rng[1]:.0f}°: 0 to this GraV's highest cost"]
            if note_hist:
                lines.append(note_hist)
            import textwrap

            chars = max(10, int((geo["strip"] - 12) / (0.55 * fpx * 0.8)))
            text = "\n".join(textwrap.fill(t, chars) for t in lines)
            fig.text(
                fx(x0 + 6),
                fy(top + bar_h + 0.8 * fpx),
                text,
                fontsize=fs * 0.72,
                ha="left",
                va="top",
                color="#333333",
                linespacing=1.15,
            )
        else:
            present = sorted(set(int(f) for f in np.unique(scene.finger)) & set(range(len(FINGERS))))
            handles = [Patch(color=C.hex_color(C.FINGER_COLORS[FINGERS[i]]), label=FINGERS[i]) for i in present]
            if handles:
                fig.legend(
                    handles=handles,
                    loc="upper right",
                    bbox_to_anchor=(1.0, fy(geo["title"] + 10)),
                    fontsize=fs * 0.9,
                    frameon=False,
                    title="finger",
                    title_fontsize=fs,
                )
    # key band: what each layer is
    if geo.get("key"):
        hidden_any = bool(info.get("widgets_hidden"))
        key_handles: list[Artist] = []
        for label, style in _key_entries(scene, color_by, hidden_any):
            kind = style["kind"]
            if kind == "points":
                col = C.hex_color(C.cost_colors(np.array([0.25]), 0, 1)[0]) if color_by == "cost" else "#888888"
                key_handles.append(
                    Line2D(
                        [],
                        [],
                        linestyle="none",
                        marker="o",
                        markersize=fs * 0.7,
                        color=col,
                        markeredgecolor="#555555",
                        label=label,
                    )
                )
            elif kind == "mesh":
                a = style["alpha"]
                key_handles.append(
                    Patch(
                        facecolor=C.hex_color(style["color"]),
                        alpha=max(a, 0.35) if a < 1 else 1.0,
                        edgecolor=C.hex_color(_darker(style["color"])),
                        label=label,
                    )
                )
            elif kind == "widget":
                key_handles.append(
                    Line2D(
                        [],
                        [],
                        linestyle="none",
                        marker="o",
                        markersize=fs * 1.0,
                        markerfacecolor="#2a2a33",
                        markeredgecolor="#111111",
                        markeredgewidth=1.5,
                        label=label,
                    )
                )
            else:
                key_handles.append(
                    Line2D(
                        [],
                        [],
                        linestyle="none",
                        marker="o",
                        markersize=fs * 1.0,
                        markerfacecolor="#dddddd",
                        markeredgecolor="#111111",
                        markeredgewidth=1.2,
                        label=label,
                    )
                )
        if key_handles:
            kfs = fs * 0.85
            rows = _key_rows([(hd.get_label(), None) for hd in key_handles], w, fpx * 0.85)
            ncol = int(np.ceil(len(key_handles) / rows))
            fig.legend(
                handles=key_handles,
                loc="center left",
                bbox_to_anchor=(fx(6), fy(h - geo["key"] / 2)),
                ncol=ncol,
                fontsize=kfs,
                frameon=False,
                handlelength=1.3,
                columnspacing=1.2,
                handletextpad=0.5,
                borderaxespad=0.2,
                title=None,
            )
            fig.add_artist(
                Line2D([fx(0), fx(w)], [fy(h - geo["key"]), fy(h - geo["key"])], color="#dddddd", linewidth=1)
            )
    # scale bar (bottom left of the viewport)
    vx, vy, vw, vh = cam.viewport
    ppm = cam.pixels_per_metre
    length_mm = _nice_length_mm(0.15 * vw / ppm * 1000.0)
    length_px = length_mm / 1000.0 * ppm
    if 10 < length_px < vw * 0.6:
        y = vy + vh - max(14, 0.035 * h)
        x = vx + 16
        fig.add_artist(Line2D([fx(x), fx(x + length_px)], [fy(y), fy(y)], color="#222222", linewidth=2.5))
        label = f"{length_mm:g} mm" + ("" if cam.projection == "orthographic" else " at target")
        fig.text(
            fx(x + length_px / 2),
            fy(y - 4),
            label,
            fontsize=fs * 0.85,
            ha="center",
            va="bottom",
            color="#222222",
            path_effects=halo,
        )
    # axis triad (bottom right of the viewport)
    origin = np.array([vx + vw - max(40, 0.06 * w), vy + vh - max(40, 0.06 * h)])
    arm = max(18.0, 0.035 * min(w, h))
    for vec, name, col in (
        (np.eye(3)[0], "x", "#c0392b"),
        (np.eye(3)[1], "y", "#27ae60"),
        (np.eye(3)[2], "z", "#2c6fbb"),
    ):
        d = np.array([vec @ cam.right, -(vec @ cam.image_up)])
        end = origin + arm * d
        fig.add_artist(Line2D([fx(origin[0]), fx(end[0])], [fy(origin[1]), fy(end[1])], color=col, linewidth=2))
        if np.linalg.norm(d) > 0.2:
            fig.text(
                fx(end[0] + 4 * d[0]),
                fy(end[1] + 4 * d[1]),
                name,
                fontsize=fs * 0.8,
                color=col,
                ha="center",
                va="center",
                path_effects=halo,
            )
    # widget labels, placed greedily so that they do not overlap each other
    if scene.widgets:
        unhidden = info.get("_unhidden") or [True] * len(scene.widgets)
        pos = np.stack([wm.position for wm in scene.widgets])
        xy, _, depth = cam.project(pos)
        placed: list[tuple[float, float, float, float]] = []
        font_px = geo["font_px"] * 0.9
        for k, wm in enumerate(scene.widgets):
            if not np.all(np.isfinite(xy[k])):
                continue
            text = wm.name if wm.cost_deg is None else f"{wm.name} ({wm.cost_deg:.0f}°)"
            if not unhidden[k]:
                text += ", hidden"
            px, py = xy[k]
            box = _label_box(px, py, text, font_px, placed, cam.viewport)
            placed.append(box)
            bx0, by0, bx1, by1 = box
            ax = bx0 if bx0 >= px else bx1  # leader line ends at the near side of the box
            ay = 0.5 * (by0 + by1)
            col = C.hex_color(C.FINGER_COLORS.get(wm.finger, C.WIDGET_COLOR))
            fig.add_artist(
                Line2D(
                    [fx(px), fx(ax)],
                    [fy(py), fy(ay)],
                    color="#333333",
                    linewidth=1,
                    linestyle="-" if unhidden[k] else "--",
                )
            )
            fig.text(
                fx(bx0 + 3),
                fy(ay),
                text,
                fontsize=fs * 0.9,
                ha="left",
                va="center",
                color="#111111",
                bbox={
                    "boxstyle": "round,pad=0.25",
                    "facecolor": "white",
                    "edgecolor": col,
                    "linewidth": 1.5,
                    "alpha": 0.9,
                    "linestyle": "-" if unhidden[k] else "--",
                },
            )
    if scene.notes:
        fig.text(
            fx(10),
            fy(geo["title"] + 4),
            "; ".join(scene.notes),
            fontsize=fs * 0.75,
            ha="left",
            va="top",
            color="#7a4a00",
            path_effects=halo,
        )
    canvas.draw()
    buf = np.asarray(canvas.buffer_rgba())[..., :3]
    out = np.empty((h, w, 3), dtype=np.uint8)
    out[:] = image
    hh, ww = min(h, buf.shape[0]), min(w, buf.shape[1])
    out[:hh, :ww] = buf[:hh, :ww]
    return out


def _darker(rgb: tuple[int, int, int], factor: float = 0.6) -> tuple[int, int, int]:
    r, g, b = (int(v * factor) for v in rgb)
    return r, g, b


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
