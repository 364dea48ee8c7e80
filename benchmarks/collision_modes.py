"""Bodies kept apart by contype/conaffinity bits vs explicit <pair>s: which is faster.

    python benchmarks/collision_modes.py [--episodes 32] [--mjwarp-device cpu] [--skip-mjwarp]

Same 24 random 2d bodies over terrain, same controls; the native C rollout on the whole
population in one world (and one body per world), and mujoco_warp with nworld = episodes.
Also prints how far the two modes' final positions are apart (they should be the same physics).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.kernels import primitive_controls_np
from tame_warp.scenarios import load_scenario

SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def native(pms, labels, steps, primitive, pool):
    finals = []
    t0 = time.perf_counter()
    for pm, lab in zip(pms, labels):
        m = pm.model
        d = mujoco.MjData(m)
        s0 = np.zeros(mujoco.mj_stateSize(m, SPEC))
        mujoco.mj_getState(m, d, s0, SPEC)
        ctrl = primitive_controls_np(lab, steps, primitive, pm.actuator_active)
        traj, _ = pool.rollout(
            [m] * lab.shape[0], [mujoco.MjData(m) for _ in range(pool.nthread)], np.tile(s0, (lab.shape[0], 1)), ctrl
        )
        finals.append(traj[:, -1])
    return time.perf_counter() - t0, finals


def mjwarp(pm, lab, steps, primitive, device):
    import warp as wp

    from tame_warp import kernels as K
    from tame_warp.sim import BufferSizes, WarpSim, graph_chunk

    sim = WarpSim(pm.model, lab.shape[0], BufferSizes.for_model(pm), device)
    with sim.scope():
        labw = wp.array(lab, dtype=wp.int32)
        act = wp.array(pm.actuator_active, dtype=wp.float32)
        t = wp.zeros(1, dtype=wp.int32)
    chunk = graph_chunk(steps)

    def run(n):
        for _ in range(n):
            K.primitive_ctrl(labw, act, t, primitive, sim.data.ctrl)
            sim.step()
            K.advance_step(t)

    def warm_up():
        run(1)
        sim.reset()
        t.zero_()

    sim.capture(lambda: run(chunk), warm_up=warm_up)
    t0 = time.perf_counter()
    for _ in range(steps // chunk):
        sim.launch(lambda: run(chunk))
    sim.wp.synchronize_device(sim.device)
    return time.perf_counter() - t0, sim.overflow().hard_bits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--mjwarp-device", default="cpu")
    ap.add_argument("--skip-mjwarp", action="store_true")
    a = ap.parse_args()
    sc = load_scenario("2d", ["terrain.form=hfield"])  # explicit pairs need the height field
    rng = np.random.default_rng(0)
    bodies = [M.sample(sc, rng) for _ in range(24)]
    terr = [scene.sample_terrain(sc, rng) for _ in bodies]
    steps, E = sc.rollout.steps, a.episodes
    work = 24 * E * steps
    pool = mj_rollout.Rollout(nthread=2)
    res = {}
    for mode in ("bits", "pairs"):
        rng = np.random.default_rng(1)  # the same labels for both modes
        pop = scene.build_population(bodies, sc, terrains=terr, collision=mode)
        lab = np.where(pop.actuator_active[None] > 0, rng.integers(0, 4, (E, pop.model.nu)), -1)
        dt, fin = native([pop], [lab], steps, sc.rollout.primitive, pool)
        res[mode] = fin[0]
        print(f"native, 24 bodies in one world, {mode}: {work / dt:,.0f} body-steps/s (npair {pop.model.npair})")
        solo = [scene.build_population([b], sc, slots=1, terrains=[tr], collision=mode) for b, tr in zip(bodies, terr)]
        labs = [np.where(p.actuator_active[None] > 0, rng.integers(0, 4, (E, p.model.nu)), -1) for p in solo]
        dt, _ = native(solo, labs, steps, sc.rollout.primitive, pool)
        print(f"native, one body per world, {mode}: {work / dt:,.0f} body-steps/s")
        if not a.skip_mjwarp:
            dt, ovf = mjwarp(pop, lab.astype(np.int32), steps, sc.rollout.primitive, a.mjwarp_device)
            print(f"mjwarp on {a.mjwarp_device}, {mode}: {work / dt:,.0f} body-steps/s (hard overflow bits {ovf})")
    m = scene.build_population(bodies, sc, terrains=terr).model
    q = slice(1, 1 + m.nq)
    diff = np.abs(res["bits"][:, q] - res["pairs"][:, q])
    print(
        f"final qpos bits vs pairs (native, same controls): median |diff| {np.median(diff):.2e}, max {diff.max():.2e}"
    )
    pool.close()


if __name__ == "__main__":
    main()
