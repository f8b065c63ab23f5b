"""Command-line interface: parse, call, print, exit code. No numerics here.

Exit codes: 0 success; 1 internal error; 2 bad input; 3 the optimisation
failed (the result file is still written, marked ``status = "failed"``);
4 ``validate`` shows a probability above delta.

Every command takes ``-h``/``--help`` and ``--debug`` (also before the
command); ``check``, ``solve``, ``validate``, ``compare`` and ``tube`` take
``--json`` (one JSON object on stdout, the human report on stderr; on an error
``{"error": ..., "exit_code": ...}``) and ``-q``/``--quiet`` (no progress and no
report, only errors and the JSON).
"""

from __future__ import annotations

import os

# One BLAS/OpenMP thread per process unless the user sets these: MUMPS (inside IPOPT) and numpy
# gain little from threads on these problems and spin under contention (scenarios/swarm_10.yaml:
# 15.2 s wall and 27 s of CPU with threads, 12.6 s and 12.6 s without), and validate already runs
# one process per core. Set here, before numpy or casadi is loaded.
for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import enum  # noqa: E402
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Callable

import typer

from .. import __version__
from ..errors import ErosionError

app = typer.Typer(
    add_completion=True,
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    help="Trajectory optimisation of stochastic systems under trajectory-level chance constraints by set erosion.",
)

_debug = {"on": False}

#: ``--debug`` on every command, so that it works after the command's name as well as before it.
Debug = Annotated[bool, typer.Option("--debug", help="Show tracebacks of errors.")]
#: ``--json`` on the commands that report figures.
Json = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout; the human report goes to "
                                                   "stderr. On an error: {\"error\": ..., \"exit_code\": ...}.")]
#: ``--quiet`` on the long commands.
Quiet = Annotated[bool, typer.Option("-q", "--quiet", help="No progress and no report: only errors (and the JSON "
                                                          "with --json).")]


def _version(show: bool) -> None:
    if show:
        typer.echo(f"erosion {__version__}")
        raise typer.Exit(0)


