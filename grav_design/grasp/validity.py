"""The one validity check of a grasp: is it a grasp a person makes, and does it hold?

Every check is one number against one limit (docs/grasps.md "Validity"):

``penetration``
    deepest penetration of any hand part into the object, mm (the finger and thumb capsules
    including the thumb metacarpal, the thenar eminence, the palm slab) <= 2 mm.
``overlap``
    deepest overlap between two different digits, or between a digit and the palm (slab or
    thenar), mm <= 2 mm. Not counted: the knuckle region, where the skin model joins the base
    segments of neighbouring digits (the first :attr:`ValidityLimits.knuckle_mm` of every finger
    proximal phalanx and of the thumb metacarpal), segments attached to the palm against the
    palm, and the thumb metacarpal against the thenar it lies in.
``touch_<digit>``
    for every grasping digit, the distance of the part its Feix type names, mm <= 2 mm: the
    **pad** (the last segment, not its nail side) for pad opposition and for the thumb of side
    opposition; the **side** or palmar face of any phalanx (not its back) for the other digits of
    side opposition and for palm opposition. A segment that comes close with its back (the
    nail or knuckle side, the direction to the object within 60 degrees of the segment's dorsal
    axis) counts one segment radius farther.
``palm``
    palm opposition only: the distance of the **palm proper** (the slab over metacarpals 2-5,
    not the thumb's metacarpal or the thenar) to the object, mm <= 5 mm; ``detail`` gives the
    thenar's distance beside it.
``joints``
    the largest excursion of a joint angle beyond the hand's range of motion, degrees <= 0.
``joint_band``
    anatomical joint model only: the largest excursion beyond its bands (DIP-PIP coupling
    ``|DIP - k PIP| <= tol``, MCP abduction narrowing with flexion, neighbour spread;
    docs/hand.md "Joint models"), degrees <= 0.
``holds``
    the load factor: the largest multiple of the object's weight the contacts hold against
    gravity along each of +x, -x, +y, -y, +z, -z of the object frame (the smallest of the six),
    >= 1. Types that hang the object from one side (:data:`HANGING_TYPES`: the hook) are
    checked only in their hanging direction. Contacts: every hand part within the touch limit
    (2 mm) or penetrating; one per capsule (at the surface point nearest its axis, pushing
    along the direction from the axis to it), up to four on the palm slab's palmar face (with
    the palm's normal), soft-finger (patch) contacts (friction ``mu``, torsion up to ``mu x 4 mm x
    normal force``) with at most ``max_force_n`` each; the six directions are one program
    (:mod:`solvers.grasp_wrench`): a linear program on cones inscribed in the soft-finger cones
    when that proves the grip holds (its value, a lower bound, is reported), else the exact
    second-order-cone program, which decides. The mass is ``mass_g``, else the published mass of a YCB scan,
    else volume x density (:mod:`grav_design.objects.mass`); the centre of mass from the mesh.

:func:`check_grasp` returns a :class:`Validity`; ``validity.ok`` is True when every check passes.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.contact import _seg_seg, collider_for
from grav_design.grasp.templates import TEMPLATES, get_template
from grav_design.grasp.validity_contacts import PALM_CONTACTS, hand_geometry, hold_contacts
from grav_design.hand import anthropometry as A
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS, JOINTS
from grav_design.io.userfile import number_field, typed_field
from grav_design.objects.mass import DEFAULT_DENSITY_G_CM3, MassProperties, mass_properties
from solvers import grasp_wrench as gw

#: Friction coefficient of the check: skin on common materials (docs/grasps.md "Validity").
DEFAULT_MU = 0.8
#: Largest normal force per contact, newtons.
DEFAULT_MAX_FORCE_N = 20.0
GRAVITY_M_S2 = 9.81
#: Feix numbers of the types that hang the object from one side, with the hanging direction in
#: the hand frame (the direction gravity pulls the object): the hook (15) holds a handle in the
#: curl of the fingers, the load pulling it distally into the curl.
HANGING_TYPES: dict[int, tuple[float, float, float]] = {15: (0.0, 0.0, 1.0)}
#: The six gravity directions of the check, object frame.
DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}
#: A contact direction within this angle of a segment's dorsal axis is its back (nail, knuckle).
BACK_ANGLE_DEG = 60.0
#: Directions (on the sphere of tangential force and torsion) spanning the linear program's
#: inscribed soft-finger cone (its polytope holds the ball of radius 0.971).
LP_GENERATORS = 128
#: Joint angles within this of a limit count as inside it, degrees (half the 0.1 degree the
#: sentences print).
JOINT_TOL_DEG = 0.05

_BASE_JOINT = {
    "metacarpal": "CMC",
    "proximal": "MCP",
    "middle": "PIP",
    "distal": "DIP",
}
_THUMB_BASE = {"metacarpal": "CMC", "proximal": "MCP", "distal": "IP"}
_ORDER = {"penetration": 0, "palm": 1, "touch": 2, "overlap": 3, "joints": 4, "joint_band": 4, "holds": 5}


@dataclass(frozen=True)
class ValidityLimits:
    """The limits of the check (mm, degrees, load factor); docs/grasps.md "Validity"."""

    penetration_mm: float = 2.0
    overlap_mm: float = 2.0
    touch_mm: float = 2.0
    palm_mm: float = 5.0
    joint_deg: float = 0.0
    load_factor: float = 1.0
    knuckle_mm: float = 15.0
    soft_torsion_mm: float = 4.0


@dataclass(frozen=True)
class Check:
    """One number against one limit. ``ok`` is ``value <= limit`` (``value >= limit`` for
    ``holds``)."""

    name: str
    value: float
    limit: float
    ok: bool
    unit: str
    detail: str = ""

    def phrase(self) -> str:
        """The check in words with its number, e.g. ``the palm proper is 14.2 mm from the object
        (limit 5 mm)``."""
        v, lim = self.value, self.limit
        if self.name == "penetration":
            return f"{self.detail or 'the hand'} penetrates the object by {v:.1f} mm (limit {lim:g} mm)"
        if self.name == "overlap":
            return f"{self.detail or 'two digits'} overlap by {v:.1f} mm (limit {lim:g} mm)"
        if self.name == "palm":
            return f"the palm proper is {v:.1f} mm from the object (limit {lim:g} mm)"
        if self.name.startswith("touch_"):
            return f"{self.detail or 'the ' + self.name[6:]} is {v:.1f} mm from the object (limit {lim:g} mm)"
        if self.name == "joints":
            return f"{self.detail or 'a joint'} is {v:.1f} deg outside its range of motion"
        if self.name == "joint_band":
            return f"{self.detail or 'a joint'} is {v:.1f} deg outside the joint model's band"
        if self.name == "holds":
            return f"the grip holds {v:.2f} times the object's weight {self.detail} (it must hold {lim:g})"
        return f"{self.name} is {v:g} {self.unit} (limit {lim:g})"

    def to_dict(self) -> dict[str, Any]:
        return {
            "value": round(float(self.value), 4),
            "limit": float(self.limit),
            "ok": bool(self.ok),
            "unit": self.unit,
            "detail": self.detail,
        }


@dataclass(frozen=True)
class Validity:
    """The outcome of :func:`check_grasp`: ``checks`` by name; see the module doc."""

    checks: dict[str, Check]
    mass_g: float | None = None
    mass_source: str | None = None
    mu: float = DEFAULT_MU
    max_force_n: float = DEFAULT_MAX_FORCE_N
    directions: tuple[str, ...] = ()
    per_direction: dict[str, float] = field(default_factory=dict)
    #: how the load factor was found: "lp" (a lower bound that proves the grip holds), "socp"
    #: (the exact cones), "none" (no contact)
    equilibrium: str = "socp"
    #: the contacts of the equilibrium: ``{"part", "point_mm", "normal"}`` (object frame, inward)
    contacts: tuple[dict[str, Any], ...] = ()

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks.values())

    @property
    def load_factor(self) -> float:
        """Grip quality: how many times the weight the grip holds (0 when nothing holds)."""
        c = self.checks.get("holds")
        return 0.0 if c is None else float(c.value)

    def failed(self) -> list[Check]:
        """The failed checks, worst first (geometry before holding; then by how far off)."""

        def key(c: Check):
            group = _ORDER.get("touch" if c.name.startswith("touch_") else c.name, 6)
            if c.name == "holds":
                excess = (c.limit - c.value) / max(c.limit, 1e-9)
            else:
                excess = (c.value - c.limit) / max(c.limit, 1.0)
            return (group, -excess)

        return sorted((c for c in self.checks.values() if not c.ok), key=key)

    def sentence(self) -> str:
        """One sentence naming the worst failed check and its number (empty when valid)."""
        bad = self.failed()
        if not bad:
            return ""
        more = f" ({len(bad) - 1} more check{'s' if len(bad) > 2 else ''} failed)" if len(bad) > 1 else ""
        return bad[0].phrase() + more

    def to_dict(self) -> dict[str, Any]:
        """``{"ok", "checks": {name: {"value", "limit", "ok", "unit", "detail"}}, "load_factor",
        "failed", "sentence", "mass_g", "mass_source", "mu", "max_force_n", "directions",
        "load_factor_by_direction"}``."""
        return {
            "ok": self.ok,
            "checks": {k: c.to_dict() for k, c in self.checks.items()},
            "load_factor": round(self.load_factor, 4),
            "failed": [c.name for c in self.failed()],
            "sentence": self.sentence(),
            "mass_g": None if self.mass_g is None else round(self.mass_g, 3),
            "mass_source": self.mass_source,
            "mu": self.mu,
            "max_force_n": self.max_force_n,
            "directions": list(self.directions),
            "load_factor_by_direction": {k: round(v, 4) for k, v in self.per_direction.items()},
            "equilibrium": self.equilibrium,
            "contacts": [dict(c) for c in self.contacts],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Validity":
        """Inverse of :meth:`to_dict` (as stored in a grasp file); a field of the wrong type is
        one sentence naming it and the type expected."""
        if not isinstance(d, dict) or not isinstance(d.get("checks"), dict):
            raise GravError("a grasp file's 'validity' must be an object with 'checks'.")
        w = "the grasp file's 'validity"
        checks = {}
        for k, c in d["checks"].items():
            if not isinstance(c, dict) or not {"value", "limit", "ok"} <= set(c):
                raise GravError(f"the validity check '{k}' in the grasp file needs 'value', 'limit' and 'ok'.")
            checks[str(k)] = Check(
                str(k),
                number_field(c["value"], f"{w}.checks.{k}.value'"),
                number_field(c["limit"], f"{w}.checks.{k}.limit'"),
                typed_field(c["ok"], bool, f"{w}.checks.{k}.ok'", "true or false"),
                typed_field(c.get("unit", ""), str, f"{w}.checks.{k}.unit'", "a string"),
                typed_field(c.get("detail", ""), str, f"{w}.checks.{k}.detail'", "a string"),
            )
        mass = d.get("mass_g")
        directions = typed_field(d.get("directions", []), list, f"{w}.directions'", "a list of strings")
        per_direction = typed_field(
            d.get("load_factor_by_direction") or {}, dict, f"{w}.load_factor_by_direction'", "an object of numbers"
        )
        contacts = typed_field(d.get("contacts") or [], list, f"{w}.contacts'", "a list of objects")
        mass_source = d.get("mass_source")
        return cls(
            checks,
            None if mass is None else number_field(mass, f"{w}.mass_g'"),
            None if mass_source is None else typed_field(mass_source, str, f"{w}.mass_source'", "a string"),
            number_field(d.get("mu", DEFAULT_MU), f"{w}.mu'"),
            number_field(d.get("max_force_n", DEFAULT_MAX_FORCE_N), f"{w}.max_force_n'"),
            tuple(typed_field(x, str, f"{w}.directions'", "a list of strings") for x in directions),
            {str(k): number_field(v, f"{w}.load_factor_by_direction.{k}'") for k, v in per_direction.items()},
            typed_field(d.get("equilibrium", "socp"), str, f"{w}.equilibrium'", "a string"),
            tuple(dict(c) for c in contacts if isinstance(c, dict)),
        )


# ---------------------------------------------------------------------------- the type
def _template_of(grasp):
    name = getattr(grasp, "template", None)
    if not name:
        return None
    try:
        return get_template(name)
    except GravError:
        return TEMPLATES.get(str(name))


def named_part(tpl, finger: str) -> str:
    """``"pad"`` or ``"side"`` (any phalanx, not its back) for a grasping digit of a type."""
    if tpl is None:
        return "side"
    if tpl.opposition == "pad":
        return "pad"
    if tpl.opposition == "side":
        if finger == "thumb":
            return "pad"
        if tpl.feix_number == 20 and finger == "index":  # writing tripod: the index pad presses
            return "pad"
        return "side"
    return "side"


# ---------------------------------------------------------------------------- geometry
def _segment_rotations(hand, angles, caps, pose) -> np.ndarray:
    """(S, 3, 3) object-frame rotation of each capsule's segment (columns x, y (dorsal), z)."""
    _, rot = hand.fk_frames(np.asarray(angles, dtype=float)[None])
    rot = rot[0]
    out = np.empty((len(caps.finger), 3, 3))
    for i, (f, s) in enumerate(zip(caps.finger, caps.segment)):
        base = (_THUMB_BASE if f == "thumb" else _BASE_JOINT)[str(s)]
        out[i] = pose[:3, :3] @ rot[JOINTS.index(f"{f}_{base}")]
    return out


