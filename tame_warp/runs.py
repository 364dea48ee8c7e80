"""The run directory (docs/runs.md): atomic file writes, checkpoints, and the one reader of run
directories and body sources (best.json, a body JSON, a run directory, a study cell, the predefined
bodies by name) for every command.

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
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
import yaml

from . import experiment, faults
from .atomic import atomic_write_text
from .morphology import Morphology, MorphologyError, parse_body
from .morphology.predefined import predefined
from .scenarios import ConfigError, Scenario, load_scenario

CHECKPOINT = "checkpoint.pt"
CHECKPOINT_PREV = "checkpoint.prev.pt"


# ---- the layout: the one place the directories' file names are spelled (docs/runs.md) ---------
class EvalDir:
    """An evaluation's folder (`evaluate out=`, a study cell's `eval/`)."""

    REPORT, SETTINGS, TASKS, TB = "eval.json", "settings.json", "tasks", "tb"

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.report = self.path / self.REPORT  # the scores: every task's result and the mean
        self.settings = self.path / self.SETTINGS  # the settings a resumed evaluation must match
        self.tb = self.path / self.TB

    def task(self, name: str) -> Path:
        return self.path / self.TASKS / name

    @staticmethod
    def task_result(task_dir: Path) -> Path:
        return task_dir / "result.json"

    @staticmethod
    def task_policy(task_dir: Path) -> Path:
        return task_dir / "policy.pt"

    @staticmethod
    def task_returns(task_dir: Path) -> Path:
        return task_dir / "returns.npy"

    @staticmethod
    def task_video(task_dir: Path) -> Path:
        return task_dir / "policy.mp4"

    def is_own(self, name: str) -> bool:
        """Whether a name in the folder is one an evaluation makes before its settings (a kill
        may leave only these): its task and TensorBoard folders."""
        return name in (self.TASKS, self.TB)

    @staticmethod
    def is_task_policy(rel: Path) -> bool:
        """Whether a path relative to a run is a trained policy (`eval/tasks/<task>/policy.pt`)."""
        return rel.name == "policy.pt" and rel.parent.parent.name == EvalDir.TASKS


class ReportDir:
    """A run report's folder (`report out=`, by default a run's `report/`): its page and plots."""

    INDEX, GALLERY = "index.html", "gallery.png"

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.index = self.path / self.INDEX  # the self-contained page (images embedded)
        self.gallery = self.path / self.GALLERY  # the top bodies at rest, as `render` draws them

    def plot(self, name: str) -> Path:
        """A plot of the page, also written beside it: ``<name>.png`` (fitness, accuracy, sizes, time)."""
        return self.path / f"{name}.png"


class RunDir:
    """A run directory (`evolve out=`, a study cell): its files by what they hold."""

    CONFIG, CONFIG_YAML, GENERATIONS, BODIES, BEST = (
        "config.json",
        "config.yaml",
        "generations.jsonl",
        "bodies.jsonl",
        "best.json",
    )
    FAULTS, FITNESS_PLOT, GALLERY, REPORT, TB = "faults.json", "fitness.png", "gallery.png", "report", "tb"
    BEST_MJCF = "best.xml"
    CELL, EVOLVED, EVAL = "study.json", "evolved.json", "eval"  # a study cell's: its spec, its evolution's end
    CELL_LOG = "study.log"

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.config = self.path / self.CONFIG  # the run keys, scenario and experiment (resume reads it)
        self.config_yaml = self.path / self.CONFIG_YAML  # the same, for people
        self.generations = self.path / self.GENERATIONS
        self.bodies = self.path / self.BODIES
        self.best = self.path / self.BEST
        self.best_mjcf = self.path / self.BEST_MJCF
        self.faults = self.path / self.FAULTS
        self.fitness_plot = self.path / self.FITNESS_PLOT
        self.gallery = self.path / self.GALLERY
        self.report = ReportDir(self.path / self.REPORT)  # `python -m tame_warp.report`'s default folder
        self.tb = self.path / self.TB
        self.checkpoint = self.path / CHECKPOINT
        self.checkpoint_prev = self.path / CHECKPOINT_PREV
        self.cell = self.path / self.CELL
        self.evolved = self.path / self.EVOLVED
        self.cell_log = self.path / self.CELL_LOG
        self.eval = EvalDir(self.path / self.EVAL)

    def has_checkpoint(self) -> bool:
        """Whether a run holds a checkpoint here (then `resume=true` continues it)."""
        return self.checkpoint.exists() or self.checkpoint_prev.exists()

    def started(self) -> bool:
        """Whether a run was begun here: a checkpoint, or the config a run writes before its first."""
        return self.has_checkpoint() or self.config.exists()

    # relative names, for the packers that copy a run's files (shipping)
    RECORD_FILES: tuple[str, ...] = (f"{EVAL}/{EvalDir.REPORT}", f"{EVAL}/{EvalDir.SETTINGS}", BEST, GENERATIONS)
    RECORD_FILES += (CONFIG_YAML, CONFIG, CELL, EVOLVED)
    """What a finished cell keeps in a committed record."""


class StudyDir:
    """A study folder (`tame_warp.study`): its cells and its own records."""

    RUNS, STATUS, FAILURES, ERRORS, RESOLVED = "runs", "status.json", "failures.jsonl", "errors", "study.resolved.yaml"
    RESULTS_MD, RESULTS_CSV, RUNS_CSV, RESULTS_PNG = "results.md", "results.csv", "runs.csv", "results.png"
    RECORD_FILES = (RESOLVED, STATUS, FAILURES)
    """The study's own files a committed record keeps (besides its table and cells)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.runs = self.path / self.RUNS
        self.status = self.path / self.STATUS
        self.failures = self.path / self.FAILURES
        self.errors = self.path / self.ERRORS
        self.resolved = self.path / self.RESOLVED
        self.results_md = self.path / self.RESULTS_MD
        self.results_csv = self.path / self.RESULTS_CSV
        self.runs_csv = self.path / self.RUNS_CSV
        self.results_png = self.path / self.RESULTS_PNG

    def error_file(self, name: str) -> Path:
        return self.errors / name

    def cell(self, run_id: str) -> RunDir:
        return RunDir(self.runs / run_id)

    def cells(self) -> list[RunDir]:
        return [RunDir(p) for p in sorted(self.runs.glob("*")) if p.is_dir()]


