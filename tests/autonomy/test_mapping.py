import numpy as np
import pytest

from autonomy.belief import bayes_update
from autonomy.evidence import EvidenceMapper
from autonomy.mapping import (
    LBP_MODES,
    BayesMapper,
    MappingConfig,
    ReferenceMapper,
    fused_values,
    make_mapper,
    refine_reference,
    update_belief,
)
from autonomy.params import InvalidSetting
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


def test_empty_and_mismatched_observations():
    m = make_mapper(10, SENSOR, MappingConfig(lbp="evidence", weights="biased"))
    m.integrate(Observation(slice(3, 3), slice(0, 4), np.zeros((0, 4), np.uint8), 0, 0, 5.0))
    assert np.all(m.belief == 0.5)
    with pytest.raises(ValueError, match="shape"):
        m.integrate(Observation(slice(0, 2), slice(0, 2), np.zeros((3, 3), np.uint8), 0, 0, 5))


def test_each_mode_has_its_mapper_and_only_evidence_mode_re_solves():
    kinds = {lbp: make_mapper(10, SENSOR, MappingConfig(lbp=lbp)) for lbp in LBP_MODES}
    assert type(kinds["none"]) is BayesMapper
    assert type(kinds["reference"]) is ReferenceMapper
    assert type(kinds["evidence"]) is EvidenceMapper
    assert [lbp for lbp, m in kinds.items() if hasattr(m, "solve")] == ["evidence"]
    assert not hasattr(kinds["none"], "evidence") and hasattr(kinds["evidence"], "evidence")


def test_update_belief_is_pure_and_is_the_bayes_posterior_of_the_footprint():
    belief = np.full((8, 8), 0.5)
    belief[2, 3] = 0.9
    obs = observation(slice(1, 4), slice(2, 5), value=1, h=16.2)
    before = belief.copy()
    post = update_belief(belief, obs, sensor=SENSOR)
    np.testing.assert_array_equal(belief, before)  # not written
    s = SENSOR.error_rate(16.2)
    expect = bayes_update(before[1:4, 2:5], obs.z, false_positive=s, false_negative=s)
    np.testing.assert_array_equal(post, expect)
    assert post[1, 1] > post[0, 0] > 0.5  # the prior of 0.9 still shows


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


@pytest.mark.parametrize("rule", ["bayes", "weighted"])
def test_fused_values_masked_touches_only_the_carried_cells(rule):
    from autonomy.news import NewsBelief

    belief = np.full((10, 10), 0.3)
    carried = np.zeros((3, 3), bool)
    carried[1, :] = True
    news = NewsBelief(slice(2, 5), slice(4, 7), np.where(carried, 0.9, 0.5), carried, 1, 10.0)
    rates = {"local_error_rate": 0.1, "sender_error_rate": 0.1}
    fused, region = fused_values(
        lambda box: belief[box], belief.shape, news, rule, masked=True, params=None, rates=rates
    )
    assert region == (slice(2, 5), slice(4, 7))
    assert np.all(fused[~carried] == 0.3) and np.all(fused[carried] > 0.3)
    whole, everywhere = fused_values(
        lambda box: belief[box], belief.shape, news, rule, masked=False, params=None, rates=rates
    )
    # Unmasked, the averaging rules pull every other cell toward 0.5 (the whole map is
    # fused); a 0.5 changes nothing under Bayes, so only the news's box is.
    if rule == "weighted":
        assert everywhere == (slice(0, 10), slice(0, 10))
        outside = np.ones((10, 10), bool)
        outside[2:5, 4:7] = False
        assert np.all(whole[outside] > 0.3)
    else:
        assert everywhere == region and np.all(whole[~carried] == 0.3)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"lbp": "full"},
        {"weights": "strong"},
        {"normalisation": "relu"},
        {"iterations": 0},
        {"margin_cells": -1},
        {"tol": 0.0},
        {"biased_w": 1.5},
    ],
)
def test_bad_mapping_settings_are_refused(kwargs):
    with pytest.raises(InvalidSetting) as info:
        MappingConfig(**kwargs)
    ((name, value),) = kwargs.items()
    assert (info.value.name, info.value.value) == (name, value)
    assert str(info.value).startswith(f"{name} = ") and "must be" in str(info.value)