def _polytope(palm):
    """(planes (k, 4) as n.x <= d, hull triangles (m, 3, 3)) of the palm slab, hand frame."""
    hull = palm.mesh
    n = np.asarray(hull.face_normals, dtype=float)
    d = np.einsum("ij,ij->i", n, np.asarray(hull.triangles_center, dtype=float))
    return np.c_[n, d], np.asarray(hull.triangles, dtype=float)


def _points_polytope_sd(pts, planes, tris) -> np.ndarray:
    """Exact signed distance of points (n, 3) to a convex polytope (negative inside)."""
    import trimesh

    s = pts @ planes[:, :3].T - planes[:, 3]
    out = s.max(axis=1)
    outside = out > 0
    if outside.any():
        p = pts[outside]
        best = np.full(len(p), np.inf)
        for t in tris:
            q = trimesh.triangles.closest_point(np.repeat(t[None], len(p), axis=0), p)
            best = np.minimum(best, np.linalg.norm(q - p, axis=1))
        out[outside] = best
    return out


def _clip(a, b, skip_m):
    """The segment a-b without its first ``skip_m`` (the knuckle region)."""
    d = b - a
    length = float(np.linalg.norm(d))
    if skip_m <= 0 or length < 1e-12:
        return a, b
    t = min(1.0, skip_m / length)
    return a + t * d, b


