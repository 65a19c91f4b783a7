"""A write that finds no room (disk full, quota, file-size limit) is the same one sentence (issue 12)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grav_design.errors import GravError
from grav_design.io.atomic import atomic_path, atomic_write_bytes

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EFBIG])
def test_no_room_is_one_sentence_naming_the_file_and_keeps_the_old_file(tmp_path, code):
    dest = tmp_path / "out.grav.npz"
    dest.write_bytes(b"old")
    with pytest.raises(GravError) as err:
        with atomic_path(dest, suffix=".npz"):
            raise OSError(code, os.strerror(code))
    msg = str(err.value)
    assert msg.startswith(f"cannot write {dest}: the disk is full or a size limit was reached (")
    assert dest.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.grav.npz"]  # no temporary file left


@pytest.mark.skipif(not hasattr(os, "setrlimit") and sys.platform != "linux", reason="needs ulimit -f (RLIMIT_FSIZE)")
def test_ulimit_f_gives_the_disk_full_sentence_not_a_traceback(tmp_path):
    import resource

    from grav_design.grav import GraV

    n = 5000
    g = GraV(
        points=np.random.default_rng(0).normal(size=(n, 3)),
        cost=np.zeros(n),
        finger=np.zeros(n),
        element=np.zeros(n),
        joint_angles=np.random.default_rng(1).normal(size=(n, 21)),
        metadata={"wrist_pose": np.eye(4).tolist()},
    )
    src = g.save(tmp_path / "in.grav.npz")
    limit = 20_000  # bytes: the input is read, the scaled output (about 600 kB) cannot be written

    def low_limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from grav_design.cli import main; sys.exit(main())",
            "scale",
            str(src),
            "--factor",
            "1.1",
            "--out",
            str(tmp_path / "big.grav.npz"),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        preexec_fn=low_limit,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert (
        "cannot write" in proc.stderr and "the disk is full or a size limit was reached (file too large)" in proc.stderr
    )
    assert not (tmp_path / "big.grav.npz").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.grav.npz"]


def test_atomic_write_bytes_names_the_destination_not_the_temporary_file(tmp_path, monkeypatch):
    real_fsync = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(GravError, match=r"cannot write .*report\.html: the disk is full"):
        atomic_write_bytes(tmp_path / "report.html", b"x")
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert list(tmp_path.iterdir()) == []
