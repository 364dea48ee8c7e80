"""A study's state moved between machines: packed into a few checked files, and its record.

    python -m tame_warp.shipping pack <study dir> <out dir> [total_mib=56] [part_mib=16] [fit=false]
    python -m tame_warp.shipping unpack <in dir> <study dir>
    python -m tame_warp.shipping record <study dir> <record dir>
    python -m tame_warp.shipping restore <record dir> <study.yaml> [key=value ...]
    python -m tame_warp.shipping restore-evolved <record dir> <study.yaml> [key=value ...]

A GPU call lasts at most 10 minutes and brings back at most 8 files of 16 MiB (docs/results.md,
"Runs across device calls"). `pack` writes what the study needs to resume or skip each cell as
one tar.gz split into `state.partNN` files plus `state.manifest.json` (the sha256 of each part);
`unpack` checks every part and restores the folder, so that `python -m tame_warp.study <yaml>
out=<study dir>` resumes it. Left out, because nothing resumes from them: TensorBoard folders
(`tb/`), videos (`*.mp4`), `checkpoint.prev.pt` (load_checkpoint reads it only when
checkpoint.pt is unreadable; checkpoint.pt is written whole, then renamed into place, and the
parts are sha256-checked), temporary files, the
checkpoint of every cell whose evolution has finished (`evolved.json`: never resumed), and the
trained policies of finished PPO tasks (`eval/tasks/*/policy.pt`: a task resumes from its
result.json; nothing reads them back). With `fit=true` a state that is still too large leaves
out the bodies.jsonl of finished evolutions (largest first), then whole unfinished evolutions,
the least advanced first, so that they start again; without it the pack is refused in one line
naming the largest files.

`record` copies each finished cell's small files (eval.json, best.json, generations.jsonl,
config, study.json; no checkpoints) and the study's resolved YAML and status into a folder meant
to be committed (studies/record/<study>/); `python -m tame_warp.table <record dir>` reads it, and
`restore` copies its finished cells into the study folder a YAML names, where the study skips
them (`tame_warp.runs.is_finished`). `restore-evolved` copies only the finished *evolutions* of
a record's cells (their `evolved.json` and the files beside it, not their `eval/`) into a study
that plans them with the same evolution and perhaps another `eval` (more worlds, another PPO):
the study then evaluates those bodies without evolving them again. Bad input: one line
`error: <field>: <allowed>`, exit 2.
"""

from __future__ import annotations

import dataclasses
import gzip
import hashlib
import io
import json
import os
import shutil
import socket
import sys
import tarfile
import tempfile
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from .atomic import atomic_write_text
from .experiment import EXPERIMENT_VERSION
from .runs import CHECKPOINT, CHECKPOINT_PREV, EvalDir, RunDir, StudyDir, is_finished, read_json
from .scenarios import ConfigError
from .schema import key, parse_words, specs, usage

FORMAT = "tame_warp.shipping/1"
MANIFEST = "state.manifest.json"
PART = "state.part{:02d}"
MIB = 1 << 20
MAX_FILES_BACK = 8  # the device call brings back at most 8 files; the manifest is one of them
DEFAULT_TOTAL_MIB = 56  # carried back in with the ~1 MiB working tree under the 64 MiB a call carries
DEFAULT_PART_MIB = 16  # the largest file a device call brings back

LEFT_OUT_RULES = (
    "tb/ (TensorBoard)",
    "*.mp4 (videos)",
    "checkpoint.prev.pt (read only when checkpoint.pt is unreadable: it is written whole, parts are sha256-checked)",
    "temporary files (.*.tmp, .write-probe)",
    "checkpoint.pt of cells whose evolution finished (evolved.json: never resumed)",
    "eval/tasks/*/policy.pt (a finished task's trained policy, ~2 MB: its result.json is what resumes)",
)

# what a later session needs of a finished cell (the table reads these; nothing resumes from them)
RECORD_CELL_FILES = RunDir.RECORD_FILES
RECORD_STUDY_FILES = StudyDir.RECORD_FILES


class ShippingError(RuntimeError):
    """A pack, unpack, record or restore that cannot be done; one line naming the field."""


@dataclass(frozen=True)
class Part:
    name: str
    bytes: int
    sha256: str


