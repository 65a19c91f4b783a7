"""grav_design.analysis: boundaries, opportunistic haptic surfaces, reach metrics, comparisons.

See ``docs/analysis.md`` for the definitions (after the GraV paper) and the methods.
"""

from grav_design.analysis.analyze import Analysis, analyze, object_for
from grav_design.analysis.boundaries import (
    BoundaryMesh,
    field_mesh,
    free_hand_reach,
    motion_boundaries,
    object_boundaries,
)
from grav_design.analysis.compare import compare, volume_chart
from grav_design.analysis.field import DenseField
from grav_design.analysis.haptics import HapticPatch, HapticSurfaces, haptic_patches, haptic_surfaces
from grav_design.analysis.reach import Reach, compute_reach, reach_metrics

__all__ = [
    "Analysis",
    "BoundaryMesh",
    "DenseField",
    "HapticPatch",
    "HapticSurfaces",
    "Reach",
    "analyze",
    "compare",
    "compute_reach",
    "field_mesh",
    "free_hand_reach",
    "haptic_patches",
    "haptic_surfaces",
    "motion_boundaries",
    "object_boundaries",
    "object_for",
    "reach_metrics",
    "volume_chart",
]
