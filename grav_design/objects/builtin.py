"""Built-in household objects, procedural, with realistic sizes and documented frames.

Every object is a watertight volume built with manifold3d (primitives, extrusions,
revolutions and exact boolean unions); each part keeps its name as a face group
(``obj.face_groups["blade"]``) so it can serve as a blocker. Dimensions are written in
millimetres below (with the typical product they follow) and converted to metres.

Canonical frames (all right-handed, origin and axes listed per object in ``docs/objects.md``):

* long tools lying along +X (knife, fork, spoon, spatula, screwdriver, hammer): +X from the
  butt of the handle towards the working end; knife, hammer: +Z up (blade spine / claw
  side), blade or head plane = XZ; fork, spoon, spatula: lying flat, +Z up from the top face.
* vessels (mug, pitcher): origin at the centre of the base, +Z up, handle on +X.
* power drill: origin on the motor/chuck axis above the grip, +X the drilling direction,
  +Z up (grip below, battery at the bottom).
* cylinder, box: centred on the origin; cylinder axis +Z.
"""

from __future__ import annotations

import functools
from typing import Any, Callable

import numpy as np

from grav_design import cache
from grav_design.errors import GravError
from grav_design.objects import stored
from grav_design.objects.frames import templates_for_width
from grav_design.objects.loader import mesh_hash
from grav_design.objects.types import GraspFrame, GraspObject

MM = 0.001


# --------------------------------------------------------------------------------------
# construction helpers (millimetres)
# --------------------------------------------------------------------------------------


def _m3d():
    import manifold3d  # lazy: manifold3d is not on the warm simulate path (objects/ cache entries)

    return manifold3d


def _ccw(points) -> list[tuple[float, float]]:
    pts = [(float(x), float(y)) for x, y in points]
    area = 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(pts, pts[1:] + pts[:1]))
    return pts if area > 0 else pts[::-1]


def _extrude(points_xy, thickness: float):
    """Prism of a 2-D polygon (x, y) from z = −t/2 to +t/2."""
    m = _m3d()
    cs = m.CrossSection([_ccw(points_xy)])
    return m.Manifold.extrude(cs, thickness).translate((0.0, 0.0, -thickness / 2))


def _extrude_xz(points_xz, thickness: float):
    """Prism of a polygon given in (x, z), thickness along y centred on y = 0."""
    # extrude along +Z, then Rx(90°) maps (x, y, z) -> (x, -z, y)
    return _extrude(points_xz, thickness).rotate((90.0, 0.0, 0.0))


def _revolve(profile_rz, segments: int = 96, degrees: float = 360.0):
    """Solid of revolution about +Z of a polygon given as (r, z) points (r >= 0)."""
    m = _m3d()
    return m.Manifold.revolve(m.CrossSection([_ccw(profile_rz)]), segments, degrees)


def _cyl_z(length: float, semi_x: float, semi_y: float, segments: int = 96):
    """Elliptic cylinder along +Z from z = 0 to ``length``."""
    m = _m3d()
    return m.Manifold.cylinder(length, 1.0, 1.0, segments).scale((semi_x, semi_y, 1.0))


def _cyl_x(x0: float, x1: float, semi_z: float, semi_y: float, segments: int = 96):
    """Elliptic cylinder along +X from x0 to x1 (semi-axes along z and y), centred on y = z = 0."""
    # Ry(90°) maps (x, y, z) -> (z, y, -x): the cylinder's z becomes x, its x becomes -z
    return _cyl_z(x1 - x0, semi_z, semi_y, segments).rotate((0.0, 90.0, 0.0)).translate((x0, 0.0, 0.0))


def _box(lo, hi):
    m = _m3d()
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    return m.Manifold.cube(tuple(hi - lo)).translate(tuple(lo))


def _ellipsoid(centre, semi, segments: int = 96):
    m = _m3d()
    return m.Manifold.sphere(1.0, segments).scale(tuple(semi)).translate(tuple(centre))


def _union(parts):
    m = _m3d()
    parts = list(parts)
    if len(parts) == 1:
        return parts[0]
    return m.Manifold.batch_boolean(parts, m.OpType.Add)


