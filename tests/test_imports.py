"""The import path of the core stays light: none of the heavy libraries (open3d, plotly, cvxpy,
dask, scikit-image) is imported by importing a package; the top-level verbs resolve lazily."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

MODULES = [
    "grav_design",
    "grav_design.hand",
    "grav_design.objects",
    "grav_design.grasp",
    "grav_design.stability",
    "grav_design.simulate",
    "grav_design.grav",
    "grav_design.analysis",
    "grav_design.layout",
    "grav_design.viz",
    "grav_design.batch",
    "grav_design.cli",
]


HEAVY = ("open3d", "plotly", "cvxpy", "dask", "skimage")  # skimage: marching cubes (hand skin, boundaries)


@pytest.mark.parametrize("module", MODULES)
def test_importing_does_not_load_heavy_libraries(module):
    code = f"import sys, {module}; print(','.join(h for h in {HEAVY!r} if h in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"importing {module} loads {out.stdout.strip()}"


def test_top_level_verbs_resolve_lazily_to_the_library_functions():
    code = (
        "import sys, grav_design as gd\n"
        "before = sorted(m for m in sys.modules if m.startswith('grav_design.'))\n"
        "from grav_design.simulate.core import simulate\n"
        "from grav_design.hand.presets import get_hand\n"
        "assert gd.get_hand is get_hand and (gd.simulate is simulate or gd.simulate.simulate is simulate)\n"
        "for name in gd.__all__: getattr(gd, name)\n"
        f"print(before, ','.join(h for h in {HEAVY!r} if h in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    before, heavy = out.stdout.strip().rsplit(" ", 1) if " " in out.stdout.strip() else (out.stdout.strip(), "")
    assert before == "['grav_design.errors']", f"'import grav_design' imported {before}"
    assert heavy in ("", "[]"), f"resolving the verbs imported {heavy}"


def test_unknown_top_level_name_is_an_attribute_error():
    import grav_design

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        grav_design.nope  # noqa: B018


LIGHT_COMMANDS = [
    ["--help"],
    ["hand", "show", "adult-male-50"],
    ["objects", "list"],
    ["objects", "show", "knife"],
    ["templates", "list"],
    ["grasp", "--object", "knife", "--template", "medium_wrap", "--out", "{tmp}/grasp.json"],
    ["simulate", "--grasp", "{tmp}/grasp.json", "--fingers", "thumb", "--step", "20", "--out", "{tmp}/thumb.grav.npz"],
    ["info", "{tmp}/thumb.grav.npz"],
    ["convert", "{tmp}/thumb.grav.npz", "--to", "{tmp}/thumb.ply"],
]


def test_the_light_cli_commands_load_no_heavy_library(tmp_path):
    """Help, hand/objects/templates listings, grasp, simulate, info and convert run in one process
    (in this order, each using the file the one before wrote); after each, none of the heavy
    libraries is in ``sys.modules``."""
    code = (
        "import contextlib, io, json, sys\n"
        "from grav_design.cli import main\n"
        f"commands = {[[a.format(tmp=tmp_path) for a in c] for c in LIGHT_COMMANDS]!r}\n"
        "for argv in commands:\n"
        "    out = io.StringIO()\n"
        "    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):\n"
        "        try:\n"
        "            rc = main(argv)\n"
        "        except SystemExit as exc:\n"
        "            rc = exc.code\n"
        f"    heavy = [h for h in {HEAVY!r} if h in sys.modules]\n"
        "    print(json.dumps({'argv': argv, 'rc': rc or 0, 'heavy': heavy, 'out': out.getvalue()[-300:]}))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r["argv"][:2] for r in rows] == [[a.format(tmp=tmp_path) for a in c][:2] for c in LIGHT_COMMANDS]
    for r in rows:
        assert r["rc"] == 0, f"{r['argv']} failed: {r['out']}"
        assert r["heavy"] == [], f"'grav-design {' '.join(r['argv'])}' loads {', '.join(r['heavy'])}"
    assert (tmp_path / "thumb.ply").read_bytes().startswith(b"ply")  # the chain really ran to the end


def test_the_five_line_script_of_the_docs_runs_with_one_import():
    """``gd.simulate`` is callable even after ``grav_design.simulate`` (the package) was imported."""
    import grav_design as gd
    import grav_design.simulate.core  # noqa: F401  binds the package to gd.simulate

    hand = gd.get_hand("adult-male-50")
    grasp = gd.grasp_from_template(hand, gd.get_object("box"), "medium_wrap")
    grav = gd.simulate(grasp, fingers=["index"], step_deg=15)
    assert len(grav) > 0
    assert repr(grav).startswith("<GraV ") and "index" in repr(grav) and "15 deg" in repr(grav)
    assert len(repr(grav)) < 120
    assert grav != grav.select() and grav == grav  # identity, never array equality
