"""The space figures: ``scene`` (the plan and its erosion, with the clearance panel) and ``snapshots``."""

from __future__ import annotations


from .style import MAX_CURVES, NOMINAL, OBSTACLE, SAMPLE, STYLES, TIME_CMAP, Style, marker_size, new_figure

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon
from matplotlib.ticker import MaxNLocator

from .figure_data import ClearanceSeries, clearance_series
from ..geometry.outlines import rounded_box
from ..geometry.surfaces import nearest_point
from .wording import collision_text

from .scene import (Scene, draw_point, draw_solid_obstacles, plane_panel, space_axes, view_3d, where_at,
                    widest_plane)
from .clearance import clearance_panel


def scene_figure(scene: Scene, style: Style = STYLES["default"]) -> Figure:
    """Obstacles, their erosion at each one's closest approach, the nominal path coloured by time, the
    sampled paths, and the clearance of every set against its erosion depth.

    Layouts: 2-D: the scene beside (paper: above) the clearance panel. 3-D: the
    3-D view beside the projection on the plane of the path's largest spread
    (:func:`widest_plane`), above the clearance panel; ``full``: the 3-D view and
    the clearance panel above the three projections; ``paper``: the three
    projections and the clearance panel, 2 × 2.
    """
    r = scene.result
    series = clearance_series(r)
    norm = Normalize(float(r.plan.t[0]), float(r.plan.t[-1]))
    three_d = len(scene.axes) == 3
    fig, plane_axes, strip, planes = _scene_layout(scene, series, norm, style)
    for ax, dims in zip(plane_axes, planes):
        plane_panel(ax, scene, dims, series, norm, style)
        if three_d:
            ax.set_title(f"{scene.names[dims[0]]}, {scene.names[dims[1]]}" if style.paper else
                         f"projection on {scene.names[dims[0]]}, {scene.names[dims[1]]}", fontsize=style.panel)
    set_handles = clearance_panel(strip, scene, series, norm, style)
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
    _scene_legend(fig, scene, style, set_handles)
    fig.suptitle(scene.title("plan and erosion", style), fontsize=style.title)
    return fig


