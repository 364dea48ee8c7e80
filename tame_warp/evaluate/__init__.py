"""PPO evaluation of a body (SPEC section 6): one fresh rsl-rl PPO per task on many mujoco_warp
copies of the body, the paper's score = mean over tasks of the maximum 25-episode moving average
of training episode return.

    python -m tame_warp.evaluate body=<best.json | run dir | cheetah | reacher | *_release> [scenario=...]
        [tasks=...] [steps=... | scale=...] [ppo=rsl | paper] [envs=...] [seed=...] [out=...] [device=...]

See docs/evaluation.md. From Python: `evaluate(body, scenario, out, ...)` -> the eval.json dict.
"""

from __future__ import annotations

import dataclasses
import io
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import experiment, runs
from ..atomic import atomic_write_bytes
from ..cli import main_guard
from ..runs import load_body
from ..scenarios import ConfigError, load_scenario, scenario_names
from ..schema import from_pairs, key, keys_of, pairs_from_words, specs
from .ppo import PPOConfig, paper_ppo, with_preset
from .tasks import Task, resolve


def _task_words(name: str, value: Any) -> Any:
    """tasks= as words: a name (paper, goals, a task) or a list of names; resolved per scenario."""
    if isinstance(value, (list, tuple)):
        return [str(v) for v in value]
    return None if value is None else str(value)


@dataclass
class EvalConfig:
    body: str | None = key(
        None,
        "a `best.json`, a morphology JSON (docs/morphology.md), a run directory (its "
        "`best.json`), `cheetah` or `reacher` (ours), `cheetah_release` or `reacher_release` (the "
        "authors' release's, the paper's Human bodies)",
        shown="required",
        text="any",
    )
    scenario: str | None = key(
        None,
        "`cheetah` defaults to the cheetah scenario, `reacher` to `reach` "
        "(`scenario=push` for pushing); an evolved body must be evaluated in the scenario it "
        "was made for",
        shown="the body's",
        text="any",
        choices=scenario_names,
    )
    tasks: Any = key(
        None,
        "`paper` (the paper's tasks), `goals` (appendix C, 2d/3d), or a list of task names (below)",
        shown="`paper`",
        convert=_task_words,
    )
    steps: int | None = key(
        None,
        "env steps per task (absolute); give `steps` or `scale`, not both",
        shown="the paper's budgets",
        lo=1,
        hi=10**9,
    )
    scale: float | None = key(None, "a factor on the paper's budgets (instead of `steps`)", shown="1", lo=1e-6, hi=1e3)
    seed: int = key(0, "PPO seed, reset noise and goals derive from it", lo=0, hi=2**31 - 1)
    out: str | None = key(None, "evaluation directory", shown="`evals/<body>-<scenario>-s<seed>`", text="any")
    device: str | None = key(
        None, "Warp device of the worlds; torch follows it", shown="`cuda:0` if present, else `cpu`", text="any"
    )
    video: bool = key(True, "a short MP4 of each trained policy (mean action, world 0), where the renderer works")
    progress: bool = key(True, "a line per task every 10 s with the mean return of the episodes just finished")
    ppo: PPOConfig = dataclasses.field(default_factory=PPOConfig)  # its keys are the command's: envs=, lr=, ...


NESTED = {"ppo": PPOConfig}
KEYS = keys_of(EvalConfig, NESTED)


def config_from_pairs(pairs: Sequence[tuple[str, Any]] | dict[str, Any]) -> EvalConfig:
    """(key, value) pairs or a dict (the study's eval keys) -> a checked EvalConfig."""
    cfg = from_pairs(EvalConfig, pairs, "one value expected (sweeps: use tame_warp.study)", NESTED)
    given = {k for k, _ in (pairs.items() if isinstance(pairs, dict) else pairs)} & set(specs(PPOConfig))
    cfg.ppo = with_preset(cfg.ppo, given)
    if cfg.body is None:
        raise ConfigError(
            "body: required; a best.json, a morphology JSON, a run directory, or one of " + ", ".join(runs.PREDEFINED)
        )
    if cfg.steps is not None and cfg.scale is not None:
        raise ConfigError("steps: give steps= or scale=, not both")
    return cfg


def config_from_words(words: Sequence[str]) -> EvalConfig:
    """The command's ``key=value`` words (Hydra's grammar) -> a checked EvalConfig."""
    return config_from_pairs(pairs_from_words(words))


