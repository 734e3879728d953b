"""The ``eatrun`` command line. It parses, delegates, and maps outcomes to exit codes:
0 completed, 2 invalid input (nothing written), 3 a run did not complete (folder written).
Errors are caught here and nowhere else.
"""

from __future__ import annotations

import sys
import time
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from eatrun.errors import EatrunError, ScenarioErrors

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="eatrun: tracking-rate regulation experiments (TT, NDEAT, SDEAT).")

EXIT_INVALID = 2
EXIT_INCOMPLETE = 3

SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="Override KEY=VALUE (VALUE is YAML); repeatable.")]  # noqa: UP045


def _error_lines(exc: Exception) -> str:
    """``error: ...`` once per error (a file's several scenario errors each on its own line)."""
    lines = exc.lines() if isinstance(exc, ScenarioErrors) else [str(exc)]
    return "\n".join(f"error: {line}" for line in lines)


def _fail(exc: Exception) -> None:
    typer.echo(_error_lines(exc), err=True)
    raise typer.Exit(EXIT_INVALID)


class _Bar:
    """A :class:`eatrun.util.progress.Progress` on stderr, made at the first report of a total."""

    def __init__(self, label: str, unit: str) -> None:
        self.label, self.unit = label, unit
        self.progress: Any = None
        self.started = time.monotonic()

    def update(self, done: int, total: int, note: str = "") -> None:
        if self.progress is None:
            from eatrun.util.progress import Progress

            self.progress = Progress(self.label, total, self.unit, started=self.started)
        self.progress.advance(done - self.progress.done, note)

    def close(self) -> None:
        if self.progress is not None:
            self.progress.close()


_NO_SCENARIO_COMMANDS = frozenset({"export", "inspect"})
"""Commands that read no scenario: they load no plugin (and so stay light) unless ``--plugin`` is given."""


@app.callback()
def _main(
    ctx: typer.Context,
    plugin: Annotated[Optional[list[str]], typer.Option(  # noqa: UP045
        "--plugin", help="Load a plugin (a .py file or a module name) that registers plants, controllers, paths "
                         "or tracking methods; repeatable. Installed plugins (entry points 'eatrun.plugins') "
                         "load by themselves.")] = None,
) -> None:
    """eatrun: tracking-rate regulation experiments (TT, NDEAT, SDEAT)."""
    if not plugin and ctx.invoked_subcommand in _NO_SCENARIO_COMMANDS:
        return
    from eatrun.model.plugins import load_plugins

    try:
        load_plugins(plugin or [])
    except EatrunError as exc:
        _fail(exc)


@app.command()
def simulate(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file; with --rerun, a log.mcap or a run folder.")],
    set_: SetOpt = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="Run folder (default results/runs/<name>/<method>-<UTC>).")] = None,  # noqa: UP045
    force: Annotated[bool, typer.Option("--force", help="Replace an existing run folder.")] = False,
    no_mcap: Annotated[bool, typer.Option("--no-mcap", help="Do not write log.mcap.")] = False,
    rerun: Annotated[bool, typer.Option("--rerun", help="Replay the resolved scenario stored in a log.mcap or a run "
                                                       "folder (--set still applies).")] = False,
    plot: Annotated[bool, typer.Option("--plot", help="Also write the run's figures and report.md.")] = False,
    fmt: Annotated[str, typer.Option("--format", help="With --plot: vector figure format besides PNG, svg or "
                                                      "pdf.")] = "svg",
) -> None:
    """Run one scenario and write its run folder."""
    from eatrun import api

    try:
        formats = ("png", _vector(fmt)) if plot else ()
        loaded = api.load_scenario(scenario, set_ or [], rerun=rerun)
        rerun_of = loaded.provenance.get("rerun_of", {})
        for used in rerun_of.get("embedded_inputs", []):
            typer.echo(f"rerun: {used['key']} from the embedded copy {used['from']} (sha256 {used['sha256'][:12]}...), "
                       f"not from {used['path']}", err=True)
        for c in rerun_of.get("plugins_changed", []):
            typer.echo(f"rerun: {c['component']} '{c['type']}' from {c['plugin']}, whose SHA-256 is now "
                       f"{c['sha256'][:12]}..., not the run's {c['recorded_sha256'][:12]}...", err=True)
        run = api.simulate(loaded, out=out if out is not None else api.default_out(loaded, "simulate"), force=force,
                           mcap=False if no_mcap else None, figures=formats, record={})
    except EatrunError as exc:
        _fail(exc)
        return
    m = run.metrics
    conv = "never" if m["convergence_time"] is None else f"{m['convergence_time']:.4g} s"
    iae = "n/a" if m["iae"] is None else f"{m['iae']:.4g} m s"
    rmt = "n/a" if m["final_r_minus_t"] is None else f"{m['final_r_minus_t']:.4g} s"
    typer.echo(f"{run.folder}: {m['status']} ({m['message']}); convergence_time={conv}, iae={iae}, "
               f"final_r-t={rmt}")
    if m["status"] != "completed":
        raise typer.Exit(EXIT_INCOMPLETE)


