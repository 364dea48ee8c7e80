"""The run directory's JSON lines: the direct dump of plain rows writes what the JSON-safe walk writes."""

import json

import numpy as np
import pytest
import torch

from tame_warp.runs import json_line, json_safe


@pytest.mark.parametrize(
    "row",
    [
        {"id": 3, "fitness": 0.25, "history": [[0, 0.1], [1, 0.2]], "parent": None, "ok": True},
        {"shape": (3, 4), "nested": {"k": [1.5, (2, 3)]}},
        {"fitness": float("-inf"), "history": [[0, float("nan")]]},
        {"f32": np.float32(0.1), "f64": np.float64(0.1), "i64": np.int64(7), "b": np.bool_(True)},
        {"t": torch.tensor(2.5)},
    ],
)
def test_json_line_is_the_json_safe_dump(row):
    line = json_line(row)
    assert line == json.dumps(json_safe(row))
    assert "NaN" not in line and "Infinity" not in line
    json.loads(line)


@pytest.mark.parametrize("interval, expected", [(1e9, [1, 4]), (0.0, [1, 2, 3, 4])])
def test_fitness_plot_is_redrawn_at_most_every_interval_and_at_the_end(tmp_path, monkeypatch, interval, expected):
    """fitness.png at the first generation, then when PLOT_INTERVAL_S has passed, and at the end
    with every generation in it (the rows it was drawn from, in order)."""
    from tame_warp.config import build
    from tame_warp.evolve import records
    from tame_warp.evolve.loop import run

    monkeypatch.setattr(records, "PLOT_INTERVAL_S", interval)
    drawn = []
    real = records.Records.plot

    def plot(self):
        drawn.append(len(self.generations))
        real(self)

    monkeypatch.setattr(records.Records, "plot", plot)
    words = [("scenario", "2d"), ("backend", "native"), ("progress", False), ("generations", 4), ("population", 2)]
    words += [("episodes", 2), ("classifier.epochs", 1), ("rollout.steps", 5), ("out", str(tmp_path / "run"))]
    cfg, sc, ov = build(words)
    run(cfg, sc, ov, log=lambda *a: None)
    assert drawn == expected
    assert (tmp_path / "run" / "fitness.png").read_bytes()[:4] == b"\x89PNG"
