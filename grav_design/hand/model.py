"""The resolved hand: segment lengths, joint positions, capsules, palm and forward kinematics.

Conventions (docs/architecture.md, docs/hand.md): hand frame with origin at the wrist, +Z
distal along the third metacarpal, +X radial, +Y dorsal (palmar is -Y). Per finger, joint
``k`` has rotation ``R_k`` (columns = joint x, y, z axes) and position ``p_k``::

    R0 = B  · Ry(s·abd0) · Rx(flex0)        p1  = p0 + R0 · (0, 0, L0)
    R1 = R0 · Ry(s·abd1) · Rx(flex1)        p2  = p1 + R1 · (0, 0, L1)
    R2 = R1 · Rx(flex2)                     tip = p2 + R2 · (0, 0, L2)

``Rx(θ)·ẑ = (0, −sin θ, cos θ)``: positive flexion bends towards the palm. All batch
operations are plain numpy over the leading axis N (no Python loop over N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from statistics import NormalDist
from types import MappingProxyType
from typing import Iterable, Mapping

import numpy as np

from grav_design.errors import GravError
from grav_design.hand import anthropometry as A
from grav_design.hand.names import (
    DOFS,
    ELEMENTS,
    FINGER_DOFS,
    FINGER_JOINTS,
    FINGERS,
    JOINTS,
    N_DOFS,
    N_JOINTS,
    SEGMENTS,
    finger_joint_indices,
)
from grav_design.hand.spec import HandSpec
from grav_design.io.atomic import atomic_write_text

#: Abduction sign s_f for a right hand: positive abduction spreads away from the middle
#: finger (index, middle radial; ring, little ulnar); thumb: positive = palmar abduction.
ABDUCTION_SIGN_RIGHT: dict[str, float] = {"thumb": 1.0, "index": 1.0, "middle": 1.0, "ring": -1.0, "little": -1.0}

_MIRROR = np.diag([-1.0, 1.0, 1.0])


def thumb_rest_rotation(radial_deg: float, palmar_deg: float, pronation_deg: float) -> np.ndarray:
    """Rest orientation ``B_thumb`` of the right thumb chain (columns = joint x, y, z axes).

    Parameters
    ----------
    radial_deg : float
        Angle of the thumb axis from +Z towards +X (radial), degrees.
    palmar_deg : float
        Elevation of the thumb axis out of the palm plane towards -Y (palmar), degrees.
    pronation_deg : float
        Rotation about the thumb axis turning its pad from facing palmar (as the fingers do)
        towards the ulnar side (the index finger), degrees.

    Returns
    -------
    (3, 3) float
        Proper rotation; column 2 (z) is the thumb axis, column 1 (y) its dorsal (nail) side,
        column 0 (x) = y × z, the axis of thumb flexion; +Rx flexion moves the tip towards
        ``-y`` (across the palm, towards the little finger), abduction (+Ry) towards ``x``
        (palmar).
    """
    a, b, phi = (math.radians(v) for v in (radial_deg, palmar_deg, pronation_deg))
    z = np.array([math.sin(a) * math.cos(b), -math.sin(b), math.cos(a) * math.cos(b)])
    palmar = np.array([0.0, -1.0, 0.0])
    p = palmar - palmar.dot(z) * z
    p /= np.linalg.norm(p)
    u = np.cross(p, z)  # ulnar-distal direction perpendicular to z
    pad = math.cos(phi) * p + math.sin(phi) * u
    y = -pad
    x = np.cross(y, z)
    return np.column_stack([x, y, z])


@dataclass(frozen=True)
class Capsules:
    """Collision capsules of the present segments.

    Attributes
    ----------
    a, b : (N, S, 3) float, metres
        End points (segment joint and the next joint; for the last present segment of a
        finger, the centre of its tip sphere).
    radius : (S,) float, metres
    finger : (S,) str
    segment : (S,) str
    attached_to_palm : (S,) bool or None
        True for segments whose base joint lies on the palm (thumb metacarpal, finger
        proximal phalanges): their capsule overlaps the palm slab in every pose, so a
        collision test against the palm must skip them. Likewise skip pairs of segments of
        one finger that share a joint.
    """

    a: np.ndarray
    b: np.ndarray
    radius: np.ndarray
    finger: np.ndarray
    segment: np.ndarray
    attached_to_palm: np.ndarray | None = None


@dataclass(frozen=True)
class Palm:
    """The static palm: a convex slab from the wrist crease to the MCP heads.

    Attributes
    ----------
    vertices : (12, 3) float, metres, hand frame
        Outline (wrist radial corner, wrist ulnar corner, little, ring, middle, index MCP)
        at ``-thickness/2`` (palmar face, first 6) and ``+thickness/2`` (dorsal face, last 6).
    thickness_m : float
    thenar_a, thenar_b : (3,) float, metres, hand frame
        Axis of the thenar eminence, the soft tissue over the thumb metacarpal on the radial
        palm: a static capsule that belongs to the palm (docs/hand.md "Palm").
    thenar_radius_m : float
    """

    vertices: np.ndarray
    thickness_m: float
    thenar_a: np.ndarray | None = None
    thenar_b: np.ndarray | None = None
    thenar_radius_m: float = 0.0

    @cached_property
    def mesh(self):
        """trimesh.Trimesh convex hull of :attr:`vertices` (hand frame, metres)."""
        import trimesh

        return trimesh.convex.convex_hull(self.vertices)


def rom_z(percentile: float) -> float:
    """Standard normal quantile of ``percentile`` / 100 (0 at the 50th percentile)."""
    p = float(percentile)
    if p == 50.0:
        return 0.0
    return NormalDist().inv_cdf(p / 100.0)


def _as_batch(angles, n_cols: int, what: str) -> tuple[np.ndarray, bool]:
    a = np.asarray(angles, dtype=np.float64)
    single = a.ndim == 1
    if single:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != n_cols:
        raise GravError(f"{what} must have shape ({n_cols},) or (N, {n_cols}) radians (got {np.shape(angles)}).")
    return a, single


def _planar_chain(p0, s, lengths, q, with_rotations=True):
    """Batched FK of a finger (rest rotation = identity, abduction only at the MCP).

    With ``B = I`` the chain is ``R_k = Ry(s·abd0) · Rx(φ_k)`` with the cumulative flexion
    ``φ_k = flex0 + ... + flex_k``, so every frame has the closed form
    ``x = (ca, 0, -sa)``, ``y = (sa·sinφ, cosφ, ca·sinφ)``, ``z = (sa·cosφ, -sinφ, ca·cosφ)``.
    Same outputs as :func:`_finger_chain`.
    """
    n = q.shape[0]
    qt = np.ascontiguousarray(q.T)
    phi = np.empty((3, n))
    phi[0] = qt[0]
    np.add(qt[0], qt[2], out=phi[1])
    np.add(phi[1], qt[3], out=phi[2])
    cphi = np.cos(phi)
    sphi = np.sin(phi)
    ca = np.cos(qt[1])
    sa = np.sin(qt[1])
    if s != 1.0:
        sa *= s
    pos = np.empty((4, 3, n))
    base = np.asarray(p0, dtype=np.float64)[:, None]
    pos[0] = base
    rot = np.empty((4, 3, 3, n)) if with_rotations else None  # [joint, row, column, N]
    axes = []
    for k in range(3):
        y = np.empty((3, n))  # contiguous whether or not the frames are kept: the same numbers
        z = np.empty((3, n))
        np.multiply(sa, sphi[k], out=y[0])
        y[1] = cphi[k]
        np.multiply(ca, sphi[k], out=y[2])
        np.multiply(sa, cphi[k], out=z[0])
        np.negative(sphi[k], out=z[1])
        np.multiply(ca, cphi[k], out=z[2])
        axes.append((y, z))
        pos[k + 1] = pos[k]
        pos[k + 1] += lengths[k] * z
        if with_rotations:
            r = rot[k]
            r[:, 1], r[:, 2] = y, z
            r[0, 0] = ca
            r[1, 0] = 0.0
            np.negative(sa, out=r[2, 0])
    if with_rotations:
        rot[3] = rot[2]
        rot = rot.transpose(3, 0, 1, 2)
    return pos.transpose(2, 0, 1), rot, axes


def _finger_chain(p0, B, s, lengths, q, thumb, with_rotations=True, pronation=(0.0, 0.0, 0.0)):
    """Batched FK of one 3-joint chain.

    ``q`` (N, k) holds the finger's DOFs (thumb: flex0, abd0, flex1, abd1, flex2; fingers:
    flex0, abd0, flex1, flex2). For the thumb, ``pronation = (ψ0, k_f, k_a)`` adds the
    axial rotation of the CMC, ``R0 = B·Ry(s·abd0)·Rx(flex0)·Rz(−s·ψ)`` with
    ``ψ = ψ0 + k_f·flex0 + k_a·abd0`` (see :meth:`Hand.thumb_pronation`). Works on a component-major layout (3, N) so that every
    operation is one contiguous numpy call; returns positions (N, 4, 3) and rotations
    (N, 4, 3, 3) (or None) as transposed views, and per joint its (y, z) axes as (3, N).
    """
    n = q.shape[0]
    qt = np.ascontiguousarray(q.T)
    c = np.cos(qt)
    sn = np.sin(qt)
    if thumb:
        cf0, sf0, ca, sa, cf1, sf1, cb, sb, cf2, sf2 = (
            c[0],
            sn[0],
            c[1],
            s * sn[1],
            c[2],
            sn[2],
            c[3],
            s * sn[3],
            c[4],
            sn[4],
        )
    else:
        cf0, sf0, ca, sa, cf1, sf1, cf2, sf2 = c[0], sn[0], c[1], s * sn[1], c[2], sn[2], c[3], sn[3]
        cb = sb = None
    rot = np.empty((4, 3, 3, n)) if with_rotations else None  # [joint, row, column, N]
    pos = np.empty((4, 3, n))
    # A0 = Ry(s·abd0) · Rx(flex0); columns c0, c1, c2 as (3, N)
    c0 = np.empty((3, n))
    c1 = np.empty((3, n))
    c2 = np.empty((3, n))
    c0[0] = ca
    c0[1] = 0.0
    np.negative(sa, out=c0[2])
    np.multiply(sa, sf0, out=c1[0])
    c1[1] = cf0
    np.multiply(ca, sf0, out=c1[2])
    np.multiply(sa, cf0, out=c2[0])
    np.negative(sf0, out=c2[1])
    np.multiply(ca, cf0, out=c2[2])
    if thumb and any(v != 0.0 for v in pronation):  # · Rz(−s·ψ): columns x, y
        psi = -s * (pronation[0] + pronation[1] * qt[0] + pronation[2] * qt[1])
        cp, sp = np.cos(psi), np.sin(psi)
        c0, c1 = cp * c0 + sp * c1, cp * c1 - sp * c0
    if B is not None:  # R0 = B · A0
        c0, c1, c2 = B @ c0, B @ c1, B @ c2
    base = np.asarray(p0, dtype=np.float64)[:, None]
    pos[0] = base
    np.add(base, lengths[0] * c2, out=pos[1])
    axes = [(c1, c2)]
    if with_rotations:
        rot[0, :, 0], rot[0, :, 1], rot[0, :, 2] = c0, c1, c2
    if cb is not None:  # · Ry(s·abd1)
        c0, c2 = cb * c0 - sb * c2, sb * c0 + cb * c2
    c1, c2 = cf1 * c1 + sf1 * c2, cf1 * c2 - sf1 * c1  # · Rx(flex1)
    np.add(pos[1], lengths[1] * c2, out=pos[2])
    axes.append((c1, c2))
    if with_rotations:
        rot[1, :, 0], rot[1, :, 1], rot[1, :, 2] = c0, c1, c2
    c1, c2 = cf2 * c1 + sf2 * c2, cf2 * c2 - sf2 * c1  # · Rx(flex2)
    np.add(pos[2], lengths[2] * c2, out=pos[3])
    axes.append((c1, c2))
    if with_rotations:
        rot[2, :, 0], rot[2, :, 1], rot[2, :, 2] = c0, c1, c2
        rot[3] = rot[2]
        rot = rot.transpose(3, 0, 1, 2)
    return pos.transpose(2, 0, 1), rot, axes


class Hand:
    """A resolved, immutable hand built from a :class:`HandSpec`.

    Parameters
    ----------
    spec : HandSpec

    Attributes
    ----------
    spec : HandSpec
    side : {"right", "left"}
    name : str
    hand_length_m, hand_breadth_m : float
    rom_min, rom_max : (21,) float, radians, in :data:`~grav_design.hand.names.DOFS` order
    stiffness : (21,) float >= 0, cost weight per DOF
    locked : (21,) bool, DOFs locked by an amputation (rom_min == rom_max == 0)
    segment_length : dict (finger, segment) -> m (0 for amputated segments)
    segment_radius : dict (finger, segment) -> m (capsule radius = thickness / 2)
    present : dict (finger, segment) -> bool
    metacarpal_length, metacarpal_radius : dict finger -> m (index..little; wrist -> MCP,
        part of the static palm)
    base_position : dict finger -> (3,) m, zero-pose position of the finger's first joint
    rest_rotation : dict finger -> (3, 3), the chain's rest orientation ``B``
    abduction_sign : dict finger -> ±1.0, the ``s_f`` of the FK formula
    joint_zero : (21, 3) float, zero-pose joint positions, hand frame, m
    palm : Palm
    """

    def __init__(self, spec: HandSpec):
        if not isinstance(spec, HandSpec):
            raise GravError(f"Hand needs a HandSpec (got {type(spec).__name__}); use get_hand(preset_or_path).")
        self.spec = spec
        self.side = spec.side
        self.name = spec.name
        hl, hb = spec.hand_length_m, spec.hand_breadth_m
        self.hand_length_m, self.hand_breadth_m = hl, hb
        mirror = spec.side == "left"
        amputated_from = {finger: FINGER_JOINTS[finger].index(joint) for finger, joint in spec.amputations.items()}
        self._init_segments(spec, amputated_from)
        self._init_bases(spec, mirror)
        self._init_thumb(spec, mirror)
        self._init_metacarpals(spec)
        self._init_rom(spec, amputated_from)
        # joint model (docs/hand.md "Joint models")
        self.joint_model: str = spec.joint_model
        self.dip_pip_ratio: float = float(spec.dip_pip_ratio)
        self.dip_pip_tolerance: float = math.radians(spec.dip_pip_tolerance_deg)
        self._init_palm(spec, mirror)

        jz = self.fk(np.zeros(N_DOFS))
        jz.setflags(write=False)
        self.joint_zero = jz

        # per-finger: index of the last present segment (-1 if none)
        self._last_present = {
            f: max([k for k, s in enumerate(SEGMENTS[f]) if self.present[(f, s)]], default=-1) for f in FINGERS
        }
        self._frozen = True

    def _init_segments(self, spec: HandSpec, amputated_from: dict[str, int]) -> None:
        """Segment lengths, capsule radii and presence (spec overrides, amputations)."""
        hl, hb = spec.hand_length_m, spec.hand_breadth_m
        length: dict[tuple[str, str], float] = {}
        radius: dict[tuple[str, str], float] = {}
        present: dict[tuple[str, str], bool] = {}
        for finger in FINGERS:
            cut = amputated_from.get(finger, 3)
            for k, seg in enumerate(SEGMENTS[finger]):
                key = f"{finger}:{seg}"
                full = spec.segment_lengths_m.get(key, A.SEGMENT_LENGTH_HL[(finger, seg)] * hl)
                thick = spec.segment_thickness_m.get(key, A.SEGMENT_THICKNESS_HB[(finger, seg)] * hb)
                is_present = k < cut
                present[(finger, seg)] = is_present
                length[(finger, seg)] = float(full) if is_present else 0.0
                radius[(finger, seg)] = float(thick) / 2.0
        self.segment_length: Mapping[tuple[str, str], float] = MappingProxyType(length)
        self.segment_radius: Mapping[tuple[str, str], float] = MappingProxyType(radius)
        self.present: Mapping[tuple[str, str], bool] = MappingProxyType(present)

    def _init_bases(self, spec: HandSpec, mirror: bool) -> None:
        """The fingers' base joints and the palm arch's CMC points and axes."""
        hl, hb = spec.hand_length_m, spec.hand_breadth_m
        # Base joints (§1.2 [R1]): reference X (distal, × HL) -> our +Z; Y (radial, × HB) -> +X.
        base: dict[str, np.ndarray] = {}
        palmar_offset = (
            spec.thumb_cmc_palmar_offset_m if spec.thumb_cmc_palmar_offset_m is not None else A.THUMB_CMC_PALMAR_HB * hb
        )
        for finger in FINGERS:
            jname = f"{finger}_{FINGER_JOINTS[finger][0]}"
            if jname in spec.joint_positions_m:
                p = np.array(spec.joint_positions_m[jname], dtype=float)  # given in this hand's frame
            else:
                zr, xr = A.BASE_JOINT_RATIOS[jname]
                p = np.array([xr * hb, -palmar_offset if finger == "thumb" else 0.0, zr * hl])
                if mirror:
                    p = _MIRROR @ p
            p.setflags(write=False)
            base[finger] = p
        self.base_position: Mapping[str, np.ndarray] = MappingProxyType(base)
        # Palm arch (docs/hand.md): CMC IV / V turn with MCP flexion; (C, flexion, signed rotation, axis)
        arch: dict[str, tuple[np.ndarray, float, float, np.ndarray]] = {}
        self.palm_arch_scale: float = float(spec.palm_arch_scale)  # x the arch angles (0: rigid palm)
        for finger, (fl_deg, rot_deg) in A.PALM_ARCH_DEG.items() if self.palm_arch_scale > 0 else ():
            mcp = np.asarray(base[finger], dtype=float)
            cmc = mcp * (A.FINGER_CMC_DISTAL_HL * hl / mcp[2]) if mcp[2] > 0 else np.zeros(3)
            axis = mcp - cmc
            n = float(np.linalg.norm(axis))
            if n <= 0:
                continue
            # + rotation about the distal axis turns the pad (−Y) towards +X: radial on a right hand
            arch_sign = -1.0 if mirror else 1.0
            unit = axis / n
            for v in (cmc, unit):
                v.setflags(write=False)
            fl, rot = (self.palm_arch_scale * math.radians(v) for v in (fl_deg, arch_sign * rot_deg))
            arch[finger] = (cmc, fl, rot, unit)
        self.palm_arch: Mapping[str, tuple[np.ndarray, float, float, np.ndarray]] = MappingProxyType(arch)
        #: MCP flexion (radians) where the arch starts: the relaxed pose's, so a relaxed or
        #: extended ring / little finger keeps the flat palm
        self.palm_arch_start: float = math.radians(A.PALM_ARCH_START_DEG)

    def _init_thumb(self, spec: HandSpec, mirror: bool) -> None:
        """Rest rotations (the thumb's CMC axes), the pronation coupling, abduction signs."""
        rest = dict(
            radial=A.THUMB_REST_RADIAL_DEG, palmar=A.THUMB_REST_PALMAR_DEG, pronation=A.THUMB_REST_PRONATION_DEG
        )
        rest.update(spec.thumb_rest_deg or {})
        # B_thumb holds the CMC axes: the rest direction of the metacarpal (z), the palmar
        # abduction direction perpendicular to it (x, towards the palm normal: pronation 90°
        # in thumb_rest_rotation) and y = z × x; the pad's rest pronation is the ψ0 offset of
        # the coupled axial rotation (docs/hand.md "Thumb").
        b_thumb = thumb_rest_rotation(rest["radial"], rest["palmar"], 90.0)
        if mirror:
            b_thumb = _MIRROR @ b_thumb @ _MIRROR
        b_thumb.setflags(write=False)
        eye = np.eye(3)
        eye.setflags(write=False)
        self.rest_rotation: Mapping[str, np.ndarray] = MappingProxyType(
            {f: (b_thumb if f == "thumb" else eye) for f in FINGERS}
        )
        self.thumb_rest_deg: Mapping[str, float] = MappingProxyType(rest)
        #: (ψ0 rad, k_f, k_a): thumb CMC pronation ψ = ψ0 + k_f·flexion + k_a·abduction
        self.thumb_pronation_coupling: tuple[float, float, float] = (
            math.radians(rest["pronation"] - 90.0),
            float(A.THUMB_PRONATION_PER_FLEXION),
            float(A.THUMB_PRONATION_PER_ABDUCTION),
        )
        sign = {f: (-s if mirror else s) for f, s in ABDUCTION_SIGN_RIGHT.items()}
        self.abduction_sign: Mapping[str, float] = MappingProxyType(sign)

    def _init_metacarpals(self, spec: HandSpec) -> None:
        """Lengths and radii of the finger metacarpals (static palm)."""
        hb, base = spec.hand_breadth_m, self.base_position
        # Finger metacarpals (static palm): wrist -> MCP; thickness 1.2 × proximal [R13].
        mc_len, mc_rad = {}, {}
        for finger in FINGERS[1:]:
            mc_len[finger] = float(np.linalg.norm(base[finger]))
            key = f"{finger}:metacarpal"
            default = A.METACARPAL_THICKNESS_FACTOR * spec.segment_thickness_m.get(
                f"{finger}:proximal", A.SEGMENT_THICKNESS_HB[(finger, "proximal")] * hb
            )
            mc_rad[finger] = float(spec.segment_thickness_m.get(key, default)) / 2.0
        self.metacarpal_length: Mapping[str, float] = MappingProxyType(mc_len)
        self.metacarpal_radius: Mapping[str, float] = MappingProxyType(mc_rad)

    def _init_rom(self, spec: HandSpec, amputated_from: dict[str, int]) -> None:
        """Joint limits at the hand's RoM percentile, neighbour spreads, locks, stiffness."""
        # RoM (AAOS [R14] defaults, spec overrides, amputation locks).
        # rom_percentile: each default limit moves outwards by z·SD (docs/hand.md
        # "Range-of-motion percentile"); rom_deg overrides are absolute.
        self.rom_percentile: float = float(spec.rom_percentile)
        z = rom_z(self.rom_percentile)
        lo = np.empty(N_DOFS)
        hi = np.empty(N_DOFS)
        for i, dof in enumerate(DOFS):
            if dof in spec.rom_deg:
                a, b = spec.rom_deg[dof]
            else:
                a, b = A.ROM_DEFAULT_DEG[dof]
                s_lo, s_hi = A.rom_sd_deg(dof)
                a, b = a - z * s_lo, b + z * s_hi
                if a > b:  # a very low percentile closes the range: keep its middle
                    a = b = 0.5 * (a + b)
            lo[i], hi[i] = math.radians(a), math.radians(b)
        spread = {k: float(v + z * A.NEIGHBOUR_SPREAD_SD_DEG[k]) for k, v in A.NEIGHBOUR_MAX_SPREAD_DEG.items()}
        #: maximum spread between neighbouring fingers, degrees, at this hand's rom_percentile
        self.neighbour_max_spread_deg: Mapping[tuple[str, str], float] = MappingProxyType(spread)
        locked = np.zeros(N_DOFS, dtype=bool)
        for finger, cut in amputated_from.items():
            for i in range(FINGER_DOFS[finger].start, FINGER_DOFS[finger].stop):
                joint = DOFS[i].split(":")[0].split("_", 1)[1]
                if FINGER_JOINTS[finger].index(joint) >= cut:
                    locked[i] = True
        lo[locked] = 0.0
        hi[locked] = 0.0
        w = np.array([float(spec.weights.get(d, 1.0)) for d in DOFS])
        for arr in (lo, hi, locked, w):
            arr.setflags(write=False)
        self.rom_min, self.rom_max, self.locked, self.stiffness = lo, hi, locked, w

    def _init_palm(self, spec: HandSpec, mirror: bool) -> None:
        """The palm slab and the static thenar capsule."""
        hl, hb, base, radius = spec.hand_length_m, spec.hand_breadth_m, self.base_position, self.segment_radius
        # Palm slab (vertices through the joint centres; thickness 1.2 × mean proximal [R13]).
        if spec.palm_thickness_m is not None:
            t = spec.palm_thickness_m
        else:
            t = A.METACARPAL_THICKNESS_FACTOR * float(np.mean([2.0 * radius[(f, "proximal")] for f in FINGERS[1:]]))
        wr = np.array([A.PALM_WRIST_RADIAL_HB * hb, 0.0, 0.0])
        wu = np.array([A.PALM_WRIST_ULNAR_HB * hb, 0.0, 0.0])
        if mirror:
            wr, wu = _MIRROR @ wr, _MIRROR @ wu
        outline = np.array([wr, wu, base["little"], base["ring"], base["middle"], base["index"]])
        half = np.array([0.0, t / 2.0, 0.0])
        verts = np.vstack([outline - half, outline + half])
        verts.setflags(write=False)
        # Thenar eminence (static soft tissue of the radial palm): a capsule whose palmar
        # extreme lies the thenar thickness (0.438 HB [R13]) palmar of the palm's dorsal face.
        th_r = A.THENAR_RADIUS_HB * hb
        th_y = t / 2.0 - A.THENAR_THICKNESS_HB * hb + th_r
        th_a = np.array([A.THENAR_PROXIMAL_HB_HL[0] * hb, th_y, A.THENAR_PROXIMAL_HB_HL[1] * hl])
        th_b = np.array([A.THENAR_DISTAL_HB_HL[0] * hb, th_y, A.THENAR_DISTAL_HB_HL[1] * hl])
        if mirror:
            th_a, th_b = _MIRROR @ th_a, _MIRROR @ th_b
        th_a.setflags(write=False)
        th_b.setflags(write=False)
        self.palm = Palm(
            vertices=verts, thickness_m=float(t), thenar_a=th_a, thenar_b=th_b, thenar_radius_m=float(th_r)
        )

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"Hand is immutable; make a variant instead (cannot set '{name}').")
        object.__setattr__(self, name, value)

    # --- dunder ---------------------------------------------------------------------------
    def __repr__(self) -> str:
        return (
            f"Hand(name={self.name!r}, side={self.side!r}, hand_length_mm={self.hand_length_m * 1000:.1f}, "
            f"hand_breadth_mm={self.hand_breadth_m * 1000:.1f})"
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Hand) and other.spec == self.spec

    def __hash__(self) -> int:
        return hash(self.spec.to_json())

    def __reduce__(self):
        # rebuild from the spec (pickling for process pools / Dask workers)
        return (Hand, (self.spec,))

    # --- kinematics -------------------------------------------------------------------------
    def palm_arch_rotation(self, finger: str, flex0, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """The palm arch of ``finger`` at MCP flexions ``flex0`` (N,) radians: its CMC point
        C (3,) and rotations Rc (N, 3, 3) (identity for the fingers without an arch); the
        finger's chain is turned about C by Rc (docs/hand.md "Palm arch"). ``scale``
        multiplies this hand's arch angles (the joint fit's free arch, grav_design.grasp.fit)."""
        f = np.atleast_1d(np.asarray(flex0, dtype=np.float64))
        if finger not in self.palm_arch:
            return np.zeros(3), np.broadcast_to(np.eye(3), (len(f), 3, 3)).copy()
        cmc, fl, rot, u = self.palm_arch[finger]
        f0 = self.palm_arch_start
        g = (np.clip(f, f0, 0.5 * math.pi) - f0) / (0.5 * math.pi - f0)
        al, be = g * (scale * fl), g * (scale * rot)
        cb, sb, t = np.cos(be), np.sin(be), 1.0 - np.cos(be)
        ux, uy, uz = u
        A_ = np.empty((len(f), 3, 3))
        A_[:, 0, 0], A_[:, 0, 1], A_[:, 0, 2] = cb + ux * ux * t, ux * uy * t - uz * sb, ux * uz * t + uy * sb
        A_[:, 1, 0], A_[:, 1, 1], A_[:, 1, 2] = uy * ux * t + uz * sb, cb + uy * uy * t, uy * uz * t - ux * sb
        A_[:, 2, 0], A_[:, 2, 1], A_[:, 2, 2] = uz * ux * t - uy * sb, uz * uy * t + ux * sb, cb + uz * uz * t
        ca, sa = np.cos(al), np.sin(al)
        R = A_.copy()
        R[:, 1] = ca[:, None] * A_[:, 1] - sa[:, None] * A_[:, 2]
        R[:, 2] = sa[:, None] * A_[:, 1] + ca[:, None] * A_[:, 2]
        return np.asarray(cmc), R

    def chain_coupling(self, finger: str) -> np.ndarray:
        """The coupling vector of ``finger``'s chain for the compiled FK (solvers/fastcheck.py):
        the thumb's ``(ψ0, k_f, k_a)``; for a finger with a palm arch 11 entries, the arch in
        ``[3:12]`` (C, flexion, signed rotation, axis, start flexion) after three unused ones."""
        if finger in self.palm_arch:
            cmc, fl, rot, u = self.palm_arch[finger]
            return np.array([0.0, 0.0, 0.0, *cmc, fl, rot, *u, self.palm_arch_start], dtype=np.float64)
        return np.asarray(self.thumb_pronation_coupling, dtype=np.float64)

    def _chain(self, finger: str, q: np.ndarray, with_rotations: bool = True):
        lengths = tuple(self.segment_length[(finger, s)] for s in SEGMENTS[finger])
        thumb = finger == "thumb"
        if not thumb:  # rest rotation is the identity for both sides
            pos, rot, axes = _planar_chain(
                self.base_position[finger], self.abduction_sign[finger], lengths, q, with_rotations
            )
            if finger not in self.palm_arch:
                return pos, rot, axes
            cmc, Rc = self.palm_arch_rotation(finger, q[:, 0])
            pos = cmc + np.einsum("nij,nkj->nki", Rc, pos - cmc)
            if rot is not None:
                rot = np.einsum("nij,nkjl->nkil", Rc, rot)
            axes = [tuple(np.einsum("nij,jn->in", Rc, v) for v in yz) for yz in axes]
            return pos, rot, axes
        return _finger_chain(
            self.base_position[finger],
            self.rest_rotation[finger] if thumb else None,
            self.abduction_sign[finger],
            lengths,
            q,
            thumb,
            with_rotations=with_rotations,
            pronation=self.thumb_pronation_coupling,
        )

    def thumb_pronation(self, flexion, abduction):
        """Axial rotation (pronation) of the thumb metacarpal about its long axis, radians.

        ``ψ = ψ0 + k_f·flexion + k_a·abduction`` (CMC angles in radians, arrays broadcast):
        the rotation the CMC adds after its flexion and abduction
        (``R0 = B·Ry(s·abd)·Rx(flex)·Rz(−s·ψ)``, ``B`` the CMC axes; positive ψ pronates, turning
        the pad from palmar towards ulnar, as the ``pronation`` of :func:`thumb_rest_rotation`);
        ``ψ0`` turns the pad from the axes frame into its rest orientation. See docs/hand.md "Thumb".
        """
        p0, kf, ka = self.thumb_pronation_coupling
        return p0 + kf * np.asarray(flexion, dtype=float) + ka * np.asarray(abduction, dtype=float)

    def _check_finger(self, finger: str) -> None:
        if finger not in FINGERS:
            raise GravError(f"unknown finger '{finger}' (use one of {', '.join(FINGERS)}).")

    def fk_finger(self, finger: str, q, with_rotations: bool = True):
        """Forward kinematics of one finger (the simulator's hot path).

        Parameters
        ----------
        finger : str
            One of FINGERS.
        q : (N, k) or (k,) float, radians
            That finger's DOFs in DOFS order (thumb k = 5, fingers k = 4).
        with_rotations : bool
            If False, skip the rotations (returns None for them; faster).

        Returns
        -------
        positions : (N, 4, 3) float, metres, hand frame — [joint0, joint1, joint2, tip]
        rotations : (N, 4, 3, 3) float or None — joint frames (columns x, y, z); the tip's
            frame equals the last joint's.
        """
        self._check_finger(finger)
        k = FINGER_DOFS[finger].stop - FINGER_DOFS[finger].start
        qq, single = _as_batch(q, k, f"the {finger} joint angles")
        pos, rot, _ = self._chain(finger, qq, with_rotations)
        if single:
            return pos[0], (rot[0] if rot is not None else None)
        return pos, rot

    def fk_frames(self, angles):
        """Joint positions and frames of the whole hand.

        Parameters
        ----------
        angles : (N, 21) or (21,) float, radians, DOFS order

        Returns
        -------
        positions : (N, 21, 3) or (21, 3) float, metres, hand frame, JOINTS order
        rotations : (N, 21, 3, 3) or (21, 3, 3) float, joint frames (columns x, y, z);
            the wrist's is the identity, a tip's equals its last joint's.
        """
        a, single = _as_batch(angles, N_DOFS, "the hand joint angles")
        pos, rot, _ = self._frames(a)
        if single:
            return pos[0], rot[0]
        return pos, rot

    def _frames(self, a):
        """Joint positions, frames (N, 21, ...) and per finger (positions, axes) for (N, 21) angles."""
        n = a.shape[0]
        pos = np.zeros((n, N_JOINTS, 3))
        rot = np.empty((n, N_JOINTS, 3, 3))
        rot[:, 0] = np.eye(3)
        per = {}
        for finger in FINGERS:
            p, r, axes = self._chain(finger, a[:, FINGER_DOFS[finger]], True)
            idx = finger_joint_indices(finger)
            pos[:, idx[0] : idx[-1] + 1] = p
            rot[:, idx[0] : idx[-1] + 1] = r
            per[finger] = (p, axes)
        return pos, rot, per

    def fk(self, angles):
        """Joint positions, (N, 21) or (21,) radians -> (N, 21, 3) or (21, 3) metres."""
        a, single = _as_batch(angles, N_DOFS, "the hand joint angles")
        n = a.shape[0]
        pos = np.zeros((n, N_JOINTS, 3))
        for finger in FINGERS:
            p, _, _ = self._chain(finger, a[:, FINGER_DOFS[finger]], False)
            idx = finger_joint_indices(finger)
            pos[:, idx[0] : idx[-1] + 1] = p
        return pos[0] if single else pos

    # --- elements & capsules ------------------------------------------------------------
    def _tip_centre(self, finger: str, pos: np.ndarray, axes) -> tuple[np.ndarray, np.ndarray, float]:
        """Tip-sphere centre (N, 3), the last present segment's y axis (N, 3), its radius."""
        k = self._last_present[finger]
        if k < 0:  # nothing left: the stump is the base joint
            r = self.segment_radius[(finger, SEGMENTS[finger][0])]
            y, _ = axes[0]
            return pos[:, 0], y.T, r
        seg = SEGMENTS[finger][k]
        r = self.segment_radius[(finger, seg)]
        L = self.segment_length[(finger, seg)]
        y, z = axes[k]
        return pos[:, k] + max(L - r, 0.0) * z.T, y.T, r

    def _finger_elements(self, finger: str, pos: np.ndarray, axes):
        """centre, pad, nail (N, 3) each."""
        centre, y, r = self._tip_centre(finger, pos, axes)
        return centre, centre - r * y, centre + r * y

    def finger_elements(self, finger: str, q, names: Iterable[str] = ELEMENTS) -> dict[str, np.ndarray]:
        """Fingertip interaction points of one finger.

        Parameters
        ----------
        finger : str
        q : (N, k) or (k,) float, radians, that finger's DOFs
        names : subset of ("centre", "pad", "nail")

        Returns
        -------
        dict name -> (N, 3) or (3,) float, metres, hand frame.
        """
        names = self._check_elements(names)
        self._check_finger(finger)
        kk = FINGER_DOFS[finger].stop - FINGER_DOFS[finger].start
        qq, single = _as_batch(q, kk, f"the {finger} joint angles")
        pos, _, axes = self._chain(finger, qq, False)
        c, p, nl = self._finger_elements(finger, pos, axes)
        out = {"centre": c, "pad": p, "nail": nl}
        return {n: (out[n][0] if single else out[n]) for n in names}

    def finger_pads(self, finger: str, q) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The pulp of one digit as a contact surface (docs/hand.md "Pads").

        The pad is the palmar half of the tip sphere of the last present segment: its
        point is ``pad`` of :meth:`finger_elements` (centre − r·y), its outward normal the
        segment's palmar direction −y.

        Parameters
        ----------
        finger : str
        q : (N, k) or (k,) float, radians, that finger's DOFs

        Returns
        -------
        point, normal, centre : (N, 3) or (3,) float, metres / unit vectors, hand frame
        radius : float, metres (the tip sphere's)
        """
        self._check_finger(finger)
        kk = FINGER_DOFS[finger].stop - FINGER_DOFS[finger].start
        qq, single = _as_batch(q, kk, f"the {finger} joint angles")
        pos, _, axes = self._chain(finger, qq, False)
        centre, y, r = self._tip_centre(finger, pos, axes)
        point, normal = centre - r * y, -y
        if single:
            return point[0], normal[0], centre[0], float(r)
        return point, np.ascontiguousarray(normal), centre, float(r)

    @staticmethod
    def _check_elements(names: Iterable[str]) -> tuple[str, ...]:
        if isinstance(names, str):
            names = (names,)
        names = tuple(names)
        for n in names:
            if n not in ELEMENTS:
                raise GravError(f"unknown fingertip element '{n}' (use {', '.join(ELEMENTS)}).")
        return names

    def elements(self, angles, names: Iterable[str] = ELEMENTS) -> dict[str, np.ndarray]:
        """Fingertip interaction points of all five fingers.

        ``centre`` is the centre of the distal tip sphere: ``L - r`` along the last present
        segment from its joint (so that segment's capsule ends exactly at the fingertip);
        ``pad`` = centre - r·y (palmar side), ``nail`` = centre + r·y (dorsal side), with y the
        segment frame's y axis and r its capsule radius. For an amputated finger the last
        present segment is the stump's end.

        Parameters
        ----------
        angles : (N, 21) or (21,) float, radians
        names : subset of ("centre", "pad", "nail")

        Returns
        -------
        dict name -> (N, 5, 3) or (5, 3) float, metres, hand frame, FINGERS order.
        """
        names = self._check_elements(names)
        a, single = _as_batch(angles, N_DOFS, "the hand joint angles")
        out = {n: np.empty((a.shape[0], len(FINGERS), 3)) for n in names}
        for fi, finger in enumerate(FINGERS):
            pos, _, axes = self._chain(finger, a[:, FINGER_DOFS[finger]], False)
            c, p, nl = self._finger_elements(finger, pos, axes)
            for n, v in (("centre", c), ("pad", p), ("nail", nl)):
                if n in out:
                    out[n][:, fi] = v
        return {n: (v[0] if single else v) for n, v in out.items()}

    def _capsule_layout(self, fingers: Iterable[str]):
        segs = [(f, k, s) for f in fingers for k, s in enumerate(SEGMENTS[f]) if self.present[(f, s)]]
        return segs

    def _capsules_from(self, per_finger: dict, fingers, n: int) -> Capsules:
        segs = self._capsule_layout(fingers)
        S = len(segs)
        a = np.empty((n, S, 3))
        b = np.empty((n, S, 3))
        for i, (f, k, _s) in enumerate(segs):
            pos, axes = per_finger[f]
            a[:, i] = pos[:, k]
            if k == self._last_present[f]:
                b[:, i] = self._tip_centre(f, pos, axes)[0]
            else:
                b[:, i] = pos[:, k + 1]
        radius = np.array([self.segment_radius[(f, s)] for f, _, s in segs], dtype=float)
        finger = np.array([f for f, _, _ in segs], dtype=str if S else "<U6")
        segment = np.array([s for _, _, s in segs], dtype=str if S else "<U10")
        attached = np.array([k == 0 for _, k, _ in segs], dtype=bool)
        return Capsules(a=a, b=b, radius=radius, finger=finger, segment=segment, attached_to_palm=attached)

    def capsules(self, angles) -> Capsules:
        """Collision capsules of all present segments.

        Parameters
        ----------
        angles : (N, 21) or (21,) float, radians

        Returns
        -------
        Capsules with a, b of shape (N, S, 3) (N = 1 for a single pose), S = number of present
        segments (15 for a whole hand), ordered by FINGERS then SEGMENTS.
        """
        a, _ = _as_batch(angles, N_DOFS, "the hand joint angles")
        per = {}
        for finger in FINGERS:
            pos, _, axes = self._chain(finger, a[:, FINGER_DOFS[finger]], False)
            per[finger] = (pos, axes)
        return self._capsules_from(per, FINGERS, a.shape[0])

    def capsules_and_frames(self, angles):
        """``(capsules(angles), *fk_frames(angles))``, (N, 21) angles, one kinematics pass (same numbers)."""
        pos, rot, per = self._frames(_as_batch(angles, N_DOFS, "the hand joint angles")[0])
        return self._capsules_from(per, FINGERS, len(pos)), pos, rot

    def finger_capsules(self, finger: str, q) -> Capsules:
        """Capsules of one finger's present segments, q (N, k) or (k,) radians -> a, b (N, S_f, 3)."""
        self._check_finger(finger)
        kk = FINGER_DOFS[finger].stop - FINGER_DOFS[finger].start
        qq, _ = _as_batch(q, kk, f"the {finger} joint angles")
        pos, _, axes = self._chain(finger, qq, False)
        return self._capsules_from({finger: (pos, axes)}, (finger,), qq.shape[0])

    def finger_geometry(
        self, finger: str, q, elements: Iterable[str] = ("centre",)
    ) -> tuple[Capsules, dict[str, np.ndarray]]:
        """Capsules and fingertip elements of one finger from a single FK pass (simulator use).

        Parameters
        ----------
        finger : str
        q : (N, k) or (k,) float, radians, that finger's DOFs
        elements : subset of ("centre", "pad", "nail")

        Returns
        -------
        capsules : Capsules with a, b (N, S_f, 3), metres
        elements : dict name -> (N, 3) float, metres, hand frame
        """
        names = self._check_elements(elements)
        self._check_finger(finger)
        kk = FINGER_DOFS[finger].stop - FINGER_DOFS[finger].start
        qq, _ = _as_batch(q, kk, f"the {finger} joint angles")
        pos, _, axes = self._chain(finger, qq, False)
        caps = self._capsules_from({finger: (pos, axes)}, (finger,), qq.shape[0])
        c, p, nl = self._finger_elements(finger, pos, axes)
        out = {"centre": c, "pad": p, "nail": nl}
        return caps, {n: out[n] for n in names}

    # --- RoM ----------------------------------------------------------------------------
    def check_rom(self, angles, tol: float = 0.0) -> None:
        """Raise GravError naming the first joint and axis outside the RoM.

        Parameters
        ----------
        angles : (21,) or (N, 21) float, radians
        tol : float, radians
            Allowed excess beyond each limit.
        """
        a, single = _as_batch(angles, N_DOFS, "the hand joint angles")
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0]
            raise GravError(f"joint angle {DOFS[bad[1]]} is not a finite number.")
        bad = (a < self.rom_min - tol) | (a > self.rom_max + tol)
        if not bad.any():
            return
        pose, i = np.argwhere(bad)[0]
        joint, axis = DOFS[i].split(":")
        where = "" if single else f" (pose {pose})"
        extra = " (locked by an amputation)" if self.locked[i] else ""
        raise GravError(
            f"{joint} {axis} is {math.degrees(a[pose, i]):.1f}°{where}, outside its range of motion "
            f"{math.degrees(self.rom_min[i]):.1f}° to {math.degrees(self.rom_max[i]):.1f}°{extra}."
        )

    def clip_to_rom(self, angles) -> np.ndarray:
        """Angles clipped into [rom_min, rom_max] (same shape), radians."""
        return np.clip(np.asarray(angles, dtype=float), self.rom_min, self.rom_max)

    # --- serialisation --------------------------------------------------------------------
    def to_json(self) -> str:
        """The hand's spec as JSON text (loads back to an equal Hand)."""
        return self.spec.to_json()

    def to_dict(self) -> dict:
        """The hand's spec as a JSON-serialisable dict."""
        return self.spec.to_dict()

    @classmethod
    def from_json(cls, text: str, source: str = "hand spec") -> "Hand":
        """Hand from JSON text (GravError naming any bad key)."""
        return cls(HandSpec.from_json(text, source=source))

    @classmethod
    def from_dict(cls, data, source: str = "hand spec") -> "Hand":
        """Hand from a spec dict (GravError naming any bad key)."""
        return cls(HandSpec.from_dict(data, source=source))

    def save(self, path) -> None:
        """Write the spec JSON atomically to ``path``."""
        atomic_write_text(path, self.to_json() + "\n")

    # --- joint model ----------------------------------------------------------------------
    def joint_model_parameters(self) -> dict:
        """The joint model and its parameters (degrees), as ``info --json`` reports them."""
        out: dict = {"joint_model": self.joint_model}
        if self.joint_model == "anatomical":
            out.update(
                {
                    "dip_pip_ratio": self.dip_pip_ratio,
                    "dip_pip_tolerance_deg": round(math.degrees(self.dip_pip_tolerance), 6),
                    "mcp_abduction_full_flexion_deg": A.MCP_ABDUCTION_FULL_FLEXION_DEG,
                    "mcp_abduction_fraction_at_full_flexion": A.MCP_ABDUCTION_FRACTION_AT_FULL_FLEXION,
                    "neighbour_max_spread_deg": {
                        f"{a}-{b}": round(v, 6) for (a, b), v in self.neighbour_max_spread_deg.items()
                    },
                }
            )
        return out

    def relaxed_pose(self) -> np.ndarray:
        """(21,) radians: the relaxed hand pose (docs/hand.md), clipped into this hand's RoM."""
        q = np.radians([A.RELAXED_POSE_DEG[d] for d in DOFS])
        return self.clip_to_rom(q)

    # --- summaries ------------------------------------------------------------------------
    def summary(self) -> dict:
        """Human-facing description (mm, degrees); the ``hand show --json`` payload."""
        segments = []
        for finger in FINGERS:
            if finger != "thumb":
                segments.append(
                    {
                        "finger": finger,
                        "segment": "metacarpal",
                        "length_mm": round(self.metacarpal_length[finger] * 1000, 3),
                        "radius_mm": round(self.metacarpal_radius[finger] * 1000, 3),
                        "present": True,
                        "moving": False,
                    }
                )
            for seg in SEGMENTS[finger]:
                segments.append(
                    {
                        "finger": finger,
                        "segment": seg,
                        "length_mm": round(self.segment_length[(finger, seg)] * 1000, 3),
                        "radius_mm": round(self.segment_radius[(finger, seg)] * 1000, 3),
                        "present": bool(self.present[(finger, seg)]),
                        "moving": True,
                    }
                )
        joints = [
            {"name": name, "position_mm": [round(float(v) * 1000, 3) for v in self.joint_zero[i]]}
            for i, name in enumerate(JOINTS)
        ]
        rom = []
        for i, dof in enumerate(DOFS):
            joint, axis = dof.split(":")
            rom.append(
                {
                    "joint": joint,
                    "axis": axis,
                    "min_deg": round(math.degrees(self.rom_min[i]), 4),
                    "max_deg": round(math.degrees(self.rom_max[i]), 4),
                    "weight": float(self.stiffness[i]),
                    "locked": bool(self.locked[i]),
                }
            )
        return {
            "name": self.name,
            "side": self.side,
            "hand_length_mm": round(self.hand_length_m * 1000, 3),
            "hand_breadth_mm": round(self.hand_breadth_m * 1000, 3),
            "palm_thickness_mm": round(self.palm.thickness_m * 1000, 3),
            "amputations": dict(self.spec.amputations),
            "joint_model": self.joint_model_parameters(),
            "rom_percentile": self.rom_percentile,
            "segments": segments,
            "joints": joints,
            "rom": rom,
            "notes": self.spec.notes,
        }
