"""Running a batch: resume, executors (inline, local process pool, Dask), the manifest.

Layout of the output folder::

    DIR/<job_id>.grav.npz      one GraV per successful job (metadata["batch"] holds the inputs)
    DIR/<job_id>.failed.json   the reason of a failed or skipped job
    DIR/<job_id><suffix>       more files of a job whose runner returns a JobOutput (written
                               before the GraV; a rerun recomputes the job when one is missing)
    DIR/manifest.csv           one row per job (see MANIFEST_COLUMNS)

Workers only compute; the driver (this process) writes every file, atomically, as results
arrive. A killed run therefore loses at most the jobs in flight, and a rerun skips every job
whose file exists, loads and carries the same input hash; corrupt or stale files are
recomputed.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from grav_design.batch.jobs import JobResult, JobRunner, execute_job, simulate_job
from grav_design.batch.spec import BatchSpec, Job, load_spec, plan_jobs, resolve_spec
from grav_design.errors import GravError, clip
from grav_design.grav import load_grav
from grav_design.io.atomic import atomic_write_bytes, atomic_write_text, is_temp_name, remove_stale_temps

MANIFEST_NAME = "manifest.csv"
LOCK_NAME = ".batch.lock"
EXECUTORS = ("local", "dask", "inline")
MANIFEST_COLUMNS: tuple[str, ...] = (
    "job_id",
    "status",
    "points",
    "seconds",
    "error",
    "output",
    "run",
    "object",
    "object_source",
    "object_hash",
    "grasp",
    "grasp_source",
    "grasp_hash",
    "hand",
    "hand_rule",
    "hand_hash",
    "options_hash",
    "input_hash",
)
#: Columns that depend on when/how a run happened rather than on its results.
TIMING_COLUMNS = ("seconds", "run")
#: Broken process pools (a worker died) tolerated before the remaining jobs run one per process.
MAX_WORKER_DEATHS = 2

#: Modules the local pool's fork server imports once, so every worker starts warm.
WORKER_PRELOAD = ("grav_design.batch.jobs", "grav_design.objects", "grav_design.grasp", "grav_design.simulate")


@dataclass
class BatchReport:
    """The outcome of :func:`run_batch`."""

    out_dir: Path
    manifest: Path
    rows: list[dict[str, Any]]
    seconds: float
    executor: str
    workers: int
    computed: int = 0
    reused: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    #: job id -> the ``info`` its runner returned in a JobOutput (also for reused jobs).
    info: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "out_dir": str(self.out_dir),
            "manifest": str(self.manifest),
            "jobs": len(self.rows),
            "counts": self.counts,
            "computed": self.computed,
            "reused": self.reused,
            "seconds": round(self.seconds, 3),
            "executor": self.executor,
            "workers": self.workers,
            "failures": [
                {"job_id": r["job_id"], "status": r["status"], "error": r["error"]}
                for r in self.rows
                if r["status"] != "ok"
            ],
        }


# ----------------------------------------------------------------------------- files


def output_path(out_dir: Path, job: Job) -> Path:
    return out_dir / f"{job.job_id}.grav.npz"


def failure_path(out_dir: Path, job: Job) -> Path:
    return out_dir / f"{job.job_id}.failed.json"


def _row(job: Job, status: str, points: Any, seconds: Any, error: str, output: str, run: str) -> dict[str, Any]:
    row = {"status": status, "points": points, "seconds": seconds, "error": error, "output": output, "run": run}
    row.update(job.describe())
    return {k: row.get(k, "") for k in MANIFEST_COLUMNS}


def _existing(
    out_dir: Path, job: Job, retry_failed: bool, info: dict[str, dict[str, Any]] | None = None
) -> tuple[dict[str, Any] | None, str]:
    """The manifest row of a finished job found on disk, or (None, why it must run).

    A reused job's ``info`` (see :class:`~grav_design.batch.jobs.JobOutput`) goes into ``info``.
    """
    info = {} if info is None else info
    out = output_path(out_dir, job)
    if out.exists():
        try:
            grav = load_grav(out)
            meta = grav.metadata.get("batch") or {}
        except Exception:  # noqa: BLE001 - any unreadable file is recomputed, whatever the cause
            return None, "recomputed (corrupt output)"
        if meta.get("input_hash") == job.input_hash:
            for name in meta.get("files") or []:
                p = out_dir / str(name)
                if not (p.is_file() and p.stat().st_size > 0):
                    return None, "recomputed (missing output)"
            if meta.get("info"):
                info[job.job_id] = dict(meta["info"])
            return _row(job, "ok", len(grav), meta.get("seconds", ""), "", out.name, "reused"), ""
        return None, _changed(meta, job)
    fail = failure_path(out_dir, job)
    if fail.exists():
        try:
            rec = json.loads(fail.read_text(encoding="utf-8"))
        except Exception:  # noqa: BLE001 - unreadable record: run the job again
            return None, "recomputed (corrupt record)"
        if rec.get("input_hash") != job.input_hash:
            return None, _changed(rec, job)
        if retry_failed and rec.get("status") == "failed":
            return None, "retried"
        if rec.get("info"):
            info[job.job_id] = dict(rec["info"])
        return _row(job, rec.get("status", "failed"), 0, rec.get("seconds", ""), rec.get("error", ""), "", "reused"), ""
    return None, "computed"


def _changed(stored: Mapping[str, Any], job: Job) -> str:
    """Why a finished job with another input hash reruns: the simulator code (a changed
    :func:`~grav_design.batch.spec.code_fingerprint`, e.g. an upgrade or a checkout mid-batch)
    or its inputs."""
    old = stored.get("code_hash")
    if old and job.code_hash and old != job.code_hash:
        return "recomputed (code changed)"
    return "recomputed (inputs changed)"


def _is_temp(name: str) -> bool:
    """Whether ``name`` is exactly a temporary file name of grav_design.io.atomic
    (``.<dest>.tmp-<8 random><suffix>``); nothing else, e.g. a job's ``.x.grav.npz``, ever is."""
    return is_temp_name(name)


