"""Figures of other commands: ``erosion tube``'s deviation process and the gain-synthesis trade-off."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .wording import rate_words
from .style import NOMINAL, OBSTACLE, SAMPLE

import matplotlib.pyplot as plt  # after .style: it chooses the backend
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure


if TYPE_CHECKING:
    from ..tube.synthesis import GainAssessment, Synthesis
    from ..pipeline.tube_report import TubeReport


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
    how = rate_words(design.contraction.method)  # erosion tube has no plan: a region's rate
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
