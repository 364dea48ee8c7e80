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

import sys
from collections.abc import Sequence
from pathlib import Path

from .. import morphology as M
from .. import runs
from ..config import RunConfig, build, run_keys, scenario_keys
from ..rollout import PhysicsOverflowError
from ..scenarios import Scenario
from ..schema import ConfigError, Sweep, expand_sweeps, parse_overrides, usage
from .loop import run


def runs_from_words(argv: Sequence[str]) -> list[tuple[set[str], RunConfig, Scenario, list[str]]]:
    """The runs a command line asks for, each (the keys it names, config, scenario, scenario
    overrides); a sweep's runs get out=<out>/<i>_<key=value,...>. ConfigError on bad input."""
    multirun = False
    if argv and argv[0] in ("-m", "--multirun"):
        multirun, argv = True, argv[1:]
    pairs = parse_overrides(argv)
    swept = {k for k, v in pairs if isinstance(v, Sweep)}
    combos = expand_sweeps(pairs, multirun)
    configs = [build(c) for c in combos]
    if multirun:
        for i, (combo, (cfg, _, _)) in enumerate(zip(combos, configs)):
            tag = ",".join(f"{k}={v}" for k, v in combo if k in swept)
            cfg.out = f"{cfg.out or 'multirun'}/{i}_{tag}".replace(" ", "")
    return [
        ({k for k, _ in combo} | ({"out"} if multirun else set()), cfg, sc, sc_overrides)
        for combo, (cfg, sc, sc_overrides) in zip(combos, configs)
    ]


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        keys = {**run_keys(), **scenario_keys()}
        print(
            usage(
                __doc__, keys, "  (scenario keys: defaults shown for 2d; each scenario's are in scenarios/<name>.yaml)"
            )
        )
        return 0
    try:
        planned = runs_from_words(argv)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for given, cfg, sc, sc_overrides in planned:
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


__all__ = ["main", "runs_from_words"]
