"""The project's full run against the authors' release, generation by generation.

    python tools/side_by_side.py <our run dir> <release timing.jsonl> [--every 5] [--json FILE]

Ours: the run's generations.jsonl (seconds, sim and train seconds per generation) and its
bodies.jsonl (joint counts, `tools/joint_counts.py`); the release: the timing.jsonl that
`benchmarks/release_run.py` writes. Generation g is the same work in both, as the project's
records count it: train q_phi on the 48 + 24 g stored bodies, score them all, make and simulate
the 24 children (the release logs a child's simulation in the next generation's row; it is moved
back here). The initial 48 bodies (and, for the release, its start-up) count separately. Prints a
markdown table (every `--every`-th generation and the last), the totals and their ratio.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from joint_counts import joint_counts

from tame_warp import runs
from tame_warp.experiment import provenance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path)
    ap.add_argument("release", type=Path)
    ap.add_argument("--every", type=int, default=5)
    ap.add_argument("--json")
    a = ap.parse_args()
    ours = runs.read_jsonl(a.run / "generations.jsonl")
    joints = {r["generation"]: r for r in joint_counts(a.run, 24)["generations"]}
    rel = [r for r in runs.read_jsonl(a.release) if "provenance" not in r]  # release_run.py's first line
    # a generation's children are logged in the release's next row: an unfinished release run's
    # last row is complete only at the run's last generation (which makes no children)
    done = len(rel) == len(ours)
    n = min(len(ours), len(rel) if done else len(rel) - 1)
    rows = []
    init_o = ours[0].get("initial_sim_seconds") or 0.0
    init_r = rel[0]["make_seconds"] + (
        rel[0]["seconds"] - rel[0]["make_seconds"] - rel[0]["train_seconds"] - rel[0]["score_seconds"]
    )
    cum_o, cum_r = init_o, init_r
    for g in range(n):
        o, r = ours[g], rel[g]
        r_sim = rel[g + 1]["make_seconds"] if g + 1 < len(rel) else 0.0
        r_other = r["seconds"] - r["make_seconds"] - r["train_seconds"] - r["score_seconds"] if g else 0.0
        r_sec = r["train_seconds"] + r["score_seconds"] + r_other + r_sim
        cum_o += o["seconds"]
        cum_r += r_sec
        j = joints.get(g, {})
        rows.append(
            {
                "generation": g,
                "ours_s": round(o["seconds"], 1),
                "ours_sim_s": round(o["sim_seconds"], 1),
                "ours_train_s": round(o["train_seconds"] or 0.0, 1),
                "release_s": round(r_sec, 1),
                "release_sim_s": round(r_sim, 1),
                "release_train_s": round(r["train_seconds"], 1),
                "ours_cumulative_s": round(cum_o, 1),
                "release_cumulative_s": round(cum_r, 1),
                "ours_made_joints": j.get("made_mean_joints"),
                "release_made_joints": r["made_mean_joints"],
                "ours_top24_joints": j.get("top_mean_joints"),
                "release_top24_joints": r["top_mean_joints"],
                "ours_best_fitness": o["best_fitness"],
                "release_best_fitness": r["best_fitness"],
            }
        )
    print(
        "| gen | ours s (sim, train) | release s (sim, train) | cumulative ours / release | x | "
        "joints made ours / release | top 24 ours / release |"
    )
    print("|---|---|---|---|---|---|---|")
    for x in rows:
        if x["generation"] % a.every and x["generation"] != n - 1:
            continue
        f = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        print(
            f"| {x['generation']} | {x['ours_s']} ({x['ours_sim_s']}, {x['ours_train_s']}) | "
            f"{x['release_s']} ({x['release_sim_s']}, {x['release_train_s']}) | "
            f"{x['ours_cumulative_s']:.0f} / {x['release_cumulative_s']:.0f} | "
            f"{x['release_cumulative_s'] / x['ours_cumulative_s']:.2f} | "
            f"{f(x['ours_made_joints'])} / {f(x['release_made_joints'])} | "
            f"{f(x['ours_top24_joints'])} / {f(x['release_top24_joints'])} |"
        )
    tot = {
        "generations": n,
        "ours_initial_s": round(init_o, 1),
        "release_initial_s": round(init_r, 1),
        "ours_s": round(cum_o, 1),
        "release_s": round(cum_r, 1),
        "ratio": round(cum_r / cum_o, 2),
    }
    print(
        f"\n{n} generations: ours {cum_o:.0f} s (initial bodies {init_o:.0f}), release {cum_r:.0f} s (start-up and "
        f"initial bodies {init_r:.0f}); release / ours = {cum_r / cum_o:.2f}"
    )
    if a.json:
        Path(a.json).write_text(json.dumps({"total": tot, "rows": rows, "provenance": provenance()}, indent=1))


if __name__ == "__main__":
    main()
