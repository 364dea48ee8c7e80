"""Results tables of a study in the paper's Table 1 layout, next to the paper's numbers.

    python -m tame_warp.table <study dir> [out=<dir>] [beside=[<dir>,...]]

Reads every run directory under `<study dir>/runs/` (or `<study dir>` itself), recognises each
run's method and ablation from its own files (config.yaml of the evolution: algo, primitive,
same_primitive, terrain, reset_every, lam; `eval/eval.json` for the score; a run with no
config.yaml whose body is the cheetah or the reacher is the "Human" design), and writes
`results.md`, `results.csv` (one row per table cell), `runs.csv` (one row per run) and
`results.png` (Table 1 as bars per scenario, ours beside the paper's, each with its standard
error). A cell is mean +- standard error over seeds (n = runs with a score); cells without runs are
empty. results.md also ranks the evolved bodies' TAME fitness against their PPO scores (Spearman).
`beside` adds "Table 1 by record": each cell of this study and of other studies or records (a CPU
record and a GPU one, say) in a column of its own, with its hours a run and its devices; and "The
same body in several records": the cells evaluated on the very same body with the same PPO settings
in more than one of them (Random and Human bodies do not depend on the device; a TAMR ranking may
pick the same body on both), which measures PPO's own spread on one body apart from the bodies'.
"""

from __future__ import annotations

import csv
import io
import json
import math
import statistics
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .atomic import atomic_write_bytes, atomic_write_text
from .cli import main_guard
from .config import flat_run
from .experiment import EXPERIMENT_VERSION, is_old, read_record
from .morphology.predefined import PREDEFINED_BODIES
from .runs import RunDir, StudyDir, evolve_seconds, read_json, read_yaml
from .scenarios import ConfigError, load_scenario
from .schema import key, parse_words, specs


def _non_empty(name: str, value: str | None) -> None:
    if value is not None and not value.strip():
        raise ConfigError(f"{name}: a non-empty folder")


def folder_list(where: str, value: Any) -> list[str]:
    """`beside`'s value: one folder or a list of them, each an existing directory."""
    items = [] if value is None else [value] if isinstance(value, str) else list(value)
    for v in items:
        if not Path(str(v)).is_dir():
            raise ConfigError(f"{where}: {str(v)!r} is not a directory (a study folder or a record)")
    return [str(v) for v in items]


@dataclass
class TableArgs:
    study: str | None = key(
        None,
        "the study folder (the first bare word): its `runs/`, or run directories in it",
        shown="required",
        text="any",
    )
    out: str | None = key(
        None,
        "where results.md, results.csv, runs.csv and results.png go",
        shown="the study folder",
        text="any",
        refine=_non_empty,
    )
    beside: list[str] = key(
        (),
        "other study folders or records, each a column of results.md's 'Table 1 by record'",
        shown="none",
        text="any",
        convert=folder_list,
    )


KEYS = specs(TableArgs)


ENVS = ("cheetah", "2d", "3d", "reach", "push")
METHODS = ("tame", "tamr", "random", "nge", "nge_prune", "human")
NAMES = {
    "tame": "TAME",
    "tamr": "TAMR",
    "random": "Random",
    "nge": "NGE-like",
    "nge_prune": "NGE-Prune",
    "human": "Human",
    "varea": "VarEA",
}
ABLATION_NAMES = {
    "swapped_primitive": "swapped primitive",
    "same_primitive": "same primitive for all joints",
    "no_terrain": "no terrain",
    "no_resets": "no resets",
    "lambda_1": "lambda = 1",
}
# algorithms whose best body's fitness is TAME's (SPEC 4): those the rank correlation pools
TAME_FITNESS = ("tame", "tamr")
ABLATION_ROWS = ("tame", "swapped_primitive", "same_primitive", "no_terrain", "no_resets", "lambda_1", "varea")

