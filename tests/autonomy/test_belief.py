import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from autonomy.alignment import misalignment
from autonomy.belief import (
    BELIEF_EPS,
    bayes_update,
    cell_entropy,
    clip,
    coverage,
    entropy,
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


def test_clip_is_np_clip_to_the_bit():
    rng = np.random.default_rng(9)
    x = np.concatenate([rng.normal(0.5, 0.6, 200), [np.nan, -np.inf, np.inf, 0.0, 1.0]])
    np.testing.assert_array_equal(clip(x, 1e-6, 1 - 1e-6), np.clip(x, 1e-6, 1 - 1e-6))
    box = x[:100].reshape(10, 10)[2:7, 1:9]  # a strided view, clipped in place
    expected = np.clip(box, 0.2, 0.7)
    assert clip(box, 0.2, 0.7, out=box) is box
    np.testing.assert_array_equal(box, expected)
    assert clip(np.float64(3.0), 0.0, 1.0) == 1.0
    # Signed zeros at zero bounds as np.clip keeps them; into a window of another map.
    edges = np.array([0.0, -0.0, 5e-7, 1e-300, -40.0, 41.0, np.nan])
    for lo, hi in [(0.0, 1.0), (-0.0, 0.0), (-40.0, 40.0)]:
        field = np.zeros((3, 12))
        got = clip(edges, lo, hi, out=field[1, 2:9])
        np.testing.assert_array_equal(got, np.clip(edges, lo, hi))
        assert np.array_equal(np.signbit(field[1, 2:9]), np.signbit(np.clip(edges, lo, hi)))
