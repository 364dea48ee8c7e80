"""Where a record's best bodies end their primitive episodes, on both backends: the spread that
VarEA's fitness (the variance of the final states, SPEC 5) rewards.

    python benchmarks/final_spread.py studies/record/gpu_ablations 2d-varea-s1 2d-varea-s2 2d-tame-s2 \
        --json benchmarks/results/epyc_final_spread_2d.json

Per cell: its best body (best.json) runs `--episodes` primitive episodes (one rollout stream,
`--seed`; terrain drawn from it as in evolution) on the native backend (MuJoCo C, float64: the
release's physics) and on mjwarp (the Warp CPU device unless --device); per backend the valid
episodes, VarEA's score of them (the per-coordinate variance of the final limb positions over
episodes, averaged), the root's final x range and the highest final |z| of any limb.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tame_warp import morphology as M
from tame_warp.experiment import provenance, provenance_line
from tame_warp.rollout import collect
from tame_warp.scenarios import load_scenario

BACKENDS = ("native", "mjwarp")


def spread(body: M.Morphology, scenario: str, episodes: int, seed: int, device: str) -> dict[str, dict]:
    sc = load_scenario(scenario)
    out = {}
    for backend in BACKENDS:
        r = collect([body], sc, episodes, np.random.default_rng(seed), backend=backend, device=device)
        st, valid = r.states[0], r.valid[0]
        ok = st[valid]
        out[backend] = {
            "valid": int(valid.sum()),
            "variance": float(ok.var(axis=0).mean()) if len(ok) else None,
            "root_x": [float(st[:, 0, 0].min()), float(st[:, 0, 0].max())],
            "max_abs_z": float(np.abs(st[:, :, 2]).max()),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("record", help="a study record (its runs/<cell>/best.json)")
    ap.add_argument("cells", nargs="+", help="cell names, e.g. 2d-varea-s1")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="cpu", help="mjwarp's Warp device (default cpu)")
    ap.add_argument("--json", help="also write the rows here")
    a = ap.parse_args(argv)
    if a.episodes < 1:
        print(f"error: --episodes: {a.episodes} is out of range [1, 100000]", file=sys.stderr)
        return 2
    rows = []
    print(provenance_line(sys.argv))
    print("| cell | backend | valid | final-state variance | root x range (m) | max final limb z (m) |")
    print("|---|---|---|---|---|---|")
    for cell in a.cells:
        path = Path(a.record) / "runs" / cell / "best.json"
        if not path.is_file():
            print(f"error: cells: {str(path)!r} is not a file (a finished cell's best body)", file=sys.stderr)
            return 2
        best = json.loads(path.read_text())
        body = M.Morphology.from_dict(best["morphology"])
        row = {"cell": cell, "fitness": best["fitness"], **spread(body, body.scenario, a.episodes, a.seed, a.device)}
        rows.append(row)
        for b in BACKENDS:
            r = row[b]
            print(
                f"| {cell} | {b} | {r['valid']} | {r['variance']:.4g} | {r['root_x'][0]:.1f} to {r['root_x'][1]:.1f} "
                f"| {r['max_abs_z']:.1f} |",
                flush=True,
            )
    if a.json:
        Path(a.json).write_text(json.dumps({"provenance": provenance(sys.argv), "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
