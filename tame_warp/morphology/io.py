"""Bodies as JSON files (the contract of docs/morphology.md)."""

from __future__ import annotations

import json
import os

from ..atomic import atomic_write_text
from .tree import Morphology, MorphologyError


def save_json(body: Morphology, path: str | os.PathLike) -> None:
    """Write `body.to_dict()` atomically: a temporary file in the same folder, then os.replace.

    Non-finite numbers are refused (ValueError) rather than written as non-standard JSON.
    """
    atomic_write_text(path, json.dumps(body.to_dict(), indent=1, allow_nan=False) + "\n")


def load_json(path: str | os.PathLike, check: bool = False) -> Morphology:
    """Read a body file; an unreadable file, bad JSON and structural errors raise MorphologyError
    (one line naming the file or the field). `check=True` also runs
    `parse_body`'s range and validity checks against the body's own scenario."""
    try:
        with open(path) as f:
            data = json.load(f)
    except OSError as exc:
        raise MorphologyError(f"body: cannot read {path}: {exc.strerror or exc}") from None
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, too many digits
        raise MorphologyError(f"body: {path} is not JSON ({str(exc).splitlines()[0]})") from None
    if check:
        from .ranges import parse_body

        return parse_body(data)
    return Morphology.from_dict(data)
