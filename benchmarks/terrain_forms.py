"""The release's box columns (the terrain) vs a height field of the same heights: how far final states move.

    python benchmarks/terrain_forms.py [--bodies 24] [--episodes 32] [--seed 0] [--out FILE.json]

Per locomotion scenario (2d, 3d, cheetah): sample bodies and one terrain each, draw labels,
roll every episode out on the native backend twice, with the terrain as a height field and as
the release's box columns, and once more as a height field started 1e-7 apart (the physics'
own chaos). Reports per body the final-state error relative to motion (median, p90, max), the
fraction of bodies whose classifier view changes (which episodes end within the state noise
of each other), and how the fitness ranking of the bodies changes: q_phi is trained on each
set of episodes alike (same seeds, the scenario's epochs) and the Spearman correlation of the
resulting fitness is given, next to the same for the chaos pair.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.classifier import ClassifierBuffer, Trainer
from tame_warp.divergence import chaos_rollouts, compare
from tame_warp.experiment import provenance
from tame_warp.fitness import fitness
from tame_warp.rollout import collect
from tame_warp.scenarios import load_scenario

EPOCHS = 15


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def score(bodies, r, sc, seed: int) -> np.ndarray:
    buf = ClassifierBuffer(sc)
    buf.add_rollouts(list(range(len(bodies))), bodies, r)
    trainer = Trainer.fresh(buf, seed=seed)  # batch 128, lr 1e-3: the config's defaults
    trainer.train(buf, EPOCHS, generator=seed)
    return fitness(trainer.model, buf, sc, noise_seed=seed).fitness


def measure(name: str, n: int, episodes: int, seed: int) -> dict:
    sc = load_scenario(name, ["terrain.form=hfield"])
    sc_boxes = load_scenario(name, ["terrain.form=boxes"])
    rng = np.random.default_rng(seed)
    bodies = [M.sample(sc, rng) for _ in range(n)]
    terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
    labels = [rng.integers(0, 4, size=(episodes, b.num_joints)) for b in bodies]
    t0 = time.perf_counter()
    hf = collect(bodies, sc, episodes, np.random.default_rng(1), backend="native", labels=labels, terrains=terrains)
    boxes = collect(
        bodies, sc_boxes, episodes, np.random.default_rng(1), backend="native", labels=labels, terrains=terrains
    )
    chaos = chaos_rollouts(bodies, sc, labels, terrains)
    sim = time.perf_counter() - t0
    f_hf, f_box, f_chaos = (score(bodies, r, sc, seed) for r in (hf, boxes, chaos))
    ok = np.isfinite(f_hf) & np.isfinite(f_box) & np.isfinite(f_chaos)
    return {
        "scenario": name,
        "bodies": n,
        "episodes": episodes,
        "seconds": round(sim, 1),
        "boxes_vs_hfield": compare(hf, boxes, sc).summary(),
        "chaos": compare(hf, chaos, sc).summary(),
        "fitness_spearman_boxes": spearman(f_hf[ok], f_box[ok]),
        "fitness_spearman_chaos": spearman(f_hf[ok], f_chaos[ok]),
        "best_body_same_boxes": bool(np.argmax(f_hf) == np.argmax(f_box)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bodies", type=int, default=24)
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", default="2d,3d,cheetah")
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = []
    for name in a.scenarios.split(","):
        row = measure(name, a.bodies, a.episodes, a.seed)
        print(json.dumps(row), flush=True)
        rows.append(row)
    if a.out:
        with open(a.out, "w") as f:
            json.dump({"rows": rows, "provenance": provenance()}, f, indent=1)


if __name__ == "__main__":
    main()
