"""News beliefs: the observation log per receiver and the news map it sends."""

import numpy as np
import pytest

from autonomy.belief import bayes_update
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.news import NewsLog, build_news
from autonomy.sensor import Observation, SensorModel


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


@pytest.mark.parametrize(
    "cfg",
    [
        MappingConfig(lbp="reference", weights="equal"),  # the default: the per-cell way
        MappingConfig(lbp="reference", weights="biased", biased_w=0.5),  # no coupling either
        MappingConfig(lbp="evidence", weights="biased", region="margin", margin_cells=3),
    ],
    ids=["reference-equal", "reference-biased-0.5", "evidence"],
)
def test_without_smoothing_news_is_the_per_cell_posterior_of_its_evidence(cfg):
    sensor = SensorModel()
    rng = np.random.default_rng(1)
    obs = [
        Observation(
            slice(r, r + 5), slice(c, c + 5), rng.integers(0, 2, (5, 5)).astype(np.uint8), 0, 0, h
        )
        for r, c, h in ((1, 1, 10.8), (3, 4, 21.6), (8, 2, 5.4))
    ]
    news = build_news(obs, sensor=sensor, config=cfg, sender=2, sender_altitude_m=21.6)
    assert (news.rows, news.cols, news.sender) == (slice(1, 13), slice(1, 9), 2)
    # Sequential per-cell Bayes from 0.5, cell by cell.
    expect = np.full((12, 8), 0.5)
    for o in obs:
        fp, fn = sensor.rates(o.altitude_m)
        cells = (slice(o.rows.start - 1, o.rows.stop - 1), slice(o.cols.start - 1, o.cols.stop - 1))
        expect[cells] = bayes_update(expect[cells], o.z, false_positive=fp, false_negative=fn)
    np.testing.assert_allclose(news.belief, expect, rtol=1e-12)
    assert news.carried.sum() == len(
        {(r, c) for o in obs for r in range(o.rows.start, o.rows.stop)
         for c in range(o.cols.start, o.cols.stop)}
    )  # fmt: skip
    if cfg.lbp == "evidence":  # evidence, not smoothed marginals: σ(E), unclipped
        assert news.belief.max() < 1.0 and news.belief.min() > 0.0
