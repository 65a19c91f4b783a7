"""The checks of a simulation before anything is built: the step, elements, fingers, the grasp's
range of motion and penetration, the lattice size (with the refusal sentences), and the
lattice ranges of old GraV files, for :func:`grav_design.simulate.core.simulate`."""

from __future__ import annotations

import hashlib
import math
import threading
import weakref
from collections import OrderedDict
from typing import Iterable

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.cached import penetration_error_cached as penetration_error  # the checks/ disk cache
from grav_design.grav import utc_now
from grav_design.hand.model import Hand
from grav_design.hand.names import DOFS, ELEMENTS, FINGER_DOFS, FINGERS
from grav_design.simulate.problem import _EPS, MAX_STEP_DEG, _mesh_arrays, lattice_bounds

#: Largest joint lattice (configurations over all moving fingers) simulate() starts without
#: being told to: about 30 s and 3 GB with the fast backend (docs/simulation.md, bench_simulate).
MAX_CONFIGURATIONS = 20_000_000
#: Measured fast-backend rate (configurations per second) and memory per configuration (bytes)
#: used for the estimate in the refusal sentence (bench/bench_simulate.py, 2.5° row).
_RATE_PER_S = 625_000
_BYTES_PER_CONFIGURATION = 140


def restore_lattice_ranges(grav) -> list[str]:
    """Fill in ``metadata["fingers"][f]["lattice_range_deg"]`` of a GraV written before it was
    recorded, from its hand spec, grasp angles and ``rom_tolerance_deg`` as :func:`simulate`
    sets it, so that its volume's cells end at the range of motion (docs/simulation.md
    "Volume"). Returns the fingers filled in; a GraV without a readable hand spec or grasp
    angles is left as it is (its cells then end half a step beyond the outermost nodes)."""
    meta = grav.metadata
    fingers = meta.get("fingers")
    if not isinstance(fingers, dict):
        return []
    need = [f for f, v in fingers.items() if f in FINGER_DOFS and isinstance(v, dict) and "lattice_range_deg" not in v]
    if not need or not isinstance(meta.get("hand"), dict):
        return []
    grasp = meta.get("grasp") if isinstance(meta.get("grasp"), dict) else {}
    angles = grasp.get("angles_deg") if isinstance(grasp, dict) else None
    try:
        hand = Hand.from_dict(meta["hand"])
        if isinstance(angles, dict):
            q = np.radians([float(angles[d]) for d in DOFS])
        else:
            q = np.radians(np.asarray(angles, dtype=np.float64).reshape(len(DOFS)))
        tol = math.radians(float(meta.get("rom_tolerance_deg") or 0.0))
    except (GravError, KeyError, TypeError, ValueError):
        return []
    for f in need:
        sl = FINGER_DOFS[f]
        lo = np.minimum(hand.rom_min[sl] - tol, q[sl])
        hi = np.maximum(hand.rom_max[sl] + tol, q[sl])
        fingers[f]["lattice_range_deg"] = [np.degrees(lo).tolist(), np.degrees(hi).tolist()]
    meta.setdefault("history", []).append({"op": "restore_lattice_ranges", "fingers": need, "utc": utc_now()})
    grav.__dict__.pop("_volumes", None)
    return need


def check_grasp_in_rom(grasp, fingers: Iterable[str], rom_tolerance_deg: float = 0.0) -> None:
    """Refuse (one GravError sentence) a grasp whose angles of a moving finger lie outside the
    hand's range of motion (widened by the tolerance): its GraV would start from a pose the hand
    cannot take, e.g. a stiff-joint variant given the healthy hand's grasp. The sentence offers
    ``grav-design grasp --like`` (same wrist pose and angles, clipped into the range, re-closed)."""
    hand = grasp.hand
    q = np.asarray(grasp.angles, dtype=np.float64).reshape(-1)
    tol = math.radians(float(rom_tolerance_deg))
    for f in fingers:
        sl = FINGER_DOFS[f]
        for i in range(sl.start, sl.stop):
            lo, hi = hand.rom_min[i] - tol, hand.rom_max[i] + tol
            if lo - _EPS <= q[i] <= hi + _EPS:
                continue
            joint, axis = DOFS[i].split(":")
            name = getattr(hand, "name", None) or "this hand"
            raise GravError(
                f"the grasp's {joint} {axis} ({math.degrees(q[i]):.1f}°) is outside the range of motion of "
                f"{name} ({math.degrees(hand.rom_min[i]):.1f}° to {math.degrees(hand.rom_max[i]):.1f}°"
                f"{', with the tolerance' if tol > 0 else ''}), so its GraV would start from a pose this hand cannot "
                "take; make the grasp for this hand with 'grav-design grasp --like GRASP.json --hand HAND --out "
                "NEW.json' (the same wrist pose and angles, clipped into its range of motion and re-closed; "
                "grav_design.grasp.grasp_like), or allow it with --rom-tolerance."
            )


def estimate_configurations(
    grasp, fingers: Iterable[str], step_deg: float, rom_tolerance_deg: float = 0.0
) -> dict[str, int]:
    """Joint-lattice size per finger (configurations a complete flood fill may evaluate), from
    the ranges of motion alone: computed in microseconds, before anything is built."""
    hand = grasp.hand
    q = np.asarray(grasp.angles, dtype=np.float64).reshape(-1)
    step, tol = math.radians(float(step_deg)), math.radians(float(rom_tolerance_deg))
    out = {}
    for f in fingers:
        sl = FINGER_DOFS[f]
        lower, upper = lattice_bounds(q[sl], hand.rom_min[sl] - tol, hand.rom_max[sl] + tol, step)
        out[f] = int(np.prod((upper - lower + 1).astype(np.float64)))  # float: 0.01° overflows int64
    return out


