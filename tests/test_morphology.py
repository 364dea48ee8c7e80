"""Bodies: exact validity, ranges, sampling, mutation (incl. SPEC rates), JSON, features, predefined.

Statistical tests use fixed seeds and tolerances of about 4.5 binomial standard deviations; each
is sized so that a rate 30% off would sit more than 8 standard deviations away.
"""

from __future__ import annotations

import copy
import json
import math
import os

import numpy as np
import pytest
from bodies import lifo_order_ok

from tame_warp.morphology import (
    Joint,
    Morphology,
    MorphologyError,
    Node,
    are_valid,
    check_ranges,
    cheetah,
    feature_dim,
    first_violation,
    flat_dim,
    flat_features,
    is_valid,
    joint_bodies,
    limb_is_valid,
    line_graph,
    load_json,
    mutate,
    parse_body,
    reacher,
    sample,
    save_json,
    segment_distance,
    validity,
)
from tame_warp.morphology._work import Work
from tame_warp.scenarios import load_scenario

# the built-in scenarios, in the order these tests draw their seeds by
SCENARIOS = ("2d", "3d", "reach", "push", "cheetah")

N_SAMPLES = 10_000


@pytest.fixture(scope="module")
def scenarios():
    return {name: load_scenario(name) for name in SCENARIOS}


@pytest.fixture(scope="module")
def samples(scenarios):
    """10,000 sampled bodies per scenario (shared by the tests below)."""
    out = {}
    for k, name in enumerate(SCENARIOS):
        rng = np.random.default_rng(1000 + k)
        out[name] = [sample(scenarios[name], rng) for _ in range(N_SAMPLES)]
    return out


def body(scenario: str, spec) -> Morphology:
    """Hand-made body from (parent, extent, radius, attachment, joint type or None, limit, gear)."""
    nodes = []
    for p, e, r, a, t, lim, g in spec:
        nodes.append(Node(p, np.array(e, dtype=np.float64), r, a, None if t is None else Joint(t, lim, g)))
    return Morphology(scenario, nodes)


def binomial_ok(successes: int, trials: int, p: float, z: float = 4.5) -> bool:
    return abs(successes - trials * p) <= z * math.sqrt(trials * p * (1 - p))


# ---- exact segment distance -------------------------------------------------------------------


def brute_distance(p1, q1, p2, q2, n):
    u = np.linspace(0.0, 1.0, n)[:, None]
    a = p1 + u * (q1 - p1)
    b = p2 + u * (q2 - p2)
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min()


def test_segment_distance_matches_brute_force():
    rng = np.random.default_rng(0)
    n = 301
    for trial in range(300):
        p1, q1, p2, q2 = rng.normal(size=(4, 3))
        kind = trial % 6
        if kind == 1:  # parallel
            q2 = p2 + (q1 - p1) * rng.uniform(-2, 2)
        elif kind == 2:  # nearly parallel
            q2 = p2 + (q1 - p1) * rng.uniform(0.5, 2) + rng.normal(size=3) * 1e-7
        elif kind == 3:  # point vs segment
            q1 = p1.copy()
        elif kind == 4:  # segment vs point
            q2 = p2.copy()
        elif kind == 5:  # collinear
            d = rng.normal(size=3)
            p2, q2 = p1 + d * rng.uniform(-3, 3), p1 + d * rng.uniform(-3, 3)
            q1 = p1 + d
        exact = float(segment_distance(p1, q1, p2, q2))
        brute = brute_distance(p1, q1, p2, q2, n)
        step = (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / (n - 1)
        assert exact <= brute + 1e-12, (trial, exact, brute)
        assert brute - exact <= step + 1e-12, (trial, exact, brute)
        # the distance is attained by actual points of the two segments
        c1, c2 = validity.closest_points(p1, q1, p2, q2)
        assert np.isclose(np.linalg.norm(c1 - c2), exact, atol=1e-12)


@pytest.mark.parametrize(
    "p1,q1,p2,q2,expected",
    [
        ((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0), 1.0),  # parallel, overlapping
        ((0, 0, 0), (1, 0, 0), (3, 0, 0), (5, 0, 0), 2.0),  # collinear, disjoint
        ((0, 0, 0), (1, 0, 0), (4, 0, 0), (2, 0, 0), 1.0),  # collinear, reversed
        ((0, 0, 0), (1, 0, 0), (0.5, -1, 0), (0.5, 1, 0), 0.0),  # crossing
        ((0, 0, 0), (1, 0, 0), (0.5, 0.3, -1), (0.5, 0.3, 1), 0.3),  # skew
        ((0, 0, 0), (1, 0, 0), (2, 1, 0), (3, 1, 0), math.sqrt(2.0)),  # parallel, disjoint
        ((0, 0, 0), (1, 0, 0), (1.5, 0, 2), (-0.5, 0, 2), 2.0),  # anti-parallel, overlapping
        ((1, 2, 3), (1, 2, 3), (1, 2, 3), (1, 2, 3), 0.0),  # two identical points
        ((0, 0, 0), (0, 0, 0), (3, 4, 0), (3, 4, 0), 5.0),  # two points
        ((0, 0, 0), (0, 0, 0), (-1, 1, 0), (1, 1, 0), 1.0),  # point vs segment
        ((-2, 1, 0), (-1, 1, 0), (0, 0, 0), (0, 0, 0), math.sqrt(2.0)),  # segment vs point
        ((0, 0, 0), (2, 0, 0), (0, 0, 0), (2, 0, 0), 0.0),  # identical segments
    ],
)
def test_segment_distance_special_cases(p1, q1, p2, q2, expected):
    d = float(segment_distance(p1, q1, p2, q2))
    assert d == pytest.approx(expected, abs=1e-12)
    assert float(segment_distance(p2, q2, p1, q1)) == pytest.approx(expected, abs=1e-12)


def test_segment_distance_broadcasts_and_float_version_is_bitwise_equal():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(3000, 4, 3))
    p[::3, 3] = p[::3, 1] * 0.3  # parallel directions
    p[::7, 1] = 0.0  # point-like segment 1
    p[::11, 3] = 0.0  # point-like segment 2
    vec = validity.seg_dist2_np(p[:, 0], p[:, 1], p[:, 2], p[:, 3])
    flt = np.array([validity.seg_dist2(*r[0], *r[1], *r[2], *r[3]) for r in p.tolist()])
    assert np.array_equal(vec, flt)
    d = segment_distance(p[:, None, 0], p[:, None, 0] + p[:, None, 1], p[None, :5, 2], p[None, :5, 2] + p[None, :5, 3])
    assert d.shape == (3000, 5)


