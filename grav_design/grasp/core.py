"""The :class:`Grasp` data type, its contacts, and the ``grasp.json`` / wrist-pose formats.

A grasp is a hand, an object (or none), a wrist pose (4, 4) taking hand-frame points to the
object frame (metres), 21 joint angles (radians, DOFS order), the role of each finger
(``"grasping"`` or ``"free"``) and, computed from those, the contacts: per finger the closest
distance of its capsules' surface to the object surface, the penetration depth and the
segment where that happens.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.contact import collider_for, transform_points
from grav_design.grasp.orders import MEDIAPIPE_ORDER
from grav_design.grasp.templates import ROLES
from grav_design.grasp.validity import Validity, validate
from grav_design.hand import Hand, get_hand
from grav_design.hand.names import DOFS, FINGERS, JOINTS
from grav_design.io.atomic import atomic_write_text
from grav_design.io.kinds import check_data_kind
from grav_design.io.userfile import number_field, read_json, typed_field
from grav_design.jsonable import json_default
from grav_design.objects import get_object
from grav_design.objects.reload import reload_object  # the one reload policy (hash checked)

GRASP_FORMAT = "grav_design.grasp/1"

_GRASP_KEYS = {
    "format",
    "hand",
    "object",
    "template",
    "wrist_pose",
    "angles_deg",
    "roles",
    "contacts",
    "fit_residual_mm",
    "placement",
    "notes",
    "palm_contact",
    "validity",
}


# --- wrist poses ---------------------------------------------------------------------------
#: Largest wrist distance from the object-frame origin a grasp may give, mm (a hand holds the object).
MAX_WRIST_OFFSET_MM = 5000.0


def check_pose(pose, what: str = "wrist pose") -> np.ndarray:
    """Validate a (4, 4) rigid transform (metres); returns a float copy."""
    m = np.asarray(pose, dtype=float)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise GravError(f"the {what} must be a finite 4x4 matrix (got shape {m.shape}).")
    r = m[:3, :3]
    if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
        raise GravError(f"the {what}'s rotation is not a proper rotation matrix (orthonormal, det +1).")
    if np.abs(m[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise GravError(f"the {what}'s last row must be 0 0 0 1.")
    return m.copy()


def _rotation_from_dict(d: Mapping[str, Any], what: str) -> np.ndarray:
    keys = [k for k in ("rotation", "quaternion_wxyz", "euler_xyz_deg") if k in d]
    if len(keys) != 1:
        raise GravError(f"the {what} needs exactly one of 'rotation' (3x3), 'quaternion_wxyz' or 'euler_xyz_deg'.")
    key = keys[0]
    try:
        val = np.asarray(d[key], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise GravError(f"the {what}'s '{key}' must be numbers.") from None
    if not np.all(np.isfinite(val)) or (val.size and np.abs(val).max() > 1e6):
        raise GravError(f"the {what}'s '{key}' must hold finite numbers of a plausible size (at most 1e6).")
    if key == "rotation":
        if val.shape != (3, 3):
            raise GravError(f"the {what}'s 'rotation' must be a 3x3 matrix (rows), got shape {val.shape}.")
        return val
    from scipy.spatial.transform import Rotation

    if key == "quaternion_wxyz":
        if val.shape != (4,) or np.linalg.norm(val) < 1e-12:
            raise GravError(f"the {what}'s 'quaternion_wxyz' must be 4 numbers (w, x, y, z), not all zero.")
        return Rotation.from_quat(np.r_[val[1:], val[0]]).as_matrix()
    if val.shape != (3,):
        raise GravError(f"the {what}'s 'euler_xyz_deg' must be 3 angles in degrees.")
    return Rotation.from_euler("xyz", val, degrees=True).as_matrix()


def pose_from_dict(d: Mapping[str, Any], what: str = "wrist pose") -> np.ndarray:
    """(4, 4) metres from the wrist-pose JSON object.

    Format: ``{"position_mm": [x, y, z], "rotation": [[...], [...], [...]]}``; instead of
    ``rotation`` one of ``quaternion_wxyz`` or ``euler_xyz_deg`` (extrinsic x, y, z, degrees).
    The pose takes hand-frame points to the object frame.
    """
    if not isinstance(d, Mapping):
        raise GravError(f"the {what} must be a JSON object with 'position_mm' and 'rotation'.")
    allowed = {"position_mm", "rotation", "quaternion_wxyz", "euler_xyz_deg", "frame", "description"}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise GravError(f"the {what} has an unknown key '{unknown[0]}' (allowed: {', '.join(sorted(allowed))}).")
    if "position_mm" not in d:
        raise GravError(f"the {what} is missing 'position_mm' (the wrist position in the object frame, millimetres).")
    try:
        pos = np.asarray(d["position_mm"], dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise GravError(f"the {what}'s 'position_mm' must be 3 numbers.") from None
    if pos.shape != (3,):
        raise GravError(f"the {what}'s 'position_mm' must be 3 numbers (got shape {pos.shape}).")
    if not np.all(np.isfinite(pos)) or np.abs(pos).max() > MAX_WRIST_OFFSET_MM:
        raise GravError(
            f"the {what}'s 'position_mm' must be finite and within {MAX_WRIST_OFFSET_MM:g} mm of the object "
            "frame's origin (a hand holds the object)."
        )
    m = np.eye(4)
    m[:3, :3] = _rotation_from_dict(d, what)
    m[:3, 3] = pos / 1000.0
    return check_pose(m, what)


def pose_to_dict(pose: np.ndarray) -> dict[str, Any]:
    """The wrist-pose JSON object of a (4, 4) pose (position in mm, rotation matrix rows)."""
    p = np.asarray(pose, dtype=float)
    return {
        "position_mm": [round(float(v) * 1000.0, 6) for v in p[:3, 3]],
        "rotation": [[round(float(v), 12) for v in row] for row in p[:3, :3]],
    }


def load_pose(path: str | os.PathLike) -> np.ndarray:
    """Read a wrist-pose JSON file (see :func:`pose_from_dict`)."""
    return pose_from_dict(_read_json(path, "wrist pose file"), what=f"wrist pose in {Path(path).name}")


def _read_json(path, what: str) -> Any:
    return read_json(path, what)


# --- angles by name -----------------------------------------------------------------------------
def angles_from_dict(d: Mapping[str, Any], what: str = "joint angles") -> np.ndarray:
    """(21,) radians from ``{"thumb_CMC:flexion": deg, ...}``; missing DOFs are 0.

    Also accepts ``{"angles_deg": {...}}``. Unknown DOF names are refused with the name.
    """
    if isinstance(d, Mapping) and "angles_deg" in d and isinstance(d["angles_deg"], Mapping):
        extra = sorted(set(d) - {"angles_deg", "description"})
        if extra:
            raise GravError(f"the {what} file has an unknown key '{extra[0]}'.")
        d = d["angles_deg"]
    if not isinstance(d, Mapping):
        raise GravError(f"the {what} must be a JSON object mapping DOF names (e.g. 'index_PIP:flexion') to degrees.")
    out = np.zeros(len(DOFS))
    for k, v in d.items():
        if k not in DOFS:
            raise GravError(f"unknown degree of freedom '{k}' in the {what} (names look like 'index_PIP:flexion').")
        try:
            val = float(v)
        except (TypeError, ValueError, OverflowError):
            raise GravError(f"the angle of '{k}' must be a number of degrees (got {v!r}).") from None
        if not math.isfinite(val):
            raise GravError(f"the angle of '{k}' is not a finite number.")
        out[DOFS.index(k)] = math.radians(val)
    return out


def angles_to_dict(angles: np.ndarray) -> dict[str, float]:
    """``{DOF name: degrees}`` of a (21,) radian vector."""
    return {d: round(math.degrees(float(a)), 9) for d, a in zip(DOFS, np.asarray(angles, dtype=float))}


def load_angles(path: str | os.PathLike) -> np.ndarray:
    """Read a joint-angle JSON file (degrees by DOF name) into (21,) radians."""
    return angles_from_dict(_read_json(path, "joint-angle file"), what=f"joint angles in {Path(path).name}")


def check_roles(roles: Mapping[str, str] | None, default: Mapping[str, str] | None = None) -> dict[str, str]:
    """Complete and validate a finger -> role mapping (missing fingers take ``default`` or "free")."""
    out = {f: (default[f] if default else "free") for f in FINGERS}
    for f, r in (roles or {}).items():
        if f not in FINGERS:
            raise GravError(f"unknown finger '{f}' in the roles (use {', '.join(FINGERS)}).")
        if r not in ROLES:
            raise GravError(f"the role of the {f} must be 'grasping' or 'free' (got '{r}').")
        out[f] = r
    return out


# --- contacts -----------------------------------------------------------------------------------
def hand_clearance(hand, obj, wrist_pose, angles, check_inside: bool = True):
    """Signed distances of every capsule and of the palm to the object.

    Returns
    -------
    dist : (S,) float, metres (negative = penetration depth)
    caps : Capsules (hand frame, N = 1)
    palm : float, metres
    """
    col = collider_for(obj)
    caps = hand.capsules(np.asarray(angles, dtype=float))
    a = transform_points(wrist_pose, caps.a[0])
    b = transform_points(wrist_pose, caps.b[0])
    dist = col.capsule_distances(a, b, caps.radius, check_inside=check_inside, exact=True)
    palm = col.palm_distance(hand.palm.vertices, wrist_pose, check_inside=check_inside)
    return dist, caps, palm


#: The capsule of this (finger, segment) lies inside the palm's thenar eminence: it counts as
#: palm, not as the thumb touching (hand-reference §2: the first metacarpal is in the thenar).
THENAR_SEGMENT = ("thumb", "metacarpal")


def _contact_entry(d_m: float, segment) -> dict[str, Any]:
    d = float(d_m) * 1000.0
    return {
        "contact_mm": round(max(d, 0.0), 4),
        "penetration_mm": round(max(-d, 0.0), 4),
        "segment": None if segment is None else str(segment),
        "distance_mm": round(d, 4),
    }


def contacts_from_distances(dist, caps, palm_m, roles=None) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """The per-finger and palm contact dicts from signed capsule and palm-slab distances.

    This is the one place that turns distances into the ``contacts`` / ``palm_contact``
    entries of a grasp (template grasps, fits, imports all use it).

    Parameters
    ----------
    dist : (S,) float, metres — signed distance of each capsule (negative = depth)
    caps : Capsules (``finger``, ``segment`` per capsule)
    palm_m : float, metres — signed distance of the palm slab
    roles : dict finger -> role, optional — copied into each finger's entry as ``role``

    Returns
    -------
    contacts : dict finger -> {"contact_mm", "penetration_mm", "segment", "distance_mm",
        "phalanges_mm", "tip_mm"[, "role"]}
        ``contact_mm`` is the closest distance of any of the finger's capsules (0 when it
        penetrates); ``phalanges_mm`` the closest signed distance of its phalanges (for the
        thumb without the metacarpal, which lies in the thenar and counts as palm);
        ``tip_mm`` the signed distance of its last present segment.
    palm : {"contact_mm", "penetration_mm", "distance_mm", "slab_mm", "thenar_mm",
        "thenar_contact_mm"}
        ``contact_mm`` / ``penetration_mm`` / ``distance_mm`` are the **palm proper**'s: the
        palm slab over metacarpals 2-5 (issue 24: the thumb's metacarpal used to count, so a
        palm 22 mm off a handle read 2.5 mm). The thenar (the thumb-metacarpal capsule, which
        lies in the thenar eminence) is reported beside it: ``thenar_mm`` signed,
        ``thenar_contact_mm`` clamped at 0; ``slab_mm`` = ``distance_mm``.
    """
    dist = np.asarray(dist, dtype=float)
    contacts: dict[str, dict[str, Any]] = {}
    thenar = math.inf
    for f in FINGERS:
        sel = np.flatnonzero(caps.finger == f)
        if len(sel) == 0:
            contacts[f] = {
                "contact_mm": None,
                "penetration_mm": 0.0,
                "segment": None,
                "distance_mm": None,
                "phalanges_mm": None,
                "tip_mm": None,
            }
        else:
            i = sel[np.argmin(dist[sel])]
            e = _contact_entry(dist[i], caps.segment[i])
            phal = [j for j in sel if (f, str(caps.segment[j])) != THENAR_SEGMENT]
            e["phalanges_mm"] = round(float(dist[phal].min()) * 1000.0, 4) if phal else None
            e["tip_mm"] = round(float(dist[sel[-1]]) * 1000.0, 4)
            contacts[f] = e
            th = [j for j in sel if (f, str(caps.segment[j])) == THENAR_SEGMENT]
            if th:
                thenar = min(thenar, float(dist[th].min()))
        if roles is not None:
            contacts[f]["role"] = roles[f]
    palm = _contact_entry(float(palm_m), None)
    del palm["segment"]
    palm["slab_mm"] = round(float(palm_m) * 1000.0, 4)
    palm["thenar_mm"] = None if not math.isfinite(thenar) else round(thenar * 1000.0, 4)
    palm["thenar_contact_mm"] = None if not math.isfinite(thenar) else round(max(thenar, 0.0) * 1000.0, 4)
    return contacts, palm


def compute_contacts(hand, obj, wrist_pose, angles) -> tuple[dict[str, dict[str, Any]], dict[str, Any] | None]:
    """Per-finger contacts and the palm's, from exact distances (see :func:`contacts_from_distances`).

    Returns
    -------
    contacts : dict finger -> contact entry (empty when there is no object)
    palm : dict or None (no object)
    """
    if obj is None:
        return {}, None
    dist, caps, palm = hand_clearance(hand, obj, wrist_pose, angles)
    return contacts_from_distances(dist, caps, palm)


def digit_gaps_m(contacts: Mapping[str, Mapping[str, Any]]) -> dict[str, float]:
    """Per present digit, the closest signed distance of its phalanges (metres; the thumb
    metacarpal, which lies in the thenar, does not count) from a ``contacts`` dict."""
    return {
        f: (math.inf if c.get("phalanges_mm") is None else float(c["phalanges_mm"]) / 1000.0)
        for f, c in contacts.items()
        if c.get("contact_mm") is not None
    }


def deepest_penetration_m(contacts: Mapping[str, Mapping[str, Any]], palm: Mapping[str, Any] | None) -> float:
    """Depth (metres, >= 0) of the deepest hand part inside the object: any capsule or the palm."""
    worst = max((float(c.get("penetration_mm") or 0.0) for c in contacts.values()), default=0.0)
    if palm is not None:
        worst = max(worst, float(palm.get("penetration_mm") or 0.0), -float(palm.get("thenar_mm") or 0.0))
    return worst / 1000.0


def penetration_error(
    hand,
    obj,
    wrist_pose,
    angles,
    tol_m: float = 0.0,
    hint: str = "move the wrist or pass back_off=True (--back-off) to back the hand off",
) -> str | None:
    """The sentence describing the deepest penetration (deeper than ``tol_m``, metres), ending
    with ``hint``, or None when the hand is clear."""
    dist, caps, palm = hand_clearance(hand, obj, wrist_pose, angles)
    worst = None
    if len(dist):
        i = int(np.argmin(dist))
        if dist[i] < -tol_m:
            worst = (float(-dist[i]), f"the {caps.finger[i]} {caps.segment[i]} segment")
    if palm < -tol_m and (worst is None or -palm > worst[0]):
        worst = (float(-palm), "the palm")
    if worst is None:
        return None
    return (
        f"{worst[1]} penetrates the object '{getattr(obj, 'name', 'object')}' by {worst[0] * 1000:.2f} mm "
        f"in this grasp pose; {hint}."
    )


def back_off_pose(hand, obj, wrist_pose, angles, direction, max_m: float = 0.3, tol_m: float = 5e-5):
    """Translate the wrist along ``direction`` (object frame) until nothing penetrates.

    Scans outwards in 2 mm steps, then bisects to ``tol_m``. Returns (pose, distance_m).
    Raises GravError when no clear pose is found within ``max_m``.
    """
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)

    def moved(s):
        p = np.array(wrist_pose, dtype=float)
        p[:3, 3] += s * d
        return p

    col = collider_for(obj)
    caps0 = hand.capsules(np.asarray(angles, dtype=float))

    def clear(s):
        p = moved(s)
        dist = col.capsule_distances(
            transform_points(p, caps0.a[0]), transform_points(p, caps0.b[0]), caps0.radius, depth=False
        )
        palm = col.palm_distance(hand.palm.vertices, p, depth=False)
        return min(float(dist.min()) if len(dist) else np.inf, palm) > 0.0

    if clear(0.0):
        return moved(0.0), 0.0
    lo, s = 0.0, 0.002
    while s <= max_m and not clear(s):
        lo, s = s, s * 1.5 if s > 0.02 else s + 0.002
    if s > max_m:
        raise GravError(
            f"the hand still penetrates the object after backing off {max_m * 1000:.0f} mm; give another wrist pose."
        )
    hi = s
    while hi - lo > tol_m:
        mid = 0.5 * (lo + hi)
        if clear(mid):
            hi = mid
        else:
            lo = mid
    return moved(hi), hi


# --- the Grasp ------------------------------------------------------------------------------------
class Grasp:
    """A hand holding (or posed near) an object.

    Parameters
    ----------
    hand : Hand
    object : GraspObject or None
    wrist_pose : (4, 4) float
        Hand frame -> object frame, metres.
    angles : (21,) float, radians, DOFS order
    roles : dict finger -> "grasping" | "free"
    template : str or None
    contacts : dict, optional
        Computed from the geometry when omitted.
    fit_residual_mm : dict joint -> mm, optional
        Per-joint residual of a fit to tracked positions.
    placement : dict, optional
        How the wrist pose was chosen (frame, back-off distance, ...), JSON-friendly.
    notes : list of str, optional
        Things the user should know (e.g. fingers that could not reach the surface).
    """

    def __init__(
        self,
        hand,
        object,
        wrist_pose,
        angles,
        roles,
        template=None,
        contacts=None,
        fit_residual_mm=None,
        placement=None,
        notes=None,
        palm_contact=None,
        validity=None,
    ):
        self.hand = hand
        self.object = object
        self.wrist_pose = check_pose(wrist_pose)
        a = np.array(angles, dtype=float).reshape(-1)  # a copy: the caller's array stays writable
        if a.shape != (len(DOFS),):
            raise GravError(f"a grasp needs {len(DOFS)} joint angles (got {a.size}).")
        self.angles = a
        self.angles.setflags(write=False)
        self.wrist_pose.setflags(write=False)
        self.roles = check_roles(roles)
        self.template = template
        if contacts is None:
            contacts, palm_contact = compute_contacts(hand, object, self.wrist_pose, self.angles)
        self.contacts = contacts
        self.palm_contact = palm_contact
        self.fit_residual_mm = None if fit_residual_mm is None else {k: float(v) for k, v in fit_residual_mm.items()}
        self.placement = placement
        self.notes = list(notes or [])
        #: the :class:`grav_design.grasp.validity.Validity` of this grasp, when it was checked
        self.validity = validity

    # --- views ----------------------------------------------------------------------------------
    @property
    def free_fingers(self) -> tuple[str, ...]:
        return tuple(f for f in FINGERS if self.roles[f] == "free")

    @property
    def grasping_fingers(self) -> tuple[str, ...]:
        return tuple(f for f in FINGERS if self.roles[f] == "grasping")

    def with_roles(self, roles: Mapping[str, str]) -> "Grasp":
        """The same grasp with some roles overridden (user choice of free fingers). Its
        ``validity`` is dropped (which digits must touch depends on the roles): check it again."""
        merged = dict(self.roles)
        merged.update(check_roles(roles, self.roles))
        return Grasp(
            self.hand,
            self.object,
            self.wrist_pose,
            self.angles,
            merged,
            self.template,
            self.contacts,
            self.fit_residual_mm,
            self.placement,
            self.notes,
            self.palm_contact,
        )

    def joint_positions(self, frame: str = "object") -> np.ndarray:
        """(21, 3) joint positions, metres, in the object frame (or ``frame="hand"``)."""
        p = self.hand.fk(self.angles)
        if frame == "hand":
            return p
        return p @ self.wrist_pose[:3, :3].T + self.wrist_pose[:3, 3]

    def summary(self) -> dict[str, Any]:
        """The ``grav-design grasp --json`` payload (mm, degrees)."""
        fingers = []
        for f in FINGERS:
            c = self.contacts.get(f, {}) if self.contacts else {}
            fingers.append(
                {
                    "finger": f,
                    "role": self.roles[f],
                    "contact_mm": c.get("contact_mm"),
                    "penetration_mm": c.get("penetration_mm"),
                    "segment": c.get("segment"),
                    "reached": c.get("reached"),
                }
            )
        joints = self.joint_positions("object") * 1000.0
        out: dict[str, Any] = {
            "template": self.template,
            "object": None if self.object is None else self.object.name,
            "hand": self.hand.name,
            "fingers": fingers,
            "palm": self.palm_contact,
            "joints_mm": {name: [round(float(v), 3) for v in p] for name, p in zip(MEDIAPIPE_ORDER, joints)},
            "wrist_pose": pose_to_dict(self.wrist_pose),
            "angles_deg": angles_to_dict(self.angles),
            "placement": self.placement,
            "notes": self.notes,
            "validity": None if self.validity is None else self.validity.to_dict(),
        }
        if self.fit_residual_mm is not None:
            out["fit_residual_mm"] = self.fit_residual_mm
        return out

    # --- serialisation ------------------------------------------------------------------------
    def to_dict(self, embed_hand: bool = True) -> dict[str, Any]:
        """The ``grasp.json`` content (see docs/grasps.md)."""
        obj = None
        if self.object is not None:
            obj = {
                "name": self.object.name,
                "source": self.object.source,
                "content_hash": self.object.content_hash,
                "units_in": getattr(self.object, "units_in", "m"),
            }
        return {
            "format": GRASP_FORMAT,
            "hand": self.hand.to_dict() if embed_hand else self.hand.name,
            "object": obj,
            "template": self.template,
            "wrist_pose": pose_to_dict(self.wrist_pose),
            "angles_deg": angles_to_dict(self.angles),
            "roles": dict(self.roles),
            "contacts": self.contacts,
            "palm_contact": self.palm_contact,
            "fit_residual_mm": self.fit_residual_mm,
            "placement": self.placement,
            "notes": self.notes,
            "validity": None if self.validity is None else self.validity.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], hand=None, obj=None, source: str = "grasp") -> "Grasp":
        """Inverse of :meth:`to_dict`.

        ``hand`` / ``obj`` given here win over the file's; otherwise the embedded hand spec (or
        preset name / path) is used and the object is reloaded from its ``source`` and checked
        against its content hash.
        """
        if not isinstance(d, Mapping):
            raise GravError(f"the {source} must be a JSON object.")
        unknown = sorted(set(d) - _GRASP_KEYS)
        if unknown:
            raise GravError(f"the {source} has an unknown key '{unknown[0]}'.")
        fmt = d.get("format", GRASP_FORMAT)
        if fmt != GRASP_FORMAT:
            raise GravError(f"the {source} has format '{fmt}', expected '{GRASP_FORMAT}'.")
        for key in ("hand", "wrist_pose", "angles_deg", "roles"):
            if key not in d and not (key == "hand" and hand is not None):
                raise GravError(f"the {source} is missing the key '{key}'.")

        own = hand is None and obj is None  # the file's own hand and object: its validity stands
        if hand is None:
            h = d["hand"]
            hand = Hand.from_dict(h, source=f"hand in the {source}") if isinstance(h, Mapping) else get_hand(str(h))
        if obj is None and d.get("object") is not None:
            rec = d["object"]
            if not isinstance(rec, Mapping) or "source" not in rec:
                raise GravError(f"the {source}'s 'object' must have a 'source' (a file path or builtin:<name>).")
            obj = _load_object_record(rec, source)
        pose = pose_from_dict(d["wrist_pose"], what=f"wrist pose in the {source}")
        angles = angles_from_dict(d["angles_deg"], what=f"angles in the {source}")
        roles = d["roles"]
        if not isinstance(roles, Mapping):
            raise GravError(f"the {source}'s 'roles' must map fingers to 'grasping' or 'free'.")
        missing = [f for f in FINGERS if f not in roles]
        if missing:
            raise GravError(f"the {source}'s 'roles' has no entry for the {missing[0]}.")
        fit = d.get("fit_residual_mm")
        if fit is not None:
            if not isinstance(fit, Mapping) or any(k not in JOINTS for k in fit):
                bad = next((k for k in fit if k not in JOINTS), "?") if isinstance(fit, Mapping) else "?"
                raise GravError(f"the {source}'s 'fit_residual_mm' names an unknown joint '{bad}'.")
            fit = {k: number_field(v, f"the {source}'s 'fit_residual_mm.{k}'") for k, v in fit.items()}
        _optional_fields(d, source)
        contacts = d.get("contacts")
        palm = d.get("palm_contact")
        validity = None
        if obj is None:
            contacts, palm = {}, None
        elif contacts is None or d.get("object") is None:
            contacts = None  # recompute against the object given here
        elif own and d.get("validity") is not None:
            validity = Validity.from_dict(d["validity"])  # the same object, hand and pose: kept
        return cls(
            hand,
            obj,
            pose,
            angles,
            roles,
            d.get("template"),
            contacts,
            fit,
            d.get("placement"),
            d.get("notes"),
            palm,
            validity,
        )

    def save(self, path: str | os.PathLike, embed_hand: bool = True) -> Path:
        """Write ``grasp.json`` atomically."""
        text = json.dumps(self.to_dict(embed_hand=embed_hand), indent=2, default=json_default)
        return atomic_write_text(path, text + "\n")

    def __repr__(self) -> str:
        obj = None if self.object is None else self.object.name
        return f"Grasp(hand={self.hand.name!r}, object={obj!r}, template={self.template!r}, free={self.free_fingers})"


#: Optional grasp-file keys and the JSON type each must have when given (and not null).
_OPTIONAL_TYPES: dict[str, tuple[type, str]] = {
    "template": (str, "a template name (a string)"),
    "contacts": (Mapping, "an object (per finger)"),
    "palm_contact": (Mapping, "an object"),
    "placement": (Mapping, "an object"),
    "notes": (list, "a list of strings"),
}


def _optional_fields(d: Mapping[str, Any], source: str) -> None:
    """One sentence naming the first optional key of a grasp file that has the wrong type."""
    for key, (types, expected) in _OPTIONAL_TYPES.items():
        if d.get(key) is not None:
            typed_field(d[key], types, f"the {source}'s '{key}'", expected)
    for note in d.get("notes") or ():
        typed_field(note, str, f"the {source}'s 'notes'", "a list of strings")


def _load_object_record(rec: Mapping[str, Any], source: str):
    return reload_object(
        str(rec["source"]),
        rec.get("units_in"),
        rec.get("content_hash"),
        what=f"object of the {source}",
        since="the grasp was saved",
    )


def load_grasp(path: str | os.PathLike, hand=None, obj=None) -> Grasp:
    """Read a ``grasp.json`` file (see :meth:`Grasp.from_dict`)."""
    p = Path(path)

    data = _read_json(p, "grasp file")
    check_data_kind(data, str(p), "a grasp file")
    return Grasp.from_dict(data, hand=hand, obj=obj, source=f"grasp file {p.name}")


#: Default distance (metres) under which a digit counts as touching when roles are not given.
TOUCH_M = 0.005


def grasp_from_angles(
    hand,
    obj,
    angles,
    wrist_pose,
    roles=None,
    template=None,
    back_off=False,
    touch_m: float = TOUCH_M,
    allow_invalid: bool | None = None,
    mass_g: float | None = None,
) -> Grasp:
    """A grasp from joint angles and a wrist pose.

    Parameters
    ----------
    hand : Hand (or preset name / path)
    obj : GraspObject, a name / path, or None
    angles : (21,) float radians (DOFS order), or a dict {DOF name: degrees}
    wrist_pose : (4, 4) float, hand -> object frame, metres
    roles : dict finger -> role, optional
        Default: digits whose capsules come within ``touch_m`` (5 mm) of the object are
        ``"grasping"``, the others ``"free"`` (all free without an object).
    template : str, optional
        Label stored with the grasp.
    back_off : bool
        A pose that penetrates the object is refused (GravError naming the finger, segment
        and depth in mm) unless True: then the wrist backs off along the hand's dorsal axis
        (+Y, away from the palm side) until clear.
    allow_invalid : bool or None
        None (default): the pose is the caller's own and is not checked (``validity`` None).
        False: checked (:mod:`grav_design.grasp.validity`) and refused with the sentence of its
        worst check when it fails; True: checked, kept with a note when it fails.
    mass_g : float, optional — the object's mass for the check

    Returns
    -------
    Grasp
    """
    hand = get_hand(hand)
    if obj is not None:
        obj = get_object(obj)
    a = angles_from_dict(angles) if isinstance(angles, Mapping) else np.asarray(angles, dtype=float).reshape(-1)
    if a.shape != (len(DOFS),):
        raise GravError(f"a grasp needs {len(DOFS)} joint angles (got {a.size}).")
    hand.check_rom(a, tol=1e-9)
    pose = check_pose(wrist_pose)
    placement = {"frame": None, "source": "joint angles", "back_off_mm": 0.0}
    if obj is not None:
        msg = penetration_error(hand, obj, pose, a)
        if msg is not None:
            if not back_off:
                raise GravError(msg)
            pose, s = back_off_pose(hand, obj, pose, a, pose[:3, 1])
            placement["back_off_mm"] = round(s * 1000.0, 3)
    contacts, palm = compute_contacts(hand, obj, pose, a)
    if roles is None:
        roles = {
            f: (
                "grasping"
                if contacts.get(f, {}).get("distance_mm") is not None and contacts[f]["distance_mm"] <= touch_m * 1000.0
                else "free"
            )
            for f in FINGERS
        }
    g = Grasp(hand, obj, pose, a, check_roles(roles), template, contacts, placement=placement, palm_contact=palm)
    if allow_invalid is None or obj is None:
        return g
    return validate(g, allow_invalid=allow_invalid, mass_g=mass_g, what="the grasp from these joint angles")
