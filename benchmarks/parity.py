"""Backend parity (SPEC 9) measured over sampled bodies: mjwarp (the Warp CPU device, or --device cuda:0) vs native, next to chaos.

    python benchmarks/parity.py [--bodies 216] [--episodes 32] [--seed 0] [--flat] [--step] [--out FILE.json]
        [--cache DIR [--sets native,mjwarp]]

--cache keeps each of the four rollout sets (native, mjwarp, chaos, mjwarp_chaos) in DIR once made
(the mjwarp ones under their Warp device; a cache is only valid for the code that made it) and
reuses it: a long measurement (3d on the columns: ~900 static boxes a body) resumes after a
kill, and with --sets its sets can be made by separate processes (one per core, or the mjwarp
ones on a GPU); the comparison runs once all four are there.

Per scenario (2d, 3d, reach, push): sample bodies (and their terrains: the release's box columns),
draw labels, and roll the same episodes out: native (float64 MuJoCo C, each body in its own
model), mjwarp on the Warp CPU device (float32, padded population models), mjwarp again started
1e-6 apart (mjwarp's own chaos at float32 scale: `divergence.FLOAT32_CHAOS_START`) and native
again started 1e-7 apart (the float64 physics' own chaos, for reference). Reports:

- whole episodes: the distribution over bodies (median, p90, max) of the final-state error
  relative to motion (`tame_warp.divergence`), mjwarp vs native next to mjwarp's chaos;
- the ranking: bodies in populations of 24; per population one q_phi trained on the native
  episodes (the scenario's epochs) scores every body's fitness on the native, the mjwarp and the
  mjwarp-chaos episodes; Spearman rank correlation of native vs mjwarp next to mjwarp vs its
  chaos (mean over populations);
- `parity`: mjwarp-vs-native within 2x the chaos at the median and the 90th percentile, and its
  rank correlation within 0.05 of the chaos's.

--step instead steps both engines once from shared states (`divergence.step_agreement`).
"""

from __future__ import annotations

import argparse
import json
import pickle
import time
from pathlib import Path

import numpy as np

from tame_warp import morphology as M
from tame_warp import scene
from tame_warp.classifier import ClassifierBuffer, Trainer
from tame_warp.divergence import FLOAT32_CHAOS_START, chaos_rollouts, compare, step_agreement
from tame_warp.experiment import provenance
from tame_warp.fitness import fitness
from tame_warp.rollout import collect
from tame_warp.scenarios import load_scenario

FLOOR = 1e-4  # relative error float32 stepping reaches on bodies with no chaos to speak of
FACTOR = 2.0
RANK_SLACK = 0.05  # SPEC 9 / issue: rank correlation within 0.05 of the chaos's
POPULATION = 24


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def buffer_of(sc, bodies, r, lo: int, hi: int) -> ClassifierBuffer:
    buf = ClassifierBuffer(sc)
    part = type(r)(r.labels[lo:hi], r.states[lo:hi], r.valid[lo:hi], r.backend, r.device)
    buf.add_rollouts(list(range(hi - lo)), bodies[lo:hi], part)
    return buf


def ranking(sc, bodies, native, warp, warp_chaos, seed: int) -> dict:
    """Per population of 24: one q_phi trained on native episodes, fitness on each set alike."""
    epochs = {"arm": 10}.get(sc.kind, 15)
    backends, chaos = [], []
    for lo in range(0, len(bodies) - POPULATION + 1, POPULATION):
        hi = lo + POPULATION
        bufs = [buffer_of(sc, bodies, r, lo, hi) for r in (native, warp, warp_chaos)]
        trainer = Trainer.fresh(bufs[0], seed=seed + lo)
        trainer.train(bufs[0], epochs, generator=seed + lo)
        f = [fitness(trainer.model, b, sc, noise_seed=seed).fitness for b in bufs]
        ok = np.isfinite(f[0]) & np.isfinite(f[1]) & np.isfinite(f[2])
        backends.append(spearman(f[0][ok], f[1][ok]))
        chaos.append(spearman(f[1][ok], f[2][ok]))
    return {
        "populations": len(backends),
        "spearman_mjwarp_vs_native": float(np.mean(backends)),
        "spearman_mjwarp_chaos": float(np.mean(chaos)),
        "per_population": [backends, chaos],
    }


