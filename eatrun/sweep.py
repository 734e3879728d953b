"""``eatrun sweep``: one scenario over a grid of parameters or Monte Carlo draws, at scale.

A sweep is a list of *runs*: every method of ``--methods`` at every *point*, where a point is
one value of each swept key (the Cartesian product of the ``--grid`` axes, times
``--monte-carlo N`` draws of the ``--draw`` distributions). Run ``i`` is point ``i // M``
under method ``i % M`` (``M`` methods), so every method sees the same points.

Pipeline (no printing here; progress goes through a callback):

1. :func:`parse_grid` / :func:`parse_draw` read the options; :func:`draw_values` draws the
   Monte Carlo values in this process with a seeded :class:`numpy.random.Generator`
   (one PCG64 stream per ``--draw``, from ``SeedSequence(seed).spawn``), so the same seed
   gives the same draws whatever runs the blocks.
2. :func:`iter_runs` puts every run's overrides through the scenario loader (the same
   steps as :func:`eatrun.scenario.load_scenario_text`, with the base file parsed once); an
   invalid combination raises :class:`~eatrun.errors.ScenarioError` naming ``<--grid>`` or
   ``<--draw>`` and the key, before anything is written. The points come by index
   (:class:`PointSource`) and nothing is kept: the runs are validated in a first pass, and
   again as step 3 builds them.
3. Runs are built (:func:`eatrun.build.build_loop`, :func:`eatrun.compiled.kernel_spec`) in
   order and grouped by kernel structure (same ``I``, RK4 step and number of steps); each
   group is cut into blocks (:class:`CompiledBlock`) that :func:`run_task` integrates with
   :func:`eatrun.compiled.run_batch` (metrics only, numba threads over runs), by default with
   the Dormand-Prince 5(4) pair at the scenario's ``simulation.rtol`` / ``atol`` (``--scheme
   dp5``; ``--scheme rk4``: fixed-step RK4 of at most :data:`MAX_RK4_DT`).
   A run the kernels do not cover (or every run, with ``--keep-logs``) goes to the scipy engine
   in a :class:`ScipyChunk`, in a process pool.
4. Each finished block's rows are saved at once (``OUT/.partial/rows-NNNNNN.parquet``,
   :mod:`eatrun.sweeprows`), so an interruption keeps them and ``--resume`` skips them; at
   most a few tasks are in flight. At the end ``sweep.parquet`` and ``sweep.csv`` are merged
   from the blocks in run order, ``summary.md`` and ``figures/`` made from statistics read back
   one column at a time (:mod:`eatrun.sweepreport`, :mod:`eatrun.sweepstats`), ``manifest.json``
   written and ``.partial`` removed. No step holds every run, so memory does not grow with the
   size of the sweep (``benchmarks/bench_sweep_memory.py``).

With ``scheduler`` (a Dask address) the same tasks run on a ``dask.distributed`` cluster; a
block's result depends only on its arrays, so the rows are identical to a local run.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import re
import shutil
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from . import __version__
from .errors import EatrunError, OutputError, ScenarioError
from .scenario import LoadedScenario

GRID_FILE = "<--grid>"
DRAW_FILE = "<--draw>"
MC_FILE = "<--monte-carlo>"

SCHEMES = ("dp5", "rk4")
"""Schemes of the compiled engine (``--scheme``); the first is the default. See
:mod:`eatrun.compiled`: dp5 = Dormand-Prince 5(4) with error control at the scenario's
tolerances (about 16,000 evaluations for a 7.5 s PVTOL run, 7,500 of them the samples), rk4 =
classical RK4 at a fixed step (30,000)."""

MAX_RK4_DT = 1e-3
"""Largest RK4 step of the compiled engine, s: output_dt itself when it is at most this, else
the largest output_dt / k (k integer) that is."""

DEFAULT_BLOCK = 512
"""Runs per compiled block."""

FIRST_BLOCK = 16
"""Runs in the first block of each group (smaller, so the first rows come quickly)."""

PAINTER_RUNS = 2000
"""Sweeps of at least this many runs draw their figures in a process started at the outset
(:class:`eatrun.sweepreport.Painter`), so matplotlib's import and the drawing overlap the work."""

SCIPY_CHUNK = 4
"""Runs per scipy task."""

DASK_RESUBMIT = 3
"""Times a Dask task whose worker died is submitted again after the scheduler gave up on it."""

PARTIAL = ".partial"

METRIC_KEYS = ("t_end", "iae", "ise", "max_error", "final_error", "convergence_time", "V_initial", "V_final",
               "time_to_1pct_V", "final_r", "final_r_minus_t", "sigma_min", "sigma_max", "saturation_time")
"""Scalar metrics of :func:`eatrun.metrics.compute_metrics`, in its order (then
``saturation_time_by_signal.<signal>``, ``peak_inputs.<input>``, ``min_y``, ``max_T_d``,
``min_T_d``, ``nfev``, ``n_steps``)."""

TAIL_KEYS = ("min_y", "max_T_d", "min_T_d", "nfev", "n_steps")


class SweepError(EatrunError):
    """A sweep cannot run as asked (missing optional dependency, scheduler unreachable)."""


# --------------------------------------------------------------------------- options


@dataclass(frozen=True)
class GridAxis:
    """One ``--grid KEY=SPEC``: the key and its values.

    Attributes
    ----------
    key
        Dotted scenario key (``perturbations.delta``).
    values
        The values, as the loader reads them (floats for ``a:b:n``).
    texts
        The YAML text of each value, as put in the override ``KEY=TEXT``.
    spec
        The option text after ``=``.
    """

    key: str
    values: tuple[Any, ...]
    texts: tuple[str, ...]
    spec: str


