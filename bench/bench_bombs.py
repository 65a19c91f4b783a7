"""Memory and time bombs (issue 12): each crafted input must be refused in <= 5 s and <= 300 MB.

Every case runs the real ``grav-design`` command in a fresh process; the table gives its exit
code, wall and CPU seconds and peak resident memory (``ru_maxrss`` of that process, which
includes the interpreter and the imported libraries, about 100-130 MB for any command), and
the first words of the sentence it printed. A plain ``grav-design --help`` is the baseline.
A case meets the target when its CPU time and its wall time are each <= 5 s (wall time on a
loaded machine is not the program's: the CPU column is the one to trust there), its peak
memory is <= 300 MB, and it exits 2 with the expected sentence (the layout cases: exit 0 or
2, within their ``--time-limit`` plus ``DEADLINE_MARGIN_S``).

    python bench/bench_bombs.py            # writes the inputs to a temporary folder

Numbers are noisy on a loaded machine: the load average is printed with the table.
"""

from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
EXE = [sys.executable, "-c", "import sys; from grav_design.cli import main; sys.exit(main())"]
LIMIT_S, LIMIT_MB = 5.0, 300.0


def yaml_alias_bomb(levels: int = 9, key: str = "objects") -> bytes:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    lines.append(f"{key}: *a{levels - 1}")
    if key == "objects":
        lines.append("grasps: [medium_wrap]")
    return ("\n".join(lines) + "\n").encode()


def _npy_header(shape: tuple[int, ...], descr: str) -> bytes:
    from numpy.lib import format as npformat

    b = io.BytesIO()
    npformat.write_array_header_1_0(b, {"descr": descr, "fortran_order": False, "shape": shape})
    return b.getvalue()


def grav_of_zeros(path: Path, n: int) -> None:
    """A consistent GraV of ``n`` zero points, written in streaming mode (no n-sized array)."""
    arrays = {
        "points": ((n, 3), "<f8", 24),
        "cost": ((n,), "<f8", 8),
        "finger": ((n,), "|i1", 1),
        "element": ((n,), "|i1", 1),
        "joint_angles": ((n, 21), "<f4", 84),
    }
    chunk = np.zeros(1 << 22, np.uint8).tobytes()
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, (shape, descr, per_row) in arrays.items():
            with z.open(f"{name}.npy", "w", force_zip64=True) as fh:
                fh.write(_npy_header(shape, descr))
                left = n * per_row
                while left > 0:
                    fh.write(chunk[: min(left, len(chunk))])
                    left -= len(chunk)
        for name, text in (("format", "grav_design.grav/1"), ("metadata", "{}")):
            b = io.BytesIO()
            np.save(b, np.array(text))
            z.writestr(f"{name}.npy", b.getvalue())


