"""A UAV's belief map: Bayes update plus CRF refinement, in one of three modes (SPEC.md §3).

- ``"none"``: per-cell Bayes update only.
- ``"reference"``: Bayes-update the footprint, run LBP over the region (footprint,
  footprint plus ``margin_cells``, or the whole map) from uniform messages with the
  updated beliefs as node potentials, and overwrite the region with the marginals.
  Revisits re-apply the pairwise factors: this is the reference simulator's scheme.
- ``"evidence"``: keep the log-odds sum of all observations separate from the
  marginals; after each observation, re-solve LBP with warm-started messages over the
  window footprint ± ``margin_cells`` until no marginal changes by more than ``tol``
  (or ``max_iterations``), restricted to cells that carry evidence plus
  ``active_margin_cells``. Solving again without new data changes nothing.
  ``region = "map"`` solves over the whole evidence-carrying area instead of a window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from autonomy import crf
from autonomy.belief import BELIEF_EPS, bayes_update
from autonomy.fusion import IDENTITY_AT_HALF, FusionParams, NewsBelief, fuse
from autonomy.sensor import Observation, SensorModel

__all__ = [
    "LBP_MODES",
    "REGIONS",
    "WEIGHTS",
    "BeliefMapper",
    "MappingConfig",
    "build_news",
]

LBP_MODES = ("reference", "evidence", "none")
WEIGHTS = ("equal", "biased", "adaptive")
REGIONS = ("footprint", "margin", "map")

# Evidence beyond this log-odds is indistinguishable from certainty once the belief
# is clipped to BELIEF_EPS; clipping keeps exp() finite.
_EVIDENCE_CLIP = 40.0


@dataclass(frozen=True)
class MappingConfig:
    """How observations become a belief map.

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

    lbp: str = "reference"
    weights: str = "equal"
    normalisation: str = "sigmoid"
    iterations: int = 1
    region: str = "footprint"
    margin_cells: int = 16
    active_margin_cells: int = 2
    tol: float = 1e-6
    max_iterations: int = 100
    biased_w: float = 0.7
    soft_k: float = 0.5

    def __post_init__(self) -> None:
        for name, value, allowed in (
            ("lbp", self.lbp, LBP_MODES),
            ("weights", self.weights, WEIGHTS),
            ("normalisation", self.normalisation, tuple(crf.NORMALISATIONS)),
            ("region", self.region, REGIONS),
        ):
            if value not in allowed:
                raise ValueError(f"{name} = {value!r} is not one of {', '.join(allowed)}")
        for name in ("iterations", "max_iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        for name in ("margin_cells", "active_margin_cells"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.biased_w <= 1.0:
            raise ValueError(f"biased_w must be in [0, 1], got {self.biased_w!r}")
        if not self.tol > 0.0:
            raise ValueError(f"tol must be positive, got {self.tol!r}")


Box = tuple[slice, slice]


def _grow(rows: slice, cols: slice, by: int, shape: tuple[int, int]) -> Box:
    return (
        slice(max(rows.start - by, 0), min(rows.stop + by, shape[0])),
        slice(max(cols.start - by, 0), min(cols.stop + by, shape[1])),
    )


def _union(a: Box | None, b: Box) -> Box:
    if a is None:
        return b
    return (
        slice(min(a[0].start, b[0].start), max(a[0].stop, b[0].stop)),
        slice(min(a[1].start, b[1].start), max(a[1].stop, b[1].stop)),
    )


def _logit(p: np.ndarray) -> np.ndarray:
    return np.log(p) - np.log1p(-p)


class BeliefMapper:
    """The belief map of one UAV and the rule that updates it.

    Parameters
    ----------
    cells : int or (int, int)
        The raster is ``(cells, cells)`` (or the given shape).
    sensor : SensorModel
    config : MappingConfig

    Attributes
    ----------
    belief : ndarray, shape (rows, cols)
        ``P(m = 1)``; the planner reads it.
    observed : ndarray of bool, shape (rows, cols)
        Cells the map has information on: seen by this UAV or carried by news it fused.
    last_solve : crf.LBPResult or None
        What the latest LBP solve did (None when no LBP ran).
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
        self._last_w = crf.pairwise_weight(
            config.weights, observation=np.zeros((1, 1)), biased_w=config.biased_w
        )
        if config.lbp == "evidence":
            self.evidence = np.zeros(self.shape)
            self.active = np.zeros(self.shape, dtype=bool)
            self.messages = crf.Messages.uniform(self.shape)
            self._active_box: Box | None = None

    @property
    def cells(self) -> int:
        return self.shape[0]

    def weight(self, z: np.ndarray) -> float:
        c = self.config
        return crf.pairwise_weight(
            c.weights,
            observation=z,
            normalisation=c.normalisation,
            biased_w=c.biased_w,
            k=c.soft_k,
        )

    def integrate(self, obs: Observation) -> Box:
        """Fold one observation into the map.

        Returns
        -------
        rows, cols : slice
            The region of ``belief`` that changed.
        """
        rows, cols = obs.rows, obs.cols
        if obs.z.shape != (rows.stop - rows.start, cols.stop - cols.start):
            raise ValueError(
                f"observation z has shape {obs.z.shape}, footprint is "
                f"{rows.stop - rows.start}x{cols.stop - cols.start}"
            )
        self.observed[rows, cols] = True
        if obs.z.size == 0:
            return rows, cols
        self._last_w = w = self.weight(obs.z)
        if self.config.lbp == "evidence":
            self.evidence[rows, cols] += self.sensor.log_likelihood_ratio(obs.z, obs.altitude_m)
            self._activate((rows, cols))
            return self.solve(w, rows, cols)
        fp, fn = self.sensor.rates(obs.altitude_m)
        self.belief[rows, cols] = bayes_update(
            self.belief[rows, cols], obs.z, false_positive=fp, false_negative=fn
        )
        return self._refine(rows, cols, w)

    def _refine(self, rows: slice, cols: slice, w: float) -> Box:
        """Reference mode: LBP over the region of a footprint, overwriting it."""
        if self.config.lbp == "none" or w == 0.5:
            self.last_solve = None
            return rows, cols
        region = self._region(rows, cols)
        res = crf.loopy_bp(self.belief[region], w, max_iterations=self.config.iterations, tol=0.0)
        self.belief[region] = np.clip(res.marginals, BELIEF_EPS, 1.0 - BELIEF_EPS)
        self.last_solve = res
        return region

    def _region(self, rows: slice, cols: slice) -> Box:
        region = self.config.region
        if region == "footprint":
            return rows, cols
        if region == "margin":
            return _grow(rows, cols, self.config.margin_cells, self.shape)
        return slice(0, self.shape[0]), slice(0, self.shape[1])

    def _activate(self, box: Box, cells: np.ndarray | None = None) -> None:
        """Evidence mode: cells of ``box`` (all, or where ``cells``) take part in LBP."""
        m = self.config.active_margin_cells
        grown = _grow(*box, m, self.shape)
        if cells is None:
            self.active[grown] = True
        else:
            pad = np.zeros((grown[0].stop - grown[0].start, grown[1].stop - grown[1].start), bool)
            r, c = box[0].start - grown[0].start, box[1].start - grown[1].start
            pad[r : r + cells.shape[0], c : c + cells.shape[1]] = cells
            if m:
                pad = ndimage.binary_dilation(pad, np.ones((2 * m + 1, 2 * m + 1), bool))
            self.active[grown] |= pad
        self._active_box = _union(self._active_box, grown)

    def solve(self, w_same: float, rows: slice, cols: slice) -> Box:
        """Evidence mode: re-solve the marginals around a footprint (no new data).

        Returns the region of ``belief`` rewritten.
        """
        if self.config.lbp != "evidence":
            raise ValueError("solve() is for mapping.lbp = 'evidence'")
        c = self.config
        if c.region == "map":
            if self._active_box is None:
                return slice(0, 0), slice(0, 0)
            win = self._active_box
        elif c.region == "margin":
            win = _grow(rows, cols, c.margin_cells, self.shape)
        else:
            win = rows, cols
        odds = np.exp(np.clip(self.evidence[win], -_EVIDENCE_CLIP, _EVIDENCE_CLIP))
        res = crf.loopy_bp(
            odds,
            w_same,
            messages=self.messages.window(*win),
            active=self.active[win],
            max_iterations=c.max_iterations,
            tol=c.tol,
            unary_is_odds=True,
        )
        self.belief[win] = np.clip(res.marginals, BELIEF_EPS, 1.0 - BELIEF_EPS)
        self.last_solve = res
        return win

    # ---- news beliefs and fusion (SPEC §5) ---------------------------------------------

    def _fusable(self, box: Box) -> np.ndarray:
        """What fusion combines with news over ``box``: the belief (reference, none) or
        the per-cell evidence posterior ``σ(E)`` (evidence mode: smoothing stays local,
        so the pairwise factors are never fused twice)."""
        if self.config.lbp == "evidence":
            return 0.5 * (1.0 + np.tanh(0.5 * self.evidence[box]))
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
        """Fuse a neighbour's news belief into this map.

        Unmasked (the paper's scheme), the news is a whole map that is 0.5 outside
        its bounding box: under the Bayes-family rules that changes nothing there, so
        only the box is touched; the averaging rules also pull every other cell
        toward 0.5, so the whole map changes. Masked, only the cells the news carries
        are fused.

        Returns
        -------
        region : (slice, slice)
            The region of ``belief`` that changed.
        newly_known : int
            Cells this map had no information on before.
        """
        box = (news.rows, news.cols)
        rates = {
            "local_error_rate": 0.0
            if local_altitude_m is None
            else self.sensor.error_rate(local_altitude_m),
            "sender_error_rate": self.sensor.error_rate(news.sender_altitude_m),
        }
        whole = not masked and rule not in IDENTITY_AT_HALF
        if whole:
            everything = (slice(0, self.shape[0]), slice(0, self.shape[1]))
            target = self._fusable(everything)
            inside = fuse(rule, target[box], news.belief, params=params, **rates)
            fused, region = fuse(rule, target, 0.5, params=params, **rates), everything
            fused[box] = inside
        elif masked:
            fused, region = self._fusable(box).copy(), box
            fused[news.carried] = fuse(
                rule, fused[news.carried], news.belief[news.carried], params=params, **rates
            )
        else:
            region = box
            fused = fuse(rule, self._fusable(box), news.belief, params=params, **rates)
        fresh = news.carried & ~self.observed[box]
        newly = int(np.count_nonzero(fresh))
        self.observed[box] |= news.carried
        if self.config.lbp != "evidence":
            # fuse() clips to [eps, 1 - eps]; BELIEF_EPS is only needed below a smaller eps.
            p = params or FusionParams()
            self.belief[region] = (
                fused if p.eps >= BELIEF_EPS else np.clip(fused, BELIEF_EPS, 1.0 - BELIEF_EPS)
            )
            return region, newly
        self.evidence[region] = np.clip(_logit(fused), -_EVIDENCE_CLIP, _EVIDENCE_CLIP)
        self._activate(box, news.carried)
        return self.solve(self._last_w, *region), newly


def build_news(
    observations: list[Observation],
    *,
    sensor: SensorModel,
    config: MappingConfig,
    sender: int,
    sender_altitude_m: float,
) -> NewsBelief | None:
    """The news belief of a list of observations: each applied, in order, with the
    same update as the sender's own belief, to a map that starts at 0.5, over the
    bounding box of the observations. ``None`` when there is nothing to send."""
    obs = [o for o in observations if o.z.size]
    if not obs:
        return None
    r0 = min(o.rows.start for o in obs)
    r1 = max(o.rows.stop for o in obs)
    c0 = min(o.cols.start for o in obs)
    c1 = max(o.cols.stop for o in obs)
    box = (slice(r0, r1), slice(c0, c1))
    if config.lbp != "reference" or config.weights == "equal":
        # No reference-mode smoothing: the update is per-cell Bayes (or evidence), whose
        # result from 0.5 is the logistic of the summed log-likelihood ratios.
        llr = np.zeros((r1 - r0, c1 - c0))
        carried = np.zeros(llr.shape, dtype=bool)
        for o in obs:
            rows = slice(o.rows.start - r0, o.rows.stop - r0)
            cols = slice(o.cols.start - c0, o.cols.stop - c0)
            llr[rows, cols] += sensor.log_likelihood_ratio(o.z, o.altitude_m)
            carried[rows, cols] = True
        belief = 0.5 * (1.0 + np.tanh(0.5 * llr))
        if config.lbp != "evidence":
            belief = np.clip(belief, BELIEF_EPS, 1.0 - BELIEF_EPS, out=belief)
        return NewsBelief(*box, belief, carried, sender, sender_altitude_m)
    local = BeliefMapper((r1 - r0, c1 - c0), sensor, config)
    for o in obs:
        local.integrate(
            Observation(
                slice(o.rows.start - r0, o.rows.stop - r0),
                slice(o.cols.start - c0, o.cols.stop - c0),
                o.z,
                o.north_m,
                o.east_m,
                o.altitude_m,
            )
        )
    return NewsBelief(*box, local.belief.copy(), local.observed.copy(), sender, sender_altitude_m)
