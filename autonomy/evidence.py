"""Evidence mode: accumulated evidence kept apart from converged marginals (docs/method.md §3).

The log-odds sum of every observation of a cell (its *evidence*) is never smoothed.
After each observation the marginals are re-solved by LBP from the evidence and the
pairwise factors, with persistent (warm-started) messages, over the window
footprint ± ``margin_cells`` (``region = "map"``: the whole evidence-carrying area)
until no marginal changes by more than ``tol`` (or ``max_iterations``), restricted to
cells that carry evidence plus ``active_margin_cells``: LBP on a 4-neighbour grid is
unstable for ``w ≥ 2/3``, and would otherwise spread one footprint over the whole
unobserved map. Nothing is counted twice: solving again without new data changes
nothing. Fusion combines news with the per-cell evidence posterior ``σ(E)`` and writes
the evidence back, so the pairwise factors are never fused twice.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from autonomy import crf
from autonomy.belief import BELIEF_EPS, clip, logistic, logit
from autonomy.boxes import Box, grow, shape_of, union
from autonomy.fusion import FusionParams
from autonomy.mapping import MappingConfig, summed_llr
from autonomy.reference import BayesMapper
from autonomy.sensor import Observation, SensorModel

if TYPE_CHECKING:
    from autonomy.news import NewsBelief

__all__ = ["EVIDENCE_CLIP", "EvidenceMapper", "solve_evidence"]

EVIDENCE_CLIP = 40.0
"""Evidence beyond this log-odds is indistinguishable from certainty once the belief is
clipped to BELIEF_EPS; clipping keeps exp() finite."""


def solve_evidence(
    evidence: np.ndarray,
    w_same: float,
    *,
    messages: crf.Messages,
    active: np.ndarray,
    tol: float,
    max_iterations: int,
    out: np.ndarray | None = None,
) -> tuple[np.ndarray, crf.LBPResult]:
    """Marginals of a window from its evidence and warm-started messages.

    Parameters
    ----------
    evidence : ndarray, shape (rows, cols)
        Log-odds evidence of the window's cells.
    w_same : float
    messages : crf.Messages
        The window's messages (updated in place; the border holds the outside fixed).
    active : ndarray of bool, shape (rows, cols)
        Cells that take part.
    tol, max_iterations
        Convergence: largest marginal change, cap on sweeps.
    out : ndarray, shape (rows, cols), optional
        Where to write the marginals (a window of the belief).

    Returns
    -------
    marginals : ndarray, shape (rows, cols)
        Clipped to ``[BELIEF_EPS, 1 − BELIEF_EPS]`` (``out`` if given).
    result : crf.LBPResult
    """
    odds = clip(evidence, -EVIDENCE_CLIP, EVIDENCE_CLIP)
    np.exp(odds, out=odds)
    res = crf.loopy_bp(
        odds,
        w_same,
        messages=messages,
        active=active,
        max_iterations=max_iterations,
        tol=tol,
        unary_is_odds=True,
        odds_in_range=True,  # e^±40 is well inside loopy_bp's odds clip, 1e±30
    )
    return clip(res.marginals, BELIEF_EPS, 1.0 - BELIEF_EPS, out=out), res


class EvidenceMapper(BayesMapper):
    """``mapping.lbp = "evidence"``; see the module docstring.

    Attributes
    ----------
    evidence : ndarray, shape (rows, cols)
        Log-odds sum of every observation (and fused news) of each cell.
    active : ndarray of bool, shape (rows, cols)
        Cells that take part in LBP.
    messages : crf.Messages
        The persistent messages.
    """

    _FUSES_BELIEF = False  # it fuses the evidence posterior, and writes the belief anew

    def __init__(
        self, cells: int | tuple[int, int], sensor: SensorModel, config: MappingConfig
    ) -> None:
        super().__init__(cells, sensor, config)
        self.evidence = np.zeros(self.shape)
        self.active = np.zeros(self.shape, dtype=bool)
        self.messages = crf.Messages.uniform(self.shape)
        self._active_box: Box | None = None
        self._last_w = self.weight(np.zeros((1, 1)))

    def integrate(self, obs: Observation) -> Box:
        """Add the observation's evidence and re-solve around its footprint."""
        if not self._observe(obs):
            return obs.rows, obs.cols
        self._last_w = w = self.weight(obs.z)
        box = (obs.rows, obs.cols)
        self.evidence[box] += self.sensor.log_likelihood_ratio(obs.z, obs.altitude_m)
        self._activate(box)
        return self.solve(w, *box)

    def _activate(self, box: Box, cells: np.ndarray | None = None) -> None:
        """Cells of ``box`` (all, or where ``cells``) take part in LBP, with a margin."""
        m = self.config.active_margin_cells
        grown = grow(box, m, self.shape)
        if cells is None:
            self.active[grown] = True
        else:
            pad = np.zeros(shape_of(grown), bool)
            r, c = box[0].start - grown[0].start, box[1].start - grown[1].start
            pad[r : r + cells.shape[0], c : c + cells.shape[1]] = cells
            if m:
                pad = ndimage.binary_dilation(pad, np.ones((2 * m + 1, 2 * m + 1), bool))
            self.active[grown] |= pad
        self._active_box = union(self._active_box, grown)

    def _window(self, rows: slice, cols: slice) -> Box | None:
        c = self.config
        if c.region == "map":
            return self._active_box
        if c.region == "margin":
            return grow((rows, cols), c.margin_cells, self.shape)
        return rows, cols

    def solve(self, w_same: float, rows: slice, cols: slice) -> Box:
        """Re-solve the marginals around a footprint (no new data); returns the region
        of ``belief`` rewritten."""
        win = self._window(rows, cols)
        if win is None:
            return slice(0, 0), slice(0, 0)
        _, self.last_solve = solve_evidence(
            self.evidence[win],
            w_same,
            messages=self.messages.window(*win),
            active=self.active[win],
            tol=self.config.tol,
            max_iterations=self.config.max_iterations,
            out=self.belief[win],
        )
        return win

    @classmethod
    def news_map(
        cls,
        observations: Sequence[Observation],
        box: Box,
        *,
        sensor: SensorModel,
        config: MappingConfig,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The per-cell evidence posterior ``σ(E)`` of the observations over ``box``:
        news carries evidence, not smoothed marginals, so the receiver smooths it once."""
        llr, carried = summed_llr(observations, box, sensor=sensor)
        return logistic(llr), carried

    def _fusable(self, box: Box) -> np.ndarray:
        """The per-cell evidence posterior: smoothing stays local, so the pairwise
        factors are never fused twice."""
        return logistic(self.evidence[box])

    def _write_fused(
        self, fused: np.ndarray, region: Box, news: NewsBelief, params: FusionParams | None
    ) -> Box:
        ev = logit(fused)
        self.evidence[region] = clip(ev, -EVIDENCE_CLIP, EVIDENCE_CLIP, out=ev)
        self._activate((news.rows, news.cols), news.carried)
        return self.solve(self._last_w, *region)
