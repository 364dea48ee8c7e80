"""Rollout throughput: body-steps/s per backend and episode count, compile cost, recompiles.

    python benchmarks/rollouts.py                       # CPU: native (+ mjwarp on the Warp CPU device)
    python benchmarks/rollouts.py --backends mjwarp native --episodes 32 256 1024   # GPU machine
    python benchmarks/rollouts.py --scenarios 2d 3d --forms boxes hfield --backends mjwarp native  # terrain forms

Paper workload: 24 bodies x 32 episodes x 350 steps (2d with terrain); also reach and 3d.
Each (scenario, backend, episodes) cell runs generation 0 (cold: includes Warp compile and graph
capture) and then NEW random populations of the same padded sizes (warm). Warp's compile counter
between the warm generations must stay 0. Prints a markdown table (and writes --json).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from tame_warp import morphology as M
from tame_warp import rollout, scene
from tame_warp.experiment import provenance
from tame_warp.scenarios import load_scenario


def _warp_compiles() -> int:
    """Distinct (module, hash) executables Warp has loaded so far: a kernel specialised for a new
    model shape is a new module hash, so this grows exactly when a new population recompiles."""
    from warp._src import context as wctx  # no public API counts loaded modules

    seen = set()
    for name, mod in list(wctx.user_modules.items()):
        for ex in getattr(mod, "execs", {}).values():
            seen.add((name, getattr(ex, "module_hash", None)))
    return len(seen)


def bench(
    scenario: str,
    backend: str,
    episodes: int,
    population: int,
    generations: int,
    device: str | None,
    form: str = "boxes",
    steps: int | None = None,
):
    sc = load_scenario(scenario, [f"terrain.form={form}"] + ([f"rollout.steps={steps}"] if steps else []))
    rng = np.random.default_rng(0)
    rows = []
    compiles = []
    for gen in range(generations):
        bodies = [M.sample(sc, rng) for _ in range(population)]
        t0 = time.perf_counter()
        r = rollout.collect(bodies, sc, episodes, rng, backend=backend, device=device, slots=population)
        wall = time.perf_counter() - t0
        if r.backend == "mjwarp":
            compiles.append(_warp_compiles())
        rows.append(
            dict(
                gen=gen,
                wall=wall,
                sim=r.sim_seconds,
                setup=r.setup_seconds,
                body_steps=r.body_steps,
                invalid=r.n_invalid,
                phases=dict(r.phase_seconds),
            )
        )
    warm = rows[1:] if len(rows) > 1 else rows
    sim = sum(x["sim"] for x in warm)
    wall = sum(x["wall"] for x in warm)
    steps = sum(x["body_steps"] for x in warm)
    return {
        "scenario": scenario,
        "terrain": "none" if sc.terrain.kind == "none" else sc.terrain.form,
        "steps": sc.rollout.steps,
        "bodies_per_model": scene.slots_per_model(sc, population) if r.backend == "mjwarp" else 1,
        "backend": r.backend,
        "device": r.device,
        "episodes": episodes,
        "population": population,
        "body_steps_per_s_sim": steps / sim,
        "body_steps_per_s_wall": steps / wall,
        "cold_first_generation_s": rows[0]["wall"],
        "warm_generation_s": wall / len(warm),
        "warm_setup_s": sum(x["setup"] for x in warm) / len(warm),
        "warm_phases_s": {k: sum(x["phases"].get(k, 0.0) for x in warm) / len(warm) for k in rows[0]["phases"]},
        "new_compiles_after_gen0": (compiles[-1] - compiles[0]) if len(compiles) > 1 else None,
        "invalid_episodes": sum(x["invalid"] for x in rows),
        "graph_captured": bool(getattr(r, "graph_captured", False)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["2d", "reach", "3d"])
    ap.add_argument("--backends", nargs="+", default=["native"])
    ap.add_argument("--episodes", nargs="+", type=int, default=[32])
    ap.add_argument("--population", type=int, default=24)
    ap.add_argument("--generations", type=int, default=3, help="1 cold + (n-1) warm new populations")
    ap.add_argument(
        "--forms",
        nargs="+",
        default=["boxes"],
        choices=["boxes", "hfield"],
        help="terrain forms (terrain.form) to run; scenarios without terrain run once",
    )
    ap.add_argument("--steps", type=int, default=None, help="rollout.steps (default: the scenario's)")
    ap.add_argument("--device", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    results = []
    for sc in a.scenarios:
        forms = a.forms if load_scenario(sc).terrain.kind != "none" else a.forms[:1]
        for form in forms:
            for be in a.backends:
                for ep in a.episodes:
                    res = bench(sc, be, ep, a.population, a.generations, a.device, form, a.steps)
                    results.append(res)
                    print(json.dumps(res), flush=True)
    machine = f"{platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    print(f"\nmachine: {machine}")
    print(
        "| scenario | terrain | backend | device | bodies/model | episodes | body-steps/s (sim) | body-steps/s (wall) | "
        "cold gen 0 (s) | warm gen (s) | new compiles |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        print(
            f"| {r['scenario']} | {r['terrain']} | {r['backend']} | {r['device']} | {r['bodies_per_model']} | "
            f"{r['episodes']} | {r['body_steps_per_s_sim']:,.0f} | "
            f"{r['body_steps_per_s_wall']:,.0f} | {r['cold_first_generation_s']:.1f} | {r['warm_generation_s']:.2f} | "
            f"{r['new_compiles_after_gen0']} |"
        )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"machine": machine, "results": results, "provenance": provenance()}, f, indent=1)


if __name__ == "__main__":
    main()
