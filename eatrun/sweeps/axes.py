"""Swept keys beyond plain leaves: list components, the metrics a sweep shows, and keys a method
does not read.

- A key may name one component of a list, ``perturbations.wind.force[0]``: it is swept as a
  number (its own numeric column), and each run sets the whole list, the other components being
  the base scenario's (:func:`point_overrides`; several components of one list combine).
- ``--metric NAME`` chooses what the summary and the figures show (:func:`check_metric`).
- A rate-law key that a method does not read (``tracking.a_rt`` under NDEAT) has no effect on its
  runs: such a method is run once per value of the other keys, and its rows for the other values
  repeat that run, marked by ``same_as`` (:func:`inert_keys`, :class:`Copies`).
"""

from __future__ import annotations

import difflib
import json
import math
import re
from collections.abc import Iterator, Sequence
from typing import Any

from eatrun.errors import ScenarioError

_COMPONENT = re.compile(r"^(.*)\[([0-9]+)\]$")


def split_component(key: str) -> tuple[str, int | None]:
    """``("perturbations.wind.force", 0)`` for ``perturbations.wind.force[0]``; (key, None) otherwise."""
    m = _COMPONENT.match(key)
    return (m.group(1), int(m.group(2))) if m else (key, None)


def base_key(key: str) -> str:
    """The dotted key without a component index."""
    return split_component(key)[0]


def key_path(key: str) -> tuple[str | int, ...]:
    """The key as a path for :class:`eatrun.scenario.load.LeafTemplate`: dotted parts, then the index."""
    name, index = split_component(key)
    return (*name.split("."), *(() if index is None else (index,)))


def _at(dump: Any, dotted: str) -> Any:
    node = dump
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def point_overrides(point: Sequence[tuple[str, Any, str | None]], base_dump: dict[str, Any], option: str,
                    text_of: Any) -> list[tuple[str, Any, str]]:
    """The (dotted key, value, ``KEY=TEXT`` item) overrides of a point: one per plain key, and one
    whole list per list some of whose components are swept.

    Parameters
    ----------
    point
        (key, value, text) per swept key (text None for a drawn float).
    base_dump
        The base scenario resolved, as JSON data (the lists whose components are kept).
    option
        ``<--grid>`` or ``<--draw>``, for the error.
    text_of
        value, text -> the override text of a plain value.

    Raises
    ------
    ScenarioError
        A component of a key whose base value is no list (null, say), or past its end.
    """
    out: list[tuple[str, Any, str]] = []
    lists: dict[str, list[Any]] = {}
    for key, value, text in point:
        name, index = split_component(key)
        if index is None:
            out.append((key, value, f"{key}={text_of(value, text)}"))
            continue
        if name not in lists:
            base = _at(base_dump, name)
            if not isinstance(base, list):
                raise ScenarioError(f"the base scenario has no list at {name} (it is {json.dumps(base)}); set the "
                                    f"whole list first (--set '{name}=[...]')", file=option, key=key,
                                    allowed="a component of a key whose value is a list")
            lists[name] = list(base)
        if index >= len(lists[name]):
            raise ScenarioError(f"index {index} is past the end of {name} ({len(lists[name])} items)", file=option,
                                key=key, allowed=f"an index below {len(lists[name])}")
        lists[name][index] = value
    for name, items in lists.items():
        out.append((name, items, f"{name}={json.dumps(items)}"))
    return out


def leaf_changes(point: Sequence[tuple[str, Any, str | None]]) -> list[tuple[tuple[Any, ...], Any]]:
    """(key path, value) of each swept key, components with their index (for the fast validation)."""
    return [(key_path(key), value) for key, value, _ in point]


# --------------------------------------------------------------------------- metrics

DEFAULT_METRICS = ("convergence_time", "saturation_time", "iae", "min_y")
"""What the summary shows without ``--metric`` (the figures: success and the first three)."""

_DOTTED = ("saturation_time_by_signal.", "peak_inputs.")


def known_metrics() -> tuple[str, ...]:
    from eatrun.report.sweep import METRIC_KEYS, TAIL_KEYS

    return tuple(METRIC_KEYS) + tuple(TAIL_KEYS)