def _assemble(groups: dict[str, Any]):
    """Union named parts (manifolds in mm) into one trimesh in metres with face groups.

    Returns (trimesh.Trimesh, dict name -> (k,) int face indices).
    """
    import trimesh  # lazy: trimesh is not on the warm simulate path (objects/ cache entries)

    m = _m3d()
    tagged = {}
    parts = []
    for name, part in groups.items():
        if isinstance(part, (list, tuple)):
            part = _union(part)
        part = part.as_original()
        tagged[part.original_id()] = name
        parts.append(part)
    solid = _union(parts)
    if solid.status() != m.Error.NoError or solid.is_empty():
        raise RuntimeError(f"manifold construction failed: {solid.status()}")
    mesh_out = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    vertices = np.asarray(mesh_out.vert_properties, dtype=np.float64)[:, :3] * MM
    faces = np.asarray(mesh_out.tri_verts, dtype=np.int64)
    run_index = np.asarray(mesh_out.run_index, dtype=np.int64) // 3
    run_id = np.asarray(mesh_out.run_original_id, dtype=np.int64)
    label = np.full(len(faces), -1, dtype=np.int64)
    names = list(groups)
    for k, oid in enumerate(run_id):
        label[run_index[k] : run_index[k + 1]] = names.index(tagged[int(oid)])
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False, validate=False)
    # manifold output is already merged; this only fixes the orientation bookkeeping
    mesh.fix_normals()
    if not mesh.is_watertight:
        raise RuntimeError("built-in object is not watertight")
    face_groups = {name: np.flatnonzero(label == i).astype(np.int64) for i, name in enumerate(names)}
    return mesh, face_groups


def _frame(name, kind, origin_mm, axis, approach, width_mm, templates=None, description=""):
    width_m = float(width_mm) * MM
    return GraspFrame(
        name=name,
        kind=kind,
        origin=np.asarray(origin_mm, float) * MM,
        axis=axis,
        approach=approach,
        width_m=width_m,
        templates=tuple(templates) if templates is not None else templates_for_width(width_m, kind),
        description=description,
    )


def _normal_groups(mesh, axis: int) -> dict[str, np.ndarray]:
    """Face groups "top", "bottom", "side" by face normal along one axis."""
    n = np.asarray(mesh.face_normals)[:, axis]
    return {
        "top": np.flatnonzero(n > 0.99).astype(np.int64),
        "bottom": np.flatnonzero(n < -0.99).astype(np.int64),
        "side": np.flatnonzero(np.abs(n) <= 0.99).astype(np.int64),
    }


def _rounded_plate_outline(right: list[tuple[float, float]], end_radius: float = 10.0, n_arc: int = 17):
    """Cutlery handle outline in (x, y): a rounded butt at x = 0, then ``right`` = the
    lower-edge points (y < 0) from the butt onwards; mirrored for the upper edge."""
    lower = [(end_radius, -end_radius)] + right
    upper = [(x, -y) for x, y in reversed(lower)]
    arc = [
        (end_radius + end_radius * np.cos(a), end_radius * np.sin(a))
        for a in np.linspace(np.pi / 2, 3 * np.pi / 2, n_arc)[1:-1]
    ]
    return lower + upper + arc


# --------------------------------------------------------------------------------------
# the objects
# --------------------------------------------------------------------------------------


def _knife() -> dict:
    # 8-inch chef's knife (e.g. Victorinox Fibrox Pro 8"): blade 200 mm long, 45 mm high at
    # the heel, 2 mm thick; handle about 110 x 22 x 16 mm.
    handle = _cyl_x(-110.0, 0.0, semi_z=11.0, semi_y=8.0)
    curve = [(120.0 + 80.0 * np.cos(t), -2.0 - 35.0 * np.sin(t)) for t in np.linspace(0.0, np.pi / 2, 24)]
    blade_pts = [(-5.0, 8.0), (150.0, 8.0), (180.0, 4.5)] + curve + [(0.0, -37.0), (0.0, -8.0), (-5.0, -8.0)]
    blade = _extrude_xz(blade_pts, 2.0)
    mesh, groups = _assemble({"handle": handle, "blade": blade})
    frames = [
        _frame(
            "handle",
            "handle",
            (-55.0, 0.0, 0.0),
            (1, 0, 0),
            (0, -1, 0),
            16.0,
            ("medium_wrap", "index_finger_extension", "small_diameter"),
            "power grip on the middle of the handle; blade edge down (-Z), index towards the blade",
        ),
        _frame(
            "blade_pinch",
            "tip",
            (12.0, 0.0, -6.0),
            (1, 0, 0),
            (0, -1, 0),
            2.0,
            ("palmar_pinch", "lateral", "tip_pinch"),
            "chef's pinch grip: thumb and index pinch the blade just ahead of the handle",
        ),
    ]
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="chef's knife, 200 mm blade, 110 mm handle (22 x 16 mm)",
        size_mm=(310.0, 16.0, 48.0),
    )


