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
  Monte-Carlo mean with its 95 % confidence band and the spread of the paths;
* ``inputs`` (when the scenario bounds the applied input): the nominal applied
  input against its limits tightened by the input erosion and, once validated,
  the applied inputs of the sampled paths.

``snapshots``, ``tube`` and ``cost`` need the ``/validation`` group written by
``erosion validate``. Three styles: ``default``, ``full`` (the default with
every projection of a 3-D scene) and ``paper`` (single-column figures 3.5 in
wide, small fonts, one-line titles).

Words: a proof is *certified* (the LMI or interval certificate of the rate);
a Monte-Carlo verdict is *confirmed at 95 %* (a statistical statement).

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
import os
import re
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

# Files are drawn without a display; a backend the user chose (pyplot imported first, as in a notebook, or
# MPLBACKEND, as Jupyter sets it) is kept: switching to Agg would stop a notebook from showing its figures.
if "matplotlib.pyplot" not in sys.modules and "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
from matplotlib import colormaps  # noqa: E402
from matplotlib.cm import ScalarMappable  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import ListedColormap, Normalize  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch, Polygon  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from ..errors import InputError, OutputExists  # noqa: E402
from ..geometry.sets import moves  # noqa: E402
from ..io.file_lock import exclusive  # noqa: E402
from .figure_data import ClearanceSeries, applied_inputs, clearance_series  # noqa: E402
from ..geometry.outlines import extent, polytope_vertices, projected_outline, rounded_box  # noqa: E402
from ..simulate.stats import verdict_words  # noqa: E402
from ..io.results import Result, atomic_path, load_result  # noqa: E402
from ..simulate.validation_data import Validation  # noqa: E402
from ..tube.radius import selector  # noqa: E402

if TYPE_CHECKING:
    from ..tube.synthesis import GainAssessment, Synthesis
    from ..pipeline.tube_report import TubeReport

#: Figure names, in the order they are written.
FIGURES = ("scene", "snapshots", "tube", "cost", "inputs")
#: Snapshot times used when none are given, seconds (the paper's).
DEFAULT_TIMES = (1.0, 3.0, 5.0)
#: Largest number of sampled paths drawn as curves.
MAX_CURVES = 150
#: Resolution of the figure files unless ``--dpi`` says otherwise, dots per inch.
DPI = 150
#: Largest accepted ``--dpi``.
MAX_DPI = 1200
#: Width of a ``--style paper`` figure, inches (one column of a two-column paper).
PAPER_WIDTH = 3.5

OBSTACLE = "#c0392b"
NOMINAL = "#1f4e9c"
SAMPLE = "#7f8c8d"
MEAN = "#2166ac"
#: Time colours of the scene: light (t = 0) to dark (t = T).
TIME_CMAP = ListedColormap(colormaps["YlGnBu"](np.linspace(0.3, 1.0, 256)), name="time")
#: Sets drawn in colour and labelled in the clearance panel (those nearest their depth; the others grey).
LABELLED = 8
#: Colours of the sets in the clearance panel (no red: obstacles; no blue or green: time; no grey: samples).
SET_COLOURS = ("#d95f02", "#7b3294", "#e7298a", "#a6761d", "#444444", "#e6ab02", "#8c510a", "#c51b7d")


# ---------------------------------------------------------------------- styles
@dataclass(frozen=True)
class Style:
    """Sizes of one figure style.

    Attributes
    ----------
    name : {'default', 'full', 'paper'}
    legend, panel, title : float
        Font sizes (points) of legends, panel titles and figure titles.
    line : float
        Width of the main curves, points.
    rc : dict
        Matplotlib settings applied while a figure is drawn and saved.
    """

    name: str
    legend: float
    panel: float
    title: float
    line: float
    rc: dict

    @property
    def paper(self) -> bool:
        """True for the single-column paper style (fixed width, constrained layout)."""
        return self.name == "paper"

    @property
    def full(self) -> bool:
        """True for the default style with every projection of a 3-D scene."""
        return self.name == "full"


STYLES = {
    "default": Style("default", 8.5, 9.5, 10.5, 2.2, {}),
    "full": Style("full", 8.5, 9.5, 10.5, 2.2, {}),
    "paper": Style("paper", 5.5, 6.5, 7.0, 1.2, {
        "font.size": 7, "axes.labelsize": 6.5, "xtick.labelsize": 6, "ytick.labelsize": 6,
        "legend.fontsize": 5.5, "axes.linewidth": 0.6, "lines.linewidth": 1.0, "grid.linewidth": 0.4,
        "xtick.major.width": 0.5, "ytick.major.width": 0.5, "xtick.major.size": 2.5, "ytick.major.size": 2.5,
        "axes.titlepad": 3.0, "axes.labelpad": 2.0, "legend.handlelength": 1.6, "legend.borderpad": 0.3,
        "legend.labelspacing": 0.25}),
}


def parse_style(text: str) -> Style:
    """The style named ``text`` (``default``, ``full`` or ``paper``).

    Raises
    ------
    InputError
        For any other name.
    """
    if text not in STYLES:
        raise InputError("--style", f"expected one of {', '.join(STYLES)}, found {text!r}")
    return STYLES[text]


def check_dpi(dpi: int) -> int:
    """``dpi`` if it is in ``[1, MAX_DPI]``.

    Raises
    ------
    InputError
        Otherwise.
    """
    if not 1 <= dpi <= MAX_DPI:
        raise InputError("--dpi", f"expected dots per inch in [1, {MAX_DPI}], found {dpi}")
    return dpi


def _figure(style: Style, default_size: tuple[float, float], paper_height: float, constrained: bool = True) -> Figure:
    """A new figure: ``default_size`` (inches), or PAPER_WIDTH × ``paper_height`` (with constrained layout
    unless ``constrained`` is False: it does not see the labels of 3-D axes)."""
    if style.paper:
        return plt.figure(figsize=(PAPER_WIDTH, paper_height), layout="constrained" if constrained else None)
    return plt.figure(figsize=default_size)


# --------------------------------------------------------------------- reading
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


def _p_norm(dev: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``sqrt(dᵀ P d)`` over the last axis."""
    return np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", dev, P, dev), 0.0))


# ----------------------------------------------------------------- the figures
@dataclass(frozen=True)
class Scene:
    """What every figure shares: the result, its validation and the drawing coordinates.

    Attributes
    ----------
    result : Result
    validation : Validation or None
    axes : tuple of int
        State indices drawn in the space plots (2 or 3 of them; none for a single state).
    obstacles : list
        The obstacles in exactly those coordinates (the others are not drawn).
    depth : dict
        Largest erosion depth per obstacle name, ``erosion_scale × max r_P``.
    """

    result: Result
    validation: Validation | None
    axes: tuple[int, ...]
    obstacles: list
    depth: dict[str, float]

    @property
    def names(self) -> tuple[str, ...]:
        """State names of the drawn coordinates."""
        return tuple(self.result.loop.state_names[i] for i in self.axes)

    @property
    def hidden(self) -> list[str]:
        """Names of the obstacles in other coordinates, which are not drawn."""
        drawn = {o.name for o in self.obstacles}
        return [o.name for o in self.result.obstacles if o.name not in drawn]

    def unit(self, names: tuple[str, ...] | None = None) -> str:
        """``m`` when all coordinates are positions (``px``, ``p1``, ...), else ``state units``."""
        names = self.names if names is None else names
        return "m" if all(re.fullmatch(r"p([xyz]|\d+)", n) for n in names) else "state units"

    def label(self, i: int) -> str:
        """Axis label of drawn coordinate i."""
        return f"{self.names[i]} ({self.unit((self.names[i],))})"

    @property
    def start(self) -> np.ndarray:
        """The scenario's start in the drawn coordinates (``/cost`` ``start``, not the plan's first node)."""
        return self.result.cost.start[list(self.axes)]

    @property
    def goal(self) -> np.ndarray:
        """The scenario's goal in the drawn coordinates."""
        return self.result.cost.goal[list(self.axes)]

    def title(self, what: str, style: Style) -> str:
        """Figure title: the scenario, δ, the contraction rate and how it was obtained, the status if not solved.

        The default style gives two lines; the paper style one short line.
        """
        r = self.result
        if style.paper:
            failed = {"solved": "", "unverified": " [UNVERIFIED]"}.get(r.status, " [FAILED]")
            return f"{what} ({_delta_text(r.delta)}, {_rate_short(r)}){failed}"
        failed = {"solved": "", "unverified": "  [UNVERIFIED: no guarantee]"}.get(r.status, "  [FAILED: last iterate]")
        return f"{r.name}: {what}  ({_delta_text(r.delta)}){failed}\n{_rate_text(r)}"


