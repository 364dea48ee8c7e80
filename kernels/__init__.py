"""Warp kernels for batched primitive rollouts (docs/kernels.md).

Two Warp modules (each compiles once per device on first launch): `primitives` (per-step
controls, step counter, label drawing) and `state` (final-state gather, noise, instability flags).
`tables` holds the primitive table, the single source for kernels and numpy, and imports no Warp.
Importing this package does not initialise Warp; the first launch does.
"""

from .primitives import advance_step, draw_labels, draw_labels_np, primitive_ctrl
from .state import (
    add_reset_noise,
    add_reset_noise_np,
    add_shared_offset_noise,
    add_shared_offset_noise_np,
    add_state_noise,
    add_state_noise_np,
    flag_unstable,
    flag_unstable_np,
    gather_body_xyz,
    gather_body_xyz_np,
)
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

__all__ = [
    "CONSTANT_LEVELS",
    "COSINE_FREQS",
    "COSINE_PHASES",
    "MODE_CONSTANT",
    "MODE_COSINE",
    "NUM_PRIMITIVES",
    "PAD_LABEL",
    "add_reset_noise",
    "add_reset_noise_np",
    "add_shared_offset_noise",
    "add_shared_offset_noise_np",
    "add_state_noise",
    "add_state_noise_np",
    "advance_step",
    "draw_labels",
    "draw_labels_np",
    "flag_unstable",
    "flag_unstable_np",
    "gather_body_xyz",
    "gather_body_xyz_np",
    "primitive_controls_np",
    "primitive_mode",
    "primitive_table",
]