# ---- validity rule ----------------------------------------------------------------------------


def two_limbs(angle_deg: float, radius: float = 0.05, attachment: float = 0.5) -> Morphology:
    a = math.radians(angle_deg)
    return body(
        "2d",
        [
            (-1, (1.0, 0, 0), radius, 0.0, None, 0, 0),
            (0, (0.5 * math.cos(a), 0, 0.5 * math.sin(a)), radius, attachment, "hinge_y", 40, 60),
        ],
    )


def test_validity_ignores_first_1p4_radius_of_the_child():
    # the child's remaining part starts 1.4 r along it: distance to the parent 1.4 r sin(angle),
    # so the threshold angle is asin(1 / 1.4) = 45.58 deg
    assert is_valid(two_limbs(90.0))
    assert is_valid(two_limbs(46.0))
    assert not is_valid(two_limbs(45.0))
    assert not is_valid(two_limbs(10.0))
    assert is_valid(two_limbs(134.0))
    assert not is_valid(two_limbs(135.0))
    msg = first_violation(two_limbs(20.0))
    assert msg is not None and msg.startswith("node 1:") and "node 0" in msg
    # the parent's own segment is not checked against its child (the child starts on it)
    assert first_violation(two_limbs(90.0)) is None


def test_validity_of_short_limbs_and_far_limbs():
    # a limb shorter than 1.4 r: only its end point is checked
    short = body(
        "2d",
        [
            (-1, (1.0, 0, 0), 0.05, 0.0, None, 0, 0),
            (0, (0.06, 0, 0.0), 0.05, 0.5, "hinge_y", 40, 60),  # end on the parent's axis: invalid
        ],
    )
    assert not is_valid(short)
    lifted = body(
        "2d",
        [
            (-1, (1.0, 0, 0), 0.05, 0.0, None, 0, 0),
            (0, (0.0, 0, 0.06), 0.05, 0.5, "hinge_y", 40, 60),  # end 0.06 > r away: valid
        ],
    )
    assert is_valid(lifted)
    # a grandchild that folds back onto the root, and siblings that cross each other
    fold = body(
        "2d",
        [
            (-1, (1.0, 0, 0), 0.05, 0.0, None, 0, 0),
            (0, (0.0, 0, 0.3), 0.05, 1.0, "hinge_y", 40, 60),
            (1, (-0.6, 0, -0.28), 0.05, 1.0, "hinge_y", 40, 60),
        ],
    )
    assert not is_valid(fold)
    # the pair (0, 2) fails both ways (order-free form: no listing order accepts it); the root's
    # trimmed part is the first row that hits node 2's centre line (at node 2's end, 0.02 away)
    assert first_violation(fold).startswith("node 0: limb comes within 0.0200 of node 2's centre line")
    assert not limb_is_valid(fold, 2)  # placing / redrawing node 2 is refused
    assert limb_is_valid(fold, 0)  # a redrawn root gets the crossing Decision only (SPEC 2)
    assert limb_is_valid(fold, 1)  # limb 1 hits nothing (node 2, its own child, is not checked)
    cross = body(
        "2d",
        [
            (-1, (1.0, 0, 0), 0.05, 0.0, None, 0, 0),
            (0, (0.5, 0, 0.5), 0.05, 0.2, "hinge_y", 40, 60),
            (0, (-0.5, 0, 0.5), 0.05, 0.8, "hinge_y", 40, 60),
        ],
    )
    assert not is_valid(cross)
    apart = body(
        "2d",
        [
            (-1, (1.0, 0, 0), 0.05, 0.0, None, 0, 0),
            (0, (-0.3, 0, 0.5), 0.05, 0.2, "hinge_y", 40, 60),
            (0, (0.3, 0, 0.5), 0.05, 0.8, "hinge_y", 40, 60),
        ],
    )
    assert is_valid(apart)
    assert limb_is_valid(apart, 2) and limb_is_valid(apart, 1)


