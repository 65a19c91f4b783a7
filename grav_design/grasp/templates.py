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

Angles in this file are degrees (people read them); the code converts to radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from grav_design.errors import GravError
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


def _roles(grasping: str) -> Mapping[str, str]:
    """'TIMRL' letters -> roles (T thumb, I index, M middle, R ring, L little)."""
    letters = dict(zip("TIMRL", FINGERS))
    g = {letters[c] for c in grasping}
    return MappingProxyType({f: ("grasping" if f in g else "free") for f in FINGERS})


def _fingers(
    mcp: float, pip: float, dip: float | None = None, abd: float = 0.0, which: str = "IMRL"
) -> dict[str, float]:
    names = dict(zip("IMRL", FINGERS[1:]))
    out: dict[str, float] = {}
    for c in which:
        f = names[c]
        out[f"{f}_MCP:flexion"] = mcp
        out[f"{f}_MCP:abduction"] = abd
        out[f"{f}_PIP:flexion"] = pip
        out[f"{f}_DIP:flexion"] = DIP_PIP_RATIO * pip if dip is None else dip
    return out


def _thumb(cmc_flex: float, cmc_abd: float, mcp_flex: float, ip_flex: float, mcp_abd: float = 0.0) -> dict[str, float]:
    return {
        "thumb_CMC:flexion": cmc_flex,
        "thumb_CMC:abduction": cmc_abd,
        "thumb_MCP:flexion": mcp_flex,
        "thumb_MCP:abduction": mcp_abd,
        "thumb_IP:flexion": ip_flex,
    }


_FLAT = _fingers(0.0, 0.0, 0.0)
_CURLED_FREE = _fingers(35.0, 45.0)  # relaxed flexion of free fingers in precision grasps
#: Palm-opposition pre-shape: fingers straight with the MCPs slightly extended and the thumb
#: extended radially in the palm plane (CMC flexion -20, abduction 0), so that the palm can be
#: brought onto the part before anything else touches it.
_PALM_OPEN = {**_fingers(-10.0, 0.0, 0.0), **_thumb(-20.0, 0.0, 0.0, 0.0)}
_PINCH_THUMB_OPEN = _thumb(-10.0, 55.0, 0.0, 0.0)


def _spread(i: float, m: float, r: float, lt: float) -> dict[str, float]:
    """MCP abductions (degrees, + = away from the middle finger) of index, middle, ring, little."""
    return {"index_MCP:abduction": i, "middle_MCP:abduction": m, "ring_MCP:abduction": r, "little_MCP:abduction": lt}


def _pad(
    name,
    num,
    feix,
    gtype,
    opp,
    thumb,
    vf2,
    vf3,
    grasping,
    closed_fingers,
    target,
    size,
    desc,
    kind="pinch",
    open_fingers=None,
    free_rest=None,
    thumb_open=None,
    spread=None,
):
    """A thumb-versus-fingers template (pad or side opposition)."""
    letters = "".join(c for c in "IMRL" if c in grasping)
    rest_letters = "".join(c for c in "IMRL" if c not in grasping)
    opn = _fingers(10.0, 10.0)
    if rest_letters:
        opn.update(_fingers(30.0, 40.0, which=rest_letters))
    opn.update(open_fingers or {})
    opn.update(thumb_open or _PINCH_THUMB_OPEN)
    closed = dict(closed_fingers)
    if spread:
        closed.update({k: v for k, v in spread.items() if k.split("_")[0][0].upper() in letters})
    return GraspTemplate(
        name=name,
        feix_number=num,
        feix_name=feix,
        grasp_type=gtype,
        opposition=opp,
        thumb=thumb,
        vf2=vf2,
        vf3=vf3,
        roles=_roles(grasping),
        kind=kind,
        open_deg=opn,
        closed_deg=closed,
        rest_deg=free_rest
        if free_rest is not None
        else (_fingers(40.0, 50.0, which=rest_letters) if rest_letters else {}),
        thumb_target=target,
        size_mm=size,
        description=desc,
    )


