"""The mesh a picture or an export draws for a posed hand: its skin, or its collision solids.

``skin`` (the default) is the smooth closed surface of :mod:`grav_design.hand.skin` (within
about a millimetre of the collision geometry, outside it); ``capsules`` draws the collision
geometry itself: one capsule per present segment and the palm solid, exactly what the
simulator tests.
"""

from __future__ import annotations

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.palmarch import posed_palm
from grav_design.hand.skin import palm_capsules, skin_mesh
from grav_design.viz.geometry import capsules_mesh

#: Accepted values of ``hand_style``.
HAND_STYLES = ("skin", "capsules")
#: Skin grid spacing of the HTML report, mm: a lighter mesh (the browser shades it smoothly itself).
REPORT_VOXEL_MM = 2.5


def hand_mesh(
    hand, angles, style: str = "skin", voxel_mm: float | None = None, sectors: int = 12
) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]]:
    """Triangle meshes of the hand posed with ``angles``, hand frame.

    Parameters
    ----------
    hand : Hand
    angles : (21,) float, radians
    style : "skin" | "capsules"
    voxel_mm : float, optional
        Skin only: marching-cubes grid spacing (default: :data:`grav_design.hand.skin.DEFAULT_VOXEL_MM`).
    sectors : int
        Capsules only: vertices around each capsule.

    Returns
    -------
    list of (name, vertices (n, 3) metres, faces (m, 3) int, vertex normals (n, 3) or None):
    ``[("hand", skin)]`` (with its smooth normals) for the skin; ``[("hand", capsules),
    ("palm", palm slab), ("palm <name>", a static palm capsule) ...]`` (flat, no normals) for
    the capsules.
    """
    if style not in HAND_STYLES:
        raise GravError(f"unknown hand style {style!r}; use 'skin' or 'capsules'.")
    if style == "skin":
        skin = skin_mesh(hand, angles, voxel_mm=voxel_mm)
        return [("hand", np.asarray(skin.vertices), np.asarray(skin.faces), np.asarray(skin.normals))]
    caps = hand.capsules(angles)
    v, f = capsules_mesh(
        np.asarray(caps.a, float).reshape(-1, 3),
        np.asarray(caps.b, float).reshape(-1, 3),
        np.asarray(caps.radius, float),
        sectors=sectors,
    )
    out: list[tuple[str, np.ndarray, np.ndarray, np.ndarray | None]] = [("hand", v, f, None)]
    palm = posed_palm(hand, angles)  # cupped by the palm arch at this pose
    if palm is not None:
        mesh = palm.mesh
        out.append(
            (
                "palm",
                np.asarray(mesh.vertices, float).reshape(-1, 3),
                np.asarray(mesh.faces, np.int64).reshape(-1, 3),
                None,
            )
        )
        for name, a, b, r in palm_capsules(palm):  # static soft tissue of the palm (e.g. the thenar eminence)
            pv, pf = capsules_mesh(a[None], b[None], np.array([r]), sectors=sectors)
            out.append((f"palm {name}", pv, pf, None))
    return out
