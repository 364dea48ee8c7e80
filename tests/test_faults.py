"""Faults: kills in every phase, corrupt checkpoints, full and read-only disks, exploding bodies.

docs/reliability.md quotes the figures these tests produce. Every run is a smoke-sized run on the
native CPU backend; kills are deterministic (the test-only TAME_FAULT_AT hook, tame_warp/faults.py)
and nothing is timed.
"""

import contextlib
import hashlib
import io
import json
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest
from bodies import walker
from commands import run_module

from tame_warp import evolve, faults, runs
from tame_warp.config import run_from_words
from tame_warp.rollout import PhysicsOverflowError

REPO = Path(__file__).resolve().parents[1]
WORDS = ["scenario=reach", "generations=4", "preset=smoke", "backend=native", "progress=false"]
TIMING = {"seconds", "sim_seconds", "train_seconds", "initial_sim_seconds"}


def _cli(*words, fault=None, timeout=600):
    """The evolve command with `fault` injected (tame_warp.faults), or none even if this process has one."""
    return run_module(
        "tame_warp.evolve",
        *words,
        timeout=timeout,
        env={faults.ENV: fault} if fault else None,
        drop_env=() if fault else (faults.ENV,),
        cwd=REPO,
    )


def _snapshot(d: Path) -> dict[str, tuple[str, int]]:
    """Every file under d: (sha256, mtime_ns)."""
    return {
        str(p.relative_to(d)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted(d.rglob("*"))
        if p.is_file()
    }


def _gens(out: Path) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING} for r in runs.read_jsonl(out / "generations.jsonl")]


def _one_error_line(p, code=2) -> str:
    assert p.returncode == code, (p.returncode, p.stderr[-2000:])
    assert "Traceback" not in p.stderr, p.stderr[-2000:]
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    return lines[0]


def _uninterrupted(tmp_path_factory, words) -> Path:
    out = tmp_path_factory.mktemp("ref") / "run"
    p = _cli(*words, f"out={out}")
    assert p.returncode == 0, p.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """One uninterrupted run: what every interrupted one must end up equal to."""
    return _uninterrupted(tmp_path_factory, WORDS)


def _same_as_reference(out: Path, ref: Path) -> None:
    assert (out / "bodies.jsonl").read_bytes() == (ref / "bodies.jsonl").read_bytes()
    assert _gens(out) == _gens(ref)
    assert (out / "best.json").read_bytes() == (ref / "best.json").read_bytes()
    assert (out / "faults.json").read_bytes() == (ref / "faults.json").read_bytes()
    assert not [f.name for f in out.iterdir() if f.name.endswith(".tmp")], "a temporary file was left behind"
    done = runs.load_checkpoint(ref)["next_generation"]
    assert runs.load_checkpoint(out)["next_generation"] == done


# ---- 1. kill and resume ---------------------------------------------------------------------
# One run killed five times, once in each phase (and once before its first checkpoint), then a
# flipped byte in its newest checkpoint; every resume finishes or dies at the next planned point.
KILLS = ["rollout:init", "train:1", "checkpoint:1", "rollout:2", "outputs:3"]


