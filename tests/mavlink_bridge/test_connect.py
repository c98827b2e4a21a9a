"""The factory: a vehicle of the backend asked for, with the options given, unopened."""

import pytest

from mavlink_bridge import vehicle
from mavlink_bridge.connect import BACKENDS, connect, make_vehicle
from mavlink_bridge.frames import Anchor
from mavlink_bridge.mavsdk_backend import MavsdkVehicle
from mavlink_bridge.pymavlink_backend import PymavlinkVehicle

URL = "udpin://127.0.0.1:14540"


@pytest.mark.parametrize(
    ("backend", "cls"), [("pymavlink", PymavlinkVehicle), ("mavsdk", MavsdkVehicle)]
)
def test_each_backend_makes_its_vehicle_with_the_options(backend, cls, tmp_path):
    anchor = Anchor(47.3975, 8.5453, 488.0)
    v = make_vehicle(
        URL, backend=backend, anchor=anchor, tlog=tmp_path / "a.tlog", link_timeout_s=1.5,
        telemetry_hz=4.0,
    )  # fmt: skip
    try:
        assert type(v) is cls and v.backend == backend
        assert (v.url, v.anchor, v.link_timeout_s, v.telemetry_hz) == (URL, anchor, 1.5, 4.0)
        assert v.system_id == 0 and not v.link.closed  # not opened yet
        assert (tmp_path / "a.tlog").exists()
    finally:
        v.link.close()
    assert BACKENDS == ("mavsdk", "pymavlink")


def test_the_default_backend_is_pymavlink_and_an_unknown_one_is_named():
    assert isinstance(make_vehicle(URL), PymavlinkVehicle)
    with pytest.raises(ValueError, match=r"backend 'grpc' is not one of mavsdk, pymavlink"):
        make_vehicle(URL, backend="grpc")
    with pytest.raises(ValueError, match="connection URL '14540'"):
        make_vehicle("14540")


def test_the_factory_lives_in_connect_only():
    # One place makes vehicles; the facade the backends import knows none of them.
    for name in ("make_vehicle", "connect", "BACKENDS"):
        assert not hasattr(vehicle, name)
    assert BACKENDS == ("mavsdk", "pymavlink") and callable(make_vehicle) and callable(connect)