def _cutlery_frames(head: str) -> list[GraspFrame]:
    """ "handle" (eating grip) and "neck" (pinch) frames of a fork or spoon lying along +X."""
    return [
        _frame(
            "handle",
            "stem",
            (60.0, 0.0, 0.0),
            (1, 0, 0),
            (0, 0, 1),
            3.0,
            description=f"eating grip on the handle, {head} forward (+X), top face (+Z) towards the palm",
        ),
        _frame(
            "neck",
            "stem",
            (112.0, 0.0, 0.0),
            (1, 0, 0),
            (0, 0, 1),
            3.0,
            ("tip_pinch", "palmar_pinch", "tripod"),
            f"pinch on the narrow neck behind the {head}",
        ),
    ]


def _fork() -> dict:
    # Dinner fork (e.g. IKEA DRAGON, 190 mm): handle 20 mm wide at the end, 8 mm neck, head
    # 25 mm wide with four 40 mm tines; flat, 3 mm handle and 2.5 mm tines.
    outline = _rounded_plate_outline([(30.0, -10.0), (110.0, -4.0), (135.0, -12.5), (150.0, -12.5)])
    handle = _extrude(outline, 3.0)
    tines = [_box((148.0, c - 2.0, -1.25), (190.0, c + 2.0, 1.25)) for c in (-10.5, -3.5, 3.5, 10.5)]
    mesh, groups = _assemble({"handle": handle, "tines": tines})
    frames = _cutlery_frames("head")
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="dinner fork, 190 mm, four tines, flat 3 mm handle",
        size_mm=(190.0, 25.0, 3.0),
    )


def _spoon() -> dict:
    # Table spoon (e.g. IKEA DRAGON table spoon, ~180 mm): bowl 60 x 40 mm, 8 mm deep,
    # handle as the fork's, 3 mm thick.
    outline = _rounded_plate_outline([(30.0, -10.0), (110.0, -4.0), (121.5, -4.0)])
    handle = _extrude(outline, 3.0)
    outer = _ellipsoid((150.0, 0.0, 2.0), (30.0, 20.0, 8.0), 48).trim_by_plane((0.0, 0.0, -1.0), -2.0)
    inner = _ellipsoid((150.0, 0.0, 2.0), (28.0, 18.0, 6.5), 48)
    bowl = outer - inner
    mesh, groups = _assemble({"handle": handle, "bowl": bowl})
    frames = _cutlery_frames("bowl")
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="table spoon, 180 mm, bowl 60 x 40 x 8 mm",
        size_mm=(180.0, 40.0, 8.0),
    )