class RunDirError(RuntimeError):
    """The run directory cannot be used (exists, read-only, full, corrupt); one-line message."""


def check_resumable(
    where: Path | str, record: Any, packages: bool = True, warn: Callable[[str], None] = experiment.to_stderr
) -> None:
    """Refuse to continue a run directory whose `record` (its config.json or settings.json dict)
    was made with another experiment version, or none (made before versions were recorded):
    `RunDirError`, one line. With `packages`, other package or Python versions warn once."""
    version, current = experiment.recorded_version(record), experiment.expected_version(record)
    if version != current:
        raise RunDirError(
            f"out: {where} was made with experiment version {experiment.describe(version, current)}, "
            f"this is {current}: other bodies, start pose, physics, state or classifier "
            "rules, so it is not continued; start the run fresh in a new out= directory"
        )
    if packages:
        diff = experiment.package_differences(record)
        if diff:
            warn(
                f"warning: {where} was made with {', '.join(diff)}; the resumed part may not match an "
                "uninterrupted run exactly"
            )


RECORDS = (RunDir.CONFIG, EvalDir.SETTINGS, f"{RunDir.EVAL}/{EvalDir.SETTINGS}")
"""Where a directory records its experiment: an evolution, an evaluation, a study cell's evaluation."""


def check_run_dir(rd: Path, packages: bool = False) -> None:
    """`check_resumable` for every record `rd` holds (an evolution's, its evaluation's)."""
    for name in RECORDS:
        record = experiment.read_record(Path(rd) / name)
        if record is not None:
            check_resumable(rd, record, packages=packages)


