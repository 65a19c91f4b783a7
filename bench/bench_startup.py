"""Start-up and end-to-end times of the command line (issue 18 item 2, issue 29 item 4).

    python bench/bench_startup.py [--repeat 5]

Runs, as fresh processes in a temporary folder, ``grav-design --help``, ``grav-design info FILE``,
the README's quick-start ``grav-design simulate --object knife --grasp grasp.json --step 5``
(the ``small_diameter`` template grasp, made untimed first) and ``grav-design simulate`` of the
knife index-finger-extension grasp (thumb and index free, 5 deg, ``--fingers index,thumb``, the
command of docs/analysis.md). Each simulate command runs once untimed first, so that the timed
runs are "the second run of the same command" (warm disk cache of the object's distance grid,
the compiled kernels and the OS file cache). ``info`` reads the file that run wrote.

Bytecode: every command is timed twice, as the environment is and with a bytecode cache
(``PYTHONPYCACHEPREFIX`` in the temporary folder, filled by the untimed runs). They differ where
the machine sets ``PYTHONDONTWRITEBYTECODE`` and the installed packages have no ``.pyc`` files
(uv installs none; pip does): then every process compiles each module it imports from source,
about a third of a warm simulate's CPU. A user's install has the bytecode (pip writes it, the
repository's scripts let Python write it on first import).

Per command: wall seconds (best and median of ``--repeat``) and CPU seconds (user + system of the
child, from ``getrusage(RUSAGE_CHILDREN)``, median). The machine is shared, so wall time depends
on the load (printed); CPU time is the compute figure. The last table splits one simulate
process into its stages (CPU seconds, measured inside one fresh process) and names the heavy
libraries that process imported (trimesh and its dependencies are not imported on a warm cache).

Targets: ``--help`` <= 0.3 s (issue 29; 0.5 s in issue 18), ``info`` <= 0.5 s; the quick-start
simulate <= 0.5 s end to end on a warm cache on a quiet machine (issue 29), the two-finger one <= 1.5 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_SCRIPT = Path(sys.executable).parent / "grav-design"  # the console script of this environment
EXE = (
    [str(_SCRIPT)]
    if _SCRIPT.is_file()
    else [sys.executable, "-c", "import sys; from grav_design.cli import main; sys.exit(main())"]
)
QUICK_START = ["simulate", "--object", "knife", "--grasp", "grasp.json", "--step", "5", "--out", "quick.grav.npz"]
SIMULATE = [
    "simulate",
    "--object",
    "knife",
    "--grasp",
    "index_finger_extension",
    "--fingers",
    "index,thumb",
    "--out",
    "knife.grav.npz",
]
#: figures of the code before issue 29's start-up work (median CPU s of an interleaved A/B with the
#: new code on the shared machine: no bytecode / bytecode cache), for the "old" column
OLD = {
    "--help": "0.64 / 0.33 (A/B at load 7.9)",
    "info FILE": "0.56 / 0.42 (A/B at load 7.9)",
    "simulate (quick start)": "0.91 / 0.72 (A/B at load 7.9)",
    "simulate (2nd run)": "1.38 / 1.07 (A/B at load 7.9)",
}
#: (row, arguments, target s)
COMMANDS = (
    ("--help", ["--help"], 0.3),
    ("info FILE", ["info", "knife.grav.npz"], 0.5),
    ("simulate (quick start)", QUICK_START, 0.5),
    ("simulate (2nd run)", SIMULATE, 1.5),
)

_STAGES = r"""
import sys, time
T = [(time.process_time(), "python start-up")]
def mark(name):
    T.append((time.process_time(), name))
import grav_design.cli
mark("import the CLI (typer, command modules)")
import grav_design.simulate
mark("import the simulator (numpy; numba only without the AOT kernel module)")
import numpy as np
from grav_design.simulate.cost import _costs_kernel
_costs_kernel(np.zeros((1, 4)), np.zeros(4), np.ones(4), np.array([0, 2, 3]), np.array([1, -1, -1]))
mark("first kernel call (loads the AOT kernel module; without it numba JIT: target context, scipy.linalg)")
from grav_design.hand import get_hand
from grav_design.objects import get_object
obj = get_object("knife")
mark("the knife (disk cache objects/; cold: manifold3d + trimesh)")
from grav_design.grasp import grasp_from_template
mark("import grav_design.grasp")
g = grasp_from_template(get_hand(), obj, "index_finger_extension")
mark("the grasp from its template (disk cache grasps/; cold: trimesh, fcl)")
from grav_design.simulate import simulate
grav = simulate(g, fingers=["index", "thumb"])
mark("simulate (grid, start-pose check, palm from the disk cache; thresholds, flood fill, points)")
grav.save("stages.grav.npz")
mark("write the .grav.npz (deflate level 3, fsync)")
HEAVY = ("trimesh", "manifold3d", "networkx", "scipy.spatial", "scipy.optimize", "scipy.ndimage", "fcl", "numba")
print("imported: " + (", ".join(m for m in HEAVY if m in sys.modules) or "none of " + ", ".join(HEAVY)))
from solvers import kernels
print(f"kernels: {kernels.backend()} (solvers/kernels.py); numba imported: {'numba' in sys.modules}")
print(repr([("python start-up", round(T[0][0], 3))] + [(name, round(b - a, 3)) for (a, _), (b, name) in zip(T, T[1:])]))
"""


def bytecode_env(cwd: Path) -> dict[str, str]:
    """The environment of the "bytecode cache" runs: Python writes and reads .pyc files under ``cwd``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(cwd / "pycache")
    return env


