import math

import numpy as np
import pytest

from autonomy.lattice import Lattice
from autonomy.sensor import SensorModel


def test_sigma_formula_at_the_six_levels():
    s = SensorModel()
    got = [s.error_rate(h) for h in Lattice().altitudes_m()]
    np.testing.assert_allclose(got, [0.078, 0.150, 0.216, 0.277, 0.334, 0.386], atol=6e-4)


def test_sigma_is_capped_at_one_half():
    s = SensorModel(a=1.0, b=1.0)
    assert s.error_rate(1000.0) == 0.5


def test_per_level_table_and_asymmetric_rates():
    alts = tuple(Lattice().altitudes_m())
    table = SensorModel(level_altitudes_m=alts, error_rates=(0.07, 0.14, 0.2, 0.27, 0.33, 0.4))
    assert table.rates(alts[2]) == (0.2, 0.2)
    assert table.rates(alts[2] + 1.0) == (0.2, 0.2)  # nearest level
    asym = SensorModel(
        level_altitudes_m=alts,
        false_positive_rates=(0.1,) * 6,
        false_negative_rates=(0.3,) * 6,
    )
    fp, fn = asym.rates(alts[0])
    assert (fp, fn) == (0.1, 0.3)
    llr = asym.log_likelihood_ratio(np.array([1, 0]), alts[0])
    assert llr[0] == pytest.approx(math.log(0.7 / 0.1))
    assert llr[1] == pytest.approx(math.log(0.3 / 0.9))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"fov_deg": -30.0},
        {"fov_deg": 180.0},
        {"a": 0.0},
        {"error_rates": (0.1,) * 6},  # no altitudes
        {"level_altitudes_m": (1.0, 2.0), "error_rates": (0.1, 0.7)},
        {"level_altitudes_m": (1.0,), "false_positive_rates": (0.1,)},
    ],
)
def test_bad_sensor_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        SensorModel(**kwargs)