def _wrap(
    name,
    num,
    feix,
    thumb,
    vf2,
    vf3,
    grasping,
    ratio,
    size,
    desc,
    thumb_rest,
    kind="wrap",
    tilt=0.0,
    spread=None,
    thumb_closed=None,
    free_fingers_rest=None,
    gtype="power",
    closed_fingers=None,
):
    """A palm-opposition template (wrap or hook): palm onto the part, then the fingers close.

    Grasping fingers curl round the part (MCP = ``ratio`` x PIP) unless ``closed_fingers``
    gives their own path end (the extended index of type 17)."""
    opn = dict(_PALM_OPEN)
    if kind == "hook":
        opn.update(_thumb(0.0, 10.0, 0.0, 0.0))
    if spread:
        opn.update(spread)
    rest = dict(thumb_rest)
    if free_fingers_rest:
        rest.update(free_fingers_rest)
    return GraspTemplate(
        name=name,
        feix_number=num,
        feix_name=feix,
        grasp_type=gtype,
        opposition="palm",
        thumb=thumb,
        vf2=vf2,
        vf3=vf3,
        roles=_roles(grasping),
        kind=kind,
        open_deg=opn,
        closed_deg={**(thumb_closed or {}), **(closed_fingers or {})},
        rest_deg=rest,
        mcp_pip_ratio=ratio,
        axis_tilt_deg=tilt,
        size_mm=size,
        description=desc,
    )


