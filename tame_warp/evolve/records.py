"""A run's records and the files made from them: every body, the generation rows, and
generations.jsonl, bodies.jsonl, faults.json, best.json/.xml, fitness.png and TensorBoard
(docs/runs.md's run directory contract). One best-body rule serves them all: `best_body`."""

from __future__ import annotations

import io
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import faults, runs
from .. import morphology as M
from ..atomic import atomic_write_bytes

TB_KEYS = (
    "best_fitness",
    "mean_fitness",
    "top5_mean_fitness",
    "classifier_accuracy",
    "classifier_loss",
    "seconds",
    "sim_seconds",
    "train_seconds",
    "n_bodies",
    "invalid_episodes",
    "mean_joints",
)
"""generations.jsonl columns every run writes to TensorBoard; a strategy may add its own."""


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

    @classmethod
    def from_row(cls, r: dict[str, Any]) -> BodyRecord:
        # bodies.jsonl and checkpoints write a -inf/nan fitness as null
        return cls(
            r["id"],
            r["parent_id"],
            r["generation"],
            M.Morphology.from_dict(r["morphology"]),
            float("nan") if r["fitness"] is None else r["fitness"],
            r["fitness_history"],
            r["valid_episodes"],
        )


def ranked_fitness(b: BodyRecord) -> float:
    """The fitness a body ranks by: a non-finite one (unscored, unstable) below every other."""
    return b.fitness if math.isfinite(b.fitness) else -math.inf


def best_body(bodies: Sequence[BodyRecord]) -> BodyRecord:
    """The fittest body; the first of equals, so with nothing scored the first body."""
    return max(bodies, key=ranked_fitness)


def fitness_columns(bodies: Sequence[BodyRecord]) -> dict[str, Any]:
    """A generation row's fitness columns over `bodies` (None where nothing is finite)."""
    fits = np.array([b.fitness for b in bodies], dtype=np.float64)
    finite = fits[np.isfinite(fits)]
    top5 = np.sort(finite)[::-1][:5]
    return {
        "best_fitness": float(finite.max()) if finite.size else None,
        "mean_fitness": float(finite.mean()) if finite.size else None,
        "top5_mean_fitness": float(top5.mean()) if top5.size else None,
        "best_id": best_body(bodies).id,
    }


# fitness.png is redrawn at most this often (and at the run's end): matplotlib takes ~0.3 s a
# figure, more than a GPU generation's rollouts, and the plot is derived from generations.jsonl
PLOT_INTERVAL_S = 30.0

FAULT_COLUMNS = ("invalid_episodes", "unstable_bodies", "overflow_retries", "solver_warnings")


