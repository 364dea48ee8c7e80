"""Registries: things found by name (algorithms), where the registry is the only list.

A registry is filled by its members registering themselves (`@ALGORITHMS.register("tame")`); the
built-in members live in a package named once here (`provider`), imported the first time the
registry is read, so a command that checks `algo=` before anything imported the strategies still
sees them all. Plumbing: no import of the package's stages, so every stage may read a registry.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Generic, TypeVar

from .schema import ConfigError

T = TypeVar("T")


class Registry(Generic[T]):
    """Named members of one kind, in registration order."""

    def __init__(self, key: str, provider: str):
        self.key = key  # the command key that names a member (errors name it)
        self.provider = provider  # the package whose import registers the built-in members
        self.members: dict[str, T] = {}
        self.loaded = False

    def register(self, name: str) -> Callable[[T], T]:
        """Decorator: the member `key=name` selects."""

        def add(member: T) -> T:
            if name in self.members and self.members[name] is not member:
                raise ValueError(f"{self.key}: {name!r} is registered twice")
            self.members[name] = member
            return member

        return add

    def unregister(self, name: str) -> None:
        self.members.pop(name, None)

    def load(self) -> None:
        if not self.loaded:
            self.loaded = True
            importlib.import_module(self.provider)

    def names(self) -> tuple[str, ...]:
        self.load()
        return tuple(self.members)

    def get(self, name: str) -> T:
        self.load()
        try:
            return self.members[name]
        except KeyError:
            raise ConfigError(f"{self.key}: {name!r} is not one of {', '.join(self.members)}") from None


ALGORITHMS: Registry = Registry("algo", provider="tame_warp.evolve")
"""The evolution algorithms (`evolve.strategy.Strategy` subclasses) by the `algo=` name."""

__all__ = ["ALGORITHMS", "Registry"]
