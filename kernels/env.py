"""Warp module 3: the PPO evaluation environment (tame_warp.evaluate.env).

One body copied across ``nworld`` mujoco_warp worlds. Per step, inside one captured graph:
`apply_actions` (policy actions -> clipped ctrl), mujoco_warp's step and kinematics,
`reward_done` (task reward, success, time-out, instability; the episode's return), `reset_done`
(done worlds back to the start state plus Gaussian noise, a new goal where the task draws one),
the random-number counter (`primitives.advance_step`), kinematics again, then `observe` (the
SPEC 6 observation). Tasks are *data*: rows of a task table (`TaskTable`, on the device as
`TaskArrays`) indexed per world, so one compiled module serves every task and a multi-task env.
The launchers take mujoco_warp ``Data`` and three groups of device arrays: `BodyArrays` (the
body's index maps), `TaskArrays` and `EpisodeArrays` (per-world episode state and outputs).

Random numbers come from ``wp.rand_init(seed, counter * nworld + w)`` where ``counter`` is a
device-side step counter: a replayed graph draws fresh numbers every step.
`apply_actions`, `reward_done` and `observe` have numpy references (``*_np``), compared with the
env's real steps by tests/test_evaluate.py (``test_velocity_kernels_match_numpy``,
``test_other_locomotion_tasks_match_numpy``, ``test_3d_free_root_body``,
``test_reach_kernels_and_goals``, ``test_push_kernels``), and the rewards also against SPEC 6
computed in plain MuJoCo on a model the test writes (``test_velocity_rewards_are_spec6s_in_plain_mujoco``,
``test_arm_rewards_are_spec6s_in_plain_mujoco``); `reset_done` is checked on its effect
(``test_vecenv_contract_and_time_limit``, ``test_unstable_state_ends_the_episode``,
``test_multitask_cycle_and_onehot``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import warp as wp

from .checks import check_shape

wp.set_module_options({"enable_backward": False})

KIND_VELOCITY = 0  # clip(v . direction, lo, hi), v = root subtree COM linear velocity
KIND_REACH = 1  # -|tip - goal| (+ bonus within radius)
KIND_PUSH = 2  # -|box - goal| - 0.5 |box - tip| (+ bonus within radius)
KIND_GOAL = 3  # decrease of the root's xy distance to the goal (+ bonus within radius)
KINDS = {"velocity": KIND_VELOCITY, "reach": KIND_REACH, "push": KIND_PUSH, "goal": KIND_GOAL}
EXTRA_DIMS = {KIND_VELOCITY: 0, KIND_REACH: 3, KIND_PUSH: 9, KIND_GOAL: 2}


@dataclass
class TaskTable:
    """Rows of task parameters (numpy, float32/int32); row i of every field is task i."""

    kind: np.ndarray  # (T,) int32
    direction: np.ndarray  # (T, 3) velocity tasks
    clip: np.ndarray  # (T, 2) velocity tasks: reward clip
    goal_lo: np.ndarray  # (T, 3) goal drawn uniformly in [lo, hi] at reset (lo == hi: fixed goal)
    goal_hi: np.ndarray  # (T, 3)
    box: np.ndarray  # (T,) int32 push: which box (index into box_ids)
    radius: np.ndarray  # (T,) success radius (0 = none)
    bonus: np.ndarray  # (T,) reward added on success
    terminal: np.ndarray  # (T,) int32 1 = success ends the episode

    @property
    def size(self) -> int:
        return int(self.kind.shape[0])


@wp.func
def _tip(xpos: wp.array2d(dtype=wp.vec3), xmat: wp.array2d(dtype=wp.mat33), w: int, body: int, local: wp.vec3):
    return xpos[w, body] + xmat[w, body] * local


@wp.kernel
def _apply_actions(
    actions: wp.array2d(dtype=float),
    actuator: wp.array(dtype=wp.int32),
    ctrl: wp.array2d(dtype=float),
):
    w, j = wp.tid()
    a = actions[w, j]
    if not wp.isfinite(a):
        a = 0.0
    ctrl[w, actuator[j]] = wp.clamp(a, -1.0, 1.0)


@wp.kernel
def _reward_done(
    # state
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    xpos: wp.array2d(dtype=wp.vec3),
    xipos: wp.array2d(dtype=wp.vec3),
    xmat: wp.array2d(dtype=wp.mat33),
    subtree_linvel: wp.array2d(dtype=wp.vec3),
    # body layout
    root: int,
    tip_body: int,
    tip_local: wp.vec3,
    box_ids: wp.array(dtype=wp.int32),
    # tasks
    task_of: wp.array(dtype=wp.int32),
    kind: wp.array(dtype=wp.int32),
    direction: wp.array(dtype=wp.vec3),
    clip: wp.array(dtype=wp.vec2),
    box: wp.array(dtype=wp.int32),
    radius: wp.array(dtype=float),
    bonus: wp.array(dtype=float),
    terminal: wp.array(dtype=wp.int32),
    goal: wp.array(dtype=wp.vec3),
    max_steps: int,
    unstable_at: float,
    # episode bookkeeping (in/out)
    prev_dist: wp.array(dtype=float),
    ep_step: wp.array(dtype=wp.int32),
    ep_return: wp.array(dtype=float),
    # out
    reward: wp.array(dtype=float),
    done: wp.array(dtype=float),
    time_out: wp.array(dtype=float),
    success: wp.array(dtype=float),
    unstable: wp.array(dtype=float),
    last_return: wp.array(dtype=float),
    last_length: wp.array(dtype=wp.int32),
):
    w = wp.tid()
    t = task_of[w]
    k = kind[t]
    bad = int(0)
    for i in range(qpos.shape[1]):
        if not (wp.abs(qpos[w, i]) < unstable_at):  # also catches nan
            bad = 1
    for i in range(qvel.shape[1]):
        if not (wp.abs(qvel[w, i]) < unstable_at):
            bad = 1
    r = float(0.0)
    hit = int(0)
    if bad == 0:
        if k == 0:
            v = subtree_linvel[w, root]
            c = clip[t]
            r = wp.clamp(wp.dot(v, direction[t]), c[0], c[1])
        elif k == 1:
            d = wp.length(_tip(xpos, xmat, w, tip_body, tip_local) - goal[w])
            r = -d
            if d < radius[t]:
                hit = 1
        elif k == 2:
            b = xipos[w, box_ids[box[t]]]
            d = wp.length(b - goal[w])
            r = -d - 0.5 * wp.length(b - _tip(xpos, xmat, w, tip_body, tip_local))
            if d < radius[t]:
                hit = 1
        else:
            p = xipos[w, root]
            g = goal[w]
            d = wp.length(wp.vec2(p[0] - g[0], p[1] - g[1]))
            r = prev_dist[w] - d
            if d < radius[t]:
                hit = 1
        if hit == 1:
            r = r + bonus[t]
    n = ep_step[w] + 1
    ep_step[w] = n
    ret = ep_return[w] + r
    ep_return[w] = ret
    out = float(0.0)
    if n >= max_steps:
        out = 1.0
    fin = float(0.0)
    if bad == 1 or (hit == 1 and terminal[t] != 0):
        fin = 1.0
    if fin == 1.0:
        out = 0.0  # a terminal state is not a time-out, even at the last step
    reward[w] = r
    time_out[w] = out
    success[w] = float(hit)
    unstable[w] = float(bad)
    dn = wp.max(out, fin)
    done[w] = dn
    if dn > 0.0:
        last_return[w] = ret
        last_length[w] = n


@wp.kernel
def _reset_done(
    done: wp.array(dtype=float),
    qpos0: wp.array(dtype=float),
    noise_qpos: wp.array(dtype=wp.int32),
    noise_dof: wp.array(dtype=wp.int32),
    noise_std: float,
    # tasks: a world's next task (multi-task envs cycle), goal drawn in [lo, hi]
    task_next: wp.array(dtype=wp.int32),
    goal_lo: wp.array(dtype=wp.vec3),
    goal_hi: wp.array(dtype=wp.vec3),
    seed: int,
    counter: wp.array(dtype=wp.int32),
    # out
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    act: wp.array2d(dtype=float),
    task_of: wp.array(dtype=wp.int32),
    goal: wp.array(dtype=wp.vec3),
    ep_step: wp.array(dtype=wp.int32),
    ep_return: wp.array(dtype=float),
):
    w = wp.tid()
    if done[w] == 0.0:
        return
    nw = done.shape[0]
    state = wp.rand_init(seed, counter[0] * nw + w)
    for i in range(qpos.shape[1]):
        qpos[w, i] = qpos0[i]
    for i in range(noise_qpos.shape[0]):
        a = noise_qpos[i]
        qpos[w, a] = qpos0[a] + noise_std * wp.randn(state)
    for i in range(qvel.shape[1]):
        qvel[w, i] = 0.0
    for i in range(noise_dof.shape[0]):
        qvel[w, noise_dof[i]] = noise_std * wp.randn(state)
    for i in range(act.shape[1]):
        act[w, i] = 0.0
    t = task_next[task_of[w]]
    task_of[w] = t
    lo = goal_lo[t]
    hi = goal_hi[t]
    goal[w] = wp.vec3(
        lo[0] + (hi[0] - lo[0]) * wp.randf(state),
        lo[1] + (hi[1] - lo[1]) * wp.randf(state),
        lo[2] + (hi[2] - lo[2]) * wp.randf(state),
    )
    ep_step[w] = 0
    ep_return[w] = 0.0


@wp.kernel
def _observe(
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    xpos: wp.array2d(dtype=wp.vec3),
    xipos: wp.array2d(dtype=wp.vec3),
    xmat: wp.array2d(dtype=wp.mat33),
    subtree_linvel: wp.array2d(dtype=wp.vec3),
    root: int,
    limbs: wp.array(dtype=wp.int32),
    joint_qadr: wp.array(dtype=wp.int32),
    joint_dadr: wp.array(dtype=wp.int32),
    tip_body: int,
    tip_local: wp.vec3,
    box_ids: wp.array(dtype=wp.int32),
    task_of: wp.array(dtype=wp.int32),
    kind: wp.array(dtype=wp.int32),
    box: wp.array(dtype=wp.int32),
    goal: wp.array(dtype=wp.vec3),
    onehot: int,
    ntask: int,
    prev_dist: wp.array(dtype=float),
    obs: wp.array2d(dtype=float),
):
    w = wp.tid()
    o = int(0)
    pr = xipos[w, root]
    for i in range(limbs.shape[0]):
        b = limbs[i]
        p = xipos[w, b]
        v = subtree_linvel[w, b]
        obs[w, o + 0] = p[0] - pr[0]
        obs[w, o + 1] = p[1] - pr[1]
        obs[w, o + 2] = p[2]
        obs[w, o + 3] = v[0]
        obs[w, o + 4] = v[1]
        obs[w, o + 5] = v[2]
        o += 6
    for j in range(joint_qadr.shape[0]):
        obs[w, o] = qpos[w, joint_qadr[j]]
        obs[w, o + 1] = qvel[w, joint_dadr[j]]
        o += 2
    t = task_of[w]
    k = kind[t]
    g = goal[w]
    if k == 1:
        e = _tip(xpos, xmat, w, tip_body, tip_local) - g
        for c in range(3):
            obs[w, o + c] = e[c]
        o += 3
    elif k == 2:
        bx = xipos[w, box_ids[box[t]]]
        tip = _tip(xpos, xmat, w, tip_body, tip_local)
        for c in range(3):
            obs[w, o + c] = bx[c] - g[c]
            obs[w, o + 3 + c] = bx[c]
            obs[w, o + 6 + c] = bx[c] - tip[c]
        o += 9
    elif k == 3:
        obs[w, o] = g[0] - pr[0]
        obs[w, o + 1] = g[1] - pr[1]
        o += 2
        # the distance the next step's reward is measured from
        prev_dist[w] = wp.length(wp.vec2(pr[0] - g[0], pr[1] - g[1]))
    if onehot != 0:
        for i in range(ntask):
            obs[w, o + i] = 0.0
        obs[w, o + t] = 1.0


# ---------------------------------------------------------------- wrappers


def apply_actions(actions: wp.array, actuator: wp.array, ctrl: wp.array) -> wp.array:
    """ctrl[w, actuator[j]] = clip(actions[w, j], -1, 1); non-finite actions give 0."""
    nw, na = actions.shape
    check_shape("actuator", actuator, (na,))
    check_shape("ctrl", ctrl, (nw, None))
    wp.launch(_apply_actions, dim=(nw, na), inputs=[actions, actuator], outputs=[ctrl], device=ctrl.device)
    return ctrl


@dataclass
class BodyArrays:
    """One body's index maps on the device (from the env's layout dict, numpy)."""

    root: int  # body id of node 0
    limbs: wp.array  # (L,) int32 body ids in node order
    actuator: wp.array  # (A,) int32 actuator id of each action
    joint_qadr: wp.array  # (A,) int32 qpos address of each action's joint
    joint_dadr: wp.array  # (A,) int32 dof address of the same joints
    tip_body: int
    tip_local: wp.vec3  # the tip in tip_body's frame
    box_ids: wp.array  # (2,) int32 push boxes (a placeholder (1,) elsewhere)
    noise_qpos: wp.array  # (n,) int32 hinge qpos addresses (reset noise)
    noise_dof: wp.array  # (n,) int32 their dof addresses
    qpos0: wp.array  # (nq,) float32 the model's rest pose

    @classmethod
    def from_layout(cls, layout: dict, qpos0: np.ndarray) -> BodyArrays:
        i32 = {
            k: wp.array(layout[k], dtype=wp.int32)
            for k in ("limbs", "actuator", "joint_qadr", "joint_dadr", "box_ids", "noise_qpos", "noise_dof")
        }
        return cls(
            root=int(layout["root"]),
            tip_body=int(layout["tip_body"]),
            tip_local=wp.vec3(*layout["tip_local"]),
            qpos0=wp.array(qpos0.astype(np.float32), dtype=float),
            **i32,
        )


@dataclass
class TaskArrays:
    """A `TaskTable` on the device, plus each task's successor at a reset (multi-task cycling)."""

    kind: wp.array
    direction: wp.array  # vec3
    clip: wp.array  # vec2
    goal_lo: wp.array  # vec3
    goal_hi: wp.array  # vec3
    box: wp.array
    radius: wp.array
    bonus: wp.array
    terminal: wp.array
    task_next: wp.array

    @classmethod
    def from_table(cls, table: TaskTable, task_next: np.ndarray) -> TaskArrays:
        return cls(
            kind=wp.array(table.kind, dtype=wp.int32),
            direction=wp.array(table.direction, dtype=wp.vec3),
            clip=wp.array(table.clip, dtype=wp.vec2),
            goal_lo=wp.array(table.goal_lo, dtype=wp.vec3),
            goal_hi=wp.array(table.goal_hi, dtype=wp.vec3),
            box=wp.array(table.box, dtype=wp.int32),
            radius=wp.array(table.radius, dtype=float),
            bonus=wp.array(table.bonus, dtype=float),
            terminal=wp.array(table.terminal, dtype=wp.int32),
            task_next=wp.array(task_next, dtype=wp.int32),
        )


