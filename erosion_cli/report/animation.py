"""``erosion plot --animate``: the scene over time, with the obstacles where they are (docs/theory.md §10.5).

Each frame is one time t: every drawn obstacle where it is at t (a moving one
follows its motion), the nominal path (faint) with the nominal state at t, the
ball of the erosion depth around it (the tube's extent in the obstacles'
coordinates), and the sampled paths of ``erosion validate`` up to t with their
states at t. A GIF through matplotlib's Pillow writer; an MP4 as well where
ffmpeg is present.
"""

from __future__ import annotations

import os
from pathlib import Path

from .style import MAX_CURVES, NOMINAL, SAMPLE, STYLES  # before pyplot: it chooses the backend

import numpy as np
from matplotlib import animation
from matplotlib import pyplot as plt

from ..geometry.outlines import rounded_box
from .figure_data import clearance_series
from ..geometry.sets import moves
from .scene import Scene, build_scene, draw_ends, draw_solid_obstacles, set_limits, space_axes
from .figures import figure_folder_lock, refuse_existing
from ..io.results import load_result

#: Frames of an animation, and its frame rate (frames per second).
FRAMES = 60
FPS = 12


def animation_times(T: float, frames: int = FRAMES) -> np.ndarray:
    """The frame times (frames,), seconds, from 0 to T."""
    return np.linspace(0.0, T, frames)


def _frame(ax, scene: Scene, t: float, fine_t: np.ndarray, nominal: np.ndarray, samples: np.ndarray | None,
           erosion: float, limits: np.ndarray) -> None:
    """Draw the scene at time t on cleared axes."""
    axes = list(scene.axes)
    three_d = len(axes) == 3
    ax.cla()
    draw_solid_obstacles(ax, scene, t=t)
    k = int(np.argmin(np.abs(fine_t - t)))
    ax.plot(*nominal[:, axes].T, color=NOMINAL, alpha=0.35, linewidth=1.0)
    ax.plot(*nominal[:k + 1, axes].T, color=NOMINAL, linewidth=2.0)
    if samples is not None:
        for path in samples:
            ax.plot(*path[:k + 1:max(1, k // 200 + 1), axes].T, color=SAMPLE, alpha=0.25, linewidth=0.4)
        ax.scatter(*samples[:, k, axes].T, s=4, color="black", alpha=0.5, linewidths=0)
    centre = nominal[k, axes]
    ball = rounded_box(centre, centre, float(erosion), resolution=48)
    if three_d:
        ax.plot_surface(*ball, color=NOMINAL, alpha=0.15, linewidth=0, shade=False)
    else:
        ax.fill(*ball.T, color=NOMINAL, alpha=0.15)
    draw_ends(ax, scene.start, scene.goal, STYLES["default"])
    for i, axis in enumerate("xyz"[:len(axes)]):
        getattr(ax, f"set_{axis}lim")(*limits[i])
        getattr(ax, f"set_{axis}label")(scene.label(i))
    moving = ", obstacles moving" if any(moves(o) for o in scene.obstacles) else ""
    ax.set_title(f"{scene.result.name}: t = {t:.2f} s{moving}\nnominal, erosion ball (depth {erosion:.3g}) and "
                 f"{0 if samples is None else len(samples)} sampled paths", fontsize=9)


def write_animation(results: str | Path, output: str | Path, overwrite: bool = False, frames: int = FRAMES,
                    fps: int = FPS) -> list[Path]:
    """Write the animation of a result file: ``output`` (a .gif), and next to it an .mp4 where ffmpeg is present.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    OutputExists
        If a target exists and ``overwrite`` is not set; nothing is written then.
    """
    r = load_result(results)
    scene = build_scene(r, r.validation)
    gif = Path(output).with_suffix(".gif")
    targets = [gif] + ([gif.with_suffix(".mp4")] if animation.writers.is_available("ffmpeg") else [])
    refuse_existing(targets, overwrite)  # before drawing: fail fast
    series = clearance_series(r)
    v = r.validation
    fine_t, nominal = (v.sample_t, v.nominal_fine_x) if v is not None else (series.t, series.x)
    samples = v.sample_paths[:min(MAX_CURVES, 40)] if v is not None else None
    times = animation_times(float(r.plan.t[-1]), frames)
    erosion = np.interp(times, r.plan.t, r.erosion)
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = space_axes(fig, scene, 1, 1, 1)
    points = [nominal[:, list(scene.axes)]] + ([samples[:, :, list(scene.axes)].reshape(-1, len(scene.axes))]
                                               if samples is not None else [])
    set_limits(ax, scene, tuple(range(len(scene.axes))), np.vstack(points))
    limits = np.array([ax.get_xlim(), ax.get_ylim()] + ([ax.get_zlim()] if len(scene.axes) == 3 else []))
    anim = animation.FuncAnimation(fig, lambda i: _frame(ax, scene, float(times[i]), fine_t, nominal, samples,
                                                         float(erosion[i]), limits), frames=len(times))
    written = []
    try:
        with figure_folder_lock(gif.parent):
            refuse_existing(targets, overwrite)  # again, with the writes: another run may have written them meanwhile
            for target in targets:
                tmp = target.with_name(f".{target.stem}.partial{target.suffix}")  # the writers go by the suffix
                try:
                    writer = animation.PillowWriter(fps=fps) if target.suffix == ".gif" else \
                        animation.FFMpegWriter(fps=fps)
                    anim.save(str(tmp), writer=writer, dpi=80)
                    os.replace(tmp, target)
                finally:
                    if tmp.exists():
                        tmp.unlink()
                written.append(target)
    finally:
        plt.close(fig)
    return written
