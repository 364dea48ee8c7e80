"""The run directory (docs/runs.md): atomic file writes, checkpoints, and the files other tools read.

Every file is written whole to a temporary file and moved into place (``os.replace``), so a
crash or kill leaves either the old or the new version, never half of one. The checkpoint keeps
its previous version as ``checkpoint.prev.pt`` and carries a SHA-256 digest of its contents
(torch's own format does not notice flipped bytes); a truncated or corrupt checkpoint is detected
on load and the previous good one is used. docs/reliability.md lists what is guaranteed.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import pickle
import shutil
from pathlib import Path
from typing import Any, Iterable

import torch

from . import faults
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


def _existing_parent(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_space(out: Path, need: int) -> None:
    """Fail early if the file system holding `out` cannot take `need` more bytes (counting the
    files already in `out` as free: the run rewrites them)."""
    try:
        free = shutil.disk_usage(_existing_parent(out)).free
    except OSError as exc:
        raise RunDirError(f"out: cannot read the free space at {out}: {exc.strerror or exc}") from None
    have = free + dir_bytes(out)
    if have < need:
        raise RunDirError(f"out: {out} has {_mib(free)} free; this run needs about {_mib(need)} "
                          f"(two checkpoints and a temporary one, bodies.jsonl, plots); free space or choose another out")


def _mib(n: int) -> str:
    return f"{n / (1 << 20):.1f} MiB"


def dir_bytes(out: Path) -> int:
    """Bytes of the files directly in `out` (0 if it does not exist)."""
    try:
        return sum(f.stat().st_size for f in out.iterdir() if f.is_file())
    except OSError:
        return 0


def check_writable(out: Path) -> None:
    """Fail early with a clear message if `out` cannot hold a run (read-only, full, not a dir).

    Permissions are not inspected (root ignores them; a read-only mount ignores them too): a
    1 MiB file is really created, fsynced and removed."""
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


def remove_stale_temps(out: Path) -> list[str]:
    """Delete the temporary files a killed writer left behind (``.<name>.*.tmp``, the write
    probe); returns their names."""
    gone = []
    for f in out.iterdir() if out.is_dir() else ():
        if f.is_file() and f.name.startswith(".") and (f.name.endswith(".tmp") or f.name == ".write-probe"):
            f.unlink()
            gone.append(f.name)
    return gone


# ---- checkpoints ------------------------------------------------------------------------------
INTEGRITY = "integrity"


class _Sink:
    def __init__(self, h):
        self.write = h.update


class _DigestPickler(pickle.Pickler):
    """Pickles a state into a hash: tensors contribute dtype, shape and raw bytes."""

    def __init__(self, h):
        super().__init__(_Sink(h), protocol=4)
        self.h = h

    def reducer_override(self, obj):
        if isinstance(obj, torch.Tensor):
            t = obj.detach().cpu().contiguous()
            self.h.update(f"{t.dtype}{tuple(t.shape)}".encode())
            self.h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
            return (str, ("tensor",))
        return NotImplemented


def state_digest(state: dict[str, Any]) -> str:
    """SHA-256 of a checkpoint's contents (everything but its own digest), equal after a
    torch.save/torch.load round trip: the pickle stream of the structure plus every tensor's bytes."""
    h = hashlib.sha256()
    _DigestPickler(h).dump({k: v for k, v in state.items() if k != INTEGRITY})
    return h.hexdigest()


def save_checkpoint(out: Path, state: dict[str, Any]) -> None:
    """Write ``checkpoint.pt``: the new one goes to a temporary file first (fsynced), then the
    current one, if it is readable, becomes ``checkpoint.prev.pt`` and the new one moves into
    place. A kill or a full disk at any point leaves at least one good checkpoint, and a corrupt
    current one is never rotated into the previous one's place."""
    state = dict(state)
    state[INTEGRITY] = {"sha256": state_digest(state)}
    buf = io.BytesIO()
    torch.save(state, buf)
    data = buf.getvalue()
    cur = out / CHECKPOINT
    g = state.get("next_generation", 0) - 1
    fd, tmp = _mkstemp(out, CHECKPOINT)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data[: len(data) // 2])
            f.flush()
            faults.point("checkpoint", g, out)
            f.write(data[len(data) // 2 :])
            f.flush()
            os.fsync(f.fileno())
        if cur.exists() and _readable(cur):
            os.replace(cur, out / CHECKPOINT_PREV)
        os.replace(tmp, cur)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(out)


def _mkstemp(out: Path, name: str):
    import tempfile

    return tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".tmp")


def _fsync_dir(out: Path) -> None:
    try:
        fd = os.open(out, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _readable(path: Path) -> bool:
    try:
        _load_one(path)
        return True
    except Exception:
        return False


def _load_one(path: Path, warn=None) -> dict[str, Any]:
    state = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(state, dict) or "next_generation" not in state:
        raise ValueError("not a tame_warp checkpoint")
    integrity = state.pop(INTEGRITY, None)
    if integrity is None:
        if warn is not None:
            warn(f"checkpoint {path} has no digest (written before digests were added); loaded unverified")
    elif not isinstance(integrity, dict) or integrity.get("sha256") != state_digest(state):
        raise ValueError("its SHA-256 digest does not match its contents (corrupted bytes)")
    return state


def load_checkpoint(out: Path, warn=print) -> dict[str, Any]:
    """The newest readable checkpoint; a corrupt newest one is reported and the previous used."""
    errors = []
    for name in (CHECKPOINT, CHECKPOINT_PREV):
        path = out / name
        if not path.exists():
            continue
        try:
            state = _load_one(path, warn)
        except Exception as exc:  # truncated zip, unpickling error, digest mismatch, ...
            errors.append(f"{name}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            warn(f"checkpoint {path} is unreadable ({errors[-1]}); trying the previous one")
            continue
        if errors:
            warn(f"using {path}: the run continues from generation {state['next_generation']}")
        return state
    if errors:
        raise RunDirError(f"out: no readable checkpoint in {out} ({'; '.join(errors)})")
    raise RunDirError(f"out: {out} has no checkpoint to resume from")
