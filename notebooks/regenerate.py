"""Execute a notebook top to bottom and save it with its outputs (text and pictures), in place.

    python notebooks/regenerate.py                         # notebooks/batched_rollouts.ipynb
    python notebooks/regenerate.py notebooks/other.ipynb

The committed notebook carries the outputs of the last such run, so it reads on GitHub without
being run; tests/test_viewing.py executes it again (slow tests) and checks the committed outputs.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent


def regenerate(path: Path, timeout: int = 900) -> int:
    """Run `path` in a fresh python3 kernel (working directory: its folder); write it back. -> images."""
    nb = nbformat.read(path, as_version=4)
    NotebookClient(
        nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    for cell in nb.cells:  # the run's own timing noise (execution counts restart at 1 anyway)
        cell.get("metadata", {}).pop("execution", None)
    nbformat.write(nb, path)
    return sum(
        "image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )


def main(argv: list[str]) -> int:
    paths = [Path(a) for a in argv] or [HERE / "batched_rollouts.ipynb"]
    for p in paths:
        if not p.is_file():
            print(f"error: notebook: {p} is not a file", file=sys.stderr)
            return 2
        t0 = time.perf_counter()
        images = regenerate(p)
        print(f"wrote {p}: {images} pictures, {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
