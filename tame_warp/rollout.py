"""Batched primitive rollouts: every episode of every body of a generation at once.

One entry point, `collect`, over two backends:

- ``mjwarp``: mujoco_warp on ``nworld = episodes`` worlds (any Warp device). Labels are drawn on
  the device, each step's controls are written by a Warp kernel, and the episode replays a
  captured 5-step Warp graph (a CUDA graph on GPU, Warp's CPU graph on CPU): no host read per step.
  The model, data, capture and buffer growth are a `tame_warp.sim.WarpSim`, as in the evaluation env.
- ``native``: MuJoCo's multithreaded C ``mujoco.rollout`` with the open-loop controls precomputed.
- ``auto``: mjwarp on CUDA, native on CPU (the C rollout is ~14x faster than Warp-on-CPU).

Primitive episodes start exactly at rest (SPEC 3: reset noise belongs to task environments).
Final states are read after forward kinematics on the last state: MuJoCo's ``xpos`` of every
limb (its start point, the body frame origin: SPEC 3), relative to its slot's origin, or the two
boxes' body frames, their bottom centres (push).

The native backend runs every body in a model of its own, unpadded, exactly as one MJCF of that
body alone would be (so that it reproduces the release's episodes to rounding); mjwarp runs the
population in one padded model (parked limbs of 1e-9 kg) in float32: the same experiment
statistically, not episode by episode (measured in docs/rollouts.md "Parity").
Episodes whose state is non-finite or explodes are marked invalid per (episode, body); contact or
constraint buffer overflow grows the buffers and re-runs the batch, and never passes silently.
"""

from __future__ import annotations

import ctypes.util
import os
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .morphology import Morphology
from .scenarios import Scenario
from .scene import MAX_SLOTS, PopulationModel, build_population, sample_terrain, slots_per_model
from .sim import UNSTABLE_THRESHOLD, BufferSizes, PhysicsOverflowError, WarpSim, graph_chunk, init_warp

BACKENDS = ("auto", "mjwarp", "native")


@dataclass
class Rollouts:
    """Per body: primitive labels, final states and validity; plus timings of the whole call."""

    labels: list[np.ndarray]  # per body (episodes, num_joints) int64, joints in body.joint_nodes() order
    states: list[np.ndarray]  # per body (episodes, K, 3) float64: K = num_nodes (node order) or 2 boxes
    valid: list[np.ndarray]  # per body (episodes,) bool
    backend: str
    device: str
    sim_seconds: float = 0.0  # stepping and the final state's kinematics and gather
    setup_seconds: float = 0.0  # model build, upload, graph capture
    # by phase: "build" (bodies -> MjModel), "upload" (mujoco_warp Model), "data" (per-world
    # Data), "capture" (buffers, labels, warm-up step, graph capture), "step" (the episodes'
    # graph replays), "gather" (final kinematics, states and flags to the host); native: build
    # and step (its C rollout with the final kinematics)
    phase_seconds: dict[str, float] = field(default_factory=dict)
    body_steps: int = 0  # bodies x episodes x steps actually simulated (padding excluded)
    overflow_retries: int = 0
    solver_warnings: int = 0  # worlds where the solver hit its iteration limit (not an error)
    batches: int = 0
    graph_captured: bool = False

    @property
    def n_invalid(self) -> int:
        return int(sum((~v).sum() for v in self.valid))

    def add_phase(self, name: str, seconds: float) -> None:
        self.phase_seconds[name] = self.phase_seconds.get(name, 0.0) + seconds


def usable_cores() -> int:
    """The cores this process may run on (taskset / cgroup affinity), not the machine's count:
    a run pinned to one core gets one rollout thread, not os.cpu_count() threads fighting for it."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no affinity on this platform
        return os.cpu_count() or 1


def resolve_backend(backend: str, device: str | None) -> tuple[str, str]:
    """-> (backend, device). device is a Warp device string for mjwarp, 'cpu' for native."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")
    if backend == "native":
        if device not in (None, "cpu"):
            raise ValueError(f"device: the native backend runs on the CPU only, got {device!r}")
        return "native", "cpu"
    if backend == "auto" and (device == "cpu" or (device is None and not _cuda_driver_present())):
        return "native", "cpu"  # without starting Warp: nothing to compile or print on a CPU box
    wp = init_warp()
    cuda = wp.is_cuda_available()
    if backend == "auto":
        if device is not None and device != "cpu" and not cuda:
            raise ValueError(f"device: {device!r} requested but no CUDA device is available")
        if device == "cpu" or not cuda:
            return "native", "cpu"
        return "mjwarp", device or "cuda:0"
    dev = device or ("cuda:0" if cuda else "cpu")
    if dev.startswith("cuda") and not cuda:
        raise ValueError(f"device: {dev!r} requested but no CUDA device is available")
    return "mjwarp", dev