# SPEC section 7 (the paper's Table 1, mean +- s.e.)
PAPER: dict[str, dict[str, tuple[float, float]]] = {
    "cheetah": {
        "tame": (1000, 56),
        "tamr": (955, 25),
        "random": (975, 42),
        "nge": (1013, 54),
        "nge_prune": (1034, 52),
        "human": (847, 12),
    },
    "2d": {
        "tame": (700, 43),
        "tamr": (467, 36),
        "random": (330, 37),
        "nge": (649, 43),
        "nge_prune": (641, 23),
        "human": (847, 12),
    },
    "3d": {"tame": (534, 39), "tamr": (348, 38), "random": (302, 22), "nge": (476, 48), "nge_prune": (538, 72)},
    "reach": {
        "tame": (-0.1, 15),
        "tamr": (8.1, 10),
        "random": (-40.7, 26),
        "nge": (-117.5, 14),
        "nge_prune": (-131.5, 17),
        "human": (89.1, 0.4),
    },
    "push": {
        "tame": (-296, 16),
        "tamr": (-313, 15),
        "random": (-449, 10),
        "nge": (-364, 24),
        "nge_prune": (-344, 13),
        "human": (-389, 37),
    },
}
PAPER_VAREA: dict[str, float] = {"2d": 360, "3d": 226, "push": -293}
PAPER_HOURS: dict[str, dict[str, float]] = {
    "tame": {"2d": 2.3, "3d": 3.3, "reach": 1.1, "push": 1.4},
    "nge": {"2d": 3.9, "3d": 5.2, "reach": 1.4, "push": 1.8},
}
PAPER_HOURS_NOTE = "paper: TAME on 2 cores, NGE-like on 8 cores"


@dataclass
class Run:
    dir: Path
    scenario: str
    method: str  # tame, tamr, random, varea, nge, nge_prune, human, or another algo
    ablations: tuple[str, ...] = ()
    seed: int | None = None
    score: float | None = None
    finished: bool = False
    tasks: dict[str, float | None] = field(default_factory=dict)
    evolve_seconds: float | None = None
    eval_seconds: float | None = None
    best_fitness: float | None = None
    device: str | None = None

    @property
    def row(self) -> str:
        """The ablation table's row: the ablation names joined, 'varea', or the plain method."""
        if self.ablations:
            base = "" if self.method == "tame" else f"{self.method}+"
            return base + "+".join(self.ablations)
        return self.method


def ablations_of(config: dict[str, Any]) -> tuple[str, ...]:
    """The paper's ablations a run's config.yaml shows, compared with its scenario's defaults."""
    run, sc = flat_run(config.get("run", {})), config.get("scenario", {})
    try:
        default = load_scenario(run["scenario"])
    except Exception:  # noqa: BLE001 - an unknown scenario has no defaults to compare with
        return ()
    found = []
    prim = (sc.get("rollout") or {}).get("primitive", run.get("primitive"))
    if prim is not None and prim != default.rollout.primitive:
        found.append("swapped_primitive")
    if run.get("same_primitive"):
        found.append("same_primitive")
    kind = (sc.get("terrain") or {}).get("kind")
    if (kind == "none" and default.terrain.kind != "none") or (
        run.get("terrain") is False and default.terrain.kind != "none"
    ):
        found.append("no_terrain")
    if run.get("classifier.reset_every") == 0:
        found.append("no_resets")
    lam = (sc.get("fitness") or {}).get("lam", run.get("lam"))
    if lam is not None and float(lam) == 1.0 and default.fitness.lam != 1.0:
        found.append("lambda_1")
    return tuple(found)


def read_run(rd: Path) -> Run | None:
    """One run directory -> Run (None when it is not a run of any kind)."""
    d = RunDir(rd)
    config = read_yaml(d.config_yaml)
    ev = read_json(d.eval.report)
    meta = read_json(d.cell) or {}
    spec = meta.get("spec") or {}
    if isinstance(config, dict) and isinstance(config.get("run"), dict):
        run = config["run"]
        r = Run(rd, str(run.get("scenario")), str(run.get("algo")), ablations_of(config), run.get("seed"))
    elif isinstance(ev, dict) and ev.get("body") in PREDEFINED_BODIES:
        r = Run(rd, str(ev.get("scenario")), "human", (), ev.get("seed"))
    elif spec.get("algo") == "human":
        r = Run(rd, str(spec.get("scenario")), "human", (), spec.get("seed"))
    elif spec:
        r = Run(rd, str(spec.get("scenario")), str(spec.get("algo")), (), spec.get("seed"))
    else:
        return None
    r.device = meta.get("device")
    if isinstance(ev, dict) and "score" in ev:
        r.finished = True
        s = ev.get("score")
        r.score = float(s) if s is not None and math.isfinite(float(s)) else None
        tasks = ev.get("tasks") or {}
        r.tasks = {k: (v or {}).get("max_ma25_return") for k, v in tasks.items()}
        secs = [(v or {}).get("seconds") for v in tasks.values()]
        r.eval_seconds = float(sum(x for x in secs if x is not None)) if secs else None
    r.evolve_seconds = evolve_seconds(rd)
    best = read_json(d.best)
    if isinstance(best, dict) and best.get("fitness") is not None:
        r.best_fitness = float(best["fitness"])
    return r


