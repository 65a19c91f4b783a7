"""Finger co-movement (kinematic enslaving): when one digit moves, its neighbours move along.

Model (see ``docs/comovement.md``)
----------------------------------
``E`` is a 5 x 5 matrix (rows: the digit that moves on purpose, columns: the digit that moves
along; FINGERS order, zero diagonal). When digit ``f`` changes its flexion angles by ``dq_f``
(three flexion DOFs per digit: finger MCP, PIP, DIP; thumb CMC, MCP, IP), a free digit ``g``
changes the flexion of its corresponding joint ``k`` by

    dq_g[k] = sum_f E[f, g] * dq_f[k] * range_g[k] / range_f[k]

(the individuation measurements are normalised to each digit's own range of motion, so the
range ratio turns "fraction of f's range" into "fraction of g's range"). Abduction is not
co-moved. A co-movement whose total ``sum_k |dq_g[k]|`` stays below the enslaving threshold
(5 degrees, van den Noort et al. 2016) counts as no movement. The result is clipped to g's
range of motion; collisions are checked by the caller (the layout uses g's own GraV).

Presets
-------
``none``       E = 0.
``typical``    individuation indices measured while the hand grasps (SoloFinger, Sharma et al.
               2021: thumb 0.98, index 0.97, middle 0.96, ring 0.95, little 0.96).
``free-hand``  individuation indices of the free hand (Häger-Ross & Schieber 2000 [R29]:
               thumb 0.983, index 0.982, middle 0.937, ring 0.907, little 0.943).

Derivation of E from an individuation index ``I_f`` (the only per-digit number both sources
give): ``1 - I_f`` is the mean normalised movement of the four other digits when ``f`` moves, so
``f`` drags ``4 (1 - I_f)`` in total; that total goes to ``f``'s neighbours in the chain
thumb - index - middle - ring - little, split equally (an edge digit gives all of it to its
one neighbour), because enslaving is largest between neighbours (Zatsiorsky et al. 2000 [R31]).
A hand spec may also give ``comovement`` as ``{"index": {"middle": 0.1, ...}, ...}`` (entries
in [0, 1], missing ones 0).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.names import DOFS, FINGERS

#: Individuation index per digit (FINGERS order) of each source.
INDIVIDUATION: dict[str, tuple[float, ...]] = {
    "typical": (0.98, 0.97, 0.96, 0.95, 0.96),  # SoloFinger (Sharma et al., CHI 2021), Section 5.2.1
    "free-hand": (0.983, 0.982, 0.937, 0.907, 0.943),  # Häger-Ross & Schieber 2000 [R29], Table 1
}
SOURCES: dict[str, str] = {
    "none": "no co-movement",
    "typical": "individuation indices while grasping, SoloFinger (Sharma et al., CHI 2021)",
    "free-hand": "individuation indices of the free hand, Häger-Ross & Schieber 2000 [R29]",
}
PRESETS: tuple[str, ...] = ("none", "typical", "free-hand")
#: Enslaving threshold, degrees (sum of the three flexion changes; van den Noort et al. 2016).
THRESHOLD_DEG = 5.0
#: The three flexion DOFs of each digit, proximal to distal (thumb: CMC, MCP, IP).
FLEXION_DOFS: dict[str, tuple[int, int, int]] = {
    "thumb": (DOFS.index("thumb_CMC:flexion"), DOFS.index("thumb_MCP:flexion"), DOFS.index("thumb_IP:flexion")),
    **{f: tuple(DOFS.index(f"{f}_{j}:flexion") for j in ("MCP", "PIP", "DIP")) for f in FINGERS[1:]},  # type: ignore[misc]
}


def matrix_from_individuation(index: tuple[float, ...]) -> np.ndarray:
    """E (5, 5) from one individuation index per digit (see the module docstring)."""
    E = np.zeros((5, 5))
    for f in range(5):
        nbrs = [g for g in (f - 1, f + 1) if 0 <= g < 5]
        total = 4.0 * (1.0 - float(index[f]))
        for g in nbrs:
            E[f, g] = total / len(nbrs)
    return E


def comovement_matrix(value: Any) -> np.ndarray:
    """The matrix E (5, 5) of a preset name or a ``{finger: {finger: fraction}}`` dict.

    Raises GravError (one sentence) for an unknown preset, an unknown finger, a digit paired
    with itself, or a value outside [0, 1].
    """
    if value is None:
        value = "typical"
    if isinstance(value, str):
        if value == "none":
            return np.zeros((5, 5))
        if value in INDIVIDUATION:
            return matrix_from_individuation(INDIVIDUATION[value])
        raise GravError(
            f"unknown co-movement preset '{value}'; use {', '.join(PRESETS)} or a "
            "{finger: {finger: fraction}} table."
        )
    if isinstance(value, np.ndarray):
        E = np.asarray(value, dtype=np.float64)
        if E.shape != (5, 5) or not np.all(np.isfinite(E)) or E.min() < 0 or E.max() > 1:
            raise GravError("a co-movement matrix must be 5 x 5 with every value in [0, 1].")
        out = E.copy()
        np.fill_diagonal(out, 0.0)
        return out
    if not isinstance(value, Mapping):
        raise GravError(
            f"the co-movement must be a preset ({', '.join(PRESETS)}) or a {{finger: {{finger: fraction}}}} "
            f"table, got a {type(value).__name__}."
        )
    E = np.zeros((5, 5))
    for f, row in value.items():
        if f not in FINGERS:
            raise GravError(f"unknown finger '{f}' in the co-movement table; fingers are {', '.join(FINGERS)}.")
        if not isinstance(row, Mapping):
            raise GravError(f"the co-movement of the {f} must be a {{finger: fraction}} table.")
        for g, v in row.items():
            if g not in FINGERS:
                raise GravError(f"unknown finger '{g}' in the co-movement table; fingers are {', '.join(FINGERS)}.")
            if g == f:
                raise GravError(f"the co-movement table pairs the {f} with itself; give only the other digits.")
            try:
                x = float(v)
            except (TypeError, ValueError):
                raise GravError(f"the co-movement {f} -> {g} must be a number in [0, 1].") from None
            if not (math.isfinite(x) and 0.0 <= x <= 1.0):
                raise GravError(f"the co-movement {f} -> {g} must lie in [0, 1], got {x:g}.")
            E[FINGERS.index(f), FINGERS.index(g)] = x
    return E


def describe(value: Any) -> dict[str, Any]:
    """JSON-ready description: preset name (or "custom"), source sentence, matrix by name."""
    E = comovement_matrix(value)
    name = value if isinstance(value, str) else "custom"
    return {
        "preset": name,
        "source": SOURCES.get(name, "a table given in the hand spec"),
        "threshold_deg": THRESHOLD_DEG,
        "matrix": {
            f: {g: round(float(E[i, j]), 6) for j, g in enumerate(FINGERS) if E[i, j] > 0}
            for i, f in enumerate(FINGERS)
            if E[i].any()
        },
    }


def comoved_angles(
    E: np.ndarray,
    q0: np.ndarray,
    q: np.ndarray,
    rom_min: np.ndarray,
    rom_max: np.ndarray,
    free: tuple[str, ...] | list[str],
    moving: tuple[str, ...] | list[str],
    threshold_deg: float = THRESHOLD_DEG,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Co-moved angles of every free digit that does not move on purpose.

    Parameters
    ----------
    E : (5, 5) co-movement matrix
    q0 : (21,) grasp-pose angles, radians
    q : (N, 21) configurations (the ``moving`` digits changed on purpose), radians
    rom_min, rom_max : (21,) radians
    free : digits that may move along (grasping digits stay on the object)
    moving : digits that move on purpose in ``q``
    threshold_deg : co-movement below this total flexion change counts as none

    Returns
    -------
    dict g -> (angles (N, 21) with g's flexion co-moved and clipped to its RoM, moved (N,) bool)
        for every free, not-moving digit with a non-zero column in E.
    """
    q = np.asarray(q, dtype=np.float64).reshape(-1, len(DOFS))
    q0 = np.asarray(q0, dtype=np.float64).reshape(len(DOFS))
    rng = np.maximum(np.asarray(rom_max, float) - np.asarray(rom_min, float), 1e-9)
    out = {}
    for g in FINGERS:
        if g not in free or g in moving:
            continue
        gi = FINGERS.index(g)
        dq = np.zeros((len(q), 3))
        for f in moving:
            e = float(E[FINGERS.index(f), gi])
            if e <= 0:
                continue
            fd, gd = np.asarray(FLEXION_DOFS[f]), np.asarray(FLEXION_DOFS[g])
            dq += e * (q[:, fd] - q0[fd]) * (rng[gd] / rng[fd])
        if not np.any(dq):
            continue
        gd = np.asarray(FLEXION_DOFS[g])
        a = np.repeat(q0[None], len(q), axis=0)
        a[:, gd] = np.clip(q0[gd] + dq, np.asarray(rom_min)[gd], np.asarray(rom_max)[gd])
        moved = np.degrees(np.abs(a[:, gd] - q0[gd]).sum(axis=1)) > threshold_deg
        a[~moved] = q0
        out[g] = (a, moved)
    return out