def run(args: list[str], cwd: Path, env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall s, CPU s) of one fresh ``grav-design`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(EXE + args, cwd=cwd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"grav-design {' '.join(args)} failed: {proc.stderr.strip()}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def import_table(args: list[str], cwd: Path, top: int = 10) -> None:
    """The modules a fresh ``grav-design ARGS`` process imports that cost the most (``python -X
    importtime``: self and cumulative microseconds, wall, one run), and which heavy libraries it loads."""
    code = "import sys; from grav_design.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", code, *args], cwd=cwd, capture_output=True, text=True
    )
    rows = []
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        parts = line[len("import time:") :].split("|")
        if not parts[0].strip().isdigit():
            continue
        name = parts[2].rstrip()
        rows.append((int(parts[0]), int(parts[1]), len(name) - len(name.lstrip()), name.strip()))
    total = sum(r[0] for r in rows)
    print(f"\n| module imported by grav-design {' '.join(args)[:40]} | self ms | cumulative ms | depth |")
    print("|---|---|---|---|")
    for own, cum, depth, name in sorted(rows, key=lambda r: -r[1])[:top]:
        print(f"| {name} | {own / 1000:.1f} | {cum / 1000:.1f} | {depth // 2} |")
    names = {r[3] for r in rows}
    heavy = [
        m for m in ("numba", "llvmlite", "trimesh", "scipy", "pydantic", "fcl", "rich.markdown", "typer") if m in names
    ]
    print(
        f"all imports: {total / 1000:.0f} ms (self times summed, wall, load {os.getloadavg()[0]:.1f}); heavy libraries loaded: {', '.join(heavy) or 'none'}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per command")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="grav-bench-startup-"))
    try:
        grasp = ["grasp", "--object", "knife", "--template", "small_diameter", "--out", "grasp.json"]
        conditions = (("as installed", None), ("bytecode cache", bytecode_env(tmp)))
        for _, env in conditions:  # untimed: the timed runs are the second run of the same command
            for args in (grasp, QUICK_START, SIMULATE, ["--help"], ["info", "knife.grav.npz"]):
                run(args, tmp, env)
        rows = []
        for name, args, target in COMMANDS:
            for condition, env in conditions:
                times = []
                for _ in range(a.repeat):
                    times.append(run(args, tmp, env))
                walls = [w for w, _ in times]
                cpus = [c for _, c in times]
                rows.append((name, condition, min(walls), statistics.median(walls), statistics.median(cpus), target))
        load = os.getloadavg()
        print(
            f"# load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} on {os.cpu_count()} cores (shared machine); "
            f"{a.repeat} runs each, fresh processes; PYTHONDONTWRITEBYTECODE "
            f"{'set' if os.environ.get('PYTHONDONTWRITEBYTECODE') else 'not set'} here"
        )
        print(
            "| command | bytecode | wall s (best) | wall s (median) | CPU s (median) | target s | met (best wall) | old CPU s |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for name, condition, best, med, cpu, target in rows:
            print(
                f"| grav-design {name} | {condition} | {best:.2f} | {med:.2f} | {cpu:.2f} | <= {target:g} | "
                f"{'yes' if best <= target else 'no'} | {OLD[name]} |"
            )
        print(f"quick start = grav-design {' '.join(QUICK_START)} (the README's; grasp.json: {' '.join(grasp)})")
        print(f"2nd run = grav-design {' '.join(SIMULATE)} (knife index-finger-extension grasp, thumb and index, 5°)")
        out = subprocess.run(
            [sys.executable, "-c", _STAGES], cwd=tmp, capture_output=True, text=True, check=True
        ).stdout
        *notes, last = out.strip().splitlines()
        stages = eval(last)  # noqa: S307 - our own child's repr of a list of tuples
        print("\n| stage of one simulate process | CPU s |")
        print("|---|---|")
        for name, cpu in stages:
            print(f"| {name} | {cpu:.3f} |")
        print(f"| total | {sum(c for _, c in stages):.3f} |")
        for line in notes:
            print(line)
        import_table(["--help"], tmp)
        import_table(QUICK_START, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
