"""The import path of the core stays light: no open3d (a system-bound dependency) on import."""

from __future__ import annotations

import subprocess
import sys

import pytest

MODULES = [
    "grav_design",
    "grav_design.hand",
    "grav_design.objects",
    "grav_design.grasp",
    "grav_design.simulate",
    "grav_design.grav",
    "grav_design.analysis",
    "grav_design.layout",
    "grav_design.viz",
    "grav_design.batch",
    "grav_design.cli",
]


@pytest.mark.parametrize("module", MODULES)
def test_importing_does_not_load_open3d(module):
    code = f"import sys, {module}; print('open3d' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False", f"importing {module} loads open3d"


def test_the_cli_help_does_not_load_open3d():
    code = ("import sys\nfrom grav_design.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print('open3d' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == "False"
