"""The package layout: imports go one way (no cycle, lower layers never import higher ones),
function-level imports included, and no module is oversized.

The graph is built from the source (``ast``), not by importing: an edge m -> X for every
``import X`` / ``from X import name`` anywhere in m (a name that is a submodule counts as that
module), and, because importing ``a.b.c`` first imports the packages ``a.b`` and ``a``, an edge
m -> each eatrun package above X. A lazy registry entry (``REG.register(name, "eatrun.x.y:attr")``,
imported on first use by :class:`eatrun.util.registry.Registry`) is an import of ``eatrun.x.y``
too, so it obeys the same layers and makes no cycle.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "eatrun"

LAYERS = [
    ("eatrun", "eatrun.errors"),
    ("eatrun.util",),
    ("eatrun.model",),
    ("eatrun.engine",),
    ("eatrun.scenario",),
    ("eatrun.analysis",),
    ("eatrun.io",),
    ("eatrun.report",),
    ("eatrun.sweeps",),
    ("eatrun.commands",),
    ("eatrun.api",),
    ("eatrun.cli",),
]
"""Bottom to top: a module may import its own layer and the layers below it only."""

MAX_LINES = 600

ALLOWED_UP = {("eatrun", "eatrun.api")}
"""Imports up the layers that are allowed: the package root exposes the Python API by a
lazy ``__getattr__`` (PEP 562), so ``eatrun.simulate`` works while ``import eatrun`` stays light."""


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _targets(name: str, node: ast.AST, me: str) -> list[str]:
    """eatrun modules that ``node`` (an import in module ``me``) imports, with their packages."""
    found: list[str] = []
    if isinstance(node, ast.Import):
        found = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            base = me.split(".")
            if MODULES[me].name != "__init__.py":
                base = base[:-1]
            base = base[: len(base) - node.level + 1]
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        found = [mod] + [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in MODULES]
    out = []
    for m in found:
        if not m.startswith("eatrun"):
            continue
        parts = m.split(".")
        for k in range(1, len(parts) + 1):
            sub = ".".join(parts[:k])
            if sub in MODULES and sub != me and not me.startswith(sub + "."):
                out.append(sub)
    return out


_LAZY_ENTRY = re.compile(r"(eatrun(?:\.\w+)+):\w+")


def _lazy_entries(node: ast.AST) -> list[str]:
    """The modules of the ``"module:attribute"`` arguments of a ``register(...)`` call."""
    if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "register"):
        return []
    return [m[1] for a in node.args if isinstance(a, ast.Constant) and isinstance(a.value, str)
            and (m := _LAZY_ENTRY.fullmatch(a.value))]


def import_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for m, p in MODULES.items():
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                graph[m].update(_targets(m, node, m))
            for target in _lazy_entries(node):
                graph[m].update(_targets(m, ast.Import(names=[ast.alias(name=target)]), m))
    return graph


def test_lazy_registry_entries_are_edges() -> None:
    graph = import_graph()
    assert {"eatrun.model.plants.pvtol", "eatrun.model.plants.quadrotor_control"} <= graph["eatrun.model.plants"]
    assert {"eatrun.model.paths.analytic", "eatrun.model.paths.min_snap"} <= graph["eatrun.model.paths"]


def _layer(m: str) -> int:
    best, where = -1, -1
    for i, prefixes in enumerate(LAYERS):
        for pre in prefixes:
            if (m == pre or m.startswith(pre + ".")) and len(pre) > best:
                best, where = len(pre), i
    return where


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph, or None (iterative depth-first search)."""
    color = dict.fromkeys(graph, 0)
    for root in graph:
        if color[root]:
            continue
        stack = [(root, iter(sorted(graph[root])))]
        path = [root]
        color[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                color[node] = 2
                stack.pop()
                path.pop()
            elif color.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif color.get(nxt) == 0:
                color[nxt] = 1
                path.append(nxt)
                stack.append((nxt, iter(sorted(graph[nxt]))))
    return None


def test_every_module_is_in_a_layer() -> None:
    assert [m for m in MODULES if _layer(m) < 0] == []


def test_no_import_cycle() -> None:
    graph = import_graph()
    for m, t in ALLOWED_UP:  # a lazy import on first attribute use, after the package is loaded
        graph[m].discard(t)
    assert _cycle(graph) is None


def test_imports_go_down_the_layers() -> None:
    bad = [f"{m} (layer {_layer(m)}) imports {t} (layer {_layer(t)})"
           for m, ts in import_graph().items() for t in sorted(ts)
           if _layer(t) > _layer(m) and (m, t) not in ALLOWED_UP]
    assert bad == []


def test_no_oversized_module() -> None:
    sizes = {m: len(p.read_text(encoding="utf-8").splitlines()) for m, p in MODULES.items()}
    assert {m: n for m, n in sizes.items() if n > MAX_LINES} == {}


@pytest.mark.parametrize("graph, cycle", [
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c", "a"]),
    ({"a": {"b"}, "b": set(), "c": {"b"}}, None),
])
def test_the_cycle_finder_finds_cycles(graph: dict[str, set[str]], cycle: list[str] | None) -> None:
    assert _cycle(graph) == cycle


def test_a_function_level_import_and_its_packages_are_edges() -> None:
    tree = ast.parse("def f():\n    from eatrun.sweeps.spec import make_spec\n")
    node = tree.body[0].body[0]
    assert set(_targets("eatrun.report.sweep", node, "eatrun.report.sweep")) == {"eatrun.sweeps",
                                                                                 "eatrun.sweeps.spec"}