def _make() -> dict[str, GraspTemplate]:
    # Free-thumb path ends of the palm types, for the anatomical thumb (CMC flexion across the
    # palm, palmar abduction 0-55 deg, hand/model.py): the thumb closes from its approach pose
    # (palmar-abducted or extended) towards these and stops where it meets the part. Adducted
    # types end alongside the index (abduction 10), so the thumb rests on the part. Abducted
    # types stay palmar-abducted at the 55 deg limit: a rest across the part's far side (CMC
    # flexion 30) put the thumb on the part but, since the closing does not test finger against
    # finger, into the curled index and middle on the pitcher handle (its free thumb's GraV
    # was one point), so the free thumb of the abducted wraps still ends off the part.
    thumb_free_abd = _thumb(10.0, 55.0, 30.0, 30.0)
    thumb_free_add = _thumb(20.0, 10.0, 20.0, 20.0)
    t: list[GraspTemplate] = [
        # --- Palm opposition (VF1 = palm): wraps and the hook ----------------------------------
        _wrap(
            "large_diameter",
            1,
            "Large Diameter",
            "abducted",
            "2-5",
            "-",
            "IMRL",
            0.55,
            (30, 110),
            "power wrap around a thick cylinder (about 45-100 mm)",
            thumb_free_abd,
        ),
        _wrap(
            "small_diameter",
            2,
            "Small Diameter",
            "abducted",
            "2-5",
            "-",
            "IMRL",
            0.9,
            (5, 35),
            "power wrap around a thin cylinder or handle (about 10-30 mm)",
            thumb_free_abd,
        ),
        _wrap(
            "medium_wrap",
            3,
            "Medium Wrap",
            "abducted",
            "2-5",
            "-",
            "IMRL",
            0.7,
            (15, 60),
            "power wrap around a medium cylinder (about 25-50 mm)",
            thumb_free_abd,
        ),
        _wrap(
            "adducted_thumb",
            4,
            "Adducted Thumb",
            "adducted",
            "2-5",
            "1",
            "TIMRL",
            0.7,
            (15, 60),
            "power wrap with the adducted thumb lying along the part as a support (VF3)",
            {},
            thumb_closed=_thumb(15.0, 15.0, 50.0, 80.0),
        ),
        _wrap(
            "light_tool",
            5,
            "Light Tool",
            "adducted",
            "2-5",
            "(1)",
            "IMRL",
            0.8,
            (5, 35),
            "light power wrap of a tool handle; the optional thumb support (VF3, bracketed) rests adducted and free",
            thumb_free_add,
        ),
        _wrap(
            "power_disk",
            10,
            "Power Disk",
            "abducted",
            "2-5",
            "-",
            "IMRL",
            0.5,
            (40, 120),
            "palm on a disk, fingers spread round its rim",
            thumb_free_abd,
            spread=_spread(10.0, 0.0, 10.0, 20.0),
        ),
        _wrap(
            "power_sphere",
            11,
            "Power Sphere",
            "abducted",
            "2-5",
            "-",
            "IMRL",
            0.6,
            (40, 110),
            "palm on a ball, fingers spread round it",
            thumb_free_abd,
            spread=_spread(12.0, 2.0, 10.0, 20.0),
        ),
        _wrap(
            "hook",
            15,
            "Fixed Hook",
            "adducted",
            "2-5",
            "-",
            "IMRL",
            0.15,
            (6, 45),
            "index-little hooked round a handle by PIP and DIP flexion (MCP = 0.15 x PIP), the handle in the "
            "finger crease, thumb adducted and free",
            _thumb(0.0, 10.0, 10.0, 10.0),
            kind="hook",
        ),
        _wrap(
            "index_finger_extension",
            17,
            "Index Finger Extension",
            "adducted",
            "3-5",
            "2",
            "MRL",
            0.8,
            (8, 40),
            "knife grip: middle-little wrap a handle crossing the palm obliquely (50 deg), "
            "index extended along the tool and free, thumb adducted and free",
            thumb_free_add,
            tilt=50.0,
            free_fingers_rest=_fingers(10.0, 10.0, which="I"),
        ),
        _wrap(
            "palmar",
            30,
            "Palmar",
            "adducted",
            "2-5",
            "-",
            "IMRL",
            1.0,
            (5, 70),
            "flat part pressed against the palm by the fingers (MCP leads), thumb adducted and free",
            thumb_free_add,
        ),
        # --- Pad opposition (VF1 = thumb) ---------------------------------------------------------
        _pad(
            "prismatic_4_finger",
            6,
            "Prismatic 4 Finger",
            "precision",
            "pad",
            "abducted",
            "2-5",
            "-",
            "TIMRL",
            _fingers(50.0, 20.0, 10.0),
            "pads:IMRL",
            (2, 100),
            "thumb pad against the pads of the four nearly straight fingers",
        ),
        _pad(
            "prismatic_3_finger",
            7,
            "Prismatic 3 Finger",
            "precision",
            "pad",
            "abducted",
            "2-4",
            "-",
            "TIMR",
            _fingers(50.0, 20.0, 10.0, which="IMR"),
            "pads:IMR",
            (2, 100),
            "thumb pad against the index, middle and ring pads; little relaxed and free",
        ),
        _pad(
            "prismatic_2_finger",
            8,
            "Prismatic 2 Finger",
            "precision",
            "pad",
            "abducted",
            "2-3",
            "-",
            "TIM",
            _fingers(50.0, 20.0, 10.0, which="IM"),
            "pads:IM",
            (2, 90),
            "thumb pad against the index and middle pads; ring and little relaxed and free",
        ),
        _pad(
            "palmar_pinch",
            9,
            "Palmar Pinch",
            "precision",
            "pad",
            "abducted",
            "2",
            "-",
            "TI",
            _fingers(55.0, 30.0, 15.0, which="I"),
            "index_pad",
            (1, 80),
            "thumb pad against index pad (distal joints nearly straight); middle-little relaxed and free",
            open_fingers=_fingers(10.0, 10.0),
            free_rest=_CURLED_FREE,
        ),
        _pad(
            "precision_disk",
            12,
            "Precision Disk",
            "precision",
            "pad",
            "abducted",
            "2-5",
            "-",
            "TIMRL",
            _fingers(40.0, 40.0),
            "pads:IMRL",
            (20, 100),
            "thumb and the four spread finger pads round the rim of a disk",
            spread=_spread(10.0, 0.0, 10.0, 20.0),
        ),
        _pad(
            "precision_sphere",
            13,
            "Precision Sphere",
            "precision",
            "pad",
            "abducted",
            "2-5",
            "-",
            "TIMRL",
            _fingers(45.0, 55.0),
            "pads:IMRL",
            (20, 100),
            "thumb and the four spread, curved finger pads on a ball",
            spread=_spread(12.0, 2.0, 10.0, 20.0),
        ),
        _pad(
            "tripod",
            14,
            "Tripod",
            "precision",
            "pad",
            "abducted",
            "2-3",
            "-",
            "TIM",
            {**_fingers(45.0, 45.0, abd=-5.0, which="I"), **_fingers(45.0, 50.0, abd=5.0, which="M")},
            "index_middle_pads",
            (2, 70),
            "thumb pad opposing the index and middle pads; ring and little relaxed and free",
            open_fingers={**_fingers(10.0, 15.0, which="IM"), **_fingers(35.0, 45.0, which="RL")},
        ),
        _pad(
            "extension_type",
            18,
            "Extension Type",
            "power",
            "pad",
            "abducted",
            "2-5",
            "-",
            "TIMRL",
            _fingers(45.0, 10.0, 5.0),
            "pads:IMRL",
            (2, 100),
            "thumb pad against the four extended fingers (MCP flexed, PIP and DIP nearly straight)",
        ),
        _pad(
            "distal_type",
            19,
            "Distal Type",
            "power",
            "pad",
            "abducted",
            "2-5",
            "-",
            "TIMRL",
            _fingers(40.0, 70.0, 50.0),
            "pads:IMRL",
            (2, 90),
            "thumb opposing the distal phalanges of the four flexed fingers",
        ),
        _pad(
            "writing_tripod",
            20,
            "Writing Tripod",
            "precision",
            "side",
            "abducted",
            "3",
            "(2)",
            "TIM",
            {**_fingers(40.0, 35.0, 15.0, which="I"), **_fingers(50.0, 70.0, 45.0, abd=5.0, which="M")},
            "index_pad_middle_side",
            (1, 25),
            "pen grip: thumb pad and index pad on the stem, resting on the radial side of the middle "
            "finger's distal phalanx; ring and little curled and free",
            open_fingers={
                **_fingers(10.0, 10.0, which="I"),
                **_fingers(25.0, 40.0, which="M"),
                **_fingers(40.0, 55.0, which="RL"),
            },
            free_rest=_fingers(45.0, 60.0, which="RL"),
        ),
        _pad(
            "tripod_variation",
            21,
            "Tripod Variation",
            "intermediate",
            "side",
            "abducted",
            "3-4",
            "-",
            "TMR",
            {**_fingers(40.0, 50.0, abd=5.0, which="M"), **_fingers(45.0, 55.0, which="R")},
            "side:MR",
            (1, 40),
            "thumb against the radial sides of the middle and ring fingers; index and little free",
            open_fingers={**_fingers(20.0, 20.0, which="I"), **_fingers(15.0, 20.0, which="MR")},
        ),
        _pad(
            "parallel_extension",
            22,
            "Parallel Extension",
            "precision",
            "pad",
            "adducted",
            "2-5",
            "-",
            "TIMRL",
            _fingers(50.0, 5.0, 0.0),
            "pads:IMRL",
            (1, 80),
            "adducted thumb pad parallel to the four straight fingers' pads (a card, a plate, a book)",
            open_fingers=_fingers(5.0, 0.0, 0.0),
            thumb_open=_thumb(-10.0, 30.0, 0.0, 0.0),
        ),
        _pad(
            "adduction_grip",
            23,
            "Adduction Grip",
            "intermediate",
            "side",
            "abducted",
            "2",
            "-",
            "IM",
            {
                "index_MCP:abduction": -20.0,
                "middle_MCP:abduction": 20.0,
                **{k: v for k, v in _fingers(15.0, 15.0, which="IM").items() if "abduction" not in k},
            },
            "index_middle_sides",
            (1, 30),
            "part held between the sides of the index and middle fingers (closing by adduction); thumb not used, "
            "thumb, ring and little free",
            kind="adduction",
            open_fingers={
                **_fingers(15.0, 15.0, which="IM"),
                "index_MCP:abduction": 15.0,
                "middle_MCP:abduction": -15.0,
            },
            free_rest=_fingers(40.0, 50.0, which="RL"),
            thumb_open=_thumb(0.0, 20.0, 0.0, 0.0),
        ),
        _pad(
            "tip_pinch",
            24,
            "Tip Pinch",
            "precision",
            "pad",
            "abducted",
            "2",
            "-",
            "TI",
            _fingers(45.0, 65.0, 50.0, which="I"),
            "index_centre",
            (1, 50),
            "thumb tip against index tip (index DIP well flexed); middle-little relaxed and free",
            open_fingers=_fingers(10.0, 15.0),
            free_rest=_CURLED_FREE,
        ),
        _pad(
            "lateral_tripod",
            25,
            "Lateral Tripod",
            "intermediate",
            "side",
            "adducted",
            "3",
            "-",
            "TM",
            _fingers(50.0, 60.0, 40.0, which="M"),
            "side:M",
            (1, 30),
            "thumb presses the part onto the radial side of the middle finger; index, ring and little free",
            open_fingers={**_fingers(30.0, 30.0, which="I"), **_fingers(20.0, 30.0, which="M")},
        ),
        _pad(
            "sphere_4_finger",
            26,
            "Sphere 4 Finger",
            "power",
            "pad",
            "abducted",
            "2-4",
            "-",
            "TIMR",
            _fingers(45.0, 50.0, which="IMR"),
            "pads:IMR",
            (20, 100),
            "thumb, index, middle and ring round a ball (pads, curved); little free",
            spread=_spread(10.0, 0.0, 10.0, 0.0),
        ),
        _pad(
            "quadpod",
            27,
            "Quadpod",
            "precision",
            "pad",
            "abducted",
            "2-4",
            "-",
            "TIMR",
            _fingers(40.0, 45.0, which="IMR"),
            "pads:IMR",
            (2, 80),
            "thumb pad opposing the index, middle and ring pads; little relaxed and free",
        ),
        _pad(
            "sphere_3_finger",
            28,
            "Sphere 3 Finger",
            "power",
            "pad",
            "abducted",
            "2-3",
            "-",
            "TIM",
            _fingers(45.0, 50.0, which="IM"),
            "pads:IM",
            (15, 90),
            "thumb, index and middle round a ball (pads, curved); ring and little free",
            spread=_spread(10.0, 0.0, 0.0, 0.0),
        ),
        _pad(
            "ring",
            31,
            "Ring",
            "power",
            "pad",
            "abducted",
            "2",
            "-",
            "TI",
            _fingers(55.0, 70.0, 45.0, which="I"),
            "index_middle_palmar",
            (5, 70),
            "thumb and curled index form a ring round the part (thumb pad against the index's middle phalanx); "
            "middle-little relaxed and free",
            open_fingers=_fingers(10.0, 15.0),
            free_rest=_CURLED_FREE,
        ),
        _pad(
            "inferior_pincer",
            33,
            "Inferior Pincer",
            "precision",
            "pad",
            "abducted",
            "2",
            "-",
            "TI",
            _fingers(30.0, 40.0, 30.0, which="I"),
            "index_centre",
            (1, 40),
            "thumb pad under the tip of the slightly flexed index (picking up a small thing); middle-little free",
            open_fingers=_fingers(5.0, 10.0),
            free_rest=_CURLED_FREE,
        ),
        # --- Side opposition (VF1 = thumb, VF2 = the side of the index) -----------------------------
        _pad(
            "lateral",
            16,
            "Lateral",
            "intermediate",
            "side",
            "adducted",
            "2",
            "-",
            "TI",
            _fingers(55.0, 75.0, 50.0, abd=20.0, which="I"),
            "index_radial_middle",
            (1, 45),
            "key grip: thumb pad presses the part onto the radial side of the curled index's middle phalanx; "
            "the index closes radially (MCP abduction); middle-little curled and free",
            kind="lateral",
            open_fingers={
                **_fingers(55.0, 75.0, 50.0, abd=-15.0, which="I"),
                **_fingers(55.0, 75.0, 50.0, which="MRL"),
            },
            free_rest=_fingers(60.0, 80.0, 53.0, which="MRL"),
            thumb_open=_thumb(0.0, 25.0, 0.0, 0.0),
        ),
        _pad(
            "stick",
            29,
            "Stick",
            "intermediate",
            "side",
            "adducted",
            "2",
            "-",
            "TI",
            _fingers(40.0, 50.0, 30.0, abd=20.0, which="I"),
            "index_radial_middle",
            (1, 25),
            "a stick held between the thumb pad and the radial side of the less curled index; middle-little free",
            kind="lateral",
            open_fingers={
                **_fingers(40.0, 50.0, 30.0, abd=-15.0, which="I"),
                **_fingers(45.0, 60.0, 40.0, which="MRL"),
            },
            free_rest=_fingers(50.0, 65.0, 45.0, which="MRL"),
            thumb_open=_thumb(0.0, 25.0, 0.0, 0.0),
        ),
        _pad(
            "ventral",
            32,
            "Ventral",
            "intermediate",
            "side",
            "adducted",
            "2",
            "-",
            "TI",
            _fingers(60.0, 90.0, 60.0, abd=20.0, which="I"),
            "index_radial_proximal",
            (1, 30),
            "the part pressed by the thumb onto the radial side of the index's proximal phalanx (index tightly curled); "
            "middle-little free",
            kind="lateral",
            open_fingers={
                **_fingers(60.0, 90.0, 60.0, abd=-15.0, which="I"),
                **_fingers(55.0, 75.0, 50.0, which="MRL"),
            },
            free_rest=_fingers(60.0, 80.0, 53.0, which="MRL"),
            thumb_open=_thumb(0.0, 25.0, 0.0, 0.0),
        ),
    ]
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
