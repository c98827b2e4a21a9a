"""Axis-aligned boxes of raster cells: the one place that does their index arithmetic.

A box is a pair of slices ``(rows, cols)`` with explicit, non-negative ``start`` and
``stop`` (``skimage.draw``-style index ranges), clipped to the raster it indexes.
Footprints, LBP solve windows, news-map extents and changed regions are all boxes.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

__all__ = [
    "Box",
    "area",
    "bounding_box",
    "grow",
    "iou",
    "mask_box",
    "relative",
    "shape_of",
    "union",
    "whole",
]

Box = tuple[slice, slice]


def shape_of(box: Box) -> tuple[int, int]:
    """``(rows, cols)`` of the box (0 for an empty side)."""
    rows, cols = box
    return max(rows.stop - rows.start, 0), max(cols.stop - cols.start, 0)


def area(box: Box) -> int:
    """Number of cells in the box."""
    # shape_of's arithmetic without its tuple: a team's refreshes and recording merge
    # a few boxes a UAV a step.
    rows, cols = box
    return max(rows.stop - rows.start, 0) * max(cols.stop - cols.start, 0)


def whole(shape: tuple[int, int]) -> Box:
    """The box of a whole ``(rows, cols)`` raster."""
    return slice(0, shape[0]), slice(0, shape[1])


def grow(box: Box, by: int, shape: tuple[int, int]) -> Box:
    """The box widened by ``by`` cells on every side, clipped to a raster of ``shape``."""
    rows, cols = box
    return (
        slice(max(rows.start - by, 0), min(rows.stop + by, shape[0])),
        slice(max(cols.start - by, 0), min(cols.stop + by, shape[1])),
    )


def union(a: Box | None, b: Box) -> Box:
    """The smallest box holding ``a`` and ``b`` (``b`` when ``a`` is None)."""
    if a is None:
        return b
    return (
        slice(min(a[0].start, b[0].start), max(a[0].stop, b[0].stop)),
        slice(min(a[1].start, b[1].start), max(a[1].stop, b[1].stop)),
    )


def bounding_box(boxes: Iterable[Box]) -> Box:
    """The smallest box holding every box.

    Raises
    ------
    ValueError
        When there are no boxes.
    """
    it = iter(boxes)
    first = next(it, None)
    if first is None:
        raise ValueError("bounding_box of no boxes")
    # One pass over plain ints: news maps and IG unions call this in the hot loop.
    r0, r1, c0, c1 = first[0].start, first[0].stop, first[1].start, first[1].stop
    for rows, cols in it:
        if rows.start < r0:
            r0 = rows.start
        if rows.stop > r1:
            r1 = rows.stop
        if cols.start < c0:
            c0 = cols.start
        if cols.stop > c1:
            c1 = cols.stop
    return slice(r0, r1), slice(c0, c1)


def relative(box: Box, origin: Box) -> Box:
    """``box`` in the coordinates of an array that holds ``origin`` (``origin``'s
    top-left cell is ``(0, 0)``)."""
    r0, c0 = origin[0].start, origin[1].start
    return (
        slice(box[0].start - r0, box[0].stop - r0),
        slice(box[1].start - c0, box[1].stop - c0),
    )


def iou(a: Box, b: Box) -> float:
    """Intersection over union of two boxes (0 when both are empty)."""
    inter = max(min(a[0].stop, b[0].stop) - max(a[0].start, b[0].start), 0) * max(
        min(a[1].stop, b[1].stop) - max(a[1].start, b[1].start), 0
    )
    total = area(a) + area(b) - inter
    return inter / total if total > 0 else 0.0


def mask_box(mask: np.ndarray, offset: Box, margin: int, shape: tuple[int, ...]) -> Box | None:
    """The box of the True cells of ``mask`` plus ``margin`` cells, clipped.

    Parameters
    ----------
    mask : ndarray of bool, shape (rows, cols)
        Cells of the raster region ``offset``.
    offset : Box
        Where ``mask`` sits in the raster; the result is in raster coordinates.
    margin : int
    shape : (int, int)
        The raster's shape.

    Returns
    -------
    Box or None
        None when no cell is True.
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    r0, c0 = offset[0].start, offset[1].start
    box = (
        slice(r0 + int(rows[0]), r0 + int(rows[-1]) + 1),
        slice(c0 + int(cols[0]), c0 + int(cols[-1]) + 1),
    )
    return grow(box, margin, (int(shape[0]), int(shape[1])))
