"""Evaluation tasks (SPEC section 6, paper appendix C) as data: one `Task` row each, by name in
`TASKS` (the registry). A scenario names its tasks (`evaluation.tasks`, `evaluation.goal_tasks` in
its YAML).

A task is a reward kind plus its parameters; the environment's Warp kernels read them from a
table, so adding a task is adding a row here, not a new class.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels.env import KIND_GOAL, KIND_PUSH, KIND_REACH, KIND_VELOCITY, KINDS, TaskTable
from ..scenarios import ConfigError, Scenario, load_scenario
from ..scene import ARM_BASE_Z, BOX_HALF


@dataclass(frozen=True)
class Task:
    name: str
    kind: str  # velocity | reach | push | goal
    episode_length: int
    steps: int  # the paper's PPO budget (environment steps)
    direction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    clip: tuple[float, float] = (-10.0, 10.0)
    goal_lo: tuple[float, float, float] = (0.0, 0.0, 0.0)
    goal_hi: tuple[float, float, float] = (0.0, 0.0, 0.0)
    box: int = 0
    radius: float = 0.0
    bonus: float = 0.0
    terminal: bool = False


LOCO_LEN, LOCO_STEPS = 1000, 500_000
ARM_LEN = 400
GOAL_STEPS = 1_000_000


def _vel(name, d, clip=(-10.0, 10.0)):
    return Task(name, "velocity", LOCO_LEN, LOCO_STEPS, direction=d, clip=clip)


def _goal(name, x, y):
    g = (float(x), float(y), 0.0)
    return Task(name, "goal", LOCO_LEN, GOAL_STEPS, goal_lo=g, goal_hi=g, radius=0.1, bonus=1.0)


def _push(name, box, x, y):
    g = (x, y, BOX_HALF)
    return Task(name, "push", ARM_LEN, 200_000, goal_lo=g, goal_hi=g, box=box, radius=0.05, bonus=100.0, terminal=True)


_2D = [
    _vel("forward", (1.0, 0.0, 0.0)),
    _vel("backward", (-1.0, 0.0, 0.0)),
    _vel("jump", (0.0, 0.0, 1.0), (-2.0, 10.0)),
]
_3D = [
    _vel("+x", (1.0, 0.0, 0.0)),
    _vel("-x", (-1.0, 0.0, 0.0)),
    _vel("+y", (0.0, 1.0, 0.0)),
    _vel("-y", (0.0, -1.0, 0.0)),
]
_REACH = [
    Task(
        "reach",
        "reach",
        ARM_LEN,
        1_000_000,
        goal_lo=(0.5, -0.8, ARM_BASE_Z),
        goal_hi=(1.5, 0.8, ARM_BASE_Z),
        radius=0.1,
        bonus=100.0,
        terminal=True,
    )
]
_PUSH = [
    _push("box1_to_0_0.65", 0, 0.0, 0.65),
    _push("box1_to_0.9_1.4", 0, 0.9, 1.4),
    _push("box1_to_0.15_1.25", 0, 0.15, 1.25),
    _push("box2_to_0_-0.65", 1, 0.0, -0.65),
    _push("box2_to_0.9_-1.4", 1, 0.9, -1.4),
    _push("box2_to_0.15_-1.25", 1, 0.15, -1.25),
]
_GOALS_2D = [_goal(f"goal_x{x:+g}", x, 0.0) for x in (-8, -4, 4, 8)]
_GOALS_3D = [_goal(f"goal_{x:+g}_{y:+g}", x, y) for x, y in ((4, 0), (-4, 0), (0, 4), (0, -4))]

TASKS: dict[str, Task] = {t.name: t for t in _2D + _3D + _REACH + _PUSH + _GOALS_2D + _GOALS_3D}
"""Every task by name: what a scenario's `evaluation.tasks` and `evaluation.goal_tasks` may name."""


def _named(sc: Scenario, field: str) -> list[Task]:
    names = getattr(sc.evaluation, field)
    unknown = [n for n in names if n not in TASKS]
    if unknown:
        raise ConfigError(
            f"evaluation.{field}: {unknown[0]!r} (scenario {sc.name}) is not a task; known: {', '.join(TASKS)}"
        )
    return [TASKS[n] for n in names]


def paper_tasks(sc: Scenario) -> list[Task]:
    """The scenario's paper tasks (SPEC 6), in its YAML's order."""
    return _named(sc, "tasks")


def available(sc: Scenario) -> list[Task]:
    return paper_tasks(sc) + _named(sc, "goal_tasks")


def resolve(scenario: str | Scenario, names: list[str] | str | None) -> list[Task]:
    """Task names (or the groups ``paper``, the default, and ``goals``) -> Task rows."""
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    if names is None or names == "paper":
        return paper_tasks(sc)
    if isinstance(names, str):
        names = [names]
    by_name = {t.name: t for t in available(sc)}
    goals = _named(sc, "goal_tasks")
    out: list[Task] = []
    for n in names:
        n = str(n)
        if n == "paper":
            out += paper_tasks(sc)
        elif n == "goals" and goals:
            out += goals
        elif n in by_name:
            out.append(by_name[n])
        else:
            allowed = ["paper"] + (["goals"] if goals else []) + list(by_name)
            raise ConfigError(f"tasks: {n!r} is not a {sc.name} task; allowed: {', '.join(allowed)}")
    if len({t.kind for t in out}) > 1:
        raise ConfigError(f"tasks: {', '.join(t.name for t in out)} mix reward kinds; evaluate them separately")
    return out


def table(tasks: list[Task], cycle: bool = False) -> tuple[TaskTable, np.ndarray]:
    """Tasks -> (TaskTable, next-task map). cycle=False: a world keeps its task across resets;
    True: it moves to the next task at every reset (the NGE multi-task environment)."""
    f32 = np.float32
    tab = TaskTable(
        kind=np.array([KINDS[t.kind] for t in tasks], dtype=np.int32),
        direction=np.array([t.direction for t in tasks], dtype=f32),
        clip=np.array([t.clip for t in tasks], dtype=f32),
        goal_lo=np.array([t.goal_lo for t in tasks], dtype=f32),
        goal_hi=np.array([t.goal_hi for t in tasks], dtype=f32),
        box=np.array([t.box for t in tasks], dtype=np.int32),
        radius=np.array([t.radius for t in tasks], dtype=f32),
        bonus=np.array([t.bonus for t in tasks], dtype=f32),
        terminal=np.array([int(t.terminal) for t in tasks], dtype=np.int32),
    )
    n = len(tasks)
    nxt = (np.arange(n, dtype=np.int32) + 1) % n if cycle else np.arange(n, dtype=np.int32)
    return tab, nxt


__all__ = [
    "KIND_GOAL",
    "KIND_PUSH",
    "KIND_REACH",
    "KIND_VELOCITY",
    "TASKS",
    "Task",
    "available",
    "paper_tasks",
    "resolve",
    "table",
]
