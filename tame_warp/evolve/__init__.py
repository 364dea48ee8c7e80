"""TAME and its baselines: the evolution loop and the ``python -m tame_warp.evolve`` command.

Data flows one way: scenario config -> bodies -> one population model -> batched rollouts ->
classifier buffer -> q_phi training -> fitness of every stored body -> parents -> children.

    python -m tame_warp.evolve scenario=reach                  # the paper's settings
    python -m tame_warp.evolve preset=smoke scenario=2d        # seconds, on CPU
    python -m tame_warp.evolve -m seed=0,1,2 scenario=2d       # a sweep, one run per seed
    python -m tame_warp.evolve resume=true out=runs/2d-tame-s0 # continue a killed run

Every generation rewrites the run directory's files atomically and saves a checkpoint (model,
optimiser, buffer, RNG state); a killed run loses at most the generation in progress.
Exit codes: 0 done; 2 refused before the run directory was touched (bad input, unusable or full
out, a resume of a run made with another experiment version: `experiment.EXPERIMENT_VERSION`);
1 the run failed mid-way (disk full, physics buffers), its last checkpoint intact.
docs/reliability.md lists what is guaranteed.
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

from .. import experiment, faults, runs
from .. import morphology as M
from ..config import ConfigError, RunConfig, Sweep, build, expand_sweeps, parse_overrides, to_dict
from ..rollout import PhysicsOverflowError, Rollouts, collect
from ..scenarios import Scenario, load_scenario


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


class Evolution:
    """One run: state that a checkpoint saves and restores exactly."""

    def __init__(self, cfg: RunConfig, sc: Scenario, sc_overrides: list[str], out: Path, log=print):
        from ..classifier import ClassifierBuffer, ClassifierConfig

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
        self.initial_faults: dict[str, Any] = {}  # the initial population's physics-fault counts
        self.made_with = experiment.environment()  # config.json's `experiment`: kept across resumes
        self.tb = None

    # ---- state -------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        from ..classifier import optimizer

        opt = optimizer(self.model, self.cfg.lr).state_dict() if self.model is not None else None
        return {
            "format": 1,
            "config": to_dict(self.cfg, self.sc, self.sc_overrides, self.made_with),
            "next_generation": self.next_generation,
            "initial_sim_seconds": self.initial_sim_seconds,
            "initial_faults": self.initial_faults,
            "rng": self.rng.bit_generator.state,
            "bodies": [b.to_row() for b in self.bodies],
            "generations": self.generations,
            "buffer": self.buffer.state_dict(),
            "model": None if self.model is None else self.model.state_dict(),
            "optimizer": opt,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        from ..classifier import ClassifierBuffer, make_model, optimizer

        self.next_generation = state["next_generation"]
        self.made_with = state["config"].get("experiment") or self.made_with
        self.initial_sim_seconds = state.get("initial_sim_seconds", 0.0)
        self.initial_faults = state.get("initial_faults", {})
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
    def _collect(self, records: list[BodyRecord], generation: int | str) -> Rollouts:
        cfg = self.cfg
        r = collect([b.morphology for b in records], self.sc, cfg.episodes, self.rng, backend=cfg.backend,
                    device=cfg.device, slots=cfg.population, same_primitive=cfg.same_primitive)
        faults.point("rollout", generation, self.out)
        self.buffer.add_rollouts([b.id for b in records], [b.morphology for b in records], r)
        for b, v in zip(records, r.valid):
            b.valid_episodes = int(v.sum())
        bad = [b for b in records if b.valid_episodes < cfg.episodes]
        if bad:
            self.log(f"physics faults: {r.n_invalid} of {len(records) * cfg.episodes} episodes non-finite or exploding "
                     f"(bodies {', '.join(str(b.id) for b in bad)}); excluded from training, those bodies rank last")
        return r

    def _faults(self, records: list[BodyRecord], r: Rollouts) -> dict[str, Any]:
        """Physics-fault counts of one rollout for generations.jsonl."""
        return {"invalid_episodes": r.n_invalid,
                "unstable_bodies": [b.id for b in records if b.valid_episodes < self.cfg.episodes],
                "overflow_retries": r.overflow_retries, "solver_warnings": r.solver_warnings}

    def _new_record(self, body, parent_id, generation) -> BodyRecord:
        rec = BodyRecord(len(self.bodies), parent_id, generation, body)
        self.bodies.append(rec)
        return rec

    def _train_and_score(self, generation: int, epochs: int):
        from ..classifier import make_model, train
        from ..fitness import fitness, variance_fitness

        cfg = self.cfg
        stats = None
        if cfg.algo == "varea":
            res = variance_fitness(self.buffer)
        else:
            if self.model is None or fresh_classifier(generation, cfg.reset_every):
                self.model = make_model(self.buffer, self.ccfg, seed=int(self.rng.integers(0, 2**31 - 1)),
                                        device=self.torch_device)
            seed = int(self.rng.integers(0, 2**62))
            stats = train(self.model, self.buffer, epochs, cfg.batch_size, cfg.lr, generator=seed)
            faults.point("train", generation, self.out)
            res = fitness(self.model, self.buffer, self.sc, noise_seed=int(self.rng.integers(0, 2**62)))
        # a body with any non-finite or exploding episode is a simulation artefact: lowest fitness
        unstable = np.array([self.bodies[int(i)].valid_episodes < cfg.episodes for i in res.body_ids], dtype=bool)
        res.fitness = np.where(unstable, -np.inf, res.fitness)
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

    def _record_generation(self, generation, t0, sim, stats, acc, n_children, fault_counts):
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
            "invalid_episodes": fault_counts.get("invalid_episodes", 0),
            "unstable_bodies": fault_counts.get("unstable_bodies", []),
            "overflow_retries": fault_counts.get("overflow_retries", 0),
            "solver_warnings": fault_counts.get("solver_warnings", 0),
            "mean_joints": float(np.mean([b.morphology.num_joints for b in self.bodies])),
        }
        if generation == 0:
            row["initial_sim_seconds"] = self.initial_sim_seconds  # the 2 x population start
            for key, value in self.initial_faults.items():
                row[f"initial_{key}"] = value
        self.generations.append(row)
        return row

    def write_outputs(self) -> None:
        from ..scene import body_mjcf

        out = self.out
        runs.write_jsonl(out / "generations.jsonl", self.generations)
        faults.point("outputs", self.generations[-1]["generation"], out)
        runs.write_jsonl(out / "bodies.jsonl", [b.to_row() for b in self.bodies])
        runs.write_json(out / "faults.json", self.fault_summary())
        scored = [b for b in self.bodies if math.isfinite(b.fitness)] or self.bodies[:1]
        best = max(scored, key=lambda b: b.fitness if math.isfinite(b.fitness) else -math.inf)
        runs.write_json(out / "best.json", {"id": best.id, "generation": best.generation, "fitness": best.fitness,
                                            "morphology": best.morphology.to_dict()})
        runs.atomic_write_text(out / "best.xml", body_mjcf(best.morphology, self.sc))
        self._plot()
        self._tensorboard()

    def fault_summary(self) -> dict[str, Any]:
        """faults.json: the physics faults of the run so far, per body generation (docs/runs.md)."""
        E = self.cfg.episodes
        init = self.initial_faults
        simulated = set(self.buffer.body_ids.tolist()) if self.buffer.n_bodies else set()  # random's body is not
        rolled = [b for b in self.bodies if b.id in simulated]
        unstable = [{"id": b.id, "generation": b.generation, "invalid_episodes": E - b.valid_episodes}
                    for b in rolled if b.valid_episodes < E]
        per_gen: dict[int, dict[str, int]] = {}
        for b in rolled:
            d = per_gen.setdefault(b.generation, {"generation": b.generation, "bodies": 0, "invalid_episodes": 0,
                                                  "unstable_bodies": 0})
            d["bodies"] += 1
            d["invalid_episodes"] += E - b.valid_episodes
            d["unstable_bodies"] += int(b.valid_episodes < E)
        rows = self.generations
        return {
            "episodes_per_body": E,
            "invalid_episodes": sum(u["invalid_episodes"] for u in unstable),
            "unstable_bodies": unstable,
            "overflow_retries": init.get("overflow_retries", 0) + sum(r.get("overflow_retries", 0) for r in rows),
            "solver_warnings": init.get("solver_warnings", 0) + sum(r.get("solver_warnings", 0) for r in rows),
            "per_generation": [per_gen[g] for g in sorted(per_gen)],
        }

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
            r = self._collect(recs, "init")
            self.next_generation = 0
            self.initial_sim_seconds = r.sim_seconds + r.setup_seconds
            self.initial_faults = self._faults(recs, r)
            self.checkpoint()
            self.log(f"initial population: {n0} bodies, {r.body_steps:,} body-steps in {time.perf_counter() - t0:.1f}s "
                     f"({r.backend} on {r.device})")
        total = 1 if cfg.algo == "tamr" else cfg.generations
        bar = _progress(total, self.next_generation, progress)
        for g in range(self.next_generation, total):
            t0 = time.perf_counter()
            res, stats, acc = self._train_and_score(g, cfg.resolved_epochs(sc))
            n_children, sim, fault_counts = 0, 0.0, {}
            if cfg.algo != "tamr" and g < total - 1:  # the last children would never be scored
                parents = select_parents(res.ranking(), cfg.population, cfg.elite, cfg.top_fraction, self.rng)
                kids = [self._new_record(M.mutate(self.bodies[p].morphology, sc, self.rng), p, g + 1) for p in parents]
                r = self._collect(kids, g)
                n_children, sim, fault_counts = len(kids), r.sim_seconds + r.setup_seconds, self._faults(kids, r)
            row = self._record_generation(g, t0, sim, stats, acc, n_children, fault_counts)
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
        self._record_generation(0, t0, 0.0, None, None, 0, {})
        self.next_generation = 1
        self.write_outputs()
        self.checkpoint()
        return self.bodies[0]


def make_evolution(cfg: RunConfig, sc: Scenario, sc_overrides: list[str], out: Path, log=print) -> Evolution:
    """The loop for cfg.algo: `Evolution`, or `nge.NGEEvolution` for nge / nge_prune."""
    if cfg.algo in ("nge", "nge_prune"):
        from ..nge import NGEEvolution

        return NGEEvolution(cfg, sc, sc_overrides, out, log=log)
    return Evolution(cfg, sc, sc_overrides, out, log=log)


def _progress(total: int, start: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=start, desc="generations", unit="gen", dynamic_ncols=True, file=sys.stderr)


RESUME_FREE = ("out", "resume", "progress", "threads", "backend", "device", "precision", "preset")
"""Run keys a resumed command may change; every other key it names must equal the run's."""

