"""tame_warp.table's figure, its fitness-against-score rank correlation and Table 1 by record (issue 33)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from tame_warp import table
from tame_warp.runs import RunDir


def test_ranks_average_ties():
    assert table.ranks([3.0, 1.0, 2.0, 2.0]) == [4.0, 1.0, 2.5, 2.5]
    assert table.ranks([5.0, 5.0, 5.0]) == [2.0, 2.0, 2.0]


def test_spearman_by_hand_and_against_scipy():
    # d = rank differences 0, 1, -1, 0: rho = 1 - 6 * 2 / (4 * (16 - 1)) = 0.8
    assert table.spearman([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(0.8)
    assert table.spearman([1, 2, 3], [9, 8, 7]) == pytest.approx(-1.0)
    assert table.spearman([1, 2], [1, 2]) is None  # too few bodies to rank
    assert table.spearman([1, 1, 1], [1, 2, 3]) is None  # one rank on a side
    rng = np.random.default_rng(0)
    for _ in range(20):
        n = int(rng.integers(3, 12))
        x = rng.integers(0, 4, n).astype(float)  # ties
        y = rng.normal(size=n)
        if len(set(x)) < 2:
            continue
        assert table.spearman(list(x), list(y)) == pytest.approx(stats.spearmanr(x, y).statistic)


def _run(root, name, algo, scenario, seed, fitness, score):
    rd = root / "runs" / name
    (rd / "eval").mkdir(parents=True)
    (rd / "config.yaml").write_text(json.dumps({"run": {"scenario": scenario, "algo": algo, "seed": seed}}))
    (rd / "eval" / "eval.json").write_text(
        json.dumps({"scenario": scenario, "body": name, "score": score, "tasks": {"t": {"max_ma25_return": score}}})
    )
    if fitness is not None:
        RunDir(rd).best.write_text(json.dumps({"fitness": fitness}))


def test_fitness_against_score_per_scenario_and_pooled(tmp_path):
    for s, (f, sc) in enumerate([(1.0, 100.0), (1.2, 300.0), (1.1, 200.0)]):
        _run(tmp_path, f"2d-tame-s{s}", "tame", "2d", s, f, sc)
    _run(tmp_path, "2d-tamr-s0", "tamr", "2d", 0, 0.2, 50.0)  # TAMR's fitness is TAME's too
    _run(tmp_path, "2d-random-s0", "random", "2d", 0, None, 999.0)  # no fitness: not ranked
    for s, (f, sc) in enumerate([(1.0, 3.0), (2.0, 2.0), (3.0, 1.0)]):
        _run(tmp_path, f"reach-tame-s{s}", "tame", "reach", s, f, sc)
    runs = table.collect(tmp_path)
    got = {r["env"]: r for r in table.fitness_against_score(runs)}
    assert got["2d"]["n"] == 4 and got["2d"]["rho"] == pytest.approx(1.0)
    assert got["reach"]["n"] == 3 and got["reach"]["rho"] == pytest.approx(-1.0)
    # pooled: within-scenario ranks scaled to [0, 1], i.e. 2d's (k/3, k/3) and reach's (k/2, 1 - k/2)
    x = [0, 1 / 3, 2 / 3, 1, 0, 0.5, 1]
    y = [0, 1 / 3, 2 / 3, 1, 1, 0.5, 0]
    assert got["all"]["n"] == 7 and got["all"]["rho"] == pytest.approx(stats.spearmanr(x, y).statistic)
    paths = table.write(tmp_path)
    md = (tmp_path / "results.md").read_text()
    assert "## TAME fitness against PPO score" in md and "| 2d | 4 | 1.00 |" in md and "| reach | 3 | -1.00 |" in md
    png = tmp_path / "results.png"
    assert png in paths and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_has_a_panel_per_scenario_and_bars_for_ours_and_the_paper(monkeypatch):
    from matplotlib.figure import Figure

    saved = {}
    real = Figure.savefig

    def keep(self, *a, **k):
        saved["fig"] = self
        return real(self, *a, **k)

    monkeypatch.setattr(Figure, "savefig", keep)
    rows = table.cells([])  # no runs: the paper's bars only
    table.figure_png(rows)
    axes = saved["fig"].axes
    assert [a.get_title() for a in axes] == list(table.ENVS)
    reach = axes[table.ENVS.index("reach")]
    heights = [p.get_height() for p in reach.patches]
    methods = len(table.METHODS)
    assert np.isnan(heights[:methods]).all()  # ours: nothing run
    assert heights[methods:] == pytest.approx([table.PAPER["reach"].get(m, (np.nan,))[0] for m in table.METHODS])


def test_table_1_by_record_puts_each_record_in_a_column(tmp_path):
    cpu, gpu = tmp_path / "cpu", tmp_path / "gpu"
    for s, sc in enumerate([100.0, 300.0]):
        _run(cpu, f"2d-tame-s{s}", "tame", "2d", s, 1.0, sc)
    _run(gpu, "2d-tame-s0", "tame", "2d", 0, 1.0, 50.0)
    _run(gpu, "cheetah-tame-s0", "tame", "cheetah", 0, 1.0, 7.0)
    md = table.by_record([cpu, gpu])
    rows = {tuple(c.strip() for c in ln.strip("|").split("|")[:2]): ln for ln in md.splitlines()[2:]}
    assert set(rows) == {("cheetah", "TAME"), ("2d", "TAME")}  # cells no record has are left out
    cells = [c.strip() for c in rows[("2d", "TAME")].strip("|").split("|")]
    assert cells[2].startswith("200 ± 100 (2); ") and cells[3].startswith("50.0 (1); ") and cells[4] == "700 ± 43"
    assert [c.strip() for c in rows[("cheetah", "TAME")].strip("|").split("|")][2] == ""
    # from the command: beside= adds the section; a folder that is not there is refused in one line
    assert table.main([str(cpu), f"beside=[{gpu}]", f"out={tmp_path / 'out'}"]) == 0
    assert "## Table 1 by record" in (tmp_path / "out" / "results.md").read_text()
    r = subprocess.run(
        [sys.executable, "-m", "tame_warp.table", str(cpu), f"beside=[{tmp_path / 'nowhere'}]"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and r.stderr.strip().startswith("error: beside: "), r.stderr


def _settings(root, name, body, ppo):
    (root / "runs" / name / "eval" / "settings.json").write_text(
        json.dumps({"scenario": "reach", "morphology": body, "tasks": ["t"], "budgets": {"t": 10}, "ppo": ppo})
    )


def test_same_body_pairs_cells_evaluated_alike_and_pools_their_variance(tmp_path):
    cpu, gpu = tmp_path / "cpu", tmp_path / "gpu"
    arm, other = {"nodes": [1, 2]}, {"nodes": [1, 2, 3]}
    rsl, rsl_newer, paper = {"lr": 1e-3, "envs": 64}, {"lr": 1e-3, "envs": 64, "ppo": "rsl"}, {"lr": 3e-4, "envs": 1}
    # the same body and PPO (the newer record has one key more): paired, scores 10 and 16
    _run(cpu, "reach-random-s0", "random", "reach", 0, None, 10.0)
    _run(gpu, "reach-random-s0", "random", "reach", 0, None, 16.0)
    _settings(cpu, "reach-random-s0", arm, rsl)
    _settings(gpu, "reach-random-s0", arm, rsl_newer)
    # the same body, another PPO: not paired
    _run(cpu, "reach-random-s1", "random", "reach", 1, None, 1.0)
    _run(gpu, "reach-random-s1", "random", "reach", 1, None, 99.0)
    _settings(cpu, "reach-random-s1", arm, rsl)
    _settings(gpu, "reach-random-s1", arm, paper)
    # another body (an evolution on each device): not paired
    _run(cpu, "reach-tame-s0", "tame", "reach", 0, 1.0, 5.0)
    _run(gpu, "reach-tame-s0", "tame", "reach", 0, 1.0, 50.0)
    _settings(cpu, "reach-tame-s0", arm, rsl)
    _settings(gpu, "reach-tame-s0", other, rsl)
    # a cell with no settings.json is never paired
    _run(cpu, "reach-human-s0", "human", "reach", 0, None, 80.0)
    _run(gpu, "reach-human-s0", "human", "reach", 0, None, 70.0)
    rows, envs = table.same_body([cpu, gpu])
    assert [r["run"] for r in rows] == ["reach-random-s0"]
    assert rows[0]["scores"] == [10.0, 16.0] and rows[0]["spread"] == pytest.approx(6.0)
    # one pair: sample variance (10 - 13)^2 + (16 - 13)^2 = 18, s.d. sqrt(18)
    assert envs == [{"env": "reach", "cells": 1, "sd": pytest.approx(18**0.5)}]
    assert table.main([str(cpu), f"beside=[{gpu}]", f"out={tmp_path / 'out'}"]) == 0
    md = (tmp_path / "out" / "results.md").read_text()
    assert "## The same body in several records" in md and "| reach-random-s0 | 10.0 | 16.0 | 6.0 |" in md
    assert "| reach | 1 | 4.2 |" in md