def sample_case(name: str, n: int, episodes: int, seed: int, overrides=()):
    """The scenario, n sampled bodies, a terrain each (None without) and their episodes' labels."""
    sc = load_scenario(name, list(overrides))
    rng = np.random.default_rng(seed)
    bodies = [M.sample(sc, rng) for _ in range(n)]
    terrains = [scene.sample_terrain(sc, rng) for _ in bodies]
    labels = [rng.integers(0, 4, size=(episodes, b.num_joints)) for b in bodies]
    return sc, bodies, terrains, labels


SETS = ("native", "mjwarp", "chaos", "mjwarp_chaos")


def make_set(which: str, sc, bodies, terrains, labels, episodes: int, device: str):
    """One of the four rollout sets of the same episodes (`SETS`)."""
    if which == "native":
        return collect(
            bodies, sc, episodes, np.random.default_rng(1), backend="native", labels=labels, terrains=terrains
        )
    if which == "mjwarp":
        return collect(
            bodies,
            sc,
            episodes,
            np.random.default_rng(1),
            backend="mjwarp",
            device=device,
            labels=labels,
            terrains=terrains,
            slots=24,
        )
    if which == "chaos":
        return chaos_rollouts(bodies, sc, labels, terrains)
    return chaos_rollouts(
        bodies, sc, labels, terrains, backend="mjwarp", device=device, slots=24, start=FLOAT32_CHAOS_START
    )


def measure(
    name: str,
    n: int,
    episodes: int,
    seed: int,
    overrides=(),
    device: str = "cpu",
    cache: Path | None = None,
    sets: tuple[str, ...] = SETS,
) -> dict | None:
    """The parity row of one scenario; None when `sets` leaves some of the four sets to other runs."""
    sc, bodies, terrains, labels = sample_case(name, n, episodes, seed, overrides)
    made: dict = {}
    seconds: dict[str, float] = {}
    tag = f"{name}{'_flat' if overrides else ''}_b{n}_e{episodes}_s{seed}"
    for which in SETS:
        # mjwarp sets are named by their Warp device: a CPU-made set never stands in for a GPU's
        name_of = f"{which}-{device.replace(':', '')}" if which.startswith("mjwarp") else which
        path = cache / f"{tag}_{name_of}.pkl" if cache else None
        if path is not None and path.exists():
            with open(path, "rb") as f:
                made[which], seconds[which] = pickle.load(f)
            continue
        if which not in sets:
            continue
        t0 = time.perf_counter()
        made[which] = make_set(which, sc, bodies, terrains, labels, episodes, device)
        seconds[which] = round(time.perf_counter() - t0, 1)
        if path is not None:
            with open(path, "wb") as f:
                pickle.dump((made[which], seconds[which]), f)
        print(f"{tag}: {which} in {seconds[which]} s", flush=True)
    if len(made) < len(SETS):
        return None
    native, warp, chaos, warp_chaos = (made[w] for w in SETS)
    backends, own = compare(native, warp, sc), compare(native, chaos, sc)
    own_warp = compare(warp, warp_chaos, sc)
    rank = ranking(sc, bodies, native, warp, warp_chaos, seed)
    med, p90 = (float(np.percentile(c.errors, q)) for c in (backends,) for q in (50, 90))
    cmed, cp90 = (float(np.percentile(own_warp.errors, q)) for q in (50, 90))
    parity = bool(
        med <= FACTOR * max(cmed, FLOOR)
        and p90 <= FACTOR * max(cp90, FLOOR)
        and rank["spearman_mjwarp_vs_native"] >= rank["spearman_mjwarp_chaos"] - RANK_SLACK
    )
    worse = backends.errors > np.maximum(FACTOR * own_warp.errors, FLOOR)
    return {
        "scenario": name,
        "overrides": list(overrides),
        "mjwarp_device": warp.device,
        "terrain": sc.terrain.form if sc.terrain.kind != "none" else "none",
        "bodies": n,
        "episodes": episodes,
        "native_seconds": seconds["native"],
        "mjwarp_seconds": seconds["mjwarp"],
        "chaos_seconds": seconds["chaos"],
        "mjwarp_chaos_seconds": seconds["mjwarp_chaos"],
        "invalid_episodes": {"native": native.n_invalid, "mjwarp": warp.n_invalid},
        "mjwarp_vs_native": backends.summary(),
        "mjwarp_chaos_1e-6": own_warp.summary(),
        "native_chaos_1e-7": own.summary(),
        "ranking": rank,
        "parity": parity,
        "bodies_beyond_2x_mjwarp_chaos": int(worse.sum()),
        "worst": [int(i) for i in np.argsort(backends.errors / np.maximum(own_warp.errors, FLOOR))[::-1][:5]],
    }


