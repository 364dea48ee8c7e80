"""Packed q_phi against padded q_phi on the fixed-seed smoke runs (issue 24's "results unchanged"):
float summation order differs, so the bytes do; this says whether the runs made the same bodies
(the same parents chosen, so the same children) and how far apart the fitnesses are.

    python benchmarks/layout_identity.py [--json FILE]

Each run is identity.py's (`preset=smoke seed=0 backend=native threads=1`) once with
`classifier.layout=packed` and once with `classifier.layout=padded`, each in a fresh process.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

from identity import RUNS, run_one

from tame_warp.experiment import provenance

CLASSIFIER_RUNS = ("tame", "tamr", "tame_reach")  # the ones q_phi scores (VarEA and Random have none)


def bodies(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "bodies.jsonl").read_text().splitlines() if line.strip()]


def compare(a: list[dict], b: list[dict]) -> dict:
    same_tree = [x["morphology"] == y["morphology"] and x["parent_id"] == y["parent_id"] for x, y in zip(a, b)]
    gaps = [
        abs(x["fitness"] - y["fitness"])
        for x, y in zip(a, b)
        if x["fitness"] is not None and y["fitness"] is not None and math.isfinite(x["fitness"])
    ]
    return {
        "bodies": [len(a), len(b)],
        "same_bodies_and_parents": bool(len(a) == len(b) and all(same_tree)),
        "max_fitness_gap": max(gaps) if gaps else None,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    args = ap.parse_args()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in CLASSIFIER_RUNS:
            outs = {}
            for layout in ("packed", "padded"):
                outs[layout] = Path(tmp) / f"{name}-{layout}"
                run_one(RUNS[name] + [f"classifier.layout={layout}"], outs[layout])
            rows[name] = compare(bodies(outs["packed"]), bodies(outs["padded"]))
            print(name, json.dumps(rows[name]), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({**rows, "provenance": provenance()}, indent=1) + "\n")
    return 0 if all(r["same_bodies_and_parents"] for r in rows.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
