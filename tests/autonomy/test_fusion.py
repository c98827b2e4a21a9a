import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from autonomy.fusion import FUSION_RULES, IDENTITY_AT_HALF, FusionParams, fuse
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.news import build_news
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


@settings(max_examples=300)
@given(
    beliefs,
    st.sampled_from(sorted(FUSION_RULES)),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 0.5),
    st.floats(0.0, 0.5),
)
def test_a_scalar_news_value_gives_the_numbers_of_a_map_of_it(
    local, rule, news, alpha, s_local, s_sender
):
    # With a scalar news value, a monotone rule may leave out its output clip where
    # it proves the clip would change nothing: the numbers must stay those of the
    # clipped result, to the bit.
    local[: min(3, local.size)] = [0.0, 1.0, 1e-9][: min(3, local.size)]
    kw = {"alpha": alpha, "local_error_rate": s_local, "sender_error_rate": s_sender}
    got = fuse(rule, local, news, **kw)
    np.testing.assert_array_equal(got, fuse(rule, local, np.full(local.shape, news), **kw))
    assert np.all(got >= EPS) and np.all(got <= 1 - EPS)


@pytest.mark.parametrize("rule", ["weighted", "confidence_weighted", "consensus"])
@pytest.mark.parametrize("news", [0.0, 1e-9, EPS, 0.5, 1 - EPS, 1.0])
def test_a_scalar_news_value_at_the_clip_limits_gives_the_clipped_numbers(rule, news):
    # At the ends of [ε, 1 − ε], α ε + (1 − α) ε rounds below ε for some α (about
    # one in a thousand): those are the cases where the output clip must stay.
    rng = np.random.default_rng(7)
    local = np.concatenate([[0.0, 1e-9, EPS, 1 - EPS, 1.0], rng.uniform(0, 1, 20)])
    for alpha, s_local, s_sender in rng.uniform([0, 0, 0], [1, 0.5, 0.5], (3000, 3)):
        kw = {"alpha": alpha, "local_error_rate": s_local, "sender_error_rate": s_sender}
        expected = fuse(rule, local, np.full(local.shape, news), **kw)
        np.testing.assert_array_equal(fuse(rule, local, news, **kw), expected)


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


@pytest.mark.parametrize("rule", sorted(FUSION_RULES))
@pytest.mark.parametrize("news_kind", ["map", "half"])
@pytest.mark.parametrize("into", ["itself", "buffer"])
def test_fusing_into_an_output_gives_the_same_numbers(rule, news_kind, into):
    # Bit for bit: a whole-map fusion is written into the belief itself this way.
    rng = np.random.default_rng(3)
    local = rng.uniform(0.0, 1.0, (23, 31))
    local[0, :3] = [0.0, 1.0, 1e-9]  # beyond the clip
    news = rng.uniform(0.0, 1.0, local.shape) if news_kind == "map" else 0.5
    kw = {"local_error_rate": 0.1, "sender_error_rate": 0.3, "alpha": 0.3}
    expected = fuse(rule, local, news, **kw)
    work = local.copy()
    out = work if into == "itself" else np.full_like(local, np.nan)
    got = fuse(rule, work, news, out=out, **kw)
    assert got is out
    np.testing.assert_array_equal(got, expected)
    if into == "buffer":
        np.testing.assert_array_equal(work, local)  # the input is left alone


@pytest.mark.parametrize("rule", sorted(FUSION_RULES))
@pytest.mark.parametrize("into", [None, "itself", "buffer"])
def test_a_local_belief_said_to_be_clipped_fuses_to_the_same_numbers(rule, into):
    rng = np.random.default_rng(4)
    local = rng.uniform(EPS, 1 - EPS, (9, 11))
    local[0, :2] = [EPS, 1 - EPS]
    news = rng.uniform(0.0, 1.0, local.shape)
    expected = fuse(rule, local, news, alpha=0.3)
    work = local.copy()
    out = {None: None, "itself": work, "buffer": np.full_like(local, np.nan)}[into]
    got = fuse(rule, work, news, alpha=0.3, out=out, clipped=True)
    np.testing.assert_array_equal(got, expected)
    if into != "itself":
        np.testing.assert_array_equal(work, local)  # the input is left alone


@pytest.mark.parametrize("news", [0.5, 0.7, 1e-9])
@pytest.mark.parametrize("into", [None, "itself", "buffer"])
def test_covariance_intersection_with_one_news_value_keeps_the_formula_s_numbers(news, into):
    # One news value for a whole map (0.5 or not) gives what a map of it gives, into
    # a fresh array, the local map itself or a buffer.
    rng = np.random.default_rng(5)
    local = rng.uniform(EPS, 1 - EPS, (97, 203))
    expected = fuse("covariance_intersection", local, np.full(local.shape, news), omega=0.3)
    work = local.copy()
    out = {None: None, "itself": work, "buffer": np.full_like(local, np.nan)}[into]
    got = fuse("covariance_intersection", work, news, omega=0.3, out=out, clipped=True)
    np.testing.assert_array_equal(got, expected)
    assert into is None or got is out
    if into != "itself":
        np.testing.assert_array_equal(work, local)  # the input is left alone


def test_covariance_intersection_with_news_of_one_half_keeps_the_formula_s_numbers():
    # A whole map fused with 0.5 takes a shorter path (no + 0, ω/2 folded in): the
    # numbers must be the formula's, as a map of 0.5 news (the general path) gives
    # them, for every ω (tiny ones included, where halving could round otherwise).
    rng = np.random.default_rng(11)
    local = rng.uniform(0.0, 1.0, (37, 41))
    local[0, :8] = [0.0, 1.0, EPS, 1 - EPS, 0.5, np.nextafter(0.5, 1), np.nextafter(0.5, 0), 1e-9]
    local[1] = 0.5 + rng.normal(0, 1e-14, local.shape[1])  # log-odds near 0
    omegas = [0.0, 1.0, 0.5, 2.0**-950, 2.0**-900, 2.0**-899, 5e-324, *rng.uniform(0, 1, 40)]
    for omega in omegas:
        expected = fuse("covariance_intersection", local, np.full(local.shape, 0.5), omega=omega)
        got = fuse("covariance_intersection", local, 0.5, omega=omega)
        np.testing.assert_array_equal(got, expected, err_msg=f"omega={omega!r}")
        work = fuse("covariance_intersection", local, 0.5)  # within [ε, 1 − ε]: clipped
        into = work.copy()
        fuse("covariance_intersection", into, 0.5, omega=omega, out=into, clipped=True)
        np.testing.assert_array_equal(
            into,
            fuse("covariance_intersection", work, np.full(work.shape, 0.5), omega=omega),
            err_msg=f"omega={omega!r}, in place",
        )
