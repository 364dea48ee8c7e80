"""TAME and the baselines that share its rollouts and classifier: TAMR, VarEA and Random.

Data flows one way: bodies -> one population model -> batched rollouts -> classifier buffer ->
q_phi training (VarEA: the variance of final states instead) -> fitness of every stored body ->
parents -> children.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import faults
from .. import morphology as M
from ..rollout import Rollouts, collect
from ..schema import key
from .records import BodyRecord, generation_row
from .strategy import Context, Strategy, register

if TYPE_CHECKING:  # torch is imported when a run first trains
    from ..classifier import Trainer


def fresh_classifier(generation: int, reset_every: int) -> bool:
    """Whether q_phi (and Adam) is re-initialised before training in `generation` (SPEC section 4).

    Generations are numbered from 0 (the one that trains on the initial population, always on a
    new model). The release re-initialises right after generation k's children are made, for k =
    reset_every, 2 reset_every, ... (k > 0), so the next generation, k + 1, trains from scratch:
    with reset_every = 12, generations 13, 25, 37 and 49. 0 = never (the no-resets ablation).
    """
    return bool(reset_every) and generation > reset_every and (generation - 1) % reset_every == 0


def select_parents(ranking: Sequence[int], population: int, elite: int, top_fraction: float, rng) -> list[int]:
    """SPEC 5: children 0..elite-1 mutate ranks 0..elite-1; the rest mutate bodies drawn
    uniformly from the top `top_fraction` of all bodies once that set has more than 5 members
    (before that, child i mutates rank i)."""
    n_top = int(len(ranking) * top_fraction)
    parents = []
    for i in range(population):
        if i < elite or n_top <= 5:
            parents.append(int(ranking[i % len(ranking)]))
        else:
            parents.append(int(ranking[int(rng.integers(0, n_top))]))
    return parents


@register("tame")
class TAME(Strategy):
    """2P random bodies rolled out; then per generation: train q_phi on every stored sample,
    score every body, select parents, mutate P children and roll them out (SPEC 4, 5)."""

    def __init__(self, ctx: Context):
        super().__init__(ctx)
        from ..classifier import ClassifierBuffer, ClassifierConfig

        cfg, keys = ctx.cfg, ctx.cfg.classifier
        self.ccfg = ClassifierConfig(
            hidden=keys.hidden,
            aggr=keys.aggr,
            precision=cfg.precision,
            lr=keys.lr,
            batch_size=keys.batch_size,
            layout=keys.layout,
            threads=cfg.threads,
        )
        self.buffer = ClassifierBuffer(ctx.sc, device=ctx.torch_device)
        self.trainer: Trainer | None = None  # q_phi and its Adam, from the first training on

    def initial_bodies(self) -> int:
        return 2 * self.ctx.cfg.population

    def makes_children(self, g: int) -> bool:
        return g < self.total_generations() - 1  # the last children would never be scored

    # ---- state -------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        learned = {"model": None, "optimizer": None} if self.trainer is None else self.trainer.state_dict()
        return {"buffer": self.buffer.state_dict(), **learned}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        from ..classifier import ClassifierBuffer, Trainer

        ctx = self.ctx
        self.buffer = ClassifierBuffer.from_state_dict(state["buffer"], ctx.sc, device=ctx.torch_device)
        if state["model"] is not None:
            self.trainer = Trainer.fresh(self.buffer, self.ccfg, device=ctx.torch_device)
            self.trainer.load_state_dict(state)

    def rolled_out(self) -> list[int]:
        return self.buffer.body_ids.tolist() if self.buffer.n_bodies else []

    # ---- pieces ------------------------------------------------------------------------------
    def collect(self, records: list[BodyRecord], generation: int | str) -> Rollouts:
        ctx, cfg = self.ctx, self.ctx.cfg
        r = collect(
            [b.morphology for b in records],
            ctx.sc,
            cfg.episodes,
            ctx.rng,
            backend=cfg.backend,
            device=cfg.device,
            slots=cfg.population,
            same_primitive=cfg.same_primitive,
        )
        faults.point("rollout", generation, ctx.out)
        self.buffer.add_rollouts([b.id for b in records], [b.morphology for b in records], r)
        for b, v in zip(records, r.valid):
            b.valid_episodes = int(v.sum())
        bad = [b for b in records if b.valid_episodes < cfg.episodes]
        if bad:
            ctx.log(
                f"physics faults: {r.n_invalid} of {len(records) * cfg.episodes} episodes non-finite or exploding "
                f"(bodies {', '.join(str(b.id) for b in bad)}); excluded from training, those bodies rank last"
            )
        return r

    def fault_counts(self, records: list[BodyRecord], r: Rollouts) -> dict[str, Any]:
        """Physics-fault counts of one rollout for generations.jsonl."""
        return {
            "invalid_episodes": r.n_invalid,
            "unstable_bodies": [b.id for b in records if b.valid_episodes < self.ctx.cfg.episodes],
            "overflow_retries": r.overflow_retries,
            "solver_warnings": r.solver_warnings,
        }

    def score(self, generation: int, epochs: int):
        """-> (fitness of every stored body, the classifier's training stats)."""
        from ..classifier import Trainer
        from ..fitness import fitness

        ctx, cfg = self.ctx, self.ctx.cfg
        if self.trainer is None:
            self.trainer = Trainer.fresh(
                self.buffer, self.ccfg, seed=int(ctx.rng.integers(0, 2**31 - 1)), device=ctx.torch_device
            )
        elif fresh_classifier(generation, cfg.classifier.reset_every):
            self.trainer.reset(seed=int(ctx.rng.integers(0, 2**31 - 1)))
        seed = int(ctx.rng.integers(0, 2**62))
        stats = self.trainer.train(self.buffer, epochs, generator=seed)
        faults.point("train", generation, ctx.out)
        res = fitness(
            self.trainer.model,
            self.buffer,
            ctx.sc,
            noise_seed=int(ctx.rng.integers(0, 2**62)),
            batch_size=self.ccfg.eval_batch_size,
        )
        return res, stats

    def train_and_score(self, generation: int, epochs: int):
        res, stats = self.score(generation, epochs)
        cfg, bodies = self.ctx.cfg, self.ctx.records.bodies
        # a body with any non-finite or exploding episode is a simulation artefact: lowest fitness
        unstable = np.array([bodies[int(i)].valid_episodes < cfg.episodes for i in res.body_ids], dtype=bool)
        res.fitness = np.where(unstable, -np.inf, res.fitness)
        by_id = res.by_id()
        for b in bodies:
            f = by_id.get(b.id, -math.inf)
            b.fitness = f
            b.fitness_history.append([generation, f])
        acc = None
        if stats is not None:  # a classifier was trained: its accuracy over the valid episodes
            ok = np.isfinite(res.accuracy)
            acc = float(np.average(res.accuracy[ok], weights=res.valid_episodes[ok])) if ok.any() else None
        return res, stats, acc

    # ---- the strategy ------------------------------------------------------------------------
    def begin(self) -> str | None:
        ctx = self.ctx
        n0 = self.initial_bodies()
        t0 = time.perf_counter()
        recs = [ctx.records.new_body(M.sample(ctx.sc, ctx.rng), None, 0) for _ in range(n0)]
        r = self.collect(recs, "init")
        ctx.records.initial_sim_seconds = r.sim_seconds + r.setup_seconds
        ctx.records.initial_faults = self.fault_counts(recs, r)
        return (
            f"initial population: {n0} bodies, {r.body_steps:,} body-steps in {time.perf_counter() - t0:.1f}s "
            f"({r.backend} on {r.device})"
        )

    def epochs(self) -> int:
        """q_phi's epochs per generation: `classifier.epochs`, else SPEC 4's for the scenario's kind."""
        given = self.ctx.cfg.classifier.epochs
        return given if given is not None else (10 if self.ctx.sc.kind == "arm" else 15)

    def generation(self, g: int, t0: float) -> dict[str, Any]:
        ctx, cfg, sc = self.ctx, self.ctx.cfg, self.ctx.sc
        res, stats, acc = self.train_and_score(g, self.epochs())
        n_children, sim, fault_counts = 0, 0.0, {}
        if self.makes_children(g):
            bodies = ctx.records.bodies
            parents = select_parents(res.ranking(), cfg.population, cfg.elite, cfg.top_fraction, ctx.rng)
            kids = [ctx.records.new_body(M.mutate(bodies[p].morphology, sc, ctx.rng), p, g + 1) for p in parents]
            r = self.collect(kids, g)
            n_children, sim, fault_counts = len(kids), r.sim_seconds + r.setup_seconds, self.fault_counts(kids, r)
        return generation_row(
            ctx.records,
            g,
            t0,
            ctx.records.bodies,
            children=n_children,
            sim_seconds=sim,
            train_seconds=stats.seconds if stats else 0.0,
            classifier_accuracy=acc,
            classifier_loss=stats.loss if stats else None,
            faults=fault_counts,
        )

    def postfix(self, row: dict[str, Any]) -> dict[str, str]:
        return {
            "best": f"{row['best_fitness']:.3f}",
            "sim": f"{row['sim_seconds']:.1f}s",
            "train": f"{row['train_seconds']:.1f}s",
        }

    def summary(self, row: dict[str, Any]) -> str:
        return (
            f"gen {row['generation']}: best {row['best_fitness']:.4f} mean {row['mean_fitness']:.4f} "
            f"bodies {row['n_bodies']} sim {row['sim_seconds']:.1f}s train {row['train_seconds']:.1f}s"
        )


@dataclass
class TAMRKeys:
    """TAMR's keys (`tamr.<key>=`)."""

    bodies: int = key(1440, "random bodies ranked once", lo=1, hi=1000000)
    epochs: int = key(30, "q_phi's epochs over them (`classifier.epochs` wins when given)", lo=0, hi=10000)


@register("tamr")
class TAMR(TAME):
    """TAME-Random: one generation over `tamr.bodies` random bodies, no children."""

    keys_group = ("tamr", TAMRKeys)

    @classmethod
    def planned_bodies(cls, cfg) -> tuple[int, int]:
        return cfg.group("tamr").bodies, cfg.episodes

    def initial_bodies(self) -> int:
        return self.ctx.cfg.group("tamr").bodies

    def epochs(self) -> int:
        given = self.ctx.cfg.classifier.epochs
        return given if given is not None else self.ctx.cfg.group("tamr").epochs

    def total_generations(self) -> int:
        return 1

    def makes_children(self, g: int) -> bool:
        return False


@register("random")
class Random(Strategy):
    """One random body, never simulated: the lower bound of the evaluation."""

    reports_progress = False

    @classmethod
    def planned_bodies(cls, cfg) -> tuple[int, int]:
        return 1, 0

    def total_generations(self) -> int:
        return 1

    def begin(self) -> str | None:
        self.ctx.records.new_body(M.sample(self.ctx.sc, self.ctx.rng), None, 0)
        return None

    def generation(self, g: int, t0: float) -> dict[str, Any]:
        return generation_row(self.ctx.records, g, t0, self.ctx.records.bodies, children=0, sim_seconds=0.0)


@register("varea")
class VarEA(TAME):
    """TAME's loop with the variance of final states as fitness: no classifier."""

    def score(self, generation: int, epochs: int):
        from ..fitness import variance_fitness

        return variance_fitness(self.buffer), None


__all__ = ["TAME", "TAMR", "Random", "VarEA", "fresh_classifier", "select_parents"]
