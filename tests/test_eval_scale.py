"""The evaluation's scale against the authors' release (issue 34): the paper's PPO preset reaches
rsl-rl as given, and bodies written in the release's format read back the same, through our
reader and through the release's own (``Morphology.load`` in its venv; skipped without it).

The release's venv is found by TAME_RELEASE_PYTHON (a python that imports ``optimal_agents``:
shared/release/README.md says how to build it); the round trip through it is skipped without it.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from tame_warp.evaluate import config_from_words
from tame_warp.evaluate import tasks as T
from tame_warp.evaluate.env import BodyVecEnv
from tame_warp.evaluate.ppo import PPOConfig, construct_algorithm, paper_ppo, run_ppo, sb3_minibatch_indices
from tame_warp.morphology import Morphology, MorphologyError, cheetah, reacher, sample
from tame_warp.morphology.predefined import cheetah_release, reacher_release
from tame_warp.morphology.release_format import (
    from_release_bytes,
    read_release_body,
    release_body_bytes,
    release_kwargs,
    write_release_body,
)
from tame_warp.runs import load_body
from tame_warp.scenarios import ConfigError, load_scenario
from tame_warp.scene import body_model

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def one_cheetah_world():
    sc = load_scenario("cheetah")
    env = BodyVecEnv(cheetah(), sc, T.resolve(sc, ["forward"]), 1, device="cpu", seed=0)
    yield env
    env.close()


def test_paper_preset_reaches_rsl_rl(one_cheetah_world):
    cfg = config_from_words(["body=cheetah", "ppo=paper"]).ppo
    assert cfg == paper_ppo()
    alg = construct_algorithm(one_cheetah_world, cfg.rsl_cfg())
    # read back from rsl-rl's objects, not from our config
    assert alg.storage.num_envs == 1 and alg.storage.num_transitions_per_env == 1000
    assert alg.num_learning_epochs == 8 and alg.num_mini_batches == 8  # 1000 in 128s: 7 + 1 of 104
    assert alg.learning_rate == pytest.approx(3e-4) and alg.schedule == "fixed"
    assert all(g["lr"] == pytest.approx(3e-4) for g in alg.optimizer.param_groups)
    assert (alg.gamma, alg.lam, alg.clip_param) == pytest.approx((0.99, 0.95, 0.2))
    assert alg.entropy_coef == pytest.approx(0.001) and alg.value_loss_coef == pytest.approx(0.5)
    assert alg.max_grad_norm == pytest.approx(0.5)
    assert alg.use_clipped_value_loss is False and alg.normalize_advantage_per_mini_batch is True
    for model in (alg.actor, alg.critic):
        linears = [m for m in model.mlp if isinstance(m, torch.nn.Linear)]
        assert [m.out_features for m in linears[:-1]] == [256, 256]
        assert any(isinstance(m, torch.nn.Tanh) for m in model.modules())
        assert not any(isinstance(m, torch.nn.ELU) for m in model.modules())
        assert not model.obs_normalization  # the paper's SB3 normalises nothing
    # SB3 0.8's net_arch [256, 256]: one trunk for both heads, one gradient clipped as a whole
    a_lin = [m for m in alg.actor.mlp if isinstance(m, torch.nn.Linear)]
    c_lin = [m for m in alg.critic.mlp if isinstance(m, torch.nn.Linear)]
    assert all(a is c for a, c in zip(a_lin[:-1], c_lin[:-1])) and a_lin[-1] is not c_lin[-1]
    actor_params = {id(p) for p in alg.actor.parameters()}
    assert {id(p) for p in alg.critic.parameters()} <= actor_params  # rsl-rl's actor clip covers all
    opt = [p for g in alg.optimizer.param_groups for p in g["params"]]
    assert len(opt) == len({id(p) for p in opt}) == len(actor_params)  # each parameter once
    assert alg.optimizer.defaults["eps"] == pytest.approx(1e-5)
    # SB3's orthogonal init: singular values = the gain; biases 0; a learned log-std at 0
    for layer, gain in ((a_lin[0], math.sqrt(2)), (a_lin[1], math.sqrt(2)), (a_lin[-1], 0.01), (c_lin[-1], 1.0)):
        sv = torch.linalg.svdvals(layer.weight.detach())
        assert torch.allclose(sv, torch.full_like(sv, gain), rtol=1e-4) and not layer.bias.detach().any()
    assert float(alg.actor.distribution.log_std_param.detach().abs().max()) == 0.0
    default = construct_algorithm(one_cheetah_world, PPOConfig(envs=1).rsl_cfg())
    assert not any(p is q for p in default.actor.parameters() for q in default.critic.parameters())
    assert default.optimizer.defaults["eps"] == pytest.approx(1e-8)


def test_paper_preset_keeps_lr_fixed_and_does_not_bootstrap_time_outs(one_cheetah_world):
    env = one_cheetah_world
    cfg = PPOConfig(**{**paper_ppo().__dict__, "steps_per_env": 1000})
    seen: list[dict] = []
    original = None

    def spy(alg):
        nonlocal original
        original = alg.process_env_step

        def step(obs, rew, dones, extras):
            seen.append({"time_outs": "time_outs" in extras, "done": bool(dones.any())})
            return original(obs, rew, dones, extras)

        alg.process_env_step = step

    run, alg = run_ppo(env, cfg.rsl_cfg(), 1000, seed=0, start=spy)
    # one world from a reset: its first 1000-step episode ends at the last step, and counts
    assert run.episodes == 1 and seen[-1]["done"] and len(seen) == 1000
    assert not any(s["time_outs"] for s in seen)  # SB3 0.8 takes the time limit as a termination
    assert alg.learning_rate == pytest.approx(3e-4)  # after an update: no adaptive schedule
    rsl, _ = run_ppo(env, PPOConfig(envs=1, steps_per_env=1000).rsl_cfg(), 1000, seed=0)
    assert rsl.episodes == 1


def test_paper_preset_draws_sb3s_minibatches(one_cheetah_world):
    """SB3 0.8's order: every epoch a fresh permutation of the 1000 steps, seven minibatches of
    128 and one of the 104 left (rsl-rl's own: one permutation reused by every epoch)."""
    env = one_cheetah_world
    _, alg = run_ppo(env, paper_ppo().rsl_cfg(), 1000, seed=0)  # one rollout and update through it
    st = alg.storage
    # the rollout's observations overwritten to say which step they were
    st.observations["policy"][:] = torch.arange(1000, dtype=torch.float32).view(1000, 1, 1)
    torch.manual_seed(3)
    batches = list(st.mini_batch_generator(alg.num_mini_batches, alg.num_learning_epochs))
    sizes = [b.observations["policy"].shape[0] for b in batches]
    assert sizes == [128] * 7 + [104] + [128] * 7 + [104] + ([128] * 7 + [104]) * 6
    epochs = [torch.cat([b.observations["policy"][:, 0] for b in batches[8 * e : 8 * e + 8]]).long() for e in range(8)]
    for order in epochs:  # each epoch covers every step exactly once
        assert torch.equal(order.sort().values, torch.arange(1000))
    assert not torch.equal(epochs[0], epochs[1])  # and is reshuffled
    # the other fields come from the same steps
    b = batches[3]
    assert torch.equal(b.actions, st.actions.flatten(0, 1)[b.observations["policy"][:, 0].long()])
    # rsl-rl's own generator, for contrast: the same order every epoch
    _, plain = run_ppo(env, PPOConfig(**{**paper_ppo().__dict__, "minibatch_size": 0}).rsl_cfg(), 1000, seed=0)
    plain.storage.observations["policy"][:] = torch.arange(1000, dtype=torch.float32).view(1000, 1, 1)
    pb = list(plain.storage.mini_batch_generator(8, 8))
    assert [x.observations["policy"].shape[0] for x in pb] == [125] * 64
    assert torch.equal(pb[0].observations["policy"], pb[8].observations["policy"])


def test_sb3_minibatch_indices_split_as_sb3():
    idx = sb3_minibatch_indices(300, 128, 2, generator=torch.Generator().manual_seed(0))
    assert [len(i) for i in idx] == [128, 128, 44, 128, 128, 44]
    assert torch.equal(torch.cat(idx[:3]).sort().values, torch.arange(300))


def test_preset_keys_given_beside_it_win_and_bad_values_are_refused():
    cfg = config_from_words(["body=cheetah", "ppo=paper", "lr=1e-4", "envs=2"]).ppo
    assert cfg.lr == pytest.approx(1e-4) and cfg.envs == 2 and cfg.schedule == "fixed" and cfg.epochs == 8
    assert cfg.minibatch_size == 128 and cfg.num_minibatches() == 16  # 2 x 1000 steps in 128s
    given = config_from_words(["body=cheetah", "ppo=paper", "minibatches=4"]).ppo
    assert given.minibatch_size == 0 and given.num_minibatches() == 4  # rsl-rl's equal split, as asked
    assert config_from_words(["body=cheetah"]).ppo == PPOConfig()  # the default stays rsl-rl's
    with pytest.raises(ConfigError, match="ppo: 'sb3' is not one of rsl, paper"):
        config_from_words(["body=cheetah", "ppo=sb3"])
    p = subprocess.run(
        [sys.executable, "-m", "tame_warp.evaluate", "body=cheetah", "ppo=sb3"], capture_output=True, text=True
    )
    lines = [ln for ln in p.stderr.splitlines() if ln.strip() and not ln.startswith("Warp CUDA")]
    assert p.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ppo:"), p.stderr


def _bodies() -> list[Morphology]:
    rng = np.random.default_rng(5)
    # the cheetah in 2d's physics too: our Table 1's Human cheetah (outside 2d's ranges, which
    # the writer widens for the release's asserts)
    out = [cheetah(), Morphology("2d", cheetah().nodes), cheetah_release(), reacher(), reacher_release()]
    out.append(reacher_release("push"))
    for sc in ("2d", "3d", "reach"):
        out += [sample(load_scenario(sc), rng) for _ in range(3)]
    return out


def _same_tree(a: Morphology, b: Morphology) -> None:
    """Equal bodies up to node order: our order may be any topological one, the release's is
    depth first, so compare in depth-first order."""

    def dfs(m: Morphology) -> list[tuple]:
        out: list[tuple] = []

        def walk(i: int, parent_pos: int) -> None:
            n = m.nodes[i]
            j = None if n.joint is None else (n.joint.type, float(n.joint.limit), float(n.joint.gear))
            pos = len(out)
            out.append((parent_pos, tuple(float(v) for v in n.extent), float(n.radius), float(n.attachment), j))
            for c in m.children(i):
                walk(c, pos)

        walk(0, -1)
        return out

    assert dfs(a) == dfs(b)


@pytest.mark.parametrize("body", _bodies(), ids=lambda b: b.scenario)
def test_release_format_round_trips_through_our_reader(body, tmp_path):
    path = write_release_body(body, tmp_path / "body")  # the release appends .pkl; so do we
    assert path.name == "body.pkl"
    _same_tree(from_release_bytes(path.read_bytes(), body.scenario), body)


def test_release_format_reader_refuses_other_code():
    evil = pickle.dumps(os.system)  # a global that no release body names
    with pytest.raises(MorphologyError, match="body: not a release body pickle"):
        from_release_bytes(evil, "2d")


def test_release_kwargs_are_the_releases_values():
    kw = release_kwargs(load_scenario("2d"))
    assert kw["two_dim"] and not kw["one_dim"]
    assert kw["geom_kwargs"]["friction"] == [0.6, 0.1, 0.1] and kw["joint_kwargs"] == {
        "damping": 3.5,
        "armature": 0.2,
        "stiffness": 100.0,
    }
    assert kw["node_kwargs"]["gear_range"] == (50.0, 90.0) and kw["node_kwargs"]["joint_range"] == (30.0, 70.0)
    arm = release_kwargs(load_scenario("reach"))
    assert arm["one_dim"] and arm["global_kwargs"]["option.integrator"] == "RK4" and arm["node_kwargs"]["only_end"]
    assert release_kwargs(load_scenario("cheetah"))["global_kwargs"]["compiler.settotalmass"] == 14.0


RELEASE_PYTHON = os.environ.get("TAME_RELEASE_PYTHON")

# Runs in the release's venv: its own reader and MJCF builder on our files, and its predefined
# bodies written by its own Morphology.save.
RELEASE_SIDE = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from dm_control import mjcf
    import optimal_agents.morphology as om
    from optimal_agents.morphology import Morphology
    out = {}
    for name, path in json.loads(sys.argv[1]).items():
        m = Morphology.load(path)
        model = mjcf.Physics.from_mjcf_model(m.construct()).model
        hinge = model.jnt_type == 3
        hinge[:3 if m.two_dim else 0] = False  # the 2d root's hinge (rooty) is not a limb joint
        out[name] = {
            "nodes": [[list(map(float, n.extent)), float(n.radius), float(n._attachment_point), int(n.joint),
                       float(n.joint_limit), float(n.gear)] for n in m.root],
            "num_joints": int(m.num_joints),
            "gear": sorted(float(g) for g in model.actuator_gear[:, 0]),
            "range": sorted(float(r) for r in model.jnt_range[hinge, 1]),
            "mass": float(model.body_mass.sum()),
            "damping": sorted(float(d) for d in model.dof_damping[model.jnt_dofadr[hinge]]),
            "armature": sorted(float(d) for d in model.dof_armature[model.jnt_dofadr[hinge]]),
            "stiffness": sorted(float(d) for d in model.jnt_stiffness[hinge]),
            "friction": sorted(set(float(f) for f in model.geom_friction[1:, 0])),
            "axes": sorted([round(float(v), 6) + 0.0 for v in a] for a in model.jnt_axis[hinge]),
            "timestep": float(model.opt.timestep),
            "integrator": int(model.opt.integrator),
        }
    om.cheetah(mutation_kwargs={}).save(sys.argv[2] + "/cheetah")
    om.reacher(mutation_kwargs={}).save(sys.argv[2] + "/reacher")
    print(json.dumps(out))
    """
)


@pytest.mark.skipif(not RELEASE_PYTHON, reason="TAME_RELEASE_PYTHON (the release's venv) is not set")
def test_release_format_round_trips_through_the_releases_reader(tmp_path):
    bodies = {f"{i}-{b.scenario}": b for i, b in enumerate(_bodies())}
    paths = {k: str(write_release_body(b, tmp_path / k)) for k, b in bodies.items()}
    p = subprocess.run(
        [str(RELEASE_PYTHON), "-c", RELEASE_SIDE, json.dumps(paths), str(tmp_path)],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "disable"},
        cwd=tmp_path,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    got = json.loads(p.stdout.strip().splitlines()[-1])
    codes = {"fixed": 0, "hinge_y": 2, "hinge_z": 3}
    for k, body in bodies.items():
        r = got[k]
        ours = from_release_bytes(open(paths[k], "rb").read(), body.scenario)  # the release's node order
        expect = [
            [
                [float(v) for v in n.extent],
                float(n.radius),
                r["nodes"][i][2] if n.joint is None else float(n.attachment),
                0 if n.joint is None else codes[n.joint.type],
                0.0 if n.joint is None else float(n.joint.limit),
                0.0 if n.joint is None else float(n.joint.gear),
            ]
            for i, n in enumerate(ours.nodes)
        ]
        assert r["nodes"] == expect, k
        assert r["num_joints"] == body.num_joints
        # the release's compiled model against ours: the same joints, motors, mass and physics
        sc = load_scenario(body.scenario)
        pm = body_model(body, sc)
        m = pm.model
        limbs = pm.limb_body[0][pm.node_active[0]]  # the body's limbs alone (push adds two boxes)
        hinge = (m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) & (m.jnt_bodyid > 0)
        if sc.morphology.root == "planar":
            hinge &= np.array([m.joint(i).name.split("_")[-1] != "rooty" for i in range(m.njnt)])
        hinge_ids = [i for i in range(m.njnt) if hinge[i] and m.jnt_limited[i]]
        assert r["gear"] == pytest.approx(sorted(float(g) for g in m.actuator_gear[:, 0]))
        assert r["range"] == pytest.approx(sorted(float(m.jnt_range[i, 1]) for i in hinge_ids))
        assert r["damping"] == pytest.approx(sorted(float(m.dof_damping[m.jnt_dofadr[i]]) for i in hinge_ids))
        assert r["armature"] == pytest.approx(sorted(float(m.dof_armature[m.jnt_dofadr[i]]) for i in hinge_ids))
        assert r["stiffness"] == pytest.approx(sorted(float(m.jnt_stiffness[i]) for i in hinge_ids))
        axes = sorted([round(float(v), 6) + 0.0 for v in m.jnt_axis[i]] for i in hinge_ids)
        assert np.allclose(r["axes"], axes, atol=1e-5), k  # 3d: the parents' limb frames (SPEC 2)
        limb_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] in set(limbs.tolist())]
        assert r["friction"] == pytest.approx(sorted({float(m.geom_friction[g, 0]) for g in limb_geoms}))
        assert r["timestep"] == pytest.approx(m.opt.timestep) and r["integrator"] == int(m.opt.integrator)
        assert r["mass"] == pytest.approx(float(m.body_mass[limbs].sum()), rel=1e-6), k
        if sc.physics.total_mass is not None:
            assert math.isclose(r["mass"], sc.physics.total_mass, rel_tol=1e-6)
    # the release's own predefined bodies, saved by the release, read by us: the paper's Human bodies
    _same_tree(from_release_bytes((tmp_path / "cheetah.pkl").read_bytes(), "cheetah"), cheetah_release())
    _same_tree(from_release_bytes((tmp_path / "reacher.pkl").read_bytes(), "reach"), reacher_release())


def test_release_body_bytes_name_only_the_releases_classes():
    data = release_body_bytes(cheetah())
    assert b"optimal_agents.morphology.node" in data and b"optimal_agents.morphology.morphology" in data
    assert b"tame_warp" not in data  # loading it in the release's venv needs nothing of ours


def test_the_study_yaml_selects_the_preset_per_scenario():
    from tame_warp import study
    from tame_warp.evaluate import config_from_pairs

    cfg = study.parse_study(
        {
            "scenarios": ["2d", "reach"],
            "algos": ["human"],
            "seeds": [0],
            "per_scenario": {"2d": {"eval": {"ppo": "paper"}}},
        }
    )
    specs = {s.id: s for s in study.plan(cfg)}
    ppo_2d = config_from_pairs({**specs["2d-human-s0"].eval, "body": "cheetah"}).ppo
    ppo_reach = config_from_pairs({**specs["reach-human-s0"].eval, "body": "reacher"}).ppo
    assert ppo_2d == paper_ppo() and ppo_reach == PPOConfig()
    with pytest.raises(ConfigError, match="eval.ppo: 'sb3' is not one of rsl, paper"):
        study.plan(study.parse_study({"scenarios": ["2d"], "algos": ["human"], "eval": {"ppo": "sb3"}}))


def _eval_scale():
    spec = importlib.util.spec_from_file_location("eval_scale", ROOT / "benchmarks" / "eval_scale.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_eval_scale_merge_keeps_an_earlier_machines_seeds_and_lets_the_new_win():
    es = _eval_scale()

    def cell(per_seed: dict) -> dict:
        meta = {s: {t: {"episodes": 1} for t in v} | {"ppo": "paper"} for s, v in per_seed.items()}
        return es.make_cell("ours", "b", "body=b", "reach", per_seed, meta)

    old = [cell({0: {"reach": 10.0}, 1: {"reach": 20.0}})]
    new = [cell({1: {"reach": 30.0}, 2: {"reach": 50.0}})]
    (m,) = es.merge_cells(new, old, "reach")
    assert m["tasks"]["reach"]["seeds"] == {0: 10.0, 1: 30.0, 2: 50.0}
    assert m["score"]["mean"] == pytest.approx(30.0) and m["score"]["se"] == pytest.approx(20.0 / math.sqrt(3))
    assert m["runs"]["0"] == {"reach": {"episodes": 1}, "ppo": "paper"}
    # what a collection wrote and read back merges to itself
    again = json.loads(json.dumps(new))
    assert json.loads(json.dumps(es.merge_cells(again, again, "reach"))) == again


def test_eval_scale_writes_every_sets_body_of_ours(tmp_path):
    es = _eval_scale()
    written = {p.name: p for p in es.write_bodies(tmp_path)}
    pkls = {b[1] for _, bodies in es.SETS.values() for b in bodies if b[1] and b[1].endswith(".pkl")}
    assert set(written) == pkls
    for name, (spec, scenario) in es.our_body_files().items():
        where = ROOT / spec
        want = load_body(where if where.is_dir() else spec, scenario)[0]
        _same_tree(read_release_body(written[name], want.scenario), want)
