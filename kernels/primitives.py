"""Warp module 1: per-step primitive controls, the device step counter, and label drawing.

The step path of a rollout is ``primitive_ctrl -> mujoco_warp.step -> advance_step``; none of it
reads the host, so one step (or many) can be captured into a CUDA graph. The counter ``t`` is a
(1,) int32 device array: zero it at episode start (``t.zero_()``, capturable). The evaluation env
advances its random-number counter with the same `advance_step`. Tests (tests/test_kernels.py):
``test_primitive_ctrl_matches_numpy``, ``test_draw_labels_uniform_and_deterministic``,
``test_draw_labels_same_for_all_joints``, ``test_step_path_graph_capture`` (CUDA).
"""

from __future__ import annotations

import warp as wp

from .checks import check_dtype, check_shape
from .seeds import SALT_LABELS, stream_seed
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
    check_dtype("labels", labels, wp.int32)
    check_shape("active", active, (nu,))
    check_shape("t", t, (1,))
    check_shape("ctrl", ctrl, (nworld, nu))
    wp.launch(_primitive_ctrl, dim=(nworld, nu), inputs=[labels, active, t, mode], outputs=[ctrl], device=ctrl.device)
    return ctrl


def advance_step(t: wp.array) -> wp.array:
    """t[0] += 1 on the device (one thread), so a captured step graph advances its own clock."""
    check_shape("t", t, (1,))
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
    check_dtype("labels", labels, wp.int32)
    check_shape("active", active, (nu,))
    s = stream_seed(seed, SALT_LABELS)
    wp.launch(
        _draw_labels,
        dim=(nworld, nu),
        inputs=[active, s, int(bool(same_for_all_joints))],
        outputs=[labels],
        device=labels.device,
    )
    return labels


__all__ = ["primitive_ctrl", "advance_step", "draw_labels", "MODE_CONSTANT", "MODE_COSINE"]