EXTENDABLE_ALGOS = ("nge", "nge_prune")
"""Algos whose finished run may be resumed with a larger `generations`: their loop makes a
generation's children at its start, so a run extended from G to G' generations is the run that was
started with G' (tested). TAME skips its last generation's children, so it is not extendable."""


def resumed_config(saved: dict[str, Any], cfg: RunConfig, sc: Scenario, sc_overrides: list[str],
                   given: set[str] | None):
    """The resumed run's (cfg, scenario, overrides): the saved config, with the keys of
    `RESUME_FREE` the command names. A key the command names (every key when `given` is None)
    that differs from the run's is refused: ConfigError naming it."""
    from ..config import PRESET_VALUES

    names = [f.name for f in dataclasses.fields(RunConfig)]
    old = saved["run"]
    explicit = set(names) if given is None else set(given)
    if "preset" in explicit:
        explicit |= set(PRESET_VALUES.get(cfg.preset, {}))
    for key in names:
        if key in explicit and key not in RESUME_FREE and key in old and getattr(cfg, key) != old[key]:
            if key == "generations" and old.get("algo") in EXTENDABLE_ALGOS:
                if cfg.generations < old["generations"]:
                    raise ConfigError(f"generations: {cfg.generations} is below the resumed run's {old['generations']} "
                                      "(a resume may only extend an nge run)")
                continue
            raise ConfigError(f"{key}: {getattr(cfg, key)!r} differs from the resumed run's {old[key]!r} "
                              "(leave it out to keep the run's)")
    saved_sc = _plain(saved["scenario"])
    overrides = list(saved.get("scenario_overrides", []))
    named = [o for o in sc_overrides if o.split("=", 1)[0] in explicit]  # scenario keys the command sets
    if given is None or named:
        asked = sc if given is None else load_scenario(old["scenario"], overrides + named)
        key = _first_difference(_plain(asked.to_dict()), saved_sc)
        if key is not None:
            raise ConfigError(f"{key}: differs from the resumed run's scenario (leave it out to keep the run's)")
    values = {k: old[k] for k in names if k in old}
    for key in RESUME_FREE + ("generations",):
        if key in explicit:
            values[key] = getattr(cfg, key)
    values.update(resume=True, out=cfg.out_dir())
    new = RunConfig(**values)
    new_sc = load_scenario(new.scenario, overrides)
    key = _first_difference(_plain(new_sc.to_dict()), saved_sc)
    if key is not None:
        raise ConfigError(f"{key}: scenarios/{new.scenario}.yaml changed since this run started; restore it to resume")
    return new, new_sc, overrides


