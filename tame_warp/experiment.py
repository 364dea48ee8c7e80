"""The version of the experiment's rules, and the environment a run directory records.

`EXPERIMENT_VERSION` names the rules that decide what a run computes: how bodies are sampled,
mutated and checked, their start pose, the physics scene, the state the classifier reads, the
classifier and when it is reset. It is the date of the SPEC's latest corrections (section 9,
2026-12-18); change it whenever any of those rules changes. A scenario that a correction left
untouched keeps the date of its last change, written in its own YAML (``unchanged_since:``,
`scenarios.unchanged_since`; reach, whose bodies, scene and episodes section 9 did not change),
so its finished runs stay current. Every run directory
records its scenario's version with the versions of Python and of the packages that decide the
physics and the training (`environment()`: the ``experiment`` entry of an evolution's
``config.json`` and of an evaluation's ``settings.json``).

A run made under other rules is never continued: its bodies, buffer, classifier and fitness
history belong to other physics, so `check_resumable` refuses it in one line (exit 2). Package
versions alone only warn. Read-only tools (render, report, viewer, table, evaluate body=<run>)
still read such runs and say so once (`note_if_old`). docs/runs.md, docs/reliability.md.

Imports nothing of the package at import time (no cycles; cheap for the viewers): `scenarios`
only when a version is looked up.
"""

from __future__ import annotations

import functools
import json
import platform
import sys
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

EXPERIMENT_VERSION = "2026-12-18"
"""The experiment's rules (bodies, start pose, physics, state, classifier): SPEC section 9's date."""

PACKAGES = ("mujoco", "mujoco-warp", "warp-lang", "torch", "torch-geometric", "numpy", "rsl-rl-lib")
"""The distributions whose versions decide the physics and the training (recorded, not enforced)."""


@functools.lru_cache(maxsize=1)
def _packages() -> tuple[tuple[str, str | None], ...]:
    found: list[tuple[str, str | None]] = []
    for name in PACKAGES:
        try:
            found.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            found.append((name, None))
    return tuple(found)


def version_for(scenario: str | None) -> str:
    """The experiment version of a scenario's runs: the latest, unless the scenario's YAML says its
    rules are unchanged since an earlier date (``unchanged_since:``)."""
    if not isinstance(scenario, str):
        return EXPERIMENT_VERSION
    from .scenarios import unchanged_since

    return unchanged_since(scenario) or EXPERIMENT_VERSION


def environment(scenario: str | None = None) -> dict[str, Any]:
    """The record a run directory keeps: {"version", "python", "packages": {name: version},
    "machine"}. The machine is recorded, not enforced: torch's float kernels differ between CPUs
    (AVX-512 and AVX2 sum in other orders), so a PPO run re-made elsewhere at the same seed and
    code need not repeat its bits; the machine is the first thing to compare."""
    return {
        "version": version_for(scenario),
        "python": platform.python_version(),
        "packages": dict(_packages()),
        "machine": machine(),
    }


COMMIT_ENV = "TAME_WARP_COMMIT"
"""Names the code's commit where there is no git checkout (a device machine gets a copy of the tree)."""