@pytest.mark.slow
def test_float_checks_agree_with_numpy_checks(samples):
    """The float implementation used by sampling/mutation gives the same verdicts as the numpy one."""
    rng = np.random.default_rng(2)
    valid = in_order = 0
    for b in samples["2d"][:300]:
        w = Work.from_body(b)
        # random jitter makes many of them invalid
        w.ext = [tuple(np.array(e) + rng.normal(0, 0.15, 3) * np.array([1, 0, 1])) for e in w.ext]
        jittered = w.to_body()
        geoms = w.geoms()
        starts, ext, rad, parents = validity.body_arrays(jittered)
        # a redraw of node i (mutation) == limb_is_valid (numpy), for every node
        for i in range(w.n):
            assert validity.redrawn_limb_ok(geoms, w.parent, i) == limb_is_valid(jittered, i)
        # placing the last node (sampling, growth) == the numpy rule against every earlier limb
        last = w.n - 1
        d2 = validity.distance2_matrix(starts, ext, rad)[last, :last]
        want = not (d2 < rad[last] ** 2).any()
        assert validity.new_limb_ok(geoms[:last], w.parent[last], geoms[last]) == want
        # a body the incremental (one-sided) rule accepts in listing order passes the order-free check
        ok = validity.placed_in_order_ok(geoms, w.parent)
        assert not ok or is_valid(jittered)
        in_order += ok
        valid += is_valid(jittered)
    assert 0 < in_order <= valid < 300


# ---- sampling ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SCENARIOS)
def test_samples_are_valid_and_in_range(samples, scenarios, name):
    sc = scenarios[name]
    m = sc.morphology
    bodies = samples[name]
    assert len(bodies) == N_SAMPLES
    if not m.fixed_structure:
        # sampled limbs pass the release's rule as placed (listing order = placement order), so
        # the order-free check (vectorised over bodies) passes too. The cheetah's head and front
        # thigh share a point by design (exempt from the crossing Decision, not from is_valid).
        assert are_valid(bodies).all()
        for b in bodies[:1000]:
            w = Work.from_body(b)
            assert validity.placed_in_order_ok(w.geoms(), w.parent)
    for b in bodies[:3000]:
        check_ranges(b, sc)  # every range, and the crossing Decision
        assert all(n.joint.gear == int(n.joint.gear) for n in b.nodes if n.joint is not None)
    sizes = np.array([b.num_nodes for b in bodies])
    assert sizes.min() >= m.min_nodes and sizes.max() <= m.max_nodes
    assert min(b.num_joints for b in bodies) >= m.min_joints
    if not m.fixed_structure:
        assert sizes.min() < sizes.max()  # not all the same size
    # extents fill the allowed box (the cheetah's follow its fixed directions)
    ext = np.concatenate([[n.extent for n in b.nodes] for b in bodies[:2000]])
    for k in range(3):
        if m.extent_max[k] == 0:
            assert np.all(ext[:, k] == 0.0)
        elif not m.fixed_structure:
            assert ext[:, k].max() > 0.9 * m.extent_max[k]
            if m.extent_sign == "symmetric" or k > 0:
                assert ext[:, k].min() < -0.9 * m.extent_max[k]


def test_arm_sizes_uniform_and_chains(samples, scenarios):
    for name in ("reach", "push"):
        m = scenarios[name].morphology
        counts = np.bincount([b.num_nodes for b in samples[name]], minlength=m.max_nodes + 1)
        k = m.max_nodes - m.min_nodes + 1
        for size in range(m.min_nodes, m.max_nodes + 1):
            assert binomial_ok(int(counts[size]), N_SAMPLES, 1 / k), (name, counts)
        for b in samples[name][:500]:
            assert all(n.parent == i - 1 for i, n in enumerate(b.nodes))
            assert b.nodes[0].joint is None  # the welded base (SPEC 2 "Arm base")
            assert all(n.joint.type == "hinge_z" for n in b.nodes[1:])


def test_3d_hinge_axes_uniform(samples):
    types = [n.joint.type for b in samples["3d"][:3000] for n in b.nodes[1:]]
    assert binomial_ok(sum(t == "hinge_y" for t in types), len(types), 0.5)


def test_cheetah_samples_keep_structure_and_vary(samples):
    ref = cheetah()
    limits = []
    for b in samples["cheetah"][:1000]:
        assert [n.parent for n in b.nodes] == [n.parent for n in ref.nodes]
        assert [None if n.joint is None else n.joint.type for n in b.nodes] == [
            None if n.joint is None else n.joint.type for n in ref.nodes
        ]
        for n, r in zip(b.nodes, ref.nodes):
            # directions are the cheetah's
            assert np.allclose(np.cross(n.extent, r.extent), 0.0, atol=1e-12)
            assert n.extent @ r.extent > 0
        limits.append(b.nodes[2].joint.limit)
    assert np.std(limits) > 10.0


def test_sampling_child_prob_and_depth_first():
    # the raw tree sampler (before the min-size redraw), with max_nodes out of the way: the root
    # gets child_tries = 3 tries of p = 0.3 each, each trial may grow a child (max_children = 3)
    from tame_warp.morphology.sampling import _sample_tree

    sc = load_scenario("2d", ["morphology.max_nodes=64"])
    rng = np.random.default_rng(14)
    trees = [_sample_tree(sc, rng) for _ in range(3000)]
    kids = np.array([w.child_counts()[0] for w in trees])
    p = 0.3
    assert binomial_ok(int((kids == 0).sum()), len(kids), (1 - p) ** 3)
    assert binomial_ok(int((kids == 1).sum()), len(kids), 3 * p * (1 - p) ** 2)
    assert binomial_ok(int((kids == 3).sum()), len(kids), p**3)
    assert not binomial_ok(int((kids == 0).sum()), len(kids), (1 - 0.7 * p) ** 3)
    # depth-first from a LIFO stack: a popped node's children are consecutive, the last one is
    # expanded next (not preorder recursion, not breadth-first)
    for w in trees[:1000]:
        assert lifo_order_ok(w.parent), w.parent


