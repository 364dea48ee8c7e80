"""`BodyVecEnv`: one body copied across ``num_envs`` mujoco_warp worlds, as an rsl-rl `VecEnv`.

Flat ground (evaluation has no terrain, SPEC 6). One env step = one MuJoCo step of the
scenario's timestep, the same step the primitives use in evolution. A step is: actions -> ctrl
(clipped to [-1, 1]), `mujoco_warp.step`, kinematics and subtree velocities of the new state,
reward / done (Warp kernels of `tame_warp.kernels.env`), reset of the worlds that finished, then
the observation. All of it is one captured Warp graph (a CUDA graph on GPU, Warp's CPU graph on
the CPU device): per step the host copies the action tensor in, replays the graph and reads
nothing back. Observations, rewards and dones are torch views of the Warp arrays
(`wp.to_torch`, no copies); `step` returns clones because the next replay overwrites them.
The mujoco_warp model and data, the graph capture and the buffer growth are a
`tame_warp.sim.WarpSim` (``env.sim``), the same runtime as the mjwarp rollouts.

Worlds reset themselves when done (rsl-rl's convention): the returned observation of a done
world is its new episode's first. ``extras["time_outs"]`` marks time-limit ends (bootstrapped by
PPO), terminal successes and unstable states are true terminations.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch
from tensordict import TensorDict

from ..kernels import advance_step, stream_seed
from ..kernels import env as K
from ..kernels.seeds import SALT_ENV_RESET
from ..morphology import Morphology
from ..scenarios import Scenario
from ..scene import body_model, build_population
from ..sim import UNSTABLE_THRESHOLD, BufferSizes, WarpSim, init_warp, warp_device_name
from .tasks import Task, table

try:  # rsl-rl's abstract base; the env works without it (e.g. for the notebook)
    from rsl_rl.env import VecEnv as _VecEnvBase
except ImportError:  # pragma: no cover
    _VecEnvBase = object

MAX_OVERFLOW_GROWTHS = 5


@dataclass
class EnvStats:
    """Counters over the env's life."""

    steps: int = 0  # world-steps simulated
    overflow_growths: int = 0  # contact/constraint buffers doubled after an overflow
    graph_captured: bool = False


