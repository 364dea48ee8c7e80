"""``key=value`` command lines for the viewing tools (render, report, viewer), as `evolve` parses them.

Words go through `config.parse_overrides` (Hydra's grammar); each command declares its keys with
`Key` (type, default, range or choices). Bad input raises `ConfigError` with one line naming the
key and what is allowed; `main_guard` prints it as ``error: <key>: ...`` and returns exit code 2,
like `evolve`'s main. Body sources (a body JSON, a run directory) are resolved by `load_source`.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from .config import Sweep, parse_overrides
from .experiment import note_if_old
from .scenarios import ConfigError, Scenario, _coerce, load_scenario


@dataclass(frozen=True)
class Key:
    type: str  # "int", "float", "bool", "str", "str | None", ...
    default: Any = None
    lo: float | None = None
    hi: float | None = None
    choices: tuple | None = None
    help: str = ""


def parse_words(words: Sequence[str], keys: dict[str, Key], positional: str | None = None) -> dict[str, Any]:
    """Words -> {key: value} with every key present (defaults filled in); `positional` names the
    key a single bare word (no ``=``) sets, e.g. ``report <run dir>``."""
    words = list(words)
    bare = [w for w in words if "=" not in w]
    if bare and positional is None:
        raise ConfigError(f"{bare[0]}: expected key=value")
    if len(bare) > 1:
        raise ConfigError(f"{positional}: one value expected, got {len(bare)} ({', '.join(bare)})")
    pairs = parse_overrides([w for w in words if "=" in w])
    if bare:
        if any(k == positional for k, _ in pairs):
            raise ConfigError(f"{positional}: given twice ({bare[0]} and {positional}=...)")
        pairs.append((positional, bare[0]))
    out = {k: spec.default for k, spec in keys.items()}
    for key, value in pairs:
        if key not in keys:
            raise ConfigError(f"{key}: unknown key; allowed: {', '.join(keys)}")
        if isinstance(value, Sweep):
            raise ConfigError(f"{key}: several values given; this command takes one")
        out[key] = check(key, value, keys[key])
    return out


def check(key: str, value: Any, spec: Key) -> Any:
    base = spec.type.replace("| None", "").strip()
    if base == "str" and value is not None and not isinstance(value, str):
        value = str(value)  # Hydra parses out=123 as an int; a path is meant
    value = _coerce(key, spec.type, value)
    if value is None:
        return value
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(f"{key}: {value!r} is not one of {', '.join(map(str, spec.choices))}")
    if (spec.lo is not None and value < spec.lo) or (spec.hi is not None and value > spec.hi):
        raise ConfigError(f"{key}: {value} is out of range [{spec.lo}, {spec.hi}]")
    return value


def usage(doc: str, keys: dict[str, Key]) -> str:
    lines = [doc.strip(), "", "keys:"]
    for k, s in keys.items():
        allowed = f" ({', '.join(map(str, s.choices))})" if s.choices else ""
        lines.append(f"  {k}={s.default!r}{allowed}  {s.help}")
    return "\n".join(lines)


def main_guard(fn: Callable[[list[str]], int], argv: Sequence[str] | None, doc: str, keys: dict[str, Key]) -> int:
    """Run ``fn(words)``: -h prints the keys; ConfigError -> ``error: ...`` on stderr, exit 2."""
    from .morphology import MorphologyError

    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(usage(doc, keys))
        return 0
    try:
        return fn(argv)
    except (ConfigError, MorphologyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


# ---- body sources ----------------------------------------------------------------------------
@dataclass
class BodyEntry:
    """A body with what the source knows about it (a run's record: id, generation, fitness)."""

    body: Any  # Morphology
    id: int | None = None
    generation: int | None = None
    fitness: float | None = None
    parent_id: int | None = None

    def title(self) -> str:
        parts = []
        if self.id is not None:
            parts.append(f"body {self.id}")
        if self.generation is not None:
            parts.append(f"gen {self.generation}")
        parts.append(f"{self.body.num_joints} joints")
        if self.fitness is not None:
            parts.append(f"fitness {self.fitness:.3f}")
        return ", ".join(parts)


@dataclass
class Source:
    """Bodies from a body JSON (one) or a run directory (every body, best first)."""

    path: Path
    scenario: Scenario
    entries: list[BodyEntry] = field(default_factory=list)
    run_dir: Path | None = None

    @property
    def is_run(self) -> bool:
        return self.run_dir is not None

    def top(self, k: int) -> list[BodyEntry]:
        return self.entries[:k]


def _fitness(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


def _run_scenario(run_dir: Path) -> Scenario | None:
    """The scenario a run used: its name and overrides from config.json, None without one."""
    cfg = run_dir / "config.json"
    if not cfg.is_file():
        return None
    try:
        data = json.loads(cfg.read_text())
        sc = load_scenario(data["scenario"]["name"], data.get("scenario_overrides", []))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"body: {cfg} is not a run's config.json ({type(exc).__name__}: {exc})") from None
    note_if_old(run_dir, data)  # an old run is still shown, with a note on stderr
    return sc


def _entry(rec: dict, scenario: Scenario | None, where: str) -> BodyEntry:
    from .morphology import MorphologyError, parse_body

    data = rec.get("morphology", rec) if isinstance(rec, dict) else rec
    try:
        body = parse_body(data, scenario)
    except MorphologyError as exc:
        raise ConfigError(f"body: {where}: {exc}") from None
    except ConfigError as exc:  # the body names a scenario that does not exist
        raise ConfigError(f"body: {where}: {exc}") from None
    if not isinstance(rec, dict) or "morphology" not in rec:
        return BodyEntry(body)
    return BodyEntry(body, rec.get("id"), rec.get("generation"), _fitness(rec.get("fitness")), rec.get("parent_id"))


def load_source(path: str | None) -> Source:
    """`body=` of the viewing commands: a body JSON (best.json, a bodies.jsonl record, a bare
    morphology), a bodies.jsonl, or a run directory. Errors are ConfigErrors naming `body`."""
    if path is None:
        raise ConfigError("body: missing; give body=<best.json | body JSON | run directory>")
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"body: no such file or directory: {path}")
    if p.is_dir() or p.suffix == ".jsonl":
        run_dir = p if p.is_dir() else p.parent
        bodies_file = run_dir / "bodies.jsonl" if p.is_dir() else p
        if not bodies_file.is_file():
            raise ConfigError(f"body: {path} is not a run directory (no bodies.jsonl)")
        sc = _run_scenario(run_dir)
        entries = []
        try:
            lines = bodies_file.read_text().splitlines()
        except OSError as exc:
            raise ConfigError(f"body: cannot read {bodies_file}: {exc.strerror or exc}") from None
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except ValueError as exc:
                raise ConfigError(f"body: {bodies_file} line {i + 1} is not JSON ({exc})") from None
            entries.append(_entry(rec, sc, f"{bodies_file.name} line {i + 1}"))
        if not entries:
            raise ConfigError(f"body: {bodies_file} holds no body")
        if sc is None:
            sc = load_scenario(entries[0].body.scenario)
        # best first; bodies without a fitness (no valid episode) last, then by id
        entries.sort(key=lambda e: (e.fitness is None, -(e.fitness or 0.0), e.id if e.id is not None else 0))
        return Source(p, sc, entries, run_dir)
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"body: {path} is not a JSON file ({exc})") from None
    sc = _run_scenario(p.parent)  # best.json sits in its run directory: use the run's overrides
    entry = _entry(data, sc, p.name)
    return Source(p, sc or load_scenario(entry.body.scenario), [entry])
