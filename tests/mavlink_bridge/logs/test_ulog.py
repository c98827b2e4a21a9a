"""PX4 ULog: whichever position topic the PX4 version logs, in degrees and metres."""

import math
import struct
import time

import numpy as np
import pytest

from mavlink_bridge.errors import LogError
from mavlink_bridge.logs import open_log
from mavlink_bridge.logs.records import VehicleSample
from mavlink_bridge.logs.ulog import _euler_deg, _geodetic


def test_the_px4_sample_gives_gps_positions_with_local_state_and_unix_time(shipped_log):
    reader = open_log(shipped_log("px4-sample.ulg"))
    samples = [r for r in reader.records() if isinstance(r, VehicleSample)]
    assert reader.time_base == "unix" and "vehicle_global_position" not in reader.topics
    assert len(samples) == 32 and {s.source for s in samples} == {"vehicle_gps_position"}
    assert all(isinstance(s.time_s, float) for s in samples)
    s = samples[-1]
    assert 63.41 < s.lat_deg < 63.42 and 10.40 < s.lon_deg < 10.41 and 60 < s.alt_amsl_m < 70
    assert s.local_ned_m is not None and s.alt_rel_m == pytest.approx(-s.local_ned_m[2])
    assert -180 < s.pitch_deg < 180 and 0 <= s.yaw_deg < 360
    assert {x.mode for x in samples} == {"MANUAL"}
    assert [x.armed for x in samples] == [True] * 27 + [False] * 5  # it disarms at the end


@pytest.mark.parametrize(
    ("topic", "fields"),
    [
        ("vehicle_global_position", {"lat": 47.5, "lon": 8.5, "alt": 488.0}),
        ("sensor_gps", {"latitude_deg": 47.5, "longitude_deg": 8.5, "altitude_msl_m": 488.0}),
        ("sensor_gps", {"lat": 475_000_000, "lon": 85_000_000, "alt": 488_000}),
        ("vehicle_gps_position", {"lat": 475_000_000, "lon": 85_000_000, "alt": 488_000}),
    ],
)
def test_each_px4_versions_position_fields_give_degrees_and_metres(topic, fields):
    data = {k: np.array([v]) for k, v in fields.items()}
    lat, lon, alt = _geodetic(topic, data)
    assert (lat[0], lon[0], alt[0]) == pytest.approx((47.5, 8.5, 488.0))


def test_quaternions_give_roll_pitch_and_a_yaw_in_0_360():
    half = math.sqrt(0.5)
    q = np.array([[1.0, 0, 0, 0], [half, 0, 0, -half], [half, half, 0, 0]])  # level, yaw -90
    assert _euler_deg(q) == pytest.approx(np.array([[0, 0, 0], [0, 0, 270], [90, 0, 0]]))


def test_a_log_that_sends_pyulog_round_in_circles_is_refused(tmp_path):
    # A ULog header, 100 messages of a type pyulog skips, then a damaged header (type
    # 0) claiming exactly the size that steps pyulog back to the first message when
    # the file ends 10 bytes later: pyulog 1.3 alone reads it for ever.
    head = b"ULog\x01\x12\x35\x01" + bytes(8)
    skipped = b"".join(struct.pack("<HB", 5, ord("Q")) + bytes(5) for _ in range(100))
    claimed = len(head) + len(skipped) + 3 + 10 - (len(head) + 2)
    path = tmp_path / "circles.ulg"
    path.write_bytes(head + skipped + struct.pack("<HB", claimed, 0) + bytes(10))
    t0 = time.monotonic()
    with pytest.raises(LogError, match=r"pyulog cannot read.*far more than the file holds"):
        list(open_log(path).records())
    assert time.monotonic() - t0 < 5.0
