"""Float32 screening of the IG planner's candidates, with decisions kept exactly as
the float64 gains make them.

The planner's cost is two logarithms a cell over every candidate footprint, and
float32 logarithms take a third of the time of float64 ones. A float32 gain is
within ``CELL_ERROR_NATS`` a cell of the float64 one, so each candidate's float32 sum
comes with a bound on its distance from the float64 sum. When the best candidate's
lower bound clears every other candidate's upper bound (by more than twice the
planner's 1e-12 tie tolerance), the float64 gains would choose the same action and
find no tie to break, so the planner takes it without computing them. Otherwise (ties, near-ties,
uniform maps at the start of a mission) it computes the float64 gains of the target
levels that hold a candidate able to win or tie (:func:`contenders`) and chooses
from them as before: the others provably can neither win nor tie. Decisions, and the
random streams, are the same to the bit.
"""

from __future__ import annotations

import math

import numpy as np

from autonomy import kernels
from autonomy.lattice import Action
from autonomy.scratch import Scratch

__all__ = [
    "CELL_ERROR_NATS",
    "candidate_gain",
    "clear_winner",
    "contenders",
    "negative_gain",
    "rate_entropy",
]

CELL_ERROR_NATS = 1e-6
"""Bound on ``|IG₃₂ − IG₆₄|`` for one cell, nats. About fourteen float32 roundings of
values at most ln 2 (≈ 14 × 2⁻²⁴ ≈ 8e-7); the largest error seen over beliefs in
[0, 1] and rates in (0, 0.5) is 1.8e-7 (the tests check it stays below a quarter of
the bound)."""

_TIE_RTOL = 1e-12  # choose_best's tie tolerance, relative
# Twice it, for the margins below: the other half covers the float64 roundings that
# the bounds leave out (IGd's discount products, a few ulps of a gain).
_MARGIN_RTOL = 2 * _TIE_RTOL


def negative_gain(belief: np.ndarray, fp: float, fn: float, scratch: Scratch) -> np.ndarray:
    """``−IG`` per cell of ``belief`` (any shape) in float32 (≤ 0); rates in (0, 1).

    ``P(z = 1) = fp + p (1 − fp − fn)`` and ``P(z = 0) = fn + (1 − p)(1 − fp − fn)``
    are formed from float32 copies of ``p`` and of ``1 − p`` (taken in float64), so
    both keep float32's relative precision near 0 and 1.

    Where the kernels are built, a 2-D float64 box with contiguous rows (a box of a
    map) goes through ``kernels.ig_screen``, one pass with the same arithmetic but for
    the logarithms' last bits and fused multiply-adds: within the same bound.

    Returns
    -------
    ndarray of float32, shape of ``belief``
        A work array of ``scratch``, which the next call overwrites.
    """
    k = 1.0 - fp - fn
    h_fp, h_fn = rate_entropy(fp), rate_entropy(fn)
    if (
        kernels.ig_screen is not None
        and belief.ndim == 2
        and belief.dtype == np.float64
        and belief.strides[1] == belief.itemsize
    ):
        (out,) = scratch.planes("ig-screen-compiled", np.float32, 1, belief.shape)
        kernels.ig_screen(belief, out, k, fp, fn, h_fp, h_fn - h_fp)
        return out
    x, y, out = scratch.planes("ig-screen", np.float32, 3, belief.shape)
    (d,) = scratch.planes("ig-screen", np.float64, 1, belief.shape)
    # Mixed-precision ufuncs go through numpy's slow buffered casting: copy first.
    np.copyto(x, belief, casting="same_kind")
    np.subtract(1.0, belief, out=d)
    np.copyto(y, d, casting="same_kind")
    x *= k
    x += fp  # P(z = 1)
    y *= k
    y += fn  # P(z = 0)
    np.log(x, out=out)
    out *= x
    np.log(y, out=x)
    x *= y
    out += x  # −H(z)
    out += h_fp  # −(H(z) − H(z | m)) for a symmetric sensor
    if h_fn != h_fp:
        np.copyto(x, belief, casting="same_kind")
        x *= h_fn - h_fp
        out += x
    return np.minimum(out, 0.0, out=out)


def candidate_gain(negative: np.ndarray) -> tuple[float, float]:
    """``(gain, bound)`` of a candidate from its cells of :func:`negative_gain`: the
    float64 sum, and how far the float64 gain can be from it."""
    g = -float(np.add.reduce(negative, axis=None, dtype=np.float64))
    n = negative.size
    # Per-cell float32 error, plus float64 accumulation (n roundings of the sum).
    return g, n * CELL_ERROR_NATS + n * 2.0**-52 * abs(g)


def clear_winner(approx: dict[Action, float], bound: dict[Action, float]) -> Action | None:
    """The action that :func:`~autonomy.planners.choose_best` would pick from the exact
    gains, if the bounds prove it and prove there is no tie; else None.

    Parameters
    ----------
    approx : dict
        Approximate gain of each candidate (≥ 0 up to its bound).
    bound : dict
        ``|exact − approx|`` is at most this, per candidate.
    """
    if len(approx) == 1:
        return next(iter(approx))
    if any(math.isnan(v) for v in approx.values()):
        return None
    best = max(approx, key=approx.__getitem__)
    low = approx[best] - bound[best]
    high = approx[best] + bound[best]
    rival = max(v + bound[a] for a, v in approx.items() if a is not best)
    # Exact gains: best ≥ low > rival ≥ every other, and the margin exceeds the tie
    # tolerance of the largest value the best could have.
    return best if low - rival > _MARGIN_RTOL * abs(high) else None


def contenders(approx: dict[Action, float], bound: dict[Action, float]) -> frozenset[Action]:
    """The actions whose exact gain may be the largest or tie with it (all of them
    when a gain is NaN): every other one's exact gain is provably below the largest
    exact gain by more than the tie tolerance, so it can neither win nor tie."""
    if any(math.isnan(v) for v in approx.values()):
        return frozenset(approx)
    best = max(approx, key=approx.__getitem__)
    low = approx[best] - bound[best]
    # x − tol·|x| grows with x, and the largest exact gain is at least ``low``.
    floor = low - _MARGIN_RTOL * abs(low)
    return frozenset(a for a, v in approx.items() if v + bound[a] >= floor)


def rate_entropy(p: float) -> float:
    """Binary entropy of a scalar rate, nats (0 at 0 and 1)."""
    if p <= 0.0 or p >= 1.0:
        return 0.0
    return -(p * math.log(p) + (1.0 - p) * math.log(1.0 - p))
