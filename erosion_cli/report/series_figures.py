"""The time-series figures of a validated plan: ``tube``, ``cost`` and ``inputs``."""

from __future__ import annotations

import math

from .style import MAX_CURVES, MEAN, NOMINAL, OBSTACLE, SAMPLE, STYLES, Style, new_figure

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from .figure_data import applied_inputs, clearance_series
from .wording import applied_exits_text, exits_text, mean_interval_text, normal_band_text
from ..io.results import Result
from ..simulate.validation_data import Validation
from ..tube.radius import selector

from .scene import Scene

#: Half-width of the running cost's band about its Monte-Carlo mean, in standard errors.
RUNNING_COST_Z = 1.96


def _p_norm(dev: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``sqrt(dᵀ P d)`` over the last axis."""
    return np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", dev, P, dev), 0.0))


def tube_figure(scene: Scene, style: Style = STYLES["default"]) -> Figure:
    """Sampled deviations against the tube radius and against the erosion depth."""
    fig = _tube_panels(scene, style, tube_series(scene, style))
    _plan_rates(fig.axes[0], scene.result, style)
    return fig


def tube_series(scene: Scene, style: Style) -> list:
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


def tube_panel(ax, scene: Scene, style: Style, values: np.ndarray, bound: np.ndarray, what: str,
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
    fig = new_figure(style, (13, 5.2), 4.2)
    panels = fig.subplots(2, 1, sharex=True) if style.paper else fig.subplots(1, 2)
    for ax, item in zip(panels, series):
        tube_panel(ax, scene, style, *item)
    panels[-1].set_xlabel("time t (s)")
    panels[0].set_title(exits_text(scene.validation, scene.result.delta), fontsize=style.panel)
    panels[1].set_title("in the obstacle coordinates" if style.paper else
                        "deviation in the obstacle coordinates against the erosion depth", fontsize=style.panel)
    fig.suptitle(scene.title("probabilistic tube", style), fontsize=style.title)
    if not style.paper:
        fig.subplots_adjust(left=0.06, right=0.98, bottom=0.27, top=0.8, wspace=0.18)
    return fig


def running_cost_panel(ax, v: Validation, style: Style) -> None:
    """The running cost of the deterministic path against the Monte-Carlo mean, its normal band of ± z standard
    errors (z = :data:`RUNNING_COST_Z`) and ± 1 std."""
    t, mean, std = v.sample_t, v.running_cost_mean, v.running_cost_std
    half = RUNNING_COST_Z * std / math.sqrt(v.paths)
    ax.fill_between(t, mean - std, mean + std, color=MEAN, alpha=0.12, linewidth=0, label="mean ± 1 std")
    ax.fill_between(t, mean - half, mean + half, color=MEAN, alpha=0.35, linewidth=0,
                    label=normal_band_text(RUNNING_COST_Z))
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
    """Deterministic running cost against the Monte-Carlo mean, its band and the spread; the total cost's
    histogram with the mean's confidence interval."""
    v = scene.validation
    fig = new_figure(style, (13, 5.2), 4.4)
    ax, hist = fig.subplots(2, 1, height_ratios=[1.3, 1]) if style.paper else \
        fig.subplots(1, 2, width_ratios=[1.6, 1])
    running_cost_panel(ax, v, style)
    hist.hist(v.path_costs_sample, bins=40, color=SAMPLE, alpha=0.7,
              label=f"{len(v.path_costs_sample)} sampled paths")
    hist.axvline(v.cost_deterministic, color=OBSTACLE, linewidth=style.line * 0.9,
                 label=f"deterministic $J_d$ = {v.cost_deterministic:.4g}")
    hist.axvline(v.cost.mean, color=MEAN, linestyle="--", linewidth=style.line * 0.7,
                 label=f"Monte-Carlo mean {v.cost.mean:.4g}")
    hist.axvspan(v.cost.low, v.cost.high, color=MEAN, alpha=0.3,
                 label=mean_interval_text(v.cost.low, v.cost.high, 4))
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
    fig = new_figure(style, (10, 2.3 * len(bounded) + 1.6), 1.15 * len(bounded) + 1.0)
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
        title = applied_exits_text(v, int(outside.sum()), len(sampled), style.paper)
    if style.paper:
        fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=style.legend, framealpha=0.9,
                   title=title, title_fontsize=style.legend)
    else:
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=style.legend, framealpha=0.9, title=title,
                   title_fontsize=style.legend)
        fig.subplots_adjust(bottom=0.1 + 0.5 / (2.3 * len(bounded) + 1.6), top=1 - 0.75 / (2.3 * len(bounded) + 1.6))
    fig.suptitle(scene.title("applied inputs", style), fontsize=style.title)
    return fig