def grav_declaring(path: Path, rows: int) -> None:
    """A GraV whose points header declares ``rows`` rows (2.4 TB at 10^11) over 2 rows of data,
    with the zip's size fields made to agree with the header."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, tail, descr in (
            ("points", (3,), "<f8"),
            ("cost", (), "<f8"),
            ("finger", (), "|i1"),
            ("element", (), "|i1"),
            ("joint_angles", (21,), "<f4"),
        ):
            n = rows if name == "points" else 2
            z.writestr(f"{name}.npy", _npy_header((n, *tail), descr) + b"\0" * 64)
        for name, text in (("format", "grav_design.grav/1"), ("metadata", "{}")):
            b = io.BytesIO()
            np.save(b, np.array(text))
            z.writestr(f"{name}.npy", b.getvalue())


def cases(d: Path) -> list[tuple[str, list[str], str]]:
    (d / "bomb.yaml").write_bytes(yaml_alias_bomb())
    (d / "wbomb.yaml").write_bytes(yaml_alias_bomb(key="widgets"))
    grav_of_zeros(d / "zeros.grav.npz", 22_300_000)  # 2.63 GB declared (118 bytes per point)
    grav_declaring(d / "tb.grav.npz", 10**11)  # 2.4 TB declared
    (d / "claim.stl").write_bytes(
        b"\0" * 80 + struct.pack("<I", 2**31) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, 0.1, 0, 0, 0, 0.1, 0, 0)
    )
    (d / "ply.ply").write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\n"
        b"property float y\nproperty float z\nend_header\n" + b"\0" * 36
    )
    (d / "huge.obj").write_text("v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nv 0 0 1e300\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    (d / "deep.json").write_text("[" * 200_000 + "]" * 200_000)
    (d / "long.yaml").write_text("objects: [knife]\ngrasps: [{k: " + "y" * 5_000_000 + "}]\n")
    small = d / "small.grav.npz"
    import json

    from grav_design.grav import GraV
    from grav_design.layout.synthetic import synthetic_grav

    synthetic_grav().save(d / "synthetic.grav.npz")
    (d / "w200.json").write_text(json.dumps([{"name": f"w{i}", "size_mm": 2} for i in range(200)]))
    (d / "w10k.json").write_text(json.dumps([{"name": f"w{i}"} for i in range(10_000)]))
    (d / "winf.json").write_text('[{"name": "a", "priority": Infinity}]')

    GraV(
        points=np.random.default_rng(0).normal(size=(50, 3)) * 0.02,
        cost=np.zeros(50),
        finger=np.zeros(50),
        element=np.zeros(50),
        joint_angles=np.zeros((50, 21)),
    ).save(small)
    return [
        ("baseline: grav-design --help", ["--help"], ""),
        ("YAML alias bomb batch spec (9^9 values)", ["batch", "bomb.yaml", "--out", "o"], "expands"),
        ("YAML alias bomb widget file", ["layout", "small.grav.npz", "-w", "wbomb.yaml"], "expands"),
        ("GraV of zeros declaring 2.63 GB", ["info", "zeros.grav.npz"], "compression"),
        ("GraV header declaring 2.4 TB", ["info", "tb.grav.npz"], "declares"),
        (
            "simulate --step 0.1",
            ["simulate", "--object", "knife", "-g", "medium_wrap", "--step", "0.1", "--out", "s.grav.npz"],
            "lattice",
        ),
        ("binary STL claiming 2^31 triangles", ["objects", "show", "claim.stl"], "truncated"),
        ("binary PLY claiming 10^12 vertices", ["objects", "show", "ply.ply"], "declares"),
        ("OBJ with 1e300 coordinates", ["objects", "show", "huge.obj"], "coordinates"),
        ("hand spec nested 200,000 deep", ["hand", "show", "deep.json"], "nests"),
        ("5 MB value quoted in a message", ["batch", "long.yaml", "--out", "o"], ""),
        (
            "200 widgets, --time-limit 4",
            [
                "layout",
                "synthetic.grav.npz",
                "-w",
                "w200.json",
                "--min-spacing",
                "0.5",
                "--rest-clearance",
                "0",
                "--time-limit",
                "4",
            ],
            "layout",
        ),
        ("10,000 widgets", ["layout", "synthetic.grav.npz", "-w", "w10k.json", "--time-limit", "4"], "at most 1000"),
        ("widget priority Infinity", ["layout", "small.grav.npz", "-w", "winf.json"], "finite"),
        ("camera with NaN", ["render", "small.grav.npz", "--out", "c.png", "--view", '{"azimuth_deg": NaN}'], "finite"),
        (
            "camera 1e308 mm away",
            ["render", "small.grav.npz", "--out", "c.png", "--view", '{"distance_mm": 1e308}'],
            "within",
        ),
    ]


def run(argv: list[str], cwd: Path) -> tuple[int, float, float, float, str]:
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        EXE + argv,
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    err = proc.stderr.read().decode(errors="replace")
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    return proc.returncode, wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0, err.strip()


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        table = cases(d)
        sizes = {p.name: p.stat().st_size for p in d.iterdir()}
        print(
            f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}; "
            f"{os.cpu_count()} cores; input sizes: "
            + ", ".join(f"{k} {v / 1e6:.3g} MB" for k, v in sorted(sizes.items()))
        )
        print(
            f"| case | exit | wall s | CPU s | peak RSS MB | CPU <= {LIMIT_S:g} s, <= {LIMIT_MB:g} MB, sentence "
            f"| wall <= {LIMIT_S:g} s | sentence |"
        )
        print("|---|---|---|---|---|---|---|---|")
        total_cpu = 0.0
        for name, argv, word in table:
            code, wall, cpu, mb, err = run(argv, d)
            total_cpu += cpu
            if word == "layout":  # solves (exit 0) or stops with a sentence (exit 2) within its limit
                from grav_design.layout.optimize import DEADLINE_MARGIN_S

                limit = float(argv[argv.index("--time-limit") + 1]) + DEADLINE_MARGIN_S
                said = code == 0 or (code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err)
                ok, ok_wall = cpu <= limit and mb <= LIMIT_MB and said, wall <= limit
            else:
                ok = cpu <= LIMIT_S and mb <= LIMIT_MB and (not word or (code == 2 and word in err))
                ok_wall = wall <= LIMIT_S
            line = err.splitlines()[-1] if err else ""
            print(
                f"| {name} | {code} | {wall:.2f} | {cpu:.2f} | {mb:.0f} | {'yes' if ok else 'NO'} "
                f"| {'yes' if ok_wall else 'NO'} | {line[:110]} |"
            )
        la = os.getloadavg()
        print(f"total CPU {total_cpu:.1f} s; load average after {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")


if __name__ == "__main__":
    main()
