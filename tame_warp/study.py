"""The paper's study: a grid of scenario x method x seed, evolution then PPO evaluation, as Ray tasks.

    python -m tame_warp.study <study.yaml> [key=value ...]

Every run is one Ray task (`ray.init()` on this machine by default, `address=` to join a cluster)
that asks for `cpus_per_run` CPUs and, on a GPU cluster, `1 / runs_per_gpu` of a GPU, so Ray packs
`runs_per_gpu` runs on each GPU. A run evolves a body (`tame_warp.evolve.run`) into
`<out>/runs/<id>/` and evaluates it (`tame_warp.evaluate.evaluate`) into `<out>/runs/<id>/eval/`;
the "human" method only evaluates the predefined body (cheetah, reacher). The study is safe to
re-run: a run with `eval/eval.json` is finished and skipped, a killed evolution is resumed from its
checkpoint and a killed evaluation keeps its finished tasks (a run made with another experiment
version, `tame_warp.experiment`, refuses the whole study in one line, exit 2); a run that fails
is retried once (the `retries` key), and every failure is recorded in `<out>/failures.jsonl` (one
line: run, attempt, error) with its traceback in `<out>/errors/`. At the end `<out>/results.md` and CSVs are written
(`tame_warp.table`). Bad input: one line `error: <field>: <allowed>`, exit code 2.

The YAML format, the packing rule and the resume rules: docs/results.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from . import runs, table
from .cli import main_guard
from .config import build
from .evaluate import KEYS as EVAL_SCHEMA
from .evaluate import budget, check_envs, config_from_pairs, evaluate
from .evaluate.tasks import resolve
from .morphology.predefined import PREDEFINED_BODIES
from .registry import ALGORITHMS
from .runs import RunDirError, check_run_dir, is_finished
from .scenarios import ConfigError, load_scenario, scenario_names
from .schema import MISSING, Sweep, check, key, parse_overrides, specs, str_list, to_word, usage

HUMAN = "human"  # the method that evaluates a scenario's predefined body (its `evaluation.human`)

# The paper's ablations of TAME (the evolve keys that make them). "swapped_primitive" is the other
# primitive than the scenario's own; it is resolved per scenario.
ABLATIONS: dict[str, dict[str, Any]] = {
    "swapped_primitive": {"primitive": "swapped"},
    "same_primitive": {"same_primitive": True},
    "no_terrain": {"terrain": False},
    "no_resets": {"classifier.reset_every": 0},
    "lambda_1": {"lam": 1.0},
    "varea": {"algo": "varea"},
}
STUDY_SET = ("scenario", "algo", "seed", "out", "resume", "progress")  # evolve keys the study sets itself
STUDY_EVAL_SET = ("body", "scenario", "seed", "out", "device", "video", "progress")  # evaluate keys the study sets
EVAL_KEYS = tuple(k for k in EVAL_SCHEMA if k not in STUDY_EVAL_SET)  # the study YAML's eval: keys
DEVICES = ("auto", "cpu", "cuda")
# measured on an H100 (docs/benchmarks.md, "Packing study runs on one GPU"): 16 runs evolve 8.1x as
# many bodies per GPU-second as one under CUDA MPS (1.8x without MPS), and more did not fit 16 cores
DEFAULT_RUNS_PER_GPU = 16


def study_methods() -> tuple[str, ...]:
    """What `algos=` accepts: every registered algorithm and `human`."""
    return (*ALGORITHMS.names(), HUMAN)


def _mapping(where: str, value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: a mapping of key: value")
    return {str(k): v for k, v in value.items()}


def _seeds(where: str, value: Any) -> list[int]:
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= 10000:
            raise ConfigError(f"{where}: an integer in [1, 10000]")
        return list(range(value))
    if isinstance(value, list) and value:
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 2**31 - 1:
                raise ConfigError(f"{where}: an integer in [0, {2**31 - 1}]")
        if len(set(value)) != len(value):
            raise ConfigError(f"{where}: distinct seeds")
        return list(value)
    raise ConfigError(f"{where}: a count n (seeds 0..n-1) or a list of distinct integers")


def _non_empty(where: str, value: str) -> None:
    if not value.strip():
        raise ConfigError(f"{where}: a non-empty path")


@dataclass
class StudyConfig:
    out: str = key(
        MISSING,
        "the study folder",
        shown="`studies/<file name>`",
        text="exact",
        refine=_non_empty,
        refusal="a non-empty path",
    )
    scenarios: list[str] = key(MISSING, "any scenarios (YAML files in `scenarios/`)", items=scenario_names)
    algos: list[str] = key(
        MISSING,
        "any registered `evolve` algo and `human`: the scenario's predefined body evaluated (its "
        '`evaluation.human`: the cheetah for 2d/cheetah, the reacher for reach/push; none for 3d, the paper\'s "-")',
        shown="`[tame]`",
        items=study_methods,
    )
    seeds: list[int] = key(
        MISSING, "a count n (seeds 0..n-1) or a list; the seed of the evolution and of PPO", shown="1", convert=_seeds
    )
    ablations: list[str] = key(
        None,
        "TAME variants, each a set of evolve keys: `swapped_primitive` (`primitive=` "
        "the other one than the scenario's), `same_primitive` (`same_primitive=true`), "
        "`no_terrain` (`terrain=false`; skipped for arms, which have none), `no_resets` "
        "(`classifier.reset_every=0`), `lambda_1` (`lam=1.0`), `varea` (`algo=varea`)",
        shown="none",
        convert=lambda where, v: [] if v is None else str_list(where, v, tuple(ABLATIONS)),
    )
    ablation_scenarios: list[str] | None = key(
        None, "the scenarios that get the ablations (some of `scenarios`)", shown="all", convert=lambda where, v: v
    )
    evolve: dict[str, Any] = key(
        None,
        "evolve keys for every run (docs/runs.md), e.g. `{generations: 16, "
        "tamr.bodies: 408}`; `scenario`, `algo`, `seed`, `out` are the study's",
        shown="`{}`",
        convert=_mapping,
    )
    eval: dict[str, Any] = key(
        None,
        "evaluation keys: `steps` (per task) or `scale` (x the paper's budgets), "
        "`envs`, `tasks`, and PPO's `steps_per_env`, `lr`, `epochs`, `minibatches`, `entropy`",
        shown="`{}`",
        convert=_mapping,
    )
    per_scenario: dict[str, dict[str, dict[str, Any]]] = key(
        None, "`{<scenario>: {evolve: {...}, eval: {...}}}` over the two above", shown="`{}`", convert=_mapping
    )
    device: str = key(
        "auto", "`auto`: CUDA when the Ray cluster has GPUs, else CPU; `cpu`; `cuda`", choices=DEVICES, text="exact"
    )
    cpus_per_run: float = key(
        1.0,
        "CPUs each run asks Ray for (also torch's threads in it)",
        shown="1",
        lo=0.01,
        hi=1024,
        refusal="a number of CPUs in [0.01, 1024]",
    )
    runs_per_gpu: int = key(
        DEFAULT_RUNS_PER_GPU,
        "runs sharing one GPU: each run asks for `1/runs_per_gpu` GPU (measured best with CUDA MPS, below)",
        lo=1,
        hi=256,
        refusal="an integer in [1, 256]",
    )
    retries: int = key(
        1, "a failed run is tried this many more times in the same call", lo=0, hi=10, refusal="an integer in [0, 10]"
    )
    address: str | None = key(
        None,
        "a Ray address to join (`auto`, `host:port`, `ray://...`); null starts a local Ray",
        text="exact",
        refusal="a Ray address (auto, host:port, ray://host:port) or null for a local Ray",
    )
    num_cpus: int | None = key(
        None,
        "the local Ray's CPUs (the tests use `num_cpus: 2`)",
        shown="Ray's",
        lo=1,
        hi=100000,
        refusal="an integer in [1, 100000] or null",
    )
    num_gpus: int | None = key(
        None, "the local Ray's GPUs", shown="Ray's", lo=0, hi=10000, refusal="an integer in [0, 10000] or null"
    )
    object_store_mb: int | None = key(
        None,
        "the local Ray's object store in MiB (the tests use `object_store_mb: 100`)",
        shown="Ray's",
        lo=80,
        hi=10**7,
        refusal="an integer in [80, 10000000] or null",
    )
    video: bool = key(False, "videos of the trained policies", refusal="true or false")
    fresh_worker: bool = key(
        True,
        "a new worker process per run; false lets Ray reuse workers (saves ~15 s of imports per run: the smoke grid)",
        refusal="true or false",
    )


KEYS = specs(StudyConfig)


@dataclass
class RunSpec:
    """One cell of the grid: what to evolve (None for human) and how to evaluate it."""

    id: str
    scenario: str
    method: str  # tame, tamr, random, varea, nge, ..., human; or tame+<ablation>
    algo: str
    ablation: str | None
    seed: int
    evolve: dict[str, Any] | None  # the evolve keys (None: human), handed to config.build as they are
    body: str | None  # predefined body for human
    eval: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """study.json's `spec` and study.resolved.yaml's runs: the evolve keys as the words of the
        equivalent `python -m tame_warp.evolve` command, as the record always held them."""
        words = None if self.evolve is None else [f"{k}={to_word(v)}" for k, v in self.evolve.items()]
        return {
            "id": self.id,
            "scenario": self.scenario,
            "method": self.method,
            "algo": self.algo,
            "ablation": self.ablation,
            "seed": self.seed,
            "evolve_words": words,
            "body": self.body,
            "eval": dict(self.eval),
        }


# ---- the YAML ---------------------------------------------------------------------------------


def load_study(path: str | Path, overrides: Sequence[str] = ()) -> StudyConfig:
    """study.yaml (+ ``key=value`` overrides in Hydra's grammar, dotted keys for nested ones) -> a
    validated StudyConfig (ConfigError names the field)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"study: {str(p)!r} is not a file (a study YAML, e.g. studies/smoke.yaml)")
    try:
        raw = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"study: {str(p)!r} is not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"study: {str(p)!r} must hold a mapping of keys (out, scenarios, algos, seeds, ...)")
    for name, value in parse_overrides(overrides):
        if isinstance(value, Sweep):
            raise ConfigError(f"{name}: several values given; this command takes one")
        node, parts = raw, name.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{name}: {part} is not a mapping")
        node[parts[-1]] = None if value == "" else value  # key= is null, as an empty YAML value
    return parse_study(raw, default_out=f"studies/{p.stem}")