def commit() -> str:
    """The commit of the code running: ``git rev-parse HEAD`` of this checkout, ``-dirty`` when
    tracked files differ from it; else `COMMIT_ENV`; else "unknown"."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode == 0:
            dirty = subprocess.run(
                ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                capture_output=True,
                text=True,
                timeout=10,
            )
            return head.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    import os

    return os.environ.get(COMMIT_ENV) or "unknown"


def provenance(argv: list[str] | None = None, runner: str = "python") -> dict[str, Any]:
    """What a benchmark writes into its output (benchmarks/README.md): the command line that made
    it (`runner` then `argv`, default this process's), the code's commit, the UTC time and the
    machine, with `environment()`."""
    import datetime
    import shlex

    argv = list(sys.argv if argv is None else argv)
    return {
        "command": shlex.join([runner, *argv]),
        "commit": commit(),
        "utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": machine(),
        **environment(),
    }


def machine(cpuinfo: str | None = None) -> str:
    """The CPU's model, core count and widest vector unit (AVX-512 or AVX2: they round torch's
    sums differently), and the GPU's name where this process already uses torch with CUDA
    (nothing is imported to ask). `cpuinfo`: /proc/cpuinfo's text (default: read it)."""
    import os

    cpu, isa = platform.processor() or platform.machine(), ""
    try:
        lines = (Path("/proc/cpuinfo").read_text() if cpuinfo is None else cpuinfo).splitlines()
    except OSError:
        lines = []
    model = next((ln for ln in lines if ln.startswith("model name")), None)
    flags = next((ln for ln in lines if ln.startswith("flags")), None)
    if model is not None:
        cpu = model.split(":", 1)[1].strip()
    if flags is not None:
        have = set(flags.split(":", 1)[1].split())
        isa = "AVX-512" if "avx512f" in have else "AVX2" if "avx2" in have else ""
    out = f"{cpu}, {os.cpu_count()} cores" + (f", {isa}" if isa else "")
    torch = sys.modules.get("torch")
    if torch is not None and torch.cuda.is_available():
        out += f", {torch.cuda.get_device_name(0)}"
    return out


def provenance_line(argv: list[str] | None = None) -> str:
    """`provenance` as one line, for outputs that are text (a markdown table, a printed report)."""
    p = provenance(argv)
    return f"# command: {p['command']}  commit: {p['commit']}  utc: {p['utc']}  machine: {p['machine']}"


def recorded_scenario(record: Any) -> str | None:
    """The scenario a config.json (its scenario's name, or the run keys') / settings.json names."""
    if not isinstance(record, dict):
        return None
    sc = record.get("scenario")
    if isinstance(sc, dict):
        sc = sc.get("name")
    if isinstance(sc, str):
        return sc
    run = record.get("run")
    return run.get("scenario") if isinstance(run, dict) and isinstance(run.get("scenario"), str) else None


def expected_version(record: Any) -> str:
    """The version a record must carry to be current: its scenario's."""
    return version_for(recorded_scenario(record))


def recorded_version(record: Any) -> str | None:
    """The experiment version a config.json / settings.json dict records (None: made before it)."""
    exp = record.get("experiment") if isinstance(record, dict) else None
    version = exp.get("version") if isinstance(exp, dict) else None
    return version if isinstance(version, str) else None


def describe(version: str | None, current: str = EXPERIMENT_VERSION) -> str:
    return version if version is not None else f"none: made before {current}"


def to_stderr(msg: str) -> None:
    """The default warning sink of the record checks: one flushed line on stderr."""
    print(msg, file=sys.stderr, flush=True)


def package_differences(record: Any) -> list[str]:
    """'name old (now new)' for each recorded package or Python version that differs from this one."""
    exp = record.get("experiment") if isinstance(record, dict) else None
    if not isinstance(exp, dict):
        return []
    now = environment()
    old = dict(exp.get("packages") or {}, python=exp.get("python"))
    cur = dict(now["packages"], python=now["python"])
    return [f"{k} {old[k]} (now {cur.get(k)})" for k in old if k in cur and old[k] != cur[k]]


def read_record(path: Path) -> dict[str, Any] | None:
    """A config.json / settings.json as a dict; None when it is missing or unreadable."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def is_old(record: Any) -> bool:
    return recorded_version(record) != expected_version(record)


_noted: set[str] = set()


def note_if_old(run_dir: Path | str, record: Any, warn: Callable[[str], None] = to_stderr) -> None:
    """Read-only tools: say once per directory (stderr) that a run was made under other rules."""
    if not is_old(record):
        return
    key = str(Path(run_dir).resolve())
    if key in _noted:
        return
    _noted.add(key)
    current = expected_version(record)
    warn(
        f"note: {run_dir} was made with experiment version {describe(recorded_version(record), current)}, not "
        f"{current}; it is read with today's rules (bodies, physics, state), which may differ from what "
        "the run computed"
    )
