"""The palm slab cupped by the palm arch (docs/hand.md "Palm arch"; issue 25 item 1).

The ring and little chains turn about their CMC points as their MCPs flex
(:meth:`Hand.palm_arch_rotation`); :func:`arched_palm` turns the slab's ring and little MCP
vertices (palmar and dorsal) with them, so the palm's ulnar border follows the 4th / 5th
metacarpals: ``v' = C + Rc·(v − C)``, the same rotation as the finger's base joint.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable

import numpy as np

from grav_design.hand.names import FINGER_DOFS, N_DOFS

#: Row of each arched finger's MCP vertex in the slab outline (wrist radial, wrist ulnar,
#: little, ring, middle, index); the dorsal copy is 6 rows further.
_OUTLINE_ROW = {"little": 2, "ring": 3}


def arched_palm_vertices(hand, angles, fingers: Iterable[str] = ("ring", "little")) -> np.ndarray:
    """(12, 3) slab vertices, metres, hand frame, at the (21,) ``angles`` (radians): the MCP
    vertices of ``fingers`` (those with a palm arch) turned with their metacarpals, the rest as
    :attr:`Hand.palm.vertices`. Off the arch (MCP flexion <= the relaxed pose's) equal to them."""
    v = np.array(hand.palm.vertices, dtype=np.float64)
    q = np.asarray(angles, dtype=np.float64).reshape(N_DOFS)
    for f in fingers:
        row = _OUTLINE_ROW.get(f)
        if row is None or f not in hand.palm_arch:
            continue
        cmc, rot = hand.palm_arch_rotation(f, q[FINGER_DOFS[f].start])
        for i in (row, row + 6):
            v[i] = cmc + rot[0] @ (v[i] - cmc)
    v.setflags(write=False)
    return v


def arched_palm(hand, angles, fingers: Iterable[str] = ("ring", "little")):
    """The hand's :class:`Palm` with :func:`arched_palm_vertices` (thenar and thickness kept);
    ``hand.palm`` itself when nothing moves or the palm is not a plain dataclass."""
    palm: Any = hand.palm
    plain = dataclasses.is_dataclass(hand.palm) and not isinstance(hand.palm, type)
    if not plain or not getattr(hand, "palm_arch", None):
        return palm
    v = arched_palm_vertices(hand, angles, fingers)
    if np.array_equal(v, palm.vertices):
        return palm
    return dataclasses.replace(palm, vertices=v)


def posed_palm(hand, angles):
    """The palm at a pose, for any object with the hand's geometry API: cupped by the palm arch
    (:func:`arched_palm`) for a hand that has one, else ``hand.palm`` (None without a palm)."""
    palm = getattr(hand, "palm", None)
    if palm is None or not callable(getattr(hand, "palm_arch_rotation", None)):
        return palm
    return arched_palm(hand, np.asarray(angles, dtype=np.float64).reshape(N_DOFS))
