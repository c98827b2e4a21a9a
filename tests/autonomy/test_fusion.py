import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from autonomy.belief import bayes_update
from autonomy.fusion import FUSION_RULES, IDENTITY_AT_HALF, FusionParams, fuse
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.news import NewsLog, build_news
from autonomy.sensor import Observation, SensorModel

EPS = 1e-6
beliefs = arrays(np.float64, st.integers(1, 30), elements=st.floats(0.0, 1.0))


@settings(max_examples=200)
@given(beliefs, st.data())
def test_bayes_log_odds_and_dempster_shafer_are_the_same_function(local, data):
    news = data.draw(arrays(np.float64, local.shape, elements=st.floats(0.0, 1.0)))
    bayes = fuse("bayes", local, news)
    np.testing.assert_allclose(fuse("log_odds", local, news), bayes, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fuse("dempster_shafer", local, news), bayes, rtol=0, atol=1e-12)


@settings(max_examples=200)
@given(
    beliefs,
    st.data(),
    st.sampled_from(sorted(FUSION_RULES)),
    st.floats(0.0, 0.5),
    st.floats(0.0, 0.5),
)
def test_every_rule_keeps_values_in_eps_one_minus_eps(local, data, rule, s_local, s_sender):
    news = data.draw(arrays(np.float64, local.shape, elements=st.floats(0.0, 1.0)))
    out = fuse(rule, local, news, local_error_rate=s_local, sender_error_rate=s_sender)
    assert out.shape == local.shape
    assert np.all(out >= EPS) and np.all(out <= 1 - EPS)
    assert np.all(np.isfinite(out))


@given(arrays(np.float64, 20, elements=st.floats(EPS, 1 - EPS)))
def test_bayes_with_a_half_news_belief_is_the_identity(local):
    for rule in IDENTITY_AT_HALF:
        np.testing.assert_allclose(fuse(rule, local, 0.5), local, rtol=1e-12, atol=1e-15)


def test_rules_by_hand():
    b, n = np.array([0.8]), np.array([0.6])
    assert fuse("bayes", b, n)[0] == pytest.approx(0.48 / (0.48 + 0.08))
    assert fuse("weighted", b, n, alpha=0.25)[0] == pytest.approx(0.25 * 0.8 + 0.75 * 0.6)
    assert fuse("consensus", b, n, consensus_rate=0.5)[0] == pytest.approx(0.7)
    lo = math.log(0.8 / 0.2) * 0.3 + math.log(0.6 / 0.4) * 0.7
    assert fuse("covariance_intersection", b, n, omega=0.3)[0] == pytest.approx(
        1 / (1 + math.exp(-lo))
    )
    cw = fuse("confidence_weighted", b, n, local_error_rate=0.1, sender_error_rate=0.3)
    assert cw[0] == pytest.approx((0.9 * 0.8 + 0.7 * 0.6) / 1.6)
    with pytest.raises(ValueError, match="fusion rule"):
        fuse("average", b, n)
    with pytest.raises(ValueError, match="unknown fusion parameter"):
        fuse("weighted", b, n, beta=0.2)
    with pytest.raises(ValueError):
        FusionParams(alpha=1.5)


def test_confidence_weights_follow_the_altitude_ordering():
    sensor = SensorModel()
    local, news = np.array([0.9]), np.array([0.2])
    low, high = sensor.error_rate(5.4), sensor.error_rate(32.5)
    sender_low = fuse(
        "confidence_weighted", local, news, local_error_rate=high, sender_error_rate=low
    )[0]
    sender_high = fuse(
        "confidence_weighted", local, news, local_error_rate=low, sender_error_rate=high
    )[0]
    # The lower (more accurate) UAV's belief gets the larger weight.
    assert abs(sender_low - 0.2) < abs(sender_low - 0.9)
    assert abs(sender_high - 0.9) < abs(sender_high - 0.2)


def _mapper_with_knowledge():
    m = make_mapper(30, SensorModel(), MappingConfig(lbp="none"))
    z = np.ones((10, 10), dtype=np.uint8)
    m.integrate(Observation(slice(0, 10), slice(0, 10), z, 0, 0, 5.4))
    return m


def _news_far_away():
    z = np.zeros((5, 5), dtype=np.uint8)
    obs = Observation(slice(20, 25), slice(20, 25), z, 0, 0, 5.4)
    return build_news(
        [obs],
        sensor=SensorModel(),
        config=MappingConfig(lbp="none"),
        sender=1,
        sender_altitude_m=5.4,
    )


def test_unmasked_weighted_average_pulls_the_whole_map_toward_one_half():
    m = _mapper_with_knowledge()
    before = m.belief.copy()
    region, _ = m.fuse(_news_far_away(), "weighted", masked=False)
    assert region == (slice(0, 30), slice(0, 30))
    known = before[:10, :10]
    assert np.all(np.abs(m.belief[:10, :10] - 0.5) < np.abs(known - 0.5))  # the paper's failure