class LogFormat(str, Enum):
    """The two logs of a run folder."""

    csv = "csv"
    mcap = "mcap"


@app.command()
def export(
    run_dir: Annotated[Path, typer.Argument(help="Run folder.")],
    to: Annotated[LogFormat, typer.Option("--to", help="csv: timeseries.csv from log.mcap; mcap: log.mcap from "
                                                       "timeseries.csv, metrics.json, scenario.resolved.yaml "
                                                       "and manifest.json.")],
    force: Annotated[bool, typer.Option("--force", help="Replace the target file if it exists.")] = False,
) -> None:
    """Rebuild one log of a run folder from the other (nothing is simulated)."""
    from eatrun.io.mcap.reader import export_run

    try:
        written = export_run(run_dir, to.value, force=force)
    except EatrunError as exc:
        _fail(exc)
        return
    typer.echo(f"{written} written")


@app.command()
def inspect(
    path: Annotated[Path, typer.Argument(help="A log.mcap (or a run folder holding one).")],
    scenario: Annotated[bool, typer.Option("--scenario", help="Print only the embedded resolved scenario YAML.")] = False,
) -> None:
    """Channels, message counts, time range, attachments and metadata of an MCAP log."""
    from eatrun.io.mcap.reader import format_inspection, inspect_mcap, mcap_scenario_text

    log = path / "log.mcap" if path.is_dir() else path
    try:
        text = mcap_scenario_text(log) if scenario else format_inspection(inspect_mcap(log))
    except EatrunError as exc:
        _fail(exc)
        return
    typer.echo(text, nl=False)


@app.command()
def validate(
    scenarios: Annotated[list[Path], typer.Argument(help="Scenario YAML files.")],
    set_: SetOpt = None,
) -> None:
    """Load and check scenarios without simulating: every error of a file (up to 20), each at file:line:col."""
    from eatrun.scenario.load import load_scenario

    bad = 0
    for path in scenarios:
        try:
            loaded = load_scenario(path, set_ or [])
        except EatrunError as exc:
            typer.echo(_error_lines(exc), err=True)
            bad += 1
            continue
        s = loaded.scenario
        typer.echo(f"{path}: ok ({s.plant.type}, {s.controller.type}, path {s.path.type}, "
                   f"method {s.tracking.method}, {s.simulation.duration:g} s)")
    if bad:
        raise typer.Exit(EXIT_INVALID)


@app.command()
def schema(
    out: Annotated[Optional[Path], typer.Option("--out", help="Write the schema to FILE (atomically) instead of printing it.")] = None,  # noqa: UP045
) -> None:
    """Print the JSON Schema of scenario files (for a YAML language server: key completion and checks)."""
    from eatrun.io.output import write_text
    from eatrun.scenario.jsonschema import schema_text

    text = schema_text()
    if out is None:
        typer.echo(text, nl=False)
        return
    try:
        write_text(out, text)
    except EatrunError as exc:
        _fail(exc)
        return
    typer.echo(f"{out} written")


