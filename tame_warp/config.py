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
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from omegaconf import OmegaConf

from .experiment import environment
from .registry import ALGORITHMS
from .scenarios import SECTIONS, Scenario, load_scenario, scenario_files, scenario_names
from .schema import ConfigError, Spec, check, expand_sweeps, key, parse_overrides, specs, to_word

PRESETS = ("none", "smoke")
SCENARIO_SECTIONS = tuple(SECTIONS)


def _non_empty_out(name: str, value: str | None) -> None:
    if value is not None and not value.strip():
        raise ConfigError(f"{name}: must be a non-empty path (leave it out for runs/<scenario>-<algo>-s<seed>)")


def _device_pattern(name: str, value: str | None) -> None:
    if value is not None and not re.fullmatch(r"cpu|cuda(:\d+)?", value):
        raise ConfigError(f"{name}: {value!r} is not cpu, cuda or cuda:N")


@dataclass
class ClassifierKeys:
    """The run keys of q_phi (`classifier.<key>=` on the evolve command; SPEC 4)."""

    epochs: int | None = key(
        None,
        "epochs per generation: 15 locomotion, 10 arms (TAMR: `tamr.epochs`)",
        shown="scenario",
        lo=0,
        hi=10000,
    )
    batch_size: int = key(128, "batch size (SPEC 4)", lo=1, hi=1 << 20)
    lr: float = key(1e-3, "Adam's learning rate (SPEC 4)", lo=1e-8, hi=10.0, shown="`1e-3`")
    hidden: int = key(192, "width: 3 GraphConv layers of this many features (SPEC 4)", lo=1, hi=4096)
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
    layout: str = key(
        "auto",
        "`packed`: a batch's graphs end to end, only real joints; `padded`: every graph padded to the "
        "scenario's joint count; `auto`: packed on the CPU, padded on CUDA (the captured step; packed there trains eagerly)",
        choices=("auto", "packed", "padded"),
    )


@dataclass
class RunConfig:
    scenario: str = key(
        "2d", "a scenario: a YAML file in `scenarios/` (or in `$TAME_WARP_SCENARIO_PATH`)", choices=scenario_names
    )
    algo: str = key(
        "tame",
        "a registered algorithm (`evolve.strategy.register`): `tamr` ranks random bodies once, `random` is "
        "one random body, `varea` scores final-state variance, `nge`/`nge_prune` are task-supervised "
        "([baselines.md](baselines.md))",
        choices=ALGORITHMS.names,  # the strategy registry, read when a value is checked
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
    progress: bool = key(True, "tqdm bar per generation with best fitness and timings")

    # the groups: q_phi's keys (`classifier.lr=`) and each algorithm's own (`tamr.bodies=`), filled by `build`
    classifier: ClassifierKeys = dataclasses.field(default_factory=lambda: ClassifierKeys())
    groups: dict[str, Any] = dataclasses.field(default_factory=dict)

    def group(self, name: str) -> Any:
        """An algorithm's key group (`evolve.strategy.Strategy.keys_group`), e.g. `cfg.group("tamr").bodies`."""
        if name not in self.groups:
            self.groups[name] = algorithm_groups()[name]()
        return self.groups[name]

    def get(self, name: str) -> Any:
        """A key's value by its command name (`seed`, `classifier.lr`, `nge.steps`)."""
        section, _, rest = name.partition(".")
        if not rest:
            return getattr(self, name)
        return getattr(self.classifier if section == "classifier" else self.group(section), rest)

    def out_dir(self) -> str:
        return self.out or f"runs/{self.scenario}-{self.algo}-s{self.seed}"


def algorithm_groups() -> dict[str, type]:
    """Each registered algorithm's own key group by its name (`tamr`, `nge`): the strategies
    declare them (`Strategy.keys_group`), so the registry is their list too."""
    out: dict[str, type] = {}
    for name in ALGORITHMS.names():
        group = getattr(ALGORITHMS.get(name), "keys_group", None)
        if group is not None:
            out.setdefault(group[0], group[1])
    return out


def run_keys() -> dict[str, Spec]:
    """The evolve command's keys by their command name: the run's own, `classifier.*` and every
    algorithm group's (`tamr.bodies`, `nge.steps`); scenario keys (`rollout.steps`) are the
    scenario YAML's (`scenario_keys`)."""
    keys = dict(specs(RunConfig))
    groups = {"classifier": ClassifierKeys, **algorithm_groups()}
    for g, cls in groups.items():
        keys.update({f"{g}.{k}": dataclasses.replace(s, name=f"{g}.{k}") for k, s in specs(cls).items()})
    return keys


def scenario_keys(scenario: str = "2d") -> dict[str, Spec]:
    """The scenario keys a run may override (`rollout.steps=100`), with `scenario`'s values as
    their defaults: for -h and the docs (the YAML files are their reference)."""
    out: dict[str, Spec] = {}
    data = load_scenario(scenario).to_dict()
    notes = yaml_comments(scenario_files()[scenario].read_text())
    for section in SCENARIO_SECTIONS:
        for k, v in data[section].items():
            name = f"{section}.{k}"
            out[name] = Spec(name, "Any", v, notes.get(name) or f"`{name}` of scenarios/{scenario}.yaml")
    return out


def yaml_comments(text: str) -> dict[str, str]:
    """`section.key` -> the comment on its line of a scenario YAML (what the key means)."""
    out: dict[str, str] = {}
    section = ""
    for line in text.splitlines():
        m = re.match(r"^(\w+):", line)
        if m:
            section = m.group(1)
            continue
        m = re.match(r"^  (\w+):[^#]*#\s*(.+)$", line)
        if m and section:
            out[f"{section}.{m.group(1)}"] = m.group(2).strip()
    return out


# Spellings of keys before they joined a group: still read (study YAMLs, old words), with a note
RENAMED = {
    "epochs": "classifier.epochs",
    "batch_size": "classifier.batch_size",
    "lr": "classifier.lr",
    "hidden": "classifier.hidden",
    "aggr": "classifier.aggr",
    "reset_every": "classifier.reset_every",
    "tamr_bodies": "tamr.bodies",
    "tamr_epochs": "tamr.epochs",
    "nge_steps": "nge.steps",
    "nge_envs": "nge.envs",
    "nge_steps_per_env": "nge.steps_per_env",
    "nge_candidates": "nge.candidates",
    "nge_prune_from": "nge.prune_from",
}


def current_name(name: str, note: Callable[[str], Any] | None = None) -> str:
    """A key's current name; an old spelling (`RENAMED`) is noted once per call site (stderr)."""
    if name in RENAMED:
        if note is not None:
            note(f"note: {name}= is now {RENAMED[name]}= (the old spelling is still read)")
        return RENAMED[name]
    return name


_NOTED: set[str] = set()


def _stderr(msg: str) -> None:
    """A note on stderr, once per process (a study checks the same words many times)."""
    if msg not in _NOTED:
        _NOTED.add(msg)
        print(msg, file=sys.stderr)


PRESET_VALUES = {
    # a few seconds of everything: small population, few episodes, short training
    "smoke": {
        "generations": 3,
        "population": 8,
        "episodes": 8,
        "classifier.epochs": 2,
        "tamr.bodies": 24,
        "tamr.epochs": 2,
    },
}


def from_values(values: dict[str, Any]) -> RunConfig:
    """Checked values by command name (`seed`, `classifier.lr`, `tamr.bodies`) -> a RunConfig."""
    flat = {k: v for k, v in values.items() if "." not in k}
    cls_keys = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("classifier.")}
    groups: dict[str, dict[str, Any]] = {}
    for k, v in values.items():
        g, _, rest = k.partition(".")
        if rest and g != "classifier":
            groups.setdefault(g, {})[rest] = v
    known = algorithm_groups()
    cfg = RunConfig(**flat, classifier=ClassifierKeys(**cls_keys))
    cfg.groups = {g: cls(**groups.get(g, {})) for g, cls in known.items()}
    return cfg