def _plain(obj: Any) -> Any:
    import json

    return json.loads(json.dumps(runs._clean(obj)))


def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            d = _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
            if d is not None:
                return d
        return None
    return None if a == b else (path or "scenario")


def estimate_run_bytes(cfg: RunConfig, sc: Scenario) -> int:
    """Disk a run needs at its largest: three checkpoints at once (the previous, the current and
    the new one's temporary file), bodies.jsonl twice while it is replaced, plots, TensorBoard and
    the write probe; per-sample and per-body sizes as measured on real checkpoints (a 60-generation
    2d run: 15 MB), plus a quarter."""
    from ..classifier import max_joints, state_slots
    from ..morphology import feature_dim, flat_dim

    if cfg.algo == "random":
        bodies, episodes = 1, 0
    elif cfg.algo == "tamr":
        bodies, episodes = cfg.tamr_bodies, cfg.episodes
    else:
        bodies, episodes = 2 * cfg.population + max(0, cfg.generations - 1) * cfg.population, cfg.episodes
    k, j, n, f = state_slots(sc), max_joints(sc), sc.morphology.max_nodes, feature_dim(sc)
    per_sample = 12 * k + 8 * j + 9
    per_body = 1200 + 4 * n * (f + n) + 16 * n + 48 + 4 * flat_dim(sc)
    h, d = cfg.hidden, max(f, flat_dim(sc)) + 3
    model = 3 * 4 * (2 * d * h + 4 * h * h + 16 * h)  # weights and Adam's two moments
    checkpoint = bodies * episodes * per_sample + bodies * per_body + model + (64 << 10)
    jsonl = bodies * 2500 + cfg.generations * 600
    return int(1.25 * (3 * checkpoint + 2 * jsonl + (4 << 20)))


