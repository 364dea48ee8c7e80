"""A run's config.json/config.yaml, and the config a resumed command continues with."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .. import runs
from ..config import PRESET_VALUES, ConfigError, RunConfig, current_name, flat_run, from_values, run_keys, to_dict
from ..scenarios import Scenario, load_scenario, upgrade
from .strategy import extendable

RESUME_FREE = ("out", "resume", "progress", "threads", "backend", "device", "precision", "preset")
"""Run keys a resumed command may change; every other key it names must equal the run's."""


def resumed_config(
    saved: dict[str, Any], cfg: RunConfig, sc: Scenario, sc_overrides: list[str], given: set[str] | None
):
    """The resumed run's (cfg, scenario, overrides): the saved config, with the keys of
    `RESUME_FREE` the command names. A key the command names (every key when `given` is None)
    that differs from the run's is refused: ConfigError naming it. `generations` may grow for an
    algorithm whose strategy is `extendable`."""
    names = list(run_keys())
    old = flat_run(saved["run"])  # by command name, whichever layout the run was recorded in
    explicit = set(names) if given is None else {current_name(k) for k in given}
    if "preset" in explicit:
        explicit |= set(PRESET_VALUES.get(cfg.preset, {}))
    for key in names:
        if key in explicit and key not in RESUME_FREE and key in old and cfg.get(key) != old[key]:
            if key == "generations" and extendable(old.get("algo")):
                if cfg.generations < old["generations"]:
                    raise ConfigError(
                        f"generations: {cfg.generations} is below the resumed run's {old['generations']} "
                        "(a resume may only extend an nge run)"
                    )
                continue
            raise ConfigError(
                f"{key}: {cfg.get(key)!r} differs from the resumed run's {old[key]!r} (leave it out to keep the run's)"
            )
    saved_sc = _plain(upgrade(saved["scenario"]))  # a record from before a scenario field existed
    overrides = list(saved.get("scenario_overrides", []))
    named = [o for o in sc_overrides if o.split("=", 1)[0] in explicit]  # scenario keys the command sets
    if given is None or named:
        asked = sc if given is None else load_scenario(old["scenario"], overrides + named)
        diff = _first_difference(_plain(asked.to_dict()), saved_sc)
        if diff is not None:
            raise ConfigError(f"{diff}: differs from the resumed run's scenario (leave it out to keep the run's)")
    values = {k: old[k] for k in names if k in old}
    for key in RESUME_FREE + ("generations",):
        if key in explicit:
            values[key] = cfg.get(key)
    values.update(resume=True, out=cfg.out_dir())
    new = from_values(values)
    new_sc = load_scenario(new.scenario, overrides)
    diff = _first_difference(_plain(new_sc.to_dict()), saved_sc)
    if diff is not None:
        raise ConfigError(f"{diff}: scenarios/{new.scenario}.yaml changed since this run started; restore it to resume")
    return new, new_sc, overrides


def recorded_run(saved: dict[str, Any]) -> tuple[RunConfig, Scenario, list[str]]:
    """The run a config.json records (this layout or the flat one of older runs), as (cfg,
    scenario, scenario overrides), for tools that rebuild a finished run (e.g. its classifier)."""
    keys = run_keys()
    cfg = from_values({k: v for k, v in flat_run(saved["run"]).items() if k in keys})
    overrides = list(saved.get("scenario_overrides", []))
    return cfg, load_scenario(cfg.scenario, overrides), overrides


def _plain(obj: Any) -> Any:
    return json.loads(json.dumps(runs.json_safe(obj)))


def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            d = _first_difference(a.get(k), b.get(k), f"{path}.{k}" if path else str(k))
            if d is not None:
                return d
        return None
    return None if a == b else (path or "scenario")


def write_config(
    out: Path, cfg: RunConfig, sc: Scenario, sc_overrides: list[str], made_with: dict[str, Any] | None = None
) -> None:
    import yaml

    data = to_dict(cfg, sc, sc_overrides, made_with)
    rd = runs.RunDir(out)
    runs.write_json(rd.config, data)
    runs.atomic_write_text(rd.config_yaml, yaml.safe_dump(runs.json_safe(data), sort_keys=False))


def read_config(out: Path) -> dict[str, Any]:
    try:
        saved = json.loads(runs.RunDir(out).config.read_text())
        saved["run"], saved["scenario"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise runs.RunDirError(
            f"out: {runs.RunDir(out).config} is unreadable ({type(exc).__name__}); nothing to resume"
        ) from None
    return saved


__all__ = ["RESUME_FREE", "read_config", "resumed_config", "write_config"]
