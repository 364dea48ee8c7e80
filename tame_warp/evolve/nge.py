"""Task-supervised baselines: NGE-like and NGE-Pruning (SPEC section 5, paper section 4).

``python -m tame_warp.evolve algo=nge`` / ``algo=nge_prune``; the run directory is TAME's
(docs/runs.md); docs/baselines.md has the decisions and measurements.

NGE-like, per generation g (population P = 24):

- g = 0: P random bodies, each with a fresh GraphConv policy (`evolve.graph_policy`);
- g >= 1: rank the population by fitness; keep the top K = round(14/24 P) = 14; make
  5 children of parents drawn uniformly from the kept 14 and 4 of parents drawn uniformly from
  the other 10 (the split of the paper's 9 scaled to P - K - 1), and 1 random body. A child
  starts from a copy of its parent's policy (actor and critic), the per-joint action std mapped
  joint by joint through `mutate_tracked`'s node map; the random body starts fresh;
- every member of the population then fine-tunes its policy with rsl-rl PPO for `nge.steps`
  environment steps (default episodes x rollout.steps = 32 x 350 = 11,200 for locomotion; twice
  that in generation 0) on the multi-task `BodyVecEnv` (every world moves to the next of the
  scenario's tasks at each reset; a one-hot task id in the observation where there are several);
- fitness = mean return of the last 9 episodes finished in that fine-tuning.

The fine-tunings of a generation are independent given their parents' policies and seeds, so
``nge.workers`` processes may run them side by side (`FinetunePool`) with the same results.

So a run of G generations takes P x nge.steps x (G + 1) environment steps, TAME's
(2P + (G - 1) P) x episodes x rollout.steps for the same scenario: the paper's fairness rule.

Episodes: ``nge.envs`` (8) worlds, each running episodes of the scenario's *evolution* length
(rollout.steps: 350 locomotion, 100 reach, 125 push), so a generation's 11,200 steps are 8 worlds
x 4 episodes = 32 episodes, as many as a TAME child's, and the last 9 come from the final quarter
of the fine-tuning. (The evaluation's 1000-step episodes would give 11 per generation, most
started by an earlier policy.)

NGE-Pruning (``nge_prune``): the same, except that from generation ``nge.prune_from`` (2) each of
the 9 mutated children is the best of ``nge.candidates`` (4) candidate mutations of parents drawn
by the same rule, ranked by a GraphConv value network on the body's line graph (static features,
3 x GraphConv 192 summing over the doubled line-graph edges like the policy's, mean pool, Linear): one dropout mask (p 0.5) is drawn per generation and kept
for every candidate, a Thompson sample of the value function. The network is trained after each
generation, MSE on the z-scored fitness of the last 72 (body, fitness) pairs, batch 36, 2 epochs,
Adam lr 0.025.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .. import morphology as M
from ..scenarios import Scenario
from ..schema import key
from .records import TB_KEYS, BodyRecord, generation_row
from .strategy import Context, Strategy, register

if TYPE_CHECKING:  # rsl-rl is imported when a body is first fine-tuned
    from ..evaluate.ppo import PPORun

KEEP_FRACTION = 14 / 24
TOP_SHARE = 5 / 9  # of the mutated children, the share whose parents come from the kept ones
LAST_EPISODES = 9
UPDATES_PER_GENERATION = 8  # PPO iterations per generation when nge.steps_per_env is null
# value network of NGE-Pruning (SPEC 5)
VALUE_BUFFER, VALUE_BATCH, VALUE_EPOCHS, VALUE_LR, VALUE_DROPOUT = 72, 36, 2, 0.025, 0.5


def population_split(population: int) -> tuple[int, int, int, int]:
    """(keep, children from the kept, children from the rest, random) summing to `population`:
    (14, 5, 4, 1) for 24."""
    keep = int(round(population * KEEP_FRACTION))
    new = population - keep
    rand = 1 if new >= 1 else 0
    top = int(round((new - rand) * TOP_SHARE))
    return keep, top, new - rand - top, rand


def rollout_length(steps_per_world: int, updates: int = UPDATES_PER_GENERATION) -> int:
    """PPO rollout length T for `nge.steps_per_env=null`: the divisor of the steps each world
    runs per generation closest to steps_per_world / updates (1400 -> 175 for 2d, 400 -> 50 for
    reach, 500 -> 50 for push), so a generation is a whole number of PPO iterations."""
    target = steps_per_world / updates
    divisors = [d for d in range(1, steps_per_world + 1) if steps_per_world % d == 0]
    return min(divisors, key=lambda d: (abs(d - target), -d))


def tasks_for(sc):
    """The scenario's paper tasks with the evolution's episode length (module docstring)."""
    from ..evaluate.tasks import resolve

    return [replace(t, episode_length=int(sc.rollout.steps)) for t in resolve(sc, None)]


def finetune(
    body: M.Morphology,
    sc,
    state: dict | None,
    steps: int,
    *,
    envs: int,
    steps_per_env: int,
    seed: int,
    ppo=None,
    hidden: int = 192,
    device: str | None = None,
    mixed_precision: bool = False,
    on_terrain: bool = True,
    pad: bool = False,
) -> tuple[dict, PPORun]:
    """PPO fine-tuning of one body's graph policy for at least `steps` env steps on the
    multi-task env. state: {"actor", "critic", "lr"} to start from (None: a fresh policy).
    mixed_precision: rsl-rl's bf16 autocast in the PPO updates (2.5x faster on this CPU's AMX).
    on_terrain: the body stands on a terrain of its own (flat ground for scenarios without one).
    pad: the env's model padded to the scenario's largest body (`BodyVecEnv(pad=True)`).
    -> (the new state, the PPO run); the body's fitness is `run.tail_mean(LAST_EPISODES)`."""
    from ..evaluate.env import BodyVecEnv
    from ..evaluate.ppo import PPOConfig, run_ppo
    from ..scene import sample_terrain
    from .graph_policy import graph_spec, rsl_cfg

    t0 = time.perf_counter()
    tasks = tasks_for(sc)
    multi = len(tasks) > 1
    # NGE-like evolves on terrain, as the paper says every method did (SPEC 2 "Start height"): a
    # terrain per fine-tuning drawn from its seed, so the loop's random stream is unchanged
    terrain = sample_terrain(sc, np.random.default_rng([seed, 11])) if on_terrain else None
    env = BodyVecEnv(
        body, sc, tasks, envs, device=device, seed=seed, cycle=multi, onehot=multi, terrain=terrain, pad=pad
    )
    ppo = replace(ppo or PPOConfig(), envs=envs, steps_per_env=steps_per_env)
    cfg = rsl_cfg(ppo, graph_spec(body, sc, env.obs_layout()), hidden=hidden)
    cfg["algorithm"]["use_mixed_precision"] = bool(mixed_precision)
    env_seconds = time.perf_counter() - t0

    def start(alg) -> None:
        if state is not None:
            alg.actor.load_state_dict(state["actor"])
            alg.critic.load_state_dict(state["critic"])
            alg.learning_rate = float(state["lr"])
            for g in alg.optimizer.param_groups:
                g["lr"] = alg.learning_rate

    run, alg = run_ppo(env, cfg, steps, seed=seed, start=start)
    run.setup_seconds += env_seconds  # the env's construction too
    new_state = {
        "actor": {k: v.detach().cpu().clone() for k, v in alg.actor.state_dict().items()},
        "critic": {k: v.detach().cpu().clone() for k, v in alg.critic.state_dict().items()},
        "lr": float(alg.learning_rate),
        "joint_nodes": body.joint_nodes(),
    }
    env.close()
    return new_state, run