def check_metric(name: str) -> str:
    """A ``--metric`` name: a scalar metric of the rows (``iae``, ``path_rms``, ``max_T_d``, ...)
    or a per-signal one (``saturation_time_by_signal.T_d``, ``peak_inputs.u1``).

    Raises
    ------
    ScenarioError
        ``file="<--metric>"``, with the closest name.
    """
    name = name.strip()
    known = known_metrics()
    if name in known or (name.startswith(_DOTTED) and name.split(".", 1)[1]):
        return name
    close = difflib.get_close_matches(name, known, n=1)
    raise ScenarioError(f"unknown metric {name!r}" + (f" (did you mean {close[0]!r}?)" if close else ""),
                        file="<--metric>", allowed="a metric of the rows: " + ", ".join(known)
                        + ", or saturation_time_by_signal.<signal>, peak_inputs.<input>")


# --------------------------------------------------------------------------- inert keys

RATE_KEYS = ("k_sigma", "a_rt", "k_pf", "pf_window", "pf_metric")
"""The ``tracking`` keys of the rate laws."""

READS = {"tt": frozenset(), "ndeat": frozenset({"k_sigma"}), "sdeat": frozenset({"k_sigma", "a_rt"}),
         "pf": frozenset({"k_pf", "pf_window", "pf_metric"})}
"""The rate keys each method's rate law reads (both forms: Section 1's NDEAT reads K_r = k_sigma,
its SDEAT K_rt = k_sigma and A_rt); a method not listed is taken to read them all."""


def inert_keys(method: str, keys: Sequence[str]) -> set[str]:
    """The swept keys that method ``method`` does not read: ``tracking.<rate key>`` outside its
    rate law (:data:`READS`: ``tracking.a_rt`` under TT, NDEAT and PF)."""
    used = READS.get(method, frozenset(RATE_KEYS))
    out = set()
    for key in keys:
        parts = key.split(".")
        if len(parts) == 2 and parts[0] == "tracking" and parts[1] in RATE_KEYS and parts[1] not in used:
            out.add(key)
    return out


class Copies:
    """Which runs repeat another (a method's runs that differ only in keys it does not read).

    Parameters
    ----------
    spec
        The :class:`eatrun.sweeps.spec.SweepSpec`.
    inert
        Per method (in ``spec.methods`` order), its inert swept keys.

    Notes
    -----
    A run's *canonical* run has every inert grid axis at its first value (and, when every
    ``--draw`` is inert, the first draw); only canonical runs are simulated, and
    :meth:`copies_of` lists the runs that repeat one.
    """

    def __init__(self, spec: Any, inert: Sequence[set[str]]) -> None:
        self.M = len(spec.methods)
        self.sizes = [len(a.values) for a in spec.grid]
        self.n_mc = spec.monte_carlo or 1
        self.axes = [[i for i, a in enumerate(spec.grid) if a.key in keys] for keys in inert]
        self.draws = [bool(spec.draws) and all(d.key in keys for d in spec.draws) for keys in inert]
        self.any = any(self.axes[m] or self.draws[m] for m in range(self.M))

    def _digits(self, p: int) -> tuple[list[int], int]:
        g, k = divmod(p, self.n_mc)
        combo = []
        for size in reversed(self.sizes):
            g, j = divmod(g, size)
            combo.append(j)
        return combo[::-1], k

    def _index(self, combo: Sequence[int], k: int) -> int:
        g = 0
        for j, size in zip(combo, self.sizes):
            g = g * size + j
        return g * self.n_mc + k

    def canonical(self, run: int) -> int:
        """The run whose result ``run`` repeats (itself for a run that is simulated)."""
        p, m = divmod(run, self.M)
        if not (self.axes[m] or self.draws[m]):
            return run
        combo, k = self._digits(p)
        for i in self.axes[m]:
            combo[i] = 0
        return self._index(combo, 0 if self.draws[m] else k) * self.M + m

    def copies_of(self, run: int) -> Iterator[int]:
        """The runs (other than ``run``) that repeat the canonical run ``run``."""
        p, m = divmod(run, self.M)
        axes = self.axes[m]
        if not (axes or self.draws[m]):
            return
        combo, k = self._digits(p)
        ks = range(self.n_mc) if self.draws[m] else (k,)
        counts = [self.sizes[i] for i in axes]
        for flat in range(math.prod(counts) if counts else 1):
            c = list(combo)
            rest = flat
            for i, n in zip(reversed(axes), reversed(counts)):
                rest, c[i] = divmod(rest, n)
            for kk in ks:
                other = self._index(c, kk) * self.M + m
                if other != run:
                    yield other


__all__ = ["Copies", "DEFAULT_METRICS", "RATE_KEYS", "READS", "base_key", "check_metric", "inert_keys", "key_path",
           "known_metrics", "leaf_changes", "point_overrides", "split_component"]
