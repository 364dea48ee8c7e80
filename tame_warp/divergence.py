"""How far two sets of final states of the same episodes are apart, in the terms that matter to TAME.

Used to compare the backends (mjwarp vs native), the terrain forms (height field vs the
release's box columns) and the physics' own chaos (the same bodies started 1e-7 apart); see
docs/rollouts.md. All inputs are one body's final states, (episodes, K, 3), of the same labels.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .morphology import Morphology
from .rollout import Rollouts, collect
from .scenarios import Scenario

OVERFLOW_RETRIES = 5  # step_agreement doubles mujoco_warp's buffers this often, as a rollout does
FLOAT32_CHAOS_START = 1e-6  # SPEC 9: mjwarp's own chaos, episodes started 1e-6 apart (float32 scale)
CHAOS_START = 1e-7  # chaos: hinge qpos and qvel of the start pose perturbed by N(0, (1e-7)^2)
MOTION_FLOOR = 1e-3  # m: a body (or box) that moves less than this is compared on this scale


def motion_scale(states: np.ndarray) -> float:
    """Mean |deviation| of the coordinates from their mean over episodes (how far episodes spread)."""
    return float(np.mean(np.abs(states - states.mean(0))))


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """Mean |a - b| over coordinates, relative to `motion_scale(a)`, at least MOTION_FLOOR (push:
    boxes the arm never reaches only settle by micrometres, which is no scale to divide by)."""
    return float(np.mean(np.abs(a - b)) / max(motion_scale(a), MOTION_FLOOR))


def close_pairs(states: np.ndarray, noise: float) -> np.ndarray:
    """(E, E) bool: episodes whose final states are closer than the classifier's state noise
    (RMS over coordinates below `noise`): the pairs q_phi cannot tell apart."""
    flat = states.reshape(states.shape[0], -1).astype(np.float64)
    d2 = ((flat[:, None, :] - flat[None, :, :]) ** 2).mean(-1)
    return d2 < noise * noise


def view_changed(a: np.ndarray, b: np.ndarray, noise: float) -> bool:
    """Does the classifier see a different body: do other episode pairs end close together?"""
    return bool((close_pairs(a, noise) != close_pairs(b, noise)).any())


@dataclass
class Comparison:
    """Per body: relative error and whether the classifier's view changed, for one pair of runs."""

    errors: np.ndarray  # (bodies,)
    view_changes: np.ndarray  # (bodies,) bool

    def summary(self) -> dict[str, float]:
        e = self.errors
        return {
            "bodies": int(e.size),
            "median": float(np.median(e)),
            "p90": float(np.percentile(e, 90)),
            "max": float(e.max()),
            "view_changed": float(self.view_changes.mean()),
        }


def compare(ref: Rollouts, other: Rollouts, sc: Scenario, valid_only: bool = True) -> Comparison:
    """Compare two rollouts of the same bodies and labels, body by body (invalid episodes dropped)."""
    errs, views = [], []
    for a, b, va, vb in zip(ref.states, other.states, ref.valid, other.valid):
        keep = va & vb if valid_only else np.ones(len(va), dtype=bool)
        if keep.sum() < 2:
            continue
        errs.append(relative_error(a[keep], b[keep]))
        views.append(view_changed(a[keep], b[keep], sc.rollout.state_noise))
    return Comparison(np.array(errs), np.array(views, dtype=bool))


def chaos_rollouts(
    bodies: list[Morphology],
    sc: Scenario,
    labels,
    terrains,
    seed: int = 0,
    backend: str = "native",
    start: float = CHAOS_START,
    **kw,
) -> Rollouts:
    """Rollouts of the same episodes started `start` apart (hinge qpos and qvel) on `backend`:
    native's chaos is the float64 physics' own; mjwarp's also carries float32's rounding, which
    decorrelates between the two runs once their states differ by an ulp (docs/rollouts.md).
    SPEC 9's parity compares with mjwarp's chaos at float32 scale, `FLOAT32_CHAOS_START`."""
    perturbed = dataclasses.replace(sc, rollout=dataclasses.replace(sc.rollout, reset_noise=start))
    return collect(
        bodies,
        perturbed,
        labels[0].shape[0],
        np.random.default_rng(seed),
        backend=backend,
        labels=labels,
        terrains=terrains,
        reset_noise=True,
        **kw,
    )


