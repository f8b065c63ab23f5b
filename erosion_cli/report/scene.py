"""The scene every figure shares: the drawing coordinates, the obstacles, the paths, the planar and 3-D views."""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass

from .style import CURVE_POINTS, MAX_CURVES, OBSTACLE, SAMPLE, TIME_CMAP, Style

import matplotlib.pyplot as plt  # after .style: it chooses the backend
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from ..geometry.sets import moves
from ..geometry.surfaces import nearest_point, surface
from .wording import rate_short, rate_text
from .figure_data import ClearanceSeries
from ..geometry.outlines import rounded_box
from ..io.result import Result
from ..simulate.validation_data import Validation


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
            return f"{what} ({_delta_text(r.delta)}, {rate_short(r.contraction)}){failed}"
        failed = {"solved": "", "unverified": "  [UNVERIFIED: no guarantee]"}.get(r.status, "  [FAILED: last iterate]")
        return f"{r.name}: {what}  ({_delta_text(r.delta)}){failed}\n{rate_text(r.contraction)}"


def _delta_text(delta: float) -> str:
    exponent = math.log10(delta)
    if abs(exponent - round(exponent)) < 1e-9:
        return rf"$\delta = 10^{{{round(exponent)}}}$"
    return rf"$\delta = {delta:.3g}$"


def _drawing_axes(r: Result) -> tuple[int, ...]:
    """The coordinates of the space plots: the obstacles' most common set of 2 or 3 coordinates.

    Without such obstacles, the workspace's coordinates or the first two states;
    empty for a single state (no space plots then).
    """
    sets = [o.axes for o in r.obstacles if len(o.axes) in (2, 3) and o.solid]
    if sets:
        return Counter(sets).most_common(1)[0][0]
    if r.workspace is not None and len(r.workspace.axes) in (2, 3):
        return r.workspace.axes
    return (0, 1) if r.loop.n >= 2 else ()


def build_scene(result: Result, validation: Validation | None) -> Scene:
    """Choose the drawing coordinates and the obstacles' largest erosion depths."""
    axes = _drawing_axes(result)
    drawn = [o for o in result.obstacles if o.axes == axes and o.solid]
    if result.agents is not None:  # per-agent tubes: each set's own depth
        return Scene(result, validation, axes, drawn,
                     {st.name: float(np.max(result.depth(st.name, result.plan.t))) for st in result.sets})
    r_max = float(np.max(result.radius))
    return Scene(result, validation, axes, drawn, {name: scale * r_max for name, scale in result.scales.items()})


def space_axes(fig: Figure, scene: Scene, *position) -> plt.Axes:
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


def draw_solid_obstacles(ax, scene: Scene, clip: bool = False, t: float | dict | None = None) -> None:
    """The obstacles themselves, solid (3-D axes: surfaces; 2-D axes: filled outlines).

    An obstacle that moves is drawn where it is at time ``t`` (seconds; a dict gives a time per
    obstacle name), at t = 0 when no time is given.
    """
    for o in scene.obstacles:
        when = t.get(o.name, 0.0) if isinstance(t, dict) else (0.0 if t is None else t)
        o = where_at(o, when)
        if len(scene.axes) == 2:
            ax.add_patch(Polygon(o.outline((0, 1), 0.0), closed=True, facecolor=OBSTACLE, alpha=0.85,
                                 edgecolor="none"))
        elif (mesh := surface(o)).grid is None:
            ax.plot_trisurf(*mesh.vertices.T, triangles=mesh.triangles, color=OBSTACLE, alpha=0.85,
                            linewidth=0, antialiased=False, shade=True, rasterized=True)
        else:
            ax.plot_surface(*mesh.grid, color=OBSTACLE, alpha=0.85, linewidth=0,
                            edgecolor="none", shade=True, antialiased=False, axlim_clip=clip, rasterized=True)


