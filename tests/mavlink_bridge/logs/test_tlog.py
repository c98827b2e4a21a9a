"""The .tlog we write is the format pymavlink (and so MAVExplorer, QGC) reads; the reader
keeps one vehicle, survives damage, and streams."""

import math
import tracemalloc

import pytest

from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.errors import LogError
from mavlink_bridge.logs.records import CameraTrigger, Home, VehicleSample
from mavlink_bridge.logs.tlog import TlogReader, TlogWriter
from mavlink_bridge.logs.track import read_track

T0 = 1_700_000_000.0


def _packets(system: int, n: int) -> list[bytes]:
    m = mav.MAVLink(None, srcSystem=system, srcComponent=1)
    out = []
    for i in range(n):
        msg = m.global_position_int_encode(i * 100, 473977420 + i, 85455940, 488000 + i * 10,
                                           i * 10, 0, 0, 0, 0)  # fmt: skip
        out.append(msg.pack(m))
        out.append(m.heartbeat_encode(2, 12, 0, 0, 0).pack(m))
    return out


def _write(path, packets, t0=T0, dt=0.25):
    w = TlogWriter(path)
    for k, packet in enumerate(packets):
        w.write(packet, unix_time_s=t0 + k * dt)
    w.close()
    return path


def _samples(path, **kw):
    return [r for r in TlogReader(path, **kw).records() if isinstance(r, VehicleSample)]


def test_records_read_back_with_pymavlink_in_order_with_their_timestamps(tmp_path):
    path = _write(tmp_path / "a.tlog", _packets(3, 5))
    log = mavlink2_connection(str(path))
    got = []
    while (msg := log.recv_match()) is not None:
        got.append((msg.get_type(), msg.get_srcSystem(), msg._timestamp))
    log.close()
    assert [g[0] for g in got] == ["GLOBAL_POSITION_INT", "HEARTBEAT"] * 5
    assert all(g[1] == 3 for g in got)
    assert [g[2] for g in got] == pytest.approx([T0 + k * 0.25 for k in range(10)])


def test_read_track_gives_one_vehicles_track(tmp_path):
    path = tmp_path / "b.tlog"
    w = TlogWriter(path)
    for a, b in zip(_packets(1, 4), _packets(2, 4), strict=True):
        w.write(a)
        w.write(b)
    w.close()
    track = read_track(path, system=2)
    assert track.system == 2 and len(track) == 4
    assert track.lat_deg[-1] == pytest.approx(47.3977423)
    assert list(track.alt_rel_m) == pytest.approx([0.0, 0.01, 0.02, 0.03])
    assert read_track(path).system == 1  # the first vehicle heard
    reader = TlogReader(path)
    list(reader.records())
    assert reader.systems == {1, 2}


def test_a_log_without_positions_says_so(tmp_path):
    path = _write(tmp_path / "c.tlog", _packets(1, 3)[1::2])  # heartbeats only
    with pytest.raises(LogError, match="holds no position"):
        read_track(path)


def test_the_ground_stations_side_of_a_two_way_log_is_not_the_vehicle(tmp_path):
    gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    gcs_packets = [
        gcs.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(gcs),
        # a position the ground station sends (a follow-me target, say) is not the vehicle's
        gcs.global_position_int_encode(0, 1, 2, 3, 4, 0, 0, 0, 0).pack(gcs),
    ]
    packets = gcs_packets + _packets(1, 3) + gcs_packets
    samples = _samples(_write(tmp_path / "d.tlog", packets))
    assert [s.system for s in samples] == [1, 1, 1]
    assert [s.lat_deg for s in samples] == pytest.approx([47.397742, 47.3977421, 47.3977422])


def _vehicle_messages() -> list[bytes]:
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    armed = mav.MAV_MODE_FLAG_SAFETY_ARMED | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    return [
        m.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, armed, 4, 4)
        .pack(m),
        m.attitude_encode(0, 0.1, -0.2, -math.pi / 2, 0, 0, 0).pack(m),
        m.local_position_ned_encode(0, 3.0, 4.0, -10.0, 1.0, 2.0, -0.5).pack(m),
        m.global_position_int_encode(0, 0, 0, 10_000, 10_000, 0, 0, 0, 0).pack(m),  # no fix
        m.home_position_encode(473977420, 85455940, 488000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
        .pack(m),
        m.camera_feedback_encode(0, 1, 0, 7, 473977500, 85456000, 500.0, 10.0, 0, 0, 0, 0, 0)
        .pack(m),
        m.global_position_int_encode(0, 473977440, 85455960, 498000, 10_000, 0, 0, 0, 0).pack(m),
    ]  # fmt: skip


