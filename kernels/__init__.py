"""Warp kernels of the rollouts and of the evaluation env (docs/kernels.md).

Three Warp modules (each compiles once per device on first launch): `primitives` (per-step
controls, step counter, label drawing), `state` (final-state gather, instability flags) and
`env` (the evaluation env's actions, rewards, resets and observations, imported as
`tame_warp.kernels.env`). `tables` holds the primitive table, the single source for kernels and
numpy, and imports no Warp; `seeds` the per-kernel salts. Importing this package does not
initialise Warp; the first launch does.
"""

import importlib
from typing import Any

from .seeds import stream_seed
from .tables import (
    CONSTANT_LEVELS,
    COSINE_FREQS,
    COSINE_PHASES,
    MODE_CONSTANT,
    MODE_COSINE,
    NUM_PRIMITIVES,
    PAD_LABEL,
    primitive_controls_np,
    primitive_mode,
    primitive_table,
)

# the kernels' modules import Warp: loaded when one of their names is first used, so the tables
# (the number of primitives, the controls' numpy reference) are read without Warp
_KERNEL_MODULES = {
    "advance_step": "primitives",
    "draw_labels": "primitives",
    "primitive_ctrl": "primitives",
    "flag_unstable": "state",
    "flag_unstable_np": "state",
    "gather_body_xyz": "state",
    "gather_body_xyz_np": "state",
}


def __getattr__(name: str) -> Any:
    if name in _KERNEL_MODULES:
        return getattr(importlib.import_module(f".{_KERNEL_MODULES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "CONSTANT_LEVELS",
    "COSINE_FREQS",
    "COSINE_PHASES",
    "MODE_CONSTANT",
    "MODE_COSINE",
    "NUM_PRIMITIVES",
    "PAD_LABEL",
    "advance_step",
    "draw_labels",
    "flag_unstable",
    "flag_unstable_np",
    "gather_body_xyz",
    "gather_body_xyz_np",
    "primitive_controls_np",
    "primitive_ctrl",
    "primitive_mode",
    "primitive_table",
    "stream_seed",
]
