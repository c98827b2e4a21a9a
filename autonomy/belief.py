"""Belief map update and the map metrics (docs/method.md §3, §6); the metrics kept up to
date as a map changes are :mod:`autonomy.running_metrics`.

Beliefs are float64 ``P(m = 1)`` kept inside ``[BELIEF_EPS, 1 − BELIEF_EPS]`` so that
log-odds stay finite however many observations a cell receives. Entropies are in nats.
"""

from __future__ import annotations

import numpy as np

from autonomy.sensor import binary_index

__all__ = [
    "BELIEF_EPS",
    "bayes_update",
    "cell_entropy",
    "clip",
    "coverage",
    "entropy",
    "interior_entropy",
    "logistic",
    "logit",
    "mse",
]

BELIEF_EPS = 1e-12
_TINY = np.finfo(np.float64).tiny


def bayes_update(
    belief: np.ndarray, z: np.ndarray, *, false_positive: float, false_negative: float
) -> np.ndarray:
    """Per-cell Bayes posterior ``B⁺ = B p(z|1) / (B p(z|1) + (1 − B) p(z|0))``.

    Parameters
    ----------
    belief : ndarray, shape (...)
        Prior ``P(m = 1)`` of the observed cells.
    z : ndarray of bool or uint8, same shape
        Binary observation.
    false_positive, false_negative : float
        ``p(z=1 | m=0)`` and ``p(z=0 | m=1)``.

    Returns
    -------
    ndarray, same shape, float64
    """
    # Odds form: one likelihood-ratio lookup instead of two likelihood arrays; take()
    # is several times faster than where() with scalar branches.
    lut = np.array(
        [false_negative / (1.0 - false_positive), (1.0 - false_negative) / false_positive]
    )
    ratio = lut.take(binary_index(z), mode="clip")
    num = belief * ratio
    den = num + (1.0 - belief)
    post = np.divide(num, den, out=num)
    return clip(post, BELIEF_EPS, 1.0 - BELIEF_EPS, out=post)


def clip(x: np.ndarray, lo: float, hi: float, *, out: np.ndarray | None = None) -> np.ndarray:
    """``np.clip(x, lo, hi)`` (the same numbers: NaN goes through) as the array's own
    ``clip``: without np.clip's Python-level overhead, which counts on the boxes of a few
    thousand cells that the hot paths clip several times a step, and in one pass (two
    ufuncs, ``np.maximum`` then ``np.minimum``, take six times as long on a map)."""
    if np.ndim(x) == 0 and out is None:
        return np.clip(x, lo, hi)
    return np.asarray(x).clip(lo, hi, out=out)


def logit(p: np.ndarray) -> np.ndarray:
    """Log-odds ``log(p / (1 − p))``, elementwise (``log1p`` keeps it exact near 0)."""
    return np.log(p) - np.log1p(-p)


def logistic(x: np.ndarray) -> np.ndarray:
    """The inverse of :func:`logit`, ``1 / (1 + e^(−x))``, as ``(1 + tanh(x/2)) / 2``:
    no overflow for large ``|x|``."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def cell_entropy(p: np.ndarray | float) -> np.ndarray:
    """Binary entropy ``−p ln p − (1 − p) ln(1 − p)`` in nats, elementwise (0 at 0 and 1)."""
    p = np.asarray(p, dtype=np.float64)
    q = 1.0 - p
    # p·log(max(p, tiny)) is 0 at p = 0 without a warning, and log stays vectorised
    # (scipy.special.xlogy is several times slower).
    return -(p * np.log(np.maximum(p, _TINY)) + q * np.log(np.maximum(q, _TINY)))


def interior_entropy(p: np.ndarray) -> np.ndarray:
    """Binary entropy (nats) for values strictly inside (0, 1), as every stored belief
    is: two passes fewer than :func:`cell_entropy`, which also accepts 0 and 1."""
    p = np.asarray(p, dtype=np.float64)
    q = 1.0 - p
    h = np.log(p)
    h *= p
    t = np.log(q)
    t *= q
    h += t
    return np.negative(h, out=h) if h.ndim else -h


def entropy(belief: np.ndarray) -> float:
    """Total map entropy ``Σ_i H(B_i)`` in nats."""
    return float(cell_entropy(belief).sum())


def mse(belief: np.ndarray, truth: np.ndarray) -> float:
    """``mean_i (B_i − m_i)²`` against a binary ground truth of the same shape."""
    if belief.shape != truth.shape:
        raise ValueError(f"belief shape {belief.shape} differs from truth shape {truth.shape}")
    return float(np.mean((belief - truth) ** 2))


def coverage(observed: np.ndarray) -> float:
    """Fraction of cells observed at least once."""
    return float(np.count_nonzero(observed)) / observed.size
