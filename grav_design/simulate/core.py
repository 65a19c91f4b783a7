"""GraV simulation: per free finger, a complete flood fill over its joint lattice from the grasp pose.

See ``docs/simulation.md`` for the algorithm, the validity rules, costs, blockers and backends.
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from grav_design.cache import DEFAULT_STORE, ResultStore, exact_floats, source_version
from grav_design.cache import key_of as cache_key_of
from grav_design.errors import GravError
from grav_design.grasp.cached import penetration_error_cached as penetration_error  # the checks/ disk cache
from grav_design.grav import OPPOSITION, GraV, utc_now
from grav_design.hand.names import DOFS, ELEMENTS, FINGER_DOFS, FINGERS, SEGMENTS
from grav_design.hand.spec import JOINT_MODELS
from grav_design.hand.variants import with_joint_model
from grav_design.simulate.blockers import Blocker, as_blockers
from grav_design.simulate.cost import finger_costs
from grav_design.simulate.joints import JointLimits
from grav_design.simulate.opposition import (
    DEFAULT_OPPOSITION_TOLERANCE_MM,
    check_pairs_free,
    opposition_points,
    parse_pairs,
)
from solvers.parallel import cpu_clock, map_threads
from solvers.parallel import limit as thread_limit

BACKENDS = ("fast", "exact")
#: the fast backend's kernels: ``prefix`` tests each segment once per distinct prefix of the
#: lattice (default); ``configuration`` tests every configuration whole (the reference)
FAST_KERNELS = ("prefix", "configuration")
#: the prefix kernel's tables (end point, frame and state per prefix, 97 bytes each) may take
#: at most this much memory per finger; above it (steps finer than about 1°) the finger uses
#: the per-configuration kernel
PREFIX_TABLE_MAX_BYTES = 256 * 2**20
#: the joints (lattice axes) that fix the pose of each segment, in chain order
_PREFIX_DEPTH = {"thumb": (2, 4, 5), "finger": (2, 3, 4)}
DEFAULT_CONTACT_TOLERANCE_MM = 0.5
DEFAULT_MAX_START_PENETRATION_MM = 2.0
DEFAULT_SDF_SPACING_MM = 2.0
MAX_STEP_DEG = 45.0
# A distance grid above this many nodes needs more than about 1 GB (values, shell, labels):
# refused with a sentence instead of a MemoryError (or the OOM killer) at a very fine spacing.
MAX_GRID_NODES = 60_000_000
#: The object grid's crop box grows to whole blocks of this many nodes, so a nudged wrist
#: reuses the same (cached) grid; see grav_design/cache.py.
SDF_SNAP_NODES = 16
#: Start contacts may stay: the threshold is capped this far below the grasp pose's own grid
#: clearance (metres), so that the kernel's probes between dense samples still pass the pose.
_START_SLACK = 2e-5
_EPS = 1e-9
#: The fast kernels' argument groups (solvers/fastcheck.py), spelled out so that a call site
#: unpacking them is checked against the kernel's parameter count: the chain (p0, B, s,
#: eff_len, thumb, pron); the obstacles (object grid values, origin, spacing, band, thresholds;
#: the same for the blocker grid; palm planes, triangles, thresholds; frozen capsules a, b,
#: thresholds); the self-collision pairs (i, j, thresholds).
_ChainArgs = tuple[np.ndarray, np.ndarray, float, np.ndarray, bool, np.ndarray]
_GridArgs = tuple[
    np.ndarray,
    np.ndarray,
    float,
    float,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    float,
    float,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    np.ndarray,
]
_SelfArgs = tuple[np.ndarray, np.ndarray, np.ndarray]


def _check_grid_size(lo: np.ndarray, hi: np.ndarray, spacing: float, what: str) -> None:
    nodes = float(np.prod(np.ceil((np.asarray(hi) - np.asarray(lo)) / spacing) + 1))
    if nodes > MAX_GRID_NODES:
        raise GravError(
            f"the distance grid of {what} at {spacing * 1000:g} mm spacing would have {nodes:.2g} nodes "
            f"(at most {MAX_GRID_NODES:.0e}); use a larger SDF spacing (--sdf-spacing, default {DEFAULT_SDF_SPACING_MM:g} mm)."
        )


class SimulationWarning(UserWarning):
    """Something the user should know about a simulation (e.g. a grasp outside the RoM)."""


# ----------------------------------------------------------------------------------- scene
class Scene:
    """Obstacles shared by all fingers of one simulation (built lazily per backend).

    Parameters
    ----------
    grasp : Grasp
    blockers : list of Blocker
    spacing : float, metres, SDF node spacing
    tol : float, metres, contact tolerance
    """

    def __init__(self, grasp, blockers: Sequence[Blocker], spacing: float, tol: float):
        self.grasp = grasp
        self.hand = grasp.hand
        self.object = grasp.object
        self.T = np.asarray(grasp.wrist_pose, dtype=np.float64).reshape(4, 4)
        if not np.all(np.isfinite(self.T)) or not np.allclose(self.T[3], [0, 0, 0, 1]):
            raise GravError("the grasp's wrist pose must be a finite 4x4 rigid transform (last row 0, 0, 0, 1).")
        R = self.T[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise GravError("the grasp's wrist pose must be a rotation plus a translation (no scaling or mirroring).")
        self.blockers = list(blockers)
        self.spacing = float(spacing)
        self.tol = float(tol)
        self.max_radius = max(self.hand.segment_radius.values())
        self.band = self.max_radius + 3.0 * self.spacing
        if self.object is not None:
            faces = np.asarray(_mesh_arrays(self.object)[1])
            if len(faces) == 0:
                raise GravError(f"object '{self.object.name}' is empty (its mesh has no triangles).")
            self.obj_vertices = np.ascontiguousarray(_mesh_arrays(self.object)[0], dtype=np.float64)
            self.obj_faces = np.ascontiguousarray(faces, dtype=np.int64)
        for b in self.blockers:
            if b.shape in ("mesh", "faces"):
                b.triangles(self.object)  # refuse bad groups / files before any work

    # reach of the whole hand: every capsule point lies within this radius of the wrist
    @cached_property
    def reach_m(self) -> float:
        h = self.hand
        r = 0.0
        for f in FINGERS:
            base = float(np.linalg.norm(h.base_position[f]))
            r = max(r, base + sum(h.segment_length[(f, s)] for s in SEGMENTS[f]) + self.max_radius)
        return r

    @cached_property
    def object_grid(self):
        from solvers.sdf import mesh_sdf  # lazy: numba kernels (issue 18)

        if self.object is None:
            return None
        wrist = self.T[:3, 3]
        reach = self.reach_m + self.band + 2 * self.spacing
        v = self.obj_vertices
        lo = np.maximum(v.min(axis=0) - self.band - self.spacing, wrist - reach)
        hi = np.minimum(v.max(axis=0) + self.band + self.spacing, wrist + reach)
        if np.all(hi > lo):
            _check_grid_size(lo, hi, self.spacing, f"object '{self.object.name}'")
        try:
            return mesh_sdf(
                self.obj_vertices,
                self.obj_faces,
                spacing=self.spacing,
                band=self.band,
                bounds=np.array([wrist - reach, wrist + reach]),
                snap_nodes=SDF_SNAP_NODES,
                store=DEFAULT_STORE,
            )
        except ValueError:
            return None  # the object is out of the hand's reach: nothing to test

    @cached_property
    def object_exact(self):
        from solvers.collide import MeshObstacle  # lazy: imports fcl (exact backend only)

        if self.object is None:
            return None
        return MeshObstacle(self.obj_vertices, self.obj_faces, solid=True)

    @cached_property
    def palm(self):
        """The palm's convex polytope: from the disk cache (``palms/``) when this palm was seen
        before, else its convex hull (scipy.spatial's qhull), stored."""
        from solvers.sdf import ConvexPolytope  # lazy: numba kernels (issue 18)

        pts = np.ascontiguousarray(self.hand.palm.vertices, dtype=np.float64)
        key = cache_key_of({"kind": "palm polytope", "points": exact_floats(pts), "shape": list(pts.shape)})

        def decode(arrays, doc):
            planes = np.ascontiguousarray(arrays["planes"], dtype=np.float64)
            tris = np.ascontiguousarray(arrays["triangles"], dtype=np.float64)
            if planes.ndim != 2 or planes.shape[1] != 4 or tris.ndim != 3 or tris.shape[1:] != (3, 3):
                raise ValueError("its planes or triangles are malformed")
            return ConvexPolytope(planes, tris)

        poly = PALM_STORE.load(key, decode)
        if poly is None:
            poly = ConvexPolytope.from_points(pts)
            PALM_STORE.save(key, {"planes": poly.planes, "triangles": poly.triangles}, None)
        return poly

    @property
    def obstruct(self) -> list[Blocker]:
        return [b for b in self.blockers if b.kind == "obstruct"]

    @cached_property
    def blocker_grid(self):
        """All obstruct blockers baked into one object-frame SDF grid over the hand's reach."""
        from solvers.sdf import SDFGrid  # lazy: numba kernels (issue 18)

        obs = self.obstruct
        if not obs:
            return None
        h = self.spacing
        wrist = self.T[:3, 3]
        reach_lo, reach_hi = wrist - self.reach_m - self.band, wrist + self.reach_m + self.band
        los, his = [], []
        for b in obs:
            bb = b.bounds(self.object)
            los.append(bb[0] - self.band - h)
            his.append(bb[1] + self.band + h)
        lo = np.maximum(np.min(los, axis=0), reach_lo)
        hi = np.minimum(np.max(his, axis=0), reach_hi)
        if np.any(hi <= lo):
            return None  # no obstruct blocker within the hand's reach
        _check_grid_size(lo, hi, h, "the obstruct blockers")
        shape = np.ceil((hi - lo) / h).astype(np.int64) + 1
        axes = [lo[i] + h * np.arange(shape[i]) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        vals = np.full(len(nodes), self.band)
        for b in obs:
            vals = np.minimum(vals, b.sdf(nodes, self.object, spacing=h, band=self.band))
        vals = np.clip(vals, -self.band, self.band).reshape(tuple(shape))
        return SDFGrid(lo, h, np.ascontiguousarray(vals), self.band)

    @cached_property
    def blocker_exact(self) -> list:
        return [b.fcl_obstacle(self.object) for b in self.obstruct]


# ------------------------------------------------------------------------------- one finger
@dataclass
class _Tests:
    obj_thr: np.ndarray
    blk_thr: np.ndarray
    palm_thr: np.ndarray
    cap_thr: np.ndarray
    self_thr: np.ndarray
    blk_each: list  # exact backend: per obstruct blocker (S,) thresholds


class FingerProblem:
    """The joint lattice and validity tests of one finger of a grasp.

    Lattice node ``k`` (integer vector, one entry per DOF of the finger) is the configuration
    ``q = q_grasp + k · step``. ``lower``/``upper`` bound ``k`` so that ``q`` stays in the
    (tolerance-widened) RoM, extended to contain ``k = 0`` when the grasp itself is outside.

    Parameters
    ----------
    scene : Scene
    finger : str
    step : float, radians
    other_fingers_block : bool
    rom_tolerance : float, radians
    max_start_penetration : float, metres
    joint_model : {"anatomical", "independent"} or None
        None: the hand's own (``hand.joint_model``). ``anatomical`` adds the joint-space
        limits of :class:`grav_design.simulate.joints.JointLimits`, tested before the geometry.
    fast_kernel : {"prefix", "configuration"}
        How the fast backend tests lattice nodes (:meth:`valid`): ``prefix`` (default) tests
        each segment once per distinct prefix of joints it depends on and combines;
        ``configuration`` tests every configuration whole (the reference; same answers bit for bit).
    """

    def __init__(
        self,
        scene: Scene,
        finger: str,
        step: float,
        other_fingers_block: bool = True,
        rom_tolerance: float = 0.0,
        max_start_penetration: float = DEFAULT_MAX_START_PENETRATION_MM / 1000.0,
        joint_model: str | None = None,
        fast_kernel: str = "prefix",
    ):
        if fast_kernel not in FAST_KERNELS:
            raise GravError(f"unknown fast kernel '{fast_kernel}'; use {' or '.join(FAST_KERNELS)}.")
        self.fast_kernel = fast_kernel
        self.scene = scene
        self.hand = hand = scene.hand
        self.finger = finger
        self.step = float(step)
        sl = FINGER_DOFS[finger]
        self.dof_slice = sl
        self.dof_names = DOFS[sl]
        self.q0 = np.asarray(scene.grasp.angles, dtype=np.float64)[sl].copy()
        self.warnings: list[str] = []
        lo = hand.rom_min[sl] - rom_tolerance
        hi = hand.rom_max[sl] + rom_tolerance
        for i, name in enumerate(self.dof_names):
            if self.q0[i] < lo[i] - _EPS or self.q0[i] > hi[i] + _EPS:
                joint, axis = name.split(":")
                self.warnings.append(
                    f"the grasp's {joint} {axis} ({math.degrees(self.q0[i]):.1f}°) is outside its range of motion "
                    f"({math.degrees(hand.rom_min[sl][i]):.1f}° to {math.degrees(hand.rom_max[sl][i]):.1f}°"
                    f"{', with the tolerance' if rom_tolerance > 0 else ''}); the grid was extended to include it."
                )
        self.lower, self.upper = lattice_bounds(self.q0, lo, hi, self.step)
        # the continuous range the lattice samples (the grasp included): the volume's cells end there
        self.range_lo, self.range_hi = np.minimum(lo, self.q0), np.maximum(hi, self.q0)
        self.start = np.zeros(len(self.q0), dtype=np.int64)
        self.lattice_size = int(np.prod(self.upper - self.lower + 1))

        caps0 = hand.finger_capsules(finger, self.q0)
        self.S = len(caps0.radius)
        if self.S == 0:
            raise GravError(f"the {finger} has no segments left (amputated), so it has no interaction volume.")
        self.radius = np.asarray(caps0.radius, dtype=np.float64)
        self.seg_names = [str(s) for s in caps0.segment]
        seg_pos = [SEGMENTS[finger].index(s) for s in self.seg_names]
        self.attached = np.array([k == 0 for k in seg_pos], dtype=bool)
        self.a0, self.b0 = caps0.a[0], caps0.b[0]
        self.lengths = np.linalg.norm(self.b0 - self.a0, axis=1)
        # chain parameters for the compiled FK (capsule_axes)
        self._p0 = np.ascontiguousarray(hand.base_position[finger], dtype=np.float64)
        self._B = np.ascontiguousarray(hand.rest_rotation[finger], dtype=np.float64)
        self._s = float(hand.abduction_sign[finger])
        self._pron = np.ascontiguousarray(hand.chain_coupling(finger), dtype=np.float64)
        eff = np.array([hand.segment_length[(finger, sname)] for sname in SEGMENTS[finger]], dtype=np.float64)
        eff[self.S - 1] = self.lengths[self.S - 1]
        self._eff_len = eff
        self.nsamp = np.maximum(2, np.ceil(self.lengths / (0.5 * self.radius)).astype(np.int64) + 1)
        self.self_pairs = [
            (i, j) for i in range(self.S) for j in range(i + 1, self.S) if abs(seg_pos[i] - seg_pos[j]) >= 2
        ]
        if other_fingers_block:
            full = hand.capsules(np.asarray(scene.grasp.angles, dtype=np.float64))
            keep = np.asarray(full.finger) != finger
            self.cap_a = np.ascontiguousarray(full.a[0][keep])
            self.cap_b = np.ascontiguousarray(full.b[0][keep])
            self.cap_r = np.asarray(full.radius, dtype=np.float64)[keep]
            self.cap_names = [f"{f} {s}" for f, s in zip(np.asarray(full.finger)[keep], np.asarray(full.segment)[keep])]
        else:
            self.cap_a = np.zeros((0, 3))
            self.cap_b = np.zeros((0, 3))
            self.cap_r = np.zeros(0)
            self.cap_names = []
        palm = hand.palm
        if palm.thenar_a is not None and palm.thenar_radius_m > 0:  # the palm's thenar eminence
            self.cap_a = np.ascontiguousarray(np.vstack([self.cap_a, palm.thenar_a]))
            self.cap_b = np.ascontiguousarray(np.vstack([self.cap_b, palm.thenar_b]))
            self.cap_r = np.append(self.cap_r, palm.thenar_radius_m)
            self.cap_names = self.cap_names + ["palm thenar"]
        # the thumb metacarpal lies under the thenar eminence (the thenar muscles cover it and
        # move with it), and its proximal phalanx articulates with it at the MCP: no test
        # between them and the static thenar capsule, as adjacent segments of one chain are
        # not tested against each other (docs/hand.md "Thenar eminence"; the distal phalanx
        # is tested). Without the proximal-phalanx exemption the static capsule stops the
        # thumb 4-5 mm short of Kapandji positions 8-9 (docs/hand.md "Pads").
        self._cap_skip = np.zeros((self.S, len(self.cap_r)), dtype=bool)
        if finger == "thumb" and self.cap_names and self.cap_names[-1] == "palm thenar":
            self._cap_skip[np.asarray(seg_pos) <= 1, -1] = True
        self.max_start_penetration = float(max_start_penetration)
        self.joint_limits = JointLimits(hand, finger, np.asarray(scene.grasp.angles, dtype=np.float64), joint_model)
        self.joint_model = self.joint_limits.model

    # -- lattice -> configurations
    def angles(self, k: np.ndarray) -> np.ndarray:
        """Finger DOFs (N, d) radians of lattice nodes k (N, d)."""
        return self.q0[None, :] + np.asarray(k, dtype=np.float64) * self.step

    def capsule_axes(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Axis end points a, b (N, S, 3) of the finger's capsules, hand frame, metres.

        Computed by :func:`solvers.fastcheck.chain_axes` from the hand's base joint, rest
        orientation, abduction sign and segment lengths (the FK formula of the contract); the
        tests hold it equal to ``Hand.finger_capsules``.
        """
        from solvers.fastcheck import chain_axes  # lazy: numba kernels (issue 18)

        qq = np.ascontiguousarray(np.asarray(q, dtype=np.float64).reshape(-1, len(self.q0)))
        a, b, _ = chain_axes(qq, self._p0, self._B, self._s, self._eff_len, self.finger == "thumb", self._pron, self.S)
        return a, b

    def elements(self, q: np.ndarray, names: Sequence[str]) -> dict[str, np.ndarray]:
        """Fingertip points (N, 3) per element name, hand frame, metres (as ``Hand.finger_elements``).

        centre = the end of the last capsule (the tip sphere's centre); pad / nail = centre ∓ r·y
        of the last segment's frame.
        """
        from solvers.fastcheck import chain_tips  # lazy: numba kernels (issue 18)

        qq = np.ascontiguousarray(np.asarray(q, dtype=np.float64).reshape(-1, len(self.q0)))
        centre, y = chain_tips(
            qq, self._p0, self._B, self._s, self._eff_len, self.finger == "thumb", self._pron, self.S
        )
        r = self.radius[self.S - 1]
        out = {}
        for n in names:
            out[n] = centre if n == "centre" else (centre - r * y if n == "pad" else centre + r * y)
        return out

    # -- thresholds
    def _base(self) -> tuple[np.ndarray, ...]:
        tol = self.scene.tol
        r = self.radius
        obj = r - tol if self.scene.object is not None else np.full(self.S, -np.inf)
        blk = r - tol if self.scene.obstruct else np.full(self.S, -np.inf)
        palm = np.where(self.attached, -np.inf, r - tol)
        cap = r[:, None] + self.cap_r[None, :] - tol
        cap[self._cap_skip] = -np.inf
        slf = np.array([r[i] + r[j] - tol for i, j in self.self_pairs], dtype=np.float64)
        return obj, blk, palm, cap, slf

    def _samples(self, a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
        u = np.linspace(0.0, 1.0, n)
        return a[None, :] + u[:, None] * (b - a)[None, :]

    def _hand_clearances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact start clearances to the palm (per segment), frozen capsules and own pairs (axis distances)."""
        from solvers.geometry import segment_segment_distance  # lazy: numba kernels (issue 18)

        palm = np.full(self.S, np.inf)
        for s in range(self.S):
            if not self.attached[s]:
                n = max(2, int(math.ceil(self.lengths[s] / 2e-4)) + 1)
                palm[s] = self.scene.palm.sdf(self._samples(self.a0[s], self.b0[s], n)).min()
        cap = np.array(
            [
                [
                    segment_segment_distance(self.a0[s], self.b0[s], self.cap_a[o], self.cap_b[o])
                    for o in range(len(self.cap_r))
                ]
                for s in range(self.S)
            ]
        ).reshape(self.S, len(self.cap_r))
        slf = np.array(
            [segment_segment_distance(self.a0[i], self.b0[i], self.a0[j], self.b0[j]) for i, j in self.self_pairs]
        )
        return palm, cap, slf

    def _object_clearance_exact(self, s: int, verts, faces, solid: bool) -> float:
        from solvers.geometry import points_triangles_min_distance, winding_number  # lazy: numba kernels (issue 18)

        n = max(2, int(math.ceil(self.lengths[s] / 2.5e-4)) + 1)
        pts = self._samples(self.a0[s], self.b0[s], n) @ self.scene.T[:3, :3].T + self.scene.T[:3, 3]
        d = points_triangles_min_distance(pts, np.ascontiguousarray(verts[faces])).min()
        if solid and winding_number(pts[:1], verts, faces)[0] > 0.5:
            d = -d
        return float(d)

    def _check_start(self, what: str, s: int, clearance: float, thr: float) -> None:
        pen = (thr + self.scene.tol) - clearance  # capsule radius (+ pair radius) minus clearance
        if pen > self.max_start_penetration + _EPS:
            raise GravError(
                f"in the grasp pose the {self.finger} {self.seg_names[s]} segment penetrates {what} by "
                f"{pen * 1000:.1f} mm (more than {self.max_start_penetration * 1000:g} mm); fix the grasp's wrist pose or angles."
            )

    @cached_property
    def fast_tests(self) -> _Tests:
        from solvers.sdf import sample_grid  # lazy: numba kernels (issue 18)

        obj, blk, palm, cap, slf = self._base()
        sc = self.scene
        R, t = sc.T[:3, :3], sc.T[:3, 3]

        def relax(grid, thr, what):
            # the grid's own start clearance caps the threshold; taken over dense samples (every
            # 0.1 mm), not only the kernel's, because the kernel also probes between its samples
            for s in range(self.S):
                n = max(int(self.nsamp[s]), int(math.ceil(self.lengths[s] / 1e-4)) + 1)
                p = self._samples(self.a0[s], self.b0[s], n) @ R.T + t
                c = sample_grid(grid.values, grid.origin, grid.spacing, grid.band, np.ascontiguousarray(p)).min()
                self._check_start(what, s, c, thr[s])
                thr[s] = min(thr[s], c - _START_SLACK)

        if sc.object_grid is not None:
            relax(sc.object_grid, obj, "the object")
        elif sc.object is not None:
            obj[:] = -np.inf  # out of reach
        if sc.blocker_grid is not None:
            relax(sc.blocker_grid, blk, "an obstruct blocker")
        elif sc.obstruct:
            blk[:] = -np.inf
        palm, cap, slf = self._relax_hand(palm, cap, slf)
        return _Tests(obj, blk, palm, cap, slf, [])

    def _relax_hand(self, palm, cap, slf):
        """Hand contacts already present in the grasp pose may stay but not get deeper."""
        p0, c0, s0 = self._hand_clearances()
        palm = np.where(np.isfinite(palm), np.minimum(palm, p0 - _EPS), palm)
        cap = np.minimum(cap, c0 - _EPS) if cap.size else cap
        slf = np.minimum(slf, s0 - _EPS) if slf.size else slf
        return palm, cap, slf

    @cached_property
    def _exact_object_thr(self) -> np.ndarray:
        """(S,) object thresholds of the exact backend: capped by the exact start clearance."""
        obj = self._base()[0]
        sc = self.scene
        if sc.object is not None:
            for s in range(self.S):
                c = self._object_clearance_exact(s, sc.obj_vertices, sc.obj_faces, True)
                self._check_start("the object", s, c, obj[s])
                obj[s] = min(obj[s], c - _EPS)
        return obj

    @cached_property
    def exact_tests(self) -> _Tests:
        obj, blk, palm, cap, slf = self._base()
        sc = self.scene
        obj = self._exact_object_thr.copy()
        blk_each = []
        for b in sc.obstruct:
            thr = self.radius - sc.tol
            for s in range(self.S):
                if b.shape in ("mesh", "faces"):
                    v, f = b.triangles(sc.object)
                    c = self._object_clearance_exact(s, v, f, b.shape == "mesh") - (
                        b.margin_m if b.shape == "faces" else 0.0
                    )
                else:
                    n = max(2, int(math.ceil(self.lengths[s] / 2.5e-4)) + 1)
                    pts = self._samples(self.a0[s], self.b0[s], n) @ sc.T[:3, :3].T + sc.T[:3, 3]
                    c = float(b.sdf(pts, sc.object).min())
                self._check_start("an obstruct blocker", s, c, thr[s])
                thr[s] = min(thr[s], c - _EPS)
            blk_each.append(thr)
        palm, cap, slf = self._relax_hand(palm, cap, slf)
        return _Tests(obj, blk, palm, cap, slf, blk_each)

    # -- validity
    @cached_property
    def _grid_args(self) -> _GridArgs:
        """The fast kernels' obstacle arguments: object grid + thresholds, blocker grid +
        thresholds, palm + thresholds, frozen capsules + thresholds."""
        t = self.fast_tests
        sc = self.scene
        og = sc.object_grid if sc.object is not None else None  # None: no object, or out of reach
        bg = sc.blocker_grid
        dummy = np.zeros((2, 2, 2))
        z3 = np.zeros(3)
        return (
            og.values if og is not None else dummy,
            og.origin if og is not None else z3,
            og.spacing if og is not None else 1.0,
            og.band if og is not None else 0.0,
            t.obj_thr,
            bg.values if bg is not None else dummy,
            bg.origin if bg is not None else z3,
            bg.spacing if bg is not None else 1.0,
            bg.band if bg is not None else 0.0,
            t.blk_thr,
            sc.palm.planes,
            sc.palm.triangles,
            t.palm_thr,
            self.cap_a,
            self.cap_b,
            np.ascontiguousarray(t.cap_thr.reshape(self.S, len(self.cap_r))),
        )

    @cached_property
    def _self_args(self) -> _SelfArgs:
        si = np.array([i for i, _ in self.self_pairs], dtype=np.int64)
        sj = np.array([j for _, j in self.self_pairs], dtype=np.int64)
        return si, sj, np.ascontiguousarray(self.fast_tests.self_thr, dtype=np.float64)

    @property
    def _chain_args(self) -> _ChainArgs:
        return self._p0, self._B, self._s, self._eff_len, self.finger == "thumb", self._pron

    def fast_valid_q(self, q: np.ndarray) -> np.ndarray:
        """(N,) bool validity of configurations q (N, d) with the fast (SDF) backend's
        per-configuration kernel (any angles, not only lattice nodes)."""
        from solvers.fastcheck import check_chain_configurations  # lazy: numba kernels (issue 18)

        qq = np.ascontiguousarray(np.asarray(q, dtype=np.float64).reshape(-1, len(self.q0)))
        state = check_chain_configurations(
            qq, *self._chain_args, self.nsamp, self.scene.T, *self._grid_args, *self._self_args, self._near_margin
        )
        return self._settle_near(qq, state)

    @cached_property
    def _prefix_tables(self) -> dict | None:
        """The prefix kernel's lattice bookkeeping and tables (None: they would exceed
        :data:`PREFIX_TABLE_MAX_BYTES`, or the finger has a single segment)."""
        from solvers.fastcheck import PREFIX_UNKNOWN  # lazy: numba kernels (issue 18)

        depth = np.array(_PREFIX_DEPTH["thumb" if self.finger == "thumb" else "finger"][: self.S], dtype=np.int64)
        shape = (self.upper - self.lower + 1).astype(np.int64)
        d = len(shape)
        strides = np.zeros((self.S, d), dtype=np.int64)
        offset = np.zeros(self.S, dtype=np.int64)
        total = 0
        for lvl in range(self.S - 1):  # the last segment is tested per configuration
            n = 1
            for i in range(depth[lvl] - 1, -1, -1):
                strides[lvl, i] = n
                n *= int(shape[i])
            offset[lvl] = total
            total += n
        if self.S < 2 or total * 97 > PREFIX_TABLE_MAX_BYTES:
            return None
        return {
            "lower": self.lower.astype(np.int64),
            "depth": depth,
            "strides": strides,
            "offset": offset,
            "state": np.full(total, PREFIX_UNKNOWN, dtype=np.int8),
            "end": np.zeros((total, 3)),
            "frame": np.zeros((total, 9)),
        }

    def _fast_valid_k(self, k: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(N,) bool validity of lattice nodes k (N, d) at angles q = angles(k), fast backend."""
        tab = self._prefix_tables if self.fast_kernel == "prefix" else None
        if tab is None:
            return self.fast_valid_q(q)
        from solvers import fastcheck as fc  # lazy: numba kernels (issue 18)

        kk = np.ascontiguousarray(k, dtype=np.int64)
        qq = np.ascontiguousarray(q, dtype=np.float64)
        lay = (tab["lower"], tab["depth"], tab["strides"], tab["offset"])
        state, end, frame = tab["state"], tab["end"], tab["frame"]
        grids = self._grid_args
        for lvl in range(self.S - 1):
            rows, keys = fc.prefix_todo(kk, lvl, *lay, state)
            if len(keys) == 0:
                continue
            level = fc.prefix_level_parallel if fc.use_parallel(len(keys)) else fc.prefix_level
            level(
                qq,
                kk,
                rows,
                keys,
                lvl,
                *lay,
                *self._chain_args,
                self.nsamp,
                self.scene.T,
                *grids,
                self._near_margin,
                state,
                end,
                frame,
            )
            near = keys[state[keys] == 1]
            if len(near):  # settle the prefixes near the object exactly, once each
                if lvl == 0:
                    a = np.broadcast_to(self._p0, (len(near), 3))
                else:
                    sel = kk[rows[state[keys] == 1]]  # the joint before: the previous level's end
                    a = end[tab["offset"][lvl - 1] + (sel - tab["lower"]) @ tab["strides"][lvl - 1]]
                hit = self._settle_hits(lvl, a, end[near])
                state[near] = np.where(hit, -1, 0)
        last = fc.prefix_last_parallel if fc.use_parallel(len(kk)) else fc.prefix_last
        out = last(
            qq,
            kk,
            *lay,
            *self._chain_args,
            self.nsamp,
            self.scene.T,
            *grids,
            *self._self_args,
            self._near_margin,
            state,
            end,
            frame,
        )
        return self._settle_near(qq, out)

    @cached_property
    def _near_margin(self) -> np.ndarray:
        """(S,) metres: how far above its threshold a segment's smallest object-grid value must
        lie to be trusted. Trilinear interpolation of a distance field overestimates it near a
        convex surface by up to about h²/8 times the sum of the principal curvatures of the
        level set, each at most 1/d at distance d (h = grid spacing): h² / (4 d) for
        d = the threshold; taken twice for safety, at most h / 2 (seen: 0.027 mm at d = 19 mm,
        h = 2 mm, on a YCB bottle)."""
        og = self.scene.object_grid if self.scene.object is not None else None
        if og is None:
            return np.zeros(self.S)
        h = float(og.spacing)
        thr = np.maximum(np.asarray(self.fast_tests.obj_thr, dtype=np.float64), h)
        return np.minimum(h * h / (2.0 * thr), 0.5 * h)

    def _settle_near(self, q: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Valid (N,) bool from the kernel's states: segments it flagged as near the object
        (within :attr:`_near_margin` of the threshold) are settled with the exact (FCL) capsule
        test, once per distinct segment pose."""
        valid = state >= 0
        near = np.flatnonzero(state > 0)
        if len(near) == 0:
            return valid
        a, b = self.capsule_axes(q[near])
        masks = state[near]
        clear = np.ones(len(near), bool)
        for s in range(self.S):
            sel = np.flatnonzero((masks >> s) & 1)
            if len(sel) == 0:
                continue
            clear[sel[self._settle_hits(s, a[sel, s], b[sel, s])]] = False
        valid[near[~clear]] = False
        return valid

    def _settle_hits(self, s: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(n,) bool: segment ``s`` on the axes a, b (n, 3) (hand frame) hits the object by
        the exact (FCL) test; one test per distinct pose (object frame, rounded to 0.1 nm)."""
        R, t = self.scene.T[:3, :3], self.scene.T[:3, 3]
        ends = np.round(np.hstack([_transform(a, R, t), _transform(b, R, t)]), 10)
        poses, inverse = np.unique(ends, axis=0, return_inverse=True)
        ex = self._object_settler
        hit = np.array([ex.object_hit(s, e[:3], e[3:]) for e in poses], dtype=bool)
        return hit[inverse.reshape(-1)]

    @cached_property
    def _object_settler(self):
        """An exact checker with the object test only (for :meth:`_settle_near`)."""
        from solvers.collide import ExactChecker  # lazy: imports fcl (exact backend only)

        return ExactChecker(
            self.lengths, self.scene.T, object_mesh=self.scene.object_exact, obj_thr=self._exact_object_thr
        )

    @cached_property
    def exact_checker(self):
        from solvers.collide import ExactChecker  # lazy: imports fcl (exact backend only)

        t = self.exact_tests
        sc = self.scene
        blockers = [(kind, geom, thr) for (kind, geom), thr in zip(sc.blocker_exact, t.blk_each)]
        return ExactChecker(
            self.lengths,
            sc.T,
            object_mesh=sc.object_exact,
            obj_thr=t.obj_thr,
            palm_vertices=np.asarray(self.hand.palm.vertices, dtype=np.float64),
            palm_thr=t.palm_thr,
            cap_a=self.cap_a,
            cap_b=self.cap_b,
            cap_thr=t.cap_thr,
            self_pairs=self.self_pairs,
            self_thr=t.self_thr,
            blockers=blockers,
        )

    def exact_valid_q(self, q: np.ndarray) -> np.ndarray:
        """(N,) bool validity of configurations q (N, d) with the exact (FCL) backend."""
        a, b = self.capsule_axes(q)
        return self.exact_checker.check(a, b)

    def valid(self, k: np.ndarray, backend: str = "fast") -> np.ndarray:
        """(N,) bool validity of lattice nodes k (N, d): the joint-space limits of the joint
        model first (a cheap mask), then the geometric tests on the nodes that passed."""
        q = self.angles(k)
        ok = self.joint_limits.mask(q)
        if not ok.any():
            return ok
        sub = q if ok.all() else q[ok]
        if backend == "fast":
            geo = self._fast_valid_k(np.asarray(k) if ok.all() else np.asarray(k)[ok], sub)
        else:
            geo = self.exact_valid_q(sub)
        if ok.all():
            return geo
        ok[ok] = geo
        return ok

    def flood(self, backend: str = "fast", progress=None):
        """Run the flood fill; returns a :class:`solvers.floodfill.FloodFillResult`.

        Raises GravError when the grasp pose itself is not valid (it would give an empty GraV).
        """
        from solvers.floodfill import flood_fill  # lazy: numba kernels (issue 18)

        if not self.valid(np.asarray(self.start, dtype=np.int64).reshape(1, -1), backend)[0]:
            raise GravError(
                f"the {self.finger}'s grasp pose does not pass the {backend} backend's own collision test "
                "(a contact the start check allowed is deeper between the test's samples); try the other "
                "backend or back the grasp off a little."
            )

        return flood_fill(
            self.lower,
            self.upper,
            self.start,
            lambda k: self.valid(k, backend),
            progress=progress,
            batch_size=131_072 if backend == "fast" else 4096,
        )


# ------------------------------------------------------------------------------- simulate
@dataclass
class _Fill:
    """One finger's flood fill inside :func:`simulate`: the lattice nodes it reached (compact
    ints; None once written, unless opposition points need them again) and what it cost."""

    problem: FingerProblem
    valid: np.ndarray | None
    n_evaluated: int
    seconds: float
    cpu_seconds: float


def _transform(p: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(N, 3) points mapped by rotation R and translation t (column form; faster than ``@`` here)."""
    return p[:, 0:1] * R[:, 0] + p[:, 1:2] * R[:, 1] + p[:, 2:3] * R[:, 2] + t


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
    from grav_design.hand import Hand  # lazy: only for GraV files older than lattice_range_deg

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


def lattice_bounds(q0: np.ndarray, lo: np.ndarray, hi: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Lattice index range (lower <= 0 <= upper, int64 per DOF) of a finger starting at ``q0``
    with range of motion [lo, hi] and ``step`` (radians)."""
    lower = np.minimum(np.ceil((lo - q0) / step - 1e-7), 0).astype(np.int64)
    upper = np.maximum(np.floor((hi - q0) / step + 1e-7), 0).astype(np.int64)
    return lower, upper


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


#: the palm polytopes of simulations (grav_design/cache.py, kind palms/): the hull code and qhull
PALM_STORE = ResultStore("palms", lambda: source_version(("solvers/sdf.py",), ("scipy", "numpy")))


def _mesh_arrays(obj) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a GraspObject without building its Trimesh (``obj.vertices`` /
    ``obj.faces``), or of anything with a ``mesh`` (a Trimesh) as before."""
    if hasattr(obj, "vertices") and hasattr(obj, "faces"):
        return obj.vertices, obj.faces
    return obj.mesh.vertices, obj.mesh.faces


#: the last whole-hand penetration checks (a design server re-simulates the same grasp with new
#: settings): key -> (weak refs to the hand and the object, answer); at most this many
_PENETRATION_MEMO: "OrderedDict[tuple, tuple]" = OrderedDict()
_PENETRATION_MEMO_SIZE = 16
_PENETRATION_LOCK = threading.Lock()


def _grasp_penetration(hand, obj, wrist: np.ndarray, angles: np.ndarray, tol_m: float, hint: str) -> str | None:
    """:func:`grav_design.grasp.core.penetration_error` of the grasp pose, remembered for the
    same hand and object objects, the same mesh arrays (by content), wrist pose, angles and
    tolerance, so that a repeated simulation of one grasp checks it once."""
    import hashlib
    import weakref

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


def _object_meta(obj) -> dict[str, Any] | None:
    if obj is None:
        return None
    return {
        "name": getattr(obj, "name", None),
        "hash": getattr(obj, "content_hash", None),
        "units": getattr(obj, "units_in", None),
        "source": getattr(obj, "source", None),
        "watertight": bool(getattr(obj, "watertight", False)),
    }


def _grasp_meta(grasp) -> Any:
    if hasattr(grasp, "to_dict"):
        try:
            return grasp.to_dict()
        except Exception:  # noqa: BLE001 - metadata must not break a finished simulation
            pass
    return {
        "template": getattr(grasp, "template", None),
        "angles_deg": np.degrees(np.asarray(grasp.angles, dtype=float)).round(6).tolist(),
        "roles": dict(getattr(grasp, "roles", {}) or {}),
    }


def simulate(
    grasp,
    fingers: Iterable[str] | str | None = None,
    step_deg: float = 5.0,
    backend: str = "fast",
    elements: Iterable[str] | str = ("centre",),
    blockers: Iterable[Any] = (),
    other_fingers_block: bool = True,
    rom_tolerance_deg: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
    contact_tolerance_mm: float = DEFAULT_CONTACT_TOLERANCE_MM,
    max_start_penetration_mm: float = DEFAULT_MAX_START_PENETRATION_MM,
    sdf_spacing_mm: float = DEFAULT_SDF_SPACING_MM,
    max_configurations: int | None = MAX_CONFIGURATIONS,
    joint_model: str | None = None,
    opposition: Iterable[str] | str | None = None,
    opposition_tolerance_mm: float | None = None,
    fast_kernel: str = "prefix",
    outside_rom: str = "refuse",
    mass_g: float | None = None,
    threads: int | None = None,
) -> GraV:
    """Simulate the Grasp Interaction Volume of a grasp.

    Parameters
    ----------
    grasp : Grasp
        Hand, object (or None for a free hand), wrist pose (hand → object, 4×4, metres) and
        the grasp's 21 joint angles (radians).
    fingers : iterable of str or "a,b" str, optional
        Fingers to move; default the grasp's free fingers. ``"releasable"``: every finger the
        grip can spare (:func:`grav_design.stability.releasable_fingers`, default parameters
        but ``mass_g``), recorded in ``metadata["stability"]``.
    mass_g : float, optional
        With ``fingers="releasable"``: the object's mass, grams, for the stability check (default
        a YCB scan's published mass, else volume x density).
    step_deg : float
        Lattice step, degrees, in (0, 45].
    backend : {"fast", "exact"}
        ``fast``: SDF grids + analytic hand geometry, vectorised (numba); ``exact``: python-fcl
        per configuration (the oracle; slow).
    elements : subset of ("centre", "pad", "nail")
        Fingertip interaction elements recorded per configuration.
    blockers : iterable of Blocker, str (``kind:shape:values``), dict or ``.json`` path
        Region blockers in the object frame (mm in text/JSON).
    other_fingers_block : bool
        The other fingers, frozen in the grasp pose, are obstacles (default True).
    rom_tolerance_deg : float
        The RoM is widened by this many degrees on both sides.
    progress : callable(done, total), optional
        Configurations evaluated so far / lattice size over all fingers.
    contact_tolerance_mm : float
        How deep a capsule may press into an obstacle (skin compression), mm.
    max_start_penetration_mm : float
        A grasp pose deeper than this into the object (or an obstruct blocker) is refused, mm.
    sdf_spacing_mm : float
        Node spacing of the fast backend's SDF grids, mm.
    max_configurations : int or None
        Refuse (GravError with the estimate) a joint lattice larger than this over all moving
        fingers before anything is built (default :data:`MAX_CONFIGURATIONS`; None: no limit).
    joint_model : {"anatomical", "independent"} or None
        Joint model (docs/hand.md "Joint models"); None: the hand spec's ``joint_model``.
    opposition : iterable of "thumb:finger", optional
        Pinch-target pairs (both digits free and simulated): adds points of element
        ``opposition`` per pair (see :mod:`grav_design.simulate.opposition`).
    opposition_tolerance_mm : float, optional
        Pads closer than this meet, mm (default 1.5).
    fast_kernel : {"prefix", "configuration"}
        The fast backend's kernel (docs/simulation.md "Backends"): ``prefix`` (default) or the
        per-configuration reference; both give the same GraV bit for bit.
    outside_rom : {"refuse", "extend"}
        A grasp whose moving fingers' angles lie outside the hand's range of motion (beyond
        ``rom_tolerance_deg``): ``refuse`` (default; GravError offering ``grav-design grasp
        --like``) or ``extend`` the lattice to include it with a ``SimulationWarning``.
    threads : int, optional
        Threads for the flood fills (fingers side by side, large kernel calls cut into ranges);
        None: ``GRAV_DESIGN_THREADS``, else ``NUMBA_NUM_THREADS``, else the cores
        (:func:`solvers.parallel.threads`). The GraV is the same bit for bit for any count.

    Returns
    -------
    GraV
        Points in the object frame; per point the total-rotation cost (deg), the other cost
        metrics, finger, element and the full joint-angle vector.

    Examples
    --------
    The thumb of a knife power grip, on a coarse 15 degree lattice:

    >>> import grav_design as gd
    >>> grasp = gd.grasp_from_template("adult-male-50", "knife", "medium_wrap")
    >>> grav = gd.simulate(grasp, fingers="thumb", step_deg=15)
    >>> grav  # doctest: +ELLIPSIS
    <GraV ... points, thumb, 15 deg, knife>
    >>> float(grav.cost.min())  # the grasp pose itself, degrees
    0.0
    >>> grav.metadata["fingers"]["thumb"]["configurations_reachable"] == len(grav)
    True
    """
    t_all = time.perf_counter()
    step = _check_step(step_deg)
    if backend not in BACKENDS:
        raise GravError(f"unknown backend '{backend}'; use fast or exact.")
    names = _check_elements(elements)
    defaulted = fingers is None
    stability_meta = None
    if isinstance(fingers, str) and fingers.strip().lower() == "releasable":
        # every finger the grip can spare (grav_design.stability), not only the template's free ones
        from grav_design.stability import releasable_fingers  # lazy: only for fingers='releasable' (+15 ms CPU)

        if getattr(grasp, "object", None) is None:
            raise GravError("--fingers releasable needs a grasp with an object (the stability check holds it).")
        fingers, stability = releasable_fingers(grasp, mass_g=mass_g)
        stability_meta = stability.metadata()
    fingers = _check_fingers(grasp, fingers)
    hand = grasp.hand
    for v, what in (
        (rom_tolerance_deg, "RoM tolerance"),
        (contact_tolerance_mm, "contact tolerance"),
        (max_start_penetration_mm, "allowed grasp penetration"),
    ):
        if not (math.isfinite(float(v)) and float(v) >= 0):
            raise GravError(f"the {what} must be a number >= 0, got {v}.")
    if not (math.isfinite(float(sdf_spacing_mm)) and 0.1 <= float(sdf_spacing_mm) <= 20):
        raise GravError(f"the SDF spacing must be between 0.1 and 20 mm, got {sdf_spacing_mm}.")
    if fast_kernel not in FAST_KERNELS:
        raise GravError(f"unknown fast kernel '{fast_kernel}'; use {' or '.join(FAST_KERNELS)}.")
    if joint_model is not None and joint_model not in JOINT_MODELS:
        raise GravError(f"unknown joint model '{joint_model}'; use {' or '.join(JOINT_MODELS)}.")
    if joint_model is not None and joint_model != hand.joint_model:
        hand = with_joint_model(hand, joint_model)

    pairs = parse_pairs(opposition)
    check_pairs_free(pairs, dict(getattr(grasp, "roles", {}) or {}), fingers)
    opp_tol = DEFAULT_OPPOSITION_TOLERANCE_MM if opposition_tolerance_mm is None else float(opposition_tolerance_mm)
    if not (math.isfinite(opp_tol) and opp_tol > 0):
        raise GravError(f"the opposition tolerance must be a positive number of mm, got {opposition_tolerance_mm}.")
    blk = as_blockers(blockers)
    angles = np.asarray(grasp.angles, dtype=np.float64).reshape(-1)
    if angles.shape != (len(DOFS),) or not np.all(np.isfinite(angles)):
        raise GravError(f"the grasp needs {len(DOFS)} finite joint angles.")
    if outside_rom not in ("refuse", "extend"):
        raise GravError(f"outside_rom must be 'refuse' or 'extend', got {outside_rom!r}.")
    if outside_rom == "refuse":
        check_grasp_in_rom(grasp, fingers, rom_tolerance_deg)
    check_lattice_size(grasp, fingers, step, rom_tolerance_deg, max_configurations)
    scene = Scene(grasp, blk, sdf_spacing_mm / 1000.0, contact_tolerance_mm / 1000.0)  # refuses an empty object
    if getattr(grasp, "object", None) is not None:
        # the whole hand (grasping digits and palm too, not only the fingers that move): a grasp
        # read from a file or a tracker is checked here, as grasp_from_angles checks its own
        msg = _grasp_penetration(
            hand,
            grasp.object,
            scene.T,
            angles,
            max_start_penetration_mm / 1000.0,
            f"fix the grasp's wrist pose or angles (at most {max_start_penetration_mm:g} mm is "
            "allowed; grav-design grasp --back-off backs the hand off)",
        )
        if msg is not None:
            raise GravError(msg)
    problems = []
    skipped = []
    for f in fingers:
        if defaulted and not any(hand.present[(f, s)] for s in SEGMENTS[f]):
            skipped.append(f"the {f} is amputated (no segments left) and was skipped.")
            continue
        problems.append(
            FingerProblem(
                scene,
                f,
                math.radians(step),
                other_fingers_block,
                math.radians(rom_tolerance_deg),
                max_start_penetration_mm / 1000.0,
                joint_model=hand.joint_model,
                fast_kernel=fast_kernel,
            )
        )
    if not problems:
        raise GravError("none of the grasp's free fingers has segments left to move.")
    sim_warnings = skipped + [w for p in problems for w in p.warnings]
    for w in sim_warnings:
        warnings.warn(w, SimulationWarning, stacklevel=2)
    total = sum(p.lattice_size for p in problems)
    forbid = [b for b in blk if b.kind == "forbid"]

    # 1) flood fill every finger (keep only the compact lattice indices), fingers side by side
    # on threads (solvers/parallel.py); thresholds and start checks first, in finger order
    for p in problems:
        _ = p.fast_tests if backend == "fast" else p.exact_tests  # thresholds + grasp-penetration check
    done = [0] * len(problems)
    done_lock = threading.Lock()

    def report(i: int, d: int) -> None:
        if progress is not None:
            with done_lock:
                done[i] = d
                progress(sum(done), total)

    def fill_one(i: int) -> _Fill:
        p = problems[i]
        t0, c0 = time.perf_counter(), cpu_clock()
        flood = p.flood(backend, progress=None if progress is None else lambda d, _n: report(i, d))
        p.__dict__.pop("_prefix_tables", None)  # the prefix kernel's tables serve the fill only: free them now
        span = int(max(np.abs(p.lower).max(), np.abs(p.upper).max()))
        valid = flood.valid.astype(np.int16 if span < 2**15 else np.int32)
        n_evaluated = flood.n_evaluated
        del flood  # the fill's int64 node arrays: only the compact copy is kept
        report(i, p.lattice_size)
        return _Fill(p, valid, n_evaluated, time.perf_counter() - t0, cpu_clock() - c0)

    with thread_limit(threads) as n_threads:
        fills: list[_Fill] = map_threads(
            fill_one, list(range(len(problems))), n_threads, weight=lambda i: problems[i].lattice_size
        )

    # 2) points, costs and joint angles, written once into preallocated arrays (chunked)
    cap = sum(len(fl.valid) for fl in fills if fl.valid is not None) * len(names)
    out: dict[str, np.ndarray] = {
        "points": np.empty((cap, 3)),
        "cost": np.empty(cap),
        "w": np.empty(cap),
        "m": np.empty(cap),
        "finger": np.empty(cap, np.int8),
        "element": np.empty(cap, np.int8),
        "joints": np.empty((cap, len(DOFS)), np.float32),
    }
    R, t = scene.T[:3, :3], scene.T[:3, 3]
    angles32 = angles.astype(np.float32)
    pos = 0
    fmeta: dict[str, Any] = {}
    chunk = 65_536  # rows per pass: the temporaries (angles, tips, costs) stay near 15 MB at any step
    for fill in fills:
        p, valid, n_eval, secs, cpu = fill.problem, fill.valid, fill.n_evaluated, fill.seconds, fill.cpu_seconds
        assert valid is not None  # set to None only below, after its points are written
        t0, c0 = time.perf_counter(), time.process_time()
        n_points = 0
        for _e_i, e in enumerate(names):
            for s0 in range(0, len(valid), chunk):
                q = p.angles(valid[s0 : s0 + chunk])
                pts = _transform(p.elements(q, (e,))[e], R, t)
                costs = finger_costs(p.finger, q, p.q0, hand.stiffness)
                keep = None
                if forbid:
                    keep = np.ones(len(pts), dtype=bool)
                    for b in forbid:
                        keep &= ~b.contains(pts, scene.object, spacing=scene.spacing)
                    pts, q = pts[keep], q[keep]
                    costs = {k: v[keep] for k, v in costs.items()}
                n = len(pts)
                sl = slice(pos, pos + n)
                out["points"][sl] = pts
                out["cost"][sl] = costs["total_rotation_deg"]
                out["w"][sl] = costs["weighted_deg"]
                out["m"][sl] = costs["max_joint_deg"]
                out["finger"][sl] = FINGERS.index(p.finger)
                out["element"][sl] = ELEMENTS.index(e)
                out["joints"][sl] = angles32
                out["joints"][sl, p.dof_slice] = q
                pos += n
                n_points += n
        fmeta[p.finger] = {
            "configurations_evaluated": int(n_eval),
            "configurations_reachable": int(len(valid)),
            "seconds": round(secs + time.perf_counter() - t0, 6),
            "cpu_seconds": round(cpu + time.process_time() - c0, 6),
            "points": n_points,
            "lattice_size": p.lattice_size,
            "lattice_lower": p.lower.tolist(),
            "lattice_upper": p.upper.tolist(),
            "lattice_range_deg": [np.degrees(p.range_lo).tolist(), np.degrees(p.range_hi).tolist()],
            "dofs": list(p.dof_names),
        }
        if not pairs:  # written: the lattice nodes are needed again only for opposition points
            fill.valid = None
            del valid
    if pos < cap:
        out = {k: v[:pos].copy() for k, v in out.items()}  # forbid removed points: release the rest
    opp_meta: dict[str, Any] = {}
    if pairs:
        by_finger: dict[str, tuple[FingerProblem, np.ndarray]] = {}
        for fill in fills:
            assert fill.valid is not None  # kept for the opposition points (pairs is not empty)
            by_finger[fill.problem.finger] = (fill.problem, fill.valid)
        extra = []
        for t_name, f_name in pairs:
            if t_name not in by_finger or f_name not in by_finger:
                missing = t_name if t_name not in by_finger else f_name
                raise GravError(
                    f"the opposition pair {t_name}:{f_name} needs the {missing}, which has no segments left to move."
                )
            (pt, vt), (pf, vf) = by_finger[t_name], by_finger[f_name]
            opp = opposition_points(
                pt,
                pf,
                vt,
                vf,
                hand,
                angles,
                (R, t),
                tolerance_mm=opp_tol,
                contact_tolerance_m=contact_tolerance_mm / 1000.0,
                forbid=forbid,
                scene=scene,
            )
            n = len(opp["points"])
            extra.append(
                {
                    "points": opp["points"],
                    "cost": opp["cost"],
                    "w": opp["weighted"],
                    "m": opp["max_joint"],
                    "finger": np.full(n, FINGERS.index(f_name), np.int8),
                    "element": np.full(n, OPPOSITION, np.int8),
                    "joints": opp["joints"],
                }
            )
            opp_meta[f"{t_name}:{f_name}"] = {
                "points": n,
                "pad_pairs_checked": opp["pairs_checked"],
                "pad_pairs_touching": opp["pairs_touching"],
                "tolerance_mm": opp_tol,
                "pulp_overlap_mm": opp["pulp_overlap_mm"],
                "seconds": round(opp["seconds"], 6),
                "cpu_seconds": round(opp["cpu_seconds"], 6),
            }
        out = {k: np.concatenate([out[k]] + [e[k] for e in extra]) for k in out}

    meta = {
        "hand": hand.to_dict() if hasattr(hand, "to_dict") else None,
        "joint_model": hand.joint_model_parameters(),
        "object": _object_meta(scene.object),
        "grasp": _grasp_meta(grasp),
        "wrist_pose": scene.T.tolist(),
        "step_deg": step,
        "backend": backend,
        "blockers": [b.to_dict() for b in blk],
        "elements": list(names),
        "fingers": fmeta,
        "other_fingers_block": bool(other_fingers_block),
        "rom_tolerance_deg": float(rom_tolerance_deg),
        "contact_tolerance_mm": float(contact_tolerance_mm),
        "sdf_spacing_mm": float(sdf_spacing_mm) if backend == "fast" else None,
        "warnings": sim_warnings,
        "seconds": round(time.perf_counter() - t_all, 6),
    }
    if stability_meta is not None:
        meta["stability"] = stability_meta
    if opp_meta:
        meta["opposition"] = opp_meta
    return GraV(
        points=out["points"],
        cost=out["cost"],
        finger=out["finger"],
        element=out["element"],
        joint_angles=out["joints"],
        costs={"weighted_deg": out["w"], "max_joint_deg": out["m"]},
        metadata=meta,
    )