def check_lattice_size(
    grasp,
    fingers: Iterable[str],
    step_deg: float,
    rom_tolerance_deg: float = 0.0,
    max_configurations: int | None = MAX_CONFIGURATIONS,
    flag: str = "--max-configurations",
) -> int:
    """The total lattice size; GravError with the estimate and the way to allow it when it is
    above ``max_configurations`` (None: no limit)."""
    sizes = estimate_configurations(grasp, fingers, step_deg, rom_tolerance_deg)
    total = sum(sizes.values())
    if max_configurations is not None and total > max_configurations:
        secs = total / _RATE_PER_S
        when = (
            f"{secs / 60:.0f} min"
            if secs < 2 * 3600
            else f"{secs / 3600:.0f} h"
            if secs < 3 * 86400
            else f"{secs / 86400:.0f} days"
            if secs < 365 * 86400
            else f"{secs / 86400 / 365:.2g} years"
        )
        mem = total * _BYTES_PER_CONFIGURATION
        size = f"{mem / 1e9:.3g} GB" if mem < 1e15 else f"{mem / 1e12:.3g} TB"
        raise GravError(
            f"a {float(step_deg):g}° step gives a joint lattice of about {total:.3g} configurations over "
            f"{len(sizes)} finger{'s' if len(sizes) != 1 else ''} (about {when} and {size} with the fast backend), more than the "
            f"limit of {max_configurations:,}; use a coarser step (5° is the default) or allow it with {flag} {int(total) + 1}."
        )
    return int(total)


#: settings): key -> (weak refs to the hand and the object, answer); at most this many
_PENETRATION_MEMO: "OrderedDict[tuple, tuple]" = OrderedDict()
_PENETRATION_MEMO_SIZE = 16
_PENETRATION_LOCK = threading.Lock()


def _grasp_penetration(hand, obj, wrist: np.ndarray, angles: np.ndarray, tol_m: float, hint: str) -> str | None:
    """:func:`grav_design.grasp.core.penetration_error` of the grasp pose, remembered for the
    same hand and object objects, the same mesh arrays (by content), wrist pose, angles and
    tolerance, so that a repeated simulation of one grasp checks it once."""
    try:
        refs = (weakref.ref(hand), weakref.ref(obj))
        v = np.ascontiguousarray(_mesh_arrays(obj)[0], dtype=np.float64)
        f = np.ascontiguousarray(_mesh_arrays(obj)[1], dtype=np.int64)
    except (TypeError, AttributeError):  # not weak-referenceable, or no mesh arrays: no memo
        return penetration_error(hand, obj, wrist, angles, tol_m=tol_m, hint=hint)
    mesh = hashlib.blake2b(v.tobytes() + f.tobytes(), digest_size=16).digest()
    key = (
        id(hand),
        id(obj),
        mesh,
        np.asarray(wrist, dtype=np.float64).tobytes(),
        np.asarray(angles, dtype=np.float64).tobytes(),
        float(tol_m),
        hint,
    )
    with _PENETRATION_LOCK:
        hit = _PENETRATION_MEMO.get(key)
        if hit is not None and hit[0]() is hand and hit[1]() is obj:
            _PENETRATION_MEMO.move_to_end(key)
            return hit[2]
    msg = penetration_error(hand, obj, wrist, angles, tol_m, hint)
    with _PENETRATION_LOCK:
        _PENETRATION_MEMO[key] = (*refs, msg)
        while len(_PENETRATION_MEMO) > _PENETRATION_MEMO_SIZE:
            _PENETRATION_MEMO.popitem(last=False)
    return msg


def _check_step(step_deg: float) -> float:
    try:
        s = float(step_deg)
    except (TypeError, ValueError):
        raise GravError(f"the step must be a number of degrees, got '{step_deg}'.") from None
    if not math.isfinite(s) or s <= 0 or s > MAX_STEP_DEG:
        raise GravError(f"the step must be more than 0° and at most {MAX_STEP_DEG:g}°, got {step_deg}°.")
    return s


def _check_elements(elements: Iterable[str]) -> tuple[str, ...]:
    if isinstance(elements, str):
        elements = [e.strip() for e in elements.split(",") if e.strip()]
    out = tuple(dict.fromkeys(str(e) for e in elements))
    if not out:
        raise GravError(f"give at least one interaction element ({', '.join(ELEMENTS)}).")
    for e in out:
        if e not in ELEMENTS:
            raise GravError(f"unknown interaction element '{e}'; elements are {', '.join(ELEMENTS)}.")
    return out


def _check_fingers(grasp, fingers) -> tuple[str, ...]:
    if fingers is None:
        free = tuple(getattr(grasp, "free_fingers", ()) or ())
        if not free:
            raise GravError(
                "the grasp has no free finger to simulate; name the fingers to move (e.g. --fingers index,thumb)."
            )
        return tuple(f for f in FINGERS if f in free)
    return finger_names(fingers)


def finger_names(fingers) -> tuple[str, ...]:
    """The fingers named (a list or a comma-separated string), in hand order; an empty list or
    an unknown name is refused with one sentence. Needs no grasp: the CLI checks ``--fingers``
    with it before building one."""
    if isinstance(fingers, str):
        fingers = [f.strip() for f in fingers.split(",") if f.strip()]
    fingers = list(fingers)
    if not fingers:
        raise GravError("the list of fingers to simulate is empty.")
    for f in fingers:
        if f not in FINGERS:
            raise GravError(f"unknown finger '{f}'; fingers are {', '.join(FINGERS)}.")
    return tuple(f for f in FINGERS if f in set(fingers))