@app.command("foxglove-layout")
def foxglove_layout(
    run: Annotated[Optional[Path], typer.Argument(help="A run folder or log.mcap (its plant and saturated signals); default: a layout for --plant.")] = None,  # noqa: UP045
    plant: Annotated[str, typer.Option("--plant", help="Without RUN: the plant type (with its default saturation limits).")] = "pvtol",
    out: Annotated[Optional[Path], typer.Option("--out", help="Write the layout to FILE (atomically) instead of printing it.")] = None,  # noqa: UP045
) -> None:
    """Print a Foxglove layout (3D flight view, plots of the errors, sigma, r - t and the inputs with their limits)."""
    from eatrun.io.output import write_text
    from eatrun.report.foxglove import layout_text

    try:
        text = layout_text(run, plant)
        if out is not None:
            write_text(out, text)
    except EatrunError as exc:
        _fail(exc)
        return
    if out is None:
        typer.echo(text, nl=False)
    else:
        typer.echo(f"{out} written: in Foxglove, Layouts > Import from file")


@app.command()
def animate(
    folder: Annotated[Path, typer.Argument(help="A run folder, or a compare folder (one panel per method).")],
    out: Annotated[Path, typer.Option("--out", help="The animation: FILE.gif, or FILE.mp4 (needs ffmpeg on PATH).")],
    fps: Annotated[int, typer.Option("--fps", help="Frames per second of simulated time (played at 1x).")] = 25,
    width: Annotated[int, typer.Option("--width", help="Width in pixels (the height follows the panels).")] = 960,
    force: Annotated[bool, typer.Option("--force", help="Replace FILE if it exists.")] = False,
) -> None:
    """Animate a flight: vehicle with its attitude, p_des(r) and TT's p_des(t), the path, a time stamp."""
    from eatrun.report.animate import animate as write_animation

    bar = _Bar("animate", "frames")
    try:
        info = write_animation(folder, out, fps=fps, width=width, force=force, progress=bar.update)
    except EatrunError as exc:
        _fail(exc)
        return
    finally:
        bar.close()
    typer.echo(f"{info.path} written: {info.frames} frames at {info.fps} fps, {info.width}x{info.height} px, "
               f"in {info.render_s:.1f} s")


@app.command("list")
def list_() -> None:
    """Plants, controllers, paths, tracking methods, perturbations and solvers."""
    from eatrun.commands.catalog import catalog

    sections = catalog()
    width = max(len(name) for entries in sections.values() for name, _ in entries)
    for section, entries in sections.items():
        typer.echo(f"{section}:")
        for name, doc in entries:
            typer.echo(f"  {name:<{width}}  {doc}")


@app.command()
def compare(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    methods: Annotated[str, typer.Option("--methods", help="Comma-separated tracking methods.")] = "tt,ndeat,sdeat",
    set_: SetOpt = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="Comparison folder.")] = None,  # noqa: UP045
    force: Annotated[bool, typer.Option("--force", help="Replace an existing folder.")] = False,
    jobs: Annotated[int, typer.Option("--jobs", help="Parallel processes (0: one per core).")] = 0,
    no_mcap: Annotated[bool, typer.Option("--no-mcap", help="Do not write log.mcap files.")] = False,
    fmt: Annotated[str, typer.Option("--format", help="Vector figure format besides PNG: svg or pdf.")] = "svg",
) -> None:
    """Run one scenario under several tracking methods and compare them."""
    from eatrun import api

    try:
        loaded = api.load_scenario(scenario, set_ or [])
        table = api.compare(loaded, methods.split(","), out=out if out is not None else api.default_out(loaded, "compare"),
                            force=force, jobs=jobs, mcap=False if no_mcap else None, figures=("png", _vector(fmt)),
                            progress=True, record={})
    except EatrunError as exc:
        _fail(exc)
        return
    folder = table.attrs["folder"]
    typer.echo(f"{folder}: " + ", ".join(f"{m} {st}" for m, st in zip(table["method"], table["status"])))
    typer.echo((folder / "comparison.md").read_text())
    if not all(st == "completed" for st in table["status"]):
        raise typer.Exit(EXIT_INCOMPLETE)


