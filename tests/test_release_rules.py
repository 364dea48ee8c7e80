"""The release's morphology rules (SPEC sections 2 and 8), each pinned by a case derived by hand.

Every expected value below comes from the SPEC's arithmetic, written out in the comments, not
from running the code. Bodies are small and written by hand; the statistical tests use a few
hundred draws with tolerances of 4.5 binomial standard deviations, and each is sized so that the
plausible wrong rule (named next to it) lies well outside the tolerance.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from bodies import lifo_order_ok

from tame_warp import scene
from tame_warp.morphology import (
    Joint,
    Morphology,
    MorphologyError,
    Node,
    check_ranges,
    first_violation,
    is_valid,
    limb_is_valid,
    mutate,
    mutate_tracked,
    reacher,
    sample,
    validity,
)
from tame_warp.morphology._work import _CHUNK, Work, grow_limb
from tame_warp.morphology.mutation import mutation_pass
from tame_warp.morphology.tree import ARM_BASE_EXTENT, ARM_BASE_RADIUS
from tame_warp.scenarios import load_scenario


def body(scenario: str, spec) -> Morphology:
    """Hand-made body from (parent, extent, radius, attachment, joint type or None, limit, gear)."""
    return Morphology(
        scenario,
        [
            Node(p, np.array(e, dtype=np.float64), r, a, None if t is None else Joint(t, lim, g))
            for p, e, r, a, t, lim, g in spec
        ],
    )


ROOT = (-1, (0.75, 0.0, 0.0), 0.05, 0.0, None, 0, 0)  # (0,0,0) -> (0.75,0,0), radius 0.05


def limb(parent, extent, radius=0.05, attachment=1.0, gear=60):
    return (parent, extent, radius, attachment, "hinge_y", 40.0, gear)


def binomial_ok(successes: int, trials: int, p: float, z: float = 4.5) -> bool:
    return abs(successes - trials * p) <= z * math.sqrt(trials * p * (1 - p))


def in_order(b: Morphology) -> bool:
    """The release's incremental check with the body built in listing order (sampling, growth)."""
    w = Work.from_body(b)
    return validity.placed_in_order_ok(w.geoms(), w.parent)


def last_placeable(b: Morphology) -> bool:
    """May the last node of `b` be added to the rest (`validity.new_limb_ok`, used by sampling)?"""
    w = Work.from_body(b)
    g = w.geoms()
    return validity.new_limb_ok(g[:-1], w.parent[-1], g[-1])


# ---- (a) validity verdicts ------------------------------------------------------------------------


def folded(angle_deg: float, attachment: float) -> Morphology:
    a = math.radians(angle_deg)
    return body("2d", [ROOT, limb(0, (0.5 * math.cos(a), 0.0, 0.5 * math.sin(a)), attachment=attachment)])


@pytest.mark.parametrize(
    "angle,attachment,valid",
    [
        # At the parent's END (attachment 1), r = 0.05 for both: the child's checked part starts
        # 1.4 r = 0.07 along it, at (0.75 + 0.07 cos a, 0, 0.07 sin a). For a > 90 that point lies
        # over the parent, 0.07 sin a from its centre line, and the child only rises from there.
        # Invalid iff 0.07 sin a < 0.05 iff sin a < 1/1.4 = 0.71429 iff a > 180 - 45.58 = 134.42.
        (134.0, 1.0, True),  # 0.07 sin 46 deg = 0.07 * 0.71934 = 0.050354 >= 0.05
        (135.0, 1.0, False),  # 0.07 sin 45 deg = 0.07 * 0.70711 = 0.049497 < 0.05
        (180.0, 1.0, False),  # folded flat onto the parent: distance 0
        # for a <= 90 the nearest parent point is its end (0.75, 0, 0), 0.07 > 0.05 away
        (90.0, 1.0, True),
        (45.0, 1.0, True),
        (0.0, 1.0, True),  # straight on
        # in the MIDDLE (attachment 0.5) the parent lies on both sides: invalid iff sin a < 1/1.4,
        # i.e. a < 45.58 or a > 134.42
        (46.0, 0.5, True),  # 0.07 sin 46 = 0.050354
        (45.0, 0.5, False),  # 0.07 sin 45 = 0.049497
        (134.0, 0.5, True),
        (135.0, 0.5, False),
    ],
)
def test_child_folding_back_on_its_parent(angle, attachment, valid):
    b = folded(angle, attachment)
    assert is_valid(b) is valid
    assert limb_is_valid(b, 1) is valid  # the numpy placement/redraw check
    assert last_placeable(b) is valid  # the float check sampling uses
    assert validity.first_crossing(b) is None  # a parent-child pair is never a crossing


def test_fold_message_names_child_distance_and_parent():
    # 135 deg at the end: 0.07 sin 45 deg = 0.049497 -> "0.0495"
    msg = first_violation(folded(135.0, 1.0))
    assert msg.startswith("node 1: limb comes within 0.0495 of node 0's centre line, closer than its radius 0.0500"), (
        msg
    )
    assert "\n" not in msg


