"""PPO evaluation throughput: env-steps/s of training (env + rsl-rl learning) and of the env alone.

    python benchmarks/evaluate.py                          # CPU: cheetah forward, 64 envs
    python benchmarks/evaluate.py --envs 4096 --device cuda:0 --iterations 20
    python benchmarks/evaluate.py --protocol               # + time the paper's 2d protocol (3 x 500k)

Prints a markdown table row per configuration and optionally writes JSON (--json).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import torch

from tame_warp.evaluate import tasks as T
from tame_warp.evaluate.env import BodyVecEnv
from tame_warp.evaluate.ppo import PPOConfig, train
from tame_warp.experiment import provenance
from tame_warp.morphology import cheetah, reacher
from tame_warp.scenarios import load_scenario


def body_for(scenario: str):
    return reacher(scenario) if scenario in ("reach", "push") else cheetah()


def env_only(env: BodyVecEnv, steps: int) -> float:
    a = torch.zeros(env.num_envs, env.num_actions, device=env.device)
    env.step(a)
    if env.device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(a)
    if env.device.startswith("cuda"):
        torch.cuda.synchronize()
    return steps * env.num_envs / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", default="cheetah")
    ap.add_argument("--task", default=None)
    ap.add_argument("--envs", type=int, nargs="+", default=[64])
    ap.add_argument("--device", default=None)
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--steps-per-env", type=int, default=32)
    ap.add_argument("--protocol", action="store_true", help="also time 3 x 500k steps of the 2d protocol")
    ap.add_argument("--protocol-envs", type=int, default=64)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    task = T.resolve(args.scenario, [args.task] if args.task else None)[0]
    rows = []
    print("| scenario | task | envs | device | env only (steps/s) | PPO training incl. learning (steps/s) | setup s |")
    print("|---|---|---|---|---|---|---|")
    for n in args.envs:
        t0 = time.perf_counter()
        env = BodyVecEnv(body_for(args.scenario), sc, [task], n, device=args.device, seed=0)
        setup = time.perf_counter() - t0
        raw = env_only(env, 50)
        cfg = PPOConfig(envs=n, steps_per_env=args.steps_per_env)
        res, _ = train(env, args.iterations * n * args.steps_per_env, cfg, seed=0)
        row = {
            "scenario": args.scenario,
            "task": task.name,
            "envs": n,
            "device": env.device,
            "env_steps_per_s": raw,
            "train_steps_per_s": res.env_steps_per_s,
            "setup_s": setup,
            "graph": env.stats.graph_captured,
        }
        rows.append(row)
        print(
            f"| {args.scenario} | {task.name} | {n} | {env.device} | {raw:,.0f} | {res.env_steps_per_s:,.0f} | {setup:.1f} |",
            flush=True,
        )
        env.close()
    if args.protocol:
        t0 = time.perf_counter()
        scores = {}
        for task in T.resolve(args.scenario, None):
            env = BodyVecEnv(body_for(args.scenario), sc, [task], args.protocol_envs, device=args.device, seed=0)
            res, _ = train(env, task.steps, PPOConfig(envs=args.protocol_envs), seed=0)
            scores[task.name] = res.max_ma25_return
            env.close()
        secs = time.perf_counter() - t0
        rows.append({"protocol": args.scenario, "envs": args.protocol_envs, "seconds": secs, "scores": scores})
        print(
            f"protocol {args.scenario} ({len(scores)} tasks, paper budgets, {args.protocol_envs} envs): "
            f"{secs:.0f} s, max MA25 {scores}"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(
                {"machine": platform.processor() or platform.machine(), "rows": rows, "provenance": provenance()},
                f,
                indent=1,
            )


if __name__ == "__main__":
    main()
