"""The package's layout rules (issue 15), read from the source with `ast`, so a change that breaks
them fails here instead of in review:

- no private name (one leading underscore) crosses a module line, neither imported
  (`from .rollout import _capture`) nor reached through a module (`K._observe`, `runs._clean`);
- no import circle among the package's modules, counting every import (function-level ones too);
- data flows one way: no module imports a later stage (docs/architecture.md draws the stages);
- names are listed once (issue 26): a run directory's file names are spelled in `runs` only (its
  `RunDir`, `EvalDir`, `StudyDir`, `ReportDir`), and no module compares a scenario's or an algorithm's name
  with a literal one (what differs between scenarios is a field of the scenario, what differs
  between algorithms a method of the strategy).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = {"tame_warp": ROOT / "tame_warp", "tame_warp.kernels": ROOT / "kernels"}

# Stages of the data flow (scenario config -> bodies -> one model -> rollouts -> classifier ->
# fitness -> loop -> commands); a module may import its own stage and earlier ones only. A module
# not listed here fails the test, so a new module gets a stage when it is added.
STAGES: list[tuple[str, ...]] = [
    # plumbing every stage uses: files, the key schema
    ("tame_warp.atomic", "tame_warp.schema", "tame_warp.faults", "tame_warp.registry"),
    # scenario config -> bodies; the command guard (it turns their errors into one line); the
    # experiment's record (a scenario's YAML may keep an older version of the rules)
    ("tame_warp.scenarios", "tame_warp.morphology", "tame_warp.cli", "tame_warp.experiment"),
    # -> one model and its upload (scene sizes models by the upload's pair limit); run directories, body sources
    ("tame_warp.kernels", "tame_warp.scene", "tame_warp.mjwarp_upload", "tame_warp.runs"),
    (
        "tame_warp.mjwarp_fixes",
        "tame_warp.sim",
        "tame_warp.rollout",
        "tame_warp.trajectory",
        "tame_warp.divergence",
        "tame_warp.render",
    ),
    ("tame_warp.classifier", "tame_warp.fitness", "tame_warp.evaluate"),  # -> classifier -> fitness; PPO
    ("tame_warp.config",),  # the evolve command's run keys
    ("tame_warp.evolve",),  # -> next population
    (
        "tame_warp.viewer",
        "tame_warp.report",
        "tame_warp.table",
        "tame_warp.study",
        "tame_warp.shipping",
        "tame_warp.check",
    ),
]


def modules() -> dict[str, Path]:
    found = {}
    for pkg, base in PACKAGE_DIRS.items():
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            found[".".join([pkg, *parts])] = path
    return found


def is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def resolve(module: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute name an ImportFrom refers to (before its imported names)."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not is_package(path):
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def canonical(name: str, known: dict[str, Path]) -> str | None:
    """The package module a dotted name lands in (the longest known prefix), or None if external."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        cand = ".".join(parts[:i])
        if cand in known:
            return cand
    return None