def _check_backend(cfg: RunConfig) -> None:
    from ..rollout import resolve_backend

    try:
        resolve_backend(cfg.backend, cfg.device)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def run(cfg: RunConfig, sc: Scenario, sc_overrides: list[str], log=print, given: set[str] | None = None) -> Path:
    """Run (or resume) one evolution; returns the run directory.

    Every check that can refuse the command (out, resume's config, backend and device, free
    space, writability) runs before anything in `out` is written. With resume=true the run's
    saved config is used; `given` names the keys the command set (None: all of `cfg`), and each
    must agree with the run's except the operational `RESUME_FREE` keys."""
    out = Path(cfg.out_dir())
    if cfg.out is None and not cfg.resume:
        # no out= given: never reuse a directory, take the next free runs/<name>-N
        base, n = out, 1
        while (out / runs.CHECKPOINT).exists() or (out / runs.CHECKPOINT_PREV).exists():
            out, n = Path(f"{base}-{n}"), n + 1
        cfg.out = str(out)
    exists = (out / runs.CHECKPOINT).exists() or (out / runs.CHECKPOINT_PREV).exists()
    started = (out / "config.json").exists()  # a run killed before its first checkpoint has only this
    if exists and not cfg.resume:
        raise runs.RunDirError(f"out: {out} already holds a run; pass resume=true to continue it or choose another out")
    if cfg.resume and not exists and not started:
        raise runs.RunDirError(f"out: {out} has no checkpoint to resume from (resume=true)")
    state = None
    if cfg.resume:
        # a run made under other rules (or before they were versioned) is never continued
        made = experiment.read_record(out / "config.json")
        if made is not None:
            experiment.check_resumable(out, made)
        if exists:
            state = runs.load_checkpoint(out, warn=log)
            saved = state["config"]
        else:
            saved = _read_config(out)
        experiment.check_resumable(out, saved, packages=made is None)
        backend, device = cfg.backend, cfg.device
        cfg, sc, sc_overrides = resumed_config(saved, cfg, sc, sc_overrides, given)
        if (backend, device) != (saved["run"]["backend"], saved["run"]["device"]) and given is not None and (
                {"backend", "device"} & set(given)):
            log(f"note: backend={cfg.backend} device={cfg.device} differ from the run's; the resumed part may not "
                "match an uninterrupted run exactly")
    _check_backend(cfg)
    runs.check_space(out, estimate_run_bytes(cfg, sc))
    runs.check_writable(out)
    gone = runs.remove_stale_temps(out)
    if gone:
        log(f"removed {len(gone)} temporary file(s) a killed run left in {out}: {', '.join(gone)}")
    evo = make_evolution(cfg, sc, sc_overrides, out, log=log)
    if state is not None:
        evo.load_state_dict(state)
        log(f"resuming {out} at generation {evo.next_generation}")
        if cfg.generations != saved["run"]["generations"]:
            log(f"extending {out} from {saved['run']['generations']} to {cfg.generations} generations")
            _write_config(out, cfg, sc, sc_overrides, evo.made_with)
            evo.checkpoint()  # a kill before the next generation still resumes the extended run
    else:
        if cfg.resume:
            log(f"{out} was stopped before its first checkpoint; starting it again from the beginning")
        _write_config(out, cfg, sc, sc_overrides)
    best = evo.run(progress=cfg.progress)
    log(f"best body {best.id} (generation {best.generation}) fitness {best.fitness:.4f}; run directory {out}")
    faults_seen = evo.fault_summary()
    if faults_seen["invalid_episodes"]:
        log(f"physics faults: {faults_seen['invalid_episodes']} invalid episodes in {len(faults_seen['unstable_bodies'])} "
            f"bodies over the run (faults.json)")
    return out