def _spatula() -> dict:
    # Kitchen turner (e.g. OXO Good Grips turner, ~300 mm; YCB 033 spatula 305 mm): handle
    # 130 mm long, 24 x 18 mm; flat neck 14 x 3 mm; blade 100 x 80 x 2 mm.
    handle = _cyl_x(0.0, 130.0, semi_z=9.0, semi_y=12.0)
    neck = _box((125.0, -7.0, -1.5), (205.0, 7.0, 1.5))
    r = 10.0
    low = [(290.0 + r * np.cos(a), -30.0 + r * np.sin(a)) for a in np.linspace(-np.pi / 2, 0.0, 10)]
    high = [(290.0 + r * np.cos(a), 30.0 + r * np.sin(a)) for a in np.linspace(0.0, np.pi / 2, 10)]
    blade_pts = [(200.0, -7.0), (220.0, -40.0)] + low + high + [(220.0, 40.0), (200.0, 7.0)]
    blade = _extrude(blade_pts, 2.0)
    mesh, groups = _assemble({"handle": handle, "neck": neck, "blade": blade})
    frames = [
        _frame(
            "handle",
            "handle",
            (65.0, 0.0, 0.0),
            (1, 0, 0),
            (0, -1, 0),
            24.0,
            ("medium_wrap", "index_finger_extension", "small_diameter"),
            "power grip on the handle, blade flat and forward (+X), thumb on top (+Z)",
        ),
        _frame(
            "neck",
            "stem",
            (170.0, 0.0, 0.0),
            (1, 0, 0),
            (0, 0, 1),
            3.0,
            ("palmar_pinch", "lateral", "tripod"),
            "pinch on the flat neck",
        ),
    ]
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="kitchen turner, 300 mm, blade 100 x 80 mm",
        size_mm=(300.0, 80.0, 18.0),
    )


def _vessel(radius: float, height: float, wall: float, base: float):
    """Open-topped cylindrical vessel (wall and base in mm) standing on z = 0, axis +Z."""
    r_in = radius - wall
    return _revolve([(0.0, 0.0), (radius, 0.0), (radius, height), (r_in, height), (r_in, base), (0.0, base)], 128)


def _vessel_frames(radius: float, height: float, wall: float, rim_depth: float) -> list[GraspFrame]:
    """ "body" wrap and "rim" pinch frames of a vessel whose handle is on +X."""
    return [
        _frame(
            "body",
            "body",
            (0.0, 0.0, height / 2),
            (0, 0, 1),
            (-1, 0, 0),
            2 * radius,
            ("large_diameter",),
            "wrap around the body opposite the handle",
        ),
        _frame(
            "rim",
            "rim",
            (-(radius - wall / 2), 0.0, height - rim_depth),
            (0, 1, 0),
            (0, 0, 1),
            wall,
            ("palmar_pinch", "tip_pinch", "lateral"),
            "pinch on the rim opposite the handle",
        ),
    ]


def _pitcher() -> dict:
    # 1.5 l water jug (e.g. IKEA VARDAGEN-size): body 130 mm diameter, 220 mm tall, 3 mm
    # wall, 5 mm base; D handle 130 mm tall, grip bar 25 x 16 mm with a 27 mm finger gap.
    body = _vessel(65.0, 220.0, 3.0, 5.0)
    bar = _cyl_z(130.0, 8.0, 12.5).translate((100.0, 0.0, 60.0))
    top = _box((63.0, -12.5, 174.0), (104.0, 12.5, 190.0))
    bottom = _box((63.0, -12.5, 60.0), (104.0, 12.5, 76.0))
    mesh, groups = _assemble({"body": body, "handle": [bar, top, bottom]})
    frames = [
        _frame(
            "handle",
            "handle",
            (100.0, 0.0, 125.0),
            (0, 0, 1),
            (1, 0, 0),
            16.0,
            ("medium_wrap", "hook", "small_diameter"),
            "wrap on the vertical grip bar, index at the top, fingers through the gap",
        ),
    ] + _vessel_frames(65.0, 220.0, 3.0, 4.0)[1:]  # a 130 mm body is too wide to wrap one-handed
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="water pitcher, 130 mm diameter, 220 mm tall, D handle",
        size_mm=(173.0, 130.0, 220.0),
    )


def _mug() -> dict:
    # 11 oz (325 ml) ceramic mug: 82 mm diameter, 95 mm tall, 4 mm wall, 6 mm base; ring
    # handle 12 mm thick, 60 mm across (YCB 025 mug: 117 x 93 x 81 mm with handle).
    body = _vessel(41.0, 95.0, 4.0, 6.0)
    circle = [(30.0 + 6.0 * np.cos(a), 6.0 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 24, endpoint=False)]
    m = _m3d()
    ring = m.Manifold.revolve(m.CrossSection([_ccw(circle)]), 64, 180.0)
    # half ring in the XY plane (+Y half) -> XZ plane, +X half, centred at x = 38, z = 50
    handle = ring.rotate((90.0, 0.0, 0.0)).rotate((0.0, 90.0, 0.0)).translate((38.0, 0.0, 50.0))
    mesh, groups = _assemble({"body": body, "handle": handle})
    frames = [
        _frame(
            "handle",
            "handle",
            (68.0, 0.0, 50.0),
            (0, 0, 1),
            (1, 0, 0),
            12.0,
            ("hook", "small_diameter", "lateral"),
            "fingers through the ring handle, index at the top",
        ),
    ] + _vessel_frames(41.0, 95.0, 4.0, 3.0)
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="11 oz mug, 82 mm diameter, 95 mm tall, ring handle",
        size_mm=(115.0, 82.0, 95.0),
    )


