"""PPO evaluation: the env's VecEnv contract, its Warp kernels against numpy, PPO end to end.

Runs on the Warp CPU device. Bodies: the cheetah (velocity and goal tasks), the reacher on
reach and on push: three model shapes, each compiled once per machine (Warp's kernel cache).
"""

from __future__ import annotations

import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest
import torch

from tame_warp.evaluate import config_from_words, evaluate, load_body
from tame_warp.evaluate import tasks as T
from tame_warp.evaluate.env import BodyVecEnv
from tame_warp.evaluate.ppo import PPOConfig, max_moving_average, train
from tame_warp.kernels import env as K
from tame_warp.morphology import cheetah, reacher
from tame_warp.scenarios import ConfigError, load_scenario
from tame_warp.sim import UNSTABLE_THRESHOLD

N = 6


def make_env(body, scenario, names, n=N, **kw):
    sc = load_scenario(scenario)
    return BodyVecEnv(body, sc, T.resolve(scenario, names), n, device="cpu", seed=3, **kw)


@pytest.fixture(scope="module")
def cheetah_env():
    env = make_env(cheetah(), "cheetah", ["forward"])
    yield env
    env.close()


def _step_and_check(env: BodyVecEnv, rng: np.random.Generator, steps: int = 5) -> None:
    """Step with random actions; after every step compare reward, ctrl and observation with the
    numpy references evaluated on the state the env holds (no world may finish meanwhile)."""
    lay, tab = env.layout, env.task_table
    for _ in range(steps):
        before = env.data()
        actions = rng.uniform(-1.5, 1.5, size=(env.num_envs, env.num_actions)).astype(np.float32)
        obs, rew, done, extras = env.step(torch.from_numpy(actions))
        after = env.data()
        assert not done.any(), "a world finished during the kernel check"
        ctrl = K.apply_actions_np(actions, lay["actuator"], np.zeros_like(after["ctrl"]))
        np.testing.assert_allclose(after["ctrl"], ctrl, atol=1e-6)
        ref = K.reward_done_np(
            after,
            lay,
            tab,
            after["task_of"],
            after["goal"],
            before["prev_dist"],
            before["ep_step"],
            before["ep_return"],
            env.max_episode_length,
            UNSTABLE_THRESHOLD,
        )
        np.testing.assert_allclose(rew.numpy(), ref["reward"], rtol=1e-4, atol=1e-4)
        np.testing.assert_array_equal(after["ep_step"], ref["ep_step"])
        np.testing.assert_allclose(after["ep_return"], ref["ep_return"], rtol=1e-4, atol=1e-3)
        want = K.observe_np(after, lay, tab, after["task_of"], after["goal"], env.cfg["onehot"])
        np.testing.assert_allclose(obs["policy"].numpy(), want, rtol=1e-4, atol=1e-5)
        assert (extras["time_outs"] == 0).all()


@pytest.mark.slow
def test_vecenv_contract_and_time_limit():
    env = make_env(cheetah(), "cheetah", ["forward"], n=4)
    obs = env.reset()
    assert set(obs.keys()) == {"policy"} and obs["policy"].shape == (4, env.num_obs)
    # 8 limbs x 6 + 6 joints x 2, no task extras for a velocity task
    assert env.num_obs == 6 * 8 + 2 * 6 and env.num_actions == 6
    assert env.stats.graph_captured
    env.episode_length_buf.copy_(
        torch.tensor([0, 0, env.max_episode_length - 2, env.max_episode_length - 1], dtype=torch.int32)
    )
    zeros = torch.zeros(4, env.num_actions)
    _, _, d1, e1 = env.step(zeros)
    assert d1.tolist() == [0, 0, 0, 1] and e1["time_outs"].tolist() == [0, 0, 0, 1]
    assert e1["episode_length"][3] == env.max_episode_length
    _, _, d2, e2 = env.step(zeros)
    assert d2.tolist() == [0, 0, 1, 0] and e2["time_outs"].tolist() == [0, 0, 1, 0]
    st = env.data()
    assert st["ep_step"].tolist() == [2, 2, 0, 1]  # world 3 restarted one step ago
    # a reset world is back at the start: hinges within 6 reset-noise std (SPEC 3: 0.001) of
    # qpos0, perturbed (not exactly at rest), and only hinges get noise
    q0 = env.pm.model.qpos0
    m = env.pm.model
    hinge = m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
    assert set(env.layout["noise_qpos"].tolist()) == set(m.jnt_qposadr[hinge].tolist())
    assert set(env.layout["noise_dof"].tolist()) == set(m.jnt_dofadr[hinge].tolist())
    assert (~hinge).any()  # the planar root's slides exist and get none
    dq = np.abs(st["qpos"][2, env.layout["noise_qpos"]] - q0[env.layout["noise_qpos"]])
    assert dq.max() < 0.006 and dq.max() > 0.0
    assert np.isfinite(st["qpos"]).all()
    env.close()


