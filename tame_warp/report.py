"""A run report: plots and one self-contained HTML page (images embedded: open it from disk).

    python -m tame_warp.report runs/2d-tame-s0                 # -> runs/2d-tame-s0/report/index.html
    python -m tame_warp.report runs/2d-tame-s0 out=/tmp/r top=9 gallery=false

Plots (PNG, also written beside the page): fitness per generation with its spread over every
stored body (`bodies.jsonl` fitness histories: median, 25-75% and 10-90% bands, the best and the
top-5 mean), classifier accuracy and loss, body size (limbs and joints of each generation's new
bodies, mean and spread), and the time split of each generation (rollouts, classifier training,
the rest). The gallery is `render.gallery` of the top-k bodies.
"""

from __future__ import annotations

import base64
import html
import io
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .cli import main_guard
from .runs import ReportDir, RunDir, load_source, read_json, read_jsonl
from .scenarios import ConfigError
from .schema import key, parse_words, specs


@dataclass
class ReportArgs:
    run: str | None = key(None, "the run directory (also the first bare word)", shown="required", text="any")
    out: str | None = key(None, "report folder", shown="`<run>/report`", text="any")
    top: int = key(6, "bodies in the gallery and the table", lo=1, hi=30)
    gallery: bool = key(True, "render the gallery (needs OpenGL: EGL or OSMesa)")


KEYS = specs(ReportArgs)


def _num(v) -> float:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan


def _figure(w=7.0, h=3.6):
    from matplotlib.figure import Figure  # no pyplot: no global backend, works inside notebooks too

    fig = Figure(figsize=(w, h), dpi=110, layout="constrained")
    return fig, fig.add_subplot()


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def fitness_spread(bodies: list[dict]) -> dict[int, np.ndarray]:
    """generation -> fitness of every body scored at that generation (finite values only)."""
    per: dict[int, list[float]] = {}
    for b in bodies:
        for g, f in b.get("fitness_history") or []:
            if isinstance(f, (int, float)) and math.isfinite(f):
                per.setdefault(int(g), []).append(float(f))
    return {g: np.asarray(v) for g, v in sorted(per.items())}


def plot_fitness(gens: list[dict], bodies: list[dict]) -> bytes:
    fig, ax = _figure()
    spread = fitness_spread(bodies)
    if spread:
        g = np.array(list(spread))
        q = np.array([np.percentile(v, [10, 25, 50, 75, 90]) for v in spread.values()])
        ax.fill_between(g, q[:, 0], q[:, 4], color="tab:blue", alpha=0.15, label="10-90% of stored bodies")
        ax.fill_between(g, q[:, 1], q[:, 3], color="tab:blue", alpha=0.3, label="25-75%")
        ax.plot(g, q[:, 2], color="tab:blue", lw=1.2, label="median")
    if gens:
        x = [r["generation"] for r in gens]
        ax.plot(x, [_num(r.get("best_fitness")) for r in gens], color="tab:red", lw=1.8, label="best")
        ax.plot(x, [_num(r.get("top5_mean_fitness")) for r in gens], color="tab:orange", lw=1.2, label="top-5 mean")
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    ax.set_title("Fitness (recomputed every generation for every stored body)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return _png(fig)


def plot_accuracy(gens: list[dict]) -> bytes:
    fig, ax = _figure()
    x = [r["generation"] for r in gens]
    ax.plot(x, [_num(r.get("classifier_accuracy")) for r in gens], color="tab:green", marker=".", label="accuracy")
    ax.axhline(0.25, color="grey", ls="--", lw=1, label="chance (4 primitives)")
    ax.set_xlabel("generation")
    ax.set_ylabel("per-joint accuracy (training)")
    ax2 = ax.twinx()
    ax2.plot(x, [_num(r.get("classifier_loss")) for r in gens], color="tab:purple", lw=1, alpha=0.7, label="loss")
    ax2.set_ylabel("cross entropy")
    ax.set_title("Classifier q_phi")
    ax.grid(alpha=0.3)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="lower right")
    return _png(fig)


