"""The text of a PNG render, drawn with matplotlib (Agg) over the rasterised scene.

:func:`_geometry_for` lays the image out (scene viewport, right strip, title and key bands,
font size); :func:`_compose` adds the title, the cost colour bar with each finger's cost
histogram (or the finger legend), the key band, the scale bar, the axis triad, the widget
labels and the scene's notes. :mod:`grav_design.viz.png` renders the scene and calls these.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from grav_design.hand.names import FINGERS
from grav_design.viz import colors as C
from grav_design.viz.camera import Camera
from grav_design.viz.scene import Scene, layer_label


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


def _darker(rgb: tuple[int, int, int], factor: float = 0.6) -> tuple[int, int, int]:
    r, g, b = (int(v * factor) for v in rgb)
    return r, g, b


class _Figure:
    """A matplotlib figure over the raster image: pixel -> figure-fraction helpers and the font."""

    def __init__(self, image: np.ndarray, cam: Camera, geo: dict[str, Any]):
        from matplotlib import patheffects  # lazy: matplotlib is heavy (the package import stays light)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.w, self.h = cam.width, cam.height
        self.geo = geo
        dpi = 100.0
        self.fig = Figure(figsize=(self.w / dpi, self.h / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)  # also fig.canvas
        self.fig.figimage(image, xo=0, yo=0, origin="upper", resize=False, zorder=-10)
        self.fpx = geo["font_px"]
        self.fs = self.fpx * 72.0 / dpi  # points
        self.halo = [patheffects.withStroke(linewidth=max(2.0, self.fs / 4), foreground="white")]

    def fx(self, x: float) -> float:
        return x / self.w

    def fy(self, y: float) -> float:  # image y (down) -> figure fraction (up)
        return 1.0 - y / self.h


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
    info = info or {}
    F = _Figure(image, cam, _geometry_for(scene, color_by, (cam.width, cam.height)))
    geo, w, h = F.geo, F.w, F.h
    if geo["title"]:
        text = title or (f"{scene.object_name} · {scene.hand_name} · {len(scene.points):,} points · {cam.name} view")
        F.fig.text(F.fx(10), F.fy(geo["title"] / 2), text, fontsize=F.fs * 1.1, va="center", ha="left", color="#222222")
    # right strip: the cost colour bar with one cost histogram per finger beside it, or the finger legend
    if geo["strip"]:
        if color_by == "cost":
            _cost_strip(F, scene, rng, scale_note)
        else:
            _finger_legend(F, scene)
    if geo.get("key"):
        _key_band(F, scene, color_by, bool(info.get("widgets_hidden")))
    _scale_bar(F, cam)
    _axis_triad(F, cam)
    if scene.widgets:
        _widget_labels(F, scene, cam, info.get("_unhidden") or [True] * len(scene.widgets))
    if scene.notes:
        F.fig.text(
            F.fx(10),
            F.fy(geo["title"] + 4),
            "; ".join(scene.notes),
            fontsize=F.fs * 0.75,
            ha="left",
            va="top",
            color="#7a4a00",
            path_effects=F.halo,
        )
    F.canvas.draw()
    buf = np.asarray(F.canvas.buffer_rgba())[..., :3]
    out = np.empty((h, w, 3), dtype=np.uint8)
    out[:] = image
    hh, ww = min(h, buf.shape[0]), min(w, buf.shape[1])
    out[:hh, :ww] = buf[:hh, :ww]
    return out


def _present_fingers(scene: Scene) -> list[int]:
    return sorted(set(int(f) for f in np.unique(scene.finger)) & set(range(len(FINGERS))))


def _cost_strip(F: _Figure, scene: Scene, rng: tuple[float, float], scale_note: str | None) -> None:
    """The cost colour bar, each finger's cost histogram beside it, and the note under them."""
    import textwrap

    from matplotlib.colorbar import ColorbarBase  # lazy: matplotlib is heavy
    from matplotlib.colors import Normalize

    fig, fx, fy, fs, fpx, geo, w, h = F.fig, F.fx, F.fy, F.fs, F.fpx, F.geo, F.w, F.h
    x0 = w - geo["strip"]
    top = geo["title"] + 2.2 * fpx
    bar_h = 0.62 * geo["viewport"][3]
    bar_x = x0 + 1.9 * fpx
    bar_w = max(10.0, 0.9 * fpx)
    cax = fig.add_axes((fx(bar_x), fy(top + bar_h), bar_w / w, bar_h / h))
    cb = ColorbarBase(cax, cmap=C.cost_colormap(), norm=Normalize(rng[0], rng[1]), orientation="vertical")
    cb.set_label(C.COST_LABEL, fontsize=fs * 0.9)
    cb.ax.yaxis.set_label_position("left")
    cb.ax.tick_params(labelsize=fs * 0.8)
    # cost distribution per finger, on the bar's scale (share of that finger's points per bin)
    present = _present_fingers(scene)
    hx0 = bar_x + bar_w + 3.3 * fpx
    hx1 = w - 6
    note_hist = None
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
            ax.set_title(FINGERS[fi], fontsize=fs * 0.78, color=C.hex_color(C.FINGER_COLORS[FINGERS[fi]]), pad=2)
        note_hist = "beside it: each finger's cost distribution (share of its points; line = median)"
    lines = [scale_note or f"scale {rng[0]:g}–{rng[1]:.0f}°: 0 to this GraV's highest cost"]
    if note_hist:
        lines.append(note_hist)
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


