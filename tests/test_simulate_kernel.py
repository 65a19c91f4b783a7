"""The fast backend's prefix kernel against its per-configuration reference (issue 18 item 3).

The prefix kernel tests each segment but the last once per distinct prefix of the lattice and
combines; it must give the same validity, bit for bit, as the per-configuration kernel on every
lattice node (not only the flood fill's), on several hands, grasps, joint models and obstacles,
whatever the order and the batches in which the nodes arrive. Against the exact backend it is
checked on sampled configurations as tests/test_simulate_backends.py does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import grav_design.simulate.problem as problem
from grav_design.errors import GravError
from grav_design.grasp import grasp_from_template
from grav_design.hand import DEFAULT_PRESET, FINGERS, amputate, get_hand, with_side
from grav_design.objects import builtin_object
from grav_design.simulate import FingerProblem, Scene, simulate
from grav_design.simulate.blockers import as_blockers

HAND = get_hand(DEFAULT_PRESET)


def _lattice(p: FingerProblem) -> np.ndarray:
    axes = [np.arange(lo, hi + 1) for lo, hi in zip(p.lower, p.upper)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes)).astype(np.int64)


CASES = [
    # (object, template, hand, joint model, blockers)
    ("knife", "medium_wrap", HAND, None, ()),
    ("mug", None, HAND, "independent", ()),
    ("power_drill", None, HAND, None, ()),
    ("knife", "medium_wrap", with_side(HAND, "left"), None, ()),
    ("knife", None, amputate(amputate(HAND, "index", "PIP"), "thumb", "IP"), None, ()),
    ("mug", None, amputate(HAND, "middle", "DIP"), "independent", ()),
]


def _grasp(obj_name, template, hand):
    """The named template's grasp, or (None) the object's first template that works for the hand."""
    obj = builtin_object(obj_name)
    if template is not None:
        return grasp_from_template(hand, obj, template, allow_invalid=True)
    errors = []
    for frame in obj.frames.values():
        for t in frame.templates:
            try:
                return grasp_from_template(hand, obj, t, frame=frame.name, allow_invalid=True)
            except GravError as exc:
                errors.append(str(exc))
    pytest.fail(f"no template grasp works on {obj_name}: {errors[:2]}")


@pytest.mark.parametrize(
    "case", range(len(CASES)), ids=[f"{c[0]}-{c[2].side}-{c[3] or 'own'}-{len(c[4])}blk" for c in CASES]
)
def test_prefix_kernel_equals_per_configuration_on_every_lattice_node(case):
    obj_name, template, hand, jm, blockers = CASES[case]
    g = _grasp(obj_name, template, hand)
    rng = np.random.default_rng(case)
    compared = 0
    for f in FINGERS:
        if not any(hand.present[(f, s)] for s in problem.SEGMENTS[f]):
            continue
        ref_scene = Scene(g, as_blockers(blockers), 0.002, 0.0005)
        ref = FingerProblem(ref_scene, f, math.radians(10.0), joint_model=jm, fast_kernel="configuration")
        new = FingerProblem(Scene(g, as_blockers(blockers), 0.002, 0.0005), f, math.radians(10.0), joint_model=jm)
        assert new.fast_kernel == "prefix"
        k = _lattice(ref)
        want = ref.valid(k, "fast")
        # the nodes arrive in a random order and in uneven batches; the tables fill as they come
        order = rng.permutation(len(k))
        got = np.empty(len(k), dtype=bool)
        cuts = np.sort(rng.choice(np.arange(1, len(k)), size=min(7, len(k) - 1), replace=False))
        for part in np.split(order, cuts):
            got[part] = new.valid(k[part], "fast")
        np.testing.assert_array_equal(got, want, err_msg=f"{f}")
        assert 0 < want.sum() < len(want)  # both classes occur, so the comparison can fail
        if new.S > 1:
            assert new._prefix_tables is not None
            assert (new._prefix_tables["state"] >= -1).any()  # the tables were used
        compared += len(k)
    assert compared > 10_000


@pytest.mark.parametrize("obj_name", ["knife", "mug"])
def test_simulate_prefix_and_reference_give_the_same_grav_bit_for_bit(obj_name):
    g = _grasp(obj_name, None, HAND)
    a = simulate(g, fingers=FINGERS, step_deg=7.5, fast_kernel="configuration")
    b = simulate(g, fingers=FINGERS, step_deg=7.5)
    assert len(a) > 1000
    assert a.points.tobytes() == b.points.tobytes()
    assert a.joint_angles.tobytes() == b.joint_angles.tobytes()
    assert a.cost.tobytes() == b.cost.tobytes()
    for f in FINGERS:
        for key in ("configurations_evaluated", "configurations_reachable", "points"):
            assert a.metadata["fingers"][f][key] == b.metadata["fingers"][f][key]


@pytest.mark.parametrize("obj_name", ["knife", "mug"])
def test_threads_give_the_same_grav_bit_for_bit_as_one_thread(obj_name, monkeypatch):
    """Fingers side by side and large kernel calls cut into ranges (solvers/parallel.py): the
    same GraV as the serial run, with batches small enough that every call is cut."""
    import solvers.fastcheck as fc

    monkeypatch.setattr(fc, "PARALLEL_MIN_BATCH", 8)
    g = _grasp(obj_name, None, HAND)
    one = simulate(g, fingers=FINGERS, step_deg=7.5, threads=1)
    for n in (2, 3):
        progress: list[tuple[int, int]] = []
        many = simulate(
            g, fingers=FINGERS, step_deg=7.5, threads=n, progress=lambda d, t, out=progress: out.append((d, t))
        )
        assert len(one) > 1000
        for name in ("points", "joint_angles", "cost", "finger", "element"):
            assert getattr(one, name).tobytes() == getattr(many, name).tobytes(), name
        for f in FINGERS:
            for key in ("configurations_evaluated", "configurations_reachable", "points"):
                assert one.metadata["fingers"][f][key] == many.metadata["fingers"][f][key]
        done = [d for d, _ in progress]
        assert done == sorted(done) and done[-1] == progress[-1][1]  # progress from threads stays monotonic


def test_a_bad_thread_count_is_refused():
    g = _grasp("knife", None, HAND)
    with pytest.raises(ValueError, match="thread count"):
        simulate(g, fingers="index", step_deg=15, threads=0)


def test_free_hand_obstruct_blocker_and_no_other_fingers_blocking():
    g = grasp_from_template(HAND, builtin_object("knife"), "medium_wrap", allow_invalid=True)
    from types import SimpleNamespace

    free = SimpleNamespace(
        hand=HAND,
        object=None,
        wrist_pose=np.eye(4),
        angles=np.zeros(21),
        free_fingers=FINGERS,
        roles={f: "free" for f in FINGERS},
        template=None,
    )
    wall = as_blockers(["obstruct:box:-150,-60,0,150,-40,250"])  # 40 mm in front of the palm
    for grasp, blk, kw in ((free, [], {}), (free, wall, {}), (g, [], {"other_fingers_block": False})):
        for f in ("thumb", "index"):
            ref = FingerProblem(
                Scene(grasp, blk, 0.002, 0.0005), f, math.radians(10.0), fast_kernel="configuration", **kw
            )
            new = FingerProblem(Scene(grasp, blk, 0.002, 0.0005), f, math.radians(10.0), **kw)
            k = _lattice(ref)
            np.testing.assert_array_equal(new.valid(k, "fast"), ref.valid(k, "fast"))


def test_near_contacts_are_settled_per_prefix_like_the_reference():
    """The knife's thumb has segments within the exact-settlement margin: both kernels send
    some to the exact test, and the answers agree node for node."""
    g = grasp_from_template(HAND, builtin_object("knife"), "medium_wrap", allow_invalid=True)
    calls = {"configuration": 0, "prefix": 0}
    for kernel in ("configuration", "prefix"):
        p = FingerProblem(Scene(g, [], 0.002, 0.0005), "thumb", math.radians(5.0), fast_kernel=kernel)
        orig = p._settle_hits

        def counting(s, a, b, orig=orig, kernel=kernel):
            calls[kernel] += len(a)
            return orig(s, a, b)

        p._settle_hits = counting
        res = p.flood("fast")
        calls[kernel + "_valid"] = res.valid.tobytes()
    assert calls["configuration"] > 0 and calls["prefix"] > 0
    assert calls["prefix"] < calls["configuration"]  # once per prefix instead of once per configuration
    assert calls["configuration_valid"] == calls["prefix_valid"]


def test_tables_too_large_fall_back_to_the_reference(monkeypatch):
    g = grasp_from_template(HAND, builtin_object("knife"), "medium_wrap", allow_invalid=True)
    want = simulate(g, fingers=("index", "thumb"), step_deg=10.0, fast_kernel="configuration")
    monkeypatch.setattr(problem, "PREFIX_TABLE_MAX_BYTES", 0)
    p = FingerProblem(Scene(g, [], 0.002, 0.0005), "index", math.radians(10.0))
    assert p._prefix_tables is None
    got = simulate(g, fingers=("index", "thumb"), step_deg=10.0)
    assert got.points.tobytes() == want.points.tobytes()


def test_prefix_kernel_agrees_with_the_exact_backend_on_samples():
    from tests.test_simulate_backends import _agreement, compare

    for hand in (with_side(HAND, "left"), amputate(HAND, "index", "PIP")):
        g = grasp_from_template(hand, builtin_object("knife"), "index_finger_extension", allow_invalid=True)
        stats = compare(g, np.random.default_rng(3))
        share, n = _agreement(stats)
        assert n >= 300 and share >= 0.99, stats


def test_unknown_kernel_is_refused():
    g = grasp_from_template(HAND, builtin_object("knife"), "medium_wrap", allow_invalid=True)
    with pytest.raises(GravError, match="fast kernel"):
        simulate(g, fast_kernel="fastest")