def parse_study(raw: dict[str, Any], default_out: str = "studies/study") -> StudyConfig:
    for name in raw:
        if name not in KEYS:
            raise ConfigError(f"{name}: unknown key; allowed: {', '.join(KEYS)}")
    given = {
        **raw,
        "out": raw.get("out") or default_out,
        "algos": raw.get("algos", ["tame"]),
        "seeds": raw.get("seeds", 1),
    }
    values = {
        name: check(spec, given.get(name, None if spec.default is MISSING else spec.default))
        for name, spec in KEYS.items()
    }
    scenarios = values["scenarios"]
    if values.get("ablation_scenarios") is not None:
        values["ablation_scenarios"] = str_list("ablation_scenarios", values["ablation_scenarios"], scenarios)
    per_sc: dict[str, dict[str, dict[str, Any]]] = {}
    for s, v in values.get("per_scenario", {}).items():
        if s not in scenarios:
            raise ConfigError(f"per_scenario.{s}: not a scenario of this study; allowed: {', '.join(scenarios)}")
        v = _mapping(f"per_scenario.{s}", v)
        for k in v:
            if k not in ("evolve", "eval"):
                raise ConfigError(f"per_scenario.{s}.{k}: unknown key; allowed: evolve, eval")
        per_sc[s] = {
            "evolve": _mapping(f"per_scenario.{s}.evolve", v.get("evolve")),
            "eval": _mapping(f"per_scenario.{s}.eval", v.get("eval")),
        }
    values["per_scenario"] = per_sc
    cfg = StudyConfig(**values)
    plan(cfg)  # every run's evolve and eval keys are checked before anything starts
    return cfg