def _clean_temp_files(out_dir: Path) -> list[Path]:
    """Remove temporary files left by a killed run (atomic writes that never finished)."""
    return remove_stale_temps(out_dir, _is_temp)


def _lock(out_dir: Path) -> Path:
    """Take the folder's lock, atomically: an exclusive ``flock`` on ``.batch.lock``.

    The kernel holds the lock for the process and drops it when the process dies, however it
    dies, so there is no window in which a second batch can take over a live one and no stale
    lock to judge. The PID in the file is only for the message. Where ``flock`` does not exist,
    the lock is a hard link of a fully written PID file (atomic too).
    """
    lock = out_dir / LOCK_NAME
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        return _link_lock(out_dir, lock)
    for _ in range(5):
        fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            try:
                pid = int(lock.read_text().strip() or 0)
            except (ValueError, OSError):
                pid = 0
            who = f" (process {pid})" if pid else ""
            raise GravError(
                f"another batch{who} is writing to {clip(out_dir)}; wait for it or use another --out."
            ) from None
        try:  # the holder before us may have removed the file after we opened it: lock the live one
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        _LOCK_FDS[str(lock)] = fd
        return lock
    raise GravError(f"cannot lock the batch folder {clip(out_dir)}.")


#: Open lock files of this process (the flock lives as long as the descriptor).
_LOCK_FDS: dict[str, int] = {}


def _unlock(lock: Path) -> None:
    fd = _LOCK_FDS.pop(str(lock), None)
    if fd is None:
        lock.unlink(missing_ok=True)  # a link lock
        return
    lock.unlink(missing_ok=True)  # while still holding it, so nobody locks a file about to vanish
    os.close(fd)


