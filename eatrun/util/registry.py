"""Name -> class registries with "did you mean ...?" errors (scipy ``METHODS`` style)."""

from __future__ import annotations

import difflib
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
        self._entries: dict[str, T] = {}
        self._docs: dict[str, str] = {}

    def register(self, name: str, entry: T, doc: str = "") -> T:
        if name in self._entries:
            raise ValueError(f"{self.kind} '{name}' registered twice")
        self._entries[name] = entry
        self._docs[name] = doc
        return entry

    def get(self, name: str) -> T:
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise UnknownNameError(self.kind, name, list(self._entries)) from None

    def doc(self, name: str) -> str:
        return self._docs.get(name, "")

    def names(self) -> list[str]:
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)