def digit_pair_gaps(hand, Q, knuckle_m: float = ValidityLimits.knuckle_mm / 1000.0, caps=None):
    """(N, P) surface gaps (m, negative = overlap) between the capsules of different digits for
    angles Q (N, 21), the knuckle region (the first ``knuckle_m`` of every base segment) left
    out, and the (P,) pairs (i, j) of capsule indices; hand frame, as the ``overlap`` check.
    ``caps``: ``hand.capsules(Q)`` when the caller has it."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    caps = hand.capsules(Q) if caps is None else caps
    a, b = caps.a, caps.b
    r = np.asarray(caps.radius, dtype=float)
    base = np.array(
        [(str(s) == "metacarpal") or (f != "thumb" and str(s) == "proximal") for f, s in zip(caps.finger, caps.segment)]
    )
    d = b - a
    length = np.linalg.norm(d, axis=2)
    t = np.where(base[None], np.minimum(1.0, knuckle_m / np.maximum(length, 1e-12)), 0.0)
    a = a + t[..., None] * d
    ii, jj = np.triu_indices(len(r), 1)
    keep = caps.finger[ii] != caps.finger[jj]
    ii, jj = ii[keep], jj[keep]
    n, p = len(Q), len(ii)
    dist = _seg_seg(a[:, ii].reshape(-1, 3), b[:, ii].reshape(-1, 3), a[:, jj].reshape(-1, 3), b[:, jj].reshape(-1, 3))
    return dist.reshape(n, p) - (r[ii] + r[jj])[None], np.stack([ii, jj], axis=1)


def _self_overlap(palm, caps, limits) -> tuple[float, str]:
    """Deepest overlap (m, >= 0) between different digits or a digit and the palm (``palm``: the
    slab at the pose, arched), with a label."""
    a, b, r = caps.a[0], caps.b[0], np.asarray(caps.radius, dtype=float)
    fingers, segs = caps.finger, caps.segment
    base = np.array(
        [(str(s) == "metacarpal") or (f != "thumb" and str(s) == "proximal") for f, s in zip(fingers, segs)]
    )
    knuckle = limits.knuckle_mm / 1000.0
    worst, label = 0.0, ""
    clipped = [_clip(a[i], b[i], knuckle if base[i] else 0.0) for i in range(len(a))]
    aa = np.array([c[0] for c in clipped]).reshape(-1, 3)
    bb = np.array([c[1] for c in clipped]).reshape(-1, 3)
    ii, jj = np.triu_indices(len(a), 1)
    diff = fingers[ii] != fingers[jj]
    ii, jj = ii[diff], jj[diff]
    if len(ii):
        d = _seg_seg(aa[ii], bb[ii], aa[jj], bb[jj]) - r[ii] - r[jj]
        k = int(np.argmin(d))
        if -d[k] > worst:
            worst, label = float(-d[k]), f"the {fingers[ii[k]]} and the {fingers[jj[k]]}"
    # digits against the palm slab and the thenar (not the segments attached to the palm)
    attached = caps.attached_to_palm if caps.attached_to_palm is not None else base
    planes, tris = _polytope(palm)
    for i in np.flatnonzero(~np.asarray(attached, dtype=bool)):
        length = float(np.linalg.norm(b[i] - a[i]))
        n = max(2, int(math.ceil(length / 0.001)) + 1)
        pts = a[i][None] + np.linspace(0.0, 1.0, n)[:, None] * (b[i] - a[i])[None]
        sd = _points_polytope_sd(pts, planes, tris) - r[i]
        if -sd.min() > worst:
            worst, label = float(-sd.min()), f"the {fingers[i]} {segs[i]} segment and the palm"
        if palm.thenar_a is not None and palm.thenar_radius_m > 0 and fingers[i] != "thumb":
            dt = _seg_seg(a[i][None], b[i][None], np.asarray(palm.thenar_a)[None], np.asarray(palm.thenar_b)[None])[
                0
            ] - (r[i] + palm.thenar_radius_m)
            if -dt > worst:
                worst, label = float(-dt), f"the {fingers[i]} {segs[i]} segment and the thenar"
    return worst, label


def _joint_excess(hand, q) -> tuple[tuple[float, str], tuple[float, str] | None]:
    """(RoM excess rad, dof) and, for the anatomical model, (band excess rad, what)."""
    lo, hi = np.asarray(hand.rom_min), np.asarray(hand.rom_max)
    ex = np.maximum(lo - q, q - hi)
    ex = np.where(np.asarray(hand.locked, dtype=bool), 0.0, ex)  # locked DOFs sit at their value
    k = int(np.argmax(ex))
    rom = (max(float(ex[k]), 0.0), DOFS[k])
    if hand.joint_model != "anatomical":
        return rom, None
    worst, what = 0.0, ""
    full = math.radians(A.MCP_ABDUCTION_FULL_FLEXION_DEG)
    g90 = float(A.MCP_ABDUCTION_FRACTION_AT_FULL_FLEXION)
    radial = {"index": 1.0, "middle": 1.0, "ring": -1.0, "little": -1.0}
    for f in FINGERS[1:]:
        i0 = FINGER_DOFS[f].start
        if not (hand.locked[i0 + 2] or hand.locked[i0 + 3]):
            e = abs(q[i0 + 3] - hand.dip_pip_ratio * q[i0 + 2]) - hand.dip_pip_tolerance
            if e > worst:
                worst, what = float(e), f"the {f}'s DIP-PIP coupling"
        g = 1.0 - (1.0 - g90) * min(max(q[i0] / full, 0.0), 1.0)
        e = max(g * lo[i0 + 1] - q[i0 + 1], q[i0 + 1] - g * hi[i0 + 1])
        if e > worst and not hand.locked[i0 + 1]:
            worst, what = float(e), f"the {f}'s MCP abduction (narrowed by its flexion)"
    for (ra, ul), lim in A.NEIGHBOUR_MAX_SPREAD_DEG.items():
        sa = radial[ra] * q[FINGER_DOFS[ra].start + 1]
        su = radial[ul] * q[FINGER_DOFS[ul].start + 1]
        e = (sa - su) - math.radians(lim)
        if e > worst:
            worst, what = float(e), f"the {ra}-{ul} spread"
    return rom, (worst, what)


def joint_band_excess(hand, Q, margin_rad: float = 0.0) -> np.ndarray:
    """(N, m) excess (radians, >= 0) of angles Q (N, 21) beyond the anatomical joint model's
    bands, one column per band (DIP-PIP per finger, narrowed MCP abduction per finger, neighbour
    spread per pair); (N, 0) for the independent model. ``max`` over the columns is what the
    check's ``joint_band`` reports (in degrees). ``margin_rad`` narrows every band by that much
    (a closing that aims inside it)."""
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    if hand.joint_model != "anatomical":
        return np.zeros((len(Q), 0))
    lo, hi = np.asarray(hand.rom_min), np.asarray(hand.rom_max)
    full = math.radians(A.MCP_ABDUCTION_FULL_FLEXION_DEG)
    g90 = float(A.MCP_ABDUCTION_FRACTION_AT_FULL_FLEXION)
    radial = {"index": 1.0, "middle": 1.0, "ring": -1.0, "little": -1.0}
    cols = []
    for f in FINGERS[1:]:
        i0 = FINGER_DOFS[f].start
        if not (hand.locked[i0 + 2] or hand.locked[i0 + 3]):
            cols.append(np.abs(Q[:, i0 + 3] - hand.dip_pip_ratio * Q[:, i0 + 2]) - hand.dip_pip_tolerance)
        if not hand.locked[i0 + 1]:
            g = 1.0 - (1.0 - g90) * np.clip(Q[:, i0] / full, 0.0, 1.0)
            cols.append(np.maximum(g * lo[i0 + 1] - Q[:, i0 + 1], Q[:, i0 + 1] - g * hi[i0 + 1]))
    for (ra, ul), lim in A.NEIGHBOUR_MAX_SPREAD_DEG.items():
        ia, iu = FINGER_DOFS[ra].start + 1, FINGER_DOFS[ul].start + 1
        cols.append(radial[ra] * Q[:, ia] - radial[ul] * Q[:, iu] - math.radians(lim))
    return np.maximum(np.stack(cols, axis=1) + margin_rad, 0.0) if cols else np.zeros((len(Q), 0))


def into_joint_band(hand, q, iterations: int = 3) -> np.ndarray:
    """The angles moved (little) into the hand's range of motion and, for the anatomical joint
    model, into its bands: each finger's DIP towards ``k PIP`` until within the tolerance, each
    MCP abduction into its range narrowed by the MCP flexion, and neighbour spreads beyond their
    maximum closed by moving both abductions half-way. Sequential projections (a few rounds):
    what :func:`check_grasp`'s ``joints`` and ``joint_band`` test, up to a small remainder."""
    lo, hi = np.asarray(hand.rom_min), np.asarray(hand.rom_max)
    q = np.clip(np.array(q, dtype=float), lo, hi)
    if hand.joint_model != "anatomical":
        return q
    full = math.radians(A.MCP_ABDUCTION_FULL_FLEXION_DEG)
    g90 = float(A.MCP_ABDUCTION_FRACTION_AT_FULL_FLEXION)
    radial = {"index": 1.0, "middle": 1.0, "ring": -1.0, "little": -1.0}
    eps = 1e-6
    for _ in range(iterations):
        for f in FINGERS[1:]:
            i0 = FINGER_DOFS[f].start
            if not (hand.locked[i0 + 2] or hand.locked[i0 + 3]):
                c = hand.dip_pip_ratio * q[i0 + 2]
                q[i0 + 3] = np.clip(q[i0 + 3], c - hand.dip_pip_tolerance + eps, c + hand.dip_pip_tolerance - eps)
            if not hand.locked[i0 + 1]:
                g = 1.0 - (1.0 - g90) * min(max(q[i0] / full, 0.0), 1.0)
                q[i0 + 1] = np.clip(q[i0 + 1], g * lo[i0 + 1] + eps, g * hi[i0 + 1] - eps)
        for (ra, ul), lim in A.NEIGHBOUR_MAX_SPREAD_DEG.items():
            ia, iu = FINGER_DOFS[ra].start + 1, FINGER_DOFS[ul].start + 1
            e = radial[ra] * q[ia] - radial[ul] * q[iu] - math.radians(lim)
            if e > 0:
                q[ia] -= radial[ra] * (0.5 * e + eps)
                q[iu] += radial[ul] * (0.5 * e + eps)
        q = np.clip(q, lo, hi)
    return q