def build(
    pairs: list[tuple[str, Any]], note: Callable[[str], Any] | None = _stderr
) -> tuple[RunConfig, Scenario, list[str]]:
    """(key, value) pairs -> (RunConfig, Scenario, scenario override strings); an old key
    spelling (`RENAMED`) is read with a one-line note through `note`."""
    keys = run_keys()
    values: dict[str, Any] = {}
    sc_overrides: list[str] = []
    preset = "none"
    for name, value in pairs:
        if name == "preset":
            preset = check(keys["preset"], value)
    values.update(PRESET_VALUES.get(preset, {}))
    seen: set[str] = set()
    for given, value in pairs:
        name = current_name(given, note)
        if name in seen:
            raise ConfigError(f"{given}: given twice; give each key once")
        seen.add(name)
        section = name.split(".")[0]
        if section in SCENARIO_SECTIONS and "." in name:
            sc_overrides.append(f"{name}={scenario_word(value)}")
            continue
        if name not in keys:
            raise ConfigError(f"{given}: unknown key; allowed: {', '.join(keys)} or a scenario key like rollout.steps")
        values[name] = value
    for name, value in values.items():
        values[name] = check(keys[name], value)
    cfg = from_values(values)
    if cfg.terrain is False:
        sc_overrides.append("terrain.kind=none")
    if cfg.primitive is not None:
        sc_overrides.append(f"rollout.primitive={cfg.primitive}")
    if cfg.lam is not None:
        sc_overrides.append(f"fitness.lam={cfg.lam}")
    sc = load_scenario(cfg.scenario, sc_overrides)
    return cfg, sc, sc_overrides


def scenario_word(value: Any) -> str:
    """A scenario override's value written for `load_scenario`, whose dotlist re-reads it as YAML:
    text that YAML would read as something else (``'3'``, ``007``) is quoted, so a scenario key
    gets the value Hydra's grammar gave the word, as a run key does (``rollout.steps='3'`` is
    refused like ``generations='3'``)."""
    word = to_word(value)
    if not isinstance(value, str):
        return word
    try:
        same = OmegaConf.from_dotlist([f"v={word}"]).get("v") == value
    except Exception:  # an interpolation or text the dotlist cannot read: load_scenario says so in one line
        same = False
    return word if same else "'" + value.replace("'", "''") + "'"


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
        "run": run_dict(cfg),
        "scenario": sc.to_dict(),
        "scenario_overrides": list(sc_overrides),
        "experiment": experiment if experiment is not None else environment(sc.name),
    }


def run_dict(cfg: RunConfig) -> dict[str, Any]:
    """config.json's "run": the run's keys, and each group as a mapping (`"tamr": {"bodies": ...}`)."""
    out = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.name not in ("classifier", "groups")}
    out["classifier"] = dataclasses.asdict(cfg.classifier)
    for g, obj in sorted(cfg.groups.items()):
        out[g] = dataclasses.asdict(obj)
    return out


def flat_run(run: dict[str, Any]) -> dict[str, Any]:
    """A recorded "run" mapping (this layout or the flat one of older runs) -> values by command name."""
    out: dict[str, Any] = {}
    for k, v in run.items():
        if isinstance(v, dict):
            out.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            out[current_name(k)] = v
    return out
