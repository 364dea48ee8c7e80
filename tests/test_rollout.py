"""The rollout entry point: both backends, parity, overflow detection, invalid episodes."""

import numpy as np
import pytest
from bodies import arm, walker

from tame_warp import rollout, sim
from tame_warp.scenarios import load_scenario

E = 4


def _labels(bodies, seed=1):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 4, size=(E, b.num_joints)) for b in bodies]


def test_native_shapes_and_determinism():
    sc = load_scenario("2d")
    bodies = [walker(), walker()]
    r1 = rollout.collect(bodies, sc, E, np.random.default_rng(0), backend="native")
    r2 = rollout.collect(bodies, sc, E, np.random.default_rng(0), backend="native")
    assert r1.backend == "native" and r1.batches == 2
    for i, b in enumerate(bodies):
        assert r1.labels[i].shape == (E, b.num_joints)
        assert r1.states[i].shape == (E, b.num_nodes, 3)
        assert r1.valid[i].all()
        assert np.array_equal(r1.states[i], r2.states[i])
        assert np.array_equal(r1.labels[i], r2.labels[i])
    assert r1.body_steps == 2 * E * sc.rollout.steps
    # the body moved: final states differ from the start and between episodes
    assert np.abs(r1.states[0] - r1.states[0].mean(0)).max() > 1e-3


@pytest.mark.slow
def test_batches():
    sc = load_scenario("reach")
    bodies = [arm() for _ in range(5)]
    r = rollout.collect(bodies, sc, E, np.random.default_rng(0), backend="native", slots=2)
    assert r.batches == 5 and len(r.states) == 5  # native: every body in a model of its own
    r = rollout.collect(
        [walker() for _ in range(3)], load_scenario("2d"), E, np.random.default_rng(0), backend="native", slots=2
    )
    assert r.batches == 3
    r = rollout.collect(bodies, sc, E, np.random.default_rng(0), backend="mjwarp", device="cpu", slots=2)
    assert r.batches == 3 and len(r.states) == 5 and all(v.all() for v in r.valid)


def test_push_state_is_two_boxes():
    sc = load_scenario("push")
    r = rollout.collect([arm("push")], sc, E, np.random.default_rng(0), backend="native")
    assert r.states[0].shape == (E, 2, 3)
    z = r.states[0][:, :, 2]
    assert (np.abs(z) <= 0.02 + 1e-6).all()  # body frames on the floor; slide z limited to +-0.02


# Parity: float32 mujoco_warp vs float64 MuJoCo C on the same model, labels and noise-free start.
# Tolerance: median |difference| of final body positions relative to the motion scale (median
# |deviation| of the positions across episodes). Planar bodies on flat ground and arms agree to
# <1% after a full episode. The free 3d walker is chaotic at float32's last bit (two builds of
# the same mujoco_warp kernels, one ulp apart at step 6, end 0.8 m apart after 350 steps), so its
# final state bounds nothing: its one-step map is checked instead (test_3d_walker_steps_as_native_does).
# On the release's box columns both engines step the same physics (SPEC 9), but a body that lands
# on their edges is chaotic, so terrain parity is checked on the first steps only, before that
# amplifies float32's rounding past the tolerance.
PARITY = [
    ("2d", ["terrain.kind=none"], walker, 0.01),
    ("cheetah", ["terrain.kind=none"], None, 0.01),
    ("reach", [], arm, 0.01),
    ("push", [], arm, 0.01),
]


def _parity(name, overrides, make, tol):
    sc = load_scenario(name, overrides)
    if make is None:
        from tame_warp.morphology import cheetah

        body = cheetah()
    else:
        body = make(name)
    bodies = [body, body.copy()]
    labels = _labels(bodies)
    if name == "push":  # full torque both ways, so the straight arm sweeps into the boxes
        for lab in labels:
            lab[:] = np.array([3, 0, 3, 0])[:, None]
    res = {}
    for be in ("native", "mjwarp"):
        res[be] = rollout.collect(
            bodies, sc, E, np.random.default_rng(0), backend=be, device="cpu", labels=labels, reset_noise=False
        )
    for i in range(2):
        a, b = res["native"].states[i], res["mjwarp"].states[i]
        assert res["native"].valid[i].all() and res["mjwarp"].valid[i].all()
        assert np.array_equal(res["native"].labels[i], res["mjwarp"].labels[i])
        # arms: most coordinates never move (z; the base and link 1's start; the box not hit),
        # so compare means there
        stat = np.mean if name in ("push", "reach") else np.median
        motion = stat(np.abs(a - a.mean(0)))
        diff = stat(np.abs(a - b))
        assert motion > 1e-3, (name, motion)  # the bodies moved, so the comparison means something
        assert diff < tol * motion, (name, diff, motion)
    return res


@pytest.mark.parametrize("name,overrides,make,tol", PARITY, ids=[p[0] for p in PARITY])
def test_parity_native_vs_mjwarp(name, overrides, make, tol):
    _parity(name, overrides, make, tol)