def _finger_legend(F: _Figure, scene: Scene) -> None:
    """Colour by finger: the finger legend in the right strip."""
    from matplotlib.patches import Patch  # lazy: matplotlib is heavy

    handles = [Patch(color=C.hex_color(C.FINGER_COLORS[FINGERS[i]]), label=FINGERS[i]) for i in _present_fingers(scene)]
    if handles:
        F.fig.legend(
            handles=handles,
            loc="upper right",
            bbox_to_anchor=(1.0, F.fy(F.geo["title"] + 10)),
            fontsize=F.fs * 0.9,
            frameon=False,
            title="finger",
            title_fontsize=F.fs,
        )


def _key_handle(label: str, style: dict, color_by: str, fs: float):
    """The legend handle of one key entry (points, mesh, widget, hidden widget)."""
    from matplotlib.lines import Line2D  # lazy: matplotlib is heavy
    from matplotlib.patches import Patch

    kind = style["kind"]
    if kind == "points":
        col = C.hex_color(C.cost_colors(np.array([0.25]), 0, 1)[0]) if color_by == "cost" else "#888888"
        return Line2D(
            [], [], linestyle="none", marker="o", markersize=fs * 0.7, color=col, markeredgecolor="#555555", label=label
        )
    if kind == "mesh":
        a = style["alpha"]
        return Patch(
            facecolor=C.hex_color(style["color"]),
            alpha=max(a, 0.35) if a < 1 else 1.0,
            edgecolor=C.hex_color(_darker(style["color"])),
            label=label,
        )
    face, edge_w = ("#2a2a33", 1.5) if kind == "widget" else ("#dddddd", 1.2)
    return Line2D(
        [],
        [],
        linestyle="none",
        marker="o",
        markersize=fs * 1.0,
        markerfacecolor=face,
        markeredgecolor="#111111",
        markeredgewidth=edge_w,
        label=label,
    )


