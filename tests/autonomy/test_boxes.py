"""Box arithmetic against brute force on cell sets."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from autonomy.boxes import area, bounding_box, grow, iou, mask_box, relative, shape_of, union, whole


def cells(box):
    return {
        (r, c) for r in range(box[0].start, box[0].stop) for c in range(box[1].start, box[1].stop)
    }


boxes = st.tuples(st.integers(0, 12), st.integers(0, 6), st.integers(0, 12), st.integers(0, 6)).map(
    lambda t: (slice(t[0], t[0] + t[1]), slice(t[2], t[2] + t[3]))
)


@given(boxes, boxes)
def test_union_and_iou_agree_with_cell_sets(a, b):
    ca, cb = cells(a), cells(b)
    u = cells(union(a, b))
    assert ca | cb <= u
    assert iou(a, b) == pytest.approx(len(ca & cb) / len(ca | cb) if ca | cb else 0.0)
    assert area(a) == len(ca) and union(None, a) == a


@given(boxes, st.integers(0, 4))
def test_grow_stays_inside_the_raster_and_contains_the_box(a, by):
    shape = (15, 15)
    g = grow(a, by, shape)
    assert 0 <= g[0].start and g[0].stop <= 15 and 0 <= g[1].start and g[1].stop <= 15
    inside = {(r, c) for r, c in cells(a) if r < 15 and c < 15}
    assert inside <= cells(g)


def test_bounding_box_relative_shape_and_whole():
    a, b = (slice(2, 5), slice(1, 3)), (slice(4, 9), slice(0, 2))
    box = bounding_box([a, b])
    assert box == (slice(2, 9), slice(0, 3))
    with pytest.raises(ValueError, match="no boxes"):
        bounding_box([])
    assert relative(b, box) == (slice(2, 7), slice(0, 2))
    assert shape_of(box) == (7, 3) and shape_of((slice(4, 2), slice(0, 1))) == (0, 1)
    assert whole((4, 6)) == (slice(0, 4), slice(0, 6))


def test_mask_box_is_the_true_cells_plus_margin():
    mask = np.zeros((6, 8), bool)
    mask[2, 3] = mask[4, 5] = True
    offset = (slice(10, 16), slice(20, 28))
    assert mask_box(mask, offset, 1, (30, 30)) == (slice(11, 16), slice(22, 27))
    assert mask_box(mask, offset, 0, (30, 30)) == (slice(12, 15), slice(23, 26))
    assert mask_box(np.zeros((3, 3), bool), offset, 2, (30, 30)) is None


def test_iou_of_identical_and_disjoint_footprints():
    a = (slice(0, 10), slice(0, 10))
    assert iou(a, a) == 1.0
    assert iou(a, (slice(10, 20), slice(0, 10))) == 0.0
    assert iou(a, (slice(5, 15), slice(0, 10))) == pytest.approx(50 / 150)


@given(st.lists(boxes, min_size=1, max_size=6))
def test_bounding_box_is_the_smallest_box_holding_them_all(bs):
    from functools import reduce

    box = bounding_box(bs)
    assert box == reduce(union, bs[1:], bs[0])
    # Minimal: each of its four edges touches one of the boxes.
    assert box[0].start == min(b[0].start for b in bs) and box[0].stop == max(b[0].stop for b in bs)
    assert box[1].start == min(b[1].start for b in bs) and box[1].stop == max(b[1].stop for b in bs)