# Two siblings standing up from the root, 0.5 long, 0.06 apart (attachments 0.2 and 0.28 of the
# 0.75 root: x = 0.15 and x = 0.21):
#   A: attachment 0.2, radius 0.07 -> its checked part starts 1.4 * 0.07 = 0.098 up, 0.098 > 0.07
#      from the root; it comes 0.06 < 0.07 from B's centre line: A's part HITS B.
#   B: attachment 0.28, radius 0.04 -> checked from 0.056 up (0.056 > 0.04 from the root); it
#      comes 0.06 > 0.04 from A's centre line: B's part MISSES A.
#   centre lines 0.06 >= 1e-6 apart: no crossing.
A = limb(0, (0.0, 0.0, 0.5), radius=0.07, attachment=0.2)
B = limb(0, (0.0, 0.0, 0.5), radius=0.04, attachment=0.28)
B_WIDE = limb(0, (0.0, 0.0, 0.5), radius=0.07, attachment=0.28)  # like A: hits A too


def test_one_sided_order():
    a_first = body("2d", [ROOT, A, B])
    b_first = body("2d", [ROOT, B, A])
    # placing B after A checks only B's part (misses A): accepted; A is never checked against B
    assert last_placeable(a_first) and in_order(a_first)
    # placing A after B checks A's part, which hits B: refused
    assert not last_placeable(b_first) and not in_order(b_first)
    # a finished body is checked order-free: a pair fails only if it fails both ways, so both
    # listings pass (the first is what the sampler would build)
    assert is_valid(a_first) and is_valid(b_first) and first_violation(b_first) is None
    # a redraw (mutation) checks the redrawn node against every limb but its own children
    assert not limb_is_valid(a_first, 1) and limb_is_valid(a_first, 2)
    w = Work.from_body(a_first)
    assert not validity.redrawn_limb_ok(w.geoms(), w.parent, 1) and validity.redrawn_limb_ok(w.geoms(), w.parent, 2)
    # both wide: 0.06 < 0.07 either way: no order accepts it
    wide = body("2d", [ROOT, A, B_WIDE])
    assert not is_valid(wide) and not in_order(wide)
    assert first_violation(wide).startswith("node 1: limb comes within 0.0600 of node 2's centre line")


class ScriptedRng:
    """Stands in for np.random.Generator in `grow_limb`: the candidate limbs come from `rows`
    (per row u: x = -0.75 + 1.5 u0, z = -0.75 + 1.5 u2, radius = 0.04 + 0.03 u3, attachment u4
    in 2d); every other draw is 0.5."""

    def __init__(self, rows):
        self.rows = [list(r) for r in rows]

    def random(self, size=None):
        if size == (_CHUNK, 5):
            out = np.full(size, 0.5)
            for k, r in enumerate(self.rows[:_CHUNK]):
                out[k] = r
            out[len(self.rows[:_CHUNK]) :] = self.rows[-1]
            return out
        return np.full(size, 0.5) if size is not None else 0.5


def test_growth_uses_the_one_sided_rule():
    m = load_scenario("2d").morphology
    up = 1.25 / 1.5  # z = -0.75 + 1.5 * (1.25 / 1.5) = 0.5
    cand_a = [0.5, 0.5, up, 1.0, 0.2]  # x 0, z 0.5, radius 0.07, attachment 0.2 (= A)
    cand_b = [0.5, 0.5, up, 0.0, 0.28]  # radius 0.04, attachment 0.28 (= B)
    cand_down = [0.5, 0.5, 0.25 / 1.5, 0.0, 0.9]  # (0, 0, -0.5) at attachment 0.9: clear of all
    # with B placed, a candidate A (its part hits B) is refused; the next candidate is taken
    geoms = Work.from_body(body("2d", [ROOT, B])).geoms()
    got = grow_limb(m, ScriptedRng([cand_a, cand_down]), geoms, 0, 10)
    assert got is not None and got[3] == 0.9 and got[1][2] == pytest.approx(-0.5)
    # with A placed, a candidate B (its part misses A) is taken at once (A's part is not checked)
    geoms = Work.from_body(body("2d", [ROOT, A])).geoms()
    got = grow_limb(m, ScriptedRng([cand_b, cand_down]), geoms, 0, 10)
    assert got is not None and got[3] == 0.28 and got[2] == pytest.approx(0.04)


@pytest.mark.parametrize(
    "length,valid",
    [
        # r = 0.05, 1.4 r = 0.07 > L: the ignored prefix is L - 1e-5, so only the last 1e-5 of
        # the limb is checked: standing straight up from the root's middle, that part is
        # L - 1e-5 .. L above the root's centre line. Invalid iff L - 1e-5 < 0.05.
        (0.06, True),  # 0.05999 >= 0.05
        (0.05005, True),  # 0.05004 >= 0.05 (an ignored prefix of L - 1e-4 would give 0.04995: refused)
        (0.050005, False),  # 0.049995 < 0.05, though the end point, 0.050005 up, is outside r
        (0.04, False),  # 0.03999
        (0.5, True),  # long limb: 1.4 r = 0.07 ignored, checked part from 0.07 up
    ],
)
def test_short_limb_trim_is_length_minus_1e5(length, valid):
    b = body("2d", [ROOT, limb(0, (0.0, 0.0, length), attachment=0.5)])
    assert is_valid(b) is valid and last_placeable(b) is valid


