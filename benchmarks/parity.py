"""Backend parity measured over sampled bodies: mjwarp (Warp CPU device) vs native, next to chaos.

    python benchmarks/parity.py [--bodies 200] [--episodes 8] [--seed 0] [--out FILE.json]

Per scenario (2d, 3d, reach, push): sample bodies (and their terrains), draw labels, and roll
the same episodes out three times: native (float64 MuJoCo C, each body in its own model),
mjwarp on the Warp CPU device (float32, 24 bodies per padded model), and native again started
1e-7 apart (hinge qpos and qvel: the physics' own chaos). Reports the distribution over bodies
(median, p90, max) of the final-state error relative to motion (`tame_warp.divergence`) and the
fraction of bodies whose classifier view changes, for mjwarp vs native and for chaos, and how
many bodies diverge more under mjwarp than 2x their own chaos (plus a floor of 1e-4 for bodies
that barely move chaotically, float32's own rounding over an episode).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.divergence import chaos_rollouts, compare
from tame_warp.rollout import collect
from tame_warp.scenarios import load_scenario

FLOOR = 1e-4  # relative error float32 stepping reaches on bodies with no chaos to speak of
FACTOR = 2.0


def measure(name: str, n: int, episodes: int, seed: int, overrides=()) -> dict:
    sc = load_scenario(name, list(overrides))
    rng = np.random.default_rng(seed)
    bodies = [M.sample(sc, rng) for _ in range(n)]
    terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
    labels = [rng.integers(0, 4, size=(episodes, b.num_joints)) for b in bodies]
    t0 = time.perf_counter()
    native = collect(bodies, sc, episodes, np.random.default_rng(1), backend="native", labels=labels,
                     terrains=terrains)
    t1 = time.perf_counter()
    warp = collect(bodies, sc, episodes, np.random.default_rng(1), backend="mjwarp", device="cpu", labels=labels,
                   terrains=terrains, slots=24)
    t2 = time.perf_counter()
    chaos = chaos_rollouts(bodies, sc, labels, terrains)
    backends, own = compare(native, warp, sc), compare(native, chaos, sc)
    worse = backends.errors > np.maximum(FACTOR * own.errors, FLOOR)
    return {
        "scenario": name, "overrides": list(overrides), "bodies": n, "episodes": episodes,
        "native_seconds": round(t1 - t0, 1), "mjwarp_seconds": round(t2 - t1, 1),
        "invalid_episodes": {"native": native.n_invalid, "mjwarp": warp.n_invalid},
        "mjwarp_vs_native": backends.summary(), "chaos": own.summary(),
        "bodies_beyond_chaos": int(worse.sum()),
        "worst": [int(i) for i in np.argsort(backends.errors / np.maximum(own.errors, FLOOR))[::-1][:5]],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bodies", type=int, default=200)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", default="2d,3d,reach,push")
    ap.add_argument("--flat", action="store_true", help="terrain.kind=none for the locomotion scenarios")
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = []
    for name in a.scenarios.split(","):
        over = ["terrain.kind=none"] if a.flat and name in ("2d", "3d", "cheetah") else []
        row = measure(name, a.bodies, a.episodes, a.seed, over)
        print(json.dumps(row), flush=True)
        rows.append(row)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
