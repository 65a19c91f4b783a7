"""grav_design.analysis: boundaries, opportunistic haptic surfaces, reach metrics, comparisons.

See ``docs/analysis.md`` for the definitions (after the GraV paper) and the methods.
"""

from grav_design.analysis.boundaries import BoundaryMesh, field_mesh, motion_boundaries, object_boundaries
from grav_design.analysis.field import DenseField
from grav_design.analysis.haptics import HapticPatch, HapticSurfaces, haptic_patches, haptic_surfaces
from grav_design.analysis.reach import Reach, compute_reach, reach_metrics

__all__ = [
    "BoundaryMesh",
    "DenseField",
    "HapticPatch",
    "HapticSurfaces",
    "Reach",
    "compute_reach",
    "field_mesh",
    "haptic_patches",
    "haptic_surfaces",
    "motion_boundaries",
    "object_boundaries",
    "reach_metrics",
]
