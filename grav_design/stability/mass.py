"""Mass and centre of mass of an object from its mesh and a density.

A watertight mesh is a solid of uniform density: mass = volume x density, centre of mass = the
solid's centroid. A scan that is not watertight has no inside; its convex hull stands in for
it (and the result says so). A mass given by the user (``mass_g``) replaces volume x density;
the centre of mass still comes from the mesh (or, when even the hull encloses no volume, from
the area-weighted surface centroid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from grav_design.errors import GravError

#: Default density, g/cm3: an assumption (docs/stability.md), lighter than water like dry wood;
#: not a measurement of any object (give ``mass_g`` when the real mass is known).
DEFAULT_DENSITY_G_CM3 = 0.7


@dataclass(frozen=True)
class MassProperties:
    """``mass_kg``, ``com`` (3,) m in the object frame, ``radius_m`` (largest distance of a
    vertex from the centre of mass: the torque scale), ``volume_cm3`` (None if unknown),
    ``source`` ("mesh", "convex hull", "surface"), ``note`` (a sentence or None)."""

    mass_kg: float
    com: np.ndarray
    radius_m: float
    volume_cm3: float | None
    source: str
    note: str | None


def positive(value, what: str, unit: str = "") -> float:
    """``value`` as a float > 0 (finite), else GravError "the WHAT must be more than 0 UNIT"."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v) or v <= 0:
        raise GravError(f"the {what} must be a number more than 0{(' ' + unit) if unit else ''} (got {value!r}).")
    return v


def check_mass_g(mass_g) -> float:
    return positive(mass_g, "mass", "g")


def mass_properties(obj, density_g_cm3: float = DEFAULT_DENSITY_G_CM3, mass_g: float | None = None) -> MassProperties:
    """Mass (kg) and centre of mass (m) of a GraspObject (see the module doc).

    Raises GravError when ``mass_g`` is given but not a positive number, when the density is not
    positive, or when no volume can be computed and no ``mass_g`` is given.
    """
    mesh = obj.mesh
    name = getattr(obj, "name", "object")
    if mass_g is not None:
        mass_g = check_mass_g(mass_g)
    dens = positive(density_g_cm3, "density", "g/cm3")
    with np.errstate(divide="ignore", invalid="ignore"):  # a flat mesh: volume 0, centroid nan
        return _mass_properties(mesh, name, dens, mass_g)


def _mass_properties(mesh, name, dens, mass_g) -> MassProperties:
    note = None
    vol: float | None = None
    com: np.ndarray | None = None
    source: str | None = None
    if bool(mesh.is_watertight):
        v = abs(float(mesh.volume))  # an inside-out mesh has a negative volume, same centroid
        if math.isfinite(v) and v > 1e-12:
            vol, com, source = v, np.asarray(mesh.center_mass, dtype=float), "mesh"
    if vol is None:
        try:
            hull = mesh.convex_hull
            v = float(hull.volume)
        except Exception:  # noqa: BLE001 - a degenerate (flat, collinear) mesh has no hull
            hull, v = None, float("nan")
        if math.isfinite(v) and v > 1e-12:
            vol, com, source = v, np.asarray(hull.center_mass, dtype=float), "convex hull"
            note = (
                f"the mesh of '{name}' is not watertight, so its mass and centre of mass come from its "
                f"convex hull ({v * 1e6:.1f} cm3)."
            )
    if vol is None:
        if mass_g is None:
            raise GravError(
                f"the volume of the object '{name}' cannot be computed (its mesh encloses no volume); "
                "give its mass with --mass-g."
            )
        com, source = np.asarray(mesh.centroid, dtype=float), "surface"
        note = f"the mesh of '{name}' encloses no volume: its centre of mass is the centroid of its surface."
    assert com is not None and source is not None  # every branch above sets both (or raises)
    if not np.all(np.isfinite(com)):
        raise GravError(f"the centre of mass of the object '{name}' cannot be computed from its mesh.")
    if mass_g is not None:
        mass_kg = mass_g / 1000.0
    else:
        assert vol is not None  # no volume and no mass_g raised above
        mass_kg = vol * 1e6 * dens / 1000.0
    radius = float(np.max(np.linalg.norm(np.asarray(mesh.vertices) - com, axis=1)))
    return MassProperties(mass_kg, com, max(radius, 1e-3), None if vol is None else vol * 1e6, source, note)
