"""TAME and its baselines: the evolution loop and the ``python -m tame_warp.evolve`` command.

The package, the twin of `tame_warp.evaluate`:

- `loop`: `run()` and `Evolution`, the generation loop with its checkpoint, resume and progress;
- `records`: every body and generation row, and the run directory's files;
- `strategy`: the algorithm contract and the registry (`register`, `algorithms`);
- `tame`: TAME, TAMR, Random, VarEA; `nge`: NGE-like, NGE-Pruning, with `graph_policy`;
- `resume`: config.json and the config a resumed command continues with;
- `command`: `main()`, the command line.
"""

from __future__ import annotations

# isort: off
# registration order is the order -h, the docs and the registry list: TAME and its kin, then NGE
from . import tame  # registers tame, tamr, random, varea
from . import nge  # registers nge, nge_prune

# isort: on
from .command import main
from .loop import Evolution, estimate_run_bytes, make_evolution, run
from .records import BodyRecord, best_body
from .resume import RESUME_FREE, resumed_config
from .strategy import Strategy, algorithms, register
from .tame import fresh_classifier, select_parents

__all__ = [
    "RESUME_FREE",
    "BodyRecord",
    "Evolution",
    "Strategy",
    "algorithms",
    "best_body",
    "estimate_run_bytes",
    "fresh_classifier",
    "main",
    "make_evolution",
    "nge",
    "register",
    "resumed_config",
    "run",
    "select_parents",
    "tame",
]
