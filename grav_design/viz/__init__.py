"""Pictures of GraVs: headless PNG renders, a self-contained HTML report, an open3d viewer.

    render(grav, obj=None, hand=None, layout=None, analysis=None, view="front",
           size=(1200, 900), color_by="cost", out="render.png") -> Path
    render_camera(...) -> Camera        (where points land in that PNG: camera.pixels(points))
    report(grav, obj=None, hand=None, layout=None, analysis=None, out="report.html") -> Path
    view(grav, ...)                     (needs a display; otherwise a GravError sentence)
    cost_colors(cost, vmin=None, vmax=None) -> (n, 3) uint8   (green low -> red high)

The package import is light: matplotlib, plotly and open3d are imported inside the functions.
"""

from __future__ import annotations

from grav_design.viz.camera import Camera, camera_for_view
from grav_design.viz.colors import FINGER_COLORS, cost_colors, finger_colors
from grav_design.viz.htmlreport import report
from grav_design.viz.png import render, render_camera, render_image
from grav_design.viz.scene import build_scene
from grav_design.viz.viewer import view  # open3d is imported inside view(), not here

__all__ = [
    "FINGER_COLORS",
    "cost_colors",
    "finger_colors",
    "render",
    "render_image",
    "render_camera",
    "report",
    "view",
    "Camera",
    "camera_for_view",
    "build_scene",
]