def _key_band(F: _Figure, scene: Scene, color_by: str, hidden_any: bool) -> None:
    """The key band at the bottom: what each layer is."""
    from matplotlib.artist import Artist  # lazy: matplotlib is heavy
    from matplotlib.lines import Line2D

    fx, fy, w, h, fs, fpx, geo = F.fx, F.fy, F.w, F.h, F.fs, F.fpx, F.geo
    key_handles: list[Artist] = [
        _key_handle(label, style, color_by, fs) for label, style in _key_entries(scene, color_by, hidden_any)
    ]
    if not key_handles:
        return
    rows = _key_rows([(hd.get_label(), None) for hd in key_handles], w, fpx * 0.85)
    ncol = int(np.ceil(len(key_handles) / rows))
    F.fig.legend(
        handles=key_handles,
        loc="center left",
        bbox_to_anchor=(fx(6), fy(h - geo["key"] / 2)),
        ncol=ncol,
        fontsize=fs * 0.85,
        frameon=False,
        handlelength=1.3,
        columnspacing=1.2,
        handletextpad=0.5,
        borderaxespad=0.2,
        title=None,
    )
    F.fig.add_artist(Line2D([fx(0), fx(w)], [fy(h - geo["key"]), fy(h - geo["key"])], color="#dddddd", linewidth=1))


def _scale_bar(F: _Figure, cam: Camera) -> None:
    """A scale bar of a round length, bottom left of the viewport."""
    from matplotlib.lines import Line2D  # lazy: matplotlib is heavy

    fx, fy, h = F.fx, F.fy, F.h
    vx, vy, vw, vh = cam.viewport
    ppm = cam.pixels_per_metre
    length_mm = _nice_length_mm(0.15 * vw / ppm * 1000.0)
    length_px = length_mm / 1000.0 * ppm
    if 10 < length_px < vw * 0.6:
        y = vy + vh - max(14, 0.035 * h)
        x = vx + 16
        F.fig.add_artist(Line2D([fx(x), fx(x + length_px)], [fy(y), fy(y)], color="#222222", linewidth=2.5))
        label = f"{length_mm:g} mm" + ("" if cam.projection == "orthographic" else " at target")
        F.fig.text(
            fx(x + length_px / 2),
            fy(y - 4),
            label,
            fontsize=F.fs * 0.85,
            ha="center",
            va="bottom",
            color="#222222",
            path_effects=F.halo,
        )


def _axis_triad(F: _Figure, cam: Camera) -> None:
    """The object frame's x, y, z axes as seen by the camera, bottom right of the viewport."""
    from matplotlib.lines import Line2D  # lazy: matplotlib is heavy

    fx, fy, w, h = F.fx, F.fy, F.w, F.h
    vx, vy, vw, vh = cam.viewport
    origin = np.array([vx + vw - max(40, 0.06 * w), vy + vh - max(40, 0.06 * h)])
    arm = max(18.0, 0.035 * min(w, h))
    for vec, name, col in (
        (np.eye(3)[0], "x", "#c0392b"),
        (np.eye(3)[1], "y", "#27ae60"),
        (np.eye(3)[2], "z", "#2c6fbb"),
    ):
        d = np.array([vec @ cam.right, -(vec @ cam.image_up)])
        end = origin + arm * d
        F.fig.add_artist(Line2D([fx(origin[0]), fx(end[0])], [fy(origin[1]), fy(end[1])], color=col, linewidth=2))
        if np.linalg.norm(d) > 0.2:
            F.fig.text(
                fx(end[0] + 4 * d[0]),
                fy(end[1] + 4 * d[1]),
                name,
                fontsize=F.fs * 0.8,
                color=col,
                ha="center",
                va="center",
                path_effects=F.halo,
            )


def _widget_labels(F: _Figure, scene: Scene, cam: Camera, unhidden) -> None:
    """Widget labels (name, cost), placed greedily so that they do not overlap each other."""
    from matplotlib.lines import Line2D  # lazy: matplotlib is heavy

    fx, fy, fs = F.fx, F.fy, F.fs
    pos = np.stack([wm.position for wm in scene.widgets])
    xy, _, depth = cam.project(pos)
    placed: list[tuple[float, float, float, float]] = []
    font_px = F.geo["font_px"] * 0.9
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
        F.fig.add_artist(
            Line2D(
                [fx(px), fx(ax)],
                [fy(py), fy(ay)],
                color="#333333",
                linewidth=1,
                linestyle="-" if unhidden[k] else "--",
            )
        )
        F.fig.text(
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
