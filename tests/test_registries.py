"""Each kind of thing has one list, and it is the registry (issue 26): adding a scenario is adding
a YAML file, adding an algorithm is registering a strategy; nothing else is edited."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest

from tame_warp import evolve, experiment
from tame_warp import morphology as M
from tame_warp.config import (
    ConfigError,
    build,
    flat_run,
    run_from_words,
    run_keys,
)
from tame_warp.evolve.records import generation_row
from tame_warp.evolve.resume import recorded_run, resumed_config
from tame_warp.evolve.strategy import Strategy, register
from tame_warp.registry import ALGORITHMS
from tame_warp.scenarios import SCENARIO_PATH_ENV, load_scenario, scenario_from_dict, scenario_names
from tame_warp.schema import usage
from tame_warp.study import parse_study, plan

BUILT_IN = ("2d", "3d", "cheetah", "push", "reach")


def test_the_scenarios_are_the_yaml_files():
    here = Path(__file__).resolve().parents[1] / "scenarios"
    assert scenario_names() == BUILT_IN == tuple(sorted(p.stem for p in here.glob("*.yaml")))


@pytest.fixture
def flat_scenario(tmp_path, monkeypatch):
    """A throwaway scenario: 2d on flat ground with short episodes, in a folder of its own."""
    text = (Path(__file__).resolve().parents[1] / "scenarios" / "2d.yaml").read_text()
    text = text.replace("name: 2d", "name: flat2d").replace("kind: gauss1d", "kind: none")
    text = text.replace("steps: 350", "steps: 40")
    (tmp_path / "flat2d.yaml").write_text(text)
    monkeypatch.setenv(SCENARIO_PATH_ENV, str(tmp_path))
    return "flat2d"


@pytest.fixture
def shortest_strategy():
    """A throwaway algorithm: of a few random bodies, the one with fewest joints, never simulated."""

    @register("shortest")
    class Shortest(Strategy):
        reports_progress = False

        @classmethod
        def planned_bodies(cls, cfg) -> tuple[int, int]:
            return 4, 0

        def total_generations(self) -> int:
            return 1

        def begin(self) -> str | None:
            for _ in range(4):
                self.ctx.records.new_body(M.sample(self.ctx.sc, self.ctx.rng), None, 0)
            return None

        def generation(self, g: int, t0: float) -> dict[str, Any]:
            for r in self.ctx.records.bodies:
                r.fitness = -float(r.morphology.num_joints)
            return generation_row(self.ctx.records, g, t0, self.ctx.records.bodies, children=0, sim_seconds=0.0)

    yield "shortest"
    ALGORITHMS.unregister("shortest")


def test_a_new_scenario_and_a_new_algorithm_need_no_list_edited(flat_scenario, shortest_strategy, tmp_path):
    assert flat_scenario in scenario_names() and shortest_strategy in ALGORITHMS.names()
    sc = load_scenario(flat_scenario)
    assert sc.terrain.kind == "none" and sc.rollout.steps == 40
    cfg, sc2, _ = run_from_words([f"scenario={flat_scenario}", f"algo={shortest_strategy}", "seed=3"])
    assert (cfg.scenario, cfg.algo, sc2.name) == (flat_scenario, shortest_strategy, flat_scenario)
    # -h lists both where the registries are read
    text = usage("evolve", run_keys())
    assert shortest_strategy in text and flat_scenario in text
    # it runs, end to end, and its best body is one of its scenario's
    out = tmp_path / "run"
    assert evolve.main([f"scenario={flat_scenario}", f"algo={shortest_strategy}", f"out={out}", "progress=false"]) == 0
    best = json.loads((out / "best.json").read_text())
    assert best["morphology"]["scenario"] == flat_scenario
    # and the study's grid takes both (the human cell follows the scenario's evaluation.human)
    study = parse_study(
        {
            "out": str(tmp_path / "study"),
            "scenarios": [flat_scenario],
            "algos": [shortest_strategy, "human"],
            "seeds": 1,
        }
    )
    cells = plan(study)
    assert [(c.scenario, c.algo, c.body) for c in cells] == [
        (flat_scenario, shortest_strategy, None),
        (flat_scenario, "human", "cheetah"),
    ]


def test_an_unregistered_algorithm_or_scenario_is_one_line():
    with pytest.raises(
        ConfigError, match=r"^algo: 'shortest' is not one of tame, tamr, random, varea, nge, nge_prune$"
    ):
        run_from_words(["algo=shortest"])
    with pytest.raises(ConfigError, match=r"^scenario: 'flat2d' is not one of 2d, 3d, cheetah, push, reach$"):
        run_from_words(["scenario=flat2d"])


def test_a_scenario_file_must_carry_its_own_name(tmp_path, monkeypatch):
    text = (Path(__file__).resolve().parents[1] / "scenarios" / "2d.yaml").read_text()
    (tmp_path / "other.yaml").write_text(text)  # still says name: 2d
    monkeypatch.setenv(SCENARIO_PATH_ENV, str(tmp_path))
    with pytest.raises(ConfigError, match=r"^name: '2d' in .*other.yaml must be the file's name, 'other'$"):
        load_scenario("other")
    (tmp_path / "other.yaml").rename(tmp_path / "2d.yaml")
    with pytest.raises(ConfigError, match=r"^scenario: 2d is defined twice"):
        scenario_names()


def test_old_key_spellings_are_read_with_a_note():
    notes: list[str] = []
    cfg, _, _ = build([("algo", "tamr"), ("tamr_bodies", 5), ("lr", 0.01)], note=notes.append)
    assert cfg.group("tamr").bodies == 5 and cfg.classifier.lr == 0.01
    assert notes == [
        "note: tamr_bodies= is now tamr.bodies= (the old spelling is still read)",
        "note: lr= is now classifier.lr= (the old spelling is still read)",
    ]
    with pytest.raises(ConfigError, match=r"^classifier.lr: given twice"):
        build([("lr", 0.01), ("classifier.lr", 0.02)], note=None)


RECORDS = sorted((Path(__file__).resolve().parents[1] / "studies" / "record").glob("*/runs/*/config.json"))


@pytest.mark.parametrize("path", RECORDS, ids=lambda p: f"{p.parents[2].name}/{p.parent.name}")
def test_a_committed_record_reads_as_the_run_it_was(path):
    """Records written before the key groups and the new scenario fields: same keys, same scenario."""
    saved = json.loads(path.read_text())
    old = flat_run(saved["run"])
    cfg, _, _ = recorded_run(saved)
    assert {k: cfg.get(k) for k in old if k in run_keys()} == {k: v for k, v in old.items() if k in run_keys()}
    assert set(old) <= set(run_keys())  # every recorded key is still a key
    if experiment.is_old(saved):
        return  # made under other rules: shown, never resumed
    words = [f"scenario={cfg.scenario}", f"out={path.parent}", "resume=true"]
    now, sc, ov = run_from_words(words)
    new, new_sc, _ = resumed_config(saved, now, sc, ov, given={"scenario", "out", "resume"})
    assert new.algo == cfg.algo and new.seed == cfg.seed and new_sc == scenario_from_dict(saved["scenario"])


def test_a_broken_scenario_file_is_one_line(tmp_path, monkeypatch):
    (tmp_path / "broken.yaml").write_text("name: broken\nkind: [locomotion\n")
    monkeypatch.setenv(SCENARIO_PATH_ENV, str(tmp_path))
    with pytest.raises(ConfigError, match=r"^scenario: .*broken.yaml is not valid YAML \(") as exc:
        load_scenario("broken")
    assert "\n" not in str(exc.value)


def test_a_scenario_naming_an_unknown_human_body_is_refused_by_the_study(flat_scenario, tmp_path):
    path = Path(os.environ[SCENARIO_PATH_ENV]) / f"{flat_scenario}.yaml"
    path.write_text(path.read_text().replace("human: cheetah", "human: robot"))
    with pytest.raises(ConfigError, match=r"^evaluation.human: 'robot' \(scenario flat2d\) is not a predefined body"):
        parse_study({"out": str(tmp_path / "s"), "scenarios": [flat_scenario], "algos": ["human"], "seeds": 1})
