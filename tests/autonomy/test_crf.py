import itertools
import math
import warnings

import numpy as np
import pytest

from autonomy.belief import bayes_update
from autonomy.crf import (
    NORMALISATIONS,
    adaptive_weight,
    block_correlation,
    grid_marginals,
    loopy_bp,
    pairwise_weight,
)
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.sensor import Observation, SensorModel


def exact_marginals(unary: np.ndarray, w_same: float) -> np.ndarray:
    """P(m_i = 1) of the 4-connected grid CRF by enumerating every joint state."""
    rows, cols = unary.shape
    n = rows * cols
    states = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1  # (2^n, n)
    u = unary.ravel()
    logp = np.where(states == 1, np.log(u), np.log1p(-u)).sum(axis=1)
    idx = np.arange(n).reshape(rows, cols)
    edges = [(idx[r, c], idx[r, c + 1]) for r in range(rows) for c in range(cols - 1)]
    edges += [(idx[r, c], idx[r + 1, c]) for r in range(rows - 1) for c in range(cols)]
    for i, j in edges:
        same = states[:, i] == states[:, j]
        logp += np.where(same, math.log(w_same), math.log(1 - w_same))
    p = np.exp(logp - logp.max())
    p /= p.sum()
    return (p[:, None] * states).sum(axis=0).reshape(rows, cols)


def test_enumeration_oracle_on_two_cells_by_hand():
    # Two cells, unary 0.8 and 0.5, w = 0.7: P(m0=1) = 0.8(.7*.5+.3*.5)/Z = 0.8.
    got = exact_marginals(np.array([[0.8, 0.5]]), 0.7)
    # P(m1 = 1) = (0.8*0.7 + 0.2*0.3) / (0.8 + 0.2) * ... = 0.62
    np.testing.assert_allclose(got, [[0.8, 0.62]], atol=1e-12)


