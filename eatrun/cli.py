"""The ``eatrun`` command line. It parses, delegates, and maps outcomes to exit codes:
0 completed, 2 invalid input (nothing written), 3 a run did not complete (folder written).
Errors are caught here and nowhere else.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from .errors import EatrunError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="eatrun: tracking-rate regulation experiments (TT, NDEAT, SDEAT).")

EXIT_INVALID = 2
EXIT_INCOMPLETE = 3

SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="Override KEY=VALUE (VALUE is YAML); repeatable.")]  # noqa: UP045


def _fail(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(EXIT_INVALID)


@app.command()
def simulate(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.")],
    set_: SetOpt = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="Run folder (default results/runs/<name>/<method>-<UTC>).")] = None,  # noqa: UP045
    force: Annotated[bool, typer.Option("--force", help="Replace an existing run folder.")] = False,
    no_mcap: Annotated[bool, typer.Option("--no-mcap", help="Do not write log.mcap.")] = False,
) -> None:
    """Run one scenario and write its run folder."""
    from .runs import simulate_to_folder
    from .scenario import load_scenario

    try:
        loaded = load_scenario(scenario, set_ or [])
        outcome = simulate_to_folder(loaded, out, force=force, mcap=False if no_mcap else None)
    except EatrunError as exc:
        _fail(exc)
        return
    m = outcome.metrics
    typer.echo(f"{outcome.folder}: {m['status']} ({m['message']}); convergence_time={m['convergence_time']} s, "
               f"iae={m['iae']:.4g} m s, final_r-t={m['final_r_minus_t']:.4g} s")
    if m["status"] != "completed":
        raise typer.Exit(EXIT_INCOMPLETE)


@app.command()
def validate(
    scenarios: Annotated[list[Path], typer.Argument(help="Scenario YAML files.")],
    set_: SetOpt = None,
) -> None:
    """Load and check scenarios without simulating."""
    from .scenario import load_scenario

    bad = 0
    for path in scenarios:
        try:
            loaded = load_scenario(path, set_ or [])
        except EatrunError as exc:
            typer.echo(f"error: {exc}", err=True)
            bad += 1
            continue
        s = loaded.scenario
        typer.echo(f"{path}: ok ({s.plant.type}, {s.controller.type}, path {s.path.type}, "
                   f"method {s.tracking.method}, {s.simulation.duration:g} s)")
    if bad:
        raise typer.Exit(EXIT_INVALID)


@app.command("list")
def list_() -> None:
    """Plants, controllers, paths, tracking methods, perturbations and solvers."""
    from .catalog import catalog

    for section, entries in catalog().items():
        typer.echo(f"{section}:")
        for name, doc in entries:
            typer.echo(f"  {name:<14} {doc}")


def main() -> None:  # pragma: no cover - console entry point
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
