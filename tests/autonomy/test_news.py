"""News beliefs: the observation log per receiver and the news map it sends."""

import numpy as np
import pytest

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
