import numpy as np
import pytest

from autonomy.belief import bayes_update
from autonomy.mapping import BeliefMapper, MappingConfig
from autonomy.sensor import Observation, SensorModel

SENSOR = SensorModel()


def observation(rows, cols, value=1, h=10.0):
    shape = (rows.stop - rows.start, cols.stop - cols.start)
    return Observation(rows, cols, np.full(shape, value, dtype=np.uint8), 0.0, 0.0, h)


def test_none_mode_is_plain_bayes_and_reports_the_footprint():
    m = BeliefMapper(20, SENSOR, MappingConfig(lbp="none", weights="biased"))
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
    m = BeliefMapper(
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
    m = BeliefMapper(20, SENSOR, MappingConfig(lbp="reference", weights="biased"))
    z = np.ones((9, 9), dtype=np.uint8)
    z[4, 4] = 0
    m.integrate(Observation(slice(5, 14), slice(5, 14), z, 0.0, 0.0, 10.0))
    plain = BeliefMapper(20, SENSOR, MappingConfig(lbp="none"))
    plain.integrate(Observation(slice(5, 14), slice(5, 14), z, 0.0, 0.0, 10.0))
    assert m.belief[9, 9] > plain.belief[9, 9]


def test_adaptive_weights_use_the_current_observation():
    m = BeliefMapper(
        30, SENSOR, MappingConfig(lbp="reference", weights="adaptive", normalisation="hard_tanh")
    )
    blocks = np.random.default_rng(0).integers(0, 2, (3, 3)).astype(np.uint8)
    z = np.kron(blocks, np.ones((3, 3), dtype=np.uint8))  # rho = 1 -> w = 1
    assert m.weight(z) == 1.0
    m.integrate(Observation(slice(0, 9), slice(0, 9), z, 0.0, 0.0, 10.0))
    assert np.all(np.isfinite(m.belief))


def test_empty_and_mismatched_observations():
    m = BeliefMapper(10, SENSOR, MappingConfig(lbp="evidence", weights="biased"))
    m.integrate(Observation(slice(3, 3), slice(0, 4), np.zeros((0, 4), np.uint8), 0, 0, 5.0))
    assert np.all(m.belief == 0.5)
    with pytest.raises(ValueError, match="shape"):
        m.integrate(Observation(slice(0, 2), slice(0, 2), np.zeros((3, 3), np.uint8), 0, 0, 5))
    with pytest.raises(ValueError, match="evidence"):
        BeliefMapper(10, SENSOR, MappingConfig()).solve(0.7, slice(0, 2), slice(0, 2))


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
    with pytest.raises(ValueError):
        MappingConfig(**kwargs)
