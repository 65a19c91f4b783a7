"""GraV simulation: per free finger, a complete flood fill over its joint lattice from the grasp pose.

See ``docs/simulation.md`` for the algorithm, the validity rules, costs, blockers and backends.
"""

from __future__ import annotations

import math
import threading
import time
import warnings
from typing import Any, Callable, Iterable

import numpy as np

from grav_design.errors import GravError
from grav_design.grav import GraV
from grav_design.hand.names import DOFS, SEGMENTS
from grav_design.hand.spec import JOINT_MODELS
from grav_design.hand.variants import with_joint_model
from grav_design.simulate.assemble import (
    _Fill,
    add_opposition,
    make_grav,
    run_metadata,
    write_points,
)
from grav_design.simulate.blockers import as_blockers
from grav_design.simulate.checks import (
    MAX_CONFIGURATIONS,
    _check_elements,
    _check_fingers,
    _check_step,
    _grasp_penetration,
    check_grasp_in_rom,
    check_lattice_size,
    estimate_configurations,
    finger_names,
    restore_lattice_ranges,
)
from grav_design.simulate.opposition import DEFAULT_OPPOSITION_TOLERANCE_MM, check_pairs_free, parse_pairs
from grav_design.simulate.problem import (
    BACKENDS,
    DEFAULT_CONTACT_TOLERANCE_MM,
    DEFAULT_MAX_START_PENETRATION_MM,
    DEFAULT_SDF_SPACING_MM,
    FAST_KERNELS,
    MAX_STEP_DEG,
    PREFIX_TABLE_MAX_BYTES,
    FingerProblem,
    Scene,
    SimulationWarning,
    lattice_bounds,
)
from solvers.parallel import cpu_clock, map_threads
from solvers.parallel import limit as thread_limit

#: Re-exported: the simulator's parts live in problem.py (the finger's lattice and tests, the
#: scene), checks.py (the checks before anything is built) and assemble.py (the GraV's arrays).
__all__ = [
    "BACKENDS",
    "DEFAULT_CONTACT_TOLERANCE_MM",
    "DEFAULT_MAX_START_PENETRATION_MM",
    "DEFAULT_SDF_SPACING_MM",
    "FAST_KERNELS",
    "MAX_CONFIGURATIONS",
    "MAX_STEP_DEG",
    "PREFIX_TABLE_MAX_BYTES",
    "FingerProblem",
    "Scene",
    "SimulationWarning",
    "check_grasp_in_rom",
    "check_lattice_size",
    "estimate_configurations",
    "finger_names",
    "lattice_bounds",
    "restore_lattice_ranges",
    "simulate",
]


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
    fingers_defaulted = fingers is None
    step, names, fingers, stability_meta, hand, pairs, opp_tol, blk, angles = _checked_request(
        grasp, fingers, step_deg, backend, elements, blockers, rom_tolerance_deg, contact_tolerance_mm,
        max_start_penetration_mm, sdf_spacing_mm, max_configurations, joint_model, opposition,
        opposition_tolerance_mm, fast_kernel, outside_rom, mass_g,
    )  # fmt: skip
    scene = Scene(grasp, blk, sdf_spacing_mm / 1000.0, contact_tolerance_mm / 1000.0)  # refuses an empty object
    _check_start_pose(grasp, hand, scene, angles, max_start_penetration_mm)
    problems, skipped = _problems(
        scene,
        hand,
        fingers,
        fingers_defaulted,
        step,
        other_fingers_block,
        rom_tolerance_deg,
        max_start_penetration_mm,
        fast_kernel,
    )
    sim_warnings = skipped + [w for p in problems for w in p.warnings]
    for w in sim_warnings:
        warnings.warn(w, SimulationWarning, stacklevel=2)
    forbid = [b for b in blk if b.kind == "forbid"]
    fills = _flood_all(problems, backend, progress, threads)
    out, fmeta = write_points(fills, names, scene, hand, angles, forbid, keep_nodes=bool(pairs))
    opp_meta: dict[str, Any] = {}
    if pairs:
        out, opp_meta = add_opposition(out, fills, pairs, hand, angles, scene, opp_tol, contact_tolerance_mm, forbid)
    meta = run_metadata(
        hand,
        scene,
        grasp,
        step,
        backend,
        blk,
        names,
        fmeta,
        {
            "other_fingers_block": bool(other_fingers_block),
            "rom_tolerance_deg": float(rom_tolerance_deg),
            "contact_tolerance_mm": float(contact_tolerance_mm),
            "sdf_spacing_mm": float(sdf_spacing_mm) if backend == "fast" else None,
        },
    )
    meta.update(warnings=sim_warnings, seconds=round(time.perf_counter() - t_all, 6))
    if stability_meta is not None:
        meta["stability"] = stability_meta
    if opp_meta:
        meta["opposition"] = opp_meta
    return make_grav(out, meta)


