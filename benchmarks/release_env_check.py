"""Is our evaluation env the release's, for the same body? The same open-loop actions through the
release's XVel env physics (dm_control, MuJoCo C 3.1.1, in its venv) and through ours: the body's
MJCF in MuJoCo C (our mujoco) and `BodyVecEnv` (mujoco_warp on Warp's CPU device, its reward
kernel), from the exact rest pose (reset noise off on both sides).

    PYTHONPATH=. python benchmarks/release_env_check.py --release-python <release venv>/bin/python [--steps 300] \
        [--out benchmarks/results/epyc_eval_scale_env_check.json]

Actions: ctrl_j(t) = cos(2 pi t / 30 + j pi / 3) on the cheetah's 6 joints. Written: the per-step
forward reward (clip of the root subtree's x velocity) of each, its largest difference over the
first 50/100/200 steps and the sums, and the largest qpos difference of our MuJoCo C model.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

RELEASE_SIDE = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    import optimal_agents.morphology as om
    from dm_control import mjcf
    steps = int(sys.argv[1])
    phys = mjcf.Physics.from_mjcf_model(om.cheetah(mutation_kwargs={}).construct())
    q, v = [], []
    for t in range(steps):
        phys.set_control(np.cos(2 * np.pi * t / 30 + np.arange(phys.model.nu) * np.pi / 3))
        phys.step()
        q.append(phys.data.qpos.tolist())
        v.append(float(phys.named.data.sensordata["velocity"][0]))
    print(json.dumps({"qpos": q, "vx": v}))
    """
)


def actions(t: int, nu: int) -> np.ndarray:
    return np.cos(2 * np.pi * t / 30 + np.arange(nu) * np.pi / 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--release-python", required=True)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()

    p = subprocess.run(
        [a.release_python, "-c", RELEASE_SIDE, str(a.steps)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "MUJOCO_GL": "disable"},
    )
    rel = json.loads(p.stdout.strip().splitlines()[-1])
    rel_r = np.clip(np.array(rel["vx"]), -10, 10)

    import mujoco
    import torch

    from tame_warp import experiment
    from tame_warp.evaluate import tasks as T
    from tame_warp.evaluate.env import BodyVecEnv
    from tame_warp.morphology.predefined import cheetah_release
    from tame_warp.scenarios import load_scenario
    from tame_warp.scene import body_model

    sc = load_scenario("cheetah")
    pm = body_model(cheetah_release(), sc)
    m, d = pm.model, mujoco.MjData(pm.model)
    root = int(pm.limb_body[0][0])
    c_q, c_r = [], []
    for t in range(a.steps):
        d.ctrl[:] = actions(t, m.nu)
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        c_q.append(d.qpos.copy())
        c_r.append(float(np.clip(d.subtree_linvel[root][0], -10, 10)))

    quiet = dataclasses.replace(sc, rollout=dataclasses.replace(sc.rollout, reset_noise=0.0))
    env = BodyVecEnv(cheetah_release(), quiet, T.resolve(quiet, ["forward"]), 1, device="cpu", seed=0)
    env.reset()
    w_r = []
    for t in range(a.steps):
        _, r, _, _ = env.step(torch.tensor(actions(t, env.num_actions), dtype=torch.float32)[None])
        w_r.append(float(r[0]))
    env.close()

    c_r_a, w_r_a, rq = np.array(c_r), np.array(w_r), np.array(rel["qpos"])
    spans = [n for n in (50, 100, 200, a.steps) if n <= a.steps]
    result = {
        "body": "cheetah_release (the release's predefined cheetah, its physics)",
        "steps": a.steps,
        "actions": "ctrl_j(t) = cos(2 pi t / 30 + j pi / 3), from rest, no reset noise",
        "reward_sum": {
            "release": float(rel_r.sum()),
            "mujoco_c": float(c_r_a.sum()),
            "mujoco_warp": float(w_r_a.sum()),
        },
        "max_reward_diff": {
            f"first_{n}": {
                "mujoco_c": float(np.abs(c_r_a[:n] - rel_r[:n]).max()),
                "mujoco_warp": float(np.abs(w_r_a[:n] - rel_r[:n]).max()),
            }
            for n in spans
        },
        "max_qpos_diff_mujoco_c": {f"first_{n}": float(np.abs(np.array(c_q[:n]) - rq[:n]).max()) for n in spans},
        "versions": {"mujoco": mujoco.__version__},
        "provenance": experiment.provenance(sys.argv),
    }
    print(json.dumps(result, indent=1))
    if a.out:
        Path(a.out).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