@dataclass
class StepAgreement:
    """One step of both engines from the same states: how far the stepped states are apart."""

    dqpos: np.ndarray  # (states,) max |qpos difference| after one step
    dqvel: np.ndarray  # (states,) max |qvel difference| after one step
    missing_contacts: np.ndarray  # (states,) per geom pair, |difference| of the penetrating contact counts
    crossing: np.ndarray  # (states,) bool: two capsules' centre lines meet (native contact depth = r1 + r2)
    # (states,) per geom pair, |difference| of the counts of contacts at most PENETRATION deep: a
    # contact being born, which float32 rounding makes one step earlier or later than float64
    births: np.ndarray = None  # type: ignore[assignment]

    @property
    def clean(self) -> np.ndarray:
        """(states,) bool: both engines have the same contacts and no centre lines meet."""
        births = np.zeros_like(self.missing_contacts) if self.births is None else self.births
        return ~self.crossing & (self.missing_contacts == 0) & (births == 0)

    def summary(self) -> dict[str, float]:
        return {
            "states": int(self.dqvel.size),
            "dqpos_max": float(self.dqpos.max()),
            "dqvel_median": float(np.median(self.dqvel)),
            "dqvel_p90": float(np.percentile(self.dqvel, 90)),
            "dqvel_max": float(self.dqvel.max()),
            "states_with_missing_contacts": int(np.count_nonzero(self.missing_contacts)),
            "states_with_contact_births": int(np.count_nonzero(self.births)) if self.births is not None else 0,
            "states_with_crossing": int(np.count_nonzero(self.crossing)),
        }


PENETRATION = 1e-5  # m: contacts shallower than this may exist in one engine only (float32 rounding)
CROSSING = 1e-3  # m: a capsule pair this close to depth r1 + r2 has (nearly) meeting centre lines


def _penetrating(geoms: list, dists: list, shallow: bool = False) -> dict[tuple[int, int], int]:
    """Number of contacts deeper than PENETRATION per geom pair (a pair may have several); with
    `shallow`, of those at most PENETRATION deep instead."""
    counts: dict[tuple[int, int], int] = {}
    for g, x in zip(geoms, dists):
        if (x >= -PENETRATION) if shallow else (x < -PENETRATION):
            pair = tuple(sorted(g))
            counts[pair] = counts.get(pair, 0) + 1
    return counts


def _count_difference(a: dict, b: dict) -> int:
    return sum(abs(a.get(k, 0) - b.get(k, 0)) for k in a.keys() | b.keys())


