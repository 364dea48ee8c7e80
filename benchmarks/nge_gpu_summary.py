"""Summarise benchmarks/nge_gpu.sh: per run the seconds of each generation, per body fine-tuning,
and what a run at the paper's budgets (population 24, 60 generations) costs at that rate.

    python benchmarks/nge_gpu_summary.py <OUT>/nge_gpu [--json out.json]

A generation g >= 1 fine-tunes every body of the population for nge.steps env steps and
generation 0 for twice that (docs/baselines.md), so a body's fine-tuning of one generation's
steps costs t = seconds / population (g >= 1), and a paper run about 24 x 61 x t (its
generations' 24 x (2 + 59) fine-tunings; the NGE-Pruning value net adds little).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

PAPER_POPULATION, PAPER_GENERATIONS = 24, 60
PARTS = ("sim_seconds", "policy_seconds", "train_seconds", "setup_seconds")


def run_summary(run: Path) -> dict | None:
    """One run directory's numbers, None when it wrote no generation."""
    path = run / "generations.jsonl"
    if not path.is_file():
        return None
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if not rows:
        return None
    cfg = json.loads((run / "config.json").read_text()) if (run / "config.json").is_file() else {}
    population = len(rows[0]["population"])
    later = rows[1:]
    per_body = statistics.mean(r["seconds"] for r in later) / population if later else None
    parts = {k: statistics.mean(r.get(k, 0.0) for r in later) / population for k in PARTS} if later else {}
    return {
        "run": run.name,
        "scenario": cfg.get("run", {}).get("scenario", rows[0].get("scenario")),
        "population": population,
        "fixed_sizes": rows[0].get("fixed_sizes"),
        "generation_seconds": [round(r["seconds"], 2) for r in rows],
        "generation0_body_seconds": rows[0]["seconds"] / (2 * population),  # twice the steps, and the compile
        "body_seconds": per_body,
        "body_parts": parts,
        "paper_run_hours": None if per_body is None else per_body * PAPER_POPULATION * (PAPER_GENERATIONS + 1) / 3600,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", help="the nge_gpu folder that benchmarks/nge_gpu.sh wrote")
    ap.add_argument("--json", help="also write the summary here")
    a = ap.parse_args(argv)
    folder = Path(a.folder)
    if not folder.is_dir():
        print(f"error: folder: {str(folder)!r} is not a folder", file=sys.stderr)
        return 2
    runs = [s for s in (run_summary(d) for d in sorted(folder.iterdir()) if d.is_dir()) if s is not None]
    if not runs:
        print(f"error: folder: {str(folder)!r} holds no run with a generation", file=sys.stderr)
        return 2
    from tame_warp.experiment import provenance, provenance_line

    print(provenance_line(sys.argv))
    print(
        "| run | scenario | P | generation seconds | s a body's generation (sim / policy / ppo / setup) | paper run, h |"
    )
    print("|---|---|---|---|---|---|")
    for r in runs:
        p = r["body_parts"]
        parts = " / ".join(f"{p[k]:.1f}" for k in PARTS) if p else "-"
        body = "-" if r["body_seconds"] is None else f"{r['body_seconds']:.1f} ({parts})"
        hours = "-" if r["paper_run_hours"] is None else f"{r['paper_run_hours']:.2f}"
        gens = ", ".join(f"{s:.0f}" for s in r["generation_seconds"])
        print(f"| {r['run']} | {r['scenario']} | {r['population']} | {gens} | {body} | {hours} |")
    if a.json:
        Path(a.json).write_text(json.dumps({"provenance": provenance(sys.argv), "runs": runs}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
