"""``reference_error: auto``: the smallest tracking-error box that holds its own tube (docs/theory.md §4.8).

The certified rate grows with the tracking-error box ``b`` (a larger box holds
more Jacobians), the tube grows with the rate, and the box must hold the tube
with room for the plan's own ``x_ref − x``: a fixed point ``b → c(b) → r(T; c(b))``.
From the zero box, each iteration certifies the rate over the current box and
asks for ``need = (1 + ROOM) · r_P(T) sqrt(diag P⁻¹) + speed·h/2 + a h²/8`` per
component (the tube's extent at its widest, the room, half the state's motion over
one interval while the reference is held, and the bow of §4.5); the next box
is the larger of the box and ``GROWTH · need``. The box *closes* when ``need ≤ b``:
then the tube of the rate certified over the box fits inside it, which is all
§4.5 asks. The box only grows, so the iteration stops at the first box that
closes. When none closes, the visited box where the tube alone (``r_P(T) sqrt(diag P⁻¹)
+ a h²/8``, what the OCP's rows and the check before the solve need with no room for the
plan's own error) fits best is used if it fits there: the need's room and motion terms are an
estimate for the worst speed in the box, which the plan may avoid where its tube is
widest. Otherwise the search reports the best ratio ``max(need / b)`` it reached.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from .contraction import Contraction
from .region import Region

#: Share of the tube's extent at T added for the plan's own tracking error ``x_ref − x`` inside the
#: box (earlier the tube is narrower and leaves more room).
ROOM = 0.05

#: Each new box is this factor above what the last one needed, so that the iteration closes in
#: finitely many steps when the map ``b → need(b)`` has a fixed point it approaches from below.
GROWTH = 1.02

#: Largest number of certified rates the search computes.
MAX_ITERATIONS = 12


@dataclass(frozen=True)
class SizedBox:
    """The outcome of the search.

    Attributes
    ----------
    region : Region
        The last box tried (the closed one when ``closed``).
    contraction : Contraction or None
        Its certified rate (None when its rate could not be certified).
    closed : bool
        Whether the tube of ``region``'s rate fits inside it (with the room, or alone: ``room``).
    half_widths : list of list of float
        The half-width of the error box per iteration (n each).
    rates : list of float
        The rate certified over each box, 1/s.
    ratios : list of float
        ``max_i need_i / b_i`` per iteration (≤ 1 closes).
    seconds : float
    tube_ratios : list of float
        ``max_i (pad_i + bow_i) / b_i`` per iteration: the tube alone, without the room.
    index : int
        The iteration whose box is ``region``.
    room : bool
        Whether that box also leaves the estimated room (``ratios[index] ≤ 1``); False when only the
        tube fits (``tube_ratios[index] ≤ 1``) or nothing closed.
    """

    region: Region
    contraction: Contraction | None
    closed: bool
    half_widths: list
    rates: list
    ratios: list
    seconds: float
    tube_ratios: list
    index: int
    room: bool

    @property
    def best_ratio(self) -> float:
        return float(min(self.ratios)) if self.ratios else float("inf")

    def details(self) -> dict:
        """The search as result-file attributes (``/contraction``)."""
        return {"error_box": "auto", "error_box_iterations": len(self.rates), "error_box_rates": self.rates,
                "error_box_ratios": self.ratios, "error_box_half_width": self.half_widths[self.index],
                "error_box_seconds": self.seconds, "error_box_tube_ratios": self.tube_ratios,
                "error_box_index": self.index, "error_box_room": self.room}


def size_error_box(base: Region, h: float, certify: Callable[[Region], Contraction],
                   radius_T: Callable[[Contraction], float], bounds: Callable[[Region], Region] | None = None,
                   max_iterations: int = MAX_ITERATIONS) -> SizedBox:
    """Search the smallest symmetric error box that holds the tube of the rate certified over it.

    Parameters
    ----------
    base : Region
        The state and input boxes; its error box is ignored.
    h : float
        Control interval, s (half the motion ``speed·h`` over an interval and the bow ``a h²/8`` of §4.5 are
        part of the need).
    certify : callable
        ``certify(region) -> Contraction``, the certified rate and metric over a region.
    radius_T : callable
        ``radius_T(contraction)``: the tube radius ``r_P(T)`` for that rate and metric.
    bounds : callable, optional
        ``bounds(region)``: the region with its motion bounds (e.g.
        :func:`erosion_cli.ocp.clearance.region_bounds` of the loop); without it the need has no motion term.
    """
    start = time.perf_counter()
    n = base.n
    b = np.zeros(n)
    half_widths, rates, ratios, tube_ratios, tried = [], [], [], [], []
    region, contraction = base, None
    for _ in range(max_iterations):
        region = Region(np.concatenate([base.lower[:base.n + base.p], -b]),
                        np.concatenate([base.upper[:base.n + base.p], b]), base.n, base.p, True)
        contraction = certify(region)
        extent = np.sqrt(np.diag(np.linalg.inv(contraction.metric)))
        with np.errstate(over="ignore", invalid="ignore"):
            pad = radius_T(contraction) * extent
        motion, bow = np.zeros(n), np.zeros(n)
        if bounds is not None and np.all(np.isfinite(pad)):
            try:
                moving = bounds(region)
                bow = moving.acceleration * h * h / 8
                motion = moving.speed * h / 2 + bow
            except ValueError:
                motion = bow = np.full(n, np.inf)
        need = (1 + ROOM) * pad + motion
        half_widths.append(b.tolist())
        rates.append(float(contraction.rate))
        tried.append((region, contraction))
        ratios.append(_ratio(need, b))
        tube_ratios.append(_ratio(pad + bow, b))
        if np.all(need <= b):
            return SizedBox(region, contraction, True, half_widths, rates, ratios, time.perf_counter() - start,
                            tube_ratios, len(rates) - 1, True)
        if not np.all(np.isfinite(need)) or (len(ratios) > 3 and ratios[-1] > ratios[-2] > ratios[-3]):
            break  # no finite tube, or the ratio grows: the box runs away from its tube
        b = np.maximum(b, GROWTH * need)
    best = int(np.argmin(tube_ratios))
    fits = tube_ratios[best] <= 1
    if fits:
        region, contraction = tried[best]
    return SizedBox(region, contraction, fits, half_widths, rates, ratios, time.perf_counter() - start,
                    tube_ratios, best if fits else len(rates) - 1, False)


def _ratio(need: np.ndarray, b: np.ndarray) -> float:
    """``max_i need_i / b_i``, infinite where the box is empty or the need is not finite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = float(np.max(np.where(b > 0, need / np.where(b > 0, b, 1.0), np.inf)))
    return ratio if np.isfinite(ratio) else float("inf")


def with_box_details(contraction: Contraction, sized: SizedBox) -> Contraction:
    """The contraction with the search's record in its details."""
    return replace(contraction, details={**contraction.details, **sized.details()})
