"""Run configuration for `evolve`: typed defaults, presets, and Hydra-grammar ``key=value`` overrides.

Command-line words are parsed with Hydra's override parser (so ``seed=0,1,2`` with ``-m`` is a
sweep, lists are ``[a,b]``, ``null`` is None). ``scenario=NAME`` picks `scenarios/NAME.yaml`;
keys under a scenario section (``rollout.steps=100``, ``morphology.max_nodes=6``, ...) override
that YAML; every other key is a field of `RunConfig`. Unknown keys and out-of-range values raise
`ConfigError` with one line naming the key and the allowed values.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .experiment import environment
from .scenarios import SCENARIOS, Scenario, load_scenario
from .schema import ConfigError, check, expand_sweeps, key, parse_overrides, specs, to_word

ALGOS = ("tame", "tamr", "random", "varea", "nge", "nge_prune")
PRESETS = ("none", "smoke")
SCENARIO_SECTIONS = ("morphology", "mutation", "physics", "rollout", "terrain", "fitness")


def _non_empty_out(name: str, value: str | None) -> None:
    if value is not None and not value.strip():
        raise ConfigError(f"{name}: must be a non-empty path (leave it out for runs/<scenario>-<algo>-s<seed>)")


def _device_pattern(name: str, value: str | None) -> None:
    if value is not None and not re.fullmatch(r"cpu|cuda(:\d+)?", value):
        raise ConfigError(f"{name}: {value!r} is not cpu, cuda or cuda:N")


@dataclass
class RunConfig:
    scenario: str = key("2d", "`2d`, `3d`, `reach`, `push`, `cheetah`", choices=SCENARIOS)
    algo: str = key(
        "tame",
        "`tame`, `tamr` (random bodies ranked once), `random` (one random body), `varea` "
        "(fitness = final-state variance), `nge`, `nge_prune` (task-supervised: PPO-trained graph "
        "policies, [baselines.md](baselines.md))",
        choices=ALGOS,
    )
    generations: int = key(60, "generations of the loop", lo=0, hi=100000)
    population: int = key(
        24,
        "children per generation (the initial population is twice this); also bodies per "
        "population model, so at most 30",
        lo=1,
        hi=30,
    )
    episodes: int = key(32, "primitive episodes per body", lo=1, hi=100000)
    seed: int = key(
        0, "everything random derives from it (numpy Generator; torch seeds drawn from it)", lo=0, hi=2**31 - 1
    )
    backend: str = key(
        "auto", "`auto` = mjwarp on CUDA, native on CPU; `native`; `mjwarp`", choices=("auto", "native", "mjwarp")
    )
    device: str | None = key(
        None,
        "Warp device for mjwarp: `cpu`, `cuda` or `cuda:N`; torch's device follows it",
        shown="none",
        refine=_device_pattern,
    )
    out: str | None = key(
        None,
        "run directory; without `out=` a free `-1`, `-2`... suffix is taken, never an existing run",
        shown="`runs/<scenario>-<algo>-s<seed>`",
        refine=_non_empty_out,
    )
    resume: bool = key(False, "continue the run in `out` from its last checkpoint")
    preset: str = key(
        "none", "`smoke`: 3 generations, population 8, 8 episodes, 2 epochs (seconds on CPU)", choices=PRESETS
    )
    # classifier (SPEC 4); None = the scenario's default
    epochs: int | None = key(
        None, "classifier epochs per generation: 15 locomotion, 10 arms, 30 TAMR", shown="scenario", lo=0, hi=10000
    )
    batch_size: int = key(128, "classifier batch size (SPEC 4)", lo=1, hi=1 << 20)
    lr: float = key(1e-3, "classifier learning rate (SPEC 4)", lo=1e-8, hi=10.0, shown="`1e-3`")
    hidden: int = key(192, "classifier width: 3 GraphConv layers of this many features (SPEC 4)", lo=1, hi=4096)
    aggr: str = key(
        "add",
        "`add`: GraphConv's sum over the line graph's doubled edges, each neighbour counted "
        'twice, as the release ran it (SPEC 4, 8); `mean` (the paper\'s "averaged") is an option, '
        "unchanged by the doubling",
        choices=("add", "mean"),
    )
    reset_every: int = key(
        12,
        "re-initialise q_phi (and Adam) right after generation N's (2N's, ...) children are "
        "made, so generations N+1, 2N+1, ... (13, 25, 37, 49) train from scratch (SPEC 4, the "
        "release's moment; `evolve.fresh_classifier`); 0 = never (ablation)",
        lo=0,
        hi=100000,
    )
    precision: str = key(
        "auto",
        "`bf16` on CPUs with native bf16 (shown rank-safe, docs/benchmarks.md), else `fp32`",
        choices=("auto", "fp32", "bf16"),
    )
    # With OMP_WAIT_POLICY=ACTIVE the idle OpenMP workers spin and slowed MuJoCo's rollout threads
    # ~1.7x; the default policy does not
    threads: int | None = key(
        None,
        "torch threads for q_phi; do not run with `OMP_WAIT_POLICY=ACTIVE`: spinning "
        "OpenMP workers slowed MuJoCo's rollout threads ~1.7x. Two runs sharing 2 cores: give "
        "each `threads=1` (measured 2026-12-15 on this 2-core Xeon without bf16: a reach "
        "generation's training took 81-90 s with the default 2 threads each, 13-16 s with 1)",
        shown="torch's default",
        lo=1,
        hi=1024,
    )
    top_fraction: float = key(
        0.06, "selection (SPEC 5): children mutate bodies drawn from this top fraction of all", lo=0.0, hi=1.0
    )
    elite: int = key(3, "selection (SPEC 5): the first children mutate ranks 0..elite-1", lo=0, hi=30)
    lam: float | None = key(None, 'lambda; `lam=1.0` is the "lambda = 1" ablation', shown="scenario", lo=0.0, hi=1.0)
    same_primitive: bool = key(False, "one primitive for every joint of an episode (ablation)")
    terrain: bool = key(True, 'false = flat ground (the "no terrain" ablation)')
    primitive: str | None = key(
        None,
        '`cosine` / `constant`: the other one is the "swapped primitives" ablation',
        shown="scenario",
        choices=(None, "cosine", "constant"),
    )
    tamr_bodies: int = key(1440, "TAMR: random bodies ranked once", lo=1, hi=1000000)
    tamr_epochs: int = key(30, "TAMR: classifier epochs", lo=0, hi=10000)
    nge_steps: int | None = key(
        None,
        "NGE: PPO env steps per body per generation, doubled in generation 0; null = "
        "episodes x rollout.steps (the same total as TAME)",
        lo=1,
        hi=10**9,
    )
    nge_envs: int = key(8, "NGE: worlds per body's env", lo=1, hi=65536)
    nge_steps_per_env: int | None = key(
        None, "NGE: PPO rollout length (null: about 8 updates per generation)", lo=1, hi=100000
    )
    nge_candidates: int = key(4, "NGE-Pruning: candidate mutations per child", lo=1, hi=1000)
    nge_prune_from: int = key(2, "NGE-Pruning: first pruned generation", lo=1, hi=100000)
    progress: bool = key(True, "tqdm bar per generation with best fitness and timings")

    def resolved_epochs(self, sc: Scenario) -> int:
        if self.epochs is not None:
            return self.epochs
        if self.algo == "tamr":
            return self.tamr_epochs
        return 10 if sc.kind == "arm" else 15

    def out_dir(self) -> str:
        return self.out or f"runs/{self.scenario}-{self.algo}-s{self.seed}"


KEYS = specs(RunConfig)
"""The evolve command's run keys (scenario keys such as rollout.steps come from the scenario YAML)."""