def _screwdriver() -> dict:
    # PH2 x 100 screwdriver (e.g. Wera Kraftform 350 PH2 x 100): handle 100 mm x 32 mm,
    # ferrule 16 mm, shaft 6 mm x 100 mm, overall about 208 mm.
    profile = [
        (0.0, 0.0),
        (14.0, 0.0),
        (16.0, 5.0),
        (16.0, 95.0),
        (8.0, 102.0),
        (8.0, 110.0),
        (3.0, 110.0),
        (3.0, 200.0),
        (1.0, 208.0),
        (0.0, 208.0),
    ]
    whole = _revolve(profile, 96).rotate((0.0, 90.0, 0.0))  # axis +Z -> +X
    cut = 104.0
    handle = whole.trim_by_plane((-1.0, 0.0, 0.0), -cut)
    shaft = whole.trim_by_plane((1.0, 0.0, 0.0), cut - 0.5)
    mesh, groups = _assemble({"handle": handle, "shaft": shaft})
    frames = [
        _frame(
            "handle",
            "handle",
            (50.0, 0.0, 0.0),
            (1, 0, 0),
            (0, -1, 0),
            32.0,
            ("medium_wrap", "large_diameter", "small_diameter"),
            "power grip on the handle, shaft leaving between thumb and index (+X)",
        ),
        _frame(
            "shaft",
            "stem",
            (160.0, 0.0, 0.0),
            (1, 0, 0),
            (0, -1, 0),
            6.0,
            ("tripod", "tip_pinch", "palmar_pinch"),
            "guiding pinch on the shaft",
        ),
    ]
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="PH2 screwdriver, 100 mm handle (32 mm), 100 mm shaft",
        size_mm=(208.0, 32.0, 32.0),
    )


def _power_drill() -> dict:
    # Compact 18 V drill/driver (e.g. DeWalt DCD771 with its pack: ~210-240 mm long, ~210 mm
    # tall): motor housing 60 mm diameter, chuck 38 mm, pistol grip 48 x 36 mm raked 15
    # degrees with 95 mm clear between housing and battery (a 50th-percentile male hand is
    # 88 mm broad [R4]), battery pack 110 x 76 x 60 mm.
    rake = np.radians(15.0)
    up = np.array([np.sin(rake), 0.0, np.cos(rake)])  # grip axis, bottom -> top
    top = np.array([0.0, 0.0, 5.0])
    grip_len = 145.0
    bottom = top - grip_len * up
    # motor housing along +X, 60 mm diameter, its rear (behind the grip) tapering to 40 mm
    # so the web of the thumb fits under it
    housing = _revolve([(0.0, -25.0), (20.0, -25.0), (30.0, 0.0), (30.0, 100.0), (0.0, 100.0)], 96).rotate(
        (0.0, 90.0, 0.0)
    )
    chuck = _cyl_x(98.0, 160.0, 19.0, 19.0)
    # cylinder along z, semi-axis 24 along x (front-back), 18 along y; Ry(15) tilts z to `up`
    grip = _cyl_z(grip_len, 24.0, 18.0).rotate((0.0, 15.0, 0.0)).translate(tuple(bottom))
    trigger = _box((8.0, -5.0, -48.0), (24.0, 5.0, -30.0))
    battery = _box((-80.0, -38.0, -185.0), (30.0, 38.0, -125.0))
    mesh, groups = _assemble(
        {"housing": housing, "chuck": chuck, "handle": grip, "trigger": trigger, "battery": battery}
    )
    back = np.array([-np.cos(rake), 0.0, np.sin(rake)])  # perpendicular to the grip, backwards
    approach = back + np.array([0.0, -1.0, 0.0])
    approach /= np.linalg.norm(approach)
    # width of the elliptic grip (semi-axes 24 along back, 18 along y) along the approach
    ca, sa = approach @ back, approach[1]
    width = 2.0 / np.sqrt(ca**2 / 24.0**2 + sa**2 / 18.0**2)
    origin = top - (5.0 + 77.5) / np.cos(rake) * up  # middle of the clear grip, z = -77.5 mm
    frames = [
        _frame(
            "handle",
            "handle",
            origin,
            up,
            approach,
            width,
            ("medium_wrap", "large_diameter"),
            "pistol grip: little finger at the battery, index on the trigger, palm at the back-right",
        ),
        _frame(
            "housing",
            "body",
            (30.0, 0.0, 0.0),
            (1, 0, 0),
            (0, 0, 1),
            60.0,
            ("large_diameter",),
            "overhand support grip on the motor housing",
        ),
    ]
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="18 V drill/driver, pistol grip, battery pack",
        size_mm=(240.0, 76.0, 215.0),
    )