def imports_of(module: str, path: Path, known: dict[str, Path]):
    """Yield (imported module, imported names or None, bound aliases {alias: module}) per import."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                target = canonical(a.name, known)
                if target:
                    yield target, None, {(a.asname or a.name.split(".")[0]): target if a.asname else None}
        elif isinstance(node, ast.ImportFrom):
            base = resolve(module, path, node)
            target = canonical(base, known)
            if target is None:
                continue
            names, aliases = [], {}
            for a in node.names:
                sub = canonical(f"{base}.{a.name}", known)
                if sub and sub != target:  # `from . import runs`: a module, bound to a name
                    aliases[a.asname or a.name] = sub
                    yield sub, None, {}
                else:
                    names.append(a.name)
            yield target, names, aliases


def private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_no_private_name_crosses_a_module_line():
    known = modules()
    bad = []
    for module, path in known.items():
        aliases: dict[str, str] = {}
        for target, names, bound in imports_of(module, path, known):
            aliases.update({k: v for k, v in bound.items() if v})
            if target == module:
                continue
            bad += [f"{module}: from {target} import {n}" for n in names or () if private(n)]
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and private(node.attr)
                and isinstance(node.value, ast.Name)
                and aliases.get(node.value.id, module) != module
            ):
                bad.append(f"{module}:{node.lineno}: {node.value.id}.{node.attr}")
    assert not bad, "private names used across modules:\n" + "\n".join(sorted(set(bad)))


def edges() -> dict[str, set[str]]:
    known = modules()
    out: dict[str, set[str]] = {m: set() for m in known}
    for module, path in known.items():
        for target, _, _ in imports_of(module, path, known):
            # a package importing its own submodules (re-exports) is not a dependency of theirs
            if target != module and not target.startswith(module + "."):
                out[module].add(target)
    return out


def test_no_import_circle():
    graph = edges()

    # a module's submodules may import each other's siblings through the package: fold each
    # top-level subpackage (tame_warp.evolve, tame_warp.classifier, ...) into one node
    def node(m: str) -> str:
        parts = m.split(".")
        if m.startswith("tame_warp.kernels"):
            return "tame_warp.kernels"
        return ".".join(parts[:2])

    folded: dict[str, set[str]] = {}
    for m, ts in graph.items():
        folded.setdefault(node(m), set()).update(node(t) for t in ts if node(t) != node(m))
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(n: str, stack: list[str]) -> bool:
        state[n] = 1
        for t in sorted(folded.get(n, ())):
            if state.get(t) == 1:
                cycle.extend(stack[stack.index(t) :] + [n, t] if t in stack else [n, t])
                return True
            if state.get(t) is None and visit(t, stack + [n]):
                return True
        state[n] = 2
        return False

    for n in sorted(folded):
        if state.get(n) is None and visit(n, []):
            break
    assert not cycle, "import circle: " + " -> ".join(cycle)


def stage_of(module: str) -> int:
    for i, names in enumerate(STAGES):
        if any(module == n or module.startswith(n + ".") for n in names):
            return i
    raise AssertionError(f"{module} has no stage in tests/test_layout.py STAGES (add it where it belongs)")


def test_no_module_imports_a_later_stage():
    bad = []
    for module, targets in edges().items():
        if module == "tame_warp":
            continue
        for t in targets:
            if t != "tame_warp" and stage_of(t) > stage_of(module):
                bad.append(f"{module} (stage {stage_of(module)}) imports {t} (stage {stage_of(t)})")
    assert not bad, "upward imports:\n" + "\n".join(sorted(bad))


def test_the_checks_see_what_they_claim(tmp_path):
    """The rules above must be able to fail: a private import and a private name reached through a
    module alias, written here, are found by the same function."""
    probe = tmp_path / "probe.py"
    probe.write_text("from .rollout import _x\nfrom . import rollout as R\nR._y\n")
    known = {
        "tame_warp": ROOT / "tame_warp" / "__init__.py",
        "tame_warp.rollout": ROOT / "tame_warp" / "rollout.py",
        "tame_warp.probe": probe,
    }
    found = list(imports_of("tame_warp.probe", probe, known))
    assert ("tame_warp.rollout", ["_x"], {}) in found
    assert any(b.get("R") == "tame_warp.rollout" for _, _, b in found)


# ---- names listed once -------------------------------------------------------------------------
RUN_FILES = {
    "config.json", "config.yaml", "generations.jsonl", "bodies.jsonl", "best.json", "best.xml", "faults.json",
    "fitness.png", "gallery.png", "checkpoint.pt", "checkpoint.prev.pt", "study.json", "evolved.json", "study.log",
    "eval.json", "settings.json", "result.json", "policy.pt", "policy.mp4", "returns.npy", "status.json",
    "failures.jsonl", "study.resolved.yaml", "results.md", "results.csv", "runs.csv", "results.png", "index.html",
}  # fmt: skip
SCENARIO_NAMES = {"2d", "3d", "reach", "push", "cheetah"}
ALGO_NAMES = {"tame", "tamr", "random", "varea", "nge", "nge_prune"}


def code_strings(tree: ast.AST):
    """(line, text) of every string constant that is not a docstring."""
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docs.add(id(first.value))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            yield node.lineno, node.value


def run_file_uses(path: Path) -> list[str]:
    """Strings that are a run file's name or a path ending in one (prose that mentions one is fine)."""
    tree = ast.parse(path.read_text())
    return [
        f"{path.name}:{line}: {text!r}" for line, text in code_strings(tree) if text.rsplit("/", 1)[-1] in RUN_FILES
    ]


def test_run_file_names_are_spelled_in_runs_only():
    bad = []
    for module, path in modules().items():
        if module != "tame_warp.runs":
            bad += run_file_uses(path)
    assert not bad, (
        "run file names outside tame_warp.runs (use RunDir / EvalDir / StudyDir / ReportDir):\n" + "\n".join(bad)
    )


def name_comparisons(path: Path, names: set[str]) -> list[str]:
    """`x == "2d"`, `x in ("reach", "push")`, `"3d" != x`: comparisons of a value with these names."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Compare):
            continue
        sides = [node.left, *node.comparators]
        for side in sides:
            values = side.elts if isinstance(side, (ast.Tuple, ast.List, ast.Set)) else [side]
            hits = [v.value for v in values if isinstance(v, ast.Constant) and v.value in names]
            if hits:
                out.append(f"{path.name}:{node.lineno}: compares with {', '.join(map(repr, hits))}")
    return out


# the places allowed to know a name: the record upgrade (what old records meant), the table of the
# paper's own numbers (its columns), the predefined bodies' own defaults
NAME_KNOWERS = {"tame_warp.scenarios", "tame_warp.table", "tame_warp.runs"}


def test_no_module_compares_a_scenario_or_algorithm_name():
    bad = []
    for module, path in modules().items():
        if module not in NAME_KNOWERS:
            bad += name_comparisons(path, SCENARIO_NAMES | ALGO_NAMES)
    assert not bad, "choose by a scenario field or a strategy method, not by name:\n" + "\n".join(bad)


def test_the_name_rules_can_fail(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(
        '"""A doc naming best.json is fine."""\nx = out / "best.json"\nif sc.name in ("reach", "push"):\n    y = "see best.json"\n'
    )
    assert run_file_uses(probe) == ["probe.py:2: 'best.json'"]
    assert name_comparisons(probe, SCENARIO_NAMES) == ["probe.py:3: compares with 'reach', 'push'"]