# ---- the grid ---------------------------------------------------------------------------------


def _check_evolve(where: str, keys: dict[str, Any], scenario: str) -> None:
    for k in keys:
        if k in STUDY_SET:
            raise ConfigError(f"{where}.{k}: set by the study (use scenarios:, algos:, seeds:, out:)")
    try:
        build(list({"scenario": scenario, **keys}.items()))
    except ConfigError as exc:
        raise ConfigError(f"{where}.{exc}") from None


def _check_eval(where: str, keys: dict[str, Any], scenario: str) -> None:
    for k in keys:
        if k not in EVAL_KEYS:
            raise ConfigError(f"{where}.{k}: unknown key; allowed: {', '.join(EVAL_KEYS)}")
    try:
        ecfg = config_from_pairs({"body": "cheetah", **keys})
        task_list = resolve(scenario, keys.get("tasks"))
        check_envs(task_list, {t.name: budget(t, ecfg.steps, ecfg.scale) for t in task_list}, ecfg.ppo)
    except ConfigError as exc:
        raise ConfigError(f"{where}.{exc}") from None


def plan(cfg: StudyConfig) -> list[RunSpec]:
    """The grid, in a fixed order: scenario, then method (algos, then ablations), then seed."""
    specs: list[RunSpec] = []
    for s in cfg.scenarios:
        per = cfg.per_scenario.get(s, {"evolve": {}, "eval": {}})
        _check_evolve("evolve", cfg.evolve, s)
        _check_evolve(f"per_scenario.{s}.evolve", per["evolve"], s)
        ev = {**cfg.eval, **per["eval"]}
        _check_eval("eval" if not per["eval"] else f"per_scenario.{s}.eval", ev, s)
        base = {**cfg.evolve, **per["evolve"]}
        methods: list[tuple[str, str, str | None, dict[str, Any]]] = []
        for a in cfg.algos:
            methods.append((a, a, None, {}))
        if cfg.ablation_scenarios is None or s in cfg.ablation_scenarios:
            sc = load_scenario(s)
            for name in cfg.ablations:
                keys = dict(ABLATIONS[name])
                if "algo" in keys:  # another algorithm (VarEA): its own column, once
                    if keys["algo"] not in cfg.algos:
                        methods.append((keys["algo"], keys["algo"], None, {}))
                    continue
                if keys.get("primitive") == "swapped":
                    keys["primitive"] = "constant" if sc.rollout.primitive == "cosine" else "cosine"
                if name == "no_terrain" and sc.terrain.kind == "none":
                    continue  # nothing to remove (arms)
                if name == "lambda_1" and sc.fitness.lam == 1.0:
                    continue
                methods.append((f"tame+{name}", "tame", name, keys))
        human_body = load_scenario(s).evaluation.human
        if human_body is not None and human_body not in PREDEFINED_BODIES:
            raise ConfigError(
                f"evaluation.human: {human_body!r} (scenario {s}) is not a predefined body; "
                f"allowed: {', '.join(PREDEFINED_BODIES)} or null"
            )
        for method, algo, abl, keys in methods:
            if algo == HUMAN and human_body is None:
                continue  # no human design (3d: the paper's '-')
            if algo != HUMAN:  # the whole run's keys together (the study's, the scenario's, the ablation's)
                _check_evolve(
                    f"ablations.{abl}" if abl else ("evolve" if not per["evolve"] else f"per_scenario.{s}.evolve"),
                    {**base, **keys},
                    s,
                )
            for seed in cfg.seeds:
                rid = f"{s}-{method.replace('+', '-')}-s{seed}"
                if algo == HUMAN:
                    specs.append(RunSpec(rid, s, method, algo, None, seed, None, human_body, ev))
                    continue
                run_keys = {**base, **keys, "scenario": s, "algo": algo, "seed": seed, "progress": False}
                specs.append(RunSpec(rid, s, method, algo, abl, seed, run_keys, None, ev))
    return specs


