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

import contextlib
import dataclasses
import io
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..schema import key
from .env import BodyVecEnv

MA_WINDOW = 25


PPO_PRESETS = ("rsl", "paper")


@dataclass
class PPOConfig:
    """rsl-rl PPO settings. `ppo=rsl` (the default): tuned for many parallel worlds; `ppo=paper`
    (`paper_ppo`): the paper's Stable-Baselines3 PPO on one environment (SPEC 6), as near as
    rsl-rl comes to it. Keys given beside the preset override it."""

    ppo: str = key(
        "rsl",
        "PPO settings: `rsl` (rsl-rl's for many worlds: the keys below) or `paper` (the paper's SB3 "
        "PPO on one env: n_steps 1000, minibatches of 128 reshuffled every epoch, 8 epochs, lr 3e-4 "
        "fixed, no observation normalisation; keys given beside it override it)",
        choices=PPO_PRESETS,
    )
    envs: int = key(64, 'parallel worlds (see "How many worlds" below)', lo=1, hi=65536)
    steps_per_env: int = key(32, "PPO rollout length per iteration; batch = envs x steps_per_env", lo=1, hi=10000)
    epochs: int = key(5, "PPO learning epochs per iteration", lo=1, hi=100)
    minibatches: int = key(4, "PPO minibatches per epoch", lo=1, hi=1024)
    lr: float = key(
        1e-3, "PPO learning rate (adaptive: it follows the KL to desired_kl)", lo=1e-7, hi=1.0, shown="`1e-3`"
    )
    schedule: str = "adaptive"  # rsl-rl: lr follows the KL to desired_kl; "fixed": it stays at lr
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
    clipped_value_loss: bool = True  # rsl-rl's; SB3's default (clip_range_vf=None) has none
    advantage_per_minibatch: bool = False  # normalise advantages per minibatch (SB3) or per batch (rsl-rl)
    # A time-out's reward gets gamma * V(s) (rsl-rl). SB3 0.8 (the paper's) treats the time
    # limit as a termination and bootstraps nothing.
    bootstrap_timeouts: bool = True
    # SB3's actor-critic (the paper's): one hidden trunk for the policy and the value head, its
    # gradient clipped as one vector, Adam's eps 1e-5, orthogonal init (gains sqrt 2, 0.01 on the
    # action head, 1 on the value head) and a learned log-std. rsl-rl: two networks, each clipped
    # on its own, torch's Adam eps, torch's init, a learned std.
    shared_trunk: bool = False
    adam_eps: float = 1e-8
    ortho_init: bool = False
    std_type: str = "scalar"
    # SB3's minibatches: a fresh permutation every epoch, cut into minibatches of this many steps
    # and a last one of the rest (SB3 0.8's batch_size). 0: rsl-rl's, one permutation for all
    # epochs cut into `minibatches` equal parts (the remainder unused).
    minibatch_size: int = 0

    def num_minibatches(self) -> int:
        """Minibatches per epoch, as rsl-rl's loss averages count them."""
        if self.minibatch_size:
            return math.ceil(self.envs * self.steps_per_env / self.minibatch_size)
        return self.minibatches

    def rsl_cfg(self) -> dict:
        mlp = {
            "class_name": "MLPModel",
            "hidden_dims": list(self.hidden),
            "activation": self.activation,
            "obs_normalization": self.obs_normalization,
        }
        return {
            "num_steps_per_env": self.steps_per_env,
            "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
            "algorithm": {
                "class_name": "PPO",
                "num_learning_epochs": self.epochs,
                "num_mini_batches": self.num_minibatches(),
                "clip_param": self.clip,
                "gamma": self.gamma,
                "lam": self.lam,
                "value_loss_coef": self.value_coef,
                "entropy_coef": self.entropy,
                "learning_rate": self.lr,
                "max_grad_norm": self.max_grad_norm,
                "schedule": self.schedule,
                "desired_kl": self.desired_kl,
                "use_clipped_value_loss": self.clipped_value_loss,
                "normalize_advantage_per_mini_batch": self.advantage_per_minibatch,
            },
            "actor": {
                **mlp,
                "distribution_cfg": {
                    "class_name": "GaussianDistribution",
                    "init_std": self.init_std,
                    "std_type": self.std_type,
                },
            },
            "critic": dict(mlp),
            "multi_gpu": None,
            # what `construct_algorithm` and `run_ppo` do around rsl-rl (not rsl-rl's keys)
            "bootstrap_timeouts": self.bootstrap_timeouts,
            "sb3_model": {"shared_trunk": self.shared_trunk, "adam_eps": self.adam_eps, "ortho_init": self.ortho_init},
            "sb3_minibatch_size": self.minibatch_size,
        }


