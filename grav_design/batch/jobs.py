"""Running one batch job: build hand, object and grasp from the job's inputs, simulate.

:func:`simulate_job` is the default job runner. :func:`execute_job` wraps any runner (a
picklable ``callable(Job) -> GraV | JobOutput``) so that a failing job becomes a recorded
result instead of stopping the batch; executors (process pool, Dask) call it in their workers.
A runner returns a :class:`JobOutput` to have more files written next to the GraV (e.g. a PLY
export, the grasp) and to report values for its caller (``info``).
"""

from __future__ import annotations

import functools
import json
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from grav_design.batch.spec import Job
from grav_design.errors import GravError
from grav_design.grasp import grasp_from_template, load_grasp
from grav_design.grasp.ycb_affordance import MeshMissing, get_record, read_records, ycb_affordance_grasp
from grav_design.hand.model import Hand
from grav_design.io.export import export_grav
from grav_design.io.userfile import parse_json
from grav_design.objects.reload import reload_object
from grav_design.simulate.blockers import as_blockers
from grav_design.simulate.core import MAX_CONFIGURATIONS, check_lattice_size, simulate


class JobSkipped(GravError):
    """The job has nothing to compute (e.g. none of the requested fingers is free in the grasp).

    ``info`` (plain values) is recorded with the job, as a :class:`JobOutput`'s is.
    """

    def __init__(self, message: str, info: dict[str, Any] | None = None):
        super().__init__(message)
        self.info = dict(info or {})


@dataclass
class JobOutput:
    """What a job runner may return instead of a bare GraV.

    ``files`` maps a file-name suffix (``".ply"``, ``".grasp.json"``) to the file's content
    (bytes or text); the driver writes ``<job_id><suffix>`` atomically before the GraV, which
    marks the job done, and a rerun recomputes the job when one of them is missing. ``info``
    holds plain values (numbers, strings, lists) stored in the GraV's ``metadata["batch"]``
    and handed back in :attr:`BatchReport.info <grav_design.batch.run.BatchReport>`.
    """

    grav: Any
    files: Mapping[str, bytes | str] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class JobResult:
    """What a worker sends back for one job."""

    job_id: str
    status: str  # "ok" | "failed" | "skipped"
    grav: Any = None
    error: str = ""
    seconds: float = 0.0
    files: dict[str, bytes | str] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)


# The grasp and simulate imports of this module sit inside the job functions: ``import
# grav_design.batch`` (spec checks, manifests, the CLI's batch commands) then takes about 0.45 s
# CPU instead of 1 s; only the workers that run a job need the simulator and the grasp importers.
JobRunner = Callable[[Job], Any]


@functools.lru_cache(maxsize=4)
def _object(source: str, units: str | None):
    """The job's GraspObject, cached per worker process (objects repeat across jobs); the spec
    hashed the file, not the mesh content, so there is no content hash to check here."""
    return reload_object(source, units, what="job's object")


@functools.lru_cache(maxsize=8)
def _hand(spec_json: str):
    return Hand.from_json(spec_json)


def ycb_affordance_job_grasp(job: Job) -> tuple[Any, dict[str, Any]]:
    """(Grasp, import metrics) of a job whose grasp is a YCB-Affordance record.

    Raises :class:`JobSkipped` with the importer's sentence when the record's scan is absent.
    """
    try:
        rec = next(
            (r for r in read_records(job.grasp.data) if r.index == job.grasp.record and r.file == job.grasp.source),
            None,
        )
        rec = rec if rec is not None else get_record(job.grasp.data, job.grasp.source)
        return ycb_affordance_grasp(_hand(job.hand.spec_json), job.grasp.data, rec)
    except MeshMissing as exc:
        raise JobSkipped(str(exc)) from None


def build_grasp(job: Job):
    """The :class:`~grav_design.grasp.Grasp` of a job (template, grasp file or YCB-Affordance record)."""
    if job.grasp.kind == "ycb_affordance":
        return ycb_affordance_job_grasp(job)[0]
    hand = _hand(job.hand.spec_json)
    obj = _object(job.object.source, job.object.units)
    if job.grasp.kind == "template":
        return grasp_from_template(hand, obj, job.grasp.source.split(":", 1)[1])
    return load_grasp(job.grasp.source, hand=hand, obj=obj)