# ---- one run (inside a Ray task) --------------------------------------------------------------


def run_one(spec: RunSpec, run_dir: str, device: str, threads: int | None, video: bool) -> dict[str, Any]:
    """Evolve (resuming a killed evolution) then evaluate one grid cell; never raises: returns
    {"ok", "stage", "error", "traceback", "seconds", "score"}. Logs go to <run_dir>/study.log."""
    rd = Path(run_dir)
    cell = runs.RunDir(rd)
    rd.mkdir(parents=True, exist_ok=True)
    stage, t_start = "setup", time.time()
    info: dict[str, Any] = {"id": spec.id, "ok": False, "stage": stage, "host": os.uname().nodename, "device": device}
    with (
        open(cell.cell_log, "a", buffering=1) as logf,
        contextlib.redirect_stdout(logf),
        contextlib.redirect_stderr(logf),
    ):

        def log(msg: str) -> None:
            print(msg, flush=True)

        log(f"=== {time.strftime('%Y-%m-%d %H:%M:%S')} {spec.id} on {info['host']} ({device})")
        try:
            if threads:
                import torch

                torch.set_num_threads(max(1, threads))
            meta = {"spec": spec.to_dict(), "device": device}
            runs.write_json(cell.cell, meta)
            t_evo = 0.0
            if spec.evolve is not None:
                stage = "evolve"
                if not cell.evolved.is_file():
                    t0 = time.perf_counter()
                    _evolve(spec.evolve, rd, device, threads, log)
                    t_evo = time.perf_counter() - t0
                    runs.write_json(cell.evolved, {"seconds": t_evo, "device": device})
                else:
                    log("evolution finished earlier")
            stage = "eval"
            t0 = time.perf_counter()
            report = _evaluate(spec, rd, device, video, log)
            info.update(ok=True, score=report.get("score"), evolve_seconds=t_evo, eval_seconds=time.perf_counter() - t0)
        except BaseException as exc:  # noqa: BLE001 - a run's failure is data, recorded by the driver
            first = str(exc).splitlines()[0] if str(exc) else ""
            info.update(error=f"{type(exc).__name__}: {first}".rstrip(": "), traceback=traceback.format_exc())
            log(info["traceback"])
            if isinstance(exc, KeyboardInterrupt):
                raise
        info.update(stage=stage, seconds=time.time() - t_start)
        log(f"=== {'finished' if info['ok'] else 'failed in ' + stage} after {info['seconds']:.0f} s")
    return info