def paper_ppo() -> PPOConfig:
    """The paper's PPO (SPEC 6; the release's configs/*/*_eval.yaml: SB3 0.8 PPO with n_steps
    1000, batch_size 128, n_epochs 8, learning_rate 3e-4, ent_coef 0.001, net_arch [256, 256],
    and SB3's defaults gamma 0.99, gae_lambda 0.95, clip 0.2, vf_coef 0.5, max_grad_norm 0.5,
    tanh, log_std 0, no value clipping, advantages normalised per minibatch) on rsl-rl.

    One world, so the episodes finish one after another as in SB3's single env. Minibatches as
    SB3's (`minibatch_size` 128, `sb3_minibatches`): each epoch reshuffles the 1000 steps into
    seven of 128 and one of 104. SB3 0.8's net_arch [256, 256] is one trunk shared by the policy and the
    value head, clipped as one gradient: `construct_algorithm` ties rsl-rl's actor and critic
    into that (`shared_trunk`)."""
    return PPOConfig(
        ppo="paper",
        envs=1,
        steps_per_env=1000,
        epochs=8,
        minibatches=8,
        lr=3e-4,
        schedule="fixed",
        gamma=0.99,
        lam=0.95,
        clip=0.2,
        entropy=0.001,
        value_coef=0.5,
        max_grad_norm=0.5,
        hidden=(256, 256),
        activation="tanh",
        init_std=1.0,
        obs_normalization=False,
        clipped_value_loss=False,
        advantage_per_minibatch=True,
        bootstrap_timeouts=False,
        shared_trunk=True,
        adam_eps=1e-5,
        ortho_init=True,
        std_type="log",
        minibatch_size=128,
    )


def with_preset(cfg: PPOConfig, given: set[str]) -> PPOConfig:
    """`cfg` with its preset's settings under the keys in `given` (the ones the user set)."""
    if cfg.ppo == "rsl":
        return cfg
    base = paper_ppo()
    if "minibatches" in given:  # the user's count of equal minibatches, rsl-rl's way
        base = dataclasses.replace(base, minibatch_size=0)
    return dataclasses.replace(base, **{k: getattr(cfg, k) for k in given if k != "ppo"})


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


def construct_algorithm(env: BodyVecEnv, rsl: dict):
    """rsl-rl's PPO from its config dict (`PPOConfig.rsl_cfg` layout) on the env's device, made
    into SB3's actor-critic where ``rsl["sb3_model"]`` asks (`sb3_actor_critic`)."""
    from rsl_rl.algorithms import PPO

    sb3 = dict(rsl.get("sb3_model") or {})
    size = int(rsl.get("sb3_minibatch_size") or 0)
    ours = ("bootstrap_timeouts", "sb3_model", "sb3_minibatch_size")  # what we do around rsl-rl
    rsl = {k: v for k, v in rsl.items() if k not in ours}
    with contextlib.redirect_stdout(io.StringIO()):  # construct_algorithm prints both models
        alg = PPO.construct_algorithm(env.get_observations(), env, rsl, env.device)
    sb3_actor_critic(alg, **sb3)
    if size:
        sb3_minibatches(alg, size)
    return alg


