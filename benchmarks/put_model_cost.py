"""What uploading one population model costs on the host: ours against mujoco_warp's own.

    python benchmarks/put_model_cost.py --json OUT.json [--scenarios 2d 3d] [--bodies 24] [--upstream-bodies 24 4]

For each scenario, REPS new populations of sampled bodies on their own terrain (the release's box
columns), each timed through the phases a generation pays before stepping: the build (bodies ->
MjModel, `scene.build_population`, the column template kept from the first), the upload
(`mjwarp_upload.put_model`) and the data (`mjwarp_upload.make_data`, 32 worlds at the rollout's
buffer sizes), on the Warp CPU device (the host work is the same whatever device the arrays go
to). Then upstream's `mujoco_warp.put_model` and `make_data` on a population of
`--upstream-bodies` bodies (3d at 24 bodies needs ~20 GB and minutes: pass fewer), and the
geom pairs each lists. Medians over the reps, wall and this process's CPU seconds (on a shared
machine the second is what the work costs); the JSON holds every rep, the command and commit.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import mujoco_warp as mjw
import numpy as np
import warp as wp

from tame_warp import mjwarp_upload, scene
from tame_warp import morphology as M
from tame_warp.experiment import provenance, provenance_line
from tame_warp.scenarios import load_scenario
from tame_warp.sim import BufferSizes

REPS = 3


def population(sc, n, rng):
    bodies = [M.sample(sc, rng) for _ in range(n)]
    return bodies, [scene.sample_terrain(sc, rng) for _ in bodies]


def clocks() -> tuple[float, float]:
    """(wall, this process's CPU) seconds: on a shared machine the CPU time is what the work costs."""
    return time.perf_counter(), time.process_time()


def since(t: tuple[float, float]) -> tuple[float, float]:
    now = clocks()
    return now[0] - t[0], now[1] - t[1]


def ours(sc, n, rng) -> dict:
    bodies, terrains = population(sc, n, rng)
    t = clocks()
    pm = scene.build_population(bodies, sc, slots=n, terrains=terrains)
    build, t = since(t), clocks()
    pairs = mjwarp_upload.candidate_pairs(pm.model)  # as WarpSim does: once for the model and the data
    model = mjwarp_upload.put_model(pm.model, pairs)
    upload, t = since(t), clocks()
    b = BufferSizes.for_model(pm)
    mjwarp_upload.make_data(pm.model, 32, nconmax=b.nconmax, njmax=b.njmax, pairs=pairs)
    data = since(t)
    return {
        "geoms": pm.model.ngeom,
        "kept_pairs": int(model.nxn_geom_pair_filtered.shape[0]),
        "listed_pairs": int(model.nxn_geom_pair.shape[0]),
        **{f"{name}_s": w for name, (w, _) in (("build", build), ("upload", upload), ("data", data))},
        **{f"{name}_cpu_s": c for name, (_, c) in (("build", build), ("upload", upload), ("data", data))},
    }


def upstream(sc, n, rng) -> dict:
    bodies, terrains = population(sc, n, rng)
    pm = scene.build_population(bodies, sc, slots=n, terrains=terrains)
    t = clocks()
    model = mjw.put_model(pm.model)
    upload, t = since(t), clocks()
    b = BufferSizes.for_model(pm)
    mjw.make_data(pm.model, nworld=32, nconmax=b.nconmax, njmax=b.njmax)
    data = since(t)
    return {
        "bodies": n,
        "geoms": pm.model.ngeom,
        "listed_pairs": int(model.nxn_geom_pair.shape[0]),
        "upload_s": upload[0],
        "data_s": data[0],
        "upload_cpu_s": upload[1],
        "data_cpu_s": data[1],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["2d", "3d"])
    ap.add_argument("--bodies", type=int, default=24)
    ap.add_argument("--upstream-bodies", nargs="+", type=int, default=None, help="per scenario (default: --bodies)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    up_bodies = a.upstream_bodies or [a.bodies] * len(a.scenarios)
    print(provenance_line(), flush=True)
    result = {"provenance": provenance(), "load_average_at_start": os.getloadavg(), "scenarios": {}}
    with wp.ScopedDevice("cpu"):
        for name, n_up in zip(a.scenarios, up_bodies):
            sc = load_scenario(name)
            rng = np.random.default_rng(0)
            ours(sc, a.bodies, rng)  # the column template and first-call costs (imports, Warp modules)
            reps = [ours(sc, a.bodies, rng) for _ in range(REPS)]
            up = upstream(sc, n_up, rng) if n_up else None
            med = {k: statistics.median(r[k] for r in reps) for k in reps[0] if k.endswith("_s")}
            result["scenarios"][name] = {"bodies": a.bodies, "ours": reps, "ours_median": med, "upstream": up}
            print(
                f"{name}, {a.bodies} bodies, {reps[0]['geoms']} geoms, {reps[0]['kept_pairs']:,} pairs kept of "
                f"{reps[0]['listed_pairs']:,} listed: build {med['build_s']:.3f} s, upload {med['upload_s']:.3f} s, "
                f"data {med['data_s']:.3f} s (upload + data {med['upload_s'] + med['data_s']:.3f} s; CPU seconds "
                f"{med['build_cpu_s']:.3f} / {med['upload_cpu_s']:.3f} / {med['data_cpu_s']:.3f})",
                flush=True,
            )
            if up:
                print(
                    f"  upstream, {up['bodies']} bodies, {up['geoms']} geoms, {up['listed_pairs']:,} pairs listed: "
                    f"put_model {up['upload_s']:.2f} s, make_data {up['data_s']:.2f} s (CPU seconds "
                    f"{up['upload_cpu_s']:.2f} / {up['data_cpu_s']:.2f})",
                    flush=True,
                )
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
