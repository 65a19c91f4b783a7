"""Which fingers can let go: static equilibrium of a grasp by contact wrenches.

Model (docs/stability.md): the object is rigid and static; each contact of the hand
(:mod:`grav_design.stability.contacts`) pushes along its inward normal with a force inside its
friction cone (point contact with friction, or a soft finger that also resists a torsion about
the normal) and at most ``max_force_n`` along the normal. Gravity pulls at the centre of mass
(:mod:`grav_design.stability.mass`) along the object frame's -Z (or ``gravity``), and every
direction within ``tilt_deg`` of it is checked (the axis and :data:`RIM_DIRECTIONS` directions
on the rim of that cone), since a held object is carried and tilted.

* **holds**: the contacts balance the weight for every sampled gravity direction (the worst-case
  *load factor*, the largest multiple of the weight they balance, is at least 1).
* **quality**: with the weight balanced (nominal direction), the largest extra disturbance that
  is resisted in every one of the 12 directions +-x, +-y, +-z of force and of torque, divided
  by the weight ``m g`` (a torque of ``m g L`` counts as one weight; ``L`` = the object's
  largest vertex distance from its centre of mass). 0 when the grasp does not hold.
* **force closure**: the contacts, with unbounded forces, can resist any wrench (each of the 12
  unit wrenches is reachable: a convex cone holding +-e_k is the whole space).
* per finger: ``required`` = the grasp does not hold without that finger's contacts;
  ``quality_without``; and the largest sets of fingers that can leave together, greedily
  (add the finger that keeps the largest load factor) and exactly (every subset of the
  singly-releasable fingers; a set holding a required finger cannot hold).

The engine (:mod:`solvers.grasp_wrench`) solves all scenarios of a phase in one conic program
(cvxpy, imported when first used) or, as the cross-check, in one linear program.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from grav_design.errors import GravError
from grav_design.hand.names import FINGERS
from grav_design.stability.contacts import DEFAULT_CONTACT_TOLERANCE_MM, Contact, grasp_contacts
from grav_design.stability.mass import DEFAULT_DENSITY_G_CM3, MassProperties, check_mass_g, mass_properties, positive
from solvers import grasp_wrench as gw
from solvers.grasp_wrench import tangent_frames

#: Friction coefficient of skin on common materials: the grasp validity check's
#: (grav_design.grasp.validity.DEFAULT_MU, issue 24; not imported from there to keep this
#: package's import light; tests/test_grasp_validity.py checks they agree). docs/stability.md.
DEFAULT_FRICTION = 0.8
#: Largest normal force per contact, newtons: the validity check's (DEFAULT_MAX_FORCE_N there).
DEFAULT_MAX_FORCE_N = 20.0
#: Gravity may deviate this far from its nominal direction (a carried, tilted object), degrees.
DEFAULT_TILT_DEG = 30.0
#: Directions sampled on the rim of the tilt cone (plus its axis).
RIM_DIRECTIONS = 6
GRAVITY_M_S2 = 9.81
#: Contact models: point contact with friction, soft finger (torsion about the normal too).
CONTACT_MODELS = ("point", "soft")
#: Soft-finger torsion length (the torsional friction is mu x this x the normal force), metres:
#: an assumed pad contact radius of 4 mm.
SOFT_TORSION_M = 0.004
METHODS = ("socp", "lp")
#: Generators of the LP's inscribed cones: a polygon of 16 edges (point contact: inner radius
#: cos(pi/16) = 0.981 of the cone's), 64 directions on the soft finger's 3-D ball.
LP_EDGES = {"point": 16, "soft": 64}
#: Load factors within this of 1 count as holding (solver tolerance).
HOLD_TOL = 1e-6

#: Friction coefficients of particular objects (by object name) that replace the default when
#: no friction is given; add to it, or pass a mapping ``{name: mu}`` as ``friction``.
OBJECT_FRICTION: dict[str, float] = {}


def check_friction(mu, what: str = "friction coefficient") -> float:
    return positive(mu, what)


def friction_for(obj, friction=None) -> float:
    """The friction coefficient for ``obj``: a number, or a mapping ``{object name: mu}``
    (key ``"default"`` for the others), or None (:data:`OBJECT_FRICTION`, else the default)."""
    name: str | None = getattr(obj, "name", None)
    own = DEFAULT_FRICTION if name is None else OBJECT_FRICTION.get(name, DEFAULT_FRICTION)
    if friction is None:
        return check_friction(own)
    if isinstance(friction, Mapping):
        return check_friction(friction.get(name, friction.get("default", own)), f"friction coefficient of '{name}'")
    return check_friction(friction)


def gravity_directions(
    gravity=(0.0, 0.0, -1.0), tilt_deg: float = DEFAULT_TILT_DEG, rim: int = RIM_DIRECTIONS
) -> np.ndarray:
    """(D, 3) unit gravity directions: the nominal one, then ``rim`` on the cone of ``tilt_deg``."""
    try:
        g = np.asarray(gravity, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise GravError(f"gravity must be 3 numbers x,y,z (got {gravity!r}).") from None
    if g.shape != (3,) or not np.all(np.isfinite(g)) or np.linalg.norm(g) < 1e-12:
        raise GravError(f"gravity must be 3 finite numbers x,y,z, not all zero (got {gravity!r}).")
    t = float(tilt_deg)
    if not math.isfinite(t) or t < 0 or t >= 90:
        raise GravError(f"the tilt must be at least 0 and less than 90 degrees (got {tilt_deg}).")
    g = g / np.linalg.norm(g)
    if t == 0 or rim <= 0:
        return g[None]
    u, v = (x[0] for x in tangent_frames(g[None]))
    th = 2.0 * math.pi * np.arange(rim) / rim
    s, c = math.sin(math.radians(t)), math.cos(math.radians(t))
    ring = c * g[None] + s * (np.cos(th)[:, None] * u[None] + np.sin(th)[:, None] * v[None])
    return np.vstack([g[None], ring])


@dataclass
class StabilityResult:
    """Outcome of :func:`stability`; :meth:`to_dict` is the ``stability --json`` document."""

    contacts: list[Contact]
    mass: MassProperties
    friction: float
    max_force_n: float
    gravity: np.ndarray
    tilt_deg: float
    contact_model: str
    method: str
    holds: bool
    load_factor: float
    force_closure: bool
    quality: float
    fingers: list[dict[str, Any]]
    releasable: dict[str, list[str]]
    notes: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def required(self) -> tuple[str, ...]:
        return tuple(f["finger"] for f in self.fingers if f["required"])

    @property
    def spare(self) -> tuple[str, ...]:
        """Fingers that can leave one at a time (not required), FINGERS order."""
        return tuple(f["finger"] for f in self.fingers if not f["required"])

    def to_dict(self) -> dict[str, Any]:
        return {
            "fingers": [
                {
                    "finger": f["finger"],
                    "required": bool(f["required"]),
                    "quality_without": round(float(f["quality_without"]), 6),
                }
                for f in self.fingers
            ],
            "releasable": {k: list(v) for k, v in self.releasable.items()},
            "contacts": [c.to_dict() for c in self.contacts],
            "mass_g": round(self.mass.mass_kg * 1000.0, 3),
            "mass_source": self.mass.mass_source,
            "mass_citation": self.mass.mass_citation,
            "com_mm": [round(float(v) * 1000.0, 3) for v in self.mass.com],
            "contact_model": self.contact_model,
            "friction": self.friction,
            "force_closure": bool(self.force_closure),
            "quality": round(float(self.quality), 6),
            "max_force_n": self.max_force_n,
        }

    def metadata(self) -> dict[str, Any]:
        """What a GraV records about the stability check behind ``--fingers releasable``."""
        return {
            "holds": bool(self.holds),
            "spare": list(self.spare),
            "required": list(self.required),
            "releasable": {k: list(v) for k, v in self.releasable.items()},
            "quality": round(float(self.quality), 6),
            "force_closure": bool(self.force_closure),
            "mass_g": round(self.mass.mass_kg * 1000.0, 3),
            "mass_source": self.mass.mass_source,
            "friction": self.friction,
            "max_force_n": self.max_force_n,
            "gravity": [round(float(v), 6) for v in self.gravity],
            "tilt_deg": self.tilt_deg,
            "contact_model": self.contact_model,
            "contacts": len(self.contacts),
            "notes": list(self.notes),
        }


def _unit_wrenches() -> np.ndarray:
    return np.vstack([np.eye(6), -np.eye(6)])


def stability(
    grasp,
    mass_g: float | None = None,
    friction=None,
    max_force_n: float = DEFAULT_MAX_FORCE_N,
    gravity=(0.0, 0.0, -1.0),
    tilt_deg: float = DEFAULT_TILT_DEG,
    density_g_cm3: float = DEFAULT_DENSITY_G_CM3,
    contact_model: str = "soft",
    tolerance_mm: float = DEFAULT_CONTACT_TOLERANCE_MM,
    method: str = "socp",
    solver: str | None = None,
    contacts: list[Contact] | None = None,
    mass: MassProperties | None = None,
) -> StabilityResult:
    """Static stability of a grasp and which fingers can leave (see the module doc).

    Parameters
    ----------
    grasp : Grasp with an object
    mass_g : float, optional
        The object's mass, grams (default: a YCB scan's published mass, else mesh volume x
        ``density_g_cm3``; ``result.mass.mass_source`` says which).
    friction : float or mapping {object name: mu}, optional
        Friction coefficient (default :data:`DEFAULT_FRICTION`, or the object's entry in
        :data:`OBJECT_FRICTION`).
    max_force_n : float
        Largest normal force of one contact, newtons.
    gravity : 3 numbers
        Nominal gravity direction in the object frame (normalised; g = 9.81 m/s2).
    tilt_deg : float
        Every gravity direction within this angle of the nominal one must be resisted.
    contact_model : "soft" (default, the validity check's) | "point"
    tolerance_mm : float
        Gap under which a hand part touches, mm.
    method : "socp" (exact cones, cvxpy) | "lp" (linearised cones, scipy linprog)
    contacts, mass : precomputed contacts / mass properties (reuse across methods)
    """
    t0 = time.perf_counter()
    mu, fmax, tol, dirs = _checked_inputs(
        grasp, friction, max_force_n, tolerance_mm, mass_g, gravity, tilt_deg, contact_model, method
    )
    if mass is None:
        mass = mass_properties(grasp.object, density_g_cm3, mass_g)
    if contacts is None:
        contacts = grasp_contacts(grasp, tol)
    name = getattr(grasp.object, "name", "object")
    if not contacts:
        raise GravError(
            f"the grasp does not touch the object '{name}' (no hand part within {tol:g} mm of its "
            "surface), so nothing holds it."
        )
    notes = [mass.note] if mass.note else []
    v = getattr(grasp, "validity", None)
    if v is not None and not v.ok:  # a grasp kept with allow_invalid: every table that uses it says so
        notes.append(f"this grasp fails its validity check: {v.sentence()}.")
    prog = _Program(contacts, mass, mu, fmax, dirs, contact_model, method, solver)
    hand_fingers = [f for f in FINGERS if f in set(prog.owner)]
    fc, spare = _single_removals(prog, hand_fingers)
    all_spare = _spare_sets(prog, spare)
    best, greedy = _releasable_sets(prog, spare, all_spare)
    free_anyway = [f for f in FINGERS if f not in hand_fingers]

    def with_free(s):
        return [f for f in FINGERS if f in set(s) or f in free_anyway]

    load, qual = prog.load, prog.qual
    if not prog.holds:
        notes.append(
            f"the contacts cannot hold '{name}' even with every finger (worst-case load factor "
            f"{load[()]:.2f} of its weight)."
        )
    return StabilityResult(
        contacts=list(contacts),
        mass=mass,
        friction=mu,
        max_force_n=fmax,
        gravity=dirs[0],
        tilt_deg=float(tilt_deg),
        contact_model=contact_model,
        method=method,
        holds=prog.holds,
        load_factor=load[()],
        force_closure=fc,
        quality=qual.get((), 0.0),
        fingers=_finger_rows(prog, hand_fingers, spare),
        releasable={"greedy": with_free(greedy), "exact": with_free(best)},
        notes=notes,
        seconds=time.perf_counter() - t0,
    )


def _checked_inputs(grasp, friction, max_force_n, tolerance_mm, mass_g, gravity, tilt_deg, contact_model, method):
    """(mu, largest force N, contact tolerance mm, gravity directions) of :func:`stability`'s
    arguments; a bad one is a GravError sentence."""
    if getattr(grasp, "object", None) is None:
        raise GravError("the grasp has no object, so there is nothing to hold; give --object.")
    if contact_model not in CONTACT_MODELS:
        raise GravError(f"unknown contact model '{contact_model}'; use {' or '.join(CONTACT_MODELS)}.")
    if method not in METHODS:
        raise GravError(f"unknown stability method '{method}'; use {' or '.join(METHODS)}.")
    mu = friction_for(grasp.object, friction)
    fmax = positive(max_force_n, "maximum contact force", "N")
    tol = float(tolerance_mm)
    if not math.isfinite(tol) or tol < 0:
        raise GravError(f"the contact tolerance must be a number >= 0 mm (got {tolerance_mm}).")
    if mass_g is not None:
        check_mass_g(mass_g)
    return mu, fmax, tol, gravity_directions(gravity, tilt_deg)


class _Program:
    """The contact-force programs of one grasp: load factors (``load``) and qualities (``qual``)
    keyed by the tuple of fingers removed, filled by :meth:`run`."""

    def __init__(self, contacts, mass, mu, fmax, dirs, contact_model, method, solver):
        P = np.array([c.point for c in contacts]) - mass.com
        N = np.array([c.normal for c in contacts])
        torsion = SOFT_TORSION_M if contact_model == "soft" else None
        self.basis = gw.contact_basis(P, N, length=mass.radius_m, torsion=torsion)
        self.owner = np.array([c.finger for c in contacts])
        self.mu, self.fmax, self.method, self.solver, self.contact_model = mu, fmax, method, solver, contact_model
        self.weight = mass.mass_kg * GRAVITY_M_S2
        self.W = np.zeros((len(dirs), 6))
        self.W[:, :3] = self.weight * dirs  # about the centre of mass: no torque
        self.U = _unit_wrenches()
        self.D = len(dirs)
        self.n = len(contacts)
        self.shrunk = self.W[:1] * (1.0 - 1e-5)  # the nominal weight, shrunk by the solver tolerance
        self.load: dict[tuple, float] = {}
        self.qual: dict[tuple, float] = {}
        self.holds = False

    def solve(self, bounds, directions, offsets=None):
        if self.method == "socp":
            return gw.load_factors_socp(self.basis, self.mu, bounds, directions, offsets, solver=self.solver)
        return gw.load_factors_lp(self.basis, self.mu, bounds, directions, offsets, edges=LP_EDGES[self.contact_model])

    def mask_without(self, fs) -> np.ndarray:
        return ~np.isin(self.owner, list(fs))

    def run(self, groups) -> None:
        """Solve groups (fingers removed, "load" | "quality") in one program; fill load / qual."""
        D, W, U, fmax = self.D, self.W, self.U, self.fmax
        parts = []
        for s, kind in groups:
            m = fmax * self.mask_without(s)
            if kind == "load":
                parts.append((np.repeat(m[None], D, axis=0), W, np.zeros((D, 6))))
            else:  # the largest extra unit wrench on top of the weight (the mask holds the weight)
                parts.append((np.repeat(m[None], 12, axis=0), U, np.repeat(self.shrunk, 12, axis=0)))
        a = self.solve(*(np.vstack([p[i] for p in parts]) for i in range(3)))
        if np.isnan(a).any():  # an offset the solver found infeasible: solve the groups one by one
            a = np.concatenate([self.solve(*p) for p in parts])
        pos = 0
        for (s, kind), p in zip(groups, parts):
            v = a[pos : pos + len(p[0])]
            pos += len(p[0])
            if kind == "load":
                self.load[s] = float(v.min())
            else:
                self.qual[s] = 0.0 if np.isnan(v).any() else float(v.min()) / self.weight

    def holding(self, s) -> bool:
        return self.holds if len(s) == 0 else self.load.get(tuple(s), 0.0) >= 1.0 - HOLD_TOL


def _single_removals(prog: _Program, hand_fingers: list[str]) -> tuple[bool, list[str]]:
    """Phase 1: the whole grasp and each finger removed (every gravity direction), and force
    closure, in one program; (force closure, the fingers each of which can leave alone)."""
    masks1: list[tuple[str, ...]] = [()] + [(f,) for f in hand_fingers]
    D, fmax = prog.D, prog.fmax
    b1 = np.vstack(
        [np.repeat((fmax * prog.mask_without(m))[None], D, axis=0) for m in masks1] + [np.ones((12, prog.n))]
    )
    d1 = np.vstack([prog.W] * len(masks1) + [prog.U])
    a1 = prog.solve(b1, d1)
    if np.isnan(a1).any():
        raise GravError("the conic solver failed on this grasp's contact forces; try --method lp.")  # pragma: no cover
    prog.load.update({m: float(a1[i * D : (i + 1) * D].min()) for i, m in enumerate(masks1)})
    fc = bool(a1[len(masks1) * D :].min() > 1e-6)
    prog.holds = prog.load[()] >= 1.0 - HOLD_TOL
    spare = [f for f in hand_fingers if prog.holds and prog.load[(f,)] >= 1.0 - HOLD_TOL]
    return fc, spare


def _spare_sets(prog: _Program, spare: list[str]) -> bool:
    """Phase 2: the quality of the grasp and of each spare removal; all spare fingers together;
    then sets level by level (a set is tried only when all its subsets hold: monotone).
    Whether all the spare fingers can leave together."""
    groups: list[tuple[tuple[str, ...], str]] = ([((), "quality")] if prog.holds else []) + [
        ((f,), "quality") for f in spare
    ]
    if len(spare) >= 2:
        groups.append((tuple(spare), "load"))
    if len(spare) >= 3:
        groups += [(c, "load") for c in itertools.combinations(spare, 2)]
    if groups:
        prog.run(groups)
    all_spare = len(spare) >= 2 and prog.holding(tuple(spare))
    level = 3
    while not all_spare and level < len(spare):
        cands = [
            c
            for c in itertools.combinations(spare, level)
            if all(prog.holding(sub) for sub in itertools.combinations(c, level - 1))
        ]
        if not cands:
            break
        prog.run([(c, "load") for c in cands])
        level += 1
    return all_spare


def _finger_rows(prog: _Program, hand_fingers: list[str], spare: list[str]) -> list[dict[str, Any]]:
    """One row per finger: required, quality and load factor without it."""
    load, qual = prog.load, prog.qual
    fingers = []
    for f in FINGERS:
        if f in hand_fingers:
            req = f not in spare
            fingers.append(
                {
                    "finger": f,
                    "required": req,
                    "quality_without": 0.0 if req else qual.get((f,), 0.0),
                    "load_factor_without": load[(f,)],
                }
            )
        else:
            fingers.append(
                {"finger": f, "required": False, "quality_without": qual.get((), 0.0), "load_factor_without": load[()]}
            )
    return fingers


def _releasable_sets(prog: _Program, spare: list[str], all_spare: bool) -> tuple[tuple, list[str]]:
    """(exact, greedy) sets of spare fingers that can leave together."""
    load, holding = prog.load, prog.holding
    # exact: the largest holding set of spare fingers (ties: the larger load factor)
    best: tuple = (
        tuple(spare)
        if all_spare
        else max((k for k in load if k and holding(k)), key=lambda k: (len(k), load[k]), default=())
    )
    # greedy: add the spare finger that keeps the largest load factor while it still holds
    greedy: list[str] = list(spare) if all_spare else []
    while not all_spare:
        cands = [tuple(f for f in FINGERS if f in set(greedy) | {g}) for g in spare if g not in greedy]
        cands = [c for c in cands if holding(c)]
        if not cands:
            break
        greedy = list(max(cands, key=lambda c: load[c]))
    return best, greedy


def releasable_fingers(grasp, **kwargs) -> tuple[tuple[str, ...], StabilityResult]:
    """The fingers the grip can spare one at a time (``simulate --fingers releasable``) and the
    stability result; GravError when there is none."""
    res = stability(grasp, **kwargs)
    spare = res.spare
    if not spare:
        why = "" if res.holds else " (it does not hold the object even with every finger)"
        raise GravError(f"the grasp can spare no finger{why}; name the fingers to move with --fingers.")
    return spare, res
