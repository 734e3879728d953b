"""Property-based fuzzing of the scenario loader (issue 8): random mutations of the shipped
scenarios either load into a valid :class:`~eatrun.scenario.sections.Scenario` that then runs (a 0.05 s
simulation returns a :class:`~eatrun.engine.simulate.SimulationResult` with a status, its metrics and
columns are computed and its metrics serialise as strict JSON) or raise
:class:`~eatrun.errors.ScenarioError`; never any other exception.

Three kinds of mutation: of the loaded document (keys deleted, inserted, values replaced by
random YAML scalars, lists and mappings, types swapped), of ``--set`` overrides, and of the file's
bytes. CI runs a bounded, derandomised number of examples; ``benchmarks/fuzz_long.py`` runs
many more with the same strategies and prints the counts.
"""

from __future__ import annotations

import copy
import json
import math
import signal
import tempfile
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eatrun.analysis.metrics import compute_metrics
from eatrun.engine.simulate import SimulationResult
from eatrun.errors import ScenarioError
from eatrun.io.timeseries import columns
from eatrun.scenario.build import run
from eatrun.scenario.jsonschema import scenario_json_schema
from eatrun.scenario.load import load_scenario, load_scenario_text
from eatrun.scenario.sections import LoadedScenario
from eatrun.scenario.yamlio import load_yaml_text

ROOT = Path(__file__).resolve().parents[2]
SHIPPED: dict[str, str] = {p.name: p.read_text(encoding="utf-8") for p in sorted((ROOT / "scenarios").glob("*.yaml"))}
STATUSES = {"completed", "diverged", "solver_failed", "projection_undefined"}
SHORT = 0.05
"""Simulated time of each run that loads, s."""
RUN_BUDGET = 20.0
"""Wall time allowed for one example (load and run), s: a hang is a finding too."""
COUNTS: Counter[str] = Counter()
"""Outcomes of every example in this process (read by benchmarks/fuzz_long.py)."""


def _schema_keys() -> list[str]:
    keys: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            keys.update(k for k in node.get("properties", {}) if isinstance(k, str))
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(scenario_json_schema())
    return sorted(keys)


KNOWN_KEYS = _schema_keys()
WORDS = ["tt", "ndeat", "sdeat", "pvtol", "integrator", "unicycle", "sine", "circle", "line", "arc", "lemniscate",
         "corner", "waypoints", "flat_linear", "proportional", "morin_samson", "LSODA", "RK45", "Radau", "BDF",
         "hover", "reference", "section1", "lyapunov", "T_d", "u1", "u2", "x", "yes", "no", "~", "1e-3", ".nan", "",
         "ccw", "cw", "python", "compiled", "auto"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-3, 3), st.integers(-10**6, 10**6), st.integers(),
    st.floats(-10, 10), st.floats(allow_nan=True, allow_infinity=True), st.floats(min_value=1e-12, max_value=1e12),
    st.sampled_from(WORDS), st.text(max_size=10),
)
keys = st.one_of(st.sampled_from(KNOWN_KEYS), st.text(min_size=1, max_size=8))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=3),
                      max_leaves=8)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every key path in a loaded document (mapping keys and list indices)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _containers(node: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Key paths of every mapping in a document (the root is ``()``)."""
    if isinstance(node, dict):
        yield prefix
    if isinstance(node, dict | list):
        for k, v in (node.items() if isinstance(node, dict) else enumerate(node)):
            yield from _containers(v, (*prefix, k))


def _get(doc: Any, path: tuple[Any, ...]) -> Any:
    for part in path:
        doc = doc[part]
    return doc


@st.composite
def nearby(draw: st.DrawFn, value: Any) -> Any:
    """A value of the same kind as ``value``, often still valid: a number scaled, negated, made
    tiny or huge; a boolean flipped; a name from :data:`WORDS`; a list with one entry changed."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        factor = draw(st.sampled_from([0.0, -1.0, 0.5, 2.0, 10.0, 1e-6, 1e3, 1e6, 1e12, 1e-12]))
        new = value * factor if value else draw(st.sampled_from([1e-9, 1.0, -1.0, 1e9]))
        return int(new) if isinstance(value, int) and abs(new) < 2**63 else new
    if isinstance(value, str):
        return draw(st.sampled_from(WORDS))
    if isinstance(value, list) and value:
        i = draw(st.integers(0, len(value) - 1))
        return [draw(nearby(v)) if j == i else v for j, v in enumerate(value)]
    return draw(values)


def _swap(value: Any, how: int) -> Any:
    """One type swap of a value: to text, into a list, into a mapping, to its truth, or to null."""
    return [str(value), [value], {"value": value}, bool(value), None,
            float(value) if isinstance(value, int | bool) else value][how]


@st.composite
def document_mutation(draw: st.DrawFn) -> tuple[str, str]:
    """(scenario name, YAML text) of a shipped scenario after 1-4 structural mutations."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    doc, _ = load_yaml_text(SHIPPED[name], name)
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["delete", "insert", "replace", "swap", "nearby", "nearby", "nearby"]))
        paths = list(_paths(doc))
        if op == "insert" or not paths:
            where = draw(st.sampled_from(list(_containers(doc)) or [()]))
            target = _get(doc, where) if where else doc
            if isinstance(target, dict):
                target[draw(keys)] = draw(values)
            continue
        path = draw(st.sampled_from(paths))
        parent = _get(doc, path[:-1])
        if op == "delete":
            del parent[path[-1]]
        elif op == "replace":
            parent[path[-1]] = draw(values)
        elif op == "nearby":
            parent[path[-1]] = draw(nearby(parent[path[-1]]))
        else:
            parent[path[-1]] = _swap(parent[path[-1]], draw(st.integers(0, 5)))
    return name, yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)


@st.composite
def override_mutation(draw: st.DrawFn) -> tuple[str, list[str]]:
    """(scenario name, ``--set`` items): 1-3 overrides of known dotted keys with random YAML."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    doc, _ = load_yaml_text(SHIPPED[name], name)
    known = {p: _get(doc, p) for p in _paths(doc) if all(isinstance(k, str) for k in p)}
    leaves = sorted(p for p, v in known.items() if not isinstance(v, dict))
    items = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["nearby"] * 6 + ["random", "section", "any_key", "text"]))
        path = draw(st.sampled_from(sorted(known) if kind == "section" else leaves))
        key = draw(st.sampled_from(KNOWN_KEYS)) if kind == "any_key" else ".".join(path)
        value = draw(nearby(known[path]) if kind == "nearby" else values)
        text = yaml.safe_dump(value, default_flow_style=True, width=10**6).strip()
        if text.endswith("..."):
            text = text[:-3].strip()
        items.append(f"{key}={draw(st.text(max_size=6)) if kind == 'text' else text}")
    return name, items