def child_state(parent_state: dict, child: M.Morphology, origin: list[int]) -> dict:
    """The parent's policy for a mutated child: shared weights copied, the per-joint std mapped
    through the node map (`graph_policy.inherit_state`); the critic has no per-joint parameter."""
    from .graph_policy import inherit_state

    return {
        "actor": inherit_state(parent_state["actor"], parent_state["joint_nodes"], child.joint_nodes(), origin),
        "critic": {k: v.clone() for k, v in parent_state["critic"].items()},
        "lr": parent_state["lr"],
        "joint_nodes": child.joint_nodes(),
    }


@dataclass(frozen=True)
class FinetuneJob:
    """One body's fine-tuning in a generation: everything `finetune` needs, picklable, so that a
    worker process runs it as the loop's own process would (its seed fixes every random draw)."""

    body: M.Morphology
    sc: Scenario  # the run's, its overrides included
    state: dict | None
    steps: int
    envs: int
    steps_per_env: int
    seed: int
    hidden: int
    device: str | None
    mixed_precision: bool
    pad: bool


def run_job(job: FinetuneJob) -> tuple[dict, PPORun]:
    """`finetune` of one job (in this process or a worker's); the job's fields are its arguments."""
    return finetune(**{f.name: getattr(job, f.name) for f in fields(job)})