def test_sampling_is_deterministic_per_seed(scenarios):
    for name in SCENARIOS:
        a = [sample(scenarios[name], np.random.default_rng(7)).to_dict() for _ in range(3)]
        b = [sample(scenarios[name], np.random.default_rng(7)).to_dict() for _ in range(3)]
        assert a == b


# ---- mutation ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SCENARIOS)
def test_mutation_keeps_ranges_leaves_input_and_sometimes_copies(samples, scenarios, name):
    sc = scenarios[name]
    rng = np.random.default_rng(3)
    before_sizes, after_sizes = [], []
    copies = total = 0
    for b in samples[name][:300]:
        cur = b
        for _ in range(5):
            snapshot = copy.deepcopy(cur.to_dict())
            child = mutate(cur, sc, rng)
            assert cur.to_dict() == snapshot  # input untouched
            # a picked node that did not change counts as a mutation: some children are copies
            copies += child.to_dict() == snapshot
            total += 1
            # every range and the crossing Decision; the release's limb rule is placement-time
            # only (a moved subtree is never re-checked), so is_valid may fail here
            check_ranges(child, sc)
            if sc.kind == "arm":  # an arm's root is never mutated
                assert child.to_dict()["nodes"][0] == snapshot["nodes"][0]
            before_sizes.append(cur.num_nodes)
            after_sizes.append(child.num_nodes)
            cur = child
    assert 0 < copies < 0.5 * total, (copies, total)
    if not sc.morphology.fixed_structure:
        assert before_sizes != after_sizes  # limbs are added and removed


def override(name: str, **kw) -> object:
    return load_scenario(name, [f"mutation.{k}={v}" for k, v in kw.items()])


def small_bodies(samples, name, pred, count):
    out = [b for b in samples[name] if pred(Work.from_body(b))]
    assert len(out) >= count, len(out)
    return out[:count]


def changed_nodes(before: Morphology, after: Morphology):
    """Per original node (indices kept: no removals): (geometry changed, joint changed, axis changed)."""
    rows = []
    for n0, n1 in zip(before.nodes, after.nodes):
        geo = not np.array_equal(n0.extent, n1.extent) or n0.radius != n1.radius or n0.attachment != n1.attachment
        if n0.joint is None:
            rows.append((geo, None, None))
        else:
            joint = n0.joint.limit != n1.joint.limit or n0.joint.gear != n1.joint.gear or n0.joint.type != n1.joint.type
            rows.append((geo, joint, n0.joint.type != n1.joint.type))
    return rows


def test_node_pick_rate(samples):
    # every picked node resamples geometry; growth on every free slot guarantees each pass changes
    # something, so no pass is repeated and the pick rate is observed directly
    sc = override("2d", geometry_prob=1.0, joint_prob=0.0, leaf_remove_prob=0.0, grow_prob=1.0)
    bodies = small_bodies(samples, "2d", lambda w: w.n <= 6, 2500)
    rng = np.random.default_rng(4)
    picked = trials = 0
    for b in bodies:
        rows = changed_nodes(b, mutate(b, sc, rng))
        picked += sum(r[0] for r in rows)
        trials += len(rows)
    assert binomial_ok(picked, trials, 0.35), picked / trials
    assert not binomial_ok(picked, trials, 0.35 * 0.7) and not binomial_ok(picked, trials, 0.35 * 1.3)


def test_geometry_and_joint_rates(samples):
    # SPEC 2d values: geometry 0.35 * 0.4 = 0.14 per node, joint 0.35 * 0.2 = 0.07 per joint
    sc = override("2d", leaf_remove_prob=0.0, grow_prob=1.0)
    bodies = small_bodies(samples, "2d", lambda w: w.n <= 6, 3000)
    rng = np.random.default_rng(5)
    geo = geo_n = joint = joint_n = 0
    for b in bodies:
        for g, j, _ in changed_nodes(b, mutate(b, sc, rng)):
            geo += g
            geo_n += 1
            if j is not None:
                joint += j
                joint_n += 1
    assert binomial_ok(geo, geo_n, 0.14), geo / geo_n
    assert binomial_ok(joint, joint_n, 0.07), joint / joint_n
    assert not binomial_ok(joint, joint_n, 0.07 * 0.7) and not binomial_ok(joint, joint_n, 0.07 * 1.3)


def test_axis_change_rate_3d(samples):
    sc = override("3d", node_prob=1.0, geometry_prob=0.0, joint_prob=1.0, leaf_remove_prob=0.0, grow_prob=0.0)
    rng = np.random.default_rng(6)
    switched = trials = 0
    for b in samples["3d"][:1200]:
        child = mutate(b, sc, rng)
        for g, j, axis in changed_nodes(b, child):
            if j is not None:
                assert j and not g
                switched += axis
                trials += 1
    assert binomial_ok(switched, trials, 0.33), switched / trials