@dataclass
class Manifest:
    study: str
    parts: list[Part]
    files: int  # files in the pack
    file_bytes: int  # their size before compression
    made: str
    host: str
    experiment_version: str = EXPERIMENT_VERSION
    left_out: list[str] = field(default_factory=lambda: list(LEFT_OUT_RULES))
    dropped_files: list[str] = field(default_factory=list)  # finished cells' bodies.jsonl left out by fit=true
    dropped_cells: list[str] = field(default_factory=list)  # unfinished evolutions left out by fit=true
    status: dict[str, int] = field(default_factory=dict)  # cells per state in status.json
    format: str = FORMAT

    @property
    def bytes(self) -> int:
        return sum(p.bytes for p in self.parts)

    def to_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "bytes": self.bytes}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Manifest:
        names = {f.name for f in dataclasses.fields(cls)}
        kw = {k: v for k, v in data.items() if k in names}
        kw["parts"] = [Part(**p) for p in data["parts"]]
        return cls(**kw)


# ---- what goes in --------------------------------------------------------------------------


def _left_out(rel: Path, evolved: bool) -> bool:
    """Whether a study-relative file path is left out of the pack (LEFT_OUT_RULES)."""
    name = rel.name
    if RunDir.TB in rel.parts[:-1] or name.endswith(".mp4") or name == CHECKPOINT_PREV:
        return True
    if name.startswith(".") and (name.endswith(".tmp") or name == ".write-probe"):
        return True
    if EvalDir.is_task_policy(rel):
        return True
    return name == CHECKPOINT and evolved


def cell_of(rel: Path) -> str | None:
    """The cell id of a study-relative path under runs/<id>/ (None for the study's own files)."""
    return rel.parts[1] if len(rel.parts) > 2 and rel.parts[0] == StudyDir.RUNS else None


def state_files(study: Path) -> list[Path]:
    """The study-relative paths of every file the pack holds, sorted (a deterministic archive)."""
    evolved = {c.path.name for c in StudyDir(study).cells() if c.evolved.is_file()}
    out = []
    for path in sorted(study.rglob("*")):
        if path.is_file() and not path.is_symlink():
            rel = path.relative_to(study)
            if not _left_out(rel, cell_of(rel) in evolved):
                out.append(rel)
    return out


def in_evolution(study: Path) -> list[str]:
    """Cells whose evolution is under way (a checkpoint, no evolved.json), least advanced first."""
    cells = []
    for rd in StudyDir(study).cells():
        if rd.checkpoint.is_file() and not rd.evolved.is_file():
            try:
                gens = sum(1 for line in rd.generations.read_text().splitlines() if line.strip())
            except OSError:
                gens = 0
            cells.append((gens, rd.path.name))
    return [name for _, name in sorted(cells)]


def fit_order(study: Path, cost: dict[Path, int]) -> list[tuple[str, str]]:
    """What fit=true leaves out, in order: the bodies.jsonl of cells whose evolution finished
    (largest first; every file the table and the resume read stays), then whole unfinished
    evolutions, least advanced first (they start again: compute lost, no result)."""
    bodies = sorted(
        (
            p
            for p in cost
            if p.name == RunDir.BODIES and len(p.parts) == 3 and RunDir(study / p.parent).evolved.is_file()
        ),
        key=lambda p: -cost[p],
    )
    return [("file", p.as_posix()) for p in bodies] + [("cell", c) for c in in_evolution(study)]


# ---- writing parts ---------------------------------------------------------------------------


class PartWriter(io.RawIOBase):
    """A byte sink that fills `state.part00`, `state.part01`, ... of `part_bytes` each and hashes
    them; past `limit` bytes it stops writing files and only counts (so the size is still known)."""

    def __init__(self, out: Path, part_bytes: int, limit: int):
        super().__init__()
        self.out, self.part_bytes, self.limit = out, part_bytes, limit
        self.total = 0
        self.parts: list[Part] = []
        self.names: list[str] = []
        self.file: BinaryIO | None = None
        self.hash = hashlib.sha256()
        self.size = 0

    def writable(self) -> bool:
        return True

    @property
    def over(self) -> bool:
        return self.total > self.limit

    def write(self, data) -> int:
        data = memoryview(data).cast("B")
        n = len(data)
        self.total += n
        if self.over:
            self.close_part()
            return n
        while data:
            if self.file is None:
                name = PART.format(len(self.names))
                self.names.append(name)
                self.file = open(self.out / name, "wb")
            take = min(len(data), self.part_bytes - self.size)
            self.file.write(data[:take])
            self.hash.update(data[:take])
            self.size += take
            data = data[take:]
            if self.size == self.part_bytes:
                self.close_part()
        return n

    def close_part(self) -> None:
        if self.file is not None:
            self.file.flush()
            os.fsync(self.file.fileno())
            self.file.close()
            self.parts.append(Part(self.names[-1], self.size, self.hash.hexdigest()))
            self.file, self.hash, self.size = None, hashlib.sha256(), 0

    def remove(self) -> None:
        self.close_part()
        for name in self.names:
            (self.out / name).unlink(missing_ok=True)