@app.command()
def sweep(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    methods: Annotated[str, typer.Option("--methods", help="Comma-separated tracking methods.")] = "tt,ndeat,sdeat",
    grid: Annotated[Optional[list[str]], typer.Option("--grid", help="KEY=a:b:n (n points, both ends) or KEY=v1,v2,...; KEY may be one list component, KEY[i]; repeatable (Cartesian product).")] = None,  # noqa: UP045
    monte_carlo: Annotated[Optional[int], typer.Option("--monte-carlo", help="Number of Monte Carlo draws (with --draw).")] = None,  # noqa: UP045
    draw: Annotated[Optional[list[str]], typer.Option("--draw", help="KEY=uniform(a,b), normal(mu,sigma) or choice(v1,v2,...); repeatable.")] = None,  # noqa: UP045
    seed: Annotated[Optional[int], typer.Option("--seed", help="Seed of the draws (default 0).")] = None,  # noqa: UP045
    set_: SetOpt = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="Sweep folder (default results/runs/<name>/sweep-<UTC>).")] = None,  # noqa: UP045
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted sweep in --out, skipping its saved rows.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing sweep folder.")] = False,
    keep_logs: Annotated[bool, typer.Option("--keep-logs", help="Also write a full run folder per run (scipy engine; slow).")] = False,
    scheduler: Annotated[Optional[str], typer.Option("--scheduler", help="Run the blocks on a Dask cluster (tcp://HOST:8786; needs eatrun[dask]).")] = None,  # noqa: UP045
    jobs: Annotated[int, typer.Option("--jobs", help="Processes for runs on the scipy engine (0: one per core).")] = 0,
    block: Annotated[int, typer.Option("--block", help="Runs per compiled block.")] = 512,
    scheme: Annotated[str, typer.Option("--scheme", help="Compiled engine: dp5 (Dormand-Prince 5(4) at simulation.rtol/atol) or rk4 (fixed step, at most 1 ms).")] = "dp5",
    metric: Annotated[Optional[list[str]], typer.Option("--metric", help="A metric the summary and the figures show (iae, path_rms, max_T_d, ...); repeatable (default: convergence time, saturation time, iae, lowest y).")] = None,  # noqa: UP045
    fmt: Annotated[str, typer.Option("--format", help="Vector figure format besides PNG: svg or pdf.")] = "svg",
) -> None:
    """Run a scenario over a parameter grid or Monte Carlo draws; one row of metrics per run."""
    from eatrun import api
    from eatrun.sweeps.execute import progress_printer

    try:
        spec = api.sweep_spec(methods.split(","), grid or [], draw or [], monte_carlo, seed, metric or [])
        outcome = api.run_sweep(scenario, spec, out, overrides=set_ or [], resume=resume, force=force,
                                keep_logs=keep_logs, scheduler=scheduler, jobs=jobs, block=block, scheme=scheme,
                                figures=("png", _vector(fmt)), progress=progress_printer(sys.stderr),
                                figure_process=True)
    except EatrunError as exc:
        _fail(exc)
        return
    except KeyboardInterrupt as exc:
        from eatrun.commands import interrupt

        target = getattr(exc, "folder", out)
        signum = interrupt.received() or interrupt.SIGINT
        typer.echo(f"\n{interrupt.describe(signum)}: the finished rows are saved in {target}/.partial; run the "
                   "same command with --resume to continue", err=True)
        interrupt.mark_reported()
        raise typer.Exit(interrupt.EXIT_CODES[signum]) from None
    if outcome.nothing_to_do:
        typer.echo(f"{outcome.folder}: this sweep is complete ({outcome.n_runs} runs); nothing to do")
        return
    counts = ", ".join(f"{v} {k}" for k, v in outcome.status_counts.items())
    typer.echo(f"{outcome.folder}: {outcome.n_runs} runs ({counts}) in {outcome.wall_time_s:.1f} s"
               + (f", {outcome.resumed} resumed" if outcome.resumed else ""))
    typer.echo((outcome.folder / "summary.md").read_text())