def test_joints_do_mutate(samples):
    # Decision: joints mutate (the release reset them to the parent's values)
    sc = override("2d", node_prob=1.0, geometry_prob=0.0, joint_prob=1.0, leaf_remove_prob=0.0, grow_prob=0.0)
    rng = np.random.default_rng(7)
    same_as_parent = pairs = 0
    for b in samples["2d"][:200]:
        child = mutate(b, sc, rng)
        for i in range(1, b.num_nodes):
            j0, j1 = b.nodes[i].joint, child.nodes[i].joint
            assert (j0.limit, j0.gear) != (j1.limit, j1.gear)
            p = child.nodes[child.nodes[i].parent].joint
            if p is not None:
                pairs += 1
                same_as_parent += (j1.limit, j1.gear) == (p.limit, p.gear)  # both clipped to a corner
    assert pairs > 500 and same_as_parent < 0.02 * pairs
    # and with the real rates, over generations limits and gears drift
    sc = load_scenario("2d")
    cur = samples["2d"][0]
    start = {i: (n.joint.limit, n.joint.gear) for i, n in enumerate(cur.nodes) if n.joint}
    for _ in range(60):
        cur = mutate(cur, sc, rng)
    now = {i: (n.joint.limit, n.joint.gear) for i, n in enumerate(cur.nodes) if n.joint}
    assert any(now.get(i) not in (None, v) for i, v in start.items())


def test_leaf_remove_rate(samples):
    # joint_prob = 1 on every node guarantees a change per pass (no repeats); all leaves eligible
    sc = override("2d", node_prob=1.0, geometry_prob=0.0, joint_prob=1.0, grow_prob=0.0)
    m = sc.morphology

    def all_leaves_eligible(w):  # leaves go while size > min_nodes (3); min_joints is sampling-only
        return w.n - len(w.leaves()) >= m.min_nodes

    bodies = small_bodies(samples, "2d", lambda w: w.n >= 8 and all_leaves_eligible(w), 3000)
    rng = np.random.default_rng(8)
    removed = trials = 0
    for b in bodies:
        leaves = Work.from_body(b).leaves()
        child = mutate(b, sc, rng)
        removed += b.num_nodes - child.num_nodes
        trials += len(leaves)
    assert binomial_ok(removed, trials, 0.08), removed / trials
    assert not binomial_ok(removed, trials, 0.08 * 0.7) and not binomial_ok(removed, trials, 0.08 * 1.3)


def test_grow_rate(samples):
    sc = override("2d", node_prob=1.0, geometry_prob=0.0, joint_prob=1.0, leaf_remove_prob=0.0)
    m = sc.morphology

    def free(w):  # mutation grows only nodes with < grow_max_children (2) children
        return [i for i, c in enumerate(w.child_counts()) if c < sc.mutation.grow_max_children]

    bodies = small_bodies(samples, "2d", lambda w: w.n + len(free(w)) <= m.max_nodes, 2500)
    rng = np.random.default_rng(9)
    grown = trials = 0
    for b in bodies:
        child = mutate(b, sc, rng)
        grown += child.num_nodes - b.num_nodes
        trials += len(free(Work.from_body(b)))
    assert binomial_ok(grown, trials, 0.1), grown / trials
    assert not binomial_ok(grown, trials, 0.1 * 0.7) and not binomial_ok(grown, trials, 0.1 * 1.3)


def test_grown_limb_attaches_to_the_visited_node(samples):
    # Decision: the new limb's parent is the node being visited. With grow_prob = 1 every node
    # with a free slot is visited and grows once (unless no valid limb exists: rare).
    sc = override("2d", node_prob=0.0, leaf_remove_prob=0.0, grow_prob=1.0)
    m = sc.morphology
    rng = np.random.default_rng(10)
    missed = total = 0
    for b in samples["2d"][:3000]:
        w = Work.from_body(b)
        free = [i for i, c in enumerate(w.child_counts()) if c < sc.mutation.grow_max_children]
        if w.n + len(free) > m.max_nodes:
            continue
        child = mutate(b, sc, rng)
        assert child.to_dict()["nodes"][: b.num_nodes] == b.to_dict()["nodes"]  # old nodes untouched
        parents = [child.nodes[i].parent for i in range(b.num_nodes, child.num_nodes)]
        assert parents == sorted(set(parents)) and set(parents) <= set(free)
        missed += len(free) - len(parents)
        total += len(free)
    assert total > 2500 and missed <= 0.01 * total


def test_arm_growth_at_chain_end(samples, scenarios):
    sc = scenarios["reach"]
    rng = np.random.default_rng(11)
    seen_growth = 0
    for b in samples["reach"][:1000]:
        child = mutate(b, sc, rng)
        if child.num_nodes > b.num_nodes:
            seen_growth += 1
            assert child.nodes[-1].parent == b.num_nodes - 1
            assert child.nodes[-1].attachment == 1.0
    assert seen_growth > 50


def test_cheetah_mutation_only_parameters(samples, scenarios):
    sc = scenarios["cheetah"]
    rng = np.random.default_rng(12)
    for b in samples["cheetah"][:300]:
        child = mutate(b, sc, rng)
        assert [n.parent for n in child.nodes] == [n.parent for n in b.nodes]
        assert child.nodes[1].joint.type == "fixed"


def test_mutation_removes_leaves_down_to_three_nodes():
    # a 2d body with 4 nodes (3 joints), leaves 1 and 3: leaf 1 goes (size 4 > 3), then the size
    # is 3 and leaf 3 stays; min_joints (3) is a sampling rule only, so 2 joints are left
    sc = load_scenario("2d", ["mutation.leaf_remove_prob=1.0", "mutation.grow_prob=0.0"])
    b = a_2d_body()
    check_ranges(b, sc)
    rng = np.random.default_rng(13)
    for _ in range(50):
        child = mutate(b, sc, rng)
        assert [n.parent for n in child.nodes] == [-1, 0, 1] and child.num_joints == 2
        check_ranges(child, sc)
        child = mutate(child, sc, rng)  # 3 nodes: nothing more is removed
        assert child.num_nodes == 3


