"""What a contraction rate's method found, as typed records (``Contraction.details`` and the later stages').

One frozen record per method (:class:`LmiDetails`, :class:`SynthesisDetails`, :class:`SampledDetails`,
:class:`CertifiedDetails`, :class:`DeclaredDetails`), and one per stage that adds to a rate after its method
ran (:class:`BoxSearchDetails` of ``reference_error: auto``, :class:`LawGainDetails` of a nonlinear law's
applied limits, :class:`AlongPlanDetails` of the rate along the plan). A record's fields are, in their order,
the attributes of ``/contraction`` in the result file (a nested record's fields in its place); a field that
is None is not written. Every value has the one form the file gives back (:func:`detail_value`): ``bool``,
``int``, ``float``, ``str``, a tuple of ``str`` or a numeric ndarray. Rates are in 1/s, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar, Iterator

import numpy as np


def detail_value(key: str, value: object) -> bool | int | float | str | tuple[str, ...] | np.ndarray:
    """A detail in the form an HDF5 attribute reads back as.

    Numpy scalars become Python scalars, sequences of strings a tuple of ``str``, other sequences
    an ndarray; an empty sequence a float ndarray of shape (0,).

    Raises
    ------
    TypeError
        For None, a mapping, or a sequence mixing strings and other values (``key`` names the detail).
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, (str, bytes)):
        return value.decode() if isinstance(value, bytes) else value
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(np.asarray(value, dtype=object).reshape(-1)) if isinstance(value, np.ndarray) else list(value)
        if items and all(isinstance(v, (str, bytes)) for v in items):
            return tuple(v.decode() if isinstance(v, bytes) else v for v in items)
        array = np.asarray(value) if items else np.zeros(0)
        if array.dtype.kind in "biuf":
            return array
    raise TypeError(f"contraction detail {key!r}: {value!r} cannot be stored as an HDF5 attribute "
                    "(expected a bool, number, string, or a sequence of numbers or of strings)")


@dataclass(frozen=True)
class Details:
    """The base of the records: each value normalised by :func:`detail_value`, nested records kept.

    ``NESTED`` maps a field to the record class it holds (its fields are stored flat, in its place).
    """

    NESTED: ClassVar[dict[str, type]] = {}

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None and f.name not in self.NESTED:
                object.__setattr__(self, f.name, detail_value(f.name, value))

    def items(self) -> Iterator[tuple[str, object]]:
        """``(attribute name, value)`` in the file's order: nested records flattened, None fields left out."""
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None:
                continue
            if f.name in self.NESTED:
                yield from value.items()
            else:
                yield f.name, value

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """Every attribute name a record of this class may write, nested records' included."""
        out: list[str] = []
        for f in fields(cls):
            out.extend(cls.NESTED[f.name].names() if f.name in cls.NESTED else [f.name])
        return tuple(out)

    @classmethod
    def from_items(cls, stored: dict) -> "Details | None":
        """The record of the attributes ``stored`` holds (a field they lack is None); None when they hold none."""
        values = {}
        for f in fields(cls):
            if f.name in cls.NESTED:
                values[f.name] = cls.NESTED[f.name].from_items(stored)
            else:
                values[f.name] = stored.get(f.name)
        if all(v is None for v in values.values()):
            return None
        return cls(**values)


@dataclass(frozen=True)
class RegionDetails(Details):
    """The boxes a rate holds over (:class:`erosion_cli.tube.region.Region`).

    Attributes
    ----------
    region_state_lower, region_state_upper : ndarray, shape (n,)
        State box, in the states' units.
    region_input_lower, region_input_upper : ndarray, shape (p,)
        Input box, in the inputs' units.
    region_error_lower, region_error_upper : ndarray, shape (n,) or None
        Tracking-error box ``x_ref − x``; None when the law reads no reference.
    """

    region_state_lower: np.ndarray | None = None
    region_state_upper: np.ndarray | None = None
    region_input_lower: np.ndarray | None = None
    region_input_upper: np.ndarray | None = None
    region_error_lower: np.ndarray | None = None
    region_error_upper: np.ndarray | None = None