def _cuda_driver_present() -> bool:
    return os.path.exists("/dev/nvidiactl") or ctypes.util.find_library("cuda") is not None


def collect(
    bodies: list[Morphology],
    sc: Scenario,
    episodes: int,
    rng: np.random.Generator,
    *,
    backend: str = "auto",
    device: str | None = None,
    slots: int | None = None,
    terrains: list[np.ndarray | None] | None = None,
    labels: list[np.ndarray] | None = None,
    reset_noise: bool = False,
    same_primitive: bool = False,
    flat: bool = False,
    nthread: int | None = None,
    buffers: BufferSizes | None = None,
    max_overflow_retries: int = 5,
) -> Rollouts:
    """Run `episodes` primitive episodes for every body; return per-body labels and final states.

    slots: bodies per population model (default min(len(bodies), 30)); bodies are run in batches
    of that many, each batch in a model of the same padded sizes. terrains: per-body height maps
    (default: one sampled per body from `rng`). labels: per-body (episodes, num_joints) labels to
    use instead of random ones (tests, parity). reset_noise: add the task environments'
    N(0, rollout.reset_noise^2) to hinge qpos and qvel (off: primitive episodes start at
    rest, as in the release). same_primitive: one label per episode for every
    joint (ablation). flat: ground plane instead of terrain. buffers: mjwarp's initial per-world
    contact/constraint capacities (default sized from the model); on overflow they double and the
    batch re-runs, up to max_overflow_retries times, then PhysicsOverflowError. The terrain's
    form (the release's box columns, or a height field) is the scenario's ``terrain.form``.
    """
    if episodes < 1:
        raise ValueError(f"episodes: {episodes} is out of range [1, 1000000]")
    if not bodies:
        raise ValueError("bodies: need at least one body")
    backend, dev = resolve_backend(backend, device)
    slots = min(len(bodies), MAX_SLOTS) if slots is None else slots
    if not 1 <= slots <= MAX_SLOTS:
        raise ValueError(f"slots: {slots} is out of range [1, {MAX_SLOTS}]")
    if terrains is None:
        terrains = [None if flat else sample_terrain(sc, rng) for _ in bodies]
    out = Rollouts([], [], [], backend=backend, device=dev)
    if backend == "native":
        from mujoco import rollout as mj_rollout

        pool = mj_rollout.Rollout(nthread=nthread or usable_cores())  # one thread pool per call
        try:
            return _collect_native(
                bodies, sc, episodes, rng, out, pool, terrains, labels, reset_noise, same_primitive, flat
            )
        finally:
            pool.close()
    return _collect_mjwarp(
        bodies,
        sc,
        episodes,
        rng,
        out,
        dev,
        slots,
        terrains,
        labels,
        reset_noise,
        same_primitive,
        flat,
        buffers,
        max_overflow_retries,
    )


def _collect_native(
    bodies, sc, episodes, rng, out, pool, terrains, labels, reset_noise, same_primitive, flat
) -> Rollouts:
    """Each body in its own unpadded model: the episodes MuJoCo gives for that body's MJCF."""
    for b, body in enumerate(bodies):
        t0 = time.perf_counter()
        pm = build_population([body], sc, slots=1, terrains=[terrains[b]], flat=flat or terrains[b] is None, pad=False)
        out.setup_seconds += time.perf_counter() - t0
        out.add_phase("build", time.perf_counter() - t0)
        given = [labels[b]] if labels is not None else None
        lab = labels_for_batch(pm, episodes, rng, given, same_primitive)
        init_qpos, init_qvel = initial_state(pm, episodes, rng if reset_noise else None)
        states, valid, lab = _run_native(pm, lab, init_qpos, init_qvel, out, pool=pool)
        _append(out, pm, [body], lab, states, valid, episodes)
        out.batches += 1
    return out


