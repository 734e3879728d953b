"""Name -> class registries with "did you mean ...?" errors (scipy ``METHODS`` style).

An entry may be registered as a ``"module:attribute"`` string: the module is imported on the
first :meth:`Registry.get` of that name, so a process imports only the components it uses
(a scenario's plant, controller and path), while listing the names, their docs and "did you
mean" errors import nothing.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Iterator
from typing import Generic, TypeVar

T = TypeVar("T")


class UnknownNameError(KeyError):
    """An unknown registry name; ``str()`` says what is allowed and suggests a close match."""

    def __init__(self, kind: str, name: str, allowed: list[str]) -> None:
        self.kind = kind
        self.name = name
        self.allowed = allowed
        close = difflib.get_close_matches(str(name), allowed, n=1, cutoff=0.5)
        self.suggestion = close[0] if close else None
        super().__init__(self.message)

    @property
    def message(self) -> str:
        hint = f" (did you mean '{self.suggestion}'?)" if self.suggestion else ""
        return f"unknown {self.kind} '{self.name}'{hint}"

    @property
    def allowed_text(self) -> str:
        return "one of: " + ", ".join(self.allowed)

    def __str__(self) -> str:
        return f"{self.message}; allowed: {self.allowed_text}"


class Registry(Generic[T]):
    """An ordered mapping of names to entries, with helpful lookup errors.

    Parameters
    ----------
    kind
        What the entries are (``"plant"``, ``"tracking method"``), used in messages.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, T | str] = {}
        self._docs: dict[str, str] = {}

    def register(self, name: str, entry: T | str, doc: str = "") -> T | str:
        """Register ``entry`` under ``name``; a ``"module:attribute"`` string is a lazy entry,
        imported by the first :meth:`get` of ``name``."""
        if name in self._entries:
            raise ValueError(f"{self.kind} '{name}' registered twice")
        if isinstance(entry, str) and (entry.count(":") != 1 or not all(entry.split(":"))):
            raise ValueError(f"{self.kind} '{name}': a lazy entry is 'module:attribute', not {entry!r}")
        self._entries[name] = entry
        self._docs[name] = doc
        return entry

    def get(self, name: str) -> T:
        try:
            entry = self._entries[name]
        except (KeyError, TypeError):
            raise UnknownNameError(self.kind, name, list(self._entries)) from None
        if isinstance(entry, str):
            module, attr = entry.split(":")
            entry = getattr(importlib.import_module(module), attr)
            self._entries[name] = entry
        return entry

    def is_loaded(self, name: str) -> bool:
        """Whether the entry of ``name`` is registered and imported (not a pending lazy one)."""
        return name in self._entries and not isinstance(self._entries[name], str)

    def lazy_targets(self) -> dict[str, str]:
        """Name -> ``"module:attribute"`` of each lazy entry not imported yet."""
        return {n: e for n, e in self._entries.items() if isinstance(e, str)}

    def doc(self, name: str) -> str:
        return self._docs.get(name, "")

    def names(self) -> list[str]:
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)