# ---------------------------------------------------------------------------- the check
def _touch_checks(grasp, hand, q, caps, pose, tpl, surf, axis, sd, r, lim) -> dict[str, Check]:
    """``touch_<digit>`` of every grasping digit: its named part's distance (a back one radius farther)."""
    S = len(caps.finger)
    checks: dict[str, Check] = {}
    rot = _segment_rotations(hand, q, caps, pose)
    u = surf[:S] - axis[:S]
    nu = np.linalg.norm(u, axis=1)
    u = np.where(nu[:, None] > 1e-12, u / np.maximum(nu, 1e-12)[:, None], 0.0)
    back = np.einsum("ij,ij->i", u, rot[:, :, 1]) > math.cos(math.radians(BACK_ANGLE_DEG))
    for f in FINGERS:
        if grasp.roles.get(f) != "grasping":
            continue
        sel = [int(i) for i in range(S) if caps.finger[i] == f and str(caps.segment[i]) != "metacarpal"]
        if not sel:
            continue
        part = named_part(tpl, f)
        if part == "pad":
            sel = sel[-1:]
        best, where = math.inf, ""
        for si in sel:
            d = float(sd[si])
            if d > 0 and back[si]:
                d += float(r[si])
            if d < best:
                best, where = d, str(caps.segment[si])
        v = max(best, 0.0) * 1000.0
        word = "pad" if part == "pad" else "side or palmar face"
        detail = f"the {f}'s {word}" + (f" ({where} segment)" if part != "pad" and where else "")
        checks[f"touch_{f}"] = Check(f"touch_{f}", v, lim.touch_mm, v <= lim.touch_mm, "mm", detail)
    return checks