def _append(out: Rollouts, pm: PopulationModel, batch, lab, states, valid, episodes: int) -> None:
    sc = pm.scenario
    for s, body in enumerate(batch):
        ja = pm.joint_actuator[s, : body.num_joints]
        out.labels.append(lab[:, ja].astype(np.int64))
        k = body.num_nodes if sc.rollout.state == "bodies" else states.shape[2]
        out.states.append(states[:, s, :k])
        out.valid.append(valid[:, s])
        out.body_steps += episodes * sc.rollout.steps


def _collect_mjwarp(
    bodies,
    sc,
    episodes,
    rng,
    out,
    dev,
    slots,
    terrains,
    labels,
    reset_noise,
    same_primitive,
    flat,
    buffers,
    max_overflow_retries,
) -> Rollouts:
    """mjwarp: batches of `slots` bodies (fewer where the terrain's columns would make a model too
    large: `scene.slots_per_model`), each batch one padded population model of the same sizes."""
    slots = slots_per_model(sc, slots)
    for lo in range(0, len(bodies), slots):
        batch = bodies[lo : lo + slots]
        t0 = time.perf_counter()
        pm = build_population(batch, sc, slots=slots, terrains=terrains[lo : lo + slots], flat=flat)
        out.setup_seconds += time.perf_counter() - t0
        out.add_phase("build", time.perf_counter() - t0)
        given = labels[lo : lo + slots] if labels is not None else None
        # labels are drawn on the device unless given
        lab = None if given is None else labels_for_batch(pm, episodes, rng, given, same_primitive)
        seed = int(rng.integers(0, 2**31 - 1))
        init_qpos, init_qvel = initial_state(pm, episodes, rng if reset_noise else None)
        states, valid, lab = _run_mjwarp(
            pm,
            lab,
            init_qpos,
            init_qvel,
            out,
            device=dev,
            seed=seed,
            same_primitive=same_primitive,
            buffers=buffers,
            max_retries=max_overflow_retries,
        )
        _append(out, pm, batch, lab, states, valid, episodes)
        out.batches += 1
    return out


# ---- shared pieces -------------------------------------------------------------------------
def labels_for_batch(pm: PopulationModel, episodes, rng, given, same_primitive) -> np.ndarray:
    """(episodes, nu) int32 labels, `given` per slot or uniform from `rng`; padded actuators get -1."""
    from .kernels import NUM_PRIMITIVES, PAD_LABEL

    nu = pm.model.nu
    lab = np.full((episodes, nu), PAD_LABEL, dtype=np.int32)
    for s, body in enumerate(pm.bodies):
        if body is None:
            continue
        ja = pm.joint_actuator[s, : body.num_joints]
        if given is not None:
            g = np.asarray(given[s])
            if g.shape != (episodes, body.num_joints):
                raise ValueError(f"labels[{s}]: expected shape {(episodes, body.num_joints)}, got {g.shape}")
            lab[:, ja] = g
        elif same_primitive:
            lab[:, ja] = rng.integers(0, NUM_PRIMITIVES, size=(episodes, 1))
        else:
            lab[:, ja] = rng.integers(0, NUM_PRIMITIVES, size=(episodes, body.num_joints))
    return lab


def initial_state(pm: PopulationModel, episodes: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) per episode: the model's rest pose, plus reset noise when `rng` is given."""
    m = pm.model
    qpos = np.tile(m.qpos0, (episodes, 1))
    qvel = np.zeros((episodes, m.nv))
    std = pm.scenario.rollout.reset_noise
    if rng is not None and std > 0:
        qpos[:, pm.noise_qpos_adr] += rng.normal(0.0, std, size=(episodes, len(pm.noise_qpos_adr)))
        qvel[:, pm.noise_dof_adr] += rng.normal(0.0, std, size=(episodes, len(pm.noise_dof_adr)))
    return qpos, qvel


def gather_ids(pm: PopulationModel) -> np.ndarray:
    """(slots, K) body ids whose positions form the final state."""
    return pm.box_body if pm.scenario.rollout.state == "boxes" else pm.limb_body


