"""Scenario configs: the YAML files in `scenarios/` loaded into typed, validated dataclasses.

A scenario holds every constant of SPEC sections 2-3 (body ranges, mutation rates, physics,
episode, primitives, noise, terrain) and what differs between scenarios elsewhere (the hinge frame
rule, the evaluation tasks, the "Human" body): code reads these fields, never a scenario's name.
The scenarios are the YAML files found (`scenario_names`): the package's `scenarios/` folder and
the folders in ``TAME_WARP_SCENARIO_PATH`` (``os.pathsep``-separated), so adding one is adding a
file. Overrides are Hydra/OmegaConf dotlist strings such as ``"rollout.steps=100"``. Unknown keys
and out-of-range values raise `ConfigError` naming the key.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml
from omegaconf import OmegaConf

from .schema import ConfigError, coerce

JOINT_TYPES = ("fixed", "hinge_y", "hinge_z")
SCENARIO_PATH_ENV = "TAME_WARP_SCENARIO_PATH"


def scenario_files() -> dict[str, Path]:
    """Every scenario by name -> its YAML: the package's, then those in $TAME_WARP_SCENARIO_PATH's
    folders (read again only when a folder changed: body checks ask often)."""
    dirs = [Path(str(resources.files("tame_warp.scenarios_data")))]
    dirs += [Path(d) for d in os.environ.get(SCENARIO_PATH_ENV, "").split(os.pathsep) if d]
    stamps = tuple(d.stat().st_mtime_ns if d.is_dir() else -1 for d in dirs)
    return dict(_scan(tuple(dirs), stamps))


@functools.lru_cache(maxsize=8)
def _scan(dirs: tuple[Path, ...], stamps: tuple[int, ...]) -> tuple[tuple[str, Path], ...]:
    found: dict[str, Path] = {}
    for d in dirs:
        for f in sorted(d.glob("*.yaml")):
            if f.stem in found:
                raise ConfigError(f"scenario: {f.stem} is defined twice ({found[f.stem]} and {f})")
            found[f.stem] = f
    return tuple(found.items())


def scenario_names() -> tuple[str, ...]:
    """The scenarios there are (one per YAML file), in sorted order."""
    return tuple(sorted(scenario_files()))


@dataclass(frozen=True)
class MorphologyConfig:
    extent_max: tuple[float, float, float]
    extent_sign: str  # symmetric: U(-max, max) per axis | positive: x = abs(U(-max, max)) (arms)
    radius: tuple[float, float]
    limit: tuple[float, float]
    gear: tuple[float, float]
    root: str  # planar | free | fixed_base
    hinge_axes: tuple[str, ...]
    allow_fixed: bool
    max_children: int  # children a node may have (sampling: one per trial)
    child_tries: int
    child_prob: float
    min_nodes: int
    max_nodes: int
    min_joints: int  # sampling redraws a tree until it has this many joints (mutation may leave fewer)
    chain: bool
    fixed_attachment: float | None
    fixed_structure: bool
    sample_retries: int
    # world: every hinge turns about its type's world axis (2d, cheetah, arms); parent_limb: about
    # the parent limb's frame (SPEC 2's closed form), the root's children about the world's (3d)
    hinge_frame: str


@dataclass(frozen=True)
class MutationConfig:
    node_prob: float
    geometry_prob: float
    extent_std: float
    radius_std_frac: float
    attachment_std: float
    joint_prob: float
    limit_std: float
    gear_std: float
    axis_change_prob: float
    leaf_remove_prob: float
    grow_prob: float
    grow_max_children: int  # mutation grows only nodes with fewer children than this
    node_retries: int
    grow_retries: int


@dataclass(frozen=True)
class PhysicsConfig:
    timestep: float
    integrator: str  # euler | rk4
    condim: int
    friction: float
    damping: float
    armature: float
    stiffness: float
    start_clearance: float
    total_mass: float | None


@dataclass(frozen=True)
class RolloutConfig:
    steps: int
    primitive: str  # cosine | constant
    reset_noise: float  # task environments only (evaluation, NGE); primitive episodes start at rest
    state: str  # bodies | boxes
    state_noise: float
    state_noise_mode: str  # per_value | shared_offset


@dataclass(frozen=True)
class TerrainConfig:
    kind: str  # gauss1d | gauss2d | none
    count: int
    mean_range: tuple[float, float]
    std_range: tuple[float, float]
    max_height: float
    half_size: tuple[float, float]
    resolution: tuple[int, int]  # columns (x), rows (y)
    form: str  # boxes: the release's static box columns (the paper's experiment) | hfield: a height field


@dataclass(frozen=True)
class FitnessConfig:
    lam: float


@dataclass(frozen=True)
class EvaluationConfig:
    tasks: tuple[str, ...]  # the paper's tasks (SPEC 6), names in `evaluate.tasks.TASKS`
    goal_tasks: tuple[str, ...]  # the `goals` group (appendix C's goal tasks); empty: none
    human: str | None  # Table 1's "Human" body (a predefined body: cheetah, reacher) or null ("-")


@dataclass(frozen=True)
class Scenario:
    name: str
    kind: str  # locomotion | arm
    morphology: MorphologyConfig
    mutation: MutationConfig
    physics: PhysicsConfig
    rollout: RolloutConfig
    terrain: TerrainConfig
    fitness: FitnessConfig
    evaluation: EvaluationConfig

    def to_dict(self) -> dict[str, Any]:
        return _plain(dataclasses.asdict(self))


def max_joints(sc: Scenario) -> int:
    """Actuated joints of the largest body: one per non-root node (no root has a joint; an
    arm's root is its welded base). Sizes the padded models and the classifier's label slots."""
    return sc.morphology.max_nodes - 1


# (key, low, high) inclusive numeric ranges, and the allowed values of string keys.
_RANGES: dict[str, tuple[float, float]] = {
    "morphology.child_prob": (0.0, 1.0),
    "morphology.max_children": (1, 8),
    "morphology.child_tries": (1, 16),
    "morphology.min_nodes": (1, 64),
    "morphology.max_nodes": (1, 64),
    "morphology.min_joints": (0, 64),
    "morphology.sample_retries": (1, 100000),
    "mutation.node_prob": (0.0, 1.0),
    "mutation.geometry_prob": (0.0, 1.0),
    "mutation.extent_std": (0.0, 10.0),
    "mutation.radius_std_frac": (0.0, 10.0),
    "mutation.attachment_std": (0.0, 10.0),
    "mutation.joint_prob": (0.0, 1.0),
    "mutation.limit_std": (0.0, 180.0),
    "mutation.gear_std": (0.0, 1000.0),
    "mutation.axis_change_prob": (0.0, 1.0),
    "mutation.leaf_remove_prob": (0.0, 1.0),
    "mutation.grow_prob": (0.0, 1.0),
    "mutation.grow_max_children": (0, 8),
    "mutation.node_retries": (1, 100000),
    "mutation.grow_retries": (1, 100000),
    "physics.timestep": (1e-5, 0.1),
    "physics.condim": (1, 6),
    "physics.friction": (0.0, 10.0),
    "physics.damping": (0.0, 1e4),
    "physics.armature": (0.0, 1e4),
    "physics.stiffness": (0.0, 1e5),
    "physics.start_clearance": (0.0, 10.0),
    "rollout.steps": (1, 100000),
    "rollout.reset_noise": (0.0, 1.0),
    "rollout.state_noise": (0.0, 10.0),
    "terrain.count": (0, 1000),
    "terrain.max_height": (0.0, 5.0),
    "fitness.lam": (0.0, 1.0),
}
_CHOICES: dict[str, tuple[str, ...]] = {
    "kind": ("locomotion", "arm"),
    "morphology.extent_sign": ("symmetric", "positive"),
    "morphology.root": ("planar", "free", "fixed_base"),
    "morphology.hinge_frame": ("world", "parent_limb"),
    "physics.integrator": ("euler", "rk4"),
    "rollout.primitive": ("cosine", "constant"),
    "rollout.state": ("bodies", "boxes"),
    "rollout.state_noise_mode": ("per_value", "shared_offset"),
    "terrain.kind": ("gauss1d", "gauss2d", "none"),
    "terrain.form": ("boxes", "hfield"),
}


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _read_yaml(name: str) -> dict[str, Any]:
    files = scenario_files()
    if name not in files:
        raise ConfigError(f"scenario: unknown scenario {name!r}; allowed: {', '.join(sorted(files))}")
    try:
        data = yaml.safe_load(files[name].read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"scenario: {files[name]} is not valid YAML ({str(exc).splitlines()[0]})") from None
    if isinstance(data, dict) and data.get("name") != name:
        raise ConfigError(f"name: {data.get('name')!r} in {files[name]} must be the file's name, {name!r}")
    return data


UNCHANGED_SINCE_KEY = "unchanged_since"
"""A scenario YAML's optional top-level key: the date (a quoted ``"YYYY-MM-DD"``) of the last
change of its rules, when the experiment's latest corrections (`experiment.EXPERIMENT_VERSION`)
left them untouched, so that its runs stay current (reach: ``"2026-12-15"``). Not a field of
`Scenario`: it is about the scenario's history, not what a run computes, and no run records it."""


def unchanged_since(name: str) -> str | None:
    """`UNCHANGED_SINCE_KEY` of scenario `name`'s YAML; None where it has none or there is no such
    scenario (a record of a scenario that was removed)."""
    if name not in scenario_files():
        return None
    raw = _read_yaml(name)
    value = raw.get(UNCHANGED_SINCE_KEY) if isinstance(raw, dict) else None
    if value is not None and not (isinstance(value, str) and re.fullmatch(r"\d{4}-\d{2}-\d{2}", value)):
        raise ConfigError(
            f"{UNCHANGED_SINCE_KEY}: {value!r} in {scenario_files()[name]} is not a quoted date YYYY-MM-DD"
        )
    return value


def _apply_overrides(raw: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    cfg = OmegaConf.create(raw)
    OmegaConf.set_struct(cfg, True)  # unknown keys are errors, not silent additions
    for item in overrides:
        key, sep, _ = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override {item!r}: expected key=value")
        try:
            cfg.merge_with_dotlist([item])
        except Exception as exc:  # omegaconf raises several types; report one line
            if "Key" in type(exc).__name__ or "not in struct" in str(exc):
                raise ConfigError(f"{key}: unknown key") from None
            raise ConfigError(f"{key}: {str(exc).splitlines()[0]}") from None
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]  # a mapping in, a mapping out


def _build(cls: type, data: Any, prefix: str) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or 'scenario'}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}: unknown key; allowed: {', '.join(fields)}")
    missing = sorted(set(fields) - set(data))
    if missing:
        raise ConfigError(f"{prefix}{missing[0]}: missing key")
    kwargs = {}
    for name, f in fields.items():
        key = f"{prefix}{name}"
        sub = SECTIONS.get(name) if not prefix else None
        kwargs[name] = _build(sub, data[name], f"{name}.") if sub else coerce(key, str(f.type), data[name])
    return cls(**kwargs)