def test_trim_fractions():
    # r = 0.05: L = 0.5 -> 0.07 / 0.5 = 0.14; L = 0.06 -> (0.06 - 1e-5) / 0.06 = 0.99983333
    fr = validity.trim_fractions(np.array([[0.5, 0, 0], [0, 0, 0.06], [0, 0, 0]]), np.array([0.05, 0.05, 0.05]))
    np.testing.assert_allclose(fr, [0.14, 0.99983333333, 0.0], rtol=1e-10)
    g = validity.limb_geom(0.0, 0.0, 0.0, 0.0, 0.0, 0.06, 0.05)  # the float form: checked start
    assert g[8] == pytest.approx(0.05999, abs=1e-15)


def test_siblings_at_one_point_are_accepted():
    # A up (0,0,0.4) and B down (0,0,-0.4), both at the root's end (0.75, 0, 0). The release's rule
    # passes: each one's checked part starts 0.07 from (0.75,0,0), 0.07 > 0.05 from the root and
    # the other sibling. The centre lines share the point (0.75,0,0): they touch, and the release
    # accepts that (SPEC 2; the Decision that refused it is withdrawn). first_crossing finds it.
    up, down = limb(0, (0.0, 0.0, 0.4)), limb(0, (0.0, 0.0, -0.4))
    same = body("2d", [ROOT, up, down])
    assert is_valid(same) and last_placeable(same) and first_violation(same) is None
    check_ranges(same, load_scenario("2d"))
    msg = validity.first_crossing(same)
    assert msg.startswith("node 1: its centre line touches node 2's (distance 0.00e+00 < 1e-06)"), msg
    # B moved to attachment 1 - 2e-6: its start, 0.75 * 2e-6 = 1.5e-6 >= 1e-6 from A's: no touch
    apart = body("2d", [ROOT, up, limb(0, (0.0, 0.0, -0.4), attachment=1 - 2e-6)])
    assert is_valid(apart) and validity.first_crossing(apart) is None


def test_parent_child_is_never_a_crossing_but_a_grandchild_is():
    # a child starts ON its parent's centre line (distance 0) and is valid
    b = folded(90.0, 0.5)
    assert validity.first_crossing(b) is None and is_valid(b)
    assert validity.collision_mask([-1, 0, 1]).tolist() == [
        [False, False, True],  # 0-1 and 1-2 are parent-child; 0-2 collide
        [False, False, False],
        [True, False, False],
    ]
    # node 1 up 0.3 from the root's end, node 2 from (0.75, 0, 0.3) by (-0.5, 0, -0.3) ends at
    # (0.25, 0, 0), on the root's centre line: the grandparent pair is a crossing
    g = body("2d", [ROOT, limb(0, (0.0, 0.0, 0.3)), limb(1, (-0.5, 0.0, -0.3))])
    assert validity.first_crossing(g).startswith("node 0: its centre line touches node 2's")


def test_redraw_checks_the_node_not_its_subtree_nor_a_root():
    # P up 0.3 from the root's middle; its child K from (0.375, 0, 0.3) by (-0.3, 0, -0.28) ends at
    # (0.075, 0, 0.02), 0.02 < 0.05 above the root: K's part hits the root (and the root's part,
    # from x = 0.07 on, hits K: no order accepts it).
    b = body("2d", [ROOT, limb(0, (0.0, 0.0, 0.3), attachment=0.5), limb(1, (-0.3, 0.0, -0.28))])
    assert not is_valid(b)
    w = Work.from_body(b)
    g, par = w.geoms(), w.parent
    # a redraw of P checks P only (perpendicular, checked from 0.07 up; its child K is skipped)
    assert validity.redrawn_limb_ok(g, par, 1) and limb_is_valid(b, 1)
    assert not validity.redrawn_limb_ok(g, par, 2) and not limb_is_valid(b, 2)
    # a redrawn root is not checked, though its part comes 0.02 from K
    assert validity.redrawn_limb_ok(g, par, 0) and limb_is_valid(b, 0)
    # nor is the moved subtree: K ending ON the root (by (-0.3, 0, -0.3) to (0.075, 0, 0)), centre
    # lines touching, still lets a redraw of P through (the release re-checks nothing else)
    b2 = body("2d", [ROOT, limb(0, (0.0, 0.0, 0.3), attachment=0.5), limb(1, (-0.3, 0.0, -0.3))])
    w2 = Work.from_body(b2)
    assert validity.first_crossing(b2) is not None
    assert validity.redrawn_limb_ok(w2.geoms(), w2.parent, 1) and limb_is_valid(b2, 1)


# ---- (b) sampling ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["2d", "3d"])
def test_sampled_trees(name):
    sc = load_scenario(name)
    rng = np.random.default_rng(21)
    bodies = [sample(sc, rng) for _ in range(300)]
    sizes = [b.num_nodes for b in bodies]
    # >= 3 joints (redrawn until) and at most 10 nodes: 4-10, both ends common (10 is ~half:
    # the offspring mean 3 * 0.3 = 0.9 is close to critical)
    assert min(sizes) == 4 and max(sizes) == 10
    most = 0
    for b in bodies:
        kids = np.bincount([n.parent for n in b.nodes[1:]], minlength=b.num_nodes)
        most = max(most, int(kids.max()))
        assert kids.max() <= 3  # 3 trials per node
        assert lifo_order_ok([n.parent for n in b.nodes])
        assert in_order(b)  # every limb passed the release's rule when it was placed
    # P(a given node has 3 children) = 0.3^3 = 0.027: over ~2000 nodes they occur
    assert most == 3


