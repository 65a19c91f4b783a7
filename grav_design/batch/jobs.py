"""Running one batch job: build hand, object and grasp from the job's inputs, simulate.

:func:`simulate_job` is the default job runner. :func:`execute_job` wraps any runner (a
picklable ``callable(Job) -> GraV``) so that a failing job becomes a recorded result instead
of stopping the batch; executors (process pool, Dask) call it in their workers.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any, Callable

from grav_design.batch.spec import Job
from grav_design.errors import GravError


class JobSkipped(GravError):
    """The job has nothing to compute (e.g. none of the requested fingers is free in the grasp)."""


@dataclass
class JobResult:
    """What a worker sends back for one job."""

    job_id: str
    status: str  # "ok" | "failed" | "skipped"
    grav: Any = None
    error: str = ""
    seconds: float = 0.0


JobRunner = Callable[[Job], Any]


@functools.lru_cache(maxsize=4)
def _object(source: str, units: str | None):
    """The job's GraspObject, cached per worker process (objects repeat across jobs)."""
    from grav_design.objects import get_object

    text = source[len("builtin:"):] if source.startswith("builtin:") else source
    return get_object(text, units=units)


@functools.lru_cache(maxsize=8)
def _hand(spec_json: str):
    from grav_design.hand import Hand

    return Hand.from_json(spec_json)


def build_grasp(job: Job):
    """The :class:`~grav_design.grasp.Grasp` of a job (template or grasp file)."""
    from grav_design.grasp import grasp_from_template, load_grasp

    hand = _hand(job.hand.spec_json)
    obj = _object(job.object.source, job.object.units)
    if job.grasp.kind == "template":
        return grasp_from_template(hand, obj, job.grasp.source.split(":", 1)[1])
    return load_grasp(job.grasp.source, hand=hand, obj=obj)


def simulate_job(job: Job):
    """Default job runner: grasp the object with the template/grasp file, then simulate.

    The fingers simulated are the spec's ``fingers`` that are free in the grasp (every free
    finger when the spec names none). Raises :class:`JobSkipped` when none is free.
    """
    from grav_design.simulate import simulate

    grasp = build_grasp(job)
    opts = job.options
    free = list(grasp.free_fingers)
    wanted = opts.get("fingers")
    fingers = [f for f in free if wanted is None or f in wanted]
    if not fingers:
        asked = ", ".join(wanted) if wanted else "any finger"
        raise JobSkipped(f"the {job.grasp.label} grasp leaves {asked} no free finger to simulate (free: {', '.join(free) or 'none'}).")
    return simulate(
        grasp,
        fingers=fingers,
        step_deg=opts["step_deg"],
        backend=opts["backend"],
        elements=tuple(opts["elements"]),
        blockers=_blockers(tuple(_freeze(b) for b in opts.get("blockers") or ())),
        rom_tolerance_deg=opts.get("rom_tolerance_deg", 0.0),
        other_fingers_block=not opts.get("ignore_other_fingers", False),
    )


def _freeze(item: Any) -> Any:
    import json

    return json.dumps(item, sort_keys=True) if isinstance(item, dict) else item


@functools.lru_cache(maxsize=8)
def _blockers(items: tuple) -> tuple:
    import json

    from grav_design.simulate.blockers import as_blockers

    raw = [json.loads(b) if isinstance(b, str) and b.startswith("{") else b for b in items]
    return tuple(as_blockers(raw))


def _sentence(exc: BaseException) -> str:
    """One line describing an unexpected error (a bug or a resource problem)."""
    msg = " ".join(str(exc).split()) or "no message"
    if len(msg) > 300:
        msg = msg[:297] + "..."
    return f"internal error {type(exc).__name__}: {msg}"


def execute_job(runner: JobRunner, job: Job) -> JobResult:
    """Run ``runner(job)`` and turn the outcome into a :class:`JobResult`.

    GravError -> ``failed`` with its sentence; :class:`JobSkipped` -> ``skipped``; any other
    exception -> ``failed`` with "internal error <Type>: <message>" (the batch goes on).
    """
    t0 = time.perf_counter()
    try:
        grav = runner(job)
    except JobSkipped as exc:
        return JobResult(job.job_id, "skipped", None, str(exc), time.perf_counter() - t0)
    except GravError as exc:
        return JobResult(job.job_id, "failed", None, str(exc), time.perf_counter() - t0)
    except MemoryError:
        return JobResult(job.job_id, "failed", None, "the job ran out of memory.", time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - one broken job must not stop the batch; it is recorded
        return JobResult(job.job_id, "failed", None, _sentence(exc), time.perf_counter() - t0)
    seconds = time.perf_counter() - t0
    if grav is None or not hasattr(grav, "points"):
        return JobResult(job.job_id, "failed", None, f"internal error: the job runner returned {type(grav).__name__}, not a GraV.", seconds)
    return JobResult(job.job_id, "ok", grav, "", seconds)
