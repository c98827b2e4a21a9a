"""Team misalignment: the mean over UAV pairs ``i < j`` of ``mean |B_i − B_j|``, kept
up to date from the regions of the maps that changed.

A team's maps change by a few footprints and news boxes a round, while a full
computation reads every cell of every pair: for four UAVs on a 400 × 400 map, that
was 40 % of a Bayes-fusion run's time. The sums are kept per tile of
:data:`TILE_CELLS` × :data:`TILE_CELLS` cells and pair; a change of a map marks its
tiles, and only those of the pairs with that map are summed again (a UAV that
exchanged nothing changed only its own map). A tile's sum is always made the same
way, so the value is the same whether tiles were summed a few at a time or all at
once.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from autonomy import kernels
from autonomy.boxes import Box

__all__ = ["TILE_CELLS", "Misalignment", "misalignment"]

TILE_CELLS = 25
"""Side of a tile, in cells."""

_MAX_DIRTY = 64  # boxes kept apart before they are merged into their bounding box
_Box = tuple[int, int, int, int]  # row0, row1, col0, col1: tile-aligned, end exclusive


class Misalignment:
    """The misalignment of some maps, refreshed where they changed.

    Parameters
    ----------
    beliefs : sequence of ndarray, shape (rows, cols)
        The maps, read when :attr:`value` is asked for (not copied).
    """

    def __init__(self, beliefs: Sequence[np.ndarray]) -> None:
        self._beliefs = list(beliefs)
        n = len(self._beliefs)
        self._pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        rows, cols = self._beliefs[0].shape if n else (0, 0)
        self._shape = (rows, cols)
        tiles = (-(-rows // TILE_CELLS), -(-cols // TILE_CELLS))
        self._sums = np.zeros((len(self._pairs), *tiles))  # per pair and tile
        # Tile-aligned boxes changed since the last read, per map (None: any map).
        self._dirty: dict[int | None, set[_Box]] = {}
        if self._pairs:
            self._dirty[None] = {(0, rows, 0, cols)}
        self._buf = np.empty((0, 0))  # |B_i − B_j| over the box being summed
        # Whether the compiled sums can read the maps as they are (an array's shape,
        # type and layout never change): asked once, not at every box of every pair.
        self._readable = all(
            b.shape == self._shape and kernels.readable(b, np.float64) for b in self._beliefs
        )

    def changed(self, rows: slice, cols: slice, *, of: int | None = None) -> None:
        """Cells ``[rows, cols]`` of map ``of`` changed (of any map, if None): only
        the pairs with that map are summed again there."""
        if not self._pairs:
            return
        t = TILE_CELLS
        r0, c0 = (rows.start // t) * t, (cols.start // t) * t
        r1 = min(-(-rows.stop // t) * t, self._shape[0])
        c1 = min(-(-cols.stop // t) * t, self._shape[1])
        if r1 > r0 and c1 > c0:
            boxes = self._dirty.setdefault(of, set())
            boxes.add((r0, r1, c0, c1))
            if len(boxes) > _MAX_DIRTY:  # nobody is reading the value: stay bounded
                self._dirty[of] = {_cover(boxes)}

    @property
    def value(self) -> float:
        """Mean over pairs of ``mean |B_i − B_j|``; 0 for fewer than two maps."""
        if not self._pairs:
            return 0.0
        dirty, self._dirty = self._dirty, {}
        anywhere = dirty.get(None, set())
        # The pairs to sum again over the same boxes, together: a round that changed
        # every map (an averaging rule's team) sums all its pairs over the whole map.
        together: dict[tuple[_Box, ...], list[int]] = {}
        for k, (i, j) in enumerate(self._pairs):
            boxes = tuple(_boxes(anywhere | dirty.get(i, set()) | dirty.get(j, set())))
            if boxes:
                together.setdefault(boxes, []).append(k)
        for same, pairs in together.items():
            for box in same:
                self._resum(pairs, box)
        return float(self._sums.sum()) / len(self._pairs) / (self._shape[0] * self._shape[1])

    def _resum(self, pairs: list[int], box: _Box) -> None:
        """The tile sums of ``pairs`` (indices into ``self._pairs``) over ``box``."""
        r0, r1, c0, c1 = box
        if kernels.misalignment_pairs is not None and self._readable:
            triples = np.array([(*self._pairs[k], k) for k in pairs], np.int64)
            kernels.misalignment_pairs(
                self._beliefs, triples, self._sums, *self._shape, r0, r1, c0, c1,
                TILE_CELLS, self._sums.shape[2],
            )  # fmt: skip
            return
        for k in pairs:
            self._resum_numpy(k, (slice(r0, r1), slice(c0, c1)))

    def _resum_numpy(self, pair: int, box: Box) -> None:
        rows, cols = box
        t = TILE_CELLS
        i, j = self._pairs[pair]
        a, b = self._beliefs[i], self._beliefs[j]
        tiles = (
            slice(rows.start // t, -(-rows.stop // t)),
            slice(cols.start // t, -(-cols.stop // t)),
        )
        shape = (rows.stop - rows.start, cols.stop - cols.start)
        if self._buf.shape != shape:
            self._buf = np.empty(shape)
        d = self._buf
        np.subtract(a[box], b[box], out=d)
        np.abs(d, out=d)
        self._sums[pair, tiles[0], tiles[1]] = _col_tiles(_row_tiles(d))


def _boxes(dirty: set[_Box]) -> list[_Box]:
    """The tile-aligned boxes to sum again: one covering box when that is no larger
    than the boxes together (overlaps would be summed twice), else each."""
    boxes = sorted(dirty)
    if len(boxes) < 2:
        return boxes
    cover = _cover(boxes)
    if _area(cover) <= sum(_area(b) for b in boxes):
        return [cover]
    return boxes


def _cover(boxes: Iterable[_Box]) -> _Box:
    """The bounding box of some ``(row0, row1, col0, col1)`` boxes."""
    r0s, r1s, c0s, c1s = zip(*boxes, strict=True)
    return min(r0s), max(r1s), min(c0s), max(c1s)


def _area(box: _Box) -> int:
    return (box[1] - box[0]) * (box[3] - box[2])


def _row_tiles(a: np.ndarray) -> np.ndarray:
    """Sums over the tile rows of a tile-aligned box, shape (rows, cols) → (tile
    rows, cols). Whole tiles one way, the map's short last tile another: each tile is
    always summed the same way, whatever box holds it."""
    t = TILE_CELLS
    h, w = a.shape
    full = h - h % t
    out = np.empty((-(-h // t), w))
    if full:
        np.add.reduce(a[:full].reshape(full // t, t, w), axis=1, out=out[: full // t])
    if full < h:
        np.add.reduce(a[full:], axis=0, out=out[-1])
    return out


def _col_tiles(a: np.ndarray) -> np.ndarray:
    """:func:`_row_tiles` across: shape (tile rows, cols) → (tile rows, tile cols)."""
    t = TILE_CELLS
    h, w = a.shape
    full = w - w % t
    out = np.empty((h, -(-w // t)))
    if full:
        np.add.reduce(a[:, :full].reshape(h, full // t, t), axis=2, out=out[:, : full // t])
    if full < w:
        np.add.reduce(a[:, full:], axis=1, out=out[:, -1])
    return out


def misalignment(beliefs: Sequence[np.ndarray]) -> float:
    """Mean over pairs ``i < j`` of ``mean |B_i − B_j|`` (0 for fewer than two maps),
    summed as :class:`Misalignment` sums it."""
    return Misalignment(beliefs).value
