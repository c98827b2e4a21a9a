"""The listening half of a vehicle without a link: what its heartbeat says, and when
its link counts as lost."""

import asyncio
import math
import time

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.errors import BackgroundTaskFailed, ConnectionTimeout, LinkLost
from mavlink_bridge.frames import Anchor
from mavlink_bridge.modes import custom_mode
from mavlink_bridge.vehicle_base import VehicleBase

URL = "udpin://127.0.0.1:14540"


class Listener(VehicleBase):
    """Only what the listening half asks of a backend; it records what reaches it."""

    backend = "test"

    def __init__(self, **options):
        super().__init__(URL, **options)
        self.seen: list[str] = []

    async def _open(self, timeout_s):
        await self._wait_heartbeat(timeout_s)

    async def _close(self):
        pass

    def _missing(self):
        return []

    def _sample(self):
        return None

    def _on_vehicle_message(self, kind, msg):
        self.seen.append(kind)


def heartbeat(flavour="px4", mode="HOLD", armed=False):
    autopilot = mav.MAV_AUTOPILOT_ARDUPILOTMEGA if flavour == "ardupilot" else mav.MAV_AUTOPILOT_PX4
    base = mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    return mav.MAVLink_heartbeat_message(2, autopilot, base, custom_mode(flavour, mode), 3, 3)


def test_the_vehicle_is_what_its_heartbeat_says_and_only_its_messages_reach_the_backend(
    received,
):
    v = Listener(anchor=Anchor(47.0, 8.0, 400.0))
    assert (v.system_id, v.mode, v.armed, v.home) == (0, "UNKNOWN", False, None)
    gcs = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
    v._on_link_message(received(gcs, 255, 190))
    v._on_link_message(received(heartbeat("ardupilot", "GUIDED", armed=True), 7, 1))
    v._on_link_message(received(heartbeat("px4", "RTL"), 8, 1))  # a second vehicle
    text = mav.MAVLink_statustext_message(mav.MAV_SEVERITY_WARNING, b"PreArm: Need 3D Fix")
    v._on_link_message(received(text, 7, 1))
    assert (v.system_id, v.flavour, v.mode, v.armed) == (7, "ardupilot", "GUIDED", True)
    assert v.guided_mode == "GUIDED" and v.anchor == Anchor(47.0, 8.0, 400.0)
    assert v.seen == ["HEARTBEAT", "STATUSTEXT"]
    assert v.texts_since(time.monotonic() - 5.0) == ["PreArm: Need 3D Fix"]


def test_silence_past_the_link_timeout_is_a_lost_link(received):
    v = Listener(link_timeout_s=0.1)
    v._on_link_message(received(heartbeat(), 1, 1))
    v.check_link()
    time.sleep(0.15)
    with pytest.raises(LinkLost) as info:
        v.check_link()
    assert info.value.url == URL and info.value.silent_s > 0.1
    assert "data-link failsafe" in info.value.hint


def test_a_dead_background_task_fails_the_next_link_check(received):
    async def main():
        v = Listener()
        v._on_link_message(received(heartbeat(), 1, 1))

        async def broken():
            raise RuntimeError("stream stopped")

        v._background(broken())
        await v._until(lambda: False, 2.0, check_link=True)

    t0 = time.monotonic()
    with pytest.raises(BackgroundTaskFailed) as info:
        asyncio.run(main())
    assert time.monotonic() - t0 < 0.5  # woken by the failure, long before the deadline
    err = info.value
    assert err.url == URL and repr(err.error) == "RuntimeError('stream stopped')"
    assert str(err) == f"{URL}: a background task of the bridge failed: {err.error!r}"
    assert "mavlink_bridge log" in err.hint


def test_no_heartbeat_is_a_connection_timeout_and_open_closes_the_link():
    v = Listener()
    t0 = time.monotonic()
    with pytest.raises(ConnectionTimeout) as info:
        asyncio.run(v.open(0.3))
    assert 0.3 <= time.monotonic() - t0 < 1.0
    assert info.value.url == URL and v.link.closed
    assert math.isinf(v.silent_s())


def test_telemetry_rate_must_be_positive():
    with pytest.raises(ValueError, match="telemetry_hz must be > 0"):
        Listener(telemetry_hz=0.0)
