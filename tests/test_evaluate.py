"""PPO evaluation: the env's VecEnv contract, its Warp kernels against numpy and its rewards against plain
MuJoCo, PPO learning end to end.

Runs on the Warp CPU device. Bodies: the cheetah (velocity and goal tasks), the reacher on
reach and on push: three model shapes, each compiled once per machine (Warp's kernel cache).
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest
import torch

from tame_warp.evaluate import check_envs, config_from_words, counted_episodes_floor, evaluate, load_body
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


# ---- SPEC 6's rewards against plain MuJoCo on a model the test writes -----------------------
def _spec_mjcf(body, density: float = 1000.0) -> str:
    """MJCF of `body` written from SPEC 2 and 3 alone (not by tame_warp.scene): capsules from each
    limb's start along its world-frame extent, a child's frame at attachment x its parent's extent,
    no frame rotated; a planar root slides in x and z and hinges about y, at height 0.1 - min_z
    (the lowest centre-line end point at rest, flat ground); an arm's base is welded at (0, 0, 0.1);
    hinges about world y (locomotion) or z (arms); a site at the last limb's end (an arm's tip);
    push's two 0.2 m boxes on slides x, y, z at (0.9, +-0.65). qpos in that order."""
    arm = body.nodes[0].joint is None and body.scenario in ("reach", "push")
    starts = [np.zeros(3)]
    for n in body.nodes[1:]:
        starts.append(starts[n.parent] + n.attachment * np.asarray(body.nodes[n.parent].extent))
    ends = [s + np.asarray(n.extent) for s, n in zip(starts, body.nodes)]
    min_z = min(0.0, *(p[2] for p in starts + ends))
    axis = "0 0 1" if arm else "0 1 0"

    def limb(i: int) -> str:
        n = body.nodes[i]
        e = " ".join(f"{v:.17g}" for v in n.extent)
        if i == 0:
            pos = f"0 0 {0.1 if arm else 0.1 - min_z:.17g}"
            joints = (
                ""
                if arm
                else '<joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/><joint type="hinge" axis="0 1 0"/>'
            )
        else:
            pos = " ".join(f"{v:.17g}" for v in n.attachment * np.asarray(body.nodes[n.parent].extent))
            joints = "" if n.joint.type == "fixed" else f'<joint type="hinge" axis="{axis}"/>'
        kids = "".join(limb(k) for k, c in enumerate(body.nodes) if c.parent == i and k > 0)
        tip = f'<site name="tip" pos="{e}"/>' if i == body.num_nodes - 1 else ""
        return (
            f'<body name="n{i}" pos="{pos}">{joints}'
            f'<geom type="capsule" fromto="0 0 0 {e}" size="{n.radius:.17g}" density="{density:.17g}"/>{tip}{kids}</body>'
        )

    boxes = ""
    if body.scenario == "push":
        for i, y in enumerate((0.65, -0.65)):
            slides = "".join(f'<joint type="slide" axis="{a}"/>' for a in ("1 0 0", "0 1 0", "0 0 1"))
            boxes += f'<body name="box{i}" pos="0.9 {y} 0">{slides}<geom name="box{i}" type="box" size=".1 .1 .1" pos="0 0 .1"/></body>'
    return f"<mujoco><worldbody>{limb(0)}{boxes}</worldbody></mujoco>"


def _plain_mujoco(body, total_mass: float | None = None):
    m = mujoco.MjModel.from_xml_string(_spec_mjcf(body))
    if total_mass is not None:  # SPEC 2: the cheetah's uniform density makes it 14 kg
        m = mujoco.MjModel.from_xml_string(_spec_mjcf(body, 1000.0 * total_mass / m.body_mass.sum()))
    return m, mujoco.MjData(m)


def _spec6_rewards(env, m, d, state, tasks) -> tuple[np.ndarray, np.ndarray]:
    """(rewards, bonus paid) of SPEC 6 for every world of `state`, from plain MuJoCo: each world's
    qpos and qvel set in the test's model, `mj_forward`, `mj_subtreeVel`."""
    root = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "n0")
    tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
    rewards, hits = np.zeros(env.num_envs), np.zeros(env.num_envs, dtype=bool)
    for w in range(env.num_envs):
        task = tasks[int(state["task_of"][w])]
        d.qpos[:], d.qvel[:] = state["qpos"][w], state["qvel"][w]
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        goal = np.asarray(state["goal"][w], dtype=np.float64)
        if task.kind == "velocity":
            r = float(np.clip(d.subtree_linvel[root] @ np.array(task.direction), *task.clip))
            hit = False
        elif task.kind == "reach":
            dist = np.linalg.norm(d.site_xpos[tip] - goal)
            r, hit = -dist, dist < 0.1
        else:
            box = d.geom_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"box{task.box}")]
            dist = np.linalg.norm(box - goal)
            r, hit = -dist - 0.5 * np.linalg.norm(box - d.site_xpos[tip]), dist < 0.05
        rewards[w], hits[w] = r + (100.0 if hit else 0.0), hit
    return rewards, hits