SECTIONS: dict[str, type] = {
    "morphology": MorphologyConfig,
    "mutation": MutationConfig,
    "physics": PhysicsConfig,
    "rollout": RolloutConfig,
    "terrain": TerrainConfig,
    "fitness": FitnessConfig,
    "evaluation": EvaluationConfig,
}


def _get(sc: Scenario, key: str) -> Any:
    obj: Any = sc
    for part in key.split("."):
        obj = getattr(obj, part)
    return obj


def validate(sc: Scenario, given: Sequence[str] = ()) -> Scenario:
    """Range and consistency checks; raises ConfigError naming the first bad key. given: the keys
    the user set; a rule between two keys names the one that was given."""
    for key, (lo, hi) in _RANGES.items():
        v = _get(sc, key)
        if not lo <= v <= hi:
            raise ConfigError(f"{key}: {v} is out of range [{lo}, {hi}]")
    for key, allowed in _CHOICES.items():
        v = _get(sc, key)
        if v not in allowed:
            raise ConfigError(f"{key}: {v!r} is not one of {', '.join(allowed)}")
    m = sc.morphology
    if any(not 0.0 <= e <= 5.0 for e in m.extent_max) or max(m.extent_max) <= 0:
        raise ConfigError(f"morphology.extent_max: each value must be in [0, 5] and one > 0, got {list(m.extent_max)}")
    for key in ("radius", "limit", "gear"):
        lo, hi = getattr(m, key)
        bound = {"radius": (1e-3, 1.0), "limit": (0.0, 180.0), "gear": (0.0, 1e4)}[key]
        if not bound[0] <= lo <= hi <= bound[1]:
            raise ConfigError(f"morphology.{key}: need {bound[0]} <= low <= high <= {bound[1]}, got [{lo}, {hi}]")
    if not m.hinge_axes or any(a not in ("hinge_y", "hinge_z") for a in m.hinge_axes):
        raise ConfigError(f"morphology.hinge_axes: a non-empty list of hinge_y, hinge_z, got {list(m.hinge_axes)}")
    if m.min_nodes > m.max_nodes:
        if "morphology.max_nodes" in given and "morphology.min_nodes" not in given:
            raise ConfigError(f"morphology.max_nodes: {m.max_nodes} must be >= morphology.min_nodes ({m.min_nodes})")
        raise ConfigError(f"morphology.min_nodes: {m.min_nodes} must be <= morphology.max_nodes ({m.max_nodes})")
    if m.fixed_attachment is not None and not 0.0 <= m.fixed_attachment <= 1.0:
        raise ConfigError(f"morphology.fixed_attachment: must be in [0, 1] or null, got {m.fixed_attachment}")
    if m.chain and m.max_children != 1:
        raise ConfigError("morphology.max_children: a chain (morphology.chain=true) needs exactly 1")
    if (m.root == "fixed_base") != (sc.kind == "arm"):
        raise ConfigError("morphology.root: fixed_base goes with kind=arm and only with it")
    if sc.rollout.state == "boxes" and sc.kind != "arm":
        raise ConfigError("rollout.state: boxes is only for arm scenarios (push)")
    t = sc.terrain
    if t.kind != "none":
        lo, hi = t.std_range
        if not 0.0 < lo <= hi:
            raise ConfigError(f"terrain.std_range: need 0 < low <= high, got [{lo}, {hi}]")
        if t.mean_range[0] > t.mean_range[1]:
            raise ConfigError(f"terrain.mean_range: need low <= high, got {list(t.mean_range)}")
        if any(not 0.1 <= h <= 100.0 for h in t.half_size):
            raise ConfigError(f"terrain.half_size: each in [0.1, 100] m, got {list(t.half_size)}")
        if any(not 2 <= r <= 1024 for r in t.resolution):
            raise ConfigError(f"terrain.resolution: each in [2, 1024], got {list(t.resolution)}")
    return sc