def collect(study: str | Path) -> list[Run]:
    study = Path(study)
    cells = StudyDir(study).runs
    root = cells if cells.is_dir() else study
    out = []
    old = []
    for rd in sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []:
        r = read_run(rd)
        if r is not None:
            out.append(r)
            if _old_run(rd):
                old.append(rd.name)
    if old:
        print(
            f"note: {len(old)} of {len(out)} runs in {study} were made with another experiment version than "
            f"their scenario's current one (latest {EXPERIMENT_VERSION}; other rules; {', '.join(old[:3])}{', ...' if len(old) > 3 else ''})",
            file=sys.stderr,
        )
    return out


def _old_run(rd: Path) -> bool:
    """Whether a run's config.json or its evaluation's settings.json records another experiment version."""
    records = [read_record(RunDir(rd).config), read_record(RunDir(rd).eval.settings)]
    return any(is_old(r) for r in records if r is not None)


def mean_se(values: Sequence[float | None]) -> tuple[float | None, float | None, int]:
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    n = len(v)
    if n == 0:
        return None, None, 0
    m = sum(v) / n
    if n == 1:
        return m, None, 1
    var = sum((x - m) ** 2 for x in v) / (n - 1)
    return m, math.sqrt(var / n), n


def _decimals(x: float) -> int:
    a = abs(x)
    return 0 if a >= 100 else 1 if a >= 1 else 2


def _fmt(x: float | None, decimals: int | None = None) -> str:
    if x is None:
        return "-"
    return f"{x:.{_decimals(x) if decimals is None else decimals}f}"


def _cell(m, se, n, finished: int) -> str:
    if finished == 0:
        return ""
    if n == 0:
        return f"no score ({finished})"
    return f"{_fmt(m)} ± {_fmt(se, _decimals(m))} ({n})" if se is not None else f"{_fmt(m)} ({n})"


def _paper(p) -> str:
    if p is None:
        return "-"
    return f"{p[0]:g} ± {p[1]:g}" if isinstance(p, tuple) else f"{p:g}"  # as SPEC 7 writes them


def cells(runs: list[Run]) -> list[dict[str, Any]]:
    """One row per (table, env, method): the numbers behind results.md."""
    rows = []
    by: dict[tuple[str, str, str], list[Run]] = {}
    for r in runs:
        main = r.method if not r.ablations and r.method != "varea" else None
        if main is not None:
            by.setdefault(("table1", r.scenario, main), []).append(r)
        abl = r.row if (r.ablations or r.method in ("tame", "varea")) else None
        if abl is not None:
            by.setdefault(("ablations", r.scenario, abl), []).append(r)
    methods = list(METHODS) + sorted({m for (t, _, m) in by if t == "table1" and m not in METHODS})
    abl_rows = list(ABLATION_ROWS) + sorted({m for (t, _, m) in by if t == "ablations" and m not in ABLATION_ROWS})
    envs = list(ENVS) + sorted({e for (_, e, _) in by if e not in ENVS})
    for table, keys in (("table1", methods), ("ablations", abl_rows)):
        for env in envs:
            for m in keys:
                rs = by.get((table, env, m), [])
                fin = [r for r in rs if r.finished]
                mean, se, n = mean_se([r.score for r in fin])
                ev_h = mean_se([r.evolve_seconds / 3600 for r in rs if r.evolve_seconds is not None])[0]
                eval_h = mean_se([r.eval_seconds / 3600 for r in fin if r.eval_seconds is not None])[0]
                paper: float | tuple[float, float] | None
                if table == "table1":
                    paper = PAPER.get(env, {}).get(m)
                else:
                    paper = (
                        PAPER_VAREA.get(env)
                        if m == "varea"
                        else (PAPER.get(env, {}).get("tame") if m == "tame" else None)
                    )
                pm, pse = (paper if isinstance(paper, tuple) else (paper, None)) if paper is not None else (None, None)
                rows.append(
                    {
                        "table": table,
                        "env": env,
                        "method": m,
                        "runs": len(rs),
                        "finished": len(fin),
                        "n": n,
                        "mean": mean,
                        "se": se,
                        "paper_mean": pm,
                        "paper_se": pse,
                        "evolve_hours": ev_h,
                        "eval_hours": eval_h,
                        "seeds": " ".join(str(r.seed) for r in sorted(fin, key=lambda r: r.seed or 0)),
                        "devices": " ".join(sorted({r.device for r in rs if r.device})),
                    }
                )
    return rows


