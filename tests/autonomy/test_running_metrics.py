"""RunningMetrics: the map metrics kept up to date region by region, on both refresh
paths, against a fresh sum."""

import math

import numpy as np
import pytest

from autonomy.belief import BELIEF_EPS
from autonomy.kernels import COMPILED_METRICS
from autonomy.running_metrics import RunningMetrics

# The running metrics' two refresh paths (numpy everywhere, the compiled kernel where
# it is built): each test of the class holds for both.
REFRESH_PATHS = pytest.mark.parametrize(
    "compiled", [False, True] if COMPILED_METRICS else [False], ids=lambda c: "C" if c else "numpy"
)


@REFRESH_PATHS
def test_running_metrics_follow_region_updates(compiled):
    rng = np.random.default_rng(0)
    truth = (rng.random((50, 50)) < 0.4).astype(np.uint8)
    belief = np.full((50, 50), 0.5)
    observed = np.zeros((50, 50), dtype=bool)
    rm = RunningMetrics(belief, observed, truth, compiled=compiled)
    assert rm.entropy == pytest.approx(2500 * math.log(2))
    assert rm.mse == pytest.approx(0.25)
    for k in range(60):
        r0, c0 = rng.integers(0, 45, 2)
        rows, cols = slice(r0, r0 + int(rng.integers(1, 6))), slice(c0, c0 + 5)
        newly = int(np.count_nonzero(~observed[rows, cols]))
        observed[rows, cols] = True
        belief[rows, cols] = rng.uniform(0.01, 0.99, belief[rows, cols].shape)
        rm.refresh(rows, cols, newly_observed=newly)
        if k % 7 == 0:  # reads between some changes, several changes before others
            assert rm.coverage == np.count_nonzero(observed) / observed.size
    h, m, c = rm.exact()
    # Per-cell entropies are float32 (the class's contract: within 1e-6 relative).
    assert rm.entropy == pytest.approx(h, rel=1e-6)
    assert rm.mse == pytest.approx(m, rel=1e-12)
    assert rm.coverage == c


@REFRESH_PATHS
def test_running_metrics_do_not_drift_over_many_whole_map_changes(compiled):
    # The averaging fusion rules change every cell at every exchange, thousands of
    # times a mission: the float32 cells must not let the float64 total wander.
    rng = np.random.default_rng(1)
    belief = rng.uniform(0.05, 0.95, (120, 120))
    truth = (rng.random(belief.shape) < 0.5).astype(np.float64)
    rm = RunningMetrics(belief, np.ones(belief.shape, dtype=bool), truth, compiled=compiled)
    everything = (slice(0, 120), slice(0, 120))
    for _ in range(2000):
        np.multiply(belief, 0.5, out=belief)
        belief += 0.25 + rng.uniform(-0.2, 0.2, belief.shape)
        rm.refresh(*everything, newly_observed=0)
        rm.entropy  # noqa: B018 - a read does the pending refresh
    h, m, _ = rm.exact()
    assert abs(rm.entropy - h) / h < 1e-6
    assert rm.mse == pytest.approx(m, rel=1e-9)


@REFRESH_PATHS
def test_running_metrics_same_box_again_gives_the_numbers_of_a_fresh_sum(compiled):
    # A refresh of the box refreshed last takes its cells' old sums from then: the
    # entropy and MSE must equal, to the bit, those of a twin that sums them again
    # (a refresh of one cell that did not change, after each, makes it do so).
    rng = np.random.default_rng(3)
    n = 200
    belief = rng.uniform(0.05, 0.95, (n, n))
    truth = (rng.random(belief.shape) < 0.5).astype(np.float64)
    observed = np.ones(belief.shape, dtype=bool)
    kept = RunningMetrics(belief, observed, truth, compiled=compiled)
    summed = RunningMetrics(belief, observed, truth, compiled=compiled)
    boxes = [(slice(0, n), slice(0, n))] * 4  # whole maps, as an averaging team's
    boxes += [(slice(10, 150), slice(0, n))] * 4  # full rows: contiguous
    boxes += [(slice(10, 190), slice(3, 197))] * 12  # strided: numpy sums it otherwise
    boxes += [(slice(0, n), slice(0, n))] * 2
    for rows, cols in boxes:
        change = rng.uniform(0.5, 1.5, belief[rows, cols].shape)
        belief[rows, cols] = np.clip(belief[rows, cols] * change, 1e-4, 1 - 1e-4)
        kept.refresh(rows, cols, newly_observed=0)
        summed.refresh(rows, cols, newly_observed=0)
        assert kept.entropy == summed.entropy
        assert kept.mse == summed.mse
        summed.refresh(slice(n - 1, n), slice(n - 1, n), newly_observed=0)
        assert summed.entropy == kept.entropy  # that cell's refresh changes nothing


@REFRESH_PATHS
def test_running_metrics_hold_beliefs_at_the_clip_limits(compiled):
    # Float32 holds neither 1 - BELIEF_EPS nor its entropy's p ln p term (≈ −1e-12):
    # the cells must still be finite and exact to float32's relative precision.
    belief = np.full((4, 4), 0.5)
    observed = np.zeros((4, 4), dtype=bool)
    rm = RunningMetrics(belief, observed, compiled=compiled)
    observed[:] = True
    belief[:2] = BELIEF_EPS
    belief[2:] = 1.0 - BELIEF_EPS
    rm.refresh(slice(0, 4), slice(0, 4), newly_observed=16)
    h, _, c = rm.exact()
    assert math.isfinite(rm.entropy)
    assert rm.entropy == pytest.approx(h, rel=1e-6)
    assert 0.0 < rm.entropy < 16 * 3e-11
    assert rm.coverage == c == 1.0


@REFRESH_PATHS
def test_running_metrics_merge_changes_made_between_reads(compiled):
    rng = np.random.default_rng(2)
    belief = np.full((60, 60), 0.5)
    rm = RunningMetrics(belief, np.zeros((60, 60), dtype=bool), compiled=compiled)
    boxes = [
        (slice(5, 30), slice(5, 30)),
        (slice(10, 35), slice(8, 33)),
        (slice(40, 60), slice(0, 60)),
    ]
    for rows, cols in boxes * 2:  # overlapping, far apart and repeated boxes
        belief[rows, cols] = rng.uniform(0.01, 0.99, belief[rows, cols].shape)
        rm.refresh(rows, cols, newly_observed=None)
    h, _, c = rm.exact()
    assert rm.entropy == pytest.approx(h, rel=1e-6)
    assert rm.coverage == c == 0.0  # newly_observed=None recounts the (empty) mask


def test_changed_regions_are_handed_out_once_merged_and_stay_bounded():
    b = np.full((20, 20), 0.5)
    m = RunningMetrics(b, np.zeros((20, 20), bool))
    assert m.take_changed() == []
    m.refresh(slice(0, 4), slice(0, 4))
    m.refresh(slice(1, 5), slice(0, 4))  # overlapping: one bounding box is smaller
    _ = m.entropy  # a metric read does not consume the changes
    assert m.take_changed() == [(slice(0, 5), slice(0, 4))]
    assert m.take_changed() == []
    m.refresh(slice(0, 2), slice(0, 2))
    m.refresh(slice(18, 20), slice(18, 20))  # far apart: kept apart
    assert m.take_changed() == [(slice(0, 2), slice(0, 2)), (slice(18, 20), slice(18, 20))]
    for i in range(200):  # nobody takes them: they collapse into one box
        m.refresh(slice(i % 19, i % 19 + 1), slice(3, 4))
    assert m.take_changed() == [(slice(0, 19), slice(3, 4))]
