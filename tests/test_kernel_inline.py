"""Kernel options of solvers/kernels.py: ``inline=True`` helpers and ``refcount=False`` row loops
(issue 29) compute what their Python source computes, and the simulator's kernels built with
them agree with a plain-Python replay of the same formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solvers.chain import chain_axes, chain_tips
from solvers.kernels import kernel


@kernel(inline=True)
def _row_norm(x, r):
    s = 0.0
    for j in range(x.shape[1]):
        s += x[r, j] * x[r, j]
    return math.sqrt(s)


@kernel(refcount=False)
def _norm_rows(x, out):
    for r in range(x.shape[0]):
        out[r] = _row_norm(x, r)


@kernel()
def row_norms(x):
    out = np.empty(x.shape[0])
    _norm_rows(x, out)
    return out


def test_inline_and_refcount_free_kernels_compute_what_python_computes():
    x = np.random.default_rng(3).normal(size=(257, 5))
    got = row_norms(x)
    want = np.array([math.sqrt(sum(v * v for v in row)) for row in x.tolist()])
    assert np.array_equal(got, want)  # same operations in the same order: the same bits
    assert _row_norm.targetoptions == {"inline": "always"}
    assert row_norms.targetoptions == {}


def _fk_python(q, p0, B, s, L):
    """Index-finger FK written out in Python floats (the contract of solvers/chain.py, no arch)."""
    R = [list(map(float, row)) for row in B]
    p = [float(v) for v in p0]
    out = []
    for jn in range(3):
        ab = s * q[1] if jn == 0 else 0.0
        fl = q[0] if jn == 0 else q[jn + 1]
        if ab != 0.0:
            ca, sa = math.cos(ab), math.sin(ab)
            for i in range(3):
                R[i][0], R[i][2] = ca * R[i][0] - sa * R[i][2], sa * R[i][0] + ca * R[i][2]
        cf, sf = math.cos(fl), math.sin(fl)
        for i in range(3):
            R[i][1], R[i][2] = cf * R[i][1] + sf * R[i][2], -sf * R[i][1] + cf * R[i][2]
        a = list(p)
        p = [p[i] + L[jn] * R[i][2] for i in range(3)]
        out.append((a, list(p), [R[0][1], R[1][1], R[2][1]]))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_chain_kernels_with_inlined_fk_equal_the_formula_in_python(seed):
    rng = np.random.default_rng(seed)
    q = np.ascontiguousarray(rng.uniform(-0.5, 1.5, size=(64, 4)))
    B = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    B = np.ascontiguousarray(B * np.sign(np.linalg.det(B)))
    p0 = np.array([0.01, 0.08, 0.002])
    L = np.array([0.045, 0.025, 0.018])
    pron = np.zeros(3)
    a, b, y = chain_axes(q, p0, B, 1.0, L, False, pron, 3)
    centre, y2 = chain_tips(q, p0, B, 1.0, L, False, pron, 3)
    for c in range(len(q)):
        segs = _fk_python(q[c].tolist(), p0, B, 1.0, L.tolist())
        for jn, (sa, sb, _y) in enumerate(segs):
            assert a[c, jn].tolist() == sa and b[c, jn].tolist() == sb
        assert centre[c].tolist() == segs[-1][1] and y[c].tolist() == segs[-1][2] == y2[c].tolist()
