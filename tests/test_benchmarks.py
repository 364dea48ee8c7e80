"""benchmarks/README.md is the index of benchmarks/ (issue 35): every result file has a row, every
row's file and script exist, every script here has a row, and every script writes its command
line and commit into its output (`tame_warp.experiment.provenance`)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tame_warp import experiment

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
INDEX = re.compile(r"<!-- index -->\n(.*?)\n<!-- /index -->", re.S)


def index_rows(text: str) -> list[list[str]]:
    """The index table's body rows, cell by cell (header and rule dropped)."""
    found = INDEX.search(text)
    assert found, "benchmarks/README.md has no <!-- index --> table"
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in found.group(1).splitlines()]
    assert rows[0][:3] == ["script", "command", "result file"], rows[0]
    return [r for r in rows[2:] if r]


def listed(rows: list[list[str]]) -> tuple[set[str], set[str]]:
    """(result files, scripts) the rows name: the backticked names of the third and first cells."""
    files = {name for r in rows for name in re.findall(r"`([^`]+)`", r[2])}
    scripts = {re.findall(r"`([^`]+)`", r[0])[0] for r in rows}
    return files, scripts


def index_problems(readme: str, results: set[str], scripts_here: set[str]) -> list[str]:
    rows = index_rows(readme)
    assert all(len(r) == 6 for r in rows), [r for r in rows if len(r) != 6]
    files, scripts = listed(rows)
    problems = [f"results/{f} is not in the index" for f in sorted(results - files)]
    problems += [f"the index lists results/{f}, which is gone" for f in sorted(files - results)]
    problems += [f"benchmarks/{s} has no row" for s in sorted(scripts_here - {Path(s).name for s in scripts})]
    for s in sorted(scripts):
        if not s.startswith("python -m ") and not (ROOT / s.split()[0]).is_file():
            problems.append(f"the index names {s}, which is gone")
    return problems


def scripts_here() -> set[str]:
    return {p.name for p in BENCH.iterdir() if p.suffix in (".py", ".sh")}


def test_the_index_lists_every_result_and_script_and_nothing_gone():
    results = {p.name for p in (BENCH / "results").iterdir()}
    problems = index_problems((BENCH / "README.md").read_text(), results, scripts_here())
    assert not problems, "\n".join(problems)


def test_the_index_check_fails_on_an_unlisted_file_and_a_missing_one():
    readme = (BENCH / "README.md").read_text()
    results = {p.name for p in (BENCH / "results").iterdir()}
    assert index_problems(readme, results | {"epyc_new.json"}, scripts_here()) == [
        "results/epyc_new.json is not in the index"
    ]
    gone = sorted(results)[0]
    assert index_problems(readme, results - {gone}, scripts_here()) == [
        f"the index lists results/{gone}, which is gone"
    ]
    assert index_problems(readme, results, scripts_here() | {"new_bench.py"}) == ["benchmarks/new_bench.py has no row"]


@pytest.mark.parametrize(
    "path", sorted([*BENCH.glob("*.py"), *(ROOT / "tools").glob("*.py"), BENCH / "study_packing.sh"]), ids=str
)
def test_every_script_writes_its_command_and_commit(path):
    """A script that writes results stamps them: `provenance` in its JSON, `provenance_line` first
    in a printed report (release_run.py, in the release's venv, writes its own)."""
    assert "provenance" in path.read_text(), f"{path.relative_to(ROOT)} writes no provenance into its output"


def test_provenance_names_the_command_and_the_commit(monkeypatch):
    import subprocess

    p = experiment.provenance(["benchmarks/rollouts.py", "--json", "out file.json"])
    assert p["command"] == "python benchmarks/rollouts.py --json 'out file.json'"
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:  # a checkout: its HEAD, marked when tracked files differ from it
        assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?", p["commit"]) and p["commit"].startswith(head.stdout.strip())
    assert p["version"] == experiment.EXPERIMENT_VERSION and "packages" in p

    # a tree copied without git (the device machine): the commit the caller names, else unknown
    def no_git(*a, **k):
        raise FileNotFoundError("git")

    monkeypatch.setattr(subprocess, "run", no_git)
    monkeypatch.setenv(experiment.COMMIT_ENV, "abc123")
    assert experiment.commit() == "abc123"
    monkeypatch.delenv(experiment.COMMIT_ENV)
    assert experiment.commit() == "unknown"
    line = experiment.provenance_line(["benchmarks/x.py"])
    assert line.startswith("# command: python benchmarks/x.py  commit: ") and "\n" not in line
