"""Grasp templates from the GRASP taxonomy of Feix et al. 2016 [R37] (hand-reference §6.2).

A template fixes, for one Feix grasp type:

* the **roles** of the five digits, from the virtual-finger (VF) columns of §6.2. A digit is
  ``"grasping"`` when the taxonomy lists it as a virtual finger (VF1 = the thumb for Pad and
  Side opposition, VF2, or a VF3 support), ``"free"`` otherwise. Decisions:

  - Palm opposition (1, 2, 3, 4, 5, 10, 11, 15, 17, 30): VF1 is the palm itself and the thumb
    is in no VF column, so the thumb is free: it rests on or near the object and stays
    available for input (the GraV paper's knife and drill grips). Adducted Thumb (4) lists the
    thumb as VF3 support: grasping.
  - Bracketed (optional) VF3 digits: Light Tool (5) lists an optional thumb; it rests adducted
    and free, as in every other palm grasp. Writing Tripod (20) lists an optional index; its
    pad does press on the pen, so it is grasping.
  - Index Finger Extension (17) has VF2 = 3-5 and the index as VF3 lying along the tool; we
    treat that extended index as free, since it is the finger a designer wants to move.
  - Adduction Grip (23) is the one type whose VF1 is not the thumb: the part is held between
    the sides of the index and middle fingers, the thumb is not used (free).

  Users override any role afterwards.
* a **pre-shape** (``open_deg``): the joint angles before the fingers close, fingers straight
  enough that the hand can be placed without touching the object;
* a **closing path** per digit from the pre-shape to ``closed_deg`` (grasping digits) or
  ``rest_deg`` (free digits). Finger paths keep the distal coupling DIP = 2/3 PIP
  (Rijpkema & Girard 1991 [R27]; Lin, Wu & Huang 2000 [R28]; hand-reference §4.1) and, for
  wraps and hooks, MCP flexion = ``mcp_pip_ratio`` x PIP flexion. For pinches the thumb's
  closed pose is solved on the actual hand (inverse kinematics onto ``thumb_target``), so it
  meets the opposing pads whatever the hand's size;
* the **placement kind** (``"wrap"``, ``"hook"``, ``"pinch"``, ``"lateral"``,
  ``"adduction"``) that says how the hand is put at a grasp frame (see
  :mod:`grav_design.grasp.auto`): wraps and the hook bring the palm onto the part first and
  then close the fingers; the others put the part between the named digits and close them;
* the **size range** (``size_mm``) of the part the type is for.

The 33 templates are data: one record each in ``feix_templates.json`` (this package; read and
checked by :mod:`grav_design.grasp.template_file`), angles in degrees (people read them); this
module keeps the behaviour and converts to radians. Decisions written into the data:

* Palm pre-shape: fingers straight with the MCPs slightly extended (-10 deg) and the thumb
  extended radially in the palm plane (CMC flexion -20, abduction 0), so that the palm can be
  brought onto the part before anything else touches it; the hook's thumb starts at CMC
  abduction 10. Pinch pre-shapes open the grasping fingers a little (MCP 10, PIP 10) and curl
  the free ones (MCP 30, PIP 40), the thumb palmar-abducted (CMC -10, abduction 55).
* Free-thumb path ends of the palm types, for the anatomical thumb (CMC flexion across the
  palm, palmar abduction 0-55 deg, hand/model.py): the thumb closes from its approach pose
  towards these and stops where it meets the part. Adducted types end alongside the index
  (CMC 20, abduction 10, MCP 20, IP 20), so the thumb rests on the part. Abducted types stay
  palmar-abducted at the 55 deg limit (CMC 10, MCP 30, IP 30): a rest across the part's far
  side (CMC flexion 30) put the thumb on the part but, since the closing does not test finger
  against finger, into the curled index and middle on the pitcher handle (its free thumb's
  GraV was one point), so the free thumb of the abducted wraps still ends off the part.
* Free fingers of precision grasps rest at MCP 40, PIP 50 (some at MCP 35, PIP 45); DIP
  flexions of 2/3 the PIP are the distal coupling [R27, R28].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from grav_design.errors import GravError
from grav_design.grasp.template_file import read_template_records
from grav_design.hand.names import DOFS, FINGERS

#: DIP/PIP flexion ratio of the closing paths, hand-reference §4.1 [R27, R28].
DIP_PIP_RATIO = 2.0 / 3.0

ROLES = ("grasping", "free")


@dataclass(frozen=True)
class GraspTemplate:
    """One Feix grasp type as a pre-shape, closing paths, roles and a placement kind.

    Attributes
    ----------
    name : str
        Our identifier (``"small_diameter"``).
    feix_number : int
        Number in the GRASP taxonomy [R37].
    feix_name : str
        Name in the taxonomy (``"Small Diameter"``).
    grasp_type : {"power", "intermediate", "precision"}
    opposition : {"palm", "pad", "side"}
    thumb : {"abducted", "adducted"}
    vf2, vf3 : str
        Virtual-finger columns of §6.2 (digits 1 = thumb ... 5 = little).
    roles : dict finger -> "grasping" | "free"
    kind : {"wrap", "hook", "pinch", "lateral", "adduction"}
    open_deg : dict DOF -> degrees
        Pre-shape (missing DOFs are 0).
    closed_deg : dict DOF -> degrees
        End of the closing path of grasping digits (missing DOFs keep the pre-shape; for wraps
        and hooks the finger flexions are derived from ``mcp_pip_ratio`` and the RoM).
    rest_deg : dict DOF -> degrees
        End of the path of free digits (missing DOFs keep the pre-shape).
    mcp_pip_ratio : float
        MCP : PIP flexion ratio of the wrap/hook closing paths.
    thumb_target : str
        For pinch/lateral: the point the thumb pad closes onto (see ``auto.py``).
    axis_tilt_deg : float
        Wraps: the object's long axis is tilted from the hand's +X (radial) towards +Z
        (distal) by this angle about the palm normal (a handle crosses the palm obliquely).
    size_mm : (float, float)
        Thickness of the part (mm) the grasp type is made for, measured along the opposition
        (palm to far side for palm opposition, between the pads otherwise). A part outside it
        is refused with a sentence; :func:`grav_design.grasp.auto.template_applies` uses it.
    description : str
    citations : tuple of str
        Keys of the data file's references (``"R37"`` = Feix et al. 2016).
    """

    name: str
    feix_number: int
    feix_name: str
    grasp_type: str
    opposition: str
    thumb: str
    vf2: str
    vf3: str
    roles: Mapping[str, str]
    kind: str
    open_deg: Mapping[str, float] = field(default_factory=dict)
    closed_deg: Mapping[str, float] = field(default_factory=dict)
    rest_deg: Mapping[str, float] = field(default_factory=dict)
    mcp_pip_ratio: float = 0.7
    thumb_target: str = ""
    axis_tilt_deg: float = 0.0
    size_mm: tuple[float, float] = (1.0, 160.0)
    description: str = ""
    #: out of repr and ==: batch job hashes (grav_design.batch.spec.template_hash) stay as they were
    citations: tuple[str, ...] = field(default=(), repr=False, compare=False)

    @property
    def grasping_fingers(self) -> tuple[str, ...]:
        return tuple(f for f in FINGERS if self.roles[f] == "grasping")

    @property
    def free_fingers(self) -> tuple[str, ...]:
        return tuple(f for f in FINGERS if self.roles[f] == "free")

    @property
    def wrapping_fingers(self) -> tuple[str, ...]:
        """Wraps and hooks: the grasping fingers that curl round the part (those without their
        own path end in ``closed_deg``); empty for the other kinds."""
        if self.kind not in ("wrap", "hook"):
            return ()
        return tuple(
            f
            for f in FINGERS[1:]
            if self.roles[f] == "grasping" and not any(k.startswith(f + "_") for k in self.closed_deg)
        )

    def angles(self, which: str) -> np.ndarray:
        """(21,) radians of ``open_deg`` / ``closed_deg`` / ``rest_deg`` (missing = pre-shape)."""
        base = _vector(self.open_deg)
        if which == "open":
            return base
        table = {"closed": self.closed_deg, "rest": self.rest_deg}[which]
        out = base.copy()
        for k, v in table.items():
            out[DOFS.index(k)] = np.radians(v)
        return out

    def summary(self) -> dict:
        """JSON-friendly row for ``templates list``."""
        return {
            "name": self.name,
            "feix_number": self.feix_number,
            "feix_name": self.feix_name,
            "type": self.grasp_type,
            "opposition": self.opposition,
            "thumb": self.thumb,
            "vf2": self.vf2,
            "vf3": self.vf3,
            "kind": self.kind,
            "size_mm": list(self.size_mm),
            "grasping": list(self.grasping_fingers),
            "free": list(self.free_fingers),
            "description": self.description,
        }


def _vector(table: Mapping[str, float]) -> np.ndarray:
    out = np.zeros(len(DOFS))
    for k, v in table.items():
        out[DOFS.index(k)] = np.radians(v)
    return out


def _template(record: Mapping) -> GraspTemplate:
    """A GraspTemplate from one checked record of the data file (roles read-only, citations a tuple)."""
    return GraspTemplate(
        **{**record, "roles": MappingProxyType(dict(record["roles"])), "citations": tuple(record["citations"])}
    )


def _make() -> dict[str, GraspTemplate]:
    """name -> template, in Feix order, from the packaged data file ``feix_templates.json``."""
    t = [_template(r) for r in read_template_records()]
    t.sort(key=lambda x: x.feix_number)
    return {x.name: x for x in t}


#: name -> GraspTemplate: the 33 Feix types, in Feix order.
TEMPLATES: Mapping[str, GraspTemplate] = MappingProxyType(_make())

#: Palm-opposition templates (VF1 = the palm): placed by bringing the palm onto the part.
PALM_OPPOSITION: tuple[str, ...] = tuple(n for n, x in TEMPLATES.items() if x.opposition == "palm")

#: Accepted alternative spellings.
TEMPLATE_ALIASES: Mapping[str, str] = MappingProxyType(
    {
        "fixed_hook": "hook",
        "power": "medium_wrap",
        "power_grip": "medium_wrap",
        "pinch": "palmar_pinch",
        "key": "lateral",
        "pincer": "inferior_pincer",
        "cigarette": "adduction_grip",
        **{str(x.feix_number): x.name for x in TEMPLATES.values()},
    }
)


def get_template(name: "str | GraspTemplate") -> GraspTemplate:
    """The template called ``name`` (our name, an alias such as ``fixed_hook`` or a Feix number)."""
    if isinstance(name, GraspTemplate):
        return name
    key = str(name).strip().lower().replace("-", "_").replace(" ", "_")
    key = TEMPLATE_ALIASES.get(key, key)
    if key not in TEMPLATES:
        raise GravError(f"unknown grasp template '{name}'; known templates: {', '.join(TEMPLATES)}.")
    return TEMPLATES[key]