def _gravity_directions(tpl, pose, gravity):
    """(directions by label, hanging direction or None): the six, a hanging type's own, or ``gravity``."""
    hang = HANGING_TYPES.get(tpl.feix_number) if tpl is not None else None
    if gravity is not None:
        gv = np.asarray(gravity, dtype=float).reshape(-1, 3)
        if not len(gv) or not np.all(np.isfinite(gv)) or np.any(np.linalg.norm(gv, axis=1) < 1e-12):
            raise GravError(f"gravity must be one or more directions x,y,z, not zero (got {gravity!r}).")
        gv = gv / np.linalg.norm(gv, axis=1, keepdims=True)
        dirs = {f"({x:.3g}, {y:.3g}, {z:.3g})": (x, y, z) for x, y, z in gv}
        hang = None
    elif hang is not None:
        g = pose[:3, :3] @ np.asarray(hang)
        dirs = {"hanging": tuple(g / np.linalg.norm(g))}
    else:
        dirs = dict(DIRECTIONS)
    return dirs, hang


def _load_factors(pts, nrm, mp, dirs, mu, max_force_n, lim, method):
    """(load factor by direction, "lp" | "socp" | "none"): see :func:`check_grasp`'s ``method``."""
    weight = mp.mass_kg * GRAVITY_M_S2
    if pts:
        P = np.asarray(pts) - mp.com
        N = np.asarray(nrm)
        L = mp.radius_m
        B = gw.contact_basis(P, N, length=L, torsion=lim.soft_torsion_mm / 1000.0)
        J = len(dirs)
        bounds = np.full((J, len(P)), float(max_force_n))
        D = np.zeros((J, 6))
        for j, gdir in enumerate(dirs.values()):
            D[j, :3] = weight * np.asarray(gdir)
        alpha = None
        if method == "lp":
            alpha = np.nan_to_num(gw.load_factors_lp(B, float(mu), bounds, D, edges=LP_GENERATORS), nan=0.0)
            if alpha.min() >= lim.load_factor:  # inscribed cones: the exact grip holds at least this
                used = "lp"
            else:
                alpha = None
        if alpha is None:  # the exact cones decide (and give the number) when the LP cannot prove it
            alpha = np.nan_to_num(gw.load_factors_socp(B, float(mu), bounds, D), nan=0.0)
            used = "socp"
        per = {k: float(v) for k, v in zip(dirs, alpha)}
    else:
        per = {k: 0.0 for k in dirs}
        used = "none"
    return per, used