def _evolve(keys: dict[str, Any], rd: Path, device: str, threads: int | None, log) -> None:
    from . import evolve  # the loop's imports (torch, Warp) only inside the Ray task

    pairs = list(keys.items()) + [("out", str(rd))]
    if device == "cpu":
        pairs += [("backend", "native"), ("device", "cpu")]
    elif device == "cuda":
        pairs += [("backend", "mjwarp"), ("device", "cuda:0")]
    if threads and "threads" not in keys:
        pairs.append(("threads", threads))
    if runs.RunDir(rd).started():
        pairs.append(("resume", True))
        log("resuming the evolution from its checkpoint")
    cfg, sc, sc_overrides = build(pairs)
    evolve.run(cfg, sc, sc_overrides, log=log, given={k for k, _ in pairs})


def _evaluate(spec: RunSpec, rd: Path, device: str, video: bool, log) -> dict[str, Any]:
    body = spec.body if spec.body is not None else str(rd)
    cfg = config_from_pairs({**spec.eval, "body": body})
    return evaluate(
        cfg.body,
        spec.scenario,
        runs.RunDir(rd).eval.path,
        tasks=cfg.tasks,
        steps=cfg.steps,
        scale=cfg.scale,
        envs=cfg.ppo.envs,
        seed=spec.seed,
        device="cuda:0" if device == "cuda" else "cpu",
        ppo=cfg.ppo,
        video=video,
        progress=False,
        log=log,
    )


# ---- the driver ------------------------------------------------------------------------------