class BodyVecEnv(_VecEnvBase):
    """rsl-rl VecEnv over mujoco_warp for one body and a list of tasks of one reward kind.

    tasks: one task (the usual case) or several; worlds are spread round-robin over them, and
    with ``cycle=True`` each world moves to the next task at every reset (NGE's multi-task
    env). ``onehot=True`` appends a one-hot task id to the observation. ``pad=True`` builds the
    body padded to the scenario's largest sizes (`scene.build_population`'s parked limbs and
    hinges): the same observations and actions, one model shape for every body of a scenario.
    """

    def __init__(
        self,
        body: Morphology,
        sc: Scenario,
        tasks: list[Task],
        num_envs: int,
        *,
        device: str | None = None,
        seed: int = 0,
        reset_noise: float | None = None,
        cycle: bool = False,
        onehot: bool = False,
        capture: bool = True,
        terrain: np.ndarray | None = None,
        pad: bool = False,
    ):
        if not tasks:
            raise ValueError("tasks: need at least one task")
        if len({t.kind for t in tasks}) != 1:
            raise ValueError("tasks: all tasks of one env must share a reward kind")
        if num_envs < 1:
            raise ValueError(f"envs: {num_envs} is out of range [1, 1000000]")
        wp = init_warp()
        self.wp_device = wp.get_device(warp_device_name(device))
        self.device = f"cuda:{self.wp_device.ordinal}" if self.wp_device.is_cuda else "cpu"
        self.body, self.scenario, self.tasks = body, sc, list(tasks)
        self.num_envs = int(num_envs)
        self.max_episode_length = max(t.episode_length for t in tasks)
        # SPEC 3: task environments add N(0, rollout.reset_noise^2) (0.001) to hinge qpos and qvel
        reset_noise = sc.rollout.reset_noise if reset_noise is None else float(reset_noise)
        self.cfg = {
            "scenario": sc.name,
            "tasks": [t.name for t in tasks],
            "num_envs": num_envs,
            "cycle": cycle,
            "onehot": onehot,
            "reset_noise": reset_noise,
            "pad": bool(pad),
        }
        self.stats = EnvStats()
        self._seed = stream_seed(seed, SALT_ENV_RESET)
        self._reset_noise = float(reset_noise)
        self._onehot = bool(onehot)

        # evaluation is on flat ground (SPEC 6); NGE-like evolves on the body's terrain (SPEC 2).
        # pad: the scenario's largest body's sizes (parked limbs and hinges, as a population
        # slot), so every body of a run shares one compiled mujoco_warp model (NGE on a GPU)
        if pad:
            pm = build_population([body], sc, terrains=[terrain], flat=terrain is None, pad=True)
        else:
            pm = body_model(body, sc, terrain=terrain, flat=terrain is None)
        self.pm, m = pm, pm.model
        self._layout = _layout(pm, body, sc)
        self.num_actions = len(self._layout["actuator"])
        self._table, nxt = table(self.tasks, cycle=cycle)
        kind = int(self._table.kind[0])
        self.num_obs = K.obs_dim(len(self._layout["limbs"]), len(self._layout["joint_qadr"]), kind, len(tasks), onehot)

        with wp.ScopedDevice(self.wp_device):
            N = self.num_envs
            self._body = K.BodyArrays.from_layout(self._layout, m.qpos0)
            self._tasks = K.TaskArrays.from_table(self._table, nxt)
            # worlds spread round-robin over the tasks; the reset kernel moves them on (cycle)
            # from the *previous* task, so start each world one task back
            start = (np.arange(N) % len(tasks)).astype(np.int32)
            if cycle:
                start = nxt.argsort().astype(np.int32)[start]
            self._ep = K.EpisodeArrays.zeros(start, self.num_obs)
            self._actions = torch.zeros((N, self.num_actions), dtype=torch.float32, device=self.device)
            self._actions_wp = wp.from_torch(self._actions)
        # one body: headroom is cheap
        self.sim = WarpSim(m, self.num_envs, BufferSizes.for_model(pm).doubled(), self.wp_device)
        t = lambda name: wp.to_torch(getattr(self._ep, name))  # noqa: E731  zero-copy views
        self._obs_t, self._rew_t, self._done_t = t("obs"), t("reward"), t("done")
        self._timeout_t, self._success_t, self._unstable_t = t("time_out"), t("success"), t("unstable")
        self._last_return_t, self._last_length_t = t("last_return"), t("last_length")
        self.episode_length_buf = t("ep_step")
        self._task_of_t = t("task_of")
        self._capture = capture
        if capture:
            self._build_graph(warm=True)
        self.reset()

    # ------------------------------------------------------------------ the step
    def _observe(self) -> None:
        K.observe(self.sim.data, self._body, self._tasks, self._ep, self._onehot, len(self.tasks))

    def _reset_done(self) -> None:
        K.reset_done(self.sim.data, self._body, self._tasks, self._ep, self._reset_noise, self._seed)

    def _step_body(self) -> None:
        sim = self.sim
        K.apply_actions(self._actions_wp, self._body.actuator, sim.data.ctrl)
        sim.step()
        sim.kinematics(velocities=True)
        K.reward_done(sim.data, self._body, self._tasks, self._ep, self.max_episode_length, UNSTABLE_THRESHOLD)
        self._reset_done()
        advance_step(self._ep.counter)
        sim.kinematics(velocities=True)
        self._observe()

    def _build_graph(self, warm: bool) -> None:
        # warm: one step compiles / loads every kernel (capture cannot); reset() follows
        captured = self.sim.capture(self._step_body, warm_up=self._step_body if warm else None)
        self.stats.graph_captured = captured
        if not captured:
            self._capture = False  # capture failed (warned): step uncaptured from now on

    def _reset_all(self) -> None:
        self._ep.done.fill_(1.0)
        self._reset_done()
        advance_step(self._ep.counter)
        self.sim.kinematics(velocities=True)
        self._observe()
        self._ep.done.zero_()

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> TensorDict:
        with self.sim.scope():
            self.sim.reset()
            self._reset_all()
        return self.get_observations()

    def get_observations(self) -> TensorDict:
        return TensorDict({"policy": self._obs_t.clone()}, batch_size=[self.num_envs], device=self.device)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if self.sim.graph is None and self._capture:
            self._build_graph(warm=False)  # after a buffer growth: same kernels, new arrays
        self._actions.copy_(actions.reshape(self.num_envs, self.num_actions))
        self.sim.launch(self._step_body)
        self.stats.steps += self.num_envs
        done = self._done_t.clone()
        extras = {
            "time_outs": self._timeout_t.clone(),
            "episode_return": self._last_return_t.clone(),
            "episode_length": self._last_length_t.clone(),
            "success": self._success_t.clone(),
            "unstable": self._unstable_t.clone(),
            "task": self._task_of_t.clone(),
        }
        return self.get_observations(), self._rew_t.clone(), done, extras

    # ------------------------------------------------------------------ checks and helpers
    def randomize_episode_lengths(self, generator: torch.Generator | None = None) -> None:
        """Spread the worlds over the episode (rsl-rl's init_at_random_ep_len), in place."""
        r = torch.randint(0, int(self.max_episode_length), (self.num_envs,), generator=generator, device="cpu")
        self.episode_length_buf.copy_(r.to(self.episode_length_buf.device, torch.int32))

    def check_overflow(self) -> bool:
        """Read mujoco_warp's overflow flags (one host sync). On a hard overflow double the
        contact/constraint buffers, keep every world's state and re-capture; returns True then.
        Raises PhysicsOverflowError after MAX_OVERFLOW_GROWTHS doublings."""
        if not self.sim.overflow().hard:
            return False
        self.sim.grow(MAX_OVERFLOW_GROWTHS, "evaluate env", keep_state=True)
        with self.sim.scope():
            self.sim.kinematics(velocities=True)
        self.stats.graph_captured = False
        self.stats.overflow_growths += 1
        return True

    def qpos(self) -> np.ndarray:
        """(num_envs, nq) host copy of every world's qpos (videos of a policy)."""
        return self.sim.data.qpos.numpy().copy()

    def data(self) -> dict[str, np.ndarray]:
        """Host copies of the state and env arrays (tests, debugging)."""
        d = self.sim.data
        out = {
            k: getattr(d, k).numpy().copy() for k in ("qpos", "qvel", "xpos", "xipos", "xmat", "subtree_linvel", "ctrl")
        }
        out["xmat"] = out["xmat"].reshape(self.num_envs, -1, 9)
        out.update(self._ep.host())
        return out

    def assign(self, name: str, values: np.ndarray) -> None:
        """Overwrite one state array (``qpos``, ``qvel``, ...) or episode array (``goal``, ...) of
        every world (tests: a chosen goal, an exploded state)."""
        target = getattr(self._ep, name) if hasattr(self._ep, name) else getattr(self.sim.data, name)
        target.assign(values)

    @property
    def layout(self) -> dict:
        return dict(self._layout)

    @property
    def task_table(self):
        return self._table

    def obs_layout(self) -> dict:
        """Where each part of the flat observation sits (for structured policies such as
        `graph_policy.GraphPolicyModel`): ``limb`` (start, count, width 6) in node order,
        ``joint`` (start, count, width 2: qpos, qvel) in action order, ``extra`` and ``onehot``
        (start, count), ``obs_dim``, and ``joint_nodes``: the body node of each action."""
        n_l, n_j = len(self._layout["limbs"]), len(self._layout["joint_qadr"])
        extra = K.EXTRA_DIMS[int(self._table.kind[0])]
        j0 = 6 * n_l
        e0 = j0 + 2 * n_j
        m = self.pm.model
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, int(a)) for a in self._layout["actuator"]]
        return {
            "limb": (0, n_l, 6),
            "joint": (j0, n_j, 2),
            "extra": (e0, extra),
            "onehot": (e0 + extra, len(self.tasks) if self._onehot else 0),
            "obs_dim": self.num_obs,
            "joint_nodes": [int(n.rsplit("_a", 1)[1]) for n in names],
        }

    def close(self) -> None:
        self.sim.graph = None


