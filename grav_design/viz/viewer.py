"""An interactive open3d window (needs a display; open3d is imported only here)."""

from __future__ import annotations

import os

import numpy as np

from grav_design.errors import GravError
from grav_design.viz import colors as C
from grav_design.viz.scene import build_scene

NO_DISPLAY_MESSAGE = (
    "no display is available (DISPLAY and WAYLAND_DISPLAY are unset), so the 3-D viewer cannot open a window; "
    "use 'grav-design render FILE --out fig.png' for a picture or 'grav-design report FILE --out report.html' "
    "for an interactive page in the browser."
)


def has_display() -> bool:
    """True when an X11 or Wayland display is set in the environment."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view(
    grav,
    obj=None,
    hand=None,
    layout=None,
    analysis=None,
    color_by: str = "cost",
    point_size: float = 3.0,
    window_size=(1280, 900),
) -> None:
    """Open an open3d window with the GraV, object, hand, analysis layers and widgets.

    Parameters
    ----------
    grav, obj, hand, layout, analysis : see :func:`grav_design.viz.render`
    color_by : "cost" | "finger"
    point_size : float, pixels
    window_size : (width, height) pixels

    Raises
    ------
    GravError
        Without a display (one sentence pointing to ``render`` / ``report``), or when open3d
        is not installed.
    """
    if not has_display():
        raise GravError(NO_DISPLAY_MESSAGE)
    if color_by not in ("cost", "finger"):
        raise GravError(f"unknown colouring {color_by!r}; use 'cost' or 'finger'.")
    scene = build_scene(grav, obj=obj, hand=hand, layout=layout, analysis=analysis)
    try:
        import open3d as o3d
    except ImportError:
        raise GravError(
            "the viewer needs open3d (pip install 'grav-design[viewer]'); "
            "'grav-design render' and 'grav-design report' work without it."
        ) from None
    geoms: list[o3d.geometry.Geometry3D] = []
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(scene.points))
    cols = C.finger_colors(scene.finger) if color_by == "finger" else C.cost_colors(scene.cost)
    pc.colors = o3d.utility.Vector3dVector(cols.astype(float) / 255.0)
    geoms.append(pc)
    for layer in scene.meshes:
        if layer.alpha < 1.0:  # translucent boundaries as wireframes (legacy open3d has no transparency)
            m = o3d.geometry.TriangleMesh(
                o3d.utility.Vector3dVector(layer.vertices),
                o3d.utility.Vector3iVector(np.asarray(layer.faces, np.int32)),
            )
            ls = o3d.geometry.LineSet.create_from_triangle_mesh(m)
            ls.paint_uniform_color(np.asarray(layer.color, float) / 255.0)
            geoms.append(ls)
            continue
        m = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(layer.vertices), o3d.utility.Vector3iVector(np.asarray(layer.faces, np.int32))
        )
        m.compute_vertex_normals()
        m.paint_uniform_color(np.asarray(layer.color, float) / 255.0)
        geoms.append(m)
    for w in scene.widgets:
        s = o3d.geometry.TriangleMesh.create_sphere(radius=w.radius_m)
        s.translate(w.position)
        s.compute_vertex_normals()
        s.paint_uniform_color(np.asarray(C.FINGER_COLORS.get(w.finger, C.WIDGET_COLOR), float) / 255.0)
        geoms.append(s)
    geoms.append(o3d.geometry.TriangleMesh.create_coordinate_frame(size=0.03))
    title = f"GraV: {scene.object_name} · {scene.hand_name} · {len(scene.points):,} points"
    o3d.visualization.draw_geometries(
        geoms, window_name=title, width=int(window_size[0]), height=int(window_size[1]), point_show_normal=False
    )
