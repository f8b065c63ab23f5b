"""``erosion plot``: the paper's figures drawn from a result file alone.

Five figures, each written as PNG (and PDF on request):

* ``scene``: the obstacles, the nominal path coloured by time, the obstacles
  inflated by their erosion depth at a few times in the same colours (lighter
  for earlier), start and goal and, once validated, a sample of the stochastic
  paths; beside it, every set's distance to the nominal path against its
  erosion depth over time (the clearance panel). A 3-D scene adds its
  projection on the coordinate plane of the path's largest spread (``--style
  full``: on all three planes; ``--style paper``: the three replace the 3-D
  view). The workspace is always drawn, inside the view;
* ``snapshots``: the sampled stochastic states at chosen times as point clouds
  around the nominal state, with the ball of the erosion depth at that time;
* ``tube``: the sampled deviations ``‖X_t − x_t‖_P`` against the tube radius
  ``r_P(t)``, and the deviations in the obstacle coordinates against the
  erosion depth;
* ``cost``: the running cost of the deterministic path against the
  Monte-Carlo mean with its confidence band and the spread of the paths;
* ``inputs`` (when the scenario bounds the applied input): the nominal applied
  input against its limits tightened by the input erosion and, once validated,
  the applied inputs of the sampled paths.

``snapshots``, ``tube`` and ``cost`` need the ``/validation`` group written by
``erosion validate``. Three styles: ``default``, ``full`` (the default with
every projection of a 3-D scene) and ``paper`` (single-column figures 3.5 in
wide, small fonts, one-line titles).

Words: a proof is *certified* (the LMI or interval certificate of the rate);
a Monte-Carlo verdict is *confirmed* at the level of ``stats.CONFIDENCE`` (a statistical statement).
The words are those of :mod:`erosion_cli.report.wording`.

Why a clearance panel: the erosion depth grows with time, so an obstacle
inflated by its largest depth overlaps the early part of a plan that is clear
at every instant. The panel plots exactly what the optimiser constrains, the
distance of the path to each set in the set's coordinates against the set's
depth ``erosion_scale · r_P(t)``, on the grid of the solver's witness; the
scene's time-coloured outlines let the eye match a stretch of the path with
the depth it keeps.
"""

from __future__ import annotations

import difflib
import math
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

from .style import DPI, STYLES, Style, check_dpi, parse_style

import matplotlib.pyplot as plt  # after .style: it chooses the backend
import numpy as np
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ..errors import InputError, OutputExists
from ..io.file_lock import exclusive
from .figure_data import clearance_series
from ..io.results import Result, atomic_path, load_result

from .scene import Scene, build_scene, plane_panel
from .scene_figures import scene_figure, snapshots_figure
from .series_figures import cost_figure, inputs_figure, running_cost_panel, tube_figure, tube_panel, tube_series
from .wording import exits_text

#: Figure names, in the order they are written.
FIGURES = ("scene", "snapshots", "tube", "cost", "inputs")
#: Snapshot times used when none are given, seconds (the paper's).
DEFAULT_TIMES = (1.0, 3.0, 5.0)


# --------------------------------------------------------------------- options
def parse_times(text: str) -> tuple[float, ...]:
    """Snapshot times from a comma-separated list such as ``"1,3,5"``.

    Raises
    ------
    InputError
        If an entry is not a number or is negative.
    """
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise InputError("--times", f"expected comma-separated times in seconds, found {text!r}") from None
    return check_times(values, "--times")


def check_times(times, where: str = "times") -> tuple[float, ...]:
    """Snapshot times (s) as a tuple, checked: at least one, each finite and non-negative.

    Raises
    ------
    InputError
        Naming ``where`` (``--times``, or the API's ``times``).
    """
    try:
        values = tuple(float(t) for t in np.atleast_1d(np.asarray(times, dtype=float)))
    except (TypeError, ValueError):
        raise InputError(where, f"expected times in seconds, found {times!r}") from None
    if not values or any(not math.isfinite(v) or v < 0 for v in values):
        raise InputError(where, f"expected non-negative times in seconds, found {times!r}")
    return values