def _hammer() -> dict:
    # 16 oz claw hammer (e.g. Estwing E3-16C, 337 mm long): handle 32 x 24 mm, head 135 mm
    # tall (face 29 mm diameter down, claw up).
    handle = _cyl_x(0.0, 310.0, semi_z=16.0, semi_y=12.0)
    block = _box((302.0, -12.0, -40.0), (330.0, 12.0, 40.0))
    m = _m3d()
    face = m.Manifold.cylinder(26.0, 14.5, 14.5, 96).translate((315.5, 0.0, -65.0))
    claw = _box((304.0, -10.0, 39.0), (328.0, 10.0, 70.0))
    mesh, groups = _assemble({"handle": handle, "head": [block, face, claw]})
    frames = [
        _frame(
            "handle",
            "handle",
            (70.0, 0.0, 0.0),
            (1, 0, 0),
            (0, -1, 0),
            24.0,
            ("medium_wrap", "small_diameter", "index_finger_extension"),
            "power grip near the end of the handle, face down (-Z), head towards the index",
        ),
        _frame(
            "choke",
            "handle",
            (220.0, 0.0, 0.0),
            (1, 0, 0),
            (0, -1, 0),
            24.0,
            ("medium_wrap", "small_diameter"),
            "choked-up grip close to the head",
        ),
    ]
    return dict(
        mesh=mesh,
        face_groups=groups,
        frames=frames,
        description="16 oz claw hammer, 330 mm",
        size_mm=(330.0, 29.0, 135.0),
    )


def _check_mm(name: str, value: Any, lo: float = 1.0, hi: float = 2000.0) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GravError(f"{name} must be a number of millimetres, got {value!r}.") from None
    if not np.isfinite(v) or v < lo or v > hi:
        raise GravError(f"{name} must be between {lo:g} and {hi:g} mm, got {value!r}.")
    return v


def _cylinder(radius_mm: float = 20.0, height_mm: float = 120.0) -> dict:
    # default: a 40 x 120 mm grip, in the medium-wrap range of adult hands (a soup can, YCB 005,
    # is radius_mm=33.5, height_mm=102)
    r = _check_mm("radius_mm", radius_mm)
    h = _check_mm("height_mm", height_mm)
    m = _m3d()
    body = m.Manifold.cylinder(h, r, r, 128).translate((0.0, 0.0, -h / 2))
    mesh, _ = _assemble({"body": body})
    frames = [
        _frame(
            "body",
            "body",
            (0.0, 0.0, 0.0),
            (0, 0, 1),
            (0, -1, 0),
            2 * r,
            description="wrap around the middle of the side, axis +Z",
        ),
    ]
    return dict(
        mesh=mesh,
        face_groups=_normal_groups(mesh, 2),
        frames=frames,
        description=f"cylinder, {2 * r:g} mm diameter, {h:g} mm tall",
        size_mm=(2 * r, 2 * r, h),
        params={"radius_mm": r, "height_mm": h},
    )