def sb3_minibatch_indices(n: int, size: int, epochs: int, generator=None, device=None) -> list:
    """SB3's minibatch order over a batch of `n` steps: per epoch a fresh permutation, cut into
    minibatches of `size` and a last one of the rest. -> one index tensor per minibatch, on
    `device` (drawn there: no host round trip per minibatch)."""
    import torch

    out = []
    for _ in range(epochs):
        perm = torch.randperm(n, generator=generator, device=device)
        out += list(torch.split(perm, size))
    return out


def sb3_minibatches(alg, size: int) -> None:
    """Make the feed-forward minibatches of rsl-rl's PPO `alg` SB3's (`sb3_minibatch_indices`),
    in place: its storage's generator is replaced by one over the same flattened rollout."""
    storage = alg.storage
    Batch = type(storage).Batch

    def generator(num_mini_batches: int, num_epochs: int = 8):
        n = storage.num_envs * storage.num_transitions_per_env
        if num_mini_batches != -(-n // size):
            raise ValueError(f"minibatch_size: {n} steps make {-(-n // size)} minibatches, not {num_mini_batches}")
        flat = {
            "observations": storage.observations.flatten(0, 1),
            "actions": storage.actions.flatten(0, 1),
            "values": storage.values.flatten(0, 1),
            "advantages": storage.advantages.flatten(0, 1),
            "returns": storage.returns.flatten(0, 1),
            "old_actions_log_prob": storage.actions_log_prob.flatten(0, 1),
        }
        params = tuple(p.flatten(0, 1) for p in storage.distribution_params)
        for idx in sb3_minibatch_indices(n, size, num_epochs, device=storage.device):
            yield Batch(
                **{k: v[idx] for k, v in flat.items()},
                old_distribution_params=tuple(p[idx] for p in params),
            )

    storage.mini_batch_generator = generator


def sb3_actor_critic(alg, shared_trunk: bool = False, adam_eps: float = 1e-8, ortho_init: bool = False) -> None:
    """Make rsl-rl's PPO `alg` (MLP actor and critic) into SB3 0.8's actor-critic, in place.

    shared_trunk: the critic's hidden layers become the actor's (one trunk, as SB3's net_arch
    [256, 256]), and the value head is registered in the actor too, so rsl-rl's clipping of the
    actor's gradient norm clips the whole gradient as one vector (SB3's max_grad_norm; its later
    clip of the critic's part, a subset already within the limit, changes nothing). The optimizer
    is rebuilt over each parameter once. ortho_init: SB3's orthogonal initialisation (hidden
    layers gain sqrt 2, action mean 0.01, value 1; biases 0). adam_eps: SB3's Adam eps."""
    import torch

    if not (shared_trunk or ortho_init or adam_eps != 1e-8):
        return  # rsl-rl's own model as built (NGE's graph policy included)
    actor, critic = alg.actor, alg.critic
    if not (hasattr(actor, "mlp") and hasattr(critic, "mlp")):
        raise ValueError(f"ppo: SB3's actor-critic needs rsl-rl's MLP models, not {type(actor).__name__}")
    linear = torch.nn.Linear
    a_layers = [i for i, m in enumerate(actor.mlp) if isinstance(m, linear)]
    c_layers = [i for i, m in enumerate(critic.mlp) if isinstance(m, linear)]
    if shared_trunk:
        if a_layers[:-1] != c_layers[:-1]:
            raise ValueError("shared_trunk: the actor's and critic's hidden layers differ")
        for i in a_layers[:-1]:
            critic.mlp[i] = actor.mlp[i]
        actor.add_module("sb3_value_head", critic.mlp[c_layers[-1]])
    if ortho_init:
        gains = [(actor.mlp[i], math.sqrt(2.0)) for i in a_layers[:-1]]
        if not shared_trunk:
            gains += [(critic.mlp[i], math.sqrt(2.0)) for i in c_layers[:-1]]
        gains += [(actor.mlp[a_layers[-1]], 0.01), (critic.mlp[c_layers[-1]], 1.0)]
        with torch.no_grad():
            for layer, gain in gains:
                torch.nn.init.orthogonal_(layer.weight, gain=gain)
                layer.bias.zero_()
    if shared_trunk or adam_eps != 1e-8:
        # from the modules as they are now: the critic's own hidden layers are gone
        params = list({id(p): p for p in (*actor.parameters(), *critic.parameters())}.values())
        alg.optimizer = torch.optim.Adam(params, lr=alg.learning_rate, eps=adam_eps)


@dataclass
class PPORun:
    """One PPO training (the evaluation's per task, NGE's fine-tuning per body): the counted
    episodes' returns in the order they finished (step, then world) and what it cost."""

    returns: np.ndarray
    iterations: int
    env_steps: int
    unstable_episodes: int
    seconds: float  # the iterations, after construction and reset
    setup_seconds: float  # construction and reset
    sim_seconds: float  # env.step
    policy_seconds: float  # act, process_env_step, compute_returns
    train_seconds: float  # PPO updates
    overflow_growths: int = 0  # contact/constraint buffer doublings of the env
    graph_captured: bool = False  # the env's step ran as a captured graph

    @property
    def episodes(self) -> int:
        return int(self.returns.size)

    @property
    def env_steps_per_s(self) -> float:
        return self.env_steps / self.seconds if self.seconds > 0 else 0.0

    @property
    def max_ma25_return(self) -> float:
        """The paper's metric: the best 25-episode moving average of the returns."""
        return max_moving_average(self.returns)[0]

    def tail_mean(self, last: int) -> float:
        """Mean return of the last `last` finished episodes; -inf without them (NGE's fitness)."""
        tail = self.returns[-last:]
        return float(tail.mean()) if tail.size and np.isfinite(tail).all() else float("-inf")

    def summary(self) -> dict[str, Any]:
        """A task's result.json (without its returns: returns.npy holds them)."""
        best, last = max_moving_average(self.returns)
        return {
            "max_ma25_return": best,
            "final_ma25_return": last,
            "episodes": self.episodes,
            "env_steps": self.env_steps,
            "iterations": self.iterations,
            "seconds": self.seconds,
            "env_steps_per_s": self.env_steps_per_s,
            "unstable_episodes": self.unstable_episodes,
            "overflow_growths": self.overflow_growths,
            "graph_captured": self.graph_captured,
        }


def run_ppo(
    env: BodyVecEnv,
    rsl: dict,
    steps: int,
    *,
    seed: int,
    spread_starts: bool = False,
    skip_first_episodes: bool = False,
    start: Callable[[Any], None] | None = None,
    on_iteration: Callable[[int, int, np.ndarray, dict], None] | None = None,
) -> tuple[PPORun, Any]:
    """The PPO loop of the evaluation (`train`) and of NGE's fine-tuning: rsl-rl's PPO built
    from `rsl` after ``torch.manual_seed(seed)``, then `start(alg)` (a policy to continue from),
    then whole iterations of ``rsl["num_steps_per_env"]`` steps on every world until at least
    `steps` env steps are done. -> (the run, the algorithm).

    spread_starts: the worlds start spread over the episode (start lengths drawn from `seed`);
    skip_first_episodes: each world's first episode, cut short by that spread, is not counted.
    on_iteration(iteration, iterations, returns it finished, update losses) after each update."""
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    alg = construct_algorithm(env, rsl)
    if start is not None:
        start(alg)
    device = env.device
    T, N = int(rsl["num_steps_per_env"]), env.num_envs
    bootstrap = bool(rsl.get("bootstrap_timeouts", True))
    per_iter = N * T
    iterations = max(1, math.ceil(steps / per_iter))
    if spread_starts:
        env.reset()
        env.randomize_episode_lengths(torch.Generator().manual_seed(seed))
        obs = env.get_observations()
    else:
        obs = env.reset()
    alg.train_mode()
    done_buf = torch.zeros((T, N), dtype=torch.bool, device=device)
    ret_buf = torch.zeros((T, N), dtype=torch.float32, device=device)
    unstable = torch.zeros((), dtype=torch.float64, device=device)
    seen_first = torch.ones(N, dtype=torch.bool, device=device)
    if skip_first_episodes:
        seen_first.zero_()  # set once a world's first episode is over
    returns: list[np.ndarray] = []
    sim = policy = train = 0.0
    t1 = time.perf_counter()
    setup = t1 - t0
    for it in range(iterations):
        with torch.inference_mode():
            for s in range(T):
                ta = time.perf_counter()
                actions = alg.act(obs)
                tb = time.perf_counter()
                obs, rew, dones, extras = env.step(actions)
                tc = time.perf_counter()
                if not bootstrap:
                    extras = {k: v for k, v in extras.items() if k != "time_outs"}
                alg.process_env_step(obs, rew, dones, extras)
                d = dones > 0
                done_buf[s] = d & seen_first
                seen_first |= d
                ret_buf[s] = extras["episode_return"]
                unstable += extras["unstable"].sum()  # an unstable step ends its episode
                sim += tc - tb
                policy += (tb - ta) + (time.perf_counter() - tc)
            ta = time.perf_counter()
            alg.compute_returns(obs)
            policy += time.perf_counter() - ta
        ta = time.perf_counter()
        loss = alg.update()
        train += time.perf_counter() - ta
        env.check_overflow()
        fin = ret_buf[done_buf].cpu().numpy()  # finished in step order, then world order
        if fin.size:
            returns.append(fin)
        if on_iteration is not None:
            on_iteration(it + 1, iterations, fin, loss)
    allr = np.concatenate(returns) if returns else np.zeros(0)
    run = PPORun(
        returns=allr,
        iterations=iterations,
        env_steps=iterations * per_iter,
        unstable_episodes=int(unstable.item()),
        seconds=time.perf_counter() - t1,
        setup_seconds=setup,
        sim_seconds=sim,
        policy_seconds=policy,
        train_seconds=train,
        overflow_growths=env.stats.overflow_growths,
        graph_captured=env.stats.graph_captured,
    )
    return run, alg


def train(
    env: BodyVecEnv, steps: int, cfg: PPOConfig, *, seed: int = 0, writer=None, tag: str = "", progress=None
) -> tuple[PPORun, Any]:
    """Train a fresh PPO policy for at least `steps` environment steps (the evaluation: several
    worlds are spread over the episode and their first episodes left out; one world is not).
    -> (result, algorithm)."""
    per_iter = env.num_envs * cfg.steps_per_env

    def report(it: int, iterations: int, fin: np.ndarray, loss: dict) -> None:
        if writer is not None:
            step = it * per_iter
            for k, v in loss.items():
                writer.add_scalar(f"{tag}loss/{k}", float(v), step)
            if fin.size:
                writer.add_scalar(f"{tag}episode_return", float(fin.mean()), step)
        if progress is not None:
            progress(it, iterations, fin)

    # one world runs its episodes one after another from a reset, as SB3's single env does: no
    # spread to make, and its first episode is a whole one that counts
    spread = env.num_envs > 1
    return run_ppo(
        env, cfg.rsl_cfg(), steps, seed=seed, spread_starts=spread, skip_first_episodes=spread, on_iteration=report
    )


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


__all__ = [
    "MA_WINDOW",
    "PPO_PRESETS",
    "PPOConfig",
    "PPORun",
    "construct_algorithm",
    "max_moving_average",
    "paper_ppo",
    "sb3_minibatch_indices",
    "sb3_minibatches",
    "policy_rollout",
    "run_ppo",
    "sb3_actor_critic",
    "train",
    "with_preset",
]