def _check_rewards_against_mujoco(env, m, d, steps, rng, kick=None):
    """Random actions for `steps` steps (after `kick(qvel)` edits the start velocities); every
    step's reward of every world that did not finish equals SPEC 6's from plain MuJoCo."""
    assert m.nq == env.pm.model.nq and m.nv == env.pm.model.nv
    if kick is not None:
        qvel = env.data()["qvel"]
        kick(qvel)
        env.assign("qvel", qvel)
    compared = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, size=(env.num_envs, env.num_actions)).astype(np.float32)
        _, rew, done, _ = env.step(torch.from_numpy(actions))
        want, _ = _spec6_rewards(env, m, d, env.data(), env.tasks)
        keep = ~done.numpy().astype(bool)  # a finished world holds its next episode's start now
        np.testing.assert_allclose(rew.numpy()[keep], want[keep], rtol=1e-4, atol=2e-4)
        compared += int(keep.sum())
    assert compared >= steps * env.num_envs // 2
    return want


def test_velocity_rewards_are_spec6s_in_plain_mujoco():
    """forward, backward, jump on the cheetah: clip(v . direction) with v the root subtree's linear
    velocity (`mj_subtreeVel`); the first worlds start fast enough to be clipped at 10 and -2."""
    env = make_env(cheetah(), "cheetah", ["forward", "backward", "jump"], n=6)
    m, d = _plain_mujoco(cheetah(), total_mass=14.0)
    assert m.body_mass.sum() == pytest.approx(14.0)

    def kick(qvel):  # qvel 0, 1 = the root's slides x and z (SPEC's joint order)
        qvel[0, 0], qvel[1, 0], qvel[2, 1], qvel[5, 1] = 30.0, 30.0, 30.0, -15.0

    rng = np.random.default_rng(0)
    first = _check_rewards_against_mujoco(env, m, d, 1, rng, kick)
    assert first[0] == 10.0 and first[1] == -10.0 and first[2] == 10.0 and first[5] == -2.0
    _check_rewards_against_mujoco(env, m, d, 20, rng)
    env.close()


@pytest.mark.parametrize("scenario", ["reach", "push"])
def test_arm_rewards_are_spec6s_in_plain_mujoco(scenario):
    """reach: -|tip - goal|, +100 within 0.1 m; push: -|box - goal| - 0.5 |box - tip|, +100 within
    0.05 m; the tip the last limb's end, the box its centre; world 0's goal put on its tip so the
    bonus is paid once."""
    names = ["reach"] if scenario == "reach" else ["box1_to_0_0.65", "box2_to_0.9_-1.4"]
    env = make_env(reacher(scenario), scenario, names)
    m, d = _plain_mujoco(reacher(scenario))
    rng = np.random.default_rng(1)
    if scenario == "push":  # SPEC 6's goals for box 1 and box 2, at the boxes' centre height
        np.testing.assert_allclose(env.data()["goal"][:2], [[0.0, 0.65, 0.1], [0.9, -1.4, 0.1]], atol=1e-6)
    else:
        goal = env.data()["goal"]
        tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
        d.qpos[:] = env.data()["qpos"][0]
        mujoco.mj_kinematics(m, d)
        goal[0] = d.site_xpos[tip]
        env.assign("goal", goal)
        assert _spec6_rewards(env, m, d, env.data(), env.tasks)[1].tolist() == [True] + [False] * (N - 1)
        # one step later world 0's tip is still within 0.1 m: -distance + 100, and the episode ends
        _, rew, done, _ = env.step(torch.zeros(N, env.num_actions))
        assert done[0] == 1 and 99.9 < rew[0] <= 100.0
    _check_rewards_against_mujoco(env, m, d, 15, rng)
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


# Reach with 50-step episodes: a task PPO learns on the CPU in seconds (SPEC 6's reward, -|tip -
# goal| per step, a goal drawn per episode), so a trained policy must beat untrained ones by far
REACH_LEN, REACH_ITERATIONS = 50, 30


