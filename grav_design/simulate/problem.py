"""The joint lattice and validity tests of one finger of a grasp (:class:`FingerProblem`) and the
scene it moves in (:class:`Scene`: the object's and blockers' distance grids, the palm), for
:func:`grav_design.simulate.core.simulate`."""

from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np

from grav_design.cache import DEFAULT_STORE, ResultStore, exact_floats, source_version
from grav_design.cache import key_of as cache_key_of
from grav_design.errors import GravError
from grav_design.hand.names import DOFS, FINGER_DOFS, FINGERS, SEGMENTS
from grav_design.hand.palmarch import arched_palm_vertices
from grav_design.simulate.blockers import Blocker
from grav_design.simulate.joints import JointLimits
from solvers import fastcheck as fc
from solvers.fastcheck import PREFIX_UNKNOWN, chain_axes, chain_tips, check_chain_configurations
from solvers.floodfill import flood_fill
from solvers.geometry import points_triangles_min_distance, segment_segment_distance, winding_number
from solvers.sdf import ConvexPolytope, SDFGrid, mesh_sdf, sample_grid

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
#: up to this many near-contact rows are settled one exact test each, without looking for the
#: distinct poses first: np.unique over rows costs several exact tests (about 170 µs against 25-35
#: µs) and a batch's near rows are nearly always distinct (103 of 103 at 5°); the answers are the same
_SETTLE_DIRECT = 32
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


#: the exact backend's object meshes (FCL bounding-volume trees, about 1 ms per 500 faces to
#: build) of the last few objects, by content: a design loop simulating one object again and
#: again builds it once (the tree is read-only; capsules carry the transforms)
_MESHES: OrderedDict[bytes, object] = OrderedDict()
_MESHES_KEEP = 4
_MESH_LOCK = threading.Lock()


class SimulationWarning(UserWarning):
    """Something the user should know about a simulation (e.g. a grasp outside the RoM)."""


#: the palm polytopes of simulations (grav_design/cache.py, kind palms/): the hull code and qhull
PALM_STORE = ResultStore("palms", lambda: source_version(("solvers/sdf.py",), ("scipy", "numpy")))


