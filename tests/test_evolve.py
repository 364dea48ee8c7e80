"""The evolution loop and the `evolve` command: selection, run directory, resume, errors."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from bodies import walker
from commands import run_module

from tame_warp import evolve
from tame_warp.morphology import Morphology

SMOKE = ["preset=smoke", "backend=native", "progress=false"]


def _cli(*words, timeout=600):
    return run_module("tame_warp.evolve", *words, timeout=timeout)


def test_selection_rule_picks_the_spec_parents():
    rng = np.random.default_rng(0)
    ranking = list(range(100, 0, -1))  # body ids, best first
    # 48 bodies: top 6% = 2 members (not > 5): child i mutates rank i
    p = evolve.select_parents(ranking[:48], 24, 3, 0.06, rng)
    assert p == ranking[:24]
    # 120 bodies: top 6% = 7 members: children 0-2 take ranks 0-2, the rest come from the top 7
    p = evolve.select_parents(ranking[:120] + list(range(200, 220)), 24, 3, 0.06, rng)
    assert p[:3] == ranking[:3]
    assert set(p[3:]) <= set(ranking[:8]) and len(set(p[3:])) > 2


def test_every_algo_the_config_accepts_is_a_registered_strategy():
    from tame_warp.config import ConfigError
    from tame_warp.evolve.strategy import strategy_class
    from tame_warp.registry import ALGORITHMS

    assert evolve.algorithms() == ALGORITHMS.names() == ("tame", "tamr", "random", "varea", "nge", "nge_prune")
    for name in ALGORITHMS.names():
        assert strategy_class(name).name == name
    with pytest.raises(ConfigError, match=r"^algo: 'nope' is not one of tame, tamr, random, varea, nge, nge_prune$"):
        strategy_class("nope")


def test_best_body_ranks_non_finite_last_and_keeps_the_first_of_equals():
    from tame_warp.evolve.records import BodyRecord, fitness_columns

    body = walker()
    recs = [BodyRecord(i, None, 0, body, f) for i, f in enumerate([float("nan"), 0.5, float("inf"), 0.7, 0.7])]
    assert evolve.best_body(recs).id == 3
    assert evolve.best_body(recs[:1]).id == 0  # nothing scored: the first body
    cols = fitness_columns(recs)
    assert (
        cols["best_id"] == 3 and cols["best_fitness"] == 0.7 and cols["top5_mean_fitness"] == pytest.approx(0.6333333)
    )


def _check_run_dir(out: Path, scenario: str, algo: str = "tame"):
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["run"]["scenario"] == scenario and cfg["run"]["algo"] == algo
    gens = [json.loads(line) for line in (out / "generations.jsonl").read_text().splitlines()]
    for key in (
        "generation",
        "best_fitness",
        "mean_fitness",
        "n_bodies",
        "seconds",
        "sim_seconds",
        "train_seconds",
        "classifier_accuracy",
    ):
        assert key in gens[-1], key
    bodies = [json.loads(line) for line in (out / "bodies.jsonl").read_text().splitlines()]
    assert [b["id"] for b in bodies] == list(range(len(bodies)))
    for b in bodies:
        Morphology.from_dict(b["morphology"])
        assert b["parent_id"] is None or 0 <= b["parent_id"] < b["id"]
    assert gens[-1]["n_bodies"] == len(bodies)
    best = json.loads((out / "best.json").read_text())
    body = Morphology.from_dict(best["morphology"])
    m = mujoco.MjModel.from_xml_path(str(out / "best.xml"))
    assert m.nu == body.num_joints
    assert (out / "fitness.png").read_bytes()[:4] == b"\x89PNG"
    assert any(f.name.startswith("events.out.tfevents") for f in (out / "tb").iterdir())
    assert (out / "checkpoint.pt").stat().st_size > 0
    return gens, bodies, best


# 2d (the main job) in the quick set; the other scenarios' whole runs with the slow tests
@pytest.mark.parametrize(
    "scenario", ["2d", *(pytest.param(s, marks=pytest.mark.slow) for s in ("3d", "reach", "push", "cheetah"))]
)
def test_smoke_run_directory_for_each_scenario(tmp_path, scenario):
    out = tmp_path / scenario
    p = _cli(f"scenario={scenario}", f"out={out}", *SMOKE)
    assert p.returncode == 0, p.stderr[-2000:]
    gens, bodies, best = _check_run_dir(out, scenario)
    assert len(gens) == 3 and len(bodies) == 16 + 2 * 8
    assert math.isfinite(best["fitness"])
    if scenario == "cheetah":  # structure fixed: every body has the cheetah's topology
        parents = {tuple(n["parent"] for n in b["morphology"]["nodes"]) for b in bodies}
        assert len(parents) == 1


@pytest.mark.parametrize("algo", ["tamr", "random", "varea"])
def test_baseline_algos(tmp_path, algo):
    out = tmp_path / algo
    p = _cli("scenario=reach", f"algo={algo}", f"out={out}", *SMOKE)
    assert p.returncode == 0, p.stderr[-2000:]
    gens, bodies, best = _check_run_dir(out, "reach", algo)
    if algo == "random":
        _check_random(out, gens, bodies, best)
    if algo == "varea":
        _check_varea(out, gens, bodies)
    if algo == "tamr":
        assert len(bodies) == 24 and len(gens) == 1


def _check_random(out, gens, bodies, best):
    """SPEC 5 "Random (a random body)": one body drawn from the run's seed, never simulated or scored."""
    from tame_warp.morphology import sample
    from tame_warp.scenarios import load_scenario

    assert len(bodies) == 1 and len(gens) == 1
    (b,) = bodies
    assert b["fitness"] is None and b["fitness_history"] == [] and b["valid_episodes"] == 0
    assert best["fitness"] is None and gens[0]["best_fitness"] is None and gens[0]["sim_seconds"] == 0.0
    seed = yaml.safe_load((out / "config.yaml").read_text())["run"]["seed"]
    assert b["morphology"] == sample(load_scenario("reach"), np.random.default_rng(seed)).to_dict()


