"""Fuzzing the bridge's reading side: any packets a link may bring (messages with any
field values, flipped bytes, noise) go through the link's parser into the vehicle's
handlers without an exception, with either backend. Budget: :mod:`tests.fuzzing`."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavlink_bridge.connect import BACKENDS, make_vehicle
from mavlink_bridge.dialect import mav
from tests.fuzzing import EXAMPLES, damaged, messages

HEARD = [
    "HEARTBEAT", "STATUSTEXT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE",
    "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "GPS_RAW_INT", "SYS_STATUS", "EKF_STATUS_REPORT",
    "AUTOPILOT_VERSION", "COMMAND_ACK", "PARAM_VALUE", "FENCE_POINT", "EXTENDED_SYS_STATE",
    "BATTERY_STATUS", "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK",
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_CURRENT", "TIMESYNC", "SYSTEM_TIME",
    "VFR_HUD", "POSITION_TARGET_LOCAL_NED",
]  # fmt: skip
VEHICLE = mav.MAVLink(None, srcSystem=1, srcComponent=1)
PX4_HEARTBEAT = mav.MAVLink_heartbeat_message(
    mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, 1, 4 << 16 | 3 << 24, 3, 3
).pack(VEHICLE)


@st.composite
def chunks(draw):
    """What one read of the link gives: a packed message (its heartbeat's system or
    another), the same with bytes flipped, or noise."""
    msg = draw(messages(HEARD))
    other = mav.MAVLink(None, draw(st.integers(0, 255)), draw(st.integers(0, 255)))
    sender = VEHICLE if draw(st.booleans()) else other
    return damaged(draw, msg.pack(sender))


@pytest.fixture(scope="module", params=BACKENDS)
def vehicle(request):
    v = make_vehicle("udpin://127.0.0.1:14540", backend=request.param)
    v.link._received(PX4_HEARTBEAT)  # a vehicle is there: its messages reach the handlers
    yield v
    v.link.close()


@settings(max_examples=EXAMPLES, deadline=None)
@given(batch=st.lists(chunks(), min_size=1, max_size=8))
def test_any_packets_reach_the_handlers_without_an_exception(vehicle, batch):
    for data in batch:
        vehicle.link._received(data)
    vehicle.link._received(PX4_HEARTBEAT)
    assert vehicle.system_id == 1 and vehicle.flavour == "px4"
    assert isinstance(vehicle.mode, str) and isinstance(vehicle.armed, bool)