def _layout(pm, body: Morphology, sc: Scenario) -> dict:
    """Index maps of one body's model: limbs (node order), actuated joints, tip, boxes, noise."""
    m = pm.model
    limbs = pm.limb_body[0][pm.node_active[0]].astype(np.int32)
    acts = pm.joint_actuator[0][pm.joint_active[0]].astype(np.int32)
    jnt = m.actuator_trnid[acts, 0]
    hinge = [
        j
        for j in range(m.njnt)
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and int(m.jnt_bodyid[j]) in set(limbs.tolist())
    ]
    if sc.kind == "arm":  # the arm is a chain: the tip is the end of its last node
        tip_node = body.num_nodes - 1
        tip_body, tip_local = int(limbs[tip_node]), [float(v) for v in body.nodes[tip_node].extent]
    else:
        tip_body, tip_local = int(limbs[0]), [0.0, 0.0, 0.0]
    boxes = pm.box_body[0].astype(np.int32) if pm.box_body.size else np.zeros(1, dtype=np.int32)
    return {
        "root": int(limbs[0]),
        "limbs": limbs,
        "actuator": acts,
        "joint_qadr": m.jnt_qposadr[jnt].astype(np.int32),
        "joint_dadr": m.jnt_dofadr[jnt].astype(np.int32),
        "tip_body": tip_body,
        "tip_local": np.array(tip_local, dtype=np.float32),
        "box_ids": boxes,
        "noise_qpos": m.jnt_qposadr[hinge].astype(np.int32),
        "noise_dof": m.jnt_dofadr[hinge].astype(np.int32),  # SPEC 3: hinge qpos and qvel only
    }


__all__ = ["MAX_OVERFLOW_GROWTHS", "BodyVecEnv", "EnvStats"]
