"""Output paths that cannot be written: one sentence naming the problem, exit 2, nothing left behind."""

from __future__ import annotations

import tempfile

import pytest

from grav_design.cli import main


def _fail(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err, err
    assert "Traceback" not in err and err.strip().count("\n") == 0


@pytest.mark.parametrize("sub", ["x.json", "a/b/x.json"])
def test_out_below_a_file(tmp_path, capsys, sub):
    blocker = tmp_path / "plain.json"
    blocker.write_text("{}")
    _fail(
        capsys, ["hand", "variant", "adult-male-50", "--out", str(blocker / sub)], f"{blocker} is a file, not a folder"
    )
    assert blocker.read_text() == "{}"


def test_out_folder_below_a_file(tmp_path, capsys):
    blocker = tmp_path / "plain.txt"
    blocker.write_text("x")
    spec = tmp_path / "spec.yaml"
    spec.write_text("objects: [knife]\ngrasps: [index_finger_extension]\nstep_deg: 20\n")
    _fail(capsys, ["batch", str(spec), "--out", str(blocker / "run")], f"{blocker} is a file, not a folder")


def test_out_in_unwritable_folder_names_the_output(tmp_path, capsys, monkeypatch):
    def deny(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / ".v.json.tmp"))

    monkeypatch.setattr(tempfile, "mkstemp", deny)
    out = tmp_path / "v.json"
    _fail(capsys, ["hand", "variant", "adult-male-50", "--out", str(out)], f"cannot write {out}: the folder")
    assert list(tmp_path.iterdir()) == []


def _small_grav(path):
    import numpy as np

    from grav_design.grav import GraV

    rng = np.random.default_rng(0)
    n = 200
    GraV(
        points=rng.uniform(-0.02, 0.02, (n, 3)),
        cost=rng.uniform(0, 90, n),
        finger=np.ones(n),
        element=np.zeros(n),
        joint_angles=np.zeros((n, 21)),
        metadata={"step_deg": 5.0, "backend": "fast"},
    ).save(path)
    return path


@pytest.mark.parametrize("png_name", ["a.grav.npz", "chart.jpg"])
def test_compare_png_out_never_replaces_an_input(tmp_path, capsys, png_name):
    a = _small_grav(tmp_path / "a.grav.npz")
    before = a.read_bytes()
    png = tmp_path / png_name
    _fail(capsys, ["compare", str(a), str(a), "--no-haptics", "--png", "--png-out", str(png)], "--png-out")
    assert a.read_bytes() == before
    assert png_name != "chart.jpg" or not png.exists()