def _init_worker(threads: int) -> None:
    torch.set_num_threads(threads)


class FinetunePool:
    """`nge.workers` processes that fine-tune a generation's bodies side by side. The bodies'
    fine-tunings are independent given their parents' policies and their seeds (drawn in the
    population's order before any runs), so the results are those of one process, in order.
    Spawned (CUDA cannot be forked), once per run; each worker pays its imports and Warp's module
    loads once."""

    def __init__(self, workers: int, threads: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.workers = workers
        self._pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(threads,),
        )

    def map(self, jobs: list[FinetuneJob]) -> list[tuple[dict, PPORun]]:
        return list(self._pool.map(run_job, jobs))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


# ---- NGE-Pruning's value network -------------------------------------------------------------
class ValueNet(nn.Module):
    """Predicted (z-scored) fitness of a body from its line graph: 3 x GraphConv + ReLU +
    dropout, mean over joints, Linear(hidden, 1)."""

    def __init__(self, in_dim: int, hidden: int = 192, layers: int = 3, p: float = VALUE_DROPOUT):
        super().__init__()
        from ..classifier import DenseGraphConv

        dims = [in_dim] + [hidden] * layers
        self.convs = nn.ModuleList([DenseGraphConv(a, b) for a, b in zip(dims[:-1], dims[1:])])
        self.head = nn.Linear(hidden, 1)
        self.p, self.hidden = p, hidden

    def forward(self, x, adj, mask, masks: list[torch.Tensor] | None = None) -> torch.Tensor:
        """x (B, J, F), adj (B, J, J) edge counts (`graph_batch`), mask (B, J) real joints. masks: one fixed
        dropout mask per layer (hidden,) (Thompson sampling); None = ordinary dropout in train mode."""
        h = x
        for i, conv in enumerate(self.convs):
            h = F.relu(conv(h, adj))
            if masks is not None:
                h = h * masks[i]
            else:
                h = F.dropout(h, self.p, self.training)
        m = mask.unsqueeze(-1).float()
        pooled = (h * m).sum(1) / m.sum(1).clamp_min(1.0)
        return self.head(pooled).squeeze(-1)

    def thompson_masks(self, gen: torch.Generator) -> list[torch.Tensor]:
        keep = 1.0 - self.p
        return [(torch.rand(self.hidden, generator=gen) < keep).float() / keep for _ in self.convs]


