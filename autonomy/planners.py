"""Planners: information gain (IG), IGd, Random and Sweep behind one protocol
(docs/method.md §4–5).

The expected information gain of one cell is the mutual information between the
cell and its next observation, ``IG = H(p) − Σ_z P(z) H(p⁺(z)) = H(z) − H(z | m)``,
which needs two logarithms per cell instead of six: with ``P(z=1) = p(1 − fn) + (1 −
p) fp`` it is ``H_b(P(z=1)) − p H_b(fn) − (1 − p) H_b(fp)``. The tests check it
against the expectation over ``z`` written out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autonomy.belief import cell_entropy, interior_entropy
from autonomy.boxes import Box, bounding_box, iou, relative
from autonomy.lattice import Action, Lattice, Pose
from autonomy.scratch import Scratch
from autonomy.screening import (
    candidate_gain,
    clear_winner,
    contenders,
    negative_gain,
    rate_entropy,
)
from autonomy.sensor import SensorModel

__all__ = [
    "IGPlanner",
    "IGdPlanner",
    "Planner",
    "RandomPlanner",
    "SweepPlanner",
    "best_sweep_level",
    "choose_best",
    "information_gain",
]


def information_gain(
    belief: np.ndarray | float,
    error_rate: float | None = None,
    *,
    false_positive: float | None = None,
    false_negative: float | None = None,
) -> np.ndarray:
    """Expected information gain (nats) of observing each cell once.

    Parameters
    ----------
    belief : array_like, any shape
        ``P(m = 1)`` per cell.
    error_rate : float
        Symmetric sensor error rate ``σ̂``.
    false_positive, false_negative : float, optional
        Asymmetric rates instead of ``error_rate``.

    Returns
    -------
    ndarray, same shape as ``belief``, ≥ 0.
    """
    if false_positive is None and false_negative is None:
        if error_rate is None:
            raise ValueError("give error_rate, or false_positive and false_negative")
        false_positive = false_negative = error_rate
    elif false_positive is None or false_negative is None:
        raise ValueError("false_positive and false_negative go together")
    for name, r in (("false_positive", false_positive), ("false_negative", false_negative)):
        if not 0.0 <= r <= 1.0:
            raise ValueError(f"{name} must be in [0, 1], got {r!r}")
    p = np.asarray(belief, dtype=np.float64)
    # P(z = 1) = p (1 − fn) + (1 − p) fp, written with one multiply-add per cell.
    p_z1 = p * (1.0 - false_negative - false_positive)
    p_z1 += false_positive
    inside = 0.0 < false_positive < 1.0 and 0.0 < false_negative < 1.0
    ig = interior_entropy(p_z1) if inside else cell_entropy(p_z1)
    h_fp, h_fn = rate_entropy(false_positive), rate_entropy(false_negative)
    ig -= h_fp
    if h_fn != h_fp:
        ig -= p * (h_fn - h_fp)
    return np.maximum(ig, 0.0, out=ig) if isinstance(ig, np.ndarray) else np.maximum(ig, 0.0)


class Planner(Protocol):
    """Chooses the next action from the belief map and the current pose.

    ``neighbours`` are the lattice poses of the teammates within communication range
    (position sharing); planners that do not use them ignore them.
    """

    def plan(
        self,
        belief: np.ndarray,
        pose: Pose,
        *,
        rng: np.random.Generator,
        neighbours: Sequence[Pose] = (),
    ) -> Action: ...

    def reset(self) -> None: ...


@dataclass(frozen=True)
class _Level:
    """The candidates of one target level: their footprints' union, the level's
    rates, and each footprint relative to the union."""

    box: Box
    false_positive: float
    false_negative: float
    footprints: tuple[tuple[Action, Box], ...]


class IGPlanner:
    """Greedy one-step planner: the admissible action whose footprint gains most.

    Ties (within 1e-12 relative) are broken uniformly at random with ``rng``. The
    candidates are scored in float32 first (:mod:`autonomy.screening`); the choice
    is always the one the float64 gains make.

    Parameters
    ----------
    lattice : Lattice
    sensor : SensorModel
    scratch : Scratch, optional
        Work arrays, shared with the other UAVs of the mission.
    """

    def __init__(
        self, lattice: Lattice, sensor: SensorModel, *, scratch: Scratch | None = None
    ) -> None:
        self.lattice = lattice
        self.sensor = sensor
        self._scratch = scratch or Scratch()
        self._rates = [sensor.rates(h) for h in lattice.altitudes_m()]
        self._footprints: dict[Pose, Box] = {}
        self._candidates: dict[Pose, tuple[_Level, ...]] = {}
        inside = all(0.0 < r < 1.0 for rates in self._rates for r in rates)
        self._screens = inside  # float32 screening needs every rate in (0, 1)
        self.reset()

    def reset(self) -> None:
        """IG keeps no memory between decisions (only when its float32 screen last
        helped, which changes no decision)."""
        self._skip_screen = 0
        self._screen_backoff = 1

    def footprint(self, pose: Pose) -> Box:
        """Footprint cells of a lattice pose (cached: poses repeat all mission long)."""
        fp = self._footprints.get(pose)
        if fp is None:
            fp = self.sensor.footprint(self.lattice.field, *self.lattice.to_metres(pose))
            self._footprints[pose] = fp
        return fp

    def _levels(self, pose: Pose) -> tuple[_Level, ...]:
        """The admissible actions from ``pose`` grouped by target level (cached: a
        mission visits a few hundred poses, thousands of times)."""
        levels = self._candidates.get(pose)
        if levels is None:
            by_level: dict[int, list[tuple[Action, Box]]] = {}
            for a in self.lattice.admissible(pose):
                target = pose.moved(a)
                by_level.setdefault(target.level, []).append((a, self.footprint(target)))
            built = []
            for level, cands in by_level.items():
                # Same-level candidates overlap heavily: IG is evaluated once on their union.
                box = bounding_box(fp for _, fp in cands)
                fpr, fnr = self._rates[level]
                rel = tuple((a, relative(fp, box)) for a, fp in cands)
                built.append(_Level(box, fpr, fnr, rel))
            levels = self._candidates[pose] = tuple(built)
        return levels

    def gains(
        self, belief: np.ndarray, pose: Pose, *, needed: frozenset[Action] | None = None
    ) -> dict[Action, float]:
        """``IG_a`` of every admissible action (nats); with ``needed``, of the actions
        of the target levels that hold one of ``needed`` (each level's union box and
        sums are the same either way, so are the values, to the bit)."""
        out: dict[Action, float] = {}
        for c in self._levels(pose):
            if needed is not None and not any(a in needed for a, _ in c.footprints):
                continue
            ig = information_gain(
                belief[c.box], false_positive=c.false_positive, false_negative=c.false_negative
            )
            for a, rel in c.footprints:
                out[a] = float(ig[rel].sum())
        return out

    def screened_gains(
        self, belief: np.ndarray, pose: Pose
    ) -> tuple[dict[Action, float], dict[Action, float]] | None:
        """:meth:`gains` in float32, each with a bound on its distance from the float64
        value (see :mod:`autonomy.screening`); None for a sensor it cannot screen."""
        if not self._screens:
            return None
        approx: dict[Action, float] = {}
        bound: dict[Action, float] = {}
        for c in self._levels(pose):
            neg = negative_gain(belief[c.box], c.false_positive, c.false_negative, self._scratch)
            for a, rel in c.footprints:
                approx[a], bound[a] = candidate_gain(neg[rel])
        return approx, bound

    def _choose(
        self, belief: np.ndarray, pose: Pose, rng: np.random.Generator, others: Sequence[Box] = ()
    ) -> Action:
        """The action :func:`choose_best` picks from the float64 gains (discounted by
        ``others``, IGd). The float32 screen gives it outright when its bounds prove
        it; otherwise it names the actions that can still win or tie, and only their
        target levels are scored in float64 (the others provably cannot matter)."""
        needed: frozenset[Action] | None = None
        if self._skip_screen:
            self._skip_screen -= 1
        else:
            verdict = self._screen_verdict(belief, pose, others)
            if isinstance(verdict, Action):
                return verdict
            needed = verdict
        gains = self.gains(belief, pose, needed=needed)
        # One factor at a time, not times _discount()'s product: the float64 gains
        # are rounded as they always were, and the choice stays the same to the bit.
        for a in gains if others else ():
            mine = self.footprint(pose.moved(a))
            for fp in others:
                gains[a] *= 1.0 - iou(mine, fp)
        return choose_best(gains, rng)

    def _screen_verdict(
        self, belief: np.ndarray, pose: Pose, others: Sequence[Box]
    ) -> Action | frozenset[Action] | None:
        """The screen's answer: the action, when proven; else the contenders (None
        when the sensor cannot be screened)."""
        screened = self.screened_gains(belief, pose)
        if screened is None:
            return None
        approx, bound = screened
        for a in approx if others else ():
            f = _discount(self.footprint(pose.moved(a)), others)
            approx[a] *= f
            bound[a] *= f
        best = clear_winner(approx, bound)
        if best is not None:
            self._screen_backoff = 1
            return best
        # Undecided screens come in runs (a map nearly known everywhere, whose gains
        # are all within float32's reach): skip the next ones, doubling.
        self._skip_screen = self._screen_backoff
        self._screen_backoff = min(2 * self._screen_backoff, _MAX_SCREEN_BACKOFF)
        return contenders(approx, bound)

    def plan(
        self,
        belief: np.ndarray,
        pose: Pose,
        *,
        rng: np.random.Generator,
        neighbours: Sequence[Pose] = (),
    ) -> Action:
        return self._choose(belief, pose, rng)


_MAX_SCREEN_BACKOFF = 32


def _discount(mine: Box, others: Sequence[Box]) -> float:
    f = 1.0
    for fp in others:
        f *= 1.0 - iou(mine, fp)
    return f


class IGdPlanner(IGPlanner):
    """IG with position sharing (docs/method.md §5): each candidate's gain is discounted by
    ``Π_j (1 − IoU(fp(x̂_a), fp(x_j)))`` over the neighbours' footprints."""

    def plan(
        self,
        belief: np.ndarray,
        pose: Pose,
        *,
        rng: np.random.Generator,
        neighbours: Sequence[Pose] = (),
    ) -> Action:
        return self._choose(belief, pose, rng, [self.footprint(n) for n in neighbours])


