"""Contacts of a grasp: where the hand touches the object, the inward normal, which part.

The contacts are the grasp validity check's (``holds``; :mod:`grav_design.grasp.validity_contacts`,
one implementation), so ``stability`` and ``grasp --json``'s ``validity`` hold a grasp with the
same contacts: the hand's collision capsules (one per present finger segment, and the thenar
eminence) and the convex palm slab, placed by the grasp's wrist pose and joint angles, against
the object's mesh (object frame, metres).

* **Finger segments.** A capsule whose surface is within ``tolerance_mm`` of the object (or
  penetrates it) touches. Its contact point is the object-surface point closest to the capsule
  axis (python-fcl nearest points); the inward normal points from the axis to that point (into
  the object), the object's inward normal there if the capsule's middle is inside the object.
* **Palm.** The whole surface of the palm slab (the one the validity check's ``palm`` measures)
  is sampled 3 mm apart; wherever it lies within the tolerance of the object there is a contact
  candidate at the closest object-surface point, with the object's inward normal there. At most
  :data:`PALM_CONTACTS` of them, spread out (farthest-point order from the closest one), are
  kept: a flat patch resists torques.

The thumb's metacarpal belongs to the thumb (it moves with the thumb's CMC joint when the
thumb leaves); the thenar eminence and the slab to the palm (``finger`` "palm").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grav_design.grasp.validity_contacts import PALM_CONTACTS, grasp_hold_contacts
from grav_design.hand.names import FINGERS

#: Distance under which a hand part counts as touching, mm: the grasp validity check's touch
#: limit (issue 24; the automatic grasp closes each digit to within 1 mm).
DEFAULT_CONTACT_TOLERANCE_MM = 2.0


@dataclass(frozen=True)
class Contact:
    """One contact: ``finger`` (a finger name, or "palm"), ``part`` (segment name or "palm"),
    ``point`` (3,) m and ``normal`` (3,) unit, inward, object frame; ``gap`` m (negative =
    penetration)."""

    finger: str
    part: str
    point: np.ndarray
    normal: np.ndarray
    gap: float

    def to_dict(self) -> dict:
        return {
            "finger": self.finger,
            "part": self.part,
            "point_mm": [round(float(v) * 1000.0, 3) for v in self.point],
            "normal": [round(float(v), 6) for v in self.normal],
        }


def grasp_contacts(grasp, tolerance_mm: float = DEFAULT_CONTACT_TOLERANCE_MM) -> list[Contact]:
    """The contacts of a grasp (see the module doc), ordered by finger (FINGERS order) then palm.

    Parameters
    ----------
    grasp : Grasp with an object
    tolerance_mm : float
        Gap under which a capsule or the palm touches, mm.
    """
    held = grasp_hold_contacts(grasp, float(tolerance_mm) / 1000.0)
    out = [
        Contact(f, p.split(" ", 1)[-1], pt, n, float(g))
        for f, p, pt, n, g in zip(held.fingers, held.parts, held.points, held.normals, held.gaps)
    ]
    rank = {f: i for i, f in enumerate(FINGERS + ("palm",))}
    out.sort(key=lambda c: rank[c.finger])  # stable: the validity check's order within a finger
    return out


__all__ = ["DEFAULT_CONTACT_TOLERANCE_MM", "PALM_CONTACTS", "Contact", "grasp_contacts"]