def graph_batch(bodies: list[M.Morphology], sc, aggr: str = "add") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Padded (x, adj, mask) of the bodies' line graphs (static features).

    adj counts edges (2 per neighbour: the line graph's doubled edge list), so the GraphConvs sum
    as PyG's GraphConv does (SPEC 4, 8); ``aggr="mean"`` divides each row by its count."""
    graphs = [M.line_graph(b, sc) for b in bodies]
    J = max(1, max(g[0].shape[0] for g in graphs))
    Fd = M.feature_dim(sc)
    x = torch.zeros(len(bodies), J, Fd)
    adj = torch.zeros(len(bodies), J, J)
    mask = torch.zeros(len(bodies), J, dtype=torch.bool)
    for i, (f, e) in enumerate(graphs):
        n = f.shape[0]
        x[i, :n] = torch.from_numpy(f)
        mask[i, :n] = True
        adj[i] = torch.from_numpy(M.adjacency(e, J))
    if aggr == "mean":
        adj = adj / adj.sum(-1, keepdim=True).clamp_min(1.0)
    elif aggr != "add":
        raise ValueError(f"aggr: {aggr!r} is not add or mean")
    return x, adj, mask


def train_value(
    net: ValueNet,
    opt,
    bodies: list[M.Morphology],
    fitness: np.ndarray,
    sc,
    gen: torch.Generator,
    epochs: int = VALUE_EPOCHS,
    batch: int = VALUE_BATCH,
) -> float:
    """MSE on z-scored fitness; -> the last epoch's mean loss."""
    f = np.asarray(fitness, dtype=np.float64)
    ok = np.isfinite(f)
    if ok.sum() < 2:
        return float("nan")
    bodies = [b for b, k in zip(bodies, ok) if k]
    f = f[ok]
    y = torch.tensor((f - f.mean()) / (f.std() + 1e-8), dtype=torch.float32)
    x, adj, mask = graph_batch(bodies, sc)
    net.train()
    loss_sum = 0.0
    for _ in range(epochs):
        perm = torch.randperm(len(bodies), generator=gen)
        loss_sum, n = 0.0, 0
        for s in range(0, len(bodies), batch):
            idx = perm[s : s + batch]
            loss = F.mse_loss(net(x[idx], adj[idx], mask[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            loss_sum += loss.item() * len(idx)
            n += len(idx)
        loss_sum /= max(n, 1)
    return loss_sum


@torch.no_grad()
def value_scores(net: ValueNet, bodies: list[M.Morphology], sc, masks) -> np.ndarray:
    net.eval()
    x, adj, mask = graph_batch(bodies, sc)
    return net(x, adj, mask, masks).numpy()


# ---- the strategies ------------------------------------------------------------------------------
@dataclass
class NGEKeys:
    """NGE-like's and NGE-Pruning's keys (`nge.<key>=`)."""

    steps: int | None = key(
        None,
        "PPO env steps per body per generation, doubled in generation 0; null = "
        "episodes x rollout.steps (the same total as TAME)",
        lo=1,
        hi=10**9,
    )
    envs: int = key(8, "worlds per body's env", lo=1, hi=65536)
    steps_per_env: int | None = key(None, "PPO rollout length (null: about 8 updates per generation)", lo=1, hi=100000)
    hidden: int = key(192, "width of the graph policy's and the value network's GraphConv layers", lo=1, hi=4096)
    candidates: int = key(4, "NGE-Pruning: candidate mutations per child", lo=1, hi=1000)
    prune_from: int = key(2, "NGE-Pruning: first pruned generation", lo=1, hi=100000)
    workers: int = key(
        1,
        "processes that fine-tune a generation's bodies side by side (one core, or one CUDA context, "
        "each); the run is the same for any number",
        lo=1,
        hi=256,
    )
    fixed_sizes: bool | None = key(
        None,
        "pad every body's env to the scenario's largest body, so the run compiles one mujoco_warp "
        "model (a new model shape recompiles 14-24 s on a GPU); null = on CUDA only",
        shown="null (on CUDA)",
    )


@register("nge")
class NGE(Strategy):
    """NGE-like with TAME's run directory, checkpoint and resume (docs/baselines.md)."""

    keys_group = ("nge", NGEKeys)
    extendable = True  # a generation makes its children at its start
    tb_keys = TB_KEYS + ("total_env_steps", "value_loss", "policy_seconds")

    def __init__(self, ctx: Context):
        super().__init__(ctx)
        self.population: list[int] = []  # body ids of the current population
        self.policies: dict[int, dict] = {}  # body id -> policy state (population members only)
        self.total_env_steps = 0
        self.value_data: list[tuple[int, float]] = []  # (body id, fitness), the last VALUE_BUFFER
        self.value_net: ValueNet | None = None  # NGE-Pruning's
        self.value_opt: torch.optim.Optimizer | None = None
        self.mixed_precision = False
        self.pool: FinetunePool | None = None

    # ---- settings ----------------------------------------------------------------------------
    def steps_per_generation(self) -> int:
        c, g = self.ctx.cfg, self.ctx.cfg.group("nge")
        return int(g.steps) if g.steps is not None else c.episodes * int(self.ctx.sc.rollout.steps)

    def fixed_sizes(self) -> bool:
        """Whether the bodies' envs are padded to one model shape (`nge.fixed_sizes`)."""
        from ..sim import warp_device_name

        g = self.ctx.cfg.group("nge")
        return (
            bool(g.fixed_sizes)
            if g.fixed_sizes is not None
            else warp_device_name(self.ctx.cfg.device).startswith("cuda")
        )

    def rollout_length(self) -> int:
        g = self.ctx.cfg.group("nge")
        if g.steps_per_env is not None:
            return int(g.steps_per_env)
        return rollout_length(math.ceil(self.steps_per_generation() / g.envs))

    def planned_env_steps(self) -> int:
        return self.ctx.cfg.population * self.steps_per_generation() * (self.ctx.cfg.generations + 1)

    def tame_env_steps(self) -> int:
        bodies, episodes = self.planned_bodies(self.ctx.cfg)
        return bodies * episodes * int(self.ctx.sc.rollout.steps)

    # ---- state -------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "nge": {
                "population": list(self.population),
                "policies": {int(k): v for k, v in self.policies.items()},
                "total_env_steps": self.total_env_steps,
                "value_data": [list(p) for p in self.value_data],
                "value_net": None if self.value_net is None else self.value_net.state_dict(),
                "value_opt": None if self.value_opt is None else self.value_opt.state_dict(),
            }
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        s = state["nge"]
        self.population = [int(i) for i in s["population"]]
        self.policies = {int(k): v for k, v in s["policies"].items()}
        self.total_env_steps = int(s["total_env_steps"])
        self.value_data = [(int(i), float(f)) for i, f in s["value_data"]]
        if self.value_net is not None and self.value_opt is not None and s["value_net"] is not None:
            self.value_net.load_state_dict(s["value_net"])
            self.value_opt.load_state_dict(s["value_opt"])

    # ---- pieces ------------------------------------------------------------------------------
    def _seed(self) -> int:
        return int(self.ctx.rng.integers(0, 2**31 - 1))

    def prunes(self, g: int) -> bool:
        return False

    def _make_children(self, g: int) -> tuple[list[BodyRecord], dict[str, Any]]:
        cfg, sc, rng, records = self.ctx.cfg, self.ctx.sc, self.ctx.rng, self.ctx.records
        bodies = records.bodies
        fit = {i: bodies[i].fitness for i in self.population}
        ranked = sorted(self.population, key=lambda i: (-fit[i] if math.isfinite(fit[i]) else math.inf, i))
        keep_n, n_top, n_rest, n_rand = population_split(len(ranked))
        keep, rest = ranked[:keep_n], ranked[keep_n:] or ranked[:keep_n]
        prune = self.prunes(g)
        k = cfg.group("nge").candidates if prune else 1
        info: dict[str, Any] = {"pruned": prune, "candidates": 0}
        masks = None
        if prune:
            assert self.value_net is not None, "NGE-Pruning makes its value net in prepare()"
            gen = torch.Generator().manual_seed(self._seed())
            masks = self.value_net.thompson_masks(gen)
        kids: list[BodyRecord] = []
        for pool, n in ((keep, n_top), (rest, n_rest)):
            cands = []
            for _ in range(n * k):
                p = pool[int(rng.integers(len(pool)))]
                child, origin = M.mutate_tracked(bodies[p].morphology, sc, rng)
                cands.append((p, child, origin))
            if prune and cands and self.value_net is not None:
                scores = value_scores(self.value_net, [c[1] for c in cands], sc, masks)
                order = np.argsort(-scores, kind="stable")[:n]
                info["candidates"] += len(cands)
                cands = [cands[i] for i in sorted(order.tolist())]
            for p, child, origin in cands:
                rec = records.new_body(child, p, g)
                self.policies[rec.id] = child_state(self.policies[p], child, origin)
                kids.append(rec)
        for _ in range(n_rand):
            kids.append(records.new_body(M.sample(sc, rng), None, g))
        survivors = set(keep)
        for i in self.population:
            if i not in survivors:
                self.policies.pop(i, None)
        self.population = keep + [r.id for r in kids]
        return kids, info

    def _train_value(self, g: int) -> float | None:
        if self.value_net is None:
            return None
        bodies = self.ctx.records.bodies
        self.value_data = (self.value_data + [(i, bodies[i].fitness) for i in self.population])[-VALUE_BUFFER:]
        gen = torch.Generator().manual_seed(self._seed())
        return train_value(
            self.value_net,
            self.value_opt,
            [bodies[i].morphology for i, _ in self.value_data],
            np.array([f for _, f in self.value_data]),
            self.ctx.sc,
            gen,
        )

    def _row(self, g, t0, stats: list[PPORun], n_children, info, value_loss) -> dict[str, Any]:
        records = self.ctx.records
        members = [records.bodies[i] for i in self.population]
        steps = sum(s.env_steps for s in stats)
        self.total_env_steps += steps
        unstable = [i for i, s in zip(self.population, stats) if s.unstable_episodes]
        extra = {
            "population": list(self.population),
            "policy_seconds": sum(s.policy_seconds for s in stats),
            "setup_seconds": sum(s.setup_seconds for s in stats),
            "value_loss": value_loss,
            "pruned": info.get("pruned", False),
            "candidates": info.get("candidates", 0),
            "env_steps": steps,
            "total_env_steps": self.total_env_steps,
            "episodes": sum(s.episodes for s in stats),
        }
        faults = {
            "invalid_episodes": sum(s.unstable_episodes for s in stats),
            "unstable_bodies": unstable,
            "overflow_retries": sum(s.overflow_growths for s in stats),
        }
        # the fitness columns over the current population (a culled body's fitness is never re-measured)
        row = generation_row(
            records,
            g,
            t0,
            members,
            children=n_children,
            sim_seconds=sum(s.sim_seconds for s in stats),
            train_seconds=sum(s.train_seconds for s in stats),
            faults=faults,
            extra=extra,
        )
        if g == 0:
            row["steps_per_generation"] = self.steps_per_generation()
            row["ppo_steps_per_env"] = self.rollout_length()
            row["ppo_mixed_precision"] = self.mixed_precision
            row["fixed_sizes"] = self.fixed_sizes()
            row["workers"] = 1 if self.pool is None else self.pool.workers
            row["planned_env_steps"] = self.planned_env_steps()
            row["tame_env_steps"] = self.tame_env_steps()
        return row

    # ---- the strategy ------------------------------------------------------------------------
    def prepare(self) -> None:
        cfg = self.ctx.cfg
        torch.set_num_threads(cfg.threads or 1)  # small GraphConv batches: a second thread only spins
        from ..classifier import resolve_precision

        self.mixed_precision = resolve_precision(cfg.precision, self.ctx.torch_device) == "bf16"
        generations = self.ctx.records.generations
        if generations:  # an extended run (resume with more generations) plans the new total
            generations[0].update(planned_env_steps=self.planned_env_steps(), tame_env_steps=self.tame_env_steps())
        workers = min(cfg.group("nge").workers, cfg.population)
        if workers > 1 and self.pool is None:  # the run's threads shared out among its workers
            self.pool = FinetunePool(workers, max(1, (cfg.threads or 1) // workers))

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool = None

    def generation(self, g: int, t0: float) -> dict[str, Any]:
        cfg, sc, records = self.ctx.cfg, self.ctx.sc, self.ctx.records
        B = self.steps_per_generation()
        info: dict[str, Any] = {}
        if g == 0:
            kids = [records.new_body(M.sample(sc, self.ctx.rng), None, 0) for _ in range(cfg.population)]
            self.population = [r.id for r in kids]
        else:
            kids, info = self._make_children(g)
        steps = 2 * B if g == 0 else B
        g_nge, pad = cfg.group("nge"), self.fixed_sizes()
        # the seeds first, in the population's order: the same draws as one body after another
        jobs = [
            FinetuneJob(
                body=records.bodies[i].morphology,
                sc=sc,
                state=self.policies.get(i),
                steps=steps,
                envs=g_nge.envs,
                steps_per_env=self.rollout_length(),
                seed=self._seed(),
                hidden=g_nge.hidden,
                device=cfg.device,  # None: cuda:0 where there is one, else the Warp CPU device
                mixed_precision=self.mixed_precision,
                pad=pad,
            )
            for i in self.population
        ]
        results = self.pool.map(jobs) if self.pool is not None else [run_job(j) for j in jobs]
        stats = []
        for i, (state, st) in zip(self.population, results):
            rec = records.bodies[i]
            self.policies[i] = state
            rec.fitness = st.tail_mean(LAST_EPISODES)
            rec.fitness_history.append([g, rec.fitness])
            rec.valid_episodes = max(0, cfg.episodes - st.unstable_episodes)
            stats.append(st)
        value_loss = self._train_value(g)
        return self._row(g, t0, stats, len(kids), info, value_loss)

    def postfix(self, row: dict[str, Any]) -> dict[str, str]:
        return {"best": _num(row["best_fitness"]), "steps": f"{row['total_env_steps']:,}"}

    def summary(self, row: dict[str, Any]) -> str:
        return (
            f"gen {row['generation']}: best {_num(row['best_fitness'])} mean {_num(row['mean_fitness'])} "
            f"env steps {row['total_env_steps']:,} ({row['seconds']:.0f}s: sim {row['sim_seconds']:.0f}s "
            f"policy {row['policy_seconds']:.0f}s ppo {row['train_seconds']:.0f}s)"
        )


@register("nge_prune")
class NGEPrune(NGE):
    """NGE-Pruning: NGE-like whose mutated children are the value network's pick of
    `nge.candidates` candidates each, from generation `nge.prune_from`."""

    def __init__(self, ctx: Context):
        super().__init__(ctx)
        cfg = ctx.cfg
        torch.manual_seed(int(np.random.default_rng([cfg.seed, 7]).integers(2**31)))
        self.value_net = ValueNet(M.feature_dim(ctx.sc), hidden=cfg.group("nge").hidden)
        self.value_opt = torch.optim.Adam(self.value_net.parameters(), lr=VALUE_LR)

    def prunes(self, g: int) -> bool:
        return g >= self.ctx.cfg.group("nge").prune_from and len(self.value_data) >= 2


def _num(v) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.2f}"


__all__ = [
    "NGE",
    "FinetuneJob",
    "FinetunePool",
    "NGEPrune",
    "ValueNet",
    "child_state",
    "finetune",
    "graph_batch",
    "population_split",
    "rollout_length",
    "run_job",
    "tasks_for",
    "train_value",
    "value_scores",
]
