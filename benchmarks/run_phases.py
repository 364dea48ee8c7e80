"""Where a whole evolution run's wall time goes, phase by phase (issue 32's host profile).

    python benchmarks/run_phases.py --json OUT.json -- scenario=2d device=cuda:0 out=/tmp/run2d

Runs `python -m tame_warp.evolve <words>` in this process, with timers around what a generation
does: every rollout's phases (`Rollouts.phase_seconds`: build, upload, data, capture, step,
gather), q_phi's training and the fitness of every stored body, and the records (the run
directory's files and the checkpoint, which follow each generation's row). Also timed: the imports, the start-up before the first
rollout, and the first rollout's extra (Warp loading or compiling its modules: its capture minus
a warm capture). Prints one table and writes the JSON (with this command line and the git commit).
"""

from __future__ import annotations

import time

T_START = time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

PHASES = ("build", "upload", "data", "capture", "step", "gather")
RECORDS = ("outputs", "checkpoint")  # after each generation's row: outside its `seconds`


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, required=True)
    ap.add_argument("words", nargs="+", help="the evolve command's key=value words")
    a = ap.parse_args()

    t0 = time.perf_counter()
    import torch  # noqa: F401
    import warp  # noqa: F401

    import tame_warp.classifier as classifier
    import tame_warp.evolve.loop as loop
    import tame_warp.evolve.tame as tame
    import tame_warp.fitness as fitness_module
    from tame_warp.evolve.command import main as evolve
    from tame_warp.experiment import provenance

    imports = time.perf_counter() - t0

    per_gen: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    state = {"generation": "start", "first_rollout_at": None}

    def timed(owner, name, phase):
        original = getattr(owner, name)

        def wrapper(*args, **kwargs):
            t = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                per_gen[state["generation"]][phase] += time.perf_counter() - t

        setattr(owner, name, wrapper)

    collect = tame.collect

    def collect_timed(*args, **kwargs):
        if state["first_rollout_at"] is None:
            state["first_rollout_at"] = time.perf_counter()
        r = collect(*args, **kwargs)
        for k, v in r.phase_seconds.items():
            per_gen[state["generation"]][k] += v
        return r

    tame.collect = collect_timed
    timed(classifier.Trainer, "train", "train")
    timed(fitness_module, "fitness", "score")
    timed(loop.Evolution, "write_outputs", "outputs")
    timed(loop.Evolution, "checkpoint", "checkpoint")

    # each generation's label: set when the strategy starts it
    original_generation = tame.TAME.generation

    def generation_labelled(self, g, t):
        state["generation"] = g
        return original_generation(self, g, t)

    tame.TAME.generation = generation_labelled
    original_begin = tame.TAME.begin

    def begin_labelled(self):
        state["generation"] = "init"
        return original_begin(self)

    tame.TAME.begin = begin_labelled

    t_main = time.perf_counter()
    interrupted = False
    try:
        rc = evolve(a.words)
    except KeyboardInterrupt:  # `timeout -s INT`: keep what the finished generations measured
        rc, interrupted = 0, True
    t_end = time.perf_counter()
    if rc != 0:
        raise SystemExit(f"evolve exited {rc}")

    out = Path(next(w.split("=", 1)[1] for w in a.words if w.startswith("out=")))
    rows = [json.loads(line) for line in (out / "generations.jsonl").read_text().splitlines()]
    gens = [g for g in per_gen if isinstance(g, int) and g < len(rows)]  # an interrupted one is left out
    total = {p: sum(per_gen[g].get(p, 0.0) for g in gens) for p in (*PHASES, "train", "score", *RECORDS)}
    init = dict(per_gen.get("init", {}))
    warm_capture = sorted(per_gen[g].get("capture", 0.0) for g in gens)[len(gens) // 2] if gens else 0.0
    gen_seconds = sum(r["seconds"] for r in rows)
    result = {
        "provenance": provenance(),
        "device": device_name(a.words),
        "generations": len(rows),
        "interrupted": interrupted,
        "wall_s": t_end - T_START,
        "imports_s": imports,
        "startup_s": (state["first_rollout_at"] or t_main) - T_START,  # process start -> first rollout
        "main_to_first_rollout_s": (state["first_rollout_at"] or t_main) - t_main,
        "initial_population": init,
        "first_rollout_extra_s": init.get("capture", 0.0) - warm_capture,
        "generations_s": gen_seconds,
        "per_phase_s": total,
        "per_generation_s": {p: v / max(1, len(gens)) for p, v in total.items()},
        # in the rows' seconds but in none of the timed phases (parent selection, mutation, row)
        "other_in_generations_s": gen_seconds - sum(v for p, v in total.items() if p not in RECORDS),
        "outside_generations_s": (t_end - T_START) - gen_seconds - sum(init.values()),
        "rows": [{k: r.get(k) for k in ("generation", "seconds", "sim_seconds", "train_seconds")} for r in rows],
        "phases_by_generation": {str(g): dict(v) for g, v in per_gen.items()},
    }
    a.json.parent.mkdir(parents=True, exist_ok=True)
    a.json.write_text(json.dumps(result, indent=1))
    print(f"{result['device']}: {' '.join(a.words)}; commit {result['provenance']['commit'][:10]}")
    print("| phase | total (s) | per generation (s) |\n|---|---|---|")
    for p, v in total.items():
        print(f"| {p} | {v:.1f} | {v / max(1, len(gens)):.3f} |")
    keys = ("imports_s", "startup_s", "first_rollout_extra_s", "generations_s", "other_in_generations_s")
    for k in (*keys, "outside_generations_s", "wall_s"):
        print(f"| {k} | {result[k]:.1f} | |")
    print("initial population:", {k: round(v, 2) for k, v in init.items()})


def device_name(words: list[str]) -> str:
    dev = next((w.split("=", 1)[1] for w in words if w.startswith("device=")), "cpu")
    if dev.startswith("cuda"):
        import torch

        return torch.cuda.get_device_name(0)
    return "cpu"


if __name__ == "__main__":
    main()