def _box_object(x_mm: float = 50.0, y_mm: float = 25.0, z_mm: float = 170.0) -> dict:
    # default: a TV remote control, about 50 x 25 x 170 mm (a sugar box, YCB 004, is
    # x_mm=49, y_mm=94, z_mm=176)
    size = np.array([_check_mm("x_mm", x_mm), _check_mm("y_mm", y_mm), _check_mm("z_mm", z_mm)])
    body = _box(-size / 2, size / 2)
    mesh, _ = _assemble({"body": body})
    order = np.argsort(-size, kind="stable")
    long_ax, thin_ax = order[0], order[2]
    axis = np.eye(3)[long_ax]
    approach = np.eye(3)[thin_ax]
    frames = [
        _frame(
            "body",
            "body",
            (0.0, 0.0, 0.0),
            axis,
            approach,
            size[thin_ax],
            description="wrap across the thinnest side, palm on a broad face, along the longest edge",
        ),
    ]
    return dict(
        mesh=mesh,
        face_groups=_normal_groups(mesh, 2),
        frames=frames,
        description=f"box, {size[0]:g} x {size[1]:g} x {size[2]:g} mm",
        size_mm=tuple(size),
        params={"x_mm": size[0], "y_mm": size[1], "z_mm": size[2]},
    )


_BUILDERS: dict[str, Callable[..., dict]] = {
    "knife": _knife,
    "fork": _fork,
    "spoon": _spoon,
    "spatula": _spatula,
    "pitcher": _pitcher,
    "mug": _mug,
    "screwdriver": _screwdriver,
    "power_drill": _power_drill,
    "hammer": _hammer,
    "cylinder": _cylinder,
    "box": _box_object,
}

#: Names of the built-in objects.
BUILTIN_OBJECTS: tuple[str, ...] = tuple(_BUILDERS)

#: Parameters (millimetres) of the parametric built-ins and their defaults.
BUILTIN_PARAMS: dict[str, dict[str, float]] = {
    "cylinder": {"radius_mm": 20.0, "height_mm": 120.0},
    "box": {"x_mm": 50.0, "y_mm": 25.0, "z_mm": 170.0},
}

_ALIASES = {"drill": "power_drill", "power-drill": "power_drill", "powerdrill": "power_drill", "jug": "pitcher"}


def _resolve_name(name: str) -> str:
    key = str(name).strip().lower()
    if key.startswith("builtin:"):
        key = key[len("builtin:") :]
    key = _ALIASES.get(key, key)
    if key not in _BUILDERS:
        raise GravError(f"unknown built-in object '{name}'; built-ins are: {', '.join(BUILTIN_OBJECTS)}.")
    return key


#: Sources and libraries whose content is part of every built-in object's cache key.
_OBJECT_CODE = (("objects",), ("trimesh", "manifold3d", "numpy"))


def _object_code() -> str:
    return cache.source_version(*_OBJECT_CODE)


_STORE = cache.ResultStore("objects", _object_code)


def _construct(name: str, params: tuple) -> dict:
    """Run the builder (manifold3d, trimesh) and keep plain arrays: the cacheable result."""
    built = _BUILDERS[name](**dict(params))
    mesh = built.pop("mesh")
    vertices = np.array(mesh.vertices, dtype=np.float64)
    faces = np.array(mesh.faces, dtype=np.int64)
    built.update(
        vertices=vertices,
        faces=faces,
        hash=mesh_hash(mesh),
        watertight=bool(mesh.is_watertight),
        face_groups={k: np.asarray(v, dtype=np.int64) for k, v in built["face_groups"].items()},
        size_mm=tuple(float(v) for v in built["size_mm"]),
        params={k: float(v) for k, v in built.get("params", {}).items()},
    )
    return built


def _entry(built: dict) -> tuple[dict[str, np.ndarray], dict]:
    """The cache entry of a built object (:func:`grav_design.objects.stored.encode`; the
    description, size and parameters ride in its ``extra``)."""
    extra = {"description": built["description"], "size_mm": list(built["size_mm"]), "params": built["params"]}
    return stored.encode(
        built["vertices"],
        built["faces"],
        built["hash"],
        built["watertight"],
        built["face_groups"],
        built["frames"],
        extra,
    )