def test_mutation_with_nothing_to_change_raises():
    sc = load_scenario("2d", ["mutation.node_prob=0.0", "mutation.leaf_remove_prob=0.0", "mutation.grow_prob=0.0"])
    b = sample(load_scenario("2d"), np.random.default_rng(0))
    with pytest.raises(MorphologyError, match="nothing picked, removed or added"):
        mutate(b, sc, np.random.default_rng(0))


# ---- ranges -----------------------------------------------------------------------------------


def a_2d_body():
    return body(
        "2d",
        [
            (-1, (0.5, 0, 0), 0.05, 0.0, None, 0, 0),
            (0, (0.0, 0, -0.4), 0.05, 0.0, "hinge_y", 40, 60),
            (0, (0.0, 0, -0.4), 0.05, 1.0, "hinge_y", 40, 60),
            (2, (0.3, 0, 0.0), 0.05, 1.0, "hinge_y", 40, 60),
        ],
    )


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda b: setattr(b.nodes[3], "radius", 0.09), "node 3.radius: 0.09 is out of range [0.04, 0.07]"),
        (lambda b: b.nodes[1].extent.__setitem__(1, 0.1), "node 1.extent[1]: 0.1 must be 0"),
        (lambda b: b.nodes[1].extent.__setitem__(2, -0.8), "node 1.extent[2]: -0.8 is out of range [-0.75, 0.75]"),
        (
            lambda b: setattr(b.nodes[3], "extent", np.array([0.0, 0.0, 0.0])),
            "node 3.extent: a limb needs a length > 0",
        ),
        (lambda b: setattr(b.nodes[2].joint, "limit", 80.0), "node 2.joint.limit: 80 is out of range [30, 70]"),
        (lambda b: setattr(b.nodes[2].joint, "gear", 10.0), "node 2.joint.gear: 10 is out of range [50, 89]"),
        (lambda b: setattr(b.nodes[2].joint, "gear", 60.5), "node 2.joint.gear: 60.5 must be an integer in [50, 89]"),
        (lambda b: setattr(b.nodes[2].joint, "type", "hinge_z"), "node 2.joint.type: 'hinge_z' is not allowed"),
        (lambda b: setattr(b.nodes[2].joint, "type", "fixed"), "node 2.joint.type: 'fixed' is not allowed"),
        (lambda b: setattr(b.nodes[0], "joint", Joint("hinge_y", 40, 60)), "node 0.joint: must be null"),
        (lambda b: setattr(b.nodes[0], "attachment", 0.5), "node 0.attachment: the root has no parent"),
        (
            lambda b: b.nodes.extend(
                [Node(0, np.array([0.0, 0.0, -0.4]), 0.05, a, Joint("hinge_y", 40, 60)) for a in (0.3, 0.6)]
            ),
            "node 0: 4 children, at most 3 allowed",
        ),
        (lambda b: b.nodes.__delitem__(slice(2, None)), "body.nodes: 2 nodes, out of range [3, 10]"),
        (lambda b: setattr(b, "scenario", "3d"), "body.scenario: '3d' does not match scenario '2d'"),
        (lambda b: b.nodes[1].extent.__setitem__(0, float("nan")), "node 1.extent[0]: must be finite"),
        (lambda b: setattr(b.nodes[3], "parent", 3), "node 3.parent: must be in [0, 2]"),
        (lambda b: b.nodes.extend([b.nodes[3].copy() for _ in range(7)]), "body.nodes: 11 nodes, out of range [3, 10]"),
    ],
)
def test_check_ranges_names_node_and_field(scenarios, edit, message):
    b = a_2d_body()
    check_ranges(b, scenarios["2d"])
    edit(b)
    with pytest.raises(MorphologyError) as err:
        check_ranges(b, scenarios["2d"])
    assert str(err.value).startswith(message), str(err.value)


def test_check_ranges_accepts_touching_centre_lines(scenarios):
    # node 3 ending on node 1's end: centre lines touch, which the release accepts (SPEC 2)
    b = a_2d_body()
    b.nodes[3].extent = np.array([-0.5, 0.0, 0.0])
    assert validity.first_crossing(b) is not None
    check_ranges(b, scenarios["2d"])


def test_check_ranges_arm_rules(scenarios):
    sc = scenarios["reach"]
    check_ranges(reacher("reach"), sc)
    for edit, message in [
        (
            lambda b: setattr(b.nodes[0], "joint", Joint("hinge_z", 90, 70)),
            "node 0.joint: must be null (the root's link to the world is the welded base)",
        ),
        (
            lambda b: setattr(b.nodes[0], "radius", 0.05),
            "node 0: an arm's root is its base, extent [0.001, 0.0, 0.0] and radius 0.0699",
        ),
        (lambda b: setattr(b.nodes[2], "attachment", 0.5), "node 2.attachment: must be 1 here"),
        (lambda b: b.nodes[1].extent.__setitem__(0, 0.8), "node 1.extent[0]: 0.8 is out of range [-0.75, 0.75]"),
        (lambda b: setattr(b.nodes[1].joint, "gear", 80.0), "node 1.joint.gear: 80 is out of range [70, 79]"),
        (lambda b: setattr(b.nodes[2], "parent", 0), "node 0: 2 children, at most 1 allowed"),
    ]:
        b = reacher("reach")
        edit(b)
        with pytest.raises(MorphologyError) as err:
            check_ranges(b, sc)
        assert str(err.value).startswith(message), str(err.value)