def test_velocity_kernels_match_numpy(cheetah_env):
    _step_and_check(cheetah_env, np.random.default_rng(0))


@pytest.mark.parametrize("name", ["backward", "jump", "goal_x+4"])
def test_other_locomotion_tasks_match_numpy(name):
    env = make_env(cheetah(), "cheetah", [name])
    _step_and_check(env, np.random.default_rng(1))
    if name == "jump":
        assert tuple(env.task_table.clip[0]) == (-2.0, 10.0)
    env.close()


def test_3d_free_root_body():
    """A sampled 3d body (free root joint): the +y reward and the layout; reset noise leaves the
    free joint's quaternion alone, so it stays a unit quaternion."""
    from tame_warp.morphology import sample

    sc = load_scenario("3d")
    body = sample(sc, np.random.default_rng(7))
    env = make_env(body, "3d", ["+y"])
    assert env.num_obs == 6 * body.num_nodes + 2 * body.num_joints and env.num_actions == body.num_joints
    _step_and_check(env, np.random.default_rng(4), steps=3)
    env.episode_length_buf.fill_(env.max_episode_length - 1)
    env.step(torch.zeros(env.num_envs, env.num_actions))
    quat = env.data()["qpos"][:, 3:7]
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-5)
    env.close()


def test_reach_kernels_and_goals():
    env = make_env(reacher("reach"), "reach", ["reach"])
    assert env.num_obs == 6 * 4 + 2 * 3 + 3  # 4 bodies with the base, 3 joints, end - goal
    g = env.data()["goal"]
    assert (g[:, 0] >= 0.5).all() and (g[:, 0] <= 1.5).all() and (np.abs(g[:, 1]) <= 0.8).all()
    assert len({tuple(np.round(x, 5)) for x in g}) == N  # one goal per world
    _step_and_check(env, np.random.default_rng(2))
    env.close()


@pytest.mark.slow
def test_push_kernels():
    env = make_env(reacher("push"), "push", ["box1_to_0_0.65", "box2_to_0.9_-1.4"])
    assert env.num_obs == 6 * 4 + 2 * 3 + 9
    assert env.data()["task_of"].tolist() == [0, 1, 0, 1, 0, 1]
    _step_and_check(env, np.random.default_rng(3))
    env.close()


def test_success_terminates_and_pays_the_bonus():
    env = make_env(reacher("reach"), "reach", ["reach"], n=2)
    lay = env.layout
    st = env.data()
    tip = K.tip_position_np(st["xpos"], st["xmat"], lay["tip_body"], lay["tip_local"])
    # put world 0's goal on its fingertip: the next step is a success, the episode ends
    goal = st["goal"].copy()
    goal[0] = tip[0]
    env.assign("goal", goal)
    _, rew, done, ex = env.step(torch.zeros(2, env.num_actions))
    assert done.tolist() == [1, 0] and ex["time_outs"].tolist() == [0, 0] and ex["success"][0] == 1
    assert rew[0] > 99.0 and rew[1] < 0
    env.close()


def test_unstable_state_ends_the_episode(cheetah_env):
    env = cheetah_env
    env.reset()
    qvel = env.data()["qvel"]
    qvel[1, :] = np.nan
    env.assign("qvel", qvel)
    _, rew, done, ex = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert ex["unstable"].tolist() == [0, 1, 0, 0, 0, 0] and done[1] == 1 and rew[1] == 0
    assert ex["time_outs"][1] == 0  # an unstable end is a termination, not a time-out
    assert np.isfinite(env.data()["qvel"][1]).all()  # and the world was reset


def test_multitask_cycle_and_onehot():
    env = make_env(cheetah(), "cheetah", ["forward", "backward", "jump"], n=3, cycle=True, onehot=True)
    st = env.data()
    assert st["task_of"].tolist() == [0, 1, 2]
    np.testing.assert_array_equal(st["obs"][:, -3:], np.eye(3))
    env.episode_length_buf.fill_(env.max_episode_length - 1)
    env.step(torch.zeros(3, env.num_actions))
    st = env.data()
    assert st["task_of"].tolist() == [1, 2, 0]
    np.testing.assert_array_equal(st["obs"][:, -3:], np.eye(3)[[1, 2, 0]])
    env.close()