def _write_archive(study: Path, files: list[Path], sink: PartWriter) -> dict[Path, int]:
    """The tar.gz of `files` into `sink`; returns each file's compressed bytes (flushed per file)."""
    cost: dict[Path, int] = {}
    with gzip.GzipFile(fileobj=sink, mode="wb", compresslevel=6, mtime=0) as gz:
        with tarfile.open(fileobj=gz, mode="w", format=tarfile.PAX_FORMAT) as tar:
            for rel in files:
                before = sink.total
                info = tar.gettarinfo(str(study / rel), arcname=rel.as_posix())
                info.uid = info.gid = 0
                info.uname = info.gname = ""
                with open(study / rel, "rb") as f:
                    tar.addfile(info, f)
                gz.flush(zlib.Z_SYNC_FLUSH)  # so the bytes each file adds can be counted
                cost[rel] = sink.total - before
    sink.close_part()
    return cost


def _status_counts(study: Path) -> dict[str, int]:
    try:
        status = json.loads(StudyDir(study).status.read_text())
    except (OSError, ValueError):
        return {}
    counts: dict[str, int] = {}
    for v in status.values() if isinstance(status, dict) else ():
        state = v.get("state", "?") if isinstance(v, dict) else "?"
        counts[state] = counts.get(state, 0) + 1
    return counts


def _largest(cost: dict[Path, int], n: int = 3) -> str:
    top = sorted(cost.items(), key=lambda kv: -kv[1])[:n]
    return ", ".join(f"{p.as_posix()} {v / MIB:.1f} MiB" for p, v in top)


def pack(
    study: str | Path,
    out: str | Path,
    total_mib: float = DEFAULT_TOTAL_MIB,
    part_mib: float = DEFAULT_PART_MIB,
    fit: bool = False,
) -> Manifest:
    """Pack the study folder `study` into `out` (state.partNN + state.manifest.json); see the module doc."""
    study, out = Path(study), Path(out)
    if not StudyDir(study).resolved.is_file():
        raise ShippingError(f"study_dir: {str(study)!r} is not a study folder (no {StudyDir.RESOLVED})")
    part_bytes, limit = int(part_mib * MIB), int(total_mib * MIB)
    if part_bytes < 1 or -(-limit // part_bytes) > MAX_FILES_BACK - 1:
        raise ShippingError(
            f"part_mib: {part_mib} MiB parts make more than {MAX_FILES_BACK - 1} parts of "
            f"{total_mib} MiB; allowed: part_mib >= total_mib / {MAX_FILES_BACK - 1}"
        )
    out.mkdir(parents=True, exist_ok=True)
    if (out / MANIFEST).exists() or any(out.glob("state.part*")):
        raise ShippingError(f"out_dir: {str(out)!r} already holds a pack ({MANIFEST}); choose an empty folder")
    files = state_files(study)
    dropped_files: list[str] = []
    dropped_cells: list[str] = []
    candidates: list[tuple[str, str]] | None = None  # (kind, what), in the order fit=true leaves them out
    while True:
        keep = [f for f in files if f.as_posix() not in dropped_files and cell_of(f) not in dropped_cells]
        sink = PartWriter(out, part_bytes, limit)
        try:
            cost = _write_archive(study, keep, sink)
        except BaseException:
            sink.remove()
            raise
        if not sink.over:
            break
        sink.remove()
        if candidates is None:
            candidates = fit_order(study, cost)
        if not fit or not candidates:
            what = "" if not dropped_files + dropped_cells else " after fit=true left out all it can"
            hint = (
                "; fit=true leaves out finished cells' bodies.jsonl, then unfinished evolutions"
                if not fit and candidates
                else ""
            )
            raise ShippingError(
                f"study_dir: the state is {sink.total / MIB:.1f} MiB compressed{what}, more than "
                f"total_mib={total_mib:g}; largest: {_largest(cost)}{hint}"
            )
        # leave out candidates until their measured bytes cover the excess
        excess = sink.total - limit
        while excess > 0 and candidates:
            kind, what = candidates.pop(0)
            if kind == "file":
                dropped_files.append(what)
                excess -= cost.get(Path(what), 0)
            else:
                dropped_cells.append(what)
                excess -= sum(v for p, v in cost.items() if cell_of(p) == what)
    manifest = Manifest(
        study=study.name,
        parts=sink.parts,
        files=len(keep),
        file_bytes=sum((study / f).stat().st_size for f in keep),
        made=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        host=socket.gethostname(),
        dropped_files=dropped_files,
        dropped_cells=dropped_cells,
        status=_status_counts(study),
    )
    atomic_write_text(out / MANIFEST, json.dumps(manifest.to_dict(), indent=1) + "\n")
    return manifest


# ---- reading parts ---------------------------------------------------------------------------


class PartReader(io.RawIOBase):
    """The parts read back to back as one stream."""

    def __init__(self, paths: list[Path]):
        super().__init__()
        self.paths = list(paths)
        self.file: io.BufferedReader | None = None

    def readable(self) -> bool:
        return True

    def readinto(self, buf) -> int:
        while True:
            if self.file is None:
                if not self.paths:
                    return 0
                self.file = open(self.paths.pop(0), "rb")
            n = self.file.readinto(buf)
            if n:
                return n
            self.file.close()
            self.file = None


def read_manifest(src: Path) -> Manifest:
    try:
        data = json.loads((src / MANIFEST).read_text())
        manifest = Manifest.from_dict(data)
    except OSError:
        raise ShippingError(f"in_dir: {str(src)!r} has no readable {MANIFEST} (a folder made by pack)") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise ShippingError(f"in_dir: {src / MANIFEST} is not a pack manifest ({type(exc).__name__})") from None
    if manifest.format != FORMAT:
        raise ShippingError(f"in_dir: {src / MANIFEST} has format {manifest.format!r}; allowed: {FORMAT}")
    return manifest


def verify(src: Path, manifest: Manifest) -> None:
    """Every part present with the manifest's size and sha256."""
    for p in manifest.parts:
        path = src / p.name
        if not path.is_file():
            raise ShippingError(
                f"in_dir: {p.name} is missing from {str(src)!r} (the pack has {len(manifest.parts)} parts)"
            )
        if path.stat().st_size != p.bytes:
            raise ShippingError(
                f"in_dir: {p.name} has {path.stat().st_size} bytes, the manifest says {p.bytes} (a partial copy)"
            )
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(MIB), b""):
                h.update(block)
        if h.hexdigest() != p.sha256:
            raise ShippingError(f"in_dir: {p.name} does not match its sha256 in the manifest (corrupt copy)")


