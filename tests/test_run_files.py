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