def _link_lock(out_dir: Path, lock: Path) -> Path:  # pragma: no cover - only without fcntl
    mine = out_dir / f".batch.lock.{os.getpid()}"
    atomic_write_text(mine, str(os.getpid()))
    try:
        for _ in range(2):
            try:
                os.link(mine, lock)
                return lock
            except FileExistsError:
                try:
                    pid = int(lock.read_text().strip() or 0)
                except (ValueError, OSError):
                    pid = 0
                if pid and _alive(pid):
                    raise GravError(
                        f"another batch (process {pid}) is writing to {clip(out_dir)}; wait for it or use another --out."
                    ) from None
                lock.unlink(missing_ok=True)  # a fully written lock of a dead process
        raise GravError(f"cannot lock the batch folder {clip(out_dir)}.")
    finally:
        mine.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def write_manifest(path: Path, rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write the manifest CSV (atomically), columns :data:`MANIFEST_COLUMNS`."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(MANIFEST_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: r.get(k, "") for k in MANIFEST_COLUMNS})
    return atomic_write_text(path, buf.getvalue())


def read_manifest(path: str | os.PathLike) -> list[dict[str, str]]:
    """Rows of a manifest CSV as dicts of strings."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# ----------------------------------------------------------------------------- executors


#: How often a worker checks that the batch that started it is still alive (seconds).
PARENT_POLL_S = 0.5


def _init_worker(driver_pid: int | None = None) -> None:
    # One process per core: keep numba / BLAS from starting a thread per core in each of them.
    for var in (
        "GRAV_DESIGN_THREADS",
        "NUMBA_NUM_THREADS",
        "OMP_NUM_THREADS",
        "OPENBLAS_NUM_THREADS",
        "MKL_NUM_THREADS",
    ):
        os.environ.setdefault(var, "1")
    if driver_pid is not None:
        exit_with_parent(driver_pid)


def exit_with_parent(driver_pid: int) -> None:
    """Make this worker process exit when the batch driver ``driver_pid`` dies (even by kill -9).

    On Linux the kernel sends SIGKILL when the worker's parent (the pool's fork server, which
    itself exits when the driver's pipe closes) dies; everywhere a daemon thread also polls
    every :data:`PARENT_POLL_S` s whether the driver and the original parent are still there
    and ends the process if not. The resource tracker exits by itself once the driver, the
    fork server and the workers are gone (it waits for the last holder of its pipe).
    """
    import threading

    parent = os.getppid()
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the thread below does it
        pass
    if os.getppid() != parent:  # the parent died before the death signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent or not _alive(driver_pid):
                os._exit(1)

    threading.Thread(target=watch, name="grav-exit-with-parent", daemon=True).start()


def _run_inline(runner: JobRunner, jobs: list[Job], handle: Callable[[Job, JobResult], None]) -> None:
    for job in jobs:
        handle(job, execute_job(runner, job))


def _pool_pass(
    ctx, runner: JobRunner, jobs: list[Job], handle: Callable[[Job, JobResult], None], workers: int
) -> tuple[list[Job], bool]:
    """Run jobs on one process pool; returns the jobs lost to a broken pool (a worker died)."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)), mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
    )
    futures = {pool.submit(execute_job, runner, job): job for job in jobs}
    lost: list[Job] = []
    try:
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    lost.append(futures[fut])
                    continue
                handle(futures[fut], result)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=not lost, cancel_futures=True)
    order = {j.job_id: i for i, j in enumerate(jobs)}
    return sorted(lost, key=lambda j: order[j.job_id]), bool(lost)