def _safe_member(m: tarfile.TarInfo) -> Path:
    rel = Path(m.name)
    if rel.is_absolute() or ".." in rel.parts or not (m.isfile() or m.isdir()):
        raise ShippingError(f"in_dir: the pack holds {m.name!r}, not a plain file inside the study folder")
    return rel


def unpack(src: str | Path, study: str | Path) -> Manifest:
    """Check and restore a pack into `study` (a new or empty folder)."""
    src, study = Path(src), Path(study)
    manifest = read_manifest(src)
    verify(src, manifest)
    if study.exists() and (not study.is_dir() or any(study.iterdir())):
        raise ShippingError(f"study_dir: {str(study)!r} exists and is not empty; unpack into a new folder")
    study.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=study.parent, prefix=f".{study.name}.unpack-"))
    try:
        reader = io.BufferedReader(PartReader([src / p.name for p in manifest.parts]), buffer_size=MIB)
        with tarfile.open(fileobj=reader, mode="r|gz") as tar:
            for m in tar:
                rel = _safe_member(m)
                if m.isdir():
                    (tmp / rel).mkdir(parents=True, exist_ok=True)
                    continue
                (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
                member = tar.extractfile(m)
                if member is None:  # neither a file nor a folder: _safe_member lets none through
                    raise ShippingError(f"pack: {m.name} is not a regular file")
                with member as f, open(tmp / rel, "wb") as g:
                    shutil.copyfileobj(f, g, MIB)
                os.utime(tmp / rel, (m.mtime, m.mtime))
        if study.exists():
            study.rmdir()
        os.replace(tmp, study)
    except (tarfile.TarError, EOFError, zlib.error) as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise ShippingError(f"in_dir: the parts do not form a readable archive ({type(exc).__name__})") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest


# ---- the record ------------------------------------------------------------------------------


def _spec(rd: Path) -> dict[str, Any] | None:
    try:
        spec = json.loads(RunDir(rd).cell.read_text()).get("spec")
    except (OSError, ValueError, AttributeError):
        return None
    return spec if isinstance(spec, dict) else None


def _first_difference(a: dict[str, Any], b: dict[str, Any]) -> str:
    a, b = json.loads(json.dumps(a)), json.loads(json.dumps(b))
    return next((k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)), "")