def step_agreement(
    body: Morphology,
    sc: Scenario,
    labels: np.ndarray,
    terrain: np.ndarray | None = None,
    every: int = 25,
    device: str = "cpu",
) -> StepAgreement:
    """Step native and mjwarp once from the same states (the native episode's states every `every`
    steps, warm start zeroed in both) and compare the results.

    A float32 engine stepping the same physics lands within float32 rounding of the float64 one
    from every state; the final states of whole episodes are then apart only by that rounding
    amplified by the body's chaos. A different physics (a wrong contact normal, gear or limit)
    shows here as a large one-step difference or as penetrating contacts only one engine makes.
    labels: (episodes, num_joints) primitive labels of the native episodes the states come from.
    """
    import mujoco
    from mujoco import rollout as mj_rollout

    from . import scene
    from .kernels import primitive_controls_np
    from .rollout import native_trajectories
    from .sim import BufferSizes, WarpSim

    pm = scene.body_model(body, sc, terrain=terrain, flat=terrain is None)
    m = pm.model
    full = np.full((labels.shape[0], m.nu), -1, dtype=np.int64)
    full[:, : labels.shape[1]] = labels
    zeros = np.zeros((labels.shape[0], m.nv))
    pool = mj_rollout.Rollout(nthread=1)
    try:
        traj = native_trajectories(pm, full, np.tile(m.qpos0, (labels.shape[0], 1)), zeros, pool)
    finally:
        pool.close()
    steps = sc.rollout.steps
    ctrl = primitive_controls_np(full, steps, sc.rollout.primitive, pm.actuator_active)
    picks = [(e, s) for e in range(labels.shape[0]) for s in range(every, steps, every)]
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = mujoco.MjData(m)
    n = len(picks)
    qpos0, qvel0 = np.zeros((n, m.nq)), np.zeros((n, m.nv))
    ctrl0 = np.zeros((n, m.nu))
    qpos1, qvel1 = np.zeros_like(qpos0), np.zeros_like(qvel0)
    native_contacts, native_shallow = [], []
    crossing = np.zeros(n, dtype=bool)
    capsule = m.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE
    for i, (e, s) in enumerate(picks):
        mujoco.mj_resetData(m, d)
        mujoco.mj_setState(m, d, traj[e, s - 1], spec)  # the state after step s
        qpos0[i], qvel0[i], ctrl0[i] = d.qpos, d.qvel, ctrl[e, s]
        d.ctrl[:] = ctrl[e, s]
        d.qacc_warmstart[:] = 0
        mujoco.mj_step(m, d)
        qpos1[i], qvel1[i] = d.qpos, d.qvel
        native_contacts.append(_penetrating(d.contact.geom[: d.ncon].tolist(), d.contact.dist[: d.ncon].tolist()))
        native_shallow.append(_penetrating(d.contact.geom[: d.ncon].tolist(), d.contact.dist[: d.ncon].tolist(), True))
        for (g1, g2), x in zip(d.contact.geom[: d.ncon], d.contact.dist[: d.ncon]):
            # the closest-point normal of meeting centre lines is undefined: C takes the axes' cross
            # product, unpatched mujoco_warp did not (tame_warp.mjwarp_fixes; docs/rollouts.md)
            if capsule[g1] and capsule[g2] and x < -(m.geom_size[g1, 0] + m.geom_size[g2, 0]) + CROSSING:
                crossing[i] = True
    sizes = BufferSizes.for_model(pm)
    for _ in range(OVERFLOW_RETRIES + 1):  # a state on many columns may need more contacts: grow, step again
        sim = WarpSim(m, n, sizes, device)
        wp = sim.wp
        with sim.scope():
            wp.copy(sim.data.qpos, wp.array(qpos0.astype(np.float32)))
            wp.copy(sim.data.qvel, wp.array(qvel0.astype(np.float32)))
            wp.copy(sim.data.ctrl, wp.array(ctrl0.astype(np.float32)))
            sim.data.qacc_warmstart.zero_()
            sim.step()
            wq, wv = sim.data.qpos.numpy(), sim.data.qvel.numpy()
            nc = int(sim.data.nacon.numpy()[0])
            geom = sim.data.contact.geom.numpy()[:nc]
            dist = sim.data.contact.dist.numpy()[:nc]
            world = sim.data.contact.worldid.numpy()[:nc]
        if not sim.overflow().hard:
            break
        sizes = sizes.doubled()
    else:
        raise RuntimeError(f"step_agreement: mujoco_warp's contact buffers overflowed {OVERFLOW_RETRIES} times")
    missing = np.zeros(n, dtype=np.int64)
    births = np.zeros(n, dtype=np.int64)
    for i, (a, a_shallow) in enumerate(zip(native_contacts, native_shallow)):
        mine = world == i
        g, x = geom[mine].tolist(), dist[mine].tolist()
        missing[i] = _count_difference(a, _penetrating(g, x))
        births[i] = _count_difference(a_shallow, _penetrating(g, x, True))
    return StepAgreement(np.abs(wq - qpos1).max(1), np.abs(wv - qvel1).max(1), missing, crossing, births)