@torch.no_grad()
def _mean_return(alg, env) -> tuple[float, float]:
    """(mean, standard error) over the env's worlds of the policy's mean-action return over one
    REACH_LEN-step episode from a reset."""
    alg.eval_mode()
    policy = alg.get_policy()
    obs = env.reset()
    total = torch.zeros(env.num_envs)
    for _ in range(REACH_LEN):
        obs, rew, _, _ = env.step(policy(obs))
        total += rew
    return float(total.mean()), float(total.std()) / math.sqrt(env.num_envs)


def test_ppo_learns_to_reach():
    """A policy PPO trained for 30 iterations (15,360 steps) reaches better than each of 4
    untrained policies by over 3 standard errors of the difference: a PPO that never updates, or
    climbs the wrong way, stays where the untrained ones are (measured: trained -16 to -22 over
    seeds 0-3, untrained -34 to -43)."""
    from tame_warp.evaluate.ppo import construct_algorithm

    sc = load_scenario("reach")
    task = dataclasses.replace(T.TASKS["reach"], episode_length=REACH_LEN)
    env = BodyVecEnv(reacher("reach"), sc, [task], 32, device="cpu", seed=3)
    judge = BodyVecEnv(reacher("reach"), sc, [task], 256, device="cpu", seed=5)
    cfg = PPOConfig(envs=env.num_envs, steps_per_env=16)
    untrained = []
    for seed in range(4):
        torch.manual_seed(seed)
        untrained.append(_mean_return(construct_algorithm(env, cfg.rsl_cfg()), judge))
    res, alg = train(env, REACH_ITERATIONS * env.num_envs * cfg.steps_per_env, cfg, seed=0)
    assert res.iterations == REACH_ITERATIONS and res.env_steps == REACH_ITERATIONS * 32 * 16
    assert res.episodes > 200 and np.isfinite(res.max_ma25_return)
    trained = _mean_return(alg, judge)
    best = max(untrained)
    margin = 3.0 * math.hypot(trained[1], best[1])
    assert trained[0] > best[0] + margin, (trained, untrained)
    env.close()
    judge.close()


def test_evaluate_writes_eval_json_and_resumes(tmp_path):
    out = tmp_path / "ev"
    # 2 worlds x 800 steps: at least one whole 400-step reach episode each after the first (check_envs)
    kw = dict(tasks=["reach"], steps=2 * 25 * 32, envs=2, seed=1, video=False, log=lambda *_: None)
    rep = evaluate("reacher", "reach", out, **kw)
    on_disk = json.loads((out / "eval.json").read_text())
    assert on_disk["scenario"] == "reach" and on_disk["body"] == "reacher"
    assert set(on_disk["tasks"]) == {"reach"} and on_disk["tasks"]["reach"]["env_steps"] == 1600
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
        (["body=cheetah", "envs=512"], "envs"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(words, field):
    p = subprocess.run([sys.executable, "-m", "tame_warp.evaluate", *words], capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip() and not ln.startswith("Warp CUDA")]
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}:"), p.stderr


def test_counted_episodes_floor_by_hand():
    forward = T.resolve(load_scenario("2d"), ["forward"])[0]  # 1000-step episodes
    push = T.resolve(load_scenario("push"), None)[0]  # 400-step episodes, 200k steps
    # 64 worlds x 32 steps: 245 iterations = 7,840 steps a world; 7 whole episodes, the first left out
    assert counted_episodes_floor(forward, 500_000, 64, 32) == 64 * 6
    # 512 worlds: 31 iterations = 992 steps a world, not one whole episode after the first
    assert counted_episodes_floor(forward, 500_000, 512, 32) == 0
    # one world counts from its reset: 500 episodes, as SB3's single environment
    assert counted_episodes_floor(forward, 500_000, 1, 1000) == 500
    # push at 512 worlds: 13 iterations = 416 steps a world (the GPU study of 2026-12-22 counted 14-26)
    assert counted_episodes_floor(push, 200_000, 512, 32) == 0
    check_envs([forward], {"forward": 500_000}, PPOConfig(envs=252))
    with pytest.raises(
        ConfigError, match=r"^envs: 253 worlds may count no episode .* allowed: an integer in \[1, 252\]$"
    ):
        check_envs([forward], {"forward": 500_000}, PPOConfig(envs=253))
    with pytest.raises(ConfigError, match=r"allowed: an integer in \[1, 1\]$"):  # 2 worlds: 512 steps each
        check_envs([forward], {"forward": 1_000}, PPOConfig(envs=2))
    with pytest.raises(ConfigError, match=r"allowed: none"):  # one world: 512 steps, half an episode
        check_envs([forward], {"forward": 500}, PPOConfig(envs=2))
    check_envs([forward], {"forward": 1_000}, PPOConfig(envs=1, steps_per_env=1000))  # one world: from its reset