@dataclass(frozen=True)
class Draw:
    """One ``--draw KEY=DIST``: ``uniform(a, b)``, ``normal(mu, sigma)`` or ``choice(v1, v2, ...)``.

    Attributes
    ----------
    key
        Dotted scenario key.
    kind
        ``uniform``, ``normal`` or ``choice``.
    args
        (a, b) / (mu, sigma) as floats, or the choice values as the loader reads them.
    texts
        For ``choice``, the YAML text of each value; empty otherwise.
    spec
        The option text after ``=``.
    """

    key: str
    kind: str
    args: tuple[Any, ...]
    texts: tuple[str, ...]
    spec: str


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep: methods, grid axes, Monte Carlo draws and their seed."""

    methods: tuple[str, ...]
    grid: tuple[GridAxis, ...] = ()
    draws: tuple[Draw, ...] = ()
    monte_carlo: int | None = None
    seed: int = 0

    @property
    def keys(self) -> tuple[str, ...]:
        """The swept keys: grid axes, then draws."""
        return tuple(a.key for a in self.grid) + tuple(d.key for d in self.draws)

    @property
    def n_points(self) -> int:
        n = math.prod(len(a.values) for a in self.grid)
        return n * (self.monte_carlo or 1)

    @property
    def n_runs(self) -> int:
        return self.n_points * len(self.methods)

    def identity(self) -> dict[str, Any]:
        """The JSON description stored with partial rows (``--resume`` must match it)."""
        return {"methods": list(self.methods), "grid": [f"{a.key}={a.spec}" for a in self.grid],
                "draws": [f"{d.key}={d.spec}" for d in self.draws], "monte_carlo": self.monte_carlo,
                "seed": self.seed if self.draws else None}


_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


def _split_key(text: str, option: str) -> tuple[str, str]:
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not spec:
        raise ScenarioError(f"expected KEY=VALUES, got {text!r}", file=option,
                            allowed="e.g. perturbations.delta=-0.3:0.3:13 or initial.error.x=-2,-1,1,2"
                            if option == GRID_FILE else "e.g. initial.error.x=uniform(-2,2)")
    if not _KEY_RE.match(key):
        raise ScenarioError(f"invalid key {key!r} in {text!r}", file=option,
                            allowed="dotted names such as initial.error.x")
    return key, spec


def _split_items(text: str) -> list[str]:
    """Split at commas outside brackets and braces (so ``[0, 16]`` stays one item)."""
    items, depth, cur = [], 0, []
    for ch in text:
        if ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        if ch == "," and depth == 0:
            items.append("".join(cur).strip())
            cur = []
        else:
            cur.append(ch)
    items.append("".join(cur).strip())
    return items


def _yaml_value(key: str, text: str, option: str) -> Any:
    from .yamlio import parse_override

    try:
        return parse_override(f"{key}={text}")[1]
    except ScenarioError as exc:
        raise ScenarioError(f"{exc.message}", file=option, key=key) from None


def _number(text: str, key: str, option: str, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ScenarioError(f"{what} {text!r} is not a number", file=option, key=key) from None
    if not math.isfinite(x):
        raise ScenarioError(f"{what} {text!r} is not finite", file=option, key=key, allowed="a finite number")
    return x


def float_text(x: float) -> str:
    """The override text of a float: the shortest text that reads back to the same double."""
    return repr(float(x))


def parse_grid(text: str) -> GridAxis:
    """Parse ``--grid KEY=SPEC``.

    Parameters
    ----------
    text
        ``KEY=a:b:n`` (n points from a to b, both included, like :func:`numpy.linspace`) or
        ``KEY=v1,v2,...`` (numbers or YAML scalars; commas inside ``[]``/``{}`` do not split).

    Returns
    -------
    GridAxis

    Raises
    ------
    ScenarioError
        ``file="<--grid>"``, naming the key, for a malformed option.
    """
    key, spec = _split_key(text, GRID_FILE)
    parts = spec.split(":")
    if len(parts) == 3 and "[" not in spec and "{" not in spec:
        a = _number(parts[0], key, GRID_FILE, "start")
        b = _number(parts[1], key, GRID_FILE, "stop")
        try:
            n = int(parts[2])
        except ValueError:
            raise ScenarioError(f"number of points {parts[2]!r} is not a whole number", file=GRID_FILE, key=key,
                                allowed="a:b:n with n >= 1 (n = 1 gives a only)") from None
        if n < 1:
            raise ScenarioError(f"number of points {n} is below 1", file=GRID_FILE, key=key,
                                allowed="a:b:n with n >= 1")
        if n > 1 and a == b:
            raise ScenarioError(f"{spec!r} repeats one value {n} times", file=GRID_FILE, key=key,
                                allowed="a:b:n with a != b")
        # linspace, then the shortest decimal within 15 significant digits (0.1, not 0.09999999999999998);
        # both ends stay exact
        values = tuple(float(f"{v:.15g}") for v in np.linspace(a, b, n))
        return GridAxis(key, values, tuple(float_text(v) for v in values), spec)
    if ":" in spec and len(parts) != 3 and "[" not in spec and "{" not in spec and "," not in spec:
        raise ScenarioError(f"{spec!r} is neither a:b:n nor a comma list", file=GRID_FILE, key=key,
                            allowed="a:b:n (n points, both ends included) or v1,v2,...")
    items = _split_items(spec)
    if any(not i for i in items):
        raise ScenarioError(f"{spec!r} has an empty value", file=GRID_FILE, key=key, allowed="v1,v2,... with no empty item")
    values = tuple(_yaml_value(key, i, GRID_FILE) for i in items)
    if len(set(map(repr, values))) != len(values):
        raise ScenarioError(f"{spec!r} lists a value twice", file=GRID_FILE, key=key)
    return GridAxis(key, values, tuple(items), spec)


_DRAW_RE = re.compile(r"^(uniform|normal|choice)\s*\((.*)\)$", re.DOTALL)


def parse_draw(text: str) -> Draw:
    """Parse ``--draw KEY=DIST``.

    Parameters
    ----------
    text
        ``KEY=uniform(a,b)`` (a < b), ``KEY=normal(mu,sigma)`` (sigma > 0) or
        ``KEY=choice(v1,v2,...)`` (numbers or YAML scalars, drawn with equal probability).

    Raises
    ------
    ScenarioError
        ``file="<--draw>"``, naming the key, for a malformed option.
    """
    key, spec = _split_key(text, DRAW_FILE)
    m = _DRAW_RE.match(spec)
    if not m:
        raise ScenarioError(f"unknown distribution {spec!r}", file=DRAW_FILE, key=key,
                            allowed="uniform(a,b), normal(mu,sigma), choice(v1,v2,...)")
    kind, inner = m.group(1), m.group(2)
    items = _split_items(inner)
    if kind == "choice":
        if any(not i for i in items):
            raise ScenarioError(f"{spec!r} has an empty value", file=DRAW_FILE, key=key,
                                allowed="choice(v1,v2,...) with at least one value")
        return Draw(key, kind, tuple(_yaml_value(key, i, DRAW_FILE) for i in items), tuple(items), spec)
    if len(items) != 2:
        raise ScenarioError(f"{kind} takes two numbers, got {spec!r}", file=DRAW_FILE, key=key,
                            allowed=f"{kind}(a,b)" if kind == "uniform" else "normal(mu,sigma)")
    a = _number(items[0], key, DRAW_FILE, "first argument")
    b = _number(items[1], key, DRAW_FILE, "second argument")
    if kind == "uniform" and not a < b:
        raise ScenarioError(f"uniform({items[0]},{items[1]}) is empty or reversed", file=DRAW_FILE, key=key,
                            allowed="uniform(a,b) with a < b")
    if kind == "normal" and not b > 0:
        raise ScenarioError(f"normal sigma {items[1]} is not > 0", file=DRAW_FILE, key=key,
                            allowed="normal(mu,sigma) with sigma > 0")
    return Draw(key, kind, (a, b), (), spec)


def make_spec(methods: Sequence[str], grid: Sequence[str] = (), draws: Sequence[str] = (),
              monte_carlo: int | None = None, seed: int | None = None) -> SweepSpec:
    """Parse the command-line options of a sweep into a :class:`SweepSpec`.

    Parameters
    ----------
    methods
        Tracking methods (already checked, see :func:`eatrun.compare.parse_methods`).
    grid, draws
        ``--grid`` and ``--draw`` option texts.
    monte_carlo
        ``--monte-carlo N`` (required with ``--draw``).
    seed
        ``--seed`` of the draws (default 0).

    Raises
    ------
    ScenarioError
        A malformed option, a key swept twice, ``--draw`` without ``--monte-carlo`` or the
        reverse.
    """
    axes = tuple(parse_grid(g) for g in grid)
    ds = tuple(parse_draw(d) for d in draws)
    seen: dict[str, str] = {}
    for key, option in [(a.key, GRID_FILE) for a in axes] + [(d.key, DRAW_FILE) for d in ds]:
        if key in seen:
            raise ScenarioError(f"swept twice (by {seen[key]} and {option})", file=option, key=key,
                                allowed="each key in one --grid or --draw")
        if key == "tracking.method":
            raise ScenarioError("the method is swept by --methods", file=option, key=key,
                                allowed="--methods tt,ndeat,sdeat")
        seen[key] = option
    if ds and monte_carlo is None:
        raise ScenarioError("--draw needs --monte-carlo N (the number of draws)", file=DRAW_FILE, key=ds[0].key)
    if monte_carlo is not None:
        if monte_carlo < 1:
            raise ScenarioError(f"{monte_carlo} draws", file=MC_FILE, allowed="an integer >= 1")
        if not ds:
            raise ScenarioError("--monte-carlo needs at least one --draw KEY=DIST", file=MC_FILE)
    if seed is not None and seed < 0:
        raise ScenarioError(f"seed {seed} is negative", file="<--seed>", allowed="an integer >= 0")
    return SweepSpec(tuple(methods), axes, ds, monte_carlo, 0 if seed is None else int(seed))


def draw_arrays(draws: Sequence[Draw], n: int, seed: int) -> dict[str, np.ndarray]:
    """The Monte Carlo draws as arrays: key -> (n,) float64 values (uniform, normal) or int64
    indices into the draw's ``args`` (choice).

    Each draw has its own stream, ``Generator(PCG64(SeedSequence(seed).spawn(len(draws))[j]))``
    for the j-th ``--draw``, and takes its ``n`` values in one call, so the values depend
    only on the seed, the order of the ``--draw`` options and ``n``. 8 bytes per draw and key.
    """
    children = np.random.SeedSequence(seed).spawn(len(draws))
    out: dict[str, np.ndarray] = {}
    for d, child in zip(draws, children):
        rng = np.random.Generator(np.random.PCG64(child))
        if d.kind == "uniform":
            out[d.key] = rng.uniform(d.args[0], d.args[1], n)
        elif d.kind == "normal":
            out[d.key] = rng.normal(d.args[0], d.args[1], n)
        else:
            out[d.key] = rng.integers(0, len(d.args), n)
    return out


def draw_values(draws: Sequence[Draw], n: int, seed: int) -> dict[str, list[tuple[Any, str | None]]]:
    """The Monte Carlo values of each draw, with their override text (:func:`draw_arrays` as lists).

    Returns
    -------
    dict
        key -> ``n`` pairs (value, text); text is None for a float (its override text is
        :func:`float_text`).
    """
    arrays = draw_arrays(draws, n, seed)
    out: dict[str, list[tuple[Any, str | None]]] = {}
    for d in draws:
        a = arrays[d.key]
        if d.kind == "choice":
            out[d.key] = [(d.args[i], d.texts[i]) for i in a.tolist()]
        else:
            out[d.key] = [(v, None) for v in a.tolist()]
    return out


class PointSource:
    """The points of a sweep by index, without a list of them (a 1,000,000-point Monte Carlo
    sweep keeps only its draws: 8 bytes per point and key).

    Point ``p`` is grid combination ``p // N`` (the last ``--grid`` varying fastest) with draw
    ``p % N`` (``N = --monte-carlo``, 1 without draws); draw k is the same at every grid point.
    """

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.grid = [list(zip(a.values, a.texts)) for a in spec.grid]
        self.sizes = [len(g) for g in self.grid]
        self.n_mc = spec.monte_carlo or 1
        self.drawn = draw_arrays(spec.draws, self.n_mc, spec.seed) if spec.draws else {}
        self.n = spec.n_points

    def point(self, p: int) -> list[tuple[str, Any, str | None]]:
        """(key, value, text) of each swept key at point ``p``; text None for a drawn float."""
        g, k = divmod(p, self.n_mc)
        combo = []
        for size in reversed(self.sizes):
            g, j = divmod(g, size)
            combo.append(j)
        combo.reverse()
        out: list[tuple[str, Any, str | None]] = [(a.key, *self.grid[i][j])
                                                  for i, (a, j) in enumerate(zip(self.spec.grid, combo))]
        for d in self.spec.draws:
            x = self.drawn[d.key][k]
            if d.kind == "choice":
                out.append((d.key, d.args[int(x)], d.texts[int(x)]))
            else:
                out.append((d.key, float(x), None))
        return out

    def params(self, p: int) -> dict[str, Any]:
        """Key -> value at point ``p``."""
        return {k: v for k, v, _ in self.point(p)}

    def __iter__(self) -> Iterator[list[tuple[str, Any, str | None]]]:
        return (self.point(p) for p in range(self.n))


def points(spec: SweepSpec) -> list[list[tuple[str, Any, str | None]]]:
    """Every point of the sweep, in run order (see :class:`PointSource`; a list, for small sweeps)."""
    return list(PointSource(spec))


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
    """The resolved :class:`eatrun.scenario.Scenario`."""
    loop_key: str | None = None
    """The scenario's sections that the loop reads, as JSON, when validation already knows them
    (see :func:`plan_tasks`)."""
    y0: Any = None
    """The initial state, when validation computed it for this run's loop (else None)."""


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
    (nothing is kept: a sweep validates all its runs in one pass, then again as it builds them).

    The base text is parsed once; the first point of each method goes through the loader's
    own steps (:func:`eatrun.yamlio.apply_overrides`, :func:`eatrun.scenario.resolve`) with the
    base ``--set`` overrides, the point's overrides and ``tracking.method``. Later points that
    change numeric leaves only are validated from that run as a
    :class:`eatrun.scenario.LeafTemplate` (the same models and checks, without re-merging the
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
    from .inputs import InputReader, provided_from
    from .scenario import LOOP_FREE_SECTIONS, LeafTemplate, loop_key, resolve
    from .yamlio import apply_overrides, load_yaml_text, parse_override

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
    for p, point in enumerate(source if source is not None else PointSource(spec)):
        pov = [override(k, v, t) for k, v, t in point]
        params = {k: v for k, v, _ in point}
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


# --------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class Naming:
    """How to name a kernel run's metric columns (per plant and saturation set-up)."""

    input_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    clipped: tuple[int, ...]
    pvtol_like: bool
    output_dt: float
    bound: float


@dataclass
class CompiledBlock:
    """Runs of one kernel structure, integrated together by :func:`eatrun.compiled.run_batch`.

    Everything :func:`run_task` needs is in these arrays, so a block gives the same numbers
    wherever it runs.
    """

    indices: np.ndarray
    """(n,) run indices."""
    Y0: np.ndarray
    """(n, n_y) initial states."""
    I: np.ndarray
    """Kernel codes (shared by the block)."""
    F: np.ndarray
    """(n, N_F) kernel parameters."""
    tol: np.ndarray
    """(n,) metrics.tolerance, m."""
    dt: float
    """RK4 step (dp5: output_dt), s."""
    n_steps: int
    sample_every: int
    naming: list[Naming]
    """Per run."""
    scheme: str = "dp5"
    """:data:`SCHEMES`."""


@dataclass
class ScipyChunk:
    """Runs for the scipy engine (one process-pool or Dask task)."""

    runs: list[tuple[int, str, str, list[str]]]
    """(run index, scenario text, source name, overrides) per run."""
    folders: list[str | None]
    """Run folder per run (``--keep-logs``), or None."""
    inputs: dict[str, Any] = field(default_factory=dict)
    """The files the base scenario read (:attr:`eatrun.scenario.LoadedScenario.inputs`), used
    instead of reading them again."""
    base_dir: str | None = None
    """The folder relative file names of the text are taken from."""


@dataclass
class TaskResult:
    """Rows of one task: per run, its index and metric columns."""

    indices: list[int]
    metrics: list[dict[str, Any]]
    engine: str
    wall_s: float


def step_grid(duration: float, output_dt: float, scheme: str) -> tuple[float, int, int]:
    """(dt, n_steps, sample_every) for :func:`eatrun.compiled.run_batch`: :func:`rk4_grid`,
    or for dp5 the output grid itself (it chooses its steps)."""
    if scheme == "rk4":
        return rk4_grid(duration, output_dt)
    return output_dt, math.floor(duration / output_dt + 1e-9), 1


def rk4_grid(duration: float, output_dt: float) -> tuple[float, int, int]:
    """(dt, n_steps, sample_every) of the compiled engine for a run.

    dt = output_dt if output_dt <= 1 ms, else output_dt / k with k the least integer making
    it <= 1 ms; samples are every k-th step, at the times of :func:`eatrun.simulate.simulate`.
    """
    n_out = math.floor(duration / output_dt + 1e-9) + 1
    k = 1 if output_dt <= MAX_RK4_DT * (1 + 1e-12) else math.ceil(output_dt / MAX_RK4_DT - 1e-9)
    return output_dt / k, (n_out - 1) * k, k


def run_task(task: CompiledBlock | ScipyChunk) -> TaskResult:
    """Run one task and return its metric columns per run (any process, any Dask worker)."""
    t0 = time.perf_counter()
    if isinstance(task, CompiledBlock):
        from . import compiled as C

        n = len(task.indices)
        M = np.zeros((n, C.N_M))
        Yout = np.zeros_like(task.Y0)
        C.run_batch(task.Y0, task.I, task.F, 0.0, task.dt, task.n_steps, task.sample_every, task.tol, M, Yout,
                    C.SCHEMES[task.scheme])
        rows = [kernel_metrics(M[k], task.naming[k], task.dt, task.scheme) for k in range(n)]
        return TaskResult(task.indices.tolist(), rows, "compiled", time.perf_counter() - t0)
    from .scenario import load_scenario_text

    rows = []
    for (index, text, source, overrides), folder in zip(task.runs, task.folders):
        loaded = load_scenario_text(text, source, overrides, inputs=task.inputs, base_dir=task.base_dir)
        if folder is not None:
            from .runs import simulate_to_folder

            # force: a folder left by an interrupted attempt at this run is replaced
            m = simulate_to_folder(loaded, Path(folder), force=True).metrics
        else:
            from .build import run
            from .metrics import compute_metrics

            m = compute_metrics(run(loaded.scenario), loaded.scenario.metrics.tolerance)
        rows.append(flatten_metrics(m))
    return TaskResult([r[0] for r in task.runs], rows, "scipy", time.perf_counter() - t0)


def _fin(x: float) -> float:
    x = float(x)
    return x if math.isfinite(x) else math.nan


def _t(x: float) -> float:
    """A time from the kernel (t0 + step dt) on the samples' 1e-12 s grid, or NaN."""
    x = float(x)
    return round(x, 12) if math.isfinite(x) else math.nan


def kernel_metrics(m: np.ndarray, naming: Naming, dt: float, scheme: str = "dp5") -> dict[str, Any]:
    """The columns of one run from its row of the kernel's metrics array (names as
    :func:`eatrun.metrics.compute_metrics`, nested ones dotted, None as NaN)."""
    from . import compiled as C

    ok = m[C.M_STATUS] == 0
    t_event = _t(m[C.M_T_EVENT])
    status = "completed" if ok else "diverged"
    if ok:
        message = f"integrated to t = {_t(m[C.M_T_END]):g} s"
    else:
        reason = int(m[C.M_REASON])
        why = {C.REASON_NONFINITE: "non-finite state",
               C.REASON_BOUND: f"a state beyond the divergence bound {naming.bound:g}",
               C.REASON_SINGULAR: "singular linearising map (|T| < thrust_min)",
               C.REASON_STEP_SMALL: "step size below 10 ulp of t",
               C.REASON_MAX_STEPS: f"{int(m[C.M_N_STEPS] + m[C.M_N_REJECTED])} steps (simulation.max_steps)",
               }.get(reason, "failed")
        if reason in (C.REASON_STEP_SMALL, C.REASON_MAX_STEPS):
            status = "solver_failed"
            message = f"solver DP5 stopped at t = {t_event:.6g} s: {why}"
        elif scheme == "rk4":
            message = f"diverged at t = {t_event:.6g} s: {why} (RK4, to one step of {dt:g} s)"
        else:
            message = f"diverged at t = {t_event:.6g} s: {why} (DP5, to one output sample of {dt:g} s)"
    n_samples = int(m[C.M_N_SAMPLES])
    sample_dt = naming.output_dt if n_samples > 1 else 0.0
    row: dict[str, Any] = {
        "status": status,
        "message": message,
        "t_event": t_event,
        "t_end": _t(m[C.M_T_END]),
        "iae": _fin(m[C.M_IAE]),
        "ise": _fin(m[C.M_ISE]),
        "max_error": _fin(m[C.M_MAX_ERR]),
        "final_error": _fin(m[C.M_FINAL_ERR]),
        "convergence_time": _t(m[C.M_CONV]),
        "V_initial": _fin(m[C.M_V0]),
        "V_final": _fin(m[C.M_VF]),
        "time_to_1pct_V": _t(m[C.M_T1PCT]),
        "final_r": _fin(m[C.M_FINAL_R]),
        "final_r_minus_t": _fin(m[C.M_FINAL_RMT]),
        "sigma_min": _fin(m[C.M_SIG_MIN]),
        "sigma_max": _fin(m[C.M_SIG_MAX]),
        "saturation_time": float(m[C.M_CLIP_ANY] * sample_dt),
    }
    for i in naming.clipped:
        row[f"saturation_time_by_signal.{naming.actuator_names[i]}"] = float(m[C.M_CLIP + i] * sample_dt)
    for i, name in enumerate(naming.input_names):
        row[f"peak_inputs.{name}"] = _fin(m[C.M_PEAK_U + i])
    if naming.pvtol_like:
        row["min_y"] = _fin(m[C.M_MIN_Y])
        row["max_T_d"] = _fin(m[C.M_MAX_TD])
        row["min_T_d"] = _fin(m[C.M_MIN_TD])
    row["nfev"] = int(m[C.M_NFEV])
    row["n_steps"] = int(m[C.M_N_STEPS])
    return row


def flatten_metrics(m: dict[str, Any]) -> dict[str, Any]:
    """A ``metrics.json`` dict as row columns: nested mappings dotted, None as NaN."""
    row: dict[str, Any] = {}
    for k, v in m.items():
        if isinstance(v, dict):
            for kk, vv in v.items():
                row[f"{k}.{kk}"] = math.nan if vv is None else vv
        elif k in ("status", "message"):
            row[k] = v
        else:
            row[k] = math.nan if v is None else v
    return row


def _naming(loop: Any, spec: Any, s: Any) -> Naming:
    return Naming(tuple(loop.plant.input_names), spec.actuator_names, spec.clipped_signals,
                  "T_d" in loop.plant.state_names, float(s.simulation.output_dt), float(s.simulation.divergence_bound))


def plan_tasks(runs: Iterable[RunDef], loaded: LoadedScenario, block: int = DEFAULT_BLOCK,
               keep_logs: Path | None = None, scheme: str = SCHEMES[0]) -> Iterator[CompiledBlock | ScipyChunk]:
    """Build every run's kernel arrays in order and yield the tasks as they fill.

    Runs are grouped by kernel structure (``I``, RK4 step, number of steps and samples);
    a group's pending runs are emitted as a :class:`CompiledBlock` when they reach
    :data:`FIRST_BLOCK` (the group's first block) or ``block`` runs, and the remainders at the
    end (in group order). Runs the
    kernels do not cover, and every run with ``keep_logs``, go in :class:`ScipyChunk` s of
    :data:`SCIPY_CHUNK`. The tasks depend only on the runs and ``block``.
    """
    from . import compiled as C
    from .build import build_loop, initial_state

    groups: dict[tuple[Any, ...], dict[str, Any]] = {}
    scipy: list[RunDef] = []

    def compiled_block(g: dict[str, Any], n: int) -> CompiledBlock:
        take = g["rows"][:n]
        del g["rows"][:n]
        return CompiledBlock(np.array([r[0] for r in take], dtype=np.int64), np.stack([r[1] for r in take]),
                             g["I"], np.stack([r[2] for r in take]), np.array([r[3] for r in take]),
                             g["dt"], g["n_steps"], g["every"], [r[4] for r in take], scheme)

    def scipy_chunk(rs: list[RunDef]) -> ScipyChunk:
        return ScipyChunk([(r.index, loaded.text, loaded.source, [*loaded.overrides, *r.overrides]) for r in rs],
                          [str(keep_logs / f"{r.index:06d}-{r.method}") if keep_logs is not None else None
                           for r in rs], loaded.inputs, loaded.base_dir)

    from .scenario import loop_key

    built: dict[str, tuple[Any, Any, Any]] = {}
    for r in runs:
        s = r.scenario
        spec = None
        if keep_logs is None and C.HAVE_NUMBA:
            # runs that differ only in initial / metrics / outputs share their loop and kernel arrays
            key = r.loop_key or loop_key(s)
            if key not in built:
                if len(built) >= 256:
                    built.clear()
                loop = build_loop(s)
                sim = s.simulation
                spec = C.kernel_spec(loop, sim.divergence_bound, sim.rtol, sim.atol, sim.max_step, sim.max_steps)
                built[key] = (loop, spec, _naming(loop, spec, s) if spec is not None else None)
            loop, spec, naming = built[key]
        if spec is None:
            scipy.append(r)
            if len(scipy) == SCIPY_CHUNK:
                yield scipy_chunk(scipy)
                scipy = []
            continue
        dt, n_steps, every = step_grid(s.simulation.duration, s.simulation.output_dt, scheme)
        key = (spec.I.tobytes(), spec.n_y, dt, n_steps, every)
        g = groups.get(key)
        if g is None:
            g = groups[key] = {"I": spec.I, "dt": dt, "n_steps": n_steps, "every": every, "rows": [], "emitted": 0}
        y0 = r.y0 if r.y0 is not None else initial_state(s, loop)
        g["rows"].append((r.index, y0, spec.F, float(s.metrics.tolerance), naming))
        want = min(FIRST_BLOCK if g["emitted"] == 0 else block, block)
        if len(g["rows"]) >= want:
            g["emitted"] += 1
            yield compiled_block(g, want)
    for g in groups.values():
        while g["rows"]:
            want = min(FIRST_BLOCK if g["emitted"] == 0 else block, block)
            g["emitted"] += 1
            yield compiled_block(g, min(want, len(g["rows"])))
    if scipy:
        yield scipy_chunk(scipy)


# --------------------------------------------------------------------------- execution


@dataclass(frozen=True)
class SweepProgress:
    """Progress of a sweep, for the callback.

    Attributes
    ----------
    done, total
        Runs finished (including those skipped by ``--resume``) and in the sweep.
    skipped
        Runs done before this invocation (``--resume``).
    elapsed_s
        Wall time of this invocation, s.
    rate
        Runs per second over this invocation.
    eta_s
        Estimated seconds left (NaN before the first block).
    final
        True for the last report.
    """

    done: int
    total: int
    skipped: int
    elapsed_s: float
    rate: float
    eta_s: float
    final: bool = False


ProgressFn = Callable[[SweepProgress], None]


def progress_printer(stream: TextIO, every_s: float = 5.0) -> ProgressFn:
    """A progress callback writing ``sweep: done/total runs (%), rate runs/s, ETA`` to ``stream``.

    On a terminal the line is rewritten in place (``\\r``); otherwise a line is written at
    most every ``every_s`` seconds, and always for the last report.
    """
    tty = stream.isatty()
    last = [-math.inf]

    def show(p: SweepProgress) -> None:
        now = time.monotonic()
        if not p.final and now - last[0] < (0.2 if tty else every_s):
            return
        last[0] = now
        eta = "-" if math.isnan(p.eta_s) else f"{p.eta_s:.0f} s"
        line = (f"sweep: {p.done}/{p.total} runs ({100 * p.done / max(p.total, 1):.1f} %), {p.rate:.0f} runs/s, "
                f"ETA {eta}" + (f", {p.skipped} resumed" if p.skipped else ""))
        stream.write(("\r" + line + ("\n" if p.final else "")) if tty else line + "\n")
        stream.flush()

    return show


@dataclass
class SweepOutcome:
    folder: Path
    n_runs: int
    status_counts: dict[str, int]
    engines: dict[str, int]
    wall_time_s: float
    resumed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)
    nothing_to_do: bool = False
    """``--resume`` of a sweep that was already complete: nothing was run or written."""