@dataclass
class EpisodeArrays:
    """Per-world episode state and step outputs (float32 unless noted), and the random counter."""

    task_of: wp.array  # int32 each world's task row
    goal: wp.array  # vec3
    prev_dist: wp.array  # goal tasks: the distance the next reward is measured from
    ep_step: wp.array  # int32
    ep_return: wp.array
    reward: wp.array
    done: wp.array
    time_out: wp.array
    success: wp.array
    unstable: wp.array
    last_return: wp.array  # the return of each world's last finished episode
    last_length: wp.array  # int32
    obs: wp.array  # (nworld, obs_dim)
    counter: wp.array  # (1,) int32 device step counter seeding the reset draws

    @classmethod
    def zeros(cls, task_of: np.ndarray, obs_dim: int) -> EpisodeArrays:
        n = int(task_of.shape[0])
        f = {
            name: wp.zeros(n, dtype=float)
            for name in ("prev_dist", "ep_return", "reward", "done", "time_out", "success", "unstable", "last_return")
        }
        return cls(
            task_of=wp.array(task_of, dtype=wp.int32),
            goal=wp.zeros(n, dtype=wp.vec3),
            ep_step=wp.zeros(n, dtype=wp.int32),
            last_length=wp.zeros(n, dtype=wp.int32),
            obs=wp.zeros((n, obs_dim), dtype=float),
            counter=wp.zeros(1, dtype=wp.int32),
            **f,
        )

    def host(self) -> dict[str, np.ndarray]:
        """Host copies of every per-world array (not the counter)."""
        return {f.name: getattr(self, f.name).numpy().copy() for f in fields(self) if f.name != "counter"}