def budget(task: Task, steps: int | None, scale: float | None) -> int:
    if steps is not None:
        return int(steps)
    return max(1, int(round(task.steps * (scale if scale is not None else 1.0))))


def counted_episodes_floor(task: Task, steps: int, envs: int, steps_per_env: int) -> int:
    """The fewest training episodes a task's score can count at this budget and world count, with
    no episode ended early: PPO runs whole iterations of `steps_per_env` steps on every world; with
    several worlds each starts spread over the episode and its first, cut-short episode is left out
    (`ppo.train`), so a world counts whole episodes after its first one ends (at the latest after
    one episode length); one world counts every episode from its reset."""
    per_world = max(1, -(-int(steps) // (int(envs) * int(steps_per_env)))) * int(steps_per_env)
    whole = per_world // int(task.episode_length)
    return int(envs) * (whole if envs == 1 else max(0, whole - 1))


def check_envs(task_list: Sequence[Task], budgets: dict[str, int], cfg: PPOConfig, where: str = "envs") -> None:
    """Refuse a world count at which some task may count no training episode at all, its score
    null by construction: 512 worlds at the 2d budget of 500k steps run 992 steps a world, less
    than the one whole episode of 1000 that would count after each world's first (docs/evaluation.md,
    "How many worlds"). Episodes that end early (falls, reaching) only add counted ones; with fewer
    than MA_WINDOW counted the moving-average maximum is their mean (`ppo.max_moving_average`)."""
    for t in task_list:
        steps = budgets[t.name]
        if counted_episodes_floor(t, steps, cfg.envs, cfg.steps_per_env) >= 1:
            continue
        ok = [n for n in range(1, cfg.envs) if counted_episodes_floor(t, steps, n, cfg.steps_per_env) >= 1]
        allowed = f"an integer in [1, {max(ok)}]" if ok else "none (raise the task's steps)"
        raise ConfigError(
            f"{where}: {cfg.envs} worlds may count no episode of task {t.name!r} ({steps} steps, episodes of "
            f"{t.episode_length}, {cfg.steps_per_env} steps per iteration: its score would be null); allowed: {allowed}"
        )


def evaluate(
    body,
    scenario: str | None = None,
    out: str | Path | None = None,
    *,
    tasks=None,
    steps: int | None = None,
    scale: float | None = None,
    envs: int | None = None,
    seed: int = 0,
    device: str | None = None,
    ppo: PPOConfig | None = None,
    video: bool = True,
    progress: bool = False,
    log=print,
) -> dict:
    """Evaluate `body` on its scenario's tasks; writes `out`/eval.json (and per-task results,
    policies, TensorBoard) and returns the eval.json dict. Finished tasks found in `out` (same
    settings) are kept, so a killed evaluation resumes where it stopped."""
    from . import ppo as P
    from .env import BodyVecEnv

    morph, sc_name, label = load_body(body, scenario)
    sc = load_scenario(sc_name)
    task_list = resolve(sc, tasks)
    cfg = ppo or PPOConfig()
    if envs is not None:
        cfg = dataclasses.replace(cfg, envs=int(envs))
    check_envs(task_list, {t.name: budget(t, steps, scale) for t in task_list}, cfg)
    out = Path(out) if out is not None else Path("evals") / f"{label}-{sc_name}-s{seed}"
    settings: dict[str, Any] = {
        "scenario": sc_name,
        "body": label,
        "morphology": morph.to_dict(),
        "seed": int(seed),
        "tasks": [t.name for t in task_list],
        "budgets": {t.name: budget(t, steps, scale) for t in task_list},
        "ppo": dataclasses.asdict(cfg),
        "experiment": experiment.environment(sc_name),
    }
    ed = runs.EvalDir(out)
    _prepare_out(out, settings)
    results: dict[str, dict] = {}
    for i, task in enumerate(task_list):
        tdir = ed.task(task.name)
        done = ed.task_result(tdir)
        if done.is_file():
            results[task.name] = json.loads(done.read_text())
            log(f"{task.name}: finished earlier, max MA25 return {results[task.name]['max_ma25_return']}")
            continue
        tdir.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        env = BodyVecEnv(morph, sc, [task], cfg.envs, device=device, seed=seed * 1000 + i)
        setup = time.perf_counter() - t0
        writer = _writer(ed.tb / task.name)
        bar = _progress(task.name) if progress else None
        res, alg = P.train(env, settings["budgets"][task.name], cfg, seed=seed * 1000 + i, writer=writer, progress=bar)
        if writer is not None:
            writer.close()
        import torch

        saved = alg.save()
        buf = io.BytesIO()
        torch.save(
            {
                "algorithm": saved,
                "obs_dim": env.num_obs,
                "num_actions": env.num_actions,
                "ppo": dataclasses.asdict(cfg),
                "task": dataclasses.asdict(task),
            },
            buf,
        )
        atomic_write_bytes(ed.task_policy(tdir), buf.getvalue())
        np.save(ed.task_returns(tdir), np.asarray(res.returns, dtype=np.float32))
        row = {**res.summary(), "setup_seconds": setup, "seconds": res.seconds + setup, "device": env.device}
        if video:
            row["video"] = _video(morph, sc, env, alg, tdir, task, log)
        env.close()
        runs.write_json(done, row)
        results[task.name] = row
        log(
            f"{task.name}: max MA25 return {row['max_ma25_return']:.1f} over {row['episodes']} episodes, "
            f"{row['env_steps']} steps in {row['seconds']:.0f} s ({row['env_steps_per_s']:.0f} steps/s)"
        )
    scores = [results[t.name]["max_ma25_return"] for t in task_list]
    finite = [s for s in scores if s is not None and np.isfinite(s)]
    report = {
        "scenario": sc_name,
        "body": label,
        "tasks": {
            t.name: {
                k: results[t.name].get(k)
                for k in (
                    "max_ma25_return",
                    "env_steps",
                    "seconds",
                    "episodes",
                    "final_ma25_return",
                    "env_steps_per_s",
                    "unstable_episodes",
                    "overflow_growths",
                    "device",
                    "video",
                )
            }
            for t in task_list
        },
        "score": float(np.mean(finite)) if len(finite) == len(scores) else None,
        "seed": int(seed),
        "budgets": settings["budgets"],
    }
    runs.write_json(ed.report, report)
    return report


def _prepare_out(out: Path, settings: dict) -> None:
    ed = runs.EvalDir(out)
    spath = ed.settings
    if spath.is_file():
        old = json.loads(spath.read_text())
        runs.check_resumable(out, old)  # another experiment version: refused; other packages: a warning
        new = json.loads(json.dumps(runs.json_safe(settings)))
        old.pop("experiment", None)
        new.pop("experiment", None)
        if old != new:
            diff = sorted(k for k in new if old.get(k) != new[k])
            raise runs.RunDirError(
                f"out: {str(out)!r} holds an evaluation with other settings ({', '.join(diff)}); choose another out="
            )
        return
    # a kill between creating `out` and writing settings.json leaves only our own folders (or
    # temp files): that is a fresh start, anything else is somebody else's directory
    if out.exists() and any(not ed.is_own(p.name) and not p.name.startswith(".") for p in out.iterdir()):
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
        rec = Recording(
            pm=env.pm, labels=np.full((1, env.pm.model.nu), -1, dtype=np.int32), qpos=qpos[None], every=every
        )
        path = runs.EvalDir.task_video(tdir)
        writer = imageio.get_writer(
            str(path),
            fps=max(1, round(1.0 / rec.frame_dt)),
            codec="libx264",
            quality=7,
            macro_block_size=1,
            ffmpeg_log_level="error",
            pixelformat="yuv420p",
        )
        try:
            for img in render.render_recording(rec, 0, 480, 360, captions=False):
                writer.append_data(img)
        finally:
            writer.close()
        return path.name
    except Exception as exc:  # a missing GL stack must not lose the trained policy
        log(f"{task.name}: no video ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
        return None


def _run(words: list[str]) -> int:
    cfg = config_from_words(words)
    report = evaluate(
        cfg.body,
        cfg.scenario,
        cfg.out,
        tasks=cfg.tasks,
        steps=cfg.steps,
        scale=cfg.scale,
        envs=cfg.ppo.envs,
        seed=cfg.seed,
        device=cfg.device,
        ppo=cfg.ppo,
        video=cfg.video,
        progress=cfg.progress,
    )
    print(
        json.dumps(
            runs.json_safe(
                {"score": report["score"], "tasks": {k: v["max_ma25_return"] for k, v in report["tasks"].items()}}
            )
        )
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    # ValueError: e.g. a device that does not exist
    return main_guard(_run, argv, __doc__, KEYS, (runs.RunDirError, ValueError))


__all__ = [
    "EvalConfig",
    "PPOConfig",
    "paper_ppo",
    "config_from_pairs",
    "config_from_words",
    "evaluate",
    "load_body",
    "main",
]
