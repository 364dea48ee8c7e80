"""The contract between the generation loop and an algorithm, and the registry of algorithms by name.

An algorithm (TAME, TAMR, Random, VarEA in `evolve.tame`; NGE-like and NGE-Pruning in
`evolve.nge`) is a `Strategy` subclass registered with ``@register("name")``. The loop
(`evolve.loop`) owns the random stream, the records, the checkpoint and the progress report;
the strategy makes the initial population, runs one generation, and holds whatever else its
checkpoint must restore (`state_dict` / `load_state_dict`, merged into the checkpoint's top level).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..config import RunConfig
from ..registry import ALGORITHMS
from ..scenarios import Scenario
from .records import TB_KEYS, Records


@dataclass
class Context:
    """What a strategy works with: the run's settings, the loop's random stream and records."""

    cfg: RunConfig
    sc: Scenario
    out: Path
    rng: np.random.Generator
    records: Records
    log: Callable[[str], Any]

    @property
    def torch_device(self) -> str:
        return "cuda" if (self.cfg.device or "").startswith("cuda") else "cpu"


class Strategy(ABC):
    """One algorithm: the initial population and one generation at a time."""

    name: ClassVar[str] = ""
    extendable: ClassVar[bool] = False
    """A finished run may be resumed with a larger `generations` and equal the longer run: true
    where a generation makes its children at its start (NGE). TAME skips its last generation's
    children, so it is not extendable."""
    reports_progress: ClassVar[bool] = True
    tb_keys: ClassVar[tuple[str, ...]] = TB_KEYS
    keys_group: ClassVar[tuple[str, type] | None] = None
    """(name, dataclass of `schema.key` fields): the algorithm's own keys, `<name>.<key>=` on the
    command (`cfg.group(name)`); subclasses share their parent's group unless they set another."""

    def __init__(self, ctx: Context):
        self.ctx = ctx

    @classmethod
    def planned_bodies(cls, cfg: RunConfig) -> tuple[int, int]:
        """(bodies, episodes kept per body) of a whole run, for its disk estimate: 2P at the
        start, then P children per generation but the last."""
        return 2 * cfg.population + max(0, cfg.generations - 1) * cfg.population, cfg.episodes

    def total_generations(self) -> int:
        return self.ctx.cfg.generations

    def begin(self) -> str | None:
        """Make the initial population (once per run, before generation 0); -> a line to log, if any."""
        return None

    def prepare(self) -> None:
        """Set-up for this process's generations (a fresh start and every resume)."""

    @abstractmethod
    def generation(self, g: int, t0: float) -> dict[str, Any]:
        """Run generation `g` (started at perf_counter `t0`); -> its generations.jsonl row."""

    def rolled_out(self) -> list[int]:
        """Ids of the bodies whose rollout episodes faults.json counts."""
        return []

    def close(self) -> None:
        """Release what `prepare` started (worker processes); the loop calls it when it ends."""

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass

    def postfix(self, row: dict[str, Any]) -> dict[str, str]:
        """The progress bar's figures after a generation."""
        return {}

    def summary(self, row: dict[str, Any]) -> str:
        """The line logged after a generation when there is no progress bar."""
        return f"gen {row['generation']}"


def register(name: str):
    """Class decorator: the strategy `algo=name` runs (`registry.ALGORITHMS` is the list)."""

    def add(cls: type[Strategy]) -> type[Strategy]:
        cls.name = name
        ALGORITHMS.register(name)(cls)
        return cls

    return add


def algorithms() -> tuple[str, ...]:
    return ALGORITHMS.names()


def strategy_class(name: str) -> type[Strategy]:
    return ALGORITHMS.get(name)


def extendable(name: str | None) -> bool:
    """Whether a finished run of algorithm `name` may be resumed with more generations."""
    cls = ALGORITHMS.members.get(name) if name is not None else None
    return cls is not None and cls.extendable


__all__ = ["ALGORITHMS", "Context", "Strategy", "algorithms", "extendable", "register", "strategy_class"]
