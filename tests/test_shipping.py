"""Moving a study between machines (tame_warp.shipping): pack/unpack, the size limit, fit=true,
the record and restore, and the command's bad input. A study folder is built by hand: one
finished cell and one cell in the middle of its evolution, with every kind of file a run writes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tame_warp import shipping, study, table
from tame_warp.experiment import environment

REPO = Path(__file__).resolve().parents[1]
YAML = """scenarios: [2d]
algos: [random, tame]
seeds: 1
evolve: {generations: 3, population: 2, episodes: 2}
eval: {steps: 4096, envs: 2, tasks: [forward]}
"""
DONE, EVOLVING = "2d-random-s0", "2d-tame-s0"
LEFT_OUT = {
    f"runs/{DONE}/checkpoint.pt",
    f"runs/{DONE}/checkpoint.prev.pt",
    f"runs/{DONE}/tb/events.out",
    f"runs/{DONE}/eval/tb/forward/events.out",
    f"runs/{DONE}/eval/tasks/forward/policy.pt",
    f"runs/{DONE}/eval/tasks/forward/policy.mp4",
    f"runs/{DONE}/.checkpoint.pt.x1.tmp",
    f"runs/{EVOLVING}/checkpoint.prev.pt",
    f"runs/{EVOLVING}/tb/events.out",
}


def _write(path: Path, data: bytes | str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data if isinstance(data, bytes) else data.encode())


def _make_study(root: Path, name: str = "s") -> tuple[Path, Path]:
    """(study.yaml, study folder): DONE finished, EVOLVING with a checkpoint and 2 generations."""
    yaml_path = root / f"{name}.yaml"
    out = root / name
    yaml_path.write_text(YAML + f"out: {out}\n")
    cfg = study.load_study(yaml_path)
    specs = {s.id: s for s in study.plan(cfg)}
    rng = __import__("numpy").random.default_rng(0)
    record = json.dumps({"experiment": environment(), "run": {"scenario": "2d"}})
    _write(out / "study.resolved.yaml", "config: {}\nruns: []\n")
    _write(out / "status.json", json.dumps({DONE: {"state": "finished"}, EVOLVING: {"state": "running"}}))
    _write(out / "failures.jsonl", "")
    _write(out / "errors" / f"{EVOLVING}.attempt1.txt", "Traceback ...\n")
    for rid in (DONE, EVOLVING):
        rd = out / "runs" / rid
        _write(rd / "study.json", json.dumps({"spec": specs[rid].to_dict(), "device": "cpu"}))
        _write(rd / "config.json", record)
        _write(rd / "config.yaml", "run: {scenario: 2d, algo: random, seed: 0}\n")
        _write(rd / "checkpoint.pt", rng.bytes(200_000))  # incompressible, like a checkpoint's tensors
        _write(rd / "checkpoint.prev.pt", rng.bytes(1000))
        _write(rd / "tb" / "events.out", rng.bytes(1000))
        _write(rd / "study.log", "log\n")
    d = out / "runs" / DONE
    _write(d / "generations.jsonl", '{"generation": 0, "seconds": 1.0}\n{"generation": 1, "seconds": 1.0}\n')
    _write(d / "bodies.jsonl", rng.bytes(100_000).hex())  # 0.2 MB of text, about half of it packed
    _write(d / "best.json", json.dumps({"fitness": 0.5}))
    _write(d / "evolved.json", json.dumps({"seconds": 2.0}))
    _write(d / ".checkpoint.pt.x1.tmp", b"half")
    _write(d / "eval" / "settings.json", record)
    _write(
        d / "eval" / "eval.json",
        json.dumps(
            {
                "scenario": "2d",
                "body": DONE,
                "score": 12.5,
                "tasks": {"forward": {"max_ma25_return": 12.5, "seconds": 3.0}},
            }
        ),
    )
    _write(d / "eval" / "tasks" / "forward" / "result.json", json.dumps({"max_ma25_return": 12.5}))
    _write(d / "eval" / "tasks" / "forward" / "returns.npy", rng.bytes(64))
    _write(d / "eval" / "tasks" / "forward" / "policy.pt", rng.bytes(5000))
    _write(d / "eval" / "tasks" / "forward" / "policy.mp4", rng.bytes(5000))
    _write(d / "eval" / "tb" / "forward" / "events.out", rng.bytes(1000))
    _write(out / "runs" / EVOLVING / "generations.jsonl", '{"generation": 0}\n{"generation": 1}\n')
    return yaml_path, out


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tame_warp.shipping", *args], cwd=REPO, capture_output=True, text=True, timeout=120
    )


def test_pack_unpack_round_trip_is_byte_identical(tmp_path):
    _, src = _make_study(tmp_path)
    m = shipping.pack(src, tmp_path / "pack", total_mib=0.6, part_mib=0.1)
    part = int(0.1 * shipping.MIB)
    assert len(m.parts) == -(-m.bytes // part) >= 3 and all(p.bytes <= part for p in m.parts)
    assert sorted(p.name for p in (tmp_path / "pack").iterdir()) == [shipping.MANIFEST] + [p.name for p in m.parts]
    assert m.status == {"finished": 1, "running": 1} and not m.dropped_cells and not m.dropped_files
    shipping.unpack(tmp_path / "pack", tmp_path / "back")
    before, after = _files(src), _files(tmp_path / "back")
    assert set(before) - set(after) == LEFT_OUT and set(after) <= set(before)
    assert all(after[k] == before[k] for k in after)  # byte-identical
    assert f"runs/{EVOLVING}/checkpoint.pt" in after and f"runs/{DONE}/bodies.jsonl" in after
    assert study.is_finished(tmp_path / "back" / "runs" / DONE)  # the study's own rule: skipped
    assert not study.is_finished(tmp_path / "back" / "runs" / EVOLVING)
    # mtimes come back too (nothing resumes from them, but a restored folder looks like the original)
    rel = f"runs/{DONE}/eval/eval.json"
    assert int((tmp_path / "back" / rel).stat().st_mtime) == int((src / rel).stat().st_mtime)


def test_unpack_checks_every_part(tmp_path):
    _, src = _make_study(tmp_path)
    shipping.pack(src, tmp_path / "pack", total_mib=0.6, part_mib=0.1)
    part = tmp_path / "pack" / "state.part01"
    data = bytearray(part.read_bytes())
    data[100] ^= 1
    part.write_bytes(bytes(data))
    with pytest.raises(shipping.ShippingError, match="^in_dir: state.part01 does not match its sha256"):
        shipping.unpack(tmp_path / "pack", tmp_path / "back")
    part.write_bytes(bytes(data[:-10]))
    with pytest.raises(shipping.ShippingError, match="^in_dir: state.part01 has .* bytes, the manifest says"):
        shipping.unpack(tmp_path / "pack", tmp_path / "back")
    part.unlink()
    with pytest.raises(shipping.ShippingError, match="^in_dir: state.part01 is missing"):
        shipping.unpack(tmp_path / "pack", tmp_path / "back")
    assert not (tmp_path / "back").exists() and not list(tmp_path.glob(".back.unpack-*"))


def test_state_too_large_is_refused_in_one_line_naming_the_largest(tmp_path):
    _, src = _make_study(tmp_path)
    r = _cli("pack", str(src), str(tmp_path / "pack"), "total_mib=0.15", "part_mib=0.05")
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1, r.stderr
    assert err[0].startswith("error: study_dir: the state is ") and "more than total_mib=0.15" in err[0]
    assert f"largest: runs/{EVOLVING}/checkpoint.pt 0.2 MiB" in err[0] and "fit=true" in err[0]
    assert list((tmp_path / "pack").iterdir()) == []  # no partial pack left behind


def test_fit_leaves_out_finished_bodies_then_the_least_advanced_evolution(tmp_path):
    _, src = _make_study(tmp_path)
    m = shipping.pack(src, tmp_path / "a", total_mib=0.25, fit=True)  # bodies.jsonl (~0.1 MiB packed) suffices
    assert m.dropped_files == [f"runs/{DONE}/bodies.jsonl"] and m.dropped_cells == []
    assert m.bytes <= int(0.25 * shipping.MIB)
    m = shipping.pack(src, tmp_path / "b", total_mib=0.1, fit=True)  # the evolving checkpoint must go too
    assert m.dropped_cells == [EVOLVING]
    shipping.unpack(tmp_path / "b", tmp_path / "back")
    assert not (tmp_path / "back" / "runs" / EVOLVING).exists()  # the study starts that cell again
    assert study.is_finished(tmp_path / "back" / "runs" / DONE)
    with pytest.raises(shipping.ShippingError, match="after fit=true left out all it can"):
        shipping.pack(src, tmp_path / "c", total_mib=0.001, part_mib=0.001, fit=True)


def test_record_holds_the_finished_cells_small_files_and_no_checkpoints(tmp_path):
    _, src = _make_study(tmp_path)
    rec = tmp_path / "record" / "s"
    assert shipping.record(src, rec) == [DONE]
    got = set(_files(rec))
    cell = {f"runs/{DONE}/{f}" for f in shipping.RECORD_CELL_FILES}
    assert got == cell | set(shipping.RECORD_STUDY_FILES) | {"results.md", "results.csv", "runs.csv", "results.png"}
    assert not any(k.endswith((".pt", ".npy", "bodies.jsonl")) for k in got)
    assert study.is_finished(rec / "runs" / DONE)
    runs = table.collect(rec)
    assert [(r.dir.name, r.score, r.finished) for r in runs] == [(DONE, 12.5, True)]
    assert table.main([str(rec)]) == 0
    # a record grows: a cell recorded earlier stays when a later study folder lacks it
    _write(rec / "runs" / "2d-tame-s9" / "eval" / "eval.json", json.dumps({"scenario": "2d", "score": 1.0}))
    shipping.record(src, rec)
    assert (rec / "runs" / "2d-tame-s9" / "eval" / "eval.json").is_file()
    # a cell recorded with other settings is not overwritten
    spec = json.loads((rec / "runs" / DONE / "study.json").read_text())
    spec["spec"]["seed"] = 7
    (rec / "runs" / DONE / "study.json").write_text(json.dumps(spec))
    with pytest.raises(shipping.ShippingError, match=f"^record_dir: runs/{DONE} .* another 'seed'"):
        shipping.record(src, rec)
    # before any cell finished, a record holds the study's own files
    (src / "runs" / DONE / "eval" / "eval.json").unlink()
    assert shipping.record(src, tmp_path / "early") == [] and (tmp_path / "early" / "status.json").is_file()


def test_record_keeps_the_status_of_the_call_that_ran_a_cell(tmp_path):
    _, src = _make_study(tmp_path)
    rec = tmp_path / "record" / "s"
    ran = {"state": "finished", "attempts": 1, "skipped": False, "score": 12.5, "seconds": 3.0}
    _write(src / "status.json", json.dumps({DONE: ran, EVOLVING: {"state": "running"}}))
    shipping.record(src, rec)
    # the next call skips DONE (restored) and finishes nothing new: DONE keeps the first call's entry
    _write(src / "status.json", json.dumps({DONE: {"state": "finished", "attempts": 0, "skipped": True}}))
    shipping.record(src, rec)
    status = json.loads((rec / "status.json").read_text())
    assert status[DONE] == ran
    # an entry of a cell the earlier call had not finished is this call's
    _write(src / "status.json", json.dumps({DONE: ran, EVOLVING: {"state": "running", "attempts": 2}}))
    shipping.record(src, rec)
    assert json.loads((rec / "status.json").read_text())[EVOLVING] == {"state": "running", "attempts": 2}
    # a study of a smaller grid (one new cell) keeps every entry the record had
    _write(src / "status.json", json.dumps({"2d-nge-s0": {"state": "running"}}))
    shipping.record(src, rec)
    status = json.loads((rec / "status.json").read_text())
    assert status[DONE] == ran and set(status) == {DONE, EVOLVING, "2d-nge-s0"}


def test_restore_puts_recorded_cells_where_the_study_skips_them(tmp_path):
    _, src = _make_study(tmp_path)
    rec = tmp_path / "record"
    shipping.record(src, rec)
    yaml2 = tmp_path / "other.yaml"
    out2 = tmp_path / "elsewhere"
    yaml2.write_text(YAML)
    assert shipping.restore(rec, yaml2, [f"out={out2}"]) == [DONE]
    assert study.is_finished(out2 / "runs" / DONE) and not (out2 / "runs" / EVOLVING).exists()
    assert _files(out2 / "runs" / DONE) == _files(rec / "runs" / DONE)
    assert shipping.restore(rec, yaml2, [f"out={out2}"]) == []  # already finished there: kept
    # an unfinished attempt of the cell in the study folder is replaced by the finished record
    out3 = tmp_path / "third"
    _write(out3 / "runs" / DONE / "checkpoint.pt", b"old attempt")
    assert shipping.restore(rec, yaml2, [f"out={out3}"]) == [DONE]
    assert not (out3 / "runs" / DONE / "checkpoint.pt").exists() and study.is_finished(out3 / "runs" / DONE)
    # a study that plans the cell with other settings gets nothing
    with pytest.raises(shipping.ShippingError, match=f"^record_dir: runs/{DONE} was made with another 'eval'"):
        shipping.restore(rec, yaml2, [f"out={tmp_path / 'fourth'}", "eval.steps=8192"])
    assert not (tmp_path / "fourth").exists()


def test_restore_evolved_leaves_the_evaluation_to_the_study(tmp_path):
    _, src = _make_study(tmp_path)
    rec = tmp_path / "record"
    shipping.record(src, rec)
    yaml2 = tmp_path / "other.yaml"
    yaml2.write_text(YAML)
    out2 = tmp_path / "more_worlds"
    # another eval (the 512-world GPU record re-evaluated at 64): the evolution is kept, not its score
    assert shipping.restore_evolved(rec, yaml2, [f"out={out2}", "eval.envs=1"]) == [DONE]
    cell = out2 / "runs" / DONE
    assert (cell / "evolved.json").is_file() and (cell / "best.json").is_file()
    assert not (cell / "eval").exists() and not (cell / "study.json").exists() and not study.is_finished(cell)
    want = {k: v for k, v in _files(rec / "runs" / DONE).items() if not k.startswith("eval/") and k != "study.json"}
    assert _files(cell) == want
    assert shipping.restore_evolved(rec, yaml2, [f"out={out2}", "eval.envs=1"]) == []  # evolved there: kept
    # the study goes straight to the evaluation (this hand-made cell's best.json holds no body,
    # so the evaluation is where it stops: an evolution would have come first)
    cfg = study.load_study(yaml2, [f"out={out2}", "eval.envs=1"])
    spec = next(s for s in study.plan(cfg) if s.id == DONE)
    info = study.run_one(spec, str(cell), "cpu", 1, False)
    assert info["stage"] == "eval" and not info["ok"]
    assert "evolution finished earlier" in (cell / "study.log").read_text()
    # another evolution is refused in one line, and nothing is copied
    with pytest.raises(
        shipping.ShippingError, match=f"^record_dir: runs/{DONE} was evolved with another 'evolve_words'"
    ):
        shipping.restore_evolved(rec, yaml2, [f"out={tmp_path / 'fifth'}", "evolve.generations=4"])
    assert not (tmp_path / "fifth").exists()


@pytest.mark.parametrize(
    "args, field",
    [
        (["bogus", "a", "b"], "command"),
        (["pack", "only_one"], "pack"),
        (["unpack", "a", "b", "c"], "unpack"),
        (["pack", "{src}", "{tmp}/p", "part_mib=abc"], "part_mib"),
        (["pack", "{src}", "{tmp}/p", "total_mib=100"], "total_mib"),
        (["pack", "{src}", "{tmp}/p", "total_mib=56", "part_mib=1"], "part_mib"),
        (["pack", "{src}", "{tmp}/p", "fit=maybe"], "fit"),
        (["pack", "{src}", "{tmp}/p", "speed=3"], "speed"),
        (["pack", "{tmp}", "{tmp}/p"], "study_dir"),
        (["unpack", "{tmp}", "{tmp}/u"], "in_dir"),
        (["unpack", "{tmp}/packed", "{src}"], "study_dir"),
        (["record", "{tmp}/nothing", "{tmp}/r"], "study_dir"),
        (["restore", "{tmp}", "{tmp}/s.yaml"], "record_dir"),
        (["restore", "{tmp}/rec", "{tmp}/missing.yaml"], "study"),
        (["restore", "{tmp}/rec", "{tmp}/s.yaml", "seeds=zero"], "seeds"),
        (["restore-evolved", "{tmp}", "{tmp}/s.yaml"], "record_dir"),
        (["restore-evolved", "{tmp}/rec"], "restore-evolved"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, field):
    _, src = _make_study(tmp_path)
    if "{tmp}/packed" in args:
        shipping.pack(src, tmp_path / "packed")
    if "{tmp}/rec" in args:
        shipping.record(src, tmp_path / "rec")
    words = [a.replace("{src}", str(src)).replace("{tmp}", str(tmp_path)) for a in args]
    r = _cli(*words)
    err = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1 and err[0].startswith(f"error: {field}: "), (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr


def test_script_refuses_bad_input_before_anything_runs(tmp_path):
    script = REPO / "studies" / "gpu_study.sh"
    env = {**os.environ, "OUT": str(tmp_path)}
    for args, field in (
        (["missing.yaml", "100"], "study"),
        (["studies/smoke.yaml", "30"], "seconds"),
        (["studies/smoke.yaml", "ten"], "seconds"),
    ):
        r = subprocess.run(["bash", str(script), *args], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.strip().startswith(f"error: {field}: "), r.stderr
    r = subprocess.run(
        ["bash", str(script), "studies/smoke.yaml", "100"],
        cwd=REPO,
        env={k: v for k, v in env.items() if k != "OUT"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and r.stderr.startswith("error: OUT: ")
    # MPS=1 on a machine without CUDA MPS (no nvidia-cuda-mps-control on PATH): refused before the study
    bare = tmp_path / "bin"
    bare.mkdir()
    for tool in ("awk", "date", "basename", "mkdir", "python3"):
        if shutil.which(tool):
            (bare / tool).symlink_to(shutil.which(tool))
    r = subprocess.run(
        [shutil.which("bash"), str(script), "studies/smoke.yaml", "100"],
        cwd=REPO,
        env={**env, "MPS": "1", "PATH": str(bare), "WORK": str(tmp_path / "work"), "STATE_IN": str(tmp_path / "none")},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and r.stderr.startswith("error: MPS: "), r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin"]