def choose_best(gains: dict[Action, float], rng: np.random.Generator) -> Action:
    """The action of largest gain; ties (1e-12 relative) broken uniformly at random."""
    actions = list(gains)
    values = np.fromiter(gains.values(), dtype=np.float64, count=len(actions))
    best = values.max()
    ties = np.flatnonzero(values >= best - 1e-12 * max(abs(best), 1e-300))
    if ties.size == 1:
        return actions[int(ties[0])]
    return actions[int(ties[rng.integers(ties.size)])]


class RandomPlanner:
    """Uniform choice over the admissible actions (hover included)."""

    def __init__(self, lattice: Lattice) -> None:
        self.lattice = lattice

    def reset(self) -> None:
        """Random keeps no memory."""

    def plan(
        self,
        belief: np.ndarray,
        pose: Pose,
        *,
        rng: np.random.Generator,
        neighbours: Sequence[Pose] = (),
    ) -> Action:
        actions = self.lattice.admissible(pose)
        return actions[int(rng.integers(len(actions)))]


def best_sweep_level(lattice: Lattice, sensor: SensorModel) -> int:
    """The level whose unclipped footprint has the largest IG under a uniform prior."""
    cells_per_m2 = 1.0 / lattice.field.cell_m**2
    scores = []
    for h in lattice.altitudes_m():
        fp, fn = sensor.rates(h)
        ig = float(information_gain(0.5, false_positive=fp, false_negative=fn))
        scores.append(ig * sensor.footprint_side_m(h) ** 2 * cells_per_m2)
    return int(np.argmax(scores))


