"""Team misalignment, summed per tile and kept up to date from the changed regions."""

import itertools

import numpy as np
import pytest

from autonomy.alignment import TILE_CELLS, Misalignment, misalignment


@pytest.mark.parametrize("n", [2, 3, 5])
@pytest.mark.parametrize("shape", [(7, 9), (53, 77), (2 * TILE_CELLS, 3 * TILE_CELLS)])
def test_it_is_the_mean_over_pairs_of_the_mean_absolute_difference(n, shape):
    rng = np.random.default_rng(1)
    maps = [rng.random(shape) for _ in range(n)]
    pairs = [np.mean(np.abs(a - b)) for a, b in itertools.combinations(maps, 2)]
    assert misalignment(maps) == pytest.approx(np.mean(pairs), rel=1e-12)


def test_one_map_or_none_is_aligned():
    assert misalignment([np.random.default_rng(0).random((5, 5))]) == 0.0
    assert Misalignment([]).value == 0.0


@pytest.mark.parametrize("shape", [(60, 90), (3 * TILE_CELLS, 2 * TILE_CELLS + 1)])
def test_kept_up_to_date_it_equals_a_fresh_sum_bit_for_bit(shape):
    # Boxes of every kind: inside one tile, across tiles, on the short last tiles,
    # the whole map, several between two reads, none between two reads.
    rng = np.random.default_rng(7)
    maps = [rng.random(shape) for _ in range(4)]
    kept = Misalignment(maps)
    assert kept.value == misalignment(maps)
    rows, cols = shape
    for step in range(60):
        for _ in range(step % 4):
            uav = int(rng.integers(4))
            r0, c0 = int(rng.integers(rows)), int(rng.integers(cols))
            r1 = min(rows, r0 + 1 + int(rng.integers(2 * TILE_CELLS)))
            c1 = min(cols, c0 + 1 + int(rng.integers(2 * TILE_CELLS)))
            maps[uav][r0:r1, c0:c1] = rng.random((r1 - r0, c1 - c0))
            # Told which map changed (as a team tells it), or not (any map).
            kept.changed(slice(r0, r1), slice(c0, c1), of=uav if step % 3 else None)
        if step == 30:
            maps[2][...] = 0.5
            kept.changed(slice(0, rows), slice(0, cols))
        assert kept.value == misalignment(maps), f"step {step}"


def test_a_change_it_was_not_told_of_is_not_seen():
    # What makes it cheap: only the regions it is told of are summed again.
    maps = [np.zeros((50, 50)), np.zeros((50, 50))]
    kept = Misalignment(maps)
    assert kept.value == 0.0
    maps[0][:5, :5] = 1.0
    assert kept.value == 0.0
    kept.changed(slice(0, 5), slice(0, 5))
    assert kept.value == pytest.approx(25 / 2500)


def test_a_change_of_one_map_sums_again_only_its_pairs():
    # Maps 1 and 2 both change, but only map 1 is told of: the pair (0, 2) is not
    # summed again, the pairs with map 1 are.
    maps = [np.zeros((50, 50)) for _ in range(3)]
    kept = Misalignment(maps)
    assert kept.value == 0.0
    maps[1][:5, :5] = 1.0
    maps[2][:5, :5] = 1.0
    kept.changed(slice(0, 5), slice(0, 5), of=1)
    # |B0 − B1| and |B1 − B2| over the box: 25 and 0 cells of 1, over 3 pairs.
    assert kept.value == pytest.approx(25 / 2500 / 3)
    kept.changed(slice(0, 5), slice(0, 5), of=2)
    assert kept.value == misalignment(maps) == pytest.approx(2 * 25 / 2500 / 3)


def test_changes_nobody_reads_are_kept_bounded_and_still_counted():
    maps = [np.zeros((100, 100)), np.zeros((100, 100))]
    kept = Misalignment(maps)
    for k in range(1000):  # far apart: they do not merge on their own
        r, c = (7 * k) % 96, (13 * k) % 96
        kept.changed(slice(r, r + 4), slice(c, c + 4))
    assert len(kept._dirty[None]) <= 65
    maps[1][:] = 1.0  # inside what was marked (the 1000 boxes cover the map)
    assert kept.value == misalignment(maps) == 1.0
