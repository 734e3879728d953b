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
2. :func:`eatrun.sweeps.validate.iter_runs` puts every run's overrides through the scenario
   loader (the same steps as :func:`eatrun.scenario.load.load_scenario_text`, with the base file
   parsed once); an invalid combination raises :class:`~eatrun.errors.ScenarioError` naming
   ``<--grid>`` or ``<--draw>`` and the key, before anything is written. The points come by
   index (:class:`PointSource`). A sweep of up to :data:`eatrun.sweeps.validate.KEEP_VALIDATED`
   runs validates them as step 3 builds them, its first blocks integrating meanwhile: their
   rows are held in memory, and the folder is created only once the last run is valid (with
   ``--keep-logs``, whose tasks write run folders, it validates them all first). A larger sweep
   keeps nothing: its runs are validated in a first pass, and again as step 3 builds them.
3. Runs are built (:func:`eatrun.scenario.build.build_loop`, :func:`eatrun.engine.compiled.spec.kernel_spec`) in
   order and grouped by kernel structure (same ``I``, RK4 step and number of steps); each
   group is cut into blocks (:class:`CompiledBlock`) that :func:`run_task` integrates with
   :func:`eatrun.engine.compiled.integrate.run_batch` (metrics only, numba threads over runs), by default with
   the Dormand-Prince 5(4) pair at the scenario's ``simulation.rtol`` / ``atol`` (``--scheme
   dp5``; ``--scheme rk4``: fixed-step RK4 of at most :data:`MAX_RK4_DT`).
   A run the kernels do not cover (or every run, with ``--keep-logs``) goes to the scipy engine
   in a :class:`ScipyChunk`, in a process pool.
4. Each finished block's rows are saved at once (``OUT/.partial/rows-NNNNNN.parquet``,
   :mod:`eatrun.report.sweep_rows`), so an interruption keeps them and ``--resume`` skips them;
   at most a few tasks are in flight. At the end ``sweep.parquet`` and ``sweep.csv`` are merged
   from the blocks in run order, ``summary.md`` and ``figures/`` made from statistics read back
   one column at a time (:mod:`eatrun.report.sweep`, :mod:`eatrun.report.sweep_stats`),
   ``manifest.json`` written and ``.partial`` removed. No step holds every run, so memory does
   not grow with the size of the sweep (``benchmarks/bench_sweep_memory.py``).

With ``scheduler`` (a Dask address) the same tasks run on a ``dask.distributed`` cluster; a
block's result depends only on its arrays, so the rows are identical to a local run.
"""

from __future__ import annotations

import math
import re
from fractions import Fraction
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from eatrun.errors import EatrunError, ScenarioError

GRID_FILE = "<--grid>"
DRAW_FILE = "<--draw>"
MC_FILE = "<--monte-carlo>"

SCHEMES = ("dp5", "rk4")
"""Schemes of the compiled engine (``--scheme``); the first is the default. See
:mod:`eatrun.engine.compiled`: dp5 = Dormand-Prince 5(4) with error control at the scenario's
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
(:class:`eatrun.report.sweep.Painter`), so matplotlib's import and the drawing overlap the work."""

SCIPY_CHUNK = 4
"""Runs per scipy task."""

DASK_RESUBMIT = 3
"""Times a Dask task whose worker died is submitted again after the scheduler gave up on it."""

PARTIAL = ".partial"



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
    metrics: tuple[str, ...] = ()
    """``--metric`` names: what the summary and the figures show (empty: the default set)."""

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


_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*(\[[0-9]+\])?$")
"""A dotted key, optionally with one list index at the end (``perturbations.wind.force[0]``: a
component of a list, swept as a number; the rest of the list stays the base scenario's)."""


def _split_key(text: str, option: str) -> tuple[str, str]:
    key, sep, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if not sep or not spec:
        raise ScenarioError(f"expected KEY=VALUES, got {text!r}", file=option,
                            allowed="e.g. perturbations.delta=-0.3:0.3:13 or initial.error.x=-2,-1,1,2"
                            if option == GRID_FILE else "e.g. initial.error.x=uniform(-2,2)")
    if not _KEY_RE.match(key):
        raise ScenarioError(f"invalid key {key!r} in {text!r}", file=option,
                            allowed="dotted names such as initial.error.x, or one list component such as "
                                    "perturbations.wind.force[0]")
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
    from eatrun.scenario.yamlio import parse_override

    try:
        return parse_override(f"{key.split('[')[0]}={text}")[1]  # (a component's value: a YAML value too)
    except ScenarioError as exc:
        raise ScenarioError(f"{exc.message}".replace(f"{key.split('[')[0]}=", f"{key}="), file=option,
                            key=key) from None


def _number(text: str, key: str, option: str, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ScenarioError(f"{what} {text!r} is not a number", file=option, key=key) from None
    if not math.isfinite(x):
        raise ScenarioError(f"{what} {text!r} is not finite", file=option, key=key, allowed="a finite number")
    return x


def _exact(text: str, value: float) -> Fraction:
    """The number ``text`` as an exact fraction (its decimal as written), else ``value``'s."""
    try:
        return Fraction(text.strip().replace("_", ""))
    except (ValueError, ZeroDivisionError):
        return Fraction(value)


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
        # exact: a + (b - a) k / (n - 1) in rational arithmetic from the decimals as written, then
        # rounded once to the nearest double (-0.1:0.2:4 gives 0.0, not 2.8e-17; 0.1, not 0.09999999999999998)
        fa, fb = _exact(parts[0], a), _exact(parts[1], b)
        values = tuple(float(fa + (fb - fa) * k / (n - 1)) if n > 1 else float(fa) for k in range(n))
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
              monte_carlo: int | None = None, seed: int | None = None, metrics: Sequence[str] = ()) -> SweepSpec:
    """Parse the command-line options of a sweep into a :class:`SweepSpec`.

    Parameters
    ----------
    methods
        Tracking methods (already checked, see :func:`eatrun.commands.compare.parse_methods`).
    grid, draws
        ``--grid`` and ``--draw`` option texts.
    monte_carlo
        ``--monte-carlo N`` (required with ``--draw``).
    seed
        ``--seed`` of the draws (default 0).
    metrics
        ``--metric`` names (:func:`eatrun.sweeps.axes.check_metric`).

    Raises
    ------
    ScenarioError
        A malformed option, a key swept twice (a list and one of its components count as the
        same key), ``--draw`` without ``--monte-carlo`` or the reverse, an unknown metric.
    """
    from eatrun.sweeps.axes import base_key, check_metric

    axes = tuple(parse_grid(g) for g in grid)
    ds = tuple(parse_draw(d) for d in draws)
    seen: dict[str, str] = {}
    for key, option in [(a.key, GRID_FILE) for a in axes] + [(d.key, DRAW_FILE) for d in ds]:
        clash = [k for k in seen if k == key or (base_key(k) == key or base_key(key) == k)]
        if clash:
            raise ScenarioError(f"swept twice (by {seen[clash[0]]} and {option})", file=option, key=key,
                                allowed="each key in one --grid or --draw (a list or its components, not both)")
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
    chosen = tuple(dict.fromkeys(check_metric(m) for m in metrics))
    return SweepSpec(tuple(methods), axes, ds, monte_carlo, 0 if seed is None else int(seed), chosen)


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
