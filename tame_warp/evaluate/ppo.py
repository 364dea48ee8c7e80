"""PPO on `BodyVecEnv` with rsl-rl's `PPO` (rsl-rl-lib 5.x), in a compact CleanRL-style loop.

rsl-rl's `OnPolicyRunner` prints a report every iteration and tracks only a 100-episode mean;
the paper's metric is the maximum over training of the 25-episode moving average of episode
return, so this loop drives rsl-rl's algorithm itself (`PPO.construct_algorithm`, `act`,
`process_env_step`, `compute_returns`, `update`) and records every finished episode.

The metric: episodes in the order they finished (ties within a step by world index), the mean
of each 25 consecutive ones, the largest such mean. Each world's first episode is cut short by
the random start lengths that spread the worlds over the episode, so it is left out.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from ..schema import key
from .env import BodyVecEnv

MA_WINDOW = 25


@dataclass
class PPOConfig:
    """rsl-rl PPO settings tuned for many parallel worlds (SPEC 6 lists the paper's one-env SB3
    settings: those do not carry over to batches of thousands of steps)."""

    envs: int = key(64, "parallel worlds (see \"How many worlds\" below)", lo=1, hi=65536)
    steps_per_env: int = key(32, "PPO rollout length per iteration; batch = envs x steps_per_env", lo=1, hi=10000)
    epochs: int = key(5, "PPO learning epochs per iteration", lo=1, hi=100)
    minibatches: int = key(4, "PPO minibatches per epoch", lo=1, hi=1024)
    lr: float = key(1e-3, "PPO learning rate (adaptive: it follows the KL to desired_kl)", lo=1e-7, hi=1.0,
                    shown="`1e-3`")
    schedule: str = "adaptive"  # rsl-rl: lr follows the KL to desired_kl
    desired_kl: float = 0.01
    gamma: float = 0.99
    lam: float = 0.95
    clip: float = 0.2
    entropy: float = key(0.001, "PPO entropy coefficient (the paper's)", lo=0.0, hi=1.0)
    value_coef: float = 1.0
    max_grad_norm: float = 1.0
    hidden: tuple[int, ...] = (256, 256)  # the paper's 2 x 256
    activation: str = "elu"
    init_std: float = 1.0
    obs_normalization: bool = True

    def rsl_cfg(self) -> dict:
        mlp = {"class_name": "MLPModel", "hidden_dims": list(self.hidden), "activation": self.activation,
               "obs_normalization": self.obs_normalization}
        return {
            "num_steps_per_env": self.steps_per_env,
            "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
            "algorithm": {"class_name": "PPO", "num_learning_epochs": self.epochs, "num_mini_batches": self.minibatches,
                          "clip_param": self.clip, "gamma": self.gamma, "lam": self.lam,
                          "value_loss_coef": self.value_coef, "entropy_coef": self.entropy, "learning_rate": self.lr,
                          "max_grad_norm": self.max_grad_norm, "schedule": self.schedule,
                          "desired_kl": self.desired_kl},
            "actor": {**mlp, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": self.init_std}},
            "critic": dict(mlp),
            "multi_gpu": None,
        }


@dataclass
class TrainResult:
    max_ma25_return: float
    final_ma25_return: float
    episodes: int
    env_steps: int
    iterations: int
    seconds: float
    env_steps_per_s: float
    unstable_episodes: int
    overflow_growths: int
    graph_captured: bool
    returns: list[float] = field(default_factory=list, repr=False)

    def summary(self) -> dict:
        d = asdict(self)
        d.pop("returns")
        return d


def max_moving_average(returns: np.ndarray, window: int = MA_WINDOW) -> tuple[float, float]:
    """(max, last) of the `window`-episode moving average; with fewer episodes, their mean;
    nan with none."""
    r = np.asarray(returns, dtype=np.float64)
    if r.size == 0:
        return float("nan"), float("nan")
    if r.size < window:
        m = float(r.mean())
        return m, m
    c = np.concatenate([[0.0], np.cumsum(r)])
    ma = (c[window:] - c[:-window]) / window
    return float(ma.max()), float(ma[-1])


def make_algorithm(env: BodyVecEnv, cfg: PPOConfig, device: str):
    from rsl_rl.algorithms import PPO

    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):  # construct_algorithm prints both models
        return PPO.construct_algorithm(env.get_observations(), env, cfg.rsl_cfg(), device)


def train(env: BodyVecEnv, steps: int, cfg: PPOConfig, *, seed: int = 0, writer=None, tag: str = "",
          progress=None) -> tuple[TrainResult, object]:
    """Train a fresh PPO policy for at least `steps` environment steps. -> (result, algorithm)."""
    torch.manual_seed(seed)
    device = env.device
    alg = make_algorithm(env, cfg, device)
    per_iter = env.num_envs * cfg.steps_per_env
    iterations = max(1, math.ceil(steps / per_iter))
    gen = torch.Generator().manual_seed(seed)
    env.reset()
    env.randomize_episode_lengths(gen)
    obs = env.get_observations()
    alg.train_mode()
    T, N = cfg.steps_per_env, env.num_envs
    done_buf = torch.zeros((T, N), dtype=torch.bool, device=device)
    ret_buf = torch.zeros((T, N), dtype=torch.float32, device=device)
    unstable = torch.zeros((), dtype=torch.float64, device=device)
    seen_first = torch.zeros(N, dtype=torch.bool, device=device)  # first (truncated) episode over
    returns: list[np.ndarray] = []
    t0 = time.perf_counter()
    for it in range(iterations):
        with torch.inference_mode():
            for s in range(T):
                actions = alg.act(obs)
                obs, rew, dones, extras = env.step(actions)
                alg.process_env_step(obs, rew, dones, extras)
                d = dones > 0
                done_buf[s] = d & seen_first
                seen_first |= d
                ret_buf[s] = extras["episode_return"]
                unstable += extras["unstable"].sum()
            alg.compute_returns(obs)
        loss = alg.update()
        env.check_overflow()
        fin = ret_buf[done_buf].cpu().numpy()  # finished in step order, then world order
        if fin.size:
            returns.append(fin)
        if writer is not None:
            step = (it + 1) * per_iter
            for k, v in loss.items():
                writer.add_scalar(f"{tag}loss/{k}", float(v), step)
            if fin.size:
                writer.add_scalar(f"{tag}episode_return", float(fin.mean()), step)
        if progress is not None:
            progress(it + 1, iterations, fin)
    secs = time.perf_counter() - t0
    allr = np.concatenate(returns) if returns else np.zeros(0)
    best, last = max_moving_average(allr)
    env_steps = iterations * per_iter
    res = TrainResult(max_ma25_return=best, final_ma25_return=last, episodes=int(allr.size), env_steps=env_steps,
                      iterations=iterations, seconds=secs, env_steps_per_s=env_steps / secs if secs > 0 else 0.0,
                      unstable_episodes=int(unstable.item()), overflow_growths=env.stats.overflow_growths,
                      graph_captured=env.stats.graph_captured, returns=allr.tolist())
    return res, alg


@torch.no_grad()
def policy_rollout(env: BodyVecEnv, alg, steps: int) -> np.ndarray:
    """Run the trained policy's mean action for `steps` steps; -> qpos per step (steps, nworld, nq)."""
    alg.eval_mode()
    policy = alg.get_policy()
    obs = env.reset()
    out = []
    for _ in range(steps):
        obs, _, _, _ = env.step(policy(obs))
        out.append(env.qpos())
    return np.stack(out)


__all__ = ["MA_WINDOW", "PPOConfig", "TrainResult", "make_algorithm", "max_moving_average", "policy_rollout", "train"]
