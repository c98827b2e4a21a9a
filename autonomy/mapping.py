"""A UAV's belief map and the rule that updates it, one class per mode (docs/method.md §3).

- ``"none"`` (:class:`BayesMapper`): per-cell Bayes update only.
- ``"reference"`` (:class:`ReferenceMapper`): Bayes-update the footprint, run LBP over
  the region (footprint, footprint plus ``margin_cells``, or the whole map) from
  uniform messages with the updated beliefs as node potentials, and overwrite the
  region with the marginals. Revisits re-apply the pairwise factors: this is the
  reference simulator's scheme.
- ``"evidence"`` (:class:`autonomy.evidence.EvidenceMapper`): the log-odds sum of all
  observations kept apart from the marginals, which are re-solved with warm-started
  messages until converged; solving again without new data changes nothing.

Every mapper offers the :class:`Mapper` protocol; :func:`make_mapper` builds the one a
:class:`MappingConfig` asks for. The arithmetic lives in pure functions
(:func:`update_belief`, :func:`refine_reference`, :func:`fused_values`) that the
mappers and the tests call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from autonomy import crf
from autonomy.belief import BELIEF_EPS, bayes_update
from autonomy.boxes import Box, grow, shape_of, whole
from autonomy.fusion import IDENTITY_AT_HALF, FusionParams, fuse
from autonomy.params import check_settings, setting
from autonomy.sensor import Observation, SensorModel

if TYPE_CHECKING:
    from autonomy.news import NewsBelief

__all__ = [
    "LBP_MODES",
    "REGIONS",
    "WEIGHTS",
    "BayesMapper",
    "Mapper",
    "MappingConfig",
    "ReferenceMapper",
    "fused_values",
    "make_mapper",
    "refine_reference",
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
        ``P(m = 1)``; the planner reads it.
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


def refine_reference(
    belief: np.ndarray, w_same: float, *, iterations: int
) -> tuple[np.ndarray, crf.LBPResult]:
    """The reference simulator's refinement of a region: LBP from uniform messages
    with the beliefs as node potentials, ``iterations`` synchronous sweeps.

    Parameters
    ----------
    belief : ndarray, shape (rows, cols)
        The region's (Bayes-updated) beliefs.
    w_same : float
    iterations : int

    Returns
    -------
    marginals : ndarray, shape (rows, cols)
        Clipped to ``[BELIEF_EPS, 1 − BELIEF_EPS]``, to overwrite the region with.
    result : crf.LBPResult
    """
    res = crf.loopy_bp(belief, w_same, max_iterations=iterations, tol=0.0)
    return np.clip(res.marginals, BELIEF_EPS, 1.0 - BELIEF_EPS), res


def fused_values(
    values: Callable[[Box], np.ndarray],
    shape: tuple[int, int],
    news: NewsBelief,
    rule: str,
    *,
    masked: bool,
    params: FusionParams | None,
    rates: dict[str, float],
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
    rates : dict
        ``local_error_rate`` and ``sender_error_rate`` (confidence-weighted fusion).

    Returns
    -------
    fused : ndarray
        The fused values of ``region``.
    region : Box
    """
    box = (news.rows, news.cols)
    if not masked and rule not in IDENTITY_AT_HALF:
        everything = whole(shape)
        target = values(everything)
        inside = fuse(rule, target[box], news.belief, params=params, **rates)
        fused = fuse(rule, target, 0.5, params=params, **rates)
        fused[box] = inside
        return fused, everything
    if masked:
        fused = values(box).copy()
        c = news.carried
        fused[c] = fuse(rule, fused[c], news.belief[c], params=params, **rates)
        return fused, box
    return fuse(rule, values(box), news.belief, params=params, **rates), box


