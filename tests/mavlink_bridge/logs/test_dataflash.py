"""ArduPilot DataFlash logs: GPS time, the EKF's position, modes by vehicle type."""

import math
from collections import Counter

import pytest

from mavlink_bridge.logs import open_log
from mavlink_bridge.logs.records import Home, VehicleSample


def test_the_copter_survey_bin_has_its_flight_modes_origin_and_velocities(shipped_log):
    reader = open_log(shipped_log("arducopter-sitl-survey.BIN"))
    records = list(reader.records())
    assert reader.time_base == "unix"
    samples = [r for r in records if isinstance(r, VehicleSample)]
    assert Counter(s.source for s in samples) == {"POS": 1963}
    assert set(Counter(s.mode for s in samples)) == {"GUIDED", "RTL"}
    assert all(s.armed for s in samples)  # ArduPilot logs from arming on by default
    assert all(s.velocity_ned_m_s is not None and math.isfinite(s.yaw_deg) for s in samples)
    fastest = max(s.speed_m_s for s in samples)
    assert 3.0 < fastest < 15.0
    homes = [r for r in records if isinstance(r, Home)]
    assert {h.origin for h in homes} == {True, False}  # ORGN: EKF origin and home
    assert all(abs(h.lat_deg - 40.19135) < 1e-4 for h in homes)


def test_a_bin_cut_off_mid_message_reads_up_to_the_cut(shipped_log):
    path = shipped_log("arduplane-sample.BIN")
    assert path.stat().st_size == 65536  # the first 64 KiB of a flight
    reader = open_log(path)
    samples = [r for r in reader.records() if isinstance(r, VehicleSample)]
    assert len(samples) == 23
    # the mode is unknown until the log's first MODE message, then Plane's names
    assert samples[0].mode is None and samples[-1].mode == "MANUAL"


def test_gps_speed_is_the_velocity_until_the_ekf_gives_one():
    from types import SimpleNamespace

    from mavlink_bridge.logs import dataflash

    state = dataflash._State()
    pos = SimpleNamespace(Lat=47.0, Lng=8.0, Alt=500.0, RelHomeAlt=20.0)
    dataflash._pos(state, pos, 0.0, "AUTO")
    for speed in (5.0, 0.0):  # a log with POS but no XKF1 / NKF1 (EK3_LOG_LEVEL = 3)
        dataflash._gps(state, SimpleNamespace(GCrs=90.0, Spd=speed, VZ=0.0), 0.0, "AUTO")
        assert state.velocity == pytest.approx((0.0, speed, 0.0), abs=1e-12)
    dataflash._ekf(state, SimpleNamespace(C=0, VN=1.0, VE=2.0, VD=3.0), 0.0, "AUTO")
    dataflash._gps(state, SimpleNamespace(GCrs=0.0, Spd=9.0, VZ=0.0), 0.0, "AUTO")
    assert state.velocity == (1.0, 2.0, 3.0)  # the EKF's, once it has one
