"""Per-cell Bayes and the reference simulator's refinement."""

import numpy as np
import pytest

from autonomy.belief import bayes_update
from autonomy.fusion import FusionParams
from autonomy.mapping import MappingConfig, error_rates, fused_values, make_mapper
from autonomy.news import build_news
from autonomy.reference import refine_reference
from autonomy.sensor import Observation, SensorModel

SENSOR = SensorModel()


def observation(rows, cols, value=1, h=10.0):
    shape = (rows.stop - rows.start, cols.stop - cols.start)
    return Observation(rows, cols, np.full(shape, value, dtype=np.uint8), 0.0, 0.0, h)


def test_none_mode_is_plain_bayes_and_reports_the_footprint():
    m = make_mapper(20, SENSOR, MappingConfig(lbp="none", weights="biased"))
    obs = observation(slice(2, 6), slice(3, 9))
    assert m.integrate(obs) == (obs.rows, obs.cols)
    s = SENSOR.error_rate(10.0)
    expect = bayes_update(np.full((4, 6), 0.5), obs.z, false_positive=s, false_negative=s)
    np.testing.assert_allclose(m.belief[2:6, 3:9], expect)
    assert m.observed.sum() == 24 and m.belief.sum() == pytest.approx(0.5 * 376 + expect.sum())


@pytest.mark.parametrize(
    ("region", "touched"), [("footprint", (6, 6)), ("margin", (10, 10)), ("map", (30, 30))]
)
def test_reference_mode_rewrites_exactly_its_region(region, touched):
    m = make_mapper(
        30, SENSOR, MappingConfig(lbp="reference", weights="biased", region=region, margin_cells=2)
    )
    rows, cols = m.integrate(observation(slice(12, 18), slice(12, 18)))
    assert (rows.stop - rows.start, cols.stop - cols.start) == touched
    outside = np.ones((30, 30), dtype=bool)
    outside[rows, cols] = False
    assert np.all(m.belief[outside] == 0.5)
    if region != "footprint":
        assert m.belief[11, 15] > 0.5  # the margin felt the footprint through the CRF


def test_reference_biased_weights_smooth_an_isolated_disagreeing_cell():
    m = make_mapper(20, SENSOR, MappingConfig(lbp="reference", weights="biased"))
    z = np.ones((9, 9), dtype=np.uint8)
    z[4, 4] = 0
    m.integrate(Observation(slice(5, 14), slice(5, 14), z, 0.0, 0.0, 10.0))
    plain = make_mapper(20, SENSOR, MappingConfig(lbp="none"))
    plain.integrate(Observation(slice(5, 14), slice(5, 14), z, 0.0, 0.0, 10.0))
    assert m.belief[9, 9] > plain.belief[9, 9]


def test_adaptive_weights_use_the_current_observation():
    m = make_mapper(
        30, SENSOR, MappingConfig(lbp="reference", weights="adaptive", normalisation="hard_tanh")
    )
    blocks = np.random.default_rng(0).integers(0, 2, (3, 3)).astype(np.uint8)
    z = np.kron(blocks, np.ones((3, 3), dtype=np.uint8))  # rho = 1 -> w = 1
    assert m.weight(z) == 1.0
    m.integrate(Observation(slice(0, 9), slice(0, 9), z, 0.0, 0.0, 10.0))
    assert np.all(np.isfinite(m.belief))


def test_refine_reference_with_equal_weights_changes_nothing_and_biased_smooths():
    rng = np.random.default_rng(3)
    region = rng.uniform(0.05, 0.95, (6, 7))
    same, res = refine_reference(region, 0.5, iterations=1)
    np.testing.assert_allclose(same, region, rtol=1e-12)
    assert res.iterations == 1
    smooth, _ = refine_reference(region, 0.7, iterations=1)
    lone = np.full((5, 5), 0.2)
    lone[2, 2] = 0.9
    pulled, _ = refine_reference(lone, 0.7, iterations=1)
    assert pulled[2, 2] < 0.9 and pulled[1, 2] < 0.2  # neighbours agree a little more
    assert not np.allclose(smooth, region)


@pytest.mark.parametrize("rule", ["weighted", "consensus", "confidence_weighted"])
@pytest.mark.parametrize("lbp", ["none", "reference"])
def test_a_whole_map_fusion_gives_the_numbers_of_fusing_the_map_clipped_whole(rule, lbp):
    # A whole-map fusion clips only the boxes changed since the last one (the rest
    # is within [eps, 1 - eps] from then): the numbers must be those of fusing the
    # map as it stood, clipped whole, to the bit.
    m = make_mapper(40, SENSOR, MappingConfig(lbp=lbp, weights="biased"))
    rng = np.random.default_rng(5)
    eps = FusionParams().eps
    beyond = 0
    for _ in range(6):
        for _ in range(2):  # agreeing photos drive cells beyond the fusion's clip
            r, c = rng.integers(0, 32, 2)
            obs = observation(slice(r, r + 8), slice(c, c + 8), int(rng.integers(0, 2)), 5.4)
            for _ in range(8):
                m.integrate(obs)
        r, c = rng.integers(0, 34, 2)
        news = build_news(
            [observation(slice(r, r + 6), slice(c, c + 6), 1, 5.4)],
            sensor=SENSOR, config=MappingConfig(lbp="none"), sender=1, sender_altitude_m=5.4,
        )  # fmt: skip
        assert news is not None
        before = m.belief.copy()
        beyond += int(np.count_nonzero((before < eps) | (before > 1 - eps)))
        rates = error_rates(SENSOR, rule, 5.4, news.sender_altitude_m)
        expected, region = fused_values(
            lambda box, b=before: b[box], m.shape, news, rule, masked=False, params=None,
            rates=rates,
        )  # fmt: skip
        assert m.fuse(news, rule, local_altitude_m=5.4)[0] == region
        np.testing.assert_array_equal(m.belief, expected)
    assert beyond > 0  # the clip had work to do
