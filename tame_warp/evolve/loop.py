"""The generation loop: one run of any registered algorithm, its checkpoint, resume and progress.

Every generation rewrites the run directory's files atomically and saves a checkpoint (the
loop's random stream, the records, the strategy's own state); a killed run loses at most the
generation in progress. `run` makes every check that can refuse a command before `out` is touched.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import experiment, runs
from ..config import ConfigError, RunConfig, to_dict
from ..scenarios import Scenario
from .records import BodyRecord, Records, best_body
from .resume import read_config, resumed_config, write_config
from .strategy import Context, strategy_class


class Evolution:
    """One run: the strategy of cfg.algo driven generation by generation, and the state a
    checkpoint saves and restores exactly."""

    def __init__(self, cfg: RunConfig, sc: Scenario, sc_overrides: list[str], out: Path, log=print):
        self.cfg, self.sc, self.sc_overrides, self.out, self.log = cfg, sc, sc_overrides, out, log
        self.rng = np.random.default_rng(cfg.seed)
        self.records = Records(out, cfg, sc)
        self.next_generation = -1  # -1: the initial population has not been made yet
        self.made_with = experiment.environment(sc.name)  # config.json's `experiment`: kept across resumes
        self.strategy = strategy_class(cfg.algo)(Context(cfg, sc, out, self.rng, self.records, log))

    # ---- state -------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "format": 1,
            "config": to_dict(self.cfg, self.sc, self.sc_overrides, self.made_with),
            "next_generation": self.next_generation,
            "rng": self.rng.bit_generator.state,
            **self.records.state_dict(),
            **self.strategy.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.next_generation = state["next_generation"]
        self.made_with = state["config"].get("experiment") or self.made_with
        self.rng.bit_generator.state = state["rng"]
        self.records.load_state_dict(state)
        self.strategy.load_state_dict(state)

    def checkpoint(self) -> None:
        runs.save_checkpoint(self.out, self.state_dict(), plain=("bodies",))

    def write_outputs(self) -> None:
        self.records.write_outputs(self.strategy.rolled_out(), self.strategy.tb_keys)

    def fault_summary(self) -> dict[str, Any]:
        return self.records.fault_summary(self.strategy.rolled_out())

    # ---- the loop ----------------------------------------------------------------------------
    def run(self, progress: bool = True) -> BodyRecord:
        s = self.strategy
        if self.next_generation < 0:
            note = s.begin()
            self.next_generation = 0
            self.checkpoint()
            if note:
                self.log(note)
        s.prepare()
        try:
            total = s.total_generations()
            bar = progress_bar(total, self.next_generation, progress and s.reports_progress)
            for g in range(self.next_generation, total):
                t0 = time.perf_counter()
                row = s.generation(g, t0)
                self.records.generations.append(row)
                self.next_generation = g + 1
                self.write_outputs()
                self.checkpoint()
                if bar is not None:
                    bar.set_postfix(**s.postfix(row))
                    bar.update(1)
                elif s.reports_progress:
                    self.log(s.summary(row))
            if bar is not None:
                bar.close()
        finally:
            s.close()
        self.records.close()
        return best_body(self.records.bodies)


def make_evolution(cfg: RunConfig, sc: Scenario, sc_overrides: list[str], out: Path, log=print) -> Evolution:
    """The run of cfg.algo, fresh (`load_state_dict` continues a checkpoint)."""
    return Evolution(cfg, sc, sc_overrides, out, log=log)


def progress_bar(total: int, start: int, enabled: bool):
    """A tqdm bar of generations on stderr, or None when disabled."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=start, desc="generations", unit="gen", dynamic_ncols=True, file=sys.stderr)


def estimate_run_bytes(cfg: RunConfig, sc: Scenario) -> int:
    """Disk a run needs at its largest: three checkpoints at once (the previous, the current and
    the new one's temporary file), bodies.jsonl twice while it is replaced, plots, TensorBoard and
    the write probe; per-sample and per-body sizes as measured on real checkpoints (a 60-generation
    2d run: 15 MB), plus a quarter."""
    from ..classifier import state_slots
    from ..morphology import feature_dim, flat_dim
    from ..scenarios import max_joints

    bodies, episodes = strategy_class(cfg.algo).planned_bodies(cfg)
    k, j, n, f = state_slots(sc), max_joints(sc), sc.morphology.max_nodes, feature_dim(sc)
    per_sample = 12 * k + 8 * j + 9
    per_body = 1200 + 4 * n * (f + n) + 16 * n + 48 + 4 * flat_dim(sc)
    h, d = cfg.classifier.hidden, max(f, flat_dim(sc)) + 3
    model = 3 * 4 * (2 * d * h + 4 * h * h + 16 * h)  # weights and Adam's two moments
    checkpoint = bodies * episodes * per_sample + bodies * per_body + model + (64 << 10)
    jsonl = bodies * 2500 + cfg.generations * 600
    return int(1.25 * (3 * checkpoint + 2 * jsonl + (4 << 20)))


def check_backend(cfg: RunConfig) -> None:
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
        while runs.RunDir(out).has_checkpoint():
            out, n = Path(f"{base}-{n}"), n + 1
        cfg.out = str(out)
    rd = runs.RunDir(out)
    exists, started = rd.has_checkpoint(), rd.started()  # killed before its first checkpoint: only config.json
    if exists and not cfg.resume:
        raise runs.RunDirError(f"out: {out} already holds a run; pass resume=true to continue it or choose another out")
    if cfg.resume and not exists and not started:
        raise runs.RunDirError(f"out: {out} has no checkpoint to resume from (resume=true)")
    state = None
    if cfg.resume:
        # a run made under other rules (or before they were versioned) is never continued
        made = experiment.read_record(rd.config)
        if made is not None:
            runs.check_resumable(out, made)
        if exists:
            state = runs.load_checkpoint(out, warn=log)
            saved = state["config"]
        else:
            saved = read_config(out)
        runs.check_resumable(out, saved, packages=made is None)
        backend, device = cfg.backend, cfg.device
        cfg, sc, sc_overrides = resumed_config(saved, cfg, sc, sc_overrides, given)
        if (
            (backend, device) != (saved["run"]["backend"], saved["run"]["device"])
            and given is not None
            and ({"backend", "device"} & set(given))
        ):
            log(
                f"note: backend={cfg.backend} device={cfg.device} differ from the run's; the resumed part may not "
                "match an uninterrupted run exactly"
            )
    check_backend(cfg)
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
            write_config(out, cfg, sc, sc_overrides, evo.made_with)
            evo.checkpoint()  # a kill before the next generation still resumes the extended run
    else:
        if cfg.resume:
            log(f"{out} was stopped before its first checkpoint; starting it again from the beginning")
        write_config(out, cfg, sc, sc_overrides)
    best = evo.run(progress=cfg.progress)
    log(f"best body {best.id} (generation {best.generation}) fitness {best.fitness:.4f}; run directory {out}")
    faults_seen = evo.fault_summary()
    if faults_seen["invalid_episodes"]:
        log(
            f"physics faults: {faults_seen['invalid_episodes']} invalid episodes in {len(faults_seen['unstable_bodies'])} "
            f"bodies over the run (faults.json)"
        )
    return out


__all__ = ["Evolution", "check_backend", "estimate_run_bytes", "make_evolution", "progress_bar", "run"]