def generation_row(
    records: Records,
    generation: int,
    t0: float,
    scored: Sequence[BodyRecord],
    *,
    children: int,
    sim_seconds: float,
    train_seconds: float = 0.0,
    classifier_accuracy: float | None = None,
    classifier_loss: float | None = None,
    faults: dict[str, Any] | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The one generations.jsonl row builder of every algorithm: the fitness columns over the
    bodies it `scored` (TAME: every stored body; NGE: its population), what the generation made
    and cost, its physics-fault counts (`FAULT_COLUMNS`), the algorithm's own `extra` columns, and
    in generation 0 the initial population's cost and faults."""
    faults = faults or {}
    row = {
        "generation": generation,
        **fitness_columns(scored),
        "n_bodies": len(records.bodies),
        "children": children,
        "seconds": time.perf_counter() - t0,
        "sim_seconds": sim_seconds,
        "train_seconds": train_seconds,
        "classifier_accuracy": classifier_accuracy,
        "classifier_loss": classifier_loss,
        **(extra or {}),
        "invalid_episodes": faults.get("invalid_episodes", 0),
        "unstable_bodies": faults.get("unstable_bodies", []),
        "overflow_retries": faults.get("overflow_retries", 0),
        "solver_warnings": faults.get("solver_warnings", 0),
        "mean_joints": float(np.mean([b.morphology.num_joints for b in scored])) if scored else None,
    }
    if generation == 0:
        row["initial_sim_seconds"] = records.initial_sim_seconds  # the initial population's rollouts
        for name, value in records.initial_faults.items():
            row[f"initial_{name}"] = value
    return row


class Records:
    """Every body of a run and one row per finished generation, with what the initial
    population's rollout cost (row 0 and faults.json report it)."""

    def __init__(self, out: Path, cfg, sc):
        self.out, self.cfg, self.sc = out, cfg, sc
        self.bodies: list[BodyRecord] = []
        self.generations: list[dict[str, Any]] = []
        self.initial_sim_seconds = 0.0
        self.initial_faults: dict[str, Any] = {}  # the initial population's physics-fault counts
        self.tb: Any = None  # a SummaryWriter once asked for (torch's tensorboard, imported then)
        self.plotted_at: float | None = None  # perf_counter of the last fitness.png; None: none yet
        self.plotted_rows = 0  # generations in it

    def new_body(self, body: M.Morphology, parent_id: int | None, generation: int) -> BodyRecord:
        rec = BodyRecord(len(self.bodies), parent_id, generation, body)
        self.bodies.append(rec)
        return rec

    def state_dict(self) -> dict[str, Any]:
        return {
            "initial_sim_seconds": self.initial_sim_seconds,
            "initial_faults": self.initial_faults,
            "bodies": [b.to_row() for b in self.bodies],
            "generations": self.generations,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.initial_sim_seconds = state.get("initial_sim_seconds", 0.0)
        self.initial_faults = state.get("initial_faults", {})
        self.bodies = [BodyRecord.from_row(r) for r in state["bodies"]]
        self.generations = state["generations"]

    # ---- files -------------------------------------------------------------------------------
    def write_outputs(self, rolled_out: Iterable[int], tb_keys: Sequence[str] = TB_KEYS) -> None:
        """Rewrite every run file from the records; `rolled_out`: the ids of the bodies whose
        episodes faults.json counts."""
        from ..scene import body_mjcf

        rd = runs.RunDir(self.out)
        runs.write_jsonl(rd.generations, self.generations)
        faults.point("outputs", self.generations[-1]["generation"], rd.path)
        runs.write_jsonl(rd.bodies, [b.to_row() for b in self.bodies])
        runs.write_json(rd.faults, self.fault_summary(rolled_out))
        best = best_body(self.bodies)
        runs.write_json(
            rd.best,
            {
                "id": best.id,
                "generation": best.generation,
                "fitness": best.fitness,
                "morphology": best.morphology.to_dict(),
            },
        )
        runs.atomic_write_text(rd.best_mjcf, body_mjcf(best.morphology, self.sc))
        if self.plotted_at is None or time.perf_counter() - self.plotted_at >= PLOT_INTERVAL_S:
            self.plot()
        self.tensorboard(tb_keys)

    def fault_summary(self, rolled_out: Iterable[int]) -> dict[str, Any]:
        """faults.json: the physics faults of the run so far, per body generation (docs/runs.md)."""
        E = self.cfg.episodes
        init = self.initial_faults
        simulated = set(rolled_out)
        rolled = [b for b in self.bodies if b.id in simulated]
        unstable = [
            {"id": b.id, "generation": b.generation, "invalid_episodes": E - b.valid_episodes}
            for b in rolled
            if b.valid_episodes < E
        ]
        per_gen: dict[int, dict[str, int]] = {}
        for b in rolled:
            d = per_gen.setdefault(
                b.generation, {"generation": b.generation, "bodies": 0, "invalid_episodes": 0, "unstable_bodies": 0}
            )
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

    def plot(self) -> None:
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
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=100)
        plt.close(fig)
        atomic_write_bytes(runs.RunDir(self.out).fitness_plot, buf.getvalue())
        self.plotted_at, self.plotted_rows = time.perf_counter(), len(self.generations)

    def tensorboard(self, keys: Sequence[str]) -> None:
        from torch.utils.tensorboard import SummaryWriter

        if self.tb is None:
            # purge_step drops events a killed run wrote past the checkpoint it resumes from
            first = self.generations[-1]["generation"] if self.generations else 0
            self.tb = SummaryWriter(str(runs.RunDir(self.out).tb), purge_step=first)
        r = self.generations[-1]
        for key in keys:
            if r.get(key) is not None:
                self.tb.add_scalar(key, r[key], r["generation"])
        self.tb.flush()

    def close(self) -> None:
        """The run's end: the plot `write_outputs` drew brought up to the last generation,
        TensorBoard closed."""
        if self.plotted_at is not None and self.plotted_rows != len(self.generations):
            self.plot()
        if self.tb is not None:
            self.tb.close()


__all__ = ["PLOT_INTERVAL_S", "TB_KEYS", "BodyRecord", "Records", "best_body", "fitness_columns", "ranked_fitness"]