def check_grasp(
    grasp,
    *,
    mu: float = DEFAULT_MU,
    max_force_n: float = DEFAULT_MAX_FORCE_N,
    mass_g: float | None = None,
    limits: ValidityLimits | None = None,
    density_g_cm3: float = DEFAULT_DENSITY_G_CM3,
    mass: MassProperties | None = None,
    gravity=None,
    method: str = "lp",
) -> Validity:
    """Check a grasp (see the module doc). ``mass`` (from :func:`mass_properties`) saves its
    computation when many grasps of one object are checked; ``gravity`` (a direction x, y, z
    or a list of them, object frame) replaces the six directions (and a hanging type's own).
    ``method``: ``"lp"`` (default) first solves a linear program (scipy's HiGHS) with each
    soft-finger cone replaced by the cone on :data:`LP_GENERATORS` directions inscribed in it:
    when that already holds the weight, the exact grip holds at least as much, and its value (a
    lower bound) is reported without loading a conic solver; otherwise the exact cones (cvxpy +
    Clarabel) decide and give the number. ``"socp"``: always the exact cones.
    ``validity.equilibrium`` says which ("lp", "socp", "none").

    Raises GravError when the grasp has no object or a parameter is not a positive number.
    """
    lim = limits or ValidityLimits()
    obj = grasp.object
    if obj is None:
        raise GravError("a grasp without an object cannot be checked (nothing to hold).")
    if method not in ("lp", "socp"):
        raise GravError(f"unknown equilibrium method '{method}'; use lp or socp.")
    for v, what in ((mu, "friction coefficient"), (max_force_n, "largest force per contact")):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise GravError(f"the {what} must be a number more than 0 (got {v!r}).")
    hand = grasp.hand
    q = np.asarray(grasp.angles, dtype=float)
    pose = np.asarray(grasp.wrist_pose, dtype=float)
    col = collider_for(obj)
    tpl = _template_of(grasp)
    checks: dict[str, Check] = {}

    geom = hand_geometry(grasp, col)
    caps, r, names, sd, surf, axis, slab = geom.caps, geom.r, geom.names, geom.sd, geom.surf, geom.axis, geom.slab
    S = geom.n_caps

    # penetration
    depths = np.r_[-sd, -slab]
    k = int(np.argmax(depths))
    worst = max(float(depths[k]), 0.0) * 1000.0
    what = (names + ["the palm"])[k] if worst > 0 else ""
    checks["penetration"] = Check("penetration", worst, lim.penetration_mm, worst <= lim.penetration_mm, "mm", what)

    # overlap between digits, digits and palm
    ov, label = _self_overlap(geom.palm, caps, lim)
    checks["overlap"] = Check("overlap", ov * 1000.0, lim.overlap_mm, ov * 1000.0 <= lim.overlap_mm, "mm", label)

    # the digits the type opposes, with the part it names
    checks.update(_touch_checks(grasp, hand, q, caps, pose, tpl, surf, axis, sd, r, lim))

    # the palm proper, for palm opposition
    if tpl is not None and tpl.opposition == "palm":
        v = max(float(slab), 0.0) * 1000.0
        thenar = float(sd[S]) * 1000.0 if len(sd) > S else math.nan
        detail = f"thenar eminence {thenar:.1f} mm (negative: inside)" if math.isfinite(thenar) else ""
        checks["palm"] = Check("palm", v, lim.palm_mm, v <= lim.palm_mm, "mm", detail)

    # joints
    (rom, dof), band = _joint_excess(hand, q)
    rom_deg = math.degrees(rom)
    checks["joints"] = Check(
        "joints", rom_deg, lim.joint_deg, rom_deg <= lim.joint_deg + JOINT_TOL_DEG, "deg", dof if rom > 0 else ""
    )
    if band is not None:
        bd = math.degrees(max(band[0], 0.0))
        checks["joint_band"] = Check(
            "joint_band", bd, lim.joint_deg, bd <= lim.joint_deg + JOINT_TOL_DEG, "deg", band[1]
        )

    # does it hold?
    mp = mass if mass is not None else _mass_of(obj, density_g_cm3, mass_g)
    tol = lim.touch_mm / 1000.0
    held = hold_contacts(col, geom, tol)
    pts, nrm, parts = list(held.points), list(held.normals), held.parts
    dirs, hang = _gravity_directions(tpl, pose, gravity)
    per, used = _load_factors(pts, nrm, mp, dirs, mu, max_force_n, lim, method)
    wk = min(per, key=lambda k: per[k])
    lf = float(min(per[wk], 1e6))
    where = "hanging in its hanging direction" if hang is not None else f"against gravity along {wk}"
    detail = f"of {mp.mass_g:.0f} g {where}"
    checks["holds"] = Check("holds", lf, lim.load_factor, lf >= lim.load_factor - 1e-6, "x weight", detail)
    return Validity(
        checks,
        mass_g=mp.mass_g,
        mass_source=mp.mass_source,
        mu=float(mu),
        max_force_n=float(max_force_n),
        directions=tuple(dirs),
        per_direction=per,
        equilibrium=used,
        contacts=tuple(
            {
                "part": part,
                "point_mm": [round(float(x) * 1000.0, 4) for x in pt],
                "normal": [round(float(x), 6) for x in n],
            }
            for part, pt, n in zip(parts, pts, nrm)
        ),
    )