def test_masked_fusion_leaves_cells_the_news_does_not_carry_untouched():
    m = _mapper_with_knowledge()
    before = m.belief.copy()
    region, newly = m.fuse(_news_far_away(), "weighted", masked=True)
    assert region == (slice(20, 25), slice(20, 25)) and newly == 25
    untouched = np.ones((30, 30), dtype=bool)
    untouched[20:25, 20:25] = False
    np.testing.assert_array_equal(m.belief[untouched], before[untouched])
    assert np.all(m.belief[20:25, 20:25] < 0.5)
    assert m.observed[20:25, 20:25].all()


def test_unmasked_bayes_touches_only_the_news_box():
    m = _mapper_with_knowledge()
    before = m.belief.copy()
    region, _ = m.fuse(_news_far_away(), "bayes", masked=False)
    assert region == (slice(20, 25), slice(20, 25))
    np.testing.assert_array_equal(m.belief[:10, :10], before[:10, :10])


def test_news_belief_is_the_sequential_update_of_its_observations():
    sensor = SensorModel()
    rng = np.random.default_rng(0)
    obs = [
        Observation(
            slice(r, r + 6), slice(c, c + 6), rng.integers(0, 2, (6, 6)).astype(np.uint8), 0, 0, h
        )
        for r, c, h in ((2, 3, 5.4), (4, 5, 16.2), (10, 1, 27.0))
    ]
    for cfg in (MappingConfig(lbp="none"), MappingConfig(lbp="reference", weights="biased")):
        news = build_news(obs, sensor=sensor, config=cfg, sender=0, sender_altitude_m=10.0)
        ref = make_mapper(20, sensor, cfg)
        for o in obs:
            ref.integrate(o)
        assert (news.rows, news.cols) == (slice(2, 16), slice(1, 11))
        np.testing.assert_allclose(news.belief, ref.belief[2:16, 1:11], atol=1e-12)
        np.testing.assert_array_equal(news.carried, ref.observed[2:16, 1:11])
    assert (
        build_news([], sensor=sensor, config=MappingConfig(), sender=0, sender_altitude_m=1.0)
        is None
    )


def test_bs_news_log_resets_for_everyone_bm_only_for_the_receiver():
    bs = NewsLog(per_receiver=False)
    bs.append("o1")
    bs.mark_sent_to_all()
    assert bs.pending(1) == [] and bs.pending(2) == [] and len(bs) == 0
    bm = NewsLog(per_receiver=True)
    bm.append("o1")
    bm.append("o2")
    bm.mark_sent(1)
    assert bm.pending(1) == [] and bm.pending(2) == ["o1", "o2"]
    bm.append("o3")
    assert bm.pending(1) == ["o3"]
    bm.mark_sent(2)
    bm.prune_for([1, 2])
    assert len(bm) == 1 and bm.pending(1) == ["o3"] and bm.pending(2) == []
    with pytest.raises(ValueError):
        bm.mark_sent_to_all()
    with pytest.raises(ValueError):
        bs.mark_sent(1)


def test_evidence_mode_fuses_into_the_evidence_and_keeps_it_after_new_photos():
    sensor = SensorModel()
    cfg = MappingConfig(lbp="evidence", weights="equal", region="margin", margin_cells=3)
    rng = np.random.default_rng(3)
    z = rng.integers(0, 2, (8, 8)).astype(np.uint8)
    local = make_mapper(30, sensor, cfg)
    local.integrate(Observation(slice(5, 13), slice(5, 13), z, 0, 0, 16.2))
    sent = Observation(slice(9, 17), slice(9, 17), 1 - z, 0, 0, 10.8)
    news = build_news([sent], sensor=sensor, config=cfg, sender=1, sender_altitude_m=10.8)
    expect = fuse("bayes", local.belief[9:17, 9:17], news.belief)
    local.fuse(news, "bayes")
    np.testing.assert_allclose(local.belief[9:17, 9:17], expect, atol=1e-9)
    # The fused information is evidence now: a later photo over part of it is added
    # to it, not to the photo-only evidence (which a re-solve would otherwise restore).
    local.integrate(Observation(slice(13, 21), slice(13, 21), z, 0, 0, 16.2))
    s = sensor.error_rate(16.2)
    both = bayes_update(expect[4:, 4:], z[:4, :4], false_positive=s, false_negative=s)
    np.testing.assert_allclose(local.belief[13:17, 13:17], both, atol=1e-9)
    np.testing.assert_allclose(local.belief[9:13, 9:17], expect[:4], atol=1e-9)
    assert local.active[9:17, 9:17].all()
