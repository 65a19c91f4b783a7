"""Published anthropometric ratios, thicknesses, ranges of motion and preset sizes.

Every number cites its row in ``/work/shared/docs/hand-reference.md`` by the reference key
([R1], [R4], [R13], [R14]). Ratios are dimensionless (× hand length HL or × hand breadth HB);
angles are degrees; everything derived from them is converted to metres/radians by
:mod:`grav_design.hand.model`.
"""

from __future__ import annotations

# --- §1.1 Segment lengths as fractions of HL (Buchholz, Armstrong & Goldstein 1992 [R1]) ---
# Joint centre to joint centre; the distal segment runs to the fingertip.
SEGMENT_LENGTH_HL: dict[tuple[str, str], float] = {
    ("thumb", "metacarpal"): 0.251,  # CMC -> MCP [R1]
    ("thumb", "proximal"): 0.196,  # MCP -> IP [R1]
    ("thumb", "distal"): 0.158,  # IP -> tip [R1]
    ("index", "proximal"): 0.245,  # [R1]
    ("index", "middle"): 0.143,  # [R1]
    ("index", "distal"): 0.097,  # [R1]
    ("middle", "proximal"): 0.266,  # [R1]
    ("middle", "middle"): 0.170,  # [R1]
    ("middle", "distal"): 0.108,  # [R1]
    ("ring", "proximal"): 0.244,  # [R1]
    ("ring", "middle"): 0.165,  # [R1]
    ("ring", "distal"): 0.107,  # [R1]
    ("little", "proximal"): 0.204,  # [R1]
    ("little", "middle"): 0.117,  # [R1]
    ("little", "distal"): 0.093,  # [R1]
}

# --- §1.2 Base joint centres (Buchholz 1992 [R1]): (distal × HL, radial × HB) ---
# The reference's X (distal) is our +Z, its Y (radial) is our +X. Ring and little rows are
# reconstructed (confidence D) from two code bases that cite [R1].
BASE_JOINT_RATIOS: dict[str, tuple[float, float]] = {
    "thumb_CMC": (0.073, +0.196),  # [R1] (B)
    "index_MCP": (0.447, +0.251),  # [R1] (B)
    "middle_MCP": (0.446, 0.0),  # [R1] (B), reference axis
    "ring_MCP": (0.409, -0.206),  # [R1] (D)
    "little_MCP": (0.368, -0.402),  # [R1] (D)
}

# Palmar offset of the thumb CMC (trapezium) below the plane of the finger metacarpals, × HB.
# Not in [R1] (its model is planar); our assumption: the trapezio-metacarpal joint lies about
# 7 mm palmar of the third-metacarpal axis in a man's hand (0.08 × 88 mm).
THUMB_CMC_PALMAR_HB: float = 0.08

# Rest orientation of the thumb chain (B_thumb), degrees; see docs/hand.md "Thumb".
# radial: angle of the thumb axis from +Z towards +X (radial) in the palm plane;
# palmar: elevation of the thumb axis out of the palm plane towards -Y;
# pronation: rotation about the thumb axis that turns its pad from facing palmar (like the
# fingers) towards the ulnar side (the index finger). Cooney et al. 1981 [R19] report the
# trapezium axes at 48° flexion, 38° abduction, 80° pronation relative to the third metacarpal;
# we take a flatter rest pose (thumb alongside the palm) so that zero angles mean the flat hand.
THUMB_REST_RADIAL_DEG: float = 45.0
THUMB_REST_PALMAR_DEG: float = 15.0
THUMB_REST_PRONATION_DEG: float = 70.0

# --- §2 Segment thickness × HB (Sancho-Bru et al. 2011 [R13], confidence C) ---
# Treated as the diameter of the segment: capsule radius = thickness / 2.
SEGMENT_THICKNESS_HB: dict[tuple[str, str], float] = {
    ("thumb", "metacarpal"): 0.438,  # thenar [R13]
    ("thumb", "proximal"): 0.229,  # mean(0.231, 0.227) [R13]
    ("thumb", "distal"): 0.212,  # mean(0.239, 0.185) [R13]
    ("index", "proximal"): 0.229,  # [R13]
    ("index", "middle"): 0.198,  # [R13]
    ("index", "distal"): 0.176,  # [R13]
    ("middle", "proximal"): 0.216,  # [R13]
    ("middle", "middle"): 0.197,  # [R13]
    ("middle", "distal"): 0.180,  # [R13]
    ("ring", "proximal"): 0.203,  # [R13]
    ("ring", "middle"): 0.182,  # [R13]
    ("ring", "distal"): 0.168,  # [R13]
    ("little", "proximal"): 0.183,  # [R13]
    ("little", "middle"): 0.165,  # [R13]
    ("little", "distal"): 0.149,  # [R13]
}
# Finger metacarpals (the palm): 1.2 × the proximal-phalanx value [R13].
METACARPAL_THICKNESS_FACTOR: float = 1.2

