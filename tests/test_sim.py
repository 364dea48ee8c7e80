"""The Warp-simulation runtime shared by the mjwarp rollouts and the evaluation env."""

import numpy as np
import pytest
from bodies import walker

from tame_warp import scene, sim
from tame_warp.scenarios import load_scenario

E = 4


def test_graph_chunk_divides_the_episode():
    assert sim.graph_chunk(350) == 5 and sim.graph_chunk(100) == 5 and sim.graph_chunk(125) == 5  # SPEC 3's lengths
    assert sim.graph_chunk(12) == 4
    assert sim.graph_chunk(3) == 3
    assert sim.graph_chunk(7) == 1  # a prime above 5: one step per replay
    assert sim.graph_chunk(350, most=25) == 25 and sim.graph_chunk(30, most=25) == 15
    for s in range(1, 400):
        c = sim.graph_chunk(s)
        assert s % c == 0 and c <= 5 and not any(s % d == 0 for d in range(c + 1, 6))


def test_buffer_sizes():
    pm = scene.build_population([walker()], load_scenario("2d", ["terrain.kind=none"]), slots=1)
    b = sim.BufferSizes.for_model(pm)
    assert b.nconmax % 32 == 0 and b.njmax % 32 == 0 and b.nconmax >= 32 and b.njmax >= 4 * b.nconmax
    assert b.doubled() == sim.BufferSizes(2 * b.nconmax, 2 * b.njmax)
    assert sim.round_up(33) == 64 and sim.round_up(32) == 32


def test_overflow_growth_keeps_the_state():
    """The same model as the rollout tests (one walker, flat 2d): buffers far too small overflow;
    a growth doubles them and carries every world's state into the new data; past the limit it
    raises naming the sizes."""
    pm = scene.build_population([walker()], load_scenario("2d", ["terrain.kind=none"]), slots=1)
    s = sim.WarpSim(pm.model, E, sim.BufferSizes(1, 4), "cpu")
    with s.scope():
        s.data.ctrl.fill_(1.0)
        for _ in range(40):  # the walker falls onto the plane: more than one contact per world
            s.step()
    assert s.overflow().hard
    before = {k: getattr(s.data, k).numpy().copy() for k in sim.STATE_FIELDS}
    old = s.data
    s.grow(2, "test", keep_state=True)
    assert s.data is not old and s.buffers == sim.BufferSizes(2, 8) and s.growths == 1 and s.graph is None
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(s.data, k).numpy(), v)
    s.grow(2, "test")
    with pytest.raises(sim.PhysicsOverflowError, match="test: .* nconmax=4, njmax=16 per world after 2 doublings"):
        s.grow(2, "test")


def test_capture_and_launch_replay_the_step():
    """A captured step replayed equals the same steps run uncaptured (Warp's CPU graph here)."""
    pm = scene.build_population([walker()], load_scenario("2d", ["terrain.kind=none"]), slots=1)
    runs = []
    for captured in (True, False):
        s = sim.WarpSim(pm.model, E, sim.BufferSizes.for_model(pm), "cpu")
        with s.scope():
            s.data.ctrl.fill_(0.5)
        if captured:
            assert s.capture(s.step, warm_up=lambda s=s: (s.step(), s.reset(), s.data.ctrl.fill_(0.5)))
        for _ in range(10):
            s.launch(s.step)
        assert not s.overflow().hard
        runs.append(s.data.qpos.numpy().copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(runs[0] - pm.model.qpos0).max() > 1e-4  # the body moved


def test_episode_states_do_not_depend_on_the_graph_chunk(monkeypatch):
    """The episode replayed as 5-step graphs (the default) or as one 10-step graph: the same
    kernels in the same order, so the same final states to the bit (Warp CPU device)."""
    from tame_warp import rollout

    sc = load_scenario("2d", ["rollout.steps=10", "terrain.kind=none"])
    bodies = [walker(), walker()]
    labels = [np.array([[0, 1, 2], [3, 2, 1]]), np.array([[1, 1, 0], [2, 3, 3]])]
    runs = []
    for most in (5, 10):
        monkeypatch.setattr(rollout, "graph_chunk", lambda steps, most=most: sim.graph_chunk(steps, most))
        r = rollout.collect(bodies, sc, 2, np.random.default_rng(0), backend="mjwarp", device="cpu", labels=labels)
        assert r.graph_captured
        runs.append(np.stack(r.states))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(runs[0][:, 0] - runs[0][:, 1]).max() > 1e-3  # other primitives, other ends: it stepped
