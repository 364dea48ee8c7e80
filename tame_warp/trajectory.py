"""Recorded primitive episodes: the generalised coordinates (qpos) of a population at every step.

`rollout.collect` keeps only each episode's final state; seeing a body move needs the whole
trajectory. `record` steps the same population model with the same precomputed primitive controls
as the native backend (`rollout.native_trajectories`: MuJoCo's C rollout, one thread per core) and
keeps ``qpos`` every `every` steps. The renderer (`tame_warp.render`) and the Newton viewer
(`tame_warp.viewer`) replay a `Recording` frame by frame.

The model is unpadded by default (`pad=False`: no parked limbs to draw); the physics is the same
as the padded model's (padding is inert, `tests/test_scene.py::test_padding_is_inert`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .morphology import Morphology
from .rollout import initial_state, labels_for_batch, native_trajectories, usable_cores
from .scenarios import Scenario
from .scene import MAX_SLOTS, PopulationModel, build_population, sample_terrain


@dataclass
class Recording:
    """qpos of every episode of one population model, frame 0 = the episode's start state."""

    pm: PopulationModel
    labels: np.ndarray  # (E, nu) int32 primitive of every actuator; -1 on padded ones
    qpos: np.ndarray  # (E, F, nq) float64; frame f is the state after f * every steps
    every: int  # steps between frames

    @property
    def episodes(self) -> int:
        return int(self.qpos.shape[0])

    @property
    def frames(self) -> int:
        """Frames per episode."""
        return int(self.qpos.shape[1])

    @property
    def frame_dt(self) -> float:
        """Simulated seconds between two frames."""
        return self.every * float(self.pm.model.opt.timestep)

    def body_labels(self, slot: int) -> np.ndarray:
        """(E, num_joints) primitive labels of the body in `slot`, joints in `joint_nodes()` order."""
        body = self.pm.body(slot)
        return self.labels[:, self.pm.joint_actuator[slot, : body.num_joints]].astype(np.int64)

    def poses(self, episode: int, frame: int, data: mujoco.MjData | None = None) -> mujoco.MjData:
        """MjData with the frame's qpos and forward kinematics done (xpos, xquat, geom_xpos...)."""
        m = self.pm.model
        d = mujoco.MjData(m) if data is None else data
        d.qpos[:] = self.qpos[episode, frame]
        mujoco.mj_kinematics(m, d)
        return d


def frames_per_episode(steps: int, every: int) -> int:
    """Frames a recording keeps of a `steps`-step episode: the start and every `every`-th step."""
    return steps // every + 1


def record(
    bodies: list[Morphology],
    sc: Scenario,
    episodes: int,
    rng: np.random.Generator,
    *,
    terrains: list[np.ndarray | None] | None = None,
    flat: bool = False,
    labels: list[np.ndarray] | None = None,
    reset_noise: bool = False,
    same_primitive: bool = False,
    every: int = 1,
    pad: bool = False,
    nthread: int | None = None,
) -> Recording:
    """Run `episodes` random-primitive episodes of all `bodies` (one model, side by side) and keep qpos.

    labels: per body (episodes, num_joints) primitives instead of random ones. terrains: per body
    height maps (default one sampled per body from `rng`; flat=True for a ground plane).
    """
    from mujoco import rollout as mj_rollout

    if not 1 <= len(bodies) <= MAX_SLOTS:
        raise ValueError(f"bodies: {len(bodies)} bodies; one recording holds 1 to {MAX_SLOTS}")
    if episodes < 1:
        raise ValueError(f"episodes: {episodes} must be >= 1")
    if every < 1:
        raise ValueError(f"every: {every} must be >= 1")
    if terrains is None:
        terrains = [None if flat else sample_terrain(sc, rng) for _ in bodies]
    pm = build_population(list(bodies), sc, terrains=terrains, flat=flat, pad=pad)
    lab = labels_for_batch(pm, episodes, rng, labels, same_primitive)
    qpos0, qvel0 = initial_state(pm, episodes, rng if reset_noise else None)
    m = pm.model
    pool = mj_rollout.Rollout(nthread=nthread or usable_cores())
    try:
        traj = native_trajectories(pm, lab, qpos0, qvel0, pool)
    finally:
        pool.close()
    q = traj[:, every - 1 :: every, 1 : 1 + m.nq]  # state after steps every, 2 every, ...
    qpos = np.concatenate([qpos0[:, None, :], q], axis=1)
    return Recording(pm=pm, labels=lab, qpos=qpos, every=every)
