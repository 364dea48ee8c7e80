"""A run directory records the experiment it was made with; a run made under other rules (or before
they were versioned) is never resumed: one line, exit 2, nothing touched (docs/runs.md)."""

import json
from pathlib import Path

import pytest

from tame_warp import evolve, experiment, runs, study, table
from tame_warp.evaluate import _prepare_out
from tame_warp.evaluate import main as evaluate_main
from tame_warp.experiment import EXPERIMENT_VERSION, version_for
from tame_warp.runs import load_source
from tame_warp.scenarios import ConfigError, load_scenario

# algo=random: one sampled body, no rollout, no training: the cheapest run directory there is
WORDS = ["scenario=reach", "algo=random", "preset=smoke", "backend=native", "progress=false"]
SMOKE = Path(__file__).resolve().parents[1] / "studies" / "smoke.yaml"
CURRENT = version_for("reach")  # the runs here are reach runs: reach's rules are unchanged since 2026-12-15


@pytest.fixture
def run_dir(tmp_path):
    out = tmp_path / "run"
    assert evolve.main([*WORDS, f"out={out}"]) == 0
    return out


def _edit_config(out: Path, edit) -> None:
    cfg = json.loads((out / "config.json").read_text())
    edit(cfg)
    (out / "config.json").write_text(json.dumps(cfg))


def _stamps(out: Path) -> dict[str, tuple[int, bytes]]:
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.iterdir() if p.is_file()}


