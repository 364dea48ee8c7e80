"""Run configuration for `evolve`: typed defaults, presets, and Hydra-grammar ``key=value`` overrides.

Command-line words are parsed with Hydra's override parser (so ``seed=0,1,2`` with ``-m`` is a
sweep, lists are ``[a,b]``, ``null`` is None). ``scenario=NAME`` picks `scenarios/NAME.yaml`;
keys under a scenario section (``rollout.steps=100``, ``morphology.max_nodes=6``, ...) override
that YAML; every other key is a field of `RunConfig`. Unknown keys and out-of-range values raise
`ConfigError` with one line naming the key and the allowed values.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from dataclasses import dataclass
from typing import Any, Sequence

from .scenarios import SCENARIOS, ConfigError, Scenario, _coerce, load_scenario

ALGOS = ("tame", "tamr", "random", "varea", "nge", "nge_prune")
PRESETS = ("none", "smoke")
SCENARIO_SECTIONS = ("morphology", "mutation", "physics", "rollout", "terrain", "fitness")


@dataclass
class RunConfig:
    scenario: str = "2d"
    algo: str = "tame"
    generations: int = 60
    population: int = 24
    episodes: int = 32
    seed: int = 0
    backend: str = "auto"  # auto | native | mjwarp
    device: str | None = None  # Warp device for mjwarp ("cpu", "cuda:0"); torch device follows it
    out: str | None = None  # run directory; default runs/<scenario>-<algo>-s<seed>
    resume: bool = False
    preset: str = "none"
    # classifier (SPEC 4); None = the scenario's default
    epochs: int | None = None  # 15 locomotion, 10 arms
    batch_size: int = 128
    lr: float = 1e-3
    hidden: int = 192
    aggr: str = "add"  # SPEC 4: sum over the doubled line-graph edges (the release); "mean" = option
    # re-initialise q_phi (and Adam) after generation N's, 2N's, ... children: N+1, 2N+1, ... train
    # from scratch (SPEC 4; evolve.fresh_classifier); 0 = never (ablation)
    reset_every: int = 12
    precision: str = "auto"  # auto | fp32 | bf16
    # torch threads for q_phi; None = torch's default (all cores). With OMP_WAIT_POLICY=ACTIVE the
    # idle OpenMP workers spin and slowed MuJoCo's rollout threads ~1.7x; the default policy does not
    threads: int | None = None
    # selection (SPEC 5)
    top_fraction: float = 0.06
    elite: int = 3
    # ablations
    lam: float | None = None  # None = scenario's lambda; 1.0 = the "lambda = 1" ablation
    same_primitive: bool = False
    terrain: bool = True
    primitive: str | None = None  # None = scenario's; the other one = "swapped primitives"
    # TAMR
    tamr_bodies: int = 1440
    tamr_epochs: int = 30
    # NGE-like / NGE-Pruning (tame_warp/nge.py, docs/baselines.md)
    nge_steps: int | None = None  # PPO steps per body per generation; None = episodes x rollout.steps
    nge_envs: int = 8  # worlds per body's env
    nge_steps_per_env: int | None = None  # PPO rollout length; None = about 8 PPO updates per generation
    nge_candidates: int = 4  # nge_prune: candidate mutations per child
    nge_prune_from: int = 2  # nge_prune: first generation that prunes
    progress: bool = True

    def resolved_epochs(self, sc: Scenario) -> int:
        if self.epochs is not None:
            return self.epochs
        if self.algo == "tamr":
            return self.tamr_epochs
        return 10 if sc.kind == "arm" else 15

    def out_dir(self) -> str:
        return self.out or f"runs/{self.scenario}-{self.algo}-s{self.seed}"


_RANGES = {
    "generations": (0, 100000),
    "population": (1, 30),
    "episodes": (1, 100000),
    "seed": (0, 2**31 - 1),
    "epochs": (0, 10000),
    "batch_size": (1, 1 << 20),
    "lr": (1e-8, 10.0),
    "hidden": (1, 4096),
    "threads": (1, 1024),
    "reset_every": (0, 100000),
    "top_fraction": (0.0, 1.0),
    "elite": (0, 30),
    "lam": (0.0, 1.0),
    "tamr_bodies": (1, 1000000),
    "tamr_epochs": (0, 10000),
    "nge_steps": (1, 10**9),
    "nge_envs": (1, 65536),
    "nge_steps_per_env": (1, 100000),
    "nge_candidates": (1, 1000),
    "nge_prune_from": (1, 100000),
}
_CHOICES = {
    "scenario": SCENARIOS,
    "algo": ALGOS,
    "backend": ("auto", "native", "mjwarp"),
    "preset": PRESETS,
    "aggr": ("add", "mean"),
    "precision": ("auto", "fp32", "bf16"),
    "primitive": (None, "cosine", "constant"),
}
PRESET_VALUES = {
    # a few seconds of everything: small population, few episodes, short training
    "smoke": {"generations": 3, "population": 8, "episodes": 8, "epochs": 2, "tamr_bodies": 24, "tamr_epochs": 2},
}


def _check(key: str, value: Any, typ: str) -> Any:
    if typ.replace("| None", "").strip() == "str" and isinstance(value, (int, float)) and not isinstance(value, bool):
        value = str(value)  # Hydra parses out=123 as an int; a path or name is meant
    value = _coerce(key, typ, value)
    if key == "out" and value is not None and not value.strip():
        raise ConfigError("out: must be a non-empty path (leave it out for runs/<scenario>-<algo>-s<seed>)")
    if key == "device" and value is not None and not re.fullmatch(r"cpu|cuda(:\d+)?", value):
        raise ConfigError(f"device: {value!r} is not cpu, cuda or cuda:N")
    if key in _RANGES and value is not None:
        lo, hi = _RANGES[key]
        if not lo <= value <= hi:
            raise ConfigError(f"{key}: {value} is out of range [{lo}, {hi}]")
    if key in _CHOICES and value not in _CHOICES[key]:
        allowed = ", ".join("null" if c is None else c for c in _CHOICES[key])
        raise ConfigError(f"{key}: {value!r} is not one of {allowed}")
    return value


class Sweep(list):
    """The values of a ``key=a,b,c`` sweep (a plain list value stays a list)."""


def parse_overrides(words: Sequence[str]) -> list[tuple[str, Any]]:
    """Hydra-grammar words -> [(key, value or list of sweep values)]; errors name the word."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    out = []
    for w in words:
        if "=" not in w:
            raise ConfigError(f"{w}: expected key=value")
        try:
            (ov,) = parser.parse_overrides([w])
        except Exception as exc:
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError(f"{w.split('=', 1)[0]}: cannot parse {w!r} ({msg})") from None
        key = ov.key_or_group
        if ov.is_sweep_override():
            vals = [parser.parse_overrides([f"{key}={s}"])[0].value() for s in ov.sweep_string_iterator()]
            out.append((key, Sweep(vals)))
        else:
            out.append((key, ov.value()))
    return out