def test_child_prob_1_shows_the_lifo_order(monkeypatch):
    # child_prob 1 and every trial growing a limb: the root's 3 trials give nodes 1, 2, 3; node 3
    # (pushed last) is popped next and gets 4, 5, 6; then node 6 gets 7, 8, 9: 10 nodes, stop.
    # (Breadth-first would give parents 0 0 0 1 1 1 2 2 2; recursive depth-first 0 1 2 ...)
    from tame_warp.morphology import sampling

    want = [-1, 0, 0, 0, 3, 3, 3, 6, 6, 6]
    sc = load_scenario("3d", ["morphology.child_prob=1.0"])
    for seed in range(10):  # real limbs: in 3d a valid one is always found
        assert [n.parent for n in sample(sc, np.random.default_rng(seed)).nodes] == want
    sc = load_scenario("2d", ["morphology.child_prob=1.0"])
    real = sampling.grow_limb
    calls = []

    def grow(m, rng, geoms, parent, retries):  # any trial grows (a planar body can run out of room)
        calls.append(parent)
        got = real(m, rng, geoms, parent, retries)
        return (
            got
            if got is not None
            else (validity.limb_geom(0, 0, 0, 0.1, 0, 0, 0.05), (0.1, 0.0, 0.0), 0.05, 0.5, "hinge_y", 40.0, 60.0)
        )

    monkeypatch.setattr(sampling, "grow_limb", grow)
    for seed in range(10):
        calls.clear()
        assert [n.parent for n in sample(sc, np.random.default_rng(seed)).nodes] == want
        assert calls == want[1:]  # the trials, in order


@pytest.mark.parametrize("name", ["reach", "push"])
def test_sampled_arms(name):
    sc = load_scenario(name)
    rng = np.random.default_rng(22)
    n = 400
    bodies = [sample(sc, rng) for _ in range(n)]
    # node count randint(3, 6) inclusive, base included: each of 3, 4, 5, 6 with p = 1/4
    # (400 draws: 100 +- 39). Counting links instead (3-6 links) would give sizes 4-7.
    counts = np.bincount([b.num_nodes for b in bodies], minlength=8)
    assert counts[:3].sum() == 0 and counts[7:].sum() == 0
    for size in range(3, 7):
        assert binomial_ok(int(counts[size]), n, 0.25), counts
    xs, gears = [], []
    for b in bodies:
        base = b.nodes[0]
        assert base.extent.tolist() == [0.001, 0.0, 0.0] and base.radius == 0.0699 and base.joint is None
        for i, node in enumerate(b.nodes[1:], start=1):
            assert node.parent == i - 1 and node.attachment == 1.0 and node.joint.type == "hinge_z"
            assert 0.0 < node.extent[0] <= 0.75 and node.extent[1] == node.extent[2] == 0.0  # straight, +x
            xs.append(node.extent[0])
            gears.append(node.joint.gear)
        check_ranges(b, sc)
    # no minimum limb length (the old rule had 0.1): x = |U(-0.75, 0.75)| < 0.1 has p = 0.13,
    # less the links too short to clear the base / their grandparent
    assert np.mean(np.array(xs) < 0.1) > 0.03
    # gears int(U(70, 80)): integers 70..79, each about 140 times
    assert set(gears) == set(float(g) for g in range(70, 80))


@pytest.mark.parametrize("name,lo,hi", [("2d", 50, 89), ("3d", 50, 99), ("cheetah", 50, 109)])
def test_sampled_gears_are_integers_over_the_whole_range(name, lo, hi):
    # int(U(lo, hi + 1)): every integer lo..hi, none outside (300 bodies x 3-9 joints: each of
    # the 40-60 values is expected >= 25 times)
    sc = load_scenario(name)
    rng = np.random.default_rng(23)
    gears = [n.joint.gear for _ in range(300) for n in sample(sc, rng).nodes if n.joint is not None]
    assert set(gears) == set(float(g) for g in range(lo, hi + 1))


def test_root_children_hinge_about_world_axes():
    # 3d: root along z; child 1 along y at the root's end (hinge_y); grandchild 2 (hinge_z) on 1.
    # The root's children use the identity basis: hinge_y = world y (0, 1, 0), though child 1
    # lies along y itself. Deeper nodes use their parent's frame (SPEC 2): for the parent extent
    # (0, 0.4, 0), e_y >= 0 so s = +1, z = (0, -0, 0.4) / 0.4 = (0, 0, 1) and y = z x x = (-1, 0, 0).
    b = body(
        "3d",
        [
            (-1, (0.0, 0.0, 0.5), 0.05, 0.0, None, 0, 0),
            (0, (0.0, 0.4, 0.0), 0.05, 1.0, "hinge_y", 40, 60),
            (1, (0.0, 0.0, 0.3), 0.05, 1.0, "hinge_z", 40, 60),
            (0, (0.3, 0.0, 0.0), 0.05, 0.5, "hinge_z", 40, 60),
            (1, (0.3, 0.0, 0.0), 0.05, 0.5, "hinge_y", 40, 60),
        ],
    )
    frame = load_scenario("3d").morphology.hinge_frame
    assert frame == "parent_limb"
    assert b.joint_axis(1, frame).tolist() == [0.0, 1.0, 0.0]
    assert b.joint_axis(2, frame).tolist() == [0.0, 0.0, 1.0]
    # a root child hinge_z is world z, parallel to the root limb (the release does this)
    assert b.joint_axis(3, frame).tolist() == [0.0, 0.0, 1.0]
    assert b.joint_axis(4, frame).tolist() == [-1.0, 0.0, 0.0]


