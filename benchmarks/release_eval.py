"""Run the authors' evaluator (scripts/train_rl.py: SB3 PPO, one env) on one body and one task,
seeded, and score it the paper's way, for the evaluation's scale (docs/evaluation.md).

    <release venv>/bin/python benchmarks/release_eval.py --src <release checkout> --out DIR \
        --config configs/locomotion2d/2d_eval.yaml --env XVel --morphology cheetah --seed 0 \
        [--steps 500000]

shared/release/README.md says how to build the venv (gym 0.17.3 for the evaluator) and the one
patch. `--morphology` is a name the release predefines (cheetah, reacher) or a pickled body
(`tame_warp.morphology.release_format.write_release_body`). The release never seeds its
evaluator and any non-zero `seed:` in its config crashes `train_rl` (README), so this launcher
seeds python, numpy, torch and SB3's `set_random_seed` itself, pins one thread, writes a copy of
the release's own config with only env, morphology and total_timesteps set, and runs
scripts/train_rl.py on it unchanged. Then it reads SB3's Monitor file (every finished training
episode, in order) and writes DIR/result.json: the maximum of the 25-episode moving average of
episode return (the paper's score), the episodes, the wall time, the command and the seed.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
import time

for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[var] = "1"
os.environ["MUJOCO_GL"] = "disable"

MA_WINDOW = 25


def max_ma(returns: list[float], window: int = MA_WINDOW) -> float:
    """The largest mean of `window` consecutive returns (of all of them with fewer)."""
    if not returns:
        return float("nan")
    if len(returns) < window:
        return sum(returns) / len(returns)
    s = sum(returns[:window])
    best = s
    for i in range(window, len(returns)):
        s += returns[i] - returns[i - window]
        best = max(best, s)
    return best / window


def read_monitor(path: str) -> list[float]:
    """Episode returns from SB3's Monitor CSV (a JSON comment line, a header `r,l,t`, rows)."""
    out = []
    with open(path) as f:
        lines = [ln for ln in f.read().splitlines() if ln and not ln.startswith("#")]
    head = lines[0].split(",")
    r = head.index("r")
    for ln in lines[1:]:
        out.append(float(ln.split(",")[r]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--src", required=True, help="the release's checkout (its scripts/ and configs/)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--config", required=True, help="the release's eval config, relative to --src")
    ap.add_argument("--env", required=True, help="the release's env class (XVel, NegXVel, ZVel, ArmReach)")
    ap.add_argument("--morphology", required=True, help="a predefined name of the release or a .pkl body")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=None, help="total_timesteps (default: the config's)")
    ap.add_argument(
        "--net-arch",
        choices=("shared", "separate"),
        default="shared",
        help="shared: the config's net_arch [256, 256], one trunk for policy and value in SB3 0.8 (the "
        "paper's); separate: [dict(pi=[256, 256], vf=[256, 256])], a diagnostic, not the paper's",
    )
    a = ap.parse_args()
    a.out = os.path.abspath(a.out)
    morph = a.morphology if not a.morphology.endswith(".pkl") else os.path.abspath(a.morphology)

    import random
    import runpy

    import numpy as np
    import torch
    import yaml
    from stable_baselines3.common.utils import set_random_seed

    random.seed(a.seed)
    np.random.seed(a.seed)
    torch.manual_seed(a.seed)
    set_random_seed(a.seed)
    torch.set_num_threads(1)

    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.src, a.config)) as f:
        cfg = yaml.safe_load(f)
    cfg["env"] = a.env
    cfg["morphology"] = morph
    if a.steps is not None:
        cfg["learn_kwargs"]["total_timesteps"] = int(a.steps)
    cfg.pop("seed", None)  # a non-zero seed crashes train_rl (README); this launcher seeds
    if a.net_arch == "separate":
        width = list(cfg["policy_kwargs"]["net_arch"])
        cfg["policy_kwargs"]["net_arch"] = [{"pi": width, "vf": width}]
    cfg_path = os.path.join(a.out, "config.yaml")
    with open(cfg_path, "w") as f:
        yaml.safe_dump(cfg, f)
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        commit = subprocess.run(
            ["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = None
    command = " ".join([os.path.basename(sys.executable), *sys.argv])
    os.chdir(a.src)
    t0 = time.perf_counter()
    sys.argv = ["train_rl.py", "-p", cfg_path, "-o", os.path.join(a.out, "data")]
    runpy.run_path("scripts/train_rl.py", run_name="__main__")
    seconds = time.perf_counter() - t0
    monitors = sorted(glob.glob(os.path.join(a.out, "data", "*", "0.monitor.csv")))
    returns = read_monitor(monitors[-1])
    result = {
        "evaluator": "release (SB3 PPO, scripts/train_rl.py)",
        "config": a.config,
        "env": a.env,
        "morphology": a.morphology,
        "seed": a.seed,
        "total_timesteps": int(cfg["learn_kwargs"]["total_timesteps"]),
        "net_arch": cfg["policy_kwargs"]["net_arch"],
        "max_ma25_return": max_ma(returns),
        "episodes": len(returns),
        "seconds": seconds,
        "monitor": os.path.relpath(monitors[-1], a.out),
        "command": command,
        "git_commit": commit,
        # benchmarks/README.md's provenance, written here: the release's venv has no tame_warp
        "provenance": {"command": command, "commit": commit},
    }
    with open(os.path.join(a.out, "result.json"), "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps({k: result[k] for k in ("env", "morphology", "seed", "max_ma25_return", "episodes", "seconds")}))


if __name__ == "__main__":
    main()
