"""The one key schema: docs' key tables agree with it, -h lists it, the validator's rules."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path

import pytest

from tame_warp import cli
from tame_warp.schema import MISSING, ConfigError, check, from_pairs, key, key_table, parse_words, specs, usage

DOCS = Path(__file__).resolve().parents[1] / "docs"
DOCUMENTED = {
    "evolve": "runs.md",
    "scenario": "runs.md",
    "evaluate": "evaluation.md",
    "study": "results.md",
    "render": "viewing.md",
    "report": "viewing.md",
    "viewer": "viewing.md",
    "shipping": "results.md",
    "check": "morphology.md",
}


@pytest.mark.parametrize("command", sorted(DOCUMENTED))
def test_doc_key_table_is_the_schema(command):
    tables = dict(cli.doc_tables((DOCS / DOCUMENTED[command]).read_text()))
    assert command in tables, f"docs/{DOCUMENTED[command]} has no <!-- keys: {command} --> table"
    assert tables[command] == key_table(cli.command_keys(command)), (
        f"docs/{DOCUMENTED[command]}: the {command} key table differs from the schema; "
        "run python -m tame_warp.cli docs --write"
    )


def test_every_marked_table_names_a_command():
    for path in DOCS.glob("*.md"):
        for command, _ in cli.doc_tables(path.read_text()):
            assert command in cli.TABLES, (path.name, command)


@pytest.mark.parametrize("command", sorted(cli.TABLES))
def test_dash_h_lists_every_key_of_the_schema(command):
    # the scenario keys are the evolve command's too (its -h lists them, 2d's values as defaults)
    module = "tame_warp.evolve" if command in ("evolve", "scenario") else cli.COMMANDS[command][0]
    main = __import__(module, fromlist=["main"]).main
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["-h"])
    assert code == 0
    lines = out.getvalue().splitlines()
    for name in cli.command_keys(command):
        assert any(line.startswith(f"  {name}=") for line in lines), (command, name)


@dataclass
class Args:
    need: int = key(MISSING, "required")
    path: str | None = key(None, "a path", text="any")
    name: str = key("a", "a name", choices=("a", "b"))
    count: int = key(1, "a count", lo=1, hi=5)
    exact: str | None = key(None, "only text", text="exact")
    strict: int = key(2, "with its own refusal", lo=0, hi=3, refusal="an integer in [0, 3]")


def test_validator_rules():
    keys = specs(Args)
    assert check(keys["path"], True) == "True" and check(keys["path"], 12) == "12"  # any word is a path
    assert check(keys["name"], "b") == "b"
    with pytest.raises(ConfigError, match=r"^name: 'c' is not one of a, b$"):
        check(keys["name"], "c")
    with pytest.raises(ConfigError, match=r"^count: 9 is out of range \[1, 5\]$"):
        check(keys["count"], 9)
    with pytest.raises(ConfigError, match=r"^exact: expected a string, got 3$"):
        check(keys["exact"], 3)
    with pytest.raises(ConfigError, match=r"^strict: an integer in \[0, 3\]$"):
        check(keys["strict"], "x")
    with pytest.raises(ConfigError, match=r"^strict: an integer in \[0, 3\]$"):
        check(keys["strict"], 4)
    with pytest.raises(ConfigError, match=r"^where\.count: expected an integer, got 'x'$"):
        check(keys["count"], "x", "where.count")


def test_parse_words_and_dicts_give_the_same_config():
    a = parse_words(Args, ["path=/tmp/x", "count=3", "need=1"])
    b = from_pairs(Args, {"path": "/tmp/x", "count": 3, "need": 1})
    assert a == b and a.count == 3 and a.name == "a"
    with pytest.raises(ConfigError, match=r"^bogus: unknown key; allowed: need, path, name, count, exact, strict$"):
        parse_words(Args, ["bogus=1"])
    with pytest.raises(ConfigError, match=r"^count: several values given; this command takes one$"):
        parse_words(Args, ["count=1,2"])
    with pytest.raises(ConfigError, match=r"^x: expected key=value$"):
        parse_words(Args, ["x"])
    assert parse_words(Args, ["need=2", "/p"], positional="path").path == "/p"


def test_usage_and_table_show_defaults_and_choices():
    text = usage("doc", specs(Args))
    assert "  name=a (a, b)  a name" in text and "  need=required  required" in text
    table = key_table(specs(Args))
    assert "| `count` | `1` | a count |" in table and "| `path` | `null` | a path |" in table


def test_every_command_has_an_entry_point():
    import importlib
    import tomllib

    project = tomllib.loads((DOCS.parent / "pyproject.toml").read_text())["project"]
    scripts = project["scripts"]
    assert set(scripts) == {f"tame-{c}" for c in cli.COMMANDS}
    for name, target in scripts.items():
        module, fn = target.split(":")
        assert callable(getattr(importlib.import_module(module), fn)), name


def test_readme_names_every_installed_command():
    readme = (DOCS.parent / "README.md").read_text()
    missing = [c for c in cli.COMMANDS if f"`tame-{c}`" not in readme]
    assert not missing, f"README.md's list of installed commands lacks {missing}"
