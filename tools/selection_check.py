"""Evidence that selection works, from a finished run directory.

    python tools/selection_check.py runs/2d-tame-s0 [--random 200] [--seed 123]

1. top-5 mean fitness over the generations (from generations.jsonl): first vs last.
2. a fresh random population (`--random` bodies, the run's episodes each, new terrains) is
   rolled out and scored by the run's final classifier (from checkpoint.pt) together with the
   run's best body, re-collected the same way; prints the best body's percentile among them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from tame_warp import morphology as M
from tame_warp import runs
from tame_warp.classifier import ClassifierBuffer
from tame_warp.evolve import make_evolution
from tame_warp.evolve.resume import recorded_run
from tame_warp.experiment import provenance_line
from tame_warp.fitness import fitness
from tame_warp.rollout import collect


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    ap.add_argument("--random", type=int, default=200)
    ap.add_argument("--seed", type=int, default=123)
    a = ap.parse_args()
    print(provenance_line(), flush=True)
    out = Path(a.run_dir)
    gens = runs.read_jsonl(out / "generations.jsonl")
    top5 = [g["top5_mean_fitness"] for g in gens]
    print(
        f"top-5 mean fitness: generation {gens[0]['generation']} {top5[0]:.4f} -> generation "
        f"{gens[-1]['generation']} {top5[-1]:.4f} (max {max(top5):.4f})"
    )

    state = runs.load_checkpoint(out)
    cfg, sc, sc_over = recorded_run(state["config"])
    evo = make_evolution(cfg, sc, sc_over, out, log=lambda *_: None)
    evo.load_state_dict(state)
    best = json.loads((out / "best.json").read_text())
    best_body = M.Morphology.from_dict(best["morphology"])

    rng = np.random.default_rng(a.seed)
    bodies = [best_body] + [M.sample(sc, rng) for _ in range(a.random)]
    r = collect(bodies, sc, cfg.episodes, rng, backend=cfg.backend, device=cfg.device, slots=cfg.population)
    buf = ClassifierBuffer(sc, device=evo.strategy.ctx.torch_device)
    buf.add_rollouts(list(range(len(bodies))), bodies, r)
    res = fitness(evo.strategy.trainer.model, buf, sc, noise_seed=a.seed)
    f = res.fitness
    rand = f[1:][np.isfinite(f[1:])]
    pct = 100.0 * float((rand < f[0]).mean())
    print(f"best body {best['id']}: fitness {f[0]:.4f} on fresh episodes (run's value {best['fitness']:.4f})")
    print(
        f"random population ({rand.size} bodies): median {np.median(rand):.4f}, 90th percentile "
        f"{np.percentile(rand, 90):.4f}, max {rand.max():.4f}"
    )
    print(f"the best body is above {pct:.1f}% of the random bodies")


if __name__ == "__main__":
    main()
