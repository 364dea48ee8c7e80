"""What every command shares: `main_guard` (``-h`` from the schema, ``error: <key>: ...`` and exit
code 2 for bad input) and the registry of the commands' key schemas that the docs' key tables are
generated from.

    python -m tame_warp.cli docs            # print every command's key table
    python -m tame_warp.cli docs --write    # rewrite the tables in docs/*.md between their markers

A doc holds a command's table between ``<!-- keys: <command> -->`` and ``<!-- /keys -->``;
tests/test_schema.py checks each one equals `key_table` of the command's schema.
"""

from __future__ import annotations

import importlib
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from .schema import ConfigError, Spec, key_table, usage

COMMANDS = {
    "evolve": ("tame_warp.config", "run_keys"),
    "evaluate": ("tame_warp.evaluate", "KEYS"),
    "study": ("tame_warp.study", "KEYS"),
    "table": ("tame_warp.table", "KEYS"),
    "render": ("tame_warp.render", "KEYS"),
    "report": ("tame_warp.report", "KEYS"),
    "viewer": ("tame_warp.viewer", "KEYS"),
    "shipping": ("tame_warp.shipping", "KEYS"),
    "check": ("tame_warp.check", "KEYS"),
}
"""Each command's key schema: (module, name of its `{key: Spec}` or of a function returning it)."""

TABLES = {**COMMANDS, "scenario": ("tame_warp.config", "scenario_keys")}
"""The docs' key tables: every command's, and the scenario keys (evolve's too; 2d's values)."""

DOCS = Path(__file__).resolve().parents[1] / "docs"
MARKED = re.compile(r"(<!-- keys: (\w+) -->)\n?((?:(?!<!-- ).)*?)\n?(<!-- /keys -->)", re.S)


def command_keys(command: str) -> dict[str, Spec]:
    module, name = TABLES[command]
    keys = getattr(importlib.import_module(module), name)
    return keys() if callable(keys) else keys


def doc_tables(text: str) -> list[tuple[str, str]]:
    """(command, table text) of every marked key table in a doc."""
    return [(m.group(2), m.group(3)) for m in MARKED.finditer(text)]


def with_tables(text: str) -> str:
    """A doc with every marked key table regenerated from its command's schema."""
    return MARKED.sub(lambda m: f"{m.group(1)}\n{key_table(command_keys(m.group(2)))}\n{m.group(4)}", text)


def main_guard(
    fn: Callable[[list[str]], int],
    argv: Sequence[str] | None,
    doc: str,
    keys: dict[str, Spec],
    refusals: tuple[type[BaseException], ...] = (),
) -> int:
    """Run ``fn(words)``: -h prints the keys; ConfigError, MorphologyError and `refusals` (a
    command's own, e.g. RunDirError) -> ``error: <first line>`` on stderr, exit 2."""
    from .morphology import MorphologyError

    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(usage(doc, keys))
        return 0
    caught: tuple[type[BaseException], ...] = (ConfigError, MorphologyError, *refusals)
    try:
        return fn(argv)
    except caught as exc:
        print(f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return 2


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] != ["docs"] or any(a not in ("docs", "--write") for a in argv):
        print(__doc__.strip())
        return 0 if any(a in ("-h", "--help") for a in argv) else 2
    if "--write" in argv:
        for path in sorted(DOCS.glob("*.md")):
            text = path.read_text()
            new = with_tables(text)
            if new != text:
                path.write_text(new)
                print(f"wrote {path}")
        return 0
    for command in TABLES:
        print(f"## {command}\n\n{key_table(command_keys(command))}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