def _decode(arrays: dict[str, np.ndarray], doc: dict) -> dict:
    """Inverse of :func:`_entry`; refuses (ValueError) an entry that does not hold together."""
    out = stored.decode(arrays, doc)
    extra = out.pop("extra")
    out.update(
        description=str(extra["description"]),
        size_mm=tuple(float(v) for v in extra["size_mm"]),
        params={str(k): float(v) for k, v in extra["params"].items()},
    )
    return out


@functools.lru_cache(maxsize=64)
def _build(name: str, params: tuple) -> dict:
    """A built-in's arrays, face groups and frames: from the disk cache (``objects/``, keyed by
    the name, the parameters, the sources of grav_design/objects and the trimesh and manifold3d
    versions), else built with manifold3d and trimesh and stored."""
    key = cache.key_of({"object": name, "params": [[k, float(v)] for k, v in params]})
    built = _STORE.load(key, _decode)
    if built is None:
        built = _construct(name, params)
        _STORE.save(key, *_entry(built))
    for a in (built["vertices"], built["faces"], *built["face_groups"].values()):
        a.setflags(write=False)  # shared by every copy this process hands out
    return built


def builtin_object(name: str, **params: float) -> GraspObject:
    """A built-in object by name (see ``BUILTIN_OBJECTS``).

    Parameters
    ----------
    name : str
        e.g. ``"knife"``, ``"mug"``, ``"cylinder"`` (``"builtin:knife"`` also accepted).
    **params : float
        Millimetre parameters of parametric objects: ``cylinder(radius_mm, height_mm)``,
        ``box(x_mm, y_mm, z_mm)``.

    Returns
    -------
    GraspObject
        A fresh copy (its mesh may be modified freely; the ``trimesh.Trimesh`` is built on first
        ``obj.mesh``, the arrays come from the disk cache when warm); ``source`` is ``"builtin:<name>"``
        (with ``:key=value,...`` for non-default parameters, which :func:`get_object` reads back).
    """
    key = _resolve_name(name)
    allowed = BUILTIN_PARAMS.get(key, {})
    unknown = [p for p in params if p not in allowed]
    if unknown:
        have = ", ".join(allowed) if allowed else "none"
        raise GravError(f"built-in '{key}' has no parameter '{unknown[0]}'; its parameters: {have}.")
    full = {**allowed, **{k: _check_mm(k, v) for k, v in params.items()}}
    built = _build(key, tuple(sorted(full.items())))
    source = f"builtin:{key}"
    changed = {k: v for k, v in built.get("params", {}).items() if allowed.get(k) != v}
    if changed:
        source += ":" + ",".join(f"{k}={v:g}" for k, v in sorted(built["params"].items()))
    return GraspObject(
        name=key,
        vertices=built["vertices"],  # copied: the Trimesh is built from them on first obj.mesh
        faces=built["faces"],
        frames={f.name: f for f in built["frames"]},
        content_hash=built["hash"],
        watertight=built["watertight"],
        source=source,
        units_in="m",
        face_groups={k: v.copy() for k, v in built["face_groups"].items()},
        description=built["description"],
        params=dict(built.get("params", {})),
    )


def builtin_size_mm(name: str) -> tuple[float, float, float]:
    """Documented bounding-box size (x, y, z) in mm of a built-in with default parameters."""
    x, y, z = (
        float(v)
        for v in _build(_resolve_name(name), tuple(sorted(BUILTIN_PARAMS.get(_resolve_name(name), {}).items())))[
            "size_mm"
        ]
    )
    return x, y, z


def list_builtin() -> list[dict[str, Any]]:
    """One dict per built-in (default parameters): name, description, size_mm, frames, watertight, params."""
    out = []
    for name in BUILTIN_OBJECTS:
        obj = builtin_object(name)
        out.append(
            {
                "name": name,
                "description": obj.description,
                "size_mm": [round(float(v), 1) for v in obj.size_mm],
                "frames": [f.name for f in obj.frames.values()],
                "watertight": obj.watertight,
                "faces": int(len(obj.faces)),
                "face_groups": list(obj.face_groups),
                "params": dict(BUILTIN_PARAMS.get(name, {})),
            }
        )
    return out