class SweepPlanner:
    """Boustrophedon over the horizontal lattice at one altitude, one step a decision.

    The UAV first climbs (or descends) to the sweep level, then follows the rows from
    the south-west corner: east along row 0, one step north, west along row 1, and so
    on; at the end of the pattern it flies it back in reverse, indefinitely.

    Parameters
    ----------
    lattice : Lattice
    level : int
        Sweep level; see :func:`best_sweep_level` for the default.
    """

    def __init__(self, lattice: Lattice, level: int) -> None:
        if not 0 <= level < lattice.levels:
            raise ValueError(f"sweep level must be in [0, {lattice.levels - 1}], got {level!r}")
        self.lattice = lattice
        self.level = level
        h = lattice.horizontal
        self._path = [
            (north, east if north % 2 == 0 else h - 1 - east)
            for north in range(h)
            for east in range(h)
        ]
        self.reset()

    def reset(self) -> None:
        self._index = 0
        self._direction = 1

    def _advance(self) -> None:
        nxt = self._index + self._direction
        if not 0 <= nxt < len(self._path):
            self._direction = -self._direction
            nxt = self._index + self._direction
        self._index = nxt

    def plan(
        self,
        belief: np.ndarray,
        pose: Pose,
        *,
        rng: np.random.Generator,
        neighbours: Sequence[Pose] = (),
    ) -> Action:
        if pose.level != self.level:
            return Action.UP if pose.level < self.level else Action.DOWN
        if (pose.north, pose.east) == self._path[self._index]:
            self._advance()
        north, east = self._path[self._index]
        if east != pose.east:
            return Action.RIGHT if east > pose.east else Action.LEFT
        if north != pose.north:
            return Action.FRONT if north > pose.north else Action.BACK
        return Action.HOVER
