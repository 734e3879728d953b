"""Every run of a sweep put through the scenario loader before anything runs (see
:mod:`eatrun.sweeps.spec` for the pipeline).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from eatrun.errors import ScenarioError
from eatrun.scenario.sections import LoadedScenario
from eatrun.sweeps.spec import DRAW_FILE, GRID_FILE, PointSource, SweepSpec, float_text

# --------------------------------------------------------------------------- validation


@dataclass
class RunDef:
    """One validated run."""

    index: int
    method: str
    params: dict[str, Any]
    overrides: list[str]
    """Every override of this run after the base scenario's own (``--set``): point, then method."""
    scenario: Any
    """The resolved :class:`eatrun.scenario.sections.Scenario`."""
    loop_key: str | None = None
    """The scenario's sections that the loop reads, as JSON, when validation already knows them
    (see :func:`plan_tasks`)."""
    y0: Any = None
    """The initial state, when validation computed it for this run's loop (else None)."""


KEEP_VALIDATED = 20_000
"""Sweeps of at most this many runs to do validate each run once, as it is built, and integrate
their first blocks meanwhile, holding the rows until the last run is valid (with ``--keep-logs``:
validated first and kept, a few kB each); larger ones validate every run first, keeping nothing,
then each again as it is built, so memory does not grow with the number of runs
(:func:`eatrun.sweeps.execute.run_sweep`)."""


def drain(runs: list[RunDef]) -> Iterator[RunDef]:
    """The runs in order, each let go of as it is taken."""
    runs.reverse()
    while runs:
        yield runs.pop()


def _option_of(key: str | None, spec: SweepSpec) -> str:
    for a in spec.grid:
        if key and (key == a.key or key.startswith(a.key + ".") or a.key.startswith(key + ".")):
            return GRID_FILE
    for d in spec.draws:
        if key and (key == d.key or key.startswith(d.key + ".") or d.key.startswith(key + ".")):
            return DRAW_FILE
    if key == "tracking.method":
        return "<--methods>"
    return GRID_FILE if spec.grid else DRAW_FILE


def validate_runs(loaded: LoadedScenario, spec: SweepSpec, skip: Any = None) -> list[RunDef]:
    """Every run of the sweep, validated (:func:`iter_runs` as a list, for small sweeps)."""
    return list(iter_runs(loaded, spec, skip))


def iter_runs(loaded: LoadedScenario, spec: SweepSpec, skip: Any = None,
              source: PointSource | None = None) -> Iterator[RunDef]:
    """Every run of the sweep in index order, each validated by the scenario loader as it comes
    (nothing is kept; see :data:`KEEP_VALIDATED` for how a sweep uses it).

    The base text is parsed once; the first point of each method goes through the loader's
    own steps (:func:`eatrun.scenario.yamlio.apply_overrides`, :func:`eatrun.scenario.load.resolve`) with the
    base ``--set`` overrides, the point's overrides and ``tracking.method``. Later points that
    change numeric leaves only are validated from that run as a
    :class:`eatrun.scenario.load.LeafTemplate` (the same models and checks, without re-merging the
    defaults or re-building an unchanged loop: about 0.1 ms instead of 0.65 ms per run); any
    other point, and any point the template cannot vouch for, is resolved in full, which gives
    the error with its key.

    Parameters
    ----------
    loaded
        The base scenario (with its ``--set`` overrides).
    spec
        The sweep.
    skip
        Runs to leave out (already done, ``--resume``): a (n_runs,) bool array or a set of
        indices; they are still validated.
    source
        The sweep's points (built from ``spec`` if None).

    Raises
    ------
    ScenarioError
        The first invalid run: ``file`` is ``<--grid>`` or ``<--draw>`` (whichever swept the
        key at fault), ``key`` the dotted key, and the message names the run's values.
    """
    from eatrun.scenario.load import LOOP_FREE_SECTIONS, LeafTemplate, loop_key, resolve
    from eatrun.sweeps.axes import leaf_changes, point_overrides, split_component
    from eatrun.util.inputs import InputReader, provided_from
    from eatrun.scenario.yamlio import apply_overrides, load_yaml_text, parse_override

    provided = provided_from(loaded.inputs)  # the base's files as it read them, not read again

    data, locs = load_yaml_text(loaded.text, loaded.source)
    if not isinstance(data, dict):
        data = {}
    base = [parse_override(o) for o in loaded.overrides]
    cache: dict[str, Any] = {}

    def override(key: str, value: Any, text: str | None) -> Any:
        if text is None:  # a drawn float: YAML reads its repr back as the same float
            item = f"{key}={float_text(value)}"
            return (tuple(key.split(".")), float(value), item)
        item = f"{key}={text}"
        if item not in cache:
            cache[item] = parse_override(item)
        return cache[item]

    methods = [parse_override(f"tracking.method={m}") for m in spec.methods]
    templates: list[tuple[LeafTemplate, str] | None] = [None] * len(spec.methods)
    n_m = len(spec.methods)
    if isinstance(skip, np.ndarray):
        mask = skip

        def skipped(i: int) -> bool:
            return bool(mask[i])
    else:
        def skipped(i: int) -> bool:
            return skip is not None and i in skip
    components = any(split_component(k)[1] is not None for k in spec.keys)
    base_dump = loaded.scenario.model_dump(mode="json") if components else {}

    def text_of(value: Any, text: str | None) -> str:
        return float_text(value) if text is None else text

    for p, point in enumerate(source if source is not None else PointSource(spec)):
        params = {k: v for k, v, _ in point}
        if components:  # a list some of whose components are swept is set whole
            try:
                items = point_overrides(point, base_dump, GRID_FILE, text_of)
            except ScenarioError as exc:
                raise ScenarioError(exc.message, file=_option_of(exc.key, spec), key=exc.key,
                                    allowed=exc.allowed) from None
            pov = [(tuple(k.split(".")), v, item) for k, v, item in items]
            changes = leaf_changes(point)
        else:
            pov = [override(k, v, t) for k, v, t in point]
            changes = [(o[0], o[1]) for o in pov]
        loop_free = all(o[0][0] in LOOP_FREE_SECTIONS for o in pov)
        for mi, method in enumerate(spec.methods):
            index = p * n_m + mi
            tpl = templates[mi]
            s = tpl[0].variant(changes) if tpl is not None else None
            fast = s is not None
            if not fast:
                try:
                    s = resolve(apply_overrides(data, locs, [*base, *pov, methods[mi]]), locs,
                                InputReader(provided), loaded.base_dir)
                except ScenarioError as exc:
                    option = _option_of(exc.key, spec)
                    where = ", ".join(f"{k}={_show(v)}" for k, v in params.items())
                    msg = exc.message.replace("(from --set ", f"(from {option.strip('<>')} ")
                    raise ScenarioError(f"{msg} (run {index}: {where}, method {method})", file=option,
                                        key=exc.key, allowed=exc.allowed) from None
                if tpl is None:
                    tpl = templates[mi] = (LeafTemplate(s, loaded.inputs), loop_key(s))
            if skipped(index):
                continue
            known = fast and loop_free  # the template's loop, and the initial state variant computed
            yield RunDef(index, method, params, [o[2] for o in pov] + [methods[mi][2]], s,
                         tpl[1] if known else None, tpl[0].initial_state if known else None)


def _show(v: Any) -> str:
    return float_text(v) if isinstance(v, float) else str(v)