@pytest.mark.slow
def test_killed_in_every_phase_resumes_to_the_same_bodies(tmp_path, reference):
    out = tmp_path / "run"
    for i, point in enumerate(KILLS):
        p = _cli(*WORDS, f"out={out}", *(["resume=true"] if i else []), fault=point)
        assert p.returncode == -9, (point, p.returncode, p.stderr[-2000:])  # SIGKILL, where planned
        if point == "checkpoint:1":  # killed with half a checkpoint in its temporary file
            assert [f.name for f in out.iterdir() if f.name.startswith(".checkpoint.pt.")]
    # a corrupted newest checkpoint: reported, and the previous good one is used
    ck = out / runs.CHECKPOINT
    data = bytearray(ck.read_bytes())
    data[len(data) // 2] ^= 0xFF
    ck.write_bytes(bytes(data))
    # the last resume names only out: every other key comes from the run (README's example)
    p = _cli(f"out={out}", "resume=true", "progress=false")
    assert p.returncode == 0, p.stderr[-2000:]
    assert "digest does not match" in p.stdout and "checkpoint.prev.pt" in p.stdout
    _same_as_reference(out, reference)


def test_killed_mid_generation_resumes_byte_identical(tmp_path, reference):
    """The quick suite's kill and resume (README): SIGKILL inside generation 1 (q_phi trained, its
    bodies not yet scored or written), then one resume: the files of the uninterrupted run, byte
    for byte. The slow tests kill in every phase and at random points."""
    out = tmp_path / "run"
    p = _cli(*WORDS, f"out={out}", fault="train:1")
    assert p.returncode == -9, (p.returncode, p.stderr[-2000:])  # SIGKILL, where planned
    assert len(_gens(out)) == 1  # generation 0 is on disk, generation 1 is not
    p = _cli(*WORDS, f"out={out}", "resume=true")
    assert p.returncode == 0, p.stderr[-2000:]
    _same_as_reference(out, reference)


def _points(generations: int) -> list[str]:
    """Every fault point of a run, in the order the run reaches them."""
    pts = ["rollout:init", "checkpoint:init"]
    for g in range(generations):
        pts += [f"train:{g}"] + ([f"rollout:{g}"] if g < generations - 1 else []) + [f"outputs:{g}", f"checkpoint:{g}"]
    return pts


@pytest.mark.slow
def test_killed_at_random_points_of_a_locomotion_run(tmp_path_factory):
    """The 2d scenario (terrain, one body per world): three kill points drawn (seeded) from all
    of the run's, in order, then a resume to the end."""
    words = ["scenario=2d", "generations=3", "preset=smoke", "backend=native", "progress=false"]
    ref = _uninterrupted(tmp_path_factory, words)
    points = _points(3)
    picked = [points[i] for i in sorted(random.Random(1).sample(range(len(points)), 3))]
    out = tmp_path_factory.mktemp("killed") / "run"
    for i, point in enumerate(picked):
        p = _cli(*words, f"out={out}", *(["resume=true"] if i else []), fault=point)
        assert p.returncode == -9, (point, p.returncode, p.stderr[-2000:])
    assert _cli(*words, f"out={out}", "resume=true").returncode == 0
    _same_as_reference(out, ref)


@pytest.mark.parametrize("damage", ["truncate", "zero", "garbage", "flip"])
def test_corrupt_checkpoint_is_detected_and_the_previous_used(tmp_path, damage):
    state = {"next_generation": 1, "x": np.arange(1000.0), "rows": [{"a": 1.5}] * 50}
    import torch

    state["t"] = torch.arange(5000, dtype=torch.float32)
    runs.save_checkpoint(tmp_path, state)
    runs.save_checkpoint(tmp_path, dict(state, next_generation=2))
    ck = tmp_path / runs.CHECKPOINT
    data = bytearray(ck.read_bytes())
    if damage == "truncate":
        data = data[: len(data) // 3]
    elif damage == "zero":
        data = bytearray()
    elif damage == "garbage":
        data = bytearray(np.random.default_rng(0).integers(0, 256, len(data), dtype=np.uint8).tobytes())
    else:
        data[len(data) - len(data) // 3] ^= 0x01  # one bit, inside the tensor data
    ck.write_bytes(bytes(data))
    said = []
    got = runs.load_checkpoint(tmp_path, warn=said.append)
    assert got["next_generation"] == 1 and torch.equal(got["t"], state["t"])
    assert "checkpoint.pt is unreadable" in said[0] and "\n" not in said[0]
    # the next save keeps the good previous checkpoint instead of rotating the corrupt one into its place
    runs.save_checkpoint(tmp_path, dict(state, next_generation=3))
    assert runs.load_checkpoint(tmp_path)["next_generation"] == 3
    (tmp_path / runs.CHECKPOINT).write_bytes(b"")
    assert runs.load_checkpoint(tmp_path, warn=lambda m: None)["next_generation"] == 1


def test_every_checkpoint_unreadable_is_one_line_exit_2(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    for name in (runs.CHECKPOINT, runs.CHECKPOINT_PREV):
        (out / name).write_bytes((out / name).read_bytes()[:1000])
    before = _snapshot(out)
    line = _one_error_line(_cli(*WORDS, f"out={out}", "resume=true"))
    assert line.startswith("error: out: no readable checkpoint") and "checkpoint.prev.pt" in line
    assert _snapshot(out) == before


def test_fault_spec_is_checked():
    assert faults.parse("train:1,checkpoint:init:enospc") == [("train", "1", "kill"), ("checkpoint", "init", "enospc")]
    for bad in ("train", "nap:1", "train:x", "train:1:explode"):
        with pytest.raises(ValueError, match=faults.ENV):
            faults.parse(bad)


# ---- 2. refused commands touch nothing ------------------------------------------------------
REFUSED = [
    (["scenario=reach"], "out"),  # the run exists and resume=true is missing
    (["resume=true", "seed=1"], "seed"),
    (["resume=true", "classifier.hidden=64"], "classifier.hidden"),
    (["resume=true", "classifier.lr=0.5"], "classifier.lr"),
    (["resume=true", "rollout.steps=10"], "rollout.steps"),
    (["resume=true", "generations=abc"], "generations"),
    (["resume=true", "bogus=1"], "bogus"),
    (["resume=true", "backend=mjwarp", "device=cuda:7"], "device"),
    (["resume=true", "device=gpu"], "device"),
    (["resume=true", "out="], "out"),
    (["resume=true", "seed=0", "seed=0"], "seed"),
    (["-m", "resume=true", "seed=0,1"], "out"),  # a sweep makes sub-directories: none holds a run
]


def test_refused_commands_leave_an_existing_run_untouched(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    before = _snapshot(out)
    for words, key in REFUSED:
        err = io.StringIO()
        argv = list(words)
        if not any(w.startswith("out=") for w in words):
            argv = argv[:1] + [f"out={out}"] + argv[1:] if argv[0] == "-m" else [f"out={out}"] + argv
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = evolve.main(argv)
        lines = err.getvalue().strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith(f"error: {key}: "), (words, code, lines)
        assert _snapshot(out) == before, words
    # and through the real command line: exit code 2, one line, nothing touched
    _one_error_line(_cli(f"out={out}", "resume=true", "seed=3"))
    assert _snapshot(out) == before


# ---- 3. physics faults ----------------------------------------------------------------------
def test_exploding_body_is_excluded_and_ranked_last(tmp_path, monkeypatch):
    """A body with a huge gear, injected into the initial population, blows up in every episode:
    its episodes are flagged, left out of the training set, its fitness is the lowest (null in
    the files), the counts are in generations.jsonl and faults.json, and the run goes on. A body
    with one bad episode out of eight is ranked last too."""
    bad = walker("2d")
    for n in bad.nodes[1:]:
        n.joint.gear = 1e6
    real_sample, real_collect, calls = evolve.tame.M.sample, evolve.tame.collect, []

    def sample(sc, rng):
        calls.append(1)
        return bad.copy() if len(calls) == 1 else real_sample(sc, rng)

    def collect(bodies, *a, **kw):  # body 1 loses one episode (as if it blew up once)
        r = real_collect(bodies, *a, **kw)
        if len(bodies) == 16:
            r.valid[1][3] = False
            r.states[1][3] = 0.0
        return r

    monkeypatch.setattr(evolve.tame.M, "sample", sample)
    monkeypatch.setattr(evolve.tame, "collect", collect)
    out = tmp_path / "run"
    cfg, sc, ov = run_from_words(
        ["scenario=2d", "generations=3", "preset=smoke", "backend=native", "progress=false", f"out={out}"]
    )
    said = []
    evolve.run(cfg, sc, ov, log=said.append)
    bodies = runs.read_jsonl(out / "bodies.jsonl")
    gens = runs.read_jsonl(out / "generations.jsonl")
    assert len(gens) == 3 and len(bodies) == 16 + 2 * 8  # the run went on to the end
    assert bodies[0]["valid_episodes"] == 0 and bodies[1]["valid_episodes"] == 7
    for b in bodies[:2]:
        assert b["fitness"] is None and all(f is None for _, f in b["fitness_history"])
    assert all(b["fitness"] is not None for b in bodies[2:])
    assert all(b["parent_id"] not in (0, 1) for b in bodies[16:])  # never selected as parents
    assert gens[0]["initial_invalid_episodes"] == 9 and gens[0]["initial_unstable_bodies"] == [0, 1]
    assert all("invalid_episodes" in g and "unstable_bodies" in g and "overflow_retries" in g for g in gens)
    summary = json.loads((out / "faults.json").read_text())
    assert summary["invalid_episodes"] == 9
    assert [(u["id"], u["invalid_episodes"]) for u in summary["unstable_bodies"]] == [(0, 8), (1, 1)]
    assert summary["per_generation"][0] == {"generation": 0, "bodies": 16, "invalid_episodes": 9, "unstable_bodies": 2}
    assert any("physics faults: 9 of 128 episodes" in s and "bodies 0, 1" in s for s in said)
    # excluded from training: the classifier's sample set holds none of them
    state = runs.load_checkpoint(out)
    buf = state["buffer"]
    start0, start1 = int(buf["sample_start"][0]), int(buf["sample_start"][1])
    assert not buf["valid"][start0 : start0 + 8].any() and not buf["valid"][start1 + 3]
    assert int(buf["valid"].sum()) == len(bodies) * 8 - 9


@pytest.mark.slow
def test_physics_overflow_mid_run_is_one_line_and_resumable(tmp_path, monkeypatch, reference):
    """Buffers that overflow beyond growth (rollout.PhysicsOverflowError; its detection is
    tests/test_rollout.py::test_overflow_is_detected_and_grown) stop the run with one line and
    exit 1; the checkpoint before it is intact and the run resumes to the reference."""
    real_collect = evolve.tame.collect

    def collect(bodies, *a, **kw):
        if len(bodies) == 8 and collect.n == 1:
            raise PhysicsOverflowError("mjwarp backend: contact/constraint buffers overflow at nconmax=64")
        collect.n += len(bodies) == 8
        return real_collect(bodies, *a, **kw)

    collect.n = 0
    monkeypatch.setattr(evolve.tame, "collect", collect)
    out = tmp_path / "run"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = evolve.main([*WORDS, f"out={out}"])
    lines = err.getvalue().strip().splitlines()
    assert code == 1 and len(lines) == 1 and lines[0].startswith("error: physics: ") and "resume=true" in lines[0]
    assert runs.load_checkpoint(out)["next_generation"] == 1
    monkeypatch.setattr(evolve.tame, "collect", real_collect)
    assert _cli(f"out={out}", "resume=true").returncode == 0
    _same_as_reference(out, reference)


# ---- 4. disks: full and read-only -----------------------------------------------------------
@pytest.mark.slow
def test_enospc_mid_write_keeps_the_checkpoints_and_resumes(tmp_path, reference):
    """A full disk (simulated: ENOSPC raised half-way through the checkpoint write) fails the run
    with one line and exit 1; the checkpoints stay readable, no temporary file is left; after
    "freeing space" the run resumes to the reference. test_real_full_disk does it for real."""
    out = tmp_path / "run"
    line = _one_error_line(_cli(*WORDS, f"out={out}", fault="checkpoint:1:enospc"), code=1)
    assert "No space left on device" in line and "resume=true" in line
    assert runs.load_checkpoint(out)["next_generation"] == 1
    assert not [f for f in out.iterdir() if f.name.endswith(".tmp")]
    assert _cli(*WORDS, f"out={out}", "resume=true").returncode == 0
    _same_as_reference(out, reference)


def test_too_little_free_space_is_refused_before_writing(tmp_path):
    out = tmp_path / "run"
    need = evolve.estimate_run_bytes(*run_from_words(["scenario=2d"])[:2])
    assert 40 << 20 < need < 200 << 20  # a 60-generation 2d run: two 15 MB checkpoints and a temporary one
    fake = SimpleNamespace(total=1 << 30, used=(1 << 30) - (1 << 20), free=1 << 20)  # 1 MiB free
    with mock.patch.object(runs.shutil, "disk_usage", return_value=fake):
        with pytest.raises(runs.RunDirError, match=r"^out: .* has 1.0 MiB free; this run needs about"):
            evolve.run(*run_from_words(["scenario=2d", f"out={out}"]), log=lambda m: None)
    assert not out.exists()


def _unshare() -> list[str] | None:
    """A command prefix that runs a shell in a private mount namespace, or None."""
    if not shutil.which("unshare"):
        return None
    for prefix in (["unshare", "-m"], ["unshare", "-r", "-m"]):
        if prefix == ["unshare", "-m"] and os.geteuid() != 0:
            continue
        if subprocess.run([*prefix, "true"], capture_output=True).returncode == 0:
            return prefix
    return None


def _in_namespace(script: str, timeout=600):
    prefix = _unshare()
    if prefix is None:
        pytest.skip("no private mount namespace here (unshare -m / -rm refused): cannot mount a small or read-only fs")
    env = dict(os.environ, MPLBACKEND="Agg", PY=sys.executable)
    env.pop(faults.ENV, None)
    return subprocess.run(
        [*prefix, "sh", "-c", script], capture_output=True, text=True, timeout=timeout, env=env, cwd=REPO
    )


@pytest.mark.slow
def test_real_full_disk(tmp_path, reference):
    """A real 24 MiB tmpfs. (a) a run that needs more than the disk holds is refused before it
    writes anything; (b) the disk really fills up during a checkpoint write (the kernel's own
    ENOSPC): one line, exit 1; a resume while it is still full is refused up front and changes
    nothing; after freeing space the resume ends equal to the reference."""
    fs, keep = tmp_path / "fs", tmp_path / "keep"
    fs.mkdir()
    keep.mkdir()
    evolve_cmd = '"$PY" -m tame_warp.evolve ' + " ".join(WORDS)
    script = f"""
set -u
mount -t tmpfs -o size=24m tame-test {fs} || exit 97
cd {REPO}
"$PY" -m tame_warp.evolve scenario=2d out={fs}/big > {keep}/a.out 2> {keep}/a.err; echo $? > {keep}/a.rc
ls -A {fs} > {keep}/a.ls
TAME_FAULT_AT=checkpoint:1:fill {evolve_cmd} out={fs}/run > {keep}/b.out 2> {keep}/b.err; echo $? > {keep}/b.rc
df -k {fs} | tail -1 > {keep}/b.df
(cd {fs}/run && sha256sum * | sort) > {keep}/c.before
{evolve_cmd} out={fs}/run resume=true > {keep}/c.out 2> {keep}/c.err; echo $? > {keep}/c.rc
(cd {fs}/run && sha256sum * | sort) > {keep}/c.after
rm {fs}/{faults.FILL_NAME}
{evolve_cmd} out={fs}/run resume=true > {keep}/d.out 2> {keep}/d.err; echo $? > {keep}/d.rc
cp -r {fs}/run {keep}/run
"""
    p = _in_namespace(script)
    if p.returncode == 97:
        pytest.skip(f"cannot mount a tmpfs here: {p.stderr.strip()[:200]}")
    assert p.returncode == 0, p.stderr[-2000:]
    rd = lambda n: (keep / n).read_text()  # noqa: E731
    # (a) refused up front: exit 2, one line naming out and the sizes, nothing written
    assert rd("a.rc").strip() == "2", rd("a.err")
    assert (
        rd("a.err").count("\n") == 1
        and rd("a.err").startswith(f"error: out: {fs}/big has ")
        and "needs about" in rd("a.err")
    )
    assert rd("a.ls").strip() == ""
    # (b) the kernel's ENOSPC mid-run
    assert rd("b.rc").strip() == "1", rd("b.err")
    assert rd("b.err").count("\n") == 1 and "No space left on device" in rd("b.err") and "Traceback" not in rd("b.err")
    assert int(rd("b.df").split()[3]) < 4096  # KiB left: the failed write's temporary file is gone again
    # (c) a resume on the still-full disk: refused up front, nothing changed
    assert rd("c.rc").strip() == "2", rd("c.err")
    assert rd("c.err").count("\n") == 1 and "needs about" in rd("c.err")
    assert rd("c.before") == rd("c.after")
    # (d) space freed: the resume finishes equal to an uninterrupted run
    assert rd("d.rc").strip() == "0", rd("d.err")
    _same_as_reference(keep / "run", reference)


def test_read_only_out_fails_early(tmp_path, reference):
    """A read-only run directory (resume) and a read-only parent (new run): exit 2, one line, no
    change. Permissions do not stop root, so as root the directory is bind-mounted read-only in a
    private mount namespace; either way the test first proves that a file cannot be created."""
    ro = tmp_path / "ro"
    ro.mkdir()
    shutil.copytree(reference, ro / "run")
    before = _snapshot(ro / "run")
    words = " ".join(WORDS)
    probe = f"touch {ro}/run/probe 2>/dev/null && {{ rm -f {ro}/run/probe; echo writable; exit 98; }}"
    script = f"""
cd {REPO}
{probe}
"$PY" -m tame_warp.evolve {words} out={ro}/run resume=true > {tmp_path}/a.out 2> {tmp_path}/a.err; echo $? > {tmp_path}/a.rc
"$PY" -m tame_warp.evolve {words} out={ro}/new > {tmp_path}/b.out 2> {tmp_path}/b.err; echo $? > {tmp_path}/b.rc
"""
    if os.geteuid() != 0:
        os.chmod(ro / "run", 0o555)
        os.chmod(ro, 0o555)
        try:
            p = subprocess.run(
                ["sh", "-c", script],
                capture_output=True,
                text=True,
                env=dict(os.environ, MPLBACKEND="Agg", PY=sys.executable),
                timeout=600,
            )
        finally:
            os.chmod(ro, 0o755)
            os.chmod(ro / "run", 0o755)
    else:
        p = _in_namespace(f"mount --bind {ro} {ro} && mount -o remount,bind,ro {ro} || exit 97\n" + script)
        if p.returncode == 97:
            pytest.skip(f"cannot bind-mount read-only here: {p.stderr.strip()[:200]}")
    assert p.returncode != 98, "the directory was still writable: the test would prove nothing"
    assert p.returncode == 0, p.stderr[-2000:]
    rc = lambda n: (tmp_path / f"{n}.rc").read_text().strip()  # noqa: E731
    err = lambda n: (tmp_path / f"{n}.err").read_text()  # noqa: E731
    assert rc("a") == "2" and err("a").count("\n") == 1, err("a")
    assert err("a").startswith(f"error: out: cannot write to {ro}/run: ") and "Traceback" not in err("a")
    assert rc("b") == "2" and err("b").startswith(f"error: out: cannot create {ro}/new: "), err("b")
    assert _snapshot(ro / "run") == before
    assert not (ro / "new").exists()