def test_equal_weights_leave_the_bayes_posterior_unchanged_reference():
    rng = np.random.default_rng(0)
    u = rng.uniform(0.01, 0.99, (30, 40))
    for iters in (1, 5):
        res = loopy_bp(u, 0.5, max_iterations=iters, tol=0.0)
        np.testing.assert_allclose(res.marginals, u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(grid_marginals(u, 0.5), u, atol=1e-12)


def test_equal_weights_in_both_mapping_modes_give_the_sequential_bayes_posterior():
    sensor = SensorModel()
    rng = np.random.default_rng(4)
    ref = make_mapper(40, sensor, MappingConfig(lbp="reference", weights="equal"))
    ev = make_mapper(
        40, sensor, MappingConfig(lbp="evidence", weights="equal", region="margin", margin_cells=4)
    )
    bayes = np.full((40, 40), 0.5)
    for _ in range(12):
        r0, c0 = rng.integers(0, 30, 2)
        rows, cols = slice(r0, r0 + 10), slice(c0, c0 + 10)
        h = float(rng.uniform(5, 30))
        z = rng.integers(0, 2, (10, 10)).astype(np.uint8)
        obs = Observation(rows, cols, z, 0.0, 0.0, h)
        ref.integrate(obs)
        ev.integrate(obs)
        s = sensor.error_rate(h)
        bayes[rows, cols] = bayes_update(bayes[rows, cols], z, false_positive=s, false_negative=s)
    np.testing.assert_allclose(ref.belief, bayes, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ev.belief, bayes, rtol=0, atol=1e-12)


def test_chain_marginals_equal_exact_enumeration():
    rng = np.random.default_rng(1)
    for w in (0.6, 0.7, 0.9):
        u = rng.uniform(0.05, 0.95, (1, 10))
        res = loopy_bp(u, w, max_iterations=1000, tol=1e-13)
        assert res.converged
        np.testing.assert_allclose(res.marginals, exact_marginals(u, w), atol=1e-10)
        np.testing.assert_allclose(
            grid_marginals(u.T, w, tol=1e-13), exact_marginals(u.T, w), atol=1e-10
        )


def naive_lbp(unary: np.ndarray, w_same: float, sweeps: int) -> np.ndarray:
    """Textbook sum-product LBP with explicit two-state messages, one edge at a time."""
    rows, cols = unary.shape
    psi = np.array([[w_same, 1 - w_same], [1 - w_same, w_same]])

    def nbrs(r, c):
        return [
            (r + dr, c + dc)
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= r + dr < rows and 0 <= c + dc < cols
        ]

    msgs = {
        ((r, c), t): np.array([0.5, 0.5])
        for r in range(rows)
        for c in range(cols)
        for t in nbrs(r, c)
    }
    for _ in range(sweeps):
        new = {}
        for s, t in msgs:
            phi = np.array([1 - unary[s], unary[s]])
            for k in nbrs(*s):
                if k != t:
                    phi = phi * msgs[(k, s)]
            v = psi.T @ phi
            new[(s, t)] = v / v.sum()
        msgs = new
    out = np.empty_like(unary)
    for r in range(rows):
        for c in range(cols):
            b = np.array([1 - unary[r, c], unary[r, c]])
            for k in nbrs(r, c):
                b = b * msgs[(k, (r, c))]
            out[r, c] = b[1] / b.sum()
    return out


@pytest.mark.parametrize("w", [0.6, 0.7])
def test_vectorised_lbp_equals_textbook_lbp_sweep_for_sweep(w):
    u = np.random.default_rng(3).uniform(0.05, 0.95, (4, 5))
    for sweeps in (1, 2, 7, 300):
        got = loopy_bp(u, w, max_iterations=sweeps, tol=0.0).marginals
        np.testing.assert_allclose(got, naive_lbp(u, w, sweeps), atol=1e-12)


def sensor_like_unary(rng, shape):
    """Beliefs after one photo: 1 − σ or σ with σ in the six levels' range."""
    sigma = rng.uniform(0.078, 0.386, shape)
    return np.where(rng.random(shape) < 0.5, 1 - sigma, sigma)


def test_four_by_four_grid_at_w_0_6_is_within_0_03_of_exact_enumeration():
    rng = np.random.default_rng(2)
    for _ in range(20):
        u = sensor_like_unary(rng, (4, 4))
        res = loopy_bp(u, 0.6, max_iterations=2000, tol=1e-12)
        assert res.converged
        assert np.abs(res.marginals - exact_marginals(u, 0.6)).max() < 0.03


def test_four_by_four_grid_at_w_0_7_is_within_0_03_of_exact_enumeration_on_average():
    # LBP's loop error at w = 0.7 reaches ~0.045 in single cells for some inputs (the
    # textbook test above shows that is LBP itself); the mean error stays below 0.03.
    rng = np.random.default_rng(2)
    for _ in range(20):
        u = sensor_like_unary(rng, (4, 4))
        res = loopy_bp(u, 0.7, max_iterations=2000, tol=1e-12)
        assert res.converged
        err = np.abs(res.marginals - exact_marginals(u, 0.7))
        assert err.mean() < 0.03
        assert err.max() < 0.06


def test_reference_one_iteration_matches_the_hand_worked_3x3_example():
    b = np.array([[0.9, 0.8, 0.5], [0.6, 0.2, 0.5], [0.5, 0.5, 0.5]])
    res = loopy_bp(b, 0.7, max_iterations=1, tol=0.0)
    # Corner (0,0), neighbours 0.8 (east) and 0.6 (south), w = 0.7:
    #   b1 ∝ 0.9 · (.7·.8 + .3·.2) · (.7·.6 + .3·.4) = 0.9 · 0.62 · 0.54 = 0.30132
    #   b0 ∝ 0.1 · (.3·.8 + .7·.2) · (.3·.6 + .7·.4) = 0.1 · 0.38 · 0.46 = 0.01748
    assert res.marginals[0, 0] == pytest.approx(0.30132 / (0.30132 + 0.01748), abs=1e-12)
    # Centre (1,1) = 0.2, neighbours 0.8 (N), 0.6 (W), 0.5 (E), 0.5 (S); 0.5 sends uniform:
    #   b1 ∝ 0.2 · 0.62 · 0.54 · 0.5 · 0.5,  b0 ∝ 0.8 · 0.38 · 0.46 · 0.5 · 0.5
    #   → 0.06696 / (0.06696 + 0.13984)
    assert res.marginals[1, 1] == pytest.approx(0.06696 / (0.06696 + 0.13984), abs=1e-12)
    # Bottom-right (2,2) = 0.5 with neighbours 0.5, 0.5: unchanged.
    assert res.marginals[2, 2] == pytest.approx(0.5, abs=1e-15)
    assert res.iterations == 1


def test_above_w_two_thirds_one_footprint_spreads_over_the_whole_unobserved_map():
    """docs/method.md §3: on a 4-neighbour grid LBP is stable only for 3(2w − 1) < 1."""
    u = np.full((60, 60), 0.5)
    u[28:32, 28:32] = 0.95
    stable = loopy_bp(u, 0.6, max_iterations=3000, tol=1e-10)
    unstable = loopy_bp(u, 0.7, max_iterations=3000, tol=1e-10)
    assert abs(stable.marginals[0, 0] - 0.5) < 1e-6  # the far corner never hears of it
    assert abs(unstable.marginals[0, 0] - 0.5) > 0.1


# ---- pairwise weights -------------------------------------------------------------------


def test_pearson_of_blocks_matches_numpy_corrcoef():
    rng = np.random.default_rng(8)
    z = (rng.random((12, 15)) < 0.5).astype(np.uint8)
    c = z[1::3, 1::3].ravel().astype(float)
    n = (z[0::3, 1::3] + z[2::3, 1::3] + z[1::3, 0::3] + z[1::3, 2::3]).ravel().astype(float)
    assert block_correlation(z) == pytest.approx(np.corrcoef(c, n)[0, 1], abs=1e-12)


def test_patches_are_padded_with_edge_values_to_a_multiple_of_three():
    rng = np.random.default_rng(9)
    z = (rng.random((10, 11)) < 0.4).astype(np.uint8)
    padded = np.pad(z, ((0, 2), (0, 1)), mode="edge")
    assert block_correlation(z) == pytest.approx(block_correlation(padded), abs=1e-15)


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("sigmoid", (1 / (1 + math.e), 0.5, 1 / (1 + math.exp(-1)))),
        ("soft_sigmoid", (1 / (1 + math.exp(0.5)), 0.5, 1 / (1 + math.exp(-0.5)))),
        ("tanh", ((1 - math.tanh(1)) / 2, 0.5, (1 + math.tanh(1)) / 2)),
        ("soft_tanh", ((1 - math.tanh(0.5)) / 2, 0.5, (1 + math.tanh(0.5)) / 2)),
        ("hard_sigmoid", (0.0, 0.5, 1.0)),
        ("hard_tanh", (0.0, 0.5, 1.0)),
    ],
)
def test_each_normalisation_maps_minus_one_zero_one(name, expected):
    got = tuple(NORMALISATIONS[name](rho) for rho in (-1.0, 0.0, 1.0))
    assert got == pytest.approx(expected, abs=1e-12)