def _delta_text(delta: float) -> str:
    exponent = math.log10(delta)
    if abs(exponent - round(exponent)) < 1e-9:
        return rf"$\delta = 10^{{{round(exponent)}}}$"
    return rf"$\delta = {delta:.3g}$"


def _rate_text(r: Result) -> str:
    c = r.contraction
    if c.method == "interval" and c.details.get("rate_basis") == "along the plan":
        how = "certified along the plan's tube (interval branch and bound)"
    elif c.method == "interval":
        how = "certified over the region (interval branch and bound)"
    elif c.certified:
        how = f"certified ({c.method.upper()})"
    elif c.method == "sampled":
        how = "ESTIMATE from sampling, not certified"
    else:
        how = "declared, not checked"
    return f"contraction rate c = {c.rate:+.4g} 1/s, {how}"


def _rate_short(r: Result) -> str:
    c = r.contraction
    if c.method == "interval" and c.details.get("rate_basis") == "along the plan":
        return "c certified along the plan"
    if c.method == "interval":
        return "c certified over the region"
    if c.certified:
        return "c certified"
    return "c: sampled ESTIMATE, not certified" if c.method == "sampled" else "c declared, not checked"


def _drawing_axes(r: Result) -> tuple[int, ...]:
    """The coordinates of the space plots: the obstacles' most common set of 2 or 3 coordinates.

    Without such obstacles, the workspace's coordinates or the first two states;
    empty for a single state (no space plots then).
    """
    sets = [o.axes for o in r.obstacles if len(o.axes) in (2, 3) and o.shape != "separation"]
    if sets:
        return Counter(sets).most_common(1)[0][0]
    if r.workspace is not None and len(r.workspace.axes) in (2, 3):
        return r.workspace.axes
    return (0, 1) if r.loop.n >= 2 else ()


def build_scene(result: Result, validation: Validation | None) -> Scene:
    """Choose the drawing coordinates and the obstacles' largest erosion depths."""
    axes = _drawing_axes(result)
    drawn = [o for o in result.obstacles if o.axes == axes and o.shape != "separation"]
    if result.agents is not None:  # per-agent tubes: each set's own depth
        return Scene(result, validation, axes, drawn,
                     {st.name: float(np.max(result.depth(st.name, result.plan.t))) for st in result.sets})
    r_max = float(np.max(result.radius))
    return Scene(result, validation, axes, drawn, {name: scale * r_max for name, scale in result.scales.items()})


def _space_axes(fig: Figure, scene: Scene, *position) -> plt.Axes:
    if len(scene.axes) == 3:
        ax = fig.add_subplot(*position, projection="3d")
        ax.set_zlabel(scene.label(2))
    else:
        ax = fig.add_subplot(*position)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, alpha=0.3)
    ax.set_xlabel(scene.label(0))
    ax.set_ylabel(scene.label(1))
    return ax


def where_at(o, t: float):
    """An obstacle where it is at time t (itself when it does not move)."""
    return o.at(t) if moves(o) else o


def _draw_solid_obstacles(ax, scene: Scene, clip: bool = False, t: float | dict | None = None) -> None:
    """The obstacles themselves, solid (3-D axes: surfaces; 2-D axes: filled outlines).

    An obstacle that moves is drawn where it is at time ``t`` (seconds; a dict gives a time per
    obstacle name), at t = 0 when no time is given.
    """
    for o in scene.obstacles:
        when = t.get(o.name, 0.0) if isinstance(t, dict) else (0.0 if t is None else t)
        o = where_at(o, when)
        if len(scene.axes) == 2:
            ax.add_patch(Polygon(projected_outline(o, (0, 1), 0.0), closed=True, facecolor=OBSTACLE, alpha=0.85,
                                 edgecolor="none"))
        elif o.shape == "polytope":
            points = polytope_vertices(o.G, o.h)
            ax.plot_trisurf(*points.T, triangles=ConvexHull(points).simplices, color=OBSTACLE, alpha=0.85,
                            linewidth=0, antialiased=False, shade=True, rasterized=True)
        else:
            lower, upper, radius = (o.center, o.center, o.radius) if o.shape == "sphere" else (o.lower, o.upper, 0.0)
            ax.plot_surface(*rounded_box(lower, upper, radius), color=OBSTACLE, alpha=0.85, linewidth=0,
                            edgecolor="none", shade=True, antialiased=False, axlim_clip=clip, rasterized=True)


#: Points per sampled path drawn in the space figures (a stride of the fine grid; the curves look the same).
CURVE_POINTS = 800


