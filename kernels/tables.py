"""The action-primitive table (SPEC section 3): the one definition used by the Warp kernels and numpy.

Nothing here imports Warp, so the native MuJoCo backend can use `primitive_controls_np` alone.

Labels are ints in {0, 1, 2, 3}, one per (episode, actuator).

- cosine (mode 0): ``label = 2 * freq_index + phase_index``;
  ``ctrl = cos(f * t + phi)`` with ``f = COSINE_FREQS[label // 2]`` in {2pi/60, 2pi/30} (rad/step)
  and ``phi = COSINE_PHASES[label % 2]`` in {0, pi}; t = step index, 0 for the first step.
- constant (mode 1): ``ctrl = CONSTANT_LEVELS[label]`` in {-1, -0.5, 0.5, 1}.

The "constant vs cosine" ablation (paper Table 3) is only the mode: the same labels, the other table.
Padded actuators (``active == 0``) get ctrl 0 whatever their label; `PAD_LABEL` marks them in labels
drawn by `draw_labels`.
"""

from __future__ import annotations

import math

import numpy as np

NUM_PRIMITIVES = 4
PAD_LABEL = -1  # label written for inactive (padded) actuators

MODE_COSINE = 0
MODE_CONSTANT = 1
MODES = {"cosine": MODE_COSINE, "constant": MODE_CONSTANT}

COSINE_FREQS = (2.0 * math.pi / 60.0, 2.0 * math.pi / 30.0)  # rad per step, index label // 2
COSINE_PHASES = (0.0, math.pi)  # index label % 2
CONSTANT_LEVELS = (-1.0, -0.5, 0.5, 1.0)  # index label


def primitive_mode(mode: int | str) -> int:
    """`RolloutConfig.primitive` ("cosine" / "constant") or a mode int -> the mode int."""
    if isinstance(mode, str):
        if mode not in MODES:
            raise ValueError(f"primitive mode {mode!r}: expected one of {', '.join(MODES)}")
        return MODES[mode]
    if mode not in (MODE_COSINE, MODE_CONSTANT):
        raise ValueError(f"primitive mode {mode!r}: expected 0 (cosine) or 1 (constant)")
    return int(mode)


def primitive_table(mode: int | str, steps: int, start: int = 0) -> np.ndarray:
    """(steps, NUM_PRIMITIVES) float64: the control of each label at steps start..start+steps-1."""
    mode = primitive_mode(mode)
    t = np.arange(start, start + steps, dtype=np.float64)[:, None]
    if mode == MODE_COSINE:
        labels = np.arange(NUM_PRIMITIVES)
        f = np.asarray(COSINE_FREQS)[labels // 2]
        phi = np.asarray(COSINE_PHASES)[labels % 2]
        return np.cos(f[None, :] * t + phi[None, :])
    return np.broadcast_to(np.asarray(CONSTANT_LEVELS, dtype=np.float64), (steps, NUM_PRIMITIVES)).copy()


def primitive_controls_np(
    labels: np.ndarray,
    steps: int,
    mode: int | str,
    active: np.ndarray | None = None,
    start: int = 0,
) -> np.ndarray:
    """Precomputed controls: labels (E, nu) int -> ctrl (E, steps, nu) float64.

    ``ctrl[e, k, j]`` is the control of step ``start + k``; inactive actuators (``active[j] == 0``,
    default all active) are 0 and their labels are ignored. Active labels must be in 0..3.
    This is the reference for `primitive_ctrl` and the control source of the native MuJoCo backend.
    """
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise ValueError(f"labels: expected shape (E, nu), got {labels.shape}")
    nu = labels.shape[1]
    on = np.ones(nu, dtype=bool) if active is None else np.asarray(active).reshape(nu) != 0
    used = labels[:, on]
    if used.size and (used.min() < 0 or used.max() >= NUM_PRIMITIVES):
        raise ValueError(f"labels: active labels must be in 0..{NUM_PRIMITIVES - 1}")
    table = primitive_table(mode, steps, start)  # (steps, 4)
    safe = np.where(on[None, :], labels, 0)
    ctrl = table[:, safe]  # (steps, E, nu)
    ctrl = np.where(on[None, None, :], np.transpose(ctrl, (1, 0, 2)), 0.0)
    return np.ascontiguousarray(ctrl)
