"""The flight area a vehicle's targets must stay in."""

import math

import pytest

from mavlink_bridge.errors import BridgeError, TargetRefused
from mavlink_bridge.limits import TargetLimits

AREA = TargetLimits.field(50.0, 10.0, 120.0, "the test's field")


def test_the_field_plus_margin_and_up_to_the_altitude_limit_is_inside():
    assert (AREA.north_min_m, AREA.north_max_m, AREA.east_min_m, AREA.east_max_m) == (
        -10.0, 60.0, -10.0, 60.0,
    )  # fmt: skip
    for target in [(0.0, 0.0, 5.0), (-10.0, 60.0, 120.0), (25.0, 25.0, 0.0)]:
        AREA.check("udpin://x", *target)  # the bounds belong to the area


@pytest.mark.parametrize(("size_m", "cells"), [(50.0, 12), (50.0, 23), (100.0, 12), (30.0, 30)])
def test_a_lattice_edge_a_rounding_error_beyond_the_field_is_inside(size_m, cells):
    """``index * size / (n - 1)`` may exceed ``size`` by an ulp: with no margin (no
    fence uploaded), the field's edge must still be flyable."""
    spacing = size_m / (cells - 1)
    area = TargetLimits.field(size_m, 0.0, 120.0)
    area.check("udpin://x", (cells - 1) * spacing, (cells - 1) * spacing, 5.0)


@pytest.mark.parametrize(
    ("target", "words"),
    [
        ((60.01, 0.0, 5.0), ["north 60.01 m not in [-10, 60]"]),
        ((0.0, -10.5, 5.0), ["east -10.50 m not in [-10, 60]"]),
        ((0.0, 0.0, 120.5), ["up 120.50 m not in [0, 120]"]),
        ((0.0, 0.0, -0.5), ["up -0.50 m not in [0, 120]"]),
        ((1e3, 1e3, 5.0), ["north 1000.00", "east 1000.00"]),
        ((math.nan, 0.0, 5.0), ["north nan"]),
    ],
)
def test_a_target_outside_is_refused_naming_the_coordinate_and_the_bounds(target, words):
    with pytest.raises(TargetRefused) as info:
        AREA.check("udpin://127.0.0.1:14540", *target)
    message = str(info.value)
    got = info.value.target_m
    assert isinstance(info.value, BridgeError)
    assert all(
        a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(got, target, strict=True)
    )
    assert message.startswith("udpin://127.0.0.1:14540: target north")
    assert all(w in message for w in words), message
    assert message.endswith("(nothing was sent; the area is the test's field)"), message