class Recorder:
    """The study folder's bookkeeping: status.json (one entry per run) and failures.jsonl."""

    def __init__(self, out: Path, specs: list[RunSpec]):
        self.out = out
        self.dir = runs.StudyDir(out)
        self.dir.errors.mkdir(parents=True, exist_ok=True)
        self.status: dict[str, dict[str, Any]] = {
            s.id: {"method": s.method, "scenario": s.scenario, "seed": s.seed, "state": "pending", "attempts": 0}
            for s in specs
        }

    def set(self, rid: str, **kw) -> None:
        self.status[rid].update(kw)
        runs.write_json(self.dir.status, self.status)

    def failure(self, rid: str, attempt: int, stage: str, error: str, tb: str) -> None:
        path = self.dir.error_file(f"{rid}.attempt{attempt}.{time.strftime('%Y%m%d-%H%M%S')}.txt")
        runs.atomic_write_text(path, tb)
        name = str(path.relative_to(self.out))
        row = {
            "run": rid,
            "attempt": attempt,
            "stage": stage,
            "error": error,
            "traceback": name,
            "time": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        with open(self.dir.failures, "a") as f:
            f.write(json.dumps(row) + "\n")


def _ray_init(cfg: StudyConfig):
    import ray

    if ray.is_initialized():
        return ray
    kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": "WARNING"}
    if cfg.address:
        kw["address"] = cfg.address
    else:
        if cfg.num_cpus is not None:
            kw["num_cpus"] = cfg.num_cpus
        if cfg.num_gpus is not None:
            kw["num_gpus"] = cfg.num_gpus
        if cfg.object_store_mb is not None:
            kw["object_store_memory"] = cfg.object_store_mb << 20
    ray.init(**kw)
    return ray


def resources(cfg: StudyConfig, gpus_in_cluster: float) -> tuple[str, float, float]:
    """(device, num_cpus, num_gpus) of every run task: the packing rule of docs/results.md."""
    device = cfg.device
    if device == "auto":
        device = "cuda" if gpus_in_cluster > 0 else "cpu"
    if device == "cuda":
        if gpus_in_cluster <= 0:
            raise ConfigError("device: cuda asked for, but the Ray cluster has no GPU; use device: auto or cpu")
        return device, cfg.cpus_per_run, 1.0 / cfg.runs_per_gpu
    return device, cfg.cpus_per_run, 0.0


def execute(cfg: StudyConfig, log=print) -> int:
    """Run every unfinished run of the study; returns 0 when all are finished, 1 otherwise."""
    specs = plan(cfg)
    out = Path(cfg.out)
    where = runs.StudyDir(out)
    for s in specs:  # a cell made under other rules is neither skipped as finished nor resumed
        check_run_dir(where.cell(s.id).path)
    out.mkdir(parents=True, exist_ok=True)
    runs.check_writable(out)
    runs.atomic_write_text(
        where.resolved,
        yaml.safe_dump({"config": dataclasses.asdict(cfg), "runs": [s.to_dict() for s in specs]}, sort_keys=False),
    )
    rec = Recorder(out, specs)
    todo = []
    for s in specs:
        if is_finished(where.cell(s.id).path):
            rec.set(s.id, state="finished", skipped=True)
        else:
            todo.append(s)
    log(f"study {out}: {len(specs)} runs, {len(specs) - len(todo)} finished earlier (skipped), {len(todo)} to run")
    if todo:
        ray = _ray_init(cfg)
        gpus = float(ray.cluster_resources().get("GPU", 0.0))
        device, ncpu, ngpu = resources(cfg, gpus)
        threads = max(1, int(ncpu))
        log(
            f"ray: {ray.cluster_resources().get('CPU', 0):g} CPUs, {gpus:g} GPUs; each run asks for {ncpu:g} CPU(s)"
            + (f" and {ngpu:g} GPU ({cfg.runs_per_gpu} runs per GPU)" if ngpu else "")
            + f"; device {device}"
        )
        # max_calls=1: a fresh worker process per run (torch threads, Warp and MuJoCo state never leak between runs)
        task = ray.remote(max_calls=1 if cfg.fresh_worker else 0)(run_one).options(
            num_cpus=ncpu, num_gpus=ngpu, max_retries=0
        )
        pending: dict[Any, tuple[RunSpec, int]] = {}

        def submit(s: RunSpec, attempt: int) -> None:
            ref = task.remote(s, str(where.cell(s.id).path), device, threads, cfg.video)
            pending[ref] = (s, attempt)
            rec.set(s.id, state="running", attempts=attempt)

        for s in todo:
            submit(s, 1)
        done_n = len(specs) - len(todo)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            s, attempt = pending.pop(ready[0])
            try:
                info = ray.get(ready[0])
            except Exception as exc:  # the worker died (segfault, OOM kill): no traceback from it
                info = {
                    "ok": False,
                    "stage": "worker",
                    "error": f"{type(exc).__name__}: {(str(exc).splitlines() or [''])[0]}",
                    "traceback": str(exc),
                }
            if info.get("ok") and is_finished(where.cell(s.id).path):
                done_n += 1
                rec.set(
                    s.id,
                    state="finished",
                    skipped=False,
                    score=info.get("score"),
                    seconds=info.get("seconds"),
                    error=None,
                )
                sc = info.get("score")
                log(
                    f"[{done_n}/{len(specs)}] {s.id}: finished, score {sc if sc is None else round(sc, 2)} "
                    f"({info.get('seconds', 0):.0f} s)"
                )
                continue
            err = info.get("error") or "no eval.json written"
            rec.failure(s.id, attempt, info.get("stage", "?"), err, info.get("traceback") or err)
            if attempt <= cfg.retries:
                log(f"{s.id}: failed in {info.get('stage')} ({err}); retrying (attempt {attempt + 1})")
                submit(s, attempt + 1)
            else:
                rec.set(s.id, state="failed", error=err, stage=info.get("stage"))
                log(f"{s.id}: failed in {info.get('stage')} ({err}); recorded in {where.failures}")
    failed = [k for k, v in rec.status.items() if v["state"] != "finished"]
    try:
        paths = table.write(out)
        log(f"table: {', '.join(str(p) for p in paths)}")
    except Exception as exc:  # noqa: BLE001 - the runs are done; the table can be rewritten by tame_warp.table
        log(f"table: not written ({type(exc).__name__}: {exc}); run python -m tame_warp.table {out}")
    if failed:
        log(f"{len(failed)} run(s) not finished: {', '.join(failed)}; run the same command again to retry them")
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(usage(__doc__, KEYS))
        return 2
    return main_guard(lambda words: execute(load_study(words[0], words[1:])), argv, __doc__, KEYS, (RunDirError,))


if __name__ == "__main__":
    sys.exit(main())