def _vector(fmt: str) -> str:
    if fmt not in ("svg", "pdf"):
        from eatrun.errors import ScenarioError

        raise ScenarioError(f"unknown figure format '{fmt}'", file="<--format>", allowed="svg, pdf")
    return fmt


@app.command()
def report(
    folder: Annotated[Path, typer.Argument(help="A compare folder or a run folder.")],
    fmt: Annotated[str, typer.Option("--format", help="Vector figure format besides PNG: svg or pdf.")] = "svg",
) -> None:
    """Rebuild tables, figures and report.md from the logs (no re-simulation)."""
    from eatrun.report.tables import write_report

    try:
        write_report(folder, formats=("png", _vector(fmt)))
    except EatrunError as exc:
        _fail(exc)
        return
    except (KeyError, TypeError, ValueError, IndexError) as exc:  # run folders edited or made by hand
        from eatrun.errors import OutputError

        _fail(OutputError(f"{folder}: the run folders do not hold what a report needs ({type(exc).__name__}: {exc})"))
        return
    typer.echo(f"{folder}/report.md written")


@app.command()
def reproduce(
    out: Annotated[Optional[Path], typer.Option("--out", help="Report folder (default results/paper; with --check results/runs/reproduce-check).")] = None,  # noqa: UP045
    only: Annotated[Optional[str], typer.Option("--only", help="One experiment group: fig3, delta, table1, test2.")] = None,  # noqa: UP045
    check: Annotated[bool, typer.Option("--check", help="Exit 1 if a verdict differs from results/paper/verdicts.json.")] = False,
) -> None:
    """Run the paper's experiments, evaluate claims C1-C13 and write the reproduction report."""
    from eatrun.commands.reproduce import check as check_verdicts
    from eatrun.commands.reproduce import reproduce as run_reproduce

    default = Path("results/runs/reproduce-check") if check else Path("results/paper")
    try:
        verdicts = run_reproduce(out or default, only)
        for v in verdicts:
            typer.echo(f"{v.claim:<4} {v.variant:<24} {v.verdict}")
        if check:
            diffs = check_verdicts(verdicts, Path("results/paper/verdicts.json"))
            if diffs:
                typer.echo("verdicts differ from the committed report:\n  " + "\n  ".join(diffs), err=True)
                raise typer.Exit(1)
            typer.echo("all verdicts match results/paper/verdicts.json")
    except EatrunError as exc:
        _fail(exc)


def main() -> None:  # pragma: no cover - console entry point
    """The console entry point: :data:`app`, with SIGINT and SIGTERM exiting 130 and 143 after
    removing every temporary file (:mod:`eatrun.commands.interrupt`)."""
    from eatrun.commands import interrupt

    interrupt.install()
    code: int | str | None = 0
    try:
        app()
    except SystemExit as exc:  # typer turns a KeyboardInterrupt (so also Terminated) into exit 130
        code = exc.code
    except KeyboardInterrupt:
        code = 130
    except Exception:  # after a signal, the failure of a stopped worker (BrokenProcessPool) is no bug
        if interrupt.received() is None:
            raise
    signum = interrupt.received()
    if signum is not None:
        if not interrupt.reported():  # (a command that said more, such as sweep, said it once)
            typer.echo(interrupt.describe(signum), err=True)
        interrupt.exit_now(interrupt.EXIT_CODES[signum])
    import gc

    gc.freeze()  # the interpreter's last collection of a sweep's heap takes 0.2-0.5 s; the OS frees it at once
    sys.exit(code)
