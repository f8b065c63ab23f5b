"""Command-line interface: parse, call, print, exit code. No numerics here.

Exit codes: 0 success; 1 internal error; 2 bad input; 3 the optimisation
failed (the result file is still written, marked ``status = "failed"``).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

import typer

from .errors import ErosionError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Trajectory optimisation of stochastic systems under trajectory-level chance constraints by set erosion.",
)

_debug = {"on": False}


@app.callback()
def main(debug: bool = typer.Option(False, "--debug", help="Show tracebacks of errors.")) -> None:
    """Global options."""
    _debug["on"] = debug


def _run(action: Callable[[], int]) -> None:
    """Run a command body, turning known errors into a message on stderr and an exit code."""
    try:
        code = action()
    except ErosionError as exc:
        if _debug["on"]:
            raise
        for message in exc.messages():  # several problems of one input: one each
            typer.echo(f"error: {message}", err=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        typer.echo("interrupted: nothing was written", err=True)
        raise typer.Exit(130) from None
    except Exception as exc:  # noqa: BLE001 - last resort: one line, exit 1
        if _debug["on"]:
            raise
        typer.echo(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)", err=True)
        raise typer.Exit(1) from None
    raise typer.Exit(code)


@app.command()
def solve(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    output: Path = typer.Option(..., "-o", "--output", help="Result file to write (HDF5)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing result file."),
    warm_start: Path = typer.Option(None, "--warm-start", help="Start the solver from the plan stored in this "
                                    "result file (same states and inputs; another grid is interpolated)."),
) -> None:
    """Contraction rate, tube, eroded OCP; write everything to an HDF5 result file.

    Exit code 3 when no verified plan was found: the file is written with status 'failed' (no
    convergence) or 'unverified' (the dense replay enters an inflated set) and no guarantee.
    """

    def body() -> int:
        from . import api
        from .errors import OutputExists
        from .report import solve_summary

        if output.exists() and not overwrite:
            raise OutputExists(f"{output}: exists; pass --overwrite to replace it")
        result = api.solve(api.load_scenario(scenario), warm_start=warm_start,
                           progress=lambda line: typer.echo(line, err=True))
        result.save(output, overwrite)
        for line in solve_summary(result):
            typer.echo(line)
        typer.echo(f"written         {output}")
        if result.status != "solved":
            typer.echo(f"error: no verified plan; {output} holds it with status = {result.status!r} and no "
                       "guarantee. Why:", err=True)
            for line in result.diagnosis:
                typer.echo(f"  {line}", err=True)
            return 3
        return 0

    _run(body)


@app.command()
def check(scenario: Path = typer.Argument(..., help="Scenario YAML file.")) -> None:
    """Validate a scenario and report what `solve` would face: rate, tube, erosion next to the gaps."""

    def body() -> int:
        from .check import run_check
        from .scenario import load_scenario

        s = load_scenario(scenario)
        for line in run_check(s).lines:
            typer.echo(line)
        return 0

    _run(body)


@app.command()
def plot(
    results: Path = typer.Argument(..., help="Result file (HDF5) written by `erosion solve`, validated or not."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder for the figures (created if missing)."),
    pdf: bool = typer.Option(False, "--pdf", help="Also write every figure as PDF."),
    times: str = typer.Option("1,3,5", "--times", help="Snapshot times in seconds, comma-separated, clipped to the horizon."),
    dpi: int = typer.Option(150, "--dpi", help="Resolution of the PNG files (and of the rasterised parts of the "
                            "PDFs), dots per inch."),
    style: str = typer.Option("default", "--style", help="'default', or 'paper': single-column figures 3.5 in "
                              "wide with small fonts and one-line titles."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing figure files."),
) -> None:
    """Figures of a result file: scene, snapshots, tube, cost and, with applied-input limits, inputs
    (snapshots, tube and cost need `erosion validate`)."""

    def body() -> int:
        from .plots import make_figures, parse_times

        report = make_figures(results, output, times=parse_times(times), pdf=pdf, overwrite=overwrite, dpi=dpi,
                              style=style)
        for note in report.skipped:
            typer.echo(f"note: {note}", err=True)
        for path in report.written:
            typer.echo(f"written         {path}")
        return 0

    _run(body)


@app.command()
def validate(
    results: Path = typer.Argument(..., help="Result file (HDF5) written by `erosion solve`."),
    paths: int = typer.Option(None, "-n", "--paths", help="Paths to simulate (default: enough to certify delta "
                              "at 95 % when nothing collides, about 3/delta)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the random streams (same seed, same result)."),
    workers: int = typer.Option(None, "--workers", help="Worker processes (default: number of CPUs)."),
    substeps: int = typer.Option(10, "--substeps", help="Fine simulation steps per control interval."),
    max_paths: int = typer.Option(1_000_000, "--max-paths", help="Cap on the number of paths."),
    force: bool = typer.Option(False, "--force", help="Validate a file whose optimisation failed."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run the chunks on a Dask cluster: a scheduler "
                                  "address (tcp://host:8786) or local:N to start N local workers (needs "
                                  "pip install 'erosion-cli\\[cluster]'). Same counts as a local run."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a validation the file already holds."),
) -> None:
    """Monte-Carlo check of a plan: collisions and tube exits against delta, mean cost; adds /validation.

    Exit code 4 when the collision (or tube-exit) probability is shown to exceed delta.
    """

    def body() -> int:
        from .report import validation_lines
        from .validation import ValidationOptions, exit_code, validate_file

        options = ValidationOptions(paths=paths, seed=seed, workers=workers, substeps=substeps,
                                    max_paths=max_paths, force=force, scheduler=scheduler, overwrite=overwrite)
        outcome = validate_file(results, options, progress=True)
        for line in validation_lines(outcome):
            typer.echo(line)
        typer.echo(f"written         {results} (/validation)")
        return exit_code(outcome)

    _run(body)


@app.command()
def tube(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of the report."),
    paths: int = typer.Option(0, "--paths", min=0, help="Simulate this many paths of the deviation process "
                              "(linear closed loops) and report the tube's tightness."),
    substeps: int = typer.Option(2, "--substeps", min=1, help="Simulation steps per control interval."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the simulation."),
    plot_file: Path = typer.Option(None, "--plot", help="With --paths: write the paths under r(t) to this "
                                   "figure (PNG or PDF)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing figure."),
) -> None:
    """Contraction rate, metric, radius and erosion over time; with --paths, how tight the tube is."""

    def body() -> int:
        import json

        from .errors import InputError, OutputExists
        from .tube_report import explore
        from .scenario import load_scenario

        if plot_file is not None and not paths:
            raise InputError(str(plot_file), "--plot needs --paths N (the figure shows simulated paths)")
        if plot_file is not None and plot_file.exists() and not overwrite:
            raise OutputExists(f"{plot_file}: exists; pass --overwrite to replace it")
        s = load_scenario(scenario)
        if plot_file is not None and s.tube.split == "agents":
            raise InputError(str(plot_file), "--plot draws one tube radius; with tube.split: agents every agent "
                                             "has its own (not drawn yet): leave out --plot")
        try:
            e = explore(s, paths or None, substeps, seed)
        except ValueError as exc:
            raise InputError(str(scenario), str(exc), field="model") from None
        if plot_file is not None:
            from .plots import deviation_figure, save_figure

            save_figure(deviation_figure(e, s.name), plot_file, overwrite=True)
        if as_json:
            typer.echo(json.dumps(e.as_json(), indent=2))
            return 0
        from .report import tube_lines

        for line in tube_lines(e):
            typer.echo(line)
        if plot_file is not None:
            typer.echo(f"written         {plot_file}")
        return 0

    _run(body)


@app.command()
def compare(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    paths: int = typer.Option(None, "-n", "--paths", min=1, help="Monte-Carlo paths per rule (default about 3/delta)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed, the same for every rule."),
    workers: int = typer.Option(None, "--workers", min=1, help="Worker processes (default: all cores)."),
    rules: str = typer.Option("none,erosion,gaussian-pointwise,euclidean-shortcut,synthesized,compare-with",
                              "--rules", help="Comma-separated tightening rules (the last two change the gain)."),
) -> None:
    """Solve and validate one scenario under several constraint-tightening rules; print one table."""

    def body() -> int:
        from .compare import compare as run_compare
        from .report import compare_table
        from .errors import InputError
        from .scenario import load_scenario
        from .tightening import RULES
        from .validation import ValidationOptions

        chosen = tuple(r.strip() for r in rules.split(",") if r.strip())
        unknown = [r for r in chosen if r not in RULES]
        if unknown or not chosen:
            raise InputError("--rules", f"unknown rule(s) {unknown}; expected some of {', '.join(RULES)}")
        s = load_scenario(scenario)
        results = run_compare(s, chosen, ValidationOptions(paths=paths, seed=seed, workers=workers))
        typer.echo(compare_table(results, s.tube.delta))
        return 0

    _run(body)


def entry() -> None:
    """Console-script entry point."""
    app(prog_name="erosion")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
