"""The pairwise CRF factor ``w_same`` (docs/method.md §3): equal, biased, or adaptive
to the photo's spatial correlation. :mod:`autonomy.crf` solves the CRF with it (and
re-exports these names)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = ["NORMALISATIONS", "adaptive_weight", "block_correlation", "pairwise_weight"]

_SOFT_K = 0.5


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


NORMALISATIONS: dict[str, Callable[..., float]] = {
    "sigmoid": lambda rho, k=_SOFT_K: _sigmoid(rho),
    "soft_sigmoid": lambda rho, k=_SOFT_K: _sigmoid(k * rho),
    "tanh": lambda rho, k=_SOFT_K: (math.tanh(rho) + 1.0) / 2.0,
    "soft_tanh": lambda rho, k=_SOFT_K: (math.tanh(k * rho) + 1.0) / 2.0,
    "hard_sigmoid": lambda rho, k=_SOFT_K: min(max((rho + 1.0) / 2.0, 0.0), 1.0),
    "hard_tanh": lambda rho, k=_SOFT_K: (min(max(rho, -1.0), 1.0) + 1.0) / 2.0,
}
"""Maps from a correlation ``ρ ∈ [−1, 1]`` to ``w_same ∈ [0, 1]`` (``k`` for the soft ones)."""


def block_correlation(observation: np.ndarray) -> float:
    """Pearson ``ρ`` of centre value and positive 4-neighbour count over 3×3 blocks.

    The patch is padded by edge values to a multiple of 3 in both axes and tiled into
    non-overlapping 3×3 blocks; each block gives ``(c, n)``. ``ρ = 0`` when either
    sample has zero variance (including a single block).

    Parameters
    ----------
    observation : ndarray, shape (rows, cols)
        Binary observation patch.
    """
    z = np.asarray(observation)
    if z.ndim != 2 or z.size == 0:
        raise ValueError(f"observation must be a non-empty 2-D patch, got shape {z.shape}")
    z = (z != 0).astype(np.float64)
    pr, pc = (-z.shape[0]) % 3, (-z.shape[1]) % 3
    if pr or pc:
        z = np.pad(z, ((0, pr), (0, pc)), mode="edge")
    blocks = z.reshape(z.shape[0] // 3, 3, z.shape[1] // 3, 3)
    c = blocks[:, 1, :, 1].ravel()
    n = (blocks[:, 0, :, 1] + blocks[:, 2, :, 1] + blocks[:, 1, :, 0] + blocks[:, 1, :, 2]).ravel()
    dc, dn = c - c.mean(), n - n.mean()
    sc, sn = _dot(dc, dc), _dot(dn, dn)
    if sc <= 0.0 or sn <= 0.0:
        return 0.0
    return float(np.clip(_dot(dc, dn) / math.sqrt(sc * sn), -1.0, 1.0))


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a · b`` by numpy's pairwise sum, which adds in the same order on every
    processor: BLAS's dot picks its kernel, and with it the order of the sum, by the
    processor (OpenBLAS's Zen and SkylakeX kernels differ in the last bit), and an
    adaptive weight one ulp apart moves the beliefs."""
    return float(np.add.reduce(a * b))


def adaptive_weight(observation: np.ndarray, normalisation: str, *, k: float = _SOFT_K) -> float:
    """Adaptive ``w_same = f(ρ)`` of docs/method.md §3 for a binary observation patch."""
    try:
        f = NORMALISATIONS[normalisation]
    except KeyError:
        allowed = ", ".join(NORMALISATIONS)
        raise ValueError(f"normalisation {normalisation!r} is not one of {allowed}") from None
    return float(f(block_correlation(observation), k))


def pairwise_weight(
    kind: str,
    *,
    observation: np.ndarray | None = None,
    normalisation: str = "sigmoid",
    biased_w: float = 0.7,
    k: float = _SOFT_K,
) -> float:
    """``w_same`` for ``kind`` = ``"equal"`` (0.5), ``"biased"`` or ``"adaptive"``."""
    if kind == "equal":
        return 0.5
    if kind == "biased":
        return float(biased_w)
    if kind == "adaptive":
        if observation is None:
            raise ValueError("adaptive weights need the current observation patch")
        return adaptive_weight(observation, normalisation, k=k)
    raise ValueError(f"weights {kind!r} is not one of equal, biased, adaptive")
