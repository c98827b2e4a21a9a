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

from autonomy import crf
from autonomy.belief import BELIEF_EPS, bayes_update
from autonomy.sensor import Observation, SensorModel

__all__ = ["LBP_MODES", "REGIONS", "WEIGHTS", "BeliefMapper", "MappingConfig"]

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


def _grow(rows: slice, cols: slice, by: int, n: int) -> tuple[slice, slice]:
    return (
        slice(max(rows.start - by, 0), min(rows.stop + by, n)),
        slice(max(cols.start - by, 0), min(cols.stop + by, n)),
    )


class BeliefMapper:
    """The belief map of one UAV and the rule that updates it.

    Parameters
    ----------
    cells : int
        The raster is ``(cells, cells)``.
    sensor : SensorModel
    config : MappingConfig

    Attributes
    ----------
    belief : ndarray, shape (cells, cells)
        ``P(m = 1)``; the planner reads it.
    observed : ndarray of bool, shape (cells, cells)
        Cells seen at least once.
    last_solve : crf.LBPResult or None
        What the latest LBP solve did (None when no LBP ran).
    """

    def __init__(self, cells: int, sensor: SensorModel, config: MappingConfig) -> None:
        self.cells = cells
        self.sensor = sensor
        self.config = config
        self.belief = np.full((cells, cells), 0.5)
        self.observed = np.zeros((cells, cells), dtype=bool)
        self.last_solve: crf.LBPResult | None = None
        if config.lbp == "evidence":
            self.evidence = np.zeros((cells, cells))
            self.active = np.zeros((cells, cells), dtype=bool)
            self.messages = crf.Messages.uniform((cells, cells))
            self._active_box: tuple[slice, slice] | None = None

    def weight(self, z: np.ndarray) -> float:
        c = self.config
        return crf.pairwise_weight(
            c.weights,
            observation=z,
            normalisation=c.normalisation,
            biased_w=c.biased_w,
            k=c.soft_k,
        )

    def integrate(self, obs: Observation) -> tuple[slice, slice]:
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
        if self.config.lbp == "evidence":
            return self._integrate_evidence(obs)
        fp, fn = self.sensor.rates(obs.altitude_m)
        self.belief[rows, cols] = bayes_update(
            self.belief[rows, cols], obs.z, false_positive=fp, false_negative=fn
        )
        w = self.weight(obs.z)
        if self.config.lbp == "none" or w == 0.5:
            self.last_solve = None
            return rows, cols
        region = self._region(rows, cols)
        res = crf.loopy_bp(self.belief[region], w, max_iterations=self.config.iterations, tol=0.0)
        self.belief[region] = np.clip(res.marginals, BELIEF_EPS, 1.0 - BELIEF_EPS)
        self.last_solve = res
        return region

    def _region(self, rows: slice, cols: slice) -> tuple[slice, slice]:
        region = self.config.region
        if region == "footprint":
            return rows, cols
        if region == "margin":
            return _grow(rows, cols, self.config.margin_cells, self.cells)
        return slice(0, self.cells), slice(0, self.cells)

    def _integrate_evidence(self, obs: Observation) -> tuple[slice, slice]:
        rows, cols = obs.rows, obs.cols
        c = self.config
        self.evidence[rows, cols] += self.sensor.log_likelihood_ratio(obs.z, obs.altitude_m)
        grown = _grow(rows, cols, c.active_margin_cells, self.cells)
        self.active[grown] = True
        self._active_box = (
            grown
            if self._active_box is None
            else (
                slice(
                    min(grown[0].start, self._active_box[0].start),
                    max(grown[0].stop, self._active_box[0].stop),
                ),
                slice(
                    min(grown[1].start, self._active_box[1].start),
                    max(grown[1].stop, self._active_box[1].stop),
                ),
            )
        )
        return self.solve(self.weight(obs.z), rows, cols)

    def solve(self, w_same: float, rows: slice, cols: slice) -> tuple[slice, slice]:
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
            win = _grow(rows, cols, c.margin_cells, self.cells)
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
