"""Run the authors' release (TAME, 2d) unchanged, timed per generation, for side-by-side runs.

    <release venv>/bin/python benchmarks/release_run.py --src <release checkout> --out DIR [--seed 0]

shared/release/README.md says how to build the venv and the one patch the release needs. This
launcher seeds python, numpy and torch (the release never does), pins one thread, wraps (does not
change) TAME's update_model / update_population / add_morphology to time them, and after each
generation writes one JSON line to DIR/timing.jsonl: wall seconds of the generation, of training,
of scoring, of making and simulating the children; the buffer's samples and graph nodes; the
joint counts of the bodies made, of the 24 fittest and of the best. Then it runs
scripts/train_ea.py with the release's own configs/locomotion2d/2d_tame.yaml.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[var] = "1"
os.environ["MUJOCO_GL"] = "disable"


def _provenance(src: str) -> dict:
    """The first line of timing.jsonl (benchmarks/README.md): the command and both code commits.
    Written here, not by tame_warp.experiment.provenance: the release's venv has no tame_warp."""
    import shlex
    import subprocess

    def head(where: str) -> str:
        r = subprocess.run(["git", "-C", where, "rev-parse", "HEAD"], capture_output=True, text=True)
        return r.stdout.strip() if r.returncode == 0 else "unknown"

    here = os.path.dirname(os.path.abspath(__file__))
    return {
        "command": shlex.join(["python", *sys.argv]),
        "commit": head(here),
        "release_commit": head(src),
        "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--src", required=True, help="the release's checkout (its scripts/ and configs/)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default="configs/locomotion2d/2d_tame.yaml")
    a = ap.parse_args()
    a.out = os.path.abspath(a.out)

    import random
    import runpy

    import numpy as np
    import torch

    random.seed(a.seed)
    np.random.seed(a.seed)
    torch.manual_seed(a.seed)
    torch.set_num_threads(1)

    from optimal_agents.algs import tame

    os.makedirs(a.out, exist_ok=True)
    log = open(os.path.join(a.out, "timing.jsonl"), "w")
    log.write(json.dumps({"provenance": _provenance(a.src)}) + "\n")
    state = {"t0": time.perf_counter(), "gen": 0, "train": 0.0, "score": 0.0, "make": 0.0, "made": []}
    original = {n: getattr(tame.TAME, n) for n in ("update_model", "update_population", "add_morphology")}

    def timed(name, key):
        def wrapper(self, *args, **kw):
            t = time.perf_counter()
            out = original[name](self, *args, **kw)
            state[key] += time.perf_counter() - t
            if name == "add_morphology":
                state["made"].append(int(args[0].num_joints))
            if name == "update_population":
                now = time.perf_counter()
                pop = sorted(self.population, key=lambda i: i.fitness, reverse=True)
                row = {
                    "generation": state["gen"],
                    "seconds": round(now - state["t0"], 3),
                    "train_seconds": round(state["train"], 3),
                    "score_seconds": round(state["score"], 3),
                    "make_seconds": round(state["make"], 3),
                    "samples": len(self.buffer),
                    "nodes": int(sum(d.x.shape[0] for d in self.buffer)),
                    "made": len(state["made"]),
                    "made_mean_joints": float(np.mean(state["made"])) if state["made"] else None,
                    "top_mean_joints": float(np.mean([i.morphology.num_joints for i in pop[:24]])),
                    "best_joints": int(pop[0].morphology.num_joints),
                    "best_fitness": float(pop[0].fitness),
                }
                log.write(json.dumps(row) + "\n")
                log.flush()
                # the bookkeeping above is the launcher's, not the release's: the next span starts after it
                state.update(t0=time.perf_counter(), gen=state["gen"] + 1, train=0.0, score=0.0, make=0.0, made=[])
            return out

        return wrapper

    tame.TAME.update_model = timed("update_model", "train")
    tame.TAME.update_population = timed("update_population", "score")
    tame.TAME.add_morphology = timed("add_morphology", "make")
    os.chdir(a.src)
    sys.argv = ["train_ea.py", "-p", a.config, "-o", os.path.abspath(a.out)]
    runpy.run_path("scripts/train_ea.py", run_name="__main__")


if __name__ == "__main__":
    main()
