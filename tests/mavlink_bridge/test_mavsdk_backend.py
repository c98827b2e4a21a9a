"""MAVSDK's log lines go to the bridge's logger, subscribed once, when a vehicle opens."""

import asyncio
import logging

import pytest
from mavsdk.logging import LogLevel

from mavlink_bridge import mavsdk_log
from mavlink_bridge.errors import ConnectionTimeout
from mavlink_bridge.mavsdk_backend import MavsdkVehicle


@pytest.fixture
def subscriptions(monkeypatch):
    """The callbacks ``log_subscribe`` gets while the test runs; afterwards the next
    MAVSDK vehicle subscribes for real again."""
    calls = []
    monkeypatch.setattr(mavsdk_log, "log_subscribe", calls.append)
    mavsdk_log.route_mavsdk_log.cache_clear()
    yield calls
    mavsdk_log.route_mavsdk_log.cache_clear()


def test_the_log_is_taken_over_at_the_first_open_once_per_process(subscriptions, free_udp_port):
    assert subscriptions == []  # making vehicles is not opening them
    vehicles = [MavsdkVehicle(f"udpin://127.0.0.1:{free_udp_port()}") for _ in range(2)]
    assert subscriptions == []
    for v in vehicles:
        with pytest.raises(ConnectionTimeout):  # nothing behind the port
            asyncio.run(v.open(0.2))
    assert subscriptions == [mavsdk_log._to_logging]


def test_mavsdk_lines_become_log_records_and_are_not_printed(caplog):
    with caplog.at_level(logging.DEBUG, logger="mavlink_bridge.mavsdk"):
        assert mavsdk_log._to_logging(LogLevel.WARN, "Vehicle type changed", None, 0)
        assert mavsdk_log._to_logging(LogLevel.DEBUG, "MAVLink: info", "x.cpp", 12)
    assert [(r.name, r.levelno, r.getMessage()) for r in caplog.records] == [
        ("mavlink_bridge.mavsdk", logging.WARNING, "Vehicle type changed"),
        ("mavlink_bridge.mavsdk", logging.DEBUG, "MAVLink: info"),
    ]


def test_offboard_is_asked_again_when_mavsdk_dropped_the_setpoint_stream():
    # MAVSDK stops streaming the setpoint when a heartbeat shows another mode more than
    # 3 s after the last start; on a lossy link that can fall between our setpoint and
    # the next start, which MAVSDK then refuses with NO_SETPOINT_SET.
    from mavsdk.asyncio.plugins.offboard import OffboardError, OffboardResult

    vehicle = MavsdkVehicle("udpin://127.0.0.1:9")
    vehicle.state.mode = "HOLD"
    calls = []

    class Offboard:
        async def set_position_ned(self, target):
            calls.append("set")

        async def start(self):
            calls.append("start")
            if calls.count("start") == 1:
                raise OffboardError(OffboardResult.NO_SETPOINT_SET, "start()")
            vehicle.state.mode = "OFFBOARD"

    async def shows(effect):
        return effect()

    vehicle._off = Offboard()
    vehicle._shows = shows
    asyncio.run(vehicle._goto_local((10.0, 5.0, -20.0), 90.0))
    assert calls == ["set", "start", "set", "start"]
    assert vehicle._offboard and vehicle.state.mode == "OFFBOARD"
