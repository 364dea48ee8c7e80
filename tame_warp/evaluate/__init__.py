"""PPO evaluation of a body (SPEC section 6): one fresh rsl-rl PPO per task on many mujoco_warp
copies of the body, the paper's score = mean over tasks of the maximum 25-episode moving average
of training episode return.

    python -m tame_warp.evaluate body=<best.json | run dir | cheetah | reacher> [scenario=...]
        [tasks=...] [steps=... | scale=...] [envs=...] [seed=...] [out=...] [device=...]

See docs/evaluation.md. From Python: `evaluate(body, scenario, out, ...)` -> the eval.json dict.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import experiment, runs
from ..morphology import Morphology, MorphologyError, cheetah, parse_body, reacher
from ..scenarios import SCENARIOS, ConfigError, _coerce, load_scenario
from .ppo import PPOConfig
from .tasks import Task, resolve

PREDEFINED = ("cheetah", "reacher")
DEFAULT_ENVS = 64


@dataclass
class EvalConfig:
    body: str | None = None  # best.json, a morphology JSON, a run dir, "cheetah" or "reacher"
    scenario: str | None = None  # default: the body's own (a run's scenario)
    tasks: Any = None  # None / "paper": the paper's tasks; "goals"; or a list of task names
    steps: int | None = None  # env steps per task; default: the paper's budget per task
    scale: float | None = None  # multiply the paper's budgets (instead of steps=)
    envs: int = DEFAULT_ENVS
    steps_per_env: int = 32
    seed: int = 0
    out: str | None = None  # default evals/<body>-<scenario>-s<seed>
    device: str | None = None  # Warp device: cuda:0 when there is one, else cpu
    lr: float = 1e-3
    epochs: int = 5
    minibatches: int = 4
    entropy: float = 0.001
    video: bool = True  # a short render of each trained policy (needs tame_warp.render)
    progress: bool = True


_RANGES = {"steps": (1, 10**9), "scale": (1e-6, 1e3), "envs": (1, 65536), "steps_per_env": (1, 10000),
           "seed": (0, 2**31 - 1), "lr": (1e-7, 1.0), "epochs": (1, 100), "minibatches": (1, 1024),
           "entropy": (0.0, 1.0)}


def config_from_words(words: Sequence[str]) -> EvalConfig:
    from ..config import parse_overrides, Sweep

    fields = {f.name: f for f in dataclasses.fields(EvalConfig)}
    values: dict[str, Any] = {}
    for key, value in parse_overrides(words):
        if key not in fields:
            raise ConfigError(f"{key}: unknown key; allowed: {', '.join(fields)}")
        if isinstance(value, Sweep):
            raise ConfigError(f"{key}: one value expected (sweeps: use tame_warp.study)")
        typ = fields[key].type
        if key == "tasks":
            if isinstance(value, (list, tuple)):
                value = [str(v) for v in value]
            elif value is not None:
                value = str(value)
        elif key in ("body", "scenario", "out", "device"):
            value = None if value is None else str(value)
        else:
            value = _coerce(key, typ, value)
        if key in _RANGES and value is not None:
            lo, hi = _RANGES[key]
            if not lo <= value <= hi:
                raise ConfigError(f"{key}: {value} is out of range [{lo}, {hi}]")
        values[key] = value
    cfg = EvalConfig(**values)
    if cfg.body is None:
        raise ConfigError("body: required; a best.json, a morphology JSON, a run directory, cheetah or reacher")
    if cfg.steps is not None and cfg.scale is not None:
        raise ConfigError("steps: give steps= or scale=, not both")
    if cfg.scenario is not None and cfg.scenario not in SCENARIOS:
        raise ConfigError(f"scenario: {cfg.scenario!r} is not one of {', '.join(SCENARIOS)}")
    return cfg


def load_body(spec: str | Path | Morphology, scenario: str | None = None) -> tuple[Morphology, str, str]:
    """-> (body, scenario name, label). Evolved bodies are checked against their scenario's
    ranges; the human designs are not (they are outside the evolved ranges by design)."""
    if isinstance(spec, Morphology):
        return spec, scenario or spec.scenario, spec.scenario
    s = str(spec)
    if s == "cheetah":
        return cheetah(), scenario or "cheetah", "cheetah"
    if s == "reacher":
        sc = scenario or "reach"
        if sc not in ("reach", "push"):
            raise ConfigError(f"scenario: the reacher is an arm; use reach or push, not {sc!r}")
        return reacher(sc), sc, "reacher"
    path = Path(s)
    if path.is_dir():
        path = path / "best.json"
    if not path.is_file():
        raise ConfigError(f"body: {s!r} is not a file, a run directory with best.json, cheetah or reacher")
    made = experiment.read_record(path.parent / "config.json")  # a run's best.json: say if it is an old run's
    if made is not None:
        experiment.note_if_old(path.parent, made)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"body: cannot read {str(path)!r} as JSON ({exc})") from None
    if isinstance(data, dict) and "morphology" in data:
        data = data["morphology"]
    body = parse_body(data)
    if scenario is not None and scenario != body.scenario:
        raise ConfigError(f"scenario: the body was made for {body.scenario!r}, not {scenario!r}")
    label = path.parent.name if path.name == "best.json" else path.stem
    return body, body.scenario, label


def budget(task: Task, steps: int | None, scale: float | None) -> int:
    if steps is not None:
        return int(steps)
    return max(1, int(round(task.steps * (scale if scale is not None else 1.0))))


def evaluate(body, scenario: str | None = None, out: str | Path | None = None, *, tasks=None, steps: int | None = None,
             scale: float | None = None, envs: int = DEFAULT_ENVS, seed: int = 0, device: str | None = None,
             ppo: PPOConfig | None = None, video: bool = True, progress: bool = False, log=print) -> dict:
    """Evaluate `body` on its scenario's tasks; writes `out`/eval.json (and per-task results,
    policies, TensorBoard) and returns the eval.json dict. Finished tasks found in `out` (same
    settings) are kept, so a killed evaluation resumes where it stopped."""
    from .env import BodyVecEnv
    from . import ppo as P

    morph, sc_name, label = load_body(body, scenario)
    sc = load_scenario(sc_name)
    task_list = resolve(sc_name, tasks)
    cfg = dataclasses.replace(ppo or PPOConfig(), envs=int(envs))
    out = Path(out) if out is not None else Path("evals") / f"{label}-{sc_name}-s{seed}"
    settings = {"scenario": sc_name, "body": label, "morphology": morph.to_dict(), "seed": int(seed),
                "tasks": [t.name for t in task_list],
                "budgets": {t.name: budget(t, steps, scale) for t in task_list}, "ppo": dataclasses.asdict(cfg),
                "experiment": experiment.environment()}
    _prepare_out(out, settings)
    results: dict[str, dict] = {}
    for i, task in enumerate(task_list):
        tdir = out / "tasks" / task.name
        done = tdir / "result.json"
        if done.is_file():
            results[task.name] = json.loads(done.read_text())
            log(f"{task.name}: finished earlier, max MA25 return {results[task.name]['max_ma25_return']}")
            continue
        tdir.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        env = BodyVecEnv(morph, sc, [task], cfg.envs, device=device, seed=seed * 1000 + i)
        setup = time.perf_counter() - t0
        writer = _writer(out / "tb" / task.name)
        bar = _progress(task.name) if progress else None
        res, alg = P.train(env, settings["budgets"][task.name], cfg, seed=seed * 1000 + i, writer=writer, progress=bar)
        if writer is not None:
            writer.close()
        import torch

        saved = alg.save()
        buf = __import__("io").BytesIO()
        torch.save({"algorithm": saved, "obs_dim": env.num_obs, "num_actions": env.num_actions,
                    "ppo": dataclasses.asdict(cfg), "task": dataclasses.asdict(task)}, buf)
        runs.atomic_write_bytes(tdir / "policy.pt", buf.getvalue())
        np.save(tdir / "returns.npy", np.asarray(res.returns, dtype=np.float32))
        row = {**res.summary(), "setup_seconds": setup, "seconds": res.seconds + setup, "device": env.device}
        if video:
            row["video"] = _video(morph, sc, env, alg, tdir, task, log)
        env.close()
        runs.write_json(done, row)
        results[task.name] = row
        log(f"{task.name}: max MA25 return {row['max_ma25_return']:.1f} over {row['episodes']} episodes, "
            f"{row['env_steps']} steps in {row['seconds']:.0f} s ({row['env_steps_per_s']:.0f} steps/s)")
    scores = [results[t.name]["max_ma25_return"] for t in task_list]
    finite = [s for s in scores if s is not None and np.isfinite(s)]
    report = {
        "scenario": sc_name,
        "body": label,
        "tasks": {t.name: {k: results[t.name].get(k) for k in (
            "max_ma25_return", "env_steps", "seconds", "episodes", "final_ma25_return", "env_steps_per_s",
            "unstable_episodes", "overflow_growths", "device", "video")} for t in task_list},
        "score": float(np.mean(finite)) if len(finite) == len(scores) else None,
        "seed": int(seed),
        "budgets": settings["budgets"],
    }
    runs.write_json(out / "eval.json", report)
    return report


def _prepare_out(out: Path, settings: dict) -> None:
    spath = out / "settings.json"
    if spath.is_file():
        old = json.loads(spath.read_text())
        experiment.check_resumable(out, old)  # another experiment version: refused; other packages: a warning
        new = json.loads(json.dumps(runs._clean(settings)))
        old.pop("experiment", None)
        new.pop("experiment", None)
        if old != new:
            diff = sorted(k for k in new if old.get(k) != new[k])
            raise runs.RunDirError(f"out: {str(out)!r} holds an evaluation with other settings ({', '.join(diff)}); "
                                   "choose another out=")
        return
    # a kill between creating `out` and writing settings.json leaves only our own folders (or
    # temp files): that is a fresh start, anything else is somebody else's directory
    if out.exists() and any(p.name not in ("tasks", "tb") and not p.name.startswith(".") for p in out.iterdir()):
        raise runs.RunDirError(f"out: {str(out)!r} exists and is not an evaluation directory; choose another out=")
    out.mkdir(parents=True, exist_ok=True)
    runs.check_writable(out)
    runs.write_json(spath, settings)


def _writer(path: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # pragma: no cover
        return None
    return SummaryWriter(str(path))


def _progress(name: str):
    state = {"t": time.perf_counter()}

    def show(it: int, total: int, fin: np.ndarray) -> None:
        now = time.perf_counter()
        if it == total or now - state["t"] > 10:
            state["t"] = now
            r = f"{fin.mean():.1f}" if fin.size else "-"
            print(f"  {name}: iteration {it}/{total}, mean return of episodes just finished {r}", flush=True)

    return show


def _video(morph, sc, env, alg, tdir: Path, task: Task, log) -> str | None:
    """A short MP4 of the trained policy's mean action (world 0), where a renderer works."""
    try:
        import imageio.v2 as imageio

        from .. import render
        from ..trajectory import Recording
    except ImportError as exc:
        log(f"{task.name}: no video ({exc})")
        return None
    from .ppo import policy_rollout

    every = 2
    try:
        qpos = policy_rollout(env, alg, min(task.episode_length, 400))[::every, 0].astype(np.float64)
        rec = Recording(pm=env.pm, labels=np.full((1, env.pm.model.nu), -1, dtype=np.int32), qpos=qpos[None],
                        every=every)
        path = tdir / "policy.mp4"
        writer = imageio.get_writer(str(path), fps=max(1, round(1.0 / rec.frame_dt)), codec="libx264", quality=7,
                                    macro_block_size=1, ffmpeg_log_level="error", pixelformat="yuv420p")
        try:
            for img in render.render_recording(rec, 0, 480, 360, captions=False):
                writer.append_data(img)
        finally:
            writer.close()
        return path.name
    except Exception as exc:  # a missing GL stack must not lose the trained policy
        log(f"{task.name}: no video ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
        return None


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        print("keys:", ", ".join(f.name for f in dataclasses.fields(EvalConfig)))
        return 0
    try:
        cfg = config_from_words(argv)
        ppo_cfg = PPOConfig(envs=cfg.envs, steps_per_env=cfg.steps_per_env, lr=cfg.lr, epochs=cfg.epochs,
                            minibatches=cfg.minibatches, entropy=cfg.entropy)
        report = evaluate(cfg.body, cfg.scenario, cfg.out, tasks=cfg.tasks, steps=cfg.steps, scale=cfg.scale,
                          envs=cfg.envs, seed=cfg.seed, device=cfg.device, ppo=ppo_cfg, video=cfg.video,
                          progress=cfg.progress)
    except (ConfigError, runs.RunDirError, MorphologyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # e.g. a device that does not exist
        print(f"error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    print(json.dumps(runs._clean({"score": report["score"], "tasks": {k: v["max_ma25_return"] for k, v in report["tasks"].items()}})))
    return 0


__all__ = ["EvalConfig", "PPOConfig", "config_from_words", "evaluate", "load_body", "main"]
