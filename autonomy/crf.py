"""Vectorised loopy belief propagation on the grid CRF (docs/method.md §3); its pairwise
weights are :mod:`autonomy.weights` (re-exported here).

Binary states make every message a single positive number: the ratio
``r = μ(1) / μ(0)``. A message from cell ``j`` to its neighbour ``i`` is

    r_{j→i} = (w x + (1 − w)) / ((1 − w) x + w),   x = φ_j Π_{k ∈ N(j) \\ i} r_{k→j}

with ``φ_j`` the node-potential odds of ``j`` and ``w = w_same`` the pairwise factor
for equal states (``1 − w`` for different states). The marginal odds of ``i`` are
``φ_i Π_{j ∈ N(i)} r_{j→i}``. No exp or log is needed inside the iteration.

**Reference mode, one iteration** (the reference simulator's scheme): messages start
uniform (``r = 1``), so every cavity is the node odds and after one synchronous sweep

    b_i(1) ∝ B_i       Π_{j ∈ N(i) ∩ F} (w B_j + (1 − w)(1 − B_j))
    b_i(0) ∝ (1 − B_i) Π_{j ∈ N(i) ∩ F} ((1 − w) B_j + w (1 − B_j))

over the neighbours ``j`` inside the solved region ``F`` (those outside send uniform
messages). This is the documented one-iteration formula the tests check by hand.

Messages are held in four arrays of the grid's shape, one per direction of arrival:
``north[i, j]`` is the message into ``(i, j)`` from ``(i − 1, j)``, and so on. When the
solver works on a sub-window of larger message arrays, messages into the window's
edge cells from outside it are held fixed (they are the outside world's boundary
condition) and only the messages between window cells are updated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autonomy import kernels
from autonomy.belief import clip
from autonomy.boxes import mask_box, whole
from autonomy.weights import NORMALISATIONS, adaptive_weight, block_correlation, pairwise_weight

__all__ = [
    "EAST",
    "NORMALISATIONS",
    "NORTH",
    "SOUTH",
    "WEST",
    "LBPResult",
    "Messages",
    "adaptive_weight",
    "block_correlation",
    "grid_marginals",
    "loopy_bp",
    "pairwise_weight",
]

# Pairwise weights are kept off 0 and 1 inside the solver: w = 1 (hard sigmoid at
# ρ = 1) would make messages grow without bound over several iterations.
_W_EPS = 1e-6
# Node odds are clipped so that products of messages stay finite in float64.
_ODDS_MAX = 1e30

# A message changes in a sweep only if its sender's marginal changed in the sweep
# before, so the next sweep can skip every cell farther than one step from a cell that
# moved by more than tol (exact for tol = 0). Convergence is only declared after a
# sweep over the whole array, so skipping never hides an unconverged cell. Two cells
# of margin keep the wavefront of change inside the box.
_BOX_MARGIN = 2


# Direction of arrival of each message plane, and the plane of the opposite direction.
NORTH, SOUTH, WEST, EAST = 0, 1, 2, 3


@dataclass
class Messages:
    """Message ratios into each cell, one plane per direction of arrival.

    ``data`` has shape ``(4, rows, cols)``: plane ``NORTH`` holds at ``[i, j]`` the
    message from ``(i − 1, j)``, ``SOUTH`` from ``(i + 1, j)``, ``WEST`` from
    ``(i, j − 1)``, ``EAST`` from ``(i, j + 1)``. Entries on the border that point
    outside the array are boundary conditions: the solver never changes them. One
    array for all four planes lets a sweep update every direction in one numpy call.
    """

    data: np.ndarray

    @classmethod
    def uniform(cls, shape: tuple[int, int]) -> Messages:
        return cls(np.ones((4, *shape)))

    def window(self, rows: slice, cols: slice) -> Messages:
        """A view of a sub-window (writes go through to this array)."""
        return Messages(self.data[:, rows, cols])

    @property
    def north(self) -> np.ndarray:
        return self.data[NORTH]

    @property
    def south(self) -> np.ndarray:
        return self.data[SOUTH]

    @property
    def west(self) -> np.ndarray:
        return self.data[WEST]

    @property
    def east(self) -> np.ndarray:
        return self.data[EAST]

    def total(self, odds: np.ndarray) -> np.ndarray:
        """Node odds times every incoming message (a new array)."""
        d = self.data
        out = odds * d[NORTH]
        out *= d[SOUTH]
        out *= d[WEST]
        out *= d[EAST]
        return out


@dataclass(frozen=True)
class LBPResult:
    """What a loopy-BP solve did.

    Attributes
    ----------
    marginals : ndarray, shape (rows, cols)
        ``P(m = 1)`` per cell.
    converged : bool
        The last sweep changed no marginal by more than ``tol``.
    iterations : int
        Synchronous sweeps performed.
    residual : float
        Largest change of a marginal in the last sweep.
    """

    marginals: np.ndarray
    converged: bool
    iterations: int
    residual: float


def _message(x: np.ndarray, t: float) -> np.ndarray:
    """``(w x + (1 − w)) / ((1 − w) x + w)`` as ``(x + t) / (t x + 1)``, ``t = (1 − w) / w``."""
    num = x + t
    den = x * t
    den += 1.0
    num /= den
    return num


def _sweep(total: np.ndarray, msgs: Messages, t: float, inactive: np.ndarray | None) -> None:
    """One synchronous update of every message between cells of the array.

    ``total`` is the node odds times all incoming messages before the sweep. The
    sender's cavity excludes the message it got from the receiver: the message going
    south from ``(i − 1, j)`` (arriving from the north at ``(i, j)``) is
    ``f(total[i − 1, j] / south[i − 1, j])``. All four planes of ``f(total / m)`` are
    computed from the old messages before any is written (a Jacobi update).
    """
    m = msgs.data
    new = _message(total / m, t)  # new[d] is what each cell sends opposite to d
    if inactive is not None:
        # Cells outside the active set take no part: they send uniform messages.
        np.copyto(new, 1.0, where=inactive)
    m[NORTH, 1:, :] = new[SOUTH, :-1, :]
    m[SOUTH, :-1, :] = new[NORTH, 1:, :]
    m[WEST, :, 1:] = new[EAST, :, :-1]
    m[EAST, :, :-1] = new[WEST, :, 1:]


def _odds_to_p(total: np.ndarray) -> np.ndarray:
    den = total + 1.0
    return np.divide(total, den, out=den)


def _one_sweep_from_uniform(odds: np.ndarray, t: float, tol: float) -> LBPResult:
    """:func:`loopy_bp` for one sweep from uniform messages (the reference scheme).

    With every message 1, each cell sends ``f(odds)`` to all four neighbours, so one
    plane of messages replaces four; the products are taken in the general sweep's
    order (north, south, west, east), so the marginals are the same to the bit.
    """
    sent = _message(odds, t)
    total = odds.copy()
    total[1:, :] *= sent[:-1, :]
    total[:-1, :] *= sent[1:, :]
    total[:, 1:] *= sent[:, :-1]
    total[:, :-1] *= sent[:, 1:]
    p = _odds_to_p(total)
    before = _odds_to_p(odds)
    residual = float(np.abs(np.subtract(p, before, out=before)).max()) if p.size else 0.0
    return LBPResult(p, residual <= tol, 1, residual)


def _iterate(
    odds: np.ndarray,
    msgs: Messages,
    p: np.ndarray,
    inactive: np.ndarray | None,
    t: float,
    tol: float,
    max_iterations: int,
) -> tuple[float, bool, int]:
    """:func:`loopy_bp`'s loop: synchronous sweeps, each after the first only where
    cells still move; the marginals into ``p``. Returns ``(residual, converged,
    iterations)``."""
    residual = math.inf
    iterations = 0
    full = whole(p.shape)
    box = full
    converged = False
    while iterations < max_iterations:
        sub = msgs.window(*box)
        odds_sub = odds[box]
        _sweep(sub.total(odds_sub), sub, t, None if inactive is None else inactive[box])
        iterations += 1
        p_new = _odds_to_p(sub.total(odds_sub))
        diff = np.abs(p_new - p[box])
        p[box] = p_new
        residual = float(diff.max()) if diff.size else 0.0
        converged = residual <= tol and box == full
        if converged or iterations == max_iterations:
            break
        # Sweep next only where cells still move; a box that empties is followed by one
        # sweep over the whole array before convergence is declared.
        box = mask_box(diff > tol, box, _BOX_MARGIN, p.shape) or full
    return residual, converged, iterations


def _compiled_loop(odds: np.ndarray, msgs: Messages, inactive: np.ndarray | None) -> bool:
    """Whether the compiled :func:`_iterate` can take these arrays as they are."""
    return (
        kernels.readable(odds, np.float64)
        and msgs.data.dtype == np.float64
        and msgs.data.strides[2] == msgs.data.itemsize
        and (inactive is None or kernels.readable(inactive, np.bool_))
    )


def loopy_bp(
    unary: np.ndarray,
    w_same: float,
    *,
    messages: Messages | None = None,
    active: np.ndarray | None = None,
    max_iterations: int = 1000,
    tol: float = 1e-9,
    unary_is_odds: bool = False,
    odds_in_range: bool = False,
) -> LBPResult:
    """Sum-product loopy BP on a 4-connected binary grid CRF, synchronous schedule.

    Parameters
    ----------
    unary : ndarray, shape (rows, cols)
        Node potentials as ``P(m = 1)`` (``[1 − u, u]``), or as odds ``u / (1 − u)``
        when ``unary_is_odds``.
    w_same : float
        Pairwise factor for equal states; ``1 − w_same`` for different states.
    messages : Messages, optional
        Warm start, updated in place (border entries pointing outside the array are
        held fixed). ``None`` starts from uniform messages.
    active : ndarray of bool, same shape, optional
        Cells that take part; the others send uniform messages and keep their unary
        as marginal.
    max_iterations : int
        Cap on synchronous sweeps; ``1`` is the reference simulator's scheme.
    tol : float
        Stop once a sweep changes no marginal by more than this.
    odds_in_range : bool
        With ``unary_is_odds``: the odds are within ``[1e-30, 1e30]`` already, where
        they would be clipped (the clip, which would change nothing, is left out).

    Returns
    -------
    LBPResult
    """
    u = np.asarray(unary, dtype=np.float64)
    if u.ndim != 2:
        raise ValueError(f"unary must be a 2-D grid, got shape {u.shape}")
    if not (0.0 <= w_same <= 1.0):
        raise ValueError(f"w_same must be in [0, 1], got {w_same!r}")
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations!r}")
    w = min(max(float(w_same), _W_EPS), 1.0 - _W_EPS)
    t = (1.0 - w) / w
    one_sweep = messages is None and active is None and max_iterations == 1
    if one_sweep and not unary_is_odds and kernels.reference_sweep is not None:
        # The reference scheme, odds included, in one compiled pass: the same numbers.
        p = np.empty(u.shape)
        residual = kernels.reference_sweep(u, p, t, 1.0 / _ODDS_MAX, _ODDS_MAX)
        return LBPResult(p, residual <= tol, 1, residual)
    if unary_is_odds:
        odds = u if odds_in_range else clip(u, 1.0 / _ODDS_MAX, _ODDS_MAX)
    else:
        with np.errstate(divide="ignore"):
            ratio = u / (1.0 - u)
            odds = clip(ratio, 1.0 / _ODDS_MAX, _ODDS_MAX, out=ratio)
    if one_sweep:
        return _one_sweep_from_uniform(odds, t, tol)
    msgs = Messages.uniform(u.shape) if messages is None else messages
    inactive = None if active is None else ~np.asarray(active, dtype=bool)
    if kernels.lbp_solve is not None and _compiled_loop(odds, msgs, inactive):
        # The same solve in one compiled call, the first marginals and the inactive
        # cells' last ones included: the same numbers.
        p = np.empty(u.shape)
        residual, converged, iterations, _ = kernels.lbp_solve(
            odds, msgs.data, p, inactive, t, tol, max_iterations, _BOX_MARGIN
        )
        return LBPResult(p, converged, iterations, residual)
    p = _odds_to_p(msgs.total(odds))
    residual, converged, iterations = _iterate(odds, msgs, p, inactive, t, tol, max_iterations)
    if active is not None:
        p = np.where(active, p, _odds_to_p(odds))
    return LBPResult(p, converged, iterations, residual)


def grid_marginals(
    unary: np.ndarray, w_same: float, *, max_iterations: int = 1000, tol: float = 1e-9
) -> np.ndarray:
    """Marginals ``P(m = 1)`` of the grid CRF by LBP run to convergence on the whole array.

    Node potentials are ``[1 − unary, unary]``; the pairwise factor is ``w_same`` for
    equal states and ``1 − w_same`` otherwise. See :func:`loopy_bp` for the details
    (convergence flag, iterations, residual).
    """
    return loopy_bp(unary, w_same, max_iterations=max_iterations, tol=tol).marginals
