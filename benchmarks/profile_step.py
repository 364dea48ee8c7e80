"""Where a mjwarp population step spends its time, and what each model/solver choice buys.

    python benchmarks/profile_step.py --episodes 1024 --variants base step_only nopad tight
    python benchmarks/profile_step.py --episodes 1024 --kernels      # per-kernel GPU time of one step

The rollout's episode (primitive_ctrl -> mjw.step -> advance_step -> flag_unstable) on one random
24-body 2d population with terrain, as the mjwarp rollout backend runs it (a `tame_warp.sim.WarpSim`):
25 steps captured in one graph and replayed. Each variant changes one thing against `base` (the
rollout as shipped), on the same bodies and terrains, and reports world-steps/s and body-steps/s
(real bodies x worlds x steps / s) plus the solver's iteration count. Variants that change sizes or compile-time options
recompile some kernels; that time is reported apart, not in the rate.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field

import numpy as np

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.experiment import provenance
from tame_warp.scenarios import load_scenario
from tame_warp.sim import UNSTABLE_THRESHOLD, BufferSizes, WarpSim, init_warp, round_up


@dataclass
class Variant:
    name: str
    what: str
    pad: bool = True
    collision: str = "bits"
    buffers: str = "ours"  # ours | tight | default (mujoco_warp's own)
    ours: bool = True  # our per-step kernels (controls, step counter, stability flags)
    opt: dict = field(default_factory=dict)  # MjModel.opt fields set before put_model
    mw_opt: dict = field(default_factory=dict)  # mujoco_warp Model.opt fields set after put_model
    slots: int = 24  # bodies per model (the population's first `slots` bodies)


VARIANTS = {
    v.name: v
    for v in [
        Variant("base", "the rollout as shipped"),
        Variant("step_only", "mjw.step alone, constant controls", ours=False),
        Variant("nopad", "no parked limbs (sizes change per population)", pad=False),
        Variant("pairs", "explicit <pair>s instead of collision bits", collision="pairs"),
        Variant("tight", "contact/constraint capacities near measured use", buffers="tight"),
        Variant("default_buffers", "mujoco_warp's default capacities", buffers="default"),
        Variant("iter20", "solver iterations 20, linesearch 10", opt=dict(iterations=20, ls_iterations=10)),
        Variant("tol1e-6", "solver tolerance 1e-6", opt=dict(tolerance=1e-6)),
        Variant("cg", "CG solver instead of Newton", opt=dict(solver=1)),
        Variant("elliptic", "elliptic friction cones", opt=dict(cone=1)),
        Variant("split4", "4 bodies per model (nv 48)", slots=4),
        Variant("split6", "6 bodies per model (nv 72)", slots=6),
        Variant("split8", "8 bodies per model (nv 96: the dense Hessian path)", slots=8),
        Variant("split12", "12 bodies per model (nv 144)", slots=12),
        Variant("split8_tight", "8 bodies per model, tight buffers", slots=8, buffers="tight"),
        Variant("split8_cg", "8 bodies per model, CG", slots=8, opt=dict(solver=1)),
        Variant("iter4", "solver iterations capped at 4", opt=dict(iterations=4)),
        Variant("iter6", "solver iterations capped at 6", opt=dict(iterations=6)),
        Variant("tol1e-5", "solver tolerance 1e-5", opt=dict(tolerance=1e-5)),
        Variant("iter4_tight", "iterations 4, tight buffers", buffers="tight", opt=dict(iterations=4)),
        Variant(
            "split12_iter4_tight",
            "12 bodies per model, iterations 4, tight buffers",
            slots=12,
            buffers="tight",
            opt=dict(iterations=4),
        ),
        Variant(
            "tight_iter",
            "tight buffers + iterations 20 / linesearch 10",
            buffers="tight",
            opt=dict(iterations=20, ls_iterations=10),
        ),
    ]
}


def population(seed: int = 0):
    sc = load_scenario("2d")
    rng = np.random.default_rng(seed)
    bodies = [M.sample(sc, rng) for _ in range(24)]
    terrains = [scene.sample_terrain(sc, rng) for _ in range(24)]
    return sc, bodies, terrains


def buffers_for(pm, kind: str):
    if kind == "default":
        return None
    if kind == "tight":
        nlimb = int(pm.node_active.sum())
        ncon = round_up(max(32, nlimb))
        return BufferSizes(ncon, round_up(max(64, 3 * ncon + int(pm.joint_active.sum()))))
    return BufferSizes.for_model(pm)


def setup(v: Variant, sc, bodies, terrains, E: int, device):
    import warp as wp

    from tame_warp import kernels as K

    pm = scene.build_population(bodies[: v.slots], sc, terrains=terrains[: v.slots], pad=v.pad, collision=v.collision)
    m = pm.model
    for k, val in v.opt.items():
        setattr(m.opt, k, val)
    sizes = buffers_for(pm, v.buffers)
    sim = WarpSim(m, E, sizes, device)
    for k, val in v.mw_opt.items():
        setattr(sim.model.opt, k, val)
    with sim.scope():
        active = wp.array(pm.actuator_active, dtype=wp.float32)
        lab = wp.empty((E, m.nu), dtype=wp.int32)
        K.draw_labels(lab, active, 7, same_for_all_joints=False)
        qslot = wp.array(pm.qpos_slot, dtype=wp.int32)
        dslot = wp.array(pm.dof_slot, dtype=wp.int32)
        flags = wp.zeros((E, pm.slots), dtype=wp.int32)
        t = wp.zeros(1, dtype=wp.int32)
        if not v.ours:
            sim.data.ctrl.fill_(0.5)

    def step(n):
        for _ in range(n):
            if v.ours:
                K.primitive_ctrl(lab, active, t, sc.rollout.primitive, sim.data.ctrl)
            sim.step()
            if v.ours:
                K.advance_step(t)
                K.flag_unstable(sim.data.qpos, sim.data.qvel, qslot, dslot, flags, UNSTABLE_THRESHOLD)

    info = dict(
        nv=int(m.nv),
        nbody=int(m.nbody),
        nu=int(m.nu),
        nconmax=None if sizes is None else sizes.nconmax,
        njmax=None if sizes is None else sizes.njmax,
    )
    return pm, sim, step, info


def measure(v: Variant, sc, bodies, terrains, E: int, steps: int, device) -> dict:
    import warp as wp

    t0 = time.perf_counter()
    pm, sim, step, info = setup(v, sc, bodies, terrains, E, device)
    with sim.scope():
        step(1)  # loads / compiles every kernel of the step
        wp.synchronize_device(device)
    compile_s = time.perf_counter() - t0
    chunk = 25

    def replay():
        step(chunk)

    sim.capture(replay)
    reps = max(1, steps // chunk)
    sim.launch(replay)  # one replay to settle
    wp.synchronize_device(device)
    t1 = time.perf_counter()
    for _ in range(reps):
        sim.launch(replay)
    wp.synchronize_device(device)
    sec = time.perf_counter() - t1
    dw = sim.data
    niter = dw.solver_niter.numpy()
    ncon = dw.ncon.numpy() if hasattr(dw, "ncon") else None
    nefc = dw.nefc.numpy()
    overflow = int(np.bitwise_or.reduce(dw.overflow.numpy())) if hasattr(dw, "overflow") else 0
    real = min(v.slots, len(bodies))
    ws = E * reps * chunk / sec
    out = dict(
        variant=v.name,
        what=v.what,
        episodes=E,
        world_steps_per_s=ws,
        body_steps_per_s=ws * real,
        ms_per_step=1e3 * sec / (reps * chunk),
        compile_s=compile_s,
        solver_niter_mean=float(niter.mean()),
        solver_niter_max=int(niter.max()),
        nefc_mean=float(nefc.mean()),
        nefc_max=int(nefc.max()),
        overflow_bits=overflow,
        **info,
    )
    if ncon is not None:
        out["ncon_total_last_step"] = int(np.asarray(ncon).sum())
    return out


def kernel_breakdown(sc, bodies, terrains, E: int, device, top: int = 40, variant: str = "base") -> list[dict]:
    """GPU time per kernel name over 5 uncaptured steps of `variant` (after warm-up)."""
    import warp as wp

    pm, sim, step, info = setup(VARIANTS[variant], sc, bodies, terrains, E, device)
    with sim.scope():
        step(30)
        wp.synchronize_device(device)
        wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_GRAPH)
        n = 5
        step(n)
        results = wp.timing_end()
    agg: dict[str, list[float]] = {}
    for r in results:
        a = agg.setdefault(r.name, [0, 0.0])
        a[0] += 1
        a[1] += r.elapsed
    total = sum(a[1] for a in agg.values()) or 1.0  # no CUDA activity on the CPU device
    rows = [
        dict(kernel=k, calls_per_step=c / n, ms_per_step=e / n, share=e / total)
        for k, (c, e) in sorted(agg.items(), key=lambda kv: -kv[1][1])
    ]
    print(
        f"\nper-kernel GPU time, {variant}, {E} worlds: {total / n:.2f} ms per step in {sum(a[0] for a in agg.values()) / n:.0f} launches"
    )
    for r in rows[:top]:
        print(f"  {r['ms_per_step']:8.3f} ms {100 * r['share']:5.1f}%  x{r['calls_per_step']:5.1f}  {r['kernel']}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", nargs="+", type=int, default=[1024])
    ap.add_argument("--variants", nargs="+", default=["base"], choices=sorted(VARIANTS))
    ap.add_argument("--steps", type=int, default=350)
    ap.add_argument("--kernels", action="store_true", help="per-kernel GPU time of the last variant named")
    ap.add_argument("--device", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    wp = init_warp()

    device = a.device or ("cuda:0" if wp.is_cuda_available() else "cpu")
    sc, bodies, terrains = population()
    rows, kern = [], []
    for E in a.episodes:
        for name in a.variants:
            r = measure(VARIANTS[name], sc, bodies, terrains, E, a.steps, device)
            rows.append(r)
            print(
                f"| {name:16s} | {E:5d} | {r['world_steps_per_s']:10,.0f} | {r['body_steps_per_s']:12,.0f} | "
                f"{r['ms_per_step']:6.2f} ms | niter {r['solver_niter_mean']:.1f}/{r['solver_niter_max']} | "
                f"nv {r['nv']} nefc {r['nefc_mean']:.0f}/{r['njmax']} | compile {r['compile_s']:.0f}s | {r['what']}",
                flush=True,
            )
        if a.kernels:
            kern = kernel_breakdown(sc, bodies, terrains, E, device, variant=a.variants[-1])
    if a.json:
        with open(a.json, "w") as f:
            json.dump(
                dict(device=str(wp.get_device(device).name), rows=rows, kernels=kern, provenance=provenance()),
                f,
                indent=1,
            )


if __name__ == "__main__":
    main()