PRESET_VALUES = {
    # a few seconds of everything: small population, few episodes, short training
    "smoke": {"generations": 3, "population": 8, "episodes": 8, "epochs": 2, "tamr_bodies": 24, "tamr_epochs": 2},
}


def build(pairs: list[tuple[str, Any]]) -> tuple[RunConfig, Scenario, list[str]]:
    """(key, value) pairs -> (RunConfig, Scenario, scenario override strings)."""
    keys = specs(RunConfig)
    values: dict[str, Any] = {}
    sc_overrides: list[str] = []
    preset = "none"
    for name, value in pairs:
        if name == "preset":
            preset = check(keys["preset"], value)
    values.update(PRESET_VALUES.get(preset, {}))
    seen: set[str] = set()
    for name, value in pairs:
        if name in seen:
            raise ConfigError(f"{name}: given twice; give each key once")
        seen.add(name)
        section = name.split(".")[0]
        if section in SCENARIO_SECTIONS and "." in name:
            sc_overrides.append(f"{name}={to_word(value)}")
            continue
        if name not in keys:
            raise ConfigError(f"{name}: unknown key; allowed: {', '.join(keys)} or a scenario key like rollout.steps")
        values[name] = value
    for name, value in values.items():
        values[name] = check(keys[name], value)
    cfg = RunConfig(**values)
    if cfg.terrain is False:
        sc_overrides.append("terrain.kind=none")
    if cfg.primitive is not None:
        sc_overrides.append(f"rollout.primitive={cfg.primitive}")
    if cfg.lam is not None:
        sc_overrides.append(f"fitness.lam={cfg.lam}")
    sc = load_scenario(cfg.scenario, sc_overrides)
    return cfg, sc, sc_overrides


def run_from_words(words: Sequence[str]) -> tuple[RunConfig, Scenario, list[str]]:
    """For Python users and tests: one run's (config, scenario, scenario overrides) from ``key=value``
    words (no sweeps). `evaluate.config_from_words` is the evaluation's."""
    (combo,) = expand_sweeps(parse_overrides(words), multirun=False)
    return build(combo)


def to_dict(
    cfg: RunConfig, sc: Scenario, sc_overrides: list[str], experiment: dict[str, Any] | None = None
) -> dict[str, Any]:
    """config.json: the run keys, the scenario, its overrides and `experiment`, the environment the
    run was made with (`experiment.environment()`: the experiment version, Python, packages)."""
    return {
        "run": dataclasses.asdict(cfg),
        "scenario": sc.to_dict(),
        "scenario_overrides": list(sc_overrides),
        "experiment": experiment if experiment is not None else environment(sc.name),
    }
