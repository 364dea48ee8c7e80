"""TAME and its baselines: the evolution loop and the ``python -m tame_warp.evolve`` command.

Data flows one way: scenario config -> bodies -> one population model -> batched rollouts ->
classifier buffer -> q_phi training -> fitness of every stored body -> parents -> children.

    python -m tame_warp.evolve scenario=reach                  # the paper's settings
    python -m tame_warp.evolve preset=smoke scenario=2d        # seconds, on CPU
    python -m tame_warp.evolve -m seed=0,1,2 scenario=2d       # a sweep, one run per seed
    python -m tame_warp.evolve resume=true out=runs/2d-tame-s0 # continue a killed run

Every generation rewrites the run directory's files atomically and saves a checkpoint (model,
optimiser, buffer, RNG state); a killed run loses at most the generation in progress.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import morphology as M
from . import runs
from .config import ConfigError, RunConfig, Sweep, build, expand_sweeps, parse_overrides, to_dict
from .rollout import Rollouts, collect
from .scenarios import Scenario


@dataclass
class BodyRecord:
    id: int
    parent_id: int | None
    generation: int
    morphology: M.Morphology
    fitness: float = float("nan")
    fitness_history: list = field(default_factory=list)  # [generation, fitness] pairs
    valid_episodes: int = 0

    def to_row(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "parent_id": self.parent_id,
            "generation": self.generation,
            "fitness": self.fitness,
            "fitness_history": self.fitness_history,
            "valid_episodes": self.valid_episodes,
            "morphology": self.morphology.to_dict(),
        }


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


class Evolution:
    """One run: state that a checkpoint saves and restores exactly."""

    def __init__(self, cfg: RunConfig, sc: Scenario, sc_overrides: list[str], out: Path, log=print):
        from .classifier import ClassifierBuffer, ClassifierConfig

        self.cfg, self.sc, self.sc_overrides, self.out, self.log = cfg, sc, sc_overrides, out, log
        self.torch_device = "cuda" if (cfg.device or "").startswith("cuda") else "cpu"
        self.ccfg = ClassifierConfig(hidden=cfg.hidden, aggr=cfg.aggr, precision=cfg.precision, lr=cfg.lr,
                                     batch_size=cfg.batch_size, threads=cfg.threads)
        self.rng = np.random.default_rng(cfg.seed)
        self.buffer = ClassifierBuffer(sc, device=self.torch_device)
        self.model = None
        self.bodies: list[BodyRecord] = []
        self.generations: list[dict[str, Any]] = []
        self.next_generation = -1  # -1: the initial population has not been collected yet
        self.initial_sim_seconds = 0.0
        self.tb = None

    # ---- state -------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        from .classifier import optimizer

        opt = optimizer(self.model, self.cfg.lr).state_dict() if self.model is not None else None
        return {
            "format": 1,
            "config": to_dict(self.cfg, self.sc, self.sc_overrides),
            "next_generation": self.next_generation,
            "initial_sim_seconds": self.initial_sim_seconds,
            "rng": self.rng.bit_generator.state,
            "bodies": [b.to_row() for b in self.bodies],
            "generations": self.generations,
            "buffer": self.buffer.state_dict(),
            "model": None if self.model is None else self.model.state_dict(),
            "optimizer": opt,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        from .classifier import ClassifierBuffer, make_model, optimizer

        self.next_generation = state["next_generation"]
        self.initial_sim_seconds = state.get("initial_sim_seconds", 0.0)
        self.rng.bit_generator.state = state["rng"]
        self.bodies = [
            BodyRecord(r["id"], r["parent_id"], r["generation"], M.Morphology.from_dict(r["morphology"]),
                       float("nan") if r["fitness"] is None else r["fitness"], r["fitness_history"], r["valid_episodes"])
            for r in state["bodies"]
        ]
        self.generations = state["generations"]
        self.buffer = ClassifierBuffer.from_state_dict(state["buffer"], self.sc, device=self.torch_device)
        if state["model"] is not None:
            self.model = make_model(self.buffer, self.ccfg, device=self.torch_device)
            self.model.load_state_dict(state["model"])
            optimizer(self.model, self.cfg.lr).load_state_dict(state["optimizer"])

    def checkpoint(self) -> None:
        runs.save_checkpoint(self.out, self.state_dict())

    # ---- pieces ------------------------------------------------------------------------------
    def _collect(self, records: list[BodyRecord]) -> Rollouts:
        cfg = self.cfg
        r = collect([b.morphology for b in records], self.sc, cfg.episodes, self.rng, backend=cfg.backend,
                    device=cfg.device, slots=cfg.population, same_primitive=cfg.same_primitive)
        self.buffer.add_rollouts([b.id for b in records], [b.morphology for b in records], r)
        for b, v in zip(records, r.valid):
            b.valid_episodes = int(v.sum())
        return r

    def _new_record(self, body, parent_id, generation) -> BodyRecord:
        rec = BodyRecord(len(self.bodies), parent_id, generation, body)
        self.bodies.append(rec)
        return rec

    def _train_and_score(self, generation: int, epochs: int):
        from .classifier import make_model, train
        from .fitness import fitness, variance_fitness

        cfg = self.cfg
        stats = None
        if cfg.algo == "varea":
            res = variance_fitness(self.buffer)
        else:
            if self.model is None or (cfg.reset_every and generation % cfg.reset_every == 0):
                self.model = make_model(self.buffer, self.ccfg, seed=int(self.rng.integers(0, 2**31 - 1)),
                                        device=self.torch_device)
            seed = int(self.rng.integers(0, 2**62))
            stats = train(self.model, self.buffer, epochs, cfg.batch_size, cfg.lr, generator=seed)
            res = fitness(self.model, self.buffer, self.sc, noise_seed=int(self.rng.integers(0, 2**62)))
        by_id = res.by_id()
        for b in self.bodies:
            f = by_id.get(b.id, -math.inf)
            b.fitness = f
            b.fitness_history.append([generation, f])
        acc = None
        if cfg.algo != "varea":
            ok = np.isfinite(res.accuracy)
            acc = float(np.average(res.accuracy[ok], weights=res.valid_episodes[ok])) if ok.any() else None
        return res, stats, acc

    def _record_generation(self, generation, t0, sim, stats, acc, n_children, invalid):
        fits = np.array([b.fitness for b in self.bodies], dtype=np.float64)
        finite = fits[np.isfinite(fits)]
        top5 = np.sort(finite)[::-1][:5]
        best = max(self.bodies, key=lambda b: b.fitness if math.isfinite(b.fitness) else -math.inf)
        row = {
            "generation": generation,
            "best_fitness": float(finite.max()) if finite.size else None,
            "mean_fitness": float(finite.mean()) if finite.size else None,
            "top5_mean_fitness": float(top5.mean()) if top5.size else None,
            "best_id": best.id,
            "n_bodies": len(self.bodies),
            "children": n_children,
            "seconds": time.perf_counter() - t0,
            "sim_seconds": sim,
            "train_seconds": stats.seconds if stats else 0.0,
            "classifier_accuracy": acc,
            "classifier_loss": stats.loss if stats else None,
            "invalid_episodes": invalid,
            "mean_joints": float(np.mean([b.morphology.num_joints for b in self.bodies])),
        }
        if generation == 0:
            row["initial_sim_seconds"] = self.initial_sim_seconds  # the 2 x population start
        self.generations.append(row)
        return row

    def write_outputs(self) -> None:
        from .scene import body_mjcf

        out = self.out
        runs.write_jsonl(out / "generations.jsonl", self.generations)
        runs.write_jsonl(out / "bodies.jsonl", [b.to_row() for b in self.bodies])
        scored = [b for b in self.bodies if math.isfinite(b.fitness)] or self.bodies[:1]
        best = max(scored, key=lambda b: b.fitness if math.isfinite(b.fitness) else -math.inf)
        runs.write_json(out / "best.json", {"id": best.id, "generation": best.generation, "fitness": best.fitness,
                                            "morphology": best.morphology.to_dict()})
        runs.atomic_write_text(out / "best.xml", body_mjcf(best.morphology, self.sc))
        self._plot()
        self._tensorboard()

    def _plot(self) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        g = [r["generation"] for r in self.generations]
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for key, label in (("best_fitness", "best"), ("top5_mean_fitness", "top-5 mean"), ("mean_fitness", "mean")):
            ax.plot(g, [np.nan if r[key] is None else r[key] for r in self.generations], label=label)
        ax.set_xlabel("generation")
        ax.set_ylabel("fitness")
        ax.set_title(f"{self.cfg.algo} on {self.cfg.scenario} (seed {self.cfg.seed})")
        ax.legend()
        fig.tight_layout()
        buf = __import__("io").BytesIO()
        fig.savefig(buf, format="png", dpi=100)
        plt.close(fig)
        runs.atomic_write_bytes(self.out / "fitness.png", buf.getvalue())

    def _tensorboard(self) -> None:
        from torch.utils.tensorboard import SummaryWriter

        if self.tb is None:
            # purge_step drops events a killed run wrote past the checkpoint it resumes from
            first = self.generations[-1]["generation"] if self.generations else 0
            self.tb = SummaryWriter(str(self.out / "tb"), purge_step=first)
        r = self.generations[-1]
        for key in ("best_fitness", "mean_fitness", "top5_mean_fitness", "classifier_accuracy", "classifier_loss",
                    "seconds", "sim_seconds", "train_seconds", "n_bodies", "invalid_episodes", "mean_joints"):
            if r.get(key) is not None:
                self.tb.add_scalar(key, r[key], r["generation"])
        self.tb.flush()

    # ---- the loop ----------------------------------------------------------------------------
    def run(self, progress: bool = True) -> BodyRecord:
        cfg, sc = self.cfg, self.sc
        if cfg.algo == "random":
            return self._run_random()
        if self.next_generation < 0:
            n0 = cfg.tamr_bodies if cfg.algo == "tamr" else 2 * cfg.population
            t0 = time.perf_counter()
            recs = [self._new_record(M.sample(sc, self.rng), None, 0) for _ in range(n0)]
            r = self._collect(recs)
            self.next_generation = 0
            self.initial_sim_seconds = r.sim_seconds + r.setup_seconds
            self.checkpoint()
            self.log(f"initial population: {n0} bodies, {r.body_steps:,} body-steps in {time.perf_counter() - t0:.1f}s "
                     f"({r.backend} on {r.device})")
        total = 1 if cfg.algo == "tamr" else cfg.generations
        bar = _progress(total, self.next_generation, progress)
        for g in range(self.next_generation, total):
            t0 = time.perf_counter()
            res, stats, acc = self._train_and_score(g, cfg.resolved_epochs(sc))
            n_children, sim, invalid = 0, 0.0, 0
            if cfg.algo != "tamr" and g < total - 1:  # the last children would never be scored
                parents = select_parents(res.ranking(), cfg.population, cfg.elite, cfg.top_fraction, self.rng)
                kids = [self._new_record(M.mutate(self.bodies[p].morphology, sc, self.rng), p, g + 1) for p in parents]
                r = self._collect(kids)
                n_children, sim, invalid = len(kids), r.sim_seconds + r.setup_seconds, r.n_invalid
            row = self._record_generation(g, t0, sim, stats, acc, n_children, invalid)
            self.next_generation = g + 1
            self.write_outputs()
            self.checkpoint()
            if bar is not None:
                bar.set_postfix(best=f"{row['best_fitness']:.3f}", sim=f"{row['sim_seconds']:.1f}s",
                                train=f"{row['train_seconds']:.1f}s")
                bar.update(1)
            else:
                self.log(f"gen {g}: best {row['best_fitness']:.4f} mean {row['mean_fitness']:.4f} "
                         f"bodies {row['n_bodies']} sim {row['sim_seconds']:.1f}s train {row['train_seconds']:.1f}s")
        if bar is not None:
            bar.close()
        if self.tb is not None:
            self.tb.close()
        return max(self.bodies, key=lambda b: b.fitness if math.isfinite(b.fitness) else -math.inf)

    def _run_random(self) -> BodyRecord:
        t0 = time.perf_counter()
        if not self.bodies:
            self._new_record(M.sample(self.sc, self.rng), None, 0)
        self.generations = []
        self._record_generation(0, t0, 0.0, None, None, 0, 0)
        self.next_generation = 1
        self.write_outputs()
        self.checkpoint()
        return self.bodies[0]


def _progress(total: int, start: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=start, desc="generations", unit="gen", dynamic_ncols=True, file=sys.stderr)


def run(cfg: RunConfig, sc: Scenario, sc_overrides: list[str], log=print) -> Path:
    """Run (or resume) one evolution; returns the run directory."""
    out = Path(cfg.out_dir())
    if cfg.out is None and not cfg.resume:
        # no out= given: never reuse a directory, take the next free runs/<name>-N
        base, n = out, 1
        while (out / runs.CHECKPOINT).exists() or (out / runs.CHECKPOINT_PREV).exists():
            out, n = Path(f"{base}-{n}"), n + 1
        cfg.out = str(out)
    exists = (out / runs.CHECKPOINT).exists() or (out / runs.CHECKPOINT_PREV).exists()
    if exists and not cfg.resume:
        raise runs.RunDirError(f"out: {out} already holds a run; pass resume=true to continue it or choose another out")
    if cfg.resume and not exists:
        raise runs.RunDirError(f"out: {out} has no checkpoint to resume from (resume=true)")
    runs.check_writable(out)
    evo = Evolution(cfg, sc, sc_overrides, out, log=log)
    if cfg.resume:
        state = runs.load_checkpoint(out, warn=log)
        saved = state["config"]["run"]
        for key in ("scenario", "algo", "seed", "population", "episodes", "generations"):
            if saved[key] != getattr(cfg, key):
                raise ConfigError(f"{key}: {getattr(cfg, key)!r} differs from the resumed run's {saved[key]!r}")
        evo.load_state_dict(state)
        log(f"resuming {out} at generation {evo.next_generation}")
    else:
        runs.write_json(out / "config.json", to_dict(cfg, sc, sc_overrides))
        import yaml

        runs.atomic_write_text(out / "config.yaml", yaml.safe_dump(runs._clean(to_dict(cfg, sc, sc_overrides)),
                                                                  sort_keys=False))
    best = evo.run(progress=cfg.progress)
    log(f"best body {best.id} (generation {best.generation}) fitness {best.fitness:.4f}; run directory {out}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    multirun = False
    if argv and argv[0] in ("-m", "--multirun"):
        multirun, argv = True, argv[1:]
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        print("keys:", ", ".join(f.name for f in dataclasses.fields(RunConfig)), "and scenario keys such as rollout.steps")
        return 0
    try:
        pairs = parse_overrides(argv)
        swept = {k for k, v in pairs if isinstance(v, Sweep)}
        combos = expand_sweeps(pairs, multirun)
        configs = [build(c) for c in combos]
        if multirun:
            for i, (combo, (cfg, _, _)) in enumerate(zip(combos, configs)):
                tag = ",".join(f"{k}={v}" for k, v in combo if k in swept)
                cfg.out = f"{cfg.out or 'multirun'}/{i}_{tag}".replace(" ", "")
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for cfg, sc, sc_overrides in configs:
        try:
            run(cfg, sc, sc_overrides)
        except (ConfigError, runs.RunDirError, M.MorphologyError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:  # disk full or gone mid-run
            print(f"error: out: writing the run directory failed: {exc.strerror or exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
