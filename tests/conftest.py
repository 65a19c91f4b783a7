"""Shared test fixtures.

Tests that use the real scans in ``../shared/data`` (next to the repository) read them in
place and skip with a stated reason when that folder is absent, as on a user's fresh clone.
``GRAV_SHARED`` may point elsewhere.
"""

from __future__ import annotations

import atexit
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

# The on-disk grid cache (grav_design/cache.py) of a test run lives in a folder of its own, so
# tests neither read nor fill the user's cache; tests of the cache itself point it elsewhere.
# The process that makes the folder (the controller with pytest -n) removes it at exit; the
# xdist workers and the commands the tests start inherit the variable and share the grids.
if "GRAV_DESIGN_CACHE" not in os.environ:
    os.environ["GRAV_DESIGN_CACHE"] = _TEST_CACHE = tempfile.mkdtemp(prefix="grav-design-test-cache-")
    atexit.register(shutil.rmtree, _TEST_CACHE, ignore_errors=True)

# pytest -n runs one worker per core: each simulates on one thread (solvers/parallel.py), as the
# batch's workers do; the tests of the threads pass threads= explicitly.
if "PYTEST_XDIST_WORKER" in os.environ:
    os.environ.setdefault("GRAV_DESIGN_THREADS", "1")

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("GRAV_SHARED", REPO.parent / "shared"))
YCB_DIR = SHARED / "data" / "ycb"
YCB_AFFORDANCE_DIR = SHARED / "data" / "ycb_affordance"


def ycb_meshes() -> list[Path]:
    """All YCB scan paths (empty when ../shared is absent)."""
    return sorted(YCB_DIR.glob("*.ply")) if YCB_DIR.is_dir() else []


@pytest.fixture(scope="session")
def ycb_dir() -> Path:
    if not YCB_DIR.is_dir():
        pytest.skip(f"the YCB scans are not here ({YCB_DIR} is absent; they ship only beside the repository)")
    return YCB_DIR


@pytest.fixture(scope="session")
def ycb_affordance_dir() -> Path:
    if not (YCB_AFFORDANCE_DIR / "grasps.jsonl").is_file():
        pytest.skip(
            f"the YCB-Affordance annotations are not here ({YCB_AFFORDANCE_DIR} is absent; research licence, read in place only)"
        )
    return YCB_AFFORDANCE_DIR


@pytest.fixture(scope="session")
def shared_data_dir() -> Path:
    """The folder holding ycb/ and ycb_affordance/."""
    if not (SHARED / "data").is_dir():
        pytest.skip(f"../shared/data is absent ({SHARED}); real-data tests run only beside the shared folder")
    return SHARED / "data"


#: The user guide's demo command (docs/index.md). It runs once per test session, in
#: :func:`demo_cli`: tests/test_demo.py checks its output, and the docs snippet test takes that
#: run's folder for the page's snippet of the same command instead of running it again.
DEMO_COMMAND = "grav-design demo --out demo-out"


@pytest.fixture(scope="session")
def demo_cli(tmp_path_factory):
    """``grav-design demo --out demo-out --json`` through the console script, in a fresh folder:
    (out folder, exit code, stdout, stderr). ``--json`` only changes what is printed."""
    folder = tmp_path_factory.mktemp("demo-cli")
    env = dict(
        os.environ, MPLBACKEND="Agg", PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    )
    proc = subprocess.run(
        ["bash", "-e", "-c", DEMO_COMMAND + " --json"],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    return folder / "demo-out", proc.returncode, proc.stdout, proc.stderr


# --- parallel runs (pytest -n auto, pytest-xdist) -----------------------------------------------
# xdist's default "load" distribution hands single tests to whichever worker is free, so the
# tests of one module land on both workers and a module-scoped fixture (a demo run, a
# simulated GraV, a running server) is computed once per worker. With "loadgroup" the tests
# that share such a fixture go to one worker as a group (the fixture is built once), every
# other test is still handed out singly. ``-n`` without ``--dist`` therefore means loadgroup;
# an explicit ``--dist`` wins.

#: Module fixtures that only build a preset hand (milliseconds): sharing them needs no group.
CHEAP_MODULE_FIXTURES = frozenset({"hand", "male"})


def _dist_given(config) -> bool:
    args = list(config.invocation_params.args) + os.environ.get("PYTEST_ADDOPTS", "").split()
    return any(str(a).startswith("--dist") or str(a) == "-d" for a in args)  # -d: --distload


def pytest_configure(config):
    if getattr(config.option, "dist", "no") == "load" and not _dist_given(config):
        config.option.dist = "loadgroup"  # the controller's scheduler
    workerinput = getattr(config, "workerinput", None)
    if workerinput is not None and workerinput.get("grav_loadgroup"):
        config.option.loadgroup = True  # a worker re-parses the command line: tell it to send the groups


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    """pytest-xdist (controller): pass the distribution chosen above to each worker."""
    node.workerinput["grav_loadgroup"] = node.config.getvalue("dist") == "loadgroup"


def _shared_fixture_group(item) -> str | None:
    """The module's name when ``item`` uses a module- or class-scoped fixture of its own module."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return None
    module_id = item.nodeid.split("::")[0]
    for name, defs in info.name2fixturedefs.items():
        d = defs[-1]
        if (
            d.scope in ("module", "class", "package")
            and name not in CHEAP_MODULE_FIXTURES
            and d.baseid.split("::")[0] == module_id
        ):
            return module_id
    return None


#: The longest single tests (seconds in a run of the README's test command beside ../shared on the
#: 2-core machine, 2026-12-22), handed out first with ``pytest -n``: the scheduler sends the
#: groups (largest first) and then single tests in collection order, and one of these handed
#: out last keeps a worker busy while the other idles.
LONG_SINGLE_TESTS = (
    "tests/test_docs_snippets.py::test_every_snippet_runs_as_written[analysis.md]",  # 16 s
    "tests/test_ycb_affordance_real.py::test_posed_joints_sit_one_finger_radius_outside",  # 14 s
    "tests/test_grasp_templates.py::test_palm_templates_on_a_sample_of_scans",  # 12 s
    "tests/test_docs_snippets.py::test_every_snippet_runs_as_written[visualisation.md]",  # 10 s
    "tests/test_simulate_backends.py::test_fast_matches_exact_on_every_visited_configuration_of_a_bottle",  # 9 s
    "tests/test_docs_snippets.py::test_every_snippet_runs_as_written[README.md]",  # 9 s
    "tests/test_solvers_collide.py::test_fast_and_exact_agree_on_random_configurations",  # 9 s
    "tests/test_docs_snippets.py::test_every_snippet_runs_as_written[simulation.md]",  # 8 s
    "tests/test_batch_hardening.py::test_a_real_job_alone_equals_the_same_job_in_a_batch_bit_for_bit",  # 6 s
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        group = _shared_fixture_group(item)
        if group is not None and not any(True for _ in item.iter_markers("xdist_group")):
            item.add_marker(pytest.mark.xdist_group(group))
    if getattr(config, "workerinput", None) is not None:
        # an xdist worker (every worker collects the same order; the controller schedules from it):
        # the long ungrouped tests first. A plain run keeps the file order (module fixtures).
        rank = {nodeid: k for k, nodeid in enumerate(LONG_SINGLE_TESTS)}

        def first(item) -> int:
            grouped = any(True for _ in item.iter_markers("xdist_group"))
            return len(rank) if grouped else rank.get(item.nodeid, len(rank))

        items.sort(key=first)  # stable: everything else stays in collection order