@dataclass(frozen=True)
class WorstPoint(Details):
    """Where the largest value was found, ``z = (x, u, x_ref − x)`` split into its parts.

    Attributes
    ----------
    worst_state : ndarray, shape (n,)
    worst_input : ndarray, shape (p,)
    worst_reference : ndarray, shape (n,)
        The reference ``x_ref = x + e``.
    """

    worst_state: np.ndarray | None = None
    worst_input: np.ndarray | None = None
    worst_reference: np.ndarray | None = None


@dataclass(frozen=True)
class LmiDetails(Details):
    """An LMI rate of a linear loop (``method: lmi``), or the joint one of per-agent tubes (``split``).

    Attributes
    ----------
    fastest_rate : float
        The fastest certified rate over block-diagonal metrics (1/s).
    spectral_abscissa : float
        ``max Re λ(A_cl)`` (1/s), the infimum of LMI rates.
    euclidean_measure : float
        ``λmax(sym(A_cl))`` (1/s), the rate in the identity metric.
    objective : {'rate', 'erosion'}
    structure : str
        The block structure of the metric, in words.
    max_erosion : float
        The largest erosion depth over the horizon in the chosen metric (the sets' units).
    metric_scored_by : str or None
        The tube bound that scored the metric search (None for per-agent tubes).
    split : str or None
        ``'agents'`` for the joint rate of per-agent tubes.
    measure_raw : float
        ``μ_P(A_cl)`` in floating point (1/s), not a bound.
    rounding_allowance : float
        Added to ``measure_raw`` for the rounding (1/s); the rate is their sum.
    """

    fastest_rate: float | None = None
    spectral_abscissa: float | None = None
    euclidean_measure: float | None = None
    objective: str | None = None
    structure: str | None = None
    max_erosion: float | None = None
    metric_scored_by: str | None = None
    split: str | None = None
    measure_raw: float | None = None
    rounding_allowance: float | None = None


@dataclass(frozen=True)
class CompareDetails(Details):
    """The given gain of ``compare_with`` beside a synthesized one.

    Attributes
    ----------
    compare_with_erosion : float
        Its largest erosion with its own erosion-optimal metric (the sets' units).
    compare_with_input_share : ndarray, shape (p,)
        Its share of each applied half-range.
    compare_with_rate : float
        Its rate (1/s).
    compare_with_metric_condition : float
        cond(P) of its metric.
    """

    compare_with_erosion: float | None = None
    compare_with_input_share: np.ndarray | None = None
    compare_with_rate: float | None = None
    compare_with_metric_condition: float | None = None


@dataclass(frozen=True)
class SynthesisDetails(Details):
    """A gain and metric designed together (``feedback: synthesize``), certified by LMI (``method: lmi``).

    Attributes
    ----------
    fastest_rate, spectral_abscissa, euclidean_measure, objective, structure, measure_raw, rounding_allowance
        As in :class:`LmiDetails`, of ``A + B K``.
    max_erosion : float
        The design's largest erosion depth over the horizon (the sets' units).
    synthesized : bool
        Always True.
    synthesis_input_share : float
        The share of each applied half-range the feedback may use.
    synthesis_input_share_achieved : ndarray, shape (p,)
    synthesis_half_ranges : ndarray, shape (p,)
        The applied limits' half-ranges (the inputs' units).
    synthesis_rate_searched : float
        The rate the design was searched at (1/s).
    synthesis_candidates : int
        Rates tried.
    synthesis_blocks : str
        The block structure of the design, in words.
    synthesis_gain_norm : float
        ``‖K‖₂``.
    synthesis_gain_bound : float or None
        The bound on ``‖K‖₂`` asked for, if any.
    compare : CompareDetails or None
        The given gain of ``compare_with``, if any.
    """

    NESTED: ClassVar[dict[str, type]] = {"compare": CompareDetails}

    fastest_rate: float | None = None
    spectral_abscissa: float | None = None
    euclidean_measure: float | None = None
    objective: str | None = None
    structure: str | None = None
    measure_raw: float | None = None
    rounding_allowance: float | None = None
    max_erosion: float | None = None
    synthesized: bool = True
    synthesis_input_share: float | None = None
    synthesis_input_share_achieved: np.ndarray | None = None
    synthesis_half_ranges: np.ndarray | None = None
    synthesis_rate_searched: float | None = None
    synthesis_candidates: int | None = None
    synthesis_blocks: str | None = None
    synthesis_gain_norm: float | None = None
    synthesis_gain_bound: float | None = None
    compare: CompareDetails | None = None


