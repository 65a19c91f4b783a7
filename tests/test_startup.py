"""Issue 18 start-up work: reading a GraV needs neither pydantic nor the hand model, the lazy
``grav_design.hand`` package still exposes every public name, the cheaper volume equals the voxel
field's, and the faster .grav.npz writer produces a file numpy and load_grav read back exactly."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import numpy as np
import pytest

from grav_design import hand as hand_pkg
from grav_design.grav import GraV, load_grav, occupied_voxels, voxelize


def test_reading_a_grav_imports_neither_pydantic_nor_the_hand_model(tmp_path):
    path = tmp_path / "g.grav.npz"
    rng = np.random.default_rng(3)
    GraV(
        points=rng.normal(0, 0.03, (500, 3)),
        cost=rng.uniform(0, 90, 500),
        finger=np.zeros(500, np.int8),
        element=np.zeros(500, np.int8),
        joint_angles=np.zeros((500, 21), np.float32),
        costs={},
        metadata={"step_deg": 5.0},
    ).save(path)
    code = (
        f"import sys; from grav_design.grav import load_grav; g = load_grav({str(path)!r}); g.summary(); "
        "print(','.join(m for m in ('pydantic', 'grav_design.hand.model', 'grav_design.hand.spec', 'numba', 'trimesh') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"reading a GraV imported {out.stdout.strip()}"


def test_lazy_hand_package_exposes_every_public_name():
    from grav_design.hand import model, presets, spec, variants

    for name in hand_pkg.__all__:
        value = getattr(hand_pkg, name)
        assert value is not None
    assert hand_pkg.Hand is model.Hand and hand_pkg.get_hand is presets.get_hand
    assert hand_pkg.HandSpec is spec.HandSpec and hand_pkg.stiffen is variants.stiffen
    assert set(hand_pkg.__all__) <= set(dir(hand_pkg))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        hand_pkg.nope  # noqa: B018
    assert hand_pkg.variants is variants and hand_pkg.skin.__name__ == "grav_design.hand.skin"


def test_lazy_grasp_package_exposes_every_public_name_and_imports_no_search_for_a_grasp_file():
    code = (
        "import sys, importlib, grav_design.grasp as g\n"
        "early = sorted(m for m in sys.modules if m.startswith('grav_design.grasp.'))\n"
        "from grav_design.grasp import load_grasp, Grasp\n"
        "file_path = 'grav_design.grasp.search' in sys.modules\n"
        "names = {'core': ['Grasp', 'load_grasp', 'load_pose', 'grasp_from_angles'], 'fit': ['fit_positions'],\n"
        "         'orders': ['ORDERS', 'to_hand_joints'], 'search': ['grasp_from_template', 'grasp_search'],\n"
        "         'templates': ['TEMPLATES', 'get_template']}\n"
        "same = all(getattr(g, n) is getattr(importlib.import_module('grav_design.grasp.' + m), n)\n"
        "           for m, ns in names.items() for n in ns)\n"
        "every = all(getattr(g, n) is not None for n in g.__all__) and set(g.__all__) <= set(dir(g))\n"
        "sub = g.refine.__name__ == 'grav_design.grasp.refine' and g.ycb_affordance.__name__.endswith('ycb_affordance')\n"
        "try:\n"
        "    g.nope\n"
        "    missing = ''\n"
        "except AttributeError as e:\n"
        "    missing = str(e)\n"
        "print(early, file_path, same, every, sub, missing, sep='|')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    early, file_path, same, every, sub, missing = out.stdout.strip().split("|")
    assert early == "[]" and file_path == "False", (early, file_path)
    assert same == every == sub == "True"
    assert missing == "module 'grav_design.grasp' has no attribute 'nope'"


@pytest.mark.parametrize("voxel_m", [0.002, 0.0005, 0.01])
def test_occupied_voxels_equals_the_voxel_field(voxel_m):
    rng = np.random.default_rng(18)
    pts = rng.normal(0, 0.02, (20_000, 3))
    pts[:50] = pts[50:100]  # duplicates share voxels
    n = occupied_voxels(pts, voxel_m)
    assert n == len(voxelize(pts, voxel_m=voxel_m).index)
    assert 1 < n < len(pts)
    assert occupied_voxels(np.zeros((0, 3)), voxel_m) == 0
    assert occupied_voxels(np.zeros((7, 3)), voxel_m) == 1


def test_grav_file_is_a_deflated_npz_that_reads_back_bit_for_bit(tmp_path):
    rng = np.random.default_rng(5)
    n = 3000
    g = GraV(
        points=rng.normal(0, 0.03, (n, 3)),
        cost=rng.uniform(0, 90, n),
        finger=rng.integers(0, 5, n).astype(np.int8),
        element=np.zeros(n, np.int8),
        joint_angles=rng.normal(0, 1, (n, 21)).astype(np.float32),
        costs={"weighted_deg": rng.uniform(0, 50, n), "max_joint_deg": rng.uniform(0, 30, n)},
        metadata={"step_deg": 5.0, "note": "ü"},
    )
    path = g.save(tmp_path / "g.grav.npz")
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
        assert {i.filename for i in infos} >= {
            "points.npy",
            "cost.npy",
            "joint_angles.npy",
            "metadata.npy",
            "format.npy",
        }
        assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in infos)
    back = load_grav(path)
    assert back.equals(g, metadata=False)
    assert back.metadata["note"] == "ü"
    with np.load(path) as z:  # plain numpy reads it too, no pickles
        assert np.array_equal(z["joint_angles"], g.joint_angles)
        assert np.array_equal(z["cost__weighted_deg"], g.costs["weighted_deg"])


def _small_grav(path):
    rng = np.random.default_rng(8)
    n = 400
    GraV(
        points=rng.normal(0, 0.03, (n, 3)),
        cost=rng.uniform(0, 90, n),
        finger=rng.integers(0, 2, n).astype(np.int8),
        element=np.zeros(n, np.int8),
        joint_angles=np.zeros((n, 21), np.float32),
        costs={},
        metadata={
            "step_deg": 5.0,
            "backend": "fast",
            "seconds": 0.5,
            "fingers": {"thumb": {"configurations_evaluated": 900, "configurations_reachable": 300}},
        },
    ).save(path)
    return path


def test_info_fast_path_needs_no_typer_and_prints_what_the_app_prints(tmp_path):
    path = _small_grav(tmp_path / "s.grav.npz")
    code = (
        "import sys\nfrom grav_design.cli import main\nrc = main(sys.argv[1:])\n"
        "sys.stderr.write(','.join(m for m in ('typer', 'pydantic', 'numba', 'trimesh') if m in sys.modules))\n"
        "sys.exit(rc)"
    )
    outs = {}
    for argv in (
        ["info", str(path)],
        ["info", str(path), "--json"],
        ["info", "--json", str(path)],
        ["--no-cache", "info", str(path)],
        ["--no-cache", "info", str(path), "--json"],
    ):
        r = subprocess.run(
            [sys.executable, "-c", code, *argv],
            capture_output=True,
            text=True,
            timeout=120,
            env={**__import__("os").environ, "COLUMNS": "200"},
        )
        assert r.returncode == 0, r.stderr
        fast = argv[0] == "info"
        assert (r.stderr.strip() == "") == fast, (argv, r.stderr)  # the app path imports typer (and pydantic)
        outs[tuple(argv)] = r.stdout
    assert outs[("info", str(path))] == outs[("--no-cache", "info", str(path))]
    assert "300" in outs[("info", str(path))] and "thumb" in outs[("info", str(path))]
    assert outs[("info", str(path), "--json")] == outs[("--no-cache", "info", str(path), "--json")]
    assert outs[("info", "--json", str(path))] == outs[("info", str(path), "--json")]


def test_info_fast_path_errors_are_one_sentence_exit_2(tmp_path):
    from grav_design.cli.info_fast import fast_main

    bad = tmp_path / "bad.grav.npz"
    bad.write_bytes(b"not a zip")
    for argv, want in (
        (["info", str(tmp_path / "missing.grav.npz")], "not found"),
        (["info", str(bad)], "not a readable GraV file"),
    ):
        r = subprocess.run(
            [sys.executable, "-c", "import sys; from grav_design.cli import main; sys.exit(main())", *argv],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 2 and r.stdout == ""
        assert r.stderr.startswith("error: ") and want in r.stderr and r.stderr.count("\n") == 1, r.stderr
    # anything but exactly "info FILE [--json]" is left to the app
    for argv in (
        ["info"],
        ["info", "--help"],
        ["info", "a", "b"],
        ["info", "a", "--jsn"],
        ["info", "-x"],
        ["convert", "a"],
        ["--no-cache", "info", "a"],
        ["info", "a", "--json", "--json"],
    ):
        assert fast_main(argv) is None, argv


_HELP_CODE = """
import sys
from grav_design.cli import main
from grav_design.cli._common import run_app
if sys.argv[1] == "lazy":
    rc = main(sys.argv[2:])