def expand_sweeps(pairs: list[tuple[str, Any]], multirun: bool) -> list[list[tuple[str, Any]]]:
    """Cartesian product over sweep keys (only with -m; a sweep without -m is an error)."""
    keys = [k for k, _ in pairs]
    for k in keys:
        if keys.count(k) > 1:
            raise ConfigError(f"{k}: given twice; give each key once")
    sweep_keys = [k for k, v in pairs if isinstance(v, Sweep)]
    if sweep_keys and not multirun:
        raise ConfigError(f"{sweep_keys[0]}: several values given; add -m to sweep over them")
    fixed = [(k, v) for k, v in pairs if k not in sweep_keys]
    sweeps = [[(k, x) for x in v] for k, v in pairs if k in sweep_keys]
    return [fixed + list(combo) for combo in itertools.product(*sweeps)] if sweeps else [fixed]


def build(pairs: list[tuple[str, Any]]) -> tuple[RunConfig, Scenario, list[str]]:
    """(key, value) pairs -> (RunConfig, Scenario, scenario override strings)."""
    fields = {f.name: f for f in dataclasses.fields(RunConfig)}
    values: dict[str, Any] = {}
    sc_overrides: list[str] = []
    preset = "none"
    for key, value in pairs:
        if key == "preset":
            preset = _check("preset", value, "str")
    for key, value in PRESET_VALUES.get(preset, {}).items():
        values[key] = value
    seen: set[str] = set()
    for key, value in pairs:
        if key in seen:
            raise ConfigError(f"{key}: given twice; give each key once")
        seen.add(key)
        section = key.split(".")[0]
        if section in SCENARIO_SECTIONS and "." in key:
            sc_overrides.append(f"{key}={_to_hydra(value)}")
            continue
        if key not in fields:
            raise ConfigError(f"{key}: unknown key; allowed: {', '.join(fields)} or a scenario key like rollout.steps")
        values[key] = value
    for key, value in values.items():
        values[key] = _check(key, value, fields[key].type)
    cfg = RunConfig(**values)
    if cfg.terrain is False:
        sc_overrides.append("terrain.kind=none")
    if cfg.primitive is not None:
        sc_overrides.append(f"rollout.primitive={cfg.primitive}")
    if cfg.lam is not None:
        sc_overrides.append(f"fitness.lam={cfg.lam}")
    sc = load_scenario(cfg.scenario, sc_overrides)
    return cfg, sc, sc_overrides


def _to_hydra(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_to_hydra(v) for v in value) + "]"
    return str(value)


def config_from_words(words: Sequence[str]) -> tuple[RunConfig, Scenario, list[str]]:
    """For Python users and tests: one run's config from ``key=value`` words (no sweeps)."""
    (combo,) = expand_sweeps(parse_overrides(words), multirun=False)
    return build(combo)


def to_dict(cfg: RunConfig, sc: Scenario, sc_overrides: list[str],
            experiment: dict[str, Any] | None = None) -> dict[str, Any]:
    """config.json: the run keys, the scenario, its overrides and `experiment`, the environment the
    run was made with (`experiment.environment()`: the experiment version, Python, packages)."""
    from .experiment import environment

    return {"run": dataclasses.asdict(cfg), "scenario": sc.to_dict(), "scenario_overrides": list(sc_overrides),
            "experiment": experiment if experiment is not None else environment()}
