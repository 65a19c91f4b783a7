"""Two modes of bench/bench_grasp_search.py: cold-cache seconds per grasp, and shapes of our own.

``cold_rows``: each case is a fresh process (``grav-design grasp``) with an empty disk cache
(a new ``GRAV_DESIGN_CACHE`` folder holding only the built kernels), so the seconds include the
import, the mesh load, the distance grid and the search (Python's bytecode compiled once
beforehand, as an installed package has it): the issue-24 targets are 5 s for a
named template and 15 s for the default type search. Wall and CPU seconds (the child's
user + system time) are both printed: on the shared 2-core machine wall time grows with load.

``shape_rows``: meshes made here with trimesh (not scans anyone annotated), the default search
and a fixed list of named types on each: valid or refused, with the template the default picks.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: Named types tried on every shape of our own (palm, pad and side opposition; the hook).
SHAPE_TEMPLATES = (
    "large_diameter",
    "medium_wrap",
    "small_diameter",
    "power_sphere",
    "tripod",
    "palmar_pinch",
    "lateral",
    "hook",
)


def make_shapes(folder: Path) -> dict[str, Path]:
    """STL files in millimetres: a drill-like L, a mug with a handle, a flat plate, a thin rod."""
    import trimesh

    def rot(axis, deg):
        return trimesh.transformations.rotation_matrix(np.radians(deg), axis)

    body = trimesh.creation.box((170.0, 50.0, 65.0))
    body.apply_translation((40.0, 0.0, 0.0))
    grip = trimesh.creation.cylinder(radius=18.0, height=120.0, sections=48)
    grip.apply_translation((0.0, 0.0, -80.0))
    drill = trimesh.boolean.union([body, grip])
    cup = trimesh.creation.annulus(r_min=36.0, r_max=41.0, height=95.0, sections=64)
    base = trimesh.creation.cylinder(radius=41.0, height=6.0, sections=64)
    base.apply_translation((0.0, 0.0, -44.5))
    handle = trimesh.creation.torus(major_radius=26.0, minor_radius=6.0, major_sections=48, minor_sections=16)
    handle.apply_transform(rot((1, 0, 0), 90))
    handle.apply_translation((58.0, 0.0, 0.0))
    mug = trimesh.boolean.union([cup, base, handle])
    plate = trimesh.creation.box((200.0, 150.0, 6.0))
    rod = trimesh.creation.cylinder(radius=4.0, height=250.0, sections=32)
    rod.apply_transform(rot((0, 1, 0), 90))
    out = {}
    for name, m in (("drill_L", drill), ("mug_handle", mug), ("plate_flat", plate), ("rod_thin", rod)):
        assert m.is_watertight, name
        out[name] = folder / f"{name}.stl"
        m.export(out[name])
    return out


def _cold_env(base: Path, pycache: Path | None = None) -> dict[str, str]:
    """A fresh cache folder with the built kernels (linked) and nothing else. ``pycache``: Python's
    compiled bytecode is kept there (as in an installed package), not recompiled in every process
    when the session sets PYTHONDONTWRITEBYTECODE (2.5 s of CPU per process here)."""
    if base.exists():
        shutil.rmtree(base)
    base.mkdir(parents=True)
    kernels = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "grav_design" / "kernels"
    if kernels.is_dir():
        (base / "kernels").symlink_to(kernels, target_is_directory=True)
    env = dict(os.environ, GRAV_DESIGN_CACHE=str(base))
    if pycache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    return env


def run_cli(args: list[str], cache: Path, pycache: Path | None = None) -> dict:
    """``grav-design grasp ARGS --json`` in a fresh process with a cold cache: wall and CPU seconds."""
    env = _cold_env(cache, pycache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from grav_design.cli import main; sys.exit(main())",
            "grasp",
            *args,
            "--json",
        ],
        env=env,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    row = {"wall_s": wall, "cpu_s": cpu, "valid": p.returncode == 0}
    if p.returncode == 0:
        d = json.loads(p.stdout)
        row["template"] = d.get("template")
        row["load_factor"] = (d.get("validity") or {}).get("load_factor")
    else:
        row["reason"] = (p.stderr.strip().splitlines() or [""])[-1][:160]
    return row


def cold_rows(data: Path, scans: list[str]) -> list[dict]:
    """Named template and default search, cold, on the three plain shapes and ``scans``."""
    with tempfile.TemporaryDirectory() as tmp:
        import trimesh

        folder = Path(tmp)
        trimesh.creation.box((150.0, 60.0, 40.0)).export(folder / "box_150x60x40.stl")
        trimesh.creation.cylinder(radius=15.0, height=120.0, sections=64).export(folder / "cylinder_30x120.stl")
        trimesh.creation.icosphere(subdivisions=4, radius=35.0).export(folder / "ball_70.stl")
        cases = [
            ("box 150x60x40", [str(folder / "box_150x60x40.stl"), "--object-units", "mm"], "large_diameter"),
            ("cylinder 30x120", [str(folder / "cylinder_30x120.stl"), "--object-units", "mm"], "medium_wrap"),
            ("ball 70", [str(folder / "ball_70.stl"), "--object-units", "mm"], "power_sphere"),
        ]
        named = {"025_mug": "medium_wrap", "006_mustard_bottle": "large_diameter", "011_banana": "tripod"}
        for s in scans:
            cases.append((s, [str(data / "ycb" / f"{s}.ply")], named.get(s, "large_diameter")))
        rows = []
        pyc = folder / "pycache"
        # an untimed first run writes the bytecode (an installed package has it); caches stay cold
        run_cli(
            ["--object", *cases[0][1], "--template", cases[0][2], "--out", str(folder / "g.json")],
            folder / "cache",
            pyc,
        )
        for label, obj, tpl in cases:
            for mode, extra in (("named", ["--template", tpl]), ("default", [])):
                r = run_cli(["--object", *obj, *extra, "--out", str(folder / "g.json")], folder / "cache", pyc)
                r.update(object=label, mode=mode, asked=tpl if mode == "named" else "-")
                rows.append(r)
                print(
                    f"{label:18s} {mode:8s} {r['asked']:16s} {'valid' if r['valid'] else 'refused':8s} "
                    f"{str(r.get('template', '-')):24s} wall {r['wall_s']:6.1f} s  cpu {r['cpu_s']:6.1f} s",
                    flush=True,
                )
        return rows


def shape_rows(templates=SHAPE_TEMPLATES) -> list[dict]:
    """The default search and ``templates`` on each shape of :func:`make_shapes` (warm cache off)."""
    from bench.bench_grasp_search import search_one
    from grav_design.hand import get_hand
    from grav_design.objects import load_object

    hand = get_hand("adult-male-50")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in make_shapes(Path(tmp)).items():
            obj = load_object(path, units="mm")
            for tpl in (None, *templates):
                r = search_one(hand, obj, tpl)
                g = r.pop("grasp")
                r.update(shape=name, asked=tpl or "default", template=g.template if g is not None else None)
                rows.append(r)
                print(
                    f"{name:12s} {r['asked']:16s} {'valid' if r['valid'] else 'refused':8s} "
                    f"{str(r['template'] or '-'):24s} {r['seconds']:6.1f} s"
                    + ("" if r["valid"] else f"  {r.get('reason', '')[:110]}"),
                    flush=True,
                )
    return rows


def summarise_shapes(rows: list[dict]) -> dict:
    named = [r for r in rows if r["asked"] != "default"]
    default = [r for r in rows if r["asked"] == "default"]
    return {
        "default_valid": f"{sum(r['valid'] for r in default)}/{len(default)}",
        "named_valid": f"{sum(r['valid'] for r in named)}/{len(named)}",
        "named_valid_share": round(sum(r["valid"] for r in named) / max(len(named), 1), 3),
        "per_type": {t: sum(r["valid"] for r in named if r["asked"] == t) for t in SHAPE_TEMPLATES},
    }


def summarise_cold(rows: list[dict]) -> dict:
    def worst(mode, key):
        v = [r[key] for r in rows if r["mode"] == mode]
        return round(max(v), 2) if v else None

    return {
        "named_max_wall_s": worst("named", "wall_s"),
        "named_max_cpu_s": worst("named", "cpu_s"),
        "default_max_wall_s": worst("default", "wall_s"),
        "default_max_cpu_s": worst("default", "cpu_s"),
        "targets_s": {"named": 5.0, "default": 15.0},
    }