class BayesMapper:
    """``mapping.lbp = "none"``: per-cell Bayes update, no spatial refinement.

    Parameters
    ----------
    cells : int or (int, int)
        The raster is ``(cells, cells)`` (or the given shape).
    sensor : SensorModel
    config : MappingConfig

    Attributes
    ----------
    See :class:`Mapper`.
    """

    def __init__(
        self, cells: int | tuple[int, int], sensor: SensorModel, config: MappingConfig
    ) -> None:
        shape = (cells, cells) if isinstance(cells, int) else tuple(cells)
        self.shape: tuple[int, int] = (int(shape[0]), int(shape[1]))
        self.sensor = sensor
        self.config = config
        self.belief = np.full(self.shape, 0.5)
        self.observed = np.zeros(self.shape, dtype=bool)
        self.last_solve: crf.LBPResult | None = None

    @property
    def cells(self) -> int:
        return self.shape[0]

    def weight(self, z: np.ndarray) -> float:
        """``w_same`` of the pairwise factors for an observation patch."""
        c = self.config
        return crf.pairwise_weight(
            c.weights, observation=z, normalisation=c.normalisation, biased_w=c.biased_w, k=c.soft_k
        )

    def _observe(self, obs: Observation) -> bool:
        """Check the observation's shape and mark its cells; False if it saw none."""
        rows, cols = obs.rows, obs.cols
        if obs.z.shape != shape_of((rows, cols)):
            r, c = shape_of((rows, cols))
            raise ValueError(f"observation z has shape {obs.z.shape}, footprint is {r}x{c}")
        self.observed[rows, cols] = True
        return obs.z.size > 0

    def integrate(self, obs: Observation) -> Box:
        """Fold one observation into the map; returns the region that changed."""
        if self._observe(obs):
            self.belief[obs.rows, obs.cols] = update_belief(self.belief, obs, sensor=self.sensor)
            return self._refine(obs)
        return obs.rows, obs.cols

    def _refine(self, obs: Observation) -> Box:
        self.last_solve = None
        return obs.rows, obs.cols

    def _fusable(self, box: Box) -> np.ndarray:
        """What fusion combines with news over ``box``: the belief itself."""
        return self.belief[box]

    def fuse(
        self,
        news: NewsBelief,
        rule: str,
        *,
        masked: bool = False,
        params: FusionParams | None = None,
        local_altitude_m: float | None = None,
    ) -> tuple[Box, int]:
        """Fuse a neighbour's news belief into this map (see :func:`fused_values`).

        Returns
        -------
        region : Box
            The region of ``belief`` that changed.
        newly_known : int
            Cells this map had no information on before.
        """
        rates = {
            "local_error_rate": 0.0
            if local_altitude_m is None
            else self.sensor.error_rate(local_altitude_m),
            "sender_error_rate": self.sensor.error_rate(news.sender_altitude_m),
        }
        fused, region = fused_values(
            self._fusable, self.shape, news, rule, masked=masked, params=params, rates=rates
        )
        box = (news.rows, news.cols)
        newly = int(np.count_nonzero(news.carried & ~self.observed[box]))
        self.observed[box] |= news.carried
        return self._write_fused(fused, region, news, params), newly

    def _write_fused(
        self, fused: np.ndarray, region: Box, news: NewsBelief, params: FusionParams | None
    ) -> Box:
        # fuse() clips to [eps, 1 - eps]; BELIEF_EPS is only needed below a smaller eps.
        eps = (params or FusionParams()).eps
        self.belief[region] = (
            fused if eps >= BELIEF_EPS else np.clip(fused, BELIEF_EPS, 1.0 - BELIEF_EPS)
        )
        return region


class ReferenceMapper(BayesMapper):
    """``mapping.lbp = "reference"``: Bayes update, then :func:`refine_reference` over
    the footprint's region (footprint, footprint ± ``margin_cells``, or the map)."""

    def _refine(self, obs: Observation) -> Box:
        w = self.weight(obs.z)
        if w == 0.5:  # equal weights: LBP would leave the Bayes posterior unchanged
            self.last_solve = None
            return obs.rows, obs.cols
        region = self._region(obs.rows, obs.cols)
        self.belief[region], self.last_solve = refine_reference(
            self.belief[region], w, iterations=self.config.iterations
        )
        return region

    def _region(self, rows: slice, cols: slice) -> Box:
        region = self.config.region
        if region == "footprint":
            return rows, cols
        if region == "margin":
            return grow((rows, cols), self.config.margin_cells, self.shape)
        return whole(self.shape)


def make_mapper(cells: int | tuple[int, int], sensor: SensorModel, config: MappingConfig) -> Mapper:
    """The mapper of ``config.lbp``: :class:`BayesMapper`, :class:`ReferenceMapper` or
    :class:`~autonomy.evidence.EvidenceMapper`, on a ``(cells, cells)`` raster."""
    if config.lbp == "evidence":
        from autonomy.evidence import EvidenceMapper  # it builds on this module

        return EvidenceMapper(cells, sensor, config)
    if config.lbp == "reference":
        return ReferenceMapper(cells, sensor, config)
    return BayesMapper(cells, sensor, config)