def record(study: str | Path, dest: str | Path) -> list[str]:
    """Copy the finished cells' small files and the study's YAML and status into `dest` (created or
    updated: cells recorded earlier stay); returns the cells written. Writes the table there too."""
    from . import table

    study, dest = Path(study), Path(dest)
    if not StudyDir(study).resolved.is_file():
        raise ShippingError(f"study_dir: {str(study)!r} is not a study folder (no {StudyDir.RESOLVED})")
    cells = [c.path for c in StudyDir(study).cells() if is_finished(c.path)]
    for rd in cells:  # a cell recorded under other settings is not overwritten
        old, new = _spec(StudyDir(dest).cell(rd.name).path), _spec(rd)
        if old is not None and new is not None and json.dumps(old, sort_keys=True) != json.dumps(new, sort_keys=True):
            raise ShippingError(
                f"record_dir: runs/{rd.name} in {str(dest)!r} was recorded with another "
                f"{_first_difference(old, new)!r}; record this study into another folder"
            )
    dest.mkdir(parents=True, exist_ok=True)  # a record before any cell finished holds the study's files
    earlier = read_json(StudyDir(dest).status)
    for rd in cells:
        kept = StudyDir(dest).cell(rd.name).path
        for rel in RECORD_CELL_FILES:
            if (rd / rel).is_file():
                (kept / rel).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(rd / rel, kept / rel)
    for rel in RECORD_STUDY_FILES:
        if (study / rel).is_file():
            shutil.copy2(study / rel, dest / rel)
    _mark_recorded_finished(dest, earlier if isinstance(earlier, dict) else {})
    table.write(dest)
    return [rd.name for rd in cells]


def _mark_recorded_finished(dest: Path, earlier: dict[str, Any]) -> None:
    """status.json of a record says finished for every cell the record holds finished (cells
    recorded by an earlier session may be missing from this study folder's status); a cell this
    study skipped as finished keeps the entry of the call that ran it, and a cell this study's grid
    lacks keeps its entry (`earlier`: the record's status before this one replaced it)."""
    from .runs import write_json

    try:
        status = json.loads(StudyDir(dest).status.read_text())
    except (OSError, ValueError):
        return
    for rid, v in status.items():
        old = earlier.get(rid)
        if isinstance(v, dict) and v.get("skipped") and isinstance(old, dict) and old.get("state") == "finished":
            status[rid] = old
    status = {**{k: v for k, v in earlier.items() if k not in status}, **status}  # a smaller grid's call
    for rid, v in status.items():
        if isinstance(v, dict) and is_finished(StudyDir(dest).cell(rid).path) and v.get("state") != "finished":
            v.update(state="finished", recorded=True)
    write_json(StudyDir(dest).status, status)


def restore(src: str | Path, yaml_path: str | Path, overrides: Sequence[str] = ()) -> list[str]:
    """Copy a record's finished cells into the out folder of the study `yaml_path` (+ overrides),
    where the study skips them; every copied cell must be planned by that study with the same
    spec. Returns the cells copied (a cell already finished there is kept as it is)."""
    return _copy_cells(src, yaml_path, overrides, is_finished, "made", "settings")


def restore_evolved(src: str | Path, yaml_path: str | Path, overrides: Sequence[str] = ()) -> list[str]:
    """Copy the finished evolutions of a record's cells (without their evaluation) into the out
    folder of the study `yaml_path` (+ overrides), which must plan each with the same spec apart
    from `eval`; the study evaluates them under its own `eval`. Returns the cells copied (a cell
    whose evolution finished there already is kept as it is)."""

    def evolved(cell: Path) -> bool:
        return RunDir(cell).evolved.is_file()

    # the evaluation and the cell's spec are the study's to write
    return _copy_cells(
        src, yaml_path, overrides, evolved, "evolved", "evolution settings", ("eval",), (RunDir.EVAL, RunDir.CELL)
    )