def test_check_ranges_cheetah_structure(scenarios):
    sc = scenarios["cheetah"]
    b = cheetah()
    b.nodes[7].parent = 5
    with pytest.raises(MorphologyError, match=r"^node 7.parent: the cheetah structure is fixed, must be 6"):
        check_ranges(b, sc)
    b = cheetah()
    b.nodes[1].joint.type = "hinge_y"
    with pytest.raises(MorphologyError, match=r"^node 1.joint.type: the cheetah structure is fixed"):
        check_ranges(b, sc)


def test_parse_body(scenarios):
    d = reacher("push").to_dict()
    assert parse_body(d).to_dict() == d  # scenario loaded from the body's name
    assert parse_body(d, "push").to_dict() == d
    d["nodes"][1]["joint"]["gear"] = 95.0
    with pytest.raises(MorphologyError, match=r"^node 1.joint.gear: 95 is out of range \[70, 79\]"):
        parse_body(d, scenarios["push"])


# ---- JSON contract ----------------------------------------------------------------------------


@pytest.mark.parametrize("name", SCENARIOS)
def test_json_round_trip_exact(samples, name, tmp_path):
    for b in samples[name][:200]:
        d = b.to_dict()
        again = Morphology.from_dict(json.loads(json.dumps(d))).to_dict()
        assert again == d
    b = samples[name][0]
    path = tmp_path / "body.json"
    save_json(b, path)
    assert load_json(path).to_dict() == b.to_dict()
    assert load_json(path, check=True).to_dict() == b.to_dict()
    save_json(samples[name][1], path)  # overwrite in place
    assert load_json(path).to_dict() == samples[name][1].to_dict()
    assert os.listdir(tmp_path) == ["body.json"]  # no temporary files left


def test_save_json_refuses_nan(tmp_path):
    b = a_2d_body()
    b.nodes[1].radius = float("nan")
    with pytest.raises(ValueError):
        save_json(b, tmp_path / "x.json")
    assert os.listdir(tmp_path) == []


def good_dict():
    return a_2d_body().to_dict()


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda d: d["nodes"][2].update(parent=5), "node 2.parent: must be in [0, 1]"),
        (lambda d: d["nodes"][1].update(parent=2), "node 1.parent: must be in [0, 0]"),  # cycle 1 <-> 2
        (lambda d: d["nodes"][0].update(parent=1), "node 0.parent: the root must have parent -1"),
        (lambda d: d["nodes"][1].update(parent=1.0), "node 1.parent: expected an integer"),
        (lambda d: d["nodes"][2]["extent"].__setitem__(1, float("nan")), "node 2.extent[1]: must be finite"),
        (lambda d: d["nodes"][2].update(extent=[0.1, 0.2]), "node 2.extent: expected 3 numbers"),
        (lambda d: d["nodes"][3].update(radius="0.05"), "node 3.radius: expected a number"),
        (lambda d: d["nodes"][3].update(radius=True), "node 3.radius: expected a number"),
        (lambda d: d["nodes"][3].update(radius=-0.05), "node 3.radius: must be > 0"),
        (lambda d: d["nodes"][1].update(attachment=1.5), "node 1.attachment: must be in [0, 1]"),
        (lambda d: d["nodes"][1].pop("attachment"), "node 1.attachment: missing field"),
        (lambda d: d["nodes"][1].update(mass=1.0), "node 1.mass: unknown field"),
        (lambda d: d["nodes"][2].update(joint=None), "node 2.joint: a non-root node needs a joint"),
        (lambda d: d["nodes"][2]["joint"].update(type="ball"), "node 2.joint.type: 'ball' is not one of"),
        (lambda d: d["nodes"][2]["joint"].pop("gear"), "node 2.joint.gear: missing field"),
        (lambda d: d["nodes"][2]["joint"].update(limit=float("inf")), "node 2.joint.limit: must be finite"),
        (lambda d: d.update(scenario="4d"), "body.scenario: '4d' is not one of"),
        (lambda d: d.update(nodes=[]), "body.nodes: expected a non-empty list"),
        (lambda d: d["nodes"].__setitem__(1, [1, 2]), "node 1: expected an object"),
    ],
)
def test_from_dict_rejects_malformed(edit, message):
    d = good_dict()
    Morphology.from_dict(d)
    edit(d)
    with pytest.raises(MorphologyError) as err:
        Morphology.from_dict(d)
    assert str(err.value).startswith(message), str(err.value)


# ---- features ---------------------------------------------------------------------------------