def _mesh_arrays(obj) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a GraspObject without building its Trimesh (``obj.vertices`` /
    ``obj.faces``), or of anything with a ``mesh`` (a Trimesh) as before."""
    if hasattr(obj, "vertices") and hasattr(obj, "faces"):
        return obj.vertices, obj.faces
    return obj.mesh.vertices, obj.mesh.faces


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
        key = hashlib.blake2b(self.obj_vertices.tobytes() + b"|" + self.obj_faces.tobytes(), digest_size=16).digest()
        with _MESH_LOCK:
            mesh = _MESHES.get(key)
            if mesh is not None:
                _MESHES.move_to_end(key)
                return mesh
        mesh = MeshObstacle(self.obj_vertices, self.obj_faces, solid=True)
        with _MESH_LOCK:
            _MESHES[key] = mesh
            while len(_MESHES) > _MESHES_KEEP:
                _MESHES.popitem(last=False)
        return mesh

    @cached_property
    def palm_vertices(self) -> np.ndarray:
        """The palm slab at the grasp pose, cupped by the arch of the grasping ring and little
        (docs/hand.md "Palm arch"); a free finger's corner stays flat, as it moves."""
        held = [f for f in ("ring", "little") if self.grasp.roles.get(f) == "grasping"]
        return np.ascontiguousarray(arched_palm_vertices(self.hand, self.grasp.angles, held), dtype=np.float64)

    @cached_property
    def palm(self):
        """The palm's convex polytope: from the disk cache (``palms/``) when this palm was seen
        before, else its convex hull (scipy.spatial's qhull), stored."""

        pts = self.palm_vertices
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

        qq = np.ascontiguousarray(np.asarray(q, dtype=np.float64).reshape(-1, len(self.q0)))
        a, b, _ = chain_axes(qq, self._p0, self._B, self._s, self._eff_len, self.finger == "thumb", self._pron, self.S)
        return a, b

    def elements(self, q: np.ndarray, names: Sequence[str]) -> dict[str, np.ndarray]:
        """Fingertip points (N, 3) per element name, hand frame, metres (as ``Hand.finger_elements``).

        centre = the end of the last capsule (the tip sphere's centre); pad / nail = centre ∓ r·y
        of the last segment's frame.
        """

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

    def _object_clearance_exact(self, s: int, verts, faces, solid: bool, above: float = math.inf) -> float:
        """Exact start clearance of segment ``s`` (signed when ``solid``), metres, over samples
        every 0.25 mm. A clearance above ``above`` may come back as ``inf``: outside the mesh,
        only the triangles whose bounding box lies within ``above`` of the samples' box are
        measured (the others are farther than that from every sample), so the answer is the
        same whenever it is at most ``above``."""
        n = max(2, int(math.ceil(self.lengths[s] / 2.5e-4)) + 1)
        pts = self._samples(self.a0[s], self.b0[s], n) @ self.scene.T[:3, :3].T + self.scene.T[:3, 3]
        inside = solid and winding_number(pts[:1], verts, faces)[0] > 0.5
        tris = np.ascontiguousarray(verts[faces])
        if not inside and math.isfinite(above):
            gap = np.maximum(np.maximum(tris.min(axis=1) - pts.max(axis=0), pts.min(axis=0) - tris.max(axis=1)), 0.0)
            tris = np.ascontiguousarray(tris[np.einsum("ij,ij->i", gap, gap) <= (above + 1e-6) ** 2])
            if len(tris) == 0:
                return math.inf
        d = points_triangles_min_distance(pts, tris).min()
        return float(-d if inside else d)

    def _check_start(self, what: str, s: int, clearance: float, thr: float) -> None:
        pen = (thr + self.scene.tol) - clearance  # capsule radius (+ pair radius) minus clearance
        if pen > self.max_start_penetration + _EPS:
            raise GravError(
                f"in the grasp pose the {self.finger} {self.seg_names[s]} segment penetrates {what} by "
                f"{pen * 1000:.1f} mm (more than {self.max_start_penetration * 1000:g} mm); fix the grasp's wrist pose or angles."
            )

    @cached_property
    def fast_tests(self) -> _Tests:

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
        return np.array([self._exact_object_thr_of(s) for s in range(self.S)], dtype=np.float64)

    def _exact_object_thr_of(self, s: int) -> float:
        """Segment ``s``'s entry of :attr:`_exact_object_thr` (computed once; the settling of
        near contacts needs only the segments it settles)."""
        done = self.__dict__.setdefault("_exact_thr_done", {})
        if s not in done:
            thr = float(self._base()[0][s])
            sc = self.scene
            if sc.object is not None:
                # only a clearance below the threshold changes it (or fails the start check)
                c = self._object_clearance_exact(s, sc.obj_vertices, sc.obj_faces, True, above=thr + 2 * _EPS)
                self._check_start("the object", s, c, thr)
                thr = min(thr, c - _EPS)
            done[s] = thr
        return done[s]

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

        qq = np.ascontiguousarray(np.asarray(q, dtype=np.float64).reshape(-1, len(self.q0)))
        state = check_chain_configurations(
            qq, *self._chain_args, self.nsamp, self.scene.T, *self._grid_args, *self._self_args, self._near_margin
        )
        return self._settle_near(qq, state)

    @cached_property
    def _prefix_tables(self) -> dict | None:
        """The prefix kernel's lattice bookkeeping and tables (None: they would exceed
        :data:`PREFIX_TABLE_MAX_BYTES`, or the finger has a single segment)."""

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
        ex = self._object_settler(s)
        if len(ends) <= _SETTLE_DIRECT:
            return np.array([ex.object_hit(s, e[:3], e[3:]) for e in ends], dtype=bool)
        poses, inverse = np.unique(ends, axis=0, return_inverse=True)
        hit = np.array([ex.object_hit(s, e[:3], e[3:]) for e in poses], dtype=bool)
        return hit[inverse.reshape(-1)]

    def _object_settler(self, s: int):
        """An exact checker with segment ``s``'s object test only (for :meth:`_settle_near`), made once."""
        from solvers.collide import ExactChecker  # lazy: imports fcl (exact backend only)

        made = self.__dict__.setdefault("_settlers", {})
        if s not in made:
            thr = np.full(self.S, -np.inf)
            thr[s] = self._exact_object_thr_of(s)
            made[s] = ExactChecker(self.lengths, self.scene.T, object_mesh=self.scene.object_exact, obj_thr=thr)
        return made[s]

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
            palm_vertices=sc.palm_vertices,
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


def _transform(p: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(N, 3) points mapped by rotation R and translation t (column form; faster than ``@`` here)."""
    return p[:, 0:1] * R[:, 0] + p[:, 1:2] * R[:, 1] + p[:, 2:3] * R[:, 2] + t


def lattice_bounds(q0: np.ndarray, lo: np.ndarray, hi: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Lattice index range (lower <= 0 <= upper, int64 per DOF) of a finger starting at ``q0``
    with range of motion [lo, hi] and ``step`` (radians)."""
    lower = np.minimum(np.ceil((lo - q0) / step - 1e-7), 0).astype(np.int64)
    upper = np.maximum(np.floor((hi - q0) / step + 1e-7), 0).astype(np.int64)
    return lower, upper
