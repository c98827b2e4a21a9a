"""Evidence mode: evidence kept apart from converged, warm-started marginals."""

import numpy as np

from autonomy.belief import bayes_update, cell_entropy
from autonomy.crf import loopy_bp
from autonomy.fusion import fuse
from autonomy.mapping import MappingConfig, make_mapper
from autonomy.news import build_news
from autonomy.sensor import Observation, SensorModel


def test_reference_mode_resolving_collapses_entropy_but_evidence_mode_does_not():
    """docs/method.md §3: reference mode re-applies the pairwise factors at every solve."""
    sensor = SensorModel()
    rng = np.random.default_rng(5)
    z = (rng.random((24, 24)) < 0.5).astype(np.uint8)
    z[:12] = 1
    rows, cols = slice(8, 32), slice(8, 32)
    obs = Observation(rows, cols, z, 0.0, 0.0, 21.65)
    ref = make_mapper(40, sensor, MappingConfig(lbp="reference", weights="biased"))
    ev = make_mapper(
        40,
        sensor,
        MappingConfig(
            lbp="evidence",
            weights="biased",
            region="margin",
            margin_cells=6,
            tol=1e-12,
            max_iterations=2000,
        ),
    )
    ref.integrate(obs)
    ev.integrate(obs)
    h_ref0 = cell_entropy(ref.belief[rows, cols]).mean()
    before = ev.belief.copy()
    for _ in range(5):
        res = loopy_bp(ref.belief[rows, cols], 0.7, max_iterations=1, tol=0.0)
        ref.belief[rows, cols] = res.marginals
        ev.solve(0.7, rows, cols)
    assert cell_entropy(ref.belief[rows, cols]).mean() < 0.5 * h_ref0
    np.testing.assert_allclose(ev.belief, before, atol=1e-9)


def test_evidence_mode_solved_twice_with_no_new_data_gives_the_same_marginals():
    sensor = SensorModel()
    rng = np.random.default_rng(6)
    m = make_mapper(
        60,
        sensor,
        MappingConfig(
            lbp="evidence",
            weights="biased",
            region="margin",
            margin_cells=8,
            tol=1e-12,
            max_iterations=5000,
        ),
    )
    for _ in range(6):
        r0, c0 = rng.integers(0, 45, 2)
        rows, cols = slice(r0, r0 + 15), slice(c0, c0 + 15)
        m.integrate(
            Observation(rows, cols, rng.integers(0, 2, (15, 15)).astype(np.uint8), 0.0, 0.0, 10.8)
        )
        assert m.last_solve.converged
    first = m.belief.copy()
    m.solve(0.7, rows, cols)
    np.testing.assert_allclose(m.belief, first, atol=1e-10)
    assert m.last_solve.iterations <= 2


def test_evidence_mode_never_touches_cells_far_from_evidence():
    m = make_mapper(
        80,
        SensorModel(),
        MappingConfig(
            lbp="evidence",
            weights="biased",
            region="margin",
            margin_cells=20,
            active_margin_cells=2,
        ),
    )
    z = np.ones((10, 10), dtype=np.uint8)
    m.integrate(Observation(slice(35, 45), slice(35, 45), z, 0.0, 0.0, 10.0))
    far = np.ones((80, 80), dtype=bool)
    far[33:47, 33:47] = False
    assert np.all(m.belief[far] == 0.5)
    assert np.all(m.belief[35:45, 35:45] > 0.9)
    assert 0.5 < m.belief[34, 40] < m.belief[36, 40]  # the margin is smoothed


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


def test_evidence_odds_stay_inside_loopy_bps_odds_clip():
    # solve_evidence tells loopy_bp to leave out its odds clip: with the evidence
    # clipped to ±EVIDENCE_CLIP, e^E must lie strictly inside it, at both ends.
    from autonomy import crf
    from autonomy.evidence import EVIDENCE_CLIP

    odds = np.exp(np.array([-EVIDENCE_CLIP, EVIDENCE_CLIP]))
    assert 1.0 / crf._ODDS_MAX < odds[0] and odds[1] < crf._ODDS_MAX
