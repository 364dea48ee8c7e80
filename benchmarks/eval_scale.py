"""The evaluation's scale (issue 34, docs/evaluation.md): the authors' evaluator (SB3 PPO) and ours
(rsl-rl, `ppo=rsl` and `ppo=paper`) on the release's bodies and on ours, seeded, scored alike.

    python benchmarks/eval_scale.py commands --root DIR --release-src SRC --release-python PY \
        --code CODE [--seeds 0 1 2] [--set cheetah]     # the runs, one shell line each
    python benchmarks/eval_scale.py bodies --root DIR          # our bodies in the release's format
    python benchmarks/eval_scale.py collect --root DIR --set cheetah --out RESULT.json [--merge OLD.json]

`commands` prints the runs of a set, in the order they were made here (one at a time, pinned to
one core: `taskset -c 1 bash -c "<line>"`): for each seed, the release's evaluator
(`benchmarks/release_eval.py`) on the release's body and on ours written in the release's format
(`tame_warp.morphology.release_format`), then ours (`python -m tame_warp.evaluate`, run from CODE,
an export of the commit measured). `collect` reads what they wrote under DIR (the release's
DIR/rel/<body>/<task>-s<seed>/result.json, ours DIR/ours/<preset>/<body>-s<seed>/eval.json) and
writes per cell (evaluator x body) the per-task max-MA25 returns per seed, the body's score per
seed (mean over its tasks), and mean +- standard error over the seeds that finished every task.
`--merge OLD.json` keeps the (seed, task) results of an earlier collection that DIR lacks (a run
made on a machine since lost), so a set grows over machines; DIR's own results win.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

from tame_warp import experiment
from tame_warp.morphology.release_format import write_release_body
from tame_warp.runs import load_body
from tame_warp.table import mean_se

# our task names and the release's env classes, per scenario
TASKS = {
    "cheetah": [("forward", "XVel"), ("backward", "NegXVel"), ("jump", "ZVel")],
    "2d": [("forward", "XVel"), ("backward", "NegXVel"), ("jump", "ZVel")],
    "reach": [("reach", "ArmReach")],
}
RELEASE_CONFIG = {
    "cheetah": "configs/locomotion2d/2d_eval.yaml",
    "2d": "configs/locomotion2d/2d_eval.yaml",
    "reach": "configs/reach/reach_eval.yaml",
}
# a set: its tasks' scenario, then per body (label, the release's --morphology or None: not run
# there, our evaluate words or None, the name of our evaluation's folder). The Human cheetah of our
# Table 1 is `body=cheetah scenario=2d`: our geometry in the 2d scenario's physics (the study
# evaluates a scenario's Human body in that scenario); `cheetah_2d.pkl` is the same body and
# physics in the release's format (`write_release_body(Morphology("2d", cheetah().nodes), ...)`).
SETS = {
    "cheetah": (
        "cheetah",
        [
            ("cheetah_release", "cheetah", "body=cheetah_release", "cheetah_release"),
            ("cheetah_ours_2d", "ours_cheetah_2d.pkl", "body=cheetah scenario=2d", "cheetah_2d"),
            ("cheetah_ours", None, "body=cheetah", "cheetah"),
        ],
    ),
    "reacher": (
        "reach",
        [
            ("reacher_release", "reacher", "body=reacher_release", "reacher_release"),
            ("reacher_ours", "ours_reacher.pkl", "body=reacher", "reacher"),
        ],
    ),
    # our TAME seed-0 best bodies (studies/record/paper_cpu), written in the release's format as
    # <root>/bodies/<run>.pkl (`write_release_body(load_body(<run dir>)[0], ...)`)
    "2d_tame": (
        "2d",
        [("2d-tame-s0", "2d-tame-s0.pkl", "body=studies/record/paper_cpu/runs/2d-tame-s0", "2d-tame-s0")],
    ),
    "reach_tame": (
        "reach",
        [("reach-tame-s0", "reach-tame-s0.pkl", "body=studies/record/paper_cpu/runs/reach-tame-s0", "reach-tame-s0")],
    ),
}
# the paper's budgets (SPEC 6); the release's reach_eval.yaml says 500k, the paper 1M
STEPS = {"cheetah": 500_000, "2d": 500_000, "reach": 1_000_000}


def commands(a: argparse.Namespace) -> list[str]:
    scenario, bodies = SETS[a.set]
    root = Path(a.root)
    rel = f"{a.release_python} {Path(__file__).resolve().parent / 'release_eval.py'} --src {a.release_src}"
    out = []
    for seed in a.seeds:
        for label, rel_body, _, _ in bodies:
            if rel_body is None:
                continue
            morph = rel_body if not rel_body.endswith(".pkl") else str(root / "bodies" / rel_body)
            for _, env in TASKS[scenario]:
                out.append(
                    f"{rel} --config {RELEASE_CONFIG[scenario]} --env {env} --morphology {morph} --seed {seed} "
                    f"--steps {STEPS[scenario]} --out {root / 'rel' / label / f'{env}-s{seed}'} > /dev/null 2>&1"
                )
        for preset in ("rsl", "paper"):
            for _, _, words, name in bodies:
                out.append(
                    f"cd {a.code} && python -m tame_warp.evaluate {words} ppo={preset} seed={seed} device=cpu "
                    f"video=false progress=false out={root / 'ours' / preset / f'{name}-s{seed}'}"
                )
    return out


def our_body_files() -> dict[str, tuple[str, str]]:
    """Per release-format file name, the body it holds as our evaluate words give it: (body,
    scenario)."""
    files = {}
    for scenario, bodies in SETS.values():
        for _, rel_body, words, _ in bodies:
            if rel_body is None or not rel_body.endswith(".pkl"):
                continue
            kv = dict(w.split("=", 1) for w in words.split())
            files[rel_body] = (kv["body"], kv.get("scenario", scenario))
    return files


def write_bodies(root: Path) -> list[Path]:
    """Write every set's bodies of ours in the release's format under root/bodies (run
    directories are named from the repository's root)."""
    (root / "bodies").mkdir(parents=True, exist_ok=True)
    repo = Path(__file__).resolve().parents[1]
    written = []
    for name, (spec, scenario) in our_body_files().items():
        where = repo / spec
        body = load_body(where if where.is_dir() else spec, scenario)[0]
        written.append(write_release_body(body, root / "bodies" / name))
    return written


def collect(a: argparse.Namespace) -> dict:
    scenario, bodies = SETS[a.set]
    root = Path(a.root)
    cells = []
    for label, rel_body, words, name in bodies:
        for folder, evaluator in RELEASE_RUNS.items():
            _release_cell(cells, root / folder / label, evaluator, label, rel_body, scenario)
        for preset, evaluator in OUR_RUNS.items():
            _our_cell(cells, root / "ours" / preset, evaluator, label, words, name, scenario)
    notes: list[str] = []
    if getattr(a, "merge", None):
        earlier = json.loads(Path(a.merge).read_text())
        cells = merge_cells(cells, earlier["cells"], scenario)
        notes = earlier.get("notes", []) + [f"merged with the results of {earlier.get('provenance', {}).get('utc')}"]
    return {
        "set": a.set,
        "scenario": scenario,
        "machine": f"{platform.machine()}, {_cpu()}, one core a run (taskset), one torch thread",
        "git_commit": _commit(),
        "cells": cells,
        "notes": notes,
    }


# folders of the runs and what made them; the diagnostics are not the paper's settings
RELEASE_RUNS = {"rel": "release (SB3 PPO)", "rel_sep": "release, SB3 with separate networks (diagnostic)"}
OUR_RUNS = {
    "rsl": "ours (rsl-rl, ppo=rsl)",
    "paper": "ours (rsl-rl, ppo=paper)",
    # ppo=paper before it drew SB3's minibatches (f7f857d: rsl-rl's one permutation, 8 x 125)
    "paper_rsl_minibatches": "ours, ppo=paper with rsl-rl's minibatches (f7f857d)",
    "paper_separate": "ours, ppo=paper without the shared trunk (diagnostic)",
}


def _release_cell(cells: list, where: Path, evaluator: str, label: str, rel_body, scenario: str) -> None:
    per_seed: dict[int, dict[str, float]] = {}
    meta: dict[int, dict] = {}
    if rel_body is not None:
        for task, env in TASKS[scenario]:
            for f in sorted(where.glob(f"{env}-s*/result.json")):
                r = json.loads(f.read_text())
                per_seed.setdefault(r["seed"], {})[task] = r["max_ma25_return"]
                meta.setdefault(r["seed"], {})[task] = {
                    "episodes": r["episodes"],
                    "seconds": r["seconds"],
                    "steps": r["total_timesteps"],
                    "command": r["command"],
                    "git_commit": r["git_commit"],
                    "net_arch": r.get("net_arch"),
                }
    if per_seed:
        cells.append(make_cell(evaluator, label, rel_body, scenario, per_seed, meta))


def _our_cell(cells: list, where: Path, evaluator: str, label: str, words, name: str, scenario: str) -> None:
    """Our evaluations of one body; a task whose evaluation was stopped counts from its result.json."""
    per_seed: dict[int, dict[str, float]] = {}
    meta: dict[int, dict] = {}
    for d in sorted(where.glob(f"{name}-s*")):
        if not (d / "settings.json").is_file():
            continue
        settings = json.loads((d / "settings.json").read_text())
        seed = int(settings["seed"])
        report = json.loads((d / "eval.json").read_text()) if (d / "eval.json").is_file() else {"tasks": {}}
        for t in settings["tasks"]:
            f = d / "tasks" / t / "result.json"
            r = report["tasks"].get(t) or (json.loads(f.read_text()) if f.is_file() else None)
            if r is not None:
                per_seed.setdefault(seed, {})[t] = r["max_ma25_return"]
                meta.setdefault(seed, {})[t] = {
                    "episodes": r["episodes"],
                    "seconds": r["seconds"],
                    "steps": r["env_steps"],
                }
        if seed in meta:
            meta[seed]["ppo"] = settings["ppo"]
            meta[seed]["experiment"] = settings.get("experiment", {}).get("version")
            if (d / "SOURCE.txt").is_file():  # made elsewhere or stopped early: what it is
                meta[seed]["source"] = (d / "SOURCE.txt").read_text().strip()
    if per_seed:
        cells.append(make_cell(evaluator, label, words, scenario, per_seed, meta))


def merge_cells(new: list[dict], old: list[dict], scenario: str) -> list[dict]:
    """The cells of `new` with every (seed, task) result of `old` that `new` lacks; new wins."""
    names = {t for t, _ in TASKS[scenario]}
    merged: dict[tuple[str, str], tuple[str, dict, dict]] = {}
    for cells in (old, new):
        for c in cells:
            key = (c["evaluator"], c["body"])
            _, per_seed, meta = merged.setdefault(key, (c["body_arg"], {}, {}))
            merged[key] = (c["body_arg"], per_seed, meta)
            fresh: dict[int, dict] = {}
            for t, v in c["tasks"].items():
                for s, x in v["seeds"].items():
                    fresh.setdefault(int(s), {})[t] = x
            for s, tasks in fresh.items():
                run = c["runs"].get(str(s), {})
                for t, x in tasks.items():
                    per_seed.setdefault(s, {})[t] = x
                    if t in run:
                        meta.setdefault(s, {})[t] = run[t]
                for k, v in run.items():  # the run's own keys (ppo, experiment, source)
                    if k not in names:
                        meta.setdefault(s, {})[k] = v
    return [make_cell(ev, label, arg, scenario, ps, mt) for (ev, label), (arg, ps, mt) in merged.items()]


def make_cell(evaluator: str, label: str, body: str, scenario: str, per_seed: dict, meta: dict) -> dict:
    names = [t for t, _ in TASKS[scenario]]
    complete = sorted(s for s, v in per_seed.items() if all(t in v for t in names))
    scores = {s: sum(per_seed[s][t] for t in names) / len(names) for s in complete}
    tasks = {}
    for t in names:
        m, se, _ = mean_se([per_seed[s][t] for s in sorted(per_seed) if t in per_seed[s]])
        tasks[t] = {"mean": m, "se": se, "seeds": {s: per_seed[s][t] for s in sorted(per_seed) if t in per_seed[s]}}
    m, se, _ = mean_se(list(scores.values()))
    return {
        "evaluator": evaluator,
        "body": label,
        "body_arg": body,
        "tasks": tasks,
        "score": {"mean": m, "se": se, "seeds": scores},
        "runs": {str(s): v for s, v in sorted(meta.items())},
    }


def _cpu() -> str:
    try:
        for ln in Path("/proc/cpuinfo").read_text().splitlines():
            if ln.startswith("model name"):
                return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown cpu"


def _commit() -> str | None:
    try:
        here = Path(__file__).resolve().parent
        return subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def table(result: dict) -> str:
    """A markdown table of a collected set: per cell the tasks' and the score's mean +- s.e."""
    names = [t for t, _ in TASKS[result["scenario"]]]
    rows = ["| evaluator | body | " + " | ".join(names) + " | score | seeds |", "|---" * (len(names) + 4) + "|"]

    def f(m: float | None, se: float | None) -> str:
        if m is None:
            return "-"
        d = 0 if abs(m) >= 100 else 1  # reach's returns are tens, the cheetah's thousands
        return f"{m:.{d}f}" if se is None else f"{m:.{d}f} ± {se:.{d}f}"

    for c in result["cells"]:
        seeds = ",".join(str(s) for s in c["score"]["seeds"]) or "-"
        cols = [f(c["tasks"][t]["mean"], c["tasks"][t]["se"]) for t in names]
        rows.append(
            f"| {c['evaluator']} | {c['body']} | " + " | ".join(cols) + f" | {f(c['score']['mean'], c['score']['se'])} "
            f"| {seeds} |"
        )
    return "\n".join(rows)


PAPER_HUMAN = {"cheetah": 847.0}  # Table 1 (SPEC 7): the Human cheetah, on the cheetah and 2d rows


def gap_steps(result: dict) -> str:
    """The cheetah's path from the paper's Human score to our Table 1's, one factor a step, on the
    mean scores of a collected set: a markdown table with each step's share of the gap."""
    score = {(c["evaluator"], c["body"]): c["score"]["mean"] for c in result["cells"]}
    rel, ours = "release (SB3 PPO)", "ours (rsl-rl, ppo=rsl)"
    path = [
        ("the paper's Human (Table 1)", PAPER_HUMAN["cheetah"]),
        ("the release's own evaluator and body, run here today", score[(rel, "cheetah_release")]),
        ("our evaluator (`ppo=rsl`) on the release's body", score[(ours, "cheetah_release")]),
        ("our body and physics as Table 1 evaluates it (our evaluator)", score[(ours, "cheetah_ours_2d")]),
    ]
    gap = path[-1][1] - path[0][1]
    rows = [f"| step | score | change | share of the {gap:.0f} |", "|---|---|---|---|"]
    rows.append(f"| {path[0][0]} | {path[0][1]:.0f} | | |")
    for (_, before), (name, after) in zip(path, path[1:]):
        d = after - before
        rows.append(f"| {name} | {after:.0f} | {d:+.0f} | {100 * d / gap:+.0f}% |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("commands")
    c.add_argument("--root", required=True)
    c.add_argument("--release-src", required=True)
    c.add_argument("--release-python", required=True)
    c.add_argument("--code", required=True, help="a checkout of the commit measured (tame_warp importable from it)")
    c.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    c.add_argument("--set", choices=sorted(SETS), default="cheetah")
    k = sub.add_parser("collect")
    k.add_argument("--root", required=True)
    k.add_argument("--set", choices=sorted(SETS), default="cheetah")
    k.add_argument("--out", required=True)
    k.add_argument("--merge", help="an earlier collection of the set whose results the root lacks")
    k.add_argument("--gap", action="store_true", help="also print the cheetah's gap, step by step")
    b = sub.add_parser("bodies")
    b.add_argument("--root", required=True)
    a = ap.parse_args()
    if a.cmd == "commands":
        print("\n".join(commands(a)))
        return
    if a.cmd == "bodies":
        print("\n".join(str(p) for p in write_bodies(Path(a.root))))
        return
    result = collect(a)
    result["provenance"] = experiment.provenance(sys.argv)
    Path(a.out).write_text(json.dumps(result, indent=1) + "\n")
    print(table(result))
    if a.gap:
        print()
        print(gap_steps(result))


if __name__ == "__main__":
    main()