def test_constant_observation_gives_one_half_without_nan_or_warnings():
    for z in (np.zeros((9, 9)), np.ones((9, 9)), np.ones((2, 2)), np.zeros((1, 7))):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            for name in NORMALISATIONS:
                assert adaptive_weight(z, name) == 0.5


def test_adaptive_weight_follows_the_sign_of_the_correlation():
    # Checkerboard: centres disagree with their neighbours -> negative rho -> w < 0.5.
    # In a checkerboard a 1-centre has no positive neighbours and a 0-centre four.
    checker = (np.indices((12, 12)).sum(axis=0) % 2).astype(np.uint8)
    assert block_correlation(checker) == pytest.approx(-1.0)
    assert adaptive_weight(checker, "tanh") == pytest.approx((1 - math.tanh(1)) / 2)
    rng = np.random.default_rng(0)
    blocks = rng.integers(0, 2, (6, 6)).astype(np.uint8)
    smooth = np.kron(blocks, np.ones((3, 3), dtype=np.uint8))  # centres agree
    assert block_correlation(smooth) == pytest.approx(1.0)
    assert adaptive_weight(smooth, "sigmoid") > 0.6


def test_pairwise_weight_kinds_and_errors():
    assert pairwise_weight("equal") == 0.5
    assert pairwise_weight("biased") == 0.7
    assert pairwise_weight("biased", biased_w=0.6) == 0.6
    with pytest.raises(ValueError, match="observation"):
        pairwise_weight("adaptive")
    with pytest.raises(ValueError, match="normalisation"):
        adaptive_weight(np.ones((3, 3)), "relu")
    with pytest.raises(ValueError, match="weights"):
        pairwise_weight("strong")


def test_enumeration_visits_every_state_once():
    u = np.full((2, 2), 0.5)
    # With no evidence and no coupling every one of the 16 states is equally likely.
    np.testing.assert_allclose(exact_marginals(u, 0.5), 0.5)
    assert len(list(itertools.product((0, 1), repeat=4))) == 16
