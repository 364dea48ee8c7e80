"""How many sampled bodies have limbs whose centre lines touch or cross (SPEC 2): the share the
withdrawn Decision used to refuse, now accepted as the release accepts them.

    python benchmarks/crossing_census.py [--draws 2000] [--seed 0] [--out FILE.json]

Per scenario (2d, 3d): `draws` bodies from `morphology.sample`, each checked by
`validity.first_crossing` (any colliding pair of centre lines within 1e-6), plus the same for
one mutation of each (mutation moves subtrees that the release's rule never re-checks).
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from tame_warp import morphology as M
from tame_warp.experiment import provenance
from tame_warp.morphology import validity
from tame_warp.scenarios import load_scenario


def census(name: str, draws: int, seed: int) -> dict:
    sc = load_scenario(name)
    rng = np.random.default_rng(seed)
    bodies = [M.sample(sc, rng) for _ in range(draws)]
    children = [M.mutate(b, sc, rng) for b in bodies]
    sampled = sum(validity.first_crossing(b) is not None for b in bodies)
    mutated = sum(validity.first_crossing(c) is not None for c in children)

    def share(k: int) -> dict:
        p = k / draws
        return {"count": k, "share": round(p, 4), "se": round(math.sqrt(p * (1 - p) / draws), 4)}

    return {
        "scenario": name,
        "draws": draws,
        "seed": seed,
        "sampled_touching": share(sampled),
        "mutated_touching": share(mutated),
        "mean_joints": round(float(np.mean([b.num_joints for b in bodies])), 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--draws", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", nargs="+", default=["2d", "3d"])
    ap.add_argument("--out")
    a = ap.parse_args()
    rows = [census(n, a.draws, a.seed) for n in a.scenarios]
    for r in rows:
        print(json.dumps(r))
    if a.out:
        with open(a.out, "w") as f:
            json.dump({"rows": rows, "provenance": provenance()}, f, indent=1)


if __name__ == "__main__":
    main()