@dataclass(frozen=True)
class SampledDetails(Details):
    """A sampled estimate over a region (``method: sampled``), not a certificate.

    Attributes
    ----------
    samples, seed : int
        Random points and their generator's seed.
    sampled_raw : float
        The largest measure over the random points (1/s).
    sampled_refined : float
        The largest after the corners and the local ascents (1/s): the rate.
    region : RegionDetails
    worst : WorstPoint
        Where ``sampled_refined`` is attained.
    """

    NESTED: ClassVar[dict[str, type]] = {"region": RegionDetails, "worst": WorstPoint}

    samples: int | None = None
    seed: int | None = None
    sampled_raw: float | None = None
    sampled_refined: float | None = None
    region: RegionDetails | None = None
    worst: WorstPoint | None = None


@dataclass(frozen=True)
class MetricSearchDetails(Details):
    """``metric: search`` of an interval rate: the identity metric's figures next to the searched one's.

    Attributes
    ----------
    identity_sampled_refined, identity_certified : float
        The identity metric's sampled estimate and certified bound (1/s).
    identity_erosion, search_erosion : float
        The largest erosion each certified rate gives (the sets' units).
    search_certified : float
        The searched metric's certified bound (1/s).
    search_cond : float
        cond(P) of the searched metric.
    search_points, search_rounds : int
        Jacobians in the last SDP, and rounds of the search.
    metric_chosen : str
        Which metric is kept, and why.
    """

    identity_sampled_refined: float | None = None
    identity_certified: float | None = None
    identity_erosion: float | None = None
    search_certified: float | None = None
    search_erosion: float | None = None
    search_cond: float | None = None
    search_points: int | None = None
    search_rounds: int | None = None
    metric_chosen: str | None = None


@dataclass(frozen=True)
class CertifiedDetails(Details):
    """A rate certified over a region by interval branch and bound (``method: interval``).

    Attributes
    ----------
    samples, seed : int
        Random points for the best value at a point, and their generator's seed.
    tolerance : float
        Relative gap at which the branch and bound stops.
    metric_option : {'identity', 'search'}
    region : RegionDetails
    sampled_raw, sampled_refined, best : float
        Estimates in the stored metric (1/s): over the samples, after the local ascents, and the best value at a
        point the branch and bound found.
    certified_bound : float
        ``sup μ_P ≤ certified_bound`` over the region (1/s).
    gap, relative_gap : float
        ``certified_bound − best`` (1/s), and over ``max(|best|, 1/T)``.
    boxes : int
    seconds, total_seconds : float
        The branch and bound's time, and the whole certification's (s).
    converged : bool
        Whether the gap allowance was reached within the box budget.
    enclosure : str
        How boxes were bounded.
    cond : float
        cond(P) of the stored metric.
    worst : WorstPoint
        Where ``best`` is attained.
    search : MetricSearchDetails or None
        For ``metric: search``.
    along_plan : int or None
        ``tube.rate.along_plan``, the re-solves allowed with the rate along the plan.
    """

    NESTED: ClassVar[dict[str, type]] = {"region": RegionDetails, "worst": WorstPoint, "search": MetricSearchDetails}

    samples: int | None = None
    seed: int | None = None
    tolerance: float | None = None
    metric_option: str | None = None
    region: RegionDetails | None = None
    sampled_raw: float | None = None
    sampled_refined: float | None = None
    best: float | None = None
    certified_bound: float | None = None
    gap: float | None = None
    relative_gap: float | None = None
    boxes: int | None = None
    seconds: float | None = None
    converged: bool | None = None
    enclosure: str | None = None
    cond: float | None = None
    total_seconds: float | None = None
    worst: WorstPoint | None = None
    search: MetricSearchDetails | None = None
    along_plan: int | None = None