class _Executor:
    """Runs tasks locally (compiled: in this process, one block at a time in a worker thread,
    the kernel's numba threads on every core; scipy: a process pool) or on Dask.

    The worker thread lets the main thread build the next block and save the last block's rows
    while a block integrates (the kernel releases the GIL), instead of leaving a core idle.
    :attr:`limit` tasks at most are in flight (:meth:`full`), so the tasks waiting to run never
    hold more than a few blocks' arrays, whatever the size of the sweep.

    On Dask, a task whose worker died is run again: the scheduler itself reschedules the tasks
    of a lost worker, and one it gave up on (``KilledWorker``, after
    ``distributed.scheduler.allowed-failures`` deaths) is submitted again, up to
    :data:`DASK_RESUBMIT` times. A task's result depends only on its arrays, so a rerun task
    gives the same rows."""

    def __init__(self, scheduler: str | None, jobs: int) -> None:
        self.jobs = jobs if jobs > 0 else (os.cpu_count() or 1)
        self.client: Any = None
        self.pool: ProcessPoolExecutor | None = None
        self.thread: Any = None
        self.pending: set[Any] = set()
        self.tasks: dict[Any, tuple[CompiledBlock | ScipyChunk, int]] = {}
        """Dask future -> (its task, times resubmitted)."""
        self.error: BaseException | None = None
        self.ready: list[TaskResult] = []
        self.limit = max(3, 2 * self.jobs)
        if scheduler is not None:
            try:
                from dask.distributed import Client
            except ImportError:
                raise SweepError("--scheduler needs dask.distributed; install it with pip install 'eatrun[dask]'") \
                    from None
            try:
                self.client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError, ValueError) as exc:
                raise SweepError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
            try:
                threads = sum(self.client.nthreads().values())
            except Exception:  # noqa: BLE001 - a scheduler that cannot say: assume a few
                threads = 4
            self.limit = max(4, 2 * threads + 2)

    def full(self) -> bool:
        """Whether :attr:`limit` tasks are in flight (collect some before submitting more)."""
        return len(self.pending) >= self.limit

    def _dask_submit(self, task: CompiledBlock | ScipyChunk, tries: int) -> None:
        f = self.client.submit(run_task, task, pure=False)
        self.pending.add(f)
        self.tasks[f] = (task, tries)

    def submit(self, task: CompiledBlock | ScipyChunk) -> None:
        if self.client is not None:
            self._dask_submit(task, 0)
        elif isinstance(task, CompiledBlock):
            if self.thread is None:
                from concurrent.futures import ThreadPoolExecutor

                self.thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="eatrun-kernel")
            self.pending.add(self.thread.submit(run_task, task))
        elif self.jobs == 1:
            self.ready.append(run_task(task))
        else:
            if self.pool is None:  # spawn: this process runs numba threads, which a fork would copy badly
                from .interrupt import ignore_sigint

                self.pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=ignore_sigint)
            self.pending.add(self.pool.submit(run_task, task))

    def _lost_worker(self, f: Any, exc: BaseException) -> bool:
        """On Dask: ``f`` failed because its worker died; submit its task again (True) unless
        it has been resubmitted :data:`DASK_RESUBMIT` times."""
        if self.client is None or f not in self.tasks:
            return False
        try:
            from distributed import KilledWorker
        except ImportError:  # pragma: no cover - the client exists, so distributed does
            return False
        task, tries = self.tasks.pop(f)
        if not isinstance(exc, KilledWorker) or tries >= DASK_RESUBMIT:
            return False
        self._dask_submit(task, tries + 1)
        return True

    def collect(self, block: bool) -> list[TaskResult]:
        """Finished results; with ``block``, wait for at least one if any is pending."""
        out, self.ready = self.ready, []
        if self.pending and (block and not out):
            if self.client is not None:
                from dask.distributed import wait as dask_wait

                done, _ = dask_wait(list(self.pending), return_when="FIRST_COMPLETED")
            else:
                done, _ = wait(self.pending, return_when=FIRST_COMPLETED)
        else:
            done = {f for f in self.pending if f.done()}
        error: BaseException | None = None
        for f in done:
            self.pending.discard(f)
            exc = f.exception()
            if exc is None:
                out.append(f.result())
                self.tasks.pop(f, None)
            elif self._lost_worker(f, exc):
                continue
            elif error is None:
                error = exc
        if error is not None:  # the caller saves the finished results first (see raise_error)
            self.error = error
        return out

    def raise_error(self) -> None:
        """Raise the first exception a task ended with (after its siblings' rows were saved)."""
        if self.error is not None:
            error, self.error = self.error, None
            raise error

    def salvage(self) -> list[TaskResult]:
        """After :meth:`close`: the results of tasks that finished meanwhile."""
        out, self.ready = self.ready, []
        for f in list(self.pending):
            if f.done() and not f.cancelled() and f.exception() is None:
                out.append(f.result())
            self.pending.discard(f)
        return out

    def close(self, cancel: bool) -> None:
        """Shut the executors down (idempotent). The process pool is waited for, so that its
        workers and semaphores are gone before the process exits (no resource-tracker warning)."""
        if self.client is not None:
            if cancel and self.pending:
                self.client.cancel(list(self.pending))
            self.client.close()
            self.client = None
            self.pending.clear()  # Dask futures are gone with the client
            self.tasks.clear()
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=cancel)
            self.pool = None
        if self.thread is not None:  # a block already integrating finishes (under a second)
            self.thread.shutdown(wait=True, cancel_futures=cancel)
            self.thread = None


