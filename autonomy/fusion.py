"""Belief fusion rules (docs/method.md §5).

Every rule is elementwise; inputs and output are clipped to ``[ε, 1 − ε]``
(``ε = 1e-6``). Bayesian, log-odds and Dempster–Shafer fusion are the same function
for binary beliefs (the tests show it); a news belief of 0.5 leaves a cell unchanged
under them, while the averaging rules (weighted, consensus, covariance intersection,
confidence-weighted) pull it toward 0.5 — the failure the paper's figures show when a
whole map is fused. The masked variant fuses only the cells a news belief carries.

News beliefs themselves (what is sent, and when) are :mod:`autonomy.news`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from autonomy import kernels
from autonomy.belief import clip, logistic, logit
from autonomy.params import check_settings, setting

__all__ = [
    "FUSION_RULES",
    "IDENTITY_AT_HALF",
    "ErrorRates",
    "FusionParams",
    "exchange_constants",
    "fuse",
]

_EPS = 1e-6


class ErrorRates(TypedDict, total=False):
    """The error-rate keywords of :func:`fuse` (confidence-weighted fusion only)."""

    local_error_rate: float
    sender_error_rate: float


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

    alpha: float = setting(0.5, kind=float, lo=0.0, hi=1.0, help="α of weighted fusion")
    consensus_rate: float = setting(0.5, kind=float, lo=0.0, hi=1.0, help="ε_c of consensus fusion")
    omega: float = setting(0.5, kind=float, lo=0.0, hi=1.0, help="ω of covariance intersection")
    eps: float = setting(
        _EPS,
        kind=float,
        lo=0.0,
        hi=0.5,
        lo_open=True,
        hi_open=True,
        help="clip ε of fusion inputs and output",
    )

    def __post_init__(self) -> None:
        check_settings(self)


def _bayes(b: np.ndarray, n: np.ndarray, **_: float) -> np.ndarray:
    num = b * n
    den = 1.0 - b
    den *= 1.0 - n
    den += num
    num /= den
    return num


def _log_odds(b: np.ndarray, n: np.ndarray, **_: float) -> np.ndarray:
    return logistic(logit(b) + logit(n))


def _covariance_intersection(
    b: np.ndarray, n: np.ndarray, *, omega: float, **_: float
) -> np.ndarray:
    news = (1.0 - omega) * logit(n)
    if b.ndim == 0 or np.ndim(news) != 0 or news != 0.0:
        return logistic(omega * logit(b) + news)
    # News of 0.5 (log-odds 0: an averaging rule's whole map, every exchange): the
    # same numbers in three passes fewer. Adding 0 changes nothing but a zero's sign,
    # which tanh and then 1 + lose. Halving ω·x rounds as scaling x by ω/2 does while
    # both are normal numbers; where they are not (ω below 2^-900), 1 + tanh of
    # either is 1.
    x = logit(b)
    x *= 0.5 * omega
    np.tanh(x, out=x)
    x += 1.0
    x *= 0.5
    return x


def _dempster_shafer(b: np.ndarray, n: np.ndarray, **_: float) -> np.ndarray:
    # 1 − K, K = b(1 − n) + (1 − b)n the conflict mass, is taken as the agreement mass
    # b n + (1 − b)(1 − n): the same number, without the cancellation of 1 − K when
    # the two beliefs conflict strongly (K → 1).
    agreement = b * n + (1.0 - b) * (1.0 - n)
    return b * n / agreement


# The linear rules write over ``b``, which fuse() owns (the clipped copy of the local
# belief, or the output buffer): no map-sized temporaries, as an averaging rule fuses
# whole maps. Each does αb + (1 − α)n, b + ε(n − b), (w_l b + w_s n)/(w_l + w_s) with
# the operations in that order.
def _weighted_into(b: np.ndarray, n: np.ndarray, *, alpha: float, **_: float) -> np.ndarray:
    b *= alpha
    b += (1.0 - alpha) * n
    return b


def _consensus_into(
    b: np.ndarray, n: np.ndarray, *, consensus_rate: float, **_: float
) -> np.ndarray:
    step = n - b
    step *= consensus_rate
    b += step
    return b


def _confidence_weighted_into(
    b: np.ndarray,
    n: np.ndarray,
    *,
    local_error_rate: float,
    sender_error_rate: float,
    **_: float,
) -> np.ndarray:
    w_l, w_s = 1.0 - local_error_rate, 1.0 - sender_error_rate
    b *= w_l
    b += w_s * n
    b /= w_l + w_s
    return b


_IN_PLACE_RULES: dict[str, Callable[..., np.ndarray]] = {
    "weighted": _weighted_into,
    "consensus": _consensus_into,
    "confidence_weighted": _confidence_weighted_into,
}
# A whole map fused with one news value (0.5 outside the news box, every exchange
# of an averaging rule), in one compiled pass: each rule's kernel code and its
# constants (x, y, z) as fuse_scalar takes them, made by numpy's own operations on n.
_SCALAR_RULES: dict[str, Callable[..., tuple[int, float, float, float]]] = {
    "weighted": lambda n, *, alpha, **_: (0, alpha, float((1.0 - alpha) * n), 0.0),
    "consensus": lambda n, *, consensus_rate, **_: (1, float(n), consensus_rate, 0.0),
    "confidence_weighted": lambda n, *, local_error_rate, sender_error_rate, **_: (
        2,
        1.0 - local_error_rate,
        float((1.0 - sender_error_rate) * n),
        (1.0 - local_error_rate) + (1.0 - sender_error_rate),
    ),
}
# And for an exchange, kernels.fuse_box's constants for the news box, (x, k, z) of
# b x + k n, b + (n − b) k and (b x + k n) / z: the same operations as the rules'.
_NEWS_BOX_RULES: dict[str, Callable[..., tuple[float, float, float]]] = {
    "weighted": lambda *, alpha, **_: (alpha, 1.0 - alpha, 0.0),
    "consensus": lambda *, consensus_rate, **_: (0.0, consensus_rate, 0.0),
    "confidence_weighted": lambda *, local_error_rate, sender_error_rate, **_: (
        1.0 - local_error_rate,
        1.0 - sender_error_rate,
        (1.0 - local_error_rate) + (1.0 - sender_error_rate),
    ),
}
# Of those, the rules whose every operation is, for a fixed news value, a rounded
# multiplication, addition or division by a non-negative constant of the local
# value: the result never decreases as it grows (consensus's n − b does not qualify).
_MONOTONE_IN_LOCAL = frozenset({"weighted", "confidence_weighted"})


def _stays_inside(
    into: Callable[..., np.ndarray], n: np.ndarray, lo: float, hi: float, kw: dict[str, float]
) -> bool:
    """Whether a monotone rule with a scalar news value maps ``[lo, hi]`` into
    itself, in floating point: its output clip would then change nothing. (A whole
    map fused with 0.5, every exchange of an averaging rule: two passes fewer.)"""
    ends = into(np.array([lo, hi]), n, **kw)
    return bool(lo <= ends[0] and ends[1] <= hi)


def _on_a_copy(into: Callable[..., np.ndarray]) -> Callable[..., np.ndarray]:
    """A linear rule that leaves its inputs alone (and broadcasts them)."""

    def rule(b: np.ndarray, n: np.ndarray, **params: float) -> np.ndarray:
        own = np.array(np.broadcast_to(b, np.broadcast_shapes(np.shape(b), np.shape(n))))
        return into(own, n, **params)

    return rule


_weighted = _on_a_copy(_weighted_into)
_consensus = _on_a_copy(_consensus_into)
_confidence_weighted = _on_a_copy(_confidence_weighted_into)

FUSION_RULES: dict[str, Callable[..., np.ndarray]] = {
    "bayes": _bayes,
    "weighted": _weighted,
    "consensus": _consensus,
    "log_odds": _log_odds,
    "covariance_intersection": _covariance_intersection,
    "confidence_weighted": _confidence_weighted,
    "dempster_shafer": _dempster_shafer,
}
"""The seven rules of docs/method.md §5 by mission-file name."""

IDENTITY_AT_HALF = frozenset({"bayes", "log_odds", "dempster_shafer"})
"""Rules for which a news belief of 0.5 changes nothing (beyond the ε clip)."""


def _fuse_in_place(
    rule: str, b: np.ndarray, n: np.ndarray, lo: float, hi: float, kw: dict[str, float]
) -> np.ndarray:
    """A linear rule written over ``b`` (``n`` broadcast to it), then clipped to
    ``[lo, hi]`` where that could change a number."""
    if n.ndim == 0 and kernels.fuse_scalar is not None and kernels.readable(b, np.float64):
        # The rule and its clip in one pass: the same numbers (the clip changes
        # nothing where the numpy path below proves it may leave it out).
        kernels.fuse_scalar(b, *_SCALAR_RULES[rule](n, **kw), lo, hi)
        return b
    into = _IN_PLACE_RULES[rule]
    fused = into(b, n, **kw)
    if n.ndim == 0 and rule in _MONOTONE_IN_LOCAL and _stays_inside(into, n, lo, hi, kw):
        return fused
    return clip(fused, lo, hi, out=fused)


def exchange_constants(
    rule: str,
    params: FusionParams | None = None,
    *,
    local_error_rate: float = 0.0,
    sender_error_rate: float = 0.0,
) -> tuple[int, tuple[float, float, float], tuple[float, float, float]] | None:
    """What ``kernels.fuse_box`` takes to fuse a news box, and 0.5 around it, by a
    linear averaging rule as :func:`fuse` does: the rule's code, its constants for
    the news of 0.5 (``x, y, z``) and for the box (``x, k, z``); None for the other
    rules. The arguments are :func:`fuse`'s."""
    box = _NEWS_BOX_RULES.get(rule)
    if box is None:
        return None
    p = params or FusionParams()
    kw = {
        "alpha": p.alpha,
        "consensus_rate": p.consensus_rate,
        "local_error_rate": local_error_rate,
        "sender_error_rate": sender_error_rate,
    }
    half = clip(np.asarray(0.5, dtype=np.float64), p.eps, 1.0 - p.eps)  # as fuse() clips it
    code, x, y, z = _SCALAR_RULES[rule](half, **kw)
    return code, (x, y, z), box(**kw)