def body_sizes(bodies: list[dict]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """generation -> (limbs, actuated joints) of the bodies made in that generation."""
    per: dict[int, tuple[list, list]] = {}
    for b in bodies:
        nodes = (b.get("morphology") or {}).get("nodes") or []
        joints = sum(1 for n in nodes if (n.get("joint") or {}).get("type") not in (None, "fixed"))
        lim, jo = per.setdefault(int(b.get("generation", 0)), ([], []))
        lim.append(len(nodes))
        jo.append(joints)
    return {g: (np.asarray(a), np.asarray(j)) for g, (a, j) in sorted(per.items())}


def plot_sizes(bodies: list[dict]) -> bytes:
    fig, ax = _figure()
    sizes = body_sizes(bodies)
    g = np.array(list(sizes))
    for k, (name, col) in enumerate((("limbs", "tab:brown"), ("actuated joints", "tab:cyan"))):
        vals = [v[k] for v in sizes.values()]
        mean = np.array([v.mean() for v in vals])
        lo = np.array([v.min() for v in vals])
        hi = np.array([v.max() for v in vals])
        sd = np.array([v.std() for v in vals])
        ax.fill_between(g, lo, hi, color=col, alpha=0.12)
        ax.fill_between(g, mean - sd, mean + sd, color=col, alpha=0.3)
        ax.plot(g, mean, color=col, marker=".", label=f"{name}: mean, +-1 sd, min-max")
    ax.set_xlabel("generation (0 = initial population)")
    ax.set_ylabel("count per body")
    ax.set_title("Size of the bodies made each generation")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _png(fig)


def time_split(gens: list[dict]) -> dict[str, np.ndarray]:
    sim = np.array(
        [
            _num(r.get("sim_seconds")) + (_num(r.get("initial_sim_seconds")) if "initial_sim_seconds" in r else 0.0)
            for r in gens
        ]
    )
    train = np.array([_num(r.get("train_seconds")) for r in gens])
    total = np.array([_num(r.get("seconds")) for r in gens])
    other = np.clip(total - np.nan_to_num(sim) - np.nan_to_num(train), 0, None)
    return {"rollouts": np.nan_to_num(sim), "training": np.nan_to_num(train), "other": np.nan_to_num(other)}


def plot_time(gens: list[dict]) -> bytes:
    fig, ax = _figure()
    x = np.array([r["generation"] for r in gens])
    bottom = np.zeros(len(gens))
    for (name, v), col in zip(time_split(gens).items(), ("tab:blue", "tab:orange", "tab:grey")):
        ax.bar(x, v, bottom=bottom, color=col, label=f"{name} ({v.sum():.0f} s)", width=0.85)
        bottom += v
    ax.set_xlabel("generation")
    ax.set_ylabel("seconds")
    ax.set_title(f"Time per generation ({bottom.sum():.0f} s in all)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return _png(fig)


def _img_tag(png: bytes, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def write_report(run_dir: str | Path, out: str | Path | None = None, top: int = 6, gallery: bool = True) -> Path:
    """Write the plots and the page of a run into `out` (`runs.ReportDir`; default the run's
    `report/`); returns the page's path."""
    try:
        src = load_source(str(run_dir))
    except ConfigError as exc:  # name the key this command takes
        msg = str(exc)
        raise ConfigError("run: " + msg[len("body: ") :] if msg.startswith("body: ") else msg) from None
    if not src.is_run:
        raise ConfigError(f"run: {run_dir} is not a run directory")
    run = src.run_dir
    assert run is not None  # is_run
    rd = RunDir(run)
    folder = ReportDir(out) if out is not None else rd.report
    folder.path.mkdir(parents=True, exist_ok=True)
    gens = read_jsonl(rd.generations, tolerant=True)
    bodies = read_jsonl(rd.bodies, tolerant=True)
    plots = {"fitness": plot_fitness(gens, bodies), "sizes": plot_sizes(bodies)}
    if gens:
        plots["accuracy"] = plot_accuracy(gens)
        plots["time"] = plot_time(gens)
    for name, png in plots.items():
        folder.plot(name).write_bytes(png)
    ents = src.top(top)
    gallery_html = "<p>gallery: not rendered (gallery=false)</p>"
    if gallery:
        from .render import RenderError, save_png
        from .render import gallery as make_gallery

        try:
            img = make_gallery(ents, src.scenario)
            save_png(img, folder.gallery)
            gallery_html = _img_tag(folder.gallery.read_bytes(), "gallery of the best bodies")
        except RenderError as exc:
            gallery_html = f"<p>gallery: not rendered ({html.escape(str(exc))})</p>"
    saved = read_json(rd.config) if rd.config.is_file() else {}
    cfg = saved.get("run", {}) if isinstance(saved, dict) else {}
    split = time_split(gens) if gens else {}
    last = gens[-1] if gens else {}
    summary = [
        ("scenario", src.scenario.name),
        ("algo", cfg.get("algo", "?")),
        ("seed", cfg.get("seed", "?")),
        ("generations", len(gens)),
        ("bodies", len(bodies)),
        ("best fitness", f"{src.entries[0].fitness:.4f}" if src.entries[0].fitness is not None else "none"),
        ("best body", f"{src.entries[0].id} (generation {src.entries[0].generation})"),
        ("last classifier accuracy", f"{_num(last.get('classifier_accuracy')):.3f}" if last else "-"),
        ("wall time", f"{sum(v.sum() for v in split.values()):.0f} s" if split else "-"),
    ] + [(f"{k} time", f"{v.sum():.0f} s") for k, v in split.items()]
    rows = "".join(
        f"<tr><td>{i + 1}</td><td>{e.id}</td><td>{e.generation}</td><td>{e.parent_id}</td>"
        f"<td>{'none' if e.fitness is None else f'{e.fitness:.4f}'}</td><td>{e.body.num_nodes}</td>"
        f"<td>{e.body.num_joints}</td></tr>"
        for i, e in enumerate(ents)
    )
    cfg_rows = "".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>" for k, v in cfg.items())
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>tame_warp report: {html.escape(run.name)}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 1000px; margin: 2em auto; color: #222; }}
img {{ max-width: 100%; }} table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; }}
td, th {{ border: 1px solid #ccc; padding: 2px 8px; text-align: left; font-size: 14px; }}
details {{ margin-bottom: 1.5em; }}
</style></head><body>
<h1>Run {html.escape(run.name)}</h1>
<p>{html.escape(str(run.resolve()))}</p>
<table>{"".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>" for k, v in summary)}</table>
<h2>Best bodies</h2>
{gallery_html}
<table><tr><th>rank</th><th>id</th><th>generation</th><th>parent</th><th>fitness</th><th>limbs</th><th>joints</th></tr>{rows}</table>
<h2>Fitness</h2>{_img_tag(plots["fitness"], "fitness")}
{"<h2>Classifier</h2>" + _img_tag(plots["accuracy"], "classifier accuracy") if "accuracy" in plots else ""}
<h2>Body size</h2>{_img_tag(plots["sizes"], "body size")}
{"<h2>Time</h2>" + _img_tag(plots["time"], "time per generation") if "time" in plots else ""}
<details><summary>Run keys (config.json)</summary><table>{cfg_rows}</table></details>
</body></html>
"""
    folder.index.write_text(page)
    return folder.index


def _run(words: list[str]) -> int:
    a = parse_words(ReportArgs, words, positional="run")
    if a.run is None:
        raise ConfigError("run: missing; give the run directory: python -m tame_warp.report <run dir>")
    out = a.out
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise ConfigError(f"out: {out} exists and is not a folder")
    try:
        page = write_report(a.run, out, a.top, a.gallery)
    except OSError as exc:
        print(f"error: out: writing the report failed: {exc.strerror or exc}", file=sys.stderr)
        return 1
    print(f"wrote {page}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return main_guard(_run, argv, __doc__, KEYS)


if __name__ == "__main__":
    sys.exit(main())
