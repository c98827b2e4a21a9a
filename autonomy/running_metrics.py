"""The metrics of a belief map kept up to date region by region as it changes
(docs/method.md §6), and the bytes a recorded run holds of it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from autonomy import kernels
from autonomy.belief import cell_entropy, coverage, entropy, mse
from autonomy.boxes import area, bounding_box
from autonomy.scratch import Scratch

__all__ = ["RunningMetrics", "quantise_below_1"]


def _use_kernel(belief: np.ndarray, compiled: bool | None) -> bool:
    """Whether a RunningMetrics of ``belief`` refreshes with the compiled kernel."""
    readable = belief.ndim == 2 and kernels.readable(belief, np.float64)
    if compiled is None:
        return kernels.COMPILED_METRICS and readable
    if compiled and not kernels.COMPILED_METRICS:
        raise ValueError(
            "RunningMetrics(compiled=True): the compiled kernel is not built here "
            "(it is on Linux x86-64); leave compiled unset to use numpy"
        )
    if compiled and not readable:
        raise ValueError(
            f"RunningMetrics(compiled=True): a {belief.ndim}-D {belief.dtype} map "
            f"(C-contiguous: {belief.flags.c_contiguous}); the kernel reads C-contiguous "
            "2-D float64 maps"
        )
    return compiled


def _sum64(a: np.ndarray) -> float:
    """Sum of a float32 array accumulated in float64."""
    return float(np.add.reduce(a, axis=None, dtype=np.float64))


_MAX_CHANGED = 64


def quantise_below_1(belief: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Each value's recorded byte ``q = ⌊256 p⌋`` (``belief_steps.bin``), for values
    below 1 (beliefs are, by BELIEF_EPS), in one pass: the product (exact: 256 is a
    power of two) is truncated into bytes as it is written, as the compiled refresh
    does.

    Parameters
    ----------
    belief : ndarray of float, values in [0, 1)
    out : ndarray of uint8, optional
        Where to write (``belief``'s shape).

    Returns
    -------
    ndarray of uint8, ``belief``'s shape
    """
    if out is None:
        out = np.empty(belief.shape, np.uint8)
    np.multiply(belief, 256.0, out=out, casting="unsafe")
    return out


def _merged(boxes: list[tuple[slice, slice]]) -> list[tuple[slice, slice]]:
    """The boxes as one bounding box when it is no larger than their sum, else the
    distinct boxes (a cell covered twice is harmless, the same box twice is waste)."""
    if len(boxes) <= 1:
        return boxes
    merged = bounding_box(boxes)
    if area(merged) <= sum(map(area, boxes)):
        return [merged]
    unique = {(r.start, r.stop, c.start, c.stop): (r, c) for r, c in boxes}
    return list(unique.values())