def ranks(xs: Sequence[float]) -> list[float]:
    """1-based ranks, ties given their mean rank."""
    order = sorted(range(len(xs)), key=lambda i: xs[i])
    out = [0.0] * len(xs)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and xs[order[j + 1]] == xs[order[i]]:
            j += 1
        for k in range(i, j + 1):
            out[order[k]] = (i + j) / 2 + 1
        i = j + 1
    return out


def spearman(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Spearman's rank correlation (Pearson's on tie-averaged ranks); None below 3 pairs or when
    either side has a single rank."""
    if len(x) != len(y) or len(x) < 3:
        return None
    rx, ry = ranks(x), ranks(y)
    mx, my = sum(rx) / len(rx), sum(ry) / len(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry))
    sxx, syy = sum((a - mx) ** 2 for a in rx), sum((b - my) ** 2 for b in ry)
    return sxy / math.sqrt(sxx * syy) if sxx > 0 and syy > 0 else None


def fitness_against_score(runs: list[Run]) -> list[dict[str, Any]]:
    """Per scenario, then over all of them: Spearman's rho between an evolved best body's TAME
    fitness and its PPO score, over the finished runs of TAME-fitness algorithms (TAME, TAMR and
    TAME's ablations) with both. "all" ranks within each scenario first (scores of different
    scenarios are not on one scale) and correlates the within-scenario ranks, scaled to [0, 1]."""
    pairs: dict[str, list[tuple[float, float]]] = {}
    for r in runs:
        if r.method in TAME_FITNESS and r.finished and r.score is not None and r.best_fitness is not None:
            pairs.setdefault(r.scenario, []).append((r.best_fitness, r.score))
    rows, pooled = [], []
    for env in [e for e in ENVS if e in pairs] + sorted(e for e in pairs if e not in ENVS):
        f, sc = [p[0] for p in pairs[env]], [p[1] for p in pairs[env]]
        rows.append({"env": env, "n": len(f), "rho": spearman(f, sc)})
        if len(f) > 1:
            rf, rs = ranks(f), ranks(sc)
            pooled += [((a - 1) / (len(f) - 1), (b - 1) / (len(f) - 1)) for a, b in zip(rf, rs)]
    if len(rows) > 1:
        rows.append({"env": "all", "n": len(pooled), "rho": spearman([p[0] for p in pooled], [p[1] for p in pooled])})
    return rows


def figure_png(rows: list[dict[str, Any]]) -> bytes:
    """Table 1 as a figure: a panel per scenario, a pair of bars per method (ours: mean with its
    standard error over seeds, n in its label; the paper's beside it, lighter), empty where either
    has no number."""
    from matplotlib.figure import Figure  # no pyplot: no global backend

    t1 = [r for r in rows if r["table"] == "table1"]
    envs = list(dict.fromkeys(r["env"] for r in t1))
    methods = list(dict.fromkeys(r["method"] for r in t1))
    get = {(r["env"], r["method"]): r for r in t1}
    fig = Figure(figsize=(3.2 * len(envs), 3.6), dpi=110, layout="constrained")
    axes = fig.subplots(1, len(envs), squeeze=False)[0]
    x = list(range(len(methods)))
    for ax, env in zip(axes, envs):
        ours = [get[(env, m)] for m in methods]
        om = [c["mean"] if c["mean"] is not None else math.nan for c in ours]
        oe = [c["se"] or 0.0 for c in ours]
        pm = [c["paper_mean"] if c["paper_mean"] is not None else math.nan for c in ours]
        pe = [c["paper_se"] or 0.0 for c in ours]
        ax.bar([i - 0.2 for i in x], om, 0.4, yerr=oe, capsize=2, color="tab:blue", label="ours")
        ax.bar([i + 0.2 for i in x], pm, 0.4, yerr=pe, capsize=2, color="tab:blue", alpha=0.35, label="paper")
        ax.axhline(0, color="black", lw=0.6)
        names = [_label(m) + (f" (n={c['n']})" if c["n"] else "") for m, c in zip(methods, ours)]
        ax.set_xticks(x, names, rotation=45, ha="right", fontsize=7)
        ax.set_title(env, fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylabel("PPO score (max MA25)", fontsize=8)
    axes[0].legend(fontsize=7, loc="best")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _label(m: str) -> str:
    if m in NAMES:
        return NAMES[m]
    parts = m.split("+")
    return " + ".join(NAMES.get(p, ABLATION_NAMES.get(p, p)) for p in parts)


def markdown(study: Path, runs: list[Run], rows: list[dict[str, Any]]) -> str:
    t1 = [r for r in rows if r["table"] == "table1"]
    envs = [e for e in dict.fromkeys(r["env"] for r in t1) if e in ENVS or any(x["runs"] for x in t1 if x["env"] == e)]
    methods = list(dict.fromkeys(r["method"] for r in t1))
    get = {(r["table"], r["env"], r["method"]): r for r in rows}
    out = [
        f"# Results of `{study}`",
        "",
        "Score = mean over the scenario's tasks of the maximum 25-episode moving average of PPO training return "
        "(SPEC 6). Each cell: ours, mean ± standard error over seeds (n runs with a score) / the paper's "
        "Table 1 (SPEC 7). Empty: no run yet.",
        "",
        "## Table 1",
        "",
        "| env | " + " | ".join(_label(m) for m in methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    for e in envs:
        cs = []
        for m in methods:
            c = get[("table1", e, m)]
            ours = _cell(c["mean"], c["se"], c["n"], c["finished"])
            paper = _paper(PAPER.get(e, {}).get(m))
            cs.append(f"{ours or ' '} / {paper}")
        out.append(f"| {e} | " + " | ".join(cs) + " |")
    # wall clock
    out += [
        "",
        "## Wall-clock per method",
        "",
        "Hours per run, mean over the runs: evolution (the generations' own timings in generations.jsonl) "
        "+ evaluation (PPO, all tasks) / the paper's evolution hours (" + PAPER_HOURS_NOTE + ").",
        "",
        "| method | " + " | ".join(envs) + " |",
        "|---|" + "---|" * len(envs),
    ]
    for m in methods:
        cs = []
        for e in envs:
            c = get[("table1", e, m)]
            if not c["runs"]:
                ours = ""
            else:
                ours = f"{_hours(c['evolve_hours'])} + {_hours(c['eval_hours'])}"
                if c["devices"]:
                    ours += f" ({c['devices']})"
            cs.append(f"{ours or ' '} / {_paper(PAPER_HOURS.get(m, {}).get(e))}")
        out.append(f"| {_label(m)} | " + " | ".join(cs) + " |")
    # ablations
    ab = [r for r in rows if r["table"] == "ablations"]
    abl_rows = list(dict.fromkeys(r["method"] for r in ab))
    out += [
        "",
        "## Ablations",
        "",
        "TAME variants (recognised from each run's config.yaml against its scenario's defaults) and VarEA. "
        "Paper: TAME's Table 1 number, and VarEA's numbers from the text (SPEC 7); the paper's other ablation "
        "numbers are not in the spec (-).",
        "",
        "| variant | " + " | ".join(envs) + " |",
        "|---|" + "---|" * len(envs),
    ]
    for m in abl_rows:
        cs = []
        for e in envs:
            c = get[("ablations", e, m)]
            ours = _cell(c["mean"], c["se"], c["n"], c["finished"])
            ref = PAPER_VAREA.get(e) if m == "varea" else PAPER.get(e, {}).get("tame") if m == "tame" else None
            cs.append(f"{ours or ' '} / {_paper(ref)}")
        out.append(f"| {_label(m)} | " + " | ".join(cs) + " |")
    # fitness against score
    corr = fitness_against_score(runs)
    if corr:
        out += [
            "",
            "## TAME fitness against PPO score",
            "",
            "Spearman's rank correlation between an evolved best body's TAME fitness (best.json) and its PPO "
            "score, over the finished TAME and TAMR runs (their ablations too) of each scenario; `all` correlates "
            "the within-scenario ranks. Fewer than 3 bodies: no value (-).",
            "",
            "| env | bodies | Spearman rho |",
            "|---|---|---|",
        ]
        out += [f"| {c['env']} | {c['n']} | {_fmt(c['rho'], 2)} |" for c in corr]
    # per-task
    fin = [r for r in runs if r.finished]
    if fin:
        out += [
            "",
            "## Runs",
            "",
            "| run | env | method | seed | score | tasks (max MA25) | evolution h | eval h |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(fin, key=lambda r: (r.scenario, r.row, r.seed or 0)):
            tasks = ", ".join(f"{k} {_fmt(v)}" for k, v in r.tasks.items())
            out.append(
                f"| {r.dir.name} | {r.scenario} | {_label(r.row)} | {r.seed} | {_fmt(r.score)} | {tasks} | "
                f"{_hours(r.evolve_seconds / 3600 if r.evolve_seconds is not None else None)} | "
                f"{_hours(r.eval_seconds / 3600 if r.eval_seconds is not None else None)} |"
            )
    unfinished = [r for r in runs if not r.finished]
    if unfinished:
        out += ["", f"Not finished ({len(unfinished)}): " + ", ".join(r.dir.name for r in unfinished)]
    return "\n".join(out) + "\n"


def _hours(h: float | None) -> str:
    if h is None:
        return "-"
    return f"{h:.2f}" if h >= 0.1 else f"{h:.3f}"


def by_record(studies: Sequence[Path]) -> str:
    """Table 1 with a column per study or record: each cell mean ± s.e. (n), the hours of a run
    (evolution + evaluation, each run's own wall time) and its devices, then the paper's."""
    per = [{(c["env"], c["method"]): c for c in cells(collect(s)) if c["table"] == "table1"} for s in studies]
    keys = [k for k in per[0] if any(p.get(k, {}).get("finished") for p in per)]
    out = [
        "| env | method | " + " | ".join(f"`{s}`" for s in studies) + " | paper |",
        "|---|---|" + "---|" * (len(studies) + 1),
    ]
    for env, m in keys:
        cols = []
        for p in per:
            c = p.get((env, m))
            if not c or not c["finished"]:
                cols.append("")
                continue
            hours = (c["evolve_hours"] or 0.0) + (c["eval_hours"] or 0.0)
            cols.append(f"{_cell(c['mean'], c['se'], c['n'], c['finished'])}; {_hours(hours)} h; {c['devices']}")
        out.append(f"| {env} | {_label(m)} | " + " | ".join(cols) + f" | {_paper(PAPER.get(env, {}).get(m))} |")
    return "\n".join(out)


def evaluated_body(rd: Path) -> dict[str, Any] | None:
    """What a finished cell's evaluation saw (settings.json): scenario, body, tasks, budgets, PPO
    settings; None when the cell has no such record."""
    st = read_json(RunDir(rd).eval.settings)
    if not isinstance(st, dict) or "morphology" not in st:
        return None
    return {k: st.get(k) for k in ("scenario", "morphology", "tasks", "budgets", "ppo")}


def same_evaluation(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """The same body, tasks and budgets, and PPO settings equal in every key both record (a record
    made before a PPO key existed ran that key's default, which is still rsl-rl's setting)."""
    if any(json.dumps(a.get(k), sort_keys=True) != json.dumps(b.get(k), sort_keys=True) for k in a if k != "ppo"):
        return False
    pa, pb = a.get("ppo") or {}, b.get("ppo") or {}
    return all(pa[k] == pb[k] for k in set(pa) & set(pb))


def same_body(studies: Sequence[Path]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The cells (same run id) finished in two or more of `studies` on the same evaluated body and
    PPO settings: (rows: run, env, method, scores per study, spread max - min; per env: cells, PPO's
    s.d. on one body = sqrt of the mean over cells of their scores' sample variance)."""
    per = [{r.dir.name: r for r in collect(s) if r.finished and r.score is not None} for s in studies]
    rows: list[dict[str, Any]] = []
    for rid in sorted(set().union(*per)):
        runs = [p.get(rid) for p in per]
        found = [r for r in runs if r is not None]
        evals = [evaluated_body(r.dir) for r in found]
        if len(found) < 2 or not all(evals):
            continue
        if not all(same_evaluation(evals[0], e) for e in evals[1:]):  # type: ignore[arg-type]
            continue
        scores = [r.score if r is not None else None for r in runs]
        vals = [float(x) for x in scores if x is not None]
        rows.append(
            {
                "run": rid,
                "env": found[0].scenario,
                "method": found[0].method,
                "scores": scores,
                "spread": max(vals) - min(vals),
                "var": statistics.variance(vals),
            }
        )
    envs = []
    for env in ENVS:
        rs = [r for r in rows if r["env"] == env]
        if rs:
            envs.append({"env": env, "cells": len(rs), "sd": math.sqrt(sum(r["var"] for r in rs) / len(rs))})
    return rows, envs


def same_body_markdown(studies: Sequence[Path]) -> str:
    rows, envs = same_body(studies)
    if not rows:
        return "No cell was evaluated on the same body with the same PPO settings in two of these folders."
    out = [
        "| run | " + " | ".join(f"`{s}`" for s in studies) + " | spread |",
        "|---|" + "---|" * (len(studies) + 1),
    ]
    for r in rows:
        out.append(f"| {r['run']} | " + " | ".join(_fmt(x) for x in r["scores"]) + f" | {_fmt(r['spread'])} |")
    out += ["", "| env | cells | PPO's s.d. on one body |", "|---|---|---|"]
    out += [f"| {e['env']} | {e['cells']} | {_fmt(e['sd'])} |" for e in envs]
    return "\n".join(out)


def write(study: str | Path, out: str | Path | None = None, beside: Sequence[str | Path] = ()) -> list[Path]:
    """Write results.md, results.csv, runs.csv and results.png into `out` (default: the study
    folder); with `beside`, results.md ends with Table 1 by record (`by_record`)."""
    study = Path(study)
    out = Path(out) if out is not None else study
    out.mkdir(parents=True, exist_ok=True)
    runs = collect(study)
    rows = cells(runs)
    where = StudyDir(out)
    md = markdown(study, runs, rows)
    if beside:
        md = md.rstrip("\n") + (
            "\n\n## Table 1 by record\n\nEach cell: mean ± standard error over seeds (n); hours a run "
            "(evolution + evaluation, as each run timed itself); devices. Then the paper's.\n\n"
            + by_record([study, *(Path(b) for b in beside)])
            + "\n\n## The same body in several records\n\nCells evaluated on the very same body with the same "
            "PPO settings and budgets in more than one folder (a Random or Human body does not depend on the "
            "device that made it; a TAMR ranking may pick the same body on both): their spread is PPO's alone, "
            "the part of a cell's standard error that no body explains.\n\n"
            + same_body_markdown([study, *(Path(b) for b in beside)])
            + "\n"
        )
    atomic_write_text(where.results_md, md)
    paths = [where.results_md]
    for path, data in ((where.results_csv, rows), (where.runs_csv, [_run_row(r) for r in runs])):
        atomic_write_text(path, _csv(data))
        paths.append(path)
    atomic_write_bytes(where.results_png, figure_png(rows))
    paths.append(where.results_png)
    return paths


def _run_row(r: Run) -> dict[str, Any]:
    return {
        "run": r.dir.name,
        "env": r.scenario,
        "method": r.method,
        "ablations": "+".join(r.ablations),
        "seed": r.seed,
        "finished": r.finished,
        "score": r.score,
        "evolve_seconds": r.evolve_seconds,
        "eval_seconds": r.eval_seconds,
        "best_fitness": r.best_fitness,
        "device": r.device,
        "tasks": json.dumps(r.tasks),
    }


def _csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return buf.getvalue()


def _run(words: list[str]) -> int:
    a = parse_words(TableArgs, words, positional="study")
    if a.study is None or not Path(a.study).is_dir():
        raise ConfigError(f"study: {a.study!r} is not a directory (a study folder, e.g. studies/reduced)")
    paths = write(Path(a.study), a.out, a.beside)
    print("\n".join(str(p) for p in paths))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(__doc__)
        return 2
    return main_guard(_run, argv, __doc__, KEYS)


if __name__ == "__main__":
    sys.exit(main())