@functools.lru_cache(maxsize=32)
def default_scenario(name: str) -> Scenario:
    """`load_scenario(name)` without overrides, read once: for the rules a body's scenario name
    decides where no Scenario is at hand (which limb pairs never collide)."""
    return load_scenario(name)


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """A saved scenario (a run's config.json) -> a Scenario; older records are `upgrade`d first."""
    return validate(_build(Scenario, upgrade(data), ""))


# What the fields added after runs were recorded held then, when code chose them by name: a record
# made before them reads as the same scenario (resume and the record readers compare it whole).
_LEGACY_EVALUATION = {
    "2d": (["forward", "backward", "jump"], ["goal_x-8", "goal_x-4", "goal_x+4", "goal_x+8"], "cheetah"),
    "cheetah": (["forward", "backward", "jump"], ["goal_x-8", "goal_x-4", "goal_x+4", "goal_x+8"], "cheetah"),
    "3d": (["+x", "-x", "+y", "-y"], ["goal_+4_+0", "goal_-4_+0", "goal_+0_+4", "goal_+0_-4"], None),
    "reach": (["reach"], [], "reacher"),
    "push": (
        [
            "box1_to_0_0.65",
            "box1_to_0.9_1.4",
            "box1_to_0.15_1.25",
            "box2_to_0_-0.65",
            "box2_to_0.9_-1.4",
            "box2_to_0.15_-1.25",
        ],
        [],
        "reacher",
    ),
}


