import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from autonomy.belief import (
    BELIEF_EPS,
    RunningMetrics,
    bayes_update,
    cell_entropy,
    coverage,
    entropy,
    misalignment,
    mse,
)


def test_entropy_in_nats_is_maximal_at_one_half_and_zero_at_the_ends():
    assert float(cell_entropy(0.5)) == pytest.approx(math.log(2))
    assert float(cell_entropy(0.0)) == 0.0 and float(cell_entropy(1.0)) == 0.0
    assert entropy(np.full((400, 400), 0.5)) == pytest.approx(400 * 400 * math.log(2))
    p = np.linspace(0, 1, 101)
    assert p[np.argmax(cell_entropy(p))] == pytest.approx(0.5)


def test_bayes_update_by_hand():
    # prior 0.5, z = 1, sigma 0.2: 0.5·0.8 / (0.5·0.8 + 0.5·0.2) = 0.8
    got = bayes_update(
        np.array([0.5, 0.5, 0.8]), np.array([1, 0, 0]), false_positive=0.2, false_negative=0.2
    )
    np.testing.assert_allclose(got, [0.8, 0.2, 0.5])


@given(st.floats(0.001, 0.999), st.floats(0.01, 0.49), st.integers(1, 2000))
def test_many_agreeing_observations_stay_inside_zero_one(p, sigma, n):
    b = np.array([p])
    for _ in range(min(n, 200)):
        b = bayes_update(b, np.array([1]), false_positive=sigma, false_negative=sigma)
    assert BELIEF_EPS <= b[0] <= 1 - BELIEF_EPS
    b2 = bayes_update(b, np.array([0]), false_positive=sigma, false_negative=sigma)
    assert b2[0] < b[0]  # still recoverable


def test_mse_coverage_misalignment():
    truth = np.array([[0, 1], [1, 0]])
    assert mse(np.full((2, 2), 0.5), truth) == 0.25
    assert coverage(np.array([[True, False], [False, False]])) == 0.25
    a, b, c = np.zeros((2, 2)), np.ones((2, 2)), np.full((2, 2), 0.5)
    assert misalignment([a]) == 0.0
    assert misalignment([a, b, c]) == pytest.approx((1 + 0.5 + 0.5) / 3)
    with pytest.raises(ValueError, match="shape"):
        mse(np.zeros((2, 3)), truth)


def test_running_metrics_follow_region_updates_exactly():
    rng = np.random.default_rng(0)
    truth = (rng.random((50, 50)) < 0.4).astype(np.uint8)
    belief = np.full((50, 50), 0.5)
    observed = np.zeros((50, 50), dtype=bool)
    rm = RunningMetrics(belief, observed, truth)
    assert rm.entropy == pytest.approx(2500 * math.log(2))
    assert rm.mse == pytest.approx(0.25)
    for _ in range(60):
        r0, c0 = rng.integers(0, 45, 2)
        rows, cols = slice(r0, r0 + int(rng.integers(1, 6))), slice(c0, c0 + 5)
        newly = int(np.count_nonzero(~observed[rows, cols]))
        observed[rows, cols] = True
        belief[rows, cols] = rng.uniform(0.01, 0.99, belief[rows, cols].shape)
        rm.refresh(rows, cols, newly_observed=newly)
    h, m, c = rm.exact()
    assert rm.entropy == pytest.approx(h, rel=1e-10)
    assert rm.mse == pytest.approx(m, rel=1e-10)
    assert rm.coverage == c