def _curves(ax, paths: np.ndarray, **style) -> None:
    """Sampled paths (k, M, d), d = 2 or 3, as thin curves (rasterised in vector output)."""
    stride = max(1, paths.shape[1] // CURVE_POINTS)
    paths = np.concatenate([paths[:, ::stride], paths[:, -1:]], axis=1)
    if paths.shape[-1] == 3:
        for p in paths:
            ax.plot(*p.T, rasterized=True, **style)
    else:
        ax.add_collection(LineCollection(list(paths), rasterized=True, **style))


def _point(ax, xyz: np.ndarray, **style) -> None:
    ax.scatter(*[[c] for c in xyz], **style)


def _time_path(ax, t: np.ndarray, path: np.ndarray, norm: Normalize, width: float) -> None:
    """The nominal path (M, d), d = 2 or 3, coloured by time."""
    segments = np.stack([path[:-1], path[1:]], axis=1)
    kind = Line3DCollection if path.shape[1] == 3 else LineCollection
    lines = kind(segments, cmap=TIME_CMAP, norm=norm, linewidth=width, capstyle="round", zorder=4)
    lines.set_array(0.5 * (t[:-1] + t[1:]))
    ax.add_collection(lines)


def closest_approaches(series: ClearanceSeries) -> np.ndarray:
    """Index (s,) into ``series.t`` where each set's distance is nearest its erosion depth (least slack)."""
    return np.argmin(series.slack, axis=1) if series.names else np.zeros(0, dtype=int)


def _section_grid(o, dims: list[int], depth: float, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """A square grid (resolution², 2 arrays) over the obstacle grown by ``depth`` (and a little more) in ``dims``."""
    lo, hi = (b[dims] for b in extent(o, depth))
    pad = 0.08 * float(np.max(hi - lo))
    return np.meshgrid(np.linspace(lo[0] - pad, hi[0] + pad, resolution),
                       np.linspace(lo[1] - pad, hi[1] + pad, resolution))


def _draw_section(ax, o, point: np.ndarray, dims: tuple[int, int], depth: float, colour, width: float) -> None:
    """The cross-section of an obstacle (3 coordinates) and of it grown by ``depth``, in the plane through
    ``point`` (3,) spanned by coordinates ``dims``.

    Contours of the obstacle's own signed distance (the one the optimiser
    constrains) on a fine grid of that plane: the obstacle where it is ≤ 0,
    filled, and the grown obstacle's boundary where it equals ``depth``.
    """
    X, Y = _section_grid(o, list(dims), depth, 241)
    z = np.repeat(point[:, None], X.size, axis=1)
    z[dims[0]], z[dims[1]] = X.ravel(), Y.ravel()
    D = o.distance(z).reshape(X.shape)
    if D.min() < 0:
        ax.contourf(X, Y, D, levels=[D.min() - 1.0, 0.0], colors=[OBSTACLE], alpha=0.85, zorder=2.5)
    if D.min() < depth:
        ax.contour(X, Y, D, levels=[depth], colors=[colour], linewidths=width, zorder=3)


def _plane_panel(ax, scene: Scene, dims: tuple[int, int], series: ClearanceSeries, norm: Normalize,
                 style: Style) -> None:
    """A 2-D scene, or the projection of a 3-D one on drawn coordinates ``dims``.

    Every drawn obstacle with, at its closest approach (the time its distance is
    nearest its depth), the path's position and the obstacle grown by the depth
    at that time, both in the colour of that time: in 2-D the grown outline; in
    3-D the obstacle's shadow (faint) and its cross-sections, itself and grown,
    through that position. The nominal path coloured by time, the sampled
    paths, start and goal.
    """
    r, v = scene.result, scene.validation
    three_d = len(scene.axes) == 3
    state = [scene.axes[i] for i in dims]
    thin = 0.9 if style.paper else 1.5
    approach = dict(zip(series.names, closest_approaches(series)))
    for o in scene.obstacles:
        j = approach[o.name]
        t, point, depth = series.t[j], series.x[j, list(scene.axes)], series.depth[series.names.index(o.name), j]
        o = where_at(o, t)  # a moving obstacle where it is at the closest approach
        colour = TIME_CMAP(norm(t))
        if three_d:
            ax.add_patch(Polygon(projected_outline(o, dims, 0.0), closed=True, facecolor=OBSTACLE, alpha=0.18,
                                 edgecolor="none", zorder=2))
            _draw_section(ax, o, point, dims, depth, colour, thin)
        else:
            ax.add_patch(Polygon(projected_outline(o, dims, 0.0), closed=True, facecolor=OBSTACLE, alpha=0.85,
                                 edgecolor="none", zorder=2))
            ax.add_patch(Polygon(projected_outline(o, dims, depth), closed=True, fill=False, edgecolor=colour,
                                 linewidth=thin, zorder=3))
            ax.plot(*np.column_stack([point, _nearest_point(o, point)]), color=colour, linewidth=thin * 0.7,
                    linestyle=":", zorder=3)
        ax.scatter([point[dims[0]]], [point[dims[1]]], color=[colour], s=14 if style.paper else 40,
                   edgecolors="black", linewidths=0.6, zorder=6)
    if (box := _workspace_box(scene)) is not None:
        ax.add_patch(Polygon(rounded_box(box[0][list(dims)], box[1][list(dims)], 0.0), closed=True, fill=False,
                             edgecolor="black", linestyle="--", linewidth=0.8))
    points = [r.plan.x[:, state], scene.start[list(dims)][None], scene.goal[list(dims)][None]]
    if v is not None:
        sample = v.sample_paths[:MAX_CURVES][:, :, state]
        _curves(ax, sample, color=SAMPLE, linewidth=0.3 if style.paper else 0.4, alpha=0.3, zorder=1)
        points.append(sample.reshape(-1, 2))
    _time_path(ax, r.plan.t, r.plan.x[:, state], norm, style.line)
    _ends(ax, scene.start[list(dims)], scene.goal[list(dims)], style)
    _limits(ax, scene, dims, np.vstack(points))
    if scene.unit() == "m":  # positions: true shapes; other coordinates have no common scale
        ax.set_aspect("equal", adjustable="box")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel(scene.label(dims[0]))
    ax.set_ylabel(scene.label(dims[1]))


def _ends(ax, start: np.ndarray, goal: np.ndarray, style: Style) -> None:
    """Start (green disk) and goal (gold star) markers."""
    small = style.paper
    _point(ax, start, color="green", s=22 if small else 60, marker="o", edgecolor="black", linewidths=0.6,
           zorder=7, gid="start")
    _point(ax, goal, color="gold", s=55 if small else 160, marker="*", edgecolor="black", linewidths=0.6, zorder=7,
           gid="goal")


def _workspace_box(scene: Scene) -> tuple[np.ndarray, np.ndarray] | None:
    """The workspace's corners in the drawn coordinates, when it bounds exactly those (None otherwise)."""
    w = scene.result.workspace
    return (w.lower, w.upper) if w is not None and w.axes == scene.axes else None


def _workspace_edges(ax, lower: np.ndarray, upper: np.ndarray) -> None:
    """The twelve edges of the workspace box in a 3-D view, dashed."""
    corners = np.array([[(lower, upper)[b][i] for i, b in enumerate(bits)]
                        for bits in np.ndindex(2, 2, 2)])
    for a in range(8):
        for b in range(a + 1, 8):
            if np.count_nonzero(corners[a] != corners[b]) == 1:
                ax.plot(*corners[[a, b]].T, color="black", linestyle="--", linewidth=0.8, alpha=0.6)


def widest_plane(points: np.ndarray) -> tuple[int, int]:
    """The coordinate plane of 3-D points (k, 3) in which they spread most: without their least-spread coordinate."""
    drop = int(np.argmin(np.ptp(points, axis=0)))
    return tuple(i for i in range(3) if i != drop)


def _limits(ax, scene: Scene, dims, points: np.ndarray) -> None:
    """Limits holding the workspace, the obstacles grown by their largest depth and ``points`` (k, len(dims)),
    5 % padded."""
    dims = list(dims)
    T = float(scene.result.plan.t[-1])
    boxes = [tuple(b[dims] for b in extent(where_at(o, t), scene.depth[o.name])) for o in scene.obstacles
             for t in ((0.0, T) if moves(o) else (0.0,))]
    if (box := _workspace_box(scene)) is not None:
        boxes.append((box[0][dims], box[1][dims]))
    lo = np.min([points.min(axis=0)] + [b[0] for b in boxes], axis=0)
    hi = np.max([points.max(axis=0)] + [b[1] for b in boxes], axis=0)
    pad = 0.05 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    if len(dims) == 3:
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(hi - lo)


def _view_3d(ax, scene: Scene, series: ClearanceSeries, norm: Normalize, style: Style) -> None:
    """The 3-D view: obstacles solid, the nominal path coloured by time with its closest approaches, the
    sampled paths, start and goal."""
    r, v, axes = scene.result, scene.validation, list(scene.axes)
    approach = dict(zip(series.names, closest_approaches(series)))
    _draw_solid_obstacles(ax, scene, t={name: float(series.t[j]) for name, j in approach.items()})
    if (box := _workspace_box(scene)) is not None:
        _workspace_edges(ax, *box)
    points = [r.plan.x[:, axes]]
    if v is not None:
        sample = v.sample_paths[:MAX_CURVES][:, :, axes]
        _curves(ax, sample, color=SAMPLE, linewidth=0.4, alpha=0.3)
        points.append(sample.reshape(-1, 3))
    _time_path(ax, r.plan.t, r.plan.x[:, axes], norm, style.line)
    drawn = [series.names.index(o.name) for o in scene.obstacles]
    at = closest_approaches(series)[drawn]
    ax.scatter(*series.x[at][:, axes].T, c=series.t[at], cmap=TIME_CMAP, norm=norm, s=40, edgecolors="black",
               linewidths=0.6, depthshade=False, zorder=6)
    _ends(ax, scene.start, scene.goal, style)
    _limits(ax, scene, (0, 1, 2), np.vstack(points))


def _set_label(series: ClearanceSeries, i: int) -> str:
    name, shape = series.names[i], series.shapes[i]
    return {"workspace": "workspace", "separation": f"{name} (separation)"}.get(shape, name)


def _clearance_panel(ax, scene: Scene, series: ClearanceSeries, norm: Normalize, style: Style) -> list:
    """Each set's distance to the nominal path against its erosion depth over time; the legend handles.

    Every curve is labelled at its set's closest approach, marked in the
    colour of that time (as in the scene); a band in the time colours along
    the time axis is the key. One depth curve, shaded underneath, when every
    set has the same erosion scale; otherwise each set's depth dashed in its
    colour.
    """
    r = scene.result
    t = series.t
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time t (s)")
    ax.grid(True, alpha=0.3)
    if not series.names:
        ax.text(0.5, 0.5, "no obstacle or workspace to keep clear of", transform=ax.transAxes, ha="center",
                fontsize=style.legend)
        return []
    scales = np.array([r.scales[name] for name in series.names]) if r.agents is None else series.depth
    common = np.allclose(scales, scales[0], rtol=1e-9, atol=0.0)
    top = 2.5 * float(series.depth.max()) if series.depth.max() > 0 else 1.1 * float(series.distance.min(axis=1).max())
    band = 0.035 * top
    bottom = min(0.0, float(series.distance.min())) - 0.04 * top - band
    ax.imshow(np.linspace(0.0, 1.0, 256)[None], extent=(t[0], t[-1], bottom, bottom + band), aspect="auto",
              cmap=TIME_CMAP, zorder=1.5)
    width = 0.8 if style.paper else 1.3
    approach = closest_approaches(series)
    gaps = series.slack[np.arange(len(approach)), approach]
    # The LABELLED sets nearest their depth get a colour and a label; the others (a swarm's many
    # separations) are drawn thin and grey.
    nearest = set(np.argsort(gaps, kind="stable")[:LABELLED].tolist())
    others = [i for i in range(len(approach)) if i not in nearest]
    for i in others:
        ax.plot(t, series.distance[i], color=SAMPLE, linewidth=0.5 * width, alpha=0.6)
        if not common:
            ax.plot(t, series.depth[i], color=SAMPLE, linewidth=0.5 * width, linestyle="--", alpha=0.6)
    labels = _LabelPlacer(ax, t, bottom, top, style)
    far = []
    for rank, i in enumerate(sorted(nearest, key=lambda i: t[approach[i]])):
        j = approach[i]
        colour = SET_COLOURS[rank % len(SET_COLOURS)]
        ax.plot(t, series.distance[i], color=colour, linewidth=width)
        if not common:
            ax.plot(t, series.depth[i], color=colour, linewidth=width, linestyle="--")
        if series.distance[i, j] > top:
            far.append(_set_label(series, i))
            continue
        ax.scatter([t[j]], [series.distance[i, j]], color=[TIME_CMAP(norm(t[j]))], s=14 if style.paper else 40,
                   edgecolors="black", linewidths=0.6, zorder=6)
        labels.place(_set_label(series, i), t[j], series.distance[i, j], colour)
    handles = []
    if common:
        handles += ax.plot(t, series.depth[0], color=OBSTACLE, linewidth=style.line, label="erosion depth")
        ax.fill_between(t, bottom + band, series.depth[0], color=OBSTACLE, alpha=0.12, linewidth=0)
        handles.append(Patch(color=OBSTACLE, alpha=0.12, label="inside the inflated sets"))
    else:
        handles.append(Line2D([], [], color="black", linestyle="--", linewidth=width,
                              label="each set's erosion depth (dashed)"))
    if others:
        handles.append(Line2D([], [], color=SAMPLE, linewidth=0.5 * width,
                              label=f"{len(others)} other sets, farther from their depth"))
    i = int(np.argmin(gaps))
    j = approach[i]
    unit = scene.unit(_axis_names(r, series.axes[i]))
    least = f"{series.names[i]}, {series.slack[i, j]:+.2g} {unit}" if style.paper else \
        f"{series.names[i]}, t = {t[j]:.3g} s, {series.slack[i, j]:+.2g} {unit} from its depth"
    handles.append(Line2D([], [], color=TIME_CMAP(0.6), marker="o", markeredgecolor="black", linestyle="none",
                          markersize=_marker(style), label=f"closest approach\n(least: {least})" if style.paper else
                          f"closest approach of each set (least: {least})"))
    if far:
        handles.append(Patch(facecolor="none", edgecolor="none", label=f"farther than shown: {', '.join(far)}"))
    ax.set_ylim(bottom, top)
    units = {scene.unit(_axis_names(r, a)) for a in series.axes}
    ax.set_ylabel(f"distance to the set ({units.pop() if len(units) == 1 else 'set coordinates'})")
    return handles


class _LabelPlacer:
    """Labels above points of a plot, each raised by whole lines until its box overlaps none placed before.

    Boxes are estimated in points from the axes' size on the figure and the
    number of characters (0.62 em each).
    """

    def __init__(self, ax, t: np.ndarray, low: float, high: float, style: Style) -> None:
        self.ax, self.style = ax, style
        self.t0, self.t1 = float(t[0]), float(t[-1])
        box = ax.get_position()
        self.x_scale = box.width * ax.figure.get_figwidth() * 72.0 / (self.t1 - self.t0)  # points per second
        self.y_scale = box.height * ax.figure.get_figheight() * 72.0 / (high - low)  # points per unit
        self.low = low
        self.size = style.legend + 0.5
        self.taken: list[tuple[float, float, float, float]] = []  # (left, right, bottom, top), points

    def place(self, text: str, t: float, y: float, colour) -> None:
        """Write ``text`` above the point (t, y) in ``colour``."""
        width, height = 0.62 * self.size * len(text), 1.25 * self.size
        edge = (t - self.t0) / (self.t1 - self.t0)
        ha = "right" if edge > 0.92 else "left" if edge < 0.08 else "center"
        left = (t - self.t0) * self.x_scale - {"right": width, "left": 0.0, "center": width / 2}[ha]
        gap = 4.0 if self.style.paper else 6.0
        base = (y - self.low) * self.y_scale + gap
        level = 0
        while any(lo < left + width + 2.0 and left < hi + 2.0 and b < base + level * height + height and
                  base + level * height < tp for (lo, hi, b, tp) in self.taken):
            level += 1
        bottom = base + level * height
        self.taken.append((left, left + width, bottom, bottom + height))
        self.ax.annotate(text, (t, y), textcoords="offset points", xytext=(0, gap + level * height), va="bottom",
                         ha=ha, color=colour, fontsize=self.size, fontweight="bold", zorder=7,
                         bbox=dict(boxstyle="round,pad=0.1", facecolor="white", edgecolor="none", alpha=0.7))


def _marker(style: Style) -> float:
    """Legend marker size, points."""
    return 4.0 if style.paper else 7.0


def _axis_names(r: Result, axes: tuple[int, ...]) -> tuple[str, ...]:
    return tuple(r.loop.state_names[i] for i in axes)


def scene_figure(scene: Scene, style: Style = STYLES["default"]) -> Figure:
    """Obstacles, their erosion at each one's closest approach, the nominal path coloured by time, the
    sampled paths, and the clearance of every set against its erosion depth.

    Layouts: 2-D: the scene beside (paper: above) the clearance panel. 3-D: the
    3-D view beside the projection on the plane of the path's largest spread
    (:func:`widest_plane`), above the clearance panel; ``full``: the 3-D view and
    the clearance panel above the three projections; ``paper``: the three
    projections and the clearance panel, 2 × 2.
    """
    r, v = scene.result, scene.validation
    series = clearance_series(r)
    norm = Normalize(float(r.plan.t[0]), float(r.plan.t[-1]))
    three_d = len(scene.axes) == 3
    planes = [(0, 1), (0, 2), (1, 2)] if three_d else [(0, 1)]
    if not three_d:
        fig = _figure(style, (14, 7.2), 5.8)
        grid = fig.add_gridspec(2, 1, height_ratios=[1.5, 1]) if style.paper else \
            fig.add_gridspec(1, 2, width_ratios=[1, 1.15], wspace=0.22)
        plane_axes = [fig.add_subplot(grid[0])]
        strip = fig.add_subplot(grid[1])
    elif style.paper:
        fig = _figure(style, (0, 0), 4.6)
        grid = fig.add_gridspec(2, 2)
        plane_axes = [fig.add_subplot(grid[i // 2, i % 2]) for i in range(3)]
        strip = fig.add_subplot(grid[1, 1])
    elif style.full:
        fig = _figure(style, (15, 11.5), 0)
        grid = fig.add_gridspec(2, 3, height_ratios=[1.15, 1], hspace=0.16, wspace=0.3)
        _view_panel(fig.add_subplot(grid[0, :2], projection="3d"), scene, series, norm, style)
        strip = fig.add_subplot(grid[0, 2])
        plane_axes = [fig.add_subplot(grid[1, i]) for i in range(3)]
    else:
        fig = _figure(style, (14, 11), 0)
        grid = fig.add_gridspec(2, 2, height_ratios=[1.3, 1], hspace=0.2, wspace=0.15)
        _view_panel(fig.add_subplot(grid[0, 0], projection="3d"), scene, series, norm, style)
        planes = [widest_plane(r.plan.x[:, list(scene.axes)])]
        plane_axes = [fig.add_subplot(grid[0, 1])]
        strip = fig.add_subplot(grid[1, :])
    for ax, dims in zip(plane_axes, planes):
        _plane_panel(ax, scene, dims, series, norm, style)
        if three_d:
            ax.set_title(f"{scene.names[dims[0]]}, {scene.names[dims[1]]}" if style.paper else
                         f"projection on {scene.names[dims[0]]}, {scene.names[dims[1]]}", fontsize=style.panel)
    set_handles = _clearance_panel(strip, scene, series, norm, style)
    strip.set_title("clearance vs depth" if style.paper else
                    "distance of the nominal path to each set against its erosion depth", fontsize=style.panel)
    if not style.paper and not three_d:
        plane_axes[0].set_title("plan, each obstacle grown by its depth at its closest approach",
                                fontsize=style.panel)
    if three_d and not style.paper and not style.full:  # the key of time: the clearance panel's time band
        fig.subplots_adjust(bottom=0.15, top=0.93)
    elif not style.paper:  # the paper style's key is the time band of the clearance panel
        fig.subplots_adjust(bottom=0.17 if three_d else 0.22, top=0.92 if three_d else 0.87)
        colourbar = fig.colorbar(ScalarMappable(norm, TIME_CMAP), ax=plane_axes if three_d else plane_axes[0],
                                 location="bottom", fraction=0.04, pad=0.17 if three_d else 0.1, aspect=40)
        colourbar.set_label("time t (s)", fontsize=style.legend + 0.5)
    handles = _scene_handles(scene, style)
    notes = [_collision_text(v, style)] if v is not None else []
    if scene.hidden:
        more = f" and {len(scene.hidden) - 6} more" if len(scene.hidden) > 6 else ""
        notes.append(f"not drawn (other coordinates; in the clearance panel): {', '.join(scene.hidden[:6])}{more}")
    if r.status != "solved":
        notes.append("clearance of the stored inputs replayed from the stored x0 (not a verified plan)")
    legend_kw = dict(fontsize=style.legend, framealpha=0.9, title="\n".join(notes) or None,
                     title_fontsize=style.legend)
    if style.paper:
        fig.legend(handles=handles + set_handles, loc="outside lower center", ncol=2, **legend_kw)
    else:
        fig.legend(handles=handles + set_handles, loc="lower center", ncol=3, **legend_kw)
    fig.suptitle(scene.title("plan and erosion", style), fontsize=style.title)
    return fig


def _view_panel(view, scene: Scene, series: ClearanceSeries, norm: Normalize, style: Style) -> None:
    """The 3-D view with its labels and title."""
    view.set_xlabel(scene.label(0))
    view.set_ylabel(scene.label(1))
    view.set_zlabel(scene.label(2))
    _view_3d(view, scene, series, norm, style)
    view.set_title("3-D view", fontsize=style.panel)


def _scene_handles(scene: Scene, style: Style) -> list:
    """Legend entries of the scene panels (short ones in the paper style)."""
    r, v = scene.result, scene.validation
    mid = TIME_CMAP(0.6)
    three_d = len(scene.axes) == 3
    short = style.paper
    handles = [Line2D([], [], color=mid, linewidth=style.line,
                      label="nominal path" if short else "nominal path (colour: time)"),
               Line2D([], [], color="green", marker="o", markeredgecolor="black", linestyle="none",
                      markersize=_marker(style), label="start"),
               Line2D([], [], color="gold", marker="*", markersize=1.5 * _marker(style), markeredgecolor="black",
                      linestyle="none", label="goal")]
    if scene.obstacles:
        solid = "obstacle (section)" if short else "obstacle (cross-section through the marked position)"
        grown = "grown by depth at closest approach" if short else "grown by its depth at its closest approach"
        handles += [Patch(color=OBSTACLE, alpha=0.85, label=solid if three_d else "obstacle"),
                    Line2D([], [], color=mid, linewidth=1.2,
                           label=grown + (", section through that position" if three_d and not short else ""))]
        if three_d:
            handles.append(Patch(color=OBSTACLE, alpha=0.18, label="shadow (projection)" if short else
                                 "obstacle's shadow (a path may pass above it)"))
    if r.workspace is not None and r.workspace.axes == scene.axes:
        handles.append(Patch(facecolor="none", edgecolor="black", linestyle="--", linewidth=0.8,
                             label="workspace" if short else "workspace boundary"))
    if v is not None:
        shown = min(MAX_CURVES, len(v.sample_paths))
        handles.append(Line2D([], [], color=SAMPLE, linewidth=0.8, label=f"{shown} sampled paths" if short else
                              f"stochastic paths ({shown} of {v.paths})"))
    return handles


def _collision_text(v: Validation, style: Style) -> str:
    c = v.collisions
    if style.paper:
        return f"{c.count} collisions in {v.paths} paths (95 % upper bound {c.cp_upper:.2g}, Monte Carlo)"
    return (f"{c.count} collisions in {v.paths} simulated paths (95 % Clopper-Pearson upper bound "
            f"{c.cp_upper:.3g}), Monte-Carlo verdict: {verdict_words(c.verdict)}")


def _at(t: float, grid: np.ndarray) -> int:
    """Index of the grid time nearest to t."""
    return int(np.argmin(np.abs(grid - t)))


def _nearest_point(o, z: np.ndarray) -> np.ndarray:
    """The point of obstacle ``o`` nearest to the point z (d,) (for a polytope, of a dense boundary sample)."""
    if o.shape == "sphere":
        away = z - o.center
        return o.center + o.radius * away / max(float(np.linalg.norm(away)), 1e-12)
    if o.shape == "polytope":
        v = polytope_vertices(o.G, o.h)
        w = np.random.default_rng(0).dirichlet(np.ones(len(v)), size=4000) @ v
        samples = np.vstack([v, w])
        return samples[np.argmin(np.linalg.norm(samples - z, axis=1))]
    return np.clip(z, o.lower, o.upper)


def _view_across(direction: np.ndarray, elev: float = 20.0, azim: float = -60.0) -> tuple[float, float]:
    """Camera angles (degrees) looking perpendicular to ``direction``, elevation nearest ``elev``.

    Among the camera directions perpendicular to ``direction`` (a circle), the
    one whose elevation is nearest to ``elev`` and, next, whose azimuth is
    nearest to ``azim`` is chosen.
    """
    w = direction / np.linalg.norm(direction)
    e1 = np.cross(w, [0.0, 0.0, 1.0] if abs(w[2]) < 0.9 else [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(w, e1)
    theta = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    cam = np.outer(np.cos(theta), e1) + np.outer(np.sin(theta), e2)
    elevs = np.degrees(np.arcsin(np.clip(cam[:, 2], -1.0, 1.0)))
    azims = np.degrees(np.arctan2(cam[:, 1], cam[:, 0]))
    turn = np.abs((azims - azim + 180.0) % 360.0 - 180.0)
    best = np.lexsort((turn, np.round(np.abs(elevs - elev), 1)))[0]
    return float(elevs[best]), float(azims[best])


def snapshots_figure(scene: Scene, times: list[float], style: Style = STYLES["default"]) -> Figure:
    """The sampled states at the given times around the nominal state and the erosion ball.

    Every panel is centred on the nominal state and shows the segment to the
    nearest drawn obstacle; 3-D panels use an orthographic view across that
    segment so that its length is seen undistorted.
    """
    r, v, axes = scene.result, scene.validation, list(scene.axes)
    three_d = len(axes) == 3
    unit = scene.unit()
    # The paper style puts 3-D panels in one column (side by side they would be too small to read).
    rows, cols = (len(times), 1) if style.paper and three_d else (1, len(times))
    fig = _figure(style, (5.0 * len(times), 5.9 if three_d else 5.6),
                  2.6 * len(times) + 0.8 if three_d else 3.0 if len(times) > 1 else 3.6, constrained=not three_d)
    erosion = np.interp(times, r.plan.t, r.erosion)
    for i, (t, depth) in enumerate(zip(times, erosion)):
        k = _at(t, v.sample_t)
        centre = v.nominal_fine_x[k, axes]
        cloud = v.sample_paths[:, k, axes]
        outside = int(np.sum(np.linalg.norm(cloud - centre, axis=1) > depth))
        now = float(v.sample_t[k])
        nearest = min((_nearest_point(where_at(o, now), centre) for o in scene.obstacles),
                      key=lambda p: float(np.linalg.norm(p - centre)), default=None)
        ax = _space_axes(fig, scene, rows, cols, i + 1)
        _draw_solid_obstacles(ax, scene, clip=True, t=now)
        ball = rounded_box(centre, centre, float(depth), resolution=96)
        if three_d:
            ax.plot_surface(*ball, color=NOMINAL, alpha=0.12, linewidth=0, edgecolor="none", shade=False,
                            rasterized=True)
        else:
            ax.add_patch(Polygon(ball, closed=True, facecolor=NOMINAL, alpha=0.12, edgecolor=NOMINAL))
        ax.scatter(*cloud.T, s=2 if style.paper else 5, color="black", alpha=0.45, linewidths=0, rasterized=True)
        _point(ax, centre, color=NOMINAL, s=20 if style.paper else 60, edgecolor="white", zorder=5)
        title = f"t = {v.sample_t[k]:.3g} s: depth {depth:.3g} {unit}"
        if nearest is not None:
            ax.plot(*np.column_stack([centre, nearest]), color="darkorange", linewidth=style.line * 0.8,
                    **({"axlim_clip": True} if three_d else {}))
            title += ("," if three_d or not style.paper else "\n") + \
                f" clearance {np.linalg.norm(nearest - centre):.3g} {unit}"
        title += (f", {outside}/{len(cloud)} outside" if three_d else f"\n{outside}/{len(cloud)} outside") \
            if style.paper else f"\n{outside} of {len(cloud)} sampled states outside the ball"
        reach = [float(depth), float(np.max(np.abs(cloud - centre)))]
        if nearest is not None:
            reach.append(min(float(np.linalg.norm(nearest - centre)), 2 * float(depth)))
        half = 1.15 * max(reach)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        if three_d:
            ax.set_zlim(centre[2] - half, centre[2] + half)
            ax.set_box_aspect((1, 1, 1))
            ax.set_proj_type("ortho")
            if nearest is not None and np.linalg.norm(nearest - centre) > 0:
                ax.view_init(*_view_across(nearest - centre))
        for axis in (ax.xaxis, ax.yaxis) + ((ax.zaxis,) if three_d else ()):
            axis.set_major_locator(MaxNLocator(3 if style.paper else 4))
        ax.set_title(title, fontsize=style.panel)
    handles = [Line2D([], [], color="black", marker="o", linestyle="none", markersize=0.45 * _marker(style),
                      alpha=0.6, label=f"stochastic states ({len(v.sample_paths)} of {v.paths})"),
               Line2D([], [], color=NOMINAL, marker="o", linestyle="none", markersize=_marker(style),
                      label="nominal state"),
               Patch(color=NOMINAL, alpha=0.25, label="ball of the erosion depth"),
               Line2D([], [], color="darkorange", linewidth=1.8, label="to the nearest obstacle"),
               Patch(color=OBSTACLE, alpha=0.85, label="obstacle")]
    fig.suptitle(scene.title("states at fixed times", style), fontsize=style.title)
    if style.paper and three_d:
        height = fig.get_figheight()
        fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=style.legend, framealpha=0.9)
        fig.subplots_adjust(left=0.08, right=0.88, bottom=0.55 / height + 0.03, top=1 - 0.62 / height, hspace=0.3)
    elif style.paper:
        fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=style.legend, framealpha=0.9)
    else:
        fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=style.legend, framealpha=0.9)
        fig.subplots_adjust(bottom=0.14, top=0.76 if three_d else 0.74, wspace=0.3)
    return fig


def tube_figure(scene: Scene, style: Style = STYLES["default"]) -> Figure:
    """Sampled deviations against the tube radius and against the erosion depth."""
    fig = _tube_panels(scene, style, _tube_series(scene, style))
    _plan_rates(fig.axes[0], scene.result, style)
    return fig


def _tube_series(scene: Scene, style: Style) -> list:
    """The two panels' data: ``(values (k, M), bound (N+1,), what, bound label, y label)`` each."""
    r, v = scene.result, scene.validation
    dev = v.sample_paths - v.nominal_fine_x[None]
    if r.agents is not None:
        return _agent_tube_series(scene, dev)
    P = r.contraction.metric
    sets = [(o.axes, r.scales[o.name]) for o in r.obstacles]
    if r.workspace is not None:
        sets.append((r.workspace.axes, r.scales["workspace"]))
    scale_set = max(sets, key=lambda s: s[1])[0] if sets else tuple(range(r.loop.n))
    C = selector(scale_set, r.loop.n)
    names = tuple(r.loop.state_names[i] for i in scale_set)
    return [
        (_p_norm(dev, P), r.radius, r"$\|X_t - x_t\|_P$", r"tube radius $r_P(t)$",
         "deviation, metric P" if style.paper else "deviation in the metric P (state units)"),
        (np.linalg.norm(dev @ C.T, axis=-1), r.erosion, rf"$\|X_t - x_t\|$ in {', '.join(names)}",
         "erosion depth", f"deviation in {', '.join(names)} ({scene.unit(names)})"),
    ]


def _plan_rates(ax, r: Result, style: Style) -> None:
    """The rate certified over each window of the plan's tube, and the constant rate the radius uses, on a twin axis.

    Drawn only when the windows' rates vary (docs/theory.md §4.7); the radius uses their largest.
    """
    d = r.contraction.details
    rates = np.asarray(d.get("plan_window_rates", []), float)
    if rates.size < 2 or np.ptp(rates) <= 1e-9 * max(1.0, float(np.abs(rates).max())):
        return
    edges = np.asarray(d["plan_window_edges"], float)
    twin = ax.twinx()
    twin.step(edges, np.append(rates, rates[-1]), where="post", color="tab:green", linewidth=style.line * 0.6,
              label="rate certified per window of the plan's tube")
    twin.axhline(r.contraction.rate, color="tab:green", linestyle="--", linewidth=style.line * 0.5,
                 label=f"rate used, c = {r.contraction.rate:+.4g} 1/s")
    twin.set_ylabel("contraction rate (1/s)", color="tab:green")
    twin.legend(loc="lower right", fontsize=style.legend, framealpha=0.9)
    if not style.paper:
        ax.figure.subplots_adjust(wspace=0.32)


def _agent_tube_series(scene: Scene, dev: np.ndarray) -> list:
    """The tube panels of per-agent tubes: every agent against its own radius, and the widest set's depth."""
    r, v = scene.result, scene.validation
    a = r.agents
    radius = a.radius(v.sample_t)  # (k, M)
    ratio = np.max([_p_norm(dev[..., list(m)], c.metric) / radius[i]
                    for i, (m, c) in enumerate(zip(a.states, a.contractions))], axis=0)
    widest = max(r.sets, key=lambda st: float(r.depth(st.name, r.plan.t[-1:])[0]))
    names = tuple(r.loop.state_names[i] for i in widest.axes)
    return [
        (ratio, np.ones_like(r.plan.t), r"$\max_a \|X_a - x_a\|_{P_a} / r_a(t)$", "each agent's own tube",
         "largest agent's deviation / its radius"),
        (np.linalg.norm(dev @ widest.selector(r.loop.n).T, axis=-1), r.depth(widest.name, r.plan.t),
         f"deviation in {widest.name}'s coordinates", f"erosion depth of {widest.name}",
         f"deviation in {', '.join(names)} ({scene.unit(names)})"),
    ]


def _tube_panel(ax, scene: Scene, style: Style, values: np.ndarray, bound: np.ndarray, what: str,
                bound_label: str, ylabel: str) -> None:
    """One panel of the tube figure: sampled values (k, M) on the fine grid against their bound at the nodes."""
    r, v = scene.result, scene.validation
    ax.add_collection(LineCollection([np.column_stack([v.sample_t, d]) for d in values[:MAX_CURVES * 2]],
                                     color=SAMPLE, linewidth=0.4, alpha=0.3, rasterized=True))
    ax.plot(v.sample_t, values.max(axis=0), color="black", linewidth=style.line * 0.45,
            label=f"largest of the {len(values)} sampled")
    ax.plot(r.plan.t, bound, color=OBSTACLE, linewidth=style.line, label=bound_label)
    ax.set_xlim(v.sample_t[0], v.sample_t[-1])
    ax.set_ylim(0, 1.1 * max(float(bound.max()), float(values.max())))
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    handles = [Line2D([], [], color=SAMPLE, linewidth=0.8, label=f"sampled {what}")] + handles
    if style.paper:
        ax.legend(handles=handles, loc="upper left", fontsize=style.legend, framealpha=0.9)
    else:
        ax.set_xlabel("time t (s)")
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2,
                  fontsize=style.legend, framealpha=0.9)


def _tube_panels(scene: Scene, style: Style, series: list) -> Figure:
    """The two panels of the tube figure: sampled values against their bound."""
    fig = _figure(style, (13, 5.2), 4.2)
    panels = fig.subplots(2, 1, sharex=True) if style.paper else fig.subplots(1, 2)
    for ax, item in zip(panels, series):
        _tube_panel(ax, scene, style, *item)
    panels[-1].set_xlabel("time t (s)")
    panels[0].set_title(_exits_text(scene), fontsize=style.panel)
    panels[1].set_title("in the obstacle coordinates" if style.paper else
                        "deviation in the obstacle coordinates against the erosion depth", fontsize=style.panel)
    fig.suptitle(scene.title("probabilistic tube", style), fontsize=style.title)
    if not style.paper:
        fig.subplots_adjust(left=0.06, right=0.98, bottom=0.27, top=0.8, wspace=0.18)
    return fig


def _exits_text(scene: Scene) -> str:
    """The tube exits among the sampled paths against what δ allows."""
    r, v = scene.result, scene.validation
    return f"{v.tube_exits.count} of {v.paths} paths leave the tube (δ allows {r.delta * v.paths:.3g})"


def _running_cost_panel(ax, v: Validation, style: Style) -> None:
    """The running cost of the deterministic path against the Monte-Carlo mean, its 95 % band and ± 1 std."""
    t, mean, std = v.sample_t, v.running_cost_mean, v.running_cost_std
    half = 1.96 * std / math.sqrt(v.paths)
    ax.fill_between(t, mean - std, mean + std, color=MEAN, alpha=0.12, linewidth=0, label="mean ± 1 std")
    ax.fill_between(t, mean - half, mean + half, color=MEAN, alpha=0.35, linewidth=0,
                    label=r"95 % CI of the mean (± 1.96 std/$\sqrt{N}$)")
    ax.plot(t, v.running_cost_nominal, color=OBSTACLE, linewidth=style.line * 0.9, label="deterministic path")
    ax.plot(t, mean, color=MEAN, linestyle="--", linewidth=style.line * 0.7, label=f"Monte-Carlo mean, N = {v.paths}")
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time t (s)")
    ax.set_ylabel(r"running cost $\ell$ (per s)" if style.paper else
                  r"running cost $\ell(x_t, u_t, x^{ref}_t)$ (cost per s)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=style.legend, framealpha=0.9)
    ax.set_title("running cost", fontsize=style.panel)


def cost_figure(scene: Scene, style: Style = STYLES["default"]) -> Figure:
    """Deterministic running cost against the Monte-Carlo mean, its 95 % band and the spread."""
    v = scene.validation
    fig = _figure(style, (13, 5.2), 4.4)
    ax, hist = fig.subplots(2, 1, height_ratios=[1.3, 1]) if style.paper else \
        fig.subplots(1, 2, width_ratios=[1.6, 1])
    _running_cost_panel(ax, v, style)
    hist.hist(v.path_costs_sample, bins=40, color=SAMPLE, alpha=0.7,
              label=f"{len(v.path_costs_sample)} sampled paths")
    hist.axvline(v.cost_deterministic, color=OBSTACLE, linewidth=style.line * 0.9,
                 label=f"deterministic $J_d$ = {v.cost_deterministic:.4g}")
    hist.axvline(v.cost.mean, color=MEAN, linestyle="--", linewidth=style.line * 0.7,
                 label=f"Monte-Carlo mean {v.cost.mean:.4g}")
    hist.axvspan(v.cost.low, v.cost.high, color=MEAN, alpha=0.3,
                 label=f"95 % CI [{v.cost.low:.4g}, {v.cost.high:.4g}]")
    hist.set_xlabel("total cost J of a path")
    hist.set_ylabel("sampled paths")
    hist.yaxis.set_major_locator(MaxNLocator(integer=True))
    hist.grid(True, alpha=0.3)
    hist.legend(loc="upper right", fontsize=style.legend, framealpha=0.9)
    hist.set_title("total cost", fontsize=style.panel)
    fig.suptitle(scene.title("cost", style), fontsize=style.title)
    if not style.paper:
        fig.tight_layout(rect=(0, 0, 1, 0.92))
    return fig


def inputs_figure(scene: Scene, style: Style = STYLES["default"]) -> Figure:
    """The nominal applied input against its limits tightened by the input erosion, and the sampled ones.

    One panel per input with a finite applied limit. The nominal applied input
    ``w = u + K(x − x_ref)`` (or the nonlinear law's ``w(x, u, x_ref)``) is drawn on the grid of the solver's witness; the
    plan keeps it within ``[lower + e(t), upper − e(t)]``, ``e`` the stored
    ``/tube/input_erosion`` (the deviation of the feedback on the tube's edge),
    so the applied input of a path inside the tube stays within the limits.
    """
    r, v = scene.result, scene.validation
    limits, input_erosion = r.inputs, r.input_erosion
    series = clearance_series(r)
    nominal = applied_inputs(r, series.t, series.x)
    sampled = applied_inputs(r, v.sample_t, v.sample_paths) if v is not None else None
    bounded = limits.applied_bounded
    fig = _figure(style, (10, 2.3 * len(bounded) + 1.6), 1.15 * len(bounded) + 1.0)
    panels = np.atleast_1d(fig.subplots(len(bounded), 1, sharex=True))
    for ax, i in zip(panels, bounded):
        lo, hi = limits.applied_lower[i], limits.applied_upper[i]
        e = input_erosion[:, i]
        t = r.plan.t
        if sampled is not None:
            ax.add_collection(LineCollection([np.column_stack([v.sample_t, w]) for w in sampled[:MAX_CURVES, :, i]],
                                             color=SAMPLE, linewidth=0.3, alpha=0.35, rasterized=True))
        for bound, tightened in ((lo, lo + e), (hi, hi - e)):
            if np.isfinite(bound):
                ax.axhline(bound, color="black", linewidth=style.line * 0.5)
                ax.fill_between(t, bound, tightened, color=OBSTACLE, alpha=0.15, linewidth=0)
                ax.plot(t, tightened, color=OBSTACLE, linewidth=style.line * 0.6)
        ax.plot(series.t, nominal[:, i], color=NOMINAL, linewidth=style.line * 0.7)
        values = [nominal[:, i]] + ([sampled[:, :, i].ravel()] if sampled is not None else [])
        finite = [b for b in (lo, hi) if np.isfinite(b)]
        low, high = min([float(np.min(a)) for a in values] + finite), max([float(np.max(a)) for a in values] + finite)
        pad = 0.06 * (high - low or 1.0)
        ax.set_ylim(low - pad, high + pad)
        ax.set_ylabel(f"applied {r.loop.input_names[i]}")
        ax.grid(True, alpha=0.3)
    panels[-1].set_xlim(r.plan.t[0], r.plan.t[-1])
    panels[-1].set_xlabel("time t (s)")
    handles = [Line2D([], [], color="black", linewidth=style.line * 0.5, label="applied-input limits"),
               Line2D([], [], color=OBSTACLE, linewidth=style.line * 0.6, label="tightened by the input erosion"),
               Patch(color=OBSTACLE, alpha=0.15, label="kept for the feedback on the tube's edge"),
               Line2D([], [], color=NOMINAL, linewidth=style.line * 0.7,
                      label="nominal u + K(x − x_ref)" if r.loop.is_linear else "nominal w(x, u, x_ref)")]
    title = None
    if sampled is not None:
        lower, upper = limits.applied_lower[bounded], limits.applied_upper[bounded]
        outside = np.any((sampled[:, :, bounded] < lower) | (sampled[:, :, bounded] > upper), axis=(1, 2))
        handles.append(Line2D([], [], color=SAMPLE, linewidth=0.8,
                              label=f"{min(MAX_CURVES, len(sampled))} sampled paths"))
        a = v.applied
        if a is None:  # a validation written before validate counted them
            title = f"{int(outside.sum())} of the {len(sampled)} stored sample paths leave a limit"
        elif style.paper:
            title = (f"{a.count} of {v.paths} paths leave a limit "
                     f"(95 % upper bound {a.cp_upper:.2g}, Monte Carlo)")
        else:  # validate's count over every simulated path, at the grid times
            title = (f"{a.count} of {v.paths} simulated paths leave a limit at a grid time "
                     f"(95 % upper bound {a.cp_upper:.3g}, Monte Carlo: {verdict_words(a.verdict)}); "
                     f"{int(outside.sum())} of the {len(sampled)} stored sample paths")
    if style.paper:
        fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=style.legend, framealpha=0.9,
                   title=title, title_fontsize=style.legend)
    else:
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=style.legend, framealpha=0.9, title=title,
                   title_fontsize=style.legend)
        fig.subplots_adjust(bottom=0.1 + 0.5 / (2.3 * len(bounded) + 1.6), top=1 - 0.75 / (2.3 * len(bounded) + 1.6))
    fig.suptitle(scene.title("applied inputs", style), fontsize=style.title)
    return fig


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
            _plane_panel(ax, scene, (0, 1), clearance_series(r), norm, style)
            ax.set_title(f"{r.name}: plan, obstacles grown by their depth at the closest approach",
                         fontsize=style.panel)
        elif name == "tube":
            _tube_panel(ax, scene, style, *_tube_series(scene, style)[0])
            ax.set_title(_exits_text(scene), fontsize=style.panel)
        else:
            _running_cost_panel(ax, scene.validation, style)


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
    written: list[Path] = []
    with figure_folder_lock(outdir):
        refuse_existing(targets, overwrite)  # again, with the writes: another run may have written them meanwhile
        for name in names:  # one at a time: a swarm's figures are large
            fig = draw_figure(scene, name, times, chosen)
            try:
                for s in suffixes:
                    save_figure(fig, outdir / f"{name}{s}", True, dpi, chosen, close=False)
                    written.append(outdir / f"{name}{s}")
            finally:
                plt.close(fig)
    return PlotReport(written, skipped)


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


def deviation_figure(exploration: TubeReport, name: str) -> Figure:
    """The paper's Fig. 1 style: simulated ``‖X_t − x_t‖`` of many paths under the radius.

    Two panels: the P-norm against ``r_P(t)`` and the deviation in the obstacle
    coordinates against the erosion depth.
    """
    k = exploration.tightness
    design = exploration.design
    t_nodes = exploration.t
    used = design.radius.bound
    series = [(k.norms_P, exploration.radius, r"$\|X_t - x_t\|_P$", rf"tube radius $r_P(t)$ ({used}, in use)"),
              (k.norms_C, exploration.erosion, r"$\|C(X_t - x_t)\|$, obstacle coordinates",
               f"erosion depth ({used}, in use)")]
    # Where both bounds apply, the other one's radius in the same metric, dashed (docs/theory.md §13.5).
    other = None
    if design.radius.gaussian is not None:
        name_other = "theorem1" if used == "gaussian" else "gaussian"
        other_radius = np.asarray(design.radius.using(name_other)(t_nodes), float)
        other = (name_other, other_radius, other_radius * design.scales_for(exploration.coordinates))
    fig, panels = plt.subplots(1, 2, figsize=(13, 5.0))
    for i, (ax, (values, bound, what, bound_label)) in enumerate(zip(panels, series)):
        ax.add_collection(LineCollection([np.column_stack([k.t, d]) for d in values], color=SAMPLE,
                                         linewidth=0.4, alpha=0.25, rasterized=True))
        ax.plot(t_nodes, bound, color=OBSTACLE, linewidth=2.2, label=bound_label)
        if other is not None:
            ax.plot(t_nodes, other[1 + i], color=OBSTACLE, linewidth=1.6, linestyle="--",
                    label=f"{other[0]} bound, same metric (not used)")
            bound = np.maximum(bound, other[1 + i])
        ax.plot([], [], color=SAMPLE, label=f"{what}, {len(values)} of {k.paths} simulated paths")
        ax.set_xlim(t_nodes[0], t_nodes[-1])
        ax.set_ylim(0, 1.1 * max(float(bound.max()), float(values.max()) if values.size else 0.0))
        ax.set_xlabel("time t (s)")
        ax.set_ylabel("deviation (state units)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8.5, framealpha=0.9)
    word = "empirical (1−δ)-quantile" if k.statistic_kind == "quantile" else "maximum over the paths"
    tightness = ", ".join(f"{b} {v / k.statistic:.3g}" for b, v in exploration.bound_erosions.items())
    panels[1].set_title(f"{word} of sup ‖C(X−x)‖ = {k.statistic:.4g}; erosion {exploration.erosion.max():.4g} "
                        f"(tightness {tightness})", fontsize=9.5)
    panels[0].set_title(f"{k.exits} of {k.paths} paths leave the tube (δ = {design.radius.delta:g})", fontsize=9.5)
    how = {"lmi": "certified (LMI)", "interval": "certified over the region"}.get(
        design.contraction.method, f"{design.contraction.method}, not certified")
    fig.suptitle(f"{name}: deviation process and probabilistic tube, c = {design.contraction.rate:+.4g} 1/s, {how}",
                 fontsize=10.5)
    fig.tight_layout()
    return fig


def tradeoff_figure(shares: np.ndarray, designs: list[Synthesis], given: GainAssessment | None, name: str,
                    given_label: str = "given K") -> Figure:
    """Erosion against the feedback's input share for synthesized gains (docs/theory.md §6.2), a given gain marked.

    Parameters
    ----------
    shares : ndarray, shape (k,)
        Input shares the gains were synthesized at, in (0, 1).
    designs : list of Synthesis
        One per share.
    given : GainAssessment or None
        A user's gain with its own erosion-optimal metric, drawn at its largest input share (and
        compared with the synthesized gain there when ``shares`` contains that share).
    name : str
        Scenario name for the title.
    given_label : str
        Legend text of the given gain.
    """
    erosion = np.array([d.design.erosion for d in designs])
    rate = np.array([d.design.rate for d in designs])
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.6))
    left.plot(shares, erosion, "o-", color=NOMINAL, label="synthesized K and P")
    right.plot(shares, rate, "o-", color=NOMINAL, label="synthesized K and P")
    if given is not None:
        x = float(given.input_shares.max())
        left.plot([x], [given.erosion], "D", color=OBSTACLE, markersize=9,
                  label=f"{given_label}: erosion {given.erosion:.4f} at share {x:.3f}")
        right.plot([x], [given.rate], "D", color=OBSTACLE, markersize=9, label=given_label)
        same = np.flatnonzero(np.isclose(shares, x, rtol=0, atol=1e-9))
        if same.size:  # annotated only where a gain was synthesized at exactly that share
            at = float(erosion[same[0]])
            left.annotate(f"synthesized at the same share: {at:.4f} ({100 * (1 - at / given.erosion):.1f} % "
                          "smaller)", (x, at), textcoords="offset points", xytext=(-30, 60), fontsize=8.5,
                          ha="center", arrowprops=dict(arrowstyle="->", color=SAMPLE))
    left.set_ylabel("largest erosion depth over [0, T] (obstacle coordinates)")
    right.set_ylabel("certified contraction rate c = $\\mu_P(A + BK)$ (1/s)")
    for ax in (left, right):
        ax.set_xlabel("feedback's share of the applied half-range on the tube's edge")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8.5, framealpha=0.9)
    fig.suptitle(f"{name}: gain and metric designed together, erosion against actuator use", fontsize=10.5)
    fig.tight_layout()
    return fig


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
