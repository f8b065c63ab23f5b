"""The clearance panel: every set's distance to the nominal path against its erosion depth over time."""

from __future__ import annotations


from .style import LABELLED, OBSTACLE, SAMPLE, SET_COLOURS, TIME_CMAP, Style, marker_size

import numpy as np
from matplotlib.colors import Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .figure_data import ClearanceSeries

from .scene import Scene, axis_names, closest_approaches


def clearance_panel(ax, scene: Scene, series: ClearanceSeries, norm: Normalize, style: Style) -> list:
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
    far = _labelled_curves(ax, series, sorted(nearest, key=lambda i: t[approach[i]]), approach, norm, style,
                           common, (bottom, top), width)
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
    handles.append(_least_handle(scene, series, approach, gaps, style))
    if far:
        handles.append(Patch(facecolor="none", edgecolor="none", label=f"farther than shown: {', '.join(far)}"))
    ax.set_ylim(bottom, top)
    units = {scene.unit(axis_names(r, a)) for a in series.axes}
    ax.set_ylabel(f"distance to the set ({units.pop() if len(units) == 1 else 'set coordinates'})")
    return handles


def _least_handle(scene: Scene, series: ClearanceSeries, approach: np.ndarray, gaps: np.ndarray, style: Style):
    """The legend entry of the closest approaches, naming the set that comes nearest its depth and by how much."""
    t = series.t
    i = int(np.argmin(gaps))
    j = approach[i]
    unit = scene.unit(axis_names(scene.result, series.axes[i]))
    least = f"{series.names[i]}, {series.slack[i, j]:+.2g} {unit}" if style.paper else \
        f"{series.names[i]}, t = {t[j]:.3g} s, {series.slack[i, j]:+.2g} {unit} from its depth"
    return Line2D([], [], color=TIME_CMAP(0.6), marker="o", markeredgecolor="black", linestyle="none",
                  markersize=marker_size(style), label=f"closest approach\n(least: {least})" if style.paper else
                  f"closest approach of each set (least: {least})")


def _labelled_curves(ax, series: ClearanceSeries, chosen: list[int], approach: np.ndarray, norm: Normalize,
                     style: Style, common: bool, span: tuple[float, float], width: float) -> list[str]:
    """The ``chosen`` sets' distances (and their own depths unless ``common``) in colour, each labelled at its
    closest approach (``approach``, indices into ``series.t``); the names of those above the panel's ``span``."""
    t = series.t
    labels = _LabelPlacer(ax, t, span[0], span[1], style)
    far = []
    for rank, i in enumerate(chosen):
        j = approach[i]
        colour = SET_COLOURS[rank % len(SET_COLOURS)]
        ax.plot(t, series.distance[i], color=colour, linewidth=width)
        if not common:
            ax.plot(t, series.depth[i], color=colour, linewidth=width, linestyle="--")
        if series.distance[i, j] > span[1]:
            far.append(series.legends[i])
            continue
        ax.scatter([t[j]], [series.distance[i, j]], color=[TIME_CMAP(norm(t[j]))], s=14 if style.paper else 40,
                   edgecolors="black", linewidths=0.6, zorder=6)
        labels.place(series.legends[i], t[j], series.distance[i, j], colour)
    return far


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