def test_3d_walker_steps_as_native_does():
    from tame_warp.divergence import step_agreement

    sc = load_scenario("3d", ["terrain.kind=none"])
    body = walker("3d")
    agreement = step_agreement(body, sc, _labels([body])[0], every=5)
    # measured: 4.1e-5 at most over every step of its 4 episodes
    assert agreement.dqvel.max() < 2e-4, agreement.summary()
    assert not agreement.missing_contacts.any() and not agreement.crossing.any()


# Over 30 steps float32 rounds a coordinate of order 1 m by at most 2^-24 m a step: ~2e-6 m in
# all, 1e-4 of the walker's ~0.025 m motion by then (the first column contact is at ~step 23).
# Measured: 7e-7 and 5e-6 of the motion; a 0.1% gear error in mjwarp alone gives 2e-3 and 4e-3.
TERRAIN_STEPS, TERRAIN_TOL = 30, 1e-4


def test_parity_on_terrain_before_contact_chaos():
    _parity("2d", [f"rollout.steps={TERRAIN_STEPS}"], walker, TERRAIN_TOL)


def test_mjwarp_device_labels_and_graph():
    sc = load_scenario("2d", ["terrain.kind=none"])
    r = rollout.collect([walker(), walker()], sc, E, np.random.default_rng(0), backend="mjwarp", device="cpu")
    assert r.graph_captured
    lab = np.concatenate(r.labels)
    assert lab.min() >= 0 and lab.max() <= 3 and len(np.unique(lab)) > 1


@pytest.mark.slow
def test_overflow_is_detected_and_grown():
    sc = load_scenario("2d", ["terrain.kind=none"])
    bodies = [walker()]
    labels = _labels(bodies)
    kw = dict(backend="mjwarp", device="cpu", labels=labels, reset_noise=False)
    ref = rollout.collect(bodies, sc, E, np.random.default_rng(0), **kw)
    tiny = sim.BufferSizes(nconmax=1, njmax=4)
    r = rollout.collect(bodies, sc, E, np.random.default_rng(0), buffers=tiny, **kw)
    assert r.overflow_retries >= 1
    assert np.allclose(r.states[0], ref.states[0], atol=1e-5)
    with pytest.raises(sim.PhysicsOverflowError, match="overflow at nconmax=1, njmax=4 per world after 0 doublings"):
        rollout.collect(bodies, sc, E, np.random.default_rng(0), buffers=tiny, max_overflow_retries=0, **kw)


@pytest.mark.parametrize("backend", ["native", "mjwarp"])
def test_exploding_body_is_flagged_alone(backend):
    sc = load_scenario("2d", ["terrain.kind=none"])
    bad = walker()
    bad.nodes[1].joint.gear = 1e6
    bad.nodes[1].radius = 0.005
    r = rollout.collect([bad, walker()], sc, E, np.random.default_rng(0), backend=backend, device="cpu")
    assert not r.valid[0].any()
    assert r.valid[1].all()
    assert np.isfinite(r.states[0]).all() and np.isfinite(r.states[1]).all()
    assert r.n_invalid == E


def test_bad_arguments():
    sc = load_scenario("2d")
    with pytest.raises(ValueError, match="backend"):
        rollout.collect([walker()], sc, E, np.random.default_rng(0), backend="gpu")
    with pytest.raises(ValueError, match="episodes"):
        rollout.collect([walker()], sc, 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="device"):
        rollout.collect([walker()], sc, E, np.random.default_rng(0), backend="native", device="cuda:0")


@pytest.mark.parametrize("backend", ["native", "mjwarp"])
def test_same_primitive_ablation(backend):
    sc = load_scenario("2d", ["terrain.kind=none", "rollout.steps=5"])
    r = rollout.collect(
        [walker(), walker()], sc, 16, np.random.default_rng(0), backend=backend, device="cpu", same_primitive=True
    )
    for lab in r.labels:
        assert (lab == lab[:, :1]).all()  # one primitive for every joint of an episode
        assert len(np.unique(lab[:, 0])) > 1  # but it varies between episodes


# SPEC 9's bar as docs/rollouts.md ("Parity as SPEC 9 defines it") states it, measured in the
# test: mjwarp's difference from native within 2x mjwarp's own chaos (the same episodes started
# FLOAT32_CHAOS_START apart) at the median over bodies, the chaos floored at 1e-4 of the motion
# (what float32 stepping reaches on a body with no chaos to speak of). On these 6 bodies the ratio
# is 0.81 (2d flat), 0.74 (reach), 1.13 (2d columns); a 1% gear error in mjwarp alone gives 5.4,
# 11000 and 2.4.
CHAOS_RATIO, CHAOS_FLOOR = 2.0, 1e-4


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,over", [("2d", ["terrain.kind=none"]), ("reach", []), ("2d", [])], ids=["2d", "reach", "2d-columns"]
)
def test_sampled_bodies_differ_across_backends_no_more_than_mjwarps_chaos(name, over):
    """Sampled bodies, not a hand-made one (docs/rollouts.md "Parity"), over whole episodes."""
    from tame_warp import morphology as M
    from tame_warp import scene
    from tame_warp.divergence import FLOAT32_CHAOS_START, chaos_rollouts, compare

    sc = load_scenario(name, over)
    rng = np.random.default_rng(11)
    bodies = [M.sample(sc, rng) for _ in range(6)]
    terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
    labels = _labels(bodies, seed=3)
    kw = dict(device="cpu", labels=labels, slots=2, terrains=terrains)
    native, mjwarp = (
        rollout.collect(bodies, sc, E, np.random.default_rng(0), backend=be, **kw) for be in ("native", "mjwarp")
    )
    chaos = chaos_rollouts(
        bodies, sc, labels, terrains, backend="mjwarp", start=FLOAT32_CHAOS_START, device="cpu", slots=2
    )
    parity, own = compare(native, mjwarp, sc).errors, compare(mjwarp, chaos, sc).errors
    assert parity.size == own.size == 6
    assert np.median(parity) <= CHAOS_RATIO * max(np.median(own), CHAOS_FLOOR), (name, parity, own)