def _refused(out: Path, capsys, version: str) -> str:
    capsys.readouterr()
    before = _stamps(out)
    assert evolve.main([f"out={out}", "resume=true", "progress=false"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    line = err[0]
    assert line.startswith(f"error: out: {out} was made with experiment version {version}, this is {CURRENT}")
    assert "start the run fresh in a new out= directory" in line and "Traceback" not in line
    assert _stamps(out) == before  # nothing in the run directory touched
    return line


def test_a_finished_run_rebuilds_from_its_config(run_dir):
    """Tools that rebuild a finished run (tools/selection_check.py) read config.json's groups."""
    from tame_warp.config import run_from_words
    from tame_warp.evolve.resume import recorded_run

    saved = json.loads((run_dir / "config.json").read_text())
    assert isinstance(saved["run"]["classifier"], dict)  # the groups are mappings
    cfg, sc, overrides = recorded_run(saved)
    want, want_sc, _ = run_from_words([*WORDS, f"out={run_dir}"])
    assert cfg == want and sc == want_sc and overrides == saved["scenario_overrides"]


def test_each_scenario_has_the_version_of_its_last_rule_change(tmp_path, monkeypatch):
    # SPEC 9 (2026-12-18) changed the terrain, the 3d frames, the push boxes and the touching-limb
    # rule; none of them touches reach, whose runs stay current
    assert EXPERIMENT_VERSION == "2026-12-18" and CURRENT == "2026-12-15"
    for name in ("2d", "3d", "push", "cheetah"):
        assert version_for(name) == EXPERIMENT_VERSION
    # the rule is the scenario's own, in its YAML: a scenario file added with an earlier date keeps it
    import yaml

    from tame_warp.scenarios import SCENARIO_PATH_ENV, scenario_files

    extra = tmp_path / "scenarios"
    extra.mkdir()
    data = yaml.safe_load(scenario_files()["2d"].read_text())
    (extra / "old2d.yaml").write_text(yaml.safe_dump({**data, "name": "old2d", "unchanged_since": "2026-12-01"}))
    (extra / "baddate.yaml").write_text(yaml.safe_dump({**data, "name": "baddate", "unchanged_since": "soon"}))
    monkeypatch.setenv(SCENARIO_PATH_ENV, str(extra))
    assert version_for("old2d") == "2026-12-01" and load_scenario("old2d").to_dict() == {
        **load_scenario("2d").to_dict(),
        "name": "old2d",
    }
    with pytest.raises(
        ConfigError, match=r"^unchanged_since: 'soon' in .*baddate.yaml is not a quoted date YYYY-MM-DD$"
    ):
        load_scenario("baddate")
    reach_record = {"experiment": {"version": CURRENT}, "scenario": {"name": "reach"}}
    assert not experiment.is_old(reach_record)
    assert experiment.is_old({"experiment": {"version": CURRENT}, "scenario": "2d"})
    assert not experiment.is_old({"experiment": {"version": EXPERIMENT_VERSION}, "run": {"scenario": "3d"}})


def test_a_run_records_its_experiment_and_resumes(run_dir, capsys):
    for made in (
        json.loads((run_dir / "config.json").read_text())["experiment"],
        runs.load_checkpoint(run_dir)["config"]["experiment"],
    ):
        assert made["version"] == CURRENT
        assert set(made["packages"]) == set(experiment.PACKAGES) and made["packages"]["mujoco"]
        assert made["python"]
        assert made["machine"] == experiment.machine()  # recorded, not enforced
    assert "experiment" in (run_dir / "config.yaml").read_text()
    capsys.readouterr()
    assert evolve.main([f"out={run_dir}", "resume=true", "progress=false"]) == 0
    assert "experiment version" not in capsys.readouterr().err


def test_machine_names_the_cpu_and_its_vector_unit():
    xeon = "model name\t: Intel(R) Xeon(R) Processor\nflags\t: fpu sse avx2 avx512f avx512bw\n"
    epyc = "model name\t: AMD EPYC\nflags\t: fpu sse avx avx2\nmodel name\t: AMD EPYC\n"
    assert experiment.machine(xeon).startswith("Intel(R) Xeon(R) Processor, ") and experiment.machine(xeon).endswith(
        " cores, AVX-512"
    )
    assert experiment.machine(epyc).startswith("AMD EPYC, ") and experiment.machine(epyc).endswith(" cores, AVX2")
    assert " cores" in experiment.machine("") and "AVX" not in experiment.machine("")


def test_resume_of_another_version_is_refused_in_one_line(run_dir, capsys):
    _edit_config(run_dir, lambda c: c["experiment"].update(version="2026-01-01"))
    _refused(run_dir, capsys, "2026-01-01")


def test_resume_of_a_run_made_before_versions_is_refused(run_dir, capsys):
    _edit_config(run_dir, lambda c: c.pop("experiment"))
    _refused(run_dir, capsys, f"none: made before {CURRENT}")
    # the checkpoint's record is checked too (a pre-change run has it in neither)
    _edit_config(run_dir, lambda c: c.update(experiment=experiment.environment("reach")))
    state = runs.load_checkpoint(run_dir)
    del state["config"]["experiment"]
    runs.save_checkpoint(run_dir, state)
    (run_dir / runs.CHECKPOINT_PREV).unlink()
    _refused(run_dir, capsys, f"none: made before {CURRENT}")


def test_other_package_versions_only_warn(run_dir, capsys):
    _edit_config(run_dir, lambda c: c["experiment"]["packages"].update(numpy="0.0.1"))
    capsys.readouterr()
    assert evolve.main([f"out={run_dir}", "resume=true", "progress=false"]) == 0
    warned = [w for w in capsys.readouterr().err.splitlines() if w.startswith("warning:")]
    assert len(warned) == 1 and "numpy 0.0.1 (now " in warned[0] and str(run_dir) in warned[0]
    assert json.loads((run_dir / "config.json").read_text())["experiment"]["packages"]["numpy"] == "0.0.1"


def test_evaluation_of_another_version_is_refused(tmp_path, capsys):
    out = tmp_path / "ev"
    out.mkdir()
    (out / "settings.json").write_text(json.dumps({"scenario": "reach", "body": "reacher", "seed": 0}))
    assert evaluate_main(["body=reacher", "scenario=reach", f"out={out}", "tasks=[reach]", "steps=400", "envs=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"was made with experiment version none: made before {CURRENT}" in err[0]
    # same version, other numpy: a warning, and the settings compare as before (equal: resumed)
    settings = {"scenario": "reach", "seed": 0, "experiment": experiment.environment("reach")}
    old = json.loads(json.dumps(settings))
    old["experiment"]["packages"]["numpy"] = "0.0.1"
    (out / "settings.json").write_text(json.dumps(old))
    _prepare_out(out, settings)
    assert "numpy 0.0.1 (now " in capsys.readouterr().err


def test_study_refuses_a_cell_of_another_version(tmp_path, capsys):
    out = tmp_path / "smoke"
    cell = out / "runs" / "reach-random-s0"
    (cell / "eval").mkdir(parents=True)
    (cell / "eval" / "eval.json").write_text(json.dumps({"score": 1.0}))  # "finished": would be skipped
    (cell / "eval" / "settings.json").write_text(json.dumps({"scenario": "reach"}))
    assert study.main([str(SMOKE), f"out={out}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: out: {cell} was made with experiment version none")
    assert not (out / "study.resolved.yaml").exists()


def test_read_only_tools_note_an_old_run_once(run_dir, capsys):
    _edit_config(run_dir, lambda c: c["experiment"].update(version="2026-01-01"))
    capsys.readouterr()
    load_source(str(run_dir))
    load_source(str(run_dir / "best.json"))
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"note: {run_dir} was made with experiment version 2026-01-01")
    table.collect(run_dir.parent)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "1 of 1 runs" in err[0]