def _isolated(ctx, runner: JobRunner, jobs: list[Job], handle: Callable[[Job, JobResult], None], workers: int) -> None:
    """Run each job in its own one-process pool, so that a worker death is the job's own."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    queue = list(jobs)
    running: dict[Any, tuple[Any, Job]] = {}
    try:
        while queue or running:
            while queue and len(running) < workers:
                job = queue.pop(0)
                pool = ProcessPoolExecutor(
                    max_workers=1, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(),)
                )
                running[pool.submit(execute_job, runner, job)] = (pool, job)
            done, _ = wait(set(running), return_when=FIRST_COMPLETED)
            for fut in done:
                pool, job = running.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    result = JobResult(
                        job.job_id,
                        "failed",
                        None,
                        (
                            "the worker process died while running this job (killed, or out of memory; a script that "
                            "runs a batch on several workers must start it under if __name__ == '__main__')."
                        ),
                        0.0,
                    )
                pool.shutdown(wait=False, cancel_futures=True)
                handle(job, result)
    except BaseException:
        for pool, _ in running.values():
            _stop_pool(pool)
        raise


def _stop_pool(pool) -> None:
    """Stop a pool at once on an interrupt (Ctrl-C, SIGTERM): its workers are terminated rather
    than waited for (a job may run for minutes), then the pool is shut down, so the interpreter
    exits promptly and the pool's queues and semaphores are released (no leaked-semaphore warning)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):  # the stdlib keeps no public list
        with contextlib.suppress(Exception):
            proc.terminate()
    with contextlib.suppress(Exception):
        pool.shutdown(wait=True, cancel_futures=True)


def _run_local(runner: JobRunner, jobs: list[Job], handle: Callable[[Job, JobResult], None], workers: int) -> None:
    """Process pool. When workers die, the pool is rebuilt and the lost jobs rerun; after
    :data:`MAX_WORKER_DEATHS` broken pools the remaining jobs run one per process, so a job
    that keeps killing its worker (e.g. out of memory) is recorded as failed on its own."""
    import multiprocessing as mp

    ctx = mp.get_context("forkserver")
    # Workers fork from a server that has imported the heavy modules once (seconds per worker).
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    todo, breaks = list(jobs), 0
    while todo and breaks < MAX_WORKER_DEATHS:
        todo, broke = _pool_pass(ctx, runner, todo, handle, workers)
        breaks += int(broke)
    if todo:
        _isolated(ctx, runner, todo, handle, workers)


def check_scheduler_address(scheduler: Any, timeout_s: float) -> None:
    """Refuse a malformed scheduler address, or one where no Dask scheduler answers, before any work.

    ``distributed.Client(timeout=...)`` does not bound the handshake: a port that accepts the
    connection but is not a Dask scheduler blocks it for ever (or crashes it on a garbage frame
    length), and the half-made Client then hangs again when it is collected. So the address is
    asked for its identity first, with a deadline, in a thread of its own (no running event loop
    is disturbed).
    """
    if not isinstance(scheduler, str):
        return
    import asyncio
    import socket
    import threading

    from distributed.comm import connect
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, location = parse_address(scheduler)
        host, port = parse_host_port(location) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError):
        raise GravError(f"the Dask scheduler address {scheduler!r} must look like tcp://host:8786.") from None
    if scheme not in ("tcp", "tls", "ws", "wss", "inproc", "ucx"):
        raise GravError(
            f"the Dask scheduler address {scheduler!r} has the unknown scheme '{scheme}'; use tcp://host:8786."
        )
    if host is not None:
        try:
            socket.create_connection((host or "127.0.0.1", port), timeout=min(timeout_s, 10.0)).close()
        except OSError as exc:
            raise GravError(
                f"cannot reach the Dask scheduler at {scheduler} ({exc.strerror or type(exc).__name__})."
            ) from None
    if scheme in ("inproc", "ucx", "tls", "wss"):
        return  # TLS needs the client's security context: the TCP check above is as far as we go
    deadline = min(timeout_s, 10.0)

    async def identity() -> Any:
        comm = await asyncio.wait_for(connect(scheduler, timeout=deadline), deadline)
        try:
            await asyncio.wait_for(comm.write({"op": "identity"}), deadline)
            return await asyncio.wait_for(comm.read(), deadline)
        finally:
            comm.abort()

    box: dict[str, Any] = {}

    def ask() -> None:
        try:
            box["answer"] = asyncio.run(identity())
        except BaseException as exc:  # noqa: BLE001 - turned into the sentence below
            box["error"] = exc

    thread = threading.Thread(target=ask, name="grav-dask-probe", daemon=True)
    thread.start()
    thread.join(2 * deadline + 5.0)
    answer = box.get("answer")
    if not (isinstance(answer, dict) and answer.get("type") == "Scheduler"):
        raise GravError(f"no Dask scheduler answered at {scheduler} within {deadline:g} s (is one running there?).")


