"""ArduPilot DataFlash logs: GPS time, the EKF's position, modes by vehicle type."""

import math
from collections import Counter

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