def draw_curves(ax, paths: np.ndarray, **style) -> None:
    """Sampled paths (k, M, d), d = 2 or 3, as thin curves (rasterised in vector output)."""
    stride = max(1, paths.shape[1] // CURVE_POINTS)
    paths = np.concatenate([paths[:, ::stride], paths[:, -1:]], axis=1)
    if paths.shape[-1] == 3:
        for p in paths:
            ax.plot(*p.T, rasterized=True, **style)
    else:
        ax.add_collection(LineCollection(list(paths), rasterized=True, **style))


def draw_point(ax, xyz: np.ndarray, **style) -> None:
    ax.scatter(*[[c] for c in xyz], **style)


def time_path(ax, t: np.ndarray, path: np.ndarray, norm: Normalize, width: float) -> None:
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
    lo, hi = (b[dims] for b in o.bounding_box(depth))
    pad = 0.08 * float(np.max(hi - lo))
    return np.meshgrid(np.linspace(lo[0] - pad, hi[0] + pad, resolution),
                       np.linspace(lo[1] - pad, hi[1] + pad, resolution))


def draw_section(ax, o, point: np.ndarray, dims: tuple[int, int], depth: float, colour, width: float) -> None:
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


def plane_panel(ax, scene: Scene, dims: tuple[int, int], series: ClearanceSeries, norm: Normalize,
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
            ax.add_patch(Polygon(o.outline(dims, 0.0), closed=True, facecolor=OBSTACLE, alpha=0.18,
                                 edgecolor="none", zorder=2))
            draw_section(ax, o, point, dims, depth, colour, thin)
        else:
            ax.add_patch(Polygon(o.outline(dims, 0.0), closed=True, facecolor=OBSTACLE, alpha=0.85,
                                 edgecolor="none", zorder=2))
            ax.add_patch(Polygon(o.outline(dims, depth), closed=True, fill=False, edgecolor=colour,
                                 linewidth=thin, zorder=3))
            ax.plot(*np.column_stack([point, nearest_point(o, point)]), color=colour, linewidth=thin * 0.7,
                    linestyle=":", zorder=3)
        ax.scatter([point[dims[0]]], [point[dims[1]]], color=[colour], s=14 if style.paper else 40,
                   edgecolors="black", linewidths=0.6, zorder=6)
    if (box := workspace_box(scene)) is not None:
        ax.add_patch(Polygon(rounded_box(box[0][list(dims)], box[1][list(dims)], 0.0), closed=True, fill=False,
                             edgecolor="black", linestyle="--", linewidth=0.8))
    points = [r.plan.x[:, state], scene.start[list(dims)][None], scene.goal[list(dims)][None]]
    if v is not None:
        sample = v.sample_paths[:MAX_CURVES][:, :, state]
        draw_curves(ax, sample, color=SAMPLE, linewidth=0.3 if style.paper else 0.4, alpha=0.3, zorder=1)
        points.append(sample.reshape(-1, 2))
    time_path(ax, r.plan.t, r.plan.x[:, state], norm, style.line)
    draw_ends(ax, scene.start[list(dims)], scene.goal[list(dims)], style)
    set_limits(ax, scene, dims, np.vstack(points))
    if scene.unit() == "m":  # positions: true shapes; other coordinates have no common scale
        ax.set_aspect("equal", adjustable="box")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel(scene.label(dims[0]))
    ax.set_ylabel(scene.label(dims[1]))


def draw_ends(ax, start: np.ndarray, goal: np.ndarray, style: Style) -> None:
    """Start (green disk) and goal (gold star) markers."""
    small = style.paper
    draw_point(ax, start, color="green", s=22 if small else 60, marker="o", edgecolor="black", linewidths=0.6,
               zorder=7, gid="start")
    draw_point(ax, goal, color="gold", s=55 if small else 160, marker="*", edgecolor="black", linewidths=0.6, zorder=7,
               gid="goal")


def workspace_box(scene: Scene) -> tuple[np.ndarray, np.ndarray] | None:
    """The workspace's corners in the drawn coordinates, when it bounds exactly those (None otherwise)."""
    w = scene.result.workspace
    return (w.lower, w.upper) if w is not None and w.axes == scene.axes else None


def workspace_edges(ax, lower: np.ndarray, upper: np.ndarray) -> None:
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


def set_limits(ax, scene: Scene, dims, points: np.ndarray) -> None:
    """Limits holding the workspace, the obstacles grown by their largest depth and ``points`` (k, len(dims)),
    5 % padded."""
    dims = list(dims)
    T = float(scene.result.plan.t[-1])
    boxes = [tuple(b[dims] for b in where_at(o, t).bounding_box(scene.depth[o.name])) for o in scene.obstacles
             for t in ((0.0, T) if moves(o) else (0.0,))]
    if (box := workspace_box(scene)) is not None:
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


def view_3d(ax, scene: Scene, series: ClearanceSeries, norm: Normalize, style: Style) -> None:
    """The 3-D view: obstacles solid, the nominal path coloured by time with its closest approaches, the
    sampled paths, start and goal."""
    r, v, axes = scene.result, scene.validation, list(scene.axes)
    approach = dict(zip(series.names, closest_approaches(series)))
    draw_solid_obstacles(ax, scene, t={name: float(series.t[j]) for name, j in approach.items()})
    if (box := workspace_box(scene)) is not None:
        workspace_edges(ax, *box)
    points = [r.plan.x[:, axes]]
    if v is not None:
        sample = v.sample_paths[:MAX_CURVES][:, :, axes]
        draw_curves(ax, sample, color=SAMPLE, linewidth=0.4, alpha=0.3)
        points.append(sample.reshape(-1, 3))
    time_path(ax, r.plan.t, r.plan.x[:, axes], norm, style.line)
    drawn = [series.names.index(o.name) for o in scene.obstacles]
    at = closest_approaches(series)[drawn]
    ax.scatter(*series.x[at][:, axes].T, c=series.t[at], cmap=TIME_CMAP, norm=norm, s=40, edgecolors="black",
               linewidths=0.6, depthshade=False, zorder=6)
    draw_ends(ax, scene.start, scene.goal, style)
    set_limits(ax, scene, (0, 1, 2), np.vstack(points))


def axis_names(r: Result, axes: tuple[int, ...]) -> tuple[str, ...]:
    return tuple(r.loop.state_names[i] for i in axes)
