"""A log re-published live: seen by pymavlink and MAVSDK as a moving vehicle, paced at
the requested speed, refusing every command."""

import asyncio
import threading
import time

import numpy as np
import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.playback import Playback

SPEED = 8.0
WINDOW = {  # a stretch of each log where the vehicle moves: (start_s, duration_s)
    "arducopter-sitl-survey.tlog": (100.0, 12.0),
    "arducopter-sitl-survey.BIN": (60.0, 12.0),
    "px4-sample.ulg": (0.0, 6.0),
}


def _listen(port: int, playback: Playback):
    """Run the playback into a pymavlink listener; what it heard, when, and the acks of
    an arm command sent mid-way."""
    lis = mavlink2_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                              source_component=190)  # fmt: skip
    result = {}
    runner = threading.Thread(target=lambda: result.update(stats=playback.run()))
    heard, acks, asked = [], [], False
    runner.start()
    try:
        while runner.is_alive():
            m = lis.recv_match(blocking=True, timeout=0.05)
            if m is None:
                continue
            kind = m.get_type()
            if kind == "GLOBAL_POSITION_INT":
                heard.append((time.monotonic(), m.time_boot_ms / 1e3, m.lat, m.lon,
                              m.get_srcSystem()))  # fmt: skip
            elif kind == "COMMAND_ACK":
                acks.append((m.command, m.result))
            if heard and not asked:
                lis.mav.command_long_send(m.get_srcSystem(), 1,
                                          mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0,
                                          0, 0)  # fmt: skip
                asked = True
    finally:
        runner.join()
        lis.close()
    return np.array(heard, dtype=float), acks, result["stats"]


@pytest.mark.parametrize("name", list(WINDOW))
def test_a_pymavlink_listener_sees_the_vehicle_move_at_the_requested_speed(
    shipped_log, free_udp_port, name
):
    port = free_udp_port()
    start, duration = WINDOW[name]
    playback = Playback(shipped_log(name), f"udpout:127.0.0.1:{port}", speed=SPEED,
                        start_s=start, duration_s=duration)  # fmt: skip
    heard, acks, stats = _listen(port, playback)
    assert len(heard) > 20 and set(heard[:, 4]) == {1}
    # log seconds against wall seconds: the requested speed
    slope = np.polyfit(heard[:, 0] - heard[0, 0], heard[:, 1] - heard[0, 1], 1)[0]
    assert slope == pytest.approx(SPEED, rel=0.1)
    assert stats.wall_s == pytest.approx(stats.log_s / SPEED, rel=0.1, abs=0.1)
    moved = np.ptp(heard[:, 2]) + np.ptp(heard[:, 3])
    assert moved > 10  # 1e-7 degrees: more than a metre
    assert acks == [(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_DENIED)]
    assert stats.refused == 1


async def _mavsdk_positions(port: int, seconds: float) -> list[tuple[float, float, float]]:
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    positions = []

    async def collect(system):
        async for p in TelemetryAsync(system).subscribe_position():
            positions.append((time.monotonic(), p.latitude_deg, p.longitude_deg))

    try:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK saw no autopilot"
        task = asyncio.ensure_future(collect(system))
        await asyncio.sleep(seconds)
        task.cancel()
    finally:
        sdk.destroy()
    return positions


@pytest.mark.parametrize("name", ["arducopter-sitl-survey.tlog", "px4-sample.ulg"])
def test_mavsdk_sees_a_system_with_a_moving_position(shipped_log, free_udp_port, name):
    port = free_udp_port()
    start, duration = WINDOW[name]
    speed = duration / 3.0  # three wall seconds
    playback = Playback(shipped_log(name), f"udpout:127.0.0.1:{port}", speed=speed,
                        start_s=start, duration_s=duration)  # fmt: skip
    runner = threading.Thread(target=playback.run)
    runner.start()
    try:
        positions = asyncio.run(_mavsdk_positions(port, 3.5))
    finally:
        runner.join()
    assert len(positions) > 10
    p = np.array(positions)
    assert np.ptp(p[:, 1]) + np.ptp(p[:, 2]) > 1e-6  # it moved
    span_s = p[-1, 0] - p[0, 0]
    assert 2.0 < span_s < 3.5  # the window, at the requested speed


def test_a_stop_ends_the_playback_and_bad_settings_are_refused(shipped_log, free_udp_port):
    log = shipped_log("arducopter-sitl-survey.tlog")
    playback = Playback(log, f"udpout:127.0.0.1:{free_udp_port()}", speed=1.0)
    t0 = time.monotonic()
    stats = playback.run(stop=lambda: time.monotonic() - t0 > 0.5)
    assert stats.stopped and stats.wall_s < 1.0 and stats.packets > 0
    with pytest.raises(ValueError, match="speed = -1: must be a positive number"):
        Playback(log, speed=-1)
    with pytest.raises(ValueError, match="must be positive"):
        Playback(log, start_s=-5)
