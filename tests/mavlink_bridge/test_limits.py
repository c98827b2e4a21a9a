"""The flight area a vehicle's targets must stay in."""

import math

import pytest

from mavlink_bridge.errors import BridgeError, TargetRefused
from mavlink_bridge.limits import TargetLimits

AREA = TargetLimits.field(50.0, 10.0, 120.0)


def test_the_field_plus_margin_and_up_to_the_altitude_limit_is_inside():
    assert (AREA.north_min_m, AREA.north_max_m, AREA.east_min_m, AREA.east_max_m) == (
        -10.0, 60.0, -10.0, 60.0,
    )  # fmt: skip
    for target in [(0.0, 0.0, 5.0), (-10.0, 60.0, 120.0), (25.0, 25.0, -3.0)]:
        AREA.check("udpin://x", *target)  # the bounds belong to the area


@pytest.mark.parametrize(
    ("target", "words"),
    [
        ((60.01, 0.0, 5.0), ["north 60.01 m not in [-10, 60]"]),
        ((0.0, -10.5, 5.0), ["east -10.50 m not in [-10, 60]"]),
        ((0.0, 0.0, 120.5), ["up 120.50 m not in [-inf, 120]"]),
        ((1e3, 1e3, 5.0), ["north 1000.00", "east 1000.00"]),
        ((math.nan, 0.0, 5.0), ["north nan"]),
    ],
)
def test_a_target_outside_is_refused_naming_the_coordinate_and_the_bounds(target, words):
    with pytest.raises(TargetRefused) as info:
        AREA.check("udpin://127.0.0.1:14540", *target)
    message = str(info.value)
    assert isinstance(info.value, BridgeError) and info.value.target_m == target
    assert message.startswith("udpin://127.0.0.1:14540: target north")
    assert all(w in message for w in words), message
    assert "vehicle.geofence_margin_m" in message and "nothing was sent" in message