# The release's 3d frame (SPEC 2), worked out by hand for a parent limb along e: rows
# x = e / |e|, z = (0, -s e_z, s e_y) / sqrt(e_y^2 + e_z^2) with s = sign(e_y) (+1 at 0), y = z x x;
# along world +-x, z = (0, 0, 1).
FRAMES_3D = [
    ((0.4, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),  # +x: z = (0,0,1), y = (0,0,1) x (1,0,0)
    ((-0.4, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),  # -x: y = (0,0,1) x (-1,0,0)
    ((0.0, 0.4, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),  # +y: s = +1, z = (0,0,1)
    ((0.0, -0.4, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),  # -y: s = -1, z = (0, 0, -1 * -0.4) / 0.4
    ((0.0, 0.0, 0.4), (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)),  # +z: s = +1, z = (0, -0.4, 0) / 0.4
    ((0.0, 0.0, -0.4), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # -z: z = (0, 0.4, 0) / 0.4
    # in the x-z plane: x = (0.6, 0, -0.8), z = (0, 0.4, 0) / 0.4 = (0, 1, 0), y = z x x = (-0.8, 0, -0.6)
    ((0.3, 0.0, -0.4), (-0.8, 0.0, -0.6), (0.0, 1.0, 0.0)),
    # general, e_y < 0: s = -1, z = (0, 0.5, 0.3) / sqrt(0.34); y = z x x with x = e / sqrt(0.38)
    (
        (0.2, -0.3, 0.5),
        (0.34 / (0.34 * 0.38) ** 0.5, 0.06 / (0.34 * 0.38) ** 0.5, -0.1 / (0.34 * 0.38) ** 0.5),
        (0.0, 0.5 / 0.34**0.5, 0.3 / 0.34**0.5),
    ),
]


@pytest.mark.parametrize("extent,want_y,want_z", FRAMES_3D)
def test_3d_hinges_turn_about_the_release_frame(extent, want_y, want_z):
    # a grandchild's hinge_y / hinge_z on a 3d parent limb along `extent` are that frame's rows y / z,
    # in the compiled model too (no body frame is rotated, so a joint's axis is its world axis)
    b = body(
        "3d",
        [
            (-1, (0.0, 0.0, -0.5), 0.05, 0.0, None, 0, 0),
            (0, extent, 0.05, 1.0, "hinge_y", 40, 60),
            (1, (0.0, 0.3, 0.0), 0.05, 1.0, "hinge_y", 40, 60),
            (1, (0.0, -0.3, 0.0), 0.05, 1.0, "hinge_z", 40, 60),
        ],
    )
    np.testing.assert_allclose(b.joint_axis(2, "parent_limb"), want_y, atol=1e-15)
    np.testing.assert_allclose(b.joint_axis(3, "parent_limb"), want_z, atol=1e-15)
    m = scene.body_model(b, load_scenario("3d")).model
    axes = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j): m.jnt_axis[j] for j in range(m.njnt)}
    np.testing.assert_allclose(axes["s0_j2"], want_y, atol=1e-12)
    np.testing.assert_allclose(axes["s0_j3"], want_z, atol=1e-12)


def test_2d_and_arm_hinges_ignore_the_3d_frame():
    # 2d hinges are world y at every depth, arms' world z (SPEC 2), whatever the parent's extent
    b2 = body("2d", [ROOT, limb(0, (0.3, 0.0, -0.4)), limb(1, (0.2, 0.0, 0.3))])
    assert {load_scenario(n).morphology.hinge_frame for n in ("2d", "cheetah", "reach", "push")} == {"world"}
    assert b2.joint_axis(2, "world").tolist() == [0.0, 1.0, 0.0]
    arm = body(
        "reach",
        [
            (-1, (0.001, 0.0, 0.0), 0.0699, 0.0, None, 0, 0),
            (0, (0.4, 0.0, 0.0), 0.05, 1.0, "hinge_z", 120, 75),
            (1, (0.3, 0.0, 0.0), 0.05, 1.0, "hinge_z", 120, 75),
        ],
    )
    assert arm.joint_axis(2, "world").tolist() == [0.0, 0.0, 1.0]


# ---- (c) mutation ---------------------------------------------------------------------------------


def override(name, **kw):
    return load_scenario(name, [f"mutation.{k}={v}" for k, v in kw.items()])


def arm(links: int, name: str = "reach") -> Morphology:
    """The base plus `links` links of 0.3 m along x (radius 0.05)."""
    spec = [(-1, ARM_BASE_EXTENT, ARM_BASE_RADIUS, 0.0, None, 0, 0)]
    spec += [(i, (0.3, 0.0, 0.0), 0.05, 1.0, "hinge_z", 120.0, 75) for i in range(links)]
    return body(name, spec)


def test_arm_base_never_changes():
    base = {"parent": -1, "extent": [0.001, 0.0, 0.0], "radius": 0.0699, "attachment": 0.0, "joint": None}
    for sc in (load_scenario("reach"), override("push", node_prob=1.0, geometry_prob=1.0, joint_prob=1.0)):
        rng = np.random.default_rng(24)
        for _ in range(60):
            cur = sample(sc, rng)
            for _ in range(4):
                cur = mutate(cur, sc, rng)
                assert cur.to_dict()["nodes"][0] == base
                check_ranges(cur, sc)


# 0 has children 1, 2, 3 (down at attachments 0, 0.5, 1); 3 has children 4 (at its end) and 5
# (at its middle), both along +x: leaves 1, 2, 4, 5.
SIX = [
    ROOT,
    limb(0, (0, 0, -0.4), attachment=0.0),
    limb(0, (0, 0, -0.4), attachment=0.5),
    limb(0, (0, 0, -0.4)),
    limb(3, (0.3, 0, 0)),
    limb(3, (0.3, 0, 0), attachment=0.5),
]


def test_leaves_are_removed_only_while_size_is_above_3():
    # every leaf goes (prob 1), in index order, while size > 3: 1 (6 -> 5), 2 (-> 4), 4 (-> 3),
    # then size 3 keeps leaf 5. Left: nodes 0, 3, 5 re-indexed 0, 1, 2. min_joints (3) plays no
    # part in mutation: 2 joints remain.
    sc = override("2d", node_prob=0.0, leaf_remove_prob=1.0, grow_prob=0.0)
    b = body("2d", SIX)
    check_ranges(b, sc)
    for seed in range(5):
        child, origin = mutate_tracked(b, sc, np.random.default_rng(seed))
        assert [n.parent for n in child.nodes] == [-1, 0, 1] and origin == [0, 3, 5]
        assert child.num_joints == 2
        for i, o in enumerate(origin):  # the kept nodes are the originals
            assert np.array_equal(child.nodes[i].extent, b.nodes[o].extent)
    # an arm: the tip goes (4 > 3 nodes), then the 3-node chain grows with 1 - 0.8^3 = 0.488
    # (n counted after the removal; with n = 4 before it, 0.590). 800 draws: 390 +- 64.
    sc = override("reach", node_prob=0.0, leaf_remove_prob=1.0)
    rng = np.random.default_rng(25)
    grown = 0
    for _ in range(800):
        child, origin = mutate_tracked(arm(3), sc, rng)
        assert origin in ([0, 1, 2], [0, 1, 2, -1])
        grown += child.num_nodes == 4
    assert binomial_ok(grown, 800, 1 - 0.8**3), grown / 800
    assert not binomial_ok(grown, 800, 1 - 0.8**4)


# 0 has children 1, 2, 3 (3 children, from sampling); 3 has child 4 (1 child); 1, 2, 4 none.
GROW = [
    ROOT,
    limb(0, (0, 0, -0.4), attachment=0.0),
    limb(0, (0, 0, -0.4), attachment=0.5),
    limb(0, (0, 0, -0.4)),
    limb(3, (0.3, 0, 0)),
]


@pytest.mark.parametrize("max_children,parents", [(2, [1, 2, 3, 4]), (3, [1, 2, 3, 4]), (4, [0, 1, 2, 3, 4])])
def test_growth_only_at_nodes_with_fewer_children_and_at_the_visited_node(max_children, parents):
    # grow_prob 1: every node with < grow_max_children children grows one limb, attached to it
    # (Decision), visited in index order, appended. grow_max_children 2 (the SPEC): nodes 1, 2,
    # 3 (1 child), 4; never the root (3 children). 3: the same (3 is not < 3). 4: the root too
    # (5 + 5 = 10 nodes, the cap).
    sc = override("2d", node_prob=0.0, leaf_remove_prob=0.0, grow_prob=1.0, grow_max_children=max_children)
    b = body("2d", GROW)
    for seed in range(5):
        child, origin = mutate_tracked(b, sc, np.random.default_rng(seed))
        assert [n.parent for n in child.nodes[5:]] == parents
        assert origin == [0, 1, 2, 3, 4] + [-1] * len(parents)
        assert child.to_dict()["nodes"][:5] == b.to_dict()["nodes"]
        assert in_order(child)  # each grown limb passed the release's rule against all before it
        if max_children <= 3:  # 4 root children exceed the scenario's max_children (3)
            check_ranges(child, sc)


def test_arm_tip_growth_rate():
    # the tip grows with 1 - 0.8^n, n = nodes counting the base, while n < 6, one link at most:
    # n = 3: 0.488, 4: 0.5904, 5: 0.67232, 6: 0. 500 passes each (node_prob 1 makes every pass
    # count; nothing else changes, nothing is removed): +- 0.10 at 4.5 sd per n. Counting links
    # (1 - 0.8^(n-1): 0.36, 0.488, 0.59) is refused by the pooled test (0.584 vs 0.480, 7 sd).
    sc = override("reach", node_prob=1.0, geometry_prob=0.0, joint_prob=0.0, leaf_remove_prob=0.0)
    rng = np.random.default_rng(26)
    total = hits = 0
    expect = 0.0
    for n in (3, 4, 5, 6):
        grown = 0
        for _ in range(500):
            w = Work.from_body(arm(n - 1))
            assert mutation_pass(w, sc, rng)
            assert w.n in (n, n + 1)
            if w.n == n + 1:
                grown += 1
                assert w.parent[-1] == n - 1 and w.att[-1] == 1.0 and w.jtype[-1] == "hinge_z" and w.ext[-1][0] > 0
        p = 1 - 0.8**n if n < 6 else 0.0
        if n < 6:
            assert binomial_ok(grown, 500, p), (n, grown)
            total, hits, expect = total + 500, hits + grown, expect + 500 * p
        else:
            assert grown == 0
    sd = math.sqrt(sum(500 * p * (1 - p) for p in (0.488, 0.5904, 0.67232)))
    assert abs(hits - expect) <= 4.5 * sd
    wrong = 500 * (0.36 + 0.488 + 0.5904)
    assert abs(hits - wrong) > 4.5 * sd


class JointRng:
    """For `mutation_pass` with geometry_prob = leaf_remove_prob = grow_prob = 0: every uniform
    draw is 0 (every node picked, joint perturbed), the normals come from `normals` in the order
    of the draws (per node: limit, then gear)."""

    def __init__(self, normals):
        self.normals = list(normals)

    def random(self, size=None):
        return np.zeros(size) if size is not None else 0.0

    def normal(self, loc=0.0, scale=1.0, size=None):
        assert size is None
        return self.normals.pop(0)


def test_joint_mutation_adds_noise_clips_and_rounds_gears():
    sc = override("2d", geometry_prob=0.0, leaf_remove_prob=0.0, grow_prob=0.0)
    b = body("2d", [ROOT, limb(0, (0, 0, -0.4), attachment=0.0, gear=60), limb(0, (0, 0, -0.4), gear=88)])
    # node 1: limit 40 + 5 = 45, gear round(60 + 0.6) = 61 (floor or int() would keep 60);
    # node 2: limit 40 + 35 = 75 -> clipped to 70, gear 88 + 5 = 93 -> clipped to 89
    w = Work.from_body(b)
    assert mutation_pass(w, sc, JointRng([5.0, 0.6, 35.0, 5.0]))
    assert (w.limit[1], w.gear[1], w.limit[2], w.gear[2]) == (45.0, 61.0, 70.0, 89.0)
    # gear 60 - 0.6 -> 59 (ceil would give 60); 60 + 0.4 -> 60; limit 40 - 20 = 20 -> 30
    w = Work.from_body(b)
    assert mutation_pass(w, sc, JointRng([-20.0, -0.6, 0.0, 0.4]))
    assert (w.limit[1], w.gear[1], w.limit[2], w.gear[2]) == (30.0, 59.0, 40.0, 88.0)


@pytest.mark.parametrize("name", ["2d", "3d", "reach", "cheetah"])
def test_joints_do_mutate_and_gears_stay_integers(name):
    # Decision: joints mutate. Every node picked, every joint perturbed: the limit changes unless
    # clipped at a bound it already sits on; the gear unless |N(0, 12)| < 0.5 (p = 0.03) or clipped.
    sc = override(name, node_prob=1.0, geometry_prob=0.0, joint_prob=1.0, leaf_remove_prob=0.0, grow_prob=0.0)
    lo, hi = sc.morphology.gear
    rng = np.random.default_rng(27)
    limits = gears = joints = 0
    for _ in range(60):
        b = sample(load_scenario(name), rng)
        child = mutate(b, sc, rng)
        for n0, n1 in zip(b.nodes, child.nodes):
            if n0.joint is None or n0.joint.type == "fixed":
                continue
            joints += 1
            limits += n1.joint.limit != n0.joint.limit
            gears += n1.joint.gear != n0.joint.gear
            assert n1.joint.gear == int(n1.joint.gear) and lo <= n1.joint.gear <= hi
    assert limits > 0.8 * joints and gears > (0.3 if name == "reach" else 0.7) * joints, (limits, gears, joints)


def test_copies_occur_and_the_origin_map_stays_right():
    # default rates: a pass in which only picks happened, none of which changed anything, still
    # counts (step 6), so some children equal their parent (~12% of 2d children)
    sc = load_scenario("2d")
    rng = np.random.default_rng(28)
    copies = 0
    for _ in range(300):
        b = sample(sc, rng)
        state = rng.bit_generator.state
        child, origin = mutate_tracked(b, sc, rng)
        rng2 = np.random.default_rng()
        rng2.bit_generator.state = state
        assert mutate(b, sc, rng2).to_dict() == child.to_dict()  # same draws, same child
        if child.to_dict() == b.to_dict():
            copies += 1
            assert origin == list(range(b.num_nodes))
        # origins: kept nodes in order (removals re-index), grown limbs (-1) appended
        kept = [o for o in origin if o >= 0]
        assert kept == sorted(kept) and origin == kept + [-1] * (len(origin) - len(kept))
        for i in range(1, child.num_nodes):
            o = origin[i]
            p = child.nodes[i].parent
            if o >= 0:
                assert origin[p] == b.nodes[o].parent  # the same parent, re-indexed
                assert child.nodes[i].joint.type == b.nodes[o].joint.type
        check_ranges(child, sc)
    assert 10 <= copies <= 90, copies
    # removals and growth only: a kept node is its original exactly (bar its parent index)
    sc = override("2d", node_prob=0.0, leaf_remove_prob=0.3, grow_prob=0.3)
    for _ in range(100):
        b = sample(sc, rng)
        child, origin = mutate_tracked(b, sc, rng)
        for i, o in enumerate(origin):
            if o >= 0:
                n0, n1 = b.nodes[o], child.nodes[i]
                assert np.array_equal(n0.extent, n1.extent) and (n0.radius, n0.attachment) == (n1.radius, n1.attachment)
                assert n0.joint == n1.joint


# ---- (d) check_ranges messages --------------------------------------------------------------------


def walker():
    """0 root along x; 1 down from its middle, 2 down from its end; 3 from 2's end along +x."""
    return body("2d", [ROOT, limb(0, (0, 0, -0.4), attachment=0.5), limb(0, (0, 0, -0.4)), limb(2, (0.3, 0, 0))])


@pytest.mark.parametrize(
    "scenario,make,message",
    [
        (
            "2d",
            lambda: _edit(walker(), lambda b: setattr(b.nodes[2].joint, "gear", 60.5)),
            "node 2.joint.gear: 60.5 must be an integer in [50, 89]",
        ),
        (
            "2d",
            lambda: _edit(walker(), lambda b: setattr(b.nodes[2].joint, "gear", 90.0)),
            "node 2.joint.gear: 90 is out of range [50, 89]",
        ),
        (
            "reach",
            lambda: _edit(reacher(), lambda b: setattr(b.nodes[0], "radius", 0.05)),
            "node 0: an arm's root is its base, extent [0.001, 0.0, 0.0] and radius 0.0699, got extent [0.001, 0.0, 0.0] and radius 0.05",
        ),
        (
            "reach",
            lambda: _edit(reacher(), lambda b: setattr(b.nodes[0], "extent", np.array([0.5, 0.0, 0.0]))),
            "node 0: an arm's root is its base, extent [0.001, 0.0, 0.0] and radius 0.0699, got extent [0.5, 0.0, 0.0]",
        ),
        (
            "reach",
            lambda: _edit(reacher(), lambda b: setattr(b.nodes[0], "joint", Joint("hinge_z", 120.0, 75.0))),
            "node 0.joint: must be null (the root's link to the world is the welded base)",
        ),
        # four children of the root, 0.25 apart, all hanging down: no crossing, one too many
        (
            "2d",
            lambda: body("2d", [ROOT] + [limb(0, (0, 0, -0.3), attachment=a) for a in (0.0, 0.25, 0.5, 0.75)]),
            "node 0: 4 children, at most 3 allowed",
        ),
    ],
)
def test_check_ranges_messages(scenario, make, message):
    with pytest.raises(MorphologyError) as err:
        check_ranges(make(), load_scenario(scenario))
    msg = str(err.value)
    assert msg.startswith(message) and "\n" not in msg, msg


def _edit(b, f):
    f(b)
    return b


def test_check_ranges_accepts_what_mutation_may_leave():
    sc = load_scenario("2d")
    check_ranges(walker(), sc)
    # 3 children (sampling allows 3), and 3 nodes / 2 joints (mutation removes leaves down to 3)
    check_ranges(body("2d", [ROOT] + [limb(0, (0, 0, -0.3), attachment=a) for a in (0.0, 0.5, 1.0)]), sc)
    check_ranges(body("2d", [ROOT, limb(0, (0, 0, -0.4)), limb(1, (0.3, 0, 0))]), sc)
    # a body that breaks the release's rule (A and B_WIDE, 0.06 < 0.07 apart both ways) but has no
    # crossing: mutation can produce it (moved subtrees are not re-checked), so it passes
    wide = body("2d", [ROOT, A, B_WIDE])
    assert not is_valid(wide)
    check_ranges(wide, sc)
    # an arm link may be short (no minimum length): link 2 of 0.02 m; link 3 then starts 0.02 past
    # the end of link 1, its grandparent (0.02 >= 1e-6: no crossing)
    short = arm(3)
    short.nodes[2].extent = np.array([0.02, 0.0, 0.0])
    check_ranges(short, load_scenario("reach"))


def test_arm_base_may_be_written_as_a_welded_joint():
    """The base is welded to the world: a `fixed` joint on it means the same body as `null`
    (no label, no actuator); any other joint on it is refused."""
    from tame_warp.morphology import parse_body, reacher

    d = reacher().to_dict()
    d["nodes"][0]["joint"] = {"type": "fixed", "limit": 0.0, "gear": 0.0}
    body = parse_body(d, "reach")
    assert body.joint_nodes() == [1, 2, 3] and body.num_joints == 3
    d["nodes"][0]["joint"] = {"type": "hinge_z", "limit": 90.0, "gear": 75.0}
    with pytest.raises(MorphologyError, match=r"node 0\.joint: must be null"):
        parse_body(d, "reach")