# Palm slab outline at the wrist crease (z = 0), × HB: radial corner at the thumb CMC's
# radial position [R1]; ulnar corner our assumption (the wrist is narrower than the palm at
# the MCP heads: 0.35 HB ulnar of the third-metacarpal axis).
PALM_WRIST_RADIAL_HB: float = 0.196
PALM_WRIST_ULNAR_HB: float = -0.35

# --- §3.1 Active range of motion, degrees (AAOS [R14], confidence C) ---
# Negative flexion = extension/hyperextension; abduction positive away from the middle finger.
ROM_DEFAULT_DEG: dict[str, tuple[float, float]] = {
    # Thumb CMC, clinical convention (§3.5): "flexion" in the plane of the palm 0-15,
    # extension 0-20 [R14]; "abduction" = palmar abduction perpendicular to the palm 0-70 [R14].
    "thumb_CMC:flexion": (-20.0, 15.0),
    "thumb_CMC:abduction": (0.0, 70.0),
    # Thumb MCP flexion 0-50, extension about 0-10 [R14].
    "thumb_MCP:flexion": (-10.0, 50.0),
    # Thumb MCP abduction: not in [R14]; a small collateral play of ±10° (our assumption).
    "thumb_MCP:abduction": (-10.0, 10.0),
    # Thumb IP flexion 0-80, hyperextension 0-20 [R14].
    "thumb_IP:flexion": (-20.0, 80.0),
    **{
        dof: rng
        for finger in ("index", "middle", "ring", "little")
        for dof, rng in (
            (f"{finger}_MCP:flexion", (-45.0, 90.0)),  # flexion 0-90, hyperextension 0-45 [R14]
            (f"{finger}_MCP:abduction", (-20.0, 20.0)),  # about 20 each way (clinical tables, §3.1)
            (f"{finger}_PIP:flexion", (0.0, 100.0)),  # 0-100, extension 0 [R14]
            (f"{finger}_DIP:flexion", (-10.0, 90.0)),  # 0-90, hyperextension 0-10 [R14]
        )
    },
}

# --- §1.5 Preset hand sizes (mm) ---
# ANSUR II percentiles [R4] (confidence A). Pairing the same percentile of HL and HB is an
# approximation (their correlation is 0.58 for men, 0.57 for women).
PRESET_SIZES_MM: dict[str, tuple[float, float, str]] = {
    "adult-male-50": (193.0, 88.0, "ANSUR II men, 50th percentile hand length and breadth [R4]."),
    "adult-female-50": (180.0, 78.0, "ANSUR II women, 50th percentile hand length and breadth [R4]."),
    "adult-male-5": (177.0, 81.0, "ANSUR II men, 5th percentile hand length and breadth [R4]."),
    "adult-male-95": (210.0, 96.0, "ANSUR II men, 95th percentile hand length and breadth [R4]."),
    "adult-female-5": (165.0, 72.0, "ANSUR II women, 5th percentile hand length and breadth [R4]."),
    "adult-female-95": (199.0, 85.0, "ANSUR II women, 95th percentile hand length and breadth [R4]."),
}

# Child stop-gap (§1.5, D, an assumption): no child hand tables were retrievable, so the
# hand is HL = 0.11 × stature (the adult ratio, ANSUR II [R4]) with adult proportions (§1.1
# coefficients, HB/HL = 0.445, the mean of the men's 0.457 and women's 0.432 [R4]).
# Stature of a 10-year-old: about 1380 mm (50th percentile of the CDC 2000 growth charts for
# boys and girls; our assumption, not in the reference).
CHILD_STATURE_MM: dict[str, float] = {"child-10": 1380.0}
HL_PER_STATURE: float = 0.11
HB_PER_HL_ADULT: float = 0.445
