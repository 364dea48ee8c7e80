"""Joint counts of a run by generation: the bodies made in it, the 24 fittest and the best.

    python tools/joint_counts.py <run_dir> [--top 24] [--json FILE]

From `bodies.jsonl` (every body with its `generation` and its fitness history: the fitness each
generation's q_phi gave it). Per generation g: the mean joints of the bodies made in g (g = 0:
the initial random population), of the `top` fittest under generation g's fitness, and the best
body's; the final population by joint count. For comparing with the release's own run
(`shared/release/README.md`: children 7.09, 6.67, 3.71, 3.46, 2.67 joints in generations 0-4,
the 24 fittest at 2.0-2.4 from generation 7, the best body 2 joints from generation 3).
"""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

from tame_warp import runs
from tame_warp.experiment import provenance


def joint_counts(run_dir: Path, top: int) -> dict:
    rows = runs.read_jsonl(run_dir / "bodies.jsonl")
    joints = {
        r["id"]: sum(1 for n in r["morphology"]["nodes"] if n["joint"] and n["joint"]["type"] != "fixed") for r in rows
    }
    made = collections.defaultdict(list)
    scored = collections.defaultdict(list)
    for r in rows:
        made[r["generation"]].append(joints[r["id"]])
        for g, f in r["fitness_history"]:
            if f is not None:
                scored[g].append((f, -r["id"], joints[r["id"]]))
    out = []
    for g in sorted(set(made) | set(scored)):
        ranked = sorted(scored.get(g, []), reverse=True)
        out.append(
            {
                "generation": g,
                "made": len(made.get(g, [])),
                "made_mean_joints": round(sum(made[g]) / len(made[g]), 3) if made.get(g) else None,
                "top_mean_joints": round(sum(x[2] for x in ranked[:top]) / len(ranked[:top]), 3) if ranked else None,
                "best_joints": ranked[0][2] if ranked else None,
            }
        )
    final = collections.Counter(joints.values())
    return {
        "run": str(run_dir),
        "top": top,
        "generations": out,
        "bodies": len(rows),
        "final_by_joints": dict(sorted(final.items())),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--top", type=int, default=24)
    ap.add_argument("--json")
    a = ap.parse_args()
    res = joint_counts(a.run_dir, a.top)
    print(f"| generation | made | joints of the bodies made | of the top {a.top} | of the best |")
    print("|---|---|---|---|---|")
    for r in res["generations"]:
        print(
            f"| {r['generation']} | {r['made']} | {r['made_mean_joints']} | {r['top_mean_joints']} | {r['best_joints']} |"
        )
    print(f"all {res['bodies']} bodies by joints: {res['final_by_joints']}")
    if a.json:
        Path(a.json).write_text(json.dumps({**res, "provenance": provenance()}, indent=1))


if __name__ == "__main__":
    main()
