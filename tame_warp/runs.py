"""The run directory (docs/runs.md): atomic file writes, checkpoints, and the files other tools read.

Every file is written whole to a temporary file and moved into place (``os.replace``), so a
crash or kill leaves either the old or the new version, never half of one. The checkpoint keeps
its previous version as ``checkpoint.prev.pt``; a truncated or corrupt checkpoint is detected on
load and the previous good one is used.
"""

from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

import torch

from .atomic import atomic_write_bytes, atomic_write_text

CHECKPOINT = "checkpoint.pt"
CHECKPOINT_PREV = "checkpoint.prev.pt"


class RunDirError(RuntimeError):
    """The run directory cannot be used (exists, read-only, full, corrupt); one-line message."""


def _clean(obj: Any) -> Any:
    """JSON-safe: non-finite floats become null (JSON has no inf/nan)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy / torch scalars
        return _clean(obj.item())
    return obj


def write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(_clean(obj), indent=1) + "\n")


def write_jsonl(path: Path, rows: Iterable[Any]) -> None:
    atomic_write_text(path, "".join(json.dumps(_clean(r)) + "\n" for r in rows))


def read_jsonl(path: Path) -> list[Any]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def check_writable(out: Path) -> None:
    """Fail early with a clear message if `out` cannot hold a run (read-only, full, not a dir)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"out: cannot create {out}: {exc.strerror or exc}") from None
    probe = out / ".write-probe"
    try:
        with open(probe, "wb") as f:
            f.write(b"\0" * (1 << 20))  # a checkpoint needs real space, not just an inode
            f.flush()
            os.fsync(f.fileno())
        probe.unlink()
    except OSError as exc:
        try:
            probe.unlink()
        except OSError:
            pass
        raise RunDirError(f"out: cannot write to {out}: {exc.strerror or exc}") from None


def save_checkpoint(out: Path, state: dict[str, Any]) -> None:
    buf = io.BytesIO()
    torch.save(state, buf)
    cur = out / CHECKPOINT
    if cur.exists():
        os.replace(cur, out / CHECKPOINT_PREV)
    atomic_write_bytes(cur, buf.getvalue())


def load_checkpoint(out: Path, warn=print) -> dict[str, Any]:
    """The newest readable checkpoint; a corrupt newest one is reported and the previous used."""
    errors = []
    for name in (CHECKPOINT, CHECKPOINT_PREV):
        path = out / name
        if not path.exists():
            continue
        try:
            state = torch.load(path, map_location="cpu", weights_only=False)
            if not isinstance(state, dict) or "next_generation" not in state:
                raise ValueError("not a tame_warp checkpoint")
        except Exception as exc:  # truncated zip, unpickling error, ...
            errors.append(f"{name}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            warn(f"checkpoint {path} is unreadable ({errors[-1]}); trying the previous one")
            continue
        return state
    if errors:
        raise RunDirError(f"out: no readable checkpoint in {out} ({'; '.join(errors)})")
    raise RunDirError(f"out: {out} has no checkpoint to resume from")
