"""The study on Ray (tame_warp.study) and its tables (tame_warp.table).

One real 2 x 2 x 2 grid (reach, 2d x random, tame x 2 seeds, studies/smoke.yaml) on a local Ray
with 2 CPUs is killed after its first finished run, resumed, has one run that fails (retried
once, both failures recorded), and is finished by a third call; the table's cells are checked on
it and, exactly, on hand-made run directories.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from tame_warp import study, table
from tame_warp.config import run_from_words, to_dict

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "studies" / "smoke.yaml"
GRID = {f"{s}-{a}-s{k}" for s in ("reach", "2d") for a in ("random", "tame") for k in (0, 1)}
POISONED = "2d-tame-s1"


def _study(path: Path, *words: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tame_warp.study", str(path), *words],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _finished(out: Path) -> set[str]:
    return {p.parent.parent.name for p in (out / "runs").glob("*/eval/eval.json")}


def _session(sid: int) -> list[int]:
    """Live processes of session `sid` (the study's driver started it)."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z" and int(fields[3]) == sid:
                pids.append(int(d.name))
    return pids


def _kill_session(sid: int, timeout: float = 60) -> None:
    t0 = time.time()
    while (pids := _session(sid)) and time.time() - t0 < timeout:
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        time.sleep(0.2)
    assert not _session(sid), "the killed study's processes did not end"


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """Kill, resume (one poisoned run fails twice), fix and finish the smoke grid."""
    out = tmp_path_factory.mktemp("study") / "smoke"
    # a stray file in one run's eval folder: evaluate refuses that folder, so that run fails
    poison = out / "runs" / POISONED / "eval" / "stray.txt"
    poison.parent.mkdir(parents=True)
    poison.write_text("not an evaluation")
    words = [f"out={out}"]
    p = subprocess.Popen(
        [sys.executable, "-m", "tame_warp.study", str(SMOKE), *words],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    t0 = time.time()
    while not _finished(out) and p.poll() is None and time.time() - t0 < 400:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)  # the driver, and the Ray it started, all at once
    p.wait()
    _kill_session(p.pid)  # Ray's workers have process groups of their own (same session): gone too
    before = _finished(out)
    stamps = {r: (out / "runs" / r / "eval" / "eval.json").stat().st_mtime_ns for r in before}
    second = _study(SMOKE, *words)
    poison.unlink()
    third = _study(SMOKE, *words)
    return {"out": out, "before": before, "stamps": stamps, "second": second, "third": third}


@pytest.mark.slow
def test_killed_study_resumes_without_redoing_finished_runs(grid):
    out, before = grid["out"], grid["before"]
    assert 1 <= len(before) < len(GRID), "the kill came after the first finished run and before the last"
    second = grid["second"]
    assert f"{len(before)} finished earlier (skipped)" in second.stdout, second.stdout + second.stderr
    for r in before:  # not redone: the finished evaluation files are the very same
        assert (out / "runs" / r / "eval" / "eval.json").stat().st_mtime_ns == grid["stamps"][r]
    assert _finished(out) == GRID
    status = json.loads((out / "status.json").read_text())
    assert set(status) == GRID and all(v["state"] == "finished" for v in status.values())


@pytest.mark.slow
def test_failed_run_is_retried_once_and_recorded(grid):
    out, second, third = grid["out"], grid["second"], grid["third"]
    assert second.returncode == 1, second.stdout + second.stderr
    rows = [json.loads(x) for x in (out / "failures.jsonl").read_text().splitlines()]
    mine = [r for r in rows if r["run"] == POISONED]
    assert [r["attempt"] for r in mine][-2:] == [1, 2] and len(mine) == len(rows)
    assert all(r["stage"] == "eval" and "RunDirError" in r["error"] and "\n" not in r["error"] for r in mine)
    assert all("Traceback" in (out / r["traceback"]).read_text() for r in mine)
    # the third call only runs the fixed run
    assert third.returncode == 0, third.stdout + third.stderr
    assert f"{len(GRID) - 1} finished earlier (skipped), 1 to run" in third.stdout
    assert (out / "runs" / POISONED / "evolved.json").is_file()


@pytest.mark.slow
def test_grid_table_has_the_right_cells(grid):
    out = grid["out"]
    assert (out / "results.md").is_file()
    rows = list(csv.DictReader((out / "results.csv").open()))
    t1 = {(r["env"], r["method"]): r for r in rows if r["table"] == "table1"}
    assert {m for (_, m) in t1} >= {"tame", "tamr", "random", "nge", "nge_prune", "human"}
    for key, r in t1.items():
        if key in {(s, a) for s in ("reach", "2d") for a in ("random", "tame")}:
            assert r["finished"] == "2" and r["seeds"] == "0 1", (key, r)
        else:
            assert r["runs"] == "0" and r["mean"] == "", (key, r)
    md = (out / "results.md").read_text()
    assert "| 2d | " in md and "/ 700 ± 43 |" in md  # ours next to the paper's
    runs = list(csv.DictReader((out / "runs.csv").open()))
    assert {r["run"] for r in runs} == GRID and all(r["finished"] == "True" for r in runs)
    assert all(float(r["evolve_seconds"]) >= 0 for r in runs)


# ---- the table on hand-made runs ------------------------------------------------------------


def _fake_run(root: Path, name: str, words: list[str], score, seconds=(10.0, 20.0)) -> Path:
    rd = root / "runs" / name
    (rd / "eval").mkdir(parents=True)
    cfg, sc, ov = run_from_words(words)
    (rd / "config.yaml").write_text(yaml.safe_dump(json.loads(json.dumps(to_dict(cfg, sc, ov)))))
    (rd / "generations.jsonl").write_text(
        json.dumps({"generation": 0, "seconds": seconds[0], "initial_sim_seconds": seconds[1]}) + "\n"
    )
    (rd / "eval" / "eval.json").write_text(
        json.dumps(
            {
                "scenario": cfg.scenario,
                "body": name,
                "score": score,
                "tasks": {"t": {"max_ma25_return": score, "seconds": 36.0}},
            }
        )
    )
    return rd


def test_table_cells_means_standard_errors_and_ablations(tmp_path):
    for seed, score in enumerate((100.0, 200.0, 300.0)):
        _fake_run(tmp_path, f"2d-tame-s{seed}", ["scenario=2d", f"seed={seed}"], score)
    _fake_run(tmp_path, "2d-tamr-s0", ["scenario=2d", "algo=tamr"], 50.0)
    _fake_run(tmp_path, "2d-varea-s0", ["scenario=2d", "algo=varea"], 360.0)
    _fake_run(tmp_path, "2d-swap-s0", ["scenario=2d", "primitive=constant"], 1.0)
    _fake_run(tmp_path, "reach-swap-s0", ["scenario=reach", "primitive=cosine"], 2.0)
    _fake_run(tmp_path, "reach-same-s0", ["scenario=reach", "primitive=constant"], 3.0)  # its own: not swapped
    _fake_run(tmp_path, "2d-both-s0", ["scenario=2d", "terrain=false", "classifier.reset_every=0"], 4.0)
    _fake_run(tmp_path, "2d-lam-s0", ["scenario=2d", "lam=1.0", "same_primitive=true"], 5.0)
    _fake_run(tmp_path, "2d-noscore-s0", ["scenario=2d", "algo=random"], None)
    human = tmp_path / "runs" / "2d-human-s0" / "eval"
    human.mkdir(parents=True)
    (human / "eval.json").write_text(
        json.dumps({"scenario": "2d", "body": "cheetah", "score": 800.0, "seed": 0, "tasks": {}})
    )
    table.write(tmp_path)
    rows = {(r["table"], r["env"], r["method"]): r for r in csv.DictReader((tmp_path / "results.csv").open())}
    tame = rows[("table1", "2d", "tame")]
    assert (tame["n"], float(tame["mean"]), float(tame["se"])) == ("3", 200.0, pytest.approx(100 / 3**0.5))
    assert float(tame["evolve_hours"]) == pytest.approx(30 / 3600) and float(tame["eval_hours"]) == 0.01
    assert float(tame["paper_mean"]) == 700 and float(tame["paper_se"]) == 43
    assert rows[("table1", "2d", "tamr")]["n"] == "1" and rows[("table1", "2d", "tamr")]["se"] == ""
    assert float(rows[("table1", "2d", "human")]["mean"]) == 800
    assert rows[("table1", "2d", "random")]["finished"] == "1" and rows[("table1", "2d", "random")]["n"] == "0"
    assert rows[("table1", "2d", "nge")]["runs"] == "0"  # a column before any NGE run exists
    assert float(rows[("ablations", "2d", "varea")]["mean"]) == 360
    assert float(rows[("ablations", "2d", "varea")]["paper_mean"]) == 360
    assert float(rows[("ablations", "2d", "swapped_primitive")]["mean"]) == 1
    assert float(rows[("ablations", "reach", "swapped_primitive")]["mean"]) == 2
    assert float(rows[("ablations", "reach", "tame")]["mean"]) == 3
    assert float(rows[("ablations", "2d", "no_terrain+no_resets")]["mean"]) == 4
    assert float(rows[("ablations", "2d", "same_primitive+lambda_1")]["mean"]) == 5
    assert rows[("ablations", "2d", "tame")]["n"] == "3"  # plain TAME is the ablations' reference row
    assert ("table1", "2d", "varea") not in rows or rows[("table1", "2d", "varea")]["runs"] == "0"
    md = (tmp_path / "results.md").read_text()
    assert "| 2d | 200 ± 58 (3) / 700 ± 43 |" in md
    assert "| no terrain + no resets |" in md and "| VarEA |" in md


def test_plan_grid_ablations_and_human():
    cfg = study.parse_study(
        {
            "scenarios": ["2d", "reach", "3d"],
            "algos": ["tame", "human"],
            "seeds": [3],
            "ablations": list(study.ABLATIONS),
            "evolve": {"generations": 2},
        }
    )
    ids = [s.id for s in study.plan(cfg)]
    assert "3d-human-s3" not in ids and "2d-human-s3" in ids and "reach-human-s3" in ids
    assert "reach-tame-no_terrain-s3" not in ids and "2d-tame-no_terrain-s3" in ids  # arms have no terrain
    specs = {s.id: s for s in study.plan(cfg)}
    assert specs["2d-tame-swapped_primitive-s3"].evolve["primitive"] == "constant"
    assert specs["reach-tame-swapped_primitive-s3"].evolve["primitive"] == "cosine"
    assert specs["2d-varea-s3"].evolve["algo"] == "varea" and specs["2d-human-s3"].body == "cheetah"
    assert specs["reach-human-s3"].body == "reacher" and specs["reach-human-s3"].evolve is None
    # the record (study.json, study.resolved.yaml) keeps the cell as the words of its evolve command
    assert "primitive=constant" in specs["2d-tame-swapped_primitive-s3"].to_dict()["evolve_words"]
    assert specs["reach-human-s3"].to_dict()["evolve_words"] is None
    dev, ncpu, ngpu = study.resources(cfg, gpus_in_cluster=1.0)
    assert (dev, ncpu, ngpu) == ("cuda", 1.0, 1 / study.DEFAULT_RUNS_PER_GPU)
    assert study.resources(cfg, 0.0) == ("cpu", 1.0, 0.0)


@pytest.mark.parametrize(
    "body, field",
    [
        ("bogus: 1", "bogus"),
        ("scenarios: [moon]", "scenarios"),
        ("algos: [tame, magic]", "algos"),
        ("seeds: -1", "seeds"),
        ("seeds: [1, 1]", "seeds"),
        ("evolve: {generations: -1}", "evolve.generations"),
        ("evolve: {seed: 3}", "evolve.seed"),
        ("evolve: {nope: 3}", "evolve.nope"),
        ("eval: {steps: 0}", "eval.steps"),
        ("eval: {speed: 1}", "eval.speed"),
        ("eval: {envs: 512}", "eval.envs"),  # 992 steps a world at 500k: no whole 1000-step episode counts
        ("per_scenario: {2d: {eval: {envs: 300}}}", "per_scenario.2d.eval.envs"),
        ("per_scenario: {3d: {}}", "per_scenario.3d"),
        ("per_scenario: {2d: {eval: {tasks: [fly]}}}", "per_scenario.2d.eval.tasks"),
        ("ablations: [no_legs]", "ablations"),
        ("device: tpu", "device"),
        ("runs_per_gpu: 0", "runs_per_gpu"),
        ("cpus_per_run: zero", "cpus_per_run"),
        ("retries: -1", "retries"),
        ("[1, 2]", "study"),
    ],
)
def test_bad_study_yaml_is_one_line_and_exit_2(tmp_path, capsys, body, field):
    path = tmp_path / "s.yaml"
    base = "scenarios: [2d]\n" if not body.startswith(("scenarios", "[")) else ""
    path.write_text(base + body + "\n")
    assert study.main([str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {field}: "), err


@pytest.mark.slow
def test_bad_input_on_the_command_line(tmp_path):
    r = _study(tmp_path / "missing.yaml", timeout=120)
    assert (
        r.returncode == 2 and r.stderr.strip().startswith("error: study: ") and len(r.stderr.strip().splitlines()) == 1
    )
    r = _study(SMOKE, "seeds=zero", timeout=120)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [r.stderr.strip()] and "error: seeds: " in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "tame_warp.table", str(tmp_path / "none")], capture_output=True, text=True
    )
    assert r.returncode == 2 and r.stderr.startswith("error: study: ")


def test_command_line_overrides_use_the_word_grammar(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("scenarios: [2d]\nout: studies/x\nevolve: {generations: 2}\n")
    cfg = study.load_study(
        path, ["seeds=[0,3]", "evolve.population=4", "address=ray://1.2.3.4:10001", "eval.tasks=[forward]", "out="]
    )
    assert cfg.seeds == [0, 3] and cfg.evolve == {"generations": 2, "population": 4}
    assert cfg.address == "ray://1.2.3.4:10001" and cfg.eval == {"tasks": ["forward"]}
    assert cfg.out == f"studies/{path.stem}"  # out= is null, as an empty YAML value: the default
    spec = study.plan(cfg)[0]
    assert spec.evolve == {
        "generations": 2,
        "population": 4,
        "scenario": "2d",
        "algo": "tame",
        "seed": 0,
        "progress": False,
    }
    with pytest.raises(study.ConfigError, match=r"^seeds: several values given; this command takes one$"):
        study.load_study(path, ["seeds=0,1"])
    with pytest.raises(study.ConfigError, match=r"^runs_per_gpu: an integer in \[1, 256\]$"):
        study.load_study(path, ["runs_per_gpu=0.5"])
