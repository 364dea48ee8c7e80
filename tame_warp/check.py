"""What a body file is checked for, and the release's limb placement rule on request.

    python -m tame_warp.check my_body.json                          # what every command checks
    python -m tame_warp.check body=runs/2d-tame-s0 placement=true   # also the release's placement rule

Every command that reads a body (`evaluate`, `render`, `viewer`, `report`; from Python
`Morphology.from_dict`, `parse_body`, `load_json`) checks its **structure** (docs/morphology.md's
JSON contract: the fields and their types, a tree whose parents come before their children,
finite numbers) and, for an evolved body, its **ranges** (its scenario's extents, radii,
attachments, joint types, limits and gears); a failure is one line naming the field, exit 2.
None of them checks **where the limbs lie**. The release's placement rule (SPEC 2: a limb may
not come closer than its radius to another limb's centre line, past its first min(1.4 r, L)) is
applied when a limb is placed, by sampling and mutation, and never again: an evolved body may
break it later (a limb moved by a redrawn parent), and limbs whose centre lines touch or cross
are accepted (about a fifth of the release's 2d bodies have such a pair). `placement=true`
checks the finished body against that rule in its order-free form
(`morphology.validity.first_violation`: a pair of limbs fails only if it fails from both sides,
so a body the release's sampler drew in any node order passes) and exits 1 when it fails.
Touching centre lines are listed either way, as accepted.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

from .cli import main_guard
from .morphology.validity import first_crossing, first_violation
from .runs import PREDEFINED, load_body
from .scenarios import ConfigError
from .schema import key, parse_words, specs


@dataclass
class CheckArgs:
    body: str | None = key(
        None,
        "a body JSON (a bare morphology, best.json, a bodies.jsonl record), a run directory (its "
        "best.json), or a predefined body (cheetah, reacher); also the first bare word",
        shown="required",
        text="any",
    )
    scenario: str | None = key(None, "for a predefined body: the scenario it is used in (reacher: reach or push)")
    placement: bool = key(
        False, "also check the release's limb placement rule (SPEC 2), order-free; exit 1 if the body breaks it"
    )


KEYS = specs(CheckArgs)


def check_lines(spec: str, scenario: str | None = None, placement: bool = False) -> tuple[list[str], bool]:
    """The report `check` prints for body `spec`: (lines, whether every requested check passed).
    A body that is malformed or out of range raises (ConfigError, MorphologyError: one line)."""
    body, sc_name, label = load_body(spec, scenario)
    lines = [f"{label}: a {sc_name} body, {body.num_nodes} nodes, {body.num_joints} joints"]
    lines.append("structure: ok (the JSON contract: fields, types, parents before children, finite numbers)")
    if spec in PREDEFINED:
        lines.append("ranges: not checked (a hand-designed body, outside the evolved ranges by design)")
    else:
        lines.append(f"ranges: ok (scenario {sc_name}: extents, radii, attachments, joint types, limits, gears)")
    ok = True
    if placement:
        broken = first_violation(body)
        ok = broken is None
        lines.append("placement: ok (the release's rule, order-free)" if ok else f"placement: fails: {broken}")
    else:
        lines.append("placement: not checked (give placement=true for the release's rule)")
    touching = first_crossing(body)
    lines.append("touching centre lines: none" if touching is None else f"touching centre lines (accepted): {touching}")
    return lines, ok


def _run(words: list[str]) -> int:
    a = parse_words(CheckArgs, words, positional="body")
    if a.body is None:
        raise ConfigError("body: missing; give body=<body JSON | run directory | cheetah | reacher>")
    lines, ok = check_lines(a.body, a.scenario, a.placement)
    print("\n".join(lines))
    return 0 if ok else 1


def main(argv: Sequence[str] | None = None) -> int:
    return main_guard(_run, argv, __doc__, KEYS)


if __name__ == "__main__":
    sys.exit(main())