def slot_flags(pm: PopulationModel, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """(episodes, slots) True where the slot's state is finite and bounded."""
    bad_q = ~np.isfinite(qpos) | (np.abs(qpos) > UNSTABLE_THRESHOLD)
    bad_v = ~np.isfinite(qvel) | (np.abs(qvel) > UNSTABLE_THRESHOLD)
    ok = np.ones((qpos.shape[0], pm.slots), dtype=bool)
    for s in range(pm.slots):
        ok[:, s] = ~(bad_q[:, pm.qpos_slot == s].any(1) | bad_v[:, pm.dof_slot == s].any(1))
    return ok


def mask_states(pm: PopulationModel, states: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Relative to slot origins; invalid entries zeroed so nothing non-finite leaves this module."""
    states = states - pm.slot_origin[None, :, None, :]
    states[~valid] = 0.0
    return states.astype(np.float64)  # native's float64 kept: positions to 1e-6 m and finer


# ---- native backend ------------------------------------------------------------------------
_CHUNK = 64  # episodes per C rollout call: bounds the (chunk, steps, nstate) trajectory buffer


def native_trajectories(pm: PopulationModel, labels, qpos0, qvel0, pool, datas=None, scratch=None) -> np.ndarray:
    """Step episodes of a population with MuJoCo's C rollout and the precomputed primitive controls.

    labels (E, nu) int (-1 on padded actuators), qpos0 (E, nq), qvel0 (E, nv) -> (E, steps, nstate)
    ``mjSTATE_FULLPHYSICS`` states after each of the episode's `rollout.steps` steps (time, qpos,
    qvel, ...). Every episode starts from a reset `MjData` (zero warm start), as a fresh
    simulation of the body would. The native backend keeps the last state;
    `tame_warp.trajectory` keeps them all.
    """
    from .kernels import primitive_controls_np

    m = pm.model
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    if datas is None:
        datas = [mujoco.MjData(m) for _ in range(max(1, pool.nthread))]
    if scratch is None:
        scratch = mujoco.MjData(m)
    E = labels.shape[0]
    init = np.zeros((E, mujoco.mj_stateSize(m, spec)))
    for e in range(E):
        mujoco.mj_resetData(m, scratch)
        scratch.qpos[:] = qpos0[e]
        scratch.qvel[:] = qvel0[e]
        mujoco.mj_getState(m, scratch, init[e], spec)
    sc = pm.scenario
    ctrl = primitive_controls_np(labels, sc.rollout.steps, sc.rollout.primitive, pm.actuator_active)
    traj, _ = pool.rollout([m] * E, datas, init, ctrl, initial_warmstart=np.zeros((E, m.nv)))
    return traj


def _run_native(pm: PopulationModel, labels, qpos0, qvel0, rec: Rollouts, *, pool):
    m = pm.model
    steps = pm.scenario.rollout.steps
    nthread = max(1, pool.nthread)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    ids = gather_ids(pm)
    E = labels.shape[0]
    states = np.zeros((E, pm.slots, ids.shape[1], 3))
    valid = np.zeros((E, pm.slots), dtype=bool)
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    scratch = mujoco.MjData(m)
    t0 = time.perf_counter()
    for lo in range(0, E, _CHUNK):
        hi = min(E, lo + _CHUNK)
        traj = native_trajectories(pm, labels[lo:hi], qpos0[lo:hi], qvel0[lo:hi], pool, datas, scratch)
        final = traj[:, -1]
        for k, e in enumerate(range(lo, hi)):
            mujoco.mj_setState(m, scratch, final[k], spec)
            mujoco.mj_kinematics(m, scratch)
            states[e] = scratch.xpos[ids]
        qpos = final[:, 1 : 1 + m.nq]
        qvel = final[:, 1 + m.nq : 1 + m.nq + m.nv]
        ok = slot_flags(pm, qpos, qvel)
        # MuJoCo resets a world whose accelerations blow up (time jumps back to 0): the episode
        # is corrupt (each body has a world of its own here, so only that body's episode is lost)
        ok[~np.isclose(final[:, 0], steps * m.opt.timestep)] = False
        valid[lo:hi] = ok
    rec.sim_seconds += time.perf_counter() - t0
    rec.add_phase("step", time.perf_counter() - t0)
    for d in datas:
        full = (
            d.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number
            + d.warning[mujoco.mjtWarning.mjWARN_CNSTRFULL].number
        )
        if full:
            raise PhysicsOverflowError(
                "native backend: MuJoCo's contact/constraint arena overflowed; raise the model's memory (spec.memory)"
            )
    return mask_states(pm, states, valid), valid, labels


# ---- mjwarp backend ------------------------------------------------------------------------
def _run_mjwarp(
    pm: PopulationModel, labels, qpos0, qvel0, rec: Rollouts, *, device, seed, same_primitive, buffers, max_retries
):
    """All episodes of one population model as `WarpSim` worlds: labels on the device unless
    given, the episode replayed from a captured graph; a hard overflow doubles the buffers and
    re-runs the whole batch from its start (same labels), up to max_retries times."""
    from . import kernels as K

    wp = init_warp()
    sc = pm.scenario
    m = pm.model
    steps = sc.rollout.steps
    E = qpos0.shape[0]
    ids = gather_ids(pm)
    t0 = time.perf_counter()
    sim = WarpSim(m, E, buffers or BufferSizes.for_model(pm), device)
    for name, seconds in sim.timings.items():
        rec.add_phase(name, seconds)
    t_capture = time.perf_counter()
    with sim.scope():
        active = wp.array(pm.actuator_active, dtype=wp.float32)
        if labels is None:
            lab = wp.empty((E, m.nu), dtype=wp.int32)
            K.draw_labels(lab, active, seed, same_for_all_joints=same_primitive)
        else:
            lab = wp.array(labels, dtype=wp.int32)
        qslot = wp.array(pm.qpos_slot, dtype=wp.int32)
        dslot = wp.array(pm.dof_slot, dtype=wp.int32)
        flags = wp.zeros((E, pm.slots), dtype=wp.int32)
        t = wp.zeros(1, dtype=wp.int32)
        body_ids = wp.array(ids.reshape(-1).astype(np.int32), dtype=wp.int32)
        start_qpos = wp.array(qpos0.astype(np.float32))
        start_qvel = wp.array(qvel0.astype(np.float32))

    def episode_step(n):
        for _ in range(n):
            K.primitive_ctrl(lab, active, t, sc.rollout.primitive, sim.data.ctrl)
            sim.step()
            K.advance_step(t)
            K.flag_unstable(sim.data.qpos, sim.data.qvel, qslot, dslot, flags, UNSTABLE_THRESHOLD)

    chunk = graph_chunk(steps)

    def episode():
        episode_step(chunk)

    def warm_up():
        # one uncaptured step compiles/loads every kernel of the episode, then the data is
        # reset to the episode's start
        episode_step(1)
        sim.reset()
        wp.copy(sim.data.qpos, start_qpos)
        wp.copy(sim.data.qvel, start_qvel)
        t.zero_()
        flags.zero_()

    while True:
        rec.graph_captured = sim.capture(episode, warm_up=warm_up)
        rec.setup_seconds += time.perf_counter() - t0
        rec.add_phase("capture", time.perf_counter() - t_capture)
        t1 = time.perf_counter()
        for _ in range(steps // chunk):
            sim.launch(episode)
        with sim.scope():
            wp.synchronize_device(sim.device)
            t2 = time.perf_counter()
            sim.kinematics()
            out = K.gather_body_xyz(sim.data.xpos, body_ids)
            wp.synchronize_device(sim.device)
        rec.sim_seconds += time.perf_counter() - t1
        rec.add_phase("step", t2 - t1)
        overflow = sim.overflow()
        rec.solver_warnings += overflow.solver_limited
        if not overflow.hard:
            states = out.numpy().reshape(E, pm.slots, ids.shape[1], 3).astype(np.float64)
            valid = flags.numpy() == 0
            valid &= np.isfinite(states).all(axis=(2, 3))
            result = mask_states(pm, states, valid), valid, lab.numpy()
            rec.add_phase("gather", time.perf_counter() - t2)
            return result
        t0 = time.perf_counter()
        sim.grow(max_retries, "mjwarp backend")
        rec.overflow_retries += 1
        rec.add_phase("data", time.perf_counter() - t0)
        t_capture = time.perf_counter()