BYTES = [b"\t", b":", b": ", b"-", b"[", b"]", b"{", b"}", b"&a", b"*a", b"!!", b"#", b"'", b'"', b"\n", b" ",
         b"\x00", b"\xff", b"\xe9", b"\xc3", b"---\n", b"<<: ", b"?", b"|", b">", b"%", b"@", b"`", b"\r", b"\xef\xbb\xbf"]


@st.composite
def byte_mutation(draw: st.DrawFn) -> tuple[str, bytes]:
    """(scenario name, file bytes) after 1-6 byte-level insertions, deletions or replacements."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    data = bytearray(SHIPPED[name].encode())
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, len(data)))
        op = draw(st.sampled_from(["insert", "delete", "replace", "duplicate_line", "random"]))
        if op == "insert":
            data[i:i] = draw(st.sampled_from(BYTES))
        elif op == "delete":
            data[i:i + draw(st.integers(1, 8))] = b""
        elif op == "replace":
            data[i:i + 1] = draw(st.sampled_from(BYTES))
        elif op == "duplicate_line":
            start = data.rfind(b"\n", 0, i) + 1
            end = data.find(b"\n", i)
            end = len(data) if end < 0 else end + 1
            data[end:end] = data[start:end]
        else:
            data[i:i] = draw(st.binary(min_size=1, max_size=4))
    return name, bytes(data)


class Budget(Exception):
    """An example took longer than :data:`RUN_BUDGET`."""


@contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    def alarm(signum: int, frame: Any) -> None:
        raise Budget(f"example took more than {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def check_outcome(load: Callable[[], LoadedScenario]) -> str:
    """Load; if valid, run it for :data:`SHORT` s and post-process. Returns the outcome's name.

    Raises anything other than :class:`ScenarioError` (from loading) that happens.
    """
    with _time_limit(RUN_BUDGET):
        try:
            loaded = load()
        except ScenarioError as exc:
            assert str(exc) and "\n" not in exc.message, exc
            COUNTS["rejected"] += 1
            return "rejected"
        s = loaded.scenario
        sim = s.simulation.model_copy(update={"duration": SHORT, "output_dt": min(s.simulation.output_dt, SHORT)})
        res = run(s.model_copy(update={"simulation": sim}))
        assert isinstance(res, SimulationResult) and res.status in STATUSES, res.status
        assert res.status == "completed" or res.t_event is not None
        metrics = compute_metrics(res, s.metrics.tolerance)
        json.dumps(metrics, allow_nan=False)
        cols = columns(res)
        assert all(len(c) == len(res.t) for c in cols.values())
        assert math.isfinite(res.t[-1])
        loaded.resolved_yaml()
    COUNTS[f"ran:{res.status}"] += 1
    return f"ran:{res.status}"


FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


def check_document(case: tuple[str, str]) -> str:
    """:func:`check_outcome` of a :func:`document_mutation`."""
    name, text = case
    return check_outcome(lambda: load_scenario_text(text, name))


def check_override(case: tuple[str, list[str]]) -> str:
    """:func:`check_outcome` of an :func:`override_mutation`."""
    name, items = case
    return check_outcome(lambda: load_scenario_text(SHIPPED[name], name, items))


def check_bytes(case: tuple[str, bytes]) -> str:
    """:func:`check_outcome` of a :func:`byte_mutation`, loaded from a file."""
    name, data = case
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / name
        path.write_bytes(data)
        return check_outcome(lambda: load_scenario(path))


@FUZZ
@given(document_mutation())
def test_document_mutations_load_or_raise_scenario_error(case: tuple[str, str]) -> None:
    check_document(case)


@FUZZ
@given(override_mutation())
def test_override_mutations_load_or_raise_scenario_error(case: tuple[str, list[str]]) -> None:
    check_override(case)


@FUZZ
@given(byte_mutation())
def test_byte_mutations_load_or_raise_scenario_error(case: tuple[str, bytes]) -> None:
    check_bytes(case)


def test_every_shipped_scenario_runs_short() -> None:
    for case in SHIPPED.items():
        assert check_document(case).startswith("ran:"), case[0]