def _checked_request(
    grasp, fingers, step_deg, backend, elements, blockers, rom_tolerance_deg, contact_tolerance_mm,
    max_start_penetration_mm, sdf_spacing_mm, max_configurations, joint_model, opposition,
    opposition_tolerance_mm, fast_kernel, outside_rom, mass_g,
) -> tuple[float, Any, tuple[str, ...], dict[str, Any] | None, Any, Any, float, Any, np.ndarray]:  # fmt: skip
    """:func:`simulate`'s parameters checked (one sentence per bad value) and resolved: step
    (radians), elements, fingers (+ the stability record of ``"releasable"``), the checked hand,
    opposition pairs and tolerance (mm), blockers, the grasp's joint angles."""
    step = _check_step(step_deg)
    if backend not in BACKENDS:
        raise GravError(f"unknown backend '{backend}'; use fast or exact.")
    names = _check_elements(elements)
    fingers, stability_meta = _resolve_fingers(grasp, fingers, mass_g)
    hand = _checked_hand(
        grasp.hand,
        rom_tolerance_deg,
        contact_tolerance_mm,
        max_start_penetration_mm,
        sdf_spacing_mm,
        fast_kernel,
        joint_model,
    )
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
    return step, names, fingers, stability_meta, hand, pairs, opp_tol, blk, angles


def _resolve_fingers(grasp, fingers, mass_g: float | None) -> tuple[tuple[str, ...], dict[str, Any] | None]:
    """The fingers to move (``"releasable"``: every finger the grip can spare, with the
    stability check's metadata) and that metadata (None otherwise)."""
    stability_meta = None
    if isinstance(fingers, str) and fingers.strip().lower() == "releasable":
        # every finger the grip can spare (grav_design.stability), not only the template's free ones
        from grav_design.stability import releasable_fingers  # lazy: only for fingers='releasable' (+15 ms CPU)

        if getattr(grasp, "object", None) is None:
            raise GravError("--fingers releasable needs a grasp with an object (the stability check holds it).")
        fingers, stability = releasable_fingers(grasp, mass_g=mass_g)
        stability_meta = stability.metadata()
    return _check_fingers(grasp, fingers), stability_meta


def _checked_hand(
    hand,
    rom_tolerance_deg: float,
    contact_tolerance_mm: float,
    max_start_penetration_mm: float,
    sdf_spacing_mm: float,
    fast_kernel: str,
    joint_model: str | None,
):
    """The hand to simulate (with ``joint_model`` if given) after the numeric settings are checked."""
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
    return hand


def _check_start_pose(grasp, hand, scene: Scene, angles: np.ndarray, max_start_penetration_mm: float) -> None:
    """Refuse a grasp pose whose whole hand (grasping digits and palm too, not only the fingers
    that move) penetrates the object: a grasp read from a file or a tracker is checked here, as
    grasp_from_angles checks its own."""
    if getattr(grasp, "object", None) is None:
        return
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


def _problems(
    scene: Scene,
    hand,
    fingers: tuple[str, ...],
    defaulted: bool,
    step: float,
    other_fingers_block: bool,
    rom_tolerance_deg: float,
    max_start_penetration_mm: float,
    fast_kernel: str,
) -> tuple[list[FingerProblem], list[str]]:
    """One :class:`FingerProblem` per finger to move, and the sentences of the fingers skipped
    (amputated, when the fingers were defaulted)."""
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
    return problems, skipped


def _flood_all(
    problems: list[FingerProblem],
    backend: str,
    progress: Callable[[int, int], None] | None,
    threads: int | None = None,
) -> list[_Fill]:
    """Flood fill every finger, keeping only the compact lattice indices (and what each cost);
    the fingers run side by side on threads (solvers/parallel.py), thresholds and start checks
    first, in finger order."""
    total = sum(p.lattice_size for p in problems)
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
        return map_threads(fill_one, list(range(len(problems))), n_threads, weight=lambda i: problems[i].lattice_size)