def measure_steps(name: str, n: int, episodes: int, seed: int, overrides=()) -> dict:
    """--step: the same bodies, terrains and labels as `measure`; both engines step once from the
    native episodes' states every 25 steps (`tame_warp.divergence.step_agreement`)."""
    sc, bodies, terrains, labels = sample_case(name, n, episodes, seed, overrides)
    t0 = time.perf_counter()
    per_body = [step_agreement(b, sc, lab, terrain=t) for b, lab, t in zip(bodies, labels, terrains)]
    dqvel = np.array([a.dqvel.max() for a in per_body])
    dqpos = np.array([a.dqpos.max() for a in per_body])
    # per body, over its states where both engines have the same contacts and no centre lines meet
    clean = np.array([a.dqvel[a.clean].max(initial=0) for a in per_body])
    return {
        "scenario": name,
        "overrides": list(overrides),
        "bodies": n,
        "episodes": episodes,
        "states": int(sum(a.dqvel.size for a in per_body)),
        "seconds": round(time.perf_counter() - t0, 1),
        "dqvel_body_max": {
            "median": float(np.median(dqvel)),
            "p90": float(np.percentile(dqvel, 90)),
            "max": float(dqvel.max()),
        },
        "dqpos_max": float(dqpos.max()),
        "bodies_with_missing_contacts": int(sum(a.missing_contacts.any() for a in per_body)),
        "bodies_with_crossing": int(sum(a.crossing.any() for a in per_body)),
        "bodies_over_1e-2": int((dqvel > 1e-2).sum()),
        "bodies_with_contact_births": int(sum(a.births.any() for a in per_body)),
        "clean_bodies_over_1e-2": int(sum(a.dqvel[a.clean].max(initial=0) > 1e-2 for a in per_body)),
        "clean_dqvel_max": float(max(a.dqvel[a.clean].max(initial=0) for a in per_body)),
        "clean_dqvel_body_max": {
            "median": float(np.median(clean)),
            "p90": float(np.percentile(clean, 90)),
            "max": float(clean.max()),
        },
        "worst": [int(i) for i in np.argsort(dqvel)[::-1][:5]],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bodies", type=int, default=216, help="9 populations of 24")
    ap.add_argument("--episodes", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenarios", default="2d,3d,reach,push")
    ap.add_argument("--flat", action="store_true", help="terrain.kind=none for the locomotion scenarios")
    ap.add_argument("--step", action="store_true", help="one-step agreement from shared states instead")
    ap.add_argument("--device", default="cpu", help="Warp device of the mjwarp rollouts (cpu, cuda:0)")
    ap.add_argument("--out")
    ap.add_argument("--cache", help="a folder keeping each rollout set once made (resumable, splittable)")
    ap.add_argument("--sets", default=",".join(SETS), help=f"which sets this run makes: {','.join(SETS)}")
    a = ap.parse_args()
    sets = tuple(a.sets.split(","))
    if not set(sets) <= set(SETS):
        ap.error(f"--sets: {a.sets!r}: each must be one of {', '.join(SETS)}")
    if sets != SETS and not a.cache:
        ap.error("--sets: a subset of the sets needs --cache (the others are made by other runs)")
    cache = Path(a.cache) if a.cache else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in a.scenarios.split(","):
        over = ["terrain.kind=none"] if a.flat and name in ("2d", "3d", "cheetah") else []
        if a.step:
            row = measure_steps(name, a.bodies, a.episodes, a.seed, over)
        else:
            row = measure(name, a.bodies, a.episodes, a.seed, over, a.device, cache, sets)
        if row is None:
            continue
        print(json.dumps(row), flush=True)
        rows.append(row)
    if a.out and rows:
        with open(a.out, "w") as f:
            json.dump({"rows": rows, "provenance": provenance()}, f, indent=1)


if __name__ == "__main__":
    main()