def _run_dask(
    runner: JobRunner, jobs: list[Job], handle: Callable[[Job, JobResult], None], scheduler: Any, timeout_s: float
) -> int:
    from distributed import Client, as_completed

    own_client = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, set_as_default=False, timeout=timeout_s) if own_client else scheduler
    except (OSError, ValueError, MemoryError) as exc:
        raise GravError(f"cannot reach the Dask scheduler at {scheduler} ({exc.__class__.__name__}).") from None
    try:
        workers = len(client.scheduler_info().get("workers", {}))
        futures = {client.submit(execute_job, runner, job, pure=False): job for job in jobs}
        for fut in as_completed(list(futures), loop=client.loop):
            job = futures[fut]
            try:
                result = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost data: record and go on
                result = JobResult(
                    job.job_id,
                    "failed",
                    None,
                    f"the Dask task failed ({type(exc).__name__}: {' '.join(str(exc).split())[:200]}).",
                    0.0,
                )
            handle(job, result)
            fut.release()
        return workers
    finally:
        if own_client:
            client.close()


# ----------------------------------------------------------------------------- driver


def run_batch(
    spec: BatchSpec | str | os.PathLike | Mapping[str, Any],
    out_dir: str | os.PathLike,
    executor: str | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    job_runner: JobRunner | None = None,
    retry_failed: bool = False,
    progress: Callable[[int, int], None] | None = None,
    manifest_interval_s: float = 2.0,
    scheduler_timeout_s: float = 30.0,
    manifest_name: str = MANIFEST_NAME,
) -> BatchReport:
    """Run (or resume) a batch of simulations.

    Parameters
    ----------
    spec : BatchSpec, path of a spec YAML, or a spec dict (paths relative to the cwd)
    out_dir : folder for the GraV files and ``manifest.csv`` (created)
    executor : ``"local"`` (process pool, the default), ``"dask"`` (default when
        ``scheduler`` is given) or ``"inline"`` (this process, one job after the other)
    workers : local pool size (default: every core this process may use)
    scheduler : Dask scheduler address (``"tcp://host:8786"``) or a ``distributed.Client``
    job_runner : picklable ``callable(Job) -> GraV | JobOutput``; default :func:`simulate_job`
    retry_failed : run jobs again whose recorded status is ``failed``
    progress : ``callable(done, total)`` over the jobs this run computes (reused ones excluded)
    manifest_interval_s : how often the manifest is rewritten while jobs finish (seconds)
    scheduler_timeout_s : how long to try reaching the Dask scheduler (seconds)
    manifest_name : file name of the manifest in ``out_dir`` (a caller writing its own
        ``manifest.csv``, such as the YCB-Affordance dataset, picks another)

    Returns
    -------
    BatchReport
        ``rows`` in job-list order, ``counts`` per status, ``computed`` / ``reused`` jobs,
        ``info`` per job id (from runners returning a JobOutput).
    """
    t0 = time.perf_counter()
    if isinstance(spec, BatchSpec):
        bspec = spec
    elif isinstance(spec, Mapping):
        bspec = resolve_spec(dict(spec), base_dir=".", source="<dict>")
    else:
        bspec = load_spec(spec)
    if executor is None:
        executor = "dask" if scheduler is not None else "local"
    if executor not in EXECUTORS:
        raise GravError(f"unknown executor '{executor}'; use one of {', '.join(EXECUTORS)}.")
    if executor == "dask" and scheduler is None:
        raise GravError("the dask executor needs a scheduler address such as tcp://127.0.0.1:8786.")
    if not manifest_name or "/" in manifest_name or not manifest_name.endswith(".csv"):
        raise GravError(f"the manifest name must be a plain file name ending in .csv, got {manifest_name!r}.")
    if workers is not None and workers < 1:
        raise GravError(f"workers must be at least 1, got {workers}.")
    if executor == "dask":
        check_scheduler_address(scheduler, scheduler_timeout_s)
    n_workers = workers or (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
    runner = job_runner or simulate_job
    jobs = plan_jobs(bspec)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise GravError(f"--out {out} is a file; give a folder.")
    out.mkdir(parents=True, exist_ok=True)
    lock = _lock(out)
    try:
        _clean_temp_files(out)
        manifest = out / manifest_name
        rows: dict[str, dict[str, Any]] = {}
        infos: dict[str, dict[str, Any]] = {}
        why: dict[str, str] = {}
        pending: list[Job] = []
        for job in jobs:
            row, reason = _existing(out, job, retry_failed, infos)
            if row is not None:
                rows[job.job_id] = row
            else:
                why[job.job_id] = reason
                pending.append(job)
        reused = len(rows)
        done = [0]  # progress counts the jobs this run computes, so the ETA reflects real work
        last_write = [0.0]

        def snapshot(final: bool = False) -> list[dict[str, Any]]:
            ordered = [rows.get(j.job_id) or _row(j, "pending", "", "", "", "", "pending") for j in jobs]
            now = time.monotonic()
            if final or now - last_write[0] >= manifest_interval_s:
                write_manifest(manifest, ordered)
                last_write[0] = now
            return ordered

        def handle(job: Job, result: JobResult) -> None:
            rows[job.job_id] = _store(out, job, result, why.get(job.job_id, "computed"))
            if result.info:
                infos[job.job_id] = dict(result.info)
            done[0] += 1
            if progress is not None:
                progress(done[0], len(pending))
            snapshot()

        if progress is not None:
            progress(0, len(pending))
        snapshot(final=True)
        used_workers = n_workers
        try:
            if pending:
                if executor == "inline":
                    used_workers = 1
                    _run_inline(runner, pending, handle)
                elif executor == "local":
                    _run_local(runner, pending, handle, n_workers)
                else:
                    used_workers = _run_dask(runner, pending, handle, scheduler, scheduler_timeout_s)
        finally:
            ordered = snapshot(final=True)
    finally:
        _unlock(lock)
    counts: dict[str, int] = {}
    for r in ordered:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return BatchReport(
        out_dir=out,
        manifest=manifest,
        rows=ordered,
        seconds=time.perf_counter() - t0,
        executor=executor,
        workers=used_workers,
        computed=len(jobs) - reused,
        reused=reused,
        counts=counts,
        info={j.job_id: infos[j.job_id] for j in jobs if j.job_id in infos},
    )


def _store(out: Path, job: Job, result: JobResult, run: str) -> dict[str, Any]:
    """Write a job's result file (atomically) and return its manifest row."""
    seconds = round(float(result.seconds), 3)
    gpath, fpath = output_path(out, job), failure_path(out, job)
    if result.status == "ok":
        names = []
        for suffix, content in result.files.items():  # before the GraV, which marks the job done
            path = out / f"{job.job_id}{suffix}"
            if isinstance(content, str):
                atomic_write_text(path, content)
            else:
                atomic_write_bytes(path, bytes(content))
            names.append(path.name)
        grav = result.grav
        grav.metadata["batch"] = {
            "job_id": job.job_id,
            "input_hash": job.input_hash,
            "code_hash": job.code_hash,
            "inputs": job.describe(),
            "options": dict(job.options),
            "seconds": seconds,
        }
        if names:
            grav.metadata["batch"]["files"] = names
        if result.info:
            grav.metadata["batch"]["info"] = dict(result.info)
        grav.save(gpath)
        fpath.unlink(missing_ok=True)
        return _row(job, "ok", len(grav), seconds, "", gpath.name, run)
    record = {
        "job_id": job.job_id,
        "input_hash": job.input_hash,
        "code_hash": job.code_hash,
        "status": result.status,
        "error": result.error,
        "seconds": seconds,
        "inputs": job.describe(),
    }
    if result.info:
        record["info"] = dict(result.info)
    atomic_write_text(fpath, json.dumps(record, indent=2))
    gpath.unlink(missing_ok=True)
    return _row(job, result.status, 0, seconds, result.error, "", run)
