"""Belief fusion rules and news beliefs (SPEC.md §5).

Every rule is elementwise; inputs and output are clipped to ``[ε, 1 − ε]``
(``ε = 1e-6``). Bayesian, log-odds and Dempster–Shafer fusion are the same function
for binary beliefs (the tests show it); a news belief of 0.5 leaves a cell unchanged
under them, while the averaging rules (weighted, consensus, covariance intersection,
confidence-weighted) pull it toward 0.5 — the failure the paper's figures show when a
whole map is fused. The masked variant fuses only the cells a news belief carries.

A *news belief* holds what a UAV observed since it last shared with a receiver. It
is kept as the UAV's observation log with one cursor per receiver (BM) or one for
all (BS), so its cost is the area the news covers: a news map is built only at an
exchange, over the bounding box of the observations it carries.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "FUSION_RULES",
    "IDENTITY_AT_HALF",
    "FusionParams",
    "NewsBelief",
    "NewsLog",
    "fuse",
]

_EPS = 1e-6


@dataclass(frozen=True)
class FusionParams:
    """Parameters of the fusion rules.

    Parameters
    ----------
    alpha : float
        Weighted average: weight of the local belief (0.5).
    consensus_rate : float
        Consensus step ``ε_c`` (0.5).
    omega : float
        Covariance intersection: weight of the local log-odds (0.5).
    eps : float
        Clip of inputs and output to ``[eps, 1 − eps]`` (1e-6).
    """

    alpha: float = 0.5
    consensus_rate: float = 0.5
    omega: float = 0.5
    eps: float = _EPS

    def __post_init__(self) -> None:
        for name in ("alpha", "consensus_rate", "omega"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")
        if not 0.0 < self.eps < 0.5:
            raise ValueError(f"eps must be in (0, 0.5), got {self.eps!r}")


def _logit(p: np.ndarray) -> np.ndarray:
    return np.log(p) - np.log1p(-p)


def _logistic(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _bayes(b, n, **_):
    num = b * n
    den = 1.0 - b
    den *= 1.0 - n
    den += num
    num /= den
    return num


def _weighted(b, n, *, alpha, **_):
    return alpha * b + (1.0 - alpha) * n


def _consensus(b, n, *, consensus_rate, **_):
    return b + consensus_rate * (n - b)


def _log_odds(b, n, **_):
    return _logistic(_logit(b) + _logit(n))


def _covariance_intersection(b, n, *, omega, **_):
    return _logistic(omega * _logit(b) + (1.0 - omega) * _logit(n))


def _confidence_weighted(b, n, *, local_error_rate, sender_error_rate, **_):
    w_l, w_s = 1.0 - local_error_rate, 1.0 - sender_error_rate
    return (w_l * b + w_s * n) / (w_l + w_s)


def _dempster_shafer(b, n, **_):
    # 1 − K, K = b(1 − n) + (1 − b)n the conflict mass, is taken as the agreement mass
    # b n + (1 − b)(1 − n): the same number, without the cancellation of 1 − K when
    # the two beliefs conflict strongly (K → 1).
    agreement = b * n + (1.0 - b) * (1.0 - n)
    return b * n / agreement


FUSION_RULES: dict[str, Callable[..., np.ndarray]] = {
    "bayes": _bayes,
    "weighted": _weighted,
    "consensus": _consensus,
    "log_odds": _log_odds,
    "covariance_intersection": _covariance_intersection,
    "confidence_weighted": _confidence_weighted,
    "dempster_shafer": _dempster_shafer,
}
"""The seven rules of SPEC.md §5 by mission-file name."""

IDENTITY_AT_HALF = frozenset({"bayes", "log_odds", "dempster_shafer"})
"""Rules for which a news belief of 0.5 changes nothing (beyond the ε clip)."""


def fuse(
    rule: str,
    local: np.ndarray,
    news: np.ndarray | float,
    *,
    params: FusionParams | None = None,
    local_error_rate: float = 0.0,
    sender_error_rate: float = 0.0,
    **overrides: float,
) -> np.ndarray:
    """Fuse a news belief into a local belief, elementwise.

    Parameters
    ----------
    rule : str
        One of :data:`FUSION_RULES`.
    local : ndarray
        The receiver's belief ``B``.
    news : ndarray or float
        The sender's news belief ``B̂`` (broadcast against ``local``).
    params : FusionParams, optional
        α, ε_c, ω, ε; single ones can be given as keywords (``alpha=0.3``).
    local_error_rate, sender_error_rate : float
        ``σ(h)`` at the receiver's and the sender's altitudes (confidence-weighted).

    Returns
    -------
    ndarray
        Fused belief in ``[ε, 1 − ε]``, shape of ``local`` and ``news`` broadcast.
    """
    try:
        f = FUSION_RULES[rule]
    except KeyError:
        raise ValueError(f"fusion rule {rule!r} is not one of {', '.join(FUSION_RULES)}") from None
    p = params or FusionParams()
    if overrides:
        unknown = set(overrides) - {"alpha", "consensus_rate", "omega", "eps"}
        if unknown:
            raise ValueError(f"unknown fusion parameter(s): {', '.join(sorted(unknown))}")
        p = FusionParams(**{**p.__dict__, **overrides})
    lo, hi = p.eps, 1.0 - p.eps
    b = np.clip(np.asarray(local, dtype=np.float64), lo, hi)
    n = np.clip(np.asarray(news, dtype=np.float64), lo, hi)
    out = f(
        b,
        n,
        alpha=p.alpha,
        consensus_rate=p.consensus_rate,
        omega=p.omega,
        local_error_rate=local_error_rate,
        sender_error_rate=sender_error_rate,
    )
    return np.clip(out, lo, hi)


@dataclass(frozen=True, eq=False)
class NewsBelief:
    """A news belief over the bounding box of the observations it carries.

    Attributes
    ----------
    rows, cols : slice
        Bounding box in the field raster.
    belief : ndarray, shape (box rows, box cols)
        ``B̂``: 0.5 at cells it does not carry.
    carried : ndarray of bool, same shape
        Cells some observation of the news saw.
    sender : int
        UAV id of the sender.
    sender_altitude_m : float
        The sender's altitude when it sent (confidence-weighted fusion).
    """

    rows: slice
    cols: slice
    belief: np.ndarray
    carried: np.ndarray
    sender: int
    sender_altitude_m: float


class NewsLog:
    """A UAV's own observations since it last shared, per receiver.

    With ``per_receiver=False`` (BS) one cursor serves every receiver: sending to
    anyone resets the news for all. With ``per_receiver=True`` (BM) each receiver has
    its own cursor: sending to ``j`` resets only the news for ``j``. The log keeps
    each observation once, whatever the number of receivers, and forgets it once
    every receiver has had it.
    """

    def __init__(self, per_receiver: bool) -> None:
        self.per_receiver = per_receiver
        self._entries: list = []
        self._offset = 0  # absolute index of _entries[0]
        self._cursors: dict[int, int] = {}
        self._shared_cursor = 0

    def append(self, observation: object) -> None:
        self._entries.append(observation)

    def _cursor(self, receiver: int) -> int:
        if not self.per_receiver:
            return self._shared_cursor
        return self._cursors.get(receiver, 0)

    def pending(self, receiver: int) -> list:
        """Observations ``receiver`` has not had from this UAV yet, oldest first."""
        start = max(self._cursor(receiver) - self._offset, 0)
        return self._entries[start:]

    def mark_sent(self, receiver: int) -> None:
        """BM: everything logged so far has reached ``receiver``."""
        if not self.per_receiver:
            raise ValueError("a BS news log is reset for all receivers: use mark_sent_to_all")
        self._cursors[receiver] = self._offset + len(self._entries)

    def mark_sent_to_all(self) -> None:
        """BS: the news has been sent; it starts again from nothing."""
        if self.per_receiver:
            raise ValueError("a BM news log is reset per receiver: use mark_sent")
        self._shared_cursor = self._offset + len(self._entries)
        self._entries.clear()
        self._offset = self._shared_cursor

    def prune_for(self, receivers: list[int]) -> None:
        """BM: forget what every one of ``receivers`` has had (one never met keeps
        everything: the whole log is its news)."""
        if not self.per_receiver or not receivers:
            return
        low = min(self._cursors.get(r, 0) for r in receivers)
        drop = low - self._offset
        if drop > 0:
            del self._entries[:drop]
            self._offset += drop

    def __len__(self) -> int:
        return len(self._entries)