def json_safe(obj: Any) -> Any:
    """JSON-safe: non-finite floats become null (JSON has no inf/nan)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy / torch scalars
        return json_safe(obj.item())
    return obj


def write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json.dumps(json_safe(obj), indent=1) + "\n")


def json_line(row: Any) -> str:
    """`json.dumps(json_safe(row))`; a row of plain finite values (nearly every body, every
    generation) is dumped directly: the walk costs 3x the dump, and bodies.jsonl is rewritten
    whole each generation."""
    try:
        return json.dumps(row, allow_nan=False)
    except (ValueError, TypeError):  # a non-finite float, or a numpy/torch scalar
        return json.dumps(json_safe(row))


def write_jsonl(path: Path, rows: Iterable[Any]) -> None:
    atomic_write_text(path, "".join(json_line(r) + "\n" for r in rows))


def read_jsonl(path: Path, tolerant: bool = False) -> list[Any]:
    """Every row of a JSONL file. `tolerant` (the read-only tools): a missing file is no rows and
    a line that is not JSON is skipped; the writer replaces files atomically, so such a line is
    never a half-written row of ours."""
    path = Path(path)
    if tolerant and not path.is_file():
        return []
    rows = []
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except ValueError:
            if not tolerant:
                raise
    return rows


def read_json(path: Path) -> Any:
    """A JSON file's contents, None when it is missing or not JSON (the read-only tools)."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def read_yaml(path: Path) -> Any:
    """A YAML file's contents, None when it is missing or not YAML (a run's config.yaml)."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return None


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
        raise RunDirError(
            f"out: {out} has {_mib(free)} free; this run needs about {_mib(need)} "
            f"(two checkpoints and a temporary one, bodies.jsonl, plots); free space or choose another out"
        )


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


PICKLED = "pickled"
"""The key of a packed entry: {PICKLED: bytes} holds a value pickle stored on its own."""


def save_checkpoint(out: Path, state: dict[str, Any], plain: tuple[str, ...] = ()) -> None:
    """Write ``checkpoint.pt``: the new one goes to a temporary file first (fsynced), then the
    current one, if it is readable, becomes ``checkpoint.prev.pt`` and the new one moves into
    place. A kill or a full disk at any point leaves at least one good checkpoint, and a corrupt
    current one is never rotated into the previous one's place.

    plain: keys whose values hold no tensors; each is stored pickled on its own, because
    torch.save's pickler runs Python for every object (a full run's ~250k body-record objects:
    0.28 s of a save, against 0.02 s for pickle's C pickler). load_checkpoint unpacks them."""
    state = dict(state)
    for k in plain:
        state[k] = {PICKLED: pickle.dumps(state[k], protocol=4)}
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
        written_checkpoints[str(cur.resolve())] = hashlib.sha256(data).hexdigest()
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(out)


def _mkstemp(out: Path, name: str):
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


# sha256 of the bytes this process last wrote to each checkpoint path: a file that still holds
# them is readable without unpickling it again (late in a run a full load costs more than a
# GPU generation's rollouts); any other file is loaded and its digest checked
written_checkpoints: dict[str, str] = {}


def _readable(path: Path) -> bool:
    try:
        if written_checkpoints.get(str(path.resolve())) == hashlib.sha256(path.read_bytes()).hexdigest():
            return True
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
    for k, v in state.items():
        if isinstance(v, dict) and len(v) == 1 and isinstance(v.get(PICKLED), bytes):
            state[k] = pickle.loads(v[PICKLED])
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


# ---- reading run directories and body sources -------------------------------------------------
PREDEFINED = {"cheetah": "cheetah", "reacher": "reach", "cheetah_release": "cheetah", "reacher_release": "reach"}
"""The hand-designed bodies by name, with the scenario each is shown in by default (`cheetah`,
`reacher`: ours; `*_release`: the authors' release's, the paper's Human rows)."""


def predefined_body(name: str, scenario: str | None = None) -> tuple[Morphology, str]:
    """-> (body, scenario name) of a predefined body; a reacher is an arm (reach or push)."""
    if PREDEFINED[name] == "cheetah":
        return predefined(name, "cheetah"), scenario or "cheetah"
    sc = scenario or PREDEFINED[name]
    if load_scenario(sc).kind != "arm":
        raise ConfigError(f"scenario: the {name} is an arm; use an arm scenario (reach, push), not {sc!r}")
    return predefined(name, sc), sc