#: The note a grasp kept with ``allow_invalid`` carries (then the sentence of its worst check).
INVALID_NOTE = "this grasp fails its validity check (kept because invalid grasps were allowed)"


def is_invalid_note(note: str) -> bool:
    return str(note).startswith(INVALID_NOTE)


def validate(
    grasp,
    *,
    allow_invalid: bool = False,
    what: str | None = None,
    mu: float = DEFAULT_MU,
    max_force_n: float = DEFAULT_MAX_FORCE_N,
    mass_g: float | None = None,
    limits: ValidityLimits | None = None,
    recheck: bool = False,
):
    """Check ``grasp`` (unless it carries a validity and ``recheck`` is False), record the result
    in ``grasp.validity`` and return the grasp; a grasp that fails is refused with one sentence
    (GravError) unless ``allow_invalid``, when :data:`INVALID_NOTE` and the sentence are added to
    its notes. A grasp without an object is returned as it is (nothing to check)."""
    if grasp.object is None:
        return grasp
    v = grasp.validity
    if v is None or recheck or mass_g is not None or mu != DEFAULT_MU or max_force_n != DEFAULT_MAX_FORCE_N or limits:
        v = check_grasp(grasp, mu=mu, max_force_n=max_force_n, mass_g=mass_g, limits=limits)
        grasp.validity = v
    if v.ok:
        return grasp
    if not allow_invalid:
        label = what or (f"the '{grasp.template}' grasp" if grasp.template else "the grasp")
        oname = getattr(grasp.object, "name", "the object")
        raise GravError(
            f"{label} of '{oname}' is not valid: {v.sentence()}; pass allow_invalid=True (--allow-invalid) to keep it."
        )
    grasp.notes = [n for n in grasp.notes if not is_invalid_note(n)] + [f"{INVALID_NOTE}: {v.sentence()}"]
    return grasp


_MASSES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _mass_of(obj, density_g_cm3, mass_g) -> MassProperties:
    """:func:`mass_properties`, remembered per mesh (a search checks many grasps of one object)."""
    mesh = getattr(obj, "mesh", None)
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))))
    # the mesh's current vertices are part of the key: a mesh changed in place is weighed again
    key = (
        getattr(obj, "name", None),
        getattr(obj, "source", None),
        float(density_g_cm3),
        mass_g,
        verts.shape,
        float(verts.sum()),
    )
    try:
        per = _MASSES.setdefault(mesh, {})
    except TypeError:  # not weak-referenceable: no memory
        return mass_properties(obj, density_g_cm3, mass_g)
    if key not in per:
        per[key] = mass_properties(obj, density_g_cm3, mass_g)
    return per[key]


__all__ = [
    "Check",
    "DEFAULT_MAX_FORCE_N",
    "DEFAULT_MU",
    "DIRECTIONS",
    "HANGING_TYPES",
    "Validity",
    "ValidityLimits",
    "INVALID_NOTE",
    "PALM_CONTACTS",
    "check_grasp",
    "digit_pair_gaps",
    "into_joint_band",
    "joint_band_excess",
    "is_invalid_note",
    "named_part",
    "validate",
]