def _scene_layout(scene: Scene, series: ClearanceSeries, norm: Normalize, style: Style) -> tuple:
    """The scene figure's panels (the 3-D view drawn): ``(figure, plane axes, clearance axes, planes)``."""
    r, three_d = scene.result, len(scene.axes) == 3
    planes = [(0, 1), (0, 2), (1, 2)] if three_d else [(0, 1)]
    if not three_d:
        fig = new_figure(style, (14, 7.2), 5.8)
        grid = fig.add_gridspec(2, 1, height_ratios=[1.5, 1]) if style.paper else \
            fig.add_gridspec(1, 2, width_ratios=[1, 1.15], wspace=0.22)
        plane_axes = [fig.add_subplot(grid[0])]
        strip = fig.add_subplot(grid[1])
    elif style.paper:
        fig = new_figure(style, (0, 0), 4.6)
        grid = fig.add_gridspec(2, 2)
        plane_axes = [fig.add_subplot(grid[i // 2, i % 2]) for i in range(3)]
        strip = fig.add_subplot(grid[1, 1])
    elif style.full:
        fig = new_figure(style, (15, 11.5), 0)
        grid = fig.add_gridspec(2, 3, height_ratios=[1.15, 1], hspace=0.16, wspace=0.3)
        _view_panel(fig.add_subplot(grid[0, :2], projection="3d"), scene, series, norm, style)
        strip = fig.add_subplot(grid[0, 2])
        plane_axes = [fig.add_subplot(grid[1, i]) for i in range(3)]
    else:
        fig = new_figure(style, (14, 11), 0)
        grid = fig.add_gridspec(2, 2, height_ratios=[1.3, 1], hspace=0.2, wspace=0.15)
        _view_panel(fig.add_subplot(grid[0, 0], projection="3d"), scene, series, norm, style)
        planes = [widest_plane(r.plan.x[:, list(scene.axes)])]
        plane_axes = [fig.add_subplot(grid[0, 1])]
        strip = fig.add_subplot(grid[1, :])
    return fig, plane_axes, strip, planes


def _scene_legend(fig: Figure, scene: Scene, style: Style, set_handles: list) -> None:
    """The scene figure's legend: the scene's entries and the sets', under notes on what is not drawn."""
    r, v = scene.result, scene.validation
    handles = _scene_handles(scene, style)
    notes = [collision_text(v, style.paper)] if v is not None else []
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


def _view_panel(view, scene: Scene, series: ClearanceSeries, norm: Normalize, style: Style) -> None:
    """The 3-D view with its labels and title."""
    view.set_xlabel(scene.label(0))
    view.set_ylabel(scene.label(1))
    view.set_zlabel(scene.label(2))
    view_3d(view, scene, series, norm, style)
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
                      markersize=marker_size(style), label="start"),
               Line2D([], [], color="gold", marker="*", markersize=1.5 * marker_size(style), markeredgecolor="black",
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


def _at(t: float, grid: np.ndarray) -> int:
    """Index of the grid time nearest to t."""
    return int(np.argmin(np.abs(grid - t)))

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
    r, three_d = scene.result, len(scene.axes) == 3
    # The paper style puts 3-D panels in one column (side by side they would be too small to read).
    rows, cols = (len(times), 1) if style.paper and three_d else (1, len(times))
    fig = new_figure(style, (5.0 * len(times), 5.9 if three_d else 5.6),
                     2.6 * len(times) + 0.8 if three_d else 3.0 if len(times) > 1 else 3.6, constrained=not three_d)
    erosion = np.interp(times, r.plan.t, r.erosion)
    for i, (t, depth) in enumerate(zip(times, erosion)):
        _snapshot_panel(fig, scene, (rows, cols, i + 1), t, float(depth), style)
    _snapshot_legend(fig, scene, style)
    return fig


def _snapshot_panel(fig: Figure, scene: Scene, position: tuple[int, int, int], t: float, depth: float,
                    style: Style) -> None:
    """One panel of the snapshots figure: the sampled states at time t (s) around the nominal state, the ball
    of the erosion ``depth`` and the segment to the nearest obstacle, at subplot ``position``."""
    v, axes = scene.validation, list(scene.axes)
    three_d = len(axes) == 3
    unit = scene.unit()
    k = _at(t, v.sample_t)
    centre = v.nominal_fine_x[k, axes]
    cloud = v.sample_paths[:, k, axes]
    outside = int(np.sum(np.linalg.norm(cloud - centre, axis=1) > depth))
    now = float(v.sample_t[k])
    nearest = min((nearest_point(where_at(o, now), centre) for o in scene.obstacles),
                  key=lambda p: float(np.linalg.norm(p - centre)), default=None)
    ax = space_axes(fig, scene, *position)
    draw_solid_obstacles(ax, scene, clip=True, t=now)
    ball = rounded_box(centre, centre, float(depth), resolution=96)
    if three_d:
        ax.plot_surface(*ball, color=NOMINAL, alpha=0.12, linewidth=0, edgecolor="none", shade=False,
                        rasterized=True)
    else:
        ax.add_patch(Polygon(ball, closed=True, facecolor=NOMINAL, alpha=0.12, edgecolor=NOMINAL))
    ax.scatter(*cloud.T, s=2 if style.paper else 5, color="black", alpha=0.45, linewidths=0, rasterized=True)
    draw_point(ax, centre, color=NOMINAL, s=20 if style.paper else 60, edgecolor="white", zorder=5)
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


def _snapshot_legend(fig: Figure, scene: Scene, style: Style) -> None:
    """The snapshots figure's legend and margins."""
    v, three_d = scene.validation, len(scene.axes) == 3
    handles = [Line2D([], [], color="black", marker="o", linestyle="none", markersize=0.45 * marker_size(style),
                      alpha=0.6, label=f"stochastic states ({len(v.sample_paths)} of {v.paths})"),
               Line2D([], [], color=NOMINAL, marker="o", linestyle="none", markersize=marker_size(style),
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
