"""The figures' looks: colours, sizes, the three styles, and the matplotlib backend.

Files are drawn without a display; a backend the user chose (pyplot imported
first, as in a notebook, or MPLBACKEND, as Jupyter sets it) is kept: switching
to Agg would stop a notebook from showing its figures. Every figure module
imports this one before pyplot, so the choice is made first.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

import matplotlib

if "matplotlib.pyplot" not in sys.modules and "MPLBACKEND" not in os.environ:
    matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)
import numpy as np  # noqa: E402
from matplotlib import colormaps  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..errors import InputError  # noqa: E402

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
#: Points per sampled path drawn in the space figures (a stride of the fine grid; the curves look the same).
CURVE_POINTS = 800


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


def new_figure(style: Style, default_size: tuple[float, float], paper_height: float, constrained: bool = True) -> Figure:
    """A new figure: ``default_size`` (inches), or PAPER_WIDTH × ``paper_height`` (with constrained layout
    unless ``constrained`` is False: it does not see the labels of 3-D axes)."""
    if style.paper:
        return plt.figure(figsize=(PAPER_WIDTH, paper_height), layout="constrained" if constrained else None)
    return plt.figure(figsize=default_size)


def marker_size(style: Style) -> float:
    """Legend marker size, points."""
    return 4.0 if style.paper else 7.0