# One step from the same states (docs/rollouts.md "Parity"): over 200 sampled bodies per scenario,
# on states without crossing centre lines, the largest qvel difference after one step was 2.9e-3
# (2d, flat) and 1.1e-4 (reach); the per-body median 2.6e-4 (2d), 1.8e-4 (3d, with
# tame_warp.mjwarp_fixes), 4.9e-6 (reach). A 1% gear error in one engine alone gives ~1e-2 (2d).
STEP_BOUNDS = {"2d": 2e-3, "3d": 2e-3, "reach": 1e-4}


def _step_agreements(name, over, n=6):
    from tame_warp import morphology as M
    from tame_warp import scene
    from tame_warp.divergence import step_agreement

    sc = load_scenario(name, over)
    rng = np.random.default_rng(11)
    bodies = [M.sample(sc, rng) for _ in range(n)]
    terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
    return [step_agreement(b, sc, lab, terrain=t) for b, lab, t in zip(bodies, _labels(bodies, seed=3), terrains)]


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,over",
    [("2d", ["terrain.kind=none"]), ("3d", ["terrain.kind=none"]), ("reach", []), ("2d", []), ("3d", [])],
    ids=["2d", "3d", "reach", "2d-columns", "3d-columns"],
)
def test_sampled_bodies_step_the_same_physics_in_both_backends(name, over):
    """Both engines step once from the same states of sampled bodies' episodes, on flat ground and
    on the release's box columns: the results agree to float32 rounding and neither makes a
    penetrating contact the other lacks. Whole episodes end further apart than native's chaos
    (docs/rollouts.md): that is this difference amplified."""
    for agreement in _step_agreements(name, over):
        assert agreement.dqvel.size > 0
        assert agreement.dqvel.max() < STEP_BOUNDS[name], (name, agreement.summary())
        assert not agreement.missing_contacts.any(), (name, agreement.summary())


def test_step_agreement_catches_a_one_percent_gear_error(monkeypatch):
    from tame_warp import sim

    made = sim.WarpSim.__init__

    def wrong_gear(self, *a, **k):
        made(self, *a, **k)
        self.model.actuator_gear.assign(self.model.actuator_gear.numpy() * 1.01)

    monkeypatch.setattr(sim.WarpSim, "__init__", wrong_gear)
    for agreement in _step_agreements("2d", ["terrain.kind=none"], n=2):
        assert agreement.dqvel.max() > 2 * STEP_BOUNDS["2d"], agreement.summary()


def test_touching_limbs_are_accepted_and_stepped_alike():
    """Two limbs from the same point of the root (centre lines touch at rest, as in about a fifth
    of the release's 2d bodies): accepted, and both engines step them alike, on flat ground and
    on the columns (SPEC 2: MuJoCo C's normal for such a pair, which mjwarp_fixes aligns)."""
    from tame_warp import scene
    from tame_warp.divergence import step_agreement
    from tame_warp.morphology import Joint, Morphology, Node, check_ranges, validity

    b = Morphology(
        "2d",
        [
            Node(-1, np.array([0.5, 0.0, 0.0]), 0.05, 0.0, None),
            Node(0, np.array([0.0, 0.0, -0.4]), 0.05, 0.5, Joint("hinge_y", 50.0, 70.0)),
            Node(0, np.array([0.3, 0.0, -0.3]), 0.05, 0.5, Joint("hinge_y", 50.0, 70.0)),
            Node(1, np.array([-0.3, 0.0, 0.0]), 0.04, 1.0, Joint("hinge_y", 40.0, 60.0)),
        ],
    )
    sc = load_scenario("2d")
    check_ranges(b, sc)
    assert validity.first_crossing(b).startswith("node 1: its centre line touches node 2's")
    labels = _labels([b], seed=5)[0]
    for terrain in (None, scene.sample_terrain(sc, np.random.default_rng(2))):
        a = step_agreement(b, sc, labels, terrain=terrain)
        assert a.crossing.any(), a.summary()  # the touching pair is there during the episodes
        assert a.dqvel.max() < STEP_BOUNDS["2d"], a.summary()
        assert not a.missing_contacts.any(), a.summary()
