"""Warp module 2: the rollout's final-state gather and instability flags.

Both kernels take mujoco_warp Data layouts directly: ``xpos`` / ``xipos`` are (nworld, nbody)
vec3, ``qpos`` (nworld, nq) and ``qvel`` (nworld, nv) float32. Each ``*_np`` function is the numpy
reference (tests/test_kernels.py: ``test_gather_body_xyz``, ``test_flag_unstable``).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .checks import check_dtype, check_shape

wp.set_module_options({"enable_backward": False})


@wp.kernel
def _gather_body_xyz(
    xpos: wp.array2d(dtype=wp.vec3),
    body_ids: wp.array(dtype=wp.int32),
    out: wp.array3d(dtype=float),
):
    w, k = wp.tid()
    p = xpos[w, body_ids[k]]
    out[w, k, 0] = p[0]
    out[w, k, 1] = p[1]
    out[w, k, 2] = p[2]


@wp.kernel
def _flag_unstable(
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    qpos_slot: wp.array(dtype=wp.int32),
    dof_slot: wp.array(dtype=wp.int32),
    threshold: float,
    flags: wp.array2d(dtype=wp.int32),
):
    w, i = wp.tid()
    # flags only ever go 0 -> 1, so concurrent plain writes of 1 are a benign race
    if i < qpos.shape[1]:
        s = qpos_slot[i]
        v = qpos[w, i]
        if s >= 0 and (not wp.isfinite(v) or wp.abs(v) > threshold):
            flags[w, s] = 1
    if i < qvel.shape[1]:
        s = dof_slot[i]
        v = qvel[w, i]
        if s >= 0 and (not wp.isfinite(v) or wp.abs(v) > threshold):
            flags[w, s] = 1


# ---------------------------------------------------------------- wrappers


def gather_body_xyz(xpos: wp.array, body_ids: wp.array, out: wp.array | None = None) -> wp.array:
    """out[w, k, :] = xpos[w, body_ids[k]]: (nworld, nbody) vec3 -> (nworld, K, 3) float32.

    Pass mujoco_warp ``Data.xpos`` (body frame origins) or ``Data.xipos`` (body COMs); body_ids
    (K,) int32 picks the bodies: every population body (2d/3d/reach) or the two boxes (push).
    """
    nworld = xpos.shape[0]
    check_dtype("xpos", xpos, wp.vec3)
    check_dtype("body_ids", body_ids, wp.int32)
    k = body_ids.shape[0]
    if out is None:
        out = wp.empty((nworld, k, 3), dtype=float, device=xpos.device)
    check_shape("out", out, (nworld, k, 3))
    wp.launch(_gather_body_xyz, dim=(nworld, k), inputs=[xpos, body_ids], outputs=[out], device=xpos.device)
    return out


def flag_unstable(
    qpos: wp.array,
    qvel: wp.array,
    qpos_slot: wp.array,
    dof_slot: wp.array,
    flags: wp.array,
    threshold: float = 1e6,
) -> wp.array:
    """flags[w, s] = 1 where a coordinate of slot s in world w is non-finite or |value| > threshold.

    qpos_slot (nq,) / dof_slot (nv,) int32 map each coordinate to its body slot (-1: not checked).
    flags (nworld, nslot) int32 is sticky (never cleared here): zero it at episode start; calling
    this every few steps then flags a body that ever exploded. nslot=1 with all slots 0 -> per world.
    """
    nworld, nq = qpos.shape
    nv = qvel.shape[1]
    check_shape("qvel", qvel, (nworld, nv))
    check_shape("qpos_slot", qpos_slot, (nq,))
    check_shape("dof_slot", dof_slot, (nv,))
    check_shape("flags", flags, (nworld, None))
    check_dtype("flags", flags, wp.int32)
    n = max(nq, nv)
    if n > 0:
        wp.launch(
            _flag_unstable,
            dim=(nworld, n),
            inputs=[qpos, qvel, qpos_slot, dof_slot, float(threshold)],
            outputs=[flags],
            device=qpos.device,
        )
    return flags


# ---------------------------------------------------------------- numpy references


def gather_body_xyz_np(xpos: np.ndarray, body_ids: np.ndarray) -> np.ndarray:
    """(nworld, nbody, 3) -> (nworld, K, 3)."""
    return np.asarray(xpos)[:, np.asarray(body_ids), :]


def flag_unstable_np(
    qpos: np.ndarray,
    qvel: np.ndarray,
    qpos_slot: np.ndarray,
    dof_slot: np.ndarray,
    nslot: int,
    threshold: float = 1e6,
) -> np.ndarray:
    """(nworld, nslot) int32 flags from scratch (the kernel ORs into existing flags)."""
    flags = np.zeros((np.shape(qpos)[0], nslot), dtype=np.int32)
    for vals, slots in ((np.asarray(qpos), np.asarray(qpos_slot)), (np.asarray(qvel), np.asarray(dof_slot))):
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(vals) | (np.abs(vals) > threshold)
        for s in np.unique(slots[slots >= 0]):
            flags[:, s] |= bad[:, slots == s].any(axis=1)
    return flags
