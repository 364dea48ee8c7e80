"""Warp module 1: per-step primitive controls, the device step counter, and label drawing.

The step path of a rollout is ``primitive_ctrl -> mujoco_warp.step -> advance_step``; none of it
reads the host, so one step (or many) can be captured into a CUDA graph. The counter ``t`` is a
(1,) int32 device array: zero it at episode start (``t.zero_()``, capturable).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import _util
from .tables import (
    CONSTANT_LEVELS,
    COSINE_FREQS,
    COSINE_PHASES,
    MODE_CONSTANT,
    MODE_COSINE,
    NUM_PRIMITIVES,
    PAD_LABEL,
    primitive_mode,
)

wp.set_module_options({"enable_backward": False})

# Kernel constants built from the one table in tables.py.
_FREQS = wp.constant(wp.vec2(COSINE_FREQS[0], COSINE_FREQS[1]))
_PHASES = wp.constant(wp.vec2(COSINE_PHASES[0], COSINE_PHASES[1]))
_LEVELS = wp.constant(wp.vec4(*CONSTANT_LEVELS))
_MODE_COSINE = wp.constant(MODE_COSINE)
_NUM_PRIMITIVES = wp.constant(NUM_PRIMITIVES)
_PAD_LABEL = wp.constant(PAD_LABEL)


@wp.kernel
def _primitive_ctrl(
    labels: wp.array2d(dtype=wp.int32),
    active: wp.array(dtype=float),
    t: wp.array(dtype=wp.int32),
    mode: int,
    ctrl: wp.array2d(dtype=float),
):
    w, j = wp.tid()
    if active[j] == 0.0:
        ctrl[w, j] = 0.0
        return
    lab = wp.clamp(labels[w, j], 0, _NUM_PRIMITIVES - 1)  # out-of-range labels are a caller bug
    if mode == _MODE_COSINE:
        ctrl[w, j] = wp.cos(_FREQS[lab // 2] * float(t[0]) + _PHASES[lab % 2])
    else:
        ctrl[w, j] = _LEVELS[lab]


@wp.kernel
def _advance_step(t: wp.array(dtype=wp.int32)):
    t[0] = t[0] + 1


@wp.kernel
def _draw_labels(
    active: wp.array(dtype=float),
    seed: int,
    same_for_all_joints: int,
    labels: wp.array2d(dtype=wp.int32),
):
    w, j = wp.tid()
    if active[j] == 0.0:
        labels[w, j] = _PAD_LABEL
        return
    offset = w * labels.shape[1] + j
    if same_for_all_joints != 0:
        offset = w
    state = wp.rand_init(seed, offset)
    labels[w, j] = wp.randi(state, 0, _NUM_PRIMITIVES)


def primitive_ctrl(labels: wp.array, active: wp.array, t: wp.array, mode: int | str, ctrl: wp.array) -> wp.array:
    """Write one step's controls into ``ctrl`` (nworld, nu) float32, e.g. mujoco_warp ``Data.ctrl``.

    labels (nworld, nu) int32 in 0..3; active (nu,) float32 0/1 mask (0 -> ctrl 0);
    t (1,) int32 device step counter (read, not advanced); mode 0/"cosine" or 1/"constant".
    """
    mode = primitive_mode(mode)
    nworld, nu = labels.shape
    _util.check_dtype("labels", labels, wp.int32)
    _util.check_shape("active", active, (nu,))
    _util.check_shape("t", t, (1,))
    _util.check_shape("ctrl", ctrl, (nworld, nu))
    wp.launch(_primitive_ctrl, dim=(nworld, nu), inputs=[labels, active, t, mode], outputs=[ctrl], device=ctrl.device)
    return ctrl


def advance_step(t: wp.array) -> wp.array:
    """t[0] += 1 on the device (one thread), so a captured step graph advances its own clock."""
    _util.check_shape("t", t, (1,))
    wp.launch(_advance_step, dim=1, inputs=[t], device=t.device)
    return t


def draw_labels(labels: wp.array, active: wp.array, seed: int, same_for_all_joints: bool = False) -> wp.array:
    """Fill ``labels`` (nworld, nu) int32 with uniform primitive labels in 0..3 (in place).

    Each (world, active actuator) draws independently from ``wp.rand_init(seed', w * nu + j)``;
    with ``same_for_all_joints`` (ablation) a world draws one label from ``rand_init(seed', w)`` and
    every active actuator takes it. Inactive actuators (active == 0) get PAD_LABEL (-1).
    seed' mixes ``seed`` with a per-kernel salt. Deterministic for a seed on a given device.
    """
    nworld, nu = labels.shape
    _util.check_dtype("labels", labels, wp.int32)
    _util.check_shape("active", active, (nu,))
    s = _util.stream_seed(seed, _util.SALT_LABELS)
    wp.launch(
        _draw_labels,
        dim=(nworld, nu),
        inputs=[active, s, int(bool(same_for_all_joints))],
        outputs=[labels],
        device=labels.device,
    )
    return labels


def draw_labels_np(
    rng: np.random.Generator, nworld: int, active: np.ndarray, same_for_all_joints: bool = False
) -> np.ndarray:
    """Numpy counterpart of `draw_labels` (same distribution, not the same numbers): (nworld, nu) int32."""
    on = np.asarray(active).reshape(-1) != 0
    nu = on.shape[0]
    if same_for_all_joints:
        lab = np.repeat(rng.integers(0, NUM_PRIMITIVES, size=(nworld, 1)), nu, axis=1)
    else:
        lab = rng.integers(0, NUM_PRIMITIVES, size=(nworld, nu))
    return np.where(on[None, :], lab, PAD_LABEL).astype(np.int32)


__all__ = ["primitive_ctrl", "advance_step", "draw_labels", "draw_labels_np", "MODE_CONSTANT", "MODE_COSINE"]
