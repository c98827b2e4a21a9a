"""Per-cell Bayes (``mapping.lbp = "none"``) and the reference simulator's refinement
(``"reference"``) (docs/method.md §3).

:class:`BayesMapper` updates the observed cells by Bayes' rule and nothing else.
:class:`ReferenceMapper` then runs LBP over the footprint's region (footprint,
footprint ± ``margin_cells``, or the whole map) from uniform messages with the updated
beliefs as node potentials, and overwrites the region with the marginals. Revisits
re-apply the pairwise factors: this is the reference simulator's scheme, which
reproduces the paper's numbers and over-counts evidence on revisits (evidence mode,
:mod:`autonomy.evidence`, does not).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from autonomy import crf, kernels
from autonomy.belief import BELIEF_EPS, clip, logistic
from autonomy.boxes import Box, bounding_box, grow, relative, shape_of, whole
from autonomy.fusion import IDENTITY_AT_HALF, FusionParams, exchange_constants
from autonomy.mapping import (
    MappingConfig,
    error_rates,
    fused_values,
    summed_llr,
    update_belief,
)
from autonomy.sensor import Observation, SensorModel

if TYPE_CHECKING:
    from autonomy.news import NewsBelief

__all__ = ["BayesMapper", "ReferenceMapper", "refine_reference"]

# Observations the compiled Bayes update reads as they are (any nonzero byte a 1).
_BYTE_BITS = (np.dtype(np.uint8), np.dtype(np.bool_))
_DEFAULT_FUSION = FusionParams()  # built once: each exchange asks for its clip
_MAX_UNCLIPPED = 64  # changed boxes kept apart before they merge into their bounding box


def _compiled_box(news: NewsBelief, shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """The news box as the compiled Bayes fusion takes it (:func:`kernels.bounds`), or
    None where it cannot take the news as it is."""
    if kernels.bayes_box is None or not kernels.readable(news.belief, np.float64):
        return None
    if not kernels.readable(news.carried, np.bool_):
        return None
    return kernels.bounds(news.rows, news.cols, shape)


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
    return clip(res.marginals, BELIEF_EPS, 1.0 - BELIEF_EPS), res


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
        # The map was wholly within [eps, 1 − eps] for this eps (0.5 everywhere, then
        # the clip of each whole-map fusion); only these boxes have changed since.
        self._clip_eps = 0.5
        self._unclipped: list[Box] = []

    # Whether fusion reads the belief itself, which a whole-map fusion then needs to
    # clip only where it changed since the last one (an averaging rule's every
    # exchange: two whole-map passes fewer).
    _FUSES_BELIEF = True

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
            self._update(obs)
            region = self._refine(obs)
            self._left_clip(region)
            return region
        return obs.rows, obs.cols

    def _update(self, obs: Observation) -> None:
        """The Bayes update of the footprint, into the map."""
        if not self._update_compiled(obs):
            self.belief[obs.rows, obs.cols] = update_belief(self.belief, obs, sensor=self.sensor)

    def _update_compiled(self, obs: Observation) -> bool:
        """:func:`update_belief` into the map, in one compiled pass (the same numbers);
        False where it cannot (numpy then does it)."""
        z = obs.z
        box = kernels.bounds(obs.rows, obs.cols, self.shape)
        if kernels.bayes_update_box is None or box is None:
            return False
        if z.dtype not in _BYTE_BITS or not z.flags.c_contiguous:
            return False
        fp, fn = self.sensor.rates(obs.altitude_m)
        if fp in (0.0, 1.0):  # numpy's infinite ratio (and its warning) then
            return False
        kernels.bayes_update_box(
            self.belief, z, self.shape[1], *box,
            fn / (1.0 - fp), (1.0 - fn) / fp, BELIEF_EPS, 1.0 - BELIEF_EPS,
        )  # fmt: skip
        return True

    def _left_clip(self, box: Box) -> None:
        """``belief[box]`` changed: it may hold values beyond the last clip."""
        self._unclipped.append(box)
        if len(self._unclipped) > _MAX_UNCLIPPED:
            self._unclipped = [bounding_box(self._unclipped)]

    def _clip_for_fusion(self, eps: float) -> bool:
        """Clip the boxes changed since the last whole-map fusion to ``[eps, 1 − eps]``,
        in place, if the rest of the map is known to be there; whether it was."""
        if self._clip_eps < eps:
            return False
        for box in self._unclipped:
            clip(self.belief[box], eps, 1.0 - eps, out=self.belief[box])
        self._unclipped = []
        return True

    def _refine(self, obs: Observation) -> Box:
        self.last_solve = None
        return obs.rows, obs.cols

    def _fusable(self, box: Box) -> np.ndarray:
        """What fusion combines with news over ``box``: the belief itself."""
        return self.belief[box]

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
        ``(belief, carried)``, the map a news belief sends. Per-cell Bayes from 0.5
        is the logistic of the summed log-likelihood ratios."""
        llr, carried = summed_llr(observations, box, sensor=sensor)
        belief = logistic(llr)
        return clip(belief, BELIEF_EPS, 1.0 - BELIEF_EPS, out=belief), carried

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
        eps = (params or _DEFAULT_FUSION).eps
        if not masked and self._FUSES_BELIEF:
            done = self._fuse_compiled(news, rule, params, local_altitude_m, eps)
            if done is not None:
                return done
        rates = error_rates(self.sensor, rule, local_altitude_m, news.sender_altitude_m)
        # A whole-map fusion goes straight into the belief when nothing is left for
        # _write_fused to do (its clip is within BELIEF_EPS).
        in_place = eps >= BELIEF_EPS
        # A whole-map fusion of the belief itself (of an averaging rule): the map is
        # clipped either way, fuse() does it for a map not known to be within eps.
        whole_map = in_place and self._FUSES_BELIEF and not masked and rule not in IDENTITY_AT_HALF
        clipped = whole_map and self._clip_for_fusion(eps)
        fused, region = fused_values(
            self._fusable, self.shape, news, rule, masked=masked, params=params,
            rates=rates, out=self.belief if in_place else None, clipped=clipped,
        )  # fmt: skip
        box = (news.rows, news.cols)
        newly = int(np.count_nonzero(news.carried & ~self.observed[box]))
        self.observed[box] |= news.carried
        region = self._write_fused(fused, region, news, params)
        if whole_map:  # the whole map is within [eps, 1 − eps]
            self._clip_eps, self._unclipped = eps, []
        else:
            self._left_clip(region)
        return region, newly

    def _fuse_compiled(
        self,
        news: NewsBelief,
        rule: str,
        params: FusionParams | None,
        local_altitude_m: float | None,
        eps: float,
    ) -> tuple[Box, int] | None:
        """:meth:`fuse` of an unmasked exchange in one compiled pass, by the Bayes rule
        (the news box) or a linear averaging rule (the whole map): the same numbers;
        None where no kernel takes it (numpy then fuses)."""
        bounds = _compiled_box(news, self.shape)
        if bounds is None:
            return None
        if rule == "bayes":
            return self._fuse_bayes_box(news, bounds, eps)
        # The map must be within the clip (as fuse() would make it) and need no other
        # (_write_fused's BELIEF_EPS is within eps).
        if kernels.fuse_box is None or eps < BELIEF_EPS:
            return None
        rates = error_rates(self.sensor, rule, local_altitude_m, news.sender_altitude_m)
        constants = exchange_constants(rule, params, **rates)  # None: not a linear rule
        if constants is None or not self._clip_for_fusion(eps):
            return None
        code, half, at_news = constants
        newly = kernels.fuse_box(
            self.belief, self.observed, news.belief, news.carried, self.shape[1],
            *bounds, code, *half, *at_news, eps, 1.0 - eps,
        )  # fmt: skip
        self._clip_eps, self._unclipped = eps, []  # the whole map is within eps
        return whole(self.shape), newly

    def _fuse_bayes_box(
        self, news: NewsBelief, bounds: tuple[int, int, int, int], eps: float
    ) -> tuple[Box, int]:
        """:meth:`fuse` by the Bayes rule, unmasked, in one compiled pass over the news
        box (``bounds``, from :func:`_compiled_box`): the same numbers (fusion.fuse's
        clips and rule, then the clip into BELIEF_EPS, which changes nothing for
        eps >= BELIEF_EPS)."""
        assert kernels.bayes_box is not None  # _compiled_box said so
        newly = kernels.bayes_box(
            self.belief, self.observed, news.belief, news.carried, self.shape[1],
            *bounds, eps, 1.0 - eps, BELIEF_EPS, 1.0 - BELIEF_EPS,
        )  # fmt: skip
        box = (news.rows, news.cols)
        self._left_clip(box)
        return box, newly

    def _write_fused(
        self, fused: np.ndarray, region: Box, news: NewsBelief, params: FusionParams | None
    ) -> Box:
        # fuse() clips to [eps, 1 - eps]; BELIEF_EPS is only needed below a smaller eps.
        if fused is not self.belief:  # else fused in place already
            eps = (params or _DEFAULT_FUSION).eps
            self.belief[region] = (
                fused if eps >= BELIEF_EPS else clip(fused, BELIEF_EPS, 1.0 - BELIEF_EPS)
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

    @staticmethod
    def smooths(config: MappingConfig) -> bool:
        """Whether the pairwise factors can couple cells at all (not with equal
        weights, nor with biased ones at 0.5; adaptive ones depend on the photo)."""
        return not (
            config.weights == "equal" or (config.weights == "biased" and config.biased_w == 0.5)
        )

    @classmethod
    def news_map(
        cls,
        observations: Sequence[Observation],
        box: Box,
        *,
        sensor: SensorModel,
        config: MappingConfig,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The observations applied in order, with this mode's smoothing, to a map of
        0.5 over ``box`` (see :meth:`BayesMapper.news_map`)."""
        if not cls.smooths(config):
            return super().news_map(observations, box, sensor=sensor, config=config)
        local = cls(shape_of(box), sensor, config)
        for o in observations:
            rows, cols = relative((o.rows, o.cols), box)
            local.integrate(Observation(rows, cols, o.z, o.north_m, o.east_m, o.altitude_m))
        return local.belief.copy(), local.observed.copy()

    def _region(self, rows: slice, cols: slice) -> Box:
        region = self.config.region
        if region == "footprint":
            return rows, cols
        if region == "margin":
            return grow((rows, cols), self.config.margin_cells, self.shape)
        return whole(self.shape)