def reward_done(
    data, body: BodyArrays, tasks: TaskArrays, ep: EpisodeArrays, max_steps: int, unstable_at: float
) -> None:
    """One step's reward, success, time-out and instability of every world (mujoco_warp ``data``
    after kinematics and subtree velocities); advances ep_step / ep_return."""
    wp.launch(
        _reward_done,
        dim=ep.done.shape[0],
        inputs=[
            data.qpos,
            data.qvel,
            data.xpos,
            data.xipos,
            data.xmat,
            data.subtree_linvel,
            body.root,
            body.tip_body,
            body.tip_local,
            body.box_ids,
            ep.task_of,
            tasks.kind,
            tasks.direction,
            tasks.clip,
            tasks.box,
            tasks.radius,
            tasks.bonus,
            tasks.terminal,
            ep.goal,
            int(max_steps),
            float(unstable_at),
            ep.prev_dist,
            ep.ep_step,
            ep.ep_return,
        ],
        outputs=[ep.reward, ep.done, ep.time_out, ep.success, ep.unstable, ep.last_return, ep.last_length],
        device=ep.done.device,
    )


def reset_done(data, body: BodyArrays, tasks: TaskArrays, ep: EpisodeArrays, noise_std: float, seed: int) -> None:
    """Worlds with done != 0: qpos0 + N(0, noise_std^2) on the hinges, hinge qvel noise, act 0, the
    next task, a goal drawn in [goal_lo, goal_hi], episode counters 0. Others are untouched."""
    wp.launch(
        _reset_done,
        dim=ep.done.shape[0],
        inputs=[
            ep.done,
            body.qpos0,
            body.noise_qpos,
            body.noise_dof,
            float(noise_std),
            tasks.task_next,
            tasks.goal_lo,
            tasks.goal_hi,
            int(seed),
            ep.counter,
        ],
        outputs=[data.qpos, data.qvel, data.act, ep.task_of, ep.goal, ep.ep_step, ep.ep_return],
        device=ep.done.device,
    )