def upgrade(data: dict[str, Any]) -> dict[str, Any]:
    """A scenario dict recorded before `terrain.form`, `morphology.hinge_frame` and `evaluation`
    existed -> with the values the code then gave its scenario (height fields; 3d's parent-limb
    frames; the task tables)."""
    if not isinstance(data, dict) or not isinstance(data.get("morphology"), dict):
        return data
    out = {**data, "morphology": dict(data["morphology"])}
    name = data.get("name")
    out["morphology"].setdefault("hinge_frame", "parent_limb" if name == "3d" else "world")
    terrain = out.get("terrain")
    if isinstance(terrain, dict) and "form" not in terrain:
        # before 2026-12-18 every terrain was a height field; without terrain the form does nothing
        no_terrain = terrain.get("kind") == "none" and name in scenario_files()
        out["terrain"] = {**terrain, "form": default_scenario(name).terrain.form if no_terrain else "hfield"}
    if "evaluation" not in out and name in _LEGACY_EVALUATION:
        tasks, goals, human = _LEGACY_EVALUATION[name]
        out["evaluation"] = {"tasks": list(tasks), "goal_tasks": list(goals), "human": human}
    return out


def load_scenario(name: str, overrides: Sequence[str] = ()) -> Scenario:
    """Load `scenarios/<name>.yaml`, apply ``key=value`` overrides, validate, return a Scenario."""
    raw = _read_yaml(name)
    if isinstance(raw, dict):
        unchanged_since(name)  # checked here too, so a bad date is refused by every command
        raw = {k: v for k, v in raw.items() if k != UNCHANGED_SINCE_KEY}
    raw = _apply_overrides(raw, overrides)
    return validate(_build(Scenario, raw, ""), [o.partition("=")[0] for o in overrides])
