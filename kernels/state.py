"""Warp module 2: final-state gather, Gaussian noise (state, shared offset, reset), instability flags.

All kernels take mujoco_warp Data layouts directly: ``xpos`` / ``xipos`` are (nworld, nbody) vec3,
``qpos`` (nworld, nq) and ``qvel`` (nworld, nv) float32. Random kernels seed one stream per
thread with ``wp.rand_init(seed', offset)``, seed' = the caller's seed mixed with a per-kernel salt,
so reusing one seed across kernels does not correlate them. Seeds are launch arguments: a captured
graph replays the same numbers, so launch these outside a replayed graph (or re-capture) when each
replay needs fresh noise. Each ``*_np`` function is the numpy reference (same math; the random ones
draw from a numpy Generator: same distribution, not the same numbers).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from . import _util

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
def _add_state_noise(
    x: wp.array3d(dtype=float),
    std: float,
    seed: int,
    out: wp.array3d(dtype=float),
):
    w, k, c = wp.tid()
    state = wp.rand_init(seed, (w * x.shape[1] + k) * x.shape[2] + c)
    out[w, k, c] = x[w, k, c] + std * wp.randn(state)


@wp.kernel
def _add_shared_offset_noise(
    x: wp.array3d(dtype=float),
    slot_of: wp.array(dtype=wp.int32),
    nslot: int,
    std: float,
    seed: int,
    out: wp.array3d(dtype=float),
):
    w, k = wp.tid()
    # every entry of one (world, slot) re-derives the same stream, hence the same offset
    state = wp.rand_init(seed, w * nslot + slot_of[k])
    for c in range(3):
        out[w, k, c] = x[w, k, c] + std * wp.randn(state)


@wp.kernel
def _add_reset_noise(
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    qpos_adr: wp.array(dtype=wp.int32),
    dof_adr: wp.array(dtype=wp.int32),
    std: float,
    seed: int,
):
    w, i = wp.tid()
    state = wp.rand_init(seed, w * qpos_adr.shape[0] + i)
    qa = qpos_adr[i]
    da = dof_adr[i]
    qpos[w, qa] = qpos[w, qa] + std * wp.randn(state)
    qvel[w, da] = qvel[w, da] + std * wp.randn(state)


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


def _out_like(x: wp.array, out: wp.array | None) -> wp.array:
    if out is None:
        return wp.empty(x.shape, dtype=x.dtype, device=x.device)
    _util.check_shape("out", out, tuple(x.shape))
    return out


def gather_body_xyz(xpos: wp.array, body_ids: wp.array, out: wp.array | None = None) -> wp.array:
    """out[w, k, :] = xpos[w, body_ids[k]]: (nworld, nbody) vec3 -> (nworld, K, 3) float32.

    Pass mujoco_warp ``Data.xpos`` (body frame origins) or ``Data.xipos`` (body COMs); body_ids
    (K,) int32 picks the bodies: every population body (2d/3d/reach) or the two boxes (push).
    """
    nworld = xpos.shape[0]
    _util.check_dtype("xpos", xpos, wp.vec3)
    _util.check_dtype("body_ids", body_ids, wp.int32)
    k = body_ids.shape[0]
    if out is None:
        out = wp.empty((nworld, k, 3), dtype=float, device=xpos.device)
    _util.check_shape("out", out, (nworld, k, 3))
    wp.launch(_gather_body_xyz, dim=(nworld, k), inputs=[xpos, body_ids], outputs=[out], device=xpos.device)
    return out


def add_state_noise(x: wp.array, std: float, seed: int, out: wp.array | None = None) -> wp.array:
    """out = x + N(0, std^2), independent per value; x (nworld, K, 3) float32. ``out=x`` is in place."""
    _util.check_shape("x", x, (None, None, None))
    out = _out_like(x, out)
    s = _util.stream_seed(seed, _util.SALT_STATE_NOISE)
    wp.launch(_add_state_noise, dim=x.shape, inputs=[x, float(std), s], outputs=[out], device=x.device)
    return out


def add_shared_offset_noise(
    x: wp.array, slot_of: wp.array, nslot: int, std: float, seed: int, out: wp.array | None = None
) -> wp.array:
    """Arms' state noise: one N(0, std^2 I3) xyz offset per (world, slot), added to every entry of the slot.

    x (nworld, K, 3) float32; slot_of (K,) int32 in [0, nslot) maps gathered entry k -> its slot
    (the sample it belongs to, e.g. one body of the population). ``out=x`` is in place.
    """
    _util.check_shape("x", x, (None, None, 3))
    _util.check_shape("slot_of", slot_of, (x.shape[1],))
    _util.check_dtype("slot_of", slot_of, wp.int32)
    out = _out_like(x, out)
    s = _util.stream_seed(seed, _util.SALT_SHARED_OFFSET)
    wp.launch(
        _add_shared_offset_noise,
        dim=(x.shape[0], x.shape[1]),
        inputs=[x, slot_of, int(nslot), float(std), s],
        outputs=[out],
        device=x.device,
    )
    return out


def add_reset_noise(
    qpos: wp.array, qvel: wp.array, qpos_adr: wp.array, dof_adr: wp.array, std: float, seed: int
) -> None:
    """In place: qpos[w, qpos_adr[i]] += N(0, std^2) and qvel[w, dof_adr[i]] += N(0, std^2), per world.

    qpos (nworld, nq), qvel (nworld, nv) float32 (mujoco_warp ``Data.qpos`` / ``Data.qvel``, already
    reset to qpos0 / 0); qpos_adr, dof_adr (n,) int32: the hinge joints' ``jnt_qposadr`` /
    ``jnt_dofadr``, without duplicates. Entries not listed are left untouched.
    """
    nworld = qpos.shape[0]
    n = qpos_adr.shape[0]
    _util.check_shape("qvel", qvel, (nworld, None))
    _util.check_shape("dof_adr", dof_adr, (n,))
    _util.check_dtype("qpos_adr", qpos_adr, wp.int32)
    _util.check_dtype("dof_adr", dof_adr, wp.int32)
    if n == 0:
        return
    s = _util.stream_seed(seed, _util.SALT_RESET_NOISE)
    wp.launch(
        _add_reset_noise, dim=(nworld, n), inputs=[qpos, qvel, qpos_adr, dof_adr, float(std), s], device=qpos.device
    )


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
    _util.check_shape("qvel", qvel, (nworld, nv))
    _util.check_shape("qpos_slot", qpos_slot, (nq,))
    _util.check_shape("dof_slot", dof_slot, (nv,))
    _util.check_shape("flags", flags, (nworld, None))
    _util.check_dtype("flags", flags, wp.int32)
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


def add_state_noise_np(x: np.ndarray, std: float, rng: np.random.Generator) -> np.ndarray:
    x = np.asarray(x)
    return x + std * rng.standard_normal(x.shape).astype(x.dtype, copy=False)


def add_shared_offset_noise_np(
    x: np.ndarray, slot_of: np.ndarray, nslot: int, std: float, rng: np.random.Generator
) -> np.ndarray:
    """x (nworld, K, 3): one offset per (world, slot), broadcast to the slot's entries."""
    x = np.asarray(x)
    offsets = std * rng.standard_normal((x.shape[0], nslot, 3))
    return x + offsets[:, np.asarray(slot_of), :].astype(x.dtype, copy=False)


def add_reset_noise_np(
    qpos: np.ndarray, qvel: np.ndarray, qpos_adr: np.ndarray, dof_adr: np.ndarray, std: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Returns noisy copies of qpos (nworld, nq) and qvel (nworld, nv)."""
    qpos, qvel = np.array(qpos, copy=True), np.array(qvel, copy=True)
    n = len(qpos_adr)
    qpos[:, np.asarray(qpos_adr)] += std * rng.standard_normal((qpos.shape[0], n))
    qvel[:, np.asarray(dof_adr)] += std * rng.standard_normal((qvel.shape[0], n))
    return qpos, qvel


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