def test_line_graph_hand_made_2d(scenarios):
    sc = scenarios["2d"]
    b = a_2d_body()  # 0 root; 1, 2 children of 0; 3 child of 2
    feats, edges = line_graph(b, sc)
    assert feats.dtype == np.float32 and edges.dtype == np.int64
    assert feats.shape == (3, feature_dim(sc)) == (3, 27)
    # joints (rows) 0, 1, 2 are nodes 1, 2, 3: joints 0-1 share the root, 1-2 share node 2;
    # every directed edge twice (SPEC 4: the release's doubled edge list under GraphConv's sum)
    assert edges.tolist() == [[0, 0, 1, 1, 1, 1, 2, 2], [1, 1, 0, 0, 2, 2, 1, 1]]
    assert joint_bodies(b).tolist() == [[0, 1], [0, 2], [2, 3]]
    row = feats[2]  # node 3 (parent node 2)
    parent, child, joint = row[:11], row[11:22], row[22:]
    # parent = node 2: extent (0, 0, -0.4) / 0.75, radius (0.05 - 0.04) / 0.03, attachment 1,
    # start = root start + 1.0 * root extent = (0.5, 0, 0), end (0.5, 0, -0.4)
    np.testing.assert_allclose(parent, [0, 0, -0.4 / 0.75, 1 / 3, 1, 0.5, 0, 0, 0.5, 0, -0.4], atol=1e-6)
    np.testing.assert_allclose(child, [0.3 / 0.75, 0, 0, 1 / 3, 1, 0.5, 0, -0.4, 0.8, 0, -0.4], atol=1e-6)
    np.testing.assert_allclose(joint, [(40 - 30) / 40, (60 - 50) / 39, 0, 1, 0], atol=1e-6)  # gears [50, 89]


def test_line_graph_arm_and_cheetah(scenarios):
    sc = scenarios["reach"]
    feats, edges = line_graph(reacher(), sc)
    assert feats.shape == (3, feature_dim(sc)) == (3, 15)  # 4 nodes with the base: 3 joints
    # link 1's parent is the base: extent 0.001 / 0.75, radius (0.0699 - 0.04) / 0.03, attachment 0
    np.testing.assert_allclose(feats[0, :5], [0.001 / 0.75, 0, 0, 0.0299 / 0.03, 0], atol=1e-6)
    np.testing.assert_allclose(feats[0, 5:10], [0.6 / 0.75, 0, 0, 1 / 3, 1], atol=1e-6)
    assert edges.tolist() == [[0, 0, 1, 1, 1, 1, 2, 2], [1, 1, 0, 0, 2, 2, 1, 1]]
    assert joint_bodies(reacher()).tolist() == [[0, 1], [1, 2], [2, 3]]
    sc = scenarios["cheetah"]
    feats, edges = line_graph(cheetah(), sc)
    assert feats.shape == (6, 27)  # the fixed head has no row
    # joints: bthigh(2) bshin(3) bfoot(4) fthigh(5) fshin(6) ffoot(7)
    pairs = sorted(map(tuple, edges.T.tolist()))
    want = sorted({(0, 1), (1, 2), (0, 3), (3, 4), (4, 5)} | {(1, 0), (2, 1), (3, 0), (4, 3), (5, 4)})
    assert pairs == sorted(want * 2)  # each directed edge twice
    assert flat_features(cheetah(), sc).shape == (flat_dim(sc),) == (8 * 17,)


def test_line_graph_fixed_link_counts_as_one_body(scenarios):
    # 0 -hinge- 1 -fixed- 2 -hinge- 3: the hinges at 1 and 3 share the rigid body {1, 2}
    b = body(
        "cheetah",
        [
            (-1, (0.5, 0, 0), 0.04, 0.0, None, 0, 0),
            (0, (0.3, 0, -0.3), 0.04, 1.0, "hinge_y", 40, 60),
            (1, (0.3, 0, 0.3), 0.04, 1.0, "fixed", 40, 60),
            (2, (0.3, 0, -0.3), 0.04, 1.0, "hinge_y", 40, 60),
        ],
    )
    feats, edges = line_graph(b, scenarios["cheetah"])
    assert feats.shape[0] == 2
    assert edges.tolist() == [[0, 0, 1, 1], [1, 1, 0, 0]]
    assert joint_bodies(b).tolist() == [[0, 1], [2, 3]]


def test_flat_features_padding(scenarios):
    sc = scenarios["2d"]
    v = flat_features(a_2d_body(), sc)
    width = 1 + 11 + 5
    assert v.shape == (10 * width,)
    slots = v.reshape(10, width)
    assert slots[:4, 0].tolist() == [1, 1, 1, 1] and not slots[4:].any()
    assert not slots[0, 12:].any()  # the root has no joint


# ---- predefined -------------------------------------------------------------------------------


def test_predefined_bodies_pass_ranges(scenarios):
    c = cheetah()
    check_ranges(c, scenarios["cheetah"])
    assert c.num_nodes == 8 and c.num_joints == 6
    assert [n.joint.type for n in c.nodes[1:]].count("fixed") == 1
    assert np.allclose(c.nodes[0].extent, [1.0, 0, 0])
    for name in ("reach", "push"):
        r = reacher(name)
        check_ranges(r, scenarios[name])
        assert r.num_joints >= scenarios[name].morphology.min_joints
        assert r.nodes[0].joint is None and r.nodes[0].extent.tolist() == [0.001, 0.0, 0.0]  # the base
        assert sum(n.extent[0] for n in r.nodes[1:]) == pytest.approx(1.7)  # links 0.6 + 0.6 + 0.5


def test_line_graph_adjacency_counts_each_listed_edge():
    """SPEC 4: the release lists every directed line-graph edge twice; row i sums over sources j."""
    from tame_warp.morphology import adjacency

    edges = np.array([[0, 0, 1, 1, 1, 1, 2, 2], [1, 1, 0, 0, 2, 2, 1, 1]])  # joints 0-1-2 in a chain, doubled
    want = np.zeros((4, 4), dtype=np.float32)
    want[1, 0] = want[0, 1] = want[2, 1] = want[1, 2] = 2.0  # row 3: padding
    np.testing.assert_array_equal(adjacency(edges, 4), want)
    assert adjacency(np.zeros((2, 0), dtype=np.int64), 2).sum() == 0