def test_samples_carry_the_latest_attitude_mode_arming_and_local_state(tmp_path):
    records = list(TlogReader(_write(tmp_path / "e.tlog", _vehicle_messages())).records())
    local, no_fix, fix = (r for r in records if isinstance(r, VehicleSample))
    # before any global position, the local one is the sample; after, it rides along
    assert local.source == "LOCAL_POSITION_NED" and local.alt_rel_m == 10.0
    assert not local.has_global and local.local_ned_m == (3.0, 4.0, -10.0)
    assert math.isnan(no_fix.lat_deg) and not no_fix.has_global  # lat = lon = 0: no fix
    assert math.isnan(no_fix.alt_amsl_m) and no_fix.alt_rel_m == 10.0
    assert fix.has_global and fix.lat_deg == pytest.approx(47.397744)
    assert fix.alt_amsl_m == pytest.approx(498.0) and fix.alt_rel_m == pytest.approx(10.0)
    assert fix.local_ned_m == (3.0, 4.0, -10.0)
    assert fix.velocity_ned_m_s == (1.0, 2.0, -0.5) and fix.speed_m_s == pytest.approx(2.29129)
    assert (fix.roll_deg, fix.pitch_deg, fix.yaw_deg) == pytest.approx((5.72958, -11.45916, 270.0))
    assert fix.armed is True and fix.mode == "GUIDED"
    (home,) = (r for r in records if isinstance(r, Home))
    assert (home.lat_deg, home.lon_deg, home.alt_amsl_m) == pytest.approx((47.397742, 8.545594,
                                                                          488.0))  # fmt: skip
    (trigger,) = (r for r in records if isinstance(r, CameraTrigger))
    assert trigger.index == 7 and trigger.lat_deg == pytest.approx(47.39775)


def test_a_record_cut_short_ends_the_read_where_it_starts(tmp_path):
    path = _write(tmp_path / "f.tlog", _packets(1, 10))
    data = path.read_bytes()
    last_len = 8 + len(_packets(1, 10)[-1])
    path.write_bytes(data[: len(data) - last_len // 2])  # half of the last record
    reader = TlogReader(path)
    assert len([r for r in reader.records() if isinstance(r, VehicleSample)]) == 10
    assert reader.stats.truncated_at == len(data) - last_len
    assert reader.stats.records == 19


def test_bytes_that_are_no_record_are_skipped_and_counted(tmp_path):
    packets = _packets(1, 6)
    path = _write(tmp_path / "g.tlog", packets)
    data = path.read_bytes()
    cut = sum(8 + len(p) for p in packets[:5])
    junk = bytes(range(7, 107))  # no 0xFD/0xFE in it: nothing could start a record
    path.write_bytes(data[:cut] + junk + data[cut:])
    reader = TlogReader(path)
    assert len(_samples_of(reader)) == 6
    assert reader.stats.skipped_bytes == len(junk)
    assert reader.stats.truncated_at is None


def _samples_of(reader):
    return [r for r in reader.records() if isinstance(r, VehicleSample)]


def test_a_packet_with_a_bad_checksum_is_counted_not_taken(tmp_path):
    packets = _packets(1, 4)
    bad = bytearray(packets[2])
    bad[-1] ^= 0xFF  # the CRC
    packets[2] = bytes(bad)
    reader = TlogReader(_write(tmp_path / "h.tlog", packets))
    assert len(_samples_of(reader)) == 3
    assert reader.stats.bad_packets == 1 and reader.stats.records == 8


def test_reading_streams_in_constant_memory(tmp_path):
    packets = _packets(1, 50)
    path = tmp_path / "long.tlog"
    w = TlogWriter(path)
    for k in range(200):  # 20 000 records, 660 kB
        for p in packets:
            w.write(p, unix_time_s=T0 + k)
    w.close()
    assert path.stat().st_size > 650_000
    tracemalloc.start()
    try:
        n = sum(1 for _ in TlogReader(path).records())
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert n == 10_000
    assert peak < 400_000, peak  # a chunk or two of the file (64 kB each), not all of it


def test_a_vehicles_camera_component_and_a_planes_modes(tmp_path):
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    cam = mav.MAVLink(None, srcSystem=1, srcComponent=mav.MAV_COMP_ID_CAMERA)
    other = mav.MAVLink(None, srcSystem=9, srcComponent=mav.MAV_COMP_ID_CAMERA)
    flags = mav.MAV_MODE_FLAG_SAFETY_ARMED | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    packets = [
        m.heartbeat_encode(mav.MAV_TYPE_FIXED_WING, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, flags, 11,
                           4).pack(m),
        m.global_position_int_encode(0, 473977420, 85455940, 498000, 10_000, 0, 0, 0, 0).pack(m),
        cam.camera_image_captured_encode(0, 0, 0, 473977500, 85456000, 500_000, 10_000,
                                         [1, 0, 0, 0], 3, 1, b"").pack(cam),
        other.camera_image_captured_encode(0, 0, 0, 0, 0, 0, 0, [1, 0, 0, 0], 4, 1,
                                           b"").pack(other),
    ]  # fmt: skip
    records = list(TlogReader(_write(tmp_path / "p.tlog", packets)).records())
    (sample,) = (r for r in records if isinstance(r, VehicleSample))
    assert sample.mode == "RTL"  # ArduPlane's 11 (ArduCopter's would be DRIFT)
    (trigger,) = (r for r in records if isinstance(r, CameraTrigger))
    assert trigger.index == 3 and trigger.alt_amsl_m == pytest.approx(500.0)  # not system 9's