def test_max_moving_average():
    r = np.arange(30, dtype=float)
    best, last = max_moving_average(r)
    assert best == pytest.approx(np.mean(r[5:])) and last == best
    assert max_moving_average(np.array([1.0, 3.0])) == (2.0, 2.0)
    assert np.isnan(max_moving_average(np.zeros(0))[0])
    r = np.zeros(60)
    r[10:35] = 4.0  # one window of 25 holds all the 4s
    assert max_moving_average(r)[0] == pytest.approx(4.0)


def test_ppo_learns_the_first_iterations(cheetah_env):
    cfg = PPOConfig(envs=cheetah_env.num_envs, steps_per_env=16)
    res, alg = train(cheetah_env, 3 * cheetah_env.num_envs * 16, cfg, seed=0)
    assert res.iterations == 3 and res.env_steps == 3 * 16 * N
    assert res.episodes == 0 and np.isnan(res.max_ma25_return)  # 1000-step episodes never finish here
    assert all(torch.isfinite(p).all() for p in alg.actor.parameters())


def test_evaluate_writes_eval_json_and_resumes(tmp_path):
    out = tmp_path / "ev"
    kw = dict(tasks=["reach"], steps=2 * 8 * 32, envs=8, seed=1, video=False, log=lambda *_: None)
    # 400-step reach episodes end early on success; with 512 steps a few may finish
    rep = evaluate("reacher", "reach", out, **kw)
    on_disk = json.loads((out / "eval.json").read_text())
    assert on_disk["scenario"] == "reach" and on_disk["body"] == "reacher"
    assert set(on_disk["tasks"]) == {"reach"} and on_disk["tasks"]["reach"]["env_steps"] == 512
    assert (out / "tasks" / "reach" / "policy.pt").is_file()
    assert on_disk["score"] == rep["score"]
    stamp = (out / "tasks" / "reach" / "result.json").stat().st_mtime_ns
    evaluate("reacher", "reach", out, **kw)  # finished tasks are kept, not re-run
    assert (out / "tasks" / "reach" / "result.json").stat().st_mtime_ns == stamp
    with pytest.raises(Exception, match="other settings"):
        evaluate("reacher", "reach", out, **{**kw, "seed": 2})


def test_bodies_and_tasks_resolve(tmp_path):
    assert [t.name for t in T.resolve("2d", None)] == ["forward", "backward", "jump"]
    assert [t.name for t in T.resolve("3d", "paper")] == ["+x", "-x", "+y", "-y"]
    assert len(T.resolve("push", None)) == 6 and T.resolve("reach", None)[0].steps == 1_000_000
    assert [t.name for t in T.resolve("2d", ["goals"])] == ["goal_x-8", "goal_x-4", "goal_x+4", "goal_x+8"]
    with pytest.raises(ConfigError, match="tasks: 'sideways'"):
        T.resolve("2d", ["sideways"])
    with pytest.raises(ConfigError, match="mix reward kinds"):
        T.resolve("2d", ["forward", "goal_x+4"])
    body, sc, label = load_body("cheetah")
    assert sc == "cheetah" and label == "cheetah"
    with pytest.raises(ConfigError, match="body:"):
        load_body(str(tmp_path / "missing.json"))
    with pytest.raises(ConfigError, match="scenario: the reacher"):
        load_body("reacher", "2d")
    with pytest.raises(ConfigError, match="body: required"):
        config_from_words(["steps=10"])
    with pytest.raises(ConfigError, match="envs: 0 is out of range"):
        config_from_words(["body=cheetah", "envs=0"])


@pytest.mark.parametrize(
    "words,field",
    [
        (["body=cheetah", "steps=-5"], "steps"),
        (["body=cheetah", "colour=red"], "colour"),
        (["body=/nonexistent.json"], "body"),
        (["body=cheetah", "tasks=[forward,fly]"], "tasks"),
        (["body=cheetah", "steps=10", "scale=0.5"], "steps"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(words, field):
    p = subprocess.run([sys.executable, "-m", "tame_warp.evaluate", *words], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip() and not ln.startswith("Warp CUDA")]
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}:"), p.stderr
