"""How observations become a belief map: the settings, the mapper protocol, the pure
functions every mode is built on, and :func:`make_mapper` (docs/method.md §3).

One mapper class per ``mapping.lbp``:

- ``"none"``, :class:`autonomy.reference.BayesMapper`: per-cell Bayes update only;
- ``"reference"``, :class:`autonomy.reference.ReferenceMapper`: Bayes, then LBP over
  the footprint's region from uniform messages, overwriting it (the reference
  simulator's scheme; revisits re-apply the pairwise factors);
- ``"evidence"``, :class:`autonomy.evidence.EvidenceMapper`: the log-odds sum of all
  observations kept apart from marginals re-solved with warm-started messages until
  converged; solving again without new data changes nothing.

Every mapper offers the :class:`Mapper` protocol. The arithmetic lives in pure
functions (:func:`update_belief`, :func:`summed_llr`, :func:`fused_values`, and the
modes' own ``refine_reference`` and ``solve_evidence``) that mappers and tests call.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from autonomy import crf
from autonomy.belief import bayes_update
from autonomy.boxes import Box, relative, shape_of, whole
from autonomy.fusion import IDENTITY_AT_HALF, ErrorRates, FusionParams, fuse
from autonomy.params import check_settings, setting
from autonomy.sensor import Observation, SensorModel

if TYPE_CHECKING:
    from autonomy.news import NewsBelief

__all__ = [
    "LBP_MODES",
    "REGIONS",
    "WEIGHTS",
    "Mapper",
    "MappingConfig",
    "error_rates",
    "fused_values",
    "make_mapper",
    "mapper_class",
    "summed_llr",
    "update_belief",
]

LBP_MODES = ("reference", "evidence", "none")
WEIGHTS = ("equal", "biased", "adaptive")
REGIONS = ("footprint", "margin", "map")


@dataclass(frozen=True)
class MappingConfig:
    """How observations become a belief map (the mission file's ``[mapping]``).

    Parameters
    ----------
    lbp : {"reference", "evidence", "none"}
    weights : {"equal", "biased", "adaptive"}
    normalisation : str
        One of :data:`autonomy.crf.NORMALISATIONS` (adaptive weights only).
    iterations : int
        LBP sweeps in reference mode (1, as the reference simulator).
    region : {"footprint", "margin", "map"}
        Where LBP runs (reference mode) or the solve window (evidence mode).
    margin_cells : int
        Margin around the footprint for ``region = "margin"``.
    active_margin_cells : int
        Evidence mode: cells this close to an observed cell take part in LBP.
    tol : float
        Evidence mode: stop once a sweep changes no marginal by more than this.
    max_iterations : int
        Evidence mode: cap on sweeps per solve.
    biased_w : float
        ``w_same`` of the biased weights.
    soft_k : float
        ``k`` of the soft normalisations.
    """

    lbp: str = setting(
        "reference", kind=str, choices=LBP_MODES, help="belief refinement (docs/method.md §3)"
    )
    weights: str = setting("equal", kind=str, choices=WEIGHTS, help="pairwise CRF weights")
    normalisation: str = setting(
        "sigmoid",
        kind=str,
        choices=tuple(crf.NORMALISATIONS),
        help="map from correlation to weight (adaptive weights)",
    )
    iterations: int = setting(1, kind=int, lo=1, hi=10000, help="LBP sweeps (reference mode)")
    region: str = setting(
        "footprint", kind=str, choices=REGIONS, help="where LBP runs / the solve window"
    )
    margin_cells: int = setting(16, kind=int, lo=0, help="margin of the region, cells")
    active_margin_cells: int = setting(
        2, kind=int, lo=0, help="evidence mode: cells near evidence that take part"
    )
    tol: float = setting(
        1e-6, kind=float, lo=0.0, lo_open=True, help="evidence mode: largest marginal change"
    )
    max_iterations: int = setting(
        100, kind=int, lo=1, hi=100000, help="evidence mode: cap on sweeps per solve"
    )
    biased_w: float = setting(0.7, kind=float, lo=0.0, hi=1.0, help="w_same of biased weights")
    soft_k: float = setting(
        0.5, kind=float, lo=0.0, lo_open=True, help="k of the soft normalisations"
    )

    def __post_init__(self) -> None:
        check_settings(self)


class Mapper(Protocol):
    """The belief map of one UAV and the rule that updates it.

    Attributes
    ----------
    shape : (int, int)
    sensor : SensorModel
    config : MappingConfig
    belief : ndarray, shape (rows, cols)
        ``P(m = 1)``; the planner reads it. Only :meth:`integrate` and :meth:`fuse`
        write it (a mapper may keep track of what they wrote).
    observed : ndarray of bool, shape (rows, cols)
        Cells the map has information on: seen by this UAV or carried by news it fused.
    last_solve : crf.LBPResult or None
        What the latest LBP solve did (None when no LBP ran).
    """

    shape: tuple[int, int]
    sensor: SensorModel
    config: MappingConfig
    belief: np.ndarray
    observed: np.ndarray
    last_solve: crf.LBPResult | None

    def __init__(
        self, cells: int | tuple[int, int], sensor: SensorModel, config: MappingConfig
    ) -> None: ...

    @classmethod
    def news_map(
        cls,
        observations: Sequence[Observation],
        box: Box,
        *,
        sensor: SensorModel,
        config: MappingConfig,
    ) -> tuple[np.ndarray, np.ndarray]:
        """What this mode makes of some observations from a map of 0.5 over ``box``:
        ``(belief, carried)``, the map a news belief sends."""
        ...

    def integrate(self, obs: Observation) -> Box:
        """Fold one observation into the map; returns the region of ``belief`` that
        changed."""
        ...

    def fuse(
        self,
        news: NewsBelief,
        rule: str,
        *,
        masked: bool = False,
        params: FusionParams | None = None,
        local_altitude_m: float | None = None,
    ) -> tuple[Box, int]:
        """Fuse a neighbour's news belief into this map; returns the region of
        ``belief`` that changed and how many cells it had no information on before."""
        ...


def update_belief(belief: np.ndarray, obs: Observation, *, sensor: SensorModel) -> np.ndarray:
    """Per-cell Bayes posterior of the cells ``obs`` saw (``belief`` is not written).

    Parameters
    ----------
    belief : ndarray, shape (rows, cols)
        The whole map.
    obs : Observation
    sensor : SensorModel

    Returns
    -------
    ndarray, shape of ``obs.z``
    """
    fp, fn = sensor.rates(obs.altitude_m)
    return bayes_update(belief[obs.rows, obs.cols], obs.z, false_positive=fp, false_negative=fn)


def summed_llr(
    observations: Sequence[Observation], box: Box, *, sensor: SensorModel
) -> tuple[np.ndarray, np.ndarray]:
    """The summed log-likelihood ratios of some observations over ``box``.

    Returns
    -------
    llr : ndarray, shape of ``box``
        ``Σ log p(z|1) / p(z|0)`` per cell: the per-cell evidence.
    carried : ndarray of bool, shape of ``box``
        Cells some observation saw.
    """
    llr = np.zeros(shape_of(box))
    carried = np.zeros(llr.shape, dtype=bool)
    for o in observations:
        cells = relative((o.rows, o.cols), box)
        llr[cells] += sensor.log_likelihood_ratio(o.z, o.altitude_m)
        carried[cells] = True
    return llr, carried


def error_rates(
    sensor: SensorModel, rule: str, local_altitude_m: float | None, sender_altitude_m: float
) -> ErrorRates:
    """The ``local_error_rate`` and ``sender_error_rate`` keywords of
    :func:`~autonomy.fusion.fuse`: ``σ(h)`` at the receiver's and the sender's
    altitudes for confidence-weighted fusion (0 for a receiver of unknown altitude),
    and nothing for the rules that ignore them (they run once per exchange)."""
    if rule != "confidence_weighted":
        return {}
    local = 0.0 if local_altitude_m is None else sensor.error_rate(local_altitude_m)
    return {"local_error_rate": local, "sender_error_rate": sensor.error_rate(sender_altitude_m)}


def fused_values(
    values: Callable[[Box], np.ndarray],
    shape: tuple[int, int],
    news: NewsBelief,
    rule: str,
    *,
    masked: bool,
    params: FusionParams | None,
    rates: ErrorRates,
    out: np.ndarray | None = None,
    clipped: bool = False,
) -> tuple[np.ndarray, Box]:
    """What fusing ``news`` makes of a map, and where.

    Unmasked (the paper's scheme), the news is a whole map that is 0.5 outside its
    bounding box: under the Bayes-family rules that changes nothing there, so only the
    box is fused; the averaging rules also pull every other cell toward 0.5, so the
    whole map is. Masked, only the cells the news carries are fused.

    Parameters
    ----------
    values : callable
        ``values(box)``: the receiver's fusable values over a box (its belief, or its
        per-cell evidence posterior); not written.
    shape : (int, int)
        The map's shape.
    news : NewsBelief
    rule : str
    masked : bool
    params : FusionParams, optional
    rates : ErrorRates
        ``local_error_rate`` and ``sender_error_rate`` (confidence-weighted fusion).
    out : ndarray, shape ``shape``, optional
        Where a whole-map fusion is written: the array ``values`` is a view of, to
        fuse in place (its values are read first), or a buffer.
    clipped : bool
        The map's values are within the rule's ``[eps, 1 − eps]`` already: a
        whole-map fusion does not clip them again (see :func:`~autonomy.fusion.fuse`).

    Returns
    -------
    fused : ndarray
        The fused values of ``region`` (``out`` for a whole-map fusion, if given).
    region : Box
    """
    box = (news.rows, news.cols)
    if not masked and rule not in IDENTITY_AT_HALF:
        everything = whole(shape)
        target = values(everything)
        inside = fuse(rule, target[box], news.belief, params=params, **rates)
        fused = fuse(rule, target, 0.5, params=params, out=out, clipped=clipped, **rates)
        fused[box] = inside
        return fused, everything
    if masked:
        fused = values(box).copy()
        c = news.carried
        fused[c] = fuse(rule, fused[c], news.belief[c], params=params, **rates)
        return fused, box
    return fuse(rule, values(box), news.belief, params=params, **rates), box


def mapper_class(config: MappingConfig) -> type[Mapper]:
    """The mapper class of ``config.lbp``: :class:`BayesMapper`, :class:`ReferenceMapper`
    or :class:`~autonomy.evidence.EvidenceMapper`."""
    # The mapper modules build on this one: imported when a mapper is asked for.
    if config.lbp == "evidence":
        from autonomy.evidence import EvidenceMapper

        return EvidenceMapper
    from autonomy.reference import BayesMapper, ReferenceMapper

    return ReferenceMapper if config.lbp == "reference" else BayesMapper


def make_mapper(cells: int | tuple[int, int], sensor: SensorModel, config: MappingConfig) -> Mapper:
    """The mapper of ``config.lbp`` on a ``(cells, cells)`` raster (see
    :func:`mapper_class`)."""
    return mapper_class(config)(cells, sensor, config)
