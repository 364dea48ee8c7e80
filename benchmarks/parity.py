"""Backend parity measured over sampled bodies: mjwarp (Warp CPU device) vs native, next to chaos.

    python benchmarks/parity.py [--bodies 200] [--episodes 8] [--seed 0] [--flat] [--step] [--out FILE.json]

Per scenario (2d, 3d, reach, push): sample bodies (and their terrains), draw labels, and roll
the same episodes out three times: native (float64 MuJoCo C, each body in its own model),
mjwarp on the Warp CPU device (float32, 24 bodies per padded model), native again started
1e-7 apart (hinge qpos and qvel: the float64 physics' own chaos) and mjwarp again started 1e-7
apart (mjwarp's chaos: float32 rounding, ~1e-6 m in one contact step, decorrelates between the
two runs). Reports the distribution over bodies (median, p90, max) of the final-state error
relative to motion (`tame_warp.divergence`) and the fraction of bodies whose classifier view
changes, for mjwarp vs native and for each chaos, and how many bodies diverge more between the
backends than 2x their chaos (native's alone, and the larger of the two engines'), with a floor
of 1e-4 for bodies that barely move chaotically.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.divergence import chaos_rollouts, compare, step_agreement
from tame_warp.rollout import collect
from tame_warp.scenarios import load_scenario

FLOOR = 1e-4  # relative error float32 stepping reaches on bodies with no chaos to speak of
FACTOR = 2.0


def sample_case(name: str, n: int, episodes: int, seed: int, overrides=()):
    """The scenario, n sampled bodies, a terrain each (None without) and their episodes' labels."""
    sc = load_scenario(name, list(overrides))
    rng = np.random.default_rng(seed)
    bodies = [M.sample(sc, rng) for _ in range(n)]
    terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
    labels = [rng.integers(0, 4, size=(episodes, b.num_joints)) for b in bodies]
    return sc, bodies, terrains, labels


def measure(name: str, n: int, episodes: int, seed: int, overrides=()) -> dict:
    sc, bodies, terrains, labels = sample_case(name, n, episodes, seed, overrides)
    t0 = time.perf_counter()
    native = collect(bodies, sc, episodes, np.random.default_rng(1), backend="native", labels=labels,
                     terrains=terrains)
    t1 = time.perf_counter()
    warp = collect(bodies, sc, episodes, np.random.default_rng(1), backend="mjwarp", device="cpu", labels=labels,
                   terrains=terrains, slots=24)
    t2 = time.perf_counter()
    chaos = chaos_rollouts(bodies, sc, labels, terrains)
    t3 = time.perf_counter()
    warp_chaos = chaos_rollouts(bodies, sc, labels, terrains, backend="mjwarp", device="cpu", slots=24)
    backends, own = compare(native, warp, sc), compare(native, chaos, sc)
    own_warp = compare(warp, warp_chaos, sc)
    worse = backends.errors > np.maximum(FACTOR * own.errors, FLOOR)
    either = np.maximum(own.errors, own_warp.errors)
    worse_either = backends.errors > np.maximum(FACTOR * either, FLOOR)
    return {
        "scenario": name, "overrides": list(overrides), "bodies": n, "episodes": episodes,
        "native_seconds": round(t1 - t0, 1), "mjwarp_seconds": round(t2 - t1, 1),
        "invalid_episodes": {"native": native.n_invalid, "mjwarp": warp.n_invalid},
        "mjwarp_chaos_seconds": round(time.perf_counter() - t3, 1),
        "mjwarp_vs_native": backends.summary(), "chaos": own.summary(), "mjwarp_chaos": own_warp.summary(),
        "bodies_beyond_chaos": int(worse.sum()), "bodies_beyond_either_chaos": int(worse_either.sum()),
        "worst": [int(i) for i in np.argsort(backends.errors / np.maximum(own.errors, FLOOR))[::-1][:5]],
        "worst_either": [int(i) for i in np.argsort(backends.errors / np.maximum(either, FLOOR))[::-1][:5]],
        "ratio_to_either_chaos": [float(x) for x in np.sort(backends.errors / np.maximum(either, FLOOR))[::-1][:10]],
    }


def measure_steps(name: str, n: int, episodes: int, seed: int, overrides=()) -> dict:
    """--step: the same bodies, terrains and labels as `measure`; both engines step once from the
    native episodes' states every 25 steps (`tame_warp.divergence.step_agreement`)."""
    sc, bodies, terrains, labels = sample_case(name, n, episodes, seed, overrides)
    t0 = time.perf_counter()
    per_body = [step_agreement(b, sc, lab, terrain=t) for b, lab, t in zip(bodies, labels, terrains)]
    dqvel = np.array([a.dqvel.max() for a in per_body])
    dqpos = np.array([a.dqpos.max() for a in per_body])
    return {
        "scenario": name, "overrides": list(overrides), "bodies": n, "episodes": episodes,
        "states": int(sum(a.dqvel.size for a in per_body)), "seconds": round(time.perf_counter() - t0, 1),
        "dqvel_body_max": {"median": float(np.median(dqvel)), "p90": float(np.percentile(dqvel, 90)),
                           "max": float(dqvel.max())},
        "dqpos_max": float(dqpos.max()),
        "bodies_with_missing_contacts": int(sum(a.missing_contacts.any() for a in per_body)),
        "bodies_with_crossing": int(sum(a.crossing.any() for a in per_body)),
        "bodies_over_1e-2": int((dqvel > 1e-2).sum()),
        "clean_bodies_over_1e-2": int(sum(a.dqvel[~a.crossing & (a.missing_contacts == 0)].max(initial=0) > 1e-2
                                          for a in per_body)),
        "clean_dqvel_max": float(max(a.dqvel[~a.crossing & (a.missing_contacts == 0)].max(initial=0)
                                     for a in per_body)),
        "worst": [int(i) for i in np.argsort(dqvel)[::-1][:5]],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bodies", type=int, default=200)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", default="2d,3d,reach,push")
    ap.add_argument("--flat", action="store_true", help="terrain.kind=none for the locomotion scenarios")
    ap.add_argument("--step", action="store_true", help="one-step agreement from shared states instead")
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = []
    for name in a.scenarios.split(","):
        over = ["terrain.kind=none"] if a.flat and name in ("2d", "3d", "cheetah") else []
        row = (measure_steps if a.step else measure)(name, a.bodies, a.episodes, a.seed, over)
        print(json.dumps(row), flush=True)
        rows.append(row)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
