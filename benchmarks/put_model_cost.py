"""What uploading one population model costs on the host: `mujoco_warp.put_model`, profiled.

    python benchmarks/put_model_cost.py [--scenario 2d] [--bodies 24] [--top 4]

Builds one padded population model of sampled bodies on their own terrain (the scenario's form:
the release's box columns by default), then times `put_model` on the Warp CPU device under
cProfile (its host work is the same whatever device the arrays go to) and prints the model's
geom count, the pairs put_model enumerates (all geom pairs) and its most expensive functions.
A run pays this once per generation per model (docs/benchmarks.md, "On the GPU").
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import mujoco_warp as mjw
import numpy as np
import warp as wp

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.experiment import provenance_line
from tame_warp.scenarios import load_scenario, scenario_names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="2d", choices=scenario_names())
    ap.add_argument("--bodies", type=int, default=24)
    ap.add_argument("--top", type=int, default=4)
    a = ap.parse_args()
    print(provenance_line(), flush=True)
    wp.config.quiet = True
    sc = load_scenario(a.scenario)
    rng = np.random.default_rng(0)
    bodies = [M.sample(sc, rng) for _ in range(a.bodies)]
    terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
    t0 = time.perf_counter()
    pm = scene.build_population(bodies, sc, terrains=terrains)
    build = time.perf_counter() - t0
    ngeom = pm.model.ngeom
    prof = cProfile.Profile()
    with wp.ScopedDevice("cpu"):
        t0 = time.perf_counter()
        prof.enable()
        mjw.put_model(pm.model)
        prof.disable()
        upload = time.perf_counter() - t0
    print(
        f"{a.scenario}, {a.bodies} bodies ({sc.terrain.form if sc.terrain.kind != 'none' else 'flat'}): "
        f"{ngeom} geoms, {ngeom * (ngeom - 1) // 2:,} geom pairs; build {build:.2f} s, put_model {upload:.2f} s"
    )
    pstats.Stats(prof).sort_stats("tottime").print_stats(a.top)


if __name__ == "__main__":
    main()
