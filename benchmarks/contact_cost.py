"""What contacts cost the evaluation's physics: mujoco_warp steps of the reacher and the cheetah
(flat ground, one captured graph, fixed random controls), with contacts and with MuJoCo's
contact flag disabled.

    python benchmarks/contact_cost.py [--device cpu] [--envs 64] [--steps 300]

Why: the corrected arms (SPEC 2, a welded base that links fold back onto) evaluate slower than
the arms without a base did; this separates the contacts' share from the rest of the step. Both
rows of a body step the same controls. Prints a markdown table and the reacher's contacts by
geom pair (plain MuJoCo).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import mujoco
import numpy as np

from tame_warp.experiment import provenance_line
from tame_warp.morphology.predefined import cheetah, reacher
from tame_warp.scenarios import load_scenario
from tame_warp.scene import body_model
from tame_warp.sim import BufferSizes, WarpSim, init_warp


def world_steps_per_s(sim: WarpSim, ctrl: np.ndarray, steps: int) -> float:
    wp = sim.wp
    with sim.scope():
        wp.copy(sim.data.ctrl, wp.array(ctrl, dtype=float))
    sim.capture(sim.step, warm_up=sim.step)
    for _ in range(20):
        sim.launch(sim.step)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.launch(sim.step)
    wp.synchronize()
    return sim.nworld * steps / (time.perf_counter() - t0)


def native_contact_pairs(model: mujoco.MjModel, worlds: int, steps: int, rng: np.random.Generator) -> Counter:
    """Contacts by geom-name pair after `steps` plain-MuJoCo steps of `worlds` random constant controls."""
    pairs: Counter = Counter()
    name = lambda g: mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g))  # noqa: E731
    for _ in range(worlds):
        d = mujoco.MjData(model)
        d.ctrl[:] = rng.uniform(-1, 1, model.nu)
        for _ in range(steps):
            mujoco.mj_step(model, d)
        pairs.update((name(c.geom1), name(c.geom2)) for c in d.contact[: d.ncon])
    return pairs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    print(provenance_line() + "\n")
    init_warp().config.quiet = True
    print(
        f"| body | integrator | contacts | world-steps/s ({args.envs} worlds, {args.device}) | contacts in the last step |"
    )
    print("|---|---|---|---|---|")
    for name, body, scenario in [("reacher", reacher(), "reach"), ("cheetah", cheetah(), "cheetah")]:
        sc = load_scenario(scenario)
        ctrl = None
        for contacts in (True, False):
            pm = body_model(body, sc, flat=True)
            if not contacts:
                pm.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
            sim = WarpSim(pm.model, args.envs, BufferSizes.for_model(pm).doubled(), args.device)
            if ctrl is None:
                ctrl = np.random.default_rng(0).uniform(-1, 1, (args.envs, pm.model.nu)).astype(np.float32)
            rate = world_steps_per_s(sim, ctrl, args.steps)
            print(
                f"| {name} | {sc.physics.integrator} | {'on' if contacts else 'off'} | {rate:,.0f} | "
                f"{int(sim.data.nacon.numpy()[0])} |",
                flush=True,
            )
    pm = body_model(reacher(), load_scenario("reach"), flat=True)
    pairs = native_contact_pairs(pm.model, args.envs, 320, np.random.default_rng(1))
    print(
        f"reacher, plain MuJoCo, {args.envs} worlds after 320 steps: {sum(pairs.values())} contacts, by geom pair "
        f"({pm.model.ngeom} geoms: {', '.join(mujoco.mj_id2name(pm.model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(pm.model.ngeom))}): "
        f"{dict(pairs.most_common())}"
    )


if __name__ == "__main__":
    main()