def is_finished(cell: Path) -> bool:
    """A study cell is finished when its evaluation wrote a score (`<cell>/eval/eval.json`)."""
    report = read_json(RunDir(cell).eval.report)
    return isinstance(report, dict) and "score" in report


def evolve_seconds(run_dir: Path) -> float | None:
    """The evolution's own time: every generation's seconds plus the initial population's rollouts."""
    path = RunDir(run_dir).generations
    if not path.is_file():
        return None
    rows = read_jsonl(path, tolerant=True)
    return sum(float(r.get("seconds") or 0.0) + float(r.get("initial_sim_seconds") or 0.0) for r in rows)


@dataclass
class BodyEntry:
    """A body with what the source knows about it (a run's record: id, generation, fitness)."""

    body: Morphology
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
    """Bodies from a body JSON or a predefined body (one) or a run directory (every body, best first)."""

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


def run_scenario(run_dir: Path) -> Scenario | None:
    """The scenario a run used: its name and overrides from config.json, None without one."""
    cfg = RunDir(run_dir).config
    if not cfg.is_file():
        return None
    try:
        data = json.loads(cfg.read_text())
        sc = load_scenario(data["scenario"]["name"], data.get("scenario_overrides", []))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"body: {cfg} is not a run's config.json ({type(exc).__name__}: {exc})") from None
    experiment.note_if_old(run_dir, data)  # an old run is still shown, with a note on stderr
    return sc


def _entry(rec: Any, scenario: Scenario | None, where: str) -> BodyEntry:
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
    """`body=` of the viewing commands: a predefined body by name (cheetah, reacher), a body JSON
    (best.json, a bodies.jsonl record, a bare morphology), a bodies.jsonl, or a run directory.
    Errors are ConfigErrors naming `body`."""
    if path is None:
        raise ConfigError("body: missing; give body=<best.json | body JSON | run directory>")
    p = Path(path)
    if path in PREDEFINED and not p.exists():
        body, sc_name = predefined_body(path)
        return Source(p, load_scenario(sc_name), [BodyEntry(body)])
    if not p.exists():
        raise ConfigError(f"body: no such file or directory: {path}")
    if p.is_dir() or p.suffix == ".jsonl":
        run_dir = p if p.is_dir() else p.parent
        bodies_file = RunDir(run_dir).bodies if p.is_dir() else p
        if not bodies_file.is_file():
            raise ConfigError(f"body: {path} is not a run directory (no bodies.jsonl)")
        sc = run_scenario(run_dir)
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
    sc = run_scenario(p.parent)  # best.json sits in its run directory: use the run's overrides
    entry = _entry(data, sc, p.name)
    return Source(p, sc or load_scenario(entry.body.scenario), [entry])


def load_body(spec: str | Path | Morphology, scenario: str | None = None) -> tuple[Morphology, str, str]:
    """The evaluation's body: -> (body, scenario name, label). A run directory means its
    best.json. Evolved bodies are checked against their scenario's ranges; the human designs are
    not (they are outside the evolved ranges by design)."""
    if isinstance(spec, Morphology):
        return spec, scenario or spec.scenario, spec.scenario
    s = str(spec)
    if s in PREDEFINED:
        body, sc_name = predefined_body(s, scenario)
        return body, sc_name, s
    path = Path(s)
    if path.is_dir():
        path = RunDir(path).best
    if not path.is_file():
        raise ConfigError(
            f"body: {s!r} is not a file, a run directory with best.json, or one of {', '.join(PREDEFINED)}"
        )
    made = experiment.read_record(RunDir(path.parent).config)  # a run's best.json: say if it is an old run's
    if made is not None:
        experiment.note_if_old(path.parent, made)
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"body: cannot read {str(path)!r} as JSON ({exc})") from None
    if isinstance(data, dict) and "morphology" in data:
        data = data["morphology"]
    body = parse_body(data)
    if scenario is not None and scenario != body.scenario:
        raise ConfigError(f"scenario: the body was made for {body.scenario!r}, not {scenario!r}")
    label = path.parent.name if path.name == RunDir.BEST else path.stem
    return body, body.scenario, label
