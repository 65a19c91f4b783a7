"""Objects to hold: meshes from files and built-in household objects, with grasp frames.

    load_object(path, units=None) -> GraspObject      OBJ, STL, PLY, GLB/GLTF, OFF; metres
    builtin_object(name, **params) -> GraspObject     BUILTIN_OBJECTS, list_builtin()
    get_object(name_or_path, units=None) -> GraspObject
    auto_frames(mesh) -> list[GraspFrame]             frames proposed from the shape
    object_from_metadata(grav) -> GraspObject | None  reload a GraV's object, hash checked

See ``docs/objects.md`` for the frame conventions and the catalogue.
"""

from grav_design.objects.api import get_object
from grav_design.objects.builtin import BUILTIN_OBJECTS, BUILTIN_PARAMS, builtin_object, list_builtin
from grav_design.objects.frames import auto_frames, templates_for_width
from grav_design.objects.loader import MESH_FORMATS, UNIT_SCALE, load_object, mesh_hash
from grav_design.objects.reload import ObjectChanged, ObjectMissing, object_from_metadata, reload_object
from grav_design.objects.types import FRAME_KINDS, TEMPLATE_NAMES, GraspFrame, GraspObject

__all__ = [
    "BUILTIN_OBJECTS",
    "BUILTIN_PARAMS",
    "FRAME_KINDS",
    "MESH_FORMATS",
    "TEMPLATE_NAMES",
    "UNIT_SCALE",
    "GraspFrame",
    "GraspObject",
    "ObjectChanged",
    "ObjectMissing",
    "auto_frames",
    "builtin_object",
    "get_object",
    "list_builtin",
    "load_object",
    "mesh_hash",
    "object_from_metadata",
    "reload_object",
    "templates_for_width",
]