def snapshot_times(times: tuple[float, ...], T: float) -> list[float]:
    """Times clipped to the horizon ``[0, T]``, sorted, without repeats."""
    return sorted({min(t, T) for t in times})


def clamp_note(times: tuple[float, ...], T: float, where: str = "times") -> str | None:
    """A sentence naming the snapshot times beyond the horizon ``T`` (they are drawn at ``T``), or None."""
    beyond = [t for t in times if t > T]
    if not beyond:
        return None
    return (f"{where} {', '.join(f'{t:g}' for t in beyond)} s beyond the horizon T = {T:g} s: "
            f"the snapshot is drawn at T")


def _skip_reason(name: str, skipped: list[str]) -> str:
    """Why :func:`figure_choice` left out figure ``name``: its note (``"tube, cost: skipped, <why>"``)."""
    for note in skipped:
        head, found, why = note.partition(": skipped, ")
        if found and name in head.split(", "):
            return why
    return "the result sets no applied-input limits" if name == "inputs" else "the result has no data for it"


def select_figures(which, available: list[str], skipped: list[str], where: str = "which") -> list[str]:
    """The figures ``which`` names (a name or a list of names; None: every available one), in :data:`FIGURES` order.

    ``where`` is the option named in errors (``which``, or ``--which``).

    Raises
    ------
    InputError
        For an unknown name (with the closest one) or a figure the result cannot have (with the reason).
    """
    if which is None:
        return list(available)
    names = [which] if isinstance(which, str) else list(which)
    for name in names:
        if name not in FIGURES:
            close = difflib.get_close_matches(str(name), FIGURES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(where, f"unknown figure {name!r}{hint}; expected some of {', '.join(FIGURES)}")
        if name not in available:
            raise InputError(where, f"{name!r} cannot be drawn: {_skip_reason(name, skipped)}")
    return [n for n in FIGURES if n in names]


# ------------------------------------------------------------------ the command
@dataclass(frozen=True)
class PlotReport:
    """What ``erosion plot`` did.

    Attributes
    ----------
    written : list of Path
        Figure files written, in order.
    skipped : list of str
        One message per figure that could not be drawn and why.
    """

    written: list[Path]
    skipped: list[str]


def figure_choice(result: Result) -> tuple[Scene, list[str], list[str]]:
    """The scene of a result, the figures it can have (in :data:`FIGURES` order) and why the others are skipped.

    Returns
    -------
    (Scene, list of str, list of str)
        The scene, the names of the figures to draw, one message per skipped figure (and one
        when the plan carries no guarantee).
    """
    where = str(result.path or result.name)
    validation = result.validation
    scene = build_scene(result, validation)
    bounds_applied = result.inputs.applied_bounded.size > 0
    available = {"scene": bool(scene.axes), "snapshots": bool(scene.axes) and validation is not None,
                 "tube": validation is not None, "cost": validation is not None,
                 "inputs": bounds_applied and result.input_erosion is not None}
    skipped = []
    if result.status != "solved":
        skipped.append(f"{where} has status {result.status!r} ({result.status_reason or 'no reason stored'}): "
                       "the figures show a plan that carries no guarantee")
    if not scene.axes:
        skipped.append("scene, snapshots: skipped, the space figures need at least two state coordinates")
    if validation is None:
        skipped.append(f"snapshots, tube, cost: skipped, {where} has no /validation group "
                       f"(run `erosion validate {where}` first)")
    if bounds_applied and result.input_erosion is None:
        skipped.append(f"inputs: skipped, {where} bounds the applied input of a nonlinear law (the figure "
                       "draws the linear law's input erosion)")
    return scene, [n for n in FIGURES if available[n]], skipped


def draw_figure(scene: Scene, name: str, times: tuple[float, ...] = DEFAULT_TIMES,
                style: Style = STYLES["default"]) -> Figure:
    """One of :data:`FIGURES` of a scene, drawn in ``style`` (the caller closes it)."""
    with plt.rc_context(style.rc):
        if name == "scene":
            return scene_figure(scene, style)
        if name == "snapshots":
            return snapshots_figure(scene, snapshot_times(times, float(scene.result.plan.t[-1])), style)
        if name == "tube":
            return tube_figure(scene, style)
        if name == "cost":
            return cost_figure(scene, style)
        if name == "inputs":
            return inputs_figure(scene, style)
    raise ValueError(f"unknown figure {name!r}, expected one of {', '.join(FIGURES)}")


#: The figures whose main panel :func:`draw_panel` draws into a given Axes, and what that panel shows.
PANELS = {"scene": "the plan in the first two drawn coordinates, each obstacle grown by its depth at its closest "
                   "approach",
          "tube": "the sampled deviations in the metric P against the tube radius r_P(t)",
          "cost": "the running cost of the deterministic path against the Monte-Carlo mean"}


def draw_panel(scene: Scene, name: str, ax, style: Style = STYLES["default"]) -> None:
    """The main panel of figure ``name`` (one of :data:`PANELS`) drawn into the matplotlib Axes ``ax``.

    Raises
    ------
    InputError
        For a figure without such a panel, or a 3-D Axes (the panels are planar).
    """
    if name not in PANELS:
        raise InputError("ax", f"draws one panel of {', '.join(PANELS)}; {name!r} has several of equal rank: "
                               "leave out ax to get its figure")
    if getattr(ax, "name", "") == "3d":
        raise InputError("ax", "expected a planar Axes; the panels are 2-D (the scene's is its first projection)")
    r = scene.result
    with plt.rc_context(style.rc):
        if name == "scene":
            norm = Normalize(float(r.plan.t[0]), float(r.plan.t[-1]))
            plane_panel(ax, scene, (0, 1), clearance_series(r), norm, style)
            ax.set_title(f"{r.name}: plan, obstacles grown by their depth at the closest approach",
                         fontsize=style.panel)
        elif name == "tube":
            tube_panel(ax, scene, style, *tube_series(scene, style)[0])
            ax.set_title(exits_text(scene.validation, scene.result.delta), fontsize=style.panel)
        else:
            running_cost_panel(ax, scene.validation, style)


def make_figures(results: str | Path, outdir: str | Path, times: tuple[float, ...] = DEFAULT_TIMES,
                 pdf: bool = False, overwrite: bool = False, dpi: int = DPI, style: str = "default",
                 which: str | list[str] | None = None, note_clamped: bool = True) -> PlotReport:
    """Draw the figures of a result file into a folder.

    Parameters
    ----------
    results : str or Path
        Result file written by ``erosion solve`` (validated or not).
    outdir : str or Path
        Folder for the figures, created if missing.
    times : tuple of float
        Snapshot times in seconds, clipped to the horizon.
    pdf : bool
        Also write every figure as PDF.
    overwrite : bool
        Replace existing figure files.
    dpi : int
        Resolution of the PNG files (and of the rasterised parts of the PDFs), dots per inch.
    style : {'default', 'paper'}
        ``paper``: figures exactly PAPER_WIDTH inches wide, small fonts, one-line titles.
    which : str or list of str, optional
        The figures to draw (default: every one the result can have).
    note_clamped : bool
        Add a note for snapshot times beyond the horizon (off for the default times).

    Returns
    -------
    PlotReport
        The files written, and notes: the figures skipped and why, snapshot times beyond the horizon.

    Raises
    ------
    InputError
        If the result file is missing, not a result file, ``outdir`` is a file, or ``dpi`` or
        ``style`` is not valid.
    OutputExists
        If a figure file exists and ``overwrite`` is not set; nothing is written then.
    """
    chosen = parse_style(style)
    dpi = check_dpi(dpi)
    result = load_result(results)
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise InputError(str(outdir), "exists and is not a folder")
    scene, names, skipped = figure_choice(result)
    names = select_figures(which, names, skipped, "--which")
    note = clamp_note(times, float(result.plan.t[-1]), "--times") if note_clamped and "snapshots" in names else None
    skipped = skipped + ([note] if note else [])
    suffixes = (".png", ".pdf") if pdf else (".png",)
    targets = [outdir / f"{name}{s}" for name in names for s in suffixes]
    refuse_existing(targets, overwrite)  # before drawing: fail fast
    with figure_folder_lock(outdir):
        refuse_existing(targets, overwrite)  # again, with the writes: another run may have written them meanwhile
        written = _write_figures(scene, names, times, chosen, outdir, suffixes, dpi)
    return PlotReport(written, skipped)


def _write_figures(scene: Scene, names: list[str], times: tuple[float, ...], style: Style, outdir: Path,
                   suffixes: tuple[str, ...], dpi: int) -> list[Path]:
    """Draw and write the figures ``names`` one at a time (a swarm's figures are large); the files written."""
    written: list[Path] = []
    for name in names:
        fig = draw_figure(scene, name, times, style)
        try:
            for s in suffixes:
                save_figure(fig, outdir / f"{name}{s}", True, dpi, style, close=False)
                written.append(outdir / f"{name}{s}")
        finally:
            plt.close(fig)
    return written


def figures_of(result: Result, out_dir: str | Path | None, which, times, ax, style: str, dpi: int,
               overwrite: bool) -> dict:
    """The figures of :func:`erosion_cli.api.plot` (its parameters, checked here), drawn and written if asked."""
    chosen, dpi = parse_style(style), check_dpi(dpi)
    scene, available, skipped = figure_choice(result)
    names = select_figures(which, available, skipped)
    note = None
    if times is None:
        times = DEFAULT_TIMES
    else:
        times = check_times(times)
        note = clamp_note(times, float(result.plan.t[-1])) if "snapshots" in names else None
    if note:
        warnings.warn(note, UserWarning, stacklevel=3)
    if ax is not None:
        if len(names) != 1 or out_dir is not None:
            raise InputError("ax", f"draws one figure's panel and writes no file: pass which='scene', 'tube' or "
                                   f"'cost' and no out_dir (found which={which!r}, out_dir={out_dir!r})")
        draw_panel(scene, names[0], ax, chosen)
        return {names[0]: ax.figure}
    if out_dir is not None:
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise InputError(str(out), "exists and is not a folder")
        refuse_existing([out / f"{n}.png" for n in names], overwrite, "overwrite=True")
    figures = {name: draw_figure(scene, name, times, style=chosen) for name in names}
    if out_dir is not None:
        with figure_folder_lock(out):
            refuse_existing([out / f"{n}.png" for n in names], overwrite, "overwrite=True")  # another writer may have been faster
            for name, fig in figures.items():
                save_figure(fig, out / f"{name}.png", True, dpi, chosen, close=False)
    return figures


def refuse_existing(targets: list[Path], overwrite: bool, option: str = "--overwrite") -> None:
    """Raise :class:`OutputExists` naming the figure files of ``targets`` that exist, unless ``overwrite``.

    ``option`` is how the caller replaces them: the CLI's flag, or the API's ``overwrite=True``.
    """
    existing = [str(p) for p in targets if p.exists()]
    if existing and not overwrite:
        raise OutputExists(f"{', '.join(existing)}: {'exists' if len(existing) == 1 else 'exist'}; "
                           f"pass {option} to replace")


def figure_folder_lock(outdir: Path):
    """The write lock of a figure folder (created if missing), held while a set of figures is checked and written.

    Of two runs writing to one folder without ``overwrite``, one writes all
    its figures and the other, waiting for the lock (a notice on stderr names
    the holder), then finds them and refuses: the two sets are never mixed.
    """
    outdir.mkdir(parents=True, exist_ok=True)
    return exclusive(outdir, lambda line: print(f"note: {line}", file=sys.stderr, flush=True))

def save_figure(fig: Figure, target: str | Path, overwrite: bool, dpi: int = DPI,
                style: Style = STYLES["default"], close: bool = True) -> Path:
    """Write a figure atomically in the format of the suffix (PNG without one) and close it unless told not to.

    The paper style keeps its exact width; the default one is trimmed to its content.

    Raises
    ------
    OutputExists
        If ``target`` exists and ``overwrite`` is False.
    """
    target = Path(target)
    try:
        with atomic_path(target, overwrite=overwrite) as tmp:
            fig.savefig(tmp, format=target.suffix.lstrip(".") or "png", dpi=dpi,
                        bbox_inches=None if style.paper else "tight")
    finally:
        if close:
            plt.close(fig)
    return target