def read_partial(partial: Path) -> tuple[list[dict[str, Any]], int]:
    """Rows saved in ``OUT/.partial`` (missing values NaN) and the next file number (for tests and
    small sweeps; a sweep itself reads only their ``run`` column, :func:`eatrun.sweeprows.done_runs`)."""
    from .sweeprows import next_seq, read_blocks

    return read_blocks(partial), next_seq(partial)


def _identity(loaded: LoadedScenario, spec: SweepSpec, keep_logs: bool, scheme: str) -> dict[str, Any]:
    return {"eatrun_version": __version__, "scenario_file": loaded.source,
            "scenario_sha256": _scenario_sha256(loaded), "overrides": list(loaded.overrides),
            "keep_logs": keep_logs, "scheme": scheme, **spec.identity()}


def _scenario_sha256(loaded: LoadedScenario) -> str:
    fn = getattr(loaded, "sha256", None)
    return fn() if callable(fn) else hashlib.sha256(loaded.text.encode()).hexdigest()


def _differences(stored: dict[str, Any], identity: dict[str, Any]) -> list[str]:
    return sorted(k for k in set(stored) | set(identity) if stored.get(k) != identity.get(k))


def _complete_identity(out: Path) -> dict[str, Any] | None:
    """The identity recorded by a complete sweep in ``out`` (its manifest), or None."""
    try:
        man = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    ident = man.get("sweep_identity") if isinstance(man, dict) else None
    return ident if isinstance(ident, dict) else None