def fuse(
    rule: str,
    local: np.ndarray,
    news: np.ndarray | float,
    *,
    params: FusionParams | None = None,
    local_error_rate: float = 0.0,
    sender_error_rate: float = 0.0,
    out: np.ndarray | None = None,
    clipped: bool = False,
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
    out : ndarray of float64, optional
        Where to write the result, shape of the result; may be ``local`` itself (it
        is read first). The numbers are the same as without it.
    clipped : bool
        ``local`` is within ``[eps, 1 − eps]`` already: its input clip is left out
        (a map the last whole-map fusion clipped, but for a few boxes the caller
        clipped itself). The numbers are the same, if it is.

    Returns
    -------
    ndarray
        Fused belief in ``[ε, 1 − ε]``, shape of ``local`` and ``news`` broadcast
        (``out`` if given).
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
    local = np.asarray(local, dtype=np.float64)
    if not clipped:
        b = clip(local, lo, hi, out=out)
    elif out is None:
        b = local.copy()
    else:
        if out is not local:
            np.copyto(out, local)
        b = out
    n = clip(np.asarray(news, dtype=np.float64), lo, hi)
    rates = {"local_error_rate": local_error_rate, "sender_error_rate": sender_error_rate}
    weights = {"alpha": p.alpha, "consensus_rate": p.consensus_rate, "omega": p.omega}
    # b is ours to write over: a fresh clipped copy of local, or out.
    if rule in _IN_PLACE_RULES and b.ndim and b.shape == np.broadcast_shapes(b.shape, n.shape):
        return _fuse_in_place(rule, b, n, lo, hi, {**weights, **rates})
    if out is None:
        fused = f(b, n, **weights, **rates)
    else:  # the rule's result clipped straight into out: one pass fewer than a copy
        return clip(f(b, n, **weights, **rates), lo, hi, out=out)
    return clip(fused, lo, hi, out=fused)