def _write_config(out: Path, cfg: RunConfig, sc: Scenario, sc_overrides: list[str],
                  made_with: dict[str, Any] | None = None) -> None:
    import yaml

    data = to_dict(cfg, sc, sc_overrides, made_with)
    runs.write_json(out / "config.json", data)
    runs.atomic_write_text(out / "config.yaml", yaml.safe_dump(runs._clean(data), sort_keys=False))


def _read_config(out: Path) -> dict[str, Any]:
    import json

    try:
        saved = json.loads((out / "config.json").read_text())
        saved["run"], saved["scenario"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise runs.RunDirError(f"out: {out}/config.json is unreadable ({type(exc).__name__}); nothing to resume") from None
    return saved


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
    for combo, (cfg, sc, sc_overrides) in zip(combos, configs):
        given = {k for k, _ in combo} | ({"out"} if multirun else set())
        try:
            run(cfg, sc, sc_overrides, given=given)
        except (ConfigError, runs.RunDirError, M.MorphologyError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        except (OSError, PhysicsOverflowError) as exc:  # disk full or gone, buffers beyond growth: mid-run
            out = cfg.out_dir()
            if isinstance(exc, OSError):
                where = f" ({Path(exc.filename).name})" if isinstance(exc.filename, str) else ""
                what = f"out: writing {out} failed: {exc.strerror or exc}{where}"
            else:
                what = f"physics: {str(exc).splitlines()[0]}"
            print(f"error: {what}; the last checkpoint is intact, continue with resume=true out={out}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