else:
    from grav_design.cli import app
    rc = run_app(app, sys.argv[2:])
mods = sorted(m for m in sys.modules if m.startswith("grav_design.cli.") and m.endswith(("_cmds", "_cmd")))
heavy = [m for m in ("rich.markdown", "rich.traceback", "pygments", "markdown_it") if m in sys.modules]
sys.stderr.write("MODULES " + ",".join(mods) + " HEAVY " + ",".join(heavy))
sys.exit(rc)
"""


def _help(how, argv, env, code=0):
    import os

    r = subprocess.run(
        [sys.executable, "-c", _HELP_CODE, how, *argv],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **env},
    )
    assert r.returncode == code, r.stderr
    assert r.stderr.startswith("MODULES "), r.stderr  # nothing else on stderr
    mods, heavy = r.stderr.rsplit("MODULES ", 1)[1].split(" HEAVY ")
    return r.stdout, [m.rsplit(".", 1)[1] for m in mods.split(",") if m], [h for h in heavy.split(",") if h]


def test_command_table_is_the_whole_apps_commands_in_order():
    import inspect

    import typer

    from grav_design.cli import app
    from grav_design.cli._app import COMMANDS

    root = typer.main.get_command(app)
    names = root.list_commands(None)
    assert [name for name, _, _ in COMMANDS] == names
    for name, module, help_text in COMMANDS:
        cmd = root.commands[name]
        assert inspect.cleandoc(cmd.help or "").split("\n\n")[0] == help_text, name
        assert not cmd.hidden and not cmd.deprecated and cmd.short_help is None
        where = cmd.callback.__module__ if cmd.callback is not None else None
        assert where in (None, f"grav_design.cli.{module}"), (name, where)
    # the groups: their sub-commands come from the module named
    from grav_design.cli import grasp_cmds, hand_cmds

    module_of = {n: m for n, m, _ in COMMANDS}
    assert module_of["templates"] == "grasp_cmds" and grasp_cmds.templates_app
    assert module_of["hand"] == "hand_cmds" and hand_cmds.hand_app


@pytest.mark.parametrize(
    "env",
    [{"COLUMNS": "100"}, {"COLUMNS": "57"}, {"COLUMNS": "200", "FORCE_COLOR": "1"}, {"TYPER_USE_RICH": "0"}],
    ids=["100", "57", "colour", "plain"],
)
def test_lazy_root_prints_the_whole_apps_help_importing_only_what_it_runs(env):
    lazy, mods, heavy = _help("lazy", ["--help"], env)
    whole, all_mods, _ = _help("whole", ["--help"], env)
    assert lazy == whole and "simulate" in lazy and "dataset" in lazy
    assert mods == [] and heavy == [] and len(all_mods) == 13
    assert _help("lazy", [], env, code=2)[0] == whole  # no command: the same help, a usage error's exit code
    assert _help("lazy", ["hand"], env, code=2)[0] == _help("whole", ["hand", "--help"], env)[0]
    for argv, module in ((["simulate", "--help"], "simulate_cmds"), (["templates", "list", "--help"], "grasp_cmds")):
        lazy, mods, heavy = _help("lazy", argv, env)
        assert lazy == _help("whole", argv, env)[0] and "Usage" in lazy and argv[0] in lazy
        assert mods == [module] and heavy == []


def test_typer_rich_utils_without_markdown_still_renders_markdown_and_tracebacks():
    code = (
        "import io, sys\n"
        "import typer\n"
        "if sys.argv[1] == 'light':\n"
        "    from grav_design.cli._app import lazy_app\n"
        "    lazy_app()\n"
        "from typer import rich_utils\n"
        "light = 'rich.markdown' not in sys.modules and 'rich.traceback' not in sys.modules\n"
        "assert light == (sys.argv[1] == 'light')\n"
        "app = typer.Typer(rich_markup_mode='markdown', add_completion=False)\n"
        "@app.command()\n"
        "def hi(x: int = typer.Option(1, help='**bold** and `code`')):\n"
        "    '''Say *hi*.\n\n    - one\n    - two\n    '''\n"
        "from typer.testing import CliRunner\n"
        "out = CliRunner().invoke(app, ['--help'], env={'COLUMNS': '80'}).output\n"
        "import rich.markdown, rich.traceback\n"
        "assert type(rich_utils.Markdown('x')) is rich.markdown.Markdown\n"
        "try:\n    1 / 0\nexcept ZeroDivisionError as e:\n"
        "    tb = rich_utils.Traceback.from_exception(type(e), e, e.__traceback__)\n"
        "assert type(tb) is rich.traceback.Traceback\n"
        "print(out)\n"
    )
    r = subprocess.run([sys.executable, "-c", code, "light"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    plain = subprocess.run([sys.executable, "-c", code, "typer"], capture_output=True, text=True, timeout=120)
    assert plain.returncode == 0, plain.stderr
    assert r.stdout == plain.stdout and "• one" in r.stdout and "bold" in r.stdout and "**" not in r.stdout