class RunningMetrics:
    """Entropy, MSE and coverage of one belief map, kept up to date region by region.

    A full-map entropy costs two logarithms per cell; refreshing only the region an
    observation changed keeps the per-step cost proportional to the footprint.
    :meth:`exact` recomputes everything from scratch (the tests compare the two).

    Per-cell entropies are kept in float32 (float32 logarithms take a third of the
    time) and summed in float64, so the total stays the sum of the stored cells
    however many refreshes there are: within float32's rounding of each cell, under
    1e-6 relative (3e-8 on the recorded golden missions) of the float64 value.
    Squared errors stay float64. Beliefs, and so every decision, stay float64.

    Where the compiled kernel is built (:data:`autonomy.kernels.COMPILED_METRICS`:
    Linux x86-64), a refresh is one pass over the box instead of numpy's fourteen,
    three to four times faster. It differs from the numpy path only in the float32
    logarithms' last bit and in the order of the sums: a map's entropy moves by about
    1e-9 relative, its MSE by about 1e-15. No decision reads the metrics.

    Parameters
    ----------
    belief : ndarray, shape (n, n)
        The map to follow (read, never written).
    observed : ndarray of bool, shape (n, n)
        Its observed-cells mask (read, never written).
    truth : ndarray, shape (n, n), optional
        Ground truth for MSE; without it MSE is NaN.
    scratch : Scratch, optional
        Work arrays, shared with the other UAVs of the mission (one of its own by
        default).
    compiled : bool, optional
        Refresh with the compiled kernel (default: where it is built, for a
        C-contiguous float64 map); False takes the numpy path.

    Raises
    ------
    ValueError
        For ``compiled=True`` where the kernel is not built, or with a map it cannot
        read (not a C-contiguous float64 array).
    """

    def __init__(
        self,
        belief: np.ndarray,
        observed: np.ndarray,
        truth: np.ndarray | None = None,
        *,
        scratch: Scratch | None = None,
        compiled: bool | None = None,
    ) -> None:
        self._belief = belief
        self._scratch = scratch or Scratch()
        self._observed = observed
        self._truth = None if truth is None else np.ascontiguousarray(truth, dtype=np.float64)
        self._compiled = _use_kernel(belief, compiled)
        # Stored negated (p ln p + q ln q): a refresh then needs no negation pass.
        self._cell_h = np.negative(cell_entropy(belief)).astype(np.float32)
        self._entropy = -_sum64(self._cell_h)
        self._sq = None if self._truth is None else (belief - self._truth) ** 2
        self._sq_sum = np.nan if self._sq is None else float(self._sq.sum())
        # The last box refreshed, when its cells are contiguous (full rows), and the
        # sums of its stored cells (entropy, squared error): a team fusing whole maps
        # refreshes the same whole map every round, and the old sums are then known.
        # (Only there: numpy sums a strided box in another order than the contiguous
        # work array its new values were summed in.)
        self._last_sums: tuple[tuple[int, int, int, int], float, float] | None = None
        self._observed_count = int(np.count_nonzero(observed))
        self._dirty: list[tuple[slice, slice]] = []
        self._changed: list[tuple[slice, slice]] = []
        self._recount = False
        self._listeners: list[Callable[[slice, slice], None]] = []
        self._bytes: np.ndarray | None = None

    def on_change(self, listener: Callable[[slice, slice], None]) -> None:
        """Call ``listener(rows, cols)`` at every :meth:`refresh` (the team's
        misalignment follows its maps this way)."""
        self._listeners.append(listener)

    def refresh(self, rows: slice, cols: slice, *, newly_observed: int | None = None) -> None:
        """Account for a change of ``belief[rows, cols]``.

        ``newly_observed`` is how many cells the change observed for the first time
        (``None``: recount the whole mask). The work is done when a metric is next
        read, once for all the regions changed since: a UAV of a team fuses several
        news beliefs a round, often over the same cells.
        """
        self._dirty.append((rows, cols))
        self._changed.append((rows, cols))
        for listener in self._listeners:
            listener(rows, cols)
        if len(self._changed) > _MAX_CHANGED:  # nobody is taking them: stay bounded
            self._changed = [bounding_box(self._changed)]
        if newly_observed is None:
            self._recount = True
        else:
            self._observed_count += newly_observed

    def recorded_bytes(self) -> np.ndarray:
        """Each cell's byte as a run's belief recording holds it, ``q = ⌊256 p⌋``
        (beliefs stay below 1), up to date.

        From the first call on, every refresh also writes the bytes of its box, in
        the same pass over the belief where the kernel is built: a recording then
        copies one byte a cell instead of reading the belief's eight.

        Returns
        -------
        ndarray of uint8, shape (n, n)
            Kept by this object: read it, do not write it.
        """
        if self._bytes is None:
            self._bytes = quantise_below_1(self._belief)
        self._flush()
        return self._bytes

    def take_changed(self) -> list[tuple[slice, slice]]:
        """The regions of the map changed since the last call (or since the start),
        merged like a refresh merges them; the list is then cleared. A run folder
        records them to replay the map's evolution."""
        boxes, self._changed = _merged(self._changed), []
        return boxes

    def _flush(self) -> None:
        boxes = self._dirty
        if not boxes:
            return
        self._dirty = []
        for rows, cols in _merged(boxes):
            self._refresh_box(rows, cols)
        if self._recount:
            self._observed_count = int(np.count_nonzero(self._observed))
            self._recount = False

    def _refresh_box(self, rows: slice, cols: slice) -> None:
        if self._compiled and self._refresh_compiled(rows, cols):
            return
        b = self._belief[rows, cols]
        if self._bytes is not None:
            quantise_below_1(b, self._bytes[rows, cols])
        key = (rows.start, rows.stop, cols.start, cols.stop)
        last = self._last_sums
        if last is not None and last[0] != key:
            last = None
        stored = self._cell_h[rows, cols]
        m, t, neg_h = self._scratch.planes("metrics", np.float32, 3, b.shape)
        (d,) = self._scratch.planes("metrics", np.float64, 1, b.shape)
        if last is not None:  # the old cells are not needed: write where they are kept
            neg_h = stored
        # H(p) = H(m), m = min(p, 1 − p) taken in float64: float32 holds m to its
        # relative precision where it could not hold p near 1, and log1p(−m) keeps
        # the (1 − m) ln(1 − m) term exact for small m. (Mixed-precision ufuncs go
        # through numpy's slow buffered casting, hence the explicit copies.)
        np.subtract(1.0, b, out=d)
        np.minimum(b, d, out=d)
        np.copyto(m, d, casting="same_kind")
        np.log(m, out=neg_h)
        neg_h *= m
        np.negative(m, out=t)
        np.log1p(t, out=t)
        np.subtract(1.0, m, out=m)
        t *= m
        neg_h += t  # m ln m + (1 − m) ln(1 − m) = −H
        # Two float64 sums, not one of the float32 differences: the total then stays
        # the sum of the stored cells, with no rounding that builds up over refreshes.
        new_h = _sum64(neg_h)
        self._entropy += (_sum64(stored) if last is None else last[1]) - new_h
        if last is None:
            stored[...] = neg_h
        new_sq = self._refresh_squares(b, (rows, cols), d, None if last is None else last[2])
        self._last_sums = (key, new_h, new_sq) if stored.flags.c_contiguous else None

    def _refresh_compiled(self, rows: slice, cols: slice) -> bool:
        """The refresh in one pass (False for a strided box: numpy then does it)."""
        box = kernels.bounds(rows, cols, self._belief.shape)
        if kernels.refresh is None or box is None:
            return False
        h_old, h_new, sq_old, sq_new = kernels.refresh(
            self._belief,
            self._cell_h,
            self._truth,
            self._sq,
            self._bytes,
            self._belief.shape[1],
            *box,
        )
        self._entropy += h_old - h_new  # the cells are stored negated
        if self._sq is not None:
            self._sq_sum += sq_new - sq_old
        self._last_sums = None
        return True

    def _refresh_squares(
        self, b: np.ndarray, box: tuple[slice, slice], work: np.ndarray, old_sum: float | None
    ) -> float:
        """The squared errors' part of a refresh; their new sum (NaN without truth)."""
        if self._sq is None or self._truth is None:
            return np.nan
        stored = self._sq[box]
        sq = np.subtract(b, self._truth[box], out=work if old_sum is None else stored)
        sq *= sq
        new_sum = float(sq.sum())
        self._sq_sum += new_sum - (float(stored.sum()) if old_sum is None else old_sum)
        if old_sum is None:
            stored[...] = sq
        return new_sum

    @property
    def entropy(self) -> float:
        self._flush()
        return self._entropy

    @property
    def mse(self) -> float:
        self._flush()
        return self._sq_sum / self._belief.size

    @property
    def coverage(self) -> float:
        self._flush()
        return self._observed_count / self._observed.size

    def exact(self) -> tuple[float, float, float]:
        """``(entropy, mse, coverage)`` recomputed over the whole map."""
        m = np.nan if self._truth is None else mse(self._belief, self._truth)
        return entropy(self._belief), m, coverage(self._observed)
