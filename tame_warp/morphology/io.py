"""Bodies as JSON files (the contract of docs/morphology.md)."""

from __future__ import annotations

import json
import os

from ..atomic import atomic_write_text
from .tree import Morphology


def save_json(body: Morphology, path: str | os.PathLike) -> None:
    """Write `body.to_dict()` atomically: a temporary file in the same folder, then os.replace.

    Non-finite numbers are refused (ValueError) rather than written as non-standard JSON.
    """
    atomic_write_text(path, json.dumps(body.to_dict(), indent=1, allow_nan=False) + "\n")


def load_json(path: str | os.PathLike, check: bool = False) -> Morphology:
    """Read a body file; structural errors raise MorphologyError. `check=True` also runs
    `parse_body`'s range and validity checks against the body's own scenario."""
    with open(path) as f:
        data = json.load(f)
    if check:
        from .ranges import parse_body

        return parse_body(data)
    return Morphology.from_dict(data)