def _check_varea(out, gens, bodies):
    """SPEC 5 VarEA: a body's fitness is the variance of its final states (per coordinate over its
    episodes, ddof 0, averaged over its limbs' xyz), computed here from the states the run stored,
    and the loop ranks bodies by it: with fewer than 6 members in the top 6%, child i of a
    generation mutates rank i."""
    from tame_warp.runs import load_checkpoint

    buf = load_checkpoint(out)["buffer"]
    states, owner, valid = buf["states"].double().numpy(), buf["sample_body"].numpy(), buf["valid"].numpy()
    variance = {}
    for row, body_id in enumerate(buf["body_ids"].tolist()):
        nodes = int(buf["num_nodes"][row])
        mine = states[(owner == row) & valid][:, :nodes]
        variance[body_id] = float(mine.var(axis=0).mean())
    assert len(variance) == len(bodies) and len(set(variance.values())) == len(bodies)
    for b in bodies:
        assert b["fitness_history"] and all(
            f == pytest.approx(variance[b["id"]], rel=1e-9) for _, f in b["fitness_history"]
        )
    population = yaml.safe_load((out / "config.yaml").read_text())["run"]["population"]
    for g in range(len(gens) - 1):
        children = [b for b in bodies if b["generation"] == g + 1]
        scored = [i for i in variance if i < children[0]["id"]]
        ranking = sorted(scored, key=lambda i: -variance[i])
        assert len(children) == population and [c["parent_id"] for c in children] == ranking[:population]


@pytest.mark.slow
def test_kill_and_resume_gives_the_same_bodies(tmp_path):
    words = ["scenario=reach", "generations=4", *SMOKE]
    ref = tmp_path / "ref"
    assert _cli(*words, f"out={ref}").returncode == 0
    out = tmp_path / "killed"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.Popen(
        [sys.executable, "-m", "tame_warp.evolve", *words, f"out={out}"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    gens = out / "generations.jsonl"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if gens.exists() and len(gens.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert len(gens.read_text().splitlines()) < 4, "the run finished before it could be killed"
    p = _cli(*words, f"out={out}", "resume=true")
    assert p.returncode == 0, p.stderr[-2000:]
    assert (out / "bodies.jsonl").read_text() == (ref / "bodies.jsonl").read_text()


@pytest.mark.slow
def test_corrupt_checkpoint_falls_back_to_the_previous(tmp_path):
    words = ["scenario=reach", *SMOKE]
    out = tmp_path / "run"
    assert _cli(*words, f"out={out}", "generations=2").returncode == 0
    ck = out / "checkpoint.pt"
    ck.write_bytes(ck.read_bytes()[: ck.stat().st_size // 3])  # truncated
    p = _cli(*words, f"out={out}", "generations=2", "resume=true")
    assert p.returncode == 0, p.stderr[-2000:]
    assert "unreadable" in p.stdout + p.stderr


@pytest.mark.parametrize(
    "words,needle",
    [
        (["scenario=4d"], "scenario"),
        (["algo=nope"], "algo"),
        (["bogus=1"], "bogus"),
        (["generations=-3"], "generations"),
        (["population=99"], "population"),
        (["rollout.steps=0"], "rollout.steps"),
        (["seed=1,2"], "seed"),
        (["episodes=abc"], "episodes"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, words, needle):
    p = _cli(*words, f"out={tmp_path / 'x'}", "progress=false", timeout=120)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in p.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_existing_run_is_not_overwritten(tmp_path):
    out = tmp_path / "run"
    assert _cli("scenario=reach", f"out={out}", "generations=1", *SMOKE).returncode == 0
    before = (out / "bodies.jsonl").read_text()
    p = _cli("scenario=reach", f"out={out}", "generations=1", *SMOKE)
    assert p.returncode == 2 and "resume=true" in p.stderr
    assert (out / "bodies.jsonl").read_text() == before


@pytest.mark.slow
def test_multirun_sweep_makes_one_run_per_value(tmp_path):
    p = _cli("-m", "seed=0,1", "scenario=reach", "generations=1", f"out={tmp_path / 'sweep'}", *SMOKE)
    assert p.returncode == 0, p.stderr[-2000:]
    dirs = sorted(d.name for d in (tmp_path / "sweep").iterdir())
    assert dirs == ["0_seed=0", "1_seed=1"]
    seeds = [yaml.safe_load((tmp_path / "sweep" / d / "config.yaml").read_text())["run"]["seed"] for d in dirs]
    assert seeds == [0, 1]
    a, b = [(tmp_path / "sweep" / d / "bodies.jsonl").read_text() for d in dirs]
    assert a != b  # different seeds, different bodies