@dataclass(frozen=True)
class DeclaredDetails(Details):
    """A rate the user vouches for (``method: declared``).

    Attributes
    ----------
    note : str
    """

    note: str | None = None


@dataclass(frozen=True)
class BoxSearchDetails(Details):
    """The search of ``reference_error: auto`` (docs/theory.md §4.8).

    Attributes
    ----------
    error_box : str
        ``'auto'``.
    error_box_iterations : int
        Rates certified.
    error_box_rates : ndarray, shape (k,)
        The rate over each box tried (1/s).
    error_box_ratios, error_box_tube_ratios : ndarray, shape (k,)
        The tube (with the plan's own error, and alone) over each box's half-width.
    error_box_half_width : ndarray, shape (n,)
        The kept box's half-widths (the states' units).
    error_box_seconds : float
    error_box_index : int
        The kept box.
    error_box_room : bool or None
        Whether that box left room for the plan's own tracking error (None in files before the fallback: it did).
    """

    error_box: str | None = None
    error_box_iterations: int | None = None
    error_box_rates: np.ndarray | None = None
    error_box_ratios: np.ndarray | None = None
    error_box_half_width: np.ndarray | None = None
    error_box_seconds: float | None = None
    error_box_tube_ratios: np.ndarray | None = None
    error_box_index: int | None = None
    error_box_room: bool | None = None


@dataclass(frozen=True)
class LawGainDetails(Details):
    """A nonlinear law's bounds over the region, for its applied limits (docs/theory.md §6.3).

    Attributes
    ----------
    law_gains : ndarray, shape (p,)
        Each applied input's gain in the metric (the input's units per unit P-norm); 0 without limits.
    law_gains_found : ndarray, shape (p,)
        The largest gain found at a point (an estimate).
    law_accelerations : ndarray, shape (p,)
        Bounds of each applied input's rate of change (the input's units per s).
    law_boxes : int
    """

    law_gains: np.ndarray | None = None
    law_gains_found: np.ndarray | None = None
    law_accelerations: np.ndarray | None = None
    law_boxes: int | None = None


@dataclass(frozen=True)
class PlanWindowDetails(Details):
    """The accepted plan's own check of the rate along its tube (docs/theory.md §4.7).

    Attributes
    ----------
    plan_window_edges : ndarray, shape (w + 1,)
        The windows' edges in time (s).
    plan_window_rates : ndarray, shape (w,)
        The rate certified over each window's boxes (1/s).
    plan_certified, plan_best : float
        The certified rate along the plan and the best value at a point (1/s).
    plan_boxes : int
    plan_converged : bool
    """

    plan_window_edges: np.ndarray | None = None
    plan_window_rates: np.ndarray | None = None
    plan_certified: float | None = None
    plan_best: float | None = None
    plan_boxes: int | None = None
    plan_converged: bool | None = None


@dataclass(frozen=True)
class AlongPlanDetails(Details):
    """The rate along the plan: which rate the plan was solved with, and every check (docs/theory.md §4.7).

    Attributes
    ----------
    rate_basis : {'region', 'along the plan'}
    region_rate : float
        The region's certified rate (1/s).
    plan_rates_solved, plan_rates_certified : ndarray, shape (k,)
        The rate each plan was solved with, and the one certified over its tube (1/s).
    plan_note : str
    plan_iterations : int
    windows : PlanWindowDetails or None
        The accepted plan's check, when one was accepted.
    """

    NESTED: ClassVar[dict[str, type]] = {"windows": PlanWindowDetails}

    rate_basis: str | None = None
    region_rate: float | None = None
    plan_rates_solved: np.ndarray | None = None
    plan_rates_certified: np.ndarray | None = None
    plan_note: str | None = None
    plan_iterations: int | None = None
    windows: PlanWindowDetails | None = None


#: The record of each method's details, by ``Contraction.method`` (``lmi`` of a synthesized gain: SynthesisDetails).
METHOD_DETAILS: dict[str, type] = {"lmi": LmiDetails, "sampled": SampledDetails, "interval": CertifiedDetails,
                                   "declared": DeclaredDetails}