def simulate_job(job: Job):
    """Default job runner: grasp the object with the template/grasp file/record, then simulate.

    The fingers simulated are the spec's ``fingers`` that are free in the grasp (every free
    finger when the spec names none). Raises :class:`JobSkipped` when none is free. With the
    spec's ``exports`` (csv, ply, obj, glb) the job also writes those files, in the spec's
    ``frame``, beside its GraV.
    """
    grav = simulate_grasp(job, build_grasp(job))
    exports = job.options.get("exports") or []
    if not exports:
        return grav
    return JobOutput(grav, export_files(grav, exports, job.options.get("frame", "object")))


def export_files(grav: Any, formats, frame: str = "object") -> dict[str, bytes]:
    """The GraV's export files as ``{".ply": bytes, ...}`` (see :func:`grav_design.io.export.export_grav`)."""
    out = {}
    with tempfile.TemporaryDirectory(prefix="grav-export-") as tmp:
        for fmt in formats:
            path = Path(tmp) / f"g.{fmt}"
            export_grav(grav, path, frame=frame)
            out[f".{fmt}"] = path.read_bytes()
    return out


def simulate_grasp(job: Job, grasp: Any):
    """Simulate ``grasp`` with the job's options (see :func:`simulate_job`)."""
    opts = job.options
    free = list(grasp.free_fingers)
    wanted = opts.get("fingers")
    fingers = [f for f in free if wanted is None or f in wanted]
    if not fingers:
        asked = ", ".join(wanted) if wanted else "any finger"
        raise JobSkipped(
            f"the {job.grasp.label} grasp leaves {asked} no free finger to simulate (free: {', '.join(free) or 'none'})."
        )
    check_lattice_size(
        grasp,
        fingers,
        opts["step_deg"],
        opts.get("rom_tolerance_deg", 0.0),
        opts.get("max_configurations", MAX_CONFIGURATIONS),
        flag="the batch spec key max_configurations:",
    )
    return simulate(
        grasp,
        fingers=fingers,
        max_configurations=None,  # checked above, with the batch's own way to allow it
        step_deg=opts["step_deg"],
        backend=opts["backend"],
        elements=tuple(opts["elements"]),
        blockers=_blockers(tuple(_freeze(b) for b in opts.get("blockers") or ())),
        rom_tolerance_deg=opts.get("rom_tolerance_deg", 0.0),
        other_fingers_block=not opts.get("ignore_other_fingers", False),
        joint_model=opts.get("joint_model"),
    )


def _freeze(item: Any) -> Any:
    return json.dumps(item, sort_keys=True) if isinstance(item, dict) else item


@functools.lru_cache(maxsize=8)
def _blockers(items: tuple) -> tuple:
    # a mapping frozen by _freeze, or JSON text from the spec: finite numbers only (issue 12)
    raw = [
        parse_json(b, "a blocker of the batch spec") if isinstance(b, str) and b.lstrip().startswith("{") else b
        for b in items
    ]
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
    files: dict[str, bytes | str] = {}
    info: dict[str, Any] = {}
    try:
        grav = runner(job)
        if isinstance(grav, JobOutput):
            grav, files, info = grav.grav, dict(grav.files), dict(grav.info)
            bad = [s for s in files if not _SUFFIX_RE.match(s) or s in (".grav.npz", ".failed.json")]
            if bad:
                raise GravError(
                    f"the job runner asked for a file with the suffix {bad[0]!r}; use suffixes such as '.ply' or '.grasp.json'."
                )
    except JobSkipped as exc:
        return JobResult(job.job_id, "skipped", None, str(exc), time.perf_counter() - t0, info=exc.info)
    except GravError as exc:
        return JobResult(job.job_id, "failed", None, str(exc), time.perf_counter() - t0)
    except MemoryError:
        return JobResult(job.job_id, "failed", None, "the job ran out of memory.", time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - one broken job must not stop the batch; it is recorded
        return JobResult(job.job_id, "failed", None, _sentence(exc), time.perf_counter() - t0)
    seconds = time.perf_counter() - t0
    if grav is None or not hasattr(grav, "points"):
        return JobResult(
            job.job_id,
            "failed",
            None,
            f"internal error: the job runner returned {type(grav).__name__}, not a GraV.",
            seconds,
        )
    return JobResult(job.job_id, "ok", grav, "", seconds, files, info)


_SUFFIX_RE = re.compile(r"^(\.[A-Za-z0-9_-]+)+$")
