"""Kernels of tame_warp.kernels against their numpy references, on the Warp CPU device.

TAME_WARP_TEST_DEVICE=cuda:0 runs the same tests on a GPU (plus the graph-capture test).
Two Warp modules compile on first use (cold cache); later runs load them from the kernel cache.
The env module's kernels are tested on real env steps in tests/test_evaluate.py.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
import warp as wp

from tame_warp import kernels as K

DEVICE = os.environ.get("TAME_WARP_TEST_DEVICE", "cpu")

# chi-square upper critical values at p = 0.001
CHI2_001 = {3: 16.266, 15: 37.697}


@pytest.fixture(scope="module")
def dev(warp_device):
    return warp_device


def arr(x, dtype, dev):
    return wp.array(np.asarray(x), dtype=dtype, device=dev)


def chi2_uniform(counts: np.ndarray) -> float:
    counts = np.asarray(counts, dtype=np.float64).ravel()
    expected = counts.sum() / counts.size
    return float(((counts - expected) ** 2 / expected).sum())


# ------------------------------------------------------------------ primitive table (numpy only)


def test_table_matches_spec():
    assert K.COSINE_FREQS == (2 * math.pi / 60, 2 * math.pi / 30)
    assert K.COSINE_PHASES == (0.0, math.pi)
    assert K.CONSTANT_LEVELS == (-1.0, -0.5, 0.5, 1.0)
    cos = K.primitive_table("cosine", steps=31)
    # label = 2 * freq_index + phase_index
    np.testing.assert_allclose(cos[0], [1, -1, 1, -1], atol=1e-12)
    np.testing.assert_allclose(cos[15], [0, 0, -1, 1], atol=1e-12)  # slow: quarter period; fast: half
    np.testing.assert_allclose(cos[30], [-1, 1, 1, -1], atol=1e-12)
    np.testing.assert_array_equal(K.primitive_table("constant", steps=3), np.tile(K.CONSTANT_LEVELS, (3, 1)))
    assert K.primitive_mode("cosine") == K.MODE_COSINE == 0
    assert K.primitive_mode("constant") == K.MODE_CONSTANT == 1
    with pytest.raises(ValueError):
        K.primitive_mode("sine")
    with pytest.raises(ValueError):
        K.primitive_mode(2)


def test_primitive_controls_np():
    labels = np.array([[0, 1, 2, 3], [3, 2, -1, 0]])
    active = np.array([1, 1, 0, 1], dtype=np.float32)
    c = K.primitive_controls_np(labels, steps=20, mode="cosine", active=active)
    assert c.shape == (2, 20, 4) and c.dtype == np.float64
    assert np.all(c[:, :, 2] == 0.0)  # padded actuator: 0 whatever the label (even -1)
    t = np.arange(20)
    np.testing.assert_allclose(c[0, :, 1], np.cos(2 * np.pi / 60 * t + np.pi))
    np.testing.assert_allclose(c[1, :, 0], np.cos(2 * np.pi / 30 * t + np.pi))
    # `start` is a window of the same sequence
    np.testing.assert_allclose(K.primitive_controls_np(labels, 5, 0, active, start=7), c[:, 7:12], atol=1e-12)
    k = K.primitive_controls_np(labels, steps=3, mode=1, active=active)
    np.testing.assert_array_equal(k[0, 0], [-1, -0.5, 0, 1])
    np.testing.assert_array_equal(k[1, 2], [1, 0.5, 0, -1])
    with pytest.raises(ValueError):
        K.primitive_controls_np(labels, 3, 0)  # -1 on an active actuator


# ------------------------------------------------------------------ primitives module


@pytest.mark.parametrize("mode", ["cosine", "constant"])
def test_primitive_ctrl_matches_numpy(dev, mode):
    rng = np.random.default_rng(0)
    nworld, nu, steps = 7, 5, 64
    active = np.array([1, 1, 0, 1, 0], dtype=np.float32)
    labels = np.where(active > 0, rng.integers(0, 4, (nworld, nu)), K.PAD_LABEL).astype(np.int32)
    ref = K.primitive_controls_np(labels, steps, mode, active)
    wl, wa = arr(labels, wp.int32, dev), arr(active, float, dev)
    t = wp.zeros(1, dtype=wp.int32, device=dev)
    ctrl = wp.full((nworld, nu), 9.0, dtype=float, device=dev)
    got = np.empty((nworld, steps, nu), dtype=np.float32)
    for k in range(steps):
        K.primitive_ctrl(wl, wa, t, mode, ctrl)
        K.advance_step(t)
        got[:, k] = ctrl.numpy()
    assert t.numpy()[0] == steps
    np.testing.assert_allclose(got, ref, atol=2e-6)
    assert np.all(got[:, :, active == 0] == 0.0)
    # late in a 350-step episode float32 phase error stays small
    t.assign(np.array([349], dtype=np.int32))
    K.primitive_ctrl(wl, wa, t, mode, ctrl)
    np.testing.assert_allclose(
        ctrl.numpy(), K.primitive_controls_np(labels, 1, mode, active, start=349)[:, 0], atol=2e-5
    )


def test_draw_labels_uniform_and_deterministic(dev):
    nworld, nu = 4000, 8
    active = np.array([1, 1, 1, 0, 1, 1, 1, 1], dtype=np.float32)
    wa = arr(active, float, dev)
    lab = K.draw_labels(wp.empty((nworld, nu), dtype=wp.int32, device=dev), wa, seed=123).numpy()
    assert np.all(lab[:, 3] == K.PAD_LABEL)
    on = lab[:, active > 0]
    assert on.min() == 0 and on.max() == 3
    assert chi2_uniform(np.bincount(on.ravel(), minlength=4)) < CHI2_001[3]
    for j in range(on.shape[1]):  # every joint uniform
        assert chi2_uniform(np.bincount(on[:, j], minlength=4)) < CHI2_001[3]
    # neighbouring joints and neighbouring worlds independent: pair counts uniform over 16 cells
    assert chi2_uniform(np.bincount(4 * on[:, 0] + on[:, 1], minlength=16)) < CHI2_001[15]
    assert chi2_uniform(np.bincount(4 * on[:-1, 2] + on[1:, 2], minlength=16)) < CHI2_001[15]
    again = K.draw_labels(wp.empty((nworld, nu), dtype=wp.int32, device=dev), wa, seed=123).numpy()
    np.testing.assert_array_equal(lab, again)
    other = K.draw_labels(wp.empty((nworld, nu), dtype=wp.int32, device=dev), wa, seed=124).numpy()
    assert (other[:, active > 0] != on).mean() > 0.6  # ~0.75 for independent draws


def test_draw_labels_same_for_all_joints(dev):
    nworld, nu = 2000, 5
    active = np.array([1, 0, 1, 1, 1], dtype=np.float32)
    lab = K.draw_labels(
        wp.empty((nworld, nu), dtype=wp.int32, device=dev), arr(active, float, dev), 7, same_for_all_joints=True
    ).numpy()
    assert np.all(lab[:, 1] == K.PAD_LABEL)
    on = lab[:, active > 0]
    assert np.all(on == on[:, :1])
    assert chi2_uniform(np.bincount(on[:, 0], minlength=4)) < CHI2_001[3]


# ------------------------------------------------------------------ state module (gather, flags)


def test_gather_body_xyz(dev):
    rng = np.random.default_rng(1)
    xpos = rng.normal(size=(6, 9, 3)).astype(np.float32)
    ids = np.array([8, 0, 3, 3, 5], dtype=np.int32)
    out = K.gather_body_xyz(arr(xpos, wp.vec3, dev), arr(ids, wp.int32, dev))
    assert out.shape == (6, 5, 3) and out.dtype == wp.float32
    np.testing.assert_array_equal(out.numpy(), K.gather_body_xyz_np(xpos, ids))
    boxes = np.array([7, 8], dtype=np.int32)  # push: just the two boxes
    np.testing.assert_array_equal(
        K.gather_body_xyz(arr(xpos, wp.vec3, dev), arr(boxes, wp.int32, dev)).numpy(), xpos[:, [7, 8]]
    )


def test_flag_unstable(dev):
    nworld, nq, nv, nslot = 4, 6, 5, 3
    qpos_slot = np.array([0, 0, 1, 1, 2, -1], dtype=np.int32)
    dof_slot = np.array([0, 1, 1, 2, 2], dtype=np.int32)
    qpos = np.zeros((nworld, nq), dtype=np.float32)
    qvel = np.zeros((nworld, nv), dtype=np.float32)
    qpos[0, 1] = np.nan  # world 0 slot 0
    qvel[1, 4] = -2e6  # world 1 slot 2 (threshold)
    qvel[2, 1] = np.inf  # world 2 slot 1
    qpos[3, 5] = np.nan  # slot -1: ignored
    qpos[3, 2] = 9e5  # below threshold
    args = [arr(qpos_slot, wp.int32, dev), arr(dof_slot, wp.int32, dev)]
    flags = wp.zeros((nworld, nslot), dtype=wp.int32, device=dev)
    K.flag_unstable(arr(qpos, float, dev), arr(qvel, float, dev), *args, flags)
    ref = K.flag_unstable_np(qpos, qvel, qpos_slot, dof_slot, nslot)
    np.testing.assert_array_equal(flags.numpy(), ref)
    np.testing.assert_array_equal(ref, [[1, 0, 0], [0, 0, 1], [0, 1, 0], [0, 0, 0]])
    # sticky: a clean state later does not clear flags
    K.flag_unstable(wp.zeros((nworld, nq), device=dev), wp.zeros((nworld, nv), device=dev), *args, flags)
    np.testing.assert_array_equal(flags.numpy(), ref)
    # a lower threshold flags the 9e5 coordinate too
    K.flag_unstable(arr(qpos, float, dev), arr(qvel, float, dev), *args, flags, threshold=1e5)
    assert flags.numpy()[3, 1] == 1


def test_seed_salts_are_distinct():
    """Each random kernel has its own salt, so one seed reused by two kernels gives two streams."""
    from tame_warp.kernels import seeds

    salts = [v for k, v in vars(seeds).items() if k.startswith("SALT_")]
    assert len(salts) >= 2 and len(set(salts)) == len(salts)
    mixed = {K.stream_seed(s, salt) for s in (0, 1, 7, 2**40, -3) for salt in salts}
    assert len(mixed) == 5 * len(salts)  # no two (seed, salt) pairs collide here
    assert all(0 <= v < 2**31 for v in mixed)  # a valid int32 launch argument
    # a run resumed in another process must draw the same streams: the mixing may not depend on
    # anything per-process (Python's salted str hash, id(), a global counter)
    import subprocess
    import sys

    pairs = [(s, salt) for s in (0, 1, 7, 2**40, -3) for salt in salts]
    code = f"import runpy, sys; f = runpy.run_path(sys.argv[1])['stream_seed']; print([f(s, t) for s, t in {pairs!r}])"
    other = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run([sys.executable, "-c", code, seeds.__file__], env=other, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str([K.stream_seed(s, t) for s, t in pairs])


def test_on_mujoco_warp_data(dev):
    """The kernels take mujoco_warp Data fields as they are (dtypes and shapes of mujoco_warp 4.0.0)."""
    mujoco = pytest.importorskip("mujoco")
    mjw = pytest.importorskip("mujoco_warp")
    xml = """<mujoco><worldbody>
      <body name="a" pos="0 0 1"><joint name="h1" type="hinge"/><geom size=".1"/>
        <body name="b" pos="0 0 .5"><joint name="h2" type="hinge" axis="1 0 0"/><geom size=".1"/></body>
      </body></worldbody>
      <actuator><motor joint="h1"/><motor joint="h2"/></actuator></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:] = [0.3, -0.2]
    mujoco.mj_forward(m, d)
    nworld = 3
    with wp.ScopedDevice(dev):
        data = mjw.put_data(m, d, nworld=nworld)
    ids = np.arange(1, m.nbody, dtype=np.int32)
    np.testing.assert_allclose(
        K.gather_body_xyz(data.xpos, arr(ids, wp.int32, dev)).numpy(), np.tile(d.xpos[1:], (nworld, 1, 1)), atol=1e-6
    )
    np.testing.assert_allclose(
        K.gather_body_xyz(data.xipos, arr(ids, wp.int32, dev)).numpy()[0], d.xipos[1:], atol=1e-6
    )
    labels = arr(np.array([[0, 3]] * nworld), wp.int32, dev)
    t = wp.zeros(1, dtype=wp.int32, device=dev)
    K.primitive_ctrl(labels, arr(np.ones(m.nu), float, dev), t, "constant", data.ctrl)
    np.testing.assert_array_equal(data.ctrl.numpy(), [[-1.0, 1.0]] * nworld)
    flags = wp.zeros((nworld, 1), dtype=wp.int32, device=dev)
    zeros_q = arr(np.zeros(m.nq), wp.int32, dev)
    zeros_v = arr(np.zeros(m.nv), wp.int32, dev)
    K.flag_unstable(data.qpos, data.qvel, zeros_q, zeros_v, flags)
    assert flags.numpy().sum() == 0


@pytest.mark.skipif(not DEVICE.startswith("cuda"), reason="graph capture needs a CUDA device")
def test_step_path_graph_capture(dev):
    """primitive_ctrl + advance_step captured once, replayed: the device counter moves the clock."""
    nworld, nu, steps = 16, 4, 50
    labels = np.random.default_rng(0).integers(0, 4, (nworld, nu)).astype(np.int32)
    wl, wa = arr(labels, wp.int32, dev), wp.ones(nu, dtype=float, device=dev)
    t = wp.zeros(1, dtype=wp.int32, device=dev)
    ctrl = wp.zeros((nworld, nu), dtype=float, device=dev)
    K.primitive_ctrl(wl, wa, t, 0, ctrl)  # load the module before capture
    K.advance_step(t)
    t.zero_()
    with wp.ScopedCapture(device=dev) as cap:
        K.primitive_ctrl(wl, wa, t, 0, ctrl)
        K.advance_step(t)
    ref = K.primitive_controls_np(labels, steps, 0)
    for k in range(steps):
        wp.capture_launch(cap.graph)
        np.testing.assert_allclose(ctrl.numpy(), ref[:, k], atol=2e-6)
    assert t.numpy()[0] == steps