def run_sweep(loaded: LoadedScenario, spec: SweepSpec, out: Path, *, resume: bool = False, force: bool = False,
              keep_logs: bool = False, scheduler: str | None = None, jobs: int = 0, block: int = DEFAULT_BLOCK,
              progress: ProgressFn | None = None, formats: tuple[str, ...] = ("png", "svg"),
              command: list[str] | None = None, scheme: str = SCHEMES[0],
              figure_process: Any = False) -> SweepOutcome:
    """Run a sweep and write its folder.

    Memory does not grow with the number of runs: the runs are validated in one pass that keeps
    nothing, then built, integrated and saved block by block (at most a few blocks in flight),
    and the tables, summary and figures are made from the saved blocks
    (:func:`eatrun.sweepreport.write_results`).

    Parameters
    ----------
    loaded
        The base scenario (its ``--set`` overrides included).
    spec
        Methods, grid, draws and seed (:func:`make_spec`).
    out
        The sweep folder.
    resume
        Continue an interrupted sweep in ``out``: runs saved in ``out/.partial`` are skipped.
        The sweep must be the same (scenario file content, overrides, options). A complete
        sweep in ``out`` is left as it is (``SweepOutcome.nothing_to_do``).
    force
        Delete an existing ``out`` first.
    keep_logs
        Also write a full run folder per run (``out/runs/NNNNNN-method``) with the scipy
        engine; the rows then come from those runs.
    scheduler
        Address of a Dask scheduler to run the tasks on (``tcp://host:8786``), or None.
    jobs
        Processes for the scipy engine (0: one per core).
    block
        Runs per compiled block.
    progress
        Called after every finished task (and once at the start and the end).
    formats
        Figure formats.
    command
        Command line for the manifest (default: this process's).
    scheme
        Integration scheme of the compiled engine, one of :data:`SCHEMES`.
    figure_process
        True: draw the figures of a sweep of :data:`PAINTER_RUNS` runs or more in a spawned
        process started at the outset; a :class:`eatrun.sweepreport.Painter`: draw them there
        (the CLI starts one before it loads the scenario); closed when the sweep ends. Off by
        default: a spawned process re-imports the caller's main module, which a script without
        an ``if __name__ == "__main__":`` guard does not survive.

    Returns
    -------
    SweepOutcome

    Raises
    ------
    ScenarioError
        An invalid option or combination (nothing is written).
    OutputError
        ``out`` exists (without ``resume``/``force``), or holds a different sweep.
    KeyboardInterrupt
        Passed on after the finished rows are saved.
    """
    from .output import command_line, utc_now, write_json
    from .sweeprows import done_runs, key_kinds, next_seq, write_block

    wall0, cpu0 = time.perf_counter(), time.process_time()
    started = utc_now()
    if block < 1:
        raise ScenarioError(f"{block} runs per block", file="<--block>", allowed="an integer >= 1")
    if scheme not in SCHEMES:
        import difflib

        close = difflib.get_close_matches(scheme, SCHEMES, n=1)
        raise ScenarioError(f"unknown scheme '{scheme}'" + (f" (did you mean '{close[0]}'?)" if close else ""),
                            file="<--scheme>", allowed=", ".join(SCHEMES))
    out = Path(out)
    partial = out / PARTIAL
    identity = _identity(loaded, spec, keep_logs, scheme)
    total = spec.n_runs
    done = np.zeros(total, dtype=bool)
    seq = 0
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    if out.exists() and resume:
        if not (partial / "sweep.json").is_file():
            if (out / "sweep.parquet").exists():
                stored = _complete_identity(out)
                diff = _differences(stored, identity) if stored is not None else ["(no sweep_identity in manifest)"]
                if diff:
                    raise OutputError(f"{out}: holds a different, complete sweep (differs in: {', '.join(diff)}); "
                                      "choose another --out, or --force to replace it")
                return SweepOutcome(out, total, {}, {}, 0.0, total, nothing_to_do=True)
            raise OutputError(f"{out}: not an interrupted sweep (no {PARTIAL}/sweep.json); choose another --out")
        stored = json.loads((partial / "sweep.json").read_text(encoding="utf-8"))
        diff = _differences(stored, identity)
        if diff:
            raise OutputError(f"{out}: holds a different sweep (differs in: {', '.join(diff)}); "
                              "resume with the same scenario and options, or choose another --out")
        done = done_runs(partial, total)
        seq = next_seq(partial)
    elif out.exists() and any(out.iterdir()) and not force:
        raise OutputError(f"{out}: output folder exists; choose another --out, pass --resume to continue it, "
                          "or --force to replace it")
    source = PointSource(spec)
    t_val = time.perf_counter()
    everything = np.ones(total, dtype=bool)
    for _ in iter_runs(loaded, spec, skip=everything, source=source):  # raises before anything is written
        pass
    timings = {"validate": time.perf_counter() - t_val, "build": 0.0, "tasks": 0.0, "write": 0.0}
    ex = _Executor(scheduler, jobs)  # connects to the scheduler before anything is written
    from .sweepreport import Painter

    skipped = int(done.sum())
    painter = figure_process if isinstance(figure_process, Painter) else None
    if figure_process is True and total - skipped >= PAINTER_RUNS and formats:
        painter = Painter()
    kinds = key_kinds(spec)
    methods = spec.methods
    n_m = len(methods)
    ok = False
    n_done = skipped
    engines: dict[str, int] = {}
    try:
        if out.exists() and force and not resume:
            shutil.rmtree(out)
        try:
            partial.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{out}: cannot create the sweep folder: {exc.strerror}") from None
        write_json(partial / "sweep.json", identity)
        rate_t0 = time.perf_counter()

        def report(final: bool = False) -> None:
            if progress is None:
                return
            el = time.perf_counter() - rate_t0
            ran = n_done - skipped
            rate = ran / el if el > 0 else 0.0
            eta = (total - n_done) / rate if rate > 0 else (0.0 if n_done == total else math.nan)
            progress(SweepProgress(n_done, total, skipped, el, rate, eta, final))

        def save(res: TaskResult) -> None:
            nonlocal seq, n_done
            timings["tasks"] += res.wall_s
            rows = []
            for index, m in zip(res.indices, res.metrics):
                rows.append({"run": index, "method": methods[index % n_m], **source.params(index // n_m),
                             "engine": res.engine, **m})
            write_block(partial, seq, rows, kinds)
            seq += 1
            n_done += len(rows)
            engines[res.engine] = engines.get(res.engine, 0) + len(rows)
            report()

        report()
        logs_dir = out / "runs" if keep_logs else None
        if logs_dir is not None:
            logs_dir.mkdir(exist_ok=True)
        tasks = plan_tasks(iter_runs(loaded, spec, skip=done, source=source), loaded, block, logs_dir, scheme)
        while True:
            t_build = time.perf_counter()
            task = next(tasks, None)
            timings["build"] += time.perf_counter() - t_build
            if task is None:
                break
            ex.submit(task)
            for res in ex.collect(block=ex.full()):
                save(res)
            ex.raise_error()
        while ex.pending or ex.ready:
            for res in ex.collect(block=True):
                save(res)
            ex.raise_error()
        ok = True
    except BaseException:
        ex.close(cancel=True)  # lets a block already integrating finish, then keeps its rows
        for res in ex.salvage():
            save(res)
        raise
    finally:
        ex.close(cancel=not ok)
        if not ok and painter is not None:
            painter.close(cancel=True)
    t_write = time.perf_counter()
    from .sweepreport import write_results

    wall = time.perf_counter() - wall0
    info = {
        "eatrun_version": __version__,
        "command": command or command_line(),
        "scenario_file": loaded.source,
        "scenario_sha256": identity["scenario_sha256"],
        "overrides": list(loaded.overrides),
        "methods": list(spec.methods),
        "grid": [{"key": a.key, "spec": a.spec, "values": list(a.texts)} for a in spec.grid],
        "draws": [{"key": d.key, "spec": d.spec, "kind": d.kind} for d in spec.draws],
        "monte_carlo": spec.monte_carlo,
        "seed": spec.seed if spec.draws else None,
        "rng": "numpy Generator(PCG64), one stream per --draw from SeedSequence(seed).spawn(n_draws)"
        if spec.draws else None,
        "n_runs": total,
        "engine": "",
        "engine_runs": {},
        "scheme": scheme,
        "scheme_text": ("Dormand-Prince 5(4), error control at simulation.rtol / atol, samples from its dense output"
                        if scheme == "dp5" else f"classical RK4, fixed step of at most {MAX_RK4_DT:g} s"),
        "rk4_max_dt_s": MAX_RK4_DT,
        "block_runs": block,
        "scheduler": scheduler,
        "keep_logs": keep_logs,
        "resumed_rows": skipped,
        "started_utc": started,
        "wall_time_s": wall,
        "timings_s": timings,
        "sweep_identity": identity,
        **({"inputs": [f.record() for _, f in sorted(loaded.inputs.items())]} if loaded.inputs else {}),
    }
    from .output import atomic_write

    for f in loaded.inputs.values():  # the files the base scenario read, as read (OUT/inputs/<key>/<name>)
        (out / f.copy_name).parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out / f.copy_name, lambda fh, data=f.data: fh.write(data), mode="wb")
    try:
        from .sweeprows import engine_counts

        counts = engine_counts(partial)
        info["engine"], info["engine_runs"] = _engine_text(counts, scheme), counts
        stats = write_results(out, partial, spec, info, formats, painter)
    finally:
        if painter is not None:
            painter.close(cancel=False)
    timings["write"] = time.perf_counter() - t_write
    info["wall_time_s"] = time.perf_counter() - wall0
    timings["cpu_this_process"] = time.process_time() - cpu0
    write_json(out / "manifest.json", info)
    shutil.rmtree(partial, ignore_errors=True)
    report(final=True)
    return SweepOutcome(out, total, stats.status_counts, dict(sorted(stats.engines.items())), info["wall_time_s"],
                        skipped, {"timings_s": timings})


def _engine_text(engines: dict[str, int], scheme: str) -> str:
    if set(engines) == {"compiled"}:
        return "compiled (numba, " + ("Dormand-Prince 5(4) with error control)" if scheme == "dp5"
                                      else "fixed-step RK4)")
    if set(engines) == {"scipy"}:
        return "scipy (LSODA or simulation.solver; the kernels do not cover this loop, or --keep-logs)"
    return "mixed: " + ", ".join(f"{k} {v} runs" for k, v in engines.items())


__all__ = [
    "CompiledBlock",
    "Draw",
    "GridAxis",
    "RunDef",
    "ScipyChunk",
    "SweepError",
    "SweepOutcome",
    "SweepProgress",
    "SweepSpec",
    "TaskResult",
    "PointSource",
    "draw_arrays",
    "draw_values",
    "iter_runs",
    "flatten_metrics",
    "float_text",
    "kernel_metrics",
    "make_spec",
    "parse_draw",
    "parse_grid",
    "plan_tasks",
    "points",
    "progress_printer",
    "read_partial",
    "rk4_grid",
    "run_sweep",
    "run_task",
    "validate_runs",
]
