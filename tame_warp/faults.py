"""Test-only fault injection: ``TAME_FAULT_AT`` makes an `evolve` process fail at a named point.

Unset (always, outside the fault tests) every call here is one dictionary lookup and returns.
The tests of docs/reliability.md set it to kill a run in a chosen phase, deterministically, and
then resume it::

    TAME_FAULT_AT=<phase>:<generation>[:<action>][,...]

phase (where the loop calls `point`):

- ``rollout``: the population's episodes are simulated but not yet stored (nothing of the
  rollout is on disk: a kill anywhere inside the simulation leaves the same files behind);
- ``train``: q_phi has been trained this generation, the bodies are not yet scored;
- ``outputs``: ``generations.jsonl`` is rewritten, ``bodies.jsonl`` and the rest not yet;
- ``checkpoint``: half of the new checkpoint's bytes are in its temporary file.

generation: the loop generation (0, 1, ...; a rollout of generation g makes generation g + 1's
bodies), or ``init`` for the initial population's rollout and its checkpoint.

action: ``kill`` (default) sends SIGKILL to the process itself (no cleanup, no ``finally``);
``enospc`` raises ``OSError(ENOSPC)`` there, as a full disk would; ``fill`` really fills the
file system holding the run directory (a file ``.fault-fill`` next to the run directory takes
every free byte, so the next writes fail with the kernel's own ENOSPC). ``fill`` refuses to act
where more than 256 MiB are free: it is meant for the tests' small tmpfs, never a real disk.
"""

from __future__ import annotations

import errno
import os
import signal
from pathlib import Path

ENV = "TAME_FAULT_AT"
PHASES = ("rollout", "train", "outputs", "checkpoint")
ACTIONS = ("kill", "enospc", "fill")
FILL_NAME = ".fault-fill"
FILL_LIMIT = 256 << 20


def _gen_key(generation: int | str) -> str:
    return "init" if generation in (-1, "init") else str(int(generation))


def parse(spec: str) -> list[tuple[str, str, str]]:
    """``"train:1,checkpoint:init:enospc"`` -> [(phase, generation, action)]; ValueError if malformed."""
    out = []
    for item in filter(None, (s.strip() for s in spec.split(","))):
        parts = item.split(":")
        if len(parts) not in (2, 3) or parts[0] not in PHASES:
            raise ValueError(
                f"{ENV}: {item!r} is not <phase>:<generation>[:<action>], phase one of {', '.join(PHASES)}"
            )
        action = parts[2] if len(parts) == 3 else "kill"
        if action not in ACTIONS:
            raise ValueError(f"{ENV}: {item!r}: action must be one of {', '.join(ACTIONS)}")
        if parts[1] != "init" and not parts[1].isdigit():
            raise ValueError(f"{ENV}: {item!r}: generation must be an integer or init")
        out.append((parts[0], _gen_key(parts[1]), action))
    return out


def point(phase: str, generation: int | str, out: str | os.PathLike | None = None) -> None:
    """Fail here if ``TAME_FAULT_AT`` names (phase, generation); otherwise return at once."""
    spec = os.environ.get(ENV)
    if not spec:
        return
    key = _gen_key(generation)
    for p, g, action in parse(spec):
        if p == phase and g == key:
            if action == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            elif action == "enospc":
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), f"[{ENV}={p}:{g}:enospc]")
            else:
                _fill((Path(out) if out is not None else Path.cwd()).absolute().parent)


def _fill(where: Path) -> None:
    st = os.statvfs(where)
    if st.f_bavail * st.f_frsize > FILL_LIMIT:
        raise RuntimeError(
            f"{ENV}: fill refused: {st.f_bavail * st.f_frsize >> 20} MiB free at {where} "
            "(meant for small test file systems only)"
        )
    fd = os.open(where / FILL_NAME, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    try:
        size = 1 << 20
        while size >= 1:
            try:
                os.write(fd, b"\0" * size)
            except OSError as exc:
                if exc.errno != errno.ENOSPC:
                    raise
                size //= 2
    finally:
        os.close(fd)
