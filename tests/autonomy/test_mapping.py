import numpy as np
import pytest

from autonomy.belief import bayes_update
from autonomy.evidence import EvidenceMapper
from autonomy.mapping import LBP_MODES, MappingConfig, fused_values, make_mapper, update_belief
from autonomy.params import InvalidSetting
from autonomy.reference import BayesMapper, ReferenceMapper
from autonomy.sensor import Observation, SensorModel

SENSOR = SensorModel()


def observation(rows, cols, value=1, h=10.0):
    shape = (rows.stop - rows.start, cols.stop - cols.start)
    return Observation(rows, cols, np.full(shape, value, dtype=np.uint8), 0.0, 0.0, h)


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