def _copy_cells(
    src: str | Path,
    yaml_path: str | Path,
    overrides: Sequence[str],
    done: Callable[[Path], bool],
    made: str,
    settings: str,
    free_keys: tuple[str, ...] = (),
    left_out: tuple[str, ...] = (),
) -> list[str]:
    """The record's cells for which `done` holds, each checked against the study's plan (its spec
    apart from `free_keys`; refused in one line otherwise), copied without the top-level files
    `left_out` into the study's out folder wherever `done` does not hold there yet."""
    from .study import load_study, plan

    src = Path(src)
    if not StudyDir(src).runs.is_dir():
        raise ShippingError(f"record_dir: {str(src)!r} is not a record (no {StudyDir.RUNS}/ folder)")
    cfg = load_study(yaml_path, overrides)

    def fixed(spec: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in json.loads(json.dumps(spec)).items() if k not in free_keys}

    specs = {s.id: fixed(s.to_dict()) for s in plan(cfg)}
    out = Path(cfg.out)
    todo = []
    for rd in (c.path for c in StudyDir(src).cells()):
        if not done(rd) or rd.name not in specs:
            continue
        spec = _spec(rd)
        if spec is None or fixed(spec) != specs[rd.name]:
            what = (
                f"no {RunDir.CELL}" if spec is None else f"another {_first_difference(fixed(spec), specs[rd.name])!r}"
            )
            raise ShippingError(
                f"record_dir: runs/{rd.name} was {made} with {what} than this study plans; "
                f"restore it into a study with the record's {settings}"
            )
        if not done(StudyDir(out).cell(rd.name).path):
            todo.append(rd)
    for rd in todo:
        target = StudyDir(out).cell(rd.name).path
        tmp = StudyDir(out).runs / f".{rd.name}.restore"
        shutil.rmtree(tmp, ignore_errors=True)

        def ignore(where: str, names: list[str], top: Path = rd) -> list[str]:
            return [n for n in names if Path(where) == top and n in left_out]

        shutil.copytree(rd, tmp, ignore=ignore)
        if target.exists():  # an unfinished attempt there is superseded by the record's
            shutil.rmtree(target)
        os.replace(tmp, target)
    return [rd.name for rd in todo]


# ---- the command -----------------------------------------------------------------------------

VERBS = ("pack", "unpack", "record", "restore", "restore-evolved")
USAGE = f"usage: python -m tame_warp.shipping {{{','.join(VERBS)}}} ... (see --help)"


@dataclass
class PackArgs:
    """`pack`'s options (after its two folders), on the one key schema."""

    total_mib: float = key(
        DEFAULT_TOTAL_MIB, "the pack's size limit in MiB (a device call carries 64 with the tree)", lo=0.001, hi=64
    )
    part_mib: float = key(
        DEFAULT_PART_MIB, "the largest part in MiB (the largest file a call brings back)", lo=0.001, hi=16
    )
    fit: bool = key(False, "leave out what the table and resume can do without until the pack fits (module doc)")


KEYS = specs(PackArgs)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage(__doc__, KEYS, "  (pack's options; restore takes the study's key=value overrides)"))
        return 0 if argv else 2
    verb, args = argv[0], argv[1:]
    try:
        if verb not in VERBS:
            raise ShippingError(f"command: {verb!r}; allowed: {', '.join(VERBS)}")
        if len(args) < 2 or (verb in ("unpack", "record") and len(args) != 2):
            raise ShippingError(f"{verb}: expected two folders ({USAGE})")
        if verb == "pack":
            m = pack(args[0], args[1], **dataclasses.asdict(parse_words(PackArgs, args[2:])))
            dropped = (
                f"; fit=true left out {len(m.dropped_files)} finished cells' bodies.jsonl" if m.dropped_files else ""
            ) + (f"; left out unfinished: {', '.join(m.dropped_cells)}" if m.dropped_cells else "")
            print(
                f"packed {m.files} files ({m.file_bytes / MIB:.1f} MiB) into {len(m.parts)} part(s), "
                f"{m.bytes / MIB:.1f} MiB, in {args[1]}{dropped}"
            )
        elif verb == "unpack":
            m = unpack(args[0], args[1])
            print(f"unpacked {m.files} files of {m.study} (made {m.made} on {m.host}) into {args[1]}")
        elif verb == "record":
            cells = record(args[0], args[1])
            print(f"recorded {len(cells)} finished cell(s) in {args[1]}")
        elif verb == "restore":
            cells = restore(args[0], args[1], args[2:])
            print(f"restored {len(cells)} finished cell(s){': ' + ', '.join(cells) if cells else ''}")
        else:
            cells = restore_evolved(args[0], args[1], args[2:])
            print(f"restored {len(cells)} finished evolution(s), to evaluate{': ' + ', '.join(cells) if cells else ''}")
    except (ShippingError, ConfigError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"error: {verb}: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
