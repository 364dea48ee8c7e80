"""NGE-like and NGE-Pruning: node tracking through mutation, the graph policy and its weight
inheritance, the loop's run directory, resume, bad input. Runs on the Warp CPU device."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
import yaml
from bodies import arm, walker
from commands import run_module

from tame_warp import morphology as M
from tame_warp.evaluate.env import BodyVecEnv
from tame_warp.evaluate.ppo import PPOConfig
from tame_warp.evolve import nge
from tame_warp.evolve.graph_policy import GraphPolicyModel, graph_spec, inherit_state, rsl_cfg
from tame_warp.morphology._work import Work
from tame_warp.scenarios import load_scenario

SMOKE = ["preset=smoke", "generations=2", "progress=false"]


@pytest.fixture(autouse=True)
def _nge_threads(one_torch_thread):
    """Every test here runs torch on one thread, as the NGE loop does (conftest.one_torch_thread)."""


def _cli(*words, timeout=900, env=None):
    return run_module("tame_warp.evolve", *words, timeout=timeout, env=env)


# ---- node identity through mutation -------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["2d", "3d", "reach", "cheetah"])
def test_mutate_tracked_makes_the_same_child_and_a_consistent_node_map(scenario):
    sc = load_scenario(scenario)
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    body = M.sample(sc, np.random.default_rng(1))
    grown = removed = 0
    for _ in range(40):
        child = M.mutate(body, sc, r1)
        tracked, origin = M.mutate_tracked(body, sc, r2)
        assert tracked.to_dict() == child.to_dict()  # the same random draws
        assert len(origin) == child.num_nodes
        kept = [o for o in origin if o >= 0]
        assert kept == sorted(set(kept)) and origin[0] == 0  # order kept, the root stays
        for i, o in enumerate(origin):
            if o >= 0 and i > 0:  # an old node hangs on (the descendant of) its old parent
                assert origin[child.nodes[i].parent] == body.nodes[o].parent
        grown += origin.count(-1)
        removed += body.num_nodes - len(kept)
        body = child
    if scenario != "cheetah":
        assert grown and removed, "40 mutations should grow and remove limbs"
    else:
        assert origin == list(range(child.num_nodes))


def _removed_and_added():
    """walker: nodes 0 torso, 1 leg, 2 leg, 3 foot (on 1); joints at nodes 1, 2, 3.
    removed: leg 2 dropped (the foot becomes node 2); added: a new foot on leg 2 (node 4)."""
    w = Work.from_body(walker())
    w.remove({2})
    removed = (w.to_body(), list(w.origin))
    w = Work.from_body(walker())
    w.add(2, (0.3, 0.0, 0.0), 0.04, 1.0, "hinge_y", 40.0, 60.0)
    added = (w.to_body(), list(w.origin))
    return removed, added


def test_work_tracks_removed_and_added_nodes():
    (rb, ro), (ab, ao) = _removed_and_added()
    assert ro == [0, 1, 3] and rb.nodes[2].parent == 1
    assert ao == [0, 1, 2, 3, -1]


# ---- the graph policy ---------------------------------------------------------------------------
def _env(body, scenario, n=2, **kw):
    sc = load_scenario(scenario)
    tasks = nge.tasks_for(sc)
    multi = len(tasks) > 1
    return BodyVecEnv(body, sc, tasks, n, device="cpu", seed=0, cycle=multi, onehot=multi, **kw), sc


def _models(env, body, sc, actor_state=None):
    import contextlib
    import io

    from rsl_rl.algorithms import PPO

    cfg = rsl_cfg(PPOConfig(envs=env.num_envs, steps_per_env=4), graph_spec(body, sc, env.obs_layout()))
    with contextlib.redirect_stdout(io.StringIO()):
        alg = PPO.construct_algorithm(env.get_observations(), env, cfg, "cpu")
    if actor_state is not None:
        alg.actor.load_state_dict(actor_state)
    return alg


@pytest.mark.parametrize("scenario,body", [("2d", walker()), ("reach", arm()), ("push", arm("push"))])
def test_node_inputs_gather_the_right_observations(scenario, body):
    env, sc = _env(body, scenario)
    lay = env.obs_layout()
    assert lay["joint_nodes"] == body.joint_nodes()
    alg = _models(env, body, sc)
    actor = alg.actor
    assert isinstance(actor, GraphPolicyModel) and isinstance(alg.critic, GraphPolicyModel)
    obs = env.step(torch.rand(env.num_envs, env.num_actions) * 2 - 1)[0]["policy"]
    feats, _ = M.line_graph(body, sc)
    x = actor.dynamic_features(obs)
    for k, node in enumerate(lay["joint_nodes"]):
        p = body.nodes[node].parent
        want_p = obs[:, 6 * p : 6 * p + 6] if p >= 0 else torch.zeros(env.num_envs, 6)
        torch.testing.assert_close(x[:, k, :6], want_p)
        torch.testing.assert_close(x[:, k, 6:12], obs[:, 6 * node : 6 * node + 6])
        j0 = lay["joint"][0] + 2 * k
        torch.testing.assert_close(x[:, k, 12:14], obs[:, j0 : j0 + 2])
        e0, ne = lay["extra"]
        torch.testing.assert_close(x[:, k, 14:], obs[:, e0 : e0 + ne])
    full = actor.node_inputs(obs)
    torch.testing.assert_close(full[0, :, -feats.shape[1] :], torch.from_numpy(feats))
    h0, nh = lay["onehot"]
    assert nh == (3 if scenario == "2d" else 6 if scenario == "push" else 0)
    if nh:
        torch.testing.assert_close(full[:, 0, x.shape[2] : x.shape[2] + nh], obs[:, h0 : h0 + nh])
    # SPEC 4, 5, 8: GraphConv's sum over the doubled line-graph edges, 2 per neighbour
    _, ei = M.line_graph(body, sc)
    row = {n: i for i, n in enumerate(body.joint_nodes())}
    want = torch.zeros(len(lay["joint_nodes"]), len(lay["joint_nodes"]))
    env_k = {row[n]: k for k, n in enumerate(lay["joint_nodes"])}
    for s_, t_ in ei.T.tolist():
        want[env_k[t_], env_k[s_]] = 2.0
    torch.testing.assert_close(actor.adj, want)
    torch.testing.assert_close(alg.critic.adj, want)
    act = alg.act(env.get_observations())
    assert act.shape == (env.num_envs, env.num_actions)
    assert alg.critic(env.get_observations()).shape == (env.num_envs, 1)


@pytest.mark.slow
def test_weight_inheritance_maps_joints_when_a_limb_is_removed_or_added():
    parent = walker()
    env, sc = _env(parent, "2d")
    alg = _models(env, parent, sc)
    std = torch.tensor([0.3, 0.5, 0.7])  # joints at nodes 1, 2, 3
    with torch.no_grad():
        alg.actor.distribution.std_param.copy_(std)
    pstate = alg.actor.state_dict()
    (rb, ro), (ab, ao) = _removed_and_added()
    cases = [
        (rb, ro, [0.3, 0.7]),  # leg 2 gone: the foot (parent node 3) keeps 0.7
        (ab, ao, [0.3, 0.5, 0.7, 0.5]),
    ]  # a new joint gets the mean of the parent's stds
    for child, origin, want in cases:
        cstate = inherit_state(pstate, parent.joint_nodes(), child.joint_nodes(), origin)
        cenv, _ = _env(child, "2d")
        calg = _models(cenv, child, sc, cstate)  # loads strictly into the child's own model
        torch.testing.assert_close(calg.actor.distribution.std_param.detach(), torch.tensor(want))
        for k, v in pstate.items():  # every shared weight copied unchanged
            if "std" not in k:
                torch.testing.assert_close(calg.actor.state_dict()[k], v)
        calg.act(cenv.get_observations())
        torch.testing.assert_close(calg.actor.output_std[0], torch.tensor(want))
        cenv.close()
    # through the loop's helper (a critic too), on a real mutation
    state = {"actor": pstate, "critic": alg.critic.state_dict(), "lr": 1e-3, "joint_nodes": parent.joint_nodes()}
    child, origin = M.mutate_tracked(parent, sc, np.random.default_rng(3))
    cs = nge.child_state(state, child, origin)
    assert cs["actor"]["distribution.std_param"].shape == (child.num_joints,)
    for k, n in enumerate(child.joint_nodes()):
        if origin[n] >= 0:
            assert float(cs["actor"]["distribution.std_param"][k]) == float(std[parent.joint_nodes().index(origin[n])])


def test_finetune_runs_ppo_and_its_fitness_is_the_mean_of_the_last_nine_episodes(monkeypatch):
    """SPEC 5: NGE's fitness is the mean of the last 9 training episodes. Derived here from the
    env's step rewards alone: an episode's return is the sum of its rewards, episodes in the order
    they finished (ties within a step by world, docs/evaluation.md's order)."""
    real_step, seen = BodyVecEnv.step, []

    def step(self, actions):
        out = real_step(self, actions)
        seen.append((out[1].numpy().astype(np.float64), out[2].numpy() > 0))
        return out

    monkeypatch.setattr(BodyVecEnv, "step", step)
    sc = load_scenario("reach")
    # 4 worlds x 300 steps of 100-step episodes: 12 episodes, the last 9 cut a step's finishers
    state, st = nge.finetune(arm(), sc, None, 1200, envs=4, steps_per_env=20, seed=0, device="cpu")
    assert st.env_steps == 1200 and len(seen) == 300
    running, finished = np.zeros(4), []
    for rew, done in seen:
        running += rew
        for w in np.flatnonzero(done):
            finished.append(running[w])
            running[w] = 0.0
    assert len(finished) >= 12 and st.episodes == len(finished)
    assert st.tail_mean(nge.LAST_EPISODES) == pytest.approx(np.mean(finished[-9:]), rel=1e-4)
    assert np.mean(finished[-9:]) != pytest.approx(np.mean(finished), rel=1e-3)  # the cut matters here
    monkeypatch.setattr(BodyVecEnv, "step", real_step)
    state2, st2 = nge.finetune(arm(), sc, state, 400, envs=4, steps_per_env=20, seed=1, device="cpu")
    assert any(not torch.equal(state["actor"][k], state2["actor"][k]) for k in state["actor"])


@pytest.mark.parametrize("scenario,body,smaller", [("2d", walker(), 3), ("reach", arm(), 3)])
def test_padded_env_has_one_shape_per_scenario_and_the_same_dynamics(scenario, body, smaller):
    """nge.fixed_sizes: a padded env (parked limbs and hinges, gear 0, no contacts) gives every
    body of a scenario the same model sizes, and observes and moves the body as the unpadded one:
    the same obs layout, the same first observation (reset noise included), the same states after
    30 random actions up to float32 rounding."""
    cut = Work.from_body(body)
    cut.remove({smaller})
    small = cut.to_body()
    padded, sc = _env(body, scenario, pad=True)
    plain, _ = _env(body, scenario)
    small_padded, _ = _env(small, scenario, pad=True)
    assert padded.pm.sizes() == small_padded.pm.sizes() != plain.pm.sizes()
    assert padded.pm.model.nv > plain.pm.model.nv
    assert (padded.num_obs, padded.num_actions) == (plain.num_obs, plain.num_actions)
    assert padded.obs_layout() == plain.obs_layout()
    torch.testing.assert_close(padded.get_observations()["policy"], plain.get_observations()["policy"])
    gen = torch.Generator().manual_seed(3)
    for _ in range(30):
        a = torch.rand(plain.num_envs, plain.num_actions, generator=gen) * 2 - 1
        (o1, r1, d1, _), (o2, r2, d2, _) = padded.step(a), plain.step(a)
        torch.testing.assert_close(o1["policy"], o2["policy"], rtol=1e-4, atol=1e-4)
        torch.testing.assert_close(r1, r2, rtol=1e-4, atol=1e-4)
        assert torch.equal(d1, d2)
    assert padded.cfg["pad"] and not plain.cfg["pad"]
    for e in (padded, plain, small_padded):
        e.close()


def test_worker_pool_fine_tunes_as_this_process_does():
    """nge.workers: a spawned worker's fine-tuning of a job equals this process's, to the bit
    (the job's seed fixes every draw), and the pool keeps the jobs' order."""
    sc = load_scenario("reach")
    base = dict(sc=sc, state=None, steps=200, envs=2, steps_per_env=20, hidden=16, device="cpu", mixed_precision=False)
    jobs = [
        nge.FinetuneJob(body=arm(), seed=3, pad=False, **base),
        nge.FinetuneJob(body=arm(), seed=4, pad=True, **base),
    ]
    here = [nge.run_job(j) for j in jobs]
    pool = nge.FinetunePool(2, 1)
    try:
        there = pool.map(jobs)
    finally:
        pool.close()
    for (s1, r1), (s2, r2) in zip(here, there):
        assert s1["actor"].keys() == s2["actor"].keys()
        for part in ("actor", "critic"):
            for k in s1[part]:
                assert torch.equal(s1[part][k], s2[part][k]), (part, k)
        assert np.array_equal(r1.returns, r2.returns) and r1.env_steps == r2.env_steps == 200
    assert not np.array_equal(here[0][1].returns, here[1][1].returns)  # the seeds matter


def test_population_split_and_rollout_length():
    assert nge.population_split(24) == (14, 5, 4, 1)
    assert sum(nge.population_split(8)) == 8
    assert nge.rollout_length(1400) == 175 and nge.rollout_length(400) == 50 and nge.rollout_length(500) == 50


def test_value_net_learns_and_thompson_masks_are_fixed():
    sc = load_scenario("2d")
    rng = np.random.default_rng(0)
    bodies = [M.sample(sc, rng) for _ in range(72)]
    fit = np.array([b.num_joints for b in bodies], dtype=float)  # something graph-computable
    torch.manual_seed(0)
    net = nge.ValueNet(M.feature_dim(sc), hidden=64)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    gen = torch.Generator().manual_seed(0)
    x, adj, mask = nge.graph_batch(bodies, sc)
    z = torch.tensor((fit - fit.mean()) / fit.std(), dtype=torch.float32)

    def mse() -> float:  # without dropout, against the z-scored targets it is trained on
        net.eval()
        with torch.no_grad():
            return float(torch.mean((net(x, adj, mask) - z) ** 2))

    untrained = mse()
    for _ in range(16):
        nge.train_value(net, opt, bodies, fit, sc, gen)
    # the best constant predicts 0 and scores 1.0: the trained net must explain a fifth of the
    # variance beyond that (measured 0.61, untrained 2.9; a net whose GraphConvs do not train, only
    # its head: 1.04)
    assert mse() < 0.8 < 1.0 < untrained, (mse(), untrained)
    masks = net.thompson_masks(torch.Generator().manual_seed(1))
    a = nge.value_scores(net, bodies[:5], sc, masks)
    b = nge.value_scores(net, bodies[:5], sc, masks)
    np.testing.assert_array_equal(a, b)  # one mask: the same ranking for every candidate
    c = nge.value_scores(net, bodies[:5], sc, net.thompson_masks(torch.Generator().manual_seed(2)))
    assert not np.array_equal(a, c)


def test_value_net_graph_batch_sums_doubled_edges():
    sc = load_scenario("2d")
    body = walker()  # joints 0, 1, 2 at nodes 1, 2, 3: pairs 0-1 (root) and 0-2 (node 1)
    x, adj, mask = nge.graph_batch([body, body], sc)
    want = torch.zeros(3, 3)
    for s_, t_ in [(0, 1), (1, 0), (0, 2), (2, 0)]:
        want[t_, s_] = 2.0
    torch.testing.assert_close(adj[0], want)
    assert mask.all() and x.shape == (2, 3, M.feature_dim(sc))
    _, mean, _ = nge.graph_batch([body], sc, aggr="mean")
    torch.testing.assert_close(mean[0], want / want.sum(-1, keepdim=True))


# ---- the loop -----------------------------------------------------------------------------------
def _check(out: Path, scenario: str, algo: str):
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["run"]["algo"] == algo and cfg["run"]["scenario"] == scenario
    gens = [json.loads(line) for line in (out / "generations.jsonl").read_text().splitlines()]
    bodies = [json.loads(line) for line in (out / "bodies.jsonl").read_text().splitlines()]
    assert [g["generation"] for g in gens] == [0, 1]
    assert [b["id"] for b in bodies] == list(range(len(bodies)))
    P = cfg["run"]["population"]
    keep, top, rest, rand = nge.population_split(P)
    assert len(bodies) == P + top + rest + rand and gens[1]["children"] == top + rest + rand
    for b in bodies:
        M.Morphology.from_dict(b["morphology"])
        assert b["parent_id"] is None or 0 <= b["parent_id"] < b["id"]
    survivors = set(gens[1]["population"]) & set(gens[0]["population"])
    assert len(survivors) == keep
    for i in survivors:  # a kept body is trained and scored again
        assert [h[0] for h in bodies[i]["fitness_history"]] == [0, 1]
    # the fairness rule: as many env steps as TAME's run of the same size
    steps = cfg["run"]["episodes"] * cfg["scenario"]["rollout"]["steps"]
    assert gens[0]["env_steps"] == 2 * P * steps and gens[1]["env_steps"] == P * steps
    assert gens[-1]["total_env_steps"] == gens[0]["planned_env_steps"] == gens[0]["tame_env_steps"]
    best = json.loads((out / "best.json").read_text())
    assert math.isfinite(best["fitness"])
    m = mujoco.MjModel.from_xml_path(str(out / "best.xml"))
    assert m.nu == M.Morphology.from_dict(best["morphology"]).num_joints
    assert (out / "fitness.png").read_bytes()[:4] == b"\x89PNG"
    assert any(f.name.startswith("events.out.tfevents") for f in (out / "tb").iterdir())
    ck = torch.load(out / "checkpoint.pt", map_location="cpu", weights_only=False)
    assert sorted(ck["nge"]["policies"]) == sorted(gens[1]["population"])
    return gens, bodies


@pytest.mark.slow
@pytest.mark.parametrize(
    "scenario,algo,extra", [("2d", "nge", []), ("reach", "nge_prune", ["nge.prune_from=1", "nge.fixed_sizes=true"])]
)
def test_smoke_run_writes_a_valid_run_directory(tmp_path, scenario, algo, extra):
    out = tmp_path / algo
    p = _cli(f"scenario={scenario}", f"algo={algo}", f"out={out}", *SMOKE, *extra)
    assert p.returncode == 0, p.stderr[-3000:]
    gens, _ = _check(out, scenario, algo)
    assert gens[0]["fixed_sizes"] is ("nge.fixed_sizes=true" in extra)  # null = off on the Warp CPU device
    if algo == "nge_prune":
        assert gens[1]["pruned"] and gens[1]["candidates"] == 4 * (gens[1]["children"] - 1)
        assert gens[1]["value_loss"] is not None
    else:
        assert not gens[1]["pruned"]


@pytest.mark.slow
def test_workers_make_the_same_run(tmp_path):
    """nge.workers=2 fine-tunes the bodies in two processes and makes the run of one process:
    the same bodies, parents, fitness histories and generations' fitness."""
    words = ["scenario=reach", "algo=nge", *SMOKE]
    one, two = tmp_path / "one", tmp_path / "two"
    p1 = _cli(*words, f"out={one}")
    p2 = _cli(*words, "nge.workers=2", f"out={two}")
    assert p1.returncode == 0 and p2.returncode == 0, (p1.stderr[-2000:], p2.stderr[-2000:])

    def bodies(out):
        rows = [json.loads(line) for line in (out / "bodies.jsonl").read_text().splitlines()]
        return [(b["morphology"], b["parent_id"], b["fitness_history"]) for b in rows]

    def gens(out):
        rows = [json.loads(line) for line in (out / "generations.jsonl").read_text().splitlines()]
        return [(r["best_fitness"], r["mean_fitness"], r["population"], r["env_steps"]) for r in rows], rows

    assert bodies(one) == bodies(two)
    (g1, r1), (g2, r2) = gens(one), gens(two)
    assert g1 == g2
    assert r1[0]["workers"] == 1 and r2[0]["workers"] == 2


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_bodies(tmp_path):
    words = [
        "scenario=reach",
        "algo=nge_prune",
        "nge.prune_from=1",
        "population=4",
        "episodes=4",
        *SMOKE[1:],
        "preset=smoke",
        "nge.envs=4",
    ]
    ref = tmp_path / "ref"
    assert _cli(*words, f"out={ref}").returncode == 0
    out = tmp_path / "killed"
    p = _cli(*words, f"out={out}", env={"TAME_FAULT_AT": "outputs:1"})
    assert p.returncode != 0 and len((out / "generations.jsonl").read_text().splitlines()) == 2
    p = _cli(*words, f"out={out}", "resume=true")
    assert p.returncode == 0, p.stderr[-3000:]
    assert (out / "bodies.jsonl").read_text() == (ref / "bodies.jsonl").read_text()


@pytest.mark.slow
def test_extended_run_equals_the_longer_run(tmp_path):
    """resume=true generations=G' continues a finished nge run as if it had been started with G'."""
    words = [
        "scenario=reach",
        "algo=nge_prune",
        "nge.prune_from=1",
        "population=4",
        "episodes=4",
        "progress=false",
        "preset=smoke",
        "nge.envs=4",
    ]
    ref = tmp_path / "ref"
    assert _cli(*words, "generations=3", f"out={ref}").returncode == 0
    out = tmp_path / "ext"
    assert _cli(*words, "generations=2", f"out={out}").returncode == 0
    p = _cli(f"out={out}", "resume=true", "generations=1", "progress=false", timeout=120)
    assert p.returncode == 2 and "generations: 1 is below" in p.stderr
    # killed in the extension's first new generation: the extended length was checkpointed, so a
    # resume naming only out finishes the 3-generation run
    p = _cli(f"out={out}", "resume=true", "generations=3", "progress=false", env={"TAME_FAULT_AT": "outputs:2"})
    assert p.returncode != 0 and "extending" in p.stdout
    p = _cli(f"out={out}", "resume=true", "progress=false")
    assert p.returncode == 0, p.stderr[-3000:]
    assert (out / "bodies.jsonl").read_text() == (ref / "bodies.jsonl").read_text()
    assert json.loads((out / "config.json").read_text())["run"]["generations"] == 3
    assert yaml.safe_load((out / "config.yaml").read_text())["run"]["generations"] == 3
    gens = [json.loads(line) for line in (out / "generations.jsonl").read_text().splitlines()]
    ref_gens = [json.loads(line) for line in (ref / "generations.jsonl").read_text().splitlines()]
    assert [g["best_fitness"] for g in gens] == [g["best_fitness"] for g in ref_gens]
    assert gens[0]["planned_env_steps"] == ref_gens[0]["planned_env_steps"] == gens[-1]["total_env_steps"]


@pytest.mark.slow
def test_tame_run_cannot_be_extended(tmp_path):
    """TAME's last generation makes no children, so a longer resume would not be the longer run."""
    out = tmp_path / "tame"
    assert _cli("scenario=reach", "preset=smoke", "generations=1", "progress=false", f"out={out}").returncode == 0
    p = _cli(f"out={out}", "resume=true", "generations=2", "progress=false", timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: generations: 2 differs")


@pytest.mark.parametrize(
    "words,needle",
    [
        (["algo=nge", "nge.envs=0"], "nge.envs"),
        (["algo=nge", "nge.steps=-5"], "nge.steps"),
        (["algo=nge_prune", "nge.candidates=x"], "nge.candidates"),
        (["algo=nge", "nge.fixed_sizes=maybe"], "nge.fixed_sizes"),
        (["algo=nge", "nge.workers=0"], "nge.workers"),
        (["algo=nge2"], "nge_prune"),
    ],
)
def test_bad_nge_input_is_one_line_exit_2(tmp_path, words, needle):
    p = _cli(*words, f"out={tmp_path / 'x'}", "progress=false", timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0]
    assert not (tmp_path / "x").exists()
