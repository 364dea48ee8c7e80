"""Running the project's commands as a user does (`python -m <module> words...`), for the tests
that check exit codes, one-line errors and run directories."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def run_module(
    module: str,
    *words: str,
    timeout: float = 600,
    env: dict[str, str] | None = None,
    drop_env: tuple[str, ...] = (),
    cwd: Path | str | None = None,
) -> subprocess.CompletedProcess:
    """`python -m module words...` with text output captured; `env` adds to (and `drop_env` removes
    from) this process's environment."""
    e = dict(os.environ, MPLBACKEND="Agg", **(env or {}))
    for name in drop_env:
        e.pop(name, None)
    return subprocess.run(
        [sys.executable, "-m", module, *words], capture_output=True, text=True, timeout=timeout, env=e, cwd=cwd
    )