def observe(data, body: BodyArrays, tasks: TaskArrays, ep: EpisodeArrays, onehot: bool, ntask: int) -> None:
    """ep.obs = the SPEC 6 observation of every world (docs/evaluation.md); sets the goal tasks'
    prev_dist."""
    wp.launch(
        _observe,
        dim=ep.done.shape[0],
        inputs=[
            data.qpos,
            data.qvel,
            data.xpos,
            data.xipos,
            data.xmat,
            data.subtree_linvel,
            body.root,
            body.limbs,
            body.joint_qadr,
            body.joint_dadr,
            body.tip_body,
            body.tip_local,
            body.box_ids,
            ep.task_of,
            tasks.kind,
            tasks.box,
            ep.goal,
            int(onehot),
            int(ntask),
            ep.prev_dist,
        ],
        outputs=[ep.obs],
        device=ep.done.device,
    )


def apply_actions_np(actions: np.ndarray, actuator: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
    out = ctrl.copy()
    a = np.where(np.isfinite(actions), actions, 0.0)
    out[:, actuator] = np.clip(a, -1.0, 1.0)
    return out


def tip_position_np(xpos: np.ndarray, xmat: np.ndarray, tip_body: int, tip_local: np.ndarray) -> np.ndarray:
    """(nworld, 3) end of the last limb: the body frame origin plus its rotated extent."""
    r = xmat[:, tip_body].reshape(-1, 3, 3)
    return xpos[:, tip_body] + np.einsum("wij,j->wi", r, tip_local)


def reward_done_np(
    state: dict,
    layout: dict,
    table: TaskTable,
    task_of,
    goal,
    prev_dist,
    ep_step,
    ep_return,
    max_steps: int,
    unstable_at: float,
) -> dict:
    """Numpy reference of `reward_done`. state: qpos, qvel, xpos, xipos, xmat (nw, nbody, 9),
    subtree_linvel; layout: root, tip_body, tip_local, box_ids. Returns every output and the
    updated ep_step / ep_return."""
    qpos, qvel = state["qpos"], state["qvel"]
    nw = qpos.shape[0]
    root = layout["root"]
    k = table.kind[task_of]
    with np.errstate(invalid="ignore"):
        bad = ~((np.abs(qpos) < unstable_at).all(1) & (np.abs(qvel) < unstable_at).all(1))
    tip = tip_position_np(state["xpos"], state["xmat"], layout["tip_body"], layout["tip_local"])
    r = np.zeros(nw)
    hit = np.zeros(nw, dtype=bool)
    for w in range(nw):
        t = task_of[w]
        if bad[w]:
            continue
        if k[w] == KIND_VELOCITY:
            v = state["subtree_linvel"][w, root]
            r[w] = np.clip(v @ table.direction[t], table.clip[t, 0], table.clip[t, 1])
        elif k[w] == KIND_REACH:
            d = np.linalg.norm(tip[w] - goal[w])
            r[w], hit[w] = -d, d < table.radius[t]
        elif k[w] == KIND_PUSH:
            b = state["xipos"][w, layout["box_ids"][table.box[t]]]
            d = np.linalg.norm(b - goal[w])
            r[w], hit[w] = -d - 0.5 * np.linalg.norm(b - tip[w]), d < table.radius[t]
        else:
            p = state["xipos"][w, root]
            d = np.linalg.norm(p[:2] - goal[w, :2])
            r[w], hit[w] = prev_dist[w] - d, d < table.radius[t]
        if hit[w]:
            r[w] += table.bonus[t]
    n = ep_step + 1
    ret = ep_return + r
    fin = bad | (hit & (table.terminal[task_of] != 0))
    out = (n >= max_steps) & ~fin
    done = out | fin
    return {
        "reward": r,
        "done": done.astype(float),
        "time_out": out.astype(float),
        "success": hit.astype(float),
        "unstable": bad.astype(float),
        "ep_step": n,
        "ep_return": ret,
        "last_return": np.where(done, ret, np.nan),
        "last_length": np.where(done, n, -1),
    }


def observe_np(state: dict, layout: dict, table: TaskTable, task_of, goal, onehot: bool) -> np.ndarray:
    """Numpy reference of `observe` (the observation layout of docs/evaluation.md)."""
    xipos, root = state["xipos"], layout["root"]
    nw = xipos.shape[0]
    pr = xipos[:, root]
    parts = []
    for b in layout["limbs"]:
        rel = xipos[:, b] - pr
        parts.append(np.stack([rel[:, 0], rel[:, 1], xipos[:, b, 2]], 1))
        parts.append(state["subtree_linvel"][:, b])
    for qa, da in zip(layout["joint_qadr"], layout["joint_dadr"]):
        parts.append(np.stack([state["qpos"][:, qa], state["qvel"][:, da]], 1))
    k = int(table.kind[task_of[0]])
    tip = tip_position_np(state["xpos"], state["xmat"], layout["tip_body"], layout["tip_local"])
    if k == KIND_REACH:
        parts.append(tip - goal)
    elif k == KIND_PUSH:
        b = xipos[np.arange(nw), np.asarray(layout["box_ids"])[table.box[task_of]]]
        parts += [b - goal, b, b - tip]
    elif k == KIND_GOAL:
        parts.append(goal[:, :2] - pr[:, :2])
    if onehot:
        parts.append(np.eye(table.size)[task_of])
    return np.concatenate(parts, axis=1)


def obs_dim(n_limbs: int, n_joints: int, kind: int, ntask: int, onehot: bool) -> int:
    return 6 * n_limbs + 2 * n_joints + EXTRA_DIMS[kind] + (ntask if onehot else 0)


__all__ = [
    "EXTRA_DIMS",
    "KINDS",
    "KIND_GOAL",
    "KIND_PUSH",
    "KIND_REACH",
    "KIND_VELOCITY",
    "BodyArrays",
    "EpisodeArrays",
    "TaskArrays",
    "TaskTable",
    "apply_actions",
    "apply_actions_np",
    "obs_dim",
    "observe",
    "observe_np",
    "reset_done",
    "reward_done",
    "reward_done_np",
    "tip_position_np",
]
