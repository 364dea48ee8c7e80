"""Fixed-seed smoke runs of every algorithm on the native backend, hashed: the before/after check of a
refactor that must not change behaviour (issue 15). Run it before the change, keep the JSON, run it
after, and compare:

    python benchmarks/identity.py --json /tmp/identity_before.json
    python benchmarks/identity.py --json /tmp/identity_after.json --compare /tmp/identity_before.json

Each run is `python -m tame_warp.evolve preset=smoke seed=0 backend=native threads=1` in a fresh
process (so no state crosses runs); the hashes are of the run's `bodies.jsonl` and `best.json`.
Hashes are machine-bound (torch's float sums depend on the CPU's vector width): compare runs made on
one machine.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tame_warp.experiment import provenance

# the smallest runs that still exercise each algorithm's whole generation (NGE: a few PPO updates).
# nge_steps= / nge_prune_from= are the keys' spellings before they became nge.steps= / nge.prune_from=:
# every commit reads them (newer ones with a note), so one set of words compares any two commits
RUNS = {
    "tame": ["scenario=2d", "algo=tame"],
    "tamr": ["scenario=2d", "algo=tamr"],
    "random": ["scenario=2d", "algo=random"],
    "varea": ["scenario=2d", "algo=varea"],
    "tame_reach": ["scenario=reach", "algo=tame"],
    "nge": ["scenario=2d", "algo=nge", "generations=2", "nge_steps=256"],
    "nge_prune": ["scenario=2d", "algo=nge_prune", "generations=3", "nge_steps=256", "nge_prune_from=1"],
}
FILES = ("bodies.jsonl", "best.json")


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run_one(words: list[str], out: Path) -> dict[str, str]:
    cmd = [
        sys.executable,
        "-m",
        "tame_warp.evolve",
        "preset=smoke",
        "seed=0",
        "backend=native",
        "threads=1",
        "progress=false",
        f"out={out}",
        *words,
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(words)} failed ({proc.returncode}): {proc.stderr.strip()[-400:]}")
    return {name: sha256(out / name) for name in FILES}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True, help="where to write {run: {file: sha256}}")
    ap.add_argument("--compare", help="an earlier JSON of this script: exit 1 if any hash differs")
    ap.add_argument("--only", nargs="*", choices=sorted(RUNS), help="a subset of the runs")
    ap.add_argument(
        "--words",
        nargs="*",
        default=[],
        help="evolve words added to every run (classifier.layout=padded: the padded q_phi)",
    )
    args = ap.parse_args()
    hashes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only or RUNS:
            t0 = time.perf_counter()
            hashes[name] = run_one(RUNS[name] + args.words, Path(tmp) / name)
            print(f"{name}: {time.perf_counter() - t0:.1f} s", flush=True)
    Path(args.json).write_text(json.dumps({**hashes, "provenance": provenance()}, indent=1) + "\n")
    if args.compare:
        before = json.loads(Path(args.compare).read_text())
        diff = [f"{n}/{f}" for n in hashes for f in FILES if before.get(n, {}).get(f) != hashes[n][f]]
        print("identical" if not diff else "DIFFERENT: " + ", ".join(diff))
        return 1 if diff else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