@app.callback()
def main(
    debug: Debug = False,
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """Global options."""
    _debug["on"] = debug


@dataclass(frozen=True)
class Output:
    """Where a command's words go: the report on stdout, or on stderr with ``--json``, or nowhere with ``--quiet``.

    Errors always go to stderr (see :func:`_run`).
    """

    json: bool = False
    quiet: bool = False

    def report(self, line: str) -> None:
        """One line of the human report."""
        if not self.quiet:
            typer.echo(line, err=self.json)

    def progress(self, line: str) -> None:
        """One line of progress (stderr)."""
        if not self.quiet:
            typer.echo(line, err=True)

    def emit(self, obj: dict) -> None:
        """The command's JSON object on stdout (with ``--json`` only)."""
        if self.json:
            from ..report.json_report import dumps

            typer.echo(dumps(obj))

    def error(self, messages: list[str], exit_code: int, prefix: str = "error: ") -> None:
        """An error: the messages on stderr (after ``prefix``) and, with ``--json``, the error object on stdout."""
        for message in messages:
            typer.echo(f"{prefix}{message}", err=True)
        if self.json:
            from ..report.json_report import dumps, error_object

            typer.echo(dumps(error_object(messages, exit_code)))


def command_line() -> str:
    """The process's command line as the shell would show it (stored in the result file)."""
    return shlex.join(sys.argv)


def _run(action: Callable[[], int], out: Output = Output(), debug: bool = False) -> None:
    """Run a command body, turning known errors into a message on stderr and an exit code."""
    debug = debug or _debug["on"]
    try:
        code = action()
    except ErosionError as exc:
        if debug:
            raise
        out.error(exc.messages(), exc.exit_code)  # several problems of one input: one each
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        out.error(["interrupted: nothing was written"], 130, prefix="")
        raise typer.Exit(130) from None
    except Exception as exc:  # noqa: BLE001 - last resort: one line, exit 1
        if debug:
            raise
        out.error([f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)"], 1, prefix="")
        raise typer.Exit(1) from None
    raise typer.Exit(code)


@app.command()
def solve(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    output: Path = typer.Option(..., "-o", "--output", help="Result file to write (HDF5)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing result file."),
    warm_start: Path = typer.Option(None, "--warm-start", help="Start the solver from the plan stored in this "
                                    "result file (same states and inputs; another grid is interpolated, another horizon "
                                    "stretched in time)."),
    as_json: Json = False,
    quiet: Quiet = False,
    debug: Debug = False,
) -> None:
    """Contraction rate, tube, eroded OCP; write everything to an HDF5 result file.

    Exit code 3 when no verified plan was found: the file is written with status 'failed' (no
    convergence) or 'unverified' (the dense replay enters an inflated set, or a premise re-checked on
    the plan fails: region, input bounds, applied limits, terminal equality, integration error) and no
    guarantee.
    """
    out = Output(as_json, quiet)

    def body() -> int:
        from .. import api
        from ..errors import OutputExists
        from ..report.json_report import solve_object
        from ..report.wording import solve_summary

        if output.exists() and not overwrite:
            raise OutputExists(f"{output}: exists; pass --overwrite to replace it")
        result = api.solve(api.load_scenario(scenario), warm_start=warm_start, progress=out.progress)
        result.command_line = command_line()
        result.save(output, overwrite)
        for line in solve_summary(result):
            out.report(line)
        out.report(f"written         {output}")
        code = 0 if result.status == "solved" else 3
        if code:
            typer.echo(f"error: no verified plan; {output} holds it with status = {result.status!r} and no "
                       "guarantee. Why:", err=True)
            for line in result.diagnosis:
                typer.echo(f"  {line}", err=True)
        out.emit(solve_object(result, str(scenario), output, code))
        return code

    _run(body, out, debug)


@app.command()
def check(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    as_json: Json = False,
    quiet: Quiet = False,
    debug: Debug = False,
) -> None:
    """Validate a scenario and report what `solve` would face: rate, tube, erosion next to the gaps."""
    out = Output(as_json, quiet)

    def body() -> int:
        from .check import run_check
        from ..report.json_report import check_object
        from ..scenario.schema import load_scenario

        s = load_scenario(scenario)
        report = run_check(s)
        for line in report.lines:
            out.report(line)
        out.emit(check_object(report, s))
        return 0

    _run(body, out, debug)


@app.command()
def plot(
    results: Path = typer.Argument(..., help="Result file (HDF5) written by `erosion solve`, validated or not."),
    output: Path = typer.Option(..., "-o", "--output", help="Folder for the figures (created if missing)."),
    pdf: bool = typer.Option(False, "--pdf", help="Also write every figure as PDF."),
    times: str = typer.Option(None, "--times", help="Snapshot times in seconds, comma-separated (default 1,3,5, "
                              "clipped to the horizon T); a time given beyond T is drawn at T, with a note."),
    which: str = typer.Option(None, "--which", help="Comma-separated figures to draw (default: all the result "
                              "can have): scene, snapshots, tube, cost, inputs."),
    dpi: int = typer.Option(150, "--dpi", help="Resolution of the PNG files (and of the rasterised parts of the "
                            "PDFs), dots per inch."),
    style: str = typer.Option("default", "--style", help="'default', 'full' (a 3-D scene with all three "
                              "projections, not only the one of the largest spread), or 'paper': single-column "
                              "figures 3.5 in wide with small fonts and one-line titles."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing figure files."),
    animate: bool = typer.Option(False, "--animate", help="Also write the scene over time as scene.gif (and "
                                 "scene.mp4 where ffmpeg is present): obstacles where they are, the nominal, "
                                 "the erosion ball and the sampled paths."),
    debug: Debug = False,
) -> None:
    """Figures of a result file: scene, snapshots, tube, cost and, with applied-input limits, inputs
    (snapshots, tube and cost need `erosion validate`)."""

    def body() -> int:
        from ..report.figures import DEFAULT_TIMES, make_figures, parse_times

        if animate:
            from ..report.animation import write_animation

            for path in write_animation(results, output / "scene.gif", overwrite=overwrite):
                typer.echo(f"written         {path}")

        chosen = None if which is None else [w.strip() for w in which.split(",") if w.strip()]
        report = make_figures(results, output, times=DEFAULT_TIMES if times is None else parse_times(times),
                              pdf=pdf, overwrite=overwrite, dpi=dpi, style=style, which=chosen,
                              note_clamped=times is not None)
        for note in report.skipped:
            typer.echo(f"note: {note}", err=True)
        for path in report.written:
            typer.echo(f"written         {path}")
        return 0

    _run(body, debug=debug)


@app.command()
def export(
    results: Path = typer.Argument(..., help="Result file (HDF5) written by `erosion solve`."),
    output: Path = typer.Option(..., "-o", "--output", help="File to write."),
    fmt: str = typer.Option("csv", "--format", help="csv (one row per node, comment lines with the law, K and P), "
                            "npz (numpy arrays) or json."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing file."),
    force: bool = typer.Option(False, "--force", help="Export a plan whose status is not 'solved' (no guarantee)."),
    debug: Debug = False,
) -> None:
    """The plan for a tracking controller: t, u, x_ref, K, the nominal x and the tube radius (docs/cli.md: Running
    the plan)."""

    def body() -> int:
        from ..report.export import export_plan

        written = export_plan(results, output, fmt, overwrite=overwrite, force=force)
        typer.echo(f"written         {written}")
        return 0

    _run(body, debug=debug)


@app.command()
def validate(
    results: Path = typer.Argument(..., help="Result file (HDF5) written by `erosion solve`."),
    paths: int = typer.Option(None, "-n", "--paths", help="Paths to simulate (default: enough to confirm delta "
                              "at 95 % when nothing collides, about 3/delta)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the random streams (same seed, same result)."),
    workers: int = typer.Option(None, "--workers", help="Worker processes (default: number of CPUs)."),
    substeps: int = typer.Option(10, "--substeps", help="Fine simulation steps per control interval."),
    max_paths: int = typer.Option(1_000_000, "--max-paths", help="Cap on the number of paths."),
    force: bool = typer.Option(False, "--force", help="Validate a file whose optimisation failed."),
    scheduler: str = typer.Option(None, "--scheduler", help="Run the chunks on a Dask cluster: a scheduler "
                                  "address (tcp://host:8786) or local:N to start N local workers (needs "
                                  "the cluster extra: pip install -e '.\\[cluster]' in the clone). Same counts as a "
                                  "local run."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a validation the file already holds."),
    as_json: Json = False,
    quiet: Quiet = False,
    debug: Debug = False,
) -> None:
    """Monte-Carlo check of a plan: collisions and tube exits against delta, mean cost; adds /validation.

    Exit code 4 when the collision (or tube-exit) probability is shown to exceed delta.
    """

    out = Output(as_json, quiet)

    def body() -> int:
        from ..report.json_report import validate_object
        from ..report.wording import validation_lines
        from ..pipeline.validation import ValidationOptions, exit_code, validate_file

        options = ValidationOptions(paths=paths, seed=seed, workers=workers, substeps=substeps,
                                    max_paths=max_paths, force=force, scheduler=scheduler, overwrite=overwrite)
        outcome = validate_file(results, options, progress=not quiet, command_line=command_line())
        for line in validation_lines(outcome):
            out.report(line)
        out.report(f"written         {results} (/validation)")
        code = exit_code(outcome)
        out.emit(validate_object(outcome, results, code))
        return code

    _run(body, out, debug)


@app.command()
def mpc(
    scenario: Path = typer.Argument(..., help="Scenario YAML file (a linear closed loop, one joint tube)."),
    replan_every: int = typer.Option(..., "--replan-every", help="Control intervals between replans (K)."),
    runs: int = typer.Option(200, "--runs", help="Closed-loop runs to simulate (R)."),
    output: Path = typer.Option(None, "-o", "--output", help="Write the runs and every plan to this HDF5 file."),
    seed: int = typer.Option(0, "--seed", help="Seed of the noise (same seed, same runs)."),
    substeps: int = typer.Option(10, "--substeps", min=1, help="Fine simulation steps per control interval."),
    cold_runs: int = typer.Option(1, "--cold-runs", min=0, help="Runs whose replans are also solved cold, for the "
                                  "warm-start gain."),
    window: int = typer.Option(None, "--window", help="Intervals each replan re-solves (default 2K); after them "
                               "the plan follows the plan it replaces (docs/theory.md §15.4). 0: the whole "
                               "remaining horizon."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output file."),
    quiet: Quiet = False,
    debug: Debug = False,
) -> None:
    """Receding horizon in closed loop: replan every K intervals from the sampled state, warm-started;
    delta shared over the plans (docs/theory.md §15)."""
    out = Output(False, quiet)

    def body() -> int:
        from .. import api
        from ..errors import OutputExists
        from ..pipeline.receding import summary_lines
        from ..io.results import save_receding

        if output is not None and output.exists() and not overwrite:
            raise OutputExists(f"{output}: exists; pass --overwrite to replace it")
        first, data = api.mpc(api.load_scenario(scenario), replan_every, runs, seed, substeps, cold_runs,
                              progress=out.progress, window=window)
        first.command_line = command_line()
        if output is not None:  # written before the report, so that the runs are kept whatever happens next
            save_receding(output, first, data, overwrite)
        for line in summary_lines(first, data):
            out.report(line)
        if output is not None:
            out.report(f"written         {output}")
        return 4 if data.collisions.verdict == "violated" else 0

    _run(body, out, debug)


@app.command()
def tube(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    as_json: Json = False,
    paths: int = typer.Option(0, "--paths", min=0, help="Simulate this many paths of the deviation process "
                              "(linear closed loops) and report the tube's tightness."),
    substeps: int = typer.Option(2, "--substeps", min=1, help="Simulation steps per control interval."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the simulation."),
    plot_file: Path = typer.Option(None, "--plot", help="With --paths: write the paths under r(t) to this "
                                   "figure (PNG or PDF)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing figure."),
    quiet: Quiet = False,
    debug: Debug = False,
) -> None:
    """Contraction rate, metric, radius and erosion over time; with --paths, how tight the tube is."""
    out = Output(as_json, quiet)

    def body() -> int:
        from ..errors import InputError, OutputExists
        from ..pipeline.tube_report import explore
        from ..scenario.schema import load_scenario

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
            from ..report.command_figures import deviation_figure
            from ..report.figures import save_figure

            save_figure(deviation_figure(e, s.name), plot_file, overwrite=True)
        from ..report.wording import tube_lines

        for line in tube_lines(e):
            out.report(line)
        if plot_file is not None:
            out.report(f"written         {plot_file}")
        out.emit({"command": "tube", "scenario": str(scenario), **e.as_json(),
                  "plot": None if plot_file is None else str(plot_file), "exit_code": 0})
        return 0

    _run(body, out, debug)


@app.command()
def compare(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    paths: int = typer.Option(None, "-n", "--paths", min=1, help="Monte-Carlo paths per rule (default about 3/delta)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed, the same for every rule."),
    workers: int = typer.Option(None, "--workers", min=1, help="Worker processes (default: all cores)."),
    rules: str = typer.Option("none,erosion,gaussian,gaussian-pointwise,euclidean-shortcut,synthesized,compare-with",
                              "--rules", help="Comma-separated tightening rules (the last two change the gain)."),
    as_json: Json = False,
    quiet: Quiet = False,
    debug: Debug = False,
) -> None:
    """Solve and validate one scenario under several constraint-tightening rules; print one table."""
    out = Output(as_json, quiet)

    def body() -> int:
        from ..pipeline.compare import compare as run_compare
        from ..report.json_report import compare_object
        from ..report.wording import compare_table
        from ..errors import InputError
        from ..scenario.schema import load_scenario
        from ..pipeline.tightening import RULES
        from ..pipeline.validation import ValidationOptions

        chosen = tuple(r.strip() for r in rules.split(",") if r.strip())
        unknown = [r for r in chosen if r not in RULES]
        if unknown or not chosen:
            raise InputError("--rules", f"unknown rule(s) {unknown}; expected some of {', '.join(RULES)}")
        s = load_scenario(scenario)
        results = run_compare(s, chosen, ValidationOptions(paths=paths, seed=seed, workers=workers),
                              notify=out.progress, progress=not quiet)
        out.report(compare_table(results, s.tube.delta))
        out.emit(compare_object(results, str(scenario), s.tube.delta))
        return 0

    _run(body, out, debug)


class TemplateModel(str, enum.Enum):
    """The models ``erosion init`` has a template for (erosion_cli.scenario.templates.MODELS)."""

    double_integrator = "double_integrator"
    unicycle = "unicycle"
    linear = "linear"
    expression = "expression"


@app.command()
def init(
    output: Path = typer.Option(..., "-o", "--output", help="Scenario file to write (YAML)."),
    model: TemplateModel = typer.Option(TemplateModel.double_integrator, "--model", help="The model of the template."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing file."),
    debug: Debug = False,
) -> None:
    """Write a small commented scenario (it passes `erosion check` and solves in seconds) to edit."""

    def body() -> int:
        from ..scenario.templates import write_template

        write_template(model.value, output, overwrite)
        typer.echo(f"written         {output} ({model.value}; next: erosion check {shlex.quote(str(output))})")
        return 0

    _run(body, debug=debug)


@app.command()
def schema(
    output: Path = typer.Option(None, "-o", "--output", help="Write the schema to this file instead of stdout."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing file."),
    debug: Debug = False,
) -> None:
    """The JSON Schema of the scenario format, for editors (see the editor set-up in docs/cli.md)."""

    def body() -> int:
        import json

        from ..errors import OutputExists
        from ..scenario.schema import json_schema

        text = json.dumps(json_schema(), indent=2)
        if output is None:
            typer.echo(text)
            return 0
        if output.exists() and not overwrite:
            raise OutputExists(f"{output}: exists; pass --overwrite to replace it")
        output.write_text(text + "\n", encoding="utf-8")
        typer.echo(f"written         {output}")
        return 0

    _run(body, debug=debug)


def entry() -> None:
    """Console-script entry point."""
    app(prog_name="erosion")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
